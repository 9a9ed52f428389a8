#!/usr/bin/env python3
"""Function lengths in Rust sources: `scripts/fn_lengths.py [DIR ...] [--top N] [--over L]`.

Counts each `fn` from its signature line to its closing brace (brace matching on lines with
comments, strings and char literals stripped; test modules included, marked `test`). Prints the
longest N (default 15) and the counts over 60 and 100 lines, and the median."""
import re
import sys
from pathlib import Path

FN = re.compile(r'^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?fn\s+(\w+)')


def strip(line):
    line = re.sub(r'"(\\.|[^"\\])*"', '""', line)
    line = re.sub(r"'(\\.|[^'\\])'", "''", line)
    return line.split('//')[0]


def functions(path):
    lines = path.read_text().splitlines()
    out, in_test = [], False
    i = 0
    while i < len(lines):
        if re.match(r'\s*#\[cfg\(test\)\]', lines[i]):
            in_test = True
        m = FN.match(lines[i])
        if not m:
            i += 1
            continue
        depth, opened, j = 0, False, i
        while j < len(lines):
            code = strip(lines[j])
            if not opened and ';' in code and '{' not in code:
                break  # a declaration without a body
            depth += code.count('{') - code.count('}')
            opened = opened or '{' in code
            if opened and depth <= 0:
                out.append((j - i + 1, f'{path}:{i + 1}', m.group(6), in_test))
                break
            j += 1
        i += 1
    return out


def main(argv):
    top, over, dirs = 15, None, []
    it = iter(argv)
    for a in it:
        if a == '--top':
            top = int(next(it))
        elif a == '--over':
            over = int(next(it))
        else:
            dirs.append(a)
    fns = [f for d in (dirs or ['src']) for p in sorted(Path(d).rglob('*.rs')) for f in functions(p)]
    fns.sort(reverse=True)
    for n, where, name, test in (fns if over is None else [f for f in fns if f[0] > over])[: top if over is None else None]:
        print(f'{n:5d}  {name}  {where}{"  (test)" if test else ""}')
    lens = sorted(f[0] for f in fns)
    logic = [f for f in fns if not f[3]]
    print(f'{len(fns)} functions, median {lens[len(lens) // 2]} lines; over 60: {sum(n > 60 for n in lens)}; '
          f'over 100: {sum(n > 100 for n in lens)} ({sum(f[0] > 100 for f in logic)} outside tests)')


if __name__ == '__main__':
    main(sys.argv[1:])
