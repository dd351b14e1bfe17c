"""``spinlin simulate --reference-yaml FILE [--no-noise]``: a parameter file of the reference simulator.

The file (:mod:`spinlin.model.reference_yaml`) sets the vehicle, the MNV law as coded, the initial
state, the goal schedule, the step and the noise; :func:`spinlin.sim.reference_run.run_reference`
flies it with the SPEC §7 configuration.  The options that would contradict the file are refused;
``--duration`` only shortens the run (the goal schedule stays the file's); ``--seed`` seeds the
noise (the simulator's own noise is unseeded ``numpy.random``; spinlin draws the same
distributions from ``numpy.random.default_rng(seed)``).  Outputs follow ``spinlin simulate``
(``--out`` / ``--figure`` all-or-nothing, :mod:`spinlin.cli.simulate`).
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from .._io import AtomicFiles
from ..errors import InputError
from ..model.attitude import tilt_angle
from ..report.text import text_table
from .common import num
from .parser import DefaultValue

__all__ = ["run_reference_yaml"]

#: Options of ``simulate`` that the file decides (dest, option as typed).
_REFUSED = (("vehicle", "VEHICLE"), ("controller", "--controller"), ("kappa", "--kappa"),
            ("reference_code", "--reference-code"), ("dt", "--dt"), ("initial", "--initial"), ("noise", "--noise"),
            ("gyro", "--gyro"), ("thrust_speed", "--thrust-speed"))


def _check(args: argparse.Namespace) -> float | None:
    """Refuse the options the file decides; return ``--duration`` [s] if typed (else None: the file's run)."""
    for dest, opt in _REFUSED:
        if getattr(args, dest, None) not in (None, False, []):
            what = "the file sets the vehicle, controller, step, initial state and noise"
            raise ValueError(f"{opt} cannot be combined with --reference-yaml ({what}; --no-noise turns its noise "
                             "off)")
    if args.seed < 0:
        raise ValueError(f"--seed = {args.seed}: the seed must be an integer >= 0")
    if isinstance(args.duration, DefaultValue):
        return None
    if not (np.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration = {args.duration!r}: must be a finite number > 0 s")
    return float(args.duration)


def _summary(args: argparse.Namespace, run, res) -> dict:
    """The JSON object of the run (``out`` / ``figure`` filled in once written)."""
    from ..sim.metrics import at_limit_fraction
    from ..sim.simulation import ExitStatus

    cfg = run.config
    x = res.x[0]
    ok = np.all(np.isfinite(x), axis=-1)
    tilt = np.degrees(tilt_angle(x[ok, 6:10]))
    sched = run.controller.m_bar
    last = int(np.nonzero(ok)[0][-1])
    goal = sched(res.t[last])
    m_end = res.m()[0][last]
    return {
        "vehicle": run.vehicle.name, "kind": run.vehicle.kind, "controller": "mnv", "gyro": run.vehicle.gyro,
        "reference_yaml": os.path.abspath(args.reference_yaml), "reference_code": True,
        "order": cfg.order, "kappa": run.controller.kappa, "gains": {"P": list(cfg.P), "Kp": cfg.Kp, "Kd": cfg.Kd,
                                                                   "Ki": cfg.Ki, "window": cfg.window},
        "noise": run.noise and cfg.noisy, "noise_in_file": cfg.noisy, "seed": args.seed,
        "duration": run.duration, "file_duration": cfg.duration, "dt": run.options.dt,
        "integrator": run.options.integrator, "controller_period": run.controller.period,
        "n_goals": int(len(sched.starts)), "goal_starts_s": [float(k * cfg.dt) for k in sched.starts],
        "impulse_times_s": [float((k + 1) * cfg.dt) for k in run.disturbances.impulse_steps],
        "status": ExitStatus(int(res.status[0])).name.lower(), "t_end": float(res.t_end[0]),
        "final_tilt_deg": float(tilt[-1]), "max_tilt_deg": float(tilt.max()),
        "final_goal_error": float(np.linalg.norm(m_end - goal)), "final_goal": goal.tolist(),
        "saturation_frequency": float(res.saturation_frequency[0]),
        "at_limit_frequency": at_limit_fraction(run.vehicle, res, run.controller),
        "n_control_steps": int(res.n_control_steps), "n_records": int(len(res.t)),
        "notes": cfg.notes(), "out": None, "figure": None,
    }


def _rows(out: dict) -> list[list[str]]:
    return [
        ["status", out["status"], "-", "exit status (completed, diverged, over_spin: |omega| > 10 Omega_h)"],
        ["t_end", num(out["t_end"]), "s", "time the run stopped"],
        ["final_tilt", num(out["final_tilt_deg"], 4), "deg", "body z vs z_E at t_end"],
        ["max_tilt", num(out["max_tilt_deg"], 4), "deg", "largest tilt of body z"],
        ["final_goal_error", num(out["final_goal_error"], 4), "-", "|m - m_bar| at t_end (goal of that time)"],
        ["saturation_frequency", num(out["saturation_frequency"], 4), "-",
         "fraction of control steps with the tilt limit or the rotor band active"],
    ]


def run_reference_yaml(args: argparse.Namespace) -> tuple[dict, str]:
    """Fly ``args.reference_yaml``; summarise (and write ``--out`` / ``--figure``) as ``spinlin simulate``.

    Raises
    ------
    ValueError, OSError
        A refused option combination, the file's errors (naming the key), unwritable outputs; all
        before anything is written.
    """
    from ..model.reference_yaml import load_reference_yaml
    from ..sim.reference_run import run_reference
    from .simulate import _stage_outputs, _writing

    stop_after = _check(args)
    probe = AtomicFiles()  # an unwritable destination fails now, not after the run
    try:
        _stage_outputs(args, probe)
    finally:
        probe.discard()
    cfg = load_reference_yaml(args.reference_yaml)
    try:
        res, run = run_reference(cfg, seed=args.seed, noise=not args.no_noise, stop_after=stop_after)
    except InputError as exc:
        if exc.field == "stop_after":
            raise ValueError(f"--duration = {args.duration!r}: {exc.rule}") from None
        raise
    out = _summary(args, run, res)
    with AtomicFiles() as files:
        handles = _stage_outputs(args, files)
        if "out" in handles:
            with _writing(f"--out {args.out!r}"):
                np.savez(handles["out"], **res.as_arrays())
        if "figure" in handles:
            from ..analysis.hover import solve_hover
            from ..report.plotting import plot_simulation

            with _writing(f"--figure {args.figure!r}"):
                plot_simulation(handles["figure"], run.vehicle, solve_hover(run.vehicle), res,
                                title=f"{os.path.basename(args.reference_yaml)}: reference code, status {out['status']}")
        with _writing(" and ".join(f"--{k} {getattr(args, k)!r}" for k in handles) or "outputs"):
            files.commit()
        for opt in handles:
            out[opt] = os.path.abspath(getattr(args, opt))
    noise = f"noise on (seed {args.seed})" if out["noise"] else ("noise off (--no-noise)" if cfg.noisy else "no noise")
    head = (f"reference simulator file {args.reference_yaml}: {run.vehicle.name} (gyro {run.vehicle.gyro}), MNV as "
            f"coded (order {cfg.order}), {out['n_goals']} goal(s), {num(run.duration)} s of {num(cfg.duration)} s, "
            f"explicit Euler at dt = {num(run.options.dt)} s, controller every step, {noise}")
    lines = [head, text_table(["quantity", "value", "unit", "meaning"], _rows(out))]
    lines += [f"note: {n}" for n in out["notes"]]
    lines += [f"wrote {out[k]}" for k in ("out", "figure") if out[k]]
    return out, "\n".join(lines)
