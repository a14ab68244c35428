#include "common/logic/formula.hpp"

#include <algorithm>
#include <cctype>
#include <string_view>

#include "common/core/error.hpp"

namespace mlsr {
namespace {

enum class TokenKind {
  atom,
  constant_true,
  constant_false,
  next,        // X
  eventually,  // F
  until,       // U
  globally,    // G   (recognised only to refuse it)
  release,     // R   (recognised only to refuse it)
  weak_until,  // W   (recognised only to refuse it)
  negation,
  conjunction,
  disjunction,
  implication,
  left_paren,
  right_paren,
  bound,  // `[a,b]` or `[k]` right after G, F, U, X (or R, W, which are refused)
  end,
};

struct Token {
  TokenKind kind = TokenKind::end;
  std::string text;
  int position = 0;
  // For a bound: how many numbers it holds (1 or 2), their values and columns.
  int count = 0;
  int lower = 0, upper = 0;
  int lower_position = 0, upper_position = 0;
};

bool is_identifier_start(char c) { return std::isalpha(static_cast<unsigned char>(c)) || c == '_'; }
bool is_identifier_char(char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; }

TokenKind keyword_kind(std::string_view word) {
  if (word == "true") return TokenKind::constant_true;
  if (word == "false") return TokenKind::constant_false;
  if (word == "X") return TokenKind::next;
  if (word == "F") return TokenKind::eventually;
  if (word == "U") return TokenKind::until;
  if (word == "G") return TokenKind::globally;
  if (word == "R") return TokenKind::release;
  if (word == "W") return TokenKind::weak_until;
  return TokenKind::atom;
}

// "scLTL formula "a & G b", column 5: <detail>" followed by the formula and a caret.
[[noreturn]] void fail_at(const std::string& text, int position, const std::string& detail) {
  std::string message = "scLTL formula \"" + text + "\", column " + std::to_string(position + 1) +
                        ": " + detail + "\n  " + text + "\n  " +
                        std::string(static_cast<std::size_t>(std::max(position, 0)), ' ') + "^";
  throw Error(message);
}

std::string describe(const Token& token) {
  switch (token.kind) {
    case TokenKind::end: return "end of formula";
    case TokenKind::atom: return "atom '" + token.text + "'";
    default: return "'" + token.text + "'";
  }
}

[[noreturn]] void refuse_not_co_safe(const std::string& text, const Token& token) {
  std::string name = token.kind == TokenKind::globally ? "G (globally)"
                     : token.kind == TokenKind::release ? "R (release)"
                                                        : "W (weak until)";
  fail_at(text, token.position,
          "'" + token.text + "' is " + name +
              ", which is not co-safe (no finite prefix can prove it); scLTL allows only "
              "!, &, |, ->, X, U, F and the bounded G[a,b], F[a,b], U[a,b], X[k]");
}

bool takes_bound(TokenKind kind) {
  return kind == TokenKind::globally || kind == TokenKind::eventually ||
         kind == TokenKind::until || kind == TokenKind::next || kind == TokenKind::release ||
         kind == TokenKind::weak_until;
}

// Lexes the bound starting at text[i] == '[' (after G, F, U or X): one or two
// step counts, integers 0..max_bound, separated by ',', spaces allowed anywhere
// inside. Advances i past the ']'.
Token lex_bound(const std::string& text, std::size_t& i) {
  const std::size_t n = text.size();
  const int open = static_cast<int>(i);
  const std::string range = "an integer 0.." + std::to_string(max_bound);
  const std::string closing = "']' to close the '[' at column " + std::to_string(open + 1);
  auto skip_spaces = [&] {
    while (i < n && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
  };
  auto number = [&](int& value, int& position) {
    skip_spaces();
    position = static_cast<int>(i);
    if (i >= n) fail_at(text, position, "unfinished bound: expected " + range + " and " + closing);
    if (text[i] == '-' || text[i] == '+') {
      std::size_t j = i + 1;
      while (j < n && std::isdigit(static_cast<unsigned char>(text[j]))) ++j;
      fail_at(text, position,
              "bound '" + text.substr(i, j - i) + "' is not allowed; a bound counts steps: " + range);
    }
    if (!std::isdigit(static_cast<unsigned char>(text[i]))) {
      if (text[i] == ',' || text[i] == ']')
        fail_at(text, position, "missing number in the bound; expected " + range);
      fail_at(text, position,
              "expected a step count (" + range + ") in the bound, found '" + text.substr(i, 1) +
                  "'");
    }
    long long v = 0;
    const std::size_t start = i;
    while (i < n && std::isdigit(static_cast<unsigned char>(text[i]))) {
      v = std::min<long long>(v * 10 + (text[i] - '0'), 10LL * max_bound);
      ++i;
    }
    if (i < n && (text[i] == '.' || text[i] == 'e' || text[i] == 'E' ||
                  is_identifier_char(text[i]))) {
      std::size_t j = i;
      while (j < n && (is_identifier_char(text[j]) || text[j] == '.' ||
                       ((text[j] == '-' || text[j] == '+') && (text[j - 1] == 'e' || text[j - 1] == 'E'))))
        ++j;
      fail_at(text, position,
              "bound '" + text.substr(start, j - start) + "' is not an integer; a bound counts steps: " +
                  range);
    }
    if (v > max_bound)
      fail_at(text, position,
              "bound " + text.substr(start, i - start) + " is above the limit of " +
                  std::to_string(max_bound) + " steps");
    value = static_cast<int>(v);
  };
  Token token;
  token.kind = TokenKind::bound;
  token.position = open;
  ++i;  // '['
  number(token.lower, token.lower_position);
  token.count = 1;
  token.upper = token.lower;
  token.upper_position = token.lower_position;
  skip_spaces();
  if (i < n && text[i] == ',') {
    ++i;
    number(token.upper, token.upper_position);
    token.count = 2;
    skip_spaces();
  }
  if (i >= n) fail_at(text, static_cast<int>(i), "missing " + closing);
  if (text[i] != ']')
    fail_at(text, static_cast<int>(i),
            "expected " + closing + ", found '" + text.substr(i, 1) + "'");
  ++i;
  token.text = text.substr(static_cast<std::size_t>(open), i - static_cast<std::size_t>(open));
  return token;
}

std::vector<Token> tokenize(const std::string& text) {
  std::vector<Token> tokens;
  std::size_t i = 0;
  const std::size_t n = text.size();
  while (i < n) {
    const char c = text[i];
    const int position = static_cast<int>(i);
    if (std::isspace(static_cast<unsigned char>(c))) {
      ++i;
      continue;
    }
    if (is_identifier_start(c)) {
      std::size_t j = i + 1;
      while (j < n && is_identifier_char(text[j])) ++j;
      std::string word = text.substr(i, j - i);
      tokens.push_back({keyword_kind(word), word, position});
      i = j;
      continue;
    }
    auto two = [&](char second) { return i + 1 < n && text[i + 1] == second; };
    switch (c) {
      case '(': tokens.push_back({TokenKind::left_paren, "(", position}); ++i; continue;
      case ')': tokens.push_back({TokenKind::right_paren, ")", position}); ++i; continue;
      case '!': tokens.push_back({TokenKind::negation, "!", position}); ++i; continue;
      case '&':
        if (two('&')) {
          tokens.push_back({TokenKind::conjunction, "&&", position});
          i += 2;
        } else {
          tokens.push_back({TokenKind::conjunction, "&", position});
          ++i;
        }
        continue;
      case '|':
        if (two('|')) {
          tokens.push_back({TokenKind::disjunction, "||", position});
          i += 2;
        } else {
          tokens.push_back({TokenKind::disjunction, "|", position});
          ++i;
        }
        continue;
      case '-':
        if (two('>')) {
          tokens.push_back({TokenKind::implication, "->", position});
          i += 2;
          continue;
        }
        fail_at(text, position, "unexpected character '-' (implication is '->')");
      case '<':
        if (text.compare(i, 3, "<->") == 0)
          fail_at(text, position,
                  "'<->' (equivalence) is not supported: it negates a side, which is not "
                  "co-safe unless both sides are propositional; write it with &, | and !");
        if (two('>'))
          fail_at(text, position, "'<>' is not part of the syntax; write F for eventually");
        break;
      case '[':
        if (!tokens.empty() && takes_bound(tokens.back().kind)) {
          tokens.push_back(lex_bound(text, i));
          continue;
        }
        if (two(']'))
          fail_at(text, position, "'[]' (globally) is not co-safe and not part of the syntax");
        fail_at(text, position,
                "'[' starts a bound, which must follow G, F, U or X (as in G[0,6] p, "
                "F[2,5] p, p U[0,3] q, X[4] p)");
      case '~':
        fail_at(text, position, "unexpected character '~' (negation is '!')");
      default: break;
    }
    const unsigned char u = static_cast<unsigned char>(c);
    const std::string shown = (u >= 0x20 && u < 0x7f) ? std::string(1, c) : "\\x" + [&] {
      const char* hex = "0123456789abcdef";
      return std::string{hex[u >> 4], hex[u & 15]};
    }();
    fail_at(text, position,
            "unexpected character '" + shown +
                "'; expected an atom, true, false, !, &, |, ->, X, U, F or parentheses");
  }
  tokens.push_back({TokenKind::end, "", static_cast<int>(n)});
  return tokens;
}

class Parser {
 public:
  Parser(const std::string& text) : text_(text), tokens_(tokenize(text)) {}

  Formula parse() {
    if (peek().kind == TokenKind::end)
      fail_at(text_, peek().position, "empty formula; expected an scLTL formula");
    Formula formula = parse_implication();
    const Token& rest = peek();
    if (rest.kind != TokenKind::end) {
      refuse_if_not_co_safe(rest);
      if (rest.kind == TokenKind::right_paren)
        fail_at(text_, rest.position, "unmatched ')'");
      fail_at(text_, rest.position,
              "unexpected " + describe(rest) +
                  " after a complete formula; expected a binary operator (&, |, ->, U) or the end");
    }
    return formula;
  }

 private:
  // Guards the recursion against pathological nesting.
  static constexpr int max_depth = 256;  // far beyond real formulas; keeps the stack small (ASan, threads)

  const Token& peek() const { return tokens_[next_]; }
  Token take() { return tokens_[next_++]; }

  void refuse_if_not_co_safe(const Token& token) const {
    if (token.kind == TokenKind::globally || token.kind == TokenKind::release ||
        token.kind == TokenKind::weak_until)
      refuse_not_co_safe(text_, token);
  }

  static Formula make(FormulaKind kind, std::vector<Formula> operands, int position) {
    Formula f;
    f.kind = kind;
    f.operands = std::move(operands);
    f.position = position;
    return f;
  }

  void enter(const Token& token) {
    if (++depth_ > max_depth)
      fail_at(text_, token.position,
              "formula nested deeper than " + std::to_string(max_depth) + " levels");
  }

  Formula parse_implication() {
    Formula left = parse_disjunction();
    if (peek().kind != TokenKind::implication) return left;
    const Token op = take();
    enter(op);
    Formula right = parse_implication();
    --depth_;
    return make(FormulaKind::implication, {std::move(left), std::move(right)}, op.position);
  }

  Formula parse_disjunction() {
    Formula left = parse_conjunction();
    while (peek().kind == TokenKind::disjunction) {
      const Token op = take();
      Formula right = parse_conjunction();
      left = make(FormulaKind::disjunction, {std::move(left), std::move(right)}, op.position);
    }
    return left;
  }

  Formula parse_conjunction() {
    Formula left = parse_until();
    while (peek().kind == TokenKind::conjunction) {
      const Token op = take();
      Formula right = parse_until();
      left = make(FormulaKind::conjunction, {std::move(left), std::move(right)}, op.position);
    }
    return left;
  }

  Formula parse_until() {
    Formula left = parse_prefix();
    refuse_if_not_co_safe(peek());  // `a R b`, `a W b`
    if (peek().kind != TokenKind::until) return left;
    const Token op = take();
    const bool bounded = peek().kind == TokenKind::bound;
    const Token window = bounded ? take() : Token{};
    if (bounded) check_window(op, window);
    enter(op);
    Formula right = parse_until();
    --depth_;
    Formula f = make(bounded ? FormulaKind::bounded_until : FormulaKind::until,
                     {std::move(left), std::move(right)}, op.position);
    set_window(f, window);
    return f;
  }

  // G[a,b], F[a,b] and U[a,b] take a window a ≤ b; X[k] one step count.
  void check_window(const Token& op, const Token& window) const {
    if (op.kind == TokenKind::next) {
      if (window.count != 1)
        fail_at(text_, window.position,
                "'X" + window.text + "': X takes one step count, X[k] (φ holds k steps later); "
                "for a window of steps write F" + window.text + " or G" + window.text);
      return;
    }
    if (window.count != 2)
      fail_at(text_, window.position,
              "'" + op.text + window.text + "': " + op.text +
                  " takes a window of steps [a,b] with a <= b; for exactly step k write " +
                  op.text + "[k,k] (or X[k] φ)");
    if (window.lower > window.upper)
      fail_at(text_, window.lower_position,
              "empty window " + window.text + ": the lower bound " +
                  std::to_string(window.lower) + " is above the upper bound " +
                  std::to_string(window.upper) + "; expected [a,b] with a <= b");
  }

  static void set_window(Formula& f, const Token& window) {
    if (window.kind != TokenKind::bound) return;
    f.lower = window.lower;
    f.upper = window.upper;
  }

  Formula parse_prefix() {
    const Token token = take();
    const bool bounded = token.kind != TokenKind::end && peek().kind == TokenKind::bound;
    if (token.kind != TokenKind::globally || !bounded) refuse_if_not_co_safe(token);
    switch (token.kind) {
      case TokenKind::negation:
      case TokenKind::next:
      case TokenKind::eventually:
      case TokenKind::globally: {
        const Token window = bounded && token.kind != TokenKind::negation ? take() : Token{};
        if (window.kind == TokenKind::bound) check_window(token, window);
        enter(token);
        Formula operand = parse_prefix();
        --depth_;
        FormulaKind kind = FormulaKind::negation;
        if (token.kind == TokenKind::next)
          kind = bounded ? FormulaKind::bounded_next : FormulaKind::next;
        else if (token.kind == TokenKind::eventually)
          kind = bounded ? FormulaKind::bounded_eventually : FormulaKind::eventually;
        else if (token.kind == TokenKind::globally)
          kind = FormulaKind::bounded_globally;
        Formula f = make(kind, {std::move(operand)}, token.position);
        set_window(f, window);
        return f;
      }
      case TokenKind::left_paren: {
        enter(token);
        Formula inner = parse_implication();
        --depth_;
        const Token close = take();
        if (close.kind != TokenKind::right_paren) {
          refuse_if_not_co_safe(close);
          fail_at(text_, close.position,
                  "expected ')' to close the '(' at column " + std::to_string(token.position + 1) +
                      ", found " + describe(close));
        }
        return inner;
      }
      case TokenKind::atom: {
        Formula f = make(FormulaKind::atom, {}, token.position);
        f.atom = token.text;
        return f;
      }
      case TokenKind::constant_true: return make(FormulaKind::constant_true, {}, token.position);
      case TokenKind::constant_false: return make(FormulaKind::constant_false, {}, token.position);
      default:
        fail_at(text_, token.position,
                "expected a formula (an atom, true, false, !, X, F, G[a,b] or '('), found " +
                    describe(token));
    }
  }

  const std::string& text_;
  std::vector<Token> tokens_;
  std::size_t next_ = 0;
  int depth_ = 0;
};

int precedence(const Formula& f) {
  switch (f.kind) {
    case FormulaKind::implication: return 1;
    case FormulaKind::disjunction: return 2;
    case FormulaKind::conjunction: return 3;
    case FormulaKind::until:
    case FormulaKind::bounded_until: return 4;
    case FormulaKind::negation:
    case FormulaKind::next:
    case FormulaKind::eventually:
    case FormulaKind::bounded_next:
    case FormulaKind::bounded_globally:
    case FormulaKind::bounded_eventually: return 5;
    default: return 6;
  }
}

void print(const Formula& f, std::string& out);

// "[a,b]", or "[k]" for X[k].
std::string window_text(const Formula& f) {
  // Appends rather than `"[" + s`, which trips a GCC 12 -Wrestrict false positive.
  std::string s = "[";
  s += std::to_string(f.lower);
  if (f.kind != FormulaKind::bounded_next) {
    s += ',';
    s += std::to_string(f.upper);
  }
  s += ']';
  return s;
}

void print_operand(const Formula& f, bool parenthesise, std::string& out) {
  if (parenthesise) out += '(';
  print(f, out);
  if (parenthesise) out += ')';
}

void print(const Formula& f, std::string& out) {
  const int p = precedence(f);
  switch (f.kind) {
    case FormulaKind::constant_true: out += "true"; return;
    case FormulaKind::constant_false: out += "false"; return;
    case FormulaKind::atom: out += f.atom; return;
    case FormulaKind::negation:
    case FormulaKind::next:
    case FormulaKind::eventually:
      out += f.kind == FormulaKind::negation ? "!" : f.kind == FormulaKind::next ? "X " : "F ";
      print_operand(f.operands.at(0), precedence(f.operands.at(0)) < p, out);
      return;
    case FormulaKind::bounded_next:
    case FormulaKind::bounded_globally:
    case FormulaKind::bounded_eventually:
      out += f.kind == FormulaKind::bounded_next ? "X" : f.kind == FormulaKind::bounded_globally ? "G" : "F";
      out += window_text(f);
      out += ' ';
      print_operand(f.operands.at(0), precedence(f.operands.at(0)) < p, out);
      return;
    case FormulaKind::conjunction:
    case FormulaKind::disjunction: {  // left-associative
      // U binds tighter than & and |, but `a & (b U c)` reads better than `a & b U c`.
      auto needs = [&](const Formula& operand, bool right) {
        const int q = precedence(operand);
        return operand.kind == FormulaKind::until || operand.kind == FormulaKind::bounded_until ||
               (right ? q <= p : q < p);
      };
      print_operand(f.operands.at(0), needs(f.operands.at(0), false), out);
      out += f.kind == FormulaKind::conjunction ? " & " : " | ";
      print_operand(f.operands.at(1), needs(f.operands.at(1), true), out);
      return;
    }
    case FormulaKind::implication:
    case FormulaKind::until:  // right-associative
    case FormulaKind::bounded_until:
      print_operand(f.operands.at(0), precedence(f.operands.at(0)) <= p, out);
      out += f.kind == FormulaKind::until           ? " U "
             : f.kind == FormulaKind::bounded_until ? " U" + window_text(f) + " "
                                                    : " -> ";
      print_operand(f.operands.at(1), precedence(f.operands.at(1)) < p, out);
      return;
  }
}

const Formula* first_temporal(const Formula& f) {
  if (f.kind == FormulaKind::next || f.kind == FormulaKind::until ||
      f.kind == FormulaKind::eventually || is_bounded(f.kind))
    return &f;
  for (const Formula& operand : f.operands)
    if (const Formula* t = first_temporal(operand)) return t;
  return nullptr;
}

std::string operator_symbol(const Formula& f) {
  switch (f.kind) {
    case FormulaKind::next: return "X";
    case FormulaKind::until: return "U";
    case FormulaKind::eventually: return "F";
    case FormulaKind::bounded_next: return "X" + window_text(f);
    case FormulaKind::bounded_globally: return "G" + window_text(f);
    case FormulaKind::bounded_eventually: return "F" + window_text(f);
    case FormulaKind::bounded_until: return "U" + window_text(f);
    default: return "?";
  }
}

std::string temporal_description(const Formula& temporal) {
  std::string s = "'";
  s += operator_symbol(temporal);
  s += "'";
  if (temporal.position >= 0) {
    s += " at column ";
    s += std::to_string(temporal.position + 1);
  }
  return s;
}

void collect_atoms(const Formula& f, std::vector<std::string>& atoms) {
  if (f.kind == FormulaKind::atom) atoms.push_back(f.atom);
  for (const Formula& operand : f.operands) collect_atoms(operand, atoms);
}

// Post-order: the expansion size of f, throwing at the first node whose size
// exceeds the limit (children are then within it, so nothing overflows).
std::int64_t bounded_size(const Formula& f, const std::string* text) {
  std::vector<std::int64_t> sizes;
  for (const Formula& operand : f.operands) {
    sizes.push_back(bounded_size(operand, text));
    if (sizes.back() > max_expanded_size) return sizes.back();  // only when text == nullptr
  }
  const std::int64_t a = f.lower, b = f.upper;
  std::int64_t size = 1;
  switch (f.kind) {
    case FormulaKind::bounded_next: size = a + sizes[0]; break;
    case FormulaKind::bounded_globally:
    case FormulaKind::bounded_eventually:  // X^a, b−a+1 copies of φ, b−a pairs (&|, X)
      size = a + (b - a + 1) * sizes[0] + 2 * (b - a);
      break;
    case FormulaKind::bounded_until:  // a × (φ, &, X); W: b−a+1 ψ, b−a × (|, φ, &, X)
      size = a * (sizes[0] + 2) + (b - a + 1) * sizes[1] + (b - a) * (sizes[0] + 3);
      break;
    default:
      for (std::int64_t s : sizes) size += s;
  }
  if (size > max_expanded_size && text != nullptr) {
    const std::string what = is_bounded(f.kind)
                                 ? "'" + operator_symbol(f) + "' and its operand"
                                 : "the subformula around this operator";
    const std::string detail =
        "the bounded operators expand to " + std::to_string(size) + " nodes for " + what +
        ", above the limit of " + std::to_string(max_expanded_size) +
        " (see docs/formulas.md); use smaller windows or nest fewer bounded operators";
    if (f.position >= 0) fail_at(*text, f.position, detail);
    throw Error("scLTL formula \"" + *text + "\": " + detail);
  }
  return size;
}

}  // namespace

bool is_bounded(FormulaKind kind) {
  return kind == FormulaKind::bounded_next || kind == FormulaKind::bounded_globally ||
         kind == FormulaKind::bounded_eventually || kind == FormulaKind::bounded_until;
}

bool operator==(const Formula& a, const Formula& b) {
  return a.kind == b.kind && a.atom == b.atom && a.lower == b.lower && a.upper == b.upper &&
         a.operands == b.operands;
}

Formula parse_formula(const std::string& text) {
  Formula formula = Parser(text).parse();
  check_co_safe(formula, text);
  check_expansion_size(formula, text);
  return formula;
}

std::int64_t expanded_size(const Formula& formula) { return bounded_size(formula, nullptr); }

void check_expansion_size(const Formula& formula, const std::string& text) {
  bounded_size(formula, &text);
}

std::string to_string(const Formula& formula) {
  std::string out;
  print(formula, out);
  return out;
}

bool is_propositional(const Formula& formula) { return first_temporal(formula) == nullptr; }

void check_co_safe(const Formula& formula, const std::string& text) {
  auto refuse = [&](const Formula& at, const std::string& detail) {
    if (at.position >= 0) fail_at(text, at.position, detail);
    throw Error("scLTL formula \"" + text + "\": " + detail);
  };
  if (formula.kind == FormulaKind::negation) {
    if (const Formula* t = first_temporal(formula.operands.at(0)))
      refuse(formula, "'!' applies to a temporal formula (" + temporal_description(*t) +
                          "), which is not co-safe; negation is allowed only over "
                          "propositional formulas (atoms, true, false, !, &, |, ->)");
  }
  if (formula.kind == FormulaKind::implication) {
    if (const Formula* t = first_temporal(formula.operands.at(0)))
      refuse(formula, "the left side of '->' is a temporal formula (" + temporal_description(*t) +
                          "), which is not co-safe (a -> b means !a | b); the left side "
                          "must be propositional");
  }
  for (const Formula& operand : formula.operands) check_co_safe(operand, text);
}

std::vector<std::string> formula_atoms(const Formula& formula) {
  std::vector<std::string> atoms;
  collect_atoms(formula, atoms);
  std::sort(atoms.begin(), atoms.end());
  atoms.erase(std::unique(atoms.begin(), atoms.end()), atoms.end());
  return atoms;
}

bool is_atom_name(const std::string& name) {
  if (name.empty() || !is_identifier_start(name[0])) return false;
  if (!std::all_of(name.begin(), name.end(), is_identifier_char)) return false;
  return keyword_kind(name) == TokenKind::atom;
}

}  // namespace mlsr
