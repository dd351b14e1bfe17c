"""Reduced-attitude tools of Bernardes2023 Sec. 6.1 / BernardesThesis Ch. 8-9.

Middle normal vector ``m`` (54), tilt and body/goal axes, ZYZ angles (89)/(91),
the spin-angle error model (9.21)-(9.22) and the spin-drift observer (9.36).  All functions broadcast over leading axes.
"""

from __future__ import annotations

import math

import numpy as np

from .rotations import quat_mul, quat_to_rotmat

__all__ = [
    "middle_normal_vector",
    "tilt_angle",
    "spin_axis_tilt",
    "body_axis",
    "goal_axis",
    "angle_between",
    "zyz_angles",
    "goal_mnv",
    "spin_error_quaternion",
    "apply_spin_error",
    "spin_drift_estimate",
]

_EZ = np.array([0.0, 0.0, 1.0])


def middle_normal_vector(q: np.ndarray) -> np.ndarray:
    """``m = (n_E + e_z)/|n_E + e_z|`` of ``q = q_B^E`` (Bernardes2023 (54)), shape (..., 3).

    Singular only at ``n_E = -e_z`` (upside down), where the result is NaN.
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    n = np.sqrt(w * w + z * z)
    n = np.sqrt((w * w + x * x + y * y + z * z)) * n
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.stack([x * z + w * y, y * z - w * x, w * w + z * z], axis=-1) / n[..., None]


def tilt_angle(q: np.ndarray) -> np.ndarray:
    """Angle between body ``z`` and ``z_E`` [rad]: the nutation ``theta_2`` of (89)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    c = (w * w + z * z - x * x - y * y) / (w * w + x * x + y * y + z * z)
    return np.arccos(np.clip(c, -1.0, 1.0))


def spin_axis_tilt(n_a_B: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Angle between a body-fixed axis and ``z_E`` [rad], shape (...).

    Parameters
    ----------
    n_a_B : ndarray (3,)
        Unit axis in B [-], e.g. the averaged thrust (spin) axis ``n_a^B`` of the relaxed hover
        (Zhang2019 (9)); ``e_z`` gives :func:`tilt_angle`.
    q : ndarray (..., 4)
        Attitude quaternions ``q_B^E``.
    """
    n_E = np.einsum("...ij,j->...i", quat_to_rotmat(q), n_a_B)
    return np.arccos(np.clip(n_E[..., 2], -1.0, 1.0))


def zyz_angles(q: np.ndarray) -> np.ndarray:
    """``(theta_1, theta_2, theta_s)`` [rad]: precession, nutation and spin (Bernardes2023 (89), (91)).

    ``theta_1`` is the azimuth of the body z-axis in E, i.e. ``n_E = (cos th1 sin th2,
    sin th1 sin th2, cos th2)`` as in (93) and the caption of Fig. 8:
    ``theta_1 = atan2(q_z, q_r) + atan2(-q_x, q_y)``; ``theta_s = 2 atan2(q_z, q_r)`` (91).

    ERRATUM: (89) prints ``theta_1 = atan2(q_z, q_r) - atan2(-q_x, q_y)``, which is the
    body-side rotation of (88) (what (89) calls ``theta_3``); with ``q = q_z(a) q_y(b) q_z(c)``
    the body axis points at azimuth ``a`` and (89) returns ``c``.  The two labels are
    swapped relative to (93); ``theta_s = theta_1 + theta_3`` is unaffected.
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    a = np.arctan2(z, w)
    b = np.arctan2(-x, y)
    th1 = np.angle(np.exp(1j * (a + b)))
    th2 = tilt_angle(q)
    ths = np.angle(np.exp(2j * a))
    return np.stack([th1, th2, ths], axis=-1)


def body_axis(q: np.ndarray) -> np.ndarray:
    """Body z-axis in E, ``n_E = R e_z`` [-], shape (..., 3)."""
    return quat_to_rotmat(q)[..., :, 2]


def goal_axis(theta1: float, theta2: float) -> np.ndarray:
    """Goal body axis ``n_E = (cos th1 sin th2, sin th1 sin th2, cos th2)`` of Bernardes2023 (93) for
    precession ``theta1`` and nutation ``theta2`` [rad] (scalars), shape (3,)."""
    t1, t2 = float(theta1), float(theta2)
    return np.array([math.cos(t1) * math.sin(t2), math.sin(t1) * math.sin(t2), math.cos(t2)])


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit vectors ``a`` and ``b`` [rad] (broadcast over leading axes)."""
    return np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0))


def goal_mnv(theta1: float | np.ndarray, theta2: float | np.ndarray) -> np.ndarray:
    """Goal middle normal vector from precession/nutation (Bernardes2023 (93)-(94)), shape (..., 3)."""
    t1 = np.asarray(theta1, dtype=float)
    t2 = np.asarray(theta2, dtype=float)
    return np.stack([np.cos(t1) * np.sin(t2 / 2), np.sin(t1) * np.sin(t2 / 2), np.cos(t2 / 2) + 0 * t1], axis=-1)


def spin_error_quaternion(psi: np.ndarray) -> np.ndarray:
    """``q_psi = (cos(psi/2), 0, 0, sin(psi/2))`` of a spin-angle measurement error [rad] (BernardesThesis (9.22))."""
    psi = np.asarray(psi, dtype=float)
    zero = np.zeros_like(psi)
    return np.stack([np.cos(psi / 2), zero, zero, np.sin(psi / 2)], axis=-1)


def apply_spin_error(q: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Measured attitude ``q' = q (x) q_psi`` (BernardesThesis (9.21))."""
    return quat_mul(q, spin_error_quaternion(psi))


def spin_drift_estimate(t: np.ndarray, m: np.ndarray, m_bar: np.ndarray, r_min: float = 1e-5) -> np.ndarray:
    """Spin-angle error estimated from the measured ``m`` trajectory (BernardesThesis (9.36)).

    ``psi = atan2(e_z . (dm x dm'), (dm . e_z)(dm' . e_z) - dm . dm')`` with
    ``dm = m - m_bar`` and ``dm'`` from central differences of ``m`` in time.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Times [s].
    m : ndarray, shape (..., T, 3)
        Middle normal vector.
    m_bar : ndarray, shape (3,) or (..., T, 3)
        Goal.
    r_min : float
        Where ``r = |dm_xy| < r_min`` the estimate is undefined (thesis Fig. 9.14, red
        region) and NaN is returned.

    Returns
    -------
    ndarray, shape (..., T)
        Estimated ``psi`` [rad].
    """
    t = np.asarray(t, dtype=float)
    m = np.asarray(m, dtype=float)
    dm = m - m_bar
    dmdot = np.gradient(m, t, axis=-2)
    cross_z = dm[..., 0] * dmdot[..., 1] - dm[..., 1] * dmdot[..., 0]
    cos_part = dm[..., 2] * dmdot[..., 2] - np.sum(dm * dmdot, axis=-1)
    psi = np.arctan2(cross_z, cos_part)
    r = np.hypot(dm[..., 0], dm[..., 1])
    return np.where(r >= r_min, psi, np.nan)
