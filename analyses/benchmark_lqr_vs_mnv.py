#!/usr/bin/env python
"""LQR versus MNV in closed loop on the swashplateless bernardes2023 vehicle (issue #5), with the
monospinner flying its LQR alone.  Seven seeded Monte Carlo scenarios (:mod:`spinlin.studies.scenarios`) on
the complete plant and on the reference-code plant; writes ``OUT/report.md``, ``OUT/data.json`` and
figures::

    python analyses/benchmark_lqr_vs_mnv.py --out reports/benchmark_lqr_vs_mnv [--quick|--full|--smoke]
    python analyses/benchmark_lqr_vs_mnv.py --from-data reports/benchmark_lqr_vs_mnv/data.json --out DIR

``--from-data`` redraws the report and every figure from a ``data.json`` without simulating.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from spinlin.studies.benchmark import PLANTS, default_specs, kappa_specs, open_loop_nutation
from spinlin.report.plotting import plot_time_panels
from spinlin.report.plotting_benchmark import (plot_front_ratio, plot_pareto, plot_psi_sweep, plot_rate_vs_level,
                                               plot_saturation_check, plot_strips)
from spinlin.report import ReportWriter, add_size_modes, base_study_parser, fmt_complex, run_study, size_mode
from spinlin.studies.scenarios import SCENARIOS, SIZES, pareto_front, run_scenarios
from spinlin.studies.stats import Estimate

PROG = "benchmark_lqr_vs_mnv"
DEFAULT_OUT = "reports/benchmark_lqr_vs_mnv"
DEFAULT_SEED = 2026
PLANT_KEYS = ("complete", "reference", "monospinner")


def parse_args(argv=None) -> argparse.Namespace:
    p = base_study_parser(PROG, __doc__.split("\n\n")[0], DEFAULT_OUT)
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="master seed (default %(default)s)")
    p.add_argument("--scenarios", default=",".join(SCENARIOS),
                   help="comma-separated subset of: " + ", ".join(SCENARIOS))
    p.add_argument("--from-data", default=None, metavar="DATA_JSON", help="redraw from a data.json, no simulation")
    add_size_modes(p)
    return p.parse_args(argv)


# --------------------------------------------------------------------------- formatting helpers
def cell(d, fmt=".3g", scale=1.0) -> str:
    """Table cell of an estimate dict: ``value [low, high]``."""
    if isinstance(d, dict) and "value" in d:
        return Estimate.from_dict(d).format(fmt, scale)
    return "—" if d is None else str(d)


LABELS = {s.key: s.label for s in default_specs()[:2] + kappa_specs() + default_specs()[2:]}
TABLE_MNV = ("mnv_k0", "mnv_k1")  # the tables' literal gains (SPEC §6: kappa 0 and 1)
CODE_MNV = "mnv_code"  # the reference code's gains (SPEC §7 item 4)


def _rows(sc: dict, **match) -> list[dict]:
    return [r for r in sc["rows"] if all(r.get(k) == v for k, v in match.items())]


def _v(d) -> float:
    return math.nan if d is None or d.get("value") is None else float(d["value"])


# --------------------------------------------------------------------------- verdicts
# One helper per verdict group, each ``data -> list of statements`` (empty when its scenario did not run).
def better_mnv(rec: dict, plant: str = "complete", tilt: float = 30.0) -> str | None:
    """The MNV baseline (tables' gains kappa 0 / 1 or the code's gains) with the lowest median settling time
    from ``tilt`` on ``plant`` (the headline's comparison partner), None without recovery rows."""
    r = {x["controller"]: x for x in _rows(rec, plant=plant) if x["tilt_deg"] == tilt}
    cands = [k for k in TABLE_MNV + (CODE_MNV,) if k in r]
    return min(cands, key=lambda k: (_v(r[k]["settle"]), k)) if cands else None


def _verdict_bottom_line(data: dict) -> list[str]:
    """30° recovery on the complete plant: the better MNV baseline (tables' or code's gains, by median settling
    time) against the two LQRs."""
    rec = data.get("recovery")
    out = []
    if not rec:
        return out
    r30 = {r["controller"]: r for r in _rows(rec, plant="complete") if r["tilt_deg"] == 30.0}
    best = better_mnv(rec)
    if best is not None and {"lqr_att", "lqr_pos"} <= set(r30):
        m, a, p = r30[best], r30["lqr_att"], r30["lqr_pos"]
        others = [k for k in TABLE_MNV + (CODE_MNV,) if k in r30 and k != best]
        why = (f"the better MNV baseline is {LABELS[best]} (median settling from 30° {_v(m['settle']):.2f} s against "
               + ", ".join(f"{_v(r30[k]['settle']):.2f} s for {LABELS[k]}" for k in others) + ")")
        per_rows = _rows(data["perturbation"], plant="complete") if "perturbation" in data else []
        per_txt = ""
        if per_rows:
            fails = sorted({r["controller"] for r in per_rows if _v(r["success"]) < 1.0})
            per_txt = (", ±20 % parameter errors (every controller recovers every perturbed vehicle by the spin-axis "
                       "rule)" if not fails else
                       f", ±20 % parameter errors (failures: {', '.join(LABELS.get(k, k) for k in fails)})")
        out.append(f"**Bottom line.** {why[0].upper() + why[1:]}; against it, {_speed_clause(m, a, p, LABELS[best])}, "
                   f"at {_v(a['effort']) / _v(m['effort']):.2g}× and {_v(p['effort']) / _v(m['effort']):.2g}× its "
                   "control effort, and only the position-holding LQR keeps the vehicle in place (drift "
                   f"{cell(p['drift'], '.2g')} m against {cell(m['drift'], '.3g')} m). The gain sweep (7) compares "
                   "the families at equal effort; the structural comparisons are position holding (LQR only)"
                   f"{per_txt} and the spin-angle error margin (below).")
    return out


def _speed_clause(m: dict, a: dict, p: dict, name: str = "MNV κ=1") -> str:
    """30° settling of the two LQRs relative to the MNV baseline ``name``, worded by which side is faster."""
    ra, rp = _v(m["settle"]) / _v(a["settle"]), _v(m["settle"]) / _v(p["settle"])

    def rel(r):
        return f"{r:.2g}× faster" if r >= 1.0 else f"{1.0 / r:.2g}× slower"

    lead = ("the LQRs settle faster" if ra > 1.0 and rp > 1.0 else
            "the MNV settles faster" if ra < 1.0 and rp < 1.0 else "neither family settles faster from every start")
    return (f"{lead}: from 30° the attitude-only LQR settles {rel(ra)} and the position-holding LQR {rel(rp)} "
            f"than {name}")


def _recovery_on(rec: dict, plant: str) -> str | None:
    """Largest tilt every draw recovers from and the 30° settling times per controller on ``plant``."""
    tilts = rec["config"]["tilts_deg"]
    best = {}
    for k in LABELS:
        rr = [r for r in _rows(rec, plant=plant, controller=k) if r["tilt_deg"] != "all"]
        if not rr:
            continue
        up_to = None  # largest tilt such that every draw at it and at every smaller tilt recovered
        for r in sorted(rr, key=lambda r: r["tilt_deg"]):
            if _v(r["success"]) != 1.0:
                break
            up_to = r["tilt_deg"]
        best[k] = (up_to, {r["tilt_deg"]: r for r in rr})
    if not best:
        return None
    parts = [f"{LABELS[k]} recovers every draw up to {b[0]:g}°" if b[0] is not None else
             f"{LABELS[k]} fails already at {min(tilts):g}°" for k, b in best.items()]
    t30 = {k: _v(b[1][30.0]["settle"]) for k, b in best.items() if 30.0 in b[1]}
    if t30 and all(math.isfinite(v) for v in t30.values()):
        fast = min(t30, key=t30.get)
        slow = max(t30, key=t30.get)
        parts.append(f"from 30° the median settling time to 2° is {t30[fast]:.2f} s ({LABELS[fast]}) against "
                     f"{t30[slow]:.2f} s ({LABELS[slow]}), {t30[slow] / t30[fast]:.0f}× slower")
    return f"**Recovery, {plant} plant** ({rec['config']['duration']:g} s runs): " + "; ".join(parts) + "."


def _verdicts_recovery(data: dict) -> list[str]:
    rec = data.get("recovery")
    if not rec:
        return []
    return [s for s in (_recovery_on(rec, p) for p in ("complete", "reference")) if s]


def _turn_text(turns: dict) -> str:
    """Which sweeps turn inside their grid (fastest gain not on an edge) and which do not."""
    turns = dict(sorted(turns.items()))  # data.json sorts its keys: same text before and after a reload
    ok = [f for f, t in turns.items() if t["turns"]]
    bad = [f"{f} (fastest {t['fastest']} on the {' and '.join(t['edges'])} edge)" if t["fastest"] else
           f"{f} (no gain settles)" for f, t in turns.items() if not t["turns"]]
    s = f"the fronts of {', '.join(ok)} turn inside the grid" if ok else "no sweep turns inside its grid"
    return s + (f"; {', '.join(bad)} do not" if bad else "")


def _fairness_on(gains: dict, plant: str) -> str | None:
    """Fastest MNV and LQR gains of the sweep on ``plant`` and whether each sweep turns inside its grid."""
    rr = _rows(gains, plant=plant)
    an = gains.get("analysis", {}).get(plant)
    if not rr or an is None:
        return None
    mnv = [r for r in rr if r["family"] == "mnv" and math.isfinite(_v(r["settle"]))]
    lqr = [r for r in rr if r["family"] != "mnv" and math.isfinite(_v(r["settle"]))]
    if not (mnv and lqr):
        return None
    fm = min(mnv, key=lambda r: _v(r["settle"]))
    fl = min(lqr, key=lambda r: _v(r["settle"]))
    s = (f"**Fairness, {plant} plant** ({gains['config']['initial_tilt_deg']:g}° recovery, gain sweeps): the "
         f"fastest MNV gain ({fm['controller']}) settles in {cell(fm['settle'])} s with effort "
         f"{cell(fm['effort'])} N² s, the fastest LQR ({fl['controller']}) in {cell(fl['settle'])} s with "
         f"{cell(fl['effort'])} N² s; {_turn_text(an['turns'])}")
    if an.get("extended"):
        s += f" (grid extended by {len(an['extended'])} gains)"
    tab = [r for r in rr if r["controller"] in TABLE_MNV + (CODE_MNV,)]
    if tab:
        s += ". Baselines: " + ", ".join(f"{LABELS[r['controller']]} {cell(r['settle'])} s at {cell(r['effort'])} N² s"
                                         for r in tab)
    return s + "."


def _verdicts_fairness(data: dict) -> list[str]:
    gains = data.get("gains")
    if not gains:
        return []
    out = [s for s in (_fairness_on(gains, p) for p in ("complete", "reference")) if s]
    if gains.get("verdict"):
        out.append(f"**Verdict (settling-time ratio along the effort axis).** {gains['verdict']}")
    return out


def _verdicts_disturbance(data: dict) -> list[str]:
    dist = data.get("disturbance")
    out = []
    if not dist:
        return out
    for plant in ("complete", "reference"):
        rr = {r["controller"]: r for r in _rows(dist, plant=plant)}
        if rr:
            s = ", ".join(f"{LABELS.get(k, k)} {cell(r['t_90'], '.3g')} s (peak {cell(r['peak_tilt'], '.3g')}°)"
                          for k, r in rr.items())
            out.append(f"**Disturbances, {plant} plant** (median time to reject 90 % of an impulse's tilt): {s}.")
    return out


def _verdicts_saturation(data: dict) -> list[str]:
    noise = data.get("noise")
    out = []
    if not noise:
        return out
    for r in noise["rows"]:
        if "sat_predicted" in r and r["noise_scale"] == 3.0:
            o = r["sat_observed"]
            out.append(f"**Saturation, {r['plant']} ×3 noise** ({LABELS.get(r['controller'])} + Kalman): observed "
                       f"{cell(o, '.3g')} of control periods against the predicted per-step probability "
                       f"{r['sat_predicted']:.3g} (10^{r['log10_sat_predicted']:.2f}).")
    return out


def _verdicts_spin_error(data: dict) -> list[str]:
    spin = data.get("spin_error")
    out = []
    if not spin:
        return out
    for plant in ("complete", "reference"):
        rr = _rows(spin, plant=plant, test="constant ψ")
        if rr:
            s = "; ".join(f"{LABELS.get(r['controller'])}: diverges from |ψ| = "
                          f"{'—' if r['smallest_diverging_abs_psi'] is None else format(r['smallest_diverging_abs_psi'], 'g')}°"
                          for r in rr)
            out.append(f"**Spin-angle error, {plant} plant** (45° start, grid step {spin['config']['psi_deg'][1] - spin['config']['psi_deg'][0]:g}°): {s}.")
    return out


def _tracking_on(trk: dict, plant: str) -> str | None:
    """Waypoint and step-response settling per controller on ``plant``."""
    parts = []
    for k in LABELS:
        wp = [r for r in _rows(trk, plant=plant, controller=k) if r["test"].startswith("waypoint")
              and r["test"] != "waypoint 1"]
        st = [r for r in _rows(trk, plant=plant, controller=k) if not r["test"].startswith("waypoint")]
        if wp:
            parts.append(f"{LABELS[k]}: waypoints settle to 5° in {cell(wp[0]['settle'])} s (waypoint 2), "
                         f"end error {cell(wp[0]['error_end'], '.2g')}°")
        for r in st:
            parts.append(f"{LABELS[k]} {r['test']}: settling {cell(r['settle'])} s, overshoot "
                         f"{cell(r['overshoot_pct'], '.2g')} %")
    if parts:
        return (f"**Tracking, {plant} plant** ({trk['config']['segment']:g} s per waypoint): "
                + "; ".join(parts) + ".")
    return None


def _verdicts_tracking(data: dict) -> list[str]:
    trk = data.get("tracking")
    if not trk:
        return []
    return [s for s in (_tracking_on(trk, p) for p in ("complete", "reference")) if s]


def _verdicts_noise(data: dict) -> list[str]:
    noise = data.get("noise")
    out = []
    if not noise:
        return out
    for plant in ("complete", "reference"):
        rr = [r for r in _rows(noise, plant=plant) if r["noise_scale"] == 1.0]
        if rr:
            best = min(rr, key=lambda r: _v(r["tilt_rms"]))
            worst = max(rr, key=lambda r: _v(r["tilt_rms"]))
            n_sat = sum(r["sat_steps"] for r in rr)
            out.append(f"**Noise, {plant} plant** (SPEC §5 levels): tilt RMS from {cell(best['tilt_rms'], '.3g')}° "
                       f"({LABELS.get(best['controller'])}) to {cell(worst['tilt_rms'], '.3g')}° "
                       f"({LABELS.get(worst['controller'])}); {n_sat} saturated control periods in all.")
    return out


def _perturbation_on(per: dict, plant: str) -> str | None:
    """Lowest success over the perturbation groups per controller on ``plant``, by the spin-axis rule and, beside
    it, by the old nominal-axis score."""
    parts = []
    for k in LABELS:
        rr = _rows(per, plant=plant, controller=k)
        if not rr:
            continue
        worst = min(rr, key=lambda r: _v(r["success"]))
        worst_nom = min(rr, key=lambda r: _v(r["success_nominal"]))
        old = (f"nominal-axis score: lowest {cell(worst_nom['success_nominal'], '.2f')} ({worst_nom['group']})"
               if _v(worst_nom["success_nominal"]) < 1.0 else "nominal-axis score: all")
        if _v(worst["success"]) == 1.0:
            lo = min(Estimate.from_dict(r["success"]).low for r in rr)
            parts.append(f"{LABELS[k]} recovers every perturbed vehicle in every group (Wilson lower bound "
                         f"{lo:.2f}; {old})")
        else:
            parts.append(f"{LABELS[k]} lowest success {cell(worst['success'], '.2f')} ({worst['group']}; {old})")
    if not parts:
        return None
    no_h = sum(r["no_hover"] for r in _rows(per, plant=plant, controller=next(
        k for k in LABELS if _rows(per, plant=plant, controller=k))))
    tail = f" {no_h} perturbed vehicles have no relaxed hover (counted apart)." if no_h else ""
    return f"**±20 % parameters, {plant}** (spin-axis rule): " + "; ".join(parts) + "." + tail


def _issue_count(per: dict) -> str | None:
    """The issue's count on the monospinner inertia group, under the old and the new score."""
    r = [x for x in _rows(per, plant="monospinner", group="inertia") if x["controller"] == "lqr_pos"
         and "within_1m" in x]
    if not r:
        return None
    r = r[0]
    n = r["success"]["n"] + r["no_hover"]
    return (f"**Scoring change** (monospinner, ±20 % inertia, position-holding LQR): of {n} vehicles "
            f"{r['within_1m']} stay within 1 m and {r['within_1m_nominal_above']} of those end above 2° of the "
            f"nominal axis; the spin-axis rule scores {r['within_1m_nominal_above_spin_success']} of these "
            f"{r['within_1m_nominal_above']} as recovered. Success {cell(r['success_nominal'], '.2f')} by the "
            f"nominal axis, {cell(r['success'], '.2f')} by the spin axis, {cell(r['success_own'], '.2f')} by the "
            f"own relaxed-hover axis (median axis offset {cell(r['axis_offset_deg'], '.2g')}°).")


def _verdicts_perturbation(data: dict) -> list[str]:
    per = data.get("perturbation")
    if not per:
        return []
    return [s for s in [_perturbation_on(per, p) for p in PLANT_KEYS] + [_issue_count(per)] if s]


def _verdict_monospinner(data: dict) -> list[str]:
    rec = data.get("recovery")
    out = []
    if not rec:
        return out
    rr = [r for r in _rows(rec, plant="monospinner") if r["tilt_deg"] != "all"]
    if rr:
        out.append("**Monospinner LQR recovery** (tilt of the C frame, ±30 % rates): " + ", ".join(
            f"{r['tilt_deg']:g}° {cell(r['success'], '.2f')}" for r in rr) + " success.")
    return out


def _gyro_changes(rec: dict, dist: dict | None) -> list[str]:
    """Complete -> reference-code plant: 30° settling time and impulse response per controller."""
    g = []
    for k in LABELS:
        a = [r for r in _rows(rec, plant="complete", controller=k) if r["tilt_deg"] == 30.0]
        b = [r for r in _rows(rec, plant="reference", controller=k) if r["tilt_deg"] == 30.0]
        if a and b:
            g.append(f"{LABELS[k]} {_v(a[0]['settle']):.2f} → {_v(b[0]['settle']):.2f} s")
    if dist:
        for k in LABELS:
            a = _rows(dist, plant="complete", controller=k)
            b = _rows(dist, plant="reference", controller=k)
            if a and b:
                g.append(f"{LABELS[k]} impulse peak {_v(a[0]['peak_tilt']):.2g}° → {_v(b[0]['peak_tilt']):.2g}° "
                         f"and t₉₀ {_v(a[0]['t_90']):.3g} → {_v(b[0]['t_90']):.3g} s")
    return g


def _verdict_gyro(data: dict) -> list[str]:
    """Effect of the reference code's rotor gyro term (complete against reference-code plant)."""
    rec, dist = data.get("recovery"), data.get("disturbance")
    out = []
    if not rec:
        return out
    g = _gyro_changes(rec, dist)
    nut = {k: fmt_complex(complex(*v), ".3g") for k, v in data.get("meta", {}).get("nutation", {}).items()}
    if g:
        out.append("**Rotor gyro term** (complete → reference-code plant; median settling from 30°, "
                   "disturbance impulse): " + "; ".join(g)
                   + ". The reference code's gyroscopic torque lacks the rotor speed (SPEC §7 item 1): the "
                     f"open-loop nutation pair of the reduced linearisation moves from {nut.get('complete', '?')} "
                     f"(complete) to {nut.get('reference', '?')} 1/s: without the rotor's angular momentum the "
                     "vehicle is less gyroscopically stiff, so the same impulse tips it further and the LQRs "
                     "(designed on each plant's own linearisation) take longer to reject it; recovery from a tilt, "
                     "dominated by the controller, barely changes.")
    return out


_VERDICT_GROUPS = (_verdict_bottom_line, _verdicts_recovery, _verdicts_fairness, _verdicts_disturbance,
                   _verdicts_saturation, _verdicts_spin_error, _verdicts_tracking, _verdicts_noise,
                   _verdicts_perturbation, _verdict_monospinner, _verdict_gyro)


def verdicts(data: dict) -> list[str]:
    """Plain statements of who wins where, computed from the tables (no hand-typed numbers)."""
    return [s for group in _VERDICT_GROUPS for s in group(data)]


# --------------------------------------------------------------------------- report
# One ``_section_*`` per report section; the scenario sections take the whole ``data`` (``rw.data``).
def _section_intro(rw: ReportWriter, mode: str, seed: int) -> None:
    rw.para(
        f"Size **{mode}**, seed {seed}. Plants: **complete** = bernardes2023 with the full rotor gyro; **reference** = "
        "the same vehicle with the reference code's gyroscopic term (SPEC §7 item 1), both RK4 at 1 ms with 1 kHz "
        "control, no gravity mirror and no direction delay (so that only the gyro term differs); the **monospinner** "
        "flies its position-holding LQR alone (MNV and the attitude-only LQR need three inputs). All controllers of "
        "a scenario fly the same seeded draws (paired comparison). Every entry is `median [95 % interval]` "
        "(distribution-free order-statistic interval), `rate [Wilson 95 %]` or `mean [t 95 %]`; ∞ = more than half "
        "of the runs never reached the criterion (the interval is then one-sided); — = not defined. At the quick "
        "size the reference-code plant flies recovery, disturbances and the gain sweep (where the gyro term is "
        "measured); tracking, noise, perturbations and the spin-angle error fly it at `--full`.")
    rw.bullets([
        "MNV κ = 0 and κ = 1: BernardesThesis (8.30), (8.32), (8.35)-(8.36), (9.6) with the thesis/Bernardes2023 "
        "Table 2 gains P = 1, K_p = 0.7, K_d = K_i = 0 (as the issue asks; SPEC §6: the tables' κ = 1 may be the "
        "code's κ = 0, so both run), Ω = hover speed √(mg/k_f) (Table 2's 945 rad/s would give 1.14 mg). "
        "Recovery (1) and the gain sweep (7) add the orders κ = 4 and 9 of BernardesThesis Fig. 8.1.",
        "MNV (code gains: P = m g, K_p = 0.5, order 1): the reference code's law (SPEC §7 item 4, the gains that "
        "produced the paper's figures): order 1 = thesis κ = 0, P = m g, τ_c = 0.5 (ω_r − ω), i.e. K_p = 0.5/h_P "
        "on τ_c/h_P, and the code's rotor speed √(|f|/k_f) in [0.8, 1.2] Ω_h (flown as a grouped MNV equal to "
        "`ReferenceMNV`, tested). The headline compares the LQRs with the better of the two MNV baselines (by "
        "median settling time from 30°) and names it.",
        "Attitude-only LQR: continuous LQR on (φ, θ, p, q, r) of the reduced linearisation, Q = diag(10, 10, 0, 0, 0), "
        "R = I (Zhang2019 Sec. 4 weights), no position feedback.",
        "Position-holding LQR: continuous LQR on the reduced 11-state system (positions 1, roll/pitch 10, inputs 1); "
        "in the noise scenario it is the 1 kHz discrete LQR + steady-state Kalman filter of the covariance "
        "analysis (Zhang2019 (46)-(54)). LQRs are designed on each plant's own linearisation.",
        "Effort: ∫|f_c|² dt with |f_c| = k_f Ω² sin α (thrust normal to the body axis) summed exactly over the "
        "commands after the actuator limits; time at α_max counts control periods with α ≥ 30°.",
    ])


def _section_recovery(rw: ReportWriter, data: dict) -> None:
    sc = data["recovery"]
    rw.section("1. Recovery from large tilts with a ±30 % spin-rate error")
    rw.para(f"{sc['config']['draws_per_tilt']} draws per tilt (azimuth uniform, spin rate factor U(0.7, 1.3), "
            f"spin phase uniform), {sc['config']['duration']:g} s; success = ran to the end and the tilt stays "
            f"below {sc['config']['settle_deg']:g}° from a settling time ≤ 90 % of the run. Peak tilt, drift, effort "
            "and time at α_max are medians over all runs (a diverged run's drift counts as ∞).")
    rows = [[r["plant"], LABELS.get(r["controller"], r["controller"]), f"{r['tilt_deg']:g}", cell(r["success"], ".2f"),
             cell(r["settle"]), cell(r["peak_tilt"], ".3g"), cell(r["drift"]), cell(r["effort"]), cell(r["t_limit"])]
            for r in sc["rows"] if r["tilt_deg"] != "all"]
    rw.table(["plant", "controller", "tilt [°]", "success", "settling to 2° [s]", "peak tilt [°]",
              "max drift [m]", "∫|f_c|² [N² s]", "time at α_max [s]"], rows)
    rows = [[r["plant"], LABELS.get(r["controller"]), r["spin"], cell(r["success"], ".2f"), cell(r["settle"])]
            for r in sc["rows"] if r["tilt_deg"] == "all"]
    rw.table(["plant", "controller", "spin rate", "success (all tilts)", "settling [s]"], rows,
             caption="By sign of the spin-rate error (factor < 1: slow, ≥ 1: fast)")
    plants = [p for p in PLANT_KEYS if any(r["plant"] == p for r in sc["rows"])]
    f = plot_rate_vs_level(sc["rows"], rw.figure_path("recovery.png"), level="tilt_deg",
                           metrics=[("success", "success rate", 1.0), ("settle", "settling to 2° [s]", 1.0),
                                    ("effort", "∫|f_c|² dt [N² s]", 1.0)],
                           plants=plants, labels=LABELS, xlabel="initial tilt [deg]",
                           clip={"settle": sc["config"]["duration"]})
    rw.figure(f, "Recovery: success rate, median settling time (drawn at the run length when not reached) and "
                 "effort against the initial tilt, 95 % intervals.")


def _section_tracking(rw: ReportWriter, data: dict) -> None:
    sc = data["tracking"]
    rw.section("2. Attitude waypoints (Bernardes2023 Table 3) and step responses")
    rw.para(f"Waypoints every {sc['config']['segment']:g} s; (θ₁, θ₂) = {sc['config']['waypoints_deg']} "
            "(θ₂ is the polar angle of the goal axis: the goals are upright, horizontal, upside down, horizontal, "
            "upright, so every switch is a 90° step). The attitude-only LQR tracks a "
            "goal by measuring in the world frame rotated to the goal (`GoalFrameController`); the MNV gets "
            "m̄ of (93) from the waypoint angles ((54) is undefined for the upside-down waypoint 3). Tilt step: "
            "goal 20° from upright; position step: start 1 m from the reference "
            "(position-holding LQR only). Overshoot in % of the step.")
    rows = [[r["plant"], LABELS.get(r["controller"]), r["test"], cell(r.get("settle")), cell(r.get("error_end"), ".3g"),
             cell(r.get("error_rms"), ".3g"), cell(r.get("overshoot_pct"), ".3g")] for r in sc["rows"]]
    rw.table(["plant", "controller", "test", "settling [s] (5° waypoints, 2° tilt step, 5 cm position)",
              "error at segment end [°]", "RMS error [°]", "overshoot [%]"], rows)
    panels = []
    for plant in ("complete", "reference"):
        ser = {LABELS[c]: sc["raw"][f"{plant}/{c}/waypoint_error"] for c in LABELS
               if f"{plant}/{c}/waypoint_error" in sc["raw"]}
        if ser:
            panels.append({"series": ser, "ylabel": "angle to goal [°]", "title": plant})
    if panels:
        seg = sc["config"]["segment"]
        f = plot_time_panels(np.asarray(sc["raw"]["t_waypoints"]), panels, rw.figure_path("waypoints.png"),
                             vlines=[seg * k for k in range(1, 5)])
        rw.figure(f, "Table 3 waypoints: angle between body axis and goal (first draw).")


def _section_disturbance(rw: ReportWriter, data: dict) -> None:
    sc = data["disturbance"]
    c = sc["config"]
    rw.section("3. Disturbances (Bernardes2023 Sim 2)")
    rw.para(f"Random torques U(±{c['torque_max']:g}) N m per axis and plant step, one roll/pitch torque impulse "
            f"of U(0.25, 1) × {c['impulse_max']:g} N m for {c['impulse_duration'] * 1e3:g} ms at t = "
            f"{c['impulse_time']:g} s, {c['draws']} draws, {c['duration']:g} s. t₉₀ = time from the impulse until "
            "90 % of the peak tilt excursion is gone.")
    rows = [[r["plant"], LABELS.get(r["controller"]), cell(r["completed"], ".2f"), cell(r["peak_tilt"], ".3g"),
             cell(r["t_90"], ".3g")] for r in sc["rows"]]
    rw.table(["plant", "controller", "completed", "peak tilt [°]", "t₉₀ [s]"], rows)
    groups = {f"{p}/{c}": sc["raw"][f"{p}/{c}"]["t_90"] for p in PLANT_KEYS for c in LABELS
              if f"{p}/{c}" in sc["raw"]}  # fixed order (data.json sorts its keys)
    f = plot_strips(groups, rw.figure_path("disturbance_t90.png"), ylabel="t₉₀ [s]", logy=True,
                    title="90 % rejection time of the impulse (not rejected: not drawn)")
    rw.figure(f, "Disturbance rejection: t₉₀ per draw, median bar.")


def _section_noise(rw: ReportWriter, data: dict) -> None:
    sc = data["noise"]
    rw.section("4. Sensor and actuator noise; saturation observed vs predicted")
    bn = sc["config"]["base_noise"]
    rw.para(f"SPEC §5 levels (position {bn['sigma_position'] * 1e3:g} mm, roll/pitch "
            f"{math.degrees(bn['sigma_attitude']):g}°, rates {bn['sigma_rates']:g} rad/s, motor "
            f"{bn['sigma_motor']:g} N, actuator {bn['sigma_actuator']:g} N per thrust component) and ×3, "
            f"{sc['config']['draws']} draws × {sc['config']['duration']:g} s from hover. Observed = saturated "
            "control periods / all (Wilson interval over periods, which are correlated: the interval is "
            "optimistic). Predicted = per-step probability of Zhang2019 (54) for the discrete LQR + Kalman loop "
            "(`saturation_analysis`; for bernardes2023 the swashplate limits α ≤ 30° and the rotor band).")
    rows = []
    items = []
    for r in sc["rows"]:
        pred = r.get("sat_predicted")
        rows.append([r["plant"], LABELS.get(r["controller"]), f"×{r['noise_scale']:g}", cell(r["tilt_rms"], ".3g"),
                     f"{r['sat_steps']} / {r['control_steps']}", cell(r["sat_observed"], ".3g"),
                     "—" if pred is None else f"{pred:.3g} (10^{r['log10_sat_predicted']:.2f})"])
        items.append({"label": f"{r['plant']} {r['controller']} ×{r['noise_scale']:g}", "observed": r["sat_observed"],
                      "predicted": pred})
    rw.table(["plant", "controller", "noise", "tilt RMS [°]", "saturated periods", "observed frequency",
              "predicted P per step"], rows)
    f = plot_saturation_check(items, rw.figure_path("saturation.png"),
                              title="saturation frequency: observed (95 %) and predicted (54)")
    rw.figure(f, "Observed saturation frequency against the covariance prediction (values below 1e-9 drawn at "
                 "the floor).")


def _section_perturbation(rw: ReportWriter, data: dict) -> None:
    sc = data["perturbation"]
    rw.section("5. Parameter perturbations (±20 %)")
    rw.para(f"Each group scaled by factors U(1 ± {sc['config']['relative']:g}), alone and all together; "
            f"{sc['config']['draws']} vehicles per group, recovery from {sc['config']['initial_tilt_deg']:g}° in "
            f"{sc['config']['duration']:g} s; controllers keep the nominal model. Groups: " +
            "; ".join(f"{k}: {v}" for k, v in sc["config"]["groups"]) + ".")
    rw.para("Scoring (issue #12 §1): a perturbed vehicle hovers, if at all, about its *own* axis, so the tilt of the "
            "nominal hover axis is the wrong score. **Success = spin-axis rule**, a convergence criterion: the run "
            "completes and the angle between the angular velocity ω (in E) and the vertical stays below "
            f"{sc['config']['settle_deg']:g}° from a settling time ≤ 90 % of the run on. In any steady hover ω is "
            "constant and vertical (the averaged thrust balances gravity), so this is the tilt of the vehicle's own "
            "hover axis, and at the nominal relaxed hover it equals the nominal-axis tilt. Beside it: the tilt of "
            "the vehicle's own relaxed-hover axis n_a (solved per vehicle; vehicles without a relaxed hover are "
            "counted apart, not as controller failures) and the old nominal-axis score. Axis offset = angle "
            "between the perturbed and the nominal n_a.")
    rows = [[r["plant"], LABELS.get(r["controller"]), r["group"], cell(r["success"], ".2f"), cell(r["settle"]),
             cell(r["success_own"], ".2f"), cell(r["success_nominal"], ".2f"), cell(r["axis_offset_deg"], ".2g"),
             str(r["no_hover"])] for r in sc["rows"]]
    rw.table(["plant", "controller", "perturbed", "success (spin axis)", "settling [s] (spin axis)",
              "success (own hover axis)", "success (nominal axis, old)", "axis offset [°]", "no relaxed hover"], rows)


def _section_spin_error(rw: ReportWriter, data: dict) -> None:
    sc = data["spin_error"]
    rw.section("6. Spin-angle error ψ and a 25°/s drift (BernardesThesis Sim 3–4)")
    rw.para(f"Constant ψ on the measured attitude (9.21) from a {sc['config']['initial_tilt_deg']:g}° tilt, "
            f"{sc['config']['draws_per_psi']} draws per ψ, {sc['config']['duration']:g} s. *Diverges*: final tilt "
            "above the initial 45° (thesis (9.30) predicts |ψ| > 90° for the MNV). Observer: circular mean over "
            "0.5–3 s of the (9.36) estimate, error over |ψ| ≤ 60° (the estimate assumes the MNV spiral; for the "
            "LQRs it is shown for completeness). Drift: ψ = 25°/s·t from 10° and 45°; *lost* = tilt above 60°.")
    rows = []
    for r in sc["rows"]:
        if r["test"] == "constant ψ":
            rng_ = r["recovered_range_deg"]
            rows.append([r["plant"], LABELS.get(r["controller"]), r["test"],
                         "—" if rng_ is None else f"{rng_[0]:g}° … {rng_[1]:g}°",
                         "—" if r["smallest_diverging_abs_psi"] is None else f"{r['smallest_diverging_abs_psi']:g}°",
                         cell(r["observer_error_deg"], ".3g"), "", ""])
        else:
            rows.append([r["plant"], LABELS.get(r["controller"]), r["test"], "", "", "",
                         cell(r["lost_fraction"], ".2f"), cell(r["psi_at_loss_deg"], ".3g")])
    rw.table(["plant", "controller", "test", "ψ recovered to 2° (all draws)", "smallest diverging |ψ|",
              "observer |error| [°]", "lost fraction", "ψ at loss [°]"], rows)
    psis = sc["config"]["psi_deg"]
    keys = [f"{p}/{c}" for p in PLANT_KEYS for c in LABELS if f"{p}/{c}/diverged" in sc["raw"]]  # fixed order
    succ = {k: [1 - x for x in sc["raw"][f"{k}/diverged"]] for k in keys}
    obs = {k: (sc["raw"][f"{k.split('/')[0]}/psi_deg"], sc["raw"][f"{k}/observer_deg"]) for k in keys}
    f = plot_psi_sweep(psis, succ, obs, rw.figure_path("spin_error.png"),
                       labels={k: f"{k.split('/')[0]} {LABELS.get(k.split('/')[1])}" for k in succ})
    rw.figure(f, "Left: fraction of runs that do not diverge against ψ (solid: complete, dashed: reference plant). "
                 "Right: (9.36) observer estimate against the true ψ.")


def _section_gains(rw: ReportWriter, data: dict) -> None:
    sc = data["gains"]
    c = sc["config"]
    rw.section("7. Fairness: gain sweeps, Pareto fronts and the ratio along the effort axis")
    rw.para(f"From a {c['initial_tilt_deg']:g}° tilt ({c['draws']} draws, spin rate U(0.7, 1.3), the same draws "
            f"for every gain), {c['duration']:g} s. MNV: κ ∈ {c['kappa']}, P ∈ {c['P']}, K_p ∈ {c['K_p']}; LQRs: "
            f"roll/pitch weight ∈ {c['roll_pitch']} × input weight ∈ {c['input_weight']}. A sweep *turns* when its "
            "fastest gain is not on the edge of its grid; one whose fastest gain lies on an edge is extended one "
            f"grid step beyond it (×2 / ÷2 for P, K_p, ×10 / ÷10 for the weights; up to {c['extend_rounds']} "
            "rounds). Per gain: median settling time to 2° (never: ∞) and median effort over all draws. The MNV "
            "front takes every MNV gain (all orders, the tables' and the code's gains), the LQR front both LQR "
            "grids; each front is interpolated linearly in (log effort, log settling time), and the ratio "
            f"T_LQR/T_MNV is evaluated at {c['levels']} log-spaced efforts over the range both fronts cover, with a "
            f"paired percentile bootstrap ({c['bootstrap']} resamples of the draws, every median, front and "
            "interpolation recomputed).")
    fronts, front_rows, turn_rows, ratio_rows = {}, [], [], []
    plants = [p for p in ("complete", "reference") if _rows(sc, plant=p)]
    for plant in plants:
        rr = _rows(sc, plant=plant)
        an = sc["analysis"][plant]
        fronts[plant] = {}
        fams = sorted({(r["family"], r["kappa"] if r["family"] == "mnv" else -1) for r in rr if r.get("grid")},
                      key=lambda x: (x[0] != "mnv", x))
        for fam, k in fams:
            lab = f"MNV κ={k}" if fam == "mnv" else fam
            idx = [i for i, r in enumerate(rr) if r.get("grid") and r["family"] == fam
                   and (fam != "mnv" or r["kappa"] == k)]
            fr = pareto_front([_v(rr[i]["effort"]) for i in idx], [_v(rr[i]["settle"]) for i in idx])
            fronts[plant][lab] = [idx[j] for j in fr]
            for j in fr:
                r = rr[idx[j]]
                front_rows.append([plant, lab, r["controller"], cell(r["settle"]), cell(r["effort"]),
                                   cell(r["success"], ".2f")])
        for fam, t in sorted(an["turns"].items()):
            turn_rows.append([plant, fam, t["fastest"] or "—", "—" if t["fastest"] is None else f"{t['settle']:.3g}",
                              ", ".join(t["edges"]) or "none", "yes" if t["turns"] else "no"])
        ra = an["ratio"]
        e = ra["effort"]
        for j in sorted({0, len(e) // 4, len(e) // 2, (3 * len(e)) // 4, len(e) - 1}) if e else []:
            ratio_rows.append([plant, f"{e[j]:.3g}", _band(ra["lqr"], j), _band(ra["mnv"], j), _band(ra["ratio"], j),
                               f"{ra['coverage'][j]:.2f}"])
    rw.table(["plant", "sweep", "fastest gain", "its settling [s]", "on grid edge", "turns inside the grid"],
             turn_rows, caption="Does each sweep's front turn inside the grid?")
    rw.table(["plant", "effort [N² s]", "LQR front [s]", "MNV front [s]", "T_LQR / T_MNV", "bootstrap coverage"],
             ratio_rows, caption="Settling-time ratio along the effort axis (value [95 % interval]), five of the levels")
    if sc.get("verdict"):
        rw.para(f"**Verdict.** {sc['verdict']}")
    rw.table(["plant", "family", "gains", "settling [s]", "effort [N² s]", "success"], front_rows,
             caption="Pareto-optimal gains per sweep")
    rw.data["gains"]["fronts"] = fronts
    f = plot_pareto(sc["rows"], fronts, rw.figure_path("pareto.png"), plants=plants, table_keys=list(LABELS))
    rw.figure(f, "Settling time against control effort for every gain; Pareto fronts per sweep; large markers: the "
                 "baselines of the tables.")
    f = plot_front_ratio({p: sc["analysis"][p]["ratio"] for p in plants if sc["analysis"][p]["ratio"]["effort"]},
                         rw.figure_path("front_ratio.png"))
    rw.figure(f, "Top: interpolated LQR and MNV fronts with 95 % bootstrap bands; bottom: T_LQR/T_MNV with its band "
                 "(dashed: equal).")


def _band(d: dict, j: int) -> str:
    """``value [low, high]`` of level ``j`` of a ratio-dict band."""
    return Estimate(d["value"][j], d["low"][j], d["high"][j], 0, "bootstrap").format(".3g")


#: Scenario sections in report order.
_SECTIONS = (("recovery", _section_recovery), ("tracking", _section_tracking), ("disturbance", _section_disturbance),
             ("noise", _section_noise), ("perturbation", _section_perturbation), ("spin_error", _section_spin_error),
             ("gains", _section_gains))


def render(data: dict, out: Path, mode: str, seed: int) -> ReportWriter:
    """Report and figures of ``data`` (no run times: the report is a function of data.json)."""
    rw = ReportWriter(out, "LQR versus MNV: closed-loop benchmark (issue #5)")
    rw.data = data
    _section_intro(rw, mode, seed)
    rw.section("Who wins where")
    rw.bullets(verdicts(data) or ["(no scenario run)"])
    for key, section in _SECTIONS:
        if key in data:
            section(rw, data)
    rw.section("Reproduce")
    rw.code(f"python analyses/benchmark_lqr_vs_mnv.py --{mode} --seed {seed} --out {DEFAULT_OUT}\n"
            f"python analyses/benchmark_lqr_vs_mnv.py --from-data {DEFAULT_OUT}/data.json --out {DEFAULT_OUT}"
            "  # report and figures only")
    return rw


def main(argv=None) -> int:
    """Run the benchmark; returns the exit status (0; 2 on bad input, with one error line on stderr)."""
    return run_study(PROG, argv, parse_args, work)


def work(args):
    """Run the scenarios (or redraw from ``--from-data``), render and write the report; ``(ReportWriter, detail)``.

    Raises
    ------
    BenchmarkError, ValueError, OSError
        Bad scenarios or data file (json.JSONDecodeError is a ValueError).
    """
    mode = size_mode(args)
    if args.from_data:
        data = json.loads(Path(args.from_data).read_text(encoding="utf-8"))
        meta = data.get("meta", {})
        rw = render(data, Path(args.out), meta.get("mode", mode), meta.get("seed", args.seed))
        rw.write()
        return rw, f"redrawn from {args.from_data}, no simulation"
    names = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    t0 = time.perf_counter()

    def progress(k):
        print(f"[{time.perf_counter() - t0:6.1f} s] scenario {k}", flush=True)

    data = run_scenarios(names, mode, seed=args.seed, plants=PLANT_KEYS, progress=progress)
    data["meta"] = {"mode": mode, "seed": args.seed, "scenarios": names, "sizes": SIZES[mode],
                    "controllers": [s.as_dict() for s in default_specs()],
                    "nutation": {k: [z.real, z.imag] for k in ("complete", "reference")
                                 for z in [open_loop_nutation(PLANTS[k])]}}
    rw = render(data, Path(args.out), mode, args.seed)
    rw.write()
    return rw, f"{mode}, {time.perf_counter() - t0:.1f} s"


if __name__ == "__main__":
    sys.exit(main())
