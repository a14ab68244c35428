// Differential test of the DFA construction (SPEC §4) against an independent
// oracle: a direct evaluator of the strong finite semantics, written here on a
// tree type of its own (no use of the library's AST or progression). 2,000
// random formulas (fixed seed; 4 atoms, depth up to 5, every operator) × 200
// random words. Also checks, independently, that every DFA is minimal (Moore
// partition recomputation; Myhill–Nerode distinguishing words on a sample), that
// the accepting state is absorbing and that the sinks are exactly the states
// that cannot reach it.
//
// The bounded operators G[a,b], F[a,b], U[a,b] and X[k] are checked the same
// way (their own semantics in the oracle), and each bounded formula's DFA is
// compared table for table with the DFA of its hand expansion, SPEC §4's ⋀/⋁
// definitions written out with X, &, | (minimal DFAs numbered canonically are
// identical exactly when the languages are equal).
#include <algorithm>
#include <deque>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/logic/decision_depth.hpp"
#include "common/logic/dfa.hpp"

namespace mlsr {
namespace {

constexpr int num_atoms = 4;

enum class Op { truth, falsity, atom, negation, conjunction, disjunction, implication, next,
                until, eventually, bounded_next, bounded_globally, bounded_eventually,
                bounded_until };

struct Tree {
  Op op = Op::truth;
  int atom = 0;
  int lower = 0, upper = 0;  // bounded operators: the window (X[k]: lower = upper = k)
  std::vector<Tree> kids;
};

std::string window(const Tree& t) {
  if (t.op == Op::bounded_next) return "[" + std::to_string(t.lower) + "]";
  return "[" + std::to_string(t.lower) + "," + std::to_string(t.upper) + "]";
}

// Fully parenthesised, so the oracle does not depend on the library's precedence.
std::string print(const Tree& t) {
  // Appends rather than `"(" + s`, which trips a GCC 12 -Wrestrict false positive.
  std::string out;
  auto p = [&out](const Tree& k) {
    out += '(';
    out += print(k);
    out += ')';
  };
  auto infix = [&](const char* op) {
    p(t.kids[0]);
    out += op;
    p(t.kids[1]);
  };
  switch (t.op) {
    case Op::truth: out = "true"; break;
    case Op::falsity: out = "false"; break;
    case Op::atom: out = 'p'; out += std::to_string(t.atom); break;
    case Op::negation: out = '!'; p(t.kids[0]); break;
    case Op::conjunction: infix(" && "); break;
    case Op::disjunction: infix(" || "); break;
    case Op::implication: infix(" -> "); break;
    case Op::next: out = 'X'; p(t.kids[0]); break;
    case Op::until: infix(" U "); break;
    case Op::eventually: out = 'F'; p(t.kids[0]); break;
    case Op::bounded_next: out = "X" + window(t); p(t.kids[0]); break;
    case Op::bounded_globally: out = "G" + window(t); p(t.kids[0]); break;
    case Op::bounded_eventually: out = "F" + window(t); p(t.kids[0]); break;
    case Op::bounded_until: infix((" U" + window(t) + " ").c_str()); break;
  }
  return out;
}

// X^k (φ), written out.
std::string next_power(int k, const std::string& inner) {
  std::string out;
  for (int i = 0; i < k; ++i) out += "X(";
  out += inner;
  out += std::string(static_cast<std::size_t>(k), ')');
  return out;
}

// The hand expansion of SPEC §4, with only X, &&, || and the unbounded operators:
// G[a,b] φ = ⋀_{k=a..b} X^k φ, F[a,b] φ = ⋁_{k=a..b} X^k φ,
// φ U[a,b] ψ = ⋁_{k=a..b} (X^k ψ ∧ ⋀_{j<k} X^j φ), X[k] φ = X^k φ.
std::string print_expanded(const Tree& t) {
  auto sub = [](const Tree& k) { return "(" + print_expanded(k) + ")"; };
  auto big = [](const std::vector<std::string>& terms, const char* op) {
    std::string out;
    for (const std::string& term : terms) out += (out.empty() ? "(" : op) + term;
    return out + ")";
  };
  switch (t.op) {
    case Op::negation: return "!" + sub(t.kids[0]);
    case Op::conjunction: return sub(t.kids[0]) + " && " + sub(t.kids[1]);
    case Op::disjunction: return sub(t.kids[0]) + " || " + sub(t.kids[1]);
    case Op::implication: return sub(t.kids[0]) + " -> " + sub(t.kids[1]);
    case Op::next: return "X" + sub(t.kids[0]);
    case Op::until: return sub(t.kids[0]) + " U " + sub(t.kids[1]);
    case Op::eventually: return "F" + sub(t.kids[0]);
    case Op::bounded_next: return next_power(t.lower, sub(t.kids[0]));
    case Op::bounded_globally:
    case Op::bounded_eventually: {
      std::vector<std::string> terms;
      for (int k = t.lower; k <= t.upper; ++k) terms.push_back(next_power(k, sub(t.kids[0])));
      return big(terms, t.op == Op::bounded_globally ? " && " : " || ");
    }
    case Op::bounded_until: {
      std::vector<std::string> disjuncts;
      for (int k = t.lower; k <= t.upper; ++k) {
        std::vector<std::string> conjuncts{next_power(k, sub(t.kids[1]))};
        for (int j = 0; j < k; ++j) conjuncts.push_back(next_power(j, sub(t.kids[0])));
        disjuncts.push_back(big(conjuncts, " && "));
      }
      return big(disjuncts, " || ");
    }
    default: return print(t);  // constants and atoms
  }
}

// Heavier on atoms than on constants, so that few formulas are trivial.
Tree random_tree(std::mt19937& rng, int depth, bool propositional) {
  auto uniform = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  Tree t;
  const int leaf_choice = uniform(0, 9);
  if (depth == 0 || uniform(0, 5) == 0) {
    t.op = leaf_choice == 0 ? Op::truth : leaf_choice == 1 ? Op::falsity : Op::atom;
    t.atom = uniform(0, num_atoms - 1);
    return t;
  }
  static const Op propositional_ops[] = {Op::negation, Op::conjunction, Op::disjunction,
                                         Op::implication};
  static const Op all_ops[] = {Op::negation, Op::conjunction, Op::disjunction, Op::implication,
                               Op::next,     Op::until,       Op::eventually,  Op::until,
                               Op::next};
  t.op = propositional ? propositional_ops[uniform(0, 3)] : all_ops[uniform(0, 8)];
  switch (t.op) {
    case Op::negation: t.kids = {random_tree(rng, depth - 1, true)}; break;
    case Op::implication:
      t.kids = {random_tree(rng, depth - 1, true), random_tree(rng, depth - 1, propositional)};
      break;
    case Op::next:
    case Op::eventually: t.kids = {random_tree(rng, depth - 1, false)}; break;
    default:
      t.kids = {random_tree(rng, depth - 1, propositional),
                random_tree(rng, depth - 1, propositional)};
  }
  return t;
}

// A random formula with a bounded operator at the root (windows within [0, 4])
// and, below it, more bounded operators mixed with every other operator.
Tree random_bounded_tree(std::mt19937& rng, int depth) {
  auto uniform = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  static const Op bounded_ops[] = {Op::bounded_next, Op::bounded_globally, Op::bounded_eventually,
                                   Op::bounded_until};
  Tree t;
  t.op = bounded_ops[uniform(0, 3)];
  t.lower = uniform(0, 3);
  t.upper = t.op == Op::bounded_next ? t.lower : uniform(t.lower, 4);
  auto operand = [&] {
    return depth > 1 && uniform(0, 3) == 0 ? random_bounded_tree(rng, depth - 1)
                                           : random_tree(rng, depth - 1, false);
  };
  t.kids = {operand()};
  if (t.op == Op::bounded_until) t.kids.push_back(operand());
  if (uniform(0, 3) == 0) {  // under a connective, next to another formula
    Tree parent;
    parent.op = uniform(0, 1) == 0 ? Op::conjunction : Op::disjunction;
    parent.kids = {std::move(t), random_tree(rng, 1, false)};
    return parent;
  }
  return t;
}

std::uint32_t atoms_of(const Tree& t) {
  std::uint32_t mask = t.op == Op::atom ? 1U << t.atom : 0U;
  for (const Tree& k : t.kids) mask |= atoms_of(k);
  return mask;
}

int depth_of(const Tree& t) {
  int d = 0;
  for (const Tree& k : t.kids) d = std::max(d, depth_of(k) + 1);
  return d;
}

using Word = std::vector<std::uint32_t>;

// Strong finite semantics, literally: w, i ⊨ φ is false for i ≥ |w|;
// X needs position i+1 inside the word; U needs a witness j < |w|.
bool holds(const Tree& t, const Word& w, std::size_t i) {
  if (i >= w.size()) return false;
  switch (t.op) {
    case Op::truth: return true;
    case Op::falsity: return false;
    case Op::atom: return (w[i] >> t.atom) & 1U;
    case Op::negation: return !holds(t.kids[0], w, i);  // propositional: decided at i
    case Op::conjunction: return holds(t.kids[0], w, i) && holds(t.kids[1], w, i);
    case Op::disjunction: return holds(t.kids[0], w, i) || holds(t.kids[1], w, i);
    case Op::implication: return !holds(t.kids[0], w, i) || holds(t.kids[1], w, i);
    case Op::next: return i + 1 < w.size() && holds(t.kids[0], w, i + 1);
    case Op::until:
      for (std::size_t j = i; j < w.size(); ++j) {
        if (holds(t.kids[1], w, j)) return true;
        if (!holds(t.kids[0], w, j)) return false;
      }
      return false;
    case Op::eventually:
      for (std::size_t j = i; j < w.size(); ++j)
        if (holds(t.kids[0], w, j)) return true;
      return false;
    // Bounded: step k after i is position i + k (holds() is false past the end).
    case Op::bounded_next: return holds(t.kids[0], w, i + static_cast<std::size_t>(t.lower));
    case Op::bounded_globally:
      for (int k = t.lower; k <= t.upper; ++k)
        if (!holds(t.kids[0], w, i + static_cast<std::size_t>(k))) return false;
      return true;
    case Op::bounded_eventually:
      for (int k = t.lower; k <= t.upper; ++k)
        if (holds(t.kids[0], w, i + static_cast<std::size_t>(k))) return true;
      return false;
    case Op::bounded_until:
      for (int k = 0; k <= t.upper; ++k) {
        const std::size_t j = i + static_cast<std::size_t>(k);
        if (k >= t.lower && holds(t.kids[1], w, j)) return true;
        if (!holds(t.kids[0], w, j)) return false;
      }
      return false;
  }
  return false;
}

int run(const Dfa& dfa, const Word& w) {
  int q = dfa.initial;
  for (std::uint32_t letter : w) q = dfa.next(q, letter);
  return q;
}

// Number of classes of the coarsest partition compatible with acceptance.
int moore_class_count(const Dfa& dfa) {
  std::vector<int> cls(dfa.num_states);
  for (int q = 0; q < dfa.num_states; ++q) cls[q] = dfa.accepting[q];
  int count = 0;
  for (;;) {
    std::map<std::vector<int>, int> ids;
    std::vector<int> next_cls(dfa.num_states);
    for (int q = 0; q < dfa.num_states; ++q) {
      std::vector<int> key{cls[q]};
      for (int letter = 0; letter < dfa.num_letters(); ++letter)
        key.push_back(cls[dfa.next(q, static_cast<std::uint32_t>(letter))]);
      next_cls[q] = ids.try_emplace(key, static_cast<int>(ids.size())).first->second;
    }
    cls = next_cls;
    if (static_cast<int>(ids.size()) == count) return count;
    count = static_cast<int>(ids.size());
  }
}

// Shortest word reaching each state (BFS); empty when unreachable.
std::vector<std::optional<Word>> access_words(const Dfa& dfa) {
  std::vector<std::optional<Word>> words(dfa.num_states);
  words[dfa.initial] = Word{};
  std::deque<int> queue{dfa.initial};
  while (!queue.empty()) {
    const int q = queue.front();
    queue.pop_front();
    for (int letter = 0; letter < dfa.num_letters(); ++letter) {
      const int t = dfa.next(q, static_cast<std::uint32_t>(letter));
      if (!words[t]) {
        Word w = *words[q];
        w.push_back(static_cast<std::uint32_t>(letter));
        words[t] = w;
        queue.push_back(t);
      }
    }
  }
  return words;
}

void check_structure(const Dfa& dfa, const std::string& text) {
  ASSERT_EQ(dfa.initial, 0) << text;
  ASSERT_EQ(static_cast<int>(dfa.transitions.size()), dfa.num_states * dfa.num_letters()) << text;
  // Every state reachable, and no two states equivalent.
  const auto words = access_words(dfa);
  for (int q = 0; q < dfa.num_states; ++q) ASSERT_TRUE(words[q].has_value()) << text << " q" << q;
  ASSERT_EQ(moore_class_count(dfa), dfa.num_states) << text;
  // At most one accepting state, absorbing.
  ASSERT_LE(std::count(dfa.accepting.begin(), dfa.accepting.end(), 1), 1) << text;
  for (int q = 0; q < dfa.num_states; ++q)
    if (dfa.accepting[q]) {
      for (int letter = 0; letter < dfa.num_letters(); ++letter)
        ASSERT_EQ(dfa.next(q, static_cast<std::uint32_t>(letter)), q) << text;
    }
  // Sinks = cannot reach acceptance (forward search from each state).
  for (int q = 0; q < dfa.num_states; ++q) {
    std::vector<char> seen(dfa.num_states, 0);
    std::vector<int> stack{q};
    seen[q] = 1;
    bool reaches = false;
    while (!stack.empty()) {
      const int s = stack.back();
      stack.pop_back();
      reaches = reaches || dfa.accepting[s];
      for (int letter = 0; letter < dfa.num_letters(); ++letter) {
        const int t = dfa.next(s, static_cast<std::uint32_t>(letter));
        if (!seen[t]) {
          seen[t] = 1;
          stack.push_back(t);
        }
      }
    }
    ASSERT_EQ(dfa.sink[q] != 0, !reaches) << text << " q" << q;
  }
}

// Myhill–Nerode through the oracle alone: for every pair of states there is a
// suffix v (|v| ≤ n − 2 in a minimal n-state DFA) with u_p v ⊨ φ ≠ u_q v ⊨ φ.
void check_distinguishable(const Tree& tree, const Dfa& dfa, const std::vector<std::uint32_t>& letters,
                           const std::string& text) {
  const auto access = access_words(dfa);
  std::vector<Word> suffixes{Word{}};
  for (std::size_t begin = 0, length = 1; length + 2 <= static_cast<std::size_t>(dfa.num_states);
       ++length) {
    const std::size_t end = suffixes.size();
    for (std::size_t s = begin; s < end; ++s)
      for (std::uint32_t letter : letters) {
        Word w = suffixes[s];
        w.push_back(letter);
        suffixes.push_back(w);
      }
    begin = end;
  }
  for (int p = 0; p < dfa.num_states; ++p)
    for (int q = p + 1; q < dfa.num_states; ++q) {
      bool distinguished = false;
      for (const Word& v : suffixes) {
        Word up = *access[p], uq = *access[q];
        up.insert(up.end(), v.begin(), v.end());
        uq.insert(uq.end(), v.begin(), v.end());
        if (holds(tree, up, 0) != holds(tree, uq, 0)) {
          distinguished = true;
          break;
        }
      }
      ASSERT_TRUE(distinguished) << text << ": states " << p << " and " << q
                                 << " accept the same suffixes";
    }
}

TEST(DfaDifferential, RandomFormulasAgainstStrongFiniteSemantics) {
  std::mt19937 rng(12345);
  const std::vector<std::string> ap = {"p0", "p1", "p2", "p3"};
  int accepted = 0, rejected = 0, checked_distinguishable = 0, max_states = 0;
  std::vector<int> depth_count(6, 0);
  for (int i = 0; i < 2000; ++i) {
    const Tree tree = random_tree(rng, 1 + i % 5, false);
    ++depth_count[std::min(depth_of(tree), 5)];
    const std::string text = print(tree);
    const Dfa dfa = build_dfa(text, ap);
    max_states = std::max(max_states, dfa.num_states);
    check_structure(dfa, text);
    if (HasFatalFailure()) return;
    for (int k = 0; k < 200; ++k) {
      Word w(static_cast<std::size_t>(std::uniform_int_distribution<int>(0, 12)(rng)));
      for (auto& letter : w) letter = std::uniform_int_distribution<std::uint32_t>(0, 15)(rng);
      const bool expected = holds(tree, w, 0);
      ASSERT_EQ(dfa.accepting[run(dfa, w)] != 0, expected) << text << " on a word of length "
                                                           << w.size();
      (expected ? accepted : rejected) += 1;
    }
    // Minimality through the oracle on the formulas small enough to enumerate.
    std::vector<std::uint32_t> letters;
    const std::uint32_t used = atoms_of(tree);
    for (std::uint32_t letter = 0; letter < 16; ++letter)
      if ((letter & ~used) == 0) letters.push_back(letter);
    if (dfa.num_states <= 6 && letters.size() <= 4) {
      check_distinguishable(tree, dfa, letters, text);
      if (HasFatalFailure()) return;
      ++checked_distinguishable;
    }
  }
  RecordProperty("accepted_words", accepted);
  RecordProperty("rejected_words", rejected);
  RecordProperty("minimality_checked_by_oracle", checked_distinguishable);
  RecordProperty("max_states", max_states);
  // The sample is not degenerate.
  EXPECT_GT(accepted, 50000);
  EXPECT_GT(rejected, 50000);
  EXPECT_GT(checked_distinguishable, 300);
  EXPECT_GE(max_states, 6);
  for (int d = 1; d <= 5; ++d) EXPECT_GT(depth_count[d], 50) << "depth " << d;
}

TEST(DfaDifferential, BoundedOperatorsAgainstHandExpansionAndSemantics) {
  std::mt19937 rng(4242);
  const std::vector<std::string> ap = {"p0", "p1", "p2", "p3"};
  int accepted = 0, rejected = 0, checked_distinguishable = 0, max_states = 0;
  int by_root[4] = {0, 0, 0, 0};
  for (int i = 0; i < 1000; ++i) {
    const Tree tree = random_bounded_tree(rng, 1 + i % 3);
    const Tree& root = tree.op == Op::conjunction || tree.op == Op::disjunction ? tree.kids[0] : tree;
    ++by_root[static_cast<int>(root.op) - static_cast<int>(Op::bounded_next)];
    const std::string text = print(tree);
    const std::string expanded = print_expanded(tree);
    const Dfa dfa = build_dfa(text, ap);
    const Dfa hand = build_dfa(expanded, ap);
    max_states = std::max(max_states, dfa.num_states);
    check_structure(dfa, text);
    if (HasFatalFailure()) return;
    ASSERT_EQ(dfa.num_states, hand.num_states) << text << "\n vs " << expanded;
    ASSERT_EQ(dfa.accepting, hand.accepting) << text;
    ASSERT_EQ(dfa.transitions, hand.transitions) << text << "\n vs " << expanded;
    for (int k = 0; k < 200; ++k) {
      Word w(static_cast<std::size_t>(std::uniform_int_distribution<int>(0, 14)(rng)));
      for (auto& letter : w) letter = std::uniform_int_distribution<std::uint32_t>(0, 15)(rng);
      const bool expected = holds(tree, w, 0);
      ASSERT_EQ(dfa.accepting[run(dfa, w)] != 0, expected) << text << " on a word of length "
                                                           << w.size();
      (expected ? accepted : rejected) += 1;
    }
    std::vector<std::uint32_t> letters;
    const std::uint32_t used = atoms_of(tree);
    for (std::uint32_t letter = 0; letter < 16; ++letter)
      if ((letter & ~used) == 0) letters.push_back(letter);
    if (dfa.num_states <= 7 && letters.size() <= 4) {
      check_distinguishable(tree, dfa, letters, text);
      if (HasFatalFailure()) return;
      ++checked_distinguishable;
    }
  }
  RecordProperty("accepted_words", accepted);
  RecordProperty("rejected_words", rejected);
  RecordProperty("minimality_checked_by_oracle", checked_distinguishable);
  RecordProperty("max_states", max_states);
  EXPECT_GT(accepted, 20000);
  EXPECT_GT(rejected, 20000);
  EXPECT_GT(checked_distinguishable, 100);
  EXPECT_GE(max_states, 8);
  for (int r = 0; r < 4; ++r) EXPECT_GT(by_root[r], 150) << "bounded operator " << r;
}

// decision_depth (common/logic/decision_depth.hpp) against a different computation: the set of
// states a run can be at after k letters while still active, S_0 = active states, S_{k+1} = the
// active successors of S_k; d is the first k with S_k empty (none within num_states + 1 steps:
// a cycle). And its meaning on words: a word of d letters ends decided.
TEST(DfaDifferential, DecisionDepthAgainstActiveSetIteration) {
  std::mt19937 rng(777);
  const std::vector<std::string> ap = {"p0", "p1", "p2", "p3"};
  int bounded = 0, unbounded = 0;
  for (int i = 0; i < 1500; ++i) {
    const Tree tree = i % 2 == 0 ? random_tree(rng, 1 + i % 4, false) : random_bounded_tree(rng, 1 + i % 3);
    const std::string text = print(tree);
    const Dfa dfa = build_dfa(text, ap);
    std::vector<std::uint8_t> now(static_cast<size_t>(dfa.num_states));
    for (int q = 0; q < dfa.num_states; ++q) now[static_cast<size_t>(q)] = dfa.is_active(q);
    std::optional<int> oracle;
    for (int k = 0; k <= dfa.num_states + 1; ++k) {
      if (std::find(now.begin(), now.end(), 1) == now.end()) {
        oracle = k;
        break;
      }
      std::vector<std::uint8_t> next(now.size(), 0);
      for (int q = 0; q < dfa.num_states; ++q)
        if (now[static_cast<size_t>(q)])
          for (int letter = 0; letter < dfa.num_letters(); ++letter) {
            const int to = dfa.next(q, static_cast<std::uint32_t>(letter));
            if (dfa.is_active(to)) next[static_cast<size_t>(to)] = 1;
          }
      now = std::move(next);
    }
    ASSERT_EQ(decision_depth(dfa), oracle) << text;
    if (!oracle) {
      ++unbounded;
      continue;
    }
    ++bounded;
    for (int k = 0; k < 20; ++k) {
      Word w(static_cast<std::size_t>(*oracle));
      for (auto& letter : w) letter = std::uniform_int_distribution<std::uint32_t>(0, 15)(rng);
      ASSERT_FALSE(dfa.is_active(run(dfa, w))) << text << ": undecided after " << *oracle << " letters";
    }
  }
  EXPECT_GT(bounded, 300);
  EXPECT_GT(unbounded, 300);
}

}  // namespace
}  // namespace mlsr
