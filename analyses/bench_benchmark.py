#!/usr/bin/env python
"""Benchmark of the LQR-vs-MNV batch machinery: one grouped controller evaluation per control period
(:class:`spinlin.sim.controllers.mnv.GroupedMNV`, :class:`spinlin.sim.controllers.lqr_control.GroupedLQR`) against
the per-gain controllers stacked in a :class:`spinlin.sim.controllers.wrappers.StackedController`, on the gain
grid of the fairness scenario.  Prints the ratios measured in this run (no assertions)::

    python analyses/bench_benchmark.py [--draws 4] [--duration 2.0]
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from spinlin.studies.benchmark import PLANTS, build_controller, run_batch, tilted_states
from spinlin.sim.controllers.wrappers import StackedController
from spinlin.studies.scenarios import SIZES, gain_specs
from spinlin.sim.simulation import SimOptions, simulate


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="bench_benchmark", description=__doc__.split("\n\n")[0])
    p.add_argument("--draws", type=int, default=4, help="initial conditions per gain (default 4)")
    p.add_argument("--duration", type=float, default=2.0, help="simulated time [s] (default 2)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    plant = PLANTS["complete"]
    specs = gain_specs(SIZES["quick"])
    n = args.draws
    rng = np.random.default_rng(1)
    x0 = tilted_states(plant.hover(), np.full(n, math.radians(60.0)), rng.uniform(-3, 3, n), np.ones(n),
                       rng.uniform(0, 6, n))
    y = np.tile(x0, (len(specs), 1))
    # controller evaluation alone
    run_batch(plant, specs, x0, 0.002)  # builds the designs, compiles/loads the kernel
    stacked = StackedController([(build_controller(s, plant), n) for s in specs])
    from spinlin.studies.benchmark import _controller_blocks  # the same blocks run_batch uses

    blocks = StackedController([(c, n * len(k)) for c, k in _controller_blocks(plant, specs, n, None, None)])
    res = {}
    for name, c in (("grouped", blocks), ("stacked", stacked)):
        st = c.initial_state(y.shape[0])
        c.command(0.0, y, st)
        reps = 200
        t0 = time.perf_counter()
        for k in range(reps):
            _, st = c.command(k * 1e-3, y, st)
        res[name] = (time.perf_counter() - t0) / reps
    print(f"gain grid: {len(specs)} controllers x {n} draws = {y.shape[0]} members")
    print(f"controller evaluation per period: grouped {res['grouped'] * 1e3:.3f} ms, stacked per-gain "
          f"{res['stacked'] * 1e3:.3f} ms -> {res['stacked'] / res['grouped']:.1f}x")
    # whole simulation
    t0 = time.perf_counter()
    run_batch(plant, specs, x0, args.duration)
    t_g = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate(plant.vehicle(), stacked, y, args.duration, options=SimOptions(record_every=10, record_measured=False))
    t_s = time.perf_counter() - t0
    steps = y.shape[0] * args.duration / 1e-3
    print(f"closed loop {args.duration:g} s: grouped {t_g:.2f} s ({steps / t_g:.3g} vehicle-steps/s), stacked "
          f"{t_s:.2f} s ({steps / t_s:.3g} vehicle-steps/s) -> {t_s / t_g:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
