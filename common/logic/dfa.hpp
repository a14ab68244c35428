// The DFA of an scLTL formula (SPEC §4), built by formula progression and minimised.
//
// Input: formula text (or a parsed Formula) and the atomic propositions AP; letter
// bit k ↔ ap[k], so the alphabet is all 2^|AP| subsets (|AP| ≤ 16). For a problem,
// ap = its region names in order (region k is bit k).
// Output: the minimal complete DFA with initial state 0 and states numbered in BFS
// order over letters 0, 1, 2, … (deterministic). Guarantees: the run of a finite
// word reaches an accepting state iff the word satisfies the formula under the
// strong finite semantics (X at the end is false, U needs its witness in the word);
// there is at most one accepting state, and it is absorbing; `sink` marks exactly
// the states from which no accepting state is reachable (at most one, after
// minimisation). Throws Error (bad_input) for parse errors, non-co-safe formulas,
// atoms not in AP, invalid or duplicate AP names and |AP| > 16.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "common/logic/formula.hpp"

namespace mlsr {

inline constexpr int max_atoms = 16;

struct Dfa {
  std::vector<std::string> ap;          // letter bit k ↔ ap[k]
  std::string formula;                  // canonical text of the formula (to_string)
  int num_states = 0;
  int initial = 0;
  std::vector<int> transitions;         // num_states × num_letters(), row-major
  std::vector<std::uint8_t> accepting;  // per state
  std::vector<std::uint8_t> sink;       // per state: cannot reach acceptance

  int num_letters() const { return 1 << ap.size(); }
  int next(int q, std::uint32_t letter) const {
    return transitions[static_cast<std::size_t>(q) * static_cast<std::size_t>(num_letters()) +
                       letter];
  }
  bool is_active(int q) const { return !accepting[q] && !sink[q]; }
  int num_active() const {
    int count = 0;
    for (int q = 0; q < num_states; ++q) count += is_active(q) ? 1 : 0;
    return count;
  }
  bool has_self_loop(int q) const;  // some letter maps q to q
};

Dfa build_dfa(const std::string& formula, const std::vector<std::string>& ap);
Dfa build_dfa(const Formula& formula, const std::vector<std::string>& ap);

// SPEC §11 names: ap, num_states, initial, accepting, sinks, transitions (+ formula).
nlohmann::json dfa_to_json(const Dfa& dfa);

// The transitions out of q grouped by target: one edge per distinct successor, in
// increasing target order, with its guard (letters_guard over the letters leading there).
struct DfaEdge {
  int to = 0;
  std::string guard;
};
std::vector<DfaEdge> dfa_edges(const Dfa& dfa, int q);

// Graphviz DOT; edges are labelled with Boolean guards over AP (see letters_guard).
std::string dfa_to_dot(const Dfa& dfa);

// "{}" or "{p1, p2}": the atoms that hold in a letter.
std::string letter_name(std::uint32_t letter, const std::vector<std::string>& ap);

// A Boolean formula over AP (in the scLTL syntax: "p1 & !p2 | p3", "true", "false")
// that holds exactly on the letters with in_set[letter] != 0; in_set has 2^|ap| entries.
// A readable cover, not necessarily the smallest.
std::string letters_guard(const std::vector<std::uint8_t>& in_set,
                          const std::vector<std::string>& ap);

}  // namespace mlsr
