#!/usr/bin/env python
"""Zhang2019 Sec. 3.2.3 special cases 1-3 over seeded random parameter draws.

For every draw: relaxed hover, full 12-state and reduced 11-state linearisation, PBH
verdicts and margins, the reduced tests, and the closed forms of Zhang2019 App. B
((B.7) corrected, (B.8), (B.17)-(B.19), (B.21), (B.28), (B.45)) checked against the
numbers of the pipeline.  Writes ``OUT/report.md``, ``OUT/data.json`` (every draw) and
PNG figures::

    python analyses/special_cases.py --out reports/special_cases --draws 50 --seed 2019
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

import spinlin
from spinlin.model.catalogue import case1, case2, case3
from spinlin.analysis.controllability import pbh, reduced_tests
from spinlin.errors import NoHoverSolution
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.linearize import linearize
from spinlin.report.plotting import plot_margins, plot_sigma_min_panels
from spinlin.report import ReportWriter, base_study_parser, fmt_complex, md_table, run_study
from spinlin.model.vehicle import GRAVITY

PROG = "special_cases"
DEFAULT_OUT = "reports/special_cases"
DEFAULT_DRAWS = 50
DEFAULT_SEED = 2019
PBH_TOL = 1e-9

#: Physical ranges of a monospinner-size vehicle (sampling: log-uniform for inertias and
#: drag, which span a decade; uniform for the others).
RANGES = {
    "inertia": (5e-4, 5e-3, "kg m^2", "log-uniform"),
    "l": (0.05, 0.2, "m", "uniform"),
    "drag": (2e-5, 2e-4, "N m s^2", "log-uniform"),
    "kappa": (0.005, 0.03, "m", "uniform"),
    "f_bar": (1.0, 4.0, "N", "uniform"),
}

CASE_TEXT = {
    "case1": "planar body I = diag(Θx, Θy, Θx + Θy), r_P = (l, 0, 0), yaw drag only (41): τ_d = (0, 0, −K r|r|)",
    "case2": "I = diag(Φ, Θ, Θ), K_d = diag(J, K, K) with drag (7), r_P = (l, 0, 0)",
    "case3": "thrust through the CoM (r_P = 0), I = diag(Θx, Θy, Θz), K_d = diag(Kxx, Kyy, Kzz) with drag (7)",
}
CASE_CLAIM = {
    "case1": "reduced always stabilisable (B.1)",
    "case2": "reduced not stabilisable: modes ±ω̄i uncontrollable (B.2)",
    "case3": "reduced uncontrollable, not stabilisable: det U_i = 0 (B.3)",
}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options (``--out``, ``--draws``, ``--seed``)."""
    p = base_study_parser(PROG, __doc__, DEFAULT_OUT)
    p.add_argument("--draws", type=int, default=DEFAULT_DRAWS, help=f"draws per case (default {DEFAULT_DRAWS})")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"seed of numpy's default_rng (default {DEFAULT_SEED})")
    args = p.parse_args(argv)
    if args.draws < 1:
        p.error(f"--draws must be >= 1, got {args.draws}")
    return args


# --------------------------------------------------------------------------- sampling
def _draw(rng: np.random.Generator, kind: str) -> float:
    lo, hi, _, dist = RANGES[kind]
    if dist == "log-uniform":
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return float(rng.uniform(lo, hi))


def _inertia_ok(d: list[float]) -> bool:
    """Triangle inequalities of principal moments of inertia (physically realisable body)."""
    a, b, c = d
    return a <= b + c and b <= a + c and c <= a + b


def draw_params(rng: np.random.Generator, case: str) -> dict:
    """One draw of the free parameters of ``case`` (rejection on the inertia triangle inequality)."""
    if case == "case1":
        return {"Theta_x": _draw(rng, "inertia"), "Theta_y": _draw(rng, "inertia"), "l": _draw(rng, "l"),
                "K": _draw(rng, "drag"), "kappa": _draw(rng, "kappa"), "f_bar": _draw(rng, "f_bar")}
    if case == "case2":
        while True:
            Phi, Theta = _draw(rng, "inertia"), _draw(rng, "inertia")
            if _inertia_ok([Phi, Theta, Theta]):
                break
        return {"Phi": Phi, "Theta": Theta, "l": _draw(rng, "l"), "J": _draw(rng, "drag"), "K": _draw(rng, "drag"),
                "kappa": _draw(rng, "kappa"), "f_bar": _draw(rng, "f_bar")}
    if case == "case3":
        while True:
            T = [_draw(rng, "inertia") for _ in range(3)]
            if _inertia_ok(T):
                break
        return {"Theta_x": T[0], "Theta_y": T[1], "Theta_z": T[2], "K_xx": _draw(rng, "drag"),
                "K_yy": _draw(rng, "drag"), "K_zz": _draw(rng, "drag"), "kappa": _draw(rng, "kappa"),
                "f_bar": _draw(rng, "f_bar")}
    raise ValueError(f"unknown case {case!r}")


FACTORY = {"case1": case1, "case2": case2, "case3": case3}


# --------------------------------------------------------------------------- closed forms
def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=complex), np.asarray(b, dtype=complex)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def closed_form_hover(case: str, P: dict) -> np.ndarray:
    """Body rates of the paper's hover branch [rad/s] (case 1 with the corrected (B.7))."""
    if case == "case1":
        r = math.sqrt(P["kappa"] * P["f_bar"] / P["K"])
        p = P["l"] / P["Theta_y"] * math.sqrt(P["K"] * P["f_bar"] / P["kappa"])
        return np.array([p, 0.0, r])
    if case == "case2":
        # (B.32)-(B.34) at rest: p = 0, K q w = -l f, K r w = kappa f  =>  w^2 = f sqrt(l^2 + kappa^2) / K
        w = math.sqrt(P["f_bar"] * math.hypot(P["l"], P["kappa"]) / P["K"])
        return np.array([0.0, -P["l"] * P["f_bar"] / (P["K"] * w), P["kappa"] * P["f_bar"] / (P["K"] * w)])
    return np.array([0.0, 0.0, math.sqrt(P["kappa"] * P["f_bar"] / P["K_zz"])])


def closed_form_checks(case: str, P: dict, v, h, red, rt) -> dict:
    """Relative errors of the App. B closed forms against the pipeline (one draw)."""
    out: dict = {}
    wb = h.omega_bar
    A_S, B_S = red.A_S, red.B_S
    R_CB = h.R_CB
    A_SB = R_CB.T @ A_S @ R_CB
    B_SB = R_CB.T @ B_S
    f = P["f_bar"]
    if case == "case1":
        Tx, Ty, l, K, kap = P["Theta_x"], P["Theta_y"], P["l"], P["K"], P["kappa"]
        p_pr, r_pr = l / Ty * math.sqrt(f / kap), math.sqrt(kap * f)  # (B.7) as printed
        out["B7_corrected_hover"] = _rel(h.omega_B, closed_form_hover(case, P))
        out["B7_printed_hover"] = _rel(h.omega_B, [p_pr, 0.0, r_pr])
        al, be = h.omega_B[0] / wb, h.omega_B[2] / wb
        k, D = K / (Tx + Ty), (Tx - Ty) / (Tx + Ty)
        out["B8_corrected_B_S_B"] = _rel(B_SB, [0.0, -l / Ty, kap / (Tx + Ty)])
        B17 = wb * np.array([[-2 * k * be * al**2, -be**2 - D * al**2, 2 * k * be**2 * al],
                             [be**2 - al**2, 0.0, 2 * be * al],
                             [2 * k * be**2 * al, -be * al + D * be * al, -2 * k * be**3]])
        out["B17_A_S_C"] = _rel(A_S, B17)
        out["B18_B_S_C"] = _rel(B_S, [-k * be**2 * al * wb**2 / f, -be * al * wb**2 / f, k * be**3 * wb**2 / f])
        out["B19_det_U0"] = _rel(rt.det_U0, -2 * k * be**4 * wb**3 / v.mass * (be**2 + al**2) ** 2)
        out["B21_det_Ui"] = _rel(rt.det_Ui, -1j * be * al * wb**4 / f * (-(be**2 + D * al**2 - 1)))
        C = np.column_stack([B_SB, A_SB @ B_SB, A_SB @ A_SB @ B_SB])
        out["B28_det_ctrb"] = _rel(np.linalg.det(C), k * be**5 * al**2 * wb**9 / f**3 * (D * al**2 + be**2 + k**2 * be**2))
        out["D"] = D
        out["A_S_stable"] = bool(np.all(np.linalg.eigvals(A_S).real < 0))
    elif case == "case2":
        out["hover_closed_form"] = _rel(h.omega_B, closed_form_hover(case, P))
        j, k, c = P["J"] / P["Phi"], P["K"] / P["Theta"], (P["Phi"] - P["Theta"]) / P["Theta"]
        q_B, r_B = h.omega_B[1], h.omega_B[2]
        B41 = (np.array([[-j * wb, 0.0, 0.0], [-c * r_B, -k * wb, 0.0], [c * q_B, 0.0, -k * wb]])
               - k / wb * np.outer(h.omega_B, h.omega_B))
        out["B41_A_S_B"] = _rel(A_SB, B41)
        r1, r2, r3 = R_CB.T[0]  # first row of R^BC (B.35)
        B42 = wb * np.array([[-k + c * r1 * r2 + r1**2 * (k - j), r2**2 * c + r1 * r2 * (k - j), r2 * r3 * c],
                             [-(r1**2) * c + r1 * r2 * (k - j), -k - c * r1 * r2 + r2**2 * (k - j), r1 * r3 * c],
                             [0.0, 0.0, -2 * k]])
        out["B42_A_S_C"] = _rel(A_S, B42)
        out["B45_B_S_C"] = _rel(B_S, [0.0, 0.0, k * wb**2 / f])
        out["B46_Ui_sigma"] = rt.Ui_sigma
    else:
        out["hover_closed_form"] = _rel(h.omega_B, closed_form_hover(case, P))
        out["R_BC_identity"] = float(np.max(np.abs(R_CB - np.eye(3))))
        kx, ky, kz = P["K_xx"] / P["Theta_x"], P["K_yy"] / P["Theta_y"], P["K_zz"] / P["Theta_z"]
        a = (P["Theta_y"] - P["Theta_z"]) / P["Theta_x"]
        b = (P["Theta_z"] - P["Theta_x"]) / P["Theta_y"]
        r = h.omega_B[2]
        B50 = np.array([[-kx * wb, a * r, 0.0], [b * r, -ky * wb, 0.0], [0.0, 0.0, -2 * kz * wb]])
        out["B50_A_S_B_corrected"] = _rel(A_SB, B50)
        B50[2, 2] = -kz * wb
        out["B50_A_S_B_printed"] = _rel(A_SB, B50)
        out["B50_B_S_B"] = _rel(B_SB, [0.0, 0.0, P["kappa"] / P["Theta_z"]])
        out["B3_Ui_sigma"] = rt.Ui_sigma
        # roll/pitch block of (B.50): trace < 0 always, so it is unstable iff its determinant < 0
        out["rollpitch_unstable_predicted"] = bool(kx * ky * wb**2 - a * b * r**2 < 0)
        out["Theta_z_intermediate"] = bool(min(P["Theta_x"], P["Theta_y"]) < P["Theta_z"] < max(P["Theta_x"], P["Theta_y"]))
    return out


# --------------------------------------------------------------------------- one draw
def classify(lam: complex, wb: float) -> str:
    """'0', '±ω̄i' or 'A_S^C mode' (relative tolerance 1e-6 of ω̄; spec A = {0, ±ω̄i} ∪ spec A_S^C)."""
    tol = 1e-6 * max(wb, 1.0)
    if abs(lam) < tol:
        return "0"
    if abs(lam.real) < tol and abs(abs(lam.imag) - wb) < tol:
        return "±ω̄i"
    return "A_S^C mode"


def _system(model, wb) -> tuple[dict, object]:
    rep = pbh(model.A, model.B, tol=PBH_TOL)
    d = rep.as_dict()
    d["uncontrollable_modes"] = [complex(l) for l in rep.uncontrollable]
    d["offending_kinds"] = sorted({classify(l, wb) for l in rep.offending})
    d["uncontrollable_stable_modes"] = [complex(l) for l in rep.uncontrollable if l not in rep.offending]
    return d, rep


def run_draw(case: str, P: dict) -> dict:
    """Hover, both linearisations, PBH and closed forms for one parameter draw."""
    v = FACTORY[case](**P)
    rec: dict = {"params": P, "mass": v.mass}
    cf = closed_form_hover(case, P)
    rec["hover_default_failed"] = None
    try:
        h = solve_hover(v)
        rec["hover_default_start_on_paper_branch"] = _rel(h.omega_B, cf) < 1e-6
    except NoHoverSolution as exc:  # the solver's default starts missed it: retry from the closed form
        rec["hover_default_failed"] = exc.reason
        rec["hover_default_start_on_paper_branch"] = False
        h = None
    try:
        if not rec["hover_default_start_on_paper_branch"]:
            h = solve_hover(v, guess=cf)  # the paper's branch
    except NoHoverSolution as exc:  # recorded, not fatal
        rec["status"] = f"no hover: {exc.reason}"
        return rec
    rec["status"] = "ok"
    rec["hover"] = {"omega_B": h.omega_B, "thrust": h.thrust, "omega_bar": h.omega_bar, "n_P_C": h.n_P_C,
                    "degenerate_c_frame": h.degenerate_c_frame, "residual": h.residual,
                    "thrust_rel_error": abs(h.thrust - P["f_bar"]) / P["f_bar"]}
    full = linearize(v, h)
    red = linearize(v, h, reduced=True)
    rec["full"], rep_f = _system(full, h.omega_bar)
    rec["reduced"], rep_r = _system(red, h.omega_bar)
    rt = reduced_tests(red)
    rec["reduced_tests"] = rt.as_dict()
    rec["closed_forms"] = closed_form_checks(case, P, v, h, red, rt)
    rec["_reports"] = (rep_f, rep_r)  # dropped before JSON
    return rec


# --------------------------------------------------------------------------- summaries
def _verdict(d: dict) -> str:
    if d["controllable"]:
        return "controllable"
    return "stabilisable, not controllable" if d["stabilizable"] else "not stabilisable"


VERDICTS = ("controllable", "stabilisable, not controllable", "not stabilisable")


def _stats(x: list[float]) -> tuple[float, float, float]:
    a = np.array([v for v in x if v is not None and np.isfinite(v)], dtype=float)
    if a.size == 0:
        return (math.nan, math.nan, math.nan)
    return float(a.min()), float(np.median(a)), float(a.max())


def summarise(case: str, draws: list[dict]) -> dict:
    ok = [d for d in draws if d["status"] == "ok"]
    s: dict = {"n_draws": len(draws), "n_hover": len(ok), "n_no_hover": len(draws) - len(ok)}
    for sysname in ("full", "reduced"):
        cnt = {k: 0 for k in VERDICTS}
        kinds: dict[str, int] = {}
        n_unc_stable = 0
        for d in ok:
            cnt[_verdict(d[sysname])] += 1
            for kd in d[sysname]["offending_kinds"]:
                kinds[kd] = kinds.get(kd, 0) + 1
            n_unc_stable += bool(d[sysname]["uncontrollable_stable_modes"])
        margins = [d[sysname]["margin"] for d in ok]
        s[sysname] = {"verdict_counts": cnt, "margin_min_median_max": _stats(margins),
                      "offending_kind_counts": kinds, "draws_with_uncontrollable_stable_modes": n_unc_stable}
    present = {k for d in ok for k, v in d["closed_forms"].items() if isinstance(v, float) and k != "D"}
    keys = [k for k in CHECK_TEXT if k in present] + sorted(present - set(CHECK_TEXT))
    s["closed_forms"] = {k: {"min_median_max": _stats([d["closed_forms"][k] for d in ok]), "n": len(ok)} for k in keys}
    if case == "case1":
        s["n_D_negative"] = sum(d["closed_forms"]["D"] < 0 for d in ok)
        s["n_A_S_stable"] = sum(d["closed_forms"]["A_S_stable"] for d in ok)
    s["n_hover_default_off_branch"] = sum(not d["hover_default_start_on_paper_branch"] for d in ok)
    s["n_hover_default_failed"] = sum(d.get("hover_default_failed") is not None for d in draws)
    if case == "case3":
        s["n_Theta_z_intermediate"] = sum(d["closed_forms"]["Theta_z_intermediate"] for d in ok)
        s["n_rollpitch_unstable_predicted"] = sum(d["closed_forms"]["rollpitch_unstable_predicted"] for d in ok)
        s["n_rollpitch_unstable_observed"] = sum("A_S^C mode" in d["reduced"]["offending_kinds"] for d in ok)
        s["n_rollpitch_prediction_agrees"] = sum(d["closed_forms"]["rollpitch_unstable_predicted"]
                                                 == ("A_S^C mode" in d["reduced"]["offending_kinds"]) for d in ok)
    return s


CHECK_TEXT = {
    "B7_corrected_hover": ("(B.7) corrected (SPEC §4): r̄ = √(κf̄/K), p̄ = (l/Θy)√(Kf̄/κ), q̄ = 0", "‖ω̄_B − cf‖/‖cf‖"),
    "B7_printed_hover": ("(B.7) as printed: r̄ = √(κf̄), p̄ = (l/Θy)√(f̄/κ) — drops K (erratum)", "‖ω̄_B − cf‖/‖cf‖"),
    "B8_corrected_B_S_B": ("(B.8) B_S^B = (0, −l/Θy, κ/(Θx+Θy)) (printed second entry −1/Θy: erratum)", "rel. error"),
    "B17_A_S_C": ("(B.17) A_S^C in α = −sin μ, β = cos μ", "‖·‖ rel. error"),
    "B18_B_S_C": ("(B.18) B_S^C", "rel. error"),
    "B19_det_U0": ("(B.19) det U_0 = −2kβ⁴ω̄³(β²+α²)²/m", "rel. error"),
    "B21_det_Ui": ("(B.21) det U_i = iβαω̄⁴(β² + Dα² − 1)/f̄", "rel. error"),
    "B28_det_ctrb": ("(B.28) det of the controllability matrix of (A_S^B, B_S^B)", "rel. error"),
    "hover_closed_form": ("hover of the paper's branch", "‖ω̄_B − cf‖/‖cf‖"),
    "B45_B_S_C": ("(B.45) B_S^C = (0, 0, kω̄²/f̄), k = K/Θ", "rel. error"),
    "B46_Ui_sigma": ("(B.46) det U_i = 0", "σ_min/σ_max of U_i"),
    "R_BC_identity": ("R^BC = I (B.3; degenerate C-frame, completion x_C = e_x)", "max |R^CB − I|"),
    "B50_B_S_B": ("(B.50) B_S^B = (0, 0, κ/Θz)", "rel. error"),
    "B50_A_S_B_corrected": ("(B.50) A_S^B with entry (3,3) = −2k_z ω̄ (drag (7) is quadratic; erratum)", "‖·‖ rel. error"),
    "B50_A_S_B_printed": ("(B.50) A_S^B as printed, entry (3,3) = −k_z ω̄", "‖·‖ rel. error"),
    "B41_A_S_B": ("(B.41) A_S^B", "‖·‖ rel. error"),
    "B42_A_S_C": ("(B.42) A_S^C in the entries r_i of R^BC (B.35)", "‖·‖ rel. error"),
    "B3_Ui_sigma": ("(B.3) det U_i = 0", "σ_min/σ_max of U_i"),
}


HOVER_TEXT = {
    "case2": "hover p̄ = 0, q̄ = −l f̄/(K ω̄), r̄ = κ f̄/(K ω̄), ω̄² = f̄ √(l² + κ²)/K ((B.32)–(B.34))",
    "case3": "hover (0, 0, √(κ f̄/K_zz)) (Sec. 3.2.3, case 3)",
}


# --------------------------------------------------------------------------- main pieces
def compute(draws: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    res = {}
    for case in ("case1", "case2", "case3"):
        res[case] = [run_draw(case, draw_params(rng, case)) for _ in range(draws)]
    return res


def _draw_table(case: str, draws: list[dict]) -> str:
    pnames = list(draws[0]["params"])
    rows = []
    for i, d in enumerate(draws):
        base = [i] + [d["params"][k] for k in pnames]
        if d["status"] != "ok":
            rows.append(base + ["—", "—", d["status"], "—", "—"])
            continue
        rows.append(base + [d["hover"]["omega_bar"], _verdict(d["full"]), _verdict(d["reduced"]),
                            d["reduced"]["margin"],
                            ", ".join(fmt_complex(l, ".4g") for l in
                                      [complex(*x) for x in d["reduced"]["offending_modes"]]) or "—"])
    return md_table(["#"] + pnames + ["ω̄ [rad/s]", "full", "reduced", "reduced margin", "reduced offending modes"],
                    rows, floatfmt=["d"] + [".3g"] * len(pnames) + [".4g", "s", "s", ".2e", "s"])

# --------------------------------------------------------------------------- report sections
def _section_setup(rw: ReportWriter) -> None:
    rw.section("Set-up")
    rw.table(["parameter", "range", "unit", "sampling"],
             [["inertias (Θ's, Φ)", f"{lo:g} – {hi:g}", u, dist] if k == "inertia" else
              [{"l": "l", "drag": "drag K, J, K_d", "kappa": "κ", "f_bar": "f̄"}[k], f"{lo:g} – {hi:g}", u, dist]
              for k, (lo, hi, u, dist) in RANGES.items()], align=["l", "r", "l", "l"])
    rw.bullets([
        "Inertia draws violating the triangle inequality of principal moments (not realisable by a rigid body) are "
        "rejected and redrawn (case 2: Φ ≤ 2Θ; case 3: each Θ ≤ sum of the other two). Case 1 is planar by "
        "construction (Θz = Θx + Θy).",
        "Simplifying assumptions of Sec. 3.2.3, as built by `spinlin.model.catalogue.case1/2/3`: negligible propeller "
        "(I_P = 0), thrust f_P independent of the body rates (input δf_P directly), n_P^B = (0, 0, 1). The mass follows "
        "from (11) at the drawn hover thrust f̄ (case 1 with the corrected (B.7); case 2: m = f̄κ/(g√(l²+κ²)); "
        "case 3: m = f̄/g).",
        "Hover: `solve_hover` from its default start; it is compared with the paper's hover branch (closed forms) "
        "and, if it landed elsewhere, re-solved from the closed form (count reported per case).",
        "C-frame as SPEC §1 (y_C = n_P × z_C/‖·‖, x_C = y_C × z_C). Case 3 spins about n_P, so the C-frame is "
        "degenerate; the documented completion x_C = e_x gives R^CB = I, which is the paper's μ = ν = η = 0.",
        "Verdicts: 'controllable' = every PBH σ_min above tol; 'stabilisable, not controllable' = uncontrollable modes "
        "all with Re λ < 0; margin = smallest relative σ_min over the modes with Re λ ≥ 0 (compare with tol = 1e-9).",
    ])


def _hover_note(summ: dict) -> str:
    """Clause on the hover solver's default start of one case's summary ('' when it found the paper's branch)."""
    note = ""
    if summ["n_hover_default_failed"]:
        note = (f"; `solve_hover` from its default starts found no hover in {summ['n_hover_default_failed']} "
                "draw(s), which were then solved from the closed-form hover (see 'Issues' below)")
    elif summ["n_hover_default_off_branch"]:
        note = f"; default start off the paper's branch in {summ['n_hover_default_off_branch']} draw(s)"
    return note


def _verdict_rows(summ: dict) -> list[list]:
    """Rows of the verdict table of one case (full and reduced system)."""
    rows = []
    for sysname, label in (("full", "full 12-state"), ("reduced", "reduced 11-state")):
        ss = summ[sysname]
        mn, md, mx = ss["margin_min_median_max"]
        kinds = ", ".join(f"{k}: {n}" for k, n in sorted(ss["offending_kind_counts"].items())) or "—"
        rows.append([label] + [ss["verdict_counts"][k] for k in VERDICTS] + [mn, md, mx, kinds,
                                                                             ss["draws_with_uncontrollable_stable_modes"]])
    return rows


def _closed_form_rows(case: str, summ: dict) -> list[list]:
    """Rows of the closed-form table of one case."""
    crow = []
    for k, st in summ["closed_forms"].items():
        text, what = CHECK_TEXT.get(k, (k, "rel. error"))
        if k == "hover_closed_form":
            text = HOVER_TEXT[case]
        crow.append([text, what] + list(st["min_median_max"]))
    return crow


def _case_notes(rw: ReportWriter, case: str, summ: dict) -> None:
    """The case-specific paragraph below the tables."""
    if case == "case1":
        rw.para(f"D = (Θx − Θy)/(Θx + Θy) < 0 in {summ['n_D_negative']} draws; A_S^C is Hurwitz in "
                f"{summ['n_A_S_stable']} draws (App. B.1: for D < 0 stability of A_S^B covers a possible rank loss "
                "of (B.24)).")
    if case == "case2":
        rw.para("The offending modes are exactly ±ω̄i (classified with relative tolerance 1e-6 of ω̄). Two real "
                "modes of A_S^C are uncontrollable too, but stable (B_S^C = (0, 0, kω̄²/f̄) reaches r only).")
    if case == "case3":
        rw.para("Offending in every draw: ±ω̄i (det U_i = 0). The roll/pitch block of A_S^C is uncontrollable as "
                "well (thrust through the CoM gives no roll/pitch moment), hence 'uncontrollable' in (B.3). In "
                f"{summ['n_rollpitch_unstable_observed']} draws that block is also unstable (an 'A_S^C mode' with "
                "Re λ > 0 among the offending modes): by (B.50) its trace is negative, so it is unstable iff "
                "k_x k_y ω̄² < a b r̄², which predicts the observed instability in "
                f"{summ['n_rollpitch_prediction_agrees']} of {summ['n_hover']} draws; Θz is the intermediate "
                f"moment in {summ['n_Theta_z_intermediate']} draws (a b > 0 requires it).")


def _sigma_points(draws_c: list[dict], sysname: str) -> list[dict]:
    """PBH modes of every hover draw of one case, for the σ_min figure (x = Im λ / ω̄)."""
    pts = []
    for d in draws_c:
        if d["status"] != "ok":
            continue
        wb = d["hover"]["omega_bar"]
        for m in d[sysname]["modes"]:
            lam = complex(*m["eigenvalue"])
            pts.append({"eigenvalue": lam, "sigma_min": m["sigma_min"], "controllable": m["controllable"],
                        "x": lam.imag / wb})
    return pts


def _section_case(rw: ReportWriter, case: str, draws_c: list[dict], sigma_panels: dict, margins: dict) -> None:
    """One case: verdicts, closed forms, notes, all draws; collects the figure material."""
    summ = summarise(case, draws_c)
    rw.section(f"{case.replace('case', 'Case ')}: {CASE_TEXT[case]}")
    note = _hover_note(summ)
    rw.para(f"Zhang2019 claim: {CASE_CLAIM[case]}. Hover found for {summ['n_hover']} of {summ['n_draws']} "
            f"draws{note}.")
    rows = _verdict_rows(summ)
    rw.table(["system", "controllable", "stabilisable only", "not stabilisable", "margin min", "median", "max",
              "offending modes (draws)", "draws with uncontrollable stable modes"], rows,
             floatfmt=["s", "d", "d", "d", ".2e", ".2e", ".2e", "s", "d"],
             align=["l", "r", "r", "r", "r", "r", "r", "l", "r"], caption="Verdicts over the draws")
    crow = _closed_form_rows(case, summ)
    rw.table(["closed form", "measure", "min", "median", "max"], crow, floatfmt=["s", "s", ".1e", ".1e", ".1e"],
             align=["l", "l", "r", "r", "r"], caption="Closed forms of App. B vs the pipeline")
    _case_notes(rw, case, summ)
    rw.details(f"All {len(draws_c)} draws of {case}", _draw_table(case, draws_c))
    # figure material
    cname = case.replace("case", "case ")
    for sysname, label in (("full", "full 12-state"), ("reduced", "reduced 11-state")):
        sigma_panels[label][cname] = _sigma_points(draws_c, sysname)
    margins[cname] = {"full 12-state": [d["full"]["margin"] for d in draws_c if d["status"] == "ok"],
                      "reduced 11-state": [d["reduced"]["margin"] for d in draws_c if d["status"] == "ok"]}
    rw.data["cases"][case] = {"description": CASE_TEXT[case], "claim": CASE_CLAIM[case], "summary": summ,
                              "draws": [{k: v for k, v in d.items() if not k.startswith("_")} for d in draws_c]}


def _section_issues(rw: ReportWriter, res: dict) -> None:
    rw.section("Issues noticed")
    issues = []
    for case, draws_c in res.items():
        for i, d in enumerate(draws_c):
            if d.get("hover_default_failed"):
                hv = d.get("hover", {})
                tilt = (math.degrees(math.acos(min(1.0, abs(hv["omega_B"][2]) / hv["omega_bar"])))
                        if hv else float("nan"))
                issues.append(
                    f"{case} draw {i}: `solve_hover(vehicle)` raised NoHoverSolution ('{d['hover_default_failed']}') "
                    f"although the closed-form hover exists; from that guess it converges (ω̄ = "
                    f"{hv.get('omega_bar', float('nan')):.4g} rad/s, spin axis {tilt:.1f}° from n_P, "
                    f"f̄/(m g) = {d['params']['f_bar'] / (d['mass'] * GRAVITY):.3g}). The solver's rate scale "
                    "√(κ m g / K_zz) and its start directions (polar angle up to acos 0.05 ≈ 87°) miss such nearly "
                    "horizontal spin axes.")
    issues += [
        "Zhang2019 (B.7) drops K: the hover is r̄ = √(κf̄/K), p̄ = (l/Θy)√(Kf̄/κ) (SPEC §4 erratum, confirmed above).",
        "Zhang2019 (B.8): second entry of B_S^B is −l/Θy, not −1/Θy (confirmed above).",
        "Zhang2019 (B.50): entry (3,3) of A_S^B must be −2k_z ω̄ (derivative of −K_zz r|ω| at ω = (0, 0, r̄)); the "
        "printed −k_z ω̄ is off by a factor 2. The conclusion det U_i = 0 is unaffected.",
    ]
    rw.bullets(issues)
    rw.data["issues"] = issues


def _section_figures(rw: ReportWriter, sigma_panels: dict, margins: dict, draws: int) -> None:
    rw.section("Figures")
    fig = plot_sigma_min_panels(sigma_panels, rw.figure_path("pbh_sigma_min_cases.png"), tol=PBH_TOL,
                                xlabel="Im λ / ω̄  [-]  (±1: the modes ±ω̄i)",
                                suptitle=f"PBH σ_min per mode, all draws ({draws} per case)")
    rw.figure(fig, "PBH σ_min of every mode of every draw (x: imaginary part normalised by the draw's spin rate ω̄; "
                   "crosses: uncontrollable). Left: full system (λ = 0 always uncontrollable); right: reduced system.")
    fig = plot_margins(margins, rw.figure_path("margins_cases.png"), tol=PBH_TOL,
                       title="Controllability margin per draw (min σ_min over Re λ ≥ 0)")
    rw.figure(fig, "Margin of each draw; above the dashed line the unstable/marginal modes are all controllable "
                   "(stabilisable).")


def render(res: dict, out: Path, draws: int, seed: int) -> ReportWriter:
    rw = ReportWriter(out, "Zhang2019 special cases 1–3: controllability over random parameters")
    rw.para(f"Generated by `analyses/special_cases.py --draws {draws} --seed {seed}` (`make report`). For each case of "
            "Zhang2019 Sec. 3.2.3 the free parameters are drawn at random (seeded, `numpy.random.default_rng`), the "
            "relaxed hover is solved, the full 12-state and reduced 11-state systems are linearised and tested with "
            f"PBH (relative tolerance {PBH_TOL:g}), and the closed forms of App. B are compared with the pipeline. "
            "`data.json` holds every draw.")
    _section_setup(rw)
    data = rw.data
    data["meta"] = {"generator": "analyses/special_cases.py", "spinlin_version": spinlin.__version__,
                    "draws": draws, "seed": seed, "pbh_tol": PBH_TOL, "gravity": GRAVITY,
                    "ranges": {k: {"min": lo, "max": hi, "unit": u, "sampling": dist}
                               for k, (lo, hi, u, dist) in RANGES.items()}}
    data["cases"] = {}
    sigma_panels = {"full 12-state": {}, "reduced 11-state": {}}
    margins = {}
    for case, draws_c in res.items():
        _section_case(rw, case, draws_c, sigma_panels, margins)
    _section_issues(rw, res)
    _section_figures(rw, sigma_panels, margins, draws)
    rw.write()
    return rw


def main(argv: list[str] | None = None) -> int:
    """Run the study; returns the exit status (0; 2 on bad input, with one error line on stderr)."""
    return run_study(PROG, argv, parse_args,
                     lambda args: (render(compute(args.draws, args.seed), Path(args.out), args.draws, args.seed), None))


if __name__ == "__main__":
    sys.exit(main())
