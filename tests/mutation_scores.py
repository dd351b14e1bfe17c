"""Per-module mutation scores from a mutmut run (``make mutation``; not a test module).

Reads ``mutmut results --all true`` (one line ``<module>.<x_function>__mutmut_<n>: <status>`` per
mutant), groups the mutants by module and writes a table of killed / total per module (a timeout
counts as killed; "no tests" and "survived" count against the score, as in mutmut's own score) and
the list of surviving mutants.
"""

from __future__ import annotations

import argparse
import collections
import re
import subprocess
import sys
from pathlib import Path

KILLED = ("killed", "timeout")
_LINE = re.compile(r"^\s*(?P<name>[\w.ǁ]+__mutmut_\d+):\s*(?P<status>.+?)\s*$")


def parse(text: str) -> list[tuple[str, str, str]]:
    """``(module, mutant name, status)`` of every result line of ``mutmut results --all true``."""
    out = []
    for line in text.splitlines():
        m = _LINE.match(line)
        if not m:
            continue
        name = m.group("name")
        module = re.split(r"\.x[_ǁ]", name, maxsplit=1)[0]
        out.append((module, name, m.group("status")))
    return out


def scores(rows) -> list[tuple[str, int, int, collections.Counter]]:
    """``(module, killed, total, status counts)`` per module, sorted by module."""
    by = collections.defaultdict(collections.Counter)
    for module, _name, status in rows:
        by[module][status] += 1
    out = []
    for module in sorted(by):
        c = by[module]
        out.append((module, sum(c[s] for s in KILLED), sum(c.values()) - c["skipped"], c))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mutmut", default="mutmut", help="mutmut executable")
    p.add_argument("--scores", type=Path, default=Path("mutation-scores.txt"))
    p.add_argument("--survivors", type=Path, default=Path("mutation-survivors.txt"))
    args = p.parse_args(argv)
    text = subprocess.run([args.mutmut, "results", "--all", "true"], capture_output=True, text=True).stdout
    rows = parse(text)
    table = scores(rows)
    lines = [f"{'module':48s} {'killed':>7s} {'total':>6s} {'score':>7s}  statuses"]
    for module, killed, total, c in table:
        pct = 100.0 * killed / total if total else float("nan")
        lines.append(f"{module:48s} {killed:7d} {total:6d} {pct:6.1f}%  " + ", ".join(f"{k} {v}" for k, v in sorted(c.items())))
    k_all = sum(t[1] for t in table)
    n_all = sum(t[2] for t in table)
    lines.append(f"{'all':48s} {k_all:7d} {n_all:6d} {100.0 * k_all / max(n_all, 1):6.1f}%")
    for path, body in ((args.scores, "\n".join(lines) + "\n"),
                       (args.survivors, "".join(f"{n}: {s}\n" for _m, n, s in rows if s not in KILLED + ("skipped",)))):
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(body)
        tmp.replace(path)  # never a half-written file
    print("\n".join(lines))
    print(f"wrote {args.scores} and {args.survivors}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
