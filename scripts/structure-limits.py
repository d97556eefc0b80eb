#!/usr/bin/env python3
"""Check the layout limits of src/ (issue 18): no function over 120 lines, no file over 800.

    scripts/structure-limits.py [SRC_DIR]

A function counts from its `fn` line to its closing brace (braces in strings, chars and line
comments are ignored). A named exception is a comment `// structure: long because ...` on the
line above the `fn` (or in the first 5 lines of a file, for its length); say why there.
Exit 0 when every limit holds, 1 with the list otherwise. `make test` runs it.
"""

import os
import re
import sys

MAX_FN, MAX_FILE = 120, 800
FN = re.compile(r"\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?fn\s+(\w+)")


def strip(line):
    line = re.sub(r'"(\\.|[^"\\])*"', '""', line)
    line = re.sub(r"'(\\.|[^'\\])'", "''", line)
    return re.sub(r"//.*", "", line)


def functions(lines):
    """(name, first line index, length) of every fn with a body."""
    i = 0
    while i < len(lines):
        m = FN.match(lines[i])
        if m and not lines[i].strip().startswith("//"):
            depth, started, j = 0, False, i
            while j < len(lines):
                line = strip(lines[j])
                for ch in line:
                    if ch == "{":
                        depth, started = depth + 1, True
                    elif ch == "}":
                        depth -= 1
                if started and depth == 0:
                    break
                if not started and line.rstrip().endswith(";"):
                    break
                j += 1
            if started:
                yield m.group(6), i, j - i + 1
        i += 1


def main():
    src = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "src")
    bad = []
    for root, _, files in os.walk(src):
        for f in sorted(files):
            if not f.endswith(".rs"):
                continue
            path = os.path.join(root, f)
            lines = open(path, encoding="utf-8").read().split("\n")
            n = len(lines) - (lines[-1] == "")
            excused = any("// structure:" in l for l in lines[:5])
            if n > MAX_FILE and not excused:
                bad.append(f"{path}: {n} lines (at most {MAX_FILE})")
            for name, at, length in functions(lines):
                excused = at > 0 and "// structure:" in lines[at - 1]
                if length > MAX_FN and not excused:
                    bad.append(f"{path}:{at + 1}: fn {name} is {length} lines (at most {MAX_FN})")
    for b in bad:
        print(b)
    if bad:
        print(f"structure-limits: {len(bad)} over the limits (split them, or name the exception)")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
