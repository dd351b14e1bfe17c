"""Throughput of the saturation analysis (Zhang2019 Sec. 5.2.1, (46)-(54)) over N design points.

Two paths, measured in the same run and alternated (``--repeats`` rounds each), so that their
ratio is not distorted by a different machine load:

1. **batch**: ``spinlin.analysis.batch.saturation.saturation_batch`` on ``--n`` perturbed vehicles (hover ->
   linearise -> ZOH -> discrete LQR -> Kalman filter -> Lyapunov -> log-probabilities, all
   vectorised; hand-written doubling solvers);
2. **loop**: ``spinlin.analysis.saturation.saturation_analysis`` (python-control ``sample_system``, ``dlqr``,
   ``dlqe``, ``dlyap``) vehicle by vehicle, on the first ``--loop-n`` of the same vehicles (the
   loop costs ~20-50 ms per point, so it is timed on a subset and reported per point).

Reported: design points per second (median over the rounds) of both paths by wall clock and by
process CPU time (the machine is shared: CPU time shows the cost without waiting for a core),
their ratio, the batch stage breakdown, and the largest ``|log10 P_batch - log10 P_loop|`` on the
common points.  Targets: batch >= 2000 points/s and >= 10x the loop.

BLAS threads: unless set in the environment, ``OPENBLAS_NUM_THREADS`` / ``OMP_NUM_THREADS`` /
``MKL_NUM_THREADS`` are set to 1 before numpy is imported (all matrices are <= 24 x 24;
multithreaded OpenBLAS on this loaded 2-core machine only adds overhead).

Usage::

    python analyses/bench_saturation.py --n 2000 --seed 1 [--loop-n 100] [--repeats 3] [--profile] [--json out.json]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported (see module docstring)

import numpy as np  # noqa: E402

from spinlin.analysis.batch.saturation import saturation_batch  # noqa: E402
from spinlin.model.catalogue import bernardes2023, monospinner  # noqa: E402
from spinlin._io import atomic_write_text  # noqa: E402
from spinlin.errors import SpinlinError  # noqa: E402
from spinlin.studies.perturb import perturb_vehicles  # noqa: E402
from spinlin.analysis.saturation import NoiseModel, saturation_analysis  # noqa: E402

TARGET_RATE = 2000.0  # design points per second
TARGET_SPEEDUP = 10.0
VEHICLES = {"monospinner": monospinner, "bernardes2023": bernardes2023}


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=2000, help="design points in the batch (default 2000)")
    p.add_argument("--seed", type=int, default=1, help="seed of the perturbations (default 1)")
    p.add_argument("--loop-n", type=int, default=100, help="points timed in the per-point loop (default 100, <= --n)")
    p.add_argument("--repeats", type=int, default=3, help="alternating rounds of both paths (default 3)")
    p.add_argument("--vehicle", choices=sorted(VEHICLES), default="monospinner", help="base vehicle (default monospinner)")
    p.add_argument("--perturbation", type=float, default=0.1,
                   help="relative half-width of the inertia / mass / drag perturbations (default 0.1)")
    p.add_argument("--sigma-actuator", type=float, default=NoiseModel().sigma_actuator,
                   help="actuator noise [N] (default: SPEC §5, 0.1)")
    p.add_argument("--profile", action="store_true", help="print the cProfile top 20 of one batch run")
    p.add_argument("--json", type=Path, default=None, help="write the measured numbers to this JSON file")
    args = p.parse_args(argv)
    if args.n < 1 or args.repeats < 1 or args.loop_n < 1:
        p.error("--n, --loop-n and --repeats must be >= 1")
    if args.loop_n > args.n:
        p.error("--loop-n must be <= --n")
    if not 0 <= args.perturbation < 1:
        p.error("--perturbation must be in [0, 1)")
    if not args.sigma_actuator > 0:
        p.error("--sigma-actuator must be > 0")
    return args


def perturbed(base, n: int, seed: int, rel: float):
    """``n`` copies of ``base`` with principal moments, mass and drag x U[1-rel, 1+rel] and principal axes turned
    slightly (rigid bodies; :func:`spinlin.studies.perturb.perturb_vehicles`, ``'principal'`` rule)."""
    return perturb_vehicles(base, n, rel, np.random.default_rng(seed))


def library_loop(vehicles, noise) -> np.ndarray:
    """``saturation_analysis`` point by point; failed points give NaN (as the batch flags them)."""
    out = np.full(len(vehicles), np.nan)
    for i, v in enumerate(vehicles):
        try:
            out[i] = saturation_analysis(v, noise).log10_p
        except SpinlinError:
            pass
    return out


def _timed(fn, *args):
    w, c = time.perf_counter(), time.process_time()
    res = fn(*args)
    return res, time.perf_counter() - w, time.process_time() - c


def _loadavg() -> str:
    try:
        return "/".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover
        return "n/a"


def main(argv=None) -> dict:
    args = parse_args(argv)
    noise = NoiseModel(sigma_actuator=args.sigma_actuator)
    vehicles = perturbed(VEHICLES[args.vehicle](), args.n, args.seed, args.perturbation)
    sub = vehicles[: args.loop_n]
    saturation_batch(vehicles[: min(10, args.n)], noise)  # warm-up (numba kernel, imports)
    library_loop(sub[:2], noise)
    load_before = _loadavg()
    bw, bc, lw, lc = [], [], [], []
    stages = []
    res = lp = None
    for _ in range(args.repeats):
        res, w, c = _timed(lambda: saturation_batch(vehicles, noise, timing=True))
        bw.append(w)
        bc.append(c)
        stages.append(res.stage_times)
        lp, w, c = _timed(library_loop, sub, noise)
        lw.append(w)
        lc.append(c)
    n, nl = args.n, args.loop_n
    rate = {"batch_wall": n / np.median(bw), "batch_cpu": n / np.median(bc),
            "loop_wall": nl / np.median(lw), "loop_cpu": nl / np.median(lc)}
    ratio_wall = rate["batch_wall"] / rate["loop_wall"]
    ratio_cpu = rate["batch_cpu"] / rate["loop_cpu"]
    st = {k: float(np.median([s[k] for s in stages])) / n * 1e6 for k in stages[0]}
    bl = res.log10_p[: nl]
    both = np.isfinite(bl) & np.isfinite(lp)
    max_diff = float(np.max(np.abs(bl[both] - lp[both]))) if both.any() else float("nan")
    same_fail = bool(np.array_equal(np.isfinite(bl), np.isfinite(lp)))

    print(f"saturation analysis (Zhang2019 (46)-(54)): {args.vehicle} +-{100 * args.perturbation:g} %, seed {args.seed}, "
          f"actuator sigma {args.sigma_actuator} N; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}, "
          f"load average {load_before} -> {_loadavg()}")
    print(f"batch  ({n} points, {args.repeats} rounds): {rate['batch_wall']:8.0f} points/s wall, "
          f"{rate['batch_cpu']:8.0f} points/s CPU   [target >= {TARGET_RATE:.0f}: "
          f"{'PASS' if rate['batch_wall'] >= TARGET_RATE else 'FAIL'}]")
    print(f"loop   ({nl} points, saturation_analysis): {rate['loop_wall']:8.1f} points/s wall, {rate['loop_cpu']:8.1f} points/s CPU")
    print(f"ratio  batch / loop: x{ratio_wall:.1f} wall, x{ratio_cpu:.1f} CPU   [target >= {TARGET_SPEEDUP:.0f}: "
          f"{'PASS' if ratio_wall >= TARGET_SPEEDUP else 'FAIL'}]")
    print("batch stages per point [us]: " + ", ".join(f"{k} {v:.1f}" for k, v in st.items()))
    print(f"points ok: batch {int(res.ok.sum())}/{n}; on the loop's {nl} points same failures: {same_fail}, "
          f"max |log10 P_batch - log10 P_loop| = {max_diff:.2e}; median log10 P = {np.nanmedian(res.log10_p):.3f}")
    if args.profile:
        pr = cProfile.Profile()
        pr.enable()
        saturation_batch(vehicles, noise)
        pr.disable()
        s = io.StringIO()
        pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(20)
        print(s.getvalue())
    out = {"n": n, "loop_n": nl, "seed": args.seed, "vehicle": args.vehicle, "rates": rate, "ratio_wall": ratio_wall,
           "ratio_cpu": ratio_cpu, "stages_us_per_point": st, "max_log10p_diff": max_diff, "same_failures": same_fail,
           "n_ok": int(res.ok.sum()), "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS"), "load": load_before,
           "pass_rate": bool(rate["batch_wall"] >= TARGET_RATE), "pass_ratio": bool(ratio_wall >= TARGET_SPEEDUP)}
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
