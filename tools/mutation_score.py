"""Mutation score per module from mutmut's own results (``make mutation``; docs/testing.md).

Reads mutmut's per-file result data (``mutants/<file>.meta``, through mutmut's own loader and its
exit-code -> status table) and prints, for the mutants matching the given name patterns (the
Makefile's MUTANTS, default: all), one row per module with mutmut's badge formula:
``score = (killed + timeout) / (total - skipped)``; then the survivors' names (``mutmut show NAME``
prints the diff of one).  Run from the repository root after ``mutmut run``.
"""

from __future__ import annotations

import fnmatch
import sys
from collections import Counter
from pathlib import Path

from mutmut.__main__ import SourceFileMutationData, walk_mutatable_files
from mutmut.stats import status_by_exit_code


def main(argv: list[str]) -> int:
    patterns = argv or ["*"]
    exact = {p for p in patterns if not any(ch in p for ch in "*?[")}
    globs = [p for p in patterns if p not in exact]
    rows = []
    survivors: list[str] = []
    for path in walk_mutatable_files():
        if not (Path("mutants") / (str(path) + ".meta")).exists():
            continue
        m = SourceFileMutationData(path=path)
        m.load()
        names = [k for k in m.exit_code_by_key if k in exact or any(fnmatch.fnmatch(k, p) for p in globs)]
        if not names:
            continue
        c = Counter(status_by_exit_code[m.exit_code_by_key[k]] for k in names)
        survivors += sorted(k for k in names if status_by_exit_code[m.exit_code_by_key[k]] in ("survived", "no tests"))
        tested = len(names) - c["skipped"]
        score = 100.0 * (c["killed"] + c["timeout"]) / tested if tested else float("nan")
        rows.append((str(path), len(names), c, score))
    if not rows:
        print('no mutmut results: run "make mutation" first')
        return 1
    print(f"| module | mutants | killed | timeout | survived | no tests | not checked | score |")
    print(f"| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    tot = Counter()
    n_all = 0
    for path, n, c, score in rows:
        tot.update(c)
        n_all += n
        print(f"| {path} | {n} | {c['killed']} | {c['timeout']} | {c['survived']} | {c['no tests']} "
              f"| {c['not checked']} | {score:.1f} % |")
    tested = n_all - tot["skipped"]
    print(f"| all | {n_all} | {tot['killed']} | {tot['timeout']} | {tot['survived']} | {tot['no tests']} "
          f"| {tot['not checked']} | {100.0 * (tot['killed'] + tot['timeout']) / tested:.1f} % |")
    if survivors:
        print("\nsurvivors / no tests:")
        for s in survivors:
            print("  " + s)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
