#!/usr/bin/env python3
"""Lists the functions of C++ sources longer than a limit (the maintainability rule: none in src/ or apps/
above 100 lines). A function is a brace block opened after `name(...)` (with qualifiers, an initializer
list or a trailing return type between), outside any other function; its length counts from the line of
its opening brace to the line of its closing one, lambdas and nested blocks included. Comments and
string literals are blanked first, so braces inside them do not count.

    python3 scripts/long_functions.py [--limit N] DIR_OR_FILE...    (default: 100, src apps)

Prints `LINES PATH:LINE NAME` per function over the limit, longest first; exit status 1 if there is any.
"""
import argparse
import os
import re
import sys

NOT_FUNCTIONS = {"if", "for", "while", "switch", "catch", "return", "sizeof", "decltype", "alignof", "static_assert"}


def blank(text):
    """Comments and literals replaced by spaces, newlines kept (so line numbers hold)."""
    text = re.sub(r"/\*.*?\*/", lambda m: re.sub(r"[^\n]", " ", m.group(0)), text, flags=re.S)
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r'R"([^(]*)\((.*?)\)\1"', lambda m: re.sub(r"[^\n]", " ", m.group(0)), text, flags=re.S)
    text = re.sub(r'"(\\.|[^"\\\n])*"', '""', text)
    return re.sub(r"'(\\.|[^'\\\n])*'", "''", text)


def function_name(before):
    """The function a `{` opens, from the text before it, or None."""
    m = re.search(r"\)\s*(const|noexcept|override|final|mutable|\s)*(->\s*[\w:<>,\s&*]+)?\s*(:[^;{}]*)?$", before, flags=re.S)
    if not m:
        return None
    close = m.start() + before[m.start():].index(")")
    depth = 0
    for i in range(close, -1, -1):
        if before[i] == ")":
            depth += 1
        elif before[i] == "(":
            depth -= 1
            if depth == 0:
                name = re.search(r"(operator\s*\S+|[~\w:]+)\s*(<[^<>]*>)?\s*$", before[:i])
                if name and name.group(1) not in NOT_FUNCTIONS and not before[:i].rstrip().endswith("]"):
                    return name.group(1)
                return None
    return None


def long_functions(path, limit):
    text = blank(open(path, encoding="utf-8", errors="replace").read())
    found, stack, line = [], [], 1
    for i, ch in enumerate(text):
        if ch == "\n":
            line += 1
        elif ch == "{":
            inside = any(is_fn for is_fn, _, _ in stack)
            name = None if inside else function_name(text[max(0, i - 600):i])
            stack.append((name is not None, name, line))
        elif ch == "}" and stack:
            is_fn, name, first = stack.pop()
            if is_fn and line - first + 1 > limit:
                found.append((line - first + 1, path, first, name))
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=int, default=100)
    ap.add_argument("paths", nargs="*", default=["src", "apps"])
    args = ap.parse_args()
    found = []
    for p in args.paths:
        files = [p] if os.path.isfile(p) else [os.path.join(d, f) for d, _, fs in os.walk(p) for f in fs]
        for f in sorted(files):
            if f.endswith((".cpp", ".hpp", ".h", ".cc")):
                found += long_functions(f, args.limit)
    for n, path, first, name in sorted(found, reverse=True):
        print(f"{n} {path}:{first} {name}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
