"""``spinlin vehicles | hover | linearize | controllability | lqr``: the analysis pipeline of one vehicle.

Each ``run_*`` function takes the parsed arguments and returns ``(json_object, text)``.
"""

from __future__ import annotations

import argparse
import math
from typing import Any, Sequence

import numpy as np

from ..analysis.controllability import ControllabilityReport, pbh, reduced_tests
from ..analysis.hover import HoverSolution, solve_hover
from ..analysis.multicopter_hover import MulticopterHover
from ..analysis.linearize import discretize, linearize
from ..analysis.lqr import lqr_for_vehicle
from ..analysis.multicopter_lqr import multicopter_lqr
from ..model.catalogue import CATALOGUE, get_vehicle
from ..model.multicopter import Multicopter, dump_multicopter_toml
from ..model.multicopter_catalogue import MULTICOPTER_CATALOGUE
from ..model.vehicle import FIELD_UNITS, Vehicle, dump_toml
from ..report.text import display_clean, text_table
from .common import OptionError, as_options, check_dt, cplx, labels, load_vehicle, num

__all__ = ["PBH_TOL", "run_vehicles", "run_hover", "run_linearize", "run_controllability", "run_lqr"]

PBH_TOL = 1e-9  # relative rank tolerance of spinlin.analysis.controllability.pbh (its default)
_HOVER_HEADERS = ["quantity", "value or x", "y", "z", "unit", "meaning"]


# ---------------------------------------------------------------------------- vehicles
def run_vehicles(args: argparse.Namespace) -> tuple[dict, str]:
    """Catalogue tables (single-rotor vehicles with their hover; the multicopters of Mueller2016), or with
    ``--toml NAME`` the vehicle as an editable TOML file."""
    if getattr(args, "toml", None) is not None:
        v = get_vehicle(args.toml)
        text = dump_multicopter_toml(v) if isinstance(v, Multicopter) else dump_toml(v)
        return {"vehicle": v.name, "toml": text}, text.rstrip("\n")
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
            rows.append([name, v.kind, num(v.mass, 4), num(v.f_max, 4), "-", "-", "-"])
        else:
            frac = h.thrust_fraction if math.isfinite(v.f_max) else None
            item.update(hover_thrust=h.thrust, thrust_fraction=frac, omega_bar=h.omega_bar)
            rows.append([name, v.kind, num(v.mass, 4), num(v.f_max, 4), num(h.thrust, 4),
                         "-" if frac is None else f"{100 * frac:.1f}", num(h.omega_bar, 4)])
        items.append(item)
    text = text_table(["name", "kind", f"mass [{FIELD_UNITS['mass']}]", "f_max [N]", "hover thrust [N]",
                       "thrust/f_max [%]", "|omega| [rad/s]"], rows)
    multi, mrows = _multicopter_catalogue()
    text += "\n\nmulticopters (N parallel propellers; `spinlin hover NAME` for the relaxed hover):\n" + text_table(
        ["name", "kind", "propellers working/total", f"mass [{FIELD_UNITS['mass']}]", "source"], mrows)
    return {"vehicles": items, "multicopters": multi}, text


def _multicopter_catalogue() -> tuple[list[dict], list[list[str]]]:
    """JSON items and text rows (name, kind, working/total propellers, mass [kg], one-line source) of
    :data:`~spinlin.model.multicopter_catalogue.MULTICOPTER_CATALOGUE` (no hover is solved: a listing stays cheap)."""
    items, rows = [], []
    for name, factory in MULTICOPTER_CATALOGUE.items():
        v = factory()
        src = v.sources.get("name", "")
        failed = [k + 1 for k, p in enumerate(v.propellers) if p.failed]
        if failed:
            src += f"; propeller{'s' if len(failed) > 1 else ''} {', '.join(map(str, failed))} failed"
        work, total = len(v.working), v.n_propellers
        items.append({"name": name, "kind": v.kind, "propellers_working": work, "propellers_total": total,
                      "mass": v.mass, "source": src})
        rows.append([name, v.kind, f"{work}/{total}", num(v.mass, 4), src])
    return items, rows


# ---------------------------------------------------------------------------- hover
def _hover_rows(v: Vehicle, h: HoverSolution) -> list[list[str]]:
    """Rows ``quantity, x (or value), y, z, unit, meaning`` of the hover table."""

    def vec(name, x, unit, meaning):
        return [name] + [num(c) for c in display_clean(x)] + [unit, meaning]

    def scal(name, text, unit, meaning):
        return [name, text, "", "", unit, meaning]

    frac = "-" if not math.isfinite(v.f_max) else num(h.thrust_fraction, 4)
    rows = [
        vec("omega_B", h.omega_B, "rad/s", "body rates omega_bar^B"),
        scal("omega_bar", num(h.omega_bar), "rad/s", "spin rate |omega_bar|"),
        scal("thrust", num(h.thrust), "N", "hover thrust f_bar_P, (11)"),
        scal("thrust_fraction", frac, "-", "f_bar_P / f_max"),
        scal("rotor_speed", num(h.rotor_speed), "rad/s", "rotor speed relative to the body"),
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


def _hover_dict(h: HoverSolution) -> dict:
    d = h.as_dict()
    d.update(rotor_speed=h.rotor_speed, n_P_C=h.n_P_C, thrust_fraction=h.thrust_fraction,
             degenerate_c_frame=h.degenerate_c_frame)
    return d


def _mc_hover_rows(v: Multicopter, h: MulticopterHover) -> list[list[str]]:
    """Rows ``propeller, spin, rotor speed, air speed, thrust, power, status`` of a multicopter hover."""
    rows = []
    for i, p in enumerate(v.propellers):
        if p.failed:
            rows.append([str(i + 1), f"{p.spin:+d}", "0", "-", "0", "0", "failed"])
            continue
        ok = p.f_min <= h.thrusts[i] <= p.f_max
        rows.append([str(i + 1), f"{p.spin:+d}", num(h.rotor_speeds[i]), num(h.air_speeds[i]), num(h.thrusts[i], 4),
                     num(h.powers[i], 4), "ok" if ok else f"outside [{num(p.f_min)}, {num(p.f_max)}] N"])
    return rows


def _run_mc_hover(args: argparse.Namespace, v: Multicopter) -> tuple[dict, str]:
    """Relaxed hover of a multicopter selected by ``--rule`` (SPEC-multicopter §3)."""
    if args.all:
        raise OptionError("--all", True, "is not available for multicopters (an N-1 parameter family; "
                                         "spinlin.analysis.multicopter_family.hover_family traces it)")
    with as_options({"rule": "--rule"}):
        h = solve_hover(v, rule=args.rule or "min-power")
    out = {"vehicle": v.name, "kind": v.kind}
    out.update(h.as_dict())
    w = display_clean(h.omega_B)
    text = "\n".join([
        f"relaxed hover of {v.name} (multicopter, {len(v.working)} of {v.n_propellers} propellers working), "
        f"rule {h.rule}",
        f"  omega_B = ({', '.join(num(c) for c in w)}) rad/s; n = ({', '.join(num(c, 4) for c in display_clean(h.n))})",
        f"  power {num(h.power, 4)} W (7); hover radius {num(1e3 * h.hover_radius, 3)} mm (19); total thrust "
        f"{num(h.total_thrust, 4)} N; feasible: {'yes' if h.feasible else 'NO (thrust outside the limits)'}",
        "  speeds in the intended sense: rotor relative to the body, air relative to the air (SPEC-multicopter §2.4)",
        text_table(["propeller", "spin", "rotor speed [rad/s]", "air speed [rad/s]", "thrust [N]", "power [W]",
                    "thrust limits"], _mc_hover_rows(v, h), indent="  "),
    ])
    return out, text


def run_hover(args: argparse.Namespace) -> tuple[dict, str]:
    """Relaxed hover (``--all``: every distinct solution; ``--rule``: multicopter selection rule)."""
    v = load_vehicle(args, multicopter=True)
    if isinstance(v, Multicopter):
        return _run_mc_hover(args, v)
    if getattr(args, "rule", None) is not None:
        raise OptionError("--rule", args.rule, f"applies to multicopters only ({v.name} has no free hover parameter)")
    h = solve_hover(v)
    out = {"vehicle": v.name, "kind": v.kind}
    out.update(_hover_dict(h))
    blocks = []
    if args.all:
        sols = solve_hover(v, all_solutions=True)
        out["count"] = len(sols)
        out["solutions"] = [_hover_dict(s) for s in sols]
        for i, s in enumerate(sols, 1):
            blocks.append(f"relaxed hover of {v.name} ({v.kind}): solution {i} of {len(sols)}\n"
                          + text_table(_HOVER_HEADERS, _hover_rows(v, s)))
    else:
        blocks.append(f"relaxed hover of {v.name} ({v.kind})\n" + text_table(_HOVER_HEADERS, _hover_rows(v, h)))
    return out, "\n\n".join(blocks)


# ---------------------------------------------------------------------------- linearize
def _matrix_text(M: np.ndarray, rows: Sequence[str], cols: Sequence[str], corner: str) -> str:
    Mc = display_clean(M)
    body = [[r] + [num(x, 4) for x in Mc[i]] for i, r in enumerate(rows)]
    return text_table([corner] + list(cols), body, indent="  ")


def _check_attitude_flag(args: argparse.Namespace, v) -> bool:
    """True for the multicopter model (27); ``--attitude`` and the L-frame flags must fit the vehicle kind."""
    attitude = bool(getattr(args, "attitude", False))
    if isinstance(v, Multicopter):
        for opt in ("reduced", "motor") if attitude else ():
            if getattr(args, opt, False):
                raise OptionError(f"--{opt}", True, "does not apply to the reduced-attitude model (27)")
    elif attitude:
        raise OptionError("--attitude", True, f"applies to multicopters only ({v.name} is a single-rotor vehicle; "
                                              "spinlin.model.multicopter.as_multicopter converts it)")
    return attitude


def run_linearize(args: argparse.Namespace) -> tuple[dict, str]:
    """A, B about the hover (continuous, or ZOH with ``--dt``)."""
    dt = check_dt(args.dt)
    v = load_vehicle(args, multicopter=True)
    if _check_attitude_flag(args, v):
        model = linearize(v, model="attitude")
    else:
        model = linearize(v, reduced=args.reduced, motor=args.motor)
    if dt is not None:
        with as_options({"dt": "--dt"}):
            model = discretize(model, dt)
    out = {"vehicle": v.name, "kind": v.kind, "reduced": model.reduced, "motor": model.motor,
           "discrete": model.dt is not None}
    out.update(model.as_dict())
    what = "discrete (ZOH, dt = %s s)" % num(dt) if dt is not None else "continuous"
    unit_note = "A[i,j] in [unit_i]/[unit_j]" if dt is not None else "A[i,j] in [unit_i/s]/[unit_j]"
    h = model.hover
    if isinstance(v, Multicopter) and model.states[0] == "eta1":
        about = (f"  reduced-attitude model (27) about the {h.rule} hover omega_B = "
                 f"({', '.join(num(c) for c in display_clean(h.omega_B))}) rad/s; {model.notes[0]}")
        out["hover"] = h.as_dict()
    elif isinstance(v, Multicopter):
        about = (f"  L-frame model (Zhang2019 (32) coordinates) about the {h.source.rule} hover omega_B = "
                 f"({', '.join(num(c) for c in display_clean(h.omega_B))}) rad/s, total thrust {num(h.thrust)} N; "
                 f"reduced = {model.reduced}, motor = {model.motor}; {model.notes[0]}")
        out["hover"] = h.source.as_dict()
    else:
        about = (f"  about the hover |omega| = {num(h.omega_bar)} rad/s, f_P = {num(h.thrust)} N"
                 f"; reduced = {model.reduced}, motor = {model.motor}")
    text = "\n".join([
        f"linear model of {v.name} ({v.kind}): {model.n_states} states, {model.B.shape[1]} input(s), {what}",
        about,
        f"A ({unit_note}):",
        _matrix_text(model.A, model.states, model.states, "state"),
        "B:",
        _matrix_text(model.B, labels(model.states, model.state_units),
                     labels(model.inputs, model.input_units), "state [unit]"),
    ])
    return out, text


# ---------------------------------------------------------------------------- controllability
def _report_text(title: str, rep: ControllabilityReport) -> str:
    lams = display_clean(np.array([m.eigenvalue for m in rep.modes], dtype=complex))
    rows = [[num(l.real), num(l.imag), str(m.multiplicity), f"{m.sigma_min:.3e}",
             "yes" if m.controllable else "NO", "yes" if m.stable else "no"] for l, m in zip(lams, rep.modes)]
    table = text_table(["Re lambda [1/s]", "Im lambda [rad/s]", "mult", "sigma_min [-]", "controllable", "stable"],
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
            f"{cplx(c)} (x{mult.get(l, 1)})" for l, c in zip(rep.offending, display_clean(np.array(rep.offending)))))
    lines.append(f"  controllability-matrix rank (cross-check): {rep.ctrb_rank} of {rep.n_states}")
    return "\n".join(lines)


def run_controllability(args: argparse.Namespace) -> tuple[dict, str]:
    """PBH test of the full and reduced systems (and the reduced tests (37)-(39) of fixed-axis vehicles);
    for a multicopter, of the reduced-attitude model (27) (entry ``attitude``)."""
    v = load_vehicle(args, multicopter=True)
    if isinstance(v, Multicopter):
        att = linearize(v, model="attitude")
        ra = pbh(att.A, att.B, tol=PBH_TOL)
        full, red = linearize(v, att.hover), linearize(v, att.hover, reduced=True)
        rf, rr = pbh(full.A, full.B, tol=PBH_TOL), pbh(red.A, red.B, tol=PBH_TOL)
        out: dict[str, Any] = {"vehicle": v.name, "kind": v.kind, "tol": PBH_TOL, "hover": att.hover.as_dict(),
                               "attitude": ra.as_dict(), "full": rf.as_dict(), "reduced": rr.as_dict()}
        nin = full.B.shape[1]
        text = "\n\n".join([
            f"PBH controllability of {v.name} (multicopter) about its {att.hover.rule} hover; sigma_min of "
            f"[lambda I - A, B] on the balanced pair, relative to |[A B]|_2, threshold {PBH_TOL:g}",
            _report_text(f"reduced-attitude model (27), 5 states, {att.B.shape[1]} input(s) ({att.notes[0]}):", ra),
            _report_text(f"full 12-state L-frame system, {nin} thrust input(s) (Zhang2019 (33) coordinates):", rf),
            _report_text(f"reduced 11-state L-frame system, psi removed (Zhang2019 (36)), {nin} thrust input(s):", rr)])
        return out, text
    h = solve_hover(v)
    full = linearize(v, h)
    red = linearize(v, h, reduced=True)
    rf = pbh(full.A, full.B, tol=PBH_TOL)
    rr = pbh(red.A, red.B, tol=PBH_TOL)
    out: dict[str, Any] = {"vehicle": v.name, "kind": v.kind, "tol": PBH_TOL,
                           "full": rf.as_dict(), "reduced": rr.as_dict()}
    parts = [
        f"PBH controllability of {v.name} ({v.kind}); sigma_min of [lambda I - A, B] on the balanced "
        f"pair, relative to |[A B]|_2, threshold {PBH_TOL:g}",
        _report_text(f"full {full.n_states}-state system (Zhang2019 (33)):", rf),
        _report_text(f"reduced {red.n_states}-state system, psi removed (Zhang2019 (36)):", rr),
    ]
    if v.kind == "fixed-axis":
        rt = reduced_tests(red)
        out["reduced_tests"] = rt.as_dict()
        rows = [["U0 (37)", num(rt.det_U0), f"{rt.U0_sigma:.3e}"],
                ["Ui (38)", cplx(rt.det_Ui), f"{rt.Ui_sigma:.3e}"]]
        rows += [[f"Us({cplx(lam, 4)}) (39)", "-", f"{s:.3e}"] for lam, s in rt.Us]
        parts.append("reduced tests (Zhang2019 (37)-(39)); sigma = sigma_min/sigma_max [-]:\n"
                     + text_table(["test", "det", "sigma [-]"], rows, indent="  "))
    return out, "\n\n".join(parts)


# ---------------------------------------------------------------------------- lqr
def _k_unit(iu: str, su: str) -> str:
    return "-" if iu == su else f"{iu}/{su}"


def _eigen_table(d, dt: float | None) -> str:
    ev = display_clean(d.closed_loop_eigenvalues.astype(complex))
    if dt is None:
        erows = [[num(e.real), num(e.imag)] for e in ev]
        return text_table(["Re lambda [1/s]", "Im lambda [rad/s]"], erows, indent="  ")
    ce = display_clean(d.continuous_equivalent_eigenvalues)
    erows = [[num(e.real, 7), num(e.imag, 7), num(abs(e), 7), num(c.real), num(c.imag)] for e, c in zip(ev, ce)]
    return text_table(["Re z [-]", "Im z [-]", "|z| [-]", "Re log(z)/dt [1/s]", "Im log(z)/dt [rad/s]"],
                      erows, indent="  ")


def _run_mc_lqr(args: argparse.Namespace, v: Multicopter, dt: float | None) -> tuple[dict, str]:
    """LQR on the reduced-attitude model (27) with the Mueller2016 weights (SPEC-multicopter §4.5)."""
    if dt is not None:
        raise OptionError("--dt", dt, f"is not available for multicopters ({v.name}: continuous LQR on (27) only)")
    lq = multicopter_lqr(v)
    model = lq.design.model
    out: dict[str, Any] = {"vehicle": v.name, "kind": v.kind, "model": "attitude", "hover": model.hover.as_dict()}
    out.update(lq.as_dict())
    out["states"] = list(model.states)
    fix = (f"the rates carry {num(lq.rate_weight)} s^2/rad^2: with 0 a closed-loop eigenvalue had Re = "
           f"{num(lq.unfixed_max_real)} 1/s (SPEC-multicopter §4.5)" if lq.rate_fix else "rates 0 (the paper's)")
    Kc = display_clean(lq.design.K)
    krows = [[s, su] + [num(k, 5) for k in Kc[:, j]] for j, (s, su) in enumerate(zip(model.states, model.state_units))]
    ev = display_clean(lq.closed_loop_eigenvalues)
    text = "\n".join([
        f"LQR of {v.name} (multicopter) on the reduced-attitude model (27) about its {model.hover.rule} hover "
        f"(5 states, {len(model.inputs)} thrust input(s); {model.notes[0]})",
        f"  weights (Mueller2016 Sec. 4): Q = diag(20 on eta1, eta2; {fix}), R = I [N^-2]",
        "gain K [N per state unit] (u = -K xi), one column per input:",
        text_table(["state", "unit"] + [f"K[{u}]" for u in model.inputs], krows, indent="  "),
        f"closed-loop eigenvalues (decay rate {num(lq.decay_rate)} 1/s, min damping {num(lq.min_damping)}):",
        text_table(["Re lambda [1/s]", "Im lambda [rad/s]"], [[num(e.real), num(e.imag)] for e in ev], indent="  "),
    ])
    return out, text


def run_lqr(args: argparse.Namespace) -> tuple[dict, str]:
    """LQR gain with the Zhang2019 Sec. 4 weights (continuous, or discrete with ``--dt``)."""
    dt = check_dt(args.dt)
    v = load_vehicle(args, multicopter=True)
    lframe = bool(getattr(args, "lframe", False))
    if lframe and not isinstance(v, Multicopter):
        raise OptionError("--lframe", True, f"applies to multicopters only ({v.name} is designed on its L-frame "
                                            "model already)")
    if isinstance(v, Multicopter) and not lframe:
        return _run_mc_lqr(args, v, dt)
    with as_options({"dt": "--dt"}):
        d = lqr_for_vehicle(v, dt=dt)
    model = d.model
    out: dict[str, Any] = {"vehicle": v.name, "kind": v.kind, "motor": model.motor, "discrete": dt is not None}
    out.update(d.as_dict())
    out["Q_diag"] = np.diag(d.Q).tolist()
    out["R"] = np.asarray(d.R).tolist()
    if dt is not None:
        out["continuous_equivalent_eigenvalues"] = [[float(e.real), float(e.imag)]
                                                   for e in d.continuous_equivalent_eigenvalues]
    weights = ", ".join(f"{s}={num(q)}" for s, q in zip(model.states, np.diag(d.Q)) if q != 0)
    what = f"discrete, ZOH at dt = {num(dt)} s (Zhang2019 (46))" if dt is not None else "continuous"
    iu = model.input_units[0] if len(set(model.input_units)) == 1 else "input"
    Kc = display_clean(d.K)
    krows = [[s, _k_unit(iu, su)] + [num(k, 5) for k in Kc[:, j]]
             for j, (s, su) in enumerate(zip(model.states, model.state_units))]
    ktab = text_table(["state", "K unit"] + [f"K[{u}]" for u in model.inputs], krows, indent="  ")
    text = "\n".join([
        f"LQR of {v.name} ({v.kind}) on the {'motor-augmented ' if model.motor else ''}reduced model "
        f"({model.n_states} states, input {', '.join(model.inputs)}), {what}",
        f"  weights (Zhang2019 Sec. 4): Q = diag({weights}; others 0), R = {num(float(np.asarray(d.R).ravel()[0]))} I",
        "gain K (u = -K x), one column per input:",
        ktab,
        "closed-loop eigenvalues:",
        _eigen_table(d, dt),
    ])
    return out, text
