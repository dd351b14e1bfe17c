"""``spinlin simulate MULTICOPTER``: one closed-loop flight of an N-propeller vehicle from (a perturbation of) its
min-power hover, on the nonlinear plant of :mod:`spinlin.sim.multicopter_sim` (issue #13).

Controllers: ``lqr`` (Zhang2019's LQR on the reduced motor-augmented L-frame model, exact state,
:class:`~spinlin.sim.multicopter_lframe_sim.LFrameLQRSim`), ``lqr-discrete`` (the 1 kHz LQR + Kalman filter
(46)-(50), :class:`~spinlin.sim.multicopter_lframe_sim.LFrameLQGSim`; SPEC §5 noise with ``--noise``) and
``cascade`` (Mueller2016's position loop and LQR on (27), :class:`~spinlin.sim.multicopter_sim.MulticopterSim`).
``--out`` / ``--figure`` are staged and published together, as for single-rotor vehicles
(:mod:`spinlin.cli.simulate`).
"""

from __future__ import annotations

import argparse
import math
import os

import numpy as np

from .._io import AtomicFiles
from ..analysis.multicopter_lframe import lframe_hover
from ..analysis.saturation import NoiseModel
from ..model.multicopter import Multicopter
from ..model.state import CL
from ..report.text import text_table
from .common import check_dt, num

__all__ = ["MC_CONTROLLERS", "MC_INITIAL_KEYS", "run_mc_simulate"]

#: Controllers of ``spinlin simulate`` for multicopters.
MC_CONTROLLERS = ("lqr", "lqr-discrete", "cascade")
#: ``--initial`` keys for multicopters: C/L deviations of Zhang2019 (32) (units of ``spinlin.analysis.frames``).
MC_INITIAL_KEYS = {"roll_deg": CL.PHI, "pitch_deg": CL.THETA, "yaw_deg": CL.PSI, "s_x": 0, "s_y": 1, "s_z": 2,
                   "v_x": 3, "v_y": 4, "v_z": 5, "p": 9, "q": 10, "r": 11}


def _x_cl(initial: dict) -> np.ndarray:
    bad = [k for k in initial if k not in MC_INITIAL_KEYS]
    if bad:
        raise ValueError(f"--initial {bad[0]}: not available for multicopters (keys: {', '.join(MC_INITIAL_KEYS)})")
    x = np.zeros(12)
    for k, val in initial.items():
        x[MC_INITIAL_KEYS[k]] = math.radians(val) if k.endswith("_deg") else val
    return x


def _check(args: argparse.Namespace, v: Multicopter) -> float:
    """Options that do not apply to a multicopter name themselves; returns the step [s]."""
    if args.controller not in MC_CONTROLLERS:
        raise ValueError(f"--controller {args.controller}: not available for the multicopter {v.name} "
                         f"(choose {', '.join(MC_CONTROLLERS)})")
    for opt, val in (("--kappa", args.kappa), ("--reference-code", args.reference_code or None)):
        if val is not None:
            raise ValueError(f"{opt} applies to --controller mnv of single-rotor vehicles only")
    if args.noise and args.controller != "lqr-discrete":
        raise ValueError(f"--noise applies to --controller lqr-discrete only for multicopters (not {args.controller})")
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration = {args.duration!r}: must be a finite number > 0 s")
    if args.seed < 0:
        raise ValueError(f"--seed = {args.seed}: the seed must be an integer >= 0")
    dt = check_dt(args.dt)
    return (1e-3 if args.controller == "lqr-discrete" else 2e-3) if dt is None else dt


def _fly(args: argparse.Namespace, v: Multicopter, h, hv, x0: np.ndarray, dt: float):
    """``(run, saturated fraction or None)`` of the chosen controller."""
    from ..sim.multicopter_lframe_sim import LFrameLQGSim, LFrameLQRSim
    from ..sim.multicopter_sim import Flight, MulticopterSim, hover_controller

    rec = max(1, int(round(0.01 / dt)))
    if args.controller == "lqr":
        return LFrameLQRSim(v, x0[None], hover=h, dt=dt).run(args.duration, record_every=rec), None
    if args.controller == "cascade":
        sim = MulticopterSim([Flight(plant=[(0.0, v)], control=[(0.0, hover_controller(v, h))], x0=x0)], dt=dt)
        return sim.run(args.duration, record_every=rec), None
    from ..analysis.saturation import saturation_analysis

    r = saturation_analysis(v, NoiseModel(), dt=dt, hover=h)
    sim = LFrameLQGSim(v, x0[None], r, hover=h, seed=args.seed, noisy=bool(args.noise))
    run, stats = sim.run(args.duration, record_every=rec)
    return run, float(stats["any"][0])


def run_mc_simulate(args: argparse.Namespace, v: Multicopter, initial: dict, stage) -> tuple[dict, str]:
    """Fly, summarise (status, tilt of the primary axis, position error, time at a thrust limit) and write
    ``--out`` (``t``, ``x``, ``thrusts``) / ``--figure``.

    Parameters
    ----------
    args : argparse.Namespace
        Of ``spinlin simulate``.
    v : Multicopter
    initial : dict
        Parsed ``--initial`` (keys :data:`MC_INITIAL_KEYS`).
    stage : callable
        ``stage(args, files) -> handles`` of :mod:`spinlin.cli.simulate` (checks and opens ``--out`` / ``--figure``).
    """
    from ..analysis.hover import solve_hover
    from ..model.attitude import spin_axis_tilt
    from ..sim.multicopter_lframe_sim import at_thrust_limit, cl_deviation, lframe_initial_state

    dt = _check(args, v)
    x_cl = _x_cl(initial)
    h = solve_hover(v)
    if not h.feasible:
        raise ValueError(f"{v.name}: the min-power hover needs thrusts {np.round(h.thrusts, 3).tolist()} N outside "
                         "[f_min, f_max]; no controller is designed for it")
    hv = lframe_hover(v, h)
    x0 = lframe_initial_state(v, hv, x_cl)
    run, sat = _fly(args, v, h, hv, x0, dt)
    X = run.x[0]
    ok = np.all(np.isfinite(X), axis=-1)
    tilt = np.degrees(spin_axis_tilt(hv.n_a_B, X[ok, 6:10]))
    pos = np.linalg.norm(cl_deviation(hv, X[ok])[:, CL.POSITION], axis=-1)
    at_lim = at_thrust_limit(v, run.thrusts[0][ok])
    out = {"vehicle": v.name, "kind": v.kind, "controller": args.controller, "noise": bool(args.noise),
           "seed": args.seed, "duration": args.duration, "dt": dt, "initial": initial,
           "status": "diverged" if run.diverged[0] else "ok", "final_tilt_deg": float(tilt[-1]),
           "max_tilt_deg": float(tilt.max()), "final_position_error": float(pos[-1]),
           "max_position_error": float(pos.max()), "at_limit_frequency": float(np.mean(at_lim)),
           "saturation_frequency": sat, "out": None, "figure": None}
    with AtomicFiles() as files:
        handles = stage(args, files)
        if "out" in handles:
            np.savez(handles["out"], t=run.t, x=X, thrusts=run.thrusts[0])
        if "figure" in handles:
            from ..report.plotting import plot_time_panels  # lazy: matplotlib only when a figure is asked for

            panels = [{"series": {"tilt of n": tilt}, "ylabel": "tilt [deg]"},
                      {"series": {"|delta s^C|": pos}, "ylabel": "position error [m]"}]
            plot_time_panels(run.t[ok], panels, handles["figure"], title=f"{v.name}, {args.controller}")
        files.commit()
    for opt in handles:
        out[opt] = os.path.abspath(getattr(args, opt))
    rows = [["status", out["status"], "-", "diverged: non-finite state or |omega| > 1e3 rad/s"],
            ["final tilt", num(out["final_tilt_deg"]), "deg", "primary axis n from the vertical at the end"],
            ["max tilt", num(out["max_tilt_deg"]), "deg", ""],
            ["final position error", num(out["final_position_error"]), "m", "|delta s^C| from the hover circle"],
            ["max position error", num(out["max_position_error"]), "m", ""],
            ["at a thrust limit", num(out["at_limit_frequency"]), "-", "fraction of the records"]]
    if sat is not None:
        rows.append(["saturation frequency", num(sat), "-", "periods with a command outside [f_min, f_max]"])
    head = (f"simulation of {v.name} (multicopter, {len(v.working)} of {v.n_propellers} propellers working) with "
            f"{args.controller}: {args.duration:g} s, RK4 at dt = {num(dt)} s"
            f"{', noise on (seed %d)' % args.seed if args.noise else ''}")
    lines = [head, text_table(["quantity", "value", "unit", "meaning"], rows)]
    lines += [f"wrote {out[k]}" for k in ("out", "figure") if out[k]]
    return out, "\n".join(lines)
