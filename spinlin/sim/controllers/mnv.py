"""Middle-normal-vector (MNV) reduced-attitude controller (Bernardes2023 Sec. 6, BernardesThesis Ch. 8).

Thesis form (default):

* desired rates (8.30)/(8.38): ``w_r = P R^T (m x m_bar) / (|m . m_bar|^kappa (m . m_bar))``
* rate PID (8.32): ``tau_c/h_P = K_p dw + K_d d(dw)/dt + K_i int dw``, ``dw = w_r - w``
* thrust (8.35)-(8.36): ``f_c = (tau_c/h_P) x e_z``, ``f = f_c + k_f Omega^2 e_z``
* limits (9.6): ``alpha = min(atan(|f_c|/(k_f Omega^2)), alpha_max)``, ``beta = atan2(f_y, f_x)``,
  ``gamma' = Omega min(1/sqrt(cos alpha), Lambda)``.

``reference_code=True`` reproduces the public simulator exactly (SPEC §7 item 4):
``w_r = P_code R^T (m x m_bar)/(m . m_bar)`` with ``P_code = m g I`` (thesis kappa = 0),
``tau_c = K_p (w_r - w)``, ``K_p = 0.5``, ``f = tau_c x e_z / h_P + m g e_z``, rotor speed
``sqrt(|f|/k_f)`` clamped to ``[0.8, 1.2] Omega_h``, ``alpha = acos(f_z/|f|)`` clamped to ``[0, 30 deg]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ...model.attitude import middle_normal_vector
from ...model.rotations import cross, quat_to_rotmat
from ...model.state import QUATERNION, RATES
from ...model.vehicle import GRAVITY, Vehicle
from .base import Controller

__all__ = ["MNVController", "GroupedMNV"]

_EZ = np.array([0.0, 0.0, 1.0])
_Q, _W = QUATERNION.start, RATES.start  # plain ints for the compiled row loop


def _unit_goal(m_bar, t: float) -> np.ndarray:
    """Goal ``m_bar`` (vector or callable of ``t`` [s]) at time ``t``, normalised."""
    mb = np.asarray(m_bar(t) if callable(m_bar) else m_bar, dtype=float)
    return mb / np.linalg.norm(mb)


def _attitude_error_B(q: np.ndarray, m_bar: np.ndarray, kappa) -> np.ndarray:
    """``R^T (m x m_bar) / (|m . m_bar|^kappa (m . m_bar))`` of (8.30) [-], shape (n, 3); ``kappa``
    scalar or per member (n,)."""
    m = middle_normal_vector(q)
    R = quat_to_rotmat(q)
    dot = np.sum(m * m_bar, axis=-1)
    err_E = cross(m, m_bar) / (np.abs(dot) ** kappa * dot)[..., None]
    return np.einsum("...ji,...j->...i", R, err_E)  # R^T (.)


def _thesis_actuation(vehicle: Vehicle, Omega: float, Lambda: float, f_c: np.ndarray):
    """(8.36), (9.6): ``alpha = min(atan(|f_c|/(k_f Omega^2)), alpha_max)``, ``beta = atan2(f_y, f_x)``,
    rotor speed ``Omega min(1/sqrt(cos alpha), Lambda)``; returns the command (n, 3) and the clamp flags."""
    f0 = vehicle.k_f * Omega**2
    alpha_raw = np.arctan(np.linalg.norm(f_c, axis=-1) / f0)
    alpha = np.minimum(alpha_raw, vehicle.alpha_max)
    beta = np.arctan2(f_c[..., 1], f_c[..., 0])  # f = f_c + f0 e_z has the same x, y
    ratio = 1.0 / np.sqrt(np.cos(alpha))
    rotor = Omega * np.minimum(ratio, Lambda)
    sat = (alpha_raw > vehicle.alpha_max) | (ratio > Lambda)
    return np.stack([alpha, beta, rotor], axis=-1), sat


def _grouped_rows(y, m_bar, kappa, P, K_p, f0, Omega, Lambda, alpha_max, code, mg, band_lo, band_hi, cmd, sat):
    """:meth:`GroupedMNV.command` row by row: (54), (8.30), (8.32), (8.35)-(8.36), (9.6) written out.

    Hand-written loop (compiled with numba when available) because the numpy form spends ~0.3 ms per
    control period in per-call overhead for a benchmark batch; the numpy form stays the reference
    (``_grouped_numpy``) and tests compare the two.
    """
    mb0, mb1, mb2 = m_bar[0], m_bar[1], m_bar[2]
    for n in range(y.shape[0]):
        qw, qx, qy, qz = y[n, _Q], y[n, _Q + 1], y[n, _Q + 2], y[n, _Q + 3]
        q2 = qw * qw + qx * qx + qy * qy + qz * qz
        nn = np.sqrt(qw * qw + qz * qz) * np.sqrt(q2)
        m0 = (qx * qz + qw * qy) / nn  # (54), as attitude.middle_normal_vector
        m1 = (qy * qz - qw * qx) / nn
        m2 = (qw * qw + qz * qz) / nn
        dot = m0 * mb0 + m1 * mb1 + m2 * mb2
        den = np.abs(dot) ** kappa[n] * dot
        e0 = (m1 * mb2 - m2 * mb1) / den
        e1 = (m2 * mb0 - m0 * mb2) / den
        e2 = (m0 * mb1 - m1 * mb0) / den
        sc = 2.0 / q2  # R^EB of q (rotations.quat_to_rotmat); err_B = R^T e
        b0 = (1 - sc * (qy * qy + qz * qz)) * e0 + sc * (qx * qy + qw * qz) * e1 + sc * (qx * qz - qw * qy) * e2
        b1 = sc * (qx * qy - qw * qz) * e0 + (1 - sc * (qx * qx + qz * qz)) * e1 + sc * (qy * qz + qw * qx) * e2
        tx = K_p[n] * (P[n] * b0 - y[n, _W])  # (8.30), (8.32); the z part drops out of f_c
        ty = K_p[n] * (P[n] * b1 - y[n, _W + 1])
        fx, fy = ty, -tx  # (8.35): f_c = tau x e_z
        fn = np.sqrt(fx * fx + fy * fy)
        cmd[n, 1] = np.arctan2(fy, fx)
        if code[n]:  # the reference code's rotor rule (SPEC §7 item 4): sqrt(|f_c + m g e_z| / k_f) in the band
            alpha_raw = np.arctan(fn / mg)  # = acos(f_z/|f|) of the code
            rotor_raw = np.sqrt(np.sqrt(fn * fn + mg * mg) * Omega * Omega / f0)  # sqrt(|f|/k_f), f0 = k_f Omega^2
            rotor = min(max(rotor_raw, band_lo), band_hi)
            alpha = min(alpha_raw, alpha_max)
            cmd[n, 0] = alpha
            cmd[n, 2] = rotor
            sat[n] = (alpha_raw > alpha_max) or (rotor != rotor_raw)
            continue
        alpha_raw = np.arctan(fn / f0)  # (8.36), (9.6)
        alpha = min(alpha_raw, alpha_max)
        ratio = 1.0 / np.sqrt(np.cos(alpha))
        cmd[n, 0] = alpha
        cmd[n, 2] = Omega * min(ratio, Lambda)
        sat[n] = (alpha_raw > alpha_max) or (ratio > Lambda)


try:  # compiled row loop; numpy fallback otherwise
    import numba

    _grouped_rows = numba.njit(cache=True)(_grouped_rows)
    _HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    _HAVE_NUMBA = False


@dataclass
class MNVController(Controller):
    """MNV controller of order ``kappa`` with rate PID.

    Parameters
    ----------
    vehicle : Vehicle
        Nominal swashplateless vehicle (mass, k_f, alpha_max, rotor band).
    kappa : int
        Controller order of (8.30) (0, 1, ...).
    P : float or ndarray (3, 3)
        Attitude gain [1/s].
    K_p, K_d, K_i : float or ndarray (3, 3)
        Rate-PID gains of (8.32) [N s, N s^2, N] (thesis form: ``tau_c/h_P``).
    Omega : float, optional
        Nominal rotor speed [rad/s]; default ``sqrt(m g / k_f)`` (Bernardes2023 (79)).
        Table 2 lists 945 rad/s, which would give 1.14 m g of thrust.
    Lambda : float
        Rotor-speed ratio limit of (9.6) [-] (1.2).
    h_P : float
        Propeller height used by (8.35) [m] (Bernardes2023 Table 1: 0.083).
    m_bar : ndarray (3,) or callable t -> (3,)
        Goal middle normal vector (default upright ``e_z``).
    period : float
        Control period [s].
    reference_code : bool
        Reproduce SPEC §7 item 4 instead of the thesis form.
    """

    vehicle: Vehicle
    kappa: int = 1
    P: float | np.ndarray = 1.0
    K_p: float | np.ndarray = 0.7
    K_d: float | np.ndarray = 0.0
    K_i: float | np.ndarray = 0.0
    Omega: float | None = None
    Lambda: float = 1.2
    h_P: float = 0.083
    m_bar: np.ndarray | Callable[[float], np.ndarray] = field(default_factory=lambda: _EZ.copy())
    period: float = 1e-3
    reference_code: bool = False

    def __post_init__(self):
        v = self.vehicle
        if v.kind != "swashplateless":
            raise ValueError(f"MNVController needs a swashplateless vehicle, got kind={v.kind!r} ({v.name})")
        if not (isinstance(self.kappa, (int, np.integer)) and self.kappa >= 0):
            raise ValueError(f"MNVController: kappa = {self.kappa!r} must be an integer >= 0 (BernardesThesis (8.20))")
        if not self.period > 0:
            raise ValueError(f"MNVController: period = {self.period!r} must be > 0 s")
        self.kind = "swashplateless"
        self.Omega_h = v.hover_rotor_speed
        if self.Omega is None:
            self.Omega = self.Omega_h
        if self.reference_code:
            self.P = v.mass * GRAVITY
            self.K_p = 0.5
            self.kappa = 0
        self._P = np.broadcast_to(np.asarray(self.P, dtype=float) * (np.eye(3) if np.ndim(self.P) == 0 else 1), (3, 3))
        self._gains = [np.asarray(g, dtype=float) * (np.eye(3) if np.ndim(g) == 0 else 1)
                       for g in (self.K_p, self.K_d, self.K_i)]

    def goal(self, t: float) -> np.ndarray:
        """Goal ``m_bar`` at time ``t`` [s] (unit vector)."""
        return _unit_goal(self.m_bar, t)

    def initial_state(self, n: int):
        return {"prev_dw": np.full((n, 3), np.nan), "int_dw": np.zeros((n, 3)), "saturated": np.zeros(n, dtype=bool)}

    def saturation_flags(self, state) -> np.ndarray:
        """Members whose last command hit the controller's own limits (alpha_max, Lambda / rotor band).

        The MNV law clamps its commands itself ((9.6), SPEC §7 item 4), so the actuator
        model never sees a violation; the simulator counts these flags instead.
        """
        return state["saturated"]

    def desired_rates(self, q: np.ndarray, m_bar: np.ndarray) -> np.ndarray:
        """``omega_r`` of (8.30) with ``omega_s`` dropped (8.38) [rad/s], shape (n, 3)."""
        return _attitude_error_B(q, m_bar, self.kappa) @ self._P.T

    def command(self, t: float, y: np.ndarray, state):
        q = y[..., QUATERNION]
        w = y[..., RATES]
        mb = self.goal(t)
        dw = self.desired_rates(q, mb) - w
        v = self.vehicle
        if self.reference_code:
            tau = dw @ self._gains[0].T
            f = np.cross(tau, _EZ) / self.h_P + v.mass * GRAVITY * _EZ
            fn = np.linalg.norm(f, axis=-1)
            rotor_raw = np.sqrt(fn / v.k_f)
            rotor = np.clip(rotor_raw, v.rotor_speed_band[0] * self.Omega_h, v.rotor_speed_band[1] * self.Omega_h)
            alpha_raw = np.arccos(np.clip(f[..., 2] / fn, -1.0, 1.0))
            alpha = np.clip(alpha_raw, 0.0, np.radians(30.0))
            beta = np.arctan2(f[..., 1], f[..., 0])
            sat = (rotor != rotor_raw) | (alpha != alpha_raw)
            return np.stack([alpha, beta, rotor], axis=-1), {**state, "saturated": sat}
        prev = state["prev_dw"]
        ddw = np.where(np.isnan(prev), 0.0, (dw - np.nan_to_num(prev)) / self.period)
        integ = state["int_dw"] + dw * self.period
        tau_over_h = dw @ self._gains[0].T + ddw @ self._gains[1].T + integ @ self._gains[2].T  # (8.32)
        f_c = cross(tau_over_h, _EZ)  # (8.35)
        cmd, sat = _thesis_actuation(v, self.Omega, self.Lambda, f_c)  # (8.36), (9.6)
        return cmd, {"prev_dw": dw, "int_dw": integ, "saturated": sat}


class GroupedMNV(Controller):
    """``G`` thesis-form MNV controllers (scalar gains, ``K_d = K_i = 0``) flown at once.

    Group ``g`` drives rows ``g per ... (g + 1) per - 1`` of the batch with order ``kappa_g`` and
    gains ``P_g`` [1/s], ``K_p_g`` [N s] — the same law as :class:`MNVController` (thesis form,
    BernardesThesis (8.30), (8.32) with ``K_d = K_i = 0``, (8.35)-(8.36), (9.6)), evaluated for the
    whole batch in one call so that gain sweeps cost one controller evaluation per period.

    Parameters
    ----------
    vehicle : Vehicle
        Nominal swashplateless vehicle.
    gains : sequence of (kappa, P, K_p)
        One entry per group.
    per : int
        Members per group.
    Omega, Lambda, m_bar, period :
        As :class:`MNVController` (shared by the groups).
    code_rotor : sequence of bool, optional
        Per group: command the rotor speed as the reference code does (SPEC §7 item 4:
        ``sqrt(|f_c + m g e_z|/k_f)`` clamped to ``rotor_speed_band`` times the hover speed, from the
        unclamped ``alpha``) instead of (9.6).  With ``kappa = 0``, ``P = m g`` [1/s], ``K_p = 0.5/h_P``
        [N s] such a group is :class:`~spinlin.sim.controllers.mnv_reference.ReferenceMNV` with its
        defaults (the code's gains), up to the code's 1e-5 thresholds.
    """

    def __init__(self, vehicle: Vehicle, gains, per: int, *, Omega: float | None = None, Lambda: float = 1.2,
                 m_bar=None, period: float = 1e-3, code_rotor=None):
        if vehicle.kind != "swashplateless":
            raise ValueError(f"GroupedMNV needs a swashplateless vehicle, got kind={vehicle.kind!r} ({vehicle.name})")
        gains = [(int(k), float(P), float(K)) for k, P, K in gains]
        if not gains:
            raise ValueError("GroupedMNV: gains is empty")
        for k, P, K in gains:
            if k < 0 or not (P > 0 and K > 0):
                raise ValueError(f"GroupedMNV: (kappa, P, K_p) = {(k, P, K)} needs kappa >= 0, P > 0, K_p > 0")
        if not (isinstance(per, (int, np.integer)) and per >= 1):
            raise ValueError(f"GroupedMNV: per = {per!r} must be an integer >= 1")
        if not period > 0:
            raise ValueError(f"GroupedMNV: period = {period!r} must be > 0 s")
        self.vehicle, self.per, self.period, self.kind = vehicle, int(per), float(period), "swashplateless"
        self.kappa = np.repeat([g[0] for g in gains], per).astype(float)
        self.P = np.repeat([g[1] for g in gains], per)
        self.K_p = np.repeat([g[2] for g in gains], per)
        self.Omega = vehicle.hover_rotor_speed if Omega is None else float(Omega)
        self.Lambda = float(Lambda)
        self.m_bar = _EZ.copy() if m_bar is None else m_bar
        code = [False] * len(gains) if code_rotor is None else [bool(c) for c in code_rotor]
        if len(code) != len(gains):
            raise ValueError(f"GroupedMNV: {len(code)} code_rotor flags for {len(gains)} groups")
        self.code_rotor = np.repeat(code, per).astype(np.bool_)
        self._band = (float(vehicle.rotor_speed_band[0] * vehicle.hover_rotor_speed),
                      float(vehicle.rotor_speed_band[1] * vehicle.hover_rotor_speed))

    def initial_state(self, n: int):
        if n != self.P.size:
            raise ValueError(f"GroupedMNV: built for {self.P.size} members, got {n}")
        return {"saturated": np.zeros(n, dtype=bool)}

    def saturation_flags(self, state) -> np.ndarray:
        """Members whose last command hit alpha_max or Lambda ((9.6), as :meth:`MNVController.saturation_flags`)."""
        return state["saturated"]

    def command(self, t: float, y: np.ndarray, state):
        mb = _unit_goal(self.m_bar, t)
        y = np.ascontiguousarray(y, dtype=float)
        cmd = np.empty((y.shape[0], 3))
        sat = np.empty(y.shape[0], dtype=np.bool_)
        _grouped_rows(y, mb, self.kappa, self.P, self.K_p, self.vehicle.k_f * self.Omega**2, self.Omega,
                      self.Lambda, float(self.vehicle.alpha_max), self.code_rotor, float(self.vehicle.mass * GRAVITY),
                      self._band[0], self._band[1], cmd, sat)
        return cmd, {"saturated": sat}

    def _grouped_numpy(self, y: np.ndarray, mb: np.ndarray):
        """The numpy form of :meth:`command` for thesis-rule groups (reference of the compiled row loop)."""
        q, w = y[:, QUATERNION], y[:, RATES]
        err_B = _attitude_error_B(q, mb, self.kappa)
        tau_over_h = self.K_p[:, None] * (self.P[:, None] * err_B - w)  # (8.30), (8.32)
        f_c = cross(tau_over_h, _EZ)  # (8.35)
        cmd, sat = _thesis_actuation(self.vehicle, self.Omega, self.Lambda, f_c)  # (8.36), (9.6)
        return cmd, {"saturated": sat}
