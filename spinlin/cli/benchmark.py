"""``spinlin benchmark``: LQR vs MNV benchmark scenarios (:mod:`spinlin.studies.scenarios`, issue #5)."""

from __future__ import annotations

import argparse
from typing import Any

from ..report import md_table

__all__ = ["run_benchmark"]


def _fmt_est(d: Any) -> str:
    from ..studies.stats import Estimate

    if isinstance(d, dict) and {"value", "low", "high", "n", "method"} <= set(d):
        return Estimate.from_dict(d).format(".3g")
    if isinstance(d, float):
        return f"{d:.4g}"
    return str(d)


def run_benchmark(args: argparse.Namespace) -> tuple[dict, str]:
    """Run the scenarios; one markdown table of summary rows (value [95 % interval]) per scenario."""
    from ..studies.scenarios import run_scenarios

    names = args.scenario or ["recovery"]
    plants = tuple(dict.fromkeys(args.plant or ["complete", "reference"]))
    res = run_scenarios(names, args.size, seed=args.seed, plants=plants)
    out = {k: {"config": v["config"], "rows": v["rows"]} for k, v in res.items()}
    lines = []
    for k, v in res.items():
        lines.append(f"scenario {k} (size {args.size}, seed {args.seed}); value [95 % interval]")
        keys = list(dict.fromkeys(kk for r in v["rows"] for kk in r))
        lines.append(md_table(keys, [[_fmt_est(r.get(kk, "")) for kk in keys] for r in v["rows"]]).rstrip())
    return out, "\n".join(lines)
