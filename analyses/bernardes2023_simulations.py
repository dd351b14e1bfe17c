#!/usr/bin/env python
"""Bernardes2023 Sec. 7 and BernardesThesis Ch. 9 simulations 1-4 with the MNV controller.

Sim 1: orientation tracking of the Table 3 waypoints (Bernardes2023 Fig. 8/10); Sim 2: random
and impulsive disturbance torques (Fig. 9, "90 % rejected within about 500 ms"); Sim 3: constant
spin-angle errors psi from a 90° tilt (thesis Figs. 9.6-9.11, (9.30)); Sim 4: a spin error drifting
at 25°/s from theta = (0°, 150°) and the spin-drift observer (9.36) (thesis Figs. 9.13-9.14); the spiral
(9.31) as a prediction of the Sim 3 paths (Fig. 9.12) and the Euler–Poincaré cross-check of (44)-(46).
Each scenario runs on the complete plant (rotor gyro "full", RK4 at 1 ms, controller at 1 kHz) and
on the reference-code plant (SPEC §7).  Writes ``OUT/report.md``, ``OUT/data.json`` and figures::

    python analyses/bernardes2023_simulations.py --out reports/bernardes2023_simulations [--quick|--full]

Everything numeric comes from the library (:func:`spinlin.sim.simulation.simulate`,
:class:`spinlin.sim.controllers.MNVController`, :mod:`spinlin.model.attitude`); this script defines the
scenarios (the per-member spin error and controller stacking come from :mod:`spinlin.sim.controllers.wrappers`)
and renders.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

import spinlin
from spinlin.model.attitude import angle_between, body_axis, goal_axis, goal_mnv, spin_drift_estimate
from spinlin.studies.benchmark import Plant, settling_time
from spinlin.studies.bernardes_checks import FIG912_PSI_DEG, ep_crosscheck, sim3_prediction, spiral_sweep_metrics
from spinlin.model.catalogue import bernardes2023
from spinlin.sim.controllers import MNVController
from spinlin.sim.controllers.wrappers import SpinErrorController, StackedController
from spinlin.analysis.hover import solve_hover
from spinlin.report.plotting import plot_time_panels, plot_top_views
from spinlin.data.published import BERNARDES2023_SIM2, BERNARDES2023_TABLE3
from spinlin.report import ReportWriter, parse_study_args, run_study, study_parser
from spinlin.report.plotting_bernardes import section_ep_crosscheck, section_spiral_prediction
from spinlin.studies.scenarios import SIM2_IMPULSE_DURATION
from spinlin.model.rotations import quat_from_axis_angle
from spinlin.sim.simulation import Disturbances, ExitStatus, simulate
from spinlin.model.state import MOTOR, N_STATES, QUATERNION, RATES
from spinlin.model.vehicle import GRAVITY

PROG = "bernardes2023_simulations"
DEFAULT_OUT = "reports/bernardes2023_simulations"
DEFAULT_SEED = 2023

#: Run lengths per mode.  "quick" is what ``make report`` runs (< 90 s); "full" the paper-length
#: runs; "smoke" the test-suite size (numbers not meaningful).
SIZES = {
    "smoke": {"sim1_segment": 0.25, "sim1_exact_reference": False, "sim2_duration": 1.2, "sim2_impulses": 1,
              "sim3_duration": 0.6, "sim3_step_deg": 45, "sim4_duration": 0.6},
    "quick": {"sim1_segment": 2.0, "sim1_exact_reference": False, "sim2_duration": 7.0, "sim2_impulses": 3,
              "sim3_duration": 6.0, "sim3_step_deg": 5, "sim4_duration": 10.0},
    "full": {"sim1_segment": 3.0, "sim1_exact_reference": True, "sim2_duration": 13.0, "sim2_impulses": 6,
             "sim3_duration": 20.0, "sim3_step_deg": 5, "sim4_duration": 15.0},
}

#: Bernardes2023 Table 3 (= thesis Table 9.3): goal (theta_1, theta_2) [deg] in sequence.
TABLE3 = list(BERNARDES2023_TABLE3)
#: Bernardes2023 Table 2 (controller parameters as printed).
TABLE2 = {"kappa": 1, "P": 1.0, "K_p": 0.7, "K_d": 0.0, "K_i": 0.0, "Omega": 945.0}
#: Sim 2 disturbances (Bernardes2023 Sec. 7.3).
SIM2_TORQUE_MAX = BERNARDES2023_SIM2["torque_max"]  # N m, uniform per body axis, every plant step
SIM2_IMPULSE_MAX = BERNARDES2023_SIM2["impulse_max"]  # N m, about a random axis in the body xy-plane (roll/pitch)
#: Sim 3 / Sim 4 (BernardesThesis Sec. 9.7).
SIM3_SHOWN = {"ψ = 0° … 75° (thesis Fig. 9.6)": [0, 15, 30, 45, 60, 75], "ψ = 85° (Fig. 9.7)": [85],
              "ψ ≥ 95° (Fig. 9.8)": [95, 120, 150, 180]}
SIM4_DRIFT_DEG_S = 25.0
R_MIN = 1e-5  # thesis Fig. 9.14: below this r the estimate (9.36) is undefined
SETTLE_DEG = 5.0
#: Euler–Poincaré cross-check: seed; random states and trajectory length [s] per mode.
EP_SEED, EP_SIZES = 44, {"smoke": (20, 0.1), "quick": (200, 1.0), "full": (200, 1.0)}

CIRCLES = ((1.0, "k", "θ₂ = π"), (math.sin(math.pi / 4), "0.55", "θ₂ = π/2"))


# --------------------------------------------------------------------------- plants and controllers
#: The three plants (:class:`spinlin.studies.benchmark.Plant`; defaults: RK4 at 1 ms, controller at 1 kHz,
#: no gravity mirror, no direction delay).
COMPLETE = Plant("complete", "complete plant (gyro full, RK4 1 ms, 1 kHz)", gyro="full")
REF_GYRO = Plant("ref_gyro", "reference-code gyro (RK4 1 ms, 1 kHz)", gyro="reference-code")
REF_EXACT = Plant("ref_exact", "reference code exact (SPEC §7: Euler 0.1 ms, 10 kHz, mirror, delay)",
                  gyro="reference-code", dt=1e-4, integrator="euler-body", gravity_mirror=True, direction_delay=1,
                  ctrl_period=1e-4)
#: Plant fields recorded in data.json.
PLANT_FIELDS = ("label", "gyro", "dt", "integrator", "gravity_mirror", "direction_delay", "ctrl_period")


def controller_variants(v, h_P: float = 0.083) -> dict:
    """MNV parameterisations compared in Sim 1 (keyword arguments of :class:`MNVController`).

    ``K_p`` of the thesis form is ``tau_c/h_P`` per rad/s (8.32), so the code's torque gain 0.5 is
    ``0.5/h_P`` there.  The code's P is ``m g I`` (SPEC §7 item 4).
    """
    mg = v.mass * GRAVITY
    return {
        "code": {"label": "as coded (κ=0, P=mg, τ-gain 0.5)", "kw": {"reference_code": True}},
        "thesis_k0_code_gains": {"label": "thesis form κ=0, P=mg, K_p=0.5/h_P",
                                 "kw": {"kappa": 0, "P": mg, "K_p": 0.5 / h_P}},
        "thesis_k1_code_gains": {"label": "thesis form κ=1, P=mg, K_p=0.5/h_P",
                                 "kw": {"kappa": 1, "P": mg, "K_p": 0.5 / h_P}},
        "table2_k1": {"label": "Table 2 literal (κ=1, P=I, K_p=0.7, Ω=945)",
                      "kw": {"kappa": 1, "P": TABLE2["P"], "K_p": TABLE2["K_p"], "Omega": TABLE2["Omega"]}},
        "table2_k0": {"label": "Table 2 with κ=0 (code 'order=1')",
                      "kw": {"kappa": 0, "P": TABLE2["P"], "K_p": TABLE2["K_p"], "Omega": TABLE2["Omega"]}},
    }


def _state(q, omega, v) -> np.ndarray:
    """E-frame state at the origin, at rest, with attitude ``q``, body rates ``omega`` [rad/s] and hover thrust."""
    x = np.zeros(N_STATES)
    x[QUATERNION], x[RATES], x[MOTOR] = q, omega, v.mass * GRAVITY
    return x


def _run(plant: Plant, make_ctrl, x0, duration, **kw):
    """``simulate`` on ``plant``; ``make_ctrl(vehicle, period)`` builds the controller."""
    v = plant.vehicle()
    ctrl = make_ctrl(v, plant.ctrl_period)
    t0 = time.perf_counter()
    opts = plant.sim_options(record_every=max(1, int(round(1e-3 / plant.dt))))  # records every 1 ms
    res = simulate(v, ctrl, x0, duration, actuator=plant.actuator(), options=opts, **kw)
    return res, time.perf_counter() - t0


# --------------------------------------------------------------------------- derived signals
def body_axis_E(x) -> np.ndarray:
    """Body z-axis in E of the states ``x`` (..., 14)."""
    return body_axis(x[..., QUATERNION])


def angle_deg(a, b) -> np.ndarray:
    """Angle between unit vectors [deg] (broadcast)."""
    return np.degrees(angle_between(a, b))


def goal_axis_deg(theta1_deg: float, theta2_deg: float) -> np.ndarray:
    """Goal body axis n_E of (93) for angles in degrees."""
    return goal_axis(math.radians(theta1_deg), math.radians(theta2_deg))


def settle_time(t, err, t_start, t_stop, tol) -> float:
    """:func:`spinlin.studies.benchmark.settling_time` of one signal over ``[t_start, t_stop)`` [s]."""
    return float(settling_time(t, np.asarray(err, dtype=float)[None], tol, t_start, t_stop)[0])


def _fmt_s(seconds: float) -> str:
    """A time [s] for a table cell; '—' when not reached (NaN)."""
    return "—" if not math.isfinite(seconds) else f"{seconds:.3f}"


# --------------------------------------------------------------------------- Sim 1
def sim1(sizes: dict) -> dict:
    seg = sizes["sim1_segment"]
    dur = seg * len(TABLE3)
    goals = [goal_mnv(math.radians(a), math.radians(b)) for a, b in TABLE3]

    def m_bar(t):
        return goals[min(int(t / seg + 1e-9), len(goals) - 1)]

    v0 = bernardes2023()
    x0 = _state(np.array([1.0, 0, 0, 0]), np.zeros(3), v0)  # upright, at rest (Bernardes2023 Sec. 7.2)
    variants = controller_variants(v0)
    out = {"segment": seg, "duration": dur, "waypoints_deg": TABLE3, "runs": {}, "runtime": {}}

    def make_stack(v, period):
        return StackedController([(MNVController(v, period=period, m_bar=m_bar, **spec["kw"]), 1)
                                  for spec in variants.values()])

    res_c, rt = _run(COMPLETE, make_stack, np.tile(x0, (len(variants), 1)), dur)
    out["runtime"]["complete"] = rt
    for i, key in enumerate(variants):
        out["runs"][f"complete/{key}"] = _pack(res_c, i)
    plants = [REF_GYRO] + ([REF_EXACT] if sizes["sim1_exact_reference"] else [])
    for plant in plants:
        res, rt = _run(plant, lambda v, p: MNVController(v, period=p, m_bar=m_bar, reference_code=True), x0, dur)
        out["runtime"][plant.key] = rt
        out["runs"][f"{plant.key}/code"] = _pack(res, 0)
    out["variants"] = {k: s["label"] for k, s in variants.items()}
    return out


def _pack(res, i) -> dict:
    """Arrays of member ``i`` used by the report (1 ms records)."""
    x = res.x[i]
    return {"t": res.t, "x": x, "m": res.m()[i], "zyz": res.zyz()[i], "applied": res.applied[i],
            "status": ExitStatus(int(res.status[i])).name.lower(), "t_end": float(res.t_end[i]),
            "saturation_frequency": float(res.saturation_frequency[i])}


def sim1_metrics(run: dict, seg: float) -> list[dict]:
    t = run["t"]
    n_E = body_axis_E(run["x"])
    rows = []
    for k, (a, b) in enumerate(TABLE3):
        err = angle_deg(n_E, goal_axis_deg(a, b))
        t0, t1 = k * seg, (k + 1) * seg
        sel = (t >= t0 - 1e-12) & (t < t1 - 1e-12)
        app = run["applied"][sel]
        j_end = np.where(sel)[0][-1]
        rows.append({"goal_deg": [a, b], "t_start": t0, "settle_5deg": settle_time(t, err, t0, t1, SETTLE_DEG),
                     "error_end_deg": float(err[j_end]), "theta2_end_deg": float(np.degrees(run["zyz"][j_end, 1])),
                     "alpha_max_deg": float(np.degrees(np.nanmax(app[:, 0]))),
                     "rotor_min": float(np.nanmin(app[:, 2])), "rotor_max": float(np.nanmax(app[:, 2])),
                     "omega_z_end": float(run["x"][j_end, RATES][2])})
    return rows


# --------------------------------------------------------------------------- Sim 2
def sim2_impulses(rng: np.random.Generator, n: int, t_first: float = 1.5, spacing: float = 2.0):
    """``n`` torque pulses: one per ``spacing`` s, random time in the first half of each slot, random
    direction in the body xy-plane (roll/pitch, Bernardes2023 Sec. 7.3), magnitude U(0.25, 1) x 26 N m."""
    out = []
    for k in range(n):
        t0 = round(t_first + k * spacing + rng.uniform(0.0, 0.5 * spacing - 0.5), 3)
        ang = rng.uniform(-math.pi, math.pi)
        mag = SIM2_IMPULSE_MAX * rng.uniform(0.25, 1.0)
        out.append((t0, (mag * math.cos(ang), mag * math.sin(ang), 0.0), SIM2_IMPULSE_DURATION))
    return out


def sim2(sizes: dict, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    n_imp = sizes["sim2_impulses"]
    imps = sim2_impulses(rng, n_imp)
    if sizes["sim2_duration"] < 2.0:  # smoke size: one pulse early enough to see the response
        imps = [(0.3, imps[0][1], imps[0][2])]
    dist = Disturbances(torque_max=SIM2_TORQUE_MAX, impulses=tuple(imps))
    v0 = bernardes2023()
    x0 = _state(np.array([1.0, 0, 0, 0]), np.zeros(3), v0)  # at rest (Sec. 7.3)
    dur = sizes["sim2_duration"]
    mg = v0.mass * GRAVITY
    out = {"duration": dur, "impulses": [{"t": a, "torque_B": list(b), "duration": c, "magnitude": float(np.hypot(*b[:2]))}
                                         for a, b, c in imps],
           "torque_max": SIM2_TORQUE_MAX, "seed": seed, "runs": {}, "runtime": {}}

    def stack(v, p):
        return StackedController([(MNVController(v, period=p, reference_code=True), 1),
                                  (MNVController(v, period=p, kappa=1, P=mg, K_p=0.5 / 0.083), 1)])

    res, rt = _run(COMPLETE, stack, np.tile(x0, (2, 1)), dur, disturbances=dist, rng=np.random.default_rng(seed + 1))
    out["runtime"]["complete"] = rt
    out["runs"]["complete/code"] = _pack(res, 0)
    out["runs"]["complete/thesis_k1_code_gains"] = _pack(res, 1)
    res, rt = _run(REF_GYRO, lambda v, p: MNVController(v, period=p, reference_code=True), x0, dur, disturbances=dist,
                   rng=np.random.default_rng(seed + 1))
    out["runtime"]["ref_gyro"] = rt
    out["runs"]["ref_gyro/code"] = _pack(res, 0)
    return out


def _rejection(t, y, t0, t_stop) -> dict:
    """Peak of ``y`` above its pre-pulse median after ``t0`` and the time until 90 % of it is gone."""
    pre = (t >= t0 - 0.3) & (t < t0)
    post = (t >= t0) & (t < t_stop)
    if not pre.any() or post.sum() < 3:
        return {"baseline": float("nan"), "peak": float("nan"), "t_peak": float("nan"), "t_90": float("nan")}
    base = float(np.median(y[pre]))
    tp, yp = t[post], y[post] - base
    j = int(np.argmax(yp))
    peak = float(yp[j])
    below = np.where(yp[j:] <= 0.1 * peak)[0]
    return {"baseline": base, "peak": peak, "t_peak": float(tp[j] - t0),
            "t_90": float(tp[j + below[0]] - t0) if below.size else float("nan")}


def rejection_metrics(run: dict, impulses: list[dict], window: float = 1.5) -> list[dict]:
    """Per pulse: excursion of the tilt [deg] and of the transverse rate |ω_xy| [rad/s] above their pre-pulse
    medians, and the times (from the pulse) until 90 % of each excursion is rejected."""
    t = run["t"]
    tilt = np.degrees(np.arccos(np.clip(body_axis_E(run["x"])[:, 2], -1.0, 1.0)))
    w = run["x"][:, RATES]
    wxy = np.hypot(w[:, 0], w[:, 1])
    rows = []
    for k, imp in enumerate(impulses):
        t0 = imp["t"]
        t_next = impulses[k + 1]["t"] if k + 1 < len(impulses) else t[-1] + 1e-9
        t_stop = min(t0 + window, t_next)
        rows.append({"t": t0, "magnitude": imp["magnitude"], "tilt": _rejection(t, tilt, t0, t_stop),
                     "rate": _rejection(t, wxy, t0, t_stop)})
    return rows


# --------------------------------------------------------------------------- Sim 3 / Sim 4
def sim3(sizes: dict) -> dict:
    step = sizes["sim3_step_deg"]
    psis = np.arange(-180, 180 + 1e-9, step, dtype=float)
    shown = sorted({p for ps in SIM3_SHOWN.values() for p in ps})
    psis = np.unique(np.concatenate([psis, shown, [FIG912_PSI_DEG]]))
    v0 = bernardes2023()
    omega_h = v0.hover_rotor_speed
    omega0 = np.array([0.0, 0.0, 0.3 * 0.02 * omega_h])  # reference code's initial rate (SPEC §7 item 5)
    x0 = _state(quat_from_axis_angle([0, 1, 0], math.radians(90.0)), omega0, v0)
    dur = sizes["sim3_duration"]
    out = {"psi_deg": psis, "duration": dur, "initial_tilt_deg": 90.0, "omega0": omega0, "runs": {}, "runtime": {}}
    for plant in (COMPLETE, REF_GYRO):
        res, rt = _run(plant, lambda v, p: SpinErrorController(MNVController(v, period=p, reference_code=True),
                                                                np.radians(psis)),
                       np.tile(x0, (len(psis), 1)), dur)
        out["runtime"][plant.key] = rt
        out["runs"][plant.key] = {"t": res.t, "m": res.m(), "tilt": np.degrees(res.tilt()),
                                  "status": [ExitStatus(int(s)).name.lower() for s in res.status]}
    return out


def sim3_metrics(out: dict) -> dict:
    """Per plant: :func:`spinlin.studies.bernardes_checks.spiral_sweep_metrics` of the Sim 3 batch."""
    return {key: spiral_sweep_metrics(run["t"], run["m"], run["tilt"], out["psi_deg"], run["status"], SETTLE_DEG)
            for key, run in out["runs"].items()}


def sim4(sizes: dict) -> dict:
    v0 = bernardes2023()
    omega_h = v0.hover_rotor_speed
    omega0 = np.array([0.0, 0.0, 0.3 * 0.02 * omega_h])
    x0 = _state(quat_from_axis_angle([0, 1, 0], math.radians(150.0)), omega0, v0)  # theta = (0°, 150°)
    dur = sizes["sim4_duration"]
    drift = math.radians(SIM4_DRIFT_DEG_S)
    out = {"duration": dur, "drift_deg_s": SIM4_DRIFT_DEG_S, "initial_theta_deg": [0.0, 150.0], "runs": {}, "runtime": {}}
    for plant in (COMPLETE, REF_GYRO):
        res, rt = _run(plant, lambda v, p: SpinErrorController(MNVController(v, period=p, reference_code=True),
                                                                [0.0], drift), x0, dur)
        out["runtime"][plant.key] = rt
        t = res.t
        m = res.m()[0]
        est = spin_drift_estimate(t, m, np.array([0.0, 0.0, 1.0]), r_min=R_MIN)
        psi_true = np.angle(np.exp(1j * drift * t))
        out["runs"][plant.key] = {"t": t, "m": m, "tilt": np.degrees(res.tilt()[0]), "psi_hat": est,
                                  "psi_true": psi_true, "r": np.hypot(m[:, 0], m[:, 1]),
                                  "status": ExitStatus(int(res.status[0])).name.lower()}
    return out


def sim4_metrics(run: dict) -> dict:
    t, est, true, r = run["t"], run["psi_hat"], run["psi_true"], run["r"]
    err = np.degrees(np.angle(np.exp(1j * (est - true))))
    safe = (np.abs(true) < math.pi / 2) & np.isfinite(est) & (r > 1e-3)
    unsafe = (np.abs(true) >= math.pi / 2) & np.isfinite(est) & (r > 1e-3)
    tilt = run["tilt"]
    lost = np.where((tilt > 90.0) & (t > 1.0))[0]
    conv = np.where(tilt < SETTLE_DEG)[0]
    return {
        "median_abs_error_safe_deg": float(np.median(np.abs(err[safe]))) if safe.any() else float("nan"),
        "p90_abs_error_safe_deg": float(np.percentile(np.abs(err[safe]), 90)) if safe.any() else float("nan"),
        "median_abs_error_unsafe_deg": float(np.median(np.abs(err[unsafe]))) if unsafe.any() else float("nan"),
        "p90_abs_error_safe_after_1s_deg": float(np.percentile(np.abs(err[safe & (t > 1.0)]), 90))
        if (safe & (t > 1.0)).any() else float("nan"),
        "fraction_undefined": float(np.mean(~np.isfinite(est))),
        "min_tilt_deg": float(np.nanmin(tilt)),
        "t_min_tilt": float(t[int(np.nanargmin(tilt))]),
        "psi_at_min_tilt_deg": float(SIM4_DRIFT_DEG_S * t[int(np.nanargmin(tilt))]),
        "first_below_5deg": float(t[conv[0]]) if conv.size else float("nan"),
        "lost_after": float(t[lost[0]]) if lost.size else float("nan"),
        "psi_when_lost_deg": float(SIM4_DRIFT_DEG_S * t[lost[0]]) if lost.size else float("nan"),
    }


# --------------------------------------------------------------------------- figures
def inclination_angles(x) -> np.ndarray:
    """(theta_1, theta_2, theta_s) [deg] in the sense of Bernardes2023 (93) and (91).

    theta_1 = atan2(n_y, n_x) is the direction in which the body axis n_E is inclined (NaN where the
    tilt is below 2°, where it is undefined), theta_2 the tilt, theta_s = 2 atan2(q_z, q_r) the spin.
    (``SimResult.zyz()[..., 0]`` is the same direction, defined everywhere; (89) as printed gives the
    body-side rotation instead, see the report's notes.)
    """
    n = body_axis_E(x)
    th2 = np.degrees(np.arccos(np.clip(n[..., 2], -1.0, 1.0)))
    th1 = np.where(th2 > 2.0, np.degrees(np.arctan2(n[..., 1], n[..., 0])), np.nan)
    q = x[..., QUATERNION]
    ths = np.degrees(np.angle(np.exp(2j * np.arctan2(q[..., 3], q[..., 0]))))
    return np.stack([th1, th2, ths], axis=-1)


def _fig8_panels(run: dict, title: str, legend: bool = True, small: bool = False) -> list[dict]:
    """Panels a)-d) of Bernardes2023 Figs. 8/9; ``small``: m_x, m_y only, autoscaled (m_z ~ 1 in Sim 2)."""
    m, x, app = run["m"], run["x"], run["applied"]
    ang = inclination_angles(x)
    w = x[:, RATES]
    mser = {"m_x": m[:, 0], "m_y": m[:, 1]} if small else {"m_x": m[:, 0], "m_y": m[:, 1], "m_z": m[:, 2]}
    return [
        {"series": mser, "ylabel": "m  [-]", "title": f"{title}\na) m(t)" + (" (m_z ≈ 1 not shown)" if small else ""),
         "ylim": None if small else (-1.05, 1.05), "legend": legend},
        {"series": {"θ₁ precession (93)": ang[:, 0], "θ₂ nutation": ang[:, 1], "θ_s spin (91)": ang[:, 2]},
         "ylabel": "angle  [deg]", "title": "b) precession, nutation, spin", "wrap": 360.0, "ylim": (-185, 185),
         "styles": {"θ_s spin (91)": {"lw": 0.5, "alpha": 0.6}, "θ₁ precession (93)": {"lw": 1.6}}, "legend": legend,
         "legend_loc": "lower left"},
        {"series": {"ω_x": w[:, 0], "ω_y": w[:, 1], "ω_z": w[:, 2]}, "ylabel": "ω^B  [rad/s]",
         "title": "c) body rates", "legend": legend},
        {"series": {"α": np.degrees(app[:, 0])}, "ylabel": "α  [deg]", "title": "d) swashplate inclination α",
         "hlines": [(30.0, "α_max")], "legend": legend, "ylim": (-1, 33)},
        {"series": {"γ̇": app[:, 2]}, "ylabel": "γ̇  [rad/s]", "title": "d) rotor speed γ̇", "legend": legend,
         "hlines": [(0.8 * 884.0, "0.8 Ω_h"), (1.2 * 884.0, "1.2 Ω_h")]},
    ]


def _interleave(left: list, right: list) -> list:
    out = []
    for a, b in zip(left, right):
        out += [a, b]
    return out


def _figs_sim1(rw: ReportWriter, s1: dict, figs: dict) -> None:
    """Sim 1: Fig. 8 analogue, top view, tracking error per MNV reading and plant, motor phase (Fig. 7)."""
    seg = s1["segment"]
    vl = [seg * k for k in range(1, len(TABLE3))]
    ref_key = "ref_exact/code" if "ref_exact/code" in s1["runs"] else "ref_gyro/code"
    ref_label = REF_EXACT.label if ref_key.startswith("ref_exact") else REF_GYRO.label
    c = s1["runs"]["complete/code"]
    r = s1["runs"][ref_key]
    panels = _interleave(_fig8_panels(c, COMPLETE.label), _fig8_panels(r, ref_label))
    figs["sim1"] = plot_time_panels(c["t"], panels, rw.figure_path("sim1_fig8.png"), ncols=2, vlines=vl,
                                    title="Sim 1: Table 3 waypoints, MNV as coded (cf. Bernardes2023 Fig. 8)",
                                    panel_size=(6.6, 2.4))
    top = {}
    for key, lab in (("complete/code", "complete plant"), (ref_key, "reference-code plant")):
        run = s1["runs"][key]
        top[lab] = {"m (0–%g s)" % s1["duration"]: (run["t"], run["m"][:, :2])}
    figs["sim1_top"] = plot_top_views(top, rw.figure_path("sim1_top_view.png"), circles=CIRCLES,
                                      goal=None, title="Sim 1: top view of m (cf. Bernardes2023 Fig. 10, thesis Fig. 9.3)")
    err_series, err_ref = _sim1_tracking_errors(s1)
    code_lab = s1["variants"]["code"]
    figs["sim1_variants"] = plot_time_panels(
        c["t"], [{"series": err_series, "ylabel": "∠(n_E, n̄_E)  [deg]", "title": "complete plant: MNV parameterisations",
                  "ylim": (-2, 182), "styles": {code_lab: {"color": "k", "lw": 2.2}}},
                 {"series": err_ref, "ylabel": "∠(n_E, n̄_E)  [deg]", "title": "MNV as coded: plants", "ylim": (-2, 182),
                  "styles": {"complete plant, as coded": {"color": "k", "lw": 2.2}}}],
        rw.figure_path("sim1_variants.png"), vlines=vl, panel_size=(9.0, 3.0),
        title="Sim 1: body-axis tracking error (dotted: goal changes)")
    # Fig. 7: motor phase beta and spin theta_s
    t = c["t"]
    sel = (t >= min(2.0, t[-1] * 0.2)) & (t <= min(6.0, t[-1]))
    figs["sim1_phase"] = plot_time_panels(
        t[sel], [{"series": {"β (motor phase)": np.degrees(c["applied"][sel, 1])}, "ylabel": "β  [deg]", "wrap": 360.0,
                  "title": "a) motor phase β"},
                 {"series": {"θ_s (spin)": inclination_angles(c["x"][sel])[:, 2]}, "ylabel": "θ_s  [deg]", "wrap": 360.0,
                  "title": "b) spin θ_s"}],
        rw.figure_path("sim1_phase.png"), vlines=[x for x in vl if t[sel][0] <= x <= t[sel][-1]], panel_size=(8.0, 2.3),
        title="Sim 1, complete plant: β turns opposite to the spin (cf. Bernardes2023 Fig. 7)")


def _sim1_tracking_errors(s1: dict) -> tuple[dict, dict]:
    """Body-axis tracking error [deg] per MNV reading (complete plant) and per plant (MNV as coded)."""
    seg = s1["segment"]
    # controller variants on the complete plant: tracking error of the body axis
    err_series = {}
    for key, lab in s1["variants"].items():
        run = s1["runs"][f"complete/{key}"]
        n_E = body_axis_E(run["x"])
        goal = np.array([goal_axis_deg(*TABLE3[min(int(tt / seg + 1e-9), len(TABLE3) - 1)]) for tt in run["t"]])
        err_series[lab] = angle_deg(n_E, goal)
    err_ref = {}
    for key in [k for k in s1["runs"] if not k.startswith("complete/")]:
        run = s1["runs"][key]
        n_E = body_axis_E(run["x"])
        goal = np.array([goal_axis_deg(*TABLE3[min(int(tt / seg + 1e-9), len(TABLE3) - 1)]) for tt in run["t"]])
        err_ref[(REF_EXACT if key.startswith("ref_exact") else REF_GYRO).label + ", as coded"] = angle_deg(n_E, goal)
    err_ref = {"complete plant, as coded": err_series[s1["variants"]["code"]], **err_ref}
    return err_series, err_ref


def _figs_sim2(rw: ReportWriter, s2: dict, figs: dict) -> None:
    """Sim 2: Fig. 9 analogue and the tilt after each pulse."""
    imp_t = [d["t"] for d in s2["impulses"]]
    c2 = s2["runs"]["complete/code"]
    r2 = s2["runs"]["ref_gyro/code"]
    p2 = _interleave(_fig8_panels(c2, COMPLETE.label, small=True), _fig8_panels(r2, REF_GYRO.label, small=True))
    figs["sim2"] = plot_time_panels(c2["t"], p2, rw.figure_path("sim2_fig9.png"), ncols=2, vlines=imp_t,
                                    panel_size=(6.6, 2.4),
                                    title="Sim 2: random torques ≤ 0.09 N m + torque pulses ≤ 26 N m (dotted), MNV as coded "
                                          "(cf. Bernardes2023 Fig. 9)")
    tilt_series = {"complete, as coded": np.degrees(c2["zyz"][:, 1]),
                   "complete, thesis κ=1 (P=mg)": np.degrees(s2["runs"]["complete/thesis_k1_code_gains"]["zyz"][:, 1]),
                   "reference-code gyro, as coded": np.degrees(r2["zyz"][:, 1])}
    figs["sim2_tilt"] = plot_time_panels(c2["t"], [{"series": tilt_series, "ylabel": "tilt θ₂  [deg]",
                                                    "title": "tilt after each pulse (dotted)"}],
                                         rw.figure_path("sim2_tilt.png"), vlines=imp_t, panel_size=(10.0, 3.2))


def _figs_sim3(rw: ReportWriter, s3: dict, figs: dict) -> None:
    """Sim 3: top views of m per ψ, ln r and φ (thesis Figs. 9.9-9.10)."""
    psis = list(s3["psi_deg"])
    panels = {}
    for key, lab in (("complete", "complete"), ("ref_gyro", "ref.-code gyro")):
        run = s3["runs"][key]
        for ptitle, plist in SIM3_SHOWN.items():
            panels[f"{lab}: {ptitle}"] = {f"ψ={p:g}°": (run["t"], run["m"][psis.index(p), :, :2]) for p in plist
                                          if p in psis}
    figs["sim3"] = plot_top_views(panels, rw.figure_path("sim3_top_views.png"), circles=CIRCLES, arrows_at=0.4,
                                  ncols=3, panel_size=4.4,
                                  title=f"Sim 3: top view of m, start tilted 90°, goal e_z, constant spin error ψ "
                                        f"({s3['duration']:g} s; arrows at t = 0.4 s)")
    # ln r and phi (Figs. 9.9-9.10), atan2(b, a) (Fig. 9.11d)
    run = s3["runs"]["complete"]
    lnr, ph = {}, {}
    for p in (0, 30, 60, 85, -60):
        if p in psis:
            m = run["m"][psis.index(p)]
            lnr[f"ψ={p:g}°"] = np.log(np.maximum(np.hypot(m[:, 0], m[:, 1]), 1e-16))
            ph[f"ψ={p:g}°"] = np.degrees(np.unwrap(np.arctan2(m[:, 1], m[:, 0])))
    figs["sim3_lnr"] = plot_time_panels(run["t"], [{"series": lnr, "ylabel": "ln r  [-]",
                                                    "title": "complete plant: ln r, r = |m_xy| (thesis Fig. 9.9)",
                                                    "ylim": (-12, 0.5)},
                                                   {"series": ph, "ylabel": "φ  [deg]",
                                                    "title": "phase φ = atan2(m_y, m_x), unwrapped (Fig. 9.10)"}],
                                        rw.figure_path("sim3_lnr_phi.png"), panel_size=(8.0, 2.8))


def _figs_sim3_fit(rw: ReportWriter, s3: dict, figs: dict) -> None:
    """Sim 3: spiral slopes a, b and atan2(b, a) against ψ (thesis Fig. 9.11)."""
    met = s3["metrics"]
    ser = {}
    for key, lab in (("complete", "complete plant"), ("ref_gyro", "reference-code gyro")):
        rows = met[key]
        ser[lab] = (np.array([r["psi_deg"] for r in rows]), np.array([r["fit"]["atan2_b_a_deg"] for r in rows]))
    ser["ψ (identity)"] = (np.array([-90.0, 90.0]), np.array([-90.0, 90.0]))
    aser = {lab: (np.array([r["psi_deg"] for r in met[key]]), np.array([r["fit"]["a"] for r in met[key]]))
            for key, lab in (("complete", "complete plant"), ("ref_gyro", "reference-code gyro"))}
    bser = {lab: (np.array([r["psi_deg"] for r in met[key]]), np.array([r["fit"]["b"] for r in met[key]]))
            for key, lab in (("complete", "complete plant"), ("ref_gyro", "reference-code gyro"))}
    sty = {"complete plant": {"marker": "o", "ms": 3, "lw": 0.8}, "reference-code gyro": {"marker": "s", "ms": 3, "lw": 0.8},
           "ψ (identity)": {"color": "k", "ls": "--", "lw": 0.8}}
    figs["sim3_fit"] = plot_time_panels(None, [
        {"series": aser, "ylabel": "a = −d ln r/dt  [1/s]", "title": "a) decay rate a (fit, t ≥ 0.3 s)", "styles": sty,
         "hlines": [(0.0, None)]},
        {"series": bser, "ylabel": "b = dφ/dt  [rad/s]", "title": "b) phase rate b", "styles": sty},
        {"series": ser, "ylabel": "atan2(b, a)  [deg]", "title": "d) atan2(b, a) vs ψ (thesis (9.30), Fig. 9.11d)",
         "styles": sty}], rw.figure_path("sim3_spiral_fit.png"), xlabel="spin error ψ  [deg]", ncols=3,
        panel_size=(4.6, 3.4), title="Sim 3: spiral slopes from ln r and φ")


def _sim4_panels(run: dict, lab: str) -> list[dict]:
    """The m(t) panel and the (9.36) estimate panel of one plant's Sim 4 run."""
    p4 = []
    t = run["t"]
    m = run["m"]
    true = np.degrees(run["psi_true"])
    est = np.degrees(run["psi_hat"])
    safe = np.where(np.abs(true) < 90, est, np.nan)
    unsafe = np.where(np.abs(true) >= 90, est, np.nan)
    small = np.where(run["r"] < 1e-3, np.degrees(spin_drift_estimate(t, m, np.array([0, 0, 1.0]), r_min=0.0)),
                     np.nan)
    p4.append({"series": {"m_x": m[:, 0], "m_y": m[:, 1], "m_z": m[:, 2], "tilt/180°": run["tilt"] / 180.0},
               "ylabel": "m  [-]", "title": f"{lab}\nm(t) (thesis Fig. 9.13)", "ylim": (-1.05, 1.05),
               "styles": {"tilt/180°": {"color": "k", "ls": "--", "lw": 0.9}}})
    p4.append({"series": {"true ψ": true, "(9.36), |ψ| < 90° (safe)": safe, "(9.36), |ψ| ≥ 90° (unsafe)": unsafe,
                          "(9.36) where r < 1e-3": small},
               "ylabel": "ψ  [deg]", "title": "spin-error estimate (thesis Fig. 9.14)", "wrap": 360.0,
               "ylim": (-185, 185),
               "styles": {"true ψ": {"color": "k", "lw": 1.6}, "(9.36), |ψ| < 90° (safe)": {"color": "tab:green"},
                          "(9.36), |ψ| ≥ 90° (unsafe)": {"color": "tab:blue"},
                          "(9.36) where r < 1e-3": {"color": "tab:red", "lw": 0.6}},
               "legend_loc": "lower left"})
    return p4


def _fig_sim4(rw: ReportWriter, s4: dict, figs: dict) -> None:
    p4 = []
    for key, lab in (("complete", COMPLETE.label), ("ref_gyro", REF_GYRO.label)):
        p4 += _sim4_panels(s4["runs"][key], lab)
    figs["sim4"] = plot_time_panels(s4["runs"]["complete"]["t"], _reorder(p4), rw.figure_path("sim4_drift.png"),
                                    ncols=2, panel_size=(6.6, 3.0),
                                    title=f"Sim 4: spin error drifting at {SIM4_DRIFT_DEG_S:g}°/s from θ = (0°, 150°), goal e_z")


def figures(rw: ReportWriter, s1, s2, s3, s4, sizes) -> dict:
    """Every figure of the report (paths by key), drawn in a fixed order."""
    figs = {}
    _figs_sim1(rw, s1, figs)
    _figs_sim2(rw, s2, figs)
    _figs_sim3(rw, s3, figs)
    _figs_sim3_fit(rw, s3, figs)
    _fig_sim4(rw, s4, figs)
    return figs


def _reorder(p4):
    # p4 = [m_complete, psi_complete, m_ref, psi_ref] -> rows (m_c, m_r), (psi_c, psi_r)
    return [p4[0], p4[2], p4[1], p4[3]]


# --------------------------------------------------------------------------- report
# Each ``_section_*`` writes one report section into ``rw`` and its numbers into ``rw.data``.
def _section_setup(rw: ReportWriter, s1: dict) -> None:
    v = bernardes2023()
    h = solve_hover(v)
    mg = v.mass * GRAVITY
    omega_h = v.hover_rotor_speed
    rw.section("Set-up")
    rw.table(["plant", "gyro term", "integrator, step", "controller", "gravity", "swashplate direction"],
             [[COMPLETE.label.split(" (")[0], "full (γ̇ J_pz ω × r, physical sign)", "RK4, 1 ms", "1 kHz, ZOH", "R^T g^E",
               "applied at once"],
              [REF_GYRO.label.split(" (")[0], "reference-code (J_pz ω × r, γ̇ missing)", "RK4, 1 ms", "1 kHz, ZOH",
               "R^T g^E", "applied at once"],
              [REF_EXACT.label.split(" (")[0], "reference-code", "explicit Euler on v_B, 0.1 ms", "every step (10 kHz)",
               "mirrored (R g^E)", "one step late"]],
             caption="Plants (SPEC §7; the third reproduces `shared/reference/bernardes_code_tilt45.csv` to 5e-10, see "
                     "`reports/reference_code_defects`)")
    rw.bullets([
        f"Vehicle `bernardes2023` (SPEC §2.1): m = {v.mass:.6f} kg, hover spin ω̄ = {h.omega_bar:.4f} rad/s about e_z, "
        f"Ω_h = √(mg/k_f) = {omega_h:.2f} rad/s, α_max = 30°, rotor band [0.8, 1.2] Ω_h, transverse drag c = 15.",
        "Controller in every scenario unless stated: **MNV as coded** (SPEC §7 item 4): ω_r = P_code Rᵀ(m × m̄)/(m·m̄) "
        f"with P_code = m g I = {mg:.4f} I (thesis κ = 0), τ_c = 0.5 (ω_r − ω), f = τ_c × e_z/h_P + m g e_z, rotor "
        "speed √(|f|/k_f) clamped to the band, α = acos(f_z/|f|) ≤ 30°. This is the controller that produced the "
        "published figures. The thesis form with the Table 2 numbers is compared in Sim 1.",
        "ZYZ angles (Bernardes2023 (89), (91)): θ₁ precession, θ₂ nutation (= tilt of the body axis), θ_s = θ₁ + θ₃ "
        "spin; m = (n_E + e_z)/|n_E + e_z| (54). Records every 1 ms.",
        "Not published and chosen here: the waypoint schedule of Sim 1 (each Table 3 goal held "
        f"{s1['segment']:g} s), the start state of Sims 1–2 (upright, at rest), the initial rate of Sims 3–4 "
        f"(the reference code's ω₀ = (0, 0, 0.3·0.02·Ω_h) = (0, 0, {0.006 * omega_h:.3f}) rad/s), the pulse shape of "
        f"Sim 2 (a {SIM2_IMPULSE_DURATION * 1e3:g} ms torque pulse).",
    ])


def _section_ambiguity(rw: ReportWriter) -> None:
    v = bernardes2023()
    mg = v.mass * GRAVITY
    omega_h = v.hover_rotor_speed
    rw.section("Ambiguity of κ, P and Ω (SPEC §6)")
    rw.para("Bernardes2023 Table 2 prints κ = 1, P = diag(1, 1, 1), K_p = 0.7, Ω = 945 rad/s. The public code that made "
            "the figures uses `order = 1`, i.e. (m·m̄)¹ in the denominator, which is the thesis' (8.30) with **κ = 0**; it "
            f"multiplies P by m g (P_code = {mg:.3f} I); its rate gain 0.5 multiplies a torque (τ_c = K_p Δω), whereas "
            "the thesis form (8.32)/(8.35) has K_p multiply τ_c/h_P (so the code's gain is K_p = 0.5/h_P = "
            f"{0.5 / 0.083:.2f} N s there); and it runs the rotor at Ω_h = {omega_h:.1f} rad/s (79), not 945 rad/s "
            f"(which would give {945.0**2 / omega_h**2:.3f} m g of thrust). Read literally, Table 2 is ≈ {mg / 1.0:.1f}× "
            f"weaker in the attitude loop and {0.5 / 0.083 / 0.7:.1f}× weaker in the rate loop than the code. The two "
            "forms also differ when α saturates: the code keeps √(|f|/k_f) (up to 1.2 Ω_h) while (9.6) uses the clamped "
            "α (γ̇ ≤ Ω/√cos 30° = 1.075 Ω). Sim 1 runs all readings on the complete plant.")


def _sim1_waypoint_table(rw: ReportWriter, s1: dict) -> dict:
    """Per-waypoint table of the MNV as coded on each plant and its saturation frequencies; returns the metrics."""
    seg = s1["segment"]
    rows, d1 = [], {}
    order = ["complete/code"] + [k for k in s1["runs"] if not k.startswith("complete/")]
    for key in order:
        met = sim1_metrics(s1["runs"][key], seg)
        d1[key] = met
    lab = {"complete/code": "complete", "ref_gyro/code": "ref.-code gyro", "ref_exact/code": "ref. code exact"}
    for k, (a, b) in enumerate(TABLE3):
        row = [f"{k + 1}: ({a:g}°, {b:g}°)", f"{k * seg:g}"]
        for key in order:
            mk = d1[key][k]
            row += [_fmt_s(mk["settle_5deg"]), mk["error_end_deg"], mk["alpha_max_deg"], mk["rotor_max"]]
        rows.append(row)
    hdr = ["goal (θ₁, θ₂)", "from [s]"]
    for key in order:
        hdr += [f"{lab[key]}: settle 5° [s]", "error at end [deg]", "max α [deg]", "max γ̇ [rad/s]"]
    rw.table(hdr, rows, floatfmt=["s", "s"] + ["s", ".2f", ".1f", ".0f"] * len(order),
             caption="Per waypoint: time until the body axis stays within 5° of the goal axis n̄_E (93), the angle left "
                     "at the end of the segment, and the actuator peaks (MNV as coded)")
    rw.para("Saturation frequency (fraction of control periods with α or γ̇ on a limit): " + ", ".join(
        f"{lab[k]} {s1['runs'][k]['saturation_frequency']:.3f}" for k in order) + ".")
    return d1


def _section_sim1(rw: ReportWriter, s1: dict, figs: dict, h) -> None:
    data = rw.data
    rw.section("Simulation 1: orientation tracking without noise (Table 3)")
    seg = s1["segment"]
    d1 = _sim1_waypoint_table(rw, s1)
    rw.figure(figs["sim1"], "Sim 1 (cf. Bernardes2023 Fig. 8): left complete plant, right reference-code plant. a) m, "
                             "b) ZYZ angles, c) body rates, d) α and γ̇ (dotted: goal changes)")
    rw.figure(figs["sim1_top"], "Sim 1: top view (m_x, m_y) (cf. Bernardes2023 Fig. 10 / thesis Fig. 9.3); dashed "
                                 "circles: θ₂ = π (black) and θ₂ = π/2 (grey)")
    vrows = []
    for key, labv in s1["variants"].items():
        met = sim1_metrics(s1["runs"][f"complete/{key}"], seg)
        d1[f"complete/{key}"] = met
        vrows.append([labv] + [_fmt_s(m_["settle_5deg"]) for m_ in met] + [max(m_["error_end_deg"] for m_ in met[1:]),
                                                                           s1["runs"][f"complete/{key}"]["saturation_frequency"]])
    rw.table(["MNV parameterisation (complete plant)"] + [f"settle 5° wp {k + 1} [s]" for k in range(len(TABLE3))]
             + ["worst end error wp 2–5 [deg]", "saturation frequency [-]"], vrows,
             floatfmt=["s"] * (1 + len(TABLE3)) + [".2f", ".3f"],
             caption="The κ / P / K_p / Ω readings of SPEC §6 on the complete plant (— = not within 5° by the end of the "
                     "segment)")
    rw.figure(figs["sim1_variants"], "Sim 1: body-axis tracking error for the MNV readings (top) and for the plants "
                                      "with the MNV as coded (bottom)")
    rw.figure(figs["sim1_phase"], "Sim 1, complete plant: motor phase β and spin θ_s (cf. Bernardes2023 Fig. 7)")
    c_end = s1["runs"]["complete/code"]["x"][-1, RATES][2]
    rw.para(f"The spin ω_z approaches ω̄ = {h.omega_bar:.2f} rad/s whenever the body is upright (complete plant at "
            f"the end: {c_end:.2f} rad/s) and the transverse rates return to zero; α and γ̇ peak at their limits at "
            "each goal change, as in Fig. 8 d). The upside-down goal (θ₂ = 180°) sits on the θ₂ = π circle of the top "
            "view. With the reference-code gyro term m moves on straight lines between the goals (the 'shortest path' "
            "of Sec. 7.2); the rotor momentum of the complete plant bends these paths and keeps α higher after each "
            "goal change (panel d), while the settling times stay within 0.01 s of each other. The θ₁ plotted is the "
            "direction of inclination of (93); see the notes on (89).")
    data["sim1"] = {"segment": seg, "duration": s1["duration"], "metrics": d1, "variants": s1["variants"],
                    "status": {k: r["status"] for k, r in s1["runs"].items()},
                    "saturation_frequency": {k: r["saturation_frequency"] for k, r in s1["runs"].items()}}


def _sim2_rejection_table(rw: ReportWriter, s2: dict) -> dict:
    """Per-pulse rejection table; returns the metrics per run."""
    d2 = {}
    rows = []
    for key, labr in (("complete/code", "complete, as coded"), ("complete/thesis_k1_code_gains", "complete, thesis κ=1"),
                      ("ref_gyro/code", "ref.-code gyro, as coded")):
        met = rejection_metrics(s2["runs"][key], s2["impulses"])
        d2[key] = met
        for k, mk in enumerate(met):
            rows.append([labr, k + 1, mk["t"], mk["magnitude"], mk["tilt"]["peak"], mk["tilt"]["t_peak"],
                         _fmt_s(mk["tilt"]["t_90"]), mk["rate"]["peak"], _fmt_s(mk["rate"]["t_90"])])
    rw.table(["run", "pulse", "t [s]", "|τ| [N m]", "tilt excursion [deg]", "at [s]", "tilt 90 % rejected after [s]",
              "|ω_xy| excursion [rad/s]", "rate 90 % rejected after [s]"], rows,
             floatfmt=["s", "d", ".3f", ".1f", ".2f", ".3f", "s", ".2f", "s"],
             caption="Disturbance rejection per pulse (window: 1.5 s or until the next pulse; — = not within it)")
    return d2


def _median_t90(d2: dict) -> dict:
    """Median 90 % rejection time [s] of the tilt and of the transverse rate per run (pulses rejected in time)."""
    med = {}
    for k, v_ in d2.items():
        med[k] = {}
        for what in ("tilt", "rate"):
            vals = [m_[what]["t_90"] for m_ in v_ if math.isfinite(m_[what]["t_90"])]
            med[k][what] = float(np.median(vals)) if vals else float("nan")
    return med


def _section_sim2(rw: ReportWriter, s2: dict, s3: dict, figs: dict, seed: int) -> None:
    data = rw.data
    v = bernardes2023()
    mg = v.mass * GRAVITY
    rw.section("Simulation 2: random and impulsive disturbance torques")
    rw.para(f"Random torques uniform in ±{SIM2_TORQUE_MAX:g} N m per body axis, redrawn every plant step, and "
            f"{len(s2['impulses'])} torque pulses (seeded, `numpy.random.default_rng({seed})`) of "
            f"{SIM2_IMPULSE_DURATION * 1e3:g} ms about random axes in the body xy-plane with magnitudes up to "
            f"{SIM2_IMPULSE_MAX:g} N m (angular impulse ≤ {SIM2_IMPULSE_MAX * SIM2_IMPULSE_DURATION:.3f} N m s). "
            "'Rejected 90 %' = time from the pulse until the tilt is back within 10 % of its peak excursion above the "
            "pre-pulse median (Bernardes2023: ≈ 500 ms). The random torque is white per plant step, so its effect "
            "depends on the step (kept at 1 ms here on both plants).")
    d2 = _sim2_rejection_table(rw, s2)
    med = _median_t90(d2)
    rw.para("Median time to reject 90 % of the tilt / transverse-rate excursion: " + "; ".join(
        f"{k.replace('/', ', ')} {_fmt_s(vv['tilt'])} s / {_fmt_s(vv['rate'])} s" for k, vv in med.items())
        + f". Bernardes2023 reports ≈ 0.5 s without defining the measure; neither reading gives it. The rate loop "
        f"(τ_c = 0.5 Δω on a transverse inertia of {v.inertia[0, 0] + v.I_Pd:.2e} kg m², time constant "
        f"{(v.inertia[0, 0] + v.I_Pd) / 0.5 * 1e3:.0f} ms) kills the rate kick within tens of ms, while the "
        "tilt returns with the linear rate of the MNV attitude loop: near the goal |m × m̄| ≈ tilt/2, so the tilt decays "
        f"at P_code/2 = {mg / 2:.2f} 1/s (the spiral fit of Sim 3 gives a(ψ = 0) = "
        f"{next((r['fit']['a'] for r in s3['metrics']['complete'] if r['psi_deg'] == 0.0), float('nan')):.2f} 1/s), "
        f"i.e. 90 % in ln 10/(P_code/2) = {math.log(10) / (mg / 2):.2f} s. 0.5 s would need P ≈ "
        f"{2 * math.log(10) / 0.5:.1f} I.")
    rw.figure(figs["sim2"], "Sim 2 (cf. Bernardes2023 Fig. 9): left complete plant, right reference-code gyro; pulses "
                             "dotted")
    rw.figure(figs["sim2_tilt"], "Sim 2: tilt after each pulse")
    ratios = [r_["tilt"]["peak"] / c_["tilt"]["peak"] for c_, r_ in zip(d2["complete/code"], d2["ref_gyro/code"])
              if c_["tilt"]["peak"] > 0 and math.isfinite(r_["tilt"]["peak"])]
    if ratios:
        rw.para(f"The rotor momentum of the complete plant reduces the tilt kick of a pulse by a factor "
                f"{min(ratios):.1f}–{max(ratios):.1f} against the reference-code gyro term (same pulses).")
        data.setdefault("sim2_extra", {})["tilt_peak_ratio_ref_over_complete"] = ratios
    rw.para("Saturation frequency: " + ", ".join(f"{k.replace('/', ', ')} {r['saturation_frequency']:.4f}"
                                                 for k, r in s2["runs"].items()) + ".")
    data["sim2"] = {"impulses": s2["impulses"], "torque_max": SIM2_TORQUE_MAX, "rejection": d2, "median_t90": med,
                    "status": {k: r["status"] for k, r in s2["runs"].items()},
                    "saturation_frequency": {k: r["saturation_frequency"] for k, r in s2["runs"].items()}}


def _sim3_table(rw: ReportWriter, met: dict) -> None:
    """Selected rows of the spin-error sweep, both plants side by side."""
    rows = []
    shown = [p for ps in SIM3_SHOWN.values() for p in ps] + [-45, -85]
    for p in sorted(set(shown), key=lambda z: (abs(z), z)):
        row = [p]
        for key in ("complete", "ref_gyro"):
            mk = next((r for r in met[key] if r["psi_deg"] == p), None)
            if mk is None:
                row += [None] * 5
                continue
            row += ["yes" if mk["converges"] else "no", mk["tilt_end_deg"], _fmt_s(mk["settle_5deg"]),
                    mk["fit"]["atan2_b_a_deg"], mk["observer_median_deg"]]
        rows.append(row)
    rw.table(["ψ [deg]", "complete: converges", "tilt at end [deg]", "settle 5° [s]", "atan2(b, a) [deg]",
              "(9.36) median [deg]", "ref. gyro: converges", "tilt at end [deg]", "settle 5° [s]", "atan2(b, a) [deg]",
              "(9.36) median [deg]"], rows,
             floatfmt=[".0f", "s", ".2f", "s", ".1f", ".1f", "s", ".2f", "s", ".1f", ".1f"],
             caption="Spin-error sweep (selected ψ; all in data.json)")


def _sim3_bounds(met: dict) -> dict:
    """Per plant: the largest |ψ| up to which every ±ψ converges, the first failing |ψ|, the converging ψ [deg]."""
    bounds = {}
    for key in met:
        conv_by_psi = {abs(r["psi_deg"]): [] for r in met[key]}
        for r in met[key]:
            conv_by_psi[abs(r["psi_deg"])].append(r["converges"])
        ok_all = [p for p, v_ in sorted(conv_by_psi.items()) if all(v_)]
        first_bad = min((p for p, v_ in conv_by_psi.items() if not all(v_)), default=float("nan"))
        contiguous = max((p for p in ok_all if all(q in ok_all for q in conv_by_psi if q <= p)), default=float("nan"))
        bounds[key] = {"all_converge_up_to_abs_psi": contiguous, "first_failure_abs_psi": first_bad,
                       "converging_psi_deg": [r["psi_deg"] for r in met[key] if r["converges"]]}
    return bounds


def _section_sim3(rw: ReportWriter, s3: dict, sizes: dict, figs: dict) -> None:
    data = rw.data
    rw.section("Simulation 3: constant spin-angle errors")
    rw.para(f"Start tilted 90° about y with ω₀ = (0, 0, {s3['omega0'][2]:.3f}) rad/s, goal θ = (0, 0) (m̄ = e_z), "
            f"measured attitude q' = q ⊗ q_ψ (thesis (9.21)); ψ from −180° to 180° in steps of {sizes['sim3_step_deg']}° "
            f"run as one batch per plant for {s3['duration']:g} s. a = −d ln r/dt and b = dφ/dt are least-squares slopes "
            "of ln r and of the unwrapped phase φ of m_xy for t ≥ 0.3 s and 1e-4 < r < 0.9 (thesis (9.26)–(9.30)); the "
            "observer column is the median of (9.36) over the second half of the run (where r > 1e-3).")
    met = s3["metrics"]
    _sim3_table(rw, met)
    bounds = _sim3_bounds(met)
    rw.para("'Converges' = the fitted a > 0 (ln r decreasing) and the tilt at the end below the start (or below 5°). "
            "Both ψ and −ψ converge for |ψ| ≤ " + ", ".join(
                f"{bounds[k]['all_converge_up_to_abs_psi']:g}° ({k}; first failure at |ψ| = "
                f"{bounds[k]['first_failure_abs_psi']:g}°)" for k in bounds)
            + ". At |ψ| = 90° the outcome depends on the sign (a ≈ 0 there). The thesis finds slower spirals as |ψ| "
            "grows and instability beyond 90°; atan2(b, a) ≈ ψ on (−90°, 90°) is its (9.30).")
    rw.figure(figs["sim3"], "Sim 3: top views of m (cf. thesis Figs. 9.6–9.8); arrows at t = 0.4 s, dots at the start, "
                             "star = goal")
    rw.figure(figs["sim3_lnr"], "Sim 3, complete plant: ln r and φ approach straight lines (thesis Figs. 9.9–9.10)")
    rw.figure(figs["sim3_fit"], "Sim 3: spiral slopes a, b and atan2(b, a) against ψ (thesis Fig. 9.11)")
    data["sim3"] = {"psi_deg": s3["psi_deg"], "duration": s3["duration"], "metrics": met, "bounds": bounds}


def _section_sim4(rw: ReportWriter, s4: dict, figs: dict) -> None:
    data = rw.data
    rw.section("Simulation 4: drifting spin error and the observer (9.36)")
    rw.para(f"Start at θ = (0°, 150°) (150° about y) with the same ω₀, goal e_z, ψ(t) = {SIM4_DRIFT_DEG_S:g}°/s · t "
            f"from 0, {s4['duration']:g} s. The estimate (9.36) uses the recorded m (the spin error does not change m, "
            "since m depends only on n_E) with central differences; it is undefined (NaN) where r = |m_xy − m̄_xy| < 1e-5 "
            "(thesis Fig. 9.14, red region). Errors are wrapped to (−180°, 180°] and counted where r > 1e-3.")
    rows, d4 = [], {}
    for key, labr in (("complete", "complete"), ("ref_gyro", "ref.-code gyro")):
        mk = sim4_metrics(s4["runs"][key])
        d4[key] = mk
        rows.append([labr, _fmt_s(mk["first_below_5deg"]), mk["min_tilt_deg"], mk["t_min_tilt"], _fmt_s(mk["lost_after"]),
                     mk["psi_when_lost_deg"], mk["median_abs_error_safe_deg"], mk["p90_abs_error_safe_deg"],
                     mk["median_abs_error_unsafe_deg"]])
    rw.table(["plant", "tilt < 5° at [s]", "min tilt [deg]", "at [s]", "tilt > 90° again at [s]", "ψ then [deg]",
              "|ψ̂ − ψ| median, |ψ| < 90° [deg]", "90th pct [deg]", "median, |ψ| ≥ 90° [deg]"], rows,
             floatfmt=["s", "s", ".2f", ".2f", "s", ".0f", ".2f", ".2f", ".1f"], caption="Simulation 4")
    rw.para("90th percentile of |ψ̂ − ψ| in the safe region after the first second (the initial flip from 150° is "
            "a large-angle transient): " + ", ".join(f"{k} {d4[k]['p90_abs_error_safe_after_1s_deg']:.2f}°" for k in d4)
            + ". The estimate keeps following ψ well past 90° while r is still small, as the thesis notes; it fails "
            "once the vehicle falls over.")
    rw.figure(figs["sim4"], "Sim 4 (cf. thesis Figs. 9.13–9.14): m(t) with tilt/180° (top) and the estimate (9.36) "
                             "against the true ψ (bottom); green safe |ψ| < 90°, blue unsafe, red r < 1e-3")
    data["sim4"] = {"duration": s4["duration"], "drift_deg_s": SIM4_DRIFT_DEG_S, "metrics": d4}


def _section_notes(rw: ReportWriter) -> None:
    rw.section("Notes")
    rw.bullets([
        "ZYZ angles: Bernardes2023 (89) (= thesis (9.15)) gives θ₁ = atan2(q_z, q_r) − atan2(−q_x, q_y), which for the "
        "extrinsic sequence (88) R = R_z(θ₃) R_y(θ₂) R_z(θ₁) is the *first* rotation about the body axis, not the direction "
        "of inclination that the Fig. 8 caption and (93) call θ₁ (that one is θ₃ of (88), = atan2(q_z, q_r) + "
        "atan2(−q_x, q_y)). `spinlin.model.attitude.zyz_angles` / `SimResult.zyz()` return the latter (erratum recorded "
        "there); the figures plot θ₁ = atan2(n_y, n_x) of the body axis, the same angle. θ₂ and θ_s = θ₁ + θ₃ are unaffected.",
        "Saturation frequencies are `SimResult.saturation_frequency`: the fraction of control periods in which a limit "
        "was active, including the MNV controller's own clamps of α and γ̇ (reported through `saturation_flags`).",
        "The MNV controller has no position loop: positions drift in every scenario (not shown).",
        "`SpinErrorController` (`spinlin.sim.controllers.wrappers`) applies a per-member ψ so that a ψ sweep is one batch; for one member it "
        "is identical to `SensorModel(spin_error=ψ, spin_drift=ψ̇)`. `StackedController` runs several controllers in "
        "one batch (each member sees only its own controller).",
    ])


def render(s1, s2, s3, s4, out: Path, mode: str, sizes: dict, seed: int, epc: dict) -> ReportWriter:
    rw = ReportWriter(out, "Bernardes2023 simulations 1–4 (MNV controller, complete and reference-code plants)")
    figs = figures(rw, s1, s2, s3, s4, sizes)
    v = bernardes2023()
    h = solve_hover(v)
    mg = v.mass * GRAVITY
    omega_h = v.hover_rotor_speed
    rw.para(f"Generated by `analyses/bernardes2023_simulations.py --{mode}` (seed {seed}). Bernardes2023 Sec. 7 "
            "(Simulations 1–2, Tables 2–3, Figs. 7–10) and BernardesThesis Sec. 9.7 (Simulations 3–4, Figs. 9.6–9.14), "
            "re-run with `spinlin.sim.simulation.simulate` and `spinlin.sim.controllers.MNVController`. "
            + ("Quick sizes (what `make report` runs); `--full` gives paper-length runs." if mode == "quick" else
               "Full (paper-length) sizes." if mode == "full" else "Smoke-test sizes: the numbers are not meaningful."))
    _section_setup(rw, s1)
    _section_ambiguity(rw)
    data = rw.data
    data["meta"] = {"generator": "analyses/bernardes2023_simulations.py", "spinlin_version": spinlin.__version__,
                    "mode": mode, "sizes": sizes, "seed": seed,
                    "plants": {p.key: {k: getattr(p, k) for k in PLANT_FIELDS} for p in (COMPLETE, REF_GYRO, REF_EXACT)},
                    "controller_code": {"kappa": 0, "P": mg, "K_p_torque": 0.5, "Omega_h": omega_h},
                    "table2": TABLE2, "table3_deg": TABLE3}
    _section_sim1(rw, s1, figs, h)
    _section_sim2(rw, s2, s3, figs, seed)
    _section_sim3(rw, s3, sizes, figs)
    section_spiral_prediction(rw, s3, s3["prediction"], sorted({FIG912_PSI_DEG, 0, 15, 30, 45, 60, 75, 85, -45, -85}))
    _section_sim4(rw, s4, figs)
    section_ep_crosscheck(rw, epc)
    _section_notes(rw)
    return rw



def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options (``--out``, ``--quick`` (default) / ``--full`` / ``--smoke``, ``--seed``)."""
    p = study_parser(PROG, __doc__, DEFAULT_OUT, DEFAULT_SEED, quick_help="short runs for `make report` (default; < 90 s)",
                     full_help="paper-length runs", seed_help="seed of the Sim 2 disturbances")
    return parse_study_args(p, argv)


def main(argv: list[str] | None = None) -> int:
    """Run the analysis; returns the exit status (0; 2 on bad input, with one error line on stderr)."""
    return run_study(PROG, argv, parse_args, work)


def work(args):
    """Run the four simulations and the checks, render and write the report; ``(ReportWriter, run times)``."""
    sizes = SIZES[args.mode]
    t0 = time.perf_counter()
    s1 = sim1(sizes)
    s2 = sim2(sizes, args.seed)
    s3 = sim3(sizes)
    s3["metrics"] = sim3_metrics(s3)
    s4 = sim4(sizes)
    t_sim = time.perf_counter() - t0
    s3["prediction"] = sim3_prediction(s3["runs"], s3["psi_deg"], s3["metrics"])  # thesis (9.31), Fig. 9.12
    n_ep, dur_ep = EP_SIZES[args.mode]
    epc = ep_crosscheck(n_ep, EP_SEED, dur_ep)  # Bernardes2023 (44)-(46) against the CoM model
    t_checks = time.perf_counter() - t0 - t_sim
    rw = render(s1, s2, s3, s4, Path(args.out), args.mode, sizes, args.seed, epc)
    rw.write()
    runtimes = {f"sim{i + 1}/{k}": v for i, s in enumerate((s1, s2, s3, s4)) for k, v in s["runtime"].items()}
    return rw, (f"{args.mode}: simulations {t_sim:.1f} s, checks {t_checks:.1f} s, total "
                f"{time.perf_counter() - t0:.1f} s; " + ", ".join(f"{k} {v:.1f} s" for k, v in runtimes.items()))


if __name__ == "__main__":
    sys.exit(main())
