"""The seven scenarios of the LQR-versus-MNV benchmark (numeric core; no plotting).

Each ``scenario_*`` function takes a size dict (:data:`SIZES`), a seed and the plants, runs seeded
Monte Carlo batches with :func:`spinlin.studies.benchmark.run_batch` and returns a JSON-ready dict with
``config`` (what was run), ``rows`` (one summary row per plant x controller x level, every number an
:class:`spinlin.studies.stats.Estimate` as ``{"value", "low", "high", "n", "method"}``) and ``raw`` (the
per-draw arrays the figures are drawn from).  All draws come from ``numpy.random.SeedSequence(seed)``
children, one per scenario and plant, so a scenario's numbers do not depend on which other scenarios ran.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from . import stats
from ..model.attitude import angle_between, body_axis, goal_axis, goal_mnv, spin_drift_estimate
from ..model.state import position
from .benchmark import (PLANTS, BatchRun, BenchmarkError, ControllerSpec, Plant, completed, default_specs,
                        run_batch, settling_time, tilted_states)
from ..sim.controllers.factory import discrete_lqr_kalman, position_lqr_design
from .perturb import PARAMETER_GROUPS, perturb_parameters
from ..data.published import BERNARDES2023_SIM2, BERNARDES2023_TABLE3
from ..analysis.saturation import NoiseModel, saturation_analysis
from ..sim.simulation import Disturbances

__all__ = ["SIZES", "SCENARIOS", "run_scenarios", "recovery_metrics", "pareto_front", "scenario_recovery",
           "scenario_tracking", "scenario_disturbance", "scenario_noise", "scenario_perturbation",
           "scenario_spin_error", "scenario_gains"]

SETTLE_DEG = 2.0  # issue #5: settling of the tilt to 2 deg
TABLE3 = list(BERNARDES2023_TABLE3)  # (theta1, theta2) [deg]
SIM2_TORQUE_MAX = BERNARDES2023_SIM2["torque_max"]  # N m
SIM2_IMPULSE_MAX = BERNARDES2023_SIM2["impulse_max"]  # N m
SIM2_IMPULSE_DURATION = 1e-3  # s (not published: one control period)
SPIN_DRIFT_DEG_S = 25.0  # BernardesThesis Sim. 4

#: Monte Carlo sizes.  "quick" is what ``make report`` runs, "full" the paper-size run, "smoke" the tests.
SIZES = {
    "smoke": {"recovery_n": 2, "recovery_tilts": [30, 120], "recovery_T": 1.0, "track_seg": 0.4, "track_n": 1,
              "step_n": 2, "step_T": 0.6, "dist_n": 2, "dist_T": 1.5, "noise_n": 2, "noise_T": 0.6,
              "perturb_n": 2, "perturb_T": 1.0, "psi_step": 90, "psi_n": 1, "psi_T": 1.0, "drift_T": 1.0,
              "gain_P": [1.0, 4.0], "gain_K": [0.7, 2.8], "gain_rp": [10.0], "gain_R": [1.0, 100.0], "gain_n": 1,
              "gain_T": 1.0},
    "quick": {"recovery_n": 8, "recovery_tilts": [10, 30, 60, 90, 120, 150], "recovery_T": 10.0, "track_seg": 8.0,
              "track_n": 8, "step_n": 8, "step_T": 8.0, "dist_n": 16, "dist_T": 8.0, "noise_n": 16, "noise_T": 5.0,
              "perturb_n": 12, "perturb_T": 8.0, "psi_step": 30, "psi_n": 4, "psi_T": 10.0, "drift_T": 10.0,
              "gain_P": [1.0, 2.0, 4.0, 8.0, 16.0, 32.0], "gain_K": [0.7, 2.8, 11.2],
              "gain_rp": [1.0, 10.0, 100.0], "gain_R": [0.1, 1.0, 10.0, 100.0, 1000.0], "gain_n": 4, "gain_T": 10.0},
    "full": {"recovery_n": 40, "recovery_tilts": [10, 30, 60, 90, 120, 150], "recovery_T": 12.0, "track_seg": 8.0,
             "track_n": 10, "step_n": 40, "step_T": 8.0, "dist_n": 100, "dist_T": 10.0, "noise_n": 100, "noise_T": 10.0,
             "perturb_n": 60, "perturb_T": 10.0, "psi_step": 15, "psi_n": 6, "psi_T": 10.0, "drift_T": 15.0,
             "gain_P": [0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0], "gain_K": [0.35, 0.7, 1.4, 2.8, 5.6, 11.2, 22.4],
             "gain_rp": [1.0, 10.0, 100.0, 1000.0], "gain_R": [0.03, 0.1, 1.0, 10.0, 100.0, 1000.0, 1e4],
             "gain_n": 12, "gain_T": 12.0},
}


_PARAMS_DOC = """

    Parameters
    ----------
    size : dict
        Monte Carlo sizes (an entry of :data:`SIZES`).
    seed : int
        Master seed; the draws come from a ``SeedSequence`` child per (scenario, plant).
    plants : sequence of Plant
        Plants to fly (:data:`spinlin.studies.benchmark.PLANTS`).
    specs : sequence of ControllerSpec
        Controllers (:func:`spinlin.studies.benchmark.default_specs`).{extra}

    Returns
    -------
    dict
        ``config`` (what was run, SI units / degrees as named), ``rows`` (summary rows, estimates as
        ``{{"value", "low", "high", "n", "method"}}``) and ``raw`` (per-draw arrays for the figures).
"""


def _scenario(extra: str = ""):
    """Append the shared numpydoc Parameters/Returns of the scenario functions to a docstring."""
    def deco(f):
        if f.__doc__ is not None:  # None under python -OO
            f.__doc__ = f.__doc__.rstrip() + _PARAMS_DOC.format(extra=extra)
        return f
    return deco


def _nanmean(a: np.ndarray, axis: int = -1) -> np.ndarray:
    """Mean over the finite entries along ``axis`` (nan where there are none; no warning)."""
    a = np.asarray(a)
    ok = np.isfinite(a)
    cnt = ok.sum(axis=axis)
    tot = np.where(ok, a, 0).sum(axis=axis)
    return np.where(cnt > 0, tot / np.maximum(cnt, 1), np.nan)


def _est(e: stats.Estimate) -> dict:
    return e.as_dict()


def _child(seed: int, scenario: str, plant: str) -> np.random.Generator:
    """Independent, reproducible stream per (scenario, plant) (same stream for every controller)."""
    key = [seed] + [ord(c) for c in f"{scenario}/{plant}"]
    return np.random.default_rng(np.random.SeedSequence(key))


def _specs_for(plant: Plant, specs: Sequence[ControllerSpec]) -> list[ControllerSpec]:
    """The monospinner flies the position-holding LQR alone (MNV and attitude-only need three inputs)."""
    if plant.vehicle().kind == "swashplateless":
        return list(specs)
    return [s for s in specs if s.family == "lqr_pos"]


# --------------------------------------------------------------------------- metrics
def recovery_metrics(run: BatchRun, tol_deg: float = SETTLE_DEG) -> dict:
    """Per-member recovery metrics of a :class:`BatchRun`.

    Parameters
    ----------
    run : BatchRun
    tol_deg : float
        Settling tolerance of the attitude error [deg].

    Returns
    -------
    dict of ndarray (N,)
        ``success`` (ran to the end and the tilt stays below ``tol_deg`` over the last 10 % of the run
        and from the settling time on), ``settle`` [s] (nan: never), ``peak_tilt`` [deg], ``drift`` (max
        horizontal distance from the start) [m], ``final_tilt`` [deg], ``effort`` [N^2 s], ``t_limit`` [s],
        ``sat_frequency`` [-] (fraction of control periods with a saturated input).
    """
    t = run.res.t
    err = np.degrees(run.attitude_error())
    st = settling_time(t, err, tol_deg)
    ok = completed(run.res) & np.isfinite(st) & (st <= 0.9 * t[-1])
    s = run.res.position
    d = np.hypot(s[:, :, 0] - s[:, :1, 0], s[:, :, 1] - s[:, :1, 1])
    return {"success": ok, "settle": st, "peak_tilt": np.nanmax(err, axis=1), "final_tilt": err[:, -1],
            "drift": np.nanmax(d, axis=1), "effort": run.effort, "t_limit": run.t_limit,
            "sat_frequency": np.asarray(run.res.saturation_frequency, dtype=float)}


def _summary(met: dict, sel: np.ndarray) -> dict:
    """Estimates over the members ``sel`` (effort and drift over the successful ones)."""
    ok = met["success"][sel]
    good = sel[ok]
    return {"success": _est(stats.proportion(ok)), "settle": _est(stats.median(met["settle"][sel])),
            "peak_tilt": _est(stats.median(met["peak_tilt"][sel])), "drift": _est(stats.median(met["drift"][good])),
            "effort": _est(stats.median(met["effort"][good])), "t_limit": _est(stats.median(met["t_limit"][good]))}


# --------------------------------------------------------------------------- 1. recovery
@_scenario()
def scenario_recovery(size: dict, seed: int, plants: Sequence[Plant], specs: Sequence[ControllerSpec]) -> dict:
    """Recovery from tilts 10..150 deg in random directions with a ±30 % spin-rate error (issue #5, 1).
    """
    tilts = np.asarray(size["recovery_tilts"], dtype=float)
    n = size["recovery_n"]
    T = size["recovery_T"]
    out = {"config": {"tilts_deg": tilts, "draws_per_tilt": n, "duration": T, "settle_deg": SETTLE_DEG,
                      "spin_factor": [0.7, 1.3]}, "rows": [], "raw": {}}
    for plant in plants:
        rng = _child(seed, "recovery", plant.key)
        tilt = np.repeat(np.radians(tilts), n)
        az = rng.uniform(-math.pi, math.pi, tilt.size)
        fac = rng.uniform(0.7, 1.3, tilt.size)
        ang = rng.uniform(0, 2 * math.pi, tilt.size)
        x0 = tilted_states(plant.hover(), tilt, az, fac, ang)
        ss = _specs_for(plant, specs)
        run = run_batch(plant, ss, x0, T)
        met = recovery_metrics(run)
        for s in ss:
            idx = run.select(s.key)
            for lv in tilts:
                sel = idx[np.isclose(np.degrees(tilt), lv)]
                out["rows"].append({"plant": plant.key, "controller": s.key, "tilt_deg": float(lv), **_summary(met, sel)})
            for name, mask in (("slow_spin", fac < 1.0), ("fast_spin", fac >= 1.0)):
                out["rows"].append({"plant": plant.key, "controller": s.key, "tilt_deg": "all", "spin": name,
                                    **_summary(met, idx[mask])})
            out["raw"][f"{plant.key}/{s.key}"] = {k: met[k][idx] for k in ("success", "settle", "peak_tilt", "effort",
                                                                           "drift")}
        out["raw"][f"{plant.key}/draws"] = {"tilt_deg": np.degrees(tilt), "azimuth": az, "spin_factor": fac}
    return out


# --------------------------------------------------------------------------- 2. tracking
def _axis(theta1_deg: float, theta2_deg: float) -> np.ndarray:
    return goal_axis(math.radians(theta1_deg), math.radians(theta2_deg))


def _angle_deg(a, b):
    return np.degrees(angle_between(a, b))


@_scenario()
def scenario_tracking(size: dict, seed: int, plants: Sequence[Plant], specs: Sequence[ControllerSpec]) -> dict:
    """Bernardes2023 Table 3 waypoints and tilt/position steps (issue #5, 2).

    Waypoints and tilt steps fly the attitude controllers (MNV, attitude-only LQR via the goal frame);
    the position step (1 m, random horizontal direction) flies the position-holding LQR.
    Overshoot of a tilt step: largest progress of the body axis along the great circle from the start to
    the goal beyond the goal, in % of the step.
    """
    seg = size["track_seg"]
    att = [s for s in specs if s.family in ("mnv", "lqr_att")]
    pos = [s for s in specs if s.family == "lqr_pos"]
    goals = [_axis(a, b) for a, b in TABLE3]
    out = {"config": {"segment": seg, "waypoints_deg": [list(w) for w in TABLE3], "step_deg": 20.0, "position_step_m": 1.0,
                      "settle_deg": 5.0}, "rows": [], "raw": {}}

    m_bars = [goal_mnv(math.radians(a), math.radians(b)) for a, b in TABLE3]  # (93): exact also for theta2 = 180

    def goal(t):
        return goals[min(int(t / seg + 1e-9), len(goals) - 1)]

    def m_bar(t):
        return m_bars[min(int(t / seg + 1e-9), len(goals) - 1)]

    for plant in plants:
        if plant.vehicle().kind != "swashplateless":
            continue
        rng = _child(seed, "tracking", plant.key)
        h = plant.hover()
        n = size["track_n"]
        x0 = tilted_states(h, np.zeros(n), np.zeros(n), np.ones(n), rng.uniform(0, 2 * math.pi, n))
        run = run_batch(plant, att, x0, seg * len(TABLE3), goal=goal, m_bar=m_bar)
        t, nE = run.res.t, body_axis(run.res.quaternion)
        G = np.array([goal(tt) for tt in t])  # (T, 3)
        err_all = _angle_deg(nE, G[None])
        for s in att:
            idx = run.select(s.key)
            err = err_all[idx]
            for k in range(len(goals)):
                t0, t1 = k * seg, (k + 1) * seg
                sel = (t >= t0 - 1e-12) & (t < t1 - 1e-12)
                st = settling_time(t, err, 5.0, t0, t1)
                out["rows"].append({"plant": plant.key, "controller": s.key, "test": f"waypoint {k + 1}",
                                    "goal_deg": list(TABLE3[k]), "settle": _est(stats.median(st)),
                                    "error_end": _est(stats.mean(err[:, sel][:, -1])),
                                    "error_rms": _est(stats.mean(np.sqrt(_nanmean(err[:, sel] ** 2, axis=1))))})
            out["raw"][f"{plant.key}/{s.key}/waypoint_error"] = err_all[idx[0]]
        out["raw"]["t_waypoints"] = t
        # tilt step: goal axis 20 deg from vertical (azimuth 0; the dynamics are invariant under rotations of
        # the world about e_z, so random spin phases cover the directions), from upright hover
        m = size["step_n"]
        x0 = tilted_states(h, np.zeros(m), np.zeros(m), np.ones(m), rng.uniform(0, 2 * math.pi, m))
        step = math.radians(20.0)
        g = np.array([math.sin(step), 0.0, math.cos(step)])
        r = run_batch(plant, att, x0, size["step_T"], goal=g)
        nE = body_axis(r.res.quaternion)
        prog_all = np.degrees(np.arctan2(nE[..., 0], nE[..., 2]))  # progress along the great circle e_z -> g
        for s in att:
            i = r.select(s.key)
            over = np.maximum(0.0, (np.nanmax(prog_all[i], axis=1) - 20.0) / 20.0 * 100)
            st2 = settling_time(r.res.t, _angle_deg(nE[i], g), SETTLE_DEG)
            out["rows"].append({"plant": plant.key, "controller": s.key, "test": "tilt step 20°",
                                "overshoot_pct": _est(stats.median(over)), "settle": _est(stats.median(st2))})
            out["raw"][f"{plant.key}/{s.key}/step_progress"] = prog_all[i[0]]
        out["raw"]["t_step"] = r.res.t
        # position step for the position-holding LQR: start 1 m away from the reference
        if pos:
            d = rng.uniform(-math.pi, math.pi, m)
            x0p = tilted_states(h, np.zeros(m), np.zeros(m), np.ones(m), rng.uniform(0, 2 * math.pi, m))
            s0 = position(x0p)  # a view: moves the start
            s0[:, 0] -= np.cos(d)
            s0[:, 1] -= np.sin(d)
            r = run_batch(plant, pos, x0p, size["step_T"])
            for s in pos:
                i = r.select(s.key)
                xy = r.res.position[i][:, :, 0:2]
                dist = np.hypot(xy[:, :, 0], xy[:, :, 1])
                along = -(xy[:, :, 0] * np.cos(d)[:, None] + xy[:, :, 1] * np.sin(d)[:, None])  # toward origin is +
                over = np.maximum(0.0, np.nanmax(-along, axis=1)) * 100  # past the reference, % of 1 m
                st = settling_time(r.res.t, dist, 0.05)
                out["rows"].append({"plant": plant.key, "controller": s.key, "test": "position step 1 m",
                                    "overshoot_pct": _est(stats.median(over)), "settle": _est(stats.median(st))})
                out["raw"][f"{plant.key}/{s.key}/position_step"] = dist[0]
    return out


# --------------------------------------------------------------------------- 3. disturbances
def rejection_time(t: np.ndarray, y: np.ndarray, t0: float, frac: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
    """Peak of ``y`` above its value at ``t0`` and the time from ``t0`` until ``frac`` of it is rejected.

    Parameters
    ----------
    t : ndarray (T,) [s]
    y : ndarray (N, T)
    t0 : float
        Disturbance time [s].

    Returns
    -------
    peak : ndarray (N,)
    t_rej : ndarray (N,) [s] (nan if never rejected within the record)
    """
    j0 = int(np.searchsorted(t, t0 - 1e-12))
    base = y[:, max(j0 - 1, 0)]
    yy = y[:, j0:] - base[:, None]
    jp = np.nanargmax(np.where(np.isfinite(yy), yy, -np.inf), axis=1)
    peak = yy[np.arange(y.shape[0]), jp]
    out = np.full(y.shape[0], np.nan)
    for i in range(y.shape[0]):
        below = np.where(yy[i, jp[i]:] <= (1 - frac) * peak[i])[0]
        if below.size:
            out[i] = t[j0 + jp[i] + below[0]] - t[j0]
    return peak, out


@_scenario()
def scenario_disturbance(size: dict, seed: int, plants: Sequence[Plant], specs: Sequence[ControllerSpec]) -> dict:
    """Random torques up to 0.09 N m and one torque impulse up to 26 N m (Bernardes2023 Sim 2; issue #5, 3).
    """
    n, T, t_imp = size["dist_n"], size["dist_T"], 0.5
    out = {"config": {"torque_max": SIM2_TORQUE_MAX, "impulse_max": SIM2_IMPULSE_MAX,
                      "impulse_duration": SIM2_IMPULSE_DURATION, "impulse_time": t_imp, "duration": T,
                      "draws": n, "rejected_fraction": 0.9}, "rows": [], "raw": {}}
    for plant in plants:
        rng = _child(seed, "disturbance", plant.key)
        h = plant.hover()
        ang = rng.uniform(-math.pi, math.pi, n)
        mag = SIM2_IMPULSE_MAX * rng.uniform(0.25, 1.0, n)
        tq = np.stack([mag * np.cos(ang), mag * np.sin(ang), np.zeros(n)], axis=-1)
        x0 = tilted_states(h, np.zeros(n), np.zeros(n), np.ones(n), rng.uniform(0, 2 * math.pi, n))
        dist = Disturbances(torque_max=SIM2_TORQUE_MAX, impulses=((t_imp, tq, SIM2_IMPULSE_DURATION),))
        ss = _specs_for(plant, specs)
        run = run_batch(plant, ss, x0, T, disturbances=dist, rng=_child(seed, "disturbance-noise", plant.key),
                        record_every=2)
        err = np.degrees(run.attitude_error())
        peak, t90 = rejection_time(run.res.t, err, t_imp)
        ok = completed(run.res)
        for s in ss:
            i = run.select(s.key)
            out["rows"].append({"plant": plant.key, "controller": s.key, "completed": _est(stats.proportion(ok[i])),
                                "peak_tilt": _est(stats.median(peak[i])), "t_90": _est(stats.median(t90[i]))})
            out["raw"][f"{plant.key}/{s.key}"] = {"peak": peak[i], "t_90": t90[i], "tilt_first": err[i[0]]}
        out["raw"][f"{plant.key}/t"] = run.res.t
        out["raw"][f"{plant.key}/impulse_Nm"] = mag
    return out


# --------------------------------------------------------------------------- 4. noise and saturation
@_scenario("\n    scales : sequence of float\n        Multiples of the SPEC §5 noise levels [-].")
def scenario_noise(size: dict, seed: int, plants: Sequence[Plant], specs: Sequence[ControllerSpec],
                   scales: Sequence[float] = (1.0, 3.0)) -> dict:
    """Sensor and actuator noise at SPEC §5 levels and x3: tilt RMS and saturation frequency, observed
    vs the covariance prediction (Zhang2019 (47)-(54)) for the LQR (issue #5, 4).

    The position-holding LQR flies here as the discrete LQR + steady-state Kalman filter of the
    covariance analysis (1 kHz); MNV and the attitude-only LQR use the raw noisy measurements.
    """
    n, T, t_skip = size["noise_n"], size["noise_T"], 0.5
    out = {"config": {"scales": list(scales), "base_noise": NoiseModel().as_dict(), "duration": T,
                      "draws": n, "rms_after": t_skip}, "rows": [], "raw": {}}
    for plant in plants:
        v = plant.vehicle()
        h = plant.hover()
        ss = _specs_for(plant, specs)
        for sc in scales:
            nm = NoiseModel().scaled(sc)
            pred = saturation_analysis(v, nm, hover=h)
            design = position_lqr_design(v, h, dt=pred.dt)

            def kalman(p, nm=nm, design=design):
                return discrete_lqr_kalman(design, nm)

            rng = _child(seed, f"noise-x{sc:g}", plant.key)
            x0 = tilted_states(h, np.zeros(n), np.zeros(n), np.ones(n), rng.uniform(0, 2 * math.pi, n))
            run = run_batch(plant, ss, x0, T, sensor=nm.sensor(), actuator=nm.actuator(),
                            rng=rng, controllers={s.key: kalman for s in ss if s.family == "lqr_pos"})
            err = np.degrees(run.attitude_error())
            sel_t = run.res.t >= t_skip
            rms = np.sqrt(_nanmean(err[:, sel_t] ** 2, axis=1))
            ok = completed(run.res)
            n_ctrl = run.res.n_control_steps
            for s in ss:
                i = run.select(s.key)
                cnt = np.asarray(run.res.saturation_count)[i]
                row = {"plant": plant.key, "controller": s.key, "noise_scale": sc,
                       "completed": _est(stats.proportion(ok[i])), "tilt_rms": _est(stats.mean(rms[i])),
                       "sat_observed": _est(stats.proportion(np.r_[np.ones(int(cnt.sum()), bool),
                                                                   np.zeros(int(n_ctrl * i.size - cnt.sum()), bool)])),
                       "sat_steps": int(cnt.sum()), "control_steps": int(n_ctrl * i.size)}
                if s.family == "lqr_pos":
                    row["sat_predicted"] = pred.probability
                    row["log10_sat_predicted"] = pred.log10_p
                    row["sigma_u_predicted"] = [float(x) for x in np.sqrt(np.diag(np.atleast_2d(pred.input_covariance)))] \
                        if hasattr(pred, "input_covariance") else None
                out["rows"].append(row)
    return out


# --------------------------------------------------------------------------- 5. parameter perturbations
@_scenario("\n    rel : float\n        Relative half-width of the uniform perturbation factors [-] (0.2 = ±20 %).")
def scenario_perturbation(size: dict, seed: int, plants: Sequence[Plant], specs: Sequence[ControllerSpec],
                          rel: float = 0.2) -> dict:
    """Recovery from 30 deg with inertia, mass, drag, k_f, h_P perturbed by U(±20 %) (issue #5, 5).

    Each group alone and all together; the controllers keep the nominal model.
    """
    n, T = size["perturb_n"], size["perturb_T"]
    groups = list(PARAMETER_GROUPS) + ["all"]
    out = {"config": {"relative": rel, "groups": [[k, v] for k, v in PARAMETER_GROUPS.items()]
                      + [["all", "all of the above"]], "draws": n,
                      "duration": T, "initial_tilt_deg": 30.0}, "rows": [], "raw": {}}
    for plant in plants:
        v = plant.vehicle()
        h = plant.hover()
        ss = _specs_for(plant, specs)
        vs, x0s = [], []
        for g in groups:  # one stream per group: a group's draws do not depend on the others
            rng = _child(seed, f"perturb-{g}", plant.key)
            vs += perturb_parameters(v, n, rel, rng, tuple(PARAMETER_GROUPS) if g == "all" else (g,))
            x0s.append(tilted_states(h, np.full(n, math.radians(30.0)), rng.uniform(-math.pi, math.pi, n), np.ones(n),
                                     rng.uniform(0, 2 * math.pi, n)))
        run = run_batch(plant, ss, np.concatenate(x0s), T, vehicles=vs)  # all groups in one batch
        met = recovery_metrics(run)
        for s in ss:
            idx = run.select(s.key)
            for j, g in enumerate(groups):
                i = idx[j * n:(j + 1) * n]
                out["rows"].append({"plant": plant.key, "controller": s.key, "group": g,
                                    "success": _est(stats.proportion(met["success"][i])),
                                    "settle": _est(stats.median(met["settle"][i]))})
    return out


# --------------------------------------------------------------------------- 6. spin-angle error
@_scenario()
def scenario_spin_error(size: dict, seed: int, plants: Sequence[Plant], specs: Sequence[ControllerSpec]) -> dict:
    """Constant spin-angle errors psi in [-180, 180] deg and a 25 deg/s drift (BernardesThesis Sim 3-4),
    from a 45 deg tilt; the spin-drift observer (9.36) against the true psi (issue #5, 6).

    A constant-psi run *diverges* when its final tilt exceeds the initial 45 deg (thesis (9.30): the
    MNV spiral decays at a rate proportional to cos psi, so it should diverge for |psi| > 90 deg); it
    *recovers* when the tilt settles below 2 deg.  Drift runs start at 10 and 45 deg; a run is *lost*
    when its tilt first exceeds 60 deg, and ``psi_at_loss`` is 25 deg/s times that time.
    """
    step, n, T = size["psi_step"], size["psi_n"], size["psi_T"]
    psis = np.arange(-180.0, 180.0 + 1e-9, step)
    out = {"config": {"psi_deg": psis, "draws_per_psi": n, "duration": T, "initial_tilt_deg": 45.0,
                      "drift_deg_s": SPIN_DRIFT_DEG_S, "drift_duration": size["drift_T"]}, "rows": [], "raw": {}}
    for plant in plants:
        if plant.vehicle().kind != "swashplateless":
            continue
        rng = _child(seed, "spin", plant.key)
        h = plant.hover()
        psi = np.repeat(psis, n)
        m = psi.size
        x0 = tilted_states(h, np.full(m, math.radians(45.0)), rng.uniform(-math.pi, math.pi, m), np.ones(m),
                           rng.uniform(0, 2 * math.pi, m))
        run = run_batch(plant, specs, x0, T, psi=np.radians(psi))
        met = recovery_metrics(run)
        mvec = run.res.m()
        est = spin_drift_estimate(run.res.t, mvec, np.array([0.0, 0.0, 1.0]), r_min=1e-3)
        win = (run.res.t >= 0.5) & (run.res.t <= 3.0)
        final = met["final_tilt"]
        diverged = ~completed(run.res) | ~(final < 45.0)  # tilt grew: the loop is unstable for this psi
        for s in specs:
            i = run.select(s.key)
            succ = np.array([stats.proportion(met["success"][i][psi == p]).value for p in psis])
            div = np.array([stats.proportion(diverged[i][psi == p]).value for p in psis])
            out["raw"][f"{plant.key}/{s.key}/success"] = succ
            out["raw"][f"{plant.key}/{s.key}/diverged"] = div
            e = est[i][:, win]
            obs = np.degrees(np.angle(_nanmean(np.exp(1j * e), axis=1)))  # circular mean
            out["raw"][f"{plant.key}/{s.key}/observer_deg"] = obs
            bad = np.abs(psis[div > 0])
            rec = psis[succ == 1.0]
            out["rows"].append({"plant": plant.key, "controller": s.key, "test": "constant ψ",
                                "recovered_range_deg": [float(rec.min()), float(rec.max())] if rec.size else None,
                                "smallest_diverging_abs_psi": float(bad.min()) if bad.size else None,
                                "observer_error_deg": _est(stats.median(np.abs(((obs - psi + 180) % 360) - 180)[
                                    (np.abs(psi) <= 60) & np.isfinite(obs)]))})
        out["raw"][f"{plant.key}/psi_deg"] = psi
        # drift: psi = 25 deg/s * t from hover and from a 45 deg tilt
        m2 = 2 * n
        x0d = tilted_states(h, np.r_[np.full(n, math.radians(10.0)), np.full(n, math.radians(45.0))],
                            rng.uniform(-math.pi, math.pi, m2),
                            np.ones(m2), rng.uniform(0, 2 * math.pi, m2))
        rd = run_batch(plant, specs, x0d, size["drift_T"], psi=np.zeros(m2), drift=math.radians(SPIN_DRIFT_DEG_S))
        err = np.degrees(rd.attitude_error())
        for s in specs:
            i = rd.select(s.key)
            # time at which the tilt first exceeds 60 deg (lost), nan if never
            lost = np.array([rd.res.t[np.argmax(e > 60)] if (e > 60).any() else np.nan for e in err[i]])
            out["rows"].append({"plant": plant.key, "controller": s.key, "test": "drift 25°/s",
                                "lost_fraction": _est(stats.proportion(np.isfinite(lost) | ~completed(rd.res)[i])),
                                "t_lost": _est(stats.median(lost)),
                                "psi_at_loss_deg": _est(stats.median(lost * SPIN_DRIFT_DEG_S))})
            out["raw"][f"{plant.key}/{s.key}/drift_tilt"] = err[i[0]]
        out["raw"][f"{plant.key}/t_drift"] = rd.res.t
    return out


# --------------------------------------------------------------------------- 7. gain sweeps
def gain_specs(size: dict) -> list[ControllerSpec]:
    """The gain grid of the fairness sweep: MNV (kappa 0 and 1) over P [1/s] x K_p [N s], LQR over
    roll/pitch [1/rad^2] x input weights [1/N^2] (keys ``gain_P``, ``gain_K``, ``gain_rp``, ``gain_R`` of ``size``)."""
    out = []
    for k in (0, 1):
        for P in size["gain_P"]:
            for K in size["gain_K"]:
                out.append(ControllerSpec(f"mnv_k{k}_P{P:g}_K{K:g}", f"MNV κ={k} P={P:g} K_p={K:g}", "mnv",
                                          kappa=k, P=P, K_p=K))
    for fam in ("lqr_att", "lqr_pos"):
        for rp in size["gain_rp"]:
            for R in size["gain_R"]:
                out.append(ControllerSpec(f"{fam}_q{rp:g}_r{R:g}", f"{fam} Q_φθ={rp:g} R={R:g}", fam,
                                          roll_pitch=rp, input_weight=R))
    return out


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the points not dominated in (x, y), both minimised, sorted by x (nan/inf excluded)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    idx = [i for i in np.lexsort((y, x)) if np.isfinite(x[i]) and np.isfinite(y[i])]  # ties in x: lowest y first
    front, best = [], np.inf
    for i in idx:
        if y[i] < best:
            front.append(int(i))
            best = y[i]
    return np.array(front, dtype=int)


@_scenario()
def scenario_gains(size: dict, seed: int, plants: Sequence[Plant], specs: Sequence[ControllerSpec]) -> dict:
    """Fairness: every gain of :func:`gain_specs` from a 60 deg tilt; settling time vs effort (issue #5, 7).
    """
    grid = gain_specs(size)
    n, T = size["gain_n"], size["gain_T"]
    out = {"config": {"initial_tilt_deg": 60.0, "draws": n, "duration": T, "P": size["gain_P"],
                      "K_p": size["gain_K"], "roll_pitch": size["gain_rp"], "input_weight": size["gain_R"],
                      "table_gains": [s.as_dict() for s in specs]}, "rows": [], "raw": {}}
    for plant in plants:
        if plant.vehicle().kind != "swashplateless":
            continue
        rng = _child(seed, "gains", plant.key)
        x0 = tilted_states(plant.hover(), np.full(n, math.radians(60.0)), rng.uniform(-math.pi, math.pi, n),
                           rng.uniform(0.7, 1.3, n), rng.uniform(0, 2 * math.pi, n))
        all_specs = grid + [s for s in specs if s.key not in {g.key for g in grid}]
        run = run_batch(plant, all_specs, x0, T)
        met = recovery_metrics(run)
        for s in all_specs:
            i = run.select(s.key)
            out["rows"].append({"plant": plant.key, "controller": s.key, "family": s.family,
                                "kappa": s.kappa if s.family == "mnv" else None, **s.as_dict(),
                                "success": _est(stats.proportion(met["success"][i])),
                                "settle": _est(stats.median(met["settle"][i])),
                                "effort": _est(stats.median(met["effort"][i]))})
    return out


SCENARIOS: dict[str, Callable] = {
    "recovery": scenario_recovery, "tracking": scenario_tracking, "disturbance": scenario_disturbance,
    "noise": scenario_noise, "perturbation": scenario_perturbation, "spin_error": scenario_spin_error,
    "gains": scenario_gains,
}


def run_scenarios(names: Sequence[str] | None = None, size: str | dict = "quick", seed: int = 2026,
                  plants: Sequence[str] = ("complete", "reference", "monospinner"),
                  specs: Sequence[ControllerSpec] | None = None, progress: Callable[[str], None] | None = None) -> dict:
    """Run benchmark scenarios.

    Parameters
    ----------
    names : sequence of str, optional
        Keys of :data:`SCENARIOS` (default all, in order).
    size : str or dict
        Key of :data:`SIZES` or a size dict.
    seed : int
        Master seed (same seed -> identical numbers).
    plants : sequence of str
        Keys of :data:`spinlin.studies.benchmark.PLANTS`.
    specs : sequence of ControllerSpec, optional
        Default :func:`spinlin.studies.benchmark.default_specs`.
    progress : callable(str), optional
        Called with the scenario name before it runs.

    Returns
    -------
    dict scenario name -> scenario dict
    """
    names = list(SCENARIOS) if names is None else list(names)
    bad = [k for k in names if k not in SCENARIOS]
    if bad:
        raise BenchmarkError("scenario", bad, f"must be among {list(SCENARIOS)}")
    badp = [k for k in plants if k not in PLANTS]
    if badp:
        raise BenchmarkError("plant", badp, f"must be among {list(PLANTS)}")
    if isinstance(size, str):
        if size not in SIZES:
            raise BenchmarkError("size", size, f"must be among {list(SIZES)}")
        size = SIZES[size]
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise BenchmarkError("seed", seed, "must be an integer >= 0")
    specs = default_specs() if specs is None else list(specs)
    ps = [PLANTS[k] for k in plants]
    out = {}
    for k in names:
        if progress is not None:
            progress(k)
        out[k] = SCENARIOS[k](size, int(seed), ps, specs)
    return out
