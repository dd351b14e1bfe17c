"""Rotational dynamics of a multicopter with thrusts as inputs (SPEC-multicopter §2.3-§2.7; Mueller2016 (3)-(8)).

Plain numpy, broadcasting over leading batch dimensions and complex-safe (complex-step Jacobians in
:mod:`spinlin.analysis.multicopter_attitude`).

Notes
-----
With the thrust ``f_i`` of working propeller i held, its air-relative speed ``w_i = spin_i sqrt(f_i/kappa_f)``
is fixed, and so is the propeller's inertial spin rate ``w_PiE . z_B = w_i`` (air at rest in E): the axial
propeller inertia then carries the momentum ``I_P w_i z_B`` but does not add to the axial inertia.  Reaction
torque ``tau_i = -spin_i (kappa_tau/kappa_f) f_i`` about ``z_B`` does not depend on the body rates.  (3) becomes

    I_eff w' = sum_i (r_i x z_B) f_i + z_B sum_i tau_i - |w| K_d w - w x (I_eff w + h z_B),
    I_eff = I_B + sum_i I_Pd,i diag(1, 1, 0),  h = sum_i I_P,i w_i.
"""

from __future__ import annotations

import numpy as np

from .multicopter import Multicopter

__all__ = ["angular_acceleration", "air_speeds_from_thrusts"]


def air_speeds_from_thrusts(mc: Multicopter, thrusts: np.ndarray) -> np.ndarray:
    """Signed air-relative speeds ``w_i = spin_i sqrt(f_i / kappa_f)`` [rad/s] of the working propellers.

    Parameters
    ----------
    mc : Multicopter
    thrusts : ndarray, shape (..., n_working)
        Thrusts ``f_i >= 0`` [N] of the working propellers, in index order.
    """
    a = mc.working_arrays()
    return a["spin"] * np.sqrt(np.asarray(thrusts) / a["kappa_f"])


def angular_acceleration(mc: Multicopter, omega: np.ndarray, thrusts: np.ndarray, *,
                         axial_inertia: bool = False) -> np.ndarray:
    """Body angular acceleration ``d omega^B/dt`` [rad/s^2] with the working thrusts as inputs (module Notes).

    Parameters
    ----------
    mc : Multicopter
    omega : ndarray, shape (..., 3)
        Body rates [rad/s].
    thrusts : ndarray, shape (..., n_working)
        Thrusts of the working propellers [N] (>= 0).
    axial_inertia : bool
        Add the propellers' axial inertia ``sum I_P z_B z_B^T`` to the inertia on the left of (3): the
        propellers' acceleration relative to the body neglected, ``I_P w'_PE ~ I_P w'`` (Zhang2019's convention,
        SPEC.md §2; the paper's wording, SPEC-multicopter §4.4 variant).  Default: thrusts held exactly.

    Returns
    -------
    ndarray, shape (..., 3)
    """
    a = mc.working_arrays()
    omega = np.asarray(omega)
    f = np.asarray(thrusts)
    pos = a["position"]
    arm = np.stack([pos[:, 1], -pos[:, 0], np.zeros(len(pos))], axis=-1)  # r_i x z_B
    I_eff = mc.inertia + np.sum(a["I_Pd"]) * np.diag([1.0, 1.0, 0.0])
    w_air = a["spin"] * np.sqrt(f / a["kappa_f"])
    h = np.sum(a["I_P"] * w_air, axis=-1)
    tau_z = np.sum(-a["spin"] * a["kappa_tau"] / a["kappa_f"] * f, axis=-1)
    wn = np.sqrt(np.sum(omega * omega, axis=-1))
    L = omega @ I_eff.T
    L = np.concatenate([L[..., :2], L[..., 2:] + h[..., None]], axis=-1)
    wxL = np.stack([omega[..., 1] * L[..., 2] - omega[..., 2] * L[..., 1],
                    omega[..., 2] * L[..., 0] - omega[..., 0] * L[..., 2],
                    omega[..., 0] * L[..., 1] - omega[..., 1] * L[..., 0]], axis=-1)
    M = f @ arm - wn[..., None] * (omega @ np.asarray(mc.K_d).T) - wxL
    M = np.concatenate([M[..., :2], M[..., 2:] + tau_z[..., None]], axis=-1)
    I_left = I_eff + (np.sum(a["I_P"]) * np.diag([0.0, 0.0, 1.0]) if axial_inertia else 0.0)
    return np.linalg.solve(I_left, M[..., None])[..., 0]
