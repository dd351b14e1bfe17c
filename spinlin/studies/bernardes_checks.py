"""Checks of the Bernardes2023 study: the spiral law of BernardesThesis Sec. 9.7 and the Euler–Poincaré model.

Two computations of ``analyses/bernardes2023_simulations.py`` live here (the script renders them):

* **Spiral fit and prediction** (BernardesThesis (9.26)-(9.31), Fig. 9.12).  With a constant spin
  error psi the projection of the middle normal vector ``m`` spirals into the goal: with
  ``r = |m_xy - m̄_xy|`` and ``phi = atan2(Δm_y, Δm_x)`` (9.26), ``a = -d ln r/dt`` and
  ``b = dphi/dt`` are nearly constant and ``atan2(b, a) = psi`` (9.30), so the path is the
  logarithmic spiral (9.31) ``r = r_0 exp(-(phi - phi_0)/tan psi)``.  :func:`spiral_fit` fits
  ``a`` and ``b``; :func:`spiral_prediction` starts (9.31) at the simulated point of a chosen
  time and measures how far the simulated path leaves it.
* **Euler–Poincaré cross-check** (Bernardes2023 (44)-(47)).  :mod:`spinlin.model.euler_poincare`
  writes the dynamics about the main-body origin from the three-body data of Table 1;
  :mod:`spinlin.model.dynamics` works about the CoM (SPEC §2).  :func:`ep_derivative_check`
  compares the accelerations of both at seeded random states and inputs,
  :func:`ep_trajectory_check` integrates both (``scipy.integrate.solve_ivp``) from one state.

Measure of the spiral prediction
--------------------------------
In the log-polar plane ``(phi, ln r)`` (unwrapped phase) the spiral (9.31) through
``(phi_0, ln r_0)`` is the straight line ``cos psi (phi - phi_0) + sin psi ln(r/r_0) = 0``
(unit normal ``(cos psi, sin psi)``; at psi = 0 the line ``phi = phi_0``, the straight path to the
goal).  The signed distance of a simulated sample from that line,

    delta = cos psi (phi - phi_0) + sin psi ln(r / r_0)   [-],

is well conditioned for every ``|psi| < 90°`` and, because ``(phi, ln r)`` are conformal
coordinates of the plane (``|dρ| = r |d(phi, ln r)|``), ``|delta|`` is for small values the
distance from the simulated ``m_xy`` to the predicted spiral divided by the local radius ``r``
(the angle the gap subtends at the goal, in rad).  The foot of the perpendicular maps back to a
point of the predicted spiral on the same winding; its distance from the simulated point,
divided by ``r_0``, is the position error relative to the amplitude of the motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from ..errors import InputError
from ..model import euler_poincare as ep
from ..model.catalogue import bernardes2023
from ..model.dynamics import ModelParams, state_derivative
from ..model.attitude import spin_drift_estimate
from ..model.state import MOTOR, N_STATES, POSITION, QUATERNION, RATES, VELOCITY
from .benchmark import settling_time

__all__ = [
    "spiral_fit",
    "spiral_sweep_metrics",
    "spiral_prediction",
    "predicted_spiral_xy",
    "spiral_prediction_sweep",
    "prediction_summary",
    "sim3_prediction",
    "FIG912_PSI_DEG",
    "FIG912_STARTS",
    "PREDICTION_POS_TOL",
    "PREDICTION_REL_TOL",
    "EP_GYRO_MODES",
    "EPCase",
    "ep_random_cases",
    "ep_derivative_check",
    "ep_trajectory_check",
    "com_gyro_sensitivity",
    "ep_crosscheck",
    "EP_DERIVATIVE_TOL",
]

#: Gravity in E [m/s^2] used by both models of the cross-check (SPEC §1).
_G_E = np.array([0.0, 0.0, -9.81])
#: BernardesThesis Fig. 9.12: psi = 80 deg, (9.31) started at t = 0.002 s (a) and t = 1.25 s (b).
FIG912_PSI_DEG = 80.0
FIG912_STARTS = (0.002, 1.25)
#: "(9.31) follows the path" when the RMS distance from the predicted spiral, divided by the
#: amplitude r_0 of the motion, is at most this (chosen here; the thesis gives no number, only
#: "predict the trajectory very well").
PREDICTION_POS_TOL = 0.05
#: The simulated path "is a logarithmic spiral" when (9.31) with the fitted angle atan2(b, a) keeps the
#: RMS of |delta| (fraction of the local radius) at most this (chosen here).
PREDICTION_REL_TOL = 0.05
#: Relative tolerance of the acceleration cross-check: both models are exact for the same rigid
#: system, so they may differ by round-off only (observed <= 1e-13; tests/test_euler_poincare.py).
EP_DERIVATIVE_TOL = 1e-10


# --------------------------------------------------------------------------- spiral (thesis 9.26-9.31)
def _polar(m: np.ndarray, m_bar_xy=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Radius ``r`` and unwrapped phase ``phi`` [rad] of ``m_xy - m̄_xy`` (BernardesThesis (9.26))."""
    dx = m[:, 0] - m_bar_xy[0]
    dy = m[:, 1] - m_bar_xy[1]
    return np.hypot(dx, dy), np.unwrap(np.arctan2(dy, dx))


def spiral_fit(t, m, t_min: float = 0.3, r_lo: float = 1e-4, r_hi: float = 0.9) -> dict:
    """Slopes ``a = -d ln r/dt`` [1/s] and ``b = d phi/dt`` [rad/s] of the spiral, goal e_z.

    BernardesThesis (9.26)-(9.30): least-squares lines of ``ln r`` and of the unwrapped phase
    ``phi`` of ``m_xy`` against ``t`` [s] over the samples with ``t >= t_min`` and
    ``r_lo < r < r_hi``; ``atan2(b, a)`` [deg] is the spin error of (9.30).  NaN with fewer than
    50 samples.
    """
    r = np.hypot(m[:, 0], m[:, 1])
    phi = np.unwrap(np.arctan2(m[:, 1], m[:, 0]))
    sel = (t >= t_min) & (r > r_lo) & (r < r_hi) & np.isfinite(r)
    if sel.sum() < 50:
        return {"a": float("nan"), "b": float("nan"), "atan2_b_a_deg": float("nan"), "n": int(sel.sum())}
    a = -float(np.polyfit(t[sel], np.log(r[sel]), 1)[0])
    b = float(np.polyfit(t[sel], phi[sel], 1)[0])
    return {"a": a, "b": b, "atan2_b_a_deg": math.degrees(math.atan2(b, a)), "n": int(sel.sum())}


def spiral_sweep_metrics(t, m, tilt_deg, psi_deg, status, settle_deg: float = 5.0) -> list[dict]:
    """Per member of a constant-spin-error batch (BernardesThesis Sim 3): convergence, (9.30) fit, (9.36) median.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Times [s].
    m : ndarray, shape (N, T, 3)
        Middle normal vector [-], goal e_z.
    tilt_deg : ndarray, shape (N, T)
        Tilt of the body axis [deg].
    psi_deg : sequence of float, length N
        Spin error of each member [deg].
    status : sequence of str, length N
        Exit status of each member.
    settle_deg : float
        Tilt band [deg] of the settling time and of "converges".

    Returns
    -------
    list of dict
        ``psi_deg``, ``tilt_end_deg``, ``tilt_min_deg``, ``settle_5deg`` [s] (time until the tilt
        stays below ``settle_deg``), ``converges`` (final tilt below ``settle_deg``, or fitted
        ``a > 0`` and final tilt below the initial one), ``fit`` (:func:`spiral_fit`),
        ``observer_median_deg`` (median of (9.36) over the second half of the run where
        ``r > 1e-3``), ``status``.
    """
    rows = []
    for i, psi in enumerate(psi_deg):
        tilt = tilt_deg[i]
        fit = spiral_fit(t, m[i])
        est = spin_drift_estimate(t, m[i], np.array([0.0, 0.0, 1.0]), r_min=1e-3)
        est_late = est[t >= 0.5 * t[-1]]
        est_late = est_late[np.isfinite(est_late)]
        settle = float(settling_time(t, np.asarray(tilt, dtype=float)[None], settle_deg, 0.0, t[-1] + 1e-9)[0])
        rows.append({"psi_deg": float(psi), "tilt_end_deg": float(tilt[-1]), "tilt_min_deg": float(np.nanmin(tilt)),
                     "settle_5deg": settle,
                     "converges": bool(tilt[-1] < settle_deg or (math.isfinite(fit["a"]) and fit["a"] > 0
                                                                 and tilt[-1] < tilt[0])),
                     "fit": fit,
                     "observer_median_deg": float(np.degrees(np.median(est_late))) if est_late.size else float("nan"),
                     "status": status[i]})
    return rows


def _window(t: np.ndarray, r: np.ndarray, t_start: float, r_lo: float) -> tuple[int, int]:
    """Samples ``[j0, j1)`` from the first ``t >= t_start`` until ``r`` first drops below ``r_lo`` or is NaN."""
    j0 = int(np.searchsorted(t, t_start - 1e-12))
    bad = np.where(~np.isfinite(r[j0:]) | (r[j0:] < r_lo))[0]
    return j0, j0 + (int(bad[0]) if bad.size else len(t) - j0)


def spiral_prediction(t, m, psi: float, t_start: float, r_lo: float = 1e-4, min_samples: int = 20,
                      m_bar_xy=(0.0, 0.0)) -> dict:
    """Deviation of a simulated path of ``m`` from the spiral (9.31) started at its point at ``t_start``.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Times [s], increasing.
    m : ndarray, shape (T, 3)
        Middle normal vector (Bernardes2023 (54)) [-].
    psi : float
        Spin error [rad] put into (9.31), ``|psi| < pi/2``.
    t_start : float
        Time [s] of the starting point ``(r_0, phi_0)``.
    r_lo : float
        The window ends where ``r`` first drops below this [-] (the phase is noise there).
    min_samples : int
        Fewer samples in the window give NaN metrics.
    m_bar_xy : (float, float)
        Goal ``m̄_xy`` [-].

    Returns
    -------
    dict
        ``t_start``, ``t_stop`` [s], ``n``, ``r0``, ``r_end`` [-], ``turns`` (phase swept / 2 pi),
        ``rms_rel``, ``max_rel`` (RMS and max of ``|delta|``, fractions of the local radius) and
        ``rms_pos_r0``, ``max_pos_r0`` (distance to the matched point of the spiral / ``r_0``);
        see the module notes.
    """
    if not abs(psi) < math.pi / 2:
        raise InputError("psi", psi, "(9.31) describes a converging spiral only for |psi| < pi/2 rad")
    t = np.asarray(t, dtype=float)
    r, phi = _polar(np.asarray(m, dtype=float), m_bar_xy)
    j0, j1 = _window(t, r, t_start, r_lo)
    nan = float("nan")
    out = {"t_start": float(t[j0]) if j0 < len(t) else nan, "t_stop": float(t[j1 - 1]) if j1 > j0 else nan,
           "n": j1 - j0}
    if j1 - j0 < min_samples:
        return {**out, **dict.fromkeys(("r0", "r_end", "turns", "rms_rel", "max_rel", "rms_pos_r0", "max_pos_r0"),
                                       nan)}
    r_w, u = r[j0:j1], phi[j0:j1] - phi[j0]
    w = np.log(r_w / r_w[0])
    c, s = math.cos(psi), math.sin(psi)
    delta = c * u + s * w
    # foot of the perpendicular on the line (9.31) -> a point of the predicted spiral
    r_f = r_w[0] * np.exp(w - s * delta)
    ph_f = phi[j0] + u - c * delta
    pos = np.hypot(r_w * np.cos(phi[j0:j1]) - r_f * np.cos(ph_f), r_w * np.sin(phi[j0:j1]) - r_f * np.sin(ph_f))
    return {**out, "r0": float(r_w[0]), "r_end": float(r_w[-1]), "turns": float(u[-1] / (2 * math.pi)),
            "rms_rel": float(np.sqrt(np.mean(delta**2))), "max_rel": float(np.max(np.abs(delta))),
            "rms_pos_r0": float(np.sqrt(np.mean(pos**2)) / r_w[0]), "max_pos_r0": float(np.max(pos) / r_w[0])}


def predicted_spiral_xy(t, m, psi: float, t_start: float, r_lo: float = 1e-4, n: int = 2000,
                        m_bar_xy=(0.0, 0.0)) -> np.ndarray:
    """Points ``m_xy`` [-] of the spiral (9.31) from the simulated point at ``t_start`` down to the window's last ``r``.

    Parametrised as ``r = r_0 exp(-s cos psi)``, ``phi = phi_0 + s sin psi`` (the spiral of (9.29)
    with ``b/a = tan psi``), ``n`` points, shape (n, 2).
    """
    t = np.asarray(t, dtype=float)
    r, phi = _polar(np.asarray(m, dtype=float), m_bar_xy)
    j0, j1 = _window(t, r, t_start, r_lo)
    if j1 - j0 < 2:
        return np.full((0, 2), np.nan)
    r0, r_end = r[j0], float(np.min(r[j0:j1]))
    s_end = math.log(r0 / r_end) / math.cos(psi)
    s = np.linspace(0.0, s_end, n)
    rr, ph = r0 * np.exp(-s * math.cos(psi)), phi[j0] + s * math.sin(psi)
    return np.stack([m_bar_xy[0] + rr * np.cos(ph), m_bar_xy[1] + rr * np.sin(ph)], axis=-1)


def spiral_prediction_sweep(t, m, psi_deg, starts, fit_psi_deg=None, r_lo: float = 1e-4) -> list[dict]:
    """:func:`spiral_prediction` for every member with ``|psi| < 90°`` and every start time.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Times [s].
    m : ndarray, shape (N, T, 3)
        ``m`` of each member [-].
    psi_deg : sequence of float, length N
        True spin error of each member [deg], used in (9.31).
    starts : sequence of float
        Start times [s] (BernardesThesis Fig. 9.12: 0.002 s and 1.25 s).
    fit_psi_deg : sequence of float, optional
        ``atan2(b, a)`` of each member's spiral fit [deg] ((9.30)); adds the metrics of (9.31) with
        this angle in place of psi under ``"fitted"`` (NaN where not finite or ``|.| >= 90°``).

    Returns
    -------
    list of dict
        One row per member and start: ``psi_deg``, ``start``, ``true`` (metrics with psi) and, if
        requested, ``fitted``.
    """
    rows = []
    for i, p in enumerate(psi_deg):
        if not abs(p) < 90.0:
            continue
        for ts in starts:
            row = {"psi_deg": float(p), "start": float(ts),
                   "true": spiral_prediction(t, m[i], math.radians(p), ts, r_lo=r_lo)}
            if fit_psi_deg is not None:
                pf = fit_psi_deg[i]
                row["fitted_psi_deg"] = float(pf)
                row["fitted"] = (spiral_prediction(t, m[i], math.radians(pf), ts, r_lo=r_lo)
                                 if math.isfinite(pf) and abs(pf) < 90.0 else None)
            rows.append(row)
    return rows


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


def _worst(rows: list[dict], variant: str, field: str) -> tuple[float, float]:
    """(psi [deg], value) of the row with the largest finite ``row[variant][field]``; NaNs if none."""
    vals = [(r[variant][field], r["psi_deg"]) for r in rows if r.get(variant) and _finite(r[variant][field])]
    if not vals:
        return float("nan"), float("nan")
    v, p = max(vals)
    return p, v


def _follow_up_to(ok: dict) -> float:
    """Largest |psi| [deg] up to which every psi of ``ok`` (psi -> bool) is True, contiguous from 0; NaN if none."""
    by_abs: dict = {}
    for p, follows in ok.items():
        by_abs.setdefault(abs(p), []).append(follows)
    upto = float("nan")
    for p in sorted(by_abs):
        if not all(by_abs[p]):
            break
        upto = p
    return upto


def prediction_summary(rows: list[dict], metrics: list[dict], tol: float = PREDICTION_POS_TOL) -> dict:
    """Summary of :func:`spiral_prediction_sweep` rows of one plant, per start time.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`spiral_prediction_sweep` (with ``fitted``).
    metrics : list of dict
        :func:`spiral_sweep_metrics` of the same plant (only converging members are counted).
    tol : float
        RMS distance / r_0 [-] up to which (9.31) "follows" the simulated path.

    Returns
    -------
    dict
        ``by_start``: start [s] (as a string key) -> ``n`` (converging psi with a window), ``n_follow``
        (RMS distance / r_0 <= ``tol`` with the true psi), ``follow_up_to_abs_psi`` (largest |psi| [deg]
        up to which every converging ±psi follows), ``worst_pos`` / ``worst_rel`` (psi [deg] and value
        of the largest RMS distance / r_0 and RMS |delta|) and ``fitted_worst_pos`` / ``fitted_worst_rel``
        (the same with the fitted angle); ``later_better`` / ``n_pairs``: converging psi whose RMS distance
        is smaller from the last start than from the first; ``max_fit_offset_deg``: max |atan2(b, a) - psi|.
    """
    conv = {r["psi_deg"] for r in metrics if r["converges"] and abs(r["psi_deg"]) < 90.0}
    rows = [r for r in rows if r["psi_deg"] in conv]
    starts = sorted({r["start"] for r in rows})
    out = {"tol": tol, "by_start": {}}
    for ts in starts:
        sel = [r for r in rows if r["start"] == ts and _finite(r["true"]["rms_pos_r0"])]
        ok = {r["psi_deg"]: r["true"]["rms_pos_r0"] <= tol for r in sel}
        out["by_start"][f"{ts:g}"] = {
            "n": len(sel), "n_follow": int(sum(ok.values())), "follow_up_to_abs_psi": _follow_up_to(ok),
            "worst_pos": _worst(sel, "true", "rms_pos_r0"), "worst_rel": _worst(sel, "true", "rms_rel"),
            "fitted_worst_pos": _worst(sel, "fitted", "rms_pos_r0"), "fitted_worst_rel": _worst(sel, "fitted", "rms_rel")}
    pairs = []
    if len(starts) >= 2:
        first = {r["psi_deg"]: r["true"]["rms_pos_r0"] for r in rows if r["start"] == starts[0]}
        last = {r["psi_deg"]: r["true"]["rms_pos_r0"] for r in rows if r["start"] == starts[-1]}
        pairs = [last[p] < first[p] for p in first if p in last and _finite(first[p]) and _finite(last[p])]
    offs = [abs(r["fit"]["atan2_b_a_deg"] - r["psi_deg"]) for r in metrics
            if r["psi_deg"] in conv and _finite(r["fit"]["atan2_b_a_deg"])]
    out.update({"later_better": int(sum(pairs)), "n_pairs": len(pairs),
                "max_fit_offset_deg": max(offs) if offs else float("nan")})
    return out


def sim3_prediction(runs: dict, psi_deg, metrics: dict, starts=FIG912_STARTS, tol: float = PREDICTION_POS_TOL) -> dict:
    """(9.31) against every converging Sim 3 run of every plant (BernardesThesis Sec. 9.7.4, Fig. 9.12).

    ``runs[plant]`` holds ``t`` (T,) [s] and ``m`` (N, T, 3); ``metrics[plant]`` the rows of
    :func:`spiral_sweep_metrics`.  Returns per plant ``rows`` (:func:`spiral_prediction_sweep` with
    the fitted angle) and ``summary`` (:func:`prediction_summary`), plus ``starts``, ``tol``,
    ``fig912_psi_deg``.
    """
    out = {"starts": list(starts), "tol": tol, "rel_tol": PREDICTION_REL_TOL, "fig912_psi_deg": FIG912_PSI_DEG,
           "plants": {}}
    for key, run in runs.items():
        fit = [r["fit"]["atan2_b_a_deg"] for r in metrics[key]]
        rows = spiral_prediction_sweep(run["t"], run["m"], psi_deg, starts, fit)
        out["plants"][key] = {"rows": rows, "summary": prediction_summary(rows, metrics[key], tol)}
    return out


# --------------------------------------------------------------------------- Euler–Poincaré cross-check
#: CoM-model gyro option -> (EP gyro switch, EP J_pz set to zero).  The CoM model's "off" gives the
#: rotor no axial momentum at all (I_Pz dropped from the inertia), so the EP rotor loses J_pz.
EP_GYRO_MODES = {"full": ("full", False), "off": ("off", True), "reference-code": ("reference-code", False)}


@dataclass(frozen=True, eq=False)
class EPCase:
    """One random state and input of the cross-check.

    Attributes
    ----------
    R_EB : ndarray (3, 3)
        Attitude R_B^E [-]. ``q`` is the same as a unit quaternion (w, x, y, z).
    omega : ndarray (3,)
        Body rates [rad/s].
    v_com_E : ndarray (3,)
        CoM velocity in E [m/s].
    s_com_E : ndarray (3,)
        CoM position in E [m].
    f : float
        Thrust [N]. ``alpha``, ``beta``: rotor-disc inclination and direction [rad] (Bernardes2023 (12)).
    """

    R_EB: np.ndarray
    q: np.ndarray
    omega: np.ndarray
    v_com_E: np.ndarray
    s_com_E: np.ndarray
    f: float
    alpha: float
    beta: float


def ep_random_cases(n: int, seed: int, mass: float) -> list[EPCase]:
    """``n`` seeded random states and inputs.

    Uniform random attitude (normalised Gaussian quaternion), body rates U(-8, 8) rad/s per axis plus
    a spin U(-30, 30) rad/s about z, CoM velocity U(-3, 3) m/s per axis, position N(0, 1) m, thrust
    U(0.5, 1.5) ``mass`` g [N] (``mass`` [kg]), ``alpha`` U(0, 30°), ``beta`` U(-180°, 180°);
    ``numpy.random.default_rng(seed)``.
    """
    if n < 1:
        raise InputError("n", n, "at least one case")
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        omega = rng.uniform(-8.0, 8.0, 3) + np.array([0.0, 0.0, rng.uniform(-30.0, 30.0)])
        out.append(EPCase(R_EB=_rotmat(q), q=q, omega=omega, v_com_E=rng.uniform(-3.0, 3.0, 3),
                          s_com_E=rng.normal(size=3), f=float(rng.uniform(0.5, 1.5) * mass * 9.81),
                          alpha=float(rng.uniform(0.0, math.radians(30.0))), beta=float(rng.uniform(-math.pi, math.pi))))
    return out


def _rotmat(q: np.ndarray) -> np.ndarray:
    """R_B^E of unit quaternions (w, x, y, z) by ``scipy.spatial.transform.Rotation`` (independent of
    :mod:`spinlin.model.rotations`, which the CoM model uses internally)."""
    q = np.asarray(q, dtype=float)
    return Rotation.from_quat(q[..., [1, 2, 3, 0]]).as_matrix()


def _models(gyro: str):
    """(ModelParams of the CoM model, ThreeBodyParams, EP gyro switch) for a CoM gyro option."""
    if gyro not in EP_GYRO_MODES:
        raise InputError("gyro", gyro, f"one of {list(EP_GYRO_MODES)}")
    veh = bernardes2023().replace(gyro=gyro)
    tb = ep.ThreeBodyParams.bernardes2023()
    ep_gyro, no_jpz = EP_GYRO_MODES[gyro]
    if no_jpz:
        tb = tb.replace(J_pz=0.0)
    return ModelParams.from_vehicle(veh), tb, ep_gyro


def _com_state(c: EPCase) -> np.ndarray:
    x = np.zeros(N_STATES)
    x[POSITION], x[VELOCITY], x[QUATERNION], x[RATES], x[MOTOR] = c.s_com_E, c.v_com_E, c.q, c.omega, c.f
    return x


def _ep_accel(tb, ep_gyro: str, c: EPCase, R_EB, omega, v_O) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """EP (46) accelerations at one state, and the CoM acceleration in E that follows from them."""
    wdot, vdot = ep.accelerations(tb, omega, v_O, R_EB, c.f, c.alpha, c.beta, ep.rotor_speed(tb, c.f), ep_gyro, g_E=_G_E)
    return wdot, vdot, ep.com_acceleration_E(tb, R_EB, omega, v_O, wdot, vdot)


def ep_derivative_check(cases: list[EPCase], gyro: str = "full") -> dict:
    """Relative differences of the CoM and angular accelerations, EP (46) against the CoM model.

    Returns ``n``, and ``max``/``median`` of ``|a_EP - a_CoM| / |a_CoM|`` (CoM acceleration in E,
    ``acc_*``) and of ``|omega_dot_EP - omega_dot_CoM| / |omega_dot_CoM|`` (``wdot_*``) [-].
    The thrust vector of the CoM model is ``f r(alpha, beta)`` (Bernardes2023 (19)); the EP rotor
    speed is ``-sqrt(f/k_f)`` (:func:`spinlin.model.euler_poincare.rotor_speed`).
    """
    params, tb, ep_gyro = _models(gyro)
    X = np.array([_com_state(c) for c in cases])
    U = np.array([c.f * ep.thrust_direction(c.alpha, c.beta) for c in cases])
    xd = state_derivative(params, X, U, g_E=_G_E)  # the CoM model is batched
    acc_rel, w_rel = [], []
    for c, d in zip(cases, xd):
        v_O = ep.origin_velocity_B(tb, c.omega, c.R_EB.T @ c.v_com_E)
        wdot, _, a_ep = _ep_accel(tb, ep_gyro, c, c.R_EB, c.omega, v_O)
        acc_rel.append(np.linalg.norm(a_ep - d[VELOCITY]) / np.linalg.norm(d[VELOCITY]))
        w_rel.append(np.linalg.norm(wdot - d[RATES]) / np.linalg.norm(d[RATES]))
    return {"n": len(cases), "acc_max": float(np.max(acc_rel)), "acc_median": float(np.median(acc_rel)),
            "wdot_max": float(np.max(w_rel)), "wdot_median": float(np.median(w_rel))}


def _rot_diff(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """``|R_a^T R_b - I|_F / sqrt 2 = 2 sin(theta/2)`` per sample [rad]: the angle theta of ``R_a^T R_b`` to
    third order, without the round-off of ``acos`` at small angles (2 at theta = 180°)."""
    return np.linalg.norm(np.einsum("...ji,...jk->...ik", Ra, Rb) - np.eye(3), axis=(-2, -1)) / math.sqrt(2.0)


def _integrate(fun, y0, t_eval, rtol):
    sol = solve_ivp(fun, (0.0, float(t_eval[-1])), y0, method="DOP853", t_eval=t_eval, rtol=rtol, atol=rtol)
    if not sol.success:  # pragma: no cover - solver failure is reported, not hidden
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return sol.y.T, int(sol.nfev)


def _com_trajectory(params, c: EPCase, t_eval, rtol):
    u = c.f * ep.thrust_direction(c.alpha, c.beta)
    y, nfev = _integrate(lambda _t, x: state_derivative(params, x, u, g_E=_G_E), _com_state(c), t_eval, rtol)
    return {"s": y[:, POSITION], "v": y[:, VELOCITY], "R": _rotmat(y[:, QUATERNION]), "w": y[:, RATES],
            "nfev": nfev}


def _ep_trajectory(tb, ep_gyro, c: EPCase, t_eval, rtol):
    """Integrate (46)-(47) in (s_O, R, omega, v_O) and return CoM position/velocity in E."""
    c_B = ep.com_offset_B(tb)

    def rhs(_t, y):
        R = y[3:12].reshape(3, 3)
        w, v = y[12:15], y[15:18]
        wdot, vdot, _ = _ep_accel(tb, ep_gyro, c, R, w, v)
        sdot, Rdot = ep.reconstruction(R, w, v)
        return np.concatenate([sdot, Rdot.ravel(), wdot, vdot])

    v_O = ep.origin_velocity_B(tb, c.omega, c.R_EB.T @ c.v_com_E)
    y0 = np.concatenate([c.s_com_E - c.R_EB @ c_B, c.R_EB.ravel(), c.omega, v_O])
    y, nfev = _integrate(rhs, y0, t_eval, rtol)
    R = y[:, 3:12].reshape(-1, 3, 3)
    w, v = y[:, 12:15], y[:, 15:18]
    return {"s": y[:, 0:3] + R @ c_B, "v": np.einsum("nij,nj->ni", R, v + np.cross(w, c_B)), "R": R, "w": w,
            "nfev": nfev}


def _diffs(a: dict, b: dict) -> dict:
    return {"s": np.linalg.norm(a["s"] - b["s"], axis=-1), "v": np.linalg.norm(a["v"] - b["v"], axis=-1),
            "R": _rot_diff(a["R"], b["R"]), "w": np.linalg.norm(a["w"] - b["w"], axis=-1)}


def ep_trajectory_check(case: EPCase, duration: float = 1.0, n_out: int = 201, rtol: float = 1e-12,
                        gyro: str = "full") -> dict:
    """Integrate the EP model (46)-(47) and the CoM model from ``case`` with its input held constant.

    Both with ``solve_ivp`` DOP853 at ``rtol = atol = rtol``.  Two reference scales come with the
    cross-model difference ``ep``: ``solver`` = the CoM model at ``100 rtol`` against ``rtol``
    (the integration error the comparison cannot resolve), and ``gyro_effect`` = the CoM model with
    ``gyro="off"`` (``"full"`` if ``gyro`` is "off") against ``gyro``, integrated at ``1e3 rtol``
    (the size of a physical modelling change, Bernardes2023 (43)).

    Returns
    -------
    dict
        ``t`` (n_out,) [s]; ``ep``, ``solver``, ``gyro_effect``: dicts of per-sample differences
        ``s`` (CoM position, m), ``v`` (CoM velocity in E, m/s), ``R`` (attitude, rad), ``w`` (body
        rates, rad/s); ``scale``: max norm over the trajectory of each quantity (1 for the attitude);
        ``nfev``.
    """
    if not duration > 0:
        raise InputError("duration", duration, "> 0 s")
    params, tb, ep_gyro = _models(gyro)
    t = np.linspace(0.0, duration, n_out)
    com = _com_trajectory(params, case, t, rtol)
    epm = _ep_trajectory(tb, ep_gyro, case, t, rtol)
    loose = _com_trajectory(params, case, t, 100.0 * rtol)
    other = _com_trajectory(_models("off" if gyro != "off" else "full")[0], case, t, 1e3 * rtol)  # a large effect
    scale = {"s": float(np.max(np.linalg.norm(com["s"], axis=-1))), "v": float(np.max(np.linalg.norm(com["v"], axis=-1))),
             "R": 1.0, "w": float(np.max(np.linalg.norm(com["w"], axis=-1)))}
    return {"t": t, "gyro": gyro, "rtol": rtol, "ep": _diffs(epm, com), "solver": _diffs(loose, com),
            "gyro_effect": _diffs(other, com), "scale": scale,
            "nfev": {"com": com["nfev"], "ep": epm["nfev"]}}


def com_gyro_sensitivity(cases: list[EPCase]) -> dict:
    """How much the CoM model's angular acceleration changes with the gyro option (a guard against a vacuous check).

    Returns, per option other than ``"full"``, the ``min`` and ``median`` over ``cases`` of
    ``|omega_dot_option - omega_dot_full| / |omega_dot_full|`` [-] (Bernardes2023 (43)-(44)).
    """
    X = np.array([_com_state(c) for c in cases])
    U = np.array([c.f * ep.thrust_direction(c.alpha, c.beta) for c in cases])
    wd = {g: state_derivative(_models(g)[0], X, U, g_E=_G_E)[:, RATES] for g in EP_GYRO_MODES}
    out = {}
    for g in EP_GYRO_MODES:
        if g != "full":
            rel = np.linalg.norm(wd[g] - wd["full"], axis=-1) / np.linalg.norm(wd["full"], axis=-1)
            out[g] = {"min": float(np.min(rel)), "median": float(np.median(rel))}
    return out


def ep_crosscheck(n_states: int = 200, seed: int = 44, duration: float = 1.0) -> dict:
    """The cross-check shown in the report: accelerations at ``n_states`` seeded random states and
    inputs for every gyro option (:func:`ep_derivative_check`), the gyro sensitivity of the CoM
    model (:func:`com_gyro_sensitivity`) and one trajectory (first case, ``gyro="full"``,
    :func:`ep_trajectory_check`).  ``tol`` is :data:`EP_DERIVATIVE_TOL`."""
    cases = ep_random_cases(n_states, seed, bernardes2023().mass)
    return {"n_states": n_states, "seed": seed, "tol": EP_DERIVATIVE_TOL,
            "derivative": {g: ep_derivative_check(cases, g) for g in EP_GYRO_MODES},
            "gyro_sensitivity": com_gyro_sensitivity(cases),
            "trajectory": ep_trajectory_check(cases[0], duration=duration)}
