#!/usr/bin/env python
"""Zhang2019 Monospinner, reproduced: hover, A_c, eigenvalues, controllability, LQR.

Writes ``OUT/report.md``, ``OUT/data.json`` and PNG figures::

    python analyses/zhang2019_monospinner.py --out reports/zhang2019_monospinner

Everything numeric comes from the library (:mod:`spinlin.analysis.hover`, :mod:`spinlin.analysis.linearize`,
:mod:`spinlin.analysis.controllability`, :mod:`spinlin.analysis.lqr`); this script only collects, compares
with the published numbers of Zhang2019 (55)-(61) and the independent values of SPEC §2.1,
and renders.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import spinlin
from spinlin.model.catalogue import bernardes2023, monospinner
from spinlin.analysis.controllability import distance_to_uncontrollability, pbh, reduced_tests
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.linearize import linearize
from spinlin.analysis.lqr import lqr_for_vehicle, zhang_costs
from spinlin.report.plotting import plot_eigenvalues, plot_matrix_comparison, plot_sigma_min
from spinlin.data.published import ZHANG2019_A_C, ZHANG2019_EIG, ZHANG2019_EIG_TEXT, ZHANG2019_HOVER
from spinlin.report import ReportWriter, base_study_parser, fmt_complex, fmt_num, run_study
from spinlin.model.vehicle import FIELD_UNITS, vehicle_to_dict

PROG = "zhang2019_monospinner"
DEFAULT_OUT = "reports/zhang2019_monospinner"
PBH_TOL = 1e-9  # spinlin.analysis.controllability.pbh default (relative to |[A B]|)
DT = 1e-3  # Zhang2019 Sec. 7: controller at 1000 Hz; (46) ZOH

# --------------------------------------------------------------------------- published data
#: SPEC §2.1: values of an independent implementation with the identified parameters.
SPEC_HOVER = {"omega_B": [6.616, -2.029, 24.713], "thrust": 2.1190, "n_P_C": [-0.2697, 0.0, 0.9630],
              "s_x_C": 4.17e-3, "v_y_C": 0.107}
SPEC_A_S = np.array([[-3.717, -16.735, 1.508], [19.916, 0.443, 10.905], [-0.098, -6.781, -0.521]])
SPEC_B_S = np.array([-9.130, -66.041, 3.153])
SPEC_EIG_TEXT = "{0 (×2), ±25.66i (×3 each), −1.114 ± 20.068i, −1.568, −13.333}"

#: SPEC §7: reduced C-frame nutation pair of bernardes2023 with the physical rotor sign.
SPEC_BERNARDES_NUTATION = complex(-2.13, 42.24)

STATE_TEX = {"s_x": "δs_x [m]", "s_y": "δs_y [m]", "s_z": "δs_z [m]", "v_x": "δv_x [m/s]", "v_y": "δv_y [m/s]",
             "v_z": "δv_z [m/s]", "phi": "δφ [rad]", "theta": "δθ [rad]", "psi": "δψ [rad]", "p": "δp [rad/s]",
             "q": "δq [rad/s]", "r": "δr [rad/s]", "f_P": "δf_P [N]"}
GAIN_UNITS = {"m": "N/m", "m/s": "N s/m", "rad": "N/rad", "rad/s": "N s/rad", "N": "N/N"}

CONVENTIONS = [
    "Frames (SPEC §1): E inertial with z up and g^E = (0, 0, −9.81) m/s²; B body-fixed (motor arm along x_B, "
    "n_P^B = (0, 0, 1)); rates (p, q, r) are ω_BE expressed in C.",
    "C-frame sign decision (SPEC §1): z_C = n_a = ω̄_B/‖ω̄_B‖, y_C = (n_P × z_C)/‖n_P × z_C‖, x_C = y_C × z_C, "
    "so n_P,x^C ≤ 0 (here −0.2697). This is the choice that reproduces the signs of (56): "
    "A[v_x, f_P] = n_P,x^C/m < 0, s̄_x^C > 0, v̄_y^C > 0, A[s_y, r] = −s̄_x^C, A[v_x, r] = +v̄_y^C. "
    "The other admissible choice (y_C = z_C × n_P) flips x_C and y_C and with them these entries and the signs of "
    "the p/q rows and columns of A_S^C.",
    "Gravity block sign: (34) prints −⟦g^E×⟧ in the (v, [φ θ ψ]) block. With g^E = (0, 0, −9.81) that gives "
    "∂v̇_x/∂θ = −9.81 and ∂v̇_y/∂φ = +9.81, the opposite of (56) (+9.81 and −9.81). spinlin linearises (23) with "
    "the passive R^CL = R_x(φ)R_y(θ)R_z(ψ) of (17)–(20): R^CL ≈ I − ⟦δ×⟧, so R^CL g^E ≈ g^E + ⟦g^E×⟧δ, i.e. the "
    "block is +⟦g^E×⟧ and agrees with (56). (34) is consistent with (56) only if read with g^E = +‖g‖e_z; "
    "we treat the sign in (34) as a typo and follow (56).",
    "Euler angles: R^CL = R_x(φ)R_y(θ)R_z(ψ), passive (frame) rotations (18)–(20); the L-frame turns about z_E at ω̄; "
    "the hover has φ̄ = θ̄ = ψ̄ = 0 (C coincides with L).",
    "State order of A_c (58): δs^C (3), δv^C (3), δφ, δθ, δp, δq, δr, δf_P; input u = f_com − f̄_P [N]. "
    "Full 12-state system (32): δs^C, δv^C, δφ, δθ, δψ, δp, δq, δr with input δf_P; reduced 11-state: ψ removed (36).",
    "Units: m, m/s, rad, rad/s, N, s; A entries in the units of (row state)/(column state · s).",
    "Propeller: left-handed (ω_PB = (0, 0, −Ω)), thrust from the speed relative to E, f_P = κ_f (ω_PE·n_P)², "
    "and I_P ω̇_PE ≈ I_P ω̇ (the motor's own acceleration I_Pz Ω̇ is neglected, SPEC §2).",
    "Motor lag (42): τ_mot = 1/13.33 s, read off row 12 of (56); B_c = (0, …, 0, 1/τ_mot).",
    "PBH decisions (SPEC §4): σ_min([λI − A, B]) relative to ‖[A B]‖₂ of a balanced copy of the pair, tolerance 1e-9; "
    "numerically repeated eigenvalues are clustered (multiplicity column). Margin = smallest relative σ_min over "
    "the modes with Re λ ≥ 0; 'decades' = log10(margin/tol).",
    "Discrete LQR: ZOH at dt = 1 ms (46), python-control dlqr with the same Q and R per sample as the continuous "
    "design (the paper gives no discrete weights); its poles are mapped back with s = log(z)/dt.",
    "Published hover (59) labels the velocity 'v̄_x^C = 0.11 m/s'; by (25) v̄_x^C = 0 and the number is v̄_y^C.",
]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options (``--out DIR``)."""
    return base_study_parser(PROG, __doc__, DEFAULT_OUT).parse_args(argv)


# --------------------------------------------------------------------------- helpers
def _clean(z: complex, rel: float = 1e-9) -> complex:
    """Drop round-off real/imaginary parts (display only)."""
    z = complex(z)
    s = max(1.0, abs(z))
    return complex(0.0 if abs(z.real) < rel * s else z.real, 0.0 if abs(z.imag) < rel * s else z.imag)


def _modes_rows(rep) -> list[list]:
    return [[fmt_complex(_clean(m.eigenvalue), ".5g"), m.multiplicity, m.sigma_min, m.controllable, m.stable]
            for m in rep.modes]


def _eig_sorted(M: np.ndarray) -> np.ndarray:
    ev = np.linalg.eigvals(M)
    ev = np.where(np.abs(ev.imag) < 1e-9 * max(1.0, np.max(np.abs(ev))), ev.real + 0j, ev)
    return ev[np.lexsort((np.round(ev.imag, 9), np.round(ev.real, 9)))]


def _fmt_vec(x, fmt=".4g") -> str:
    return "(" + ", ".join(fmt_num(float(v), fmt) for v in np.ravel(x)) + ")"


def _param_value(v) -> str:
    if isinstance(v, list):
        if v and isinstance(v[0], list):
            return "[" + "; ".join(", ".join(fmt_num(float(x), ".4g") for x in row) for row in v) + "]"
        return "(" + ", ".join(fmt_num(float(x), ".4g") if x is not None else "inf" for x in v) + ")"
    return fmt_num(v, ".6g")


def _controllability(model) -> dict:
    rep = pbh(model.A, model.B, tol=PBH_TOL)
    dist, lam = distance_to_uncontrollability(model.A, model.B)
    d = rep.as_dict()
    d["distance_to_uncontrollability"] = dist
    d["distance_minimiser"] = lam
    d["uncontrollable_modes"] = [complex(l) for l in rep.uncontrollable]
    d["states"] = list(model.states)
    return {"report": rep, "distance": dist, "distance_lambda": lam, "json": d}


# --------------------------------------------------------------------------- computation
def compute() -> dict:
    """All numbers of the report (no rendering)."""
    v = monospinner()
    h = solve_hover(v)
    full = linearize(v, h)
    red = linearize(v, h, reduced=True)
    Ac = linearize(v, h, reduced=True, motor=True)
    res = {"vehicle": v, "hover": h, "full": full, "reduced": red, "Ac": Ac}
    res["ctrl"] = {"full": _controllability(full), "reduced": _controllability(red), "Ac": _controllability(Ac)}
    res["rtests"] = reduced_tests(red)
    res["zero_columns_full"] = [full.states[j] for j in range(full.A.shape[1]) if not np.any(full.A[:, j])]
    res["lqr_c"] = lqr_for_vehicle(v, hover=h)
    res["lqr_d"] = lqr_for_vehicle(v, dt=DT, hover=h)
    # bernardes2023
    b = bernardes2023()
    hb = solve_hover(b)
    bfull = linearize(b, hb)
    bred = linearize(b, hb, reduced=True)
    res["b"] = {"vehicle": b, "hover": hb, "full": bfull, "reduced": bred,
                "ctrl_full": pbh(bfull.A, bfull.B, tol=PBH_TOL), "ctrl_reduced": pbh(bred.A, bred.B, tol=PBH_TOL),
                "lqr": lqr_for_vehicle(b, hover=hb)}
    return res


# --------------------------------------------------------------------------- rendering
# Each ``_section_*`` writes one report section into ``rw`` and its numbers into ``rw.data``.
def _section_conventions(rw: ReportWriter) -> None:
    rw.section("Conventions and decisions")
    rw.bullets(CONVENTIONS)
    rw.data["conventions"] = CONVENTIONS


def _section_vehicle(rw: ReportWriter, v) -> None:
    data = rw.data
    rw.section("Vehicle parameters (monospinner)")
    vd = vehicle_to_dict(v)
    rows = []
    for k, val in vd.items():
        if k in ("sources", "name", "alpha_max", "rotor_speed_band", "body_origin_z"):
            continue  # swashplateless-only / bookkeeping fields
        if k == "inertia":
            val_s = "[" + "; ".join(", ".join(fmt_num(x * 1e5, ".4g") for x in row) for row in val) + "] × 1e-5"
        else:
            val_s = _param_value(val)
        rows.append([k, val_s, FIELD_UNITS.get(k, "—"), v.sources.get(k, "—")])
    rw.table(["parameter", "value", "unit", "source"], rows, align=["l", "r", "l", "l"])
    rw.para("'identified' parameters are not published in Zhang2019; SPEC §2.1 fixed them by fitting this model to "
            "the published hover (59)–(61) and the (A_S^C, B_S^C) block of (56).")
    data["vehicle"] = vd


def _section_hover(rw: ReportWriter, v, h) -> None:
    data = rw.data
    rw.section("Relaxed hover")
    pub_nPx = ZHANG2019_A_C[3, 11] * v.mass
    pub_nPz = ZHANG2019_A_C[5, 11] * v.mass
    hv = [
        ("ω̄_B,x", "rad/s", h.omega_B[0], ZHANG2019_HOVER["omega_B"][0], SPEC_HOVER["omega_B"][0], "(60)"),
        ("ω̄_B,y", "rad/s", h.omega_B[1], ZHANG2019_HOVER["omega_B"][1], SPEC_HOVER["omega_B"][1], "(60)"),
        ("ω̄_B,z", "rad/s", h.omega_B[2], ZHANG2019_HOVER["omega_B"][2], SPEC_HOVER["omega_B"][2], "(60)"),
        ("ω̄ = ‖ω̄_B‖", "rad/s", h.omega_bar, ZHANG2019_A_C[0, 1], float(np.linalg.norm(SPEC_HOVER["omega_B"])),
         "(56) entry (1,2)"),
        ("f̄_P", "N", h.thrust, ZHANG2019_HOVER["thrust"], SPEC_HOVER["thrust"], "(61)"),
        ("n_P,x^C", "-", h.n_P_C[0], pub_nPx, SPEC_HOVER["n_P_C"][0], "(56) (4,12) × m"),
        ("n_P,z^C", "-", h.n_P_C[2], pub_nPz, SPEC_HOVER["n_P_C"][2], "(56) (6,12) × m"),
        ("s̄_x^C", "mm", h.s_C[0] * 1e3, ZHANG2019_HOVER["s_x_C"] * 1e3, SPEC_HOVER["s_x_C"] * 1e3, "(59)"),
        ("v̄_y^C", "m/s", h.v_C[1], ZHANG2019_HOVER["v_y_C"], SPEC_HOVER["v_y_C"], "(59) (printed as v̄_x^C)"),
    ]
    rw.table(["quantity", "unit", "spinlin", "Zhang2019", "SPEC §2.1", "spinlin − SPEC", "published in"],
             [[q, u, o, p, s, o - s, src] for q, u, o, p, s, src in hv],
             floatfmt=["s", "s", ".5g", ".4g", ".5g", "+.1e", "s"], align=["l", "l", "r", "r", "r", "r", "l"])
    rw.para(f"Other hover quantities: rotor speed relative to the body Ω̄ = {h.rotor_speed:.1f} rad/s, "
            f"f̄_P/f_max = {h.thrust_fraction:.3f} (Zhang2019 Sec. 5.2.1: about 75 %), "
            f"n_a^B = {_fmt_vec(h.n_a_B)}, hover residual ‖ω̇‖ = {h.residual:.1e} rad/s², "
            f"f̄_P (n_P·n_a) − m g = {h.thrust * float(v.n_P @ h.n_a_B) - v.weight:.1e} N (check of (10)).")
    rw.matrix(h.R_CB, ["x_C", "y_C", "z_C"], ["x_B", "y_B", "z_B"], floatfmt=".5f",
              caption="R^CB (rows: C axes in B)")
    data["hover"] = {"spinlin": {**h.as_dict(), "n_P_C": h.n_P_C, "rotor_speed": h.rotor_speed,
                                 "thrust_fraction": h.thrust_fraction},
                     "zhang2019": {**ZHANG2019_HOVER, "n_P_C_from_56": [pub_nPx, 0.0, pub_nPz],
                                   "omega_bar_from_56": ZHANG2019_A_C[0, 1]},
                     "spec": SPEC_HOVER}


def _section_A_c(rw: ReportWriter, h, Ac) -> None:
    data = rw.data
    rw.section("Motor-augmented reduced system A_c (12 × 12)")
    labels = list(Ac.states)
    D = Ac.A - ZHANG2019_A_C
    rw.para("States (58) in this order, input u = f_com − f̄_P. spinlin's A_c, the published (56) and their "
            "difference (spinlin − published); entries rounded for display only.")
    rw.matrix(Ac.A, labels, labels, floatfmt=".3f", caption="A_c, spinlin")
    rw.matrix(ZHANG2019_A_C, labels, labels, floatfmt=".3f", caption="A_c, Zhang2019 (56) as printed")
    rw.matrix(D, labels, labels, floatfmt=".3f", caption="difference spinlin − (56)")
    rw.matrix(Ac.B, labels, ["u [N]"], floatfmt=".3f", caption="B_c, spinlin (not printed in Zhang2019)")
    imax = np.unravel_index(np.argmax(np.abs(D)), D.shape)
    fig = plot_matrix_comparison(Ac.A, ZHANG2019_A_C, rw.figure_path("A_c_comparison.png"), row_labels=labels,
                                 col_labels=labels, titles=("A_c spinlin", "A_c Zhang2019 (56)",
                                                            "difference spinlin − (56)"),
                                 suptitle="Monospinner motor-augmented reduced system (entries in SI units)")
    rw.figure(fig, "A_c of spinlin, of Zhang2019 (56), and their difference (linear colour scale, ±max|diff|; "
                   "difference cells below 0.005 in magnitude are not annotated).")
    rw.para(f"Largest difference: {D[imax]:+.3f} at ({labels[imax[0]]}, {labels[imax[1]]}). Outside the A_S^C/B_S^C "
            f"block the differences are ω̄ (spinlin {h.omega_bar:.3f} vs printed 25.65 rad/s) and rounding "
            f"(max |diff| outside rows p, q, r: "
            f"{np.max(np.abs(np.delete(D, [labels.index(n) for n in 'pqr'], axis=0))):.3f}). "
            "SPEC §2.1 notes that the published A_S^C differs by up to 0.31 in single entries because the paper's "
            "drag and propeller data are unknown; the SPEC independent values below agree with spinlin.")
    AS, BS = Ac.A_S, Ac.B_S
    rows = []
    for i, r in enumerate("pqr"):
        for j, c in enumerate(["p", "q", "r", "f_P"]):
            ours = AS[i, j] if j < 3 else BS[i]
            spec = SPEC_A_S[i, j] if j < 3 else SPEC_B_S[i]
            pub = ZHANG2019_A_C[8 + i, 8 + j]
            rows.append([f"({r}, {c})", ours, spec, ours - spec, pub, ours - pub])
    rw.table(["entry", "spinlin", "SPEC §2.1", "spinlin − SPEC", "Zhang2019 (56)", "spinlin − (56)"], rows,
             floatfmt=["s", ".4f", ".3f", "+.1e", ".2f", "+.3f"],
             caption="A_S^C (columns p, q, r) and B_S^C (column f_P): spinlin vs SPEC §2.1 vs (56)")
    spec_err = max(float(np.max(np.abs(AS - SPEC_A_S))), float(np.max(np.abs(BS - SPEC_B_S))))
    rw.para(f"max |spinlin − SPEC| over A_S^C, B_S^C = {spec_err:.1e} (SPEC tolerance for tests 1e-3; the SPEC "
            "values are given to 3 decimals).")
    data["A_c"] = {"states": labels, "A": Ac.A, "B": Ac.B, "zhang2019_A": ZHANG2019_A_C, "difference": D,
                   "max_abs_difference": float(np.max(np.abs(D))),
                   "max_abs_difference_at": [labels[imax[0]], labels[imax[1]]],
                   "A_S": AS, "B_S": BS, "spec_A_S": SPEC_A_S, "spec_B_S": SPEC_B_S, "max_abs_diff_spec": spec_err}


def _section_eigenvalues(rw: ReportWriter, res: dict) -> None:
    data, Ac = rw.data, res["Ac"]
    rw.section("Eigenvalues of A_c")
    rep_Ac = res["ctrl"]["Ac"]["report"]
    ev = _eig_sorted(Ac.A)
    ev_pub_matrix = _eig_sorted(ZHANG2019_A_C)
    rw.table(["eigenvalue (spinlin)", "multiplicity"],
             [[fmt_complex(_clean(m.eigenvalue), ".5g"), m.multiplicity] for m in rep_Ac.modes], align=["r", "r"])
    rw.bullets([f"Zhang2019 (text after (58)): {ZHANG2019_EIG_TEXT}",
                f"SPEC §2.1 independent: {SPEC_EIG_TEXT}",
                "eigenvalues of the printed (56) matrix, recomputed: "
                + ", ".join(fmt_complex(z, ".4g") for z in ev_pub_matrix)])
    rw.para("spinlin agrees with SPEC to the printed digits except the motor pole: spinlin −13.330 = −1/τ_mot with "
            "τ_mot = 1/13.33 s (row 12 of (56)); SPEC's '−13.333' corresponds to τ_mot = 0.075 s. The published "
            "'−0.9 ± 20.0i' and '−1.6' are the eigenvalues of the published A_S^C (recomputed above), which differs "
            "from the identified one (see the A_S^C table).")
    data["eigenvalues"] = {"spinlin": ev, "zhang2019_text": ZHANG2019_EIG_TEXT, "zhang2019_values": ZHANG2019_EIG,
                           "zhang2019_matrix_recomputed": ev_pub_matrix, "spec_text": SPEC_EIG_TEXT}


def _section_controllability(rw: ReportWriter, res: dict) -> None:
    data = rw.data
    rw.section("Controllability (PBH)")
    sysnames = {"full": "full 12-state (32), input δf_P", "reduced": "reduced 11-state (36), input δf_P",
                "Ac": "A_c: reduced + motor state (43), input f_com − f̄"}
    vrows = []
    for key, name in sysnames.items():
        c = res["ctrl"][key]
        r = c["report"]
        vrows.append([name, r.n_states, r.controllable, r.stabilizable, r.margin, r.margin_decades, r.ctrb_rank,
                      c["distance"], fmt_complex(c["distance_lambda"], ".4g"),
                      ", ".join(fmt_complex(l, ".4g") for l in r.offending) or "—"])
    rw.table(["system", "n", "controllable", "stabilisable", "margin", "decades above tol", "ctrb rank",
              "dist. to uncontrollability", "at λ", "offending modes"], vrows,
             floatfmt=["s", "d", "s", "s", ".3e", ".2f", "d", ".3e", "s", "s"],
             align=["l", "r", "c", "c", "r", "r", "r", "r", "r", "l"])
    rw.para(f"Full system: the columns of A for {', '.join(res['zero_columns_full'])} are zero, so [−A B] has rank ≤ 11 "
            "at λ = 0 (Zhang2019 Sec. 3.2.1): never stabilisable. Distances to uncontrollability are relative to "
            "‖[A B]‖ of the balanced pair, minimised locally (Nelder–Mead from every eigenvalue), i.e. upper bounds.")
    for key, name in sysnames.items():
        rw.table(["λ [1/s]", "multiplicity", "σ_min (rel.)", "controllable", "stable"],
                 _modes_rows(res["ctrl"][key]["report"]), floatfmt=["s", "d", ".3e", "s", "s"],
                 align=["r", "r", "r", "c", "c"], caption=f"PBH modes, {name}")
    rt = res["rtests"]
    rrows = [["U_0 (37), λ = 0", fmt_num(rt.det_U0, ".5g"), rt.U0_sigma, rt.U0_sigma > PBH_TOL],
             ["U_i (38), λ = ω̄i", fmt_complex(rt.det_Ui, ".5g"), rt.Ui_sigma, rt.Ui_sigma > PBH_TOL]]
    for lam, s in rt.Us:
        rrows.append([f"U_s(λ) (39), λ = {fmt_complex(lam, '.4g')}", "—", s, s > PBH_TOL])
    rw.table(["test", "det", "σ_min/σ_max", "full rank"], rrows, floatfmt=["s", "s", ".3e", "s"],
             align=["l", "r", "r", "c"], caption="Reduced tests of Zhang2019 Sec. 3.2.2 (reduced 11-state system)")
    rw.para("All reduced tests have full rank, in agreement with the PBH verdict 'reduced controllable' and with "
            "Zhang2019 Sec. 6 ('the pair (A_c, B_c) is controllable').")
    fig = plot_sigma_min({name: res["ctrl"][k]["report"].modes for k, name in
                          [("full", "full 12-state"), ("reduced", "reduced 11-state"), ("Ac", "A_c (with motor)")]},
                         rw.figure_path("pbh_sigma_min.png"), tol=PBH_TOL,
                         title="Monospinner: PBH σ_min per eigenvalue")
    rw.figure(fig, "PBH σ_min per eigenvalue (crosses: below the tolerance, i.e. uncontrollable). The full system's "
                   "λ = 0 mode (ψ and s_z) sits at round-off.")
    data["controllability"] = {k: res["ctrl"][k]["json"] for k in sysnames}
    data["reduced_tests"] = rt.as_dict()
    data["zero_columns_full"] = res["zero_columns_full"]


def _section_lqr(rw: ReportWriter, res: dict) -> None:
    data, Ac = rw.data, res["Ac"]
    rw.section("LQR (Zhang2019 Sec. 4)")
    dc, dd = res["lqr_c"], res["lqr_d"]
    Q, R = zhang_costs(Ac)
    rw.para("Design model: A_c, B_c (motor-augmented reduced, 12 states). Weights of Zhang2019 Sec. 4: Q = "
            f"diag({', '.join(fmt_num(q, 'g') for q in np.diag(Q))}) (positions 1, roll and pitch 10, others 0), "
            f"R = {fmt_num(float(R[0, 0]), 'g')}. Continuous: `control.lqr`; discrete: ZOH at {DT * 1e3:g} ms and "
            "`control.dlqr` with the same Q, R per sample.")
    krows = []
    for j, s in enumerate(Ac.states):
        krows.append([STATE_TEX[s], GAIN_UNITS[Ac.state_units[j]], dc.K[0, j], dd.K[0, j], dd.K[0, j] - dc.K[0, j]])
    rw.table(["state", "gain unit", "K continuous", "K_d (1 kHz)", "K_d − K"], krows,
             floatfmt=["s", "s", ".4f", ".4f", "+.4f"], align=["l", "l", "r", "r", "r"], caption="LQR gains, u = −K x")
    ev_c = dc.closed_loop_eigenvalues
    ev_c = ev_c[np.lexsort((ev_c.imag, np.round(ev_c.real, 9)))]
    z = dd.closed_loop_eigenvalues
    s_d = dd.continuous_equivalent_eigenvalues
    order = np.lexsort((s_d.imag, np.round(s_d.real, 9)))
    z, s_d = z[order], s_d[order]
    # pair each discrete pole with the nearest continuous one for the difference column
    match = [ev_c[int(np.argmin(np.abs(ev_c - sd)))] for sd in s_d]
    prow = [[fmt_complex(c, ".5g"), fmt_complex(zz, ".6f"), abs(zz), fmt_complex(sd, ".5g"), abs(sd - c)]
            for c, zz, sd in zip(match, z, s_d)]
    rw.table(["continuous λ [1/s]", "discrete z [-]", "|z|", "log(z)/dt [1/s]", "|log(z)/dt − λ|"], prow,
             floatfmt=["s", "s", ".6f", "s", ".1e"], align=["r", "r", "r", "r", "r"],
             caption="Closed-loop poles")
    slowest = ev_c[np.argmax(ev_c.real)]
    rw.para(f"All closed-loop poles are stable (max Re λ = {np.max(ev_c.real):.4f} 1/s, slowest "
            f"{fmt_complex(slowest, '.4g')}; max |z| = {np.max(np.abs(z)):.6f}). The 1 kHz design is close to the "
            f"continuous one (largest pole difference {np.max([p[-1] for p in prow]):.1e} 1/s; gains differ by up "
            f"to {np.max(np.abs(dd.K - dc.K)):.3f}, the weakly controllable directions make the gain sensitive "
            "while the poles barely move).")
    ev_open = _eig_sorted(Ac.A)
    fig = plot_eigenvalues({"open loop A_c (spinlin)": ev_open, "Zhang2019 open loop (text)": ZHANG2019_EIG,
                            "closed loop, continuous LQR": ev_c, "closed loop, 1 kHz LQR: log(z)/dt": s_d},
                           rw.figure_path("eigenvalues_open_closed.png"), zoom_xlim=(-3.0, 0.5),
                           title="Monospinner A_c: open- and closed-loop eigenvalues")
    rw.figure(fig, "Eigenvalues of A_c (open loop) and of the LQR closed loops (continuous, and 1 kHz mapped back by "
                   "log(z)/dt); right: zoom on the lightly damped poles.")
    data["lqr"] = {"Q_diag": np.diag(Q), "R": R, "states": list(Ac.states),
                   "continuous": {"K": dc.K[0], "closed_loop_eigenvalues": ev_c},
                   "discrete": {"dt": DT, "K": dd.K[0], "closed_loop_z": z, "log_z_over_dt": s_d}}


def _section_bernardes2023(rw: ReportWriter, res: dict) -> None:
    data = rw.data
    b = res["b"]
    bv, bh = b["vehicle"], b["hover"]
    rw.section("bernardes2023 (swashplateless mono-rotor): hover and verdicts")
    AS_b = b["reduced"].A_S
    nut = _eig_sorted(AS_b)
    rw.table(["quantity", "spinlin", "expected (SPEC §2.1 / §7)"], [
        ["m [kg]", bv.mass, "m_b + m_s + m_p = 0.417422"],
        ["ω̄_B [rad/s]", _fmt_vec(bh.omega_B, ".6g"), "(0, 0, 17.3335)"],
        ["f̄ [N]", bh.thrust, f"m g = {bv.weight:.6g}"],
        ["Ω̄ (rotor speed rel. body) [rad/s]", bh.rotor_speed, "Ω_h = sqrt(m g/k_f) ≈ 884.0"],
        ["C-frame", "degenerate (n_P ∥ n_a): completion x_C = e_x, R^CB = I" if bh.degenerate_c_frame else "regular",
         "SPEC §1: any fixed completion, documented"],
        ["eig A_S^C (reduced, C-frame) [1/s]", ", ".join(fmt_complex(e, ".4g") for e in nut),
         f"nutation pair {fmt_complex(SPEC_BERNARDES_NUTATION, '.4g')} (physical rotor sign)"],
    ], floatfmt=["s", ".6g", "s"], align=["l", "r", "l"])
    brows = []
    for name, rep in (("full 12-state", b["ctrl_full"]), ("reduced 11-state", b["ctrl_reduced"])):
        brows.append([name, rep.controllable, rep.stabilizable, rep.margin, rep.ctrb_rank,
                      ", ".join(fmt_complex(l, ".4g") for l in rep.offending) or "—"])
    rw.table(["system (input: thrust vector in C, 3 inputs)", "controllable", "stabilisable", "margin", "ctrb rank",
              "offending modes"], brows, floatfmt=["s", "s", "s", ".3e", "d", "s"], align=["l", "c", "c", "r", "r", "l"])
    evb = b["lqr"].closed_loop_eigenvalues
    rw.para("As required by SPEC §4 for both catalogue vehicles: full not stabilisable (λ = 0 from s_z and ψ), reduced "
            f"controllable. LQR on the reduced 11-state model (same weights, R = I₃): slowest closed-loop pole "
            f"{fmt_complex(evb[np.argmax(evb.real)], '.4g')} 1/s.")
    data["bernardes2023"] = {"vehicle": vehicle_to_dict(bv), "hover": {**bh.as_dict(), "rotor_speed": bh.rotor_speed,
                                                                      "degenerate_c_frame": bh.degenerate_c_frame},
                             "A_S_eigenvalues": nut, "controllability_full": b["ctrl_full"].as_dict(),
                             "controllability_reduced": b["ctrl_reduced"].as_dict(),
                             "lqr_closed_loop_eigenvalues": evb[np.lexsort((evb.imag, np.round(evb.real, 9)))]}


def _section_issues(rw: ReportWriter, Ac) -> None:
    D = Ac.A - ZHANG2019_A_C
    rw.section("Issues noticed")
    issues = [
        "Zhang2019 (34): the gravity block is printed −⟦g^E×⟧; with g^E = (0, 0, −g) the correct block (and the one "
        "in (56)) is +⟦g^E×⟧ (see Conventions).",
        "Zhang2019 (59): 'v̄_x^C = 0.11 m/s' is v̄_y^C (v̄_x^C = 0 by (25)); (37) writes V_0 = (v̄_v^C, 0, 0) for "
        "(v̄_y^C, 0, 0).",
        f"Zhang2019 (56) vs the identified model: A_S^C/B_S^C entries differ by up to {np.max(np.abs(D[8:11])):.2f} "
        "(SPEC §2.1: the paper's drag and propeller data are unknown); the published eigenvalues −0.9 ± 20.0i and −1.6 "
        "are those of the printed matrix.",
        "SPEC §2.1 lists the motor pole as −13.333 while τ_mot = 1/13.33 s gives −13.330 (a 2e-4 relative mismatch "
        "inside SPEC; spinlin follows row 12 of (56)).",
    ]
    rw.bullets(issues)
    rw.data["issues"] = issues


def render(res: dict, out: Path) -> ReportWriter:
    """Write report.md, data.json and figures of ``res`` into ``out``."""
    rw = ReportWriter(out, "Zhang2019 Monospinner reproduced with spinlin")
    v, h, Ac = res["vehicle"], res["hover"], res["Ac"]
    data = rw.data
    data["meta"] = {"generator": "analyses/zhang2019_monospinner.py", "spinlin_version": spinlin.__version__,
                    "pbh_tol": PBH_TOL, "dt_discrete": DT,
                    "sources": {"Zhang2019": "shared/seeds/002_e89810e0278cc26e.txt",
                                "SPEC": "shared/SPEC.md §2.1, §4, §5"}}
    rw.para("Generated by `analyses/zhang2019_monospinner.py` (`make report`). Sources: Zhang2019 (Mechatronics 2019, "
            "equations (55)–(61)) and the independent values listed in SPEC §2.1. All numbers below are computed by "
            "the spinlin pipeline hover → linearise → PBH → LQR; `data.json` holds them at full precision.")

    _section_conventions(rw)
    _section_vehicle(rw, v)
    _section_hover(rw, v, h)
    _section_A_c(rw, h, Ac)
    _section_eigenvalues(rw, res)
    _section_controllability(rw, res)
    _section_lqr(rw, res)
    _section_bernardes2023(rw, res)
    _section_issues(rw, Ac)

    rw.section("Files")
    rw.bullets([f"`{p.name}`" for p in rw.figures] + ["`data.json`: every number above at full precision"])
    rw.write()
    return rw


def main(argv: list[str] | None = None) -> int:
    """Run the analysis; returns the exit status (0; 2 on bad input, with one error line on stderr)."""
    return run_study(PROG, argv, parse_args, lambda args: (render(compute(), Path(args.out)), None))


if __name__ == "__main__":
    sys.exit(main())
