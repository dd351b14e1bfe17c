"""Rotation utilities (SPEC §1): Hamilton quaternions, scalar first, and passive rotations.

All functions accept a leading batch shape ``(...)`` and, where noted, complex
input (for complex-step differentiation).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "cross",
    "skew",
    "quat_mul",
    "quat_to_rotmat",
    "rotmat_to_quat",
    "quat_from_axis_angle",
    "Rx",
    "Ry",
    "Rz",
    "euler_xyz_passive",
    "rotmat_from_euler_xyz_passive",
    "euler123_from_quat",
]


def skew(a: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[a x]`` so that ``skew(a) @ b = a x b`` (shape (..., 3, 3))."""
    a = np.asarray(a)
    z = np.zeros_like(a[..., 0])
    return np.stack(
        [
            np.stack([z, -a[..., 2], a[..., 1]], axis=-1),
            np.stack([a[..., 2], z, -a[..., 0]], axis=-1),
            np.stack([-a[..., 1], a[..., 0], z], axis=-1),
        ],
        axis=-2,
    )


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (broadcast), written out: ``np.cross`` has a large per-call
    overhead for small batches and this form also works for complex (complex-step) arrays."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p (x) q`` of scalar-first quaternions (shape (..., 4))."""
    p = np.asarray(p)
    q = np.asarray(q)
    out = np.empty(np.broadcast_shapes(p.shape, q.shape), dtype=np.result_type(p, q, float))
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out[..., 0] = pw * qw - px * qx - py * qy - pz * qz
    out[..., 1] = pw * qx + px * qw + py * qz - pz * qy
    out[..., 2] = pw * qy - px * qz + py * qw + pz * qx
    out[..., 3] = pw * qz + px * qy - py * qx + pz * qw
    return out


def quat_to_rotmat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix ``R^EB`` of ``q = q_B^E`` (rotates B components into E).

    The quaternion need not be normalised (it is divided by its squared norm).
    """
    q = np.asarray(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    s = 2.0 / (w * w + x * x + y * y + z * z)
    R = np.empty(q.shape[:-1] + (3, 3), dtype=np.result_type(q, float))
    R[..., 0, 0] = 1 - s * (y * y + z * z)
    R[..., 0, 1] = s * (x * y - w * z)
    R[..., 0, 2] = s * (x * z + w * y)
    R[..., 1, 0] = s * (x * y + w * z)
    R[..., 1, 1] = 1 - s * (x * x + z * z)
    R[..., 1, 2] = s * (y * z - w * x)
    R[..., 2, 0] = s * (x * z - w * y)
    R[..., 2, 1] = s * (y * z + w * x)
    R[..., 2, 2] = 1 - s * (x * x + y * y)
    return R


def rotmat_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (scalar first, ``w >= 0``) of a rotation matrix ``R^EB`` (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    batch = R.shape[:-2]
    Rf = R.reshape(-1, 3, 3)
    out = np.empty((Rf.shape[0], 4))
    for i, M in enumerate(Rf):
        tr = np.trace(M)
        cands = np.array([tr, M[0, 0], M[1, 1], M[2, 2]])
        k = int(np.argmax(cands))
        if k == 0:
            w = 0.5 * np.sqrt(1 + tr)
            q = [w, (M[2, 1] - M[1, 2]) / (4 * w), (M[0, 2] - M[2, 0]) / (4 * w), (M[1, 0] - M[0, 1]) / (4 * w)]
        elif k == 1:
            x = 0.5 * np.sqrt(1 + 2 * M[0, 0] - tr)
            q = [(M[2, 1] - M[1, 2]) / (4 * x), x, (M[0, 1] + M[1, 0]) / (4 * x), (M[0, 2] + M[2, 0]) / (4 * x)]
        elif k == 2:
            y = 0.5 * np.sqrt(1 + 2 * M[1, 1] - tr)
            q = [(M[0, 2] - M[2, 0]) / (4 * y), (M[0, 1] + M[1, 0]) / (4 * y), y, (M[1, 2] + M[2, 1]) / (4 * y)]
        else:
            z = 0.5 * np.sqrt(1 + 2 * M[2, 2] - tr)
            q = [(M[1, 0] - M[0, 1]) / (4 * z), (M[0, 2] + M[2, 0]) / (4 * z), (M[1, 2] + M[2, 1]) / (4 * z), z]
        q = np.array(q)
        out[i] = q if q[0] >= 0 else -q
    return out.reshape(batch + (4,))


def quat_from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Quaternion of an active rotation by ``angle`` [rad] about unit ``axis``."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(angle, dtype=float)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def _passive(c, s, i, j):
    one = np.ones_like(c)
    z = np.zeros_like(c)
    M = [[one, z, z], [z, one, z], [z, z, one]]
    M[i][i] = c
    M[j][j] = c
    M[i][j] = s
    M[j][i] = -s
    return np.stack([np.stack(row, axis=-1) for row in M], axis=-2)


def Rx(phi):
    """Passive rotation about x, Zhang2019 (18)."""
    phi = np.asarray(phi)
    return _passive(np.cos(phi), np.sin(phi), 1, 2)


def Ry(theta):
    """Passive rotation about y, Zhang2019 (19)."""
    theta = np.asarray(theta)
    return _passive(np.cos(theta), np.sin(theta), 2, 0)


def Rz(psi):
    """Passive rotation about z, Zhang2019 (20)."""
    psi = np.asarray(psi)
    return _passive(np.cos(psi), np.sin(psi), 0, 1)


def rotmat_from_euler_xyz_passive(phi, theta, psi) -> np.ndarray:
    """``R^CL = R_x(phi) R_y(theta) R_z(psi)``, Zhang2019 (17) (complex-safe)."""
    return Rx(phi) @ Ry(theta) @ Rz(psi)


def euler_xyz_passive(R: np.ndarray) -> np.ndarray:
    """Angles ``(phi, theta, psi)`` [rad] with ``R = R_x(phi) R_y(theta) R_z(psi)`` (Zhang2019 (17)).

    ``phi`` and ``theta`` use only the third column, i.e. gravity seen in C
    (SPEC §1: ``e_z^E`` in C is ``(-sin th, sin phi cos th, cos phi cos th)``).
    """
    R = np.asarray(R, dtype=float)
    theta = -np.arcsin(np.clip(R[..., 0, 2], -1.0, 1.0))
    phi = np.arctan2(R[..., 1, 2], R[..., 2, 2])
    psi = np.arctan2(R[..., 0, 1], R[..., 0, 0])
    return np.stack([phi, theta, psi], axis=-1)


def euler123_from_quat(q: np.ndarray) -> np.ndarray:
    """Euler angles ``(phi, theta, psi)`` of the (1,2,3) sequence from E to B [rad], shape (..., 3).

    The "standard Euler sequence (1,2,3) angles from the E-frame to the B-frame" of the captions of
    Zhang2019 Figs. 8-9: ``R^BE = R_x(phi) R_y(theta) R_z(psi)`` with the passive rotations (18)-(20),
    the form of (17) with E in place of L and B in place of C.  Equivalently the body is turned from
    E actively by ``psi`` about z, then by ``theta`` about the turned y axis, then by ``phi`` about the
    twice-turned x axis (``q = q_z(psi) (x) q_y(theta) (x) q_x(phi)``).  ``phi`` (roll) and ``theta`` (pitch, in
    ``[-pi/2, pi/2]``) come from the third column of ``R^BE``, gravity seen in B.

    Parameters
    ----------
    q : ndarray (..., 4)
        ``q_B^E`` (scalar first; need not be normalised).
    """
    return euler_xyz_passive(np.swapaxes(quat_to_rotmat(np.asarray(q, dtype=float)), -1, -2))
