// DFA construction (SPEC §4): known automata, minimality, canonical numbering,
// errors, the letter guards and the `mlsr dfa` command (SPEC §11).
#include <algorithm>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/logic/dfa.hpp"
#include "common/core/error.hpp"
#include "common/logic/formula.hpp"
#include "support/test_support.hpp"

namespace mlsr {
namespace {

using Table = std::vector<std::vector<int>>;

Table rows(const Dfa& dfa) {
  Table t(dfa.num_states);
  for (int q = 0; q < dfa.num_states; ++q)
    for (int letter = 0; letter < dfa.num_letters(); ++letter)
      t[q].push_back(dfa.next(q, static_cast<std::uint32_t>(letter)));
  return t;
}

std::string error_of(const std::string& formula, const std::vector<std::string>& ap) {
  try {
    build_dfa(formula, ap);
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::bad_input);
    return e.what();
  }
  ADD_FAILURE() << "no error for " << formula;
  return "";
}

TEST(Dfa, UntilHasThreeStates) {
  // Letter bit 0 = p1, bit 1 = p2.
  const Dfa dfa = build_dfa("!p2 U p1", {"p1", "p2"});
  EXPECT_EQ(dfa.num_states, 3);
  EXPECT_EQ(dfa.initial, 0);
  EXPECT_EQ(dfa.num_letters(), 4);
  EXPECT_EQ(rows(dfa), (Table{{0, 1, 2, 1}, {1, 1, 1, 1}, {2, 2, 2, 2}}));
  EXPECT_EQ(dfa.accepting, (std::vector<std::uint8_t>{0, 1, 0}));
  EXPECT_EQ(dfa.sink, (std::vector<std::uint8_t>{0, 0, 1}));
  EXPECT_TRUE(dfa.is_active(0));
  EXPECT_FALSE(dfa.is_active(1));
  EXPECT_FALSE(dfa.is_active(2));
  EXPECT_TRUE(dfa.has_self_loop(0));
  EXPECT_EQ(dfa.formula, "!p2 U p1");
}

TEST(Dfa, NextChainWithSink) {
  const Dfa dfa = build_dfa("p1 & X p1 & X X p1", {"p1"});
  // BFS from 0 over letters {} then {p1}: the sink is found first.
  EXPECT_EQ(dfa.num_states, 5);
  EXPECT_EQ(rows(dfa), (Table{{1, 2}, {1, 1}, {1, 3}, {1, 4}, {4, 4}}));
  EXPECT_EQ(dfa.sink, (std::vector<std::uint8_t>{0, 1, 0, 0, 0}));
  EXPECT_EQ(dfa.accepting, (std::vector<std::uint8_t>{0, 0, 0, 0, 1}));
  EXPECT_FALSE(dfa.has_self_loop(0));
  EXPECT_FALSE(dfa.has_self_loop(2));
  EXPECT_FALSE(dfa.has_self_loop(3));
}

TEST(Dfa, EventuallyNestedUntil) {
  const Dfa dfa = build_dfa("F(p1 & (!p2 U p3))", {"p1", "p2", "p3"});
  EXPECT_EQ(dfa.num_states, 3);
  EXPECT_EQ(std::count(dfa.sink.begin(), dfa.sink.end(), 1), 0);
  // From 0: p1 & p3 accepts; p1 & !p2 & !p3 waits for p3 in state 1; from 1, p2 & !p3
  // breaks the until and goes back to 0.
  EXPECT_EQ(rows(dfa), (Table{{0, 1, 0, 0, 0, 2, 0, 2}, {1, 1, 0, 0, 2, 2, 2, 2},
                              {2, 2, 2, 2, 2, 2, 2, 2}}));
}

TEST(Dfa, StrongSemanticsOfTrueAndNext) {
  // `true` needs a letter: the empty word satisfies nothing.
  const Dfa t = build_dfa("true", {});
  EXPECT_EQ(t.num_letters(), 1);
  EXPECT_EQ(rows(t), (Table{{1}, {1}}));
  EXPECT_EQ(t.accepting, (std::vector<std::uint8_t>{0, 1}));
  // X true needs two letters.
  const Dfa xt = build_dfa("X true", {});
  EXPECT_EQ(rows(xt), (Table{{1}, {2}, {2}}));
  // X at the end is false: X a is not satisfied by "a" alone, and X (a | !a) = X true.
  EXPECT_EQ(rows(build_dfa("X (a | !a)", {"a"})), rows(build_dfa("X true", {"a"})));
  const Dfa f = build_dfa("false", {"a"});
  EXPECT_EQ(f.num_states, 1);
  EXPECT_EQ(f.sink, (std::vector<std::uint8_t>{1}));
  EXPECT_EQ(f.accepting, (std::vector<std::uint8_t>{0}));
  // A contradiction is the same automaton as false.
  EXPECT_EQ(rows(build_dfa("a & !a", {"a"})), rows(f));
  EXPECT_EQ(rows(build_dfa("F (a & !a)", {"a"})), rows(f));
}

TEST(Dfa, EquivalentRewritingsGiveTheSameAutomaton) {
  // A minimal DFA is unique up to renaming, and the BFS numbering removes the
  // renaming: equivalent formulas give identical tables.
  const std::vector<std::pair<std::string, std::string>> pairs = {
      {"F a", "true U a"},
      {"a -> F b", "!a | F b"},
      {"!(a & b) U c", "(!a | !b) U c"},
      {"X (a | b)", "X a | X b"},
      {"X (a & b)", "X a & X b"},
      {"F (a | b)", "F a | F b"},
      {"a U (b | c)", "a U b | a U c"},
      {"F F a", "F a"},
      {"a U (a U b)", "a U b"},
      {"!!a U b", "a U b"},
      {"F (a & F b)", "F (a & b) | F (a & X F b)"},
      {"b | a & X (a U b)", "a U b"},
      {"(a -> b) U c", "(!a | b) U c"},
      {"!(a -> b)", "a & !b"},
      {"X F a", "F X a"},
  };
  const std::vector<std::string> ap = {"a", "b", "c"};
  for (const auto& [left, right] : pairs) {
    const Dfa l = build_dfa(left, ap), r = build_dfa(right, ap);
    EXPECT_EQ(l.num_states, r.num_states) << left << " vs " << right;
    EXPECT_EQ(rows(l), rows(r)) << left << " vs " << right;
    EXPECT_EQ(l.accepting, r.accepting) << left << " vs " << right;
    EXPECT_EQ(l.sink, r.sink) << left << " vs " << right;
  }
  // And a non-equivalent pair differs.
  EXPECT_NE(rows(build_dfa("a U b", ap)), rows(build_dfa("b U a", ap)));
}

TEST(Dfa, ExtraAtomsOfApDoNotMatterButKeepTheirBits) {
  // ap order decides the letter bits: bit 0 = b, bit 1 = x (unused), bit 2 = a.
  const Dfa dfa = build_dfa("a U b", {"b", "x", "a"});
  EXPECT_EQ(dfa.num_letters(), 8);
  EXPECT_EQ(dfa.num_states, 3);
  for (std::uint32_t letter = 0; letter < 8; ++letter) {
    const bool b = letter & 1U, a = letter & 4U;
    const int target = dfa.next(0, letter);
    if (b) EXPECT_TRUE(dfa.accepting[target]) << letter;
    else if (a) EXPECT_EQ(target, 0) << letter;
    else EXPECT_TRUE(dfa.sink[target]) << letter;
  }
}

TEST(Dfa, SixteenAtomsAccepted) {
  std::vector<std::string> ap;
  std::string formula;
  for (int k = 0; k < 16; ++k) {
    ap.push_back(std::string("p").append(std::to_string(k)));
    if (k) formula += " | ";
    formula += ap.back();
  }
  const Dfa dfa = build_dfa("F (" + formula + ")", ap);
  EXPECT_EQ(dfa.num_letters(), 65536);
  EXPECT_EQ(dfa.num_states, 2);
  EXPECT_EQ(dfa.next(0, 0), 0);
  EXPECT_EQ(dfa.next(0, 1U << 15), 1);
}

TEST(DfaErrors, BadInput) {
  std::string message = error_of("p1 U p3", {"p1", "p2"});
  EXPECT_NE(message.find("column 6: atom 'p3' has no region"), std::string::npos) << message;
  EXPECT_NE(message.find("p1, p2"), std::string::npos) << message;
  message = error_of("a", {});
  EXPECT_NE(message.find("atom 'a' has no region; the atomic propositions are: (none)"),
            std::string::npos)
      << message;

  std::vector<std::string> seventeen;
  for (int k = 0; k < 17; ++k) seventeen.push_back(std::string("p").append(std::to_string(k)));
  message = error_of("p0", seventeen);
  EXPECT_NE(message.find("too many atomic propositions: 17 (at most 16"), std::string::npos)
      << message;

  message = error_of("a", {"a", "b", "a"});
  EXPECT_NE(message.find("'a' is listed twice"), std::string::npos) << message;
  message = error_of("a", {"a", "X"});
  EXPECT_NE(message.find("invalid atomic proposition name 'X'"), std::string::npos) << message;
  message = error_of("a", {"a", "p-1"});
  EXPECT_NE(message.find("invalid atomic proposition name 'p-1'"), std::string::npos) << message;
  // Parser errors pass through.
  message = error_of("G a", {"a"});
  EXPECT_NE(message.find("not co-safe"), std::string::npos) << message;
  message = error_of("a &", {"a"});
  EXPECT_NE(message.find("column 4"), std::string::npos) << message;
}

TEST(DfaErrors, BuiltTreeNotCoSafe) {
  Formula a;
  a.kind = FormulaKind::atom;
  a.atom = "a";
  Formula next;
  next.kind = FormulaKind::next;
  next.operands = {a};
  Formula negation;
  negation.kind = FormulaKind::negation;
  negation.operands = {next};
  EXPECT_THROW(build_dfa(negation, {"a"}), Error);
  EXPECT_THROW(build_dfa(a, {"b"}), Error);
}

// Evaluates a guard (a propositional Formula) on a letter.
bool holds(const Formula& f, std::uint32_t letter, const std::vector<std::string>& ap) {
  switch (f.kind) {
    case FormulaKind::constant_true: return true;
    case FormulaKind::constant_false: return false;
    case FormulaKind::atom: {
      const auto k = std::find(ap.begin(), ap.end(), f.atom) - ap.begin();
      return (letter >> k) & 1U;
    }
    case FormulaKind::negation: return !holds(f.operands[0], letter, ap);
    case FormulaKind::conjunction:
      return holds(f.operands[0], letter, ap) && holds(f.operands[1], letter, ap);
    case FormulaKind::disjunction:
      return holds(f.operands[0], letter, ap) || holds(f.operands[1], letter, ap);
    default: ADD_FAILURE() << "unexpected operator in a guard"; return false;
  }
}

TEST(DfaPrinting, GuardsDescribeExactlyTheLetterSet) {
  std::mt19937 rng(7);
  for (int n = 0; n <= 5; ++n) {
    std::vector<std::string> ap;
    for (int k = 0; k < n; ++k) ap.push_back("q" + std::to_string(k));
    for (int trial = 0; trial < 200; ++trial) {
      std::vector<std::uint8_t> in_set(std::size_t{1} << n);
      const int density = trial % 5;  // from sparse to full
      for (auto& b : in_set) b = std::uniform_int_distribution<int>(0, 3)(rng) < density;
      const std::string guard = letters_guard(in_set, ap);
      const Formula parsed = parse_formula(guard);
      for (std::uint32_t letter = 0; letter < in_set.size(); ++letter)
        ASSERT_EQ(holds(parsed, letter, ap), in_set[letter] != 0) << guard << " @ " << letter;
    }
  }
  EXPECT_EQ(letters_guard({0, 0, 0, 0}, {"a", "b"}), "false");
  EXPECT_EQ(letters_guard({1, 1, 1, 1}, {"a", "b"}), "true");
  EXPECT_EQ(letters_guard({0, 1, 0, 1}, {"a", "b"}), "a");
  EXPECT_EQ(letters_guard({0, 0, 1, 0}, {"a", "b"}), "!a & b");
  EXPECT_EQ(letter_name(0, {"a", "b"}), "{}");
  EXPECT_EQ(letter_name(3, {"a", "b"}), "{a, b}");
}

// dfa_edges (shared by `mlsr dfa`'s table and dfa_to_dot): one edge per distinct
// successor, sorted, whose guard holds exactly on the letters leading there.
TEST(DfaPrinting, EdgesPartitionTheLettersByTarget) {
  for (const char* formula : {"!p2 U p1", "F (a & X (b U c))", "(a U b) & F c"}) {
    const Dfa dfa = build_dfa(formula, formula_atoms(parse_formula(formula)));
    for (int q = 0; q < dfa.num_states; ++q) {
      const std::vector<DfaEdge> edges = dfa_edges(dfa, q);
      for (size_t e = 1; e < edges.size(); ++e) EXPECT_LT(edges[e - 1].to, edges[e].to);
      for (std::uint32_t letter = 0; letter < static_cast<std::uint32_t>(dfa.num_letters()); ++letter) {
        int matches = 0;
        for (const DfaEdge& e : edges)
          if (holds(parse_formula(e.guard), letter, dfa.ap)) {
            ++matches;
            EXPECT_EQ(e.to, dfa.next(q, letter)) << formula << " q" << q << " " << e.guard;
          }
        EXPECT_EQ(matches, 1) << formula << " q" << q << " letter " << letter;
      }
    }
  }
}

TEST(DfaPrinting, JsonAndDot) {
  const Dfa dfa = build_dfa("!p2 U p1", {"p1", "p2"});
  const nlohmann::json j = dfa_to_json(dfa);
  EXPECT_EQ(j.at("ap"), (std::vector<std::string>{"p1", "p2"}));
  EXPECT_EQ(j.at("num_states"), 3);
  EXPECT_EQ(j.at("initial"), 0);
  EXPECT_EQ(j.at("accepting"), std::vector<int>{1});
  EXPECT_EQ(j.at("sinks"), std::vector<int>{2});
  EXPECT_EQ(j.at("transitions"), (Table{{0, 1, 2, 1}, {1, 1, 1, 1}, {2, 2, 2, 2}}));
  const std::string dot = dfa_to_dot(dfa);
  EXPECT_EQ(dot.rfind("digraph dfa {", 0), 0u);
  EXPECT_NE(dot.find("0 -> 0 [label=\"!p1 & !p2\"]"), std::string::npos) << dot;
  EXPECT_NE(dot.find("0 -> 1 [label=\"p1\"]"), std::string::npos) << dot;
  EXPECT_NE(dot.find("0 -> 2 [label=\"!p1 & p2\"]"), std::string::npos) << dot;
  EXPECT_NE(dot.find("1 [label=\"1\\naccepting\", shape=doublecircle]"), std::string::npos) << dot;
  EXPECT_NE(dot.find("2 [label=\"2\\nsink\", style=dashed]"), std::string::npos) << dot;
}

TEST(DfaCommand, JsonIsTheMinimalDfa) {
  const auto r = test::run_mlsr("dfa 'F(p1 & (!p2 U p3))' --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);  // stdout is one JSON object
  EXPECT_EQ(j.at("ap"), (std::vector<std::string>{"p1", "p2", "p3"}));
  EXPECT_EQ(j.at("num_states"), 3);
  EXPECT_EQ(j.at("initial"), 0);
  EXPECT_EQ(j.at("accepting"), std::vector<int>{2});
  EXPECT_TRUE(j.at("sinks").empty());
  EXPECT_EQ(j.at("transitions"), rows(build_dfa("F(p1 & (!p2 U p3))", {"p1", "p2", "p3"})));
}

TEST(DfaCommand, ApOptionTableAndDot) {
  auto r = test::run_mlsr("dfa '!p2 U p1' --ap 'p2, p1,x' --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("ap"), (std::vector<std::string>{"p2", "p1", "x"}));
  EXPECT_EQ(j.at("transitions").at(0).size(), 8u);

  r = test::run_mlsr("dfa '!p2 U p1'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("states     3 (initial 0, accepting 1, sinks 2)"), std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("-> 2  on  !p1 & p2"), std::string::npos) << r.out;

  r = test::run_mlsr("dfa 'X true' --ap ''");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("ap         (none)"), std::string::npos) << r.out;

  r = test::run_mlsr("dfa 'p1 & X p1' --dot");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.rfind("digraph dfa {", 0), 0u) << r.out;
}

TEST(DfaCommand, BadInputExitsOne) {
  for (const char* args : {"dfa 'G p1'", "dfa 'p1 U p3' --ap p1,p2", "dfa 'p1' --ap p1,p1",
                           "dfa 'p1' --ap 'p1,'", "dfa 'p1' --ap 'p1,,p2'", "dfa '(p1'",
                           "dfa p1 --dot --json", "dfa"}) {
    const auto r = test::run_mlsr(args);
    EXPECT_EQ(r.exit_code, 1) << args << "\n" << r.err;
    EXPECT_FALSE(r.err.empty()) << args;
    EXPECT_TRUE(r.out.empty()) << args << "\n" << r.out;
  }
  const auto r = test::run_mlsr("dfa '!F p1'");
  EXPECT_NE(r.err.find("'!' applies to a temporal formula ('F' at column 2)"), std::string::npos)
      << r.err;
}

}  // namespace
}  // namespace mlsr
