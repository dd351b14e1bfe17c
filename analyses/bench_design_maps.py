#!/usr/bin/env python
"""Benchmark: the Fig. 7 Monte Carlo grid (Zhang2019 Sec. 5.2.2) at 15 x 15 points x 200 vehicles x 10 s.

Runs :func:`spinlin.studies.design_maps.hover_grid` and :func:`spinlin.studies.design_maps.montecarlo_grid` over the
default design extent (one grouped simulation per grid row: ``GroupedDiscreteLQRKalman`` flies one
nominal design per point, 200 perturbed vehicles each, RK4 at 1 ms, noise on) on local worker
processes, and prints the wall times and the throughput in vehicle-steps per second.  Target:
the full default run within 5 minutes on a 2-core machine.  Smaller runs::

    python analyses/bench_design_maps.py --grid 5 --vehicles 50 --duration 2
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from spinlin.studies import design_maps as dm
from spinlin.studies.sweep_executors import default_workers, make_executor

TARGET_S = 300.0


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grid", type=int, default=15, help="points per axis (default 15)")
    p.add_argument("--vehicles", type=int, default=dm.N_VEHICLES, help="perturbed vehicles per point (default 200)")
    p.add_argument("--duration", type=float, default=dm.DURATION, help="simulated time [s] (default 10)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all CPUs; 1 = serial)")
    p.add_argument("--dask-scheduler", default=None, help="dask.distributed scheduler address")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    a = p.parse_args(argv)
    if a.grid < 2 or a.vehicles < 1 or not a.duration > 0:
        p.error("--grid must be >= 2, --vehicles >= 1, --duration > 0")
    return a


def main(argv=None) -> int:
    args = parse_args(argv)
    xs, ys = dm.grid_axes(0, n=args.grid)
    ex = make_executor(args.workers, args.dask_scheduler)
    try:
        t0 = time.perf_counter()
        hg = dm.hover_grid(xs, ys, executor=ex, quiet=args.quiet)
        t_hover = time.perf_counter() - t0
        t1 = time.perf_counter()
        mc, _ = dm.montecarlo_grid(hg, seed=args.seed, n_vehicles=args.vehicles, duration=args.duration,
                                   executor=ex, quiet=args.quiet)
        t_mc = time.perf_counter() - t1
    finally:
        ex.close()
    total = t_hover + t_mc
    n_steps = int(round(args.duration / dm.DT))
    sim = mc.status == "ok"
    nominal = int(np.count_nonzero(sim)) * args.vehicles * n_steps
    fv = mc.failures[sim]
    print(f"Fig. 7 grid benchmark: {args.grid} x {args.grid} points x {args.vehicles} vehicles x {args.duration:g} s "
          f"({ex.describe()}, {default_workers()} CPUs available)")
    print(f"  hover grid (continuation)    {t_hover:8.1f} s   ({hg.summary()['n_exists']} of {xs.size * ys.size} "
          "points with a hover)")
    print(f"  Monte Carlo                  {t_mc:8.1f} s   ({int(np.count_nonzero(sim))} points simulated, "
          f"{nominal:.3e} vehicle-steps scheduled, {mc.vehicle_steps:.3e} simulated)")
    print(f"  total wall time              {total:8.1f} s")
    print(f"  throughput                   {nominal / t_mc:.3e} vehicle-steps/s scheduled "
          f"({mc.vehicle_steps / t_mc:.3e} simulated; members leaving {dm.EXIT_RADIUS:g} m stop early)")
    if fv.size:
        print(f"  failures per point           min {int(fv.min())}, median {np.median(fv):g}, max {int(fv.max())} "
              f"of {args.vehicles}")
    full = args.grid == 15 and args.vehicles == dm.N_VEHICLES and args.duration == dm.DURATION
    if full:
        print(f"target <= {TARGET_S:.0f} s: {'met' if total <= TARGET_S else 'NOT met'} ({total:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
