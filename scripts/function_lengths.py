#!/usr/bin/python3
"""The longest functions of the library and the command line (issue #26: none over 100 lines).

    scripts/function_lengths.py [--max N] [--all] [ROOT]

Reads every .cpp/.hpp under common/, synth/, verify/, cli/ and python/ (and the .py files of
python/mlsr) below ROOT (default: this checkout) and lists each function, member function and
lambda whose body spans more than N lines (default 100), longest first, as
`file:line: name: lines`. Exits 1 when one is listed (a ctest, label unit, keeps it true),
0 otherwise; --all lists every function with its length instead.

What a length is: the lines from the one holding the body's `{` to the one holding its `}`,
both included (clang-tidy's readability-function-size counts the same span). A function
holding a lambda counts the lambda's lines too, and the lambda is listed on its own as well.

How C++ is read (no compiler: it must run in a second on every file): comments, string and
character literals (raw strings too) and preprocessor lines are removed first; then every `{`
is classified by the text before it. At namespace or class scope a `{` opens a namespace or
a type, an initialiser (`= {`, `T x{…}`, a constructor's `member{…}`), or a function body
(its head has a parameter list and ends in `)`, a qualifier, a trailing return type or an
initialiser's `}`). Inside a function only lambdas (`[…](…) … {` or `[…] {`) open another
function; local classes are not looked into. A file the scan cannot balance is an error.

EXEMPT lists the functions allowed to stay longer, each with its reason (today none).
"""

import argparse
import ast
import os
import re
import sys

FOLDERS = ("common", "synth", "verify", "cli", "python")
LIMIT = 100

# (file relative to ROOT, function name) -> why it may stay longer. Keep this short, and empty
# once each is split.
EXEMPT: dict = {
}

QUALIFIERS = {"const", "noexcept", "override", "final", "mutable", "constexpr", "try",
              "volatile", "&", "&&", "consteval"}
TYPE_KEYWORDS = {"namespace", "struct", "class", "union", "enum"}
CONTROL = {"if", "for", "while", "switch", "catch", "return", "sizeof", "alignof", "decltype",
           "static_assert", "requires", "noexcept"}


class ScanError(Exception):
    pass


def tokens(text):
    """Yields (kind, value, line) with comments, literals and preprocessor lines removed."""
    i, line, n = 0, 1, len(text)
    at_line_start = True
    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
            i += 1
            at_line_start = True
            continue
        if c in " \t\r\f\v":
            i += 1
            continue
        if c == "#" and at_line_start:  # a preprocessor line, with its continuations
            while i < n and text[i] != "\n":
                if text[i] == "\\" and i + 1 < n and text[i + 1] == "\n":
                    line += 1
                    i += 1
                i += 1
            continue
        at_line_start = False
        if text.startswith("//", i):
            while i < n and text[i] != "\n":
                i += 1
            continue
        if text.startswith("/*", i):
            end = text.find("*/", i + 2)
            if end < 0:
                raise ScanError(f"line {line}: unterminated comment")
            line += text.count("\n", i, end)
            i = end + 2
            continue
        raw = re.match(r'(?:u8|u|U|L)?R"([^()\\\s]{0,16})\(', text[i:i + 40])
        if raw:
            closing = ")" + raw.group(1) + '"'
            end = text.find(closing, i + raw.end())
            if end < 0:
                raise ScanError(f"line {line}: unterminated raw string")
            line += text.count("\n", i, end)
            i = end + len(closing)
            yield ("literal", '""', line)
            continue
        if c in "\"'":
            j = i + 1
            while j < n and text[j] != c:
                if text[j] == "\\":
                    j += 1
                if j < n and text[j] == "\n":
                    raise ScanError(f"line {line}: unterminated literal")
                j += 1
            i = j + 1
            yield ("literal", '""', line)
            continue
        number = re.match(r"\.?[0-9](?:[eEpP][+-]|['\w.])*", text[i:i + 200])
        if number:
            i += number.end()
            yield ("number", number.group(0), line)
            continue
        word = re.match(r"[A-Za-z_]\w*", text[i:i + 200])
        if word:
            i += word.end()
            # an encoding prefix glued to a literal (u8"…", L'x') is part of the literal
            if i < n and text[i] in "\"'" and word.group(0) in ("u8", "u", "U", "L"):
                continue
            yield ("word", word.group(0), line)
            continue
        for op in ("->*", "::", "->", "&&", "||", "<<", ">>", "<=", ">=", "==", "!="):
            if text.startswith(op, i):
                i += len(op)
                yield ("op", op, line)
                break
        else:
            i += 1
            yield ("op", c, line)


def strip_template_heads(head):
    """Removes `template <…>` from a head (its `class T` is no class)."""
    out, k = [], 0
    while k < len(head):
        if head[k][1] == "template" and k + 1 < len(head) and head[k + 1][1] == "<":
            depth, k = 0, k + 1
            while k < len(head):
                v = head[k][1]
                depth += (v == "<") - (v == ">") - 2 * (v == ">>")
                k += 1
                if depth <= 0:
                    break
            continue
        out.append(head[k])
        k += 1
    return out


def function_name(head):
    """The qualified name before a head's parameter list: `Foo::bar`, `operator()`."""
    values = []
    k = 0
    raw = [t[1] for t in head]
    while k < len(raw):  # `__attribute__((…))` and `alignas(…)` are not the parameter list
        if raw[k] in ("__attribute__", "alignas", "__declspec") and k + 1 < len(raw) and raw[k + 1] == "(":
            depth, k = 0, k + 1
            while k < len(raw):
                depth += (raw[k] == "(") - (raw[k] == ")")
                k += 1
                if depth == 0:
                    break
            continue
        values.append(raw[k])
        k += 1
    depth = 0
    for k, v in enumerate(values):
        if v == "(" and depth == 0 and k > 0:
            name_end = k
            if values[k - 1] == ")" and k >= 3 and values[k - 3] == "operator":
                name_end = k
            parts, j = [], name_end - 1
            if j >= 2 and values[j] == ")" and values[j - 1] == "(" and values[j - 2] == "operator":
                parts, j = ["operator()"], j - 3
            elif j >= 1 and values[j - 1] == "operator":
                parts, j = ["operator" + values[j]], j - 2
            elif values[j] in CONTROL:
                return None
            elif re.match(r"[A-Za-z_~]", values[j]):
                parts, j = [values[j]], j - 1
                if j >= 0 and values[j] == "~":
                    parts, j = ["~" + parts[0]], j - 1
            else:
                return None
            while j >= 1 and values[j] == "::" and re.match(r"\w", values[j - 1]):
                parts.insert(0, values[j - 1])
                j -= 2
            return "::".join(parts)
        if v in ("<",):
            depth += 1
        elif v == ">" and depth:
            depth -= 1
    return None


def classify_scope_brace(head):
    """At namespace or class scope: 'scope' (namespace/type), 'init', or ('function', name)."""
    head = strip_template_heads(head)
    values = [t[1] for t in head]
    if not values:
        return "init"  # a block after an initialiser's `}` with no head: treated as data
    first_paren = values.index("(") if "(" in values else len(values)
    if values[0] == "extern" or any(v in TYPE_KEYWORDS for v in values[:first_paren]):
        return "enum" if "enum" in values[:first_paren] else "scope"
    if first_paren == len(values):
        return "init"
    last = values[-1]
    if last in ("=", ",", "(", "return"):
        return "init"
    if "=" in values[:first_paren]:
        return "init"
    tail = values[first_paren:]
    if re.match(r"\w", last) and last not in QUALIFIERS and "->" not in tail:
        return "init"  # `T x{…}` or a constructor's `member{…}`
    name = function_name(head)
    if name is None:
        return "init"
    return ("function", name)


def is_lambda_head(values):
    """Inside a function: does the text before a `{` end like a lambda's head?"""
    j = len(values) - 1
    # a trailing return type: `-> T`, read backwards up to `->`
    k = j
    while k >= 0 and j - k < 16 and (re.match(r"\w", values[k]) or values[k] in ("::", "<", ">", ",", "*", "&", ">>")):
        k -= 1
    if k >= 0 and values[k] == "->":
        j = k - 1
    while j >= 0 and values[j] in QUALIFIERS:
        j -= 1
    if j >= 0 and values[j] == "]":
        return True
    if j >= 0 and values[j] == ")":
        depth = 0
        while j >= 0:
            depth += (values[j] == ")") - (values[j] == "(")
            if depth == 0:
                break
            j -= 1
        return j >= 1 and values[j - 1] == "]"
    return False


def scan_cpp(text):
    """The functions and lambdas of one C++ file: [(name, first line, last line)]."""
    found = []
    stack = []  # entries: [kind, name, open line, index into found or None]
    head = []
    history = []  # every token so far (for lambda heads)
    for tok in tokens(text):
        kind, value, line = tok
        in_function = any(entry[0] in ("function", "lambda") for entry in stack)
        if value == "{":
            if in_function:
                if is_lambda_head([t[1] for t in history[-60:]]):
                    outer = next(e[1] for e in reversed(stack) if e[0] in ("function", "lambda"))
                    stack.append(["lambda", f"{outer}::lambda", line, None])
                else:
                    stack.append(["block", None, line, None])
            else:
                what = classify_scope_brace(head)
                if isinstance(what, tuple):
                    stack.append(["function", what[1], line, None])
                elif what == "init":
                    stack.append(["init", None, line, None])
                else:
                    stack.append([what, None, line, None])
                    head = []
            history.append(tok)
            continue
        if value == "}":
            if not stack:
                raise ScanError(f"line {line}: unbalanced '}}'")
            entry = stack.pop()
            if entry[0] in ("function", "lambda"):
                found.append((entry[1], entry[2], line))
            if entry[0] in ("function", "scope", "enum"):
                head = []
            elif entry[0] == "init":
                head.append(("op", "}", line))
            history.append(tok)
            continue
        history.append(tok)
        if len(history) > 4096:
            del history[:2048]
        if not in_function:
            if value == ";":
                head = []
            elif value == ":" and head and head[-1][1] in ("public", "private", "protected"):
                head = []
            else:
                head.append(tok)
    if stack:
        raise ScanError(f"'{{' at line {stack[-1][2]} is never closed")
    return found


def scan_python(text):
    found = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            found.append((node.name, node.lineno, node.end_lineno))
    return found


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?", default=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    parser.add_argument("--max", type=int, default=LIMIT)
    parser.add_argument("--all", action="store_true")
    args = parser.parse_args()

    rows, errors = [], []
    for folder in FOLDERS:
        for dirpath, _, names in sorted(os.walk(os.path.join(args.root, folder))):
            for name in sorted(names):
                path = os.path.join(dirpath, name)
                relative = os.path.relpath(path, args.root)
                if not name.endswith((".cpp", ".hpp", ".py")):
                    continue
                with open(path, encoding="utf-8") as f:
                    text = f.read()
                try:
                    functions = scan_python(text) if name.endswith(".py") else scan_cpp(text)
                except (ScanError, SyntaxError) as e:
                    errors.append(f"{relative}: cannot scan: {e}")
                    continue
                for fname, first, last in functions:
                    rows.append((last - first + 1, relative, first, fname))
    rows.sort(key=lambda r: (-r[0], r[1], r[2]))
    over = []
    for length, relative, first, fname in rows:
        if args.all or length > args.max:
            exempt = EXEMPT.get((relative, fname))
            note = f"  (exempt: {exempt})" if exempt and not args.all else ""
            print(f"{relative}:{first}: {fname}: {length}{note}")
            if length > args.max and not exempt:
                over.append(fname)
    for e in errors:
        print(e, file=sys.stderr)
    if over:
        print(f"{len(over)} function(s) longer than {args.max} lines (issue #26: split them into "
              f"named stages)", file=sys.stderr)
    return 1 if over or errors else 0


if __name__ == "__main__":
    sys.exit(main())
