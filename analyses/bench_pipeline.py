"""Wall time of the design pipeline: hover -> linearise -> PBH -> LQR (Zhang2019 (11)-(12), (34)/(43),
Sec. 3.2.1, Sec. 4).

Three measurements in one run (so that their ratio is not distorted by a different machine load):

1. **single**: one monospinner through the library path (``spinlin.analysis.lqr.lqr_for_vehicle``: hover,
   reduced motor-augmented model (43), PBH, ``control.lqr``), repeated ``--single-repeats`` (>= 20)
   times, spread over the rounds below; target: median <= 5 ms.
2. **loop**: ``--n-batch`` perturbed monospinners (inertia, mass, drag x U[1 - p, 1 + p]) through the
   same library path in a plain Python loop.
3. **batch**: the same vehicles through ``spinlin.analysis.batch.pipeline.design_batch`` (vectorised numpy).

Loop and batch runs alternate (``--repeats`` each); medians are reported per vehicle, with the
batch stage breakdown and the largest gain difference between both paths.

BLAS threads: unless set in the environment, ``OPENBLAS_NUM_THREADS`` / ``OMP_NUM_THREADS`` /
``MKL_NUM_THREADS`` are set to 1 before numpy is imported.  All matrices here are tiny (<= 24 x 24);
a multi-threaded OpenBLAS on a loaded 2-core machine was measured to make the library path 4-6x
slower and erratic (``scipy.linalg.solve_triangular`` inside ``solve_continuous_are`` spiking to
~13 ms per call).  The setting used is printed.

Usage::

    python analyses/bench_pipeline.py --n-batch 1000 --repeats 3 --seed 1 [--profile] [--json out.json]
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

from spinlin.analysis.batch import pipeline as batch  # noqa: E402
from spinlin.model.catalogue import monospinner  # noqa: E402
from spinlin.model.dynamics import ModelParams  # noqa: E402
from spinlin._io import atomic_write_text  # noqa: E402
from spinlin.errors import SpinlinError  # noqa: E402
from spinlin.analysis.lqr import lqr_for_vehicle  # noqa: E402
from spinlin.studies.perturb import perturb_vehicles  # noqa: E402

TARGET_SINGLE_MS = 5.0


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n-batch", type=int, default=1000, help="number of perturbed monospinners (default 1000)")
    p.add_argument("--repeats", type=int, default=3, help="repeats of the loop and of the batch run (default 3)")
    p.add_argument("--single-repeats", type=int, default=50, help="repeats of the single-vehicle path (>= 20; default 50)")
    p.add_argument("--seed", type=int, default=1, help="seed of the perturbations (default 1)")
    p.add_argument("--perturbation", type=float, default=0.1, help="relative half-width p of the perturbations (default 0.1)")
    p.add_argument("--profile", action="store_true", help="print the cProfile top 15 of one batch run and one loop run")
    p.add_argument("--json", type=Path, default=None, help="write the measured numbers to this JSON file")
    args = p.parse_args(argv)
    if args.n_batch < 1 or args.repeats < 1:
        p.error("--n-batch and --repeats must be >= 1")
    if args.single_repeats < 20:
        p.error("--single-repeats must be >= 20")
    if not 0 <= args.perturbation < 1:
        p.error("--perturbation must be in [0, 1)")
    return args


def perturbed_monospinners(n: int, seed: int, rel: float):
    """``n`` monospinners with principal moments, mass and drag scaled by U[1-rel, 1+rel] and principal axes
    turned slightly (rigid bodies; :func:`spinlin.studies.perturb.perturb_vehicles`, ``'principal'`` rule)."""
    return perturb_vehicles(monospinner(), n, rel, np.random.default_rng(seed))


def library_loop(vehicles):
    """Library path vehicle by vehicle; failures are recorded as NaN gains (like the batch)."""
    K = []
    for v in vehicles:
        try:
            K.append(lqr_for_vehicle(v).K)
        except SpinlinError:
            K.append(np.full((1, 12), np.nan))
    return np.array(K)


def batch_stages(vehicles) -> dict:
    """One batch run (the steps of ``spinlin.analysis.batch.pipeline.design_batch``) with the wall time of each stage [s].

    ``hover`` includes stacking the parameters (``ModelParams.from_vehicles``)."""
    t = [time.perf_counter()]
    params = ModelParams.from_vehicles(vehicles)
    hov = batch.solve_hover_batch(vehicles, params=params)
    t.append(time.perf_counter())
    A, B = batch.linearize_batch(params, hov, reduced=True, motor=True)
    t.append(time.perf_counter())
    rep = batch.pbh_batch(A, B)
    t.append(time.perf_counter())
    Q, R = batch.zhang_costs_batch(batch.state_names(reduced=True, motor=True), 1)
    res = batch.lqr_batch(np.where(rep.stabilizable[:, None, None], A, np.nan), B, Q, R)
    t.append(time.perf_counter())
    d = np.diff(t)
    return {"hover": d[0], "linearize": d[1], "pbh": d[2], "lqr": d[3], "total": t[-1] - t[0], "K": res.K}


def _loadavg() -> str:
    try:
        return "/".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "n/a"


def _profile(fn, *args, top=15) -> str:
    pr = cProfile.Profile()
    pr.enable()
    fn(*args)
    pr.disable()
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(top)
    return s.getvalue()


def main(argv=None) -> dict:
    args = parse_args(argv)
    v = monospinner()
    lqr_for_vehicle(v)  # warm-up (imports, caches)
    single = []
    # the single-path repeats are spread over the rounds, so a burst of machine load does not
    # hit all of them at once
    blocks = np.array_split(np.arange(args.single_repeats), args.repeats)

    vehicles = perturbed_monospinners(args.n_batch, args.seed, args.perturbation)
    batch_stages(vehicles[: min(10, len(vehicles))])  # warm-up
    loop_t, batch_t, stages = [], [], []
    K_loop = K_batch = None
    for rnd in range(args.repeats):  # alternate, so all paths see the same machine load
        for _ in blocks[rnd]:
            t0 = time.perf_counter()
            lqr_for_vehicle(v)
            single.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        K_loop = library_loop(vehicles)
        loop_t.append(time.perf_counter() - t0)
        st = batch_stages(vehicles)
        K_batch = st.pop("K")
        batch_t.append(st["total"])
        stages.append(st)
    single_ms = 1e3 * float(np.median(single))
    single_min_ms = 1e3 * float(np.min(single))
    n = args.n_batch
    loop_ms = 1e3 * float(np.median(loop_t)) / n
    batch_ms = 1e3 * float(np.median(batch_t)) / n
    ok = np.isfinite(K_loop).all(axis=(1, 2)) & np.isfinite(K_batch).all(axis=(1, 2))
    same_fail = bool(np.array_equal(np.isfinite(K_loop).all(axis=(1, 2)), np.isfinite(K_batch).all(axis=(1, 2))))
    dK = (np.linalg.norm(K_batch[ok] - K_loop[ok], axis=(1, 2)) / np.linalg.norm(K_loop[ok], axis=(1, 2))).max() if ok.any() else np.nan
    stage_ms = {k: 1e3 * float(np.median([s[k] for s in stages])) / n for k in ("hover", "linearize", "pbh", "lqr")}

    print(f"pipeline: hover -> linearise (reduced, motor-augmented) -> PBH -> LQR; monospinner, seed {args.seed}; "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}, load average {_loadavg()}")
    print(f"single path (library, {args.single_repeats} repeats): median {single_ms:.3f} ms (min {single_min_ms:.3f} ms)  "
          f"[target <= {TARGET_SINGLE_MS:g} ms: {'PASS' if single_ms <= TARGET_SINGLE_MS else 'FAIL'}]")
    print(f"batch of {n} perturbed monospinners (+-{100 * args.perturbation:g} %), {args.repeats} alternating repeats:")
    print(f"  loop over library path : {loop_ms:.4f} ms per vehicle  (median total {1e3 * np.median(loop_t):.1f} ms)")
    print(f"  spinlin.analysis.batch.pipeline          : {batch_ms:.4f} ms per vehicle  (median total {1e3 * np.median(batch_t):.1f} ms)")
    print("    stages per vehicle: " + ", ".join(f"{k} {val:.4f} ms" for k, val in stage_ms.items()))
    print(f"  ratio batch/loop       : {batch_ms / loop_ms:.4f}  (speed-up x{loop_ms / batch_ms:.1f})")
    print(f"  designs: {int(ok.sum())}/{n} in both paths, same failures: {same_fail}, "
          f"max relative |K_batch - K_loop|_F = {dK:.2e}")
    if args.profile:
        print("\n--- cProfile, one batch run (tottime) ---")
        print(_profile(batch_stages, vehicles))
        print("--- cProfile, library loop over the first 100 vehicles (tottime) ---")
        print(_profile(library_loop, vehicles[:100]))
    out = {"single_ms": single_ms, "single_min_ms": single_min_ms, "loop_ms_per_vehicle": loop_ms, "batch_ms_per_vehicle": batch_ms,
           "ratio_batch_over_loop": batch_ms / loop_ms, "stage_ms_per_vehicle": stage_ms, "n_batch": n,
           "repeats": args.repeats, "single_repeats": args.single_repeats, "seed": args.seed,
           "max_rel_K_difference": float(dK), "same_failures": same_fail, "target_single_ms": TARGET_SINGLE_MS,
           "single_target_met": single_ms <= TARGET_SINGLE_MS,
           "openblas_num_threads": os.environ.get("OPENBLAS_NUM_THREADS"), "load_average": _loadavg()}
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
