"""Benchmark: closed-loop simulation throughput (vehicle-steps per second).

Monospinner under the continuous LQR at 1 kHz, RK4 plant at 1 ms, noise off and on, for
batches N = 1, 200, 2000 (default 10 s), with the compiled kernel
(:mod:`spinlin.sim.kernels`) and, for comparison, a per-vehicle Python loop over the
numpy backend of the same model (measured on a few vehicles over a shorter run and
reported per vehicle-step).  Prints the ratios measured in this run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from spinlin.model.catalogue import monospinner
from spinlin.model.state import RATES
from spinlin.sim.controllers.factory import make_controller
from spinlin.analysis.frames import hover_state
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.saturation import NoiseModel
from spinlin.sim.simulation import SimOptions, simulate

NOISE = NoiseModel()  # SPEC §5 defaults


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batches", type=int, nargs="+", default=[1, 200, 2000], help="batch sizes N")
    p.add_argument("--duration", type=float, default=10.0, help="simulated time per run [s]")
    p.add_argument("--loop-vehicles", type=int, default=3, help="vehicles in the per-vehicle numpy loop")
    p.add_argument("--loop-duration", type=float, default=1.0, help="simulated time of the loop runs [s]")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--noise", choices=["on", "off", "both"], default="both",
                   help=f"sensor noise (SPEC §5 sigmas) and actuator noise {NOISE.sigma_actuator:g} N on or off")
    return p.parse_args(argv)


def _setup(seed: int, n: int):
    v = monospinner()
    h = solve_hover(v)
    ctrl = make_controller("lqr", v, h)
    rng = np.random.default_rng(seed)
    x0 = np.tile(hover_state(h, 0.0), (n, 1))
    x0[:, RATES] *= 1 + 0.05 * rng.standard_normal((n, 1))
    return v, ctrl, x0, NOISE.sensor()


def main(argv=None) -> int:
    args = parse_args(argv)
    v, ctrl, x0, sensor = _setup(args.seed, 1)
    simulate(v, ctrl, x0, 0.01, rng=0, sensor=sensor)  # compile the kernel
    steps = int(round(args.duration / 1e-3))
    rows = []
    modes = ["off", "on"] if args.noise == "both" else [args.noise]
    for noise in modes:
        for n in args.batches:
            v, ctrl, x0, sensor = _setup(args.seed, n)
            opts = SimOptions(record_every=100, record_measured=False)
            kw = dict(sensor=sensor, actuator=NOISE.actuator()) if noise == "on" else {}
            t0 = time.perf_counter()
            r = simulate(v, ctrl, x0, args.duration, rng=args.seed, options=opts, **kw)
            dt = time.perf_counter() - t0
            rows.append((noise, n, n * steps / dt, dt, int(np.sum(r.status == 0))))
    # per-vehicle Python loop over the numpy backend
    v, ctrl, x0, sensor = _setup(args.seed, args.loop_vehicles)
    t0 = time.perf_counter()
    for i in range(args.loop_vehicles):
        simulate(v, ctrl, x0[i], args.loop_duration, rng=args.seed + i, sensor=sensor,
                 actuator=NOISE.actuator(), options=SimOptions(record_every=100, record_measured=False),
                 backend="numpy")
    loop_rate = args.loop_vehicles * int(round(args.loop_duration / 1e-3)) / (time.perf_counter() - t0)
    print(f"simulation throughput (monospinner LQR, RK4 1 ms, 1 kHz control, {args.duration:g} s)")
    print(f"{'noise':>5} {'N':>6} {'vehicle-steps/s':>16} {'wall [s]':>9} {'completed':>9} {'ratio to loop':>14}")
    for noise, n, rate, dt, ok in rows:
        print(f"{noise:>5} {n:>6} {rate:>16.3e} {dt:>9.2f} {ok:>9} {rate / loop_rate:>14.1f}")
    print(f"per-vehicle numpy loop: {loop_rate:.3e} vehicle-steps/s ({args.loop_vehicles} vehicles x {args.loop_duration:g} s)")
    target = 2e6
    for noise, n, rate, _, _ in rows:
        if n == max(args.batches):
            print(f"target >= {target:.0e} vehicle-steps/s at N = {n} (noise {noise}): "
                  f"{'met' if rate >= target else 'NOT met'} ({rate:.3e})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
