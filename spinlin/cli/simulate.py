"""``spinlin simulate``: one closed-loop run from (a perturbation of) the relaxed hover.

With ``--reference-yaml FILE`` the run is a parameter file of the public reference simulator
instead (:mod:`spinlin.cli.reference_yaml`).

The controllers come from :mod:`spinlin.sim.controllers.factory`, the initial state from
:func:`spinlin.analysis.frames.initial_state`, the noise from :class:`spinlin.model.noise.NoiseModel`, the
figure from :func:`spinlin.report.plotting.plot_simulation`; this module parses, checks and prints.

Outputs are all-or-nothing: ``--out`` and ``--figure`` are probed before the run starts (an
unwritable destination fails at once, leaving nothing), then written into temporary files beside
their destinations and renamed over them only when both were written
(:class:`spinlin._io.AtomicFiles`).  A command that exits 2 leaves no new or changed file;
``--out`` writes exactly the path given (``R.NPZ`` stays ``R.NPZ``) and reports it.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
from typing import Any, Sequence

import numpy as np

from .._io import AtomicFiles
from ..analysis.frames import INITIAL_KEYS, initial_state
from ..analysis.hover import HoverSolution, solve_hover
from ..analysis.saturation import NoiseModel
from ..errors import InputError
from ..model.attitude import spin_axis_tilt
from ..model.state import CL, QUATERNION
from ..model.multicopter import Multicopter
from ..model.vehicle import Vehicle
from ..report.text import text_table
from .common import check_dt, load_vehicle, num

__all__ = ["parse_initial", "build_simulation", "run_simulate"]


def parse_initial(items: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` strings -> dict (floats, ``tilt_axis`` a letter); ``ValueError`` names the bad item."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, val = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--initial {item!r}: expected KEY=VALUE (keys: {', '.join(INITIAL_KEYS)})")
        if key not in INITIAL_KEYS:
            raise ValueError(f"--initial {item!r}: unknown key {key!r} (keys: {', '.join(INITIAL_KEYS)})")
        if key in out:
            raise ValueError(f"--initial: key {key!r} given twice")
        if key == "tilt_axis":
            if val.strip().lower() not in ("x", "y"):
                raise ValueError(f"--initial tilt_axis={val!r}: must be x or y")
            out[key] = val.strip().lower()
            continue
        try:
            x = float(val)
        except ValueError:
            raise ValueError(f"--initial {item!r}: {val!r} is not a number") from None
        if not math.isfinite(x):
            raise ValueError(f"--initial {item!r}: the value must be finite")
        out[key] = x
    return out


def _check_options(args: argparse.Namespace) -> None:
    c = args.controller
    if args.kappa is not None and c != "mnv":
        raise ValueError(f"--kappa applies to --controller mnv only, not {c!r}")
    if args.reference_code and c != "mnv":
        raise ValueError(f"--reference-code applies to --controller mnv only, not {c!r}")
    if args.reference_code and args.kappa is not None:
        raise ValueError("--kappa cannot be combined with --reference-code (the reference code fixes kappa = 0, SPEC §7)")
    if args.kappa is not None and args.kappa < 0:
        raise ValueError(f"--kappa = {args.kappa}: the controller order must be an integer >= 0")
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration = {args.duration!r}: must be a finite number > 0 s")
    if args.seed < 0:
        raise ValueError(f"--seed = {args.seed}: the seed must be an integer >= 0")


def build_simulation(args: argparse.Namespace, v: Vehicle, hover: HoverSolution):
    """Controller, sensor, actuator and options of ``spinlin simulate`` (``ValueError`` on bad combinations)."""
    from ..sim.controllers.factory import CONTROL_PERIOD, make_controller
    from ..sim.simulation import ActuatorModel, SensorModel, SimOptions

    _check_options(args)
    dt = check_dt(args.dt)
    if dt is None:
        dt = 1e-4 if args.reference_code else 1e-3
    ref = args.reference_code
    noise = NoiseModel()  # SPEC §5 defaults: the filter of lqr-discrete, and the sensor / actuator with --noise
    delay = {"direction_delay": 1} if ref else {}  # SPEC §7: the swashplate direction one command late
    if args.noise:
        sensor, actuator = noise.sensor(), noise.actuator(**delay)
    else:
        sensor, actuator = SensorModel(), ActuatorModel(**delay)
    options = SimOptions(dt=dt)
    if ref:  # SPEC §7: Euler on the body velocity, mirrored gravity, controller every plant step
        options = SimOptions(dt=dt, integrator="euler-body", gravity_mirror=True,
                             record_every=max(1, int(round(1e-3 / dt))))
    ctrl = make_controller(args.controller, v, hover, kappa=1 if args.kappa is None else args.kappa,
                           reference_code=ref, period=dt if ref else CONTROL_PERIOD, noise=noise)
    return ctrl, sensor, actuator, options


def _summary_rows(out: dict) -> list[list[str]]:
    return [
        ["status", out["status"], "-", "exit status of the run (completed, diverged, left_radius, over_spin)"],
        ["t_end", num(out["t_end"]), "s", "time the run stopped"],
        ["final_tilt", num(out["final_tilt_deg"], 4), "deg", "spin axis n_a vs z_E at t_end"],
        ["max_tilt", num(out["max_tilt_deg"], 4), "deg", "largest spin-axis tilt"],
        ["max_position_error", num(out["max_position_error"], 4), "m", "largest |delta s^C| from the hover circle"],
        ["saturation_frequency", num(out["saturation_frequency"], 4), "-",
         "fraction of control periods with a limit active (actuator clip or the controller's own clamp)"],
        ["at_limit_frequency", num(out["at_limit_frequency"], 4), "-",
         "fraction of recorded control instants with the applied command on a limit"],
    ]


def _stage_outputs(args: argparse.Namespace, files: AtomicFiles) -> dict:
    """Temporary files for ``--out`` / ``--figure`` in ``files`` (``OSError`` naming the option if impossible)."""
    for opt, suffix in (("out", ".npz"), ("figure", ".png")):
        val = getattr(args, opt)
        if val is not None and not str(val).lower().endswith(suffix):
            raise ValueError(f"--{opt} {val!r}: the file name must end with {suffix}")
    handles = {}
    for opt in ("out", "figure"):
        val = getattr(args, opt)
        if val is not None:
            try:
                handles[opt] = files.open(val, "wb")
            except OSError as exc:
                raise OSError(f"--{opt} {val!r}: cannot write there ({_reason(exc)})") from None
    return handles


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


@contextlib.contextmanager
def _writing(what: str):
    """Turn an ``OSError`` while writing ``what`` into one naming it (the staged files are then discarded)."""
    try:
        yield
    except OSError as exc:
        raise OSError(f"{what}: writing failed ({_reason(exc)}); no file was changed") from None


def _write_outputs(args: argparse.Namespace, v: Vehicle, hover: HoverSolution, res, out: dict,
                   files: AtomicFiles, handles: dict) -> None:
    """Write the staged ``--out`` / ``--figure`` and publish both (or, on any error, neither)."""
    if "out" in handles:
        with _writing(f"--out {args.out!r}"):
            np.savez(handles["out"], **res.as_arrays())  # a file handle: exactly the given name, no suffix added
    if "figure" in handles:
        from ..report.plotting import plot_simulation  # lazy: matplotlib only when a figure is asked for

        what = f"{args.controller}{' (reference code)' if args.reference_code else ''}"
        with _writing(f"--figure {args.figure!r}"):
            plot_simulation(handles["figure"], v, hover, res, title=f"{v.name}, {what}: status {out['status']}")
    with _writing(" and ".join(f"--{k} {getattr(args, k)!r}" for k in handles) or "outputs"):
        files.commit()
    for opt in handles:
        out[opt] = os.path.abspath(getattr(args, opt))


def _initial(hover: HoverSolution, v: Vehicle, initial: dict) -> np.ndarray:
    """:func:`~spinlin.analysis.frames.initial_state` for ``v``; a key that does not apply names ``--initial``."""
    try:
        return initial_state(hover, vehicle=v, **initial)
    except InputError as exc:
        raise ValueError(f"--initial {exc.field}={exc.value!r}: {exc.rule}") from None


def _run(args: argparse.Namespace, v: Vehicle, ctrl, x0, sensor, actuator, options):
    """The library :func:`~spinlin.sim.simulation.simulate`; its duration errors name ``--duration``."""
    from ..sim.simulation import simulate

    try:
        return simulate(v, ctrl, x0, args.duration, rng=np.random.default_rng(args.seed), sensor=sensor,
                        actuator=actuator, options=options)
    except InputError as exc:
        if exc.field == "duration":
            raise ValueError(f"--duration = {args.duration!r}: {exc.rule}") from None
        raise


def run_simulate(args: argparse.Namespace) -> tuple[dict, str]:
    """Simulate, then summarise status, tilt, position error and saturation (and write ``--out`` / ``--figure``).

    Bad input raises ``ValueError`` / ``OSError`` before anything is written; ``--out`` and
    ``--figure`` are written together or not at all (module docstring).
    """
    if getattr(args, "reference_yaml", None) is not None:
        from .reference_yaml import run_reference_yaml  # the simulator's own parameter file

        return run_reference_yaml(args)
    if getattr(args, "no_noise", False):
        raise ValueError("--no-noise applies to --reference-yaml only (otherwise noise is off unless --noise)")
    if args.vehicle is None:
        raise ValueError("simulate needs VEHICLE (a catalogue name or a TOML file) or --reference-yaml FILE")
    if args.controller is None:
        raise ValueError("simulate VEHICLE needs --controller (lqr, lqr-discrete, lqr-attitude or mnv; multicopters: "
                         "lqr, lqr-discrete or cascade)")
    initial = parse_initial(args.initial)
    probe = AtomicFiles()  # an unwritable destination fails now, not after the run; nothing is left behind
    try:
        _stage_outputs(args, probe)
    finally:
        probe.discard()
    v = load_vehicle(args, multicopter=True)
    if isinstance(v, Multicopter):
        from .simulate_mc import run_mc_simulate

        return run_mc_simulate(args, v, initial, _stage_outputs)
    if args.controller == "cascade":
        raise ValueError(f"--controller cascade: applies to multicopters only ({v.name} is a single-rotor vehicle)")
    if args.reference_code and args.gyro is None:
        v = v.replace(gyro="reference-code")
    hover = solve_hover(v)
    ctrl, sensor, actuator, options = build_simulation(args, v, hover)
    x0 = _initial(hover, v, initial)
    res = _run(args, v, ctrl, x0, sensor, actuator, options)
    out = _summary(args, v, hover, ctrl, options, initial, res)
    with AtomicFiles() as files:
        _write_outputs(args, v, hover, res, out, files, _stage_outputs(args, files))
    head = (f"simulation of {v.name} ({v.kind}, gyro {v.gyro}) with {args.controller}"
            f"{' (reference code)' if args.reference_code else ''}: {args.duration:g} s, plant {options.integrator} "
            f"at dt = {num(options.dt)} s, controller every {num(ctrl.period)} s"
            f"{', noise on (seed %d)' % args.seed if args.noise else ''}")
    lines = [head, text_table(["quantity", "value", "unit", "meaning"], _summary_rows(out))]
    lines += [f"wrote {out[k]}" for k in ("out", "figure") if out[k]]
    return out, "\n".join(lines)


def _summary(args: argparse.Namespace, v: Vehicle, hover: HoverSolution, ctrl, options, initial: dict, res) -> dict:
    """The JSON object of ``spinlin simulate`` (``out`` / ``figure`` filled in once written)."""
    from ..sim.metrics import at_limit_fraction
    from ..sim.simulation import ExitStatus

    x = res.x[0]
    ok = np.all(np.isfinite(x), axis=-1)
    pos_err = np.linalg.norm(res.to_cl(hover)[0][ok, CL.POSITION], axis=-1)  # |delta s^C| (C/L deviation, Zhang2019 (32))
    tilt = spin_axis_tilt(hover.n_a_B, x[ok, QUATERNION])
    status = ExitStatus(int(res.status[0]))
    mnv = args.controller == "mnv"
    return {
        "vehicle": v.name, "kind": v.kind, "controller": args.controller, "gyro": v.gyro,
        "kappa": (0 if args.reference_code else (1 if args.kappa is None else args.kappa)) if mnv else None,
        "reference_code": bool(args.reference_code), "noise": bool(args.noise), "seed": args.seed,
        "duration": args.duration, "dt": options.dt, "integrator": options.integrator,
        "controller_period": ctrl.period, "initial": initial,
        "status": status.name.lower(), "t_end": float(res.t_end[0]),
        "final_tilt_deg": float(np.degrees(tilt[-1])), "max_tilt_deg": float(np.degrees(tilt.max())),
        "final_body_tilt_deg": float(np.degrees(res.tilt()[0][ok][-1])),
        "max_position_error": float(pos_err.max()), "final_position_error": float(pos_err[-1]),
        "saturation_frequency": float(res.saturation_frequency[0]),
        "at_limit_frequency": at_limit_fraction(v, res, ctrl),
        "n_control_steps": int(res.n_control_steps), "n_records": int(len(res.t)),
        "out": None, "figure": None,
    }
