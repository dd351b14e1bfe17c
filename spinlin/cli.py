"""Command-line interface of spinlin (console script ``spinlin``; also ``python -m spinlin``).

Subcommands (``VEHICLE`` is a catalogue name or the path of a vehicle TOML file)::

    spinlin vehicles                                      catalogue table
    spinlin hover VEHICLE [--all]                         relaxed hover (SPEC §3)
    spinlin linearize VEHICLE [--reduced] [--motor] [--dt DT]   A, B (SPEC §4)
    spinlin controllability VEHICLE                       PBH, full and reduced (SPEC §4)
    spinlin lqr VEHICLE [--dt DT]                         LQR gain (SPEC §5)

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

from . import __version__
from .catalogue import CATALOGUE, get_vehicle
from .controllability import ControllabilityReport, pbh, reduced_tests
from .hover import HoverSolution, solve_hover
from .linearize import LinearModel, discretize, linearize
from .lqr import LQRDesign, lqr_for_vehicle
from .vehicle import FIELD_UNITS, GYRO_MODES, THRUST_SPEEDS, Vehicle

__all__ = ["build_parser", "parse_args", "main", "PROG"]

PROG = "spinlin"
#: Exit status for bad input (same as argparse's usage errors).
EXIT_BAD_INPUT = 2

_PBH_TOL = 1e-9  # relative rank tolerance of spinlin.controllability.pbh (its default)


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
        ``controllability`` and ``lqr`` (stored in ``args.command``).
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


_COMMANDS: dict[str, Callable[[argparse.Namespace], tuple[dict, str]]] = {
    "vehicles": _cmd_vehicles,
    "hover": _cmd_hover,
    "linearize": _cmd_linearize,
    "controllability": _cmd_controllability,
    "lqr": _cmd_lqr,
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
