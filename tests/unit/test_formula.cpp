// scLTL parser and printer (SPEC §4): structure and precedence, every error
// path with its column and token, and print → parse round trips.
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "common/core/error.hpp"
#include "common/logic/formula.hpp"

namespace mlsr {
namespace {

Formula atom(const std::string& name) {
  Formula f;
  f.kind = FormulaKind::atom;
  f.atom = name;
  return f;
}
Formula unary(FormulaKind kind, Formula a) {
  Formula f;
  f.kind = kind;
  f.operands = {std::move(a)};
  return f;
}
Formula binary(FormulaKind kind, Formula a, Formula b) {
  Formula f;
  f.kind = kind;
  f.operands = {std::move(a), std::move(b)};
  return f;
}
Formula constant(bool value) {
  Formula f;
  f.kind = value ? FormulaKind::constant_true : FormulaKind::constant_false;
  return f;
}

// The message of the Error that parsing `text` throws ("" if none).
std::string parse_error(const std::string& text) {
  try {
    parse_formula(text);
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::bad_input) << text;
    return e.what();
  }
  ADD_FAILURE() << "no error for \"" << text << "\"";
  return "";
}

void expect_error(const std::string& text, int column, const std::string& fragment) {
  const std::string message = parse_error(text);
  EXPECT_NE(message.find("column " + std::to_string(column) + ":"), std::string::npos)
      << "\"" << text << "\" → " << message;
  EXPECT_NE(message.find(fragment), std::string::npos) << "\"" << text << "\" → " << message;
  // The caret line points at the same column.
  const std::string caret = "\n  " + std::string(static_cast<std::size_t>(column - 1), ' ') + "^";
  EXPECT_NE(message.find(caret), std::string::npos) << "\"" << text << "\" → " << message;
}

TEST(FormulaParser, AtomsConstantsAndPositions) {
  const Formula f = parse_formula("  p_1");
  EXPECT_EQ(f.kind, FormulaKind::atom);
  EXPECT_EQ(f.atom, "p_1");
  EXPECT_EQ(f.position, 2);
  EXPECT_EQ(parse_formula("true"), constant(true));
  EXPECT_EQ(parse_formula("false"), constant(false));
  // Identifiers that merely start with an operator letter are atoms.
  EXPECT_EQ(parse_formula("Xa"), atom("Xa"));
  EXPECT_EQ(parse_formula("Fp"), atom("Fp"));
  EXPECT_EQ(parse_formula("Ufo"), atom("Ufo"));
  EXPECT_EQ(parse_formula("_"), atom("_"));
  EXPECT_EQ(parse_formula("trueish"), atom("trueish"));
}

TEST(FormulaParser, PrecedenceLoosestFirst) {
  const Formula a = atom("a"), b = atom("b"), c = atom("c");
  using K = FormulaKind;
  // -> looser than |, | looser than &, & looser than U, U looser than prefix.
  EXPECT_EQ(parse_formula("a -> b | c"), binary(K::implication, a, binary(K::disjunction, b, c)));
  EXPECT_EQ(parse_formula("a | b & c"), binary(K::disjunction, a, binary(K::conjunction, b, c)));
  EXPECT_EQ(parse_formula("a & b U c"), binary(K::conjunction, a, binary(K::until, b, c)));
  EXPECT_EQ(parse_formula("!a U b"), binary(K::until, unary(K::negation, a), b));
  EXPECT_EQ(parse_formula("X a U F b"),
            binary(K::until, unary(K::next, a), unary(K::eventually, b)));
  // U and -> are right-associative; & and | left-associative.
  EXPECT_EQ(parse_formula("a U b U c"), binary(K::until, a, binary(K::until, b, c)));
  EXPECT_EQ(parse_formula("a -> b -> c"),
            binary(K::implication, a, binary(K::implication, b, c)));
  EXPECT_EQ(parse_formula("a & b & c"), binary(K::conjunction, binary(K::conjunction, a, b), c));
  EXPECT_EQ(parse_formula("a || b || c"), binary(K::disjunction, binary(K::disjunction, a, b), c));
  // Alternative spellings and parentheses.
  EXPECT_EQ(parse_formula("a && b"), parse_formula("a & b"));
  EXPECT_EQ(parse_formula("(a U b) U c"), binary(K::until, binary(K::until, a, b), c));
  EXPECT_EQ(parse_formula("X X !a"), unary(K::next, unary(K::next, unary(K::negation, a))));
  EXPECT_EQ(parse_formula("F(p1&(!p2 U p3))"),
            unary(K::eventually, binary(K::conjunction, atom("p1"),
                                        binary(K::until, unary(K::negation, atom("p2")),
                                               atom("p3")))));
}

TEST(FormulaParser, CoSafeNegationAndImplicationAccepted) {
  EXPECT_NO_THROW(parse_formula("!(a & !b) U c"));
  EXPECT_NO_THROW(parse_formula("!(a -> b)"));
  EXPECT_NO_THROW(parse_formula("!!true"));
  EXPECT_NO_THROW(parse_formula("(a | b) -> F c"));
  EXPECT_NO_THROW(parse_formula("a -> b -> X c"));
}

TEST(FormulaParser, LexicalErrors) {
  expect_error("a $ b", 3, "unexpected character '$'");
  expect_error("a - b", 3, "implication is '->'");
  expect_error("a = b", 3, "unexpected character '='");
  expect_error("a <-> b", 3, "'<->' (equivalence) is not supported");
  expect_error("<> a", 1, "write F for eventually");
  expect_error("[] a", 1, "'[]' (globally) is not co-safe");
  expect_error("~a", 1, "negation is '!'");
  expect_error("a < b", 3, "unexpected character '<'");
  expect_error("a\tb\x01", 4, "unexpected character '\\x01'");
}

TEST(FormulaParser, SyntaxErrors) {
  expect_error("", 1, "empty formula");
  expect_error("   ", 4, "empty formula");
  expect_error("a b", 3, "unexpected atom 'b' after a complete formula");
  expect_error("a &", 4, "expected a formula");
  expect_error("a & ", 5, "found end of formula");
  expect_error("& a", 1, "found '&'");
  expect_error("a | | b", 5, "found '|'");
  expect_error("!", 2, "expected a formula");
  expect_error("X", 2, "expected a formula");
  expect_error("F )", 3, "found ')'");
  expect_error("a U", 4, "expected a formula");
  expect_error("a ->", 5, "expected a formula");
  expect_error("()", 2, "found ')'");
  expect_error("(a & b", 7, "expected ')' to close the '(' at column 1, found end of formula");
  expect_error("((a) b)", 6, "expected ')' to close the '(' at column 1, found atom 'b'");
  expect_error("a)", 2, "unmatched ')'");
  expect_error("a U b)", 6, "unmatched ')'");
  expect_error("true false", 6, "unexpected 'false'");
  expect_error(std::string(257, '(') + "a" + std::string(257, ')'), 257, "nested deeper");
}

TEST(FormulaParser, NotCoSafeOperatorsNamed) {
  expect_error("G a", 1, "'G' is G (globally), which is not co-safe");
  expect_error("a & G b", 5, "G (globally)");
  expect_error("a R b", 3, "'R' is R (release), which is not co-safe");
  expect_error("a W b", 3, "'W' is W (weak until), which is not co-safe");
  expect_error("(a W b)", 4, "W (weak until)");
  expect_error("F G a", 3, "G (globally)");
  expect_error("X R", 3, "R (release)");
}

TEST(FormulaParser, NegationOverTemporalRefused) {
  expect_error("!X a", 1, "'!' applies to a temporal formula ('X' at column 2)");
  expect_error("!(a U b)", 1, "('U' at column 5)");
  expect_error("!F a", 1, "('F' at column 2)");
  expect_error("b & !(a & X b)", 5, "('X' at column 11)");
  expect_error("!!F a", 1, "'!' applies to a temporal formula");
}

TEST(FormulaParser, ImplicationWithTemporalLeftRefused) {
  expect_error("F a -> b", 5, "the left side of '->' is a temporal formula ('F' at column 1)");
  expect_error("(X a) -> b", 7, "('X' at column 2)");
  expect_error("a -> (b U c) -> d", 14, "('U' at column 9)");
}

TEST(FormulaParser, CheckCoSafeOnBuiltTrees) {
  // Trees built in code carry no positions: the message still names the operator.
  const Formula bad = unary(FormulaKind::negation, unary(FormulaKind::next, atom("a")));
  try {
    check_co_safe(bad, to_string(bad));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'!' applies to a temporal formula ('X')"),
              std::string::npos)
        << e.what();
  }
}

TEST(FormulaPrinter, Canonical) {
  auto canonical = [](const std::string& s) { return to_string(parse_formula(s)); };
  EXPECT_EQ(canonical("a&&b||c"), "a & b | c");
  EXPECT_EQ(canonical("a&(b||c)"), "a & (b | c)");
  EXPECT_EQ(canonical("((a))"), "a");
  EXPECT_EQ(canonical("a U (b U c)"), "a U b U c");
  EXPECT_EQ(canonical("(a U b) U c"), "(a U b) U c");
  EXPECT_EQ(canonical("a & (b & c)"), "a & (b & c)");
  EXPECT_EQ(canonical("(a & b) & c"), "a & b & c");
  EXPECT_EQ(canonical("(a -> b) -> c"), "(a -> b) -> c");
  EXPECT_EQ(canonical("F(p1&(!p2 U p3))"), "F (p1 & (!p2 U p3))");
  EXPECT_EQ(canonical("!(a|b)"), "!(a | b)");
  EXPECT_EQ(canonical("X(X a)"), "X X a");
  EXPECT_EQ(canonical("X (a U b)"), "X (a U b)");
  EXPECT_EQ(canonical("(!a) U (X b)"), "!a U X b");
  EXPECT_EQ(canonical("! ! true"), "!!true");
  EXPECT_EQ(canonical("!p2 U p1"), "!p2 U p1");
}

TEST(FormulaHelpers, AtomsPropositionalAndNames) {
  EXPECT_EQ(formula_atoms(parse_formula("F (b & X a) | b U c")),
            (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_TRUE(formula_atoms(parse_formula("true U false")).empty());
  EXPECT_TRUE(is_propositional(parse_formula("!(a & b) -> c")));
  EXPECT_FALSE(is_propositional(parse_formula("a & X b")));
  EXPECT_TRUE(is_atom_name("p1"));
  EXPECT_TRUE(is_atom_name("_x"));
  for (const char* bad : {"", "1p", "p-1", "X", "F", "U", "G", "R", "W", "true", "false", "a b"})
    EXPECT_FALSE(is_atom_name(bad)) << bad;
}

// Random trees over every operator; negation and the left side of -> are
// propositional, as the parser demands.
Formula random_formula(std::mt19937& rng, int depth, bool propositional) {
  std::uniform_int_distribution<int> pick(0, propositional ? 6 : 9);
  const int choice = depth == 0 ? std::uniform_int_distribution<int>(0, 2)(rng) : pick(rng);
  using K = FormulaKind;
  switch (choice) {
    case 0: return constant(std::uniform_int_distribution<int>(0, 1)(rng) == 1);
    case 1:
    case 2: return atom("p" + std::to_string(std::uniform_int_distribution<int>(0, 3)(rng)));
    case 3: return unary(K::negation, random_formula(rng, depth - 1, true));
    case 4: return binary(K::conjunction, random_formula(rng, depth - 1, propositional),
                          random_formula(rng, depth - 1, propositional));
    case 5: return binary(K::disjunction, random_formula(rng, depth - 1, propositional),
                          random_formula(rng, depth - 1, propositional));
    case 6: return binary(K::implication, random_formula(rng, depth - 1, true),
                          random_formula(rng, depth - 1, propositional));
    case 7: return unary(K::next, random_formula(rng, depth - 1, false));
    case 8: return binary(K::until, random_formula(rng, depth - 1, false),
                          random_formula(rng, depth - 1, false));
    default: return unary(K::eventually, random_formula(rng, depth - 1, false));
  }
}

TEST(FormulaPrinter, RandomRoundTrip) {
  std::mt19937 rng(20240603);
  for (int i = 0; i < 5000; ++i) {
    const Formula f = random_formula(rng, 1 + i % 6, false);
    const std::string printed = to_string(f);
    Formula reparsed;
    ASSERT_NO_THROW(reparsed = parse_formula(printed)) << printed;
    ASSERT_EQ(reparsed, f) << printed;
    ASSERT_EQ(to_string(reparsed), printed);
  }
}

}  // namespace
}  // namespace mlsr
