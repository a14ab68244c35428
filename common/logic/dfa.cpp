#include "common/logic/dfa.hpp"

#include <algorithm>
#include <deque>
#include <map>
#include <sstream>
#include <tuple>
#include <unordered_map>

#include <nlohmann/json.hpp>

#include "common/core/error.hpp"

namespace mlsr {
namespace {

// ---------------------------------------------------------------------------
// Formulas in positive normal form, hash-consed so that equal subformulas
// share one id. Leaves are the nodes a DFA state is built from: `true`,
// literals, X φ and φ U ψ (F φ = true U φ). The propositional constant `true`
// still needs a letter under the strong semantics (X true is false on a word of
// length 1), so it is a leaf, unlike ⊤ ("satisfied"), the DNF with one empty clause.
enum class NodeKind { truth, falsity, literal, negated_literal, conjunction, disjunction, next, until };

struct Node {
  NodeKind kind;
  int first = -1;   // atom index (literals) or the first operand
  int second = -1;  // second operand
};

// A DFA state: a positive Boolean combination of leaves in DNF. Clauses are
// sorted leaf ids; the clause set is sorted, duplicate- and absorption-free.
// ⊥ = no clause, ⊤ = one empty clause. This normal form is canonical up to
// propositional equivalence only partly; minimisation does the rest.
using Clause = std::vector<int>;
using Dnf = std::vector<Clause>;

const Dnf bottom{};
const Dnf top{Clause{}};

class Progression {
 public:
  // Literal j is atom_names[j] (sorted), i.e. bit j of a reduced letter.
  Progression(const Formula& formula, const std::vector<std::string>& atom_names)
      : atom_names_(atom_names) {
    literal_id_.assign(atom_names.size(), -1);
    negated_id_.assign(atom_names.size(), -1);
    root_ = convert(formula, false);
    truth_id_ = find_node(NodeKind::truth);
  }

  Dnf initial() { return dnf_of(root_); }

  // The residual obligation after reading one letter (over the formula's atoms).
  Dnf progress(const Dnf& state, std::uint32_t letter) {
    Dnf result = bottom;
    for (const Clause& clause : state) {
      Dnf conjunction = top;
      for (int leaf : clause) {
        conjunction = conjoin(conjunction, progress_leaf(leaf, letter));
        if (conjunction.empty()) break;
      }
      result.insert(result.end(), conjunction.begin(), conjunction.end());
    }
    return normalise(std::move(result));
  }

 private:
  int intern(NodeKind kind, int first = -1, int second = -1) {
    const auto key = std::make_tuple(static_cast<int>(kind), first, second);
    auto [it, inserted] = ids_.try_emplace(key, static_cast<int>(nodes_.size()));
    if (inserted) nodes_.push_back({kind, first, second});
    return it->second;
  }

  int atom_index(const std::string& name) const {
    const auto it = std::lower_bound(atom_names_.begin(), atom_names_.end(), name);
    ensure(it != atom_names_.end() && *it == name, "atom '" + name + "' not indexed");
    return static_cast<int>(it - atom_names_.begin());
  }

  // Negation pushed to the atoms; check_co_safe has guaranteed it can be.
  int convert(const Formula& f, bool negated) {
    switch (f.kind) {
      case FormulaKind::constant_true: return intern(negated ? NodeKind::falsity : NodeKind::truth);
      case FormulaKind::constant_false: return intern(negated ? NodeKind::truth : NodeKind::falsity);
      case FormulaKind::atom: {
        const int j = atom_index(f.atom);
        const int id = intern(negated ? NodeKind::negated_literal : NodeKind::literal, j);
        (negated ? negated_id_ : literal_id_)[j] = id;
        return id;
      }
      case FormulaKind::negation: return convert(f.operands.at(0), !negated);
      case FormulaKind::conjunction:
      case FormulaKind::disjunction: {
        const bool is_and = (f.kind == FormulaKind::conjunction) != negated;
        const int a = convert(f.operands.at(0), negated);
        const int b = convert(f.operands.at(1), negated);
        return intern(is_and ? NodeKind::conjunction : NodeKind::disjunction, std::min(a, b),
                      std::max(a, b));
      }
      case FormulaKind::implication: {  // a -> b = !a | b; !(a -> b) = a & !b
        const int a = convert(f.operands.at(0), !negated);
        const int b = convert(f.operands.at(1), negated);
        return intern(negated ? NodeKind::conjunction : NodeKind::disjunction, std::min(a, b),
                      std::max(a, b));
      }
      case FormulaKind::next:
        ensure(!negated, "negated X reached DFA construction");
        return intern(NodeKind::next, convert(f.operands.at(0), false));
      case FormulaKind::until:
        ensure(!negated, "negated U reached DFA construction");
        return intern(NodeKind::until, convert(f.operands.at(0), false),
                      convert(f.operands.at(1), false));
      case FormulaKind::eventually:
        ensure(!negated, "negated F reached DFA construction");
        return intern(NodeKind::until, intern(NodeKind::truth), convert(f.operands.at(0), false));
      case FormulaKind::bounded_next:
      case FormulaKind::bounded_globally:
      case FormulaKind::bounded_eventually:
      case FormulaKind::bounded_until:
        ensure(!negated, "negated bounded operator reached DFA construction");
        return expand_bounded(f);
    }
    ensure(false, "unknown formula kind");
    return -1;
  }

  int conjoin_nodes(int a, int b) {
    return intern(NodeKind::conjunction, std::min(a, b), std::max(a, b));
  }
  int disjoin_nodes(int a, int b) {
    return intern(NodeKind::disjunction, std::min(a, b), std::max(a, b));
  }
  int next_power(int id, int k) {
    for (int i = 0; i < k; ++i) id = intern(NodeKind::next, id);
    return id;
  }

  // The nested expansion of formula.hpp, built from the innermost step outwards
  // (a loop, not a recursion, for windows up to max_bound). The operand is
  // converted once and its node shared by every step, so the nodes added are
  // linear in the window whatever the operand.
  int expand_bounded(const Formula& f) {
    const int a = f.lower, b = f.upper;
    ensure(0 <= a && a <= b && b <= max_bound, "bounded operator with an invalid window");
    const int phi = convert(f.operands.at(0), false);
    switch (f.kind) {
      case FormulaKind::bounded_next: return next_power(phi, a);
      case FormulaKind::bounded_globally:
      case FormulaKind::bounded_eventually: {
        const bool globally = f.kind == FormulaKind::bounded_globally;
        int chain = phi;  // steps k..b, for k = b, b−1, …, a
        for (int k = b; k > a; --k) {
          const int later = intern(NodeKind::next, chain);
          chain = globally ? conjoin_nodes(phi, later) : disjoin_nodes(phi, later);
        }
        return next_power(chain, a);
      }
      case FormulaKind::bounded_until: {
        const int psi = convert(f.operands.at(1), false);
        int window = psi;  // W = ψ | (φ & X (ψ | … X ψ)), b−a+1 copies of ψ
        for (int k = b; k > a; --k)
          window = disjoin_nodes(psi, conjoin_nodes(phi, intern(NodeKind::next, window)));
        int result = window;  // φ & X (φ & … X W), a copies of φ
        for (int k = 0; k < a; ++k) result = conjoin_nodes(phi, intern(NodeKind::next, result));
        return result;
      }
      default: ensure(false, "expand_bounded on an unbounded operator");
    }
    return -1;
  }

  Dnf dnf_of(int id) {
    const Node node = nodes_[id];
    switch (node.kind) {
      case NodeKind::falsity: return bottom;
      case NodeKind::conjunction: return conjoin(dnf_of(node.first), dnf_of(node.second));
      case NodeKind::disjunction: return disjoin(dnf_of(node.first), dnf_of(node.second));
      default: return normalise(Dnf{Clause{id}});
    }
  }

  // Progression of any node by a letter (SPEC §4: derivatives).
  Dnf progress_node(int id, std::uint32_t letter) {
    const Node node = nodes_[id];
    switch (node.kind) {
      case NodeKind::falsity: return bottom;
      case NodeKind::conjunction:
        return conjoin(progress_node(node.first, letter), progress_node(node.second, letter));
      case NodeKind::disjunction:
        return disjoin(progress_node(node.first, letter), progress_node(node.second, letter));
      default: return progress_leaf(id, letter);
    }
  }

  const Dnf& progress_leaf(int id, std::uint32_t letter) {
    const std::uint64_t key = (static_cast<std::uint64_t>(id) << 32) | letter;
    if (const auto it = leaf_memo_.find(key); it != leaf_memo_.end()) return it->second;
    const Node node = nodes_[id];
    Dnf result;
    switch (node.kind) {
      case NodeKind::truth: result = top; break;
      case NodeKind::literal: result = ((letter >> node.first) & 1U) ? top : bottom; break;
      case NodeKind::negated_literal: result = ((letter >> node.first) & 1U) ? bottom : top; break;
      case NodeKind::next: result = dnf_of(node.first); break;
      case NodeKind::until:  // ψ' ∨ (φ' ∧ φ U ψ)
        result = disjoin(progress_node(node.second, letter),
                         conjoin(progress_node(node.first, letter), normalise(Dnf{Clause{id}})));
        break;
      default: ensure(false, "progress_leaf on a non-leaf");
    }
    return leaf_memo_.emplace(key, std::move(result)).first->second;
  }

  Dnf disjoin(Dnf a, const Dnf& b) {
    a.insert(a.end(), b.begin(), b.end());
    return normalise(std::move(a));
  }

  Dnf conjoin(const Dnf& a, const Dnf& b) {
    Dnf result;
    result.reserve(a.size() * b.size());
    for (const Clause& x : a)
      for (const Clause& y : b) {
        Clause c;
        c.reserve(x.size() + y.size());
        std::set_union(x.begin(), x.end(), y.begin(), y.end(), std::back_inserter(c));
        result.push_back(std::move(c));
      }
    return normalise(std::move(result));
  }

  // Canonical DNF: `true` dropped next to another leaf (every leaf needs a
  // letter anyway), contradictory clauses dropped, duplicates and absorbed
  // (superset) clauses removed, clauses ordered by (size, lexicographic).
  Dnf normalise(Dnf dnf) const {
    const int truth_id = truth_id_;
    Dnf cleaned;
    cleaned.reserve(dnf.size());
    for (Clause& clause : dnf) {
      std::sort(clause.begin(), clause.end());
      clause.erase(std::unique(clause.begin(), clause.end()), clause.end());
      if (truth_id >= 0 && clause.size() > 1) std::erase(clause, truth_id);
      if (!contradictory(clause)) cleaned.push_back(std::move(clause));
    }
    std::sort(cleaned.begin(), cleaned.end(), [](const Clause& x, const Clause& y) {
      return x.size() != y.size() ? x.size() < y.size() : x < y;
    });
    cleaned.erase(std::unique(cleaned.begin(), cleaned.end()), cleaned.end());
    Dnf kept;
    for (Clause& clause : cleaned) {
      const bool absorbed = std::any_of(kept.begin(), kept.end(), [&](const Clause& k) {
        return std::includes(clause.begin(), clause.end(), k.begin(), k.end());
      });
      if (!absorbed) kept.push_back(std::move(clause));
    }
    return kept;
  }

  bool contradictory(const Clause& clause) const {
    for (int leaf : clause) {
      const Node& node = nodes_[leaf];
      if (node.kind == NodeKind::literal && negated_id_[node.first] >= 0 &&
          std::binary_search(clause.begin(), clause.end(), negated_id_[node.first]))
        return true;
    }
    return false;
  }

  int find_node(NodeKind kind) const {
    const auto it = ids_.find(std::make_tuple(static_cast<int>(kind), -1, -1));
    return it == ids_.end() ? -1 : it->second;
  }

  const std::vector<std::string>& atom_names_;
  std::vector<Node> nodes_;
  std::map<std::tuple<int, int, int>, int> ids_;
  std::vector<int> literal_id_, negated_id_;
  std::unordered_map<std::uint64_t, Dnf> leaf_memo_;
  int root_ = -1;
  int truth_id_ = -1;
};

// Above this many progression states the formula is refused (it would not be
// usable by the dynamic programming anyway).
constexpr std::size_t max_progression_states = 200000;

void check_ap(const std::vector<std::string>& ap) {
  if (static_cast<int>(ap.size()) > max_atoms)
    throw Error("too many atomic propositions: " + std::to_string(ap.size()) + " (at most " +
                std::to_string(max_atoms) + "; the alphabet is all 2^|AP| subsets)");
  std::vector<std::string> sorted = ap;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t k = 0; k < ap.size(); ++k) {
    if (!is_atom_name(ap[k]))
      throw Error("invalid atomic proposition name '" + ap[k] +
                  "': expected [A-Za-z_][A-Za-z0-9_]* other than true, false, X, F, U, G, R, W");
    if (k > 0 && sorted[k] == sorted[k - 1])
      throw Error("atomic proposition '" + sorted[k] + "' is listed twice");
  }
}

std::string join(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s.empty() ? "(none)" : s;
}

const Formula* find_atom(const Formula& f, const std::string& name) {
  if (f.kind == FormulaKind::atom && f.atom == name) return &f;
  for (const Formula& operand : f.operands)
    if (const Formula* hit = find_atom(operand, name)) return hit;
  return nullptr;
}

// Coarsest partition compatible with acceptance, by Hopcroft's algorithm
// (O(letters · n log n)). Moore's round-by-round refinement needs one round per
// step of the longest chain of states, i.e. O(n²) for the windows of the bounded
// operators (G[0,10000] p has a chain of 10,003 states).
std::vector<int> coarsest_partition(const std::vector<std::uint8_t>& accepting,
                                    const std::vector<int>& table, int letters, int& num_classes) {
  const int n = static_cast<int>(accepting.size());
  const auto index = [n](int letter, int state) {
    return static_cast<std::size_t>(letter) * static_cast<std::size_t>(n) +
           static_cast<std::size_t>(state);
  };
  // Inverse transitions, by (letter, target): the sources, in compressed rows.
  std::vector<int> inverse_offset(static_cast<std::size_t>(letters) * n + 1, 0);
  std::vector<int> inverse(static_cast<std::size_t>(letters) * n);
  for (int s = 0; s < n; ++s)
    for (int r = 0; r < letters; ++r)
      ++inverse_offset[index(r, table[static_cast<std::size_t>(s) * letters + r]) + 1];
  for (std::size_t k = 1; k < inverse_offset.size(); ++k) inverse_offset[k] += inverse_offset[k - 1];
  {
    std::vector<int> fill(inverse_offset.begin(), inverse_offset.end() - 1);
    for (int s = 0; s < n; ++s)
      for (int r = 0; r < letters; ++r)
        inverse[fill[index(r, table[static_cast<std::size_t>(s) * letters + r])]++] = s;
  }
  // Refinable partition: each block is a range [begin, end) of `elements`; the
  // marked states of a block are kept at the front of its range.
  std::vector<int> elements(n), location(n), block_of(n);
  std::vector<int> begin, end, marked;
  std::vector<std::uint8_t> waiting;
  int next = 0;
  for (int pass = 0; pass < 2; ++pass) {  // non-accepting, then accepting
    const int first = next;
    for (int s = 0; s < n; ++s)
      if ((accepting[s] != 0) == (pass == 1)) {
        location[s] = next;
        elements[next++] = s;
        block_of[s] = static_cast<int>(begin.size());
      }
    if (next > first) {
      begin.push_back(first);
      end.push_back(next);
      marked.push_back(0);
      waiting.push_back(1);
    }
  }
  std::vector<int> work;
  for (int b = 0; b < static_cast<int>(begin.size()); ++b) work.push_back(b);
  std::vector<int> splitter, touched;
  while (!work.empty()) {
    const int a = work.back();
    work.pop_back();
    waiting[a] = 0;
    splitter.assign(elements.begin() + begin[a], elements.begin() + end[a]);
    for (int r = 0; r < letters; ++r) {
      touched.clear();
      for (int t : splitter)
        for (int k = inverse_offset[index(r, t)]; k < inverse_offset[index(r, t) + 1]; ++k) {
          const int s = inverse[k];
          const int b = block_of[s];
          const int front = begin[b] + marked[b];
          if (location[s] < front) continue;  // already marked
          const int other = elements[front];
          std::swap(elements[location[s]], elements[front]);
          location[other] = location[s];
          location[s] = front;
          if (marked[b]++ == 0) touched.push_back(b);
        }
      for (int b : touched) {
        const int count = marked[b];
        marked[b] = 0;
        if (count == end[b] - begin[b]) continue;  // the whole block: no split
        const int c = static_cast<int>(begin.size());  // the marked part becomes block c
        begin.push_back(begin[b]);
        end.push_back(begin[b] + count);
        marked.push_back(0);
        waiting.push_back(0);
        begin[b] += count;
        for (int i = begin[c]; i < end[c]; ++i) block_of[elements[i]] = c;
        // A waiting block is replaced by both halves; otherwise the smaller half suffices.
        const int add = waiting[b] || end[c] - begin[c] <= end[b] - begin[b] ? c : b;
        if (!waiting[add]) {
          waiting[add] = 1;
          work.push_back(add);
        }
      }
    }
  }
  num_classes = static_cast<int>(begin.size());
  return block_of;
}

// One guard cube: the atoms in `care` must have the values in `value`.
struct Cube {
  std::uint32_t care = 0, value = 0;
};

// Covers `on` (⊆ allowed) with cubes over the low `vars` variables: cubes that
// do not mention the top variable first, then the rest split on it.
void cover(const std::vector<std::uint8_t>& on, const std::vector<std::uint8_t>& allowed, int vars,
           Cube prefix, std::vector<Cube>& out) {
  if (std::none_of(on.begin(), on.end(), [](std::uint8_t b) { return b != 0; })) return;
  if (std::all_of(allowed.begin(), allowed.end(), [](std::uint8_t b) { return b != 0; })) {
    out.push_back(prefix);
    return;
  }
  const std::size_t half = std::size_t{1} << (vars - 1);
  const std::uint32_t bit = 1U << (vars - 1);
  std::vector<std::uint8_t> both(half), common(half), on0(half), on1(half), allowed0(half),
      allowed1(half);
  for (std::size_t i = 0; i < half; ++i) {
    allowed0[i] = allowed[i];
    allowed1[i] = allowed[i + half];
    both[i] = allowed0[i] && allowed1[i];
    common[i] = both[i] && (on[i] || on[i + half]);
    on0[i] = on[i] && !common[i];
    on1[i] = on[i + half] && !common[i];
  }
  cover(common, both, vars - 1, prefix, out);
  cover(on0, allowed0, vars - 1, {prefix.care | bit, prefix.value}, out);
  cover(on1, allowed1, vars - 1, {prefix.care | bit, prefix.value | bit}, out);
}

}  // namespace

bool Dfa::has_self_loop(int q) const {
  for (int letter = 0; letter < num_letters(); ++letter)
    if (next(q, static_cast<std::uint32_t>(letter)) == q) return true;
  return false;
}

Dfa build_dfa(const std::string& formula, const std::vector<std::string>& ap) {
  const Formula parsed = parse_formula(formula);
  const std::vector<std::string> atoms = formula_atoms(parsed);
  for (const std::string& atom : atoms)
    if (std::find(ap.begin(), ap.end(), atom) == ap.end()) {
      const Formula* where = find_atom(parsed, atom);
      throw Error("scLTL formula \"" + formula + "\", column " +
                  std::to_string(where->position + 1) + ": atom '" + atom +
                  "' has no region; the atomic propositions are: " + join(ap));
    }
  return build_dfa(parsed, ap);
}

namespace {

// Sinks: the states that cannot reach acceptance (backward reachability).
void mark_sinks(Dfa& dfa) {
  const int letters = dfa.num_letters();
  std::vector<std::vector<int>> predecessors(dfa.num_states);
  for (int q = 0; q < dfa.num_states; ++q)
    for (int letter = 0; letter < letters; ++letter) {
      const int t = dfa.next(q, static_cast<std::uint32_t>(letter));
      if (predecessors[t].empty() || predecessors[t].back() != q) predecessors[t].push_back(q);
    }
  std::vector<std::uint8_t> reaches(dfa.num_states, 0);
  std::vector<int> stack;
  for (int q = 0; q < dfa.num_states; ++q)
    if (dfa.accepting[q]) {
      reaches[q] = 1;
      stack.push_back(q);
    }
  while (!stack.empty()) {
    const int q = stack.back();
    stack.pop_back();
    for (int p : predecessors[q])
      if (!reaches[p]) {
        reaches[p] = 1;
        stack.push_back(p);
      }
  }
  dfa.sink.resize(dfa.num_states);
  for (int q = 0; q < dfa.num_states; ++q) dfa.sink[q] = !reaches[q];
}

}  // namespace

Dfa build_dfa(const Formula& formula, const std::vector<std::string>& ap) {
  check_ap(ap);
  check_co_safe(formula, to_string(formula));
  check_expansion_size(formula, to_string(formula));
  // Progression runs over the formula's own atoms only ("reduced letters");
  // atoms of AP that the formula does not mention cannot change a transition.
  const std::vector<std::string> atoms = formula_atoms(formula);
  std::vector<int> atom_in_ap(atoms.size());
  for (std::size_t j = 0; j < atoms.size(); ++j) {
    const auto it = std::find(ap.begin(), ap.end(), atoms[j]);
    if (it == ap.end())
      throw Error("scLTL formula \"" + to_string(formula) + "\": atom '" + atoms[j] +
                  "' has no region; the atomic propositions are: " + join(ap));
    atom_in_ap[j] = static_cast<int>(it - ap.begin());
  }
  const int reduced_letters = 1 << atoms.size();

  Progression progression(formula, atoms);
  std::map<Dnf, int> state_id;
  std::vector<const Dnf*> states;
  std::vector<int> table;  // progression states × reduced letters
  auto lookup = [&](Dnf dnf) {
    auto [it, inserted] = state_id.try_emplace(std::move(dnf), static_cast<int>(states.size()));
    if (inserted) {
      if (states.size() >= max_progression_states)
        throw Error("scLTL formula \"" + to_string(formula) + "\": more than " +
                    std::to_string(max_progression_states) +
                    " progression states; simplify the formula");
      states.push_back(&it->first);
    }
    return it->second;
  };
  lookup(progression.initial());
  for (std::size_t s = 0; s < states.size(); ++s)
    for (int r = 0; r < reduced_letters; ++r) {
      const Dnf successor = progression.progress(*states[s], static_cast<std::uint32_t>(r));
      table.push_back(lookup(successor));
    }
  std::vector<std::uint8_t> accepting(states.size());
  for (std::size_t s = 0; s < states.size(); ++s) accepting[s] = (*states[s] == top);

  int num_classes = 0;
  const std::vector<int> cls = coarsest_partition(accepting, table, reduced_letters, num_classes);

  // Renumber the quotient in BFS order from the initial class over full letters.
  Dfa dfa;
  dfa.ap = ap;
  dfa.formula = to_string(formula);
  const int letters = dfa.num_letters();
  std::vector<std::uint32_t> reduce(static_cast<std::size_t>(letters));
  for (int letter = 0; letter < letters; ++letter) {
    std::uint32_t r = 0;
    for (std::size_t j = 0; j < atom_in_ap.size(); ++j)
      r |= ((static_cast<std::uint32_t>(letter) >> atom_in_ap[j]) & 1U) << j;
    reduce[static_cast<std::size_t>(letter)] = r;
  }
  std::vector<int> representative(static_cast<std::size_t>(num_classes), -1);
  for (std::size_t s = 0; s < states.size(); ++s)
    if (representative[cls[s]] < 0) representative[cls[s]] = static_cast<int>(s);
  std::vector<int> number(static_cast<std::size_t>(num_classes), -1);
  std::vector<int> order;  // classes by new number
  std::deque<int> queue{cls[0]};
  number[cls[0]] = 0;
  order.push_back(cls[0]);
  while (!queue.empty()) {
    const int c = queue.front();
    queue.pop_front();
    for (int letter = 0; letter < letters; ++letter) {
      const int target =
          cls[table[static_cast<std::size_t>(representative[c]) * reduced_letters + reduce[letter]]];
      if (number[target] < 0) {
        number[target] = static_cast<int>(order.size());
        order.push_back(target);
        queue.push_back(target);
      }
    }
  }
  dfa.num_states = static_cast<int>(order.size());
  dfa.initial = 0;
  dfa.transitions.resize(static_cast<std::size_t>(dfa.num_states) * letters);
  dfa.accepting.resize(dfa.num_states);
  for (int q = 0; q < dfa.num_states; ++q) {
    const int rep = representative[order[q]];
    dfa.accepting[q] = accepting[rep];
    for (int letter = 0; letter < letters; ++letter)
      dfa.transitions[static_cast<std::size_t>(q) * letters + letter] =
          number[cls[table[static_cast<std::size_t>(rep) * reduced_letters + reduce[letter]]]];
  }

  mark_sinks(dfa);
  return dfa;
}

nlohmann::json dfa_to_json(const Dfa& dfa) {
  nlohmann::json j;
  j["formula"] = dfa.formula;
  j["ap"] = dfa.ap;
  j["num_states"] = dfa.num_states;
  j["initial"] = dfa.initial;
  std::vector<int> accepting, sinks;
  for (int q = 0; q < dfa.num_states; ++q) {
    if (dfa.accepting[q]) accepting.push_back(q);
    if (dfa.sink[q]) sinks.push_back(q);
  }
  j["accepting"] = accepting;
  j["sinks"] = sinks;
  nlohmann::json rows = nlohmann::json::array();
  const int letters = dfa.num_letters();
  for (int q = 0; q < dfa.num_states; ++q)
    rows.push_back(std::vector<int>(
        dfa.transitions.begin() + static_cast<std::ptrdiff_t>(q) * letters,
        dfa.transitions.begin() + static_cast<std::ptrdiff_t>(q + 1) * letters));
  j["transitions"] = std::move(rows);
  return j;
}

std::string letter_name(std::uint32_t letter, const std::vector<std::string>& ap) {
  std::string s = "{";
  bool first = true;
  for (std::size_t k = 0; k < ap.size(); ++k)
    if ((letter >> k) & 1U) {
      s += (first ? "" : ", ") + ap[k];
      first = false;
    }
  return s + "}";
}

std::string letters_guard(const std::vector<std::uint8_t>& in_set,
                          const std::vector<std::string>& ap) {
  ensure(in_set.size() == (std::size_t{1} << ap.size()), "letters_guard: table size");
  std::vector<Cube> cubes;
  cover(in_set, in_set, static_cast<int>(ap.size()), Cube{}, cubes);
  if (cubes.empty()) return "false";
  std::string s;
  for (const Cube& cube : cubes) {
    std::string term;
    for (std::size_t k = 0; k < ap.size(); ++k)
      if ((cube.care >> k) & 1U)
        term += (term.empty() ? "" : " & ") + std::string((cube.value >> k) & 1U ? "" : "!") + ap[k];
    if (term.empty()) return "true";
    s += (s.empty() ? "" : " | ") + term;
  }
  return s;
}

std::vector<DfaEdge> dfa_edges(const Dfa& dfa, int q) {
  const int letters = dfa.num_letters();
  std::vector<int> targets;
  for (int letter = 0; letter < letters; ++letter) {
    const int t = dfa.next(q, static_cast<std::uint32_t>(letter));
    if (std::find(targets.begin(), targets.end(), t) == targets.end()) targets.push_back(t);
  }
  std::sort(targets.begin(), targets.end());
  std::vector<DfaEdge> edges;
  for (const int t : targets) {
    std::vector<std::uint8_t> in_set(static_cast<std::size_t>(letters));
    for (int letter = 0; letter < letters; ++letter) in_set[letter] = dfa.next(q, static_cast<std::uint32_t>(letter)) == t;
    edges.push_back({t, letters_guard(in_set, dfa.ap)});
  }
  return edges;
}

std::string dfa_to_dot(const Dfa& dfa) {
  std::ostringstream out;
  out << "digraph dfa {\n"
      << "  label=\"" << dfa.formula << "\";\n"
      << "  labelloc=t;\n"
      << "  rankdir=LR;\n"
      << "  node [shape=circle];\n"
      << "  start [shape=point, label=\"\"];\n"
      << "  start -> " << dfa.initial << ";\n";
  for (int q = 0; q < dfa.num_states; ++q) {
    out << "  " << q << " [label=\"" << q;
    if (dfa.accepting[q]) out << "\\naccepting\", shape=doublecircle";
    else if (dfa.sink[q]) out << "\\nsink\", style=dashed";
    else out << "\"";
    out << "];\n";
  }
  for (int q = 0; q < dfa.num_states; ++q)
    for (const DfaEdge& e : dfa_edges(dfa, q))
      out << "  " << q << " -> " << e.to << " [label=\"" << e.guard << "\"];\n";
  out << "}\n";
  return out.str();
}

}  // namespace mlsr
