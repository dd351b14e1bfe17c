"""Command-line interface of spinlin (console script ``spinlin``; also ``python -m spinlin``).

Subcommands (``VEHICLE`` is a catalogue name or the path of a vehicle TOML file)::

    spinlin vehicles                                      catalogue table
    spinlin hover VEHICLE [--all]                         relaxed hover (SPEC §3)
    spinlin linearize VEHICLE [--reduced] [--motor] [--dt DT]   A, B (SPEC §4)
    spinlin controllability VEHICLE                       PBH, full and reduced (SPEC §4)
    spinlin lqr VEHICLE [--dt DT]                         LQR gain (SPEC §5)
    spinlin simulate VEHICLE --controller C [...]         closed-loop simulation (SPEC §5-§7)
    spinlin saturation VEHICLE [--sigma-actuator S ...]   saturation probability per step (SPEC §5)
    spinlin sweep --study S --vehicle V --param NAME=a:b:n --seed N --out DIR   resumable grid / Monte Carlo sweep
    spinlin benchmark [--scenario S] [--size smoke|quick|full]                LQR vs MNV benchmark scenarios (issue #5)

``simulate`` can also write the recorded arrays (``--out PATH.npz``) and a figure
(``--figure PATH.png``); see ``spinlin simulate --help`` for the ``--initial`` keys.

Every subcommand prints aligned human-readable tables (units in the headers) by
default, or exactly one JSON object on stdout with ``--json``.  Bad input (unknown
vehicle, invalid TOML, bad option value, no hover, not stabilisable, unreadable
file) prints exactly one line ``spinlin: error: ...`` on stderr and exits with
status 2; ``--debug`` re-raises the exception instead.  ``--json`` and ``--debug``
may be given before or after the subcommand.

The text tables round numbers for reading (and show entries of A and B below
``1e-12`` times the matrix norm as ``0``); the JSON output carries full double
precision and is what scripts should consume.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import Any, Callable, Sequence

import numpy as np

from .._version import __version__
from ..model.catalogue import CATALOGUE, get_vehicle
from ..analysis.controllability import ControllabilityReport, pbh, reduced_tests
from ..analysis.hover import HoverSolution, solve_hover
from ..analysis.linearize import LinearModel, discretize, linearize
from ..analysis.lqr import LQRDesign, lqr_for_vehicle
from ..model.vehicle import FIELD_UNITS, GYRO_MODES, THRUST_SPEEDS, Vehicle
from ..report import md_table

__all__ = ["build_parser", "parse_args", "main", "PROG"]

PROG = "spinlin"
#: Exit status for bad input (same as argparse's usage errors).
EXIT_BAD_INPUT = 2

_PBH_TOL = 1e-9  # relative rank tolerance of spinlin.analysis.controllability.pbh (its default)

#: Controllers of ``spinlin simulate``.
SIM_CONTROLLERS = ("lqr", "lqr-discrete", "lqr-attitude", "mnv")
#: Noise of ``spinlin simulate --noise`` (SPEC §5 defaults).
SIM_NOISE = {"sigma_position": 1e-3, "sigma_attitude_deg": 0.5, "sigma_rates": 0.02, "sigma_motor": 0.01,
             "sigma_actuator": 0.1}
#: ``--initial`` keys: name -> (unit, meaning).
INITIAL_KEYS = {
    "tilt_deg": ("deg", "tilt the hover attitude about the E-frame axis tilt_axis (the spin axis tilts by it)"),
    "tilt_axis": ("x|y", "axis of tilt_deg (default y)"),
    "rate_scale": ("-", "body rates omega = rate_scale * omega_bar (0: at rest; default 1)"),
    "roll_deg": ("deg", "roll deviation delta phi of the C/L frames (Zhang2019 (17))"),
    "pitch_deg": ("deg", "pitch deviation delta theta"),
    "yaw_deg": ("deg", "yaw deviation delta psi"),
    "s_x": ("m", "position deviation in C (also s_y, s_z)"),
    "s_y": ("m", ""), "s_z": ("m", ""),
    "v_x": ("m/s", "velocity deviation in C (also v_y, v_z)"),
    "v_y": ("m/s", ""), "v_z": ("m/s", ""),
    "p": ("rad/s", "body-rate deviation in C (also q, r), added to rate_scale * omega_bar"),
    "q": ("rad/s", ""), "r": ("rad/s", ""),
    "omega_x": ("rad/s", "absolute body rate in B (also omega_y, omega_z); overrides the rates above"),
    "omega_y": ("rad/s", ""), "omega_z": ("rad/s", ""),
    "f_P": ("N", "motor-force deviation (fixed-axis vehicles with motor lag)"),
}

_SIMULATE_DESCRIPTION = """\
Closed-loop simulation of VEHICLE from (a perturbation of) its relaxed hover.

Plant: RK4 at --dt (default 1e-3 s) with the vehicle's gyro mode; controllers at 1 kHz act on
measurements (ideal unless --noise).  Prints status, final tilt of the spin axis, maximum
position error, saturation frequency (tables, or one JSON object with --json).  The MNV
controller acts on attitude only (no position feedback), so its position error is not bounded."""

_SIMULATE_EPILOG = "--initial keys (KEY=VALUE ..., after VEHICLE; applied to the relaxed hover in this order:\n" \
    "C/L deviations, tilt, absolute rates):\n" + "\n".join(
        f"  {k:<11s} {'[' + u + ']':<8s} {m}" for k, (u, m) in INITIAL_KEYS.items() if m) + """

examples:
  spinlin simulate monospinner --controller lqr --initial roll_deg=10 pitch_deg=-5 --duration 5
  spinlin simulate bernardes2023 --controller mnv --kappa 0 --initial tilt_deg=45 rate_scale=0.3 --json
  spinlin simulate bernardes2023 --controller mnv --reference-code --duration 4 \\
      --initial tilt_deg=45 omega_z=5.30405206 --out ref.npz      (SPEC §7: the reference CSV)"""


# ---------------------------------------------------------------------------- parser
def _common_flags(parser: argparse.ArgumentParser, default: Any) -> None:
    """Add ``--json`` and ``--debug`` with ``default`` (``SUPPRESS`` on subparsers)."""
    parser.add_argument("--json", action="store_true", default=default,
                        help="print exactly one JSON object on stdout instead of tables")
    parser.add_argument("--debug", action="store_true", default=default,
                        help="re-raise errors with a traceback instead of a one-line message")


def _vehicle_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("vehicle", metavar="VEHICLE",
                        help=f"catalogue name ({', '.join(CATALOGUE)}) or path of a vehicle TOML file")
    parser.add_argument("--gyro", choices=GYRO_MODES, default=None,
                        help="override the vehicle's rotor gyroscopic coupling (SPEC §2)")
    parser.add_argument("--thrust-speed", choices=THRUST_SPEEDS, default=None,
                        help="override the rotor speed used in f_P = k_f Omega^2 (SPEC §2)")


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of the ``spinlin`` command.

    Returns
    -------
    argparse.ArgumentParser
        Parser with the subcommands ``vehicles``, ``hover``, ``linearize``,
        ``controllability``, ``lqr`` and ``simulate`` (stored in ``args.command``).
    """
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Relaxed hover, L-frame linearisation, PBH controllability and LQR "
                    "for spinning single-rotor aircraft.",
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    _common_flags(parser, False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("vehicles", help="table of the catalogue vehicles",
                       description="List the catalogue vehicles with mass and hover thrust.")
    _common_flags(p, argparse.SUPPRESS)

    p = sub.add_parser("hover", help="relaxed-hover equilibrium (Zhang2019 (9)-(12), (24)-(27))",
                       description="Solve the relaxed hover of a vehicle.")
    _vehicle_args(p)
    p.add_argument("--all", action="store_true", help="search for and list every distinct physical solution")
    _common_flags(p, argparse.SUPPRESS)

    p = sub.add_parser("linearize", help="A, B about the hover in the C/L frames (Zhang2019 (33)-(34))",
                       description="Linearise about the relaxed hover (12 states; 11 with --reduced).")
    _vehicle_args(p)
    p.add_argument("--reduced", action="store_true", help="remove the yaw state psi (Zhang2019 (36))")
    p.add_argument("--motor", action="store_true",
                   help="append the motor-force state (Zhang2019 (42)-(43)); needs tau_mot > 0")
    p.add_argument("--dt", type=float, default=None, metavar="DT",
                   help="zero-order-hold discretisation with sample time DT [s]")
    _common_flags(p, argparse.SUPPRESS)

    p = sub.add_parser("controllability", help="PBH test of the full and reduced systems (Zhang2019 Sec. 3.2)",
                       description="PBH controllability / stabilisability of the 12-state and reduced "
                                   "11-state systems, with the reduced tests (37)-(39) for fixed-axis vehicles.")
    _vehicle_args(p)
    _common_flags(p, argparse.SUPPRESS)

    p = sub.add_parser("lqr", help="LQR gain with Zhang2019 Sec. 4 costs",
                       description="LQR on the reduced (motor-augmented when tau_mot > 0) model.")
    _vehicle_args(p)
    p.add_argument("--dt", type=float, default=None, metavar="DT",
                   help="discrete design after ZOH at sample time DT [s] (Zhang2019 (46): 0.001)")
    _common_flags(p, argparse.SUPPRESS)

    p = sub.add_parser("simulate", help="closed-loop simulation (LQR or MNV controller)",
                       description=_SIMULATE_DESCRIPTION, epilog=_SIMULATE_EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    _vehicle_args(p)
    p.add_argument("--controller", required=True, choices=SIM_CONTROLLERS,
                   help="lqr: continuous LQR on the reduced model (Zhang2019 Sec. 4) at 1 kHz; "
                        "lqr-discrete: ZOH design at 1 kHz with steady-state Kalman filter (Zhang2019 (46)-(50)); "
                        "lqr-attitude: LQR on roll/pitch/rates only (no position feedback); "
                        "mnv: middle-normal-vector controller (Bernardes2023 Sec. 6; swashplateless only)")
    p.add_argument("--kappa", type=int, default=None, metavar="K",
                   help="MNV controller order of BernardesThesis (8.30) (default 1, Bernardes2023 Table 2)")
    p.add_argument("--reference-code", action="store_true",
                   help="MNV only: reproduce the public reference simulator (SPEC §7): MNV as coded, gyro term "
                        "'reference-code' (unless --gyro is given), mirrored gravity, explicit Euler on the body "
                        "velocity, controller every plant step, swashplate direction one step late. "
                        "Cross-validation only, not physics")
    p.add_argument("--duration", type=float, default=3.0, metavar="S", help="simulated time [s] (default 3)")
    p.add_argument("--dt", type=float, default=None, metavar="DT",
                   help="plant step [s] (default 1e-3, RK4; with --reference-code 1e-4, Euler); the controller "
                        "period (1e-3 s) must be a multiple of it")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the noise generator (default 0)")
    p.add_argument("--initial", nargs="+", default=[], metavar="KEY=VALUE",
                   help="initial-state changes relative to the relaxed hover (keys below)")
    p.add_argument("--noise", action="store_true",
                   help="sensor and actuator noise with the SPEC §5 defaults (position 1 mm, attitude 0.5 deg, "
                        "rates 0.02 rad/s, motor 0.01 N, actuator 0.1 N)")
    p.add_argument("--out", default=None, metavar="PATH.npz",
                   help="write SimResult.as_arrays() (t, x, y, cmd, applied, status, ...) with numpy.savez")
    p.add_argument("--figure", default=None, metavar="PATH.png",
                   help="write a figure: m(t) (swashplateless) or roll/pitch deviation (fixed-axis), body rates, "
                        "commands")
    _common_flags(p, argparse.SUPPRESS)
    _add_sweep_parsers(sub)
    _add_benchmark_parser(sub)
    return parser


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse command-line arguments.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; ``sys.argv[1:]`` when omitted.

    Returns
    -------
    argparse.Namespace
        With ``command``, ``json``, ``debug`` and the subcommand's options.

    Raises
    ------
    SystemExit
        On usage errors (status 2, argparse's message on stderr) and ``--help``.
    """
    return build_parser().parse_args(None if argv is None else list(argv))


# ---------------------------------------------------------------------------- formatting
def _num(x: float, sig: int = 5) -> str:
    """``x`` with ``sig`` significant digits (``inf``/``nan`` spelled out)."""
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    if x == 0:
        return "0"
    return f"{x:.{sig}g}"


def _vec(v, sig: int = 5) -> str:
    return "(" + ", ".join(_num(x, sig) for x in np.asarray(v, dtype=float).ravel()) + ")"


def _cplx(z: complex, sig: int = 5) -> str:
    z = complex(z)
    if z.imag == 0:
        return _num(z.real, sig)
    return f"{_num(z.real, sig)}{'-' if z.imag < 0 else '+'}{_num(abs(z.imag), sig)}j"


def _is_number(s: str) -> bool:
    if s == "":
        return True
    try:
        float(s.rstrip("j%"))
        return True
    except ValueError:
        return s in ("-", "inf", "-inf", "nan")


def _table(headers: Sequence[str], rows: Sequence[Sequence[Any]], indent: str = "") -> str:
    """Aligned plain-text table: numeric columns right-aligned, text left-aligned.

    Parameters
    ----------
    headers : sequence of str
        Column headers (with units in brackets).
    rows : sequence of sequence
        Cells (converted with ``str``).
    indent : str
        Prefix of every line.
    """
    cells = [[str(c) for c in r] for r in rows]
    ncol = len(headers)
    width = [max([len(headers[j])] + [len(r[j]) for r in cells]) for j in range(ncol)]
    numeric = [bool(cells) and all(_is_number(r[j]) for r in cells) for j in range(ncol)]

    def line(items):
        out = [(s.rjust(width[j]) if numeric[j] else s.ljust(width[j])) for j, s in enumerate(items)]
        return (indent + "  ".join(out)).rstrip()

    lines = [line(headers), indent + "  ".join("-" * w for w in width)]
    lines += [line(r) for r in cells]
    return "\n".join(lines)


def _clean(values, rel: float = 1e-12) -> np.ndarray:
    """Copy of ``values`` (real or complex) with parts below ``rel`` times the largest magnitude set to 0.

    For display only: removes round-off such as ``-1.5e-15`` next to entries of order 1.
    """
    a = np.array(values, dtype=complex if np.iscomplexobj(values) else float)
    if a.size == 0:
        return a
    tol = rel * float(np.max(np.abs(a)))
    if np.iscomplexobj(a):
        re, im = a.real.copy(), a.imag.copy()
        re[np.abs(re) <= tol] = 0.0
        im[np.abs(im) <= tol] = 0.0
        return re + 1j * im
    a[np.abs(a) <= tol] = 0.0
    return a


def _jsonable(obj: Any) -> Any:
    """Convert numpy types, tuples and complex numbers to JSON types; non-finite floats to ``None``."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (complex, np.complexfloating)):
        return [_jsonable(float(obj.real)), _jsonable(float(obj.imag))]
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    return obj


# ---------------------------------------------------------------------------- helpers
def _load_vehicle(args: argparse.Namespace) -> Vehicle:
    """Resolve ``args.vehicle`` and apply the ``--gyro`` / ``--thrust-speed`` overrides."""
    vehicle = get_vehicle(args.vehicle)
    changes = {}
    if getattr(args, "gyro", None) is not None:
        changes["gyro"] = args.gyro
    if getattr(args, "thrust_speed", None) is not None:
        changes["thrust_speed"] = args.thrust_speed
    return vehicle.replace(**changes) if changes else vehicle


def _check_dt(dt: float | None) -> float | None:
    """Validate a sample time [s]: ``None`` or finite and > 0 (raises ``ValueError``)."""
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"--dt = {dt!r}: the sample time must be a finite number > 0 s")
    return dt


def _hover_rows(v: Vehicle, h: HoverSolution) -> list[list[str]]:
    """Rows ``quantity, x (or value), y, z, unit, meaning`` of the hover table."""

    def vec(name, x, unit, meaning):
        return [name] + [_num(c) for c in _clean(x)] + [unit, meaning]

    def scal(name, text, unit, meaning):
        return [name, text, "", "", unit, meaning]

    frac = "-" if not math.isfinite(v.f_max) else _num(h.thrust_fraction, 4)
    rows = [
        vec("omega_B", h.omega_B, "rad/s", "body rates omega_bar^B"),
        scal("omega_bar", _num(h.omega_bar), "rad/s", "spin rate |omega_bar|"),
        scal("thrust", _num(h.thrust), "N", "hover thrust f_bar_P, (11)"),
        scal("thrust_fraction", frac, "-", "f_bar_P / f_max"),
        scal("rotor_speed", _num(h.rotor_speed), "rad/s", "rotor speed relative to the body"),
        vec("n_a_B", h.n_a_B, "-", "averaged thrust direction in B, (9)"),
        vec("n_P_C", h.n_P_C, "-", "thrust direction in C"),
    ]
    for i, row in enumerate(h.R_CB):
        rows.append(vec(f"R_CB[{i},:]", row, "-", f"{'xyz'[i]}_C axis in B"))
    rows += [
        vec("s_C", h.s_C, "m", "equilibrium position in C, (26)"),
        vec("v_C", h.v_C, "m/s", "equilibrium velocity in C, (25)"),
        scal("residual", f"{h.residual:.2e}", "rad/s^2", "|d omega/dt| at the solution"),
    ]
    if h.degenerate_c_frame:
        rows.append(["c_frame", "-", "", "", "-", "degenerate (n_P || n_a): fixed completion, SPEC §1"])
    return rows


_HOVER_HEADERS = ["quantity", "value or x", "y", "z", "unit", "meaning"]


def _hover_dict(v: Vehicle, h: HoverSolution) -> dict:
    d = h.as_dict()
    d.update(rotor_speed=h.rotor_speed, n_P_C=h.n_P_C, thrust_fraction=h.thrust_fraction,
             degenerate_c_frame=h.degenerate_c_frame)
    return d


def _matrix_text(M: np.ndarray, rows: Sequence[str], cols: Sequence[str], corner: str) -> str:
    Mc = _clean(M)
    body = [[r] + [_num(x, 4) for x in Mc[i]] for i, r in enumerate(rows)]
    return _table([corner] + list(cols), body, indent="  ")


def _labels(names: Sequence[str], units: Sequence[str]) -> list[str]:
    return [f"{n} [{u}]" for n, u in zip(names, units)]


def _k_unit(iu: str, su: str) -> str:
    return "-" if iu == su else f"{iu}/{su}"


# ---------------------------------------------------------------------------- commands
# Each command returns (json_object, text).

def _cmd_vehicles(args: argparse.Namespace) -> tuple[dict, str]:
    items = []
    rows = []
    for name, factory in CATALOGUE.items():
        v = factory()
        item: dict[str, Any] = {"name": name, "kind": v.kind, "mass": v.mass, "f_max": v.f_max,
                                "tau_mot": v.tau_mot}
        try:
            h = solve_hover(v)
        except ValueError as exc:  # NoHoverSolution: report, do not fail the listing
            item.update(hover_thrust=None, thrust_fraction=None, omega_bar=None, hover_error=str(exc))
            rows.append([name, v.kind, _num(v.mass, 4), _num(v.f_max, 4), "-", "-", "-"])
        else:
            frac = h.thrust_fraction if math.isfinite(v.f_max) else None
            item.update(hover_thrust=h.thrust, thrust_fraction=frac, omega_bar=h.omega_bar)
            rows.append([name, v.kind, _num(v.mass, 4), _num(v.f_max, 4), _num(h.thrust, 4),
                         "-" if frac is None else f"{100 * frac:.1f}", _num(h.omega_bar, 4)])
        items.append(item)
    text = _table(["name", "kind", f"mass [{FIELD_UNITS['mass']}]", "f_max [N]", "hover thrust [N]",
                   "thrust/f_max [%]", "|omega| [rad/s]"], rows)
    return {"vehicles": items}, text


def _cmd_hover(args: argparse.Namespace) -> tuple[dict, str]:
    v = _load_vehicle(args)
    h = solve_hover(v)
    out = {"vehicle": v.name, "kind": v.kind}
    out.update(_hover_dict(v, h))
    blocks = []
    if args.all:
        sols = solve_hover(v, all_solutions=True)
        out["count"] = len(sols)
        out["solutions"] = [_hover_dict(v, s) for s in sols]
        for i, s in enumerate(sols, 1):
            blocks.append(f"relaxed hover of {v.name} ({v.kind}): solution {i} of {len(sols)}\n"
                          + _table(_HOVER_HEADERS, _hover_rows(v, s)))
    else:
        blocks.append(f"relaxed hover of {v.name} ({v.kind})\n"
                      + _table(_HOVER_HEADERS, _hover_rows(v, h)))
    return out, "\n\n".join(blocks)


def _cmd_linearize(args: argparse.Namespace) -> tuple[dict, str]:
    dt = _check_dt(args.dt)
    v = _load_vehicle(args)
    model = linearize(v, reduced=args.reduced, motor=args.motor)
    if dt is not None:
        model = discretize(model, dt)
    out = {"vehicle": v.name, "kind": v.kind, "reduced": model.reduced, "motor": model.motor,
           "discrete": model.dt is not None}
    out.update(model.as_dict())
    what = "discrete (ZOH, dt = %s s)" % _num(dt) if dt is not None else "continuous"
    unit_note = "A[i,j] in [unit_i]/[unit_j]" if dt is not None else "A[i,j] in [unit_i/s]/[unit_j]"
    h = model.hover
    text = "\n".join([
        f"linear model of {v.name} ({v.kind}): {model.n_states} states, {model.B.shape[1]} input(s), {what}",
        f"  about the hover |omega| = {_num(h.omega_bar)} rad/s, f_P = {_num(h.thrust)} N"
        f"; reduced = {model.reduced}, motor = {model.motor}",
        f"A ({unit_note}):",
        _matrix_text(model.A, model.states, model.states, "state"),
        "B:",
        _matrix_text(model.B, _labels(model.states, model.state_units),
                     _labels(model.inputs, model.input_units), "state [unit]"),
    ])
    return out, text


def _report_text(title: str, rep: ControllabilityReport) -> str:
    lams = _clean(np.array([m.eigenvalue for m in rep.modes], dtype=complex))
    rows = [[_num(l.real), _num(l.imag), m.multiplicity, f"{m.sigma_min:.3e}",
             "yes" if m.controllable else "NO", "yes" if m.stable else "no"] for l, m in zip(lams, rep.modes)]
    table = _table(["Re lambda [1/s]", "Im lambda [rad/s]", "mult", "sigma_min [-]", "controllable", "stable"],
                   rows, indent="  ")
    verdict = (f"  verdict: {'controllable' if rep.controllable else 'NOT controllable'}, "
               f"{'stabilisable' if rep.stabilizable else 'NOT stabilisable'}")
    if math.isfinite(rep.margin):
        side = "above" if rep.margin_decades >= 0 else "BELOW"
        dec = f"{rep.margin_decades:+.2f}" if math.isfinite(rep.margin_decades) else str(rep.margin_decades)
        margin = (f"  margin (min sigma_min over modes with Re >= 0): {rep.margin:.3e}; "
                  f"{dec} decades to threshold {rep.tol:g} ({side} it)")
    else:
        margin = "  margin: inf (no mode with Re >= 0); decades to threshold: inf"
    lines = [title, table, verdict, margin]
    if rep.offending:
        mult = {m.eigenvalue: m.multiplicity for m in rep.modes}
        lines.append("  offending modes (uncontrollable, Re >= 0): " + ", ".join(
            f"{_cplx(complex(c))} (x{mult.get(l, 1)})" for l, c in zip(rep.offending, _clean(np.array(rep.offending)))))
    lines.append(f"  controllability-matrix rank (cross-check): {rep.ctrb_rank} of {rep.n_states}")
    return "\n".join(lines)


def _cmd_controllability(args: argparse.Namespace) -> tuple[dict, str]:
    v = _load_vehicle(args)
    h = solve_hover(v)
    full = linearize(v, h)
    red = linearize(v, h, reduced=True)
    rf = pbh(full.A, full.B, tol=_PBH_TOL)
    rr = pbh(red.A, red.B, tol=_PBH_TOL)
    out: dict[str, Any] = {"vehicle": v.name, "kind": v.kind, "tol": _PBH_TOL,
                           "full": rf.as_dict(), "reduced": rr.as_dict()}
    parts = [
        f"PBH controllability of {v.name} ({v.kind}); sigma_min of [lambda I - A, B] on the balanced "
        f"pair, relative to |[A B]|_2, threshold {_PBH_TOL:g}",
        _report_text(f"full {full.n_states}-state system (Zhang2019 (33)):", rf),
        _report_text(f"reduced {red.n_states}-state system, psi removed (Zhang2019 (36)):", rr),
    ]
    if v.kind == "fixed-axis":
        rt = reduced_tests(red)
        out["reduced_tests"] = rt.as_dict()
        rows = [["U0 (37)", _num(rt.det_U0), f"{rt.U0_sigma:.3e}"],
                ["Ui (38)", _cplx(rt.det_Ui), f"{rt.Ui_sigma:.3e}"]]
        rows += [[f"Us({_cplx(lam, 4)}) (39)", "-", f"{s:.3e}"] for lam, s in rt.Us]
        parts.append("reduced tests (Zhang2019 (37)-(39)); sigma = sigma_min/sigma_max [-]:\n"
                     + _table(["test", "det", "sigma [-]"], rows, indent="  "))
    return out, "\n\n".join(parts)


def _cmd_lqr(args: argparse.Namespace) -> tuple[dict, str]:
    dt = _check_dt(args.dt)
    v = _load_vehicle(args)
    d: LQRDesign = lqr_for_vehicle(v, dt=dt)
    model: LinearModel = d.model
    out: dict[str, Any] = {"vehicle": v.name, "kind": v.kind, "motor": model.motor, "discrete": dt is not None}
    out.update(d.as_dict())
    out["Q_diag"] = np.diag(d.Q).tolist()
    out["R"] = np.asarray(d.R).tolist()
    if dt is not None:
        out["continuous_equivalent_eigenvalues"] = [[float(e.real), float(e.imag)]
                                                   for e in d.continuous_equivalent_eigenvalues]
    weights = ", ".join(f"{s}={_num(q)}" for s, q in zip(model.states, np.diag(d.Q)) if q != 0)
    what = f"discrete, ZOH at dt = {_num(dt)} s (Zhang2019 (46))" if dt is not None else "continuous"
    iu = model.input_units[0] if len(set(model.input_units)) == 1 else "input"
    Kc = _clean(d.K)
    krows = [[s, _k_unit(iu, su)] + [_num(k, 5) for k in Kc[:, j]]
             for j, (s, su) in enumerate(zip(model.states, model.state_units))]
    ktab = _table(["state", "K unit"] + [f"K[{u}]" for u in model.inputs], krows, indent="  ")
    ev = _clean(d.closed_loop_eigenvalues.astype(complex))
    if dt is None:
        erows = [[_num(e.real), _num(e.imag)] for e in ev]
        etab = _table(["Re lambda [1/s]", "Im lambda [rad/s]"], erows, indent="  ")
    else:
        ce = _clean(d.continuous_equivalent_eigenvalues)
        erows = [[_num(e.real, 7), _num(e.imag, 7), _num(abs(e), 7), _num(c.real), _num(c.imag)]
                 for e, c in zip(ev, ce)]
        etab = _table(["Re z [-]", "Im z [-]", "|z| [-]", "Re log(z)/dt [1/s]", "Im log(z)/dt [rad/s]"],
                      erows, indent="  ")
    text = "\n".join([
        f"LQR of {v.name} ({v.kind}) on the {'motor-augmented ' if model.motor else ''}reduced model "
        f"({model.n_states} states, input {', '.join(model.inputs)}), {what}",
        f"  weights (Zhang2019 Sec. 4): Q = diag({weights}; others 0), R = {_num(float(np.asarray(d.R).ravel()[0]))} I",
        "gain K (u = -K x), one column per input:",
        ktab,
        "closed-loop eigenvalues:",
        etab,
    ])
    return out, text


# ---------------------------------------------------------------------------- simulate
def _parse_initial(items: Sequence[str]) -> dict[str, Any]:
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


def simulation_initial_state(hover: HoverSolution, initial: dict[str, Any]) -> np.ndarray:
    """E-frame 14-state from the relaxed hover and the ``--initial`` changes (see :data:`INITIAL_KEYS`).

    Order: C/L deviation (positions, velocities, roll/pitch/yaw, rate scale and rate deviations,
    motor force) via :func:`spinlin.analysis.frames.from_cl` at ``t = 0``; then the tilt, an active rotation of
    the attitude about ``e_x`` or ``e_y`` of E (positions and velocities kept); then the absolute
    body rates ``omega_x/y/z``.
    """
    from ..analysis.frames import from_cl
    from ..model.rotations import quat_from_axis_angle, quat_mul

    dev = np.zeros(13)
    for i, k in enumerate(("s_x", "s_y", "s_z", "v_x", "v_y", "v_z")):
        dev[i] = initial.get(k, 0.0)
    dev[6] = math.radians(initial.get("roll_deg", 0.0))
    dev[7] = math.radians(initial.get("pitch_deg", 0.0))
    dev[8] = math.radians(initial.get("yaw_deg", 0.0))
    dev[9] = initial.get("p", 0.0)
    dev[10] = initial.get("q", 0.0)
    dev[11] = initial.get("r", 0.0) + (initial.get("rate_scale", 1.0) - 1.0) * hover.omega_bar
    dev[12] = initial.get("f_P", 0.0)
    x = from_cl(hover, dev, 0.0)
    if "tilt_deg" in initial:
        axis = {"x": [1.0, 0.0, 0.0], "y": [0.0, 1.0, 0.0]}[initial.get("tilt_axis", "y")]
        x[6:10] = quat_mul(quat_from_axis_angle(axis, math.radians(initial["tilt_deg"])), x[6:10])
    elif "tilt_axis" in initial:
        raise ValueError("--initial tilt_axis needs tilt_deg")
    for i, k in enumerate(("omega_x", "omega_y", "omega_z")):
        if k in initial:
            x[10 + i] = initial[k]
    return x


def _build_simulation(args: argparse.Namespace, v: Vehicle, hover: HoverSolution):
    """Controller, sensor, actuator and options of ``spinlin simulate`` (``ValueError`` on bad combinations)."""
    from ..sim.controllers import DiscreteLQRKalman, LQRController, MNVController, attitude_only_model
    from ..analysis.lqr import design_lqr, design_model
    from ..sim.simulation import ActuatorModel, SensorModel, SimOptions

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
    dt = _check_dt(args.dt)
    if dt is None:
        dt = 1e-4 if args.reference_code else 1e-3
    noise = SIM_NOISE
    sensor = SensorModel()
    actuator = ActuatorModel()
    if args.noise:
        sensor = SensorModel(sigma_position=noise["sigma_position"],
                             sigma_attitude=math.radians(noise["sigma_attitude_deg"]),
                             sigma_rates=noise["sigma_rates"], sigma_motor=noise["sigma_motor"])
        actuator = ActuatorModel(sigma=noise["sigma_actuator"])
    options = SimOptions(dt=dt)
    if c == "mnv":
        if args.reference_code:
            ctrl = MNVController(v, reference_code=True, period=dt)
            actuator = ActuatorModel(sigma=actuator.sigma, direction_delay=1)
            options = SimOptions(dt=dt, integrator="euler-body", gravity_mirror=True,
                                 record_every=max(1, int(round(1e-3 / dt))))
        else:
            ctrl = MNVController(v, kappa=1 if args.kappa is None else args.kappa)
    elif c == "lqr":
        from ..analysis.lqr import lqr_for_vehicle

        ctrl = LQRController(lqr_for_vehicle(v, hover=hover))
    elif c == "lqr-discrete":
        from ..analysis.lqr import lqr_for_vehicle

        d = lqr_for_vehicle(v, dt=1e-3, hover=hover)
        sig = {"s_x": noise["sigma_position"], "s_y": noise["sigma_position"], "s_z": noise["sigma_position"],
               "phi": math.radians(noise["sigma_attitude_deg"]), "theta": math.radians(noise["sigma_attitude_deg"]),
               "p": noise["sigma_rates"], "q": noise["sigma_rates"], "r": noise["sigma_rates"],
               "f_P": noise["sigma_motor"]}
        ctrl = DiscreteLQRKalman(d, meas_sigma=sig, act_sigma=noise["sigma_actuator"])
    else:  # lqr-attitude
        m = design_model(v, hover)
        states = ("phi", "theta", "p", "q", "r") + (("f_P",) if m.motor else ())
        sub = attitude_only_model(m, states)
        Q = np.diag([10.0 if s in ("phi", "theta") else 0.0 for s in states])  # Zhang2019 Sec. 4 roll/pitch weights
        ctrl = LQRController(design_lqr(sub, Q, np.eye(m.B.shape[1])))
    return ctrl, sensor, actuator, options


def _spin_axis_tilt(hover: HoverSolution, q: np.ndarray) -> np.ndarray:
    """Angle [rad] between the hover spin axis ``n_a`` (fixed in B) and ``z_E``."""
    from ..model.rotations import quat_to_rotmat

    n_E = np.einsum("...ij,j->...i", quat_to_rotmat(q), hover.n_a_B)
    return np.arccos(np.clip(n_E[..., 2], -1.0, 1.0))


def _at_limit_fraction(v: Vehicle, res, ctrl) -> float:
    """Fraction of the recorded control instants whose applied command sits on a limit.

    Unlike ``SimResult.saturation_frequency`` (limits the actuator model had to apply) this also
    counts limits the controller applied itself (the MNV controller clamps alpha and the rotor speed).
    NaN when the records are not at control instants.
    """
    if len(res.t) < 2:
        return float("nan")
    ratio = (res.t[1] - res.t[0]) / ctrl.period
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        return float("nan")
    app = res.applied[0, :-1]
    app = app[np.all(np.isfinite(app), axis=-1)]
    if app.size == 0:
        return float("nan")
    if v.kind == "fixed-axis":
        f = app[:, 0]
        hit = (f <= v.f_min * (1 + 1e-9)) | (f >= v.f_max * (1 - 1e-9))
    else:
        oh = v.hover_rotor_speed
        lo, hi = v.rotor_speed_band[0] * oh, v.rotor_speed_band[1] * oh
        hit = (app[:, 0] >= v.alpha_max - 1e-9) | (app[:, 2] <= lo * (1 + 1e-9)) | (app[:, 2] >= hi * (1 - 1e-9))
    return float(np.mean(hit))


def _simulation_figure(path, v: Vehicle, hover: HoverSolution, res, title: str) -> None:
    from ..report.plotting import plot_time_panels  # lazy: matplotlib only when a figure is asked for

    t = res.t
    x = res.x[0]
    panels = []
    if v.kind == "swashplateless":
        m = res.m()[0]
        panels.append({"series": {"m_x": m[:, 0], "m_y": m[:, 1], "m_z": m[:, 2]}, "ylabel": "m  [-]",
                       "title": "middle normal vector (Bernardes2023 (54))"})
    else:
        cl = res.to_cl(hover)[0]
        panels.append({"series": {"δφ (roll)": np.degrees(cl[:, 6]), "δθ (pitch)": np.degrees(cl[:, 7])},
                       "ylabel": "deviation  [deg]", "title": "roll / pitch deviation in C/L (Zhang2019 (17))"})
    panels.append({"series": {"ω_x": x[:, 10], "ω_y": x[:, 11], "ω_z": x[:, 12]}, "ylabel": "body rate  [rad/s]",
                   "title": "body rates (B)"})
    if v.kind == "swashplateless":
        a = res.applied[0]
        panels.append({"series": {"α": np.degrees(a[:, 0]), "β": np.degrees(a[:, 1])}, "ylabel": "angle  [deg]",
                       "title": "swashplate command applied", "hlines": [(math.degrees(v.alpha_max), "α_max")], "wrap": 360.0,
                       "styles": {"β": {"lw": 0.6}}})
        panels.append({"series": {"rotor speed": a[:, 2]}, "ylabel": "rotor speed  [rad/s]", "title": ""})
    else:
        panels.append({"series": {"f applied": res.applied[0, :, 0], "f_P (state)": x[:, 13]}, "ylabel": "thrust  [N]",
                       "title": "thrust", "hlines": [(v.f_max, "f_max")]})
    plot_time_panels(t, panels, path, title=title)


def _cmd_simulate(args: argparse.Namespace) -> tuple[dict, str]:
    from ..sim.simulation import ExitStatus, simulate

    for opt, suffix in (("out", ".npz"), ("figure", ".png")):
        val = getattr(args, opt)
        if val is not None and not str(val).lower().endswith(suffix):
            raise ValueError(f"--{opt} {val!r}: the file name must end with {suffix}")
    initial = _parse_initial(args.initial)
    v = _load_vehicle(args)
    if args.reference_code and args.gyro is None:
        v = v.replace(gyro="reference-code")
    hover = solve_hover(v)
    ctrl, sensor, actuator, options = _build_simulation(args, v, hover)
    x0 = simulation_initial_state(hover, initial)
    res = simulate(v, ctrl, x0, args.duration, rng=np.random.default_rng(args.seed), sensor=sensor,
                   actuator=actuator, options=options)
    x = res.x[0]
    ok = np.all(np.isfinite(x), axis=-1)
    cl = res.to_cl(hover)[0]
    pos_err = np.linalg.norm(cl[ok, 0:3], axis=-1)
    tilt = _spin_axis_tilt(hover, x[ok, 6:10])
    status = ExitStatus(int(res.status[0]))
    out: dict[str, Any] = {
        "vehicle": v.name, "kind": v.kind, "controller": args.controller, "gyro": v.gyro,
        "kappa": (0 if args.reference_code else (1 if args.kappa is None else args.kappa)) if args.controller == "mnv" else None,
        "reference_code": bool(args.reference_code), "noise": bool(args.noise), "seed": args.seed,
        "duration": args.duration, "dt": options.dt, "integrator": options.integrator,
        "controller_period": ctrl.period, "initial": initial,
        "status": status.name.lower(), "t_end": float(res.t_end[0]),
        "final_tilt_deg": float(np.degrees(tilt[-1])), "max_tilt_deg": float(np.degrees(tilt.max())),
        "final_body_tilt_deg": float(np.degrees(res.tilt()[0][ok][-1])),
        "max_position_error": float(pos_err.max()), "final_position_error": float(pos_err[-1]),
        "saturation_frequency": float(res.saturation_frequency[0]),
        "at_limit_frequency": _at_limit_fraction(v, res, ctrl),
        "n_control_steps": int(res.n_control_steps), "n_records": int(len(res.t)),
        "out": None, "figure": None,
    }
    if args.out is not None:
        path = os.path.abspath(args.out)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        np.savez(path, **res.as_arrays())
        out["out"] = path
    if args.figure is not None:
        path = os.path.abspath(args.figure)
        what = f"{args.controller}{' (reference code)' if args.reference_code else ''}"
        _simulation_figure(path, v, hover, res, f"{v.name}, {what}: status {out['status']}")
        out["figure"] = path
    rows = [
        ["status", out["status"], "-", "exit status of the run (completed, diverged, left_radius, over_spin)"],
        ["t_end", _num(out["t_end"]), "s", "time the run stopped"],
        ["final_tilt", _num(out["final_tilt_deg"], 4), "deg", "spin axis n_a vs z_E at t_end"],
        ["max_tilt", _num(out["max_tilt_deg"], 4), "deg", "largest spin-axis tilt"],
        ["max_position_error", _num(out["max_position_error"], 4), "m", "largest |delta s^C| from the hover circle"],
        ["saturation_frequency", _num(out["saturation_frequency"], 4), "-",
         "fraction of control periods with a limit active (actuator clip or the controller's own clamp)"],
        ["at_limit_frequency", _num(out["at_limit_frequency"], 4), "-",
         "fraction of recorded control instants with the applied command on a limit"],
    ]
    head = (f"simulation of {v.name} ({v.kind}, gyro {v.gyro}) with {args.controller}"
            f"{' (reference code)' if args.reference_code else ''}: {args.duration:g} s, plant {options.integrator} "
            f"at dt = {_num(options.dt)} s, controller every {_num(ctrl.period)} s"
            f"{', noise on (seed %d)' % args.seed if args.noise else ''}")
    lines = [head, _table(["quantity", "value", "unit", "meaning"], rows)]
    for k in ("out", "figure"):
        if out[k]:
            lines.append(f"wrote {out[k]}")
    return out, "\n".join(lines)


# ---------------------------------------------------------------------------- saturation, sweep
_SAT_NOISE_OPTIONS = (  # (option dest, NoiseModel field, unit, to SI)
    ("sigma_position", "sigma_position", "m", 1.0),
    ("sigma_attitude", "sigma_attitude", "deg", math.pi / 180.0),
    ("sigma_rates", "sigma_rates", "rad/s", 1.0),
    ("sigma_motor", "sigma_motor", "N", 1.0),
    ("sigma_actuator", "sigma_actuator", "N", 1.0),
)
_SAT_LIMIT_BOUNDS = {  # log_p_parts key -> (limits key, unit)
    "f_min": ("f_min", "N"), "f_max": ("f_max", "N"),
    "rotor_low": ("thrust_low", "N"), "rotor_high": ("thrust_high", "N"), "alpha_max": ("alpha_max", "rad"),
}
_SWEEP_STRING_PARAMS = ("gyro", "thrust_speed", "analysis")


def _add_sweep_parsers(sub) -> None:
    """Parsers of ``saturation`` and ``sweep``."""
    from ..analysis.saturation import NoiseModel
    from ..studies.sweep_studies import STUDIES

    d = NoiseModel()
    p = sub.add_parser("saturation", help="per-step input-saturation probability (Zhang2019 (46)-(54), SPEC §5)",
                       description="Discrete LQR + steady-state Kalman filter at DT, Lyapunov covariance of "
                                   "the true input and the Gaussian probability per time step of leaving each "
                                   "actuator limit (log10; never underflows).")
    _vehicle_args(p)
    defaults = {"sigma_position": d.sigma_position, "sigma_attitude": math.degrees(d.sigma_attitude),
                "sigma_rates": d.sigma_rates, "sigma_motor": d.sigma_motor, "sigma_actuator": d.sigma_actuator}
    for dest, _, unit, _ in _SAT_NOISE_OPTIONS:
        what = "roll/pitch measurement" if dest == "sigma_attitude" else dest[6:].replace("_", " ")
        p.add_argument("--" + dest.replace("_", "-"), dest=dest, type=float, default=None, metavar="S",
                       help=f"{what} noise sigma [{unit}] (default {defaults[dest]:g}, SPEC §5)")
    p.add_argument("--dt", type=float, default=1e-3, metavar="DT",
                   help="controller / filter sample time [s] (default 0.001, Zhang2019 (46))")
    _common_flags(p, argparse.SUPPRESS)

    p = sub.add_parser("sweep", help="grid / Monte Carlo sweep (resumable; local processes or dask)",
                       description="Evaluate a study at every point of a parameter grid. One record per point "
                                   "is written atomically under --out; --resume continues a killed sweep; the "
                                   "table OUT/results.json is identical whatever the executor and worker count "
                                   "(point i draws from SeedSequence(seed, spawn_key=(i,))).")
    p.add_argument("--study", required=True, choices=sorted(STUDIES),
                   help="saturation: saturation probability of each design; montecarlo: the same (or hover) "
                        "for a vehicle with randomly perturbed mass and inertia")
    p.add_argument("--vehicle", required=True, metavar="VEHICLE",
                   help=f"catalogue name ({', '.join(CATALOGUE)}) or path of a vehicle TOML file")
    p.add_argument("--param", action="append", default=[], metavar="NAME=SPEC",
                   help="grid axis: NAME=start:stop:num (linspace), NAME=v1,v2,... or NAME=value; repeatable "
                        "(last varies fastest). Names: noise sigmas (SI, attitude in rad), dt, scalar vehicle "
                        "fields, r_P_x, inertia_xy, ...; montecarlo also rel_sigma_mass, rel_sigma_inertia, "
                        "sigma_tilt, analysis")
    p.add_argument("--repeat", type=int, default=1, metavar="R",
                   help="evaluate every grid point R times, each with its own seed (Monte Carlo; default 1)")
    p.add_argument("--seed", type=int, required=True, metavar="N", help="sweep seed (>= 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (manifest, points/, results.json)")
    p.add_argument("--name", default=None, help="sweep name (default STUDY-VEHICLE)")
    p.add_argument("--resume", action="store_true", help="continue the sweep already in DIR (manifest must match)")
    p.add_argument("--retry-failed", action="store_true", help="with --resume: evaluate failed points again")
    p.add_argument("--workers", type=int, default=None, metavar="K",
                   help="local worker processes (default: one per CPU; 1 = in this process)")
    p.add_argument("--dask-scheduler", default=None, metavar="ADDRESS",
                   help="run on a dask.distributed cluster, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _common_flags(p, argparse.SUPPRESS)


def _noise_from_args(args: argparse.Namespace):
    from ..analysis.saturation import NoiseModel

    given = {}
    for dest, field_name, _, scale in _SAT_NOISE_OPTIONS:
        value = getattr(args, dest)
        if value is not None:
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"--{dest.replace('_', '-')} = {value!r} must be a finite number > 0")
            given[field_name] = value * scale
    return NoiseModel(**given)


def _cmd_saturation(args: argparse.Namespace) -> tuple[dict, str]:
    from ..analysis.lqr import design_model
    from ..analysis.saturation import saturation_analysis

    dt = _check_dt(args.dt)
    noise = _noise_from_args(args)
    v = _load_vehicle(args)
    h = solve_hover(v)
    inputs = list(design_model(v, h).inputs)
    res = saturation_analysis(v, noise, dt, hover=h)
    out: dict[str, Any] = {"vehicle": v.name, "kind": v.kind, "inputs": inputs}
    out.update(res.as_dict())
    n = noise
    lines = [
        f"input-saturation probability of {v.name} ({v.kind}) per time step, dt = {_num(dt)} s "
        f"(Zhang2019 (46)-(54))",
        f"  noise sigma: position {_num(n.sigma_position)} m, roll/pitch {_num(math.degrees(n.sigma_attitude))} deg, "
        f"rates {_num(n.sigma_rates)} rad/s, motor {_num(n.sigma_motor)} N, actuator {_num(n.sigma_actuator)} N",
        f"  mean thrust f_bar = {_num(res.thrust)} N; extended closed-loop spectral radius "
        f"{_num(res.closed_loop_spectral_radius, 8)}",
        "input standard deviation (54b):",
        _table(["input", "sigma_u [N]"], [[name, _num(s)] for name, s in zip(inputs, res.sigma_u)], indent="  "),
        "probability per step of exceeding each limit:",
    ]
    rows = []
    for key, lp in res.log_p_parts.items():
        lim_key, unit = _SAT_LIMIT_BOUNDS.get(key, (key, "-"))
        bound = res.limits.get(lim_key)
        if bound is None:
            text = "none"
        elif unit == "rad":
            text = f"{_num(math.degrees(bound))} deg"
        else:
            text = f"{_num(bound)} {unit}"
        rows.append([key, text, _num(float(lp) * math.log10(math.e))])
    rows.append(["total", "", _num(res.log10_p)])
    lines.append(_table(["limit", "bound", "log10 P [-]"], rows, indent="  "))
    return out, "\n".join(lines)


def _parse_sweep_param(item: str, allowed: Sequence[str]) -> tuple[str, list]:
    """``NAME=start:stop:num`` / ``NAME=v1,v2`` / ``NAME=v`` -> (name, values)."""
    name, sep, spec = item.partition("=")
    name = name.strip()
    if not sep or not name or not spec.strip():
        raise ValueError(f"--param {item!r}: expected NAME=start:stop:num, NAME=v1,v2,... or NAME=value")
    if name == "vehicle":
        raise ValueError("--param vehicle=...: give the vehicle with --vehicle")
    if name not in allowed:
        raise ValueError(f"--param {name!r}: unknown parameter; allowed: {', '.join(allowed)}")
    if name in _SWEEP_STRING_PARAMS:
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


def _sweep_from_args(args: argparse.Namespace):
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
        name, values = _parse_sweep_param(item, STUDY_PARAMS[args.study])
        if name in axes:
            raise ValueError(f"--param {name!r} given twice")
        axes[name] = values
    points = [dict(p) for p in grid_points({"vehicle": vehicle}, **axes) for _ in range(args.repeat)]
    name = args.name or f"{args.study}-{os.path.splitext(os.path.basename(args.vehicle))[0]}"
    return Sweep(name, STUDIES[args.study], points, seed=args.seed), axes


def _cmd_sweep(args: argparse.Namespace) -> tuple[dict, str]:
    from ..studies.sweep import make_executor, run_sweep

    spec, axes = _sweep_from_args(args)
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
    return out, "\n".join(lines)


def _add_benchmark_parser(sub) -> None:
    """Parser of ``benchmark`` (LQR vs MNV, issue #5)."""
    from ..studies.scenarios import SCENARIOS, SIZES

    p = sub.add_parser("benchmark", help="LQR vs MNV closed-loop benchmark (seeded Monte Carlo scenarios)",
                       description="Run benchmark scenarios (spinlin.studies.scenarios) on the complete and reference-code "
                                   "bernardes2023 plants (and the monospinner with its LQR) and print the summary "
                                   "rows, every number with its 95 % interval. The full report with figures is "
                                   "analyses/benchmark_lqr_vs_mnv.py.")
    p.add_argument("--scenario", action="append", choices=list(SCENARIOS), default=None,
                   help="scenario to run (repeatable; default: recovery)")
    p.add_argument("--size", choices=list(SIZES), default="smoke",
                   help="Monte Carlo size (default smoke: seconds; quick: the report's size)")
    p.add_argument("--plant", action="append", choices=["complete", "reference", "monospinner"], default=None,
                   help="plant (repeatable; default: complete and reference)")
    p.add_argument("--seed", type=int, default=2026, metavar="N", help="master seed (default 2026)")
    _common_flags(p, argparse.SUPPRESS)


def _fmt_est(d: Any) -> str:
    from ..studies.stats import Estimate

    if isinstance(d, dict) and {"value", "low", "high", "n", "method"} <= set(d):
        return Estimate.from_dict(d).format(".3g")
    if isinstance(d, float):
        return f"{d:.4g}"
    return str(d)


def _cmd_benchmark(args: argparse.Namespace) -> tuple[dict, str]:
    from ..studies.scenarios import run_scenarios

    names = args.scenario or ["recovery"]
    plants = tuple(dict.fromkeys(args.plant or ["complete", "reference"]))
    res = run_scenarios(names, args.size, seed=args.seed, plants=plants)
    out = {k: {"config": v["config"], "rows": v["rows"]} for k, v in res.items()}
    lines = []
    for k, v in res.items():
        lines.append(f"scenario {k} (size {args.size}, seed {args.seed}); value [95 % interval]")
        keys = list(dict.fromkeys(kk for r in v["rows"] for kk in r))
        lines.append(md_table(keys, [[_fmt_est(r.get(kk, "")) for kk in keys] for r in v["rows"]]).rstrip())
    return out, "\n".join(lines)


_COMMANDS: dict[str, Callable[[argparse.Namespace], tuple[dict, str]]] = {
    "vehicles": _cmd_vehicles,
    "hover": _cmd_hover,
    "linearize": _cmd_linearize,
    "controllability": _cmd_controllability,
    "lqr": _cmd_lqr,
    "simulate": _cmd_simulate,
    "saturation": _cmd_saturation,
    "sweep": _cmd_sweep,
    "benchmark": _cmd_benchmark,
}


def _one_line(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    if isinstance(exc, OSError) and not msg:
        msg = type(exc).__name__
    return msg or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``spinlin`` command.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; ``sys.argv[1:]`` when omitted.

    Returns
    -------
    int
        Exit status: 0 on success, 2 on bad input (one ``spinlin: error: ...`` line on
        stderr) or on a usage error (argparse's message).

    Raises
    ------
    Exception
        With ``--debug``, the original exception instead of the error line.
    """
    try:
        args = parse_args(argv)
    except SystemExit as exc:  # usage error (2) or --help / --version (0)
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else EXIT_BAD_INPUT)
    try:
        obj, text = _COMMANDS[args.command](args)
    except (ValueError, OSError) as exc:  # SpinlinError subclasses ValueError
        if args.debug:
            raise
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        print(json.dumps(_jsonable(obj), allow_nan=False) if args.json else text)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. ``spinlin linearize monospinner | head``
        try:
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the flush at exit
        except OSError:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
