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
// `&`/`&&`, `U` (right-assoc), then the prefix operators `!`, `X`, `F`; atoms
// `[A-Za-z_][A-Za-z0-9_]*` other than the reserved words true, false, X, F, U,
// G, R, W. See docs/formulas.md.
#pragma once

#include <string>
#include <vector>

namespace mlsr {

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
};

struct Formula {
  FormulaKind kind = FormulaKind::constant_true;
  std::string atom;               // the name, when kind == atom
  std::vector<Formula> operands;  // 1 for !, X, F; 2 for the binary operators
  int position = -1;              // 0-based offset of the token in the source; -1 if built in code
};

// Structural equality; positions are ignored.
bool operator==(const Formula& a, const Formula& b);

// Parses and checks co-safety. Throws Error (bad_input) with column and token.
Formula parse_formula(const std::string& text);

// Canonical text: single spellings (`&`, `|`), single spaces around binary
// operators, `!` attached, `X `/`F ` followed by a space, minimal parentheses
// except around a U that is an operand of & or | (`a & (b U c)`, for readability).
std::string to_string(const Formula& formula);

// True when the formula has no temporal operator (X, U, F).
bool is_propositional(const Formula& formula);

// Throws Error (bad_input) when `!` or the left side of `->` has a temporal
// operator below it, naming both positions. `text` is only used for the message.
void check_co_safe(const Formula& formula, const std::string& text);

// Atom names occurring in the formula, sorted, unique.
std::vector<std::string> formula_atoms(const Formula& formula);

// True for a valid atom name: identifier syntax and not a reserved word.
bool is_atom_name(const std::string& name);

}  // namespace mlsr
