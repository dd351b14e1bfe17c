"""``spinlin sweep``: a resumable grid / Monte Carlo sweep (:mod:`spinlin.studies.sweep`).

The sweep's ``inputs`` (stored in its manifest and fingerprint) are the study, the vehicle (catalogue
name or absolute path), the SHA-256 of the vehicle's parameters
(:func:`~spinlin.studies.sweep_studies.vehicle_fingerprint`), the ``--param`` specs as given and the
repeat count: ``--resume`` with any of them changed -- e.g. the vehicle file edited after a kill --
is refused naming what changed.  For a vehicle file every point also carries ``vehicle_sha256``, so
the point function fails the points evaluated after the file changes during the run (rather than
computing them for another vehicle).  A grid whose points and records would not fit in memory is
refused before it is built.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any, Sequence

import numpy as np

from ..model.catalogue import CATALOGUE, get_vehicle
from .common import PROG, refuse_multicopter

__all__ = ["STRING_PARAMS", "BYTES_PER_POINT", "parse_sweep_param", "sweep_from_args", "run_sweep_cmd"]

#: ``--param`` names whose values are strings, not numbers.
STRING_PARAMS = ("gyro", "thrust_speed", "analysis")
#: Driver memory per point [bytes] of each study, for the up-front size check: the point dicts
#: (grid, sweep copy, encoded copy), the record text (kept for the table) and the decoded record.
#: Measured with ``tracemalloc`` (4 grid axes, 5 repeats): 4.2 kB (monospinner) to 4.5 kB
#: (bernardes2023) per saturation point and 5.3 to 5.7 kB per montecarlo point with ``ok``
#: records; a failed record (with its traceback) adds about 2.2 kB; rounded up.
BYTES_PER_POINT = {"saturation": 8000, "montecarlo": 10000}


def _parse_spec(item: str, allowed: Sequence[str]) -> tuple[str, Any]:
    """Validate ``NAME=SPEC``: (name, list of values) or (name, (start, stop, num)) for a range."""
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
        return name, (start, stop, num)
    return name, [number(s) for s in spec.split(",")]


def _axis_length(spec: Any) -> int:
    return spec[2] if isinstance(spec, tuple) else len(spec)


def _axis_values(spec: Any) -> list:
    return [float(x) for x in np.linspace(*spec)] if isinstance(spec, tuple) else spec


def parse_sweep_param(item: str, allowed: Sequence[str]) -> tuple[str, list]:
    """``NAME=start:stop:num`` / ``NAME=v1,v2`` / ``NAME=v`` -> (name, values).

    Raises
    ------
    ValueError
        Naming ``--param`` and the item: bad syntax, unknown name, a value that is not a
        finite number, a range count that is not an integer >= 1.
    """
    name, spec = _parse_spec(item, allowed)
    return name, _axis_values(spec)


def _check_text_options(args: argparse.Namespace) -> None:
    if args.repeat < 1:
        raise ValueError(f"--repeat = {args.repeat} must be >= 1")
    if args.seed < 0:
        raise ValueError(f"--seed = {args.seed} must be >= 0")
    if not args.out.strip():
        raise ValueError(f"--out = {args.out!r} must name a directory (an empty path would write the sweep into "
                         "the current directory)")
    if args.name is not None and not args.name.strip():
        raise ValueError(f"--name = {args.name!r} must be a non-empty sweep name (or omit it for STUDY-VEHICLE)")


def sweep_from_args(args: argparse.Namespace):
    """The :class:`~spinlin.studies.sweep.Sweep` of the options, and its grid axes.

    Raises
    ------
    ValueError
        Naming the option: bad ``--repeat`` / ``--seed`` / ``--out`` / ``--name`` / ``--param``,
        an unknown or invalid vehicle, or a grid too large for memory (with the estimate).
    """
    from ..studies.sweep import Sweep, check_memory, grid_points
    from ..studies.sweep_studies import STUDIES, STUDY_PARAMS, vehicle_fingerprint

    _check_text_options(args)
    vehicle = args.vehicle
    resolved = get_vehicle(vehicle)  # unknown / invalid -> error before writing
    refuse_multicopter(resolved, "--vehicle", vehicle, what="the sweep studies handle")
    vehicle_sha256 = vehicle_fingerprint(resolved)
    is_file = vehicle not in CATALOGUE
    if is_file:
        vehicle = os.path.abspath(vehicle)  # workers may run elsewhere
    specs: dict[str, Any] = {}
    for item in args.param:
        name, spec = _parse_spec(item, STUDY_PARAMS[args.study])
        if name in specs:
            raise ValueError(f"--param {name!r} given twice")
        specs[name] = spec
    n_points = math.prod(_axis_length(s) for s in specs.values()) * args.repeat
    check_memory(n_points, BYTES_PER_POINT[args.study], "the grid (--param) x --repeat")
    axes = {k: _axis_values(s) for k, s in specs.items()}
    base = {"vehicle": vehicle, **({"vehicle_sha256": vehicle_sha256} if is_file else {})}
    points = [dict(p) for p in grid_points(base, **axes) for _ in range(args.repeat)]
    name = args.name or f"{args.study}-{os.path.splitext(os.path.basename(args.vehicle))[0]}"
    inputs = {"study": args.study, "vehicle": vehicle, "vehicle_sha256": vehicle_sha256, "grid": list(args.param),
              "repeat": args.repeat}
    return Sweep(name, STUDIES[args.study], points, seed=args.seed, inputs=inputs), axes


def _mismatch_notes(spec) -> dict[str, str]:
    """What each changed manifest field means, for the ``--resume`` refusal."""
    vehicle = spec.inputs.get("vehicle", "")
    return {
        "inputs.vehicle_sha256": ("the vehicle file was edited" if vehicle not in CATALOGUE
                                  else "the catalogue vehicle changed (another spinlin version)"),
        "inputs.vehicle": "another --vehicle", "inputs.study": "another --study", "inputs.grid": "other --param axes",
        "inputs.repeat": "another --repeat", "seed": "another --seed", "name": "another --name",
        "spinlin_version": "written by another spinlin version",
    }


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
    from ..studies.sweep_records import SweepMismatchError

    spec, axes = sweep_from_args(args)
    if args.retry_failed and not args.resume:
        raise ValueError("--retry-failed needs --resume")
    executor = make_executor(args.workers, args.dask_scheduler)
    try:
        res = run_sweep(spec, args.out, executor=executor, resume=args.resume,
                        retry_failed=args.retry_failed, quiet=args.quiet)
    except SweepMismatchError as exc:
        raise exc.with_notes(_mismatch_notes(spec)) from None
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
