"""Verdict sentences of analyses/benchmark_lqr_vs_mnv.py on hand-made data tables (issue #14).

Each test feeds ``verdicts(data)`` (or one ``_verdicts_*`` helper) a small ``data`` dict in the
schema of reports/benchmark_lqr_vs_mnv/data.json, built so that the right verdict is known (who is
faster, who failed where), and checks the sentence's key words and numbers.  The numbers expected
in the text are worked out by hand next to each assertion (ratios of the constructed values).
"""

from __future__ import annotations

import math

from analysis_helpers import load_analysis

M = load_analysis("benchmark_lqr_vs_mnv")
LAB = {"mnv_k0": "MNV κ=0 (P=1, K_p=0.7)", "mnv_k1": "MNV κ=1 (P=1, K_p=0.7)", "mnv_k4": "MNV κ=4 (P=1, K_p=0.7)",
       "mnv_k9": "MNV κ=9 (P=1, K_p=0.7)", "mnv_code": "MNV (code gains: P = m g, K_p = 0.5, order 1)",
       "lqr_att": "attitude-only LQR", "lqr_pos": "position-holding LQR (11-state)"}


def est(value, low=None, high=None, n=8, method="order-statistic"):
    """An estimate dict as written by stats.Estimate.as_dict (low/high default to the value)."""
    return {"value": value, "low": value if low is None else low, "high": value if high is None else high,
            "n": n, "method": method}


def rec_row(plant, ctrl, tilt, success=1.0, settle=1.0, effort=1e-3, drift=1.0, peak=None):
    return {"plant": plant, "controller": ctrl, "tilt_deg": tilt, "success": est(success, method="wilson"),
            "settle": est(settle), "effort": est(effort), "drift": est(drift),
            "peak_tilt": est(tilt if peak is None else peak), "t_limit": est(0.0)}


def recovery(rows, tilts=(10.0, 30.0, 60.0), duration=10.0):
    return {"config": {"tilts_deg": list(tilts), "duration": duration, "draws_per_tilt": 8, "settle_deg": 2.0},
            "rows": rows, "raw": {}}


def test_labels_match_the_default_specs():
    assert M.LABELS == LAB


# ----------------------------------------------------------------------------- bottom line
def _bottom_data(m_settle, a_settle, p_settle, per_success=None, code_settle=50.0):
    rows = [rec_row("complete", "mnv_k1", 30.0, settle=m_settle, effort=0.002, drift=83.1),
            rec_row("complete", "mnv_code", 30.0, settle=code_settle, effort=0.004, drift=20.0),
            rec_row("complete", "lqr_att", 30.0, settle=a_settle, effort=0.02, drift=40.0),
            rec_row("complete", "lqr_pos", 30.0, settle=p_settle, effort=0.01, drift=0.012),
            rec_row("reference", "mnv_k1", 30.0, settle=99.0)]  # other plant: ignored
    data = {"recovery": recovery(rows)}
    if per_success is not None:
        data["perturbation"] = {"config": {}, "rows": [
            {"plant": "complete", "controller": k, "group": g, "success": est(s, 0.7, 1.0, 12, "wilson"),
             "success_nominal": est(s, 0.7, 1.0, 12, "wilson"), "no_hover": 0,
             "settle": est(5.0)} for (k, g), s in per_success.items()], "raw": {}}
    return data


def test_bottom_line_lqr_faster():
    """From 30 deg: MNV 6.0 s, attitude-only LQR 0.5 s, position LQR 1.5 s -> 6/0.5 = 12x and 6/1.5 = 4x
    faster; efforts 0.02/0.002 = 10x and 0.01/0.002 = 5x; drift 0.012 m against 83.1 m; every perturbed
    vehicle recovered -> '(every controller recovers every perturbed vehicle)'."""
    per = {(k, g): 1.0 for k in LAB for g in ("mass", "inertia")}
    (s,) = M._verdict_bottom_line(_bottom_data(6.0, 0.5, 1.5, per))
    assert s.startswith(f"**Bottom line.** The better MNV baseline is {LAB['mnv_k1']} (median settling from 30° "
                        f"6.00 s against 50.00 s for {LAB['mnv_code']})")
    assert ("the LQRs settle faster: from 30° the attitude-only LQR settles 12× faster and the position-holding "
            f"LQR 4× faster than {LAB['mnv_k1']}") in s
    assert "at 10× and 5× its control effort" in s
    assert "drift 0.012 [0.012, 0.012] m against 83.1 [83.1, 83.1] m" in s
    assert "every controller recovers every perturbed vehicle" in s


def test_bottom_line_compares_with_the_better_mnv_baseline():
    """issue #12 §2: the headline's MNV is the faster of the tables' and the code's gains (median settling from
    30°): code gains 3.0 s < tables 6.0 s -> 3/0.5 = 6x and 3/1.5 = 2x; efforts 0.02/0.004 = 5x, 0.01/0.004 = 2.5x."""
    (s,) = M._verdict_bottom_line(_bottom_data(6.0, 0.5, 1.5, code_settle=3.0))
    assert f"The better MNV baseline is {LAB['mnv_code']} (median settling from 30° 3.00 s against 6.00 s" in s
    assert f"attitude-only LQR settles 6× faster and the position-holding LQR 2× faster than {LAB['mnv_code']}" in s
    assert "at 5× and 2.5× its control effort" in s


def test_bottom_line_names_the_perturbation_failures():
    """One perturbation group below 100 % for MNV κ=0 and lqr_att -> '(failures: <their labels>)', sorted
    by key (lqr_att before mnv_k0); no perturbation scenario -> no perturbation clause at all."""
    per = {(k, g): 1.0 for k in LAB for g in ("mass", "inertia")}
    per[("mnv_k0", "mass")] = 0.75
    per[("lqr_att", "inertia")] = 0.5
    (s,) = M._verdict_bottom_line(_bottom_data(6.0, 0.5, 1.5, per))
    assert f"(failures: {LAB['lqr_att']}, {LAB['mnv_k0']})" in s
    assert "every controller recovers" not in s
    (s0,) = M._verdict_bottom_line(_bottom_data(6.0, 0.5, 1.5))
    assert "parameter errors" not in s0 and "failures" not in s0
    assert M._verdict_bottom_line({}) == []


def test_bottom_line_mnv_faster_does_not_claim_lqr_wins():
    """MNV 0.5 s against LQRs 6.0 s and 1.5 s: the LQRs are 12x and 3x *slower*; the sentence must not say
    they win the speed metrics nor print a '0×' speed-up."""
    (s,) = M._verdict_bottom_line(_bottom_data(0.5, 6.0, 1.5))
    assert "LQRs settle faster" not in s and "0× faster" not in s
    assert ("the MNV settles faster: from 30° the attitude-only LQR settles 12× slower and the "
            f"position-holding LQR 3× slower than {LAB['mnv_k1']}") in s
    (s2,) = M._verdict_bottom_line(_bottom_data(1.0, 0.5, 2.0))  # one LQR faster, the other slower
    assert "neither family settles faster from every start" in s2 and "2× faster" in s2 and "2× slower" in s2


# ----------------------------------------------------------------------------- recovery
def _recovery_data(success, settle30, plant="complete"):
    """Rows for the three tilts per controller: ``success[k]`` = (s10, s30, s60), ``settle30[k]`` at 30 deg."""
    rows = []
    for k in success:  # controllers without rows (kappa 4, 9, code gains here) are simply absent
        for tilt, s in zip((10.0, 30.0, 60.0), success[k]):
            rows.append(rec_row(plant, k, tilt, success=s, settle=settle30[k] if tilt == 30.0 else 0.1))
        rows.append({**rec_row(plant, k, "all", success=0.0), "spin": "slow_spin"})  # summary rows: ignored
    return {"recovery": recovery(rows)}


def test_recovery_verdict_lqr_faster():
    """Largest tilt recovered by every draw: MNV κ=0 fails at 10 deg already ('fails already at 10°'),
    MNV κ=1 up to 30, both LQRs up to 60; 30-deg settling 7.0 / 6.0 / 0.5 / 1.5 s -> fastest
    attitude-only LQR (0.50 s), slowest MNV κ=0 (7.00 s), 7.0/0.5 = 14x slower."""
    success = {"mnv_k0": (0.5, 0.5, 0.0), "mnv_k1": (1.0, 1.0, 0.5), "lqr_att": (1.0, 1.0, 1.0),
               "lqr_pos": (1.0, 1.0, 1.0)}
    settle = {"mnv_k0": 7.0, "mnv_k1": 6.0, "lqr_att": 0.5, "lqr_pos": 1.5}
    out = M._verdicts_recovery(_recovery_data(success, settle))
    assert len(out) == 1  # only the complete plant has rows
    s = out[0]
    assert s.startswith("**Recovery, complete plant** (10 s runs): ")
    assert f"{LAB['mnv_k0']} fails already at 10°" in s
    assert f"{LAB['mnv_k1']} recovers every draw up to 30°" in s
    assert f"{LAB['lqr_att']} recovers every draw up to 60°" in s
    assert f"{LAB['lqr_pos']} recovers every draw up to 60°" in s
    assert (f"from 30° the median settling time to 2° is 0.50 s ({LAB['lqr_att']}) against 7.00 s "
            f"({LAB['mnv_k0']}), 14× slower") in s


def test_recovery_verdict_mnv_faster_and_reference_plant():
    """The same sentence with MNV κ=1 fastest (0.40 s) and position LQR slowest (3.20 s, 8x), on the
    reference plant; a never-settled controller (inf) drops the settling clause."""
    ok = (1.0, 1.0, 1.0)
    settle = {"mnv_k0": 0.8, "mnv_k1": 0.4, "lqr_att": 2.0, "lqr_pos": 3.2}
    (s,) = M._verdicts_recovery(_recovery_data({k: ok for k in settle}, settle, plant="reference"))
    assert s.startswith("**Recovery, reference plant**")
    assert (f"is 0.40 s ({LAB['mnv_k1']}) against 3.20 s ({LAB['lqr_pos']}), 8× slower") in s
    settle["lqr_att"] = "inf"
    (s2,) = M._verdicts_recovery(_recovery_data({k: ok for k in settle}, settle))
    assert "median settling time" not in s2


def test_recovery_verdict_up_to_means_every_smaller_tilt():
    """MNV κ=1 recovers every draw at 10 and 60 deg but only half at 30 deg: 'up to 60°' would be false;
    the largest tilt below which every draw recovered is 10 deg."""
    success = {k: (1.0, 1.0, 1.0) for k in LAB}
    success["mnv_k1"] = (1.0, 0.5, 1.0)
    (s,) = M._verdicts_recovery(_recovery_data(success, {k: 1.0 for k in LAB}))
    assert f"{LAB['mnv_k1']} recovers every draw up to 60°" not in s
    assert f"{LAB['mnv_k1']} recovers every draw up to 10°" in s


# ----------------------------------------------------------------------------- fairness (gain sweep)
def _gains(lqr_cheap_settle=4.0):
    """Gain-sweep rows on the complete plant (fastest MNV mnv_k1_P8_K2.8 2.00 s at 0.05 N² s, fastest LQR
    lqr_att_q10_r1 0.50 s at 0.2 N² s), an analysis where every sweep but lqr_att turns, and a verdict."""
    def row(ctrl, fam, settle, effort, kappa=None):
        return {"plant": "complete", "controller": ctrl, "family": fam, "kappa": kappa, "settle": est(settle),
                "effort": est(effort), "success": est(1.0, method="wilson"), "grid": ctrl not in LAB}
    rows = [row("mnv_k1_P1_K0.7", "mnv", 7.5, 0.002, 1), row("mnv_k1_P8_K2.8", "mnv", 2.0, 0.05, 1),
            row("mnv_k1", "mnv", 7.0, 0.002, 1), row("mnv_code", "mnv", 3.0, 0.01, 0),
            row("mnv_k0_P32_K11.2", "mnv", "inf", 0.5, 0),  # never settles: not a candidate
            row("lqr_att_q10_r1", "lqr_att", 0.5, 0.2), row("lqr_att_q1_r100", "lqr_att", lqr_cheap_settle, 0.04)]
    turns = {"mnv_k1": {"fastest": "mnv_k1_P8_K2.8", "settle": 2.0, "edges": [], "turns": True},
             "lqr_att": {"fastest": "lqr_att_q10_r1", "settle": 0.5, "edges": ["Q/R max"], "turns": False}}
    return {"gains": {"config": {"initial_tilt_deg": 60.0}, "rows": rows, "raw": {}, "verdict": "V.",
                      "analysis": {"complete": {"turns": turns, "extended": ["a", "b"], "ratio": {}}}}}


def test_fairness_verdict_names_fastest_gains_turns_and_baselines():
    """issue #12 §2: fastest gains per family, which sweeps turn inside the grid (and where the others sit), the
    extension count, the baselines (tables' and code's gains), then the ratio verdict sentence verbatim."""
    s, v = M._verdicts_fairness(_gains())
    assert "the fastest MNV gain (mnv_k1_P8_K2.8) settles in 2 [2, 2] s with effort 0.05 [0.05, 0.05] N² s" in s
    assert "the fastest LQR (lqr_att_q10_r1) in 0.5 [0.5, 0.5] s" in s
    assert "the fronts of mnv_k1 turn inside the grid; lqr_att (fastest lqr_att_q10_r1 on the Q/R max edge) do not" in s
    assert "(grid extended by 2 gains)" in s
    assert f"Baselines: {LAB['mnv_k1']} 7 [7, 7] s at 0.002 [0.002, 0.002] N² s, {LAB['mnv_code']} 3 [3, 3] s" in s
    assert v == "**Verdict (settling-time ratio along the effort axis).** V."


def test_fairness_without_analysis_gives_nothing():
    data = _gains()
    del data["gains"]["analysis"]
    del data["gains"]["verdict"]
    assert M._verdicts_fairness(data) == []


# ----------------------------------------------------------------------------- disturbance, noise, saturation
def test_disturbance_verdict_reports_the_90_percent_rejection_times():
    rows = [{"plant": "complete", "controller": "mnv_k0", "t_90": est(3.417, 2.63, 4.124),
             "peak_tilt": est(2.54, 2.03, 3.58), "completed": est(1.0, method="wilson")},
            {"plant": "complete", "controller": "lqr_pos", "t_90": est(0.25, 0.2, 0.3),
             "peak_tilt": est(1.5, 1.0, 2.0), "completed": est(1.0, method="wilson")}]
    (s,) = M._verdicts_disturbance({"disturbance": {"config": {}, "rows": rows, "raw": {}}})
    assert s.startswith("**Disturbances, complete plant** (median time to reject 90 % of an impulse's tilt): ")
    assert f"{LAB['mnv_k0']} 3.42 [2.63, 4.12] s (peak 2.54 [2.03, 3.58]°)" in s
    assert f"{LAB['lqr_pos']} 0.25 [0.2, 0.3] s (peak 1.5 [1, 2]°)" in s


def _noise(rows):
    return {"noise": {"config": {}, "rows": rows, "raw": {}}}


def _noise_row(ctrl, scale, rms, sat_steps=0, **extra):
    return {"plant": "complete", "controller": ctrl, "noise_scale": scale, "tilt_rms": est(rms, method="t"),
            "sat_steps": sat_steps, "control_steps": 1000,
            "sat_observed": est(sat_steps / 1000, 0.0, 0.01, 1000, "wilson"), **extra}


def test_noise_verdict_names_best_and_worst():
    """At SPEC §5 noise (scale 1): lowest tilt RMS 0.2 (position LQR), highest 0.9 (MNV κ=1); saturated
    periods 3 + 4 = 7 (scale-3 rows are not counted)."""
    rows = [_noise_row("mnv_k1", 1.0, 0.9, 3), _noise_row("lqr_pos", 1.0, 0.2, 4), _noise_row("lqr_att", 1.0, 0.5),
            _noise_row("mnv_k1", 3.0, 0.05, 500)]
    (s,) = M._verdicts_noise(_noise(rows))
    assert f"tilt RMS from 0.2 [0.2, 0.2]° ({LAB['lqr_pos']}) to 0.9 [0.9, 0.9]° ({LAB['mnv_k1']})" in s
    assert "; 7 saturated control periods in all." in s


def test_saturation_verdict_only_for_predicted_rows_at_three_times_the_noise():
    rows = [_noise_row("lqr_pos", 1.0, 0.2, 0, sat_predicted=1e-9, log10_sat_predicted=-9.0),
            _noise_row("lqr_pos", 3.0, 0.6, 12, sat_predicted=0.00123, log10_sat_predicted=math.log10(0.00123)),
            _noise_row("mnv_k1", 3.0, 0.6, 40)]
    (s,) = M._verdicts_saturation(_noise(rows))
    assert s.startswith(f"**Saturation, complete ×3 noise** ({LAB['lqr_pos']} + Kalman): observed 0.012 [0, 0.01]")
    assert "predicted per-step probability 0.00123 (10^-2.91)" in s  # log10(0.00123) = -2.910


# ----------------------------------------------------------------------------- spin error, perturbation
def test_spin_error_verdict():
    """Grid step = psi_deg[1] - psi_deg[0] = 30; 'diverges from |ψ| = 90°', and '—' when none diverged."""
    rows = [{"plant": "complete", "controller": "mnv_k0", "test": "constant ψ", "smallest_diverging_abs_psi": 90.0},
            {"plant": "complete", "controller": "lqr_att", "test": "constant ψ", "smallest_diverging_abs_psi": None},
            {"plant": "complete", "controller": "mnv_k0", "test": "drift 25°/s", "smallest_diverging_abs_psi": 0.0}]
    data = {"spin_error": {"config": {"psi_deg": [-180.0, -150.0, -120.0]}, "rows": rows, "raw": {}}}
    (s,) = M._verdicts_spin_error(data)
    assert s == (f"**Spin-angle error, complete plant** (45° start, grid step 30°): {LAB['mnv_k0']}: diverges from "
                 f"|ψ| = 90°; {LAB['lqr_att']}: diverges from |ψ| = —°.")


def _per(success_by_group, plant="complete", ctrl="mnv_k1", nominal=None):
    return [{"plant": plant, "controller": ctrl, "group": g, "success": est(s, lo, 1.0, 12, "wilson"),
             "success_nominal": est((nominal or {}).get(g, s), lo, 1.0, 12, "wilson"), "no_hover": 0,
             "settle": est(5.0)} for g, (s, lo) in success_by_group.items()]


def test_perturbation_verdict_all_recovered_and_some_failed():
    """All groups 100 % by the spin-axis rule: 'recovers every perturbed vehicle in every group (Wilson lower bound
    0.76; ...)' with the smallest lower bound (0.757 -> 0.76); the old nominal-axis score beside it (issue #12
    §1: 0.25 in the inertia group); on the monospinner 75 %: 'lowest success 0.75 [0.47, 1.00] (mass; ...)'."""
    rows = _per({"inertia": (1.0, 0.80), "mass": (1.0, 0.757)}, nominal={"inertia": 0.25})
    rows += _per({"inertia": (1.0, 0.8), "mass": (0.75, 0.468), "drag": (0.9, 0.6)}, plant="monospinner", ctrl="lqr_pos")
    out = M._verdicts_perturbation({"perturbation": {"config": {}, "rows": rows, "raw": {}}})
    assert len(out) == 2
    assert out[0] == (f"**±20 % parameters, complete** (spin-axis rule): {LAB['mnv_k1']} recovers every perturbed "
                      "vehicle in every group (Wilson lower bound 0.76; nominal-axis score: lowest 0.25 [0.80, 1.00] "
                      "(inertia)).")
    assert out[1] == (f"**±20 % parameters, monospinner** (spin-axis rule): {LAB['lqr_pos']} lowest success 0.75 "
                      "[0.47, 1.00] (mass; nominal-axis score: lowest 0.75 [0.47, 1.00] (mass)).")


# ----------------------------------------------------------------------------- monospinner, gyro, whole list
def test_monospinner_verdict_lists_success_per_tilt():
    rows = [rec_row("monospinner", "lqr_pos", 10.0, success=1.0), rec_row("monospinner", "lqr_pos", 60.0, success=0.25),
            {**rec_row("monospinner", "lqr_pos", "all", success=0.5), "spin": "fast_spin"}]
    (s,) = M._verdict_monospinner({"recovery": recovery(rows)})
    assert s == ("**Monospinner LQR recovery** (tilt of the C frame, ±30 % rates): 10° 1.00 [1.00, 1.00], "
                 "60° 0.25 [0.25, 0.25] success.")


def test_gyro_verdict_compares_the_two_plants():
    """Complete -> reference: 30-deg settling 1.00 -> 1.50 s, impulse peak 2.5 -> 7.1 deg, t90 0.3 -> 0.9 s;
    nutation pairs from meta (-2.13 +- 42.2i and 14.9i)."""
    rec = recovery([rec_row("complete", "lqr_att", 30.0, settle=1.0), rec_row("reference", "lqr_att", 30.0, settle=1.5)])
    dist = {"config": {}, "raw": {}, "rows": [
        {"plant": "complete", "controller": "lqr_att", "peak_tilt": est(2.5), "t_90": est(0.3)},
        {"plant": "reference", "controller": "lqr_att", "peak_tilt": est(7.1), "t_90": est(0.9)}]}
    data = {"recovery": rec, "disturbance": dist,
            "meta": {"nutation": {"complete": [-2.1296, 42.2426], "reference": [-2.1296, 14.8663]}}}
    (s,) = M._verdict_gyro(data)
    assert f"{LAB['lqr_att']} 1.00 → 1.50 s" in s
    assert f"{LAB['lqr_att']} impulse peak 2.5° → 7.1° and t₉₀ 0.3 → 0.9 s" in s
    assert "moves from -2.13 + 42.2i (complete) to -2.13 + 14.9i 1/s" in s


def test_verdicts_concatenates_the_groups_in_order():
    """verdicts = bottom line, recovery, fairness, disturbance, ... (the _VERDICT_GROUPS order); empty data
    (no scenario ran) -> no statement."""
    assert M.verdicts({}) == []
    data = {**_bottom_data(6.0, 0.5, 1.5), **_gains()}
    out = M.verdicts(data)
    assert out[0].startswith("**Bottom line.**")
    assert out[1].startswith("**Recovery, complete plant**")
    assert out[2].startswith("**Recovery, reference plant**")
    assert out[3].startswith("**Fairness, complete plant**")
    assert out[-1].startswith("**Rotor gyro term**")
