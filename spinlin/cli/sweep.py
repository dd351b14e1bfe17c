"""``spinlin sweep``: a resumable grid / Monte Carlo sweep (:mod:`spinlin.studies.sweep`)."""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any, Sequence

import numpy as np

from ..model.catalogue import get_vehicle
from .common import PROG

__all__ = ["STRING_PARAMS", "parse_sweep_param", "sweep_from_args", "run_sweep_cmd"]

#: ``--param`` names whose values are strings, not numbers.
STRING_PARAMS = ("gyro", "thrust_speed", "analysis")


def parse_sweep_param(item: str, allowed: Sequence[str]) -> tuple[str, list]:
    """``NAME=start:stop:num`` / ``NAME=v1,v2`` / ``NAME=v`` -> (name, values)."""
    name, sep, spec = item.partition("=")
    name = name.strip()
    if not sep or not name or not spec.strip():
        raise ValueError(f"--param {item!r}: expected NAME=start:stop:num, NAME=v1,v2,... or NAME=value")
    if name == "vehicle":
        raise ValueError("--param vehicle=...: give the vehicle with --vehicle")
    if name not in allowed:
        raise ValueError(f"--param {name!r}: unknown parameter; allowed: {', '.join(allowed)}")
    if name in STRING_PARAMS:
        return name, [s.strip() for s in spec.split(",")]

    def number(s: str) -> float:
        try:
            x = float(s)
        except ValueError:
            raise ValueError(f"--param {item!r}: {s.strip()!r} is not a number") from None
        if not math.isfinite(x):
            raise ValueError(f"--param {item!r}: {s.strip()!r} is not finite")
        return x

    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise ValueError(f"--param {item!r}: a range is start:stop:num")
        start, stop = number(parts[0]), number(parts[1])
        try:
            num = int(parts[2])
        except ValueError:
            raise ValueError(f"--param {item!r}: num = {parts[2].strip()!r} must be an integer >= 1") from None
        if num < 1:
            raise ValueError(f"--param {item!r}: num = {num} must be >= 1")
        return name, [float(x) for x in np.linspace(start, stop, num)]
    return name, [number(s) for s in spec.split(",")]


def sweep_from_args(args: argparse.Namespace):
    """The :class:`~spinlin.studies.sweep.Sweep` of the options, and its grid axes."""
    from ..studies.sweep import Sweep, grid_points
    from ..studies.sweep_studies import STUDIES, STUDY_PARAMS

    if args.repeat < 1:
        raise ValueError(f"--repeat = {args.repeat} must be >= 1")
    if args.seed < 0:
        raise ValueError(f"--seed = {args.seed} must be >= 0")
    vehicle = args.vehicle
    get_vehicle(vehicle)  # unknown name / invalid file -> error before anything is written
    if os.path.isfile(vehicle):
        vehicle = os.path.abspath(vehicle)  # workers may run elsewhere
    axes: dict[str, list] = {}
    for item in args.param:
        name, values = parse_sweep_param(item, STUDY_PARAMS[args.study])
        if name in axes:
            raise ValueError(f"--param {name!r} given twice")
        axes[name] = values
    points = [dict(p) for p in grid_points({"vehicle": vehicle}, **axes) for _ in range(args.repeat)]
    name = args.name or f"{args.study}-{os.path.splitext(os.path.basename(args.vehicle))[0]}"
    return Sweep(name, STUDIES[args.study], points, seed=args.seed), axes


def _summary_text(spec, args, res, executor, axes, failures) -> str:
    grid = " x ".join(f"{k}[{len(v)}]" for k, v in axes.items()) or "one point"
    lines = [
        f"sweep {spec.name} ({args.study}, {grid}{f' x {args.repeat} repeats' if args.repeat > 1 else ''}): "
        f"{res.n_points} points, {res.n_computed} computed, {res.n_resumed} resumed, {res.n_failed} failed; "
        f"{executor.describe()}, {res.seconds:.1f} s",
    ]
    for f in failures[:3]:
        lines.append(f"  failed point {f['index']}: {f['error']}")
    if len(failures) > 3:
        lines.append(f"  ... and {len(failures) - 3} more failed points (see the table)")
    lines.append(f"table: {res.table_path}")
    return "\n".join(lines)


def run_sweep_cmd(args: argparse.Namespace) -> tuple[dict, str]:
    """Run (or resume) the sweep; summarise counts, failures and the table path."""
    from ..studies.sweep import run_sweep
    from ..studies.sweep_executors import make_executor

    spec, axes = sweep_from_args(args)
    if args.retry_failed and not args.resume:
        raise ValueError("--retry-failed needs --resume")
    executor = make_executor(args.workers, args.dask_scheduler)
    try:
        res = run_sweep(spec, args.out, executor=executor, resume=args.resume,
                        retry_failed=args.retry_failed, quiet=args.quiet)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; the records written so far are kept: continue with --resume",
              file=sys.stderr)
        raise SystemExit(130) from None
    finally:
        executor.close()
    failures = [{"index": r["index"], "point": r["point"], "error": f"{r['error']['type']}: {r['error']['message']}"}
                for r in res.failed]
    out: dict[str, Any] = {
        "name": spec.name, "study": args.study, "out": str(res.out_dir), "table": str(res.table_path),
        "n_points": res.n_points, "n_computed": res.n_computed, "n_resumed": res.n_resumed,
        "n_failed": res.n_failed, "executor": executor.describe(), "seconds": res.seconds,
        "axes": {k: len(v) for k, v in axes.items()}, "repeat": args.repeat, "manifest": res.manifest,
        "failures": failures[:20],
    }
    return out, _summary_text(spec, args, res, executor, axes, failures)
