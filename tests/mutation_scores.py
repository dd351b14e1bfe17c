"""Per-module mutation scores from a mutmut run (``make mutation``; not a test module).

Reads ``mutmut results --all true`` (one line ``<module>.<x_function>__mutmut_<n>: <status>`` per
mutant), groups the mutants by module and writes a table of killed / total per module (a timeout
counts as killed; "no tests" and "survived" count against the score, as in mutmut's own score) and
the list of surviving mutants.  Mutants not run yet ("not checked") are left out of the total and
counted in the statuses column.

A full run takes many hours on two cores, so ``make mutation-sample`` runs a seeded stratified
sample instead: ``--sample N`` prints ``N`` mutant names per mutated module (all of a module with
fewer), the first ``N`` of a permutation drawn with ``random.Random(f"{seed}:{module}")`` from the mutants mutmut generated under ``mutants/``;
``--only FILE`` restricts the table to the names in ``FILE``.  The table then gives, per module, the
score of the sample with its 95 % Wilson interval (the uncertainty of the sampled estimate of the
module's score).
"""

from __future__ import annotations

import argparse
import collections
import re
import subprocess
import sys
from pathlib import Path

KILLED = ("killed", "timeout")
UNRUN = ("skipped", "not checked")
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
        out.append((module, sum(c[s] for s in KILLED), sum(c.values()) - sum(c[s] for s in UNRUN), c))
    return out


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion ``k / n`` (``(nan, nan)`` for ``n = 0``)."""
    if n <= 0:
        return float("nan"), float("nan")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * ((p * (1 - p) / n + z * z / (4 * n * n)) ** 0.5) / (1 + z * z / n)
    return centre - half, centre + half


def mutated_files(pyproject: Path) -> list[Path]:
    """Source files selected by ``[tool.mutmut] only_mutate`` of ``pyproject`` (globs expanded)."""
    import tomllib

    cfg = tomllib.loads(pyproject.read_text(encoding="utf-8"))["tool"]["mutmut"]
    root = pyproject.parent
    files = sorted({f for pat in cfg["only_mutate"] for f in root.glob(pat) if f.suffix == ".py"})
    return [f.relative_to(root) for f in files]


def sample_names(mutants_dir: Path, files: list[Path], n: int, seed: int) -> list[str]:
    """``n`` mutant names per file (all if fewer), seeded; names as ``mutmut results`` prints them."""
    import random

    out = []
    for f in files:
        path = mutants_dir / f
        if not path.exists():
            continue
        module = ".".join(f.with_suffix("").parts)
        module = module.removesuffix(".__init__")
        names = sorted(set(re.findall(r"def (x[_ǁ][\wǁ]*__mutmut_\d+)\(", path.read_text(encoding="utf-8"))))
        # A seeded permutation per module, cut after n: the sample does not depend on the file order,
        # and the samples of one seed are nested (the 20-sample is the start of the 40-sample).
        order = random.Random(f"{seed}:{module}").sample(names, len(names))
        pick = order[:n]
        out += [f"{module}.{name}" for name in sorted(pick)]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mutmut", default="mutmut", help="mutmut executable")
    p.add_argument("--scores", type=Path, default=Path("mutation-scores.txt"))
    p.add_argument("--survivors", type=Path, default=Path("mutation-survivors.txt"))
    p.add_argument("--sample", type=int, metavar="N", help="print N mutant names per module and exit")
    p.add_argument("--seed", type=int, default=2026, help="seed of --sample (default 2026)")
    p.add_argument("--only", type=Path, metavar="FILE", help="score only the mutants named in FILE")
    args = p.parse_args(argv)
    if args.sample is not None:
        if args.sample < 1:
            p.error(f"--sample = {args.sample}: must be >= 1")
        files = mutated_files(Path("pyproject.toml"))
        print("\n".join(sample_names(Path("mutants"), files, args.sample, args.seed)))
        return 0
    text = subprocess.run([args.mutmut, "results", "--all", "true"], check=False, capture_output=True,
                          text=True).stdout
    rows = parse(text)
    if args.only is not None:
        wanted = set(args.only.read_text(encoding="utf-8").split())
        rows = [r for r in rows if r[1] in wanted]
    table = scores(rows)
    lines = [f"{'module':48s} {'killed':>7s} {'total':>6s} {'score':>7s} {'95% interval':>14s}  statuses"]
    for module, killed, total, c in table:
        pct = 100.0 * killed / total if total else float("nan")
        lo, hi = wilson(killed, total)
        lines.append(f"{module:48s} {killed:7d} {total:6d} {pct:6.1f}% {100 * lo:5.1f}-{100 * hi:5.1f} %  "
                     + ", ".join(f"{k} {v}" for k, v in sorted(c.items())))
    k_all = sum(t[1] for t in table)
    n_all = sum(t[2] for t in table)
    lines.append(f"{'all':48s} {k_all:7d} {n_all:6d} {100.0 * k_all / max(n_all, 1):6.1f}%")
    for path, body in ((args.scores, "\n".join(lines) + "\n"),
                       (args.survivors, "".join(f"{n}: {s}\n" for _m, n, s in rows if s not in KILLED + UNRUN))):
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(body)
        tmp.replace(path)  # never a half-written file
    print("\n".join(lines))
    print(f"wrote {args.scores} and {args.survivors}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
