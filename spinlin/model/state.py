"""Layout of the 14-entry E-frame state of the nonlinear model (SPEC §2).

``x = (s^E [m], v^E [m/s], q_B^E [-], omega^B [rad/s], f_P [N])``: position and velocity of
the CoM in E, the attitude quaternion (Hamilton, scalar first, body to E), the body rates in B
and the motor (propeller) force.  Every module indexes states through these names instead of
literal slices such as ``x[..., 10:13]``; the accessor functions take any leading batch shape.

:class:`CL` is a different vector: the deviation from hover in the C/L frames of Zhang2019 (32)
plus ``delta f_P`` (13 entries, :func:`spinlin.analysis.frames.to_cl`).  The 12/11-state linear
models keep their own state names (:attr:`spinlin.analysis.linearize.LinearModel.states`).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "N_STATES", "POSITION", "VELOCITY", "QUATERNION", "RATES", "MOTOR", "NAMES", "UNITS",
    "position", "velocity", "quaternion", "rates", "motor_force", "CL",
]

#: Number of entries of the E-frame state.
N_STATES = 14
#: ``s^E`` [m], CoM position in E.
POSITION = slice(0, 3)
#: ``v^E`` [m/s], CoM velocity in E.
VELOCITY = slice(3, 6)
#: ``q_B^E`` [-], unit quaternion, scalar first.
QUATERNION = slice(6, 10)
#: ``omega^B = (p, q, r)`` [rad/s], body rates in B.
RATES = slice(10, 13)
#: ``f_P`` [N], motor force (index, not a slice: ``x[..., MOTOR]`` has no trailing axis).
MOTOR = 13

#: Entry names in order.
NAMES = ("s_x", "s_y", "s_z", "v_x", "v_y", "v_z", "q_w", "q_x", "q_y", "q_z", "p_B", "q_B", "r_B", "f_P")
#: Entry units in order.
UNITS = ("m",) * 3 + ("m/s",) * 3 + ("-",) * 4 + ("rad/s",) * 3 + ("N",)


def position(x: np.ndarray) -> np.ndarray:
    """``s^E`` [m] of states ``x`` (..., 14) -> (..., 3) (a view)."""
    return x[..., POSITION]


def velocity(x: np.ndarray) -> np.ndarray:
    """``v^E`` [m/s] of states ``x`` (..., 14) -> (..., 3) (a view)."""
    return x[..., VELOCITY]


def quaternion(x: np.ndarray) -> np.ndarray:
    """``q_B^E`` [-] of states ``x`` (..., 14) -> (..., 4) (a view)."""
    return x[..., QUATERNION]


def rates(x: np.ndarray) -> np.ndarray:
    """``omega^B`` [rad/s] of states ``x`` (..., 14) -> (..., 3) (a view)."""
    return x[..., RATES]


def motor_force(x: np.ndarray) -> np.ndarray:
    """``f_P`` [N] of states ``x`` (..., 14) -> (...) (a view)."""
    return x[..., MOTOR]


class CL:
    """Layout of the 13-entry C/L deviation from hover: Zhang2019 (32) order plus ``delta f_P``.

    ``(delta s^C [m], delta v^C [m/s], delta phi, delta theta, delta psi [rad], delta p, q, r [rad/s]
    (body rates in C), delta f_P [N])`` (SPEC §1).  Not the E-frame state: use these names only on
    vectors of this layout (:func:`spinlin.analysis.frames.to_cl` / ``from_cl``,
    :func:`spinlin.analysis.linearize.cl_vector_field`); the first 12 entries are the full
    12-state system of Zhang2019 (32).
    """

    #: Number of entries (12-state system + ``delta f_P``).
    N_STATES = 13
    #: ``delta s^C`` [m].
    POSITION = slice(0, 3)
    #: ``delta v^C`` [m/s].
    VELOCITY = slice(3, 6)
    #: ``(delta phi, delta theta, delta psi)`` [rad], ``R^CL = R_x(phi) R_y(theta) R_z(psi)``.
    ANGLES = slice(6, 9)
    #: Roll ``delta phi`` [rad] (index).
    PHI = 6
    #: Pitch ``delta theta`` [rad] (index).
    THETA = 7
    #: Yaw ``delta psi`` [rad] (index).
    PSI = 8
    #: ``delta (p, q, r)`` [rad/s], body rates in C.
    RATES = slice(9, 12)
    #: ``delta f_P`` [N] (index).
    MOTOR = 12
    #: Entry names in order (the first 12 are :data:`spinlin.analysis.linearize.FULL_STATES`).
    NAMES = ("s_x", "s_y", "s_z", "v_x", "v_y", "v_z", "phi", "theta", "psi", "p", "q", "r", "f_P")
    #: Entry units in order.
    UNITS = ("m",) * 3 + ("m/s",) * 3 + ("rad",) * 3 + ("rad/s",) * 3 + ("N",)
