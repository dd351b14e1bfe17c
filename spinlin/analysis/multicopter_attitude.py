"""Reduced-attitude linear model (27) of a multicopter about a relaxed hover (SPEC-multicopter §4; Mueller2016
(20)-(27)).

States ``xi = (eta1, eta2, alpha1, alpha2, alpha3 - n . omega_bar)``: the first two components of the desired
primary axis in the control frame C and the body rates in C; inputs ``u`` (N - 1 thrust perturbations holding the
total thrust, ``delta f = T u`` with ``T = [I; -1^T]`` over the working propellers, (25)-(26); one input, the
thrust itself, when a single propeller works).  The rate block and B are complex-step Jacobians of
:func:`spinlin.model.multicopter_dynamics.angular_acceleration` (thrusts held: SPEC-multicopter §4.4, ``J_omega``
and ``J_f``), turned into C.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..model.multicopter import Multicopter
from ..model.multicopter_dynamics import angular_acceleration
from .linearize import LinearModel
from .multicopter_hover import MulticopterHover, checked_hover

__all__ = ["ATTITUDE_STATES", "attitude_model", "control_frame", "input_map"]

#: State names of (27).
ATTITUDE_STATES = ("eta1", "eta2", "alpha1", "alpha2", "alpha3")
_UNITS = ("-", "-", "rad/s", "rad/s", "rad/s")


def control_frame(n: np.ndarray) -> np.ndarray:
    """``C^{CB}`` of (21): the smallest rotation taking the primary axis ``n`` (in B) to ``(0, 0, 1)`` [-].

    ``n . z_B > 0`` by (20), so the rotation is defined; ``C = B`` when ``n = z_B`` (SPEC-multicopter §4.2, §9).
    """
    n = np.asarray(n, dtype=float) / np.linalg.norm(n)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(n, z)
    c = float(n @ z)
    if c <= -1 + 1e-12:
        raise InputError("n", n.tolist(), "must satisfy n . z_B > 0 (primary axis (20))")
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)  # Rodrigues: rotation about n x z by the angle between them


def input_map(n_working: int) -> np.ndarray:
    """``T`` of (25)-(26): ``[I_{N-1}; -1^T]`` for N >= 2 working propellers, ``[[1]]`` for one."""
    if n_working == 1:
        return np.ones((1, 1))
    return np.vstack([np.eye(n_working - 1), -np.ones((1, n_working - 1))])


def attitude_model(mc: Multicopter, hover: MulticopterHover | None = None, *, h: float = 1e-30,
                   axial_inertia: bool = False) -> LinearModel:
    """The reduced-attitude model (27) of ``mc`` about ``hover`` (SPEC-multicopter §4.4).

    Parameters
    ----------
    mc : Multicopter
    hover : MulticopterHover, optional
        The hover linearised about (default: the min-power hover of
        :func:`~spinlin.analysis.multicopter_hover.solve_multicopter_hover`); must satisfy (15), (17) for ``mc``.
    h : float
        Complex-step size [-].
    axial_inertia : bool
        Count the propellers' axial inertia in the effective inertia (motor acceleration relative to the body
        neglected: the paper's wording and Zhang2019's convention; changes a33 by < 1 %).  Default False: thrusts
        held exactly, which reproduces the printed (62)-(66) (SPEC-multicopter §5.3 "Checked").

    Returns
    -------
    LinearModel
        ``states = ATTITUDE_STATES`` (units ``-, -, rad/s, rad/s, rad/s``), ``inputs = ("u1", ...)`` [N],
        ``A`` [1/s], ``B`` [rad/s^2/N]; ``hover`` the MulticopterHover, ``vehicle`` ``mc``; ``notes`` names T.

    Notes
    -----
    Rows 1-2 linearise (23) about ``eta = (0, 0, 1)``, ``alpha = (0, 0, n . omega_bar)``:
    ``eta1' = a3 eta2 - alpha2``, ``eta2' = -a3 eta1 + alpha1``.  Rows 3-5: ``C^{CB} J_omega C^{BC}`` and
    ``C^{CB} J_f T`` with the thrusts held (so ``h`` and the reaction torques do not depend on omega).
    """
    hover = checked_hover(mc, hover)
    if not (isinstance(h, float) and 0 < h <= 1e-6):
        raise InputError("h", h, "complex-step size must be a real number in (0, 1e-6]")
    work = list(mc.working)
    f0 = hover.thrusts[work]
    w0 = hover.omega_B
    nw = len(work)
    # complex-step Jacobians of omega' with respect to omega (3 columns) and the working thrusts (nw columns)
    E = 1j * h * np.eye(3 + nw)
    if not isinstance(axial_inertia, (bool, np.bool_)):
        raise InputError("axial_inertia", axial_inertia, "must be True or False")
    d = angular_acceleration(mc, w0 + E[:, :3], f0 + E[:, 3:], axial_inertia=bool(axial_inertia))
    J = d.imag.T / h
    J_w, J_f = J[:, :3], J[:, 3:]
    R = control_frame(hover.n)
    a3 = float(hover.n @ w0)  # s |omega_bar| = n . omega_bar
    A = np.zeros((5, 5))
    A[0, 1], A[0, 3] = a3, -1.0
    A[1, 0], A[1, 2] = -a3, 1.0
    A[2:, 2:] = R @ J_w @ R.T
    T = input_map(nw)
    B = np.zeros((5, T.shape[1]))
    B[2:] = R @ J_f @ T
    names = tuple(f"u{k + 1}" for k in range(T.shape[1]))
    note = ("u = delta f of the single working propeller (total thrust not held)" if nw == 1 else
            f"delta f = T u over working propellers {[k + 1 for k in work]}, T = [I; -1^T] (total thrust held)")
    return LinearModel(A=A, B=B, states=ATTITUDE_STATES, inputs=names, state_units=_UNITS,
                       input_units=("N",) * len(names), hover=hover, vehicle=mc, notes=(note,))
