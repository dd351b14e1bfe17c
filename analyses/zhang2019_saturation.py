#!/usr/bin/env python
"""Zhang2019 (46)-(54) saturation probability: does the loop matter?  A validation that can fail.

Part 1 (the method, no simulation): the input sigma of (54b) split into its measurement- and
actuator-noise parts, for the paper's filter with scaled sensor noise and over the Fig. 6 design
grid, and ``log10 P`` of (54) against the margin-only predictor (``sigma_u = sigma_act``).
Part 2: a loop in which the measurement noise reaches the thrust (Kalman filter designed with
``Q_w = q^2 I`` on every state), flown in true noise scaled so that (54) predicts 1e-4 ... 1e-1 per
step; observed saturation frequency of the nonlinear closed loop against both predictors, and the
old case (paper's filter, actuator sigma 0.3 N) as the non-discriminating example.  Writes
``OUT/report.md``, ``OUT/data.json`` and PNG figures::

    python analyses/zhang2019_saturation.py --out reports/zhang2019_saturation [--quick|--full|--smoke]
        [--seed N] [--process-noise Q]

Every number comes from :mod:`spinlin.studies.saturation_check`; this script renders.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np
import scipy.special
import scipy.stats

from spinlin.analysis.hover import solve_hover
from spinlin.model.catalogue import monospinner
from spinlin.model.design import design_vehicle, load_design_geometry
from spinlin.model.noise import NoiseModel
from spinlin.report import ReportWriter, add_size_modes, base_study_parser, fmt_num, run_study, size_mode
from spinlin.report.plotting_saturation import plot_map_comparison, plot_sigma_u_maps, plot_validation
from spinlin.studies import design_maps as dm
from spinlin.studies import saturation_check as sc

PROG = "zhang2019_saturation"
DEFAULT_OUT = "reports/zhang2019_saturation"
DEFAULT_SEED = 2019
OLD_SIGMA_ACT = 0.3  # [N]: the case validated before (tests/test_saturation.py, benchmark report)

#: Sizes per mode: "quick" is what ``make report`` runs (< 60 s on 2 cores), "full" the 1 cm grid and
#: 4x the vehicles, "smoke" the test-suite size (numbers not meaningful).
SIZES = {
    "smoke": {"map_step": 0.25, "n_vehicles": 4, "n_batches": 2, "duration": 1.0, "burn": 0.5,
              "targets": (-1.5,)},
    "quick": {"map_step": 0.02, "n_vehicles": 100, "n_batches": 20, "duration": 6.0, "burn": 1.0,
              "targets": sc.TARGET_LOG10_P},
    "full": {"map_step": 0.01, "n_vehicles": 400, "n_batches": 20, "duration": 11.0, "burn": 1.0,
             "targets": sc.TARGET_LOG10_P},
}


# --------------------------------------------------------------------------- compute
def compute(args) -> dict:
    """Both parts; returns plain objects and the stage times [s]."""
    sizes = SIZES[args.mode]
    times = {}
    t0 = time.perf_counter()
    mono = monospinner()
    hov = solve_hover(mono)
    spec = NoiseModel()
    table = sc.sensor_scale_table(mono, hov)
    table_qw = sc.sensor_scale_table(mono, hov, process_noise=args.process_noise)
    times["sigma_u table"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    xs, ys = dm.grid_axes(sizes["map_step"])
    hg = dm.hover_grid(xs, ys)
    times["hover grid"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    smap = sc.sigma_u_map(hg, spec)
    agree = sc.map_agreement(smap)
    cx, cy = load_design_geometry().default_electronics
    chosen = sc.predict(design_vehicle(cx, cy), solve_hover(design_vehicle(cx, cy)), spec)
    times["sigma_u map"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    base = sc.sensor_noise(spec, 1.0, sc.TABLE_SIGMA_ACT)
    run = {k: sizes[k] for k in ("n_vehicles", "n_batches", "duration", "burn")}
    levels = sc.validation_levels(mono, hov, base, args.process_noise, targets=sizes["targets"], seed=args.seed, **run)
    old_noise = NoiseModel(sigma_actuator=OLD_SIGMA_ACT)
    old = sc.run_level(mono, hov, f"paper's filter, σ_act = {OLD_SIGMA_ACT:g} N", old_noise, old_noise, None,
                       seed=(args.seed, len(levels)), **run)
    times["closed-loop validation"] = time.perf_counter() - t0
    return {"mono": mono, "hover": hov, "spec": spec, "table": table, "table_qw": table_qw, "hgrid": hg,
            "map": smap, "agree": agree, "chosen_xy": (cx, cy), "chosen": chosen, "base": base, "levels": levels,
            "old": old, "sizes": sizes, "times": times}


# --------------------------------------------------------------------------- render: part 1
def _pct(x: float, fmt: str = ".3g") -> str:
    return f"{fmt_num(100 * x, fmt)} %"


def _table_rows(rows, scales):
    out = []
    for s, p in zip(scales, rows):
        out.append([f"×{s:g}", p.sigma_u, p.sigma_u_meas, p.sigma_u_act, _pct(p.measurement_fraction),
                    p.sigma_u / p.sigma_act, p.log10_p, p.log10_p_margin])
    return out


def _section_table(rw: ReportWriter, res: dict, q: float) -> None:
    tab, tab_q = res["table"], res["table_qw"]
    scales = sc.SENSOR_SCALES
    rw.section("1. The method: what σ_u of (54b) is made of")
    rw.para("(54b) gives the variance of the true thrust u_true = −K_d x̂ + w_act; the measurement noise (47) and "
            "the actuator noise (50) are independent, so σ_u² splits into the part each source gives alone "
            "(two Lyapunov solves (54a) of the same closed loop, `SaturationResult.input_covariance_parts`). The "
            "margin-only predictor ignores the loop: σ_u = σ_act, i.e. the thrust margins f_max − f̄ and f̄ − f_min "
            "against N(0, σ_act²).")
    rw.section("1a. Sensor noise through the paper's filter (monospinner, σ_act = "
               f"{sc.TABLE_SIGMA_ACT:g} N)", level=3)
    heads = ["sensor σ", "σ_u [N]", "measurement part [N]", "actuator part [N]", "measurement share of σ_u²",
             "σ_u / σ_act", "log10 P (54)", "log10 P margin-only"]
    fmts = ["s", ".4g", ".3g", ".4g", "s", ".4f", ".1f", ".1f"]
    rw.table(heads, _table_rows(tab, scales), floatfmt=fmts,
             caption="Paper's filter (Zhang2019 (49): process noise = actuator noise only), designed for the true "
                     "noise of each row; SPEC §5 sensor sigmas times the factor")
    rw.table(heads, _table_rows(tab_q, scales), floatfmt=fmts,
             caption=f"The same with the filter designed with extra process noise Q_w = q² I per step, q = {q:g} "
                     "(state units)")
    mf_max = max(p.measurement_fraction for p in tab)
    exc = [p.sigma_u / p.sigma_act - 1 for p in tab]
    excess = max(exc)
    lp_hi = max(max(p.log10_p, p.log10_p_margin) for p in tab)
    dlp = [p.log10_p - p.log10_p_margin for p in tab]
    rw.para(f"With the paper's filter, multiplying every sensor sigma by {scales[-1]:g} raises σ_u from "
            f"{fmt_num(tab[0].sigma_u, '.4g')} N to {fmt_num(tab[-1].sigma_u, '.4g')} N for σ_act = "
            f"{sc.TABLE_SIGMA_ACT:g} N: σ_u exceeds σ_act by at most {_pct(excess)}, and the measurement noise "
            f"is at most {_pct(mf_max)} of σ_u². The filter's only process noise is w_act, so it trusts the model "
            "and blocks the measurement noise: the loop barely enters u_true. (Both probabilities are below "
            f"10^{math.ceil(lp_hi):d} per step, zero for any purpose; that deep in the tail the {_pct(min(exc), '.2g')} "
            f"to {_pct(max(exc), '.2g')} excess of σ_u over σ_act is {fmt_num(min(dlp), '.3g')}–{fmt_num(max(dlp), '.3g')} "
            "decades of P.) With Q_w on every state the same "
            "factors give σ_u/σ_act = " + ", ".join(fmt_num(p.sigma_u / p.sigma_act, ".3g") for p in tab_q)
            + f" (measurement share {_pct(tab_q[0].measurement_fraction)} to {_pct(tab_q[-1].measurement_fraction)}).")


def _section_map(rw: ReportWriter, res: dict) -> None:
    m, a, hg, ch = res["map"], res["agree"], res["hgrid"], res["chosen"]
    cx, cy = res["chosen_xy"]
    spec = res["spec"]
    rw.section(f"1b. Over the Fig. 6 design grid (SPEC §5 noise, σ_act = {spec.sigma_actuator:g} N)", level=3)
    good = m.ok
    r = m.sigma_u[good] / spec.sigma_actuator
    d = np.abs(m.difference[good])
    lp = m.log10_p[good]
    rel = lp >= -12
    feas = (hg.feasible & good)[good]
    n = int(good.sum())
    rw.para(f"Design family `design_vehicle(x_e, y_e)`, grid step {res['sizes']['map_step']:g} m "
            f"({len(m.xs)} × {len(m.ys)} points, {int(hg.exists.sum())} with a hover, {n} with a value: "
            f"{int(np.count_nonzero(m.method == 'batch'))} from `saturation_batch`, "
            f"{int(np.count_nonzero(m.method == 'direct'))} recomputed with `saturation_analysis`), paper's filter, "
            f"dt = {m.dt:g} s.")
    p = rw.figure_path("sigma_u_maps.png")
    plot_sigma_u_maps(m, p, chosen=(cx, cy), title="Zhang2019 (54b) over the electronics position: who makes σ_u")
    rw.figure(p, "σ_u of (54b), its actuator-noise part (both / σ_act, log colour) and the measurement-noise "
                 "share of σ_u² over the design grid; hatched: no hover; star: the paper's chosen design")
    p = rw.figure_path("log10p_comparison.png")
    plot_map_comparison(m, p, tol_decades=a.tol_decades, chosen=(cx, cy),
                        title="log10 P of (54) against the margin-only predictor, cell by cell")
    rw.figure(p, "Left: log10 P of (54) against the margin-only formula for every cell (colour σ_u/σ_act), "
                 f"band ±{a.tol_decades:g} decades. Right: the difference map (log colour)")
    rows = [["all cells with a value", n, _pct(a.fraction_within), float(d.max()), _pct(np.mean(r <= 1.01))],
            ["cells with f̄ ≤ f_max", int(feas.sum()), _pct(np.mean(d[feas] <= a.tol_decades)),
             float(d[feas].max()), _pct(np.mean(r[feas] <= 1.01))],
            ["cells with log10 P (54) ≥ −12", int(rel.sum()), _pct(np.mean(d[rel] <= a.tol_decades)),
             float(d[rel].max()) if rel.any() else math.nan, _pct(np.mean(r[rel] <= 1.01))]]
    rw.table(["cells", "n", f"|Δ log10 P| ≤ {a.tol_decades:g}", "max |Δ log10 P|", "σ_u ≤ 1.01 σ_act"], rows,
             floatfmt=["s", "d", "s", ".3g", "s"], caption="(54) against the margin-only predictor over the grid")
    big = r > 1.1
    rw.para(
        f"Finding (from the map): the margin-only formula reproduces log10 P of (54) within {a.tol_decades:g} "
        f"decades on {_pct(a.fraction_within)} of the {n} cells; the largest difference is "
        f"{fmt_num(a.max_abs_difference, '.3g')} decades, at ({a.argmax_xy[0]:g}, {a.argmax_xy[1]:g}) m "
        f"(log10 P = {fmt_num(a.argmax_log10_p, '.3g')} by (54), {fmt_num(a.argmax_log10_p_margin, '.3g')} "
        f"margin-only). σ_u is within 1 % of σ_act on {_pct(np.mean(r <= 1.01))} of the cells and above "
        f"1.1 σ_act on {_pct(np.mean(big))} ({int(big.sum())} cells, up to {fmt_num(a.sigma_ratio_range[1], '.3g')} "
        f"σ_act, measurement share of σ_u² up to {_pct(a.max_measurement_fraction)}). Where σ_u ≈ σ_act the "
        "difference still grows in the far tail: to first order Δ log10 P ≈ 2 |log10 P| (σ_u/σ_act − 1), so a "
        "0.5 % larger σ_u is 0.2 decades at log10 P = −20 (the largest relative difference Δ/|log10 P| is "
        f"{fmt_num(a.max_relative_difference, '.3g')}).")
    kn = m.gain_norm[good]
    small, amp = r <= 1.01, r > 1.01
    if big.any() and small.any() and amp.sum() > 2:
        rho_all = float(scipy.stats.spearmanr(r, kn).statistic)
        rho_amp = float(scipy.stats.spearmanr(r[amp], kn[amp]).statistic)
        med_big, med_small = float(np.median(kn[big])), float(np.median(kn[small]))
        lead = ("The cells where the loop amplifies the noise have the larger LQR gains"
                if med_big > 2 * med_small else "The LQR gain does not set the cells where the loop amplifies apart")
        rw.para(f"{lead}: median ‖K_d‖ (Euclidean norm of the gain row, SI state units) "
                f"{fmt_num(med_big, '.3g')} where σ_u > 1.1 σ_act against {fmt_num(med_small, '.3g')} where "
                f"σ_u ≤ 1.01 σ_act; Spearman rank correlation of σ_u/σ_act with ‖K_d‖ {fmt_num(rho_amp, '.2g')} over "
                f"the {int(amp.sum())} cells with σ_u > 1.01 σ_act ({fmt_num(rho_all, '.2g')} over all {n}, where the "
                "gain does not order the sub-percent excesses).")
    rw.para(f"At the paper's chosen design ({cx:g}, {cy:g}) m: σ_u = {fmt_num(ch.sigma_u, '.5g')} N "
            f"(actuator part {fmt_num(ch.sigma_u_act, '.5g')} N, measurement part {fmt_num(ch.sigma_u_meas, '.3g')} "
            f"N, share {_pct(ch.measurement_fraction)}), log10 P = {fmt_num(ch.log10_p, '.4g')} by (54) against "
            f"{fmt_num(ch.log10_p_margin, '.4g')} margin-only. There, and wherever σ_u ≈ σ_act, Fig. 6 is a map of "
            "the thrust margin in units of σ_act; the loop enters where σ_u/σ_act departs from 1 (left-hand map).")


# --------------------------------------------------------------------------- render: part 2
def _level_rows(levels):
    rows = []
    for lv in levels:
        p, o, v = lv.prediction, lv.observed, lv.verdict
        rows.append([lv.label, p.sigma_u, _pct(p.measurement_fraction), o.sigma_u_empirical, o.skewness,
                     10.0 ** p.log10_p, 10.0 ** p.log10_p_margin, o.frequency, o.frequency_from_commands,
                     f"[{o.wilson[0]:.3g}, {o.wilson[1]:.3g}]", f"[{o.batch[0]:.3g}, {o.batch[1]:.3g}]",
                     v.ratio_54, v.ratio_margin, v.outcome])
    return rows


def _verdict_sentence(lv) -> str:
    p, o, v = lv.prediction, lv.observed, lv.verdict
    lo, hi = o.interval
    where = lambda inside, cons: ("inside the interval" if inside else  # noqa: E731
                                  f"outside the interval but within the factor {v.tolerance:g}" if cons
                                  else f"outside the interval and the factor {v.tolerance:g}")
    s = (f"**{lv.label}**: observed {fmt_num(o.frequency, '.4g')} [{fmt_num(lo, '.3g')}, {fmt_num(hi, '.3g')}]; "
         f"(54) predicts {fmt_num(10.0 ** p.log10_p, '.4g')} ({where(v.inside_54, v.consistent_54)}, ratio "
         f"{fmt_num(v.ratio_54, '.3g')}), margin-only {fmt_num(10.0 ** p.log10_p_margin, '.3g')} "
         f"({where(v.inside_margin, v.consistent_margin)}, ratio {fmt_num(v.ratio_margin, '.3g')}). ")
    if v.outcome == "does not discriminate":
        s += "Both predictors agree with the observation: this case does not discriminate"
        if v.inside_54 != v.inside_margin:
            s += (f" (the interval alone separates them, but the two predictions differ by less than the factor "
                  f"{v.tolerance:g} a linear-Gaussian tail probability is trusted to)")
        s += "."
    elif v.outcome == "(54) passes, margin-only fails":
        s += "(54) passes and the margin-only predictor fails: the loop matters here and (54) captures it."
    elif v.outcome == "(54) fails, margin-only passes":
        s += "(54) fails where the margin-only predictor passes."
    else:
        s += "Both predictors fail."
    if math.isfinite(v.sigma_equivalent):
        s += (f" The observed frequency is the Gaussian tail of σ = {fmt_num(v.sigma_equivalent, '.4g')} N, "
              f"{fmt_num(100 * (v.sigma_equivalent / p.sigma_u - 1), '+.2g')} % from σ_u of (54).")
    return s


def _section_validation(rw: ReportWriter, res: dict, args) -> None:
    levels, old, base, sizes = res["levels"], res["old"], res["base"], res["sizes"]
    mono = res["mono"]
    q = args.process_noise
    rw.section("2. A validation where the loop matters")
    o0 = levels[0].observed
    rw.para(
        f"Loop: monospinner (SPEC) at its hover (f̄ = {fmt_num(res['hover'].thrust, '.5g')} N, limits "
        f"[{mono.f_min:g}, {fmt_num(mono.f_max, '.5g')}] N), discrete LQR (Zhang2019 Sec. 4 weights, ZOH at "
        f"{sc.DT:g} s) and a steady-state Kalman filter designed for the base noise (SPEC §5 sensor sigmas, "
        f"σ_act = {base.sigma_actuator:g} N) with extra process noise Q_w = q² I per step on every state, "
        f"q = {q:g} (state units; `--process-noise`). The filter trusts the measurements, so measurement noise "
        f"reaches the thrust: at the base noise σ_u = {fmt_num(res['table_qw'][0].sigma_u, '.4g')} N "
        f"(the ×1 row of the second table of 1a), {_pct(res['table_qw'][0].measurement_fraction)} of σ_u² from the "
        "measurement noise. "
        f"The filter is fixed; the true noise is s × base (every sigma), with s solved by bisection "
        f"(`scipy.optimize.brentq` on log s) so that (54) predicts log10 P = "
        + ", ".join(f"{t:g}" for t in sizes["targets"]) + ".")
    rw.para(
        f"Simulation (`spinlin.sim.simulation.simulate`): {o0.n_vehicles} vehicles × {o0.duration:g} s per level "
        f"from the exact hover (x̂ = 0), RK4 plant with motor lag at {sc.DT:g} s, sensor noise (47) and actuator "
        f"noise (50) of the true noise, thrust clipped to [f_min, f_max]; the first {o0.burn:g} s are not counted "
        f"(the linear model's σ_u at the end of the burn-in is within "
        f"{_pct(1 - min(lv.transient_ratio for lv in levels + [old]), '.2g')} of (54)). A control step is saturated "
        "when f_com + w_act left [f_min, f_max] (the event of (54), the command before clipping, actuator noise "
        "included); read from the applied thrust and checked against the simulator's `saturation_count`. "
        f"Seeds: `numpy.random.SeedSequence(({args.seed}, level))`, one stream per chunk of vehicles. Intervals "
        f"(95 %): Wilson (steps as independent trials) and Student-t over {o0.n_batches} independent groups of "
        f"{o0.n_vehicles // o0.n_batches} vehicles (batch means: the loop correlates the steps); the verdict "
        f"interval is their envelope, and a predictor is consistent within the factor {sc.TOLERANCE:g} of that "
        "interval (the acceptance factor of the slow closed-loop test in tests/test_saturation.py).")
    allv = levels + [old]
    rw.table(["case", "σ_u (54) [N]", "meas. share", "σ_u observed [N]", "skew f_com", "P (54)", "P margin-only",
              "observed", "from f_com", "Wilson 95 %", "batch 95 %", "(54)/obs", "margin/obs", "verdict"],
             _level_rows(allv),
             floatfmt=["s", ".4g", "s", ".4g", ".3f", ".3g", ".3g", ".4g", ".4g", "s", "s", ".3g", ".3g", "s"],
             caption="Predicted and observed per-step saturation frequency (σ_u observed: sqrt(var f_com + σ_act²) "
                     "over the counted steps; from f_com: the recorded commands with the actuator noise averaged "
                     "out, mean P(f_com + w_act ∉ [f_min, f_max] | f_com))")
    p = rw.figure_path("validation.png")
    plot_validation(allv, p, tolerance=sc.TOLERANCE, title="Zhang2019 (54) and the margin-only predictor against "
                                                            "the nonlinear closed loop")
    rw.figure(p, "Predicted per-step probability against the observed saturated fraction (bars: 95 % verdict "
                 f"interval), with the identity and the factor-{sc.TOLERANCE:g} band; margin-only values below the "
                 "axis are drawn at its floor (▼)")
    rw.bullets([_verdict_sentence(lv) for lv in allv])
    _summary(rw, levels, old)


def _tail_sensitivity(p: float) -> float:
    """``d ln P / d ln sigma`` of a one-sided Gaussian tail ``P`` [-]: ``z phi(z) / Q(z)``."""
    z = float(scipy.special.ndtri(1.0 - p))
    return z * float(scipy.stats.norm.pdf(z)) / p


def _summary(rw: ReportWriter, levels, old) -> None:
    pas = [lv for lv in levels if lv.verdict.outcome == "(54) passes, margin-only fails"]
    inside = [lv for lv in levels if lv.verdict.inside_54]
    outside = [lv for lv in levels if not lv.verdict.inside_54]
    ratios = [lv.verdict.ratio_54 for lv in levels]
    sig = [lv.verdict.sigma_equivalent / lv.prediction.sigma_u - 1 for lv in levels
           if math.isfinite(lv.verdict.sigma_equivalent)]
    emp = [lv.observed.sigma_u_empirical / lv.prediction.sigma_u - 1 for lv in levels]
    skew = [lv.observed.skewness for lv in levels]
    cond = [lv.observed.frequency_from_commands / lv.observed.frequency for lv in levels + [old]
            if lv.observed.frequency > 0]
    cond_in = sum(lv.observed.interval[0] <= lv.observed.frequency_from_commands <= lv.observed.interval[1]
                  for lv in levels + [old])
    width = [(lv.observed.batch[1] - lv.observed.batch[0]) / (lv.observed.wilson[1] - lv.observed.wilson[0])
             for lv in levels]
    ps = [10.0 ** lv.prediction.log10_p for lv in levels]
    text = (f"Summary (computed): of the {len(levels)} levels with the Q_w filter, (54) is consistent and the "
            f"margin-only predictor is not at {len(pas)}; (54) lies inside the 95 % interval at {len(inside)} "
            f"({', '.join(lv.label for lv in inside) or 'none'}). Predicted/observed ranges from "
            f"{fmt_num(min(ratios), '.3g')} to {fmt_num(max(ratios), '.3g')}, the margin-only predictor from "
            f"{fmt_num(min(lv.verdict.ratio_margin for lv in levels), '.2g')} to "
            f"{fmt_num(max(lv.verdict.ratio_margin for lv in levels), '.2g')}")
    if sig:
        text += (f"; the observed frequencies are Gaussian tails of a σ between {fmt_num(100 * min(sig), '+.2g')} % "
                 f"and {fmt_num(100 * max(sig), '+.2g')} % from σ_u of (54) (a one-sided tail moves by "
                 f"{fmt_num(_tail_sensitivity(max(ps)), '.2g')}–{fmt_num(_tail_sensitivity(min(ps)), '.2g')} % "
                 f"per 1 % of σ between P = {fmt_num(max(ps), '.2g')} and {fmt_num(min(ps), '.2g')})")
    text += (f". The observed standard deviation of the true thrust is {fmt_num(100 * min(emp), '+.2g')} % to "
             f"{fmt_num(100 * max(emp), '+.2g')} % from (54b), the commanded thrust has skewness "
             f"{fmt_num(min(skew), '.3f')} to {fmt_num(max(skew), '.3f')} (a Gaussian has 0), and averaging the "
             f"actuator noise out of the recorded commands gives {fmt_num(min(cond), '.4g')}–{fmt_num(max(cond), '.4g')} "
             f"times the counted frequency (inside the observed 95 % interval in {cond_in} of {len(levels) + 1} "
             "cases)")
    if cond_in == len(levels) + 1:
        text += (": the count and the actuator model are those of (50)–(54), so a departure of the observation "
                 "from (54) is a departure of the commanded thrust of the nonlinear loop from the linear-Gaussian "
                 "model.")
    else:
        text += "."
    if outside:
        text += (f" At {len(outside)} level(s) ({', '.join(lv.label for lv in outside)}) that departure is "
                 "resolved by the sample: (54) is outside the 95 % interval there.")
    text += (f" The batch-means interval is {fmt_num(min(width), '.2g')}–{fmt_num(max(width), '.2g')} times as wide "
             f"as the Wilson one. The old case ({old.label}): {old.verdict.outcome}; its two predictions "
             f"({fmt_num(10.0 ** old.prediction.log10_p, '.4g')} and "
             f"{fmt_num(10.0 ** old.prediction.log10_p_margin, '.4g')}) differ by "
             f"{_pct(10.0 ** (old.prediction.log10_p - old.prediction.log10_p_margin) - 1, '.2g')}.")
    rw.para(text)


def _section_notes(rw: ReportWriter, res: dict) -> None:
    t = res["sizes"]["targets"]
    lv0 = min(res["levels"], key=lambda lv: lv.prediction.log10_p)
    o = lv0.observed
    n_b = o.n_batches
    min_count = int(round(min(o.batch_frequencies) * o.n / n_b))
    rw.section("What this could not decide")
    rw.bullets([
        "The paper's measured noise variances are unpublished (SPEC §5 defaults here): whether the paper's vehicle "
        "was in the regime of part 1 (σ_u ≈ σ_act, Fig. 6 a margin map) or near the bands where the loop amplifies "
        "the noise cannot be told from the paper.",
        "The validation flies one vehicle (the monospinner) and one filter family (Q_w = q² I); the chosen levels "
        f"test the Gaussian tail from {fmt_num(10.0 ** min(t), '.2g')} to {fmt_num(10.0 ** max(t), '.2g')} per "
        "step, not the far tail (1e-12 and below) of Fig. 6, where no simulation can count events.",
        "Steps are correlated; the batch-means interval assumes the groups of vehicles independent (they are: own "
        f"seeds, no shared state) and their frequencies near-normal ({n_b} groups; at the smallest level the "
        f"smallest group count is {min_count} saturated step(s)).",
    ])


def render(res: dict, args) -> ReportWriter:
    """Report sections and data.json."""
    rw = ReportWriter(args.out, "Zhang2019 saturation probability (54): does the loop matter?")
    rw.para(
        "Zhang2019 Sec. 5.2.1 predicts the per-step probability that the true thrust leaves [f_min, f_max] from the "
        "input covariance (54b) of the discrete LQR + steady-state Kalman loop (46)–(54). The only case validated "
        f"before (σ_act = {OLD_SIGMA_ACT:g} N, paper's filter) has σ_u ≈ σ_act, where the trivial predictor "
        "σ_u = σ_act does as well. This report splits σ_u by noise source (part 1) and validates (54) against the "
        "nonlinear closed loop where the loop matters (part 2). Library: `spinlin.studies.saturation_check`. Mode "
        f"'{args.mode}', seed {args.seed}, process noise Q_w = q² I with q = {args.process_noise:g}"
        + (f" (a filter of the kind of loop (c) in [zhang2019_fig7](../zhang2019_fig7/report.md): its calibration "
           f"loses no vehicle for any q ≥ {sc.FIG7_PROCESS_NOISE:g} and picks q = {sc.FIG7_PROCESS_NOISE:g}, with which "
           "the actuator noise would still be most of σ_u here; q = 1e-3 makes the sensor noise dominant, as the "
           "validation needs)." if args.process_noise == sc.DEFAULT_PROCESS_NOISE else ".")
        + (" Smoke-test sizes: the numbers are not meaningful." if args.mode == "smoke" else ""))
    _section_table(rw, res, args.process_noise)
    _section_map(rw, res)
    _section_validation(rw, res, args)
    _section_notes(rw, res)
    rw.section("Reproduce")
    rw.code(f"python analyses/zhang2019_saturation.py --out {DEFAULT_OUT}"
            + ("" if args.mode == "quick" else f" --{args.mode}")
            + ("" if args.seed == DEFAULT_SEED else f" --seed {args.seed}")
            + ("" if args.process_noise == sc.DEFAULT_PROCESS_NOISE else f" --process-noise {args.process_noise:g}"),
            "sh")
    _store_data(rw, res, args)
    return rw


def _store_data(rw: ReportWriter, res: dict, args) -> None:
    m, hg = res["map"], res["hgrid"]
    rw.data = {
        "settings": {"mode": args.mode, "seed": args.seed, "process_noise": args.process_noise,
                     "sizes": {k: (list(v) if isinstance(v, tuple) else v) for k, v in res["sizes"].items()},
                     "dt": sc.DT, "tolerance": sc.TOLERANCE, "spec_noise": res["spec"].as_dict(),
                     "base_noise": res["base"].as_dict(), "old_sigma_act": OLD_SIGMA_ACT},
        "sigma_u_table": {"sensor_scales": list(sc.SENSOR_SCALES), "sigma_act": sc.TABLE_SIGMA_ACT,
                          "paper_filter": [p.as_dict() for p in res["table"]],
                          "process_noise_filter": [p.as_dict() for p in res["table_qw"]]},
        "map": {"xs": m.xs, "ys": m.ys, "thrust": m.thrust, "feasible": hg.feasible, "sigma_u": m.sigma_u,
                "sigma_u_meas": m.sigma_u_meas, "sigma_u_act": m.sigma_u_act, "log10_p": m.log10_p,
                "log10_p_margin": m.log10_p_margin, "gain_norm": m.gain_norm, "method": m.method.tolist(), "f_min": m.f_min, "f_max": m.f_max,
                "agreement": res["agree"].as_dict()},
        "chosen_design": {"xy": list(res["chosen_xy"]), **res["chosen"].as_dict()},
        "validation": [lv.as_dict() for lv in res["levels"]],
        "old_case": res["old"].as_dict(),
    }


# --------------------------------------------------------------------------- CLI
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options (``--out``, ``--quick`` (default) / ``--full`` / ``--smoke``, ``--seed``, ``--process-noise``)."""
    p = base_study_parser(PROG, __doc__, DEFAULT_OUT)
    add_size_modes(p, quick_help="default sizes for `make report` (2 cm grid, 100 vehicles x 6 s per level)",
                   full_help="1 cm grid, 400 vehicles x 11 s per level")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"simulation seed (default {DEFAULT_SEED})")
    p.add_argument("--process-noise", type=float, default=sc.DEFAULT_PROCESS_NOISE, metavar="Q",
                   help="q of the validation filter's Q_w = q^2 I per step, state units "
                        f"(default {sc.DEFAULT_PROCESS_NOISE:g})")
    args = p.parse_args(argv)
    args.mode = size_mode(args)
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    if not (math.isfinite(args.process_noise) and args.process_noise > 0):
        p.error(f"--process-noise must be a finite number > 0, got {args.process_noise}")
    if args.out.exists() and not args.out.is_dir():
        p.error(f"--out {args.out} exists and is not a directory")
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the study; returns the exit status (0; 2 on bad input, with one error line on stderr)."""
    return run_study(PROG, argv, parse_args, work)


def work(args):
    """Compute, render and write the report; ``(ReportWriter, run-time detail)``."""
    t0 = time.perf_counter()
    res = compute(args)
    rw = render(res, args)
    rw.write()
    return rw, (f"{args.mode}: " + ", ".join(f"{k} {v:.1f} s" for k, v in res["times"].items())
                + f"; total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    sys.exit(main())
