// Bounded temporal operators (SPEC §4, "Bounded operators"): G[a,b], F[a,b],
// U[a,b], X[k]. Parsing and binding, canonical printing and round trips, every
// error with its column, the expansion-size limit, the DFAs of the field's
// specifications against their hand expansions (tables identical), and
// `mlsr dfa` through the CLI. Random formulas against the strong finite
// semantics are in test_dfa_differential.cpp.
#include <functional>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/logic/dfa.hpp"
#include "common/core/error.hpp"
#include "common/logic/formula.hpp"
#include "support/test_support.hpp"

namespace mlsr {
namespace {

Formula atom(const std::string& name) {
  Formula f;
  f.kind = FormulaKind::atom;
  f.atom = name;
  return f;
}
Formula binary(FormulaKind kind, Formula a, Formula b) {
  Formula f;
  f.kind = kind;
  f.operands = {std::move(a), std::move(b)};
  return f;
}
Formula bounded(FormulaKind kind, int lower, int upper, std::vector<Formula> operands) {
  Formula f;
  f.kind = kind;
  f.lower = lower;
  f.upper = upper;
  f.operands = std::move(operands);
  return f;
}

std::string error_of(const std::string& text) {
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
  const std::string message = error_of(text);
  EXPECT_NE(message.find("column " + std::to_string(column) + ":"), std::string::npos)
      << "\"" << text << "\" → " << message;
  EXPECT_NE(message.find(fragment), std::string::npos) << "\"" << text << "\" → " << message;
  const std::string caret = "\n  " + std::string(static_cast<std::size_t>(column - 1), ' ') + "^";
  EXPECT_NE(message.find(caret), std::string::npos) << "\"" << text << "\" → " << message;
}

using K = FormulaKind;

TEST(BoundedOperators, ParseWindowsAndPositions) {
  const Formula g = parse_formula("G[0,6] comfort");
  EXPECT_EQ(g, bounded(K::bounded_globally, 0, 6, {atom("comfort")}));
  EXPECT_EQ(g.position, 0);
  EXPECT_EQ(parse_formula("F[2,5] p"), bounded(K::bounded_eventually, 2, 5, {atom("p")}));
  EXPECT_EQ(parse_formula("X[5] target"), bounded(K::bounded_next, 5, 5, {atom("target")}));
  const Formula u = parse_formula("p U[2,30] q");
  EXPECT_EQ(u, bounded(K::bounded_until, 2, 30, {atom("p"), atom("q")}));
  EXPECT_EQ(u.position, 2);
  // Degenerate windows are allowed: X[0] φ = φ, G[3,3] φ = X^3 φ.
  EXPECT_EQ(parse_formula("X[0] p"), bounded(K::bounded_next, 0, 0, {atom("p")}));
  EXPECT_EQ(parse_formula("G[3,3] p"), bounded(K::bounded_globally, 3, 3, {atom("p")}));
  EXPECT_EQ(parse_formula("F[10000,10000] p"),
            bounded(K::bounded_eventually, 10000, 10000, {atom("p")}));
  // Spaces are allowed inside the bracket and before it; leading zeros are decimal.
  EXPECT_EQ(parse_formula("G [ 0 , 6 ] comfort"), g);
  EXPECT_EQ(parse_formula("G[00,06]comfort"), g);
  EXPECT_EQ(parse_formula("p U [2, 30] q"), u);
  EXPECT_EQ(parse_formula("p U[2,30]q"), u);
  // Windows matter for equality.
  EXPECT_FALSE(parse_formula("G[0,6] p") == parse_formula("G[0,5] p"));
  EXPECT_FALSE(parse_formula("F[1,6] p") == parse_formula("G[1,6] p"));
}

TEST(BoundedOperators, BindLikeTheirUnboundedForms) {
  const Formula a = atom("a"), b = atom("b"), c = atom("c");
  // Prefix operators bind tighter than U, &, |.
  EXPECT_EQ(parse_formula("G[0,4] safe & X[5] target"),
            binary(K::conjunction, bounded(K::bounded_globally, 0, 4, {atom("safe")}),
                   bounded(K::bounded_next, 5, 5, {atom("target")})));
  EXPECT_EQ(parse_formula("F[1,3] a U b"),
            binary(K::until, bounded(K::bounded_eventually, 1, 3, {a}), b));
  EXPECT_EQ(parse_formula("G[0,1] F[2,3] X[1] !a"),
            bounded(K::bounded_globally, 0, 1,
                    {bounded(K::bounded_eventually, 2, 3,
                             {bounded(K::bounded_next, 1, 1,
                                      {Formula{K::negation, "", {a}, 0, 0, -1}})})}));
  // U[a,b] sits with U: right-associative, tighter than &.
  EXPECT_EQ(parse_formula("a U[1,2] b U c"),
            bounded(K::bounded_until, 1, 2, {a, binary(K::until, b, c)}));
  EXPECT_EQ(parse_formula("a U b U[0,3] c"),
            binary(K::until, a, bounded(K::bounded_until, 0, 3, {b, c})));
  EXPECT_EQ(parse_formula("a & b U[0,3] c"),
            binary(K::conjunction, a, bounded(K::bounded_until, 0, 3, {b, c})));
  // Same as the unbounded forms, token for token.
  auto shape = [](const std::string& text) {
    std::string s = to_string(parse_formula(text));
    for (const char* w : {"[0,3]", "[2]"})
      for (std::size_t at; (at = s.find(w)) != std::string::npos;) s.erase(at, std::string(w).size());
    return s;
  };
  EXPECT_EQ(shape("F[0,3] a & b U[0,3] c | X[2] d"), to_string(parse_formula("F a & b U c | X d")));
}

TEST(BoundedOperators, CanonicalPrintingAndRoundTrip) {
  auto canonical = [](const std::string& s) { return to_string(parse_formula(s)); };
  EXPECT_EQ(canonical("G [ 0 , 6 ] comfort"), "G[0,6] comfort");
  EXPECT_EQ(canonical("G[0,4]safe&&X[5]target"), "G[0,4] safe & X[5] target");
  EXPECT_EQ(canonical("p U [2,30] q"), "p U[2,30] q");
  EXPECT_EQ(canonical("a & (b U[1,2] c)"), "a & (b U[1,2] c)");
  EXPECT_EQ(canonical("(a U[1,2] b) U c"), "(a U[1,2] b) U c");
  EXPECT_EQ(canonical("G[0,2](a | b)"), "G[0,2] (a | b)");
  EXPECT_EQ(canonical("X[3](X a)"), "X[3] X a");
  EXPECT_EQ(canonical("F[1,2] (a U b)"), "F[1,2] (a U b)");

  // Random trees mixing bounded and unbounded operators print and re-parse to themselves.
  std::mt19937 rng(777);
  auto pick = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  std::function<Formula(int)> random_formula = [&](int depth) -> Formula {
    const int choice = depth == 0 ? 0 : pick(0, 9);
    const int lower = pick(0, 20), upper = lower + pick(0, 20);
    switch (choice) {
      case 0: return atom("p" + std::to_string(pick(0, 3)));
      case 1: return binary(K::conjunction, random_formula(depth - 1), random_formula(depth - 1));
      case 2: return binary(K::disjunction, random_formula(depth - 1), random_formula(depth - 1));
      case 3: return binary(K::until, random_formula(depth - 1), random_formula(depth - 1));
      case 4: return Formula{K::next, "", {random_formula(depth - 1)}, 0, 0, -1};
      case 5: return bounded(K::bounded_next, lower, lower, {random_formula(depth - 1)});
      case 6: return bounded(K::bounded_globally, lower, upper, {random_formula(depth - 1)});
      case 7: return bounded(K::bounded_eventually, lower, upper, {random_formula(depth - 1)});
      default:
        return bounded(K::bounded_until, lower, upper,
                       {random_formula(depth - 1), random_formula(depth - 1)});
    }
  };
  int printed_bounded = 0;
  for (int i = 0; i < 3000; ++i) {
    const Formula f = random_formula(1 + i % 3);
    if (expanded_size(f) > max_expanded_size) continue;
    const std::string printed = to_string(f);
    printed_bounded += printed.find('[') != std::string::npos;
    Formula reparsed;
    ASSERT_NO_THROW(reparsed = parse_formula(printed)) << printed;
    ASSERT_EQ(reparsed, f) << printed;
    ASSERT_EQ(to_string(reparsed), printed);
  }
  EXPECT_GT(printed_bounded, 1500);
}

TEST(BoundedOperators, BracketErrorsNameTheColumn) {
  expect_error("G[0,20000] p", 5, "bound 20000 is above the limit of 10000 steps");
  expect_error("X[10001] p", 3, "above the limit of 10000");
  expect_error("F[0,99999999999999999999] p", 5, "above the limit of 10000");
  expect_error("G[5,3] p", 3, "empty window [5,3]: the lower bound 5 is above the upper bound 3");
  expect_error("p U[7, 2] q", 5, "the lower bound 7 is above the upper bound 2");
  expect_error("G[,3] p", 3, "missing number in the bound");
  expect_error("G[0,] p", 5, "missing number in the bound");
  expect_error("G[] p", 3, "missing number in the bound");
  expect_error("F[0 3] p", 5, "expected ']' to close the '[' at column 2, found '3'");
  expect_error("G[0,3 p", 7, "expected ']' to close the '[' at column 2, found 'p'");
  expect_error("G[0,3", 6, "missing ']' to close the '[' at column 2");
  expect_error("G[0,", 5, "unfinished bound");
  expect_error("G[", 3, "unfinished bound");
  expect_error("G[-1,3] p", 3, "bound '-1' is not allowed; a bound counts steps");
  expect_error("X[+2] p", 3, "bound '+2' is not allowed");
  expect_error("G[0,2.5] p", 5, "bound '2.5' is not an integer");
  expect_error("F[1e3,2e3] p", 3, "bound '1e3' is not an integer");
  expect_error("G[0,3a] p", 5, "bound '3a' is not an integer");
  expect_error("G[a,b] p", 3, "expected a step count (an integer 0..10000) in the bound, found 'a'");
  expect_error("G[0,1,2] p", 6, "expected ']' to close the '[' at column 2, found ','");
  // Arity: X takes one step count, G/F/U a window.
  expect_error("X[1,3] p", 2, "X takes one step count, X[k]");
  expect_error("G[5] p", 2, "G takes a window of steps [a,b]");
  expect_error("F[5] p", 2, "F takes a window");
  expect_error("p U[5] q", 4, "U takes a window");
  // A bound anywhere else.
  expect_error("p[0,3]", 2, "'[' starts a bound, which must follow G, F, U or X");
  expect_error("[0,3] p", 1, "must follow G, F, U or X");
  expect_error("!X a & ![1] b", 9, "must follow G, F, U or X");
  expect_error("[] a", 1, "'[]' (globally) is not co-safe");
  // A bound needs an operand.
  expect_error("G[0,3]", 7, "expected a formula");
  expect_error("p U[0,3]", 9, "expected a formula");
}

TEST(BoundedOperators, NotCoSafeBodiesAndUnboundedGRefused) {
  // Unbounded G stays refused, and the message points to the bounded form.
  expect_error("G p", 1, "the bounded G[a,b]");
  expect_error("G[0,3] G p", 8, "'G' is G (globally), which is not co-safe");
  expect_error("F[0,2] !(X p)", 8, "'!' applies to a temporal formula ('X' at column 10)");
  expect_error("G[0,2] (a R b)", 11, "R (release)");
  expect_error("a R[0,2] b", 3, "R (release)");
  expect_error("a W[0,2] b", 3, "W (weak until)");
  // Bounded operators are temporal: no negation over them, not left of ->.
  expect_error("!G[0,3] p", 1, "('G[0,3]' at column 2)");
  expect_error("!X[0] p", 1, "('X[0]' at column 2)");
  expect_error("F[1,2] a -> b", 10, "the left side of '->' is a temporal formula ('F[1,2]' at column 1)");
  expect_error("(a U[0,2] b) -> c", 14, "('U[0,2]' at column 4)");
  EXPECT_FALSE(is_propositional(parse_formula("X[0] p")));
  EXPECT_NO_THROW(parse_formula("(a | b) -> G[0,3] !c"));
  EXPECT_NO_THROW(parse_formula("G[0,3] !(a & b) U[1,2] F c"));
}

TEST(BoundedOperators, ExpandedSizeAndItsLimit) {
  EXPECT_EQ(expanded_size(parse_formula("G[0,6] comfort")), 19);  // 7 atoms, 6 &, 6 X
  EXPECT_EQ(expanded_size(parse_formula("X[5] target")), 6);
  EXPECT_EQ(expanded_size(parse_formula("G[0,4] safe & X[5] target")), 13 + 1 + 6);
  EXPECT_EQ(expanded_size(parse_formula("F[2,4] p")), 2 + 3 + 4);
  // p & X (p & X W), W = q | (p & X (q | (p & X q))): 6 + 3 + 2 × 4.
  EXPECT_EQ(expanded_size(parse_formula("p U[2,4] q")), 17);
  EXPECT_EQ(expanded_size(parse_formula("G[0,10000] p")), 30001);
  EXPECT_EQ(expanded_size(parse_formula("G[0,10000] (p U q)")), 50003);
  EXPECT_EQ(expanded_size(parse_formula("X[10000] p")), 10001);
  EXPECT_EQ(expanded_size(parse_formula("F (a U X b)")), 5);  // no bounded operator: the tree

  // Too large: the column of the innermost operator crossing the limit, and the limit.
  expect_error("G[0,100] F[0,1000] p", 1,
               "the bounded operators expand to 303301 nodes for 'G[0,100]' and its operand, "
               "above the limit of 100000");
  expect_error("a & G[0,2] (b | F[0,2000] X[9000] c)", 17, "'F[0,2000]' and its operand");
  expect_error("G[0,9999] p & G[0,9999] q & G[0,9999] r & G[0,9999] s", 41,
               "for the subformula around this operator");
  expect_error("G[0,10000] G[0,10000] G[0,10000] G[0,10000] G[0,10000] p", 34, "above the limit");
  // Built in code: build_dfa checks the size too.
  const Formula huge = bounded(K::bounded_globally, 0, 10000,
                               {bounded(K::bounded_eventually, 0, 10000, {atom("p")})});
  EXPECT_GT(expanded_size(huge), max_expanded_size);
  EXPECT_THROW(build_dfa(huge, {"p"}), Error);
}

// The DFA of `text` has the same table as the DFA of `hand`, written with X, &, |.
void expect_same_dfa(const std::string& text, const std::string& hand,
                     const std::vector<std::string>& ap, int states) {
  const Dfa dfa = build_dfa(text, ap);
  const Dfa expected = build_dfa(hand, ap);
  EXPECT_EQ(dfa.num_states, states) << text;
  EXPECT_EQ(expected.num_states, states) << hand;
  EXPECT_EQ(dfa.transitions, expected.transitions) << text << " vs " << hand;
  EXPECT_EQ(dfa.accepting, expected.accepting) << text;
  EXPECT_EQ(dfa.sink, expected.sink) << text;
  EXPECT_EQ(dfa.formula, to_string(parse_formula(text)));
}

std::string x_power(int k, const std::string& f) {
  std::string s;
  for (int i = 0; i < k; ++i) s += "X ";
  return s + f;
}

TEST(BoundedOperators, FieldSpecificationsEqualTheirHandExpansions) {
  // "Stay in the comfort band for 6 steps": 7 steps s, X s, …, X^6 s, the 9-state
  // DFA (7 waiting states, accepting, sink) of the 7-fold X conjunction.
  expect_same_dfa("G[0,6] s",
                  "s & X s & X X s & X X X s & X X X X s & X X X X X s & X X X X X X s", {"s"}, 9);
  {
    const Dfa dfa = build_dfa("G[0,6] s", {"s"});
    // State k waits for step k: {s} moves on, {} is the sink; the 7th {s} accepts.
    ASSERT_EQ(dfa.num_states, 9);
    int q = dfa.initial;
    for (int k = 0; k < 7; ++k) {
      EXPECT_TRUE(dfa.is_active(q)) << k;
      EXPECT_TRUE(dfa.sink[dfa.next(q, 0)]) << k;
      q = dfa.next(q, 1);
    }
    EXPECT_TRUE(dfa.accepting[q]);
    EXPECT_EQ(dfa.num_active(), 7);
  }
  // "Reach the target at step 5 while staying safe".
  std::string hand = "X X X X X target";
  for (int k = 0; k <= 4; ++k) hand += " & " + x_power(k, "safe");
  expect_same_dfa("G[0,4] safe & X[5] target", hand, {"safe", "target"}, 8);
  expect_same_dfa("G[0,4] safe & X[5] target", hand, {"target", "safe", "other"}, 8);
  // F[0,50] p: 51 waiting states, accepting, sink.
  std::string eventually = "p";
  for (int k = 1; k <= 50; ++k) eventually += " | " + x_power(k, "p");
  expect_same_dfa("F[0,50] p", eventually, {"p"}, 53);
  // p U[2,30] q = ⋁_{k=2..30} (X^k q ∧ ⋀_{j<k} X^j p).
  std::string until;
  for (int k = 2; k <= 30; ++k) {
    std::string term = x_power(k, "q");
    for (int j = 0; j < k; ++j) term += " & " + x_power(j, "p");
    until += (until.empty() ? "(" : " | (") + term + ")";
  }
  const Dfa u = build_dfa("p U[2,30] q", {"p", "q"});
  expect_same_dfa("p U[2,30] q", until, {"p", "q"}, u.num_states);
  EXPECT_EQ(u.num_states, 33);  // 31 waiting (steps 0..30), accepting, sink
  // Degenerate windows reduce to their unbounded meaning.
  expect_same_dfa("X[0] p", "p", {"p"}, 3);
  expect_same_dfa("G[2,2] p & F[0,0] q", "X X p & q", {"p", "q"}, 5);
  expect_same_dfa("p U[0,0] q", "q", {"p", "q"}, 3);
}

TEST(BoundedOperators, LargeWindowsStayLinear) {
  // Deterministic counts, not times: the DFA of a window of n steps has about n
  // states, whatever the operand (its expansion shares the operand's nodes).
  EXPECT_EQ(build_dfa("G[0,10000] p", {"p"}).num_states, 10003);
  EXPECT_EQ(build_dfa("X[10000] p", {"p"}).num_states, 10003);
  EXPECT_EQ(build_dfa("F[0,10000] p", {"p"}).num_states, 10003);
  const Dfa until = build_dfa("G[0,10000] (p U q)", {"p", "q"});
  EXPECT_EQ(until.num_states, 10003);
  EXPECT_EQ(build_dfa("p U[0,10000] q", {"p", "q"}).num_states, 10003);
}

TEST(BoundedOperators, DfaThroughTheCli) {
  const auto result = test::run_mlsr("dfa 'G[0,6] p' --json");
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const nlohmann::json j = nlohmann::json::parse(result.out);
  EXPECT_EQ(j.at("formula"), "G[0,6] p");
  EXPECT_EQ(j.at("num_states"), 9);
  EXPECT_EQ(j.at("ap"), nlohmann::json::array({"p"}));
  EXPECT_EQ(j.at("accepting").size(), 1U);
  EXPECT_EQ(j.at("sinks").size(), 1U);
  const Dfa expected = build_dfa("p & X p & X X p & X X X p & X X X X p & X X X X X p & X X X X X X p", {"p"});
  const auto& rows = j.at("transitions");
  ASSERT_EQ(rows.size(), 9U);
  for (int q = 0; q < 9; ++q)
    for (int letter = 0; letter < 2; ++letter)
      EXPECT_EQ(rows[q][letter].get<int>(), expected.next(q, static_cast<std::uint32_t>(letter)));

  const auto bad = test::run_mlsr("dfa 'G[0,6 p'");
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("column 7: expected ']' to close the '[' at column 2"), std::string::npos)
      << bad.err;
  const auto unbounded = test::run_mlsr("dfa 'G p'");
  EXPECT_EQ(unbounded.exit_code, 1);
  EXPECT_NE(unbounded.err.find("not co-safe"), std::string::npos) << unbounded.err;
}

}  // namespace
}  // namespace mlsr
