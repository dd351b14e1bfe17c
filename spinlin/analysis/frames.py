"""Conversions between the E-frame 14-state and the C/L coordinates of a hover (SPEC §1).

The L-frame turns about ``z_E`` at ``omega_bar`` and coincides with E at ``t = 0``;
at hover the C-frame coincides with L (``psi_bar = 0``, Zhang2019 Sec. 2.3.1), so
``R^LE(t) = R_z(omega_bar t)`` and ``s^E = R^EC s^C``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .hover import HoverSolution
from ..errors import InputError
from ..model.rotations import (Rz, euler_xyz_passive, quat_from_axis_angle, quat_mul, quat_to_rotmat,
                               rotmat_from_euler_xyz_passive, rotmat_to_quat)
from ..model.state import CL, MOTOR, POSITION, QUATERNION, RATES, VELOCITY

__all__ = ["hover_state", "to_cl", "from_cl", "wrap_angle", "tilt_attitude", "horizontal_axis", "tilted_states",
           "INITIAL_KEYS", "initial_state"]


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
    R_EB = quat_to_rotmat(x_E[..., QUATERNION])
    R_CE = hover.R_CB @ np.swapaxes(R_EB, -1, -2)
    R_CL = R_CE @ np.swapaxes(Rz(hover.omega_bar * t), -1, -2)
    ang = euler_xyz_passive(R_CL)
    ang[..., 2] = wrap_angle(ang[..., 2])
    s = np.einsum("...ij,...j->...i", R_CE, x_E[..., POSITION]) - hover.s_C
    v = np.einsum("...ij,...j->...i", R_CE, x_E[..., VELOCITY]) - hover.v_C
    w = np.einsum("ij,...j->...i", hover.R_CB, x_E[..., RATES]) - np.array([0.0, 0.0, hover.omega_bar])
    return np.concatenate([s, v, ang, w, x_E[..., MOTOR:MOTOR + 1] - hover.thrust], axis=-1)


def from_cl(hover: HoverSolution, x_cl: np.ndarray, t: float | np.ndarray = 0.0) -> np.ndarray:
    """Inverse of :func:`to_cl`: E-frame 14-state from a C/L deviation (12 or 13 entries)."""
    x_cl = np.asarray(x_cl, dtype=float)
    t = np.broadcast_to(np.asarray(t, dtype=float), x_cl.shape[:-1])
    R_CL = rotmat_from_euler_xyz_passive(x_cl[..., CL.PHI], x_cl[..., CL.THETA], x_cl[..., CL.PSI])
    R_CE = R_CL @ Rz(hover.omega_bar * t)
    R_EC = np.swapaxes(R_CE, -1, -2)
    R_EB = R_EC @ hover.R_CB
    s = np.einsum("...ij,...j->...i", R_EC, x_cl[..., CL.POSITION] + hover.s_C)
    v = np.einsum("...ij,...j->...i", R_EC, x_cl[..., CL.VELOCITY] + hover.v_C)
    w = np.einsum("ji,...j->...i", hover.R_CB, x_cl[..., CL.RATES] + np.array([0.0, 0.0, hover.omega_bar]))
    df = x_cl[..., CL.MOTOR:CL.MOTOR + 1] if x_cl.shape[-1] > CL.MOTOR else np.zeros(x_cl.shape[:-1] + (1,))
    return np.concatenate([s, v, rotmat_to_quat(R_EB), w, df + hover.thrust], axis=-1)


# --------------------------------------------------------------------------- initial states
def tilt_attitude(x: np.ndarray, angle, axis) -> np.ndarray:
    """States ``x`` with the attitude turned actively by ``angle`` about the E-frame ``axis``.

    ``q <- q_tilt (x) q`` with ``q_tilt`` the rotation by ``angle`` [rad] about ``axis`` [-] (a
    direction in E, normalised here); positions, velocities, body rates and motor force are kept.

    Parameters
    ----------
    x : ndarray (..., 14)
        E-frame states.
    angle : float or ndarray (...)
        Tilt angle [rad].
    axis : array_like (3,) or (..., 3)
        Rotation axis in E.

    Returns
    -------
    ndarray (..., 14)
        A tilted copy.
    """
    x = np.array(x, dtype=float)
    x[..., QUATERNION] = quat_mul(quat_from_axis_angle(axis, angle), x[..., QUATERNION])
    return x


def horizontal_axis(azimuth) -> np.ndarray:
    """Horizontal axis ``(-sin a, cos a, 0)`` [-] about which a tilt tips ``z`` towards azimuth ``a`` [rad]."""
    a = np.asarray(azimuth, dtype=float)
    return np.stack([-np.sin(a), np.cos(a), np.zeros_like(a)], axis=-1)


def tilted_states(hover: HoverSolution, tilt: np.ndarray, azimuth: np.ndarray, spin_factor: np.ndarray,
                  spin_angle: np.ndarray) -> np.ndarray:
    """Hover states with the reduced attitude tilted and the angular velocity scaled.

    Parameters
    ----------
    hover : HoverSolution
    tilt : ndarray (N,)
        Rotation of the hover attitude about the horizontal axis ``(-sin a, cos a, 0)`` [rad]
        (:func:`horizontal_axis`; the C-frame z axis tips towards azimuth ``a``; for bernardes2023
        C = B, the body tilt).
    azimuth : ndarray (N,)
        Direction ``a`` of the tilt in E [rad].
    spin_factor : ndarray (N,)
        Angular velocity = factor x hover body rates [-] (e.g. 0.7 ... 1.3 for ±30 %).
    spin_angle : ndarray (N,)
        Phase of the hover spin at the start [rad] (``hover_state`` at ``t = angle/omega_bar``).

    Returns
    -------
    ndarray (N, 14)
    """
    tilt, azimuth, spin_factor, spin_angle = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, float))
                                                                     for a in (tilt, azimuth, spin_factor, spin_angle)))
    x = tilt_attitude(hover_state(hover, spin_angle / hover.omega_bar), tilt, horizontal_axis(azimuth))
    x[:, RATES] *= spin_factor[:, None]
    return x


#: Keyword arguments of :func:`initial_state`: name -> (unit, meaning).
INITIAL_KEYS = {
    "tilt_deg": ("deg", "tilt the hover attitude about the E-frame axis tilt_axis (the spin axis tilts by it)"),
    "tilt_axis": ("x|y", "axis of tilt_deg (default y)"),
    "rate_scale": ("-", "body rates omega = rate_scale * omega_bar (0: at rest; default 1)"),
    "roll_deg": ("deg", "roll deviation delta phi of the C/L frames (Zhang2019 (17))"),
    "pitch_deg": ("deg", "pitch deviation delta theta"),
    "yaw_deg": ("deg", "yaw deviation delta psi"),
    "s_x": ("m", "position deviation in C (also s_y, s_z)"),
    "s_y": ("m", ""), "s_z": ("m", ""),
    "v_x": ("m/s", "velocity deviation in C (also v_y, v_z)"),
    "v_y": ("m/s", ""), "v_z": ("m/s", ""),
    "p": ("rad/s", "body-rate deviation in C (also q, r), added to rate_scale * omega_bar"),
    "q": ("rad/s", ""), "r": ("rad/s", ""),
    "omega_x": ("rad/s", "absolute body rate in B (also omega_y, omega_z); overrides the rates above"),
    "omega_y": ("rad/s", ""), "omega_z": ("rad/s", ""),
    "f_P": ("N", "motor-force deviation (vehicles with motor lag, tau_mot > 0, only)"),
}
_RATE_KEYS = ("p", "q", "r", "rate_scale")
_OMEGA_KEYS = ("omega_x", "omega_y", "omega_z")
_E_AXES = {"x": [1.0, 0.0, 0.0], "y": [0.0, 1.0, 0.0]}


def _check_applicable(changes: dict, vehicle) -> None:
    """Refuse keys that would be silently ignored (InputError naming the key and why)."""
    if all(k in changes for k in _OMEGA_KEYS):
        for k in _RATE_KEYS:
            if k in changes:
                raise InputError(k, changes[k], "omega_x, omega_y and omega_z set every body rate, so this key "
                                 "would be ignored; give one or the other", what="initial state")
    if vehicle is not None and "f_P" in changes and not vehicle.tau_mot > 0:
        raise InputError("f_P", changes["f_P"], f"vehicle {vehicle.name!r} ({vehicle.kind}) has no motor lag "
                         "(tau_mot = 0): its thrust is the command and the motor-force state f_P is ignored",
                         what="initial state")


def initial_state(hover: HoverSolution, *, vehicle=None, **changes: Any) -> np.ndarray:
    """E-frame 14-state at ``t = 0`` from the relaxed hover and changes named by :data:`INITIAL_KEYS`.

    Order: the C/L deviation (positions [m], velocities [m/s], roll/pitch/yaw [deg], rate scale [-]
    and rate deviations [rad/s], motor force [N]) via :func:`from_cl`; then the tilt ``tilt_deg``
    [deg], an active rotation of the attitude about ``e_x`` or ``e_y`` of E (``tilt_axis``, default
    ``"y"``; positions and velocities kept, :func:`tilt_attitude`); then the absolute body rates
    ``omega_x/y/z`` [rad/s].

    Parameters
    ----------
    hover : HoverSolution
    vehicle : Vehicle, optional
        The vehicle of ``hover``; when given, keys that do not apply to it are refused
        (``f_P`` without motor lag, ``tau_mot = 0``, e.g. every swashplateless catalogue vehicle).
    **changes : float (``tilt_axis``: ``"x"`` or ``"y"``)
        See :data:`INITIAL_KEYS`.

    Returns
    -------
    ndarray (14,)

    Raises
    ------
    InputError
        Unknown key, ``tilt_axis`` other than x/y, ``tilt_axis`` without ``tilt_deg``, a key
        that would be ignored (``p``, ``q``, ``r`` or ``rate_scale`` together with all three
        ``omega_x/y/z``; ``f_P`` for a ``vehicle`` without motor lag).
    """
    for k, val in changes.items():
        if k not in INITIAL_KEYS:
            raise InputError(k, val, f"unknown key (keys: {', '.join(INITIAL_KEYS)})", what="initial state")
    _check_applicable(changes, vehicle)
    if changes.get("tilt_axis", "y") not in _E_AXES:
        raise InputError("tilt_axis", changes["tilt_axis"], "must be x or y", what="initial state")
    dev = np.zeros(13)
    for i, k in enumerate(("s_x", "s_y", "s_z", "v_x", "v_y", "v_z")):
        dev[i] = changes.get(k, 0.0)
    dev[6] = math.radians(changes.get("roll_deg", 0.0))
    dev[7] = math.radians(changes.get("pitch_deg", 0.0))
    dev[8] = math.radians(changes.get("yaw_deg", 0.0))
    dev[9] = changes.get("p", 0.0)
    dev[10] = changes.get("q", 0.0)
    dev[11] = changes.get("r", 0.0) + (changes.get("rate_scale", 1.0) - 1.0) * hover.omega_bar
    dev[12] = changes.get("f_P", 0.0)
    x = from_cl(hover, dev, 0.0)
    if "tilt_deg" in changes:
        x = tilt_attitude(x, math.radians(changes["tilt_deg"]), _E_AXES[changes.get("tilt_axis", "y")])
    elif "tilt_axis" in changes:
        raise InputError("tilt_axis", changes["tilt_axis"], "tilt_axis needs tilt_deg", what="initial state")
    for i, k in enumerate(("omega_x", "omega_y", "omega_z")):
        if k in changes:
            x[RATES.start + i] = changes[k]
    return x
