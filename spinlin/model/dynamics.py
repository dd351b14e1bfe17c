"""Nonlinear rigid-body + propeller dynamics about the centre of mass (SPEC §2).

State (14, E-frame form) ``x = (s^E[3] m, v^E[3] m/s, q_B^E[4] -, omega^B[3] rad/s, f_P[1] N)``, indexed
through the names of :mod:`spinlin.model.state` (``NAMES``, ``UNITS``, ``POSITION`` ... ``MOTOR``).
Input: fixed-axis ``u = (f_com,)`` [N]; swashplateless ``u = F_com^B`` (thrust vector in B) [N].

Everything here is plain numpy, broadcasts over a leading batch shape and is
complex-safe (so that :mod:`spinlin.analysis.linearize` can use complex-step derivatives).

Notes
-----
Rotation, Zhang2019 (2) / Bernardes2023 (44)::

    (I_B + I_P) w' = r_P x F + s kappa F + tau_d - w x (I_B w + I_P w_PE)

with ``I_P w'_PE ~ I_P w'`` (the motor's own acceleration ``I_Pz Omega'`` is
neglected, SPEC §2), ``I_P = I_Pd (1 - a a^T) + I_Pz a a^T`` turned with the thrust
direction ``a``, ``s = +1`` for a left-handed propeller and the axial propeller rate
``w_PE . a = -s sqrt(f_P/k_f)`` ("inertial", Zhang2019 (3)-(5)) or
``w . a - s sqrt(f_P/k_f)`` ("relative", Bernardes2023 (24)).  Gyro switch:
``"full"`` uses that ``w_PE``; ``"off"`` gives the rotor no axial momentum (``I_Pz``
dropped); ``"reference-code"`` replaces the rotor momentum by ``+J_pz a`` (SPEC §7
item 1: rotor speed missing); ``"wrong-sign"`` flips the rotor's spin sense.
Drag: ``tau_d = -|w| K_d w`` (7) or ``(0, 0, -K_zz r|r|)`` (41).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .rotations import cross as _cross, quat_mul, quat_to_rotmat
from .state import MOTOR, QUATERNION, RATES, VELOCITY
from .vehicle import GRAVITY, Vehicle

__all__ = [
    "ModelParams",
    "G_E",
    "thrust_direction",
    "body_angular_acceleration",
    "state_derivative",
    "angular_momentum_E",
    "kinetic_energy",
]

#: Gravity in E [m/s^2] (SPEC §1, z up).
G_E = np.array([0.0, 0.0, -GRAVITY])


@dataclass(frozen=True, eq=False)
class ModelParams:
    """Vehicle parameters as arrays with an optional leading batch shape.

    Build with :meth:`from_vehicle` or :meth:`from_vehicles`; the string options
    (kind, gyro, thrust speed, drag model) must be shared across the batch.
    """

    kind: str
    gyro: str
    thrust_speed: str
    drag_model: str
    mass: np.ndarray  # (...,) kg
    inertia: np.ndarray  # (..., 3, 3) kg m^2
    r_P: np.ndarray  # (..., 3) m
    n_P: np.ndarray  # (..., 3)
    I_Pd: np.ndarray  # (...,) kg m^2
    I_Pz: np.ndarray  # (...,) kg m^2
    k_f: np.ndarray  # (...,) N s^2
    kappa: np.ndarray  # (...,) m
    K_d: np.ndarray  # (..., 3) N m s^2
    tau_mot: np.ndarray  # (...,) s
    spin_sign: np.ndarray  # (...,) -

    @classmethod
    def from_vehicle(cls, v: Vehicle) -> "ModelParams":
        """Parameters of one vehicle (no batch axis)."""
        return cls.from_vehicles([v], batch=False)

    @classmethod
    def from_vehicles(cls, vehicles: Sequence[Vehicle], batch: bool = True) -> "ModelParams":
        """Stack vehicles along a leading batch axis (shape ``(N, ...)``)."""
        vehicles = list(vehicles)
        if not vehicles:
            raise ValueError("from_vehicles: need at least one vehicle")
        v0 = vehicles[0]
        for key in ("kind", "gyro", "thrust_speed", "drag_model"):
            vals = {getattr(v, key) for v in vehicles}
            if len(vals) > 1:
                raise ValueError(f"from_vehicles: field {key!r} differs across the batch ({sorted(vals)}); it must be shared")

        def st(name):
            a = np.array([np.asarray(getattr(v, name), dtype=float) for v in vehicles])
            return a if batch else a[0]

        return cls(
            kind=v0.kind,
            gyro=v0.gyro,
            thrust_speed=v0.thrust_speed,
            drag_model=v0.drag_model,
            mass=st("mass"),
            inertia=st("inertia"),
            r_P=st("r_P"),
            n_P=st("n_P"),
            I_Pd=st("I_Pd"),
            I_Pz=st("I_Pz"),
            k_f=st("k_f"),
            kappa=st("kappa"),
            K_d=st("K_d"),
            tau_mot=st("tau_mot"),
            spin_sign=np.array([v.spin_sign for v in vehicles]) if batch else np.asarray(v0.spin_sign),
        )


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _mv(M, v):
    return np.einsum("...ij,...j->...i", M, v)


def thrust_direction(params: ModelParams, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Commanded thrust magnitude [N] and unit direction in B from the input ``u``.

    Fixed-axis: ``(u[0], n_P)``; swashplateless: ``(|u|, u/|u|)`` (complex-safe norm; the
    direction of a zero thrust vector is taken as ``n_P``).
    """
    u = np.asarray(u)
    if params.kind == "fixed-axis":
        return u[..., 0], np.broadcast_to(params.n_P, u.shape[:-1] + (3,))
    f = np.sqrt(_dot(u, u))
    pos = np.real(f) > 0
    a = np.where(pos[..., None], u / np.where(pos, f, 1.0)[..., None], params.n_P)  # zero thrust: direction n_P
    return f, a


def _inertia_and_momentum(p: ModelParams, omega, f, a):
    """Total inertia ``I_B + I_P(a)`` and the angular momentum ``h`` on the left of (2).

    ``"off"`` treats the rotor as having no axial angular momentum (``I_Pz`` dropped,
    i.e. ``w_PE . a = 0`` and no ``I_Pz`` in the inertia); this reproduces the
    "without gyro" nutation pair of SPEC §7.  ``"wrong-sign"`` is the full model with
    the rotor turning the same way as the body (the sign error discussed in SPEC §2, §7).
    """
    aa = a[..., :, None] * a[..., None, :]
    I_Pz = 0.0 * p.I_Pz if p.gyro == "off" else p.I_Pz
    I_P = p.I_Pd[..., None, None] * (np.eye(3) - aa) + I_Pz[..., None, None] * aa
    I_tot = p.inertia + I_P
    h = _mv(I_tot, omega)
    if p.gyro in ("full", "wrong-sign"):
        rotor = p.spin_sign * np.sqrt(f / p.k_f)  # signed rotor speed about the thrust axis [rad/s]
        if p.gyro == "wrong-sign":
            rotor = -rotor
        if p.thrust_speed == "inertial":
            axial_extra = -rotor - _dot(omega, a)  # (w_PE - w) . a
        else:
            axial_extra = -rotor
        h = h + (p.I_Pz * axial_extra)[..., None] * a
    elif p.gyro == "reference-code":
        h = h + p.I_Pz[..., None] * a  # SPEC §7 item 1: J_pz (w x r), rotor speed missing
    return I_tot, h


def body_angular_acceleration(params: ModelParams, omega: np.ndarray, f: np.ndarray, a: np.ndarray,
                              tau_ext: np.ndarray | None = None) -> np.ndarray:
    """Angular acceleration ``d omega^B/dt`` [rad/s^2], Zhang2019 (2) / Bernardes2023 (44).

    Parameters
    ----------
    params : ModelParams
        Vehicle parameters (broadcast against the batch shape).
    omega : ndarray, shape (..., 3)
        Body rates ``omega_BE^B`` [rad/s].
    f : ndarray, shape (...)
        Thrust magnitude ``f_P`` [N] (>= 0).
    a : ndarray, shape (..., 3)
        Unit thrust direction in B [-].
    tau_ext : ndarray, shape (..., 3), optional
        External (disturbance) torque about the CoM in B [N m].
    """
    I_tot, h = _inertia_and_momentum(params, omega, f, a)
    p = params
    F = f[..., None] * a
    if p.drag_model == "norm":
        wn = np.sqrt(_dot(omega, omega))
        tau_d = -wn[..., None] * p.K_d * omega
    else:
        r = omega[..., 2]
        zero = np.zeros_like(r)
        tau_d = np.stack([zero, zero, -p.K_d[..., 2] * r * np.sqrt(r * r)], axis=-1)
    tau = _cross(p.r_P, F) + (p.spin_sign * p.kappa)[..., None] * F + tau_d - _cross(omega, h)
    if tau_ext is not None:
        tau = tau + tau_ext
    return np.linalg.solve(I_tot, tau[..., None])[..., 0]


def _applied_thrust(params: ModelParams, f_state, f_cmd):
    tau = params.tau_mot
    lag = tau > 0
    f = np.where(lag, f_state, f_cmd)
    fdot = np.where(lag, (f_cmd - f_state) / np.where(lag, tau, 1.0), 0.0 * f_state)
    return f, fdot


def state_derivative(params: ModelParams, x: np.ndarray, u: np.ndarray, g_E: np.ndarray = G_E,
                     tau_ext: np.ndarray | None = None, force_ext: np.ndarray | None = None,
                     gravity_mirror: bool = False) -> np.ndarray:
    """Time derivative of the 14-state E-frame model (same code for one state or a batch).

    Parameters
    ----------
    params : ModelParams
        Vehicle parameters.
    x : ndarray, shape (..., 14)
        ``(s^E [m], v^E [m/s], q_B^E [-], omega^B [rad/s], f_P [N])``.
    u : ndarray, shape (..., 1) or (..., 3)
        Thrust command [N] (fixed-axis) or commanded thrust vector in B [N].
    g_E : ndarray, shape (3,)
        Gravity in E [m/s^2] (default ``(0, 0, -9.81)``).
    tau_ext : ndarray, shape (..., 3), optional
        Disturbance torque about the CoM in B [N m].
    force_ext : ndarray, shape (..., 3), optional
        Disturbance force in E [N].
    gravity_mirror : bool
        Reproduce SPEC §7 item 2 (gravity in B computed as ``R g^E`` instead of
        ``R^T g^E``); for cross-validation with the reference code only.

    Returns
    -------
    ndarray, shape (..., 14)

    Notes
    -----
    Translation Zhang2019 (1); attitude ``q' = q (x) (0, w)/2`` (Bernardes2023 (50));
    rotation :func:`body_angular_acceleration`; motor lag Zhang2019 (42) when
    ``tau_mot > 0``, otherwise the thrust equals the command and ``f_P' = 0``.
    """
    x = np.asarray(x)
    q = x[..., QUATERNION]
    omega = x[..., RATES]
    f_cmd, a = thrust_direction(params, u)
    f, fdot = _applied_thrust(params, x[..., MOTOR], f_cmd)
    R = quat_to_rotmat(q)
    if gravity_mirror:
        acc = _mv(R, f[..., None] * a / params.mass[..., None] + _mv(R, np.broadcast_to(g_E, a.shape)))
    else:
        acc = _mv(R, f[..., None] * a) / params.mass[..., None] + g_E
    if force_ext is not None:
        acc = acc + force_ext / params.mass[..., None]
    zero = np.zeros_like(omega[..., :1])
    qdot = 0.5 * quat_mul(q, np.concatenate([zero, omega], axis=-1))
    wdot = body_angular_acceleration(params, omega, f, a, tau_ext)
    return np.concatenate([x[..., VELOCITY], acc, qdot, wdot, fdot[..., None]], axis=-1)


def angular_momentum_E(params: ModelParams, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Total angular momentum about the CoM in E [kg m^2/s] (body + propeller, as in (2))."""
    f_cmd, a = thrust_direction(params, u)
    f, _ = _applied_thrust(params, x[..., MOTOR], f_cmd)
    _, h = _inertia_and_momentum(params, x[..., RATES], f, a)
    return _mv(quat_to_rotmat(x[..., QUATERNION]), h)


def kinetic_energy(params: ModelParams, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Kinetic energy [J] of translation plus rotation with the propeller turning with the body."""
    omega = x[..., RATES]
    f_cmd, a = thrust_direction(params, u)
    I_tot, _ = _inertia_and_momentum(params, omega, f_cmd, a)
    v = x[..., VELOCITY]
    return 0.5 * _dot(omega, _mv(I_tot, omega)) + 0.5 * params.mass * _dot(v, v)
