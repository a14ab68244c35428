// scLTL formulas (SPEC §4): the syntax tree, the parser and the canonical printer.
//
// Input: formula text. Output: a tree exactly as written (no rewriting: `->`,
// `F` and negations stay where the user put them), or an mlsr::Error (bad_input)
// naming the 1-based column, the offending token and, for a formula that is not
// co-safe, the operator that makes it so. Guarantees: a parsed formula is
// co-safe (see check_co_safe); to_string prints it canonically, and
// parse_formula(to_string(f)) == f for every tree the parser can produce.
//
// Grammar, loosest first: `->` (right-assoc, propositional left side), `|`/`||`,
// `&`/`&&`, `U` and `U[a,b]` (right-assoc), then the prefix operators `!`, `X`,
// `X[k]`, `F`, `F[a,b]`, `G[a,b]`; atoms `[A-Za-z_][A-Za-z0-9_]*` other than the
// reserved words true, false, X, F, U, G, R, W. See docs/formulas.md.
//
// Bounded operators (SPEC §4) stay in the tree as written, with their window
// [lower, upper] (0 ≤ lower ≤ upper ≤ max_bound; steps are transitions). They are
// sugar: the DFA construction expands them, before progression, into the
// equivalent nested forms (X^0 φ = φ, X^(k+1) φ = X X^k φ)
//   X[k] φ       = X^k φ
//   G[a,b] φ     = X^a (φ & X (φ & … X φ))          (b−a+1 copies of φ)
//   F[a,b] φ     = X^a (φ | X (φ | … X φ))
//   φ U[a,b] ψ   = φ & X (φ & … X W)  (a copies of φ), W = ψ | (φ & X (ψ | … X ψ))
//                                                   (b−a+1 copies of ψ in W)
// which equal SPEC §4's ⋀/⋁ definitions under the strong finite semantics
// (X distributes over & and |). expanded_size counts the nodes of that nested
// form written out as a tree; a formula whose expansion exceeds
// max_expanded_size is refused (the DFA of such a formula would not be usable).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mlsr {

// Largest step count in a bound (SPEC §4).
inline constexpr int max_bound = 10000;
// Largest expanded_size accepted: G[0,10000] p (30,001 nodes) and
// G[0,10000] (p U q) (50,003) pass, G[0,100] F[0,1000] p (303,301) does not.
inline constexpr std::int64_t max_expanded_size = 100000;

enum class FormulaKind {
  constant_true,
  constant_false,
  atom,
  negation,     // !φ (φ propositional)
  conjunction,  // φ & ψ
  disjunction,  // φ | ψ
  implication,  // φ -> ψ (φ propositional)
  next,         // X φ
  until,        // φ U ψ
  eventually,   // F φ (= true U φ)
  bounded_next,        // X[k] φ (lower = upper = k)
  bounded_globally,    // G[a,b] φ
  bounded_eventually,  // F[a,b] φ
  bounded_until,       // φ U[a,b] ψ
};

struct Formula {
  FormulaKind kind = FormulaKind::constant_true;
  std::string atom;               // the name, when kind == atom
  std::vector<Formula> operands;  // 1 for !, X, F, X[k], F[a,b], G[a,b]; 2 for the binary operators
  int lower = 0;                  // window [lower, upper] of a bounded operator; 0 otherwise
  int upper = 0;
  int position = -1;              // 0-based offset of the token in the source; -1 if built in code
};

// True for X[k], G[a,b], F[a,b] and U[a,b].
bool is_bounded(FormulaKind kind);

// Structural equality (bounds included); positions are ignored.
bool operator==(const Formula& a, const Formula& b);

// Parses, checks co-safety (check_co_safe) and the expansion size
// (check_expansion_size). Throws Error (bad_input) with column and token.
Formula parse_formula(const std::string& text);

// Canonical text: single spellings (`&`, `|`), single spaces around binary
// operators, `!` attached, `X `/`F ` followed by a space, minimal parentheses
// except around a U that is an operand of & or | (`a & (b U c)`, for readability).
std::string to_string(const Formula& formula);

// True when the formula has no temporal operator (X, U, F, or a bounded one).
bool is_propositional(const Formula& formula);

// Throws Error (bad_input) when `!` or the left side of `->` has a temporal
// operator below it, naming both positions. `text` is only used for the message.
void check_co_safe(const Formula& formula, const std::string& text);

// Number of nodes of the formula with every bounded operator expanded as above
// (atoms, constants and operators each count 1). Saturates: once a subformula
// exceeds max_expanded_size, the value returned is only known to exceed it.
std::int64_t expanded_size(const Formula& formula);

// Throws Error (bad_input) when expanded_size(formula) > max_expanded_size,
// naming the column of the innermost operator whose expansion crosses the limit.
void check_expansion_size(const Formula& formula, const std::string& text);

// Atom names occurring in the formula, sorted, unique.
std::vector<std::string> formula_atoms(const Formula& formula);

// True for a valid atom name: identifier syntax and not a reserved word.
bool is_atom_name(const std::string& name);

}  // namespace mlsr
