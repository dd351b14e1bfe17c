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
from .benchmark import (PLANTS, BenchmarkError, ControllerSpec, Plant, build_controller, completed, default_specs,
                        kappa_specs, run_batch, settling_time, tilted_states)
from ..sim.controllers.factory import discrete_lqr_kalman, position_lqr_design
from ..data.published import BERNARDES2023_SIM2, BERNARDES2023_TABLE3
from ..analysis.saturation import NoiseModel, saturation_analysis
from ..sim.simulation import Disturbances
from .scenario_common import (SETTLE_DEG, child as _child, est as _est, nanmean as _nanmean, recovery_metrics,
                              scenario_doc as _scenario, specs_for as _specs_for, summary as _summary,
                              swashplateless)
from .scenario_gains import gain_specs, pareto_front, scenario_gains
from .scenario_perturbation import scenario_perturbation

__all__ = ["SIZES", "SCENARIOS", "run_scenarios", "recovery_metrics", "pareto_front", "gain_specs",
           "scenario_recovery", "scenario_tracking", "scenario_disturbance", "scenario_noise",
           "scenario_perturbation", "scenario_spin_error", "scenario_gains", "SETTLE_DEG"]

TABLE3 = list(BERNARDES2023_TABLE3)  # (theta1, theta2) [deg]
SIM2_TORQUE_MAX = BERNARDES2023_SIM2["torque_max"]  # N m
SIM2_IMPULSE_MAX = BERNARDES2023_SIM2["impulse_max"]  # N m
SIM2_IMPULSE_DURATION = 1e-3  # s (not published: one control period)
SPIN_DRIFT_DEG_S = 25.0  # BernardesThesis Sim. 4

#: Monte Carlo sizes.  "quick" is what ``make report`` runs, "full" the paper-size run, "smoke" the tests.
#: ``plants_<scenario>``: the plants a scenario flies at that size (default all); the quick size drops the
#: reference-code plant where it repeats the complete plant (tracking, noise, perturbation, spin error:
#: the gyro term's effect is measured by recovery and disturbance, which fly both).
SIZES = {
    "smoke": {"recovery_n": 2, "recovery_tilts": [30, 120], "recovery_T": 1.0, "track_seg": 0.4, "track_n": 1,
              "step_n": 2, "step_T": 0.6, "dist_n": 2, "dist_T": 1.5, "noise_n": 2, "noise_T": 0.6,
              "perturb_n": 2, "perturb_T": 1.0, "psi_step": 90, "psi_n": 1, "psi_T": 1.0,
              "gain_kappa": [0, 1], "gain_P": [1.0, 4.0], "gain_K": [0.7, 2.8], "gain_rp": [10.0],
              "gain_R": [1.0, 100.0], "gain_n": 2, "gain_T": 1.0, "gain_extend": 0, "bootstrap": 50,
              "plants_tracking": ["complete"], "plants_noise": ["complete", "monospinner"],
              "plants_spin_error": ["complete"]},
    "quick": {"recovery_n": 16, "recovery_tilts": [10, 30, 60, 90, 120, 150], "recovery_T": 10.0, "track_seg": 8.0,
              "track_n": 16, "step_n": 16, "step_T": 8.0, "dist_n": 16, "dist_T": 8.0, "noise_n": 16, "noise_T": 5.0,
              "perturb_n": 16, "perturb_T": 8.0, "psi_step": 30, "psi_n": 8, "psi_T": 10.0,
              "gain_kappa": [0, 1, 4, 9], "gain_P": [2.0, 4.0, 8.0, 16.0, 32.0, 64.0],
              "gain_K": [0.175, 0.35, 0.7, 1.4, 2.8], "gain_rp": [1.0, 10.0, 100.0, 1000.0],
              "gain_R": [0.001, 0.01, 0.1, 1.0, 10.0, 100.0, 1000.0], "gain_n": 16, "gain_T": 8.0, "gain_extend": 2,
              "bootstrap": 1000, "plants_tracking": ["complete"], "plants_noise": ["complete", "monospinner"],
              "plants_perturbation": ["complete", "monospinner"], "plants_spin_error": ["complete"]},
    "full": {"recovery_n": 40, "recovery_tilts": [10, 30, 60, 90, 120, 150], "recovery_T": 12.0, "track_seg": 8.0,
             "track_n": 40, "step_n": 40, "step_T": 8.0, "dist_n": 100, "dist_T": 10.0, "noise_n": 100, "noise_T": 10.0,
             "perturb_n": 40, "perturb_T": 10.0, "psi_step": 15, "psi_n": 20, "psi_T": 12.0,
             "gain_kappa": [0, 1, 4, 9], "gain_P": [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0],
             "gain_K": [0.175, 0.35, 0.7, 1.4, 2.8, 5.6], "gain_rp": [1.0, 10.0, 100.0, 1000.0],
             "gain_R": [0.001, 0.01, 0.1, 1.0, 10.0, 100.0, 1000.0, 1e4], "gain_n": 40, "gain_T": 10.0,
             "gain_extend": 3, "bootstrap": 2000},
}


def plants_of(size: dict, scenario: str, plants: Sequence[Plant]) -> list[Plant]:
    """The plants of ``plants`` that ``scenario`` flies at ``size`` (key ``plants_<scenario>``, default all;
    all of ``plants`` when none of them is kept, e.g. a run asked for the reference plant alone)."""
    keep = size.get(f"plants_{scenario}")
    kept = list(plants) if keep is None else [p for p in plants if p.key in keep]
    return kept or list(plants)


# --------------------------------------------------------------------------- 1. recovery
def with_kappas(specs: Sequence[ControllerSpec]) -> list[ControllerSpec]:
    """``specs`` with the kappa = 4, 9 MNV (tables' gains) after the last table-gain MNV, when ``specs`` has MNV."""
    specs = list(specs)
    keys = {s.key for s in specs}
    extra = [s for s in kappa_specs() if s.key not in keys]
    mnv = [i for i, s in enumerate(specs) if s.family == "mnv" and not s.code_rotor]
    if not mnv or not extra:
        return specs
    return specs[:mnv[-1] + 1] + extra + specs[mnv[-1] + 1:]


@_scenario()
def scenario_recovery(size: dict, seed: int, plants: Sequence[Plant], specs: Sequence[ControllerSpec]) -> dict:
    """Recovery from tilts 10..150 deg in random directions with a ±30 % spin-rate error (issue #5, 1).

    Besides ``specs``, MNV with the tables' gains flies at the orders kappa = 4 and 9 of BernardesThesis
    Fig. 8.1 (:func:`spinlin.studies.benchmark.kappa_specs`).
    """
    specs = with_kappas(specs)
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

    for plant in plants_of(size, "tracking", plants):
        if not swashplateless(plant):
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
        # tilt step (attitude controllers): goal axis 20 deg from vertical (azimuth 0; the dynamics are
        # invariant under rotations of the world about e_z, so random spin phases cover the directions), from
        # upright hover; position step (position-holding LQR): start 1 m from the reference in a random
        # direction.  One batch: every controller starts 1 m off, which the attitude controllers (no
        # position feedback) do not see.
        m = size["step_n"]
        d = rng.uniform(-math.pi, math.pi, m)
        x0 = tilted_states(h, np.zeros(m), np.zeros(m), np.ones(m), rng.uniform(0, 2 * math.pi, m))
        s0 = position(x0)  # a view: moves the start
        s0[:, 0] -= np.cos(d)
        s0[:, 1] -= np.sin(d)
        step = math.radians(20.0)
        g = np.array([math.sin(step), 0.0, math.cos(step)])
        r = run_batch(plant, att + pos, x0, size["step_T"], goal=g,
                      controllers={s.key: (lambda p, s=s: build_controller(s, p, period=p.ctrl_period)) for s in pos})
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
        if pos:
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
    for plant in plants_of(size, "noise", plants):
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
                      "drift_deg_s": SPIN_DRIFT_DEG_S, "drift_duration": T, "drift_draws": 2 * n},
           "rows": [], "raw": {}}
    for plant in plants_of(size, "spin_error", plants):
        if not swashplateless(plant):
            continue
        rng = _child(seed, "spin", plant.key)
        h = plant.hover()
        psi = np.repeat(psis, n)
        m = psi.size
        x0 = tilted_states(h, np.full(m, math.radians(45.0)), rng.uniform(-math.pi, math.pi, m), np.ones(m),
                           rng.uniform(0, 2 * math.pi, m))
        # drift: psi = 25 deg/s * t from a 10 and a 45 deg tilt, in the same batch (per-draw drift rate)
        m2 = 2 * n
        x0d = tilted_states(h, np.r_[np.full(n, math.radians(10.0)), np.full(n, math.radians(45.0))],
                            rng.uniform(-math.pi, math.pi, m2), np.ones(m2), rng.uniform(0, 2 * math.pi, m2))
        run = run_batch(plant, specs, np.concatenate([x0, x0d]), T, psi=np.radians(np.r_[psi, np.zeros(m2)]),
                        drift=np.r_[np.zeros(m), np.full(m2, math.radians(SPIN_DRIFT_DEG_S))])
        met = recovery_metrics(run)
        mvec = run.res.m()
        est = spin_drift_estimate(run.res.t, mvec, np.array([0.0, 0.0, 1.0]), r_min=1e-3)
        win = (run.res.t >= 0.5) & (run.res.t <= 3.0)
        final = met["final_tilt"]
        diverged = ~completed(run.res) | ~(final < 45.0)  # tilt grew: the loop is unstable for this psi
        err = np.degrees(run.attitude_error())
        for s in specs:
            i_all = run.select(s.key)
            i, idr = i_all[:m], i_all[m:]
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
            # time at which the tilt first exceeds 60 deg (lost), nan if never
            lost = np.array([run.res.t[np.argmax(e > 60)] if (e > 60).any() else np.nan for e in err[idr]])
            out["rows"].append({"plant": plant.key, "controller": s.key, "test": "drift 25°/s",
                                "lost_fraction": _est(stats.proportion(np.isfinite(lost) | ~completed(run.res)[idr])),
                                "t_lost": _est(stats.median(lost)),
                                "psi_at_loss_deg": _est(stats.median(lost * SPIN_DRIFT_DEG_S))})
            out["raw"][f"{plant.key}/{s.key}/drift_tilt"] = err[idr[0]]
        out["raw"][f"{plant.key}/psi_deg"] = psi
        out["raw"][f"{plant.key}/t_drift"] = run.res.t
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
