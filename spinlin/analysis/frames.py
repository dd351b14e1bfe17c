"""Conversions between the E-frame 14-state and the C/L coordinates of a hover (SPEC §1).

The L-frame turns about ``z_E`` at ``omega_bar`` and coincides with E at ``t = 0``;
at hover the C-frame coincides with L (``psi_bar = 0``, Zhang2019 Sec. 2.3.1), so
``R^LE(t) = R_z(omega_bar t)`` and ``s^E = R^EC s^C``.
"""

from __future__ import annotations

import numpy as np

from .hover import HoverSolution
from ..model.rotations import Rz, euler_xyz_passive, quat_to_rotmat, rotmat_from_euler_xyz_passive, rotmat_to_quat

__all__ = ["hover_state", "to_cl", "from_cl", "wrap_angle"]


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles [rad] to ``(-pi, pi]``."""
    return np.pi - np.mod(np.pi - np.asarray(a), 2 * np.pi)


def hover_state(hover: HoverSolution, t: float | np.ndarray = 0.0) -> np.ndarray:
    """E-frame 14-state ``(s, v, q, omega^B, f_P)`` of the relaxed hover at time ``t`` [s]."""
    t = np.asarray(t, dtype=float)
    R_EC = np.swapaxes(Rz(hover.omega_bar * t), -1, -2)
    R_EB = R_EC @ hover.R_CB
    s = R_EC @ hover.s_C
    v = R_EC @ hover.v_C
    q = rotmat_to_quat(R_EB)
    shape = t.shape
    w = np.broadcast_to(hover.omega_B, shape + (3,))
    f = np.full(shape + (1,), hover.thrust)
    return np.concatenate([s, v, q, w, f], axis=-1)


def to_cl(hover: HoverSolution, x_E: np.ndarray, t: float | np.ndarray) -> np.ndarray:
    """Deviation from hover in C/L coordinates, Zhang2019 (32) plus ``delta f_P``.

    Parameters
    ----------
    hover : HoverSolution
    x_E : ndarray, shape (..., 14)
        E-frame state ``(s^E [m], v^E [m/s], q_B^E, omega^B [rad/s], f_P [N])``.
    t : float or ndarray, shape (...)
        Time [s] (phase of the L-frame).

    Returns
    -------
    ndarray, shape (..., 13)
        ``(delta s^C, delta v^C, delta phi, delta theta, delta psi (wrapped), delta p, q, r, delta f_P)``.
    """
    x_E = np.asarray(x_E, dtype=float)
    t = np.broadcast_to(np.asarray(t, dtype=float), x_E.shape[:-1])
    R_EB = quat_to_rotmat(x_E[..., 6:10])
    R_CE = hover.R_CB @ np.swapaxes(R_EB, -1, -2)
    R_CL = R_CE @ np.swapaxes(Rz(hover.omega_bar * t), -1, -2)
    ang = euler_xyz_passive(R_CL)
    ang[..., 2] = wrap_angle(ang[..., 2])
    s = np.einsum("...ij,...j->...i", R_CE, x_E[..., 0:3]) - hover.s_C
    v = np.einsum("...ij,...j->...i", R_CE, x_E[..., 3:6]) - hover.v_C
    w = np.einsum("ij,...j->...i", hover.R_CB, x_E[..., 10:13]) - np.array([0.0, 0.0, hover.omega_bar])
    return np.concatenate([s, v, ang, w, x_E[..., 13:14] - hover.thrust], axis=-1)


def from_cl(hover: HoverSolution, x_cl: np.ndarray, t: float | np.ndarray = 0.0) -> np.ndarray:
    """Inverse of :func:`to_cl`: E-frame 14-state from a C/L deviation (12 or 13 entries)."""
    x_cl = np.asarray(x_cl, dtype=float)
    t = np.broadcast_to(np.asarray(t, dtype=float), x_cl.shape[:-1])
    R_CL = rotmat_from_euler_xyz_passive(x_cl[..., 6], x_cl[..., 7], x_cl[..., 8])
    R_CE = R_CL @ Rz(hover.omega_bar * t)
    R_EC = np.swapaxes(R_CE, -1, -2)
    R_EB = R_EC @ hover.R_CB
    s = np.einsum("...ij,...j->...i", R_EC, x_cl[..., 0:3] + hover.s_C)
    v = np.einsum("...ij,...j->...i", R_EC, x_cl[..., 3:6] + hover.v_C)
    w = np.einsum("ji,...j->...i", hover.R_CB, x_cl[..., 9:12] + np.array([0.0, 0.0, hover.omega_bar]))
    df = x_cl[..., 12:13] if x_cl.shape[-1] > 12 else np.zeros(x_cl.shape[:-1] + (1,))
    return np.concatenate([s, v, rotmat_to_quat(R_EB), w, df + hover.thrust], axis=-1)
