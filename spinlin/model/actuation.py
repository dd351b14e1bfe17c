"""Thrust vector <-> swashplate command mapping (Bernardes2023 (19), (24); SPEC §4)."""

from __future__ import annotations

import numpy as np

__all__ = ["thrust_vector_to_actuator"]


def thrust_vector_to_actuator(F_B: np.ndarray, k_f: float) -> np.ndarray:
    """Swashplate command ``(alpha, beta, Omega)`` realising the thrust vector ``F_B`` [N].

    ``alpha = atan2(|F_xy|, F_z)``, ``beta = atan2(F_y, F_x)``, ``Omega = sqrt(|F|/k_f)``
    (Bernardes2023 (19), (24)); limits are applied afterwards by the actuator model.

    Parameters
    ----------
    F_B : ndarray, shape (..., 3)
        Commanded thrust vector in B [N].
    k_f : float
        Thrust coefficient [N s^2].

    Returns
    -------
    ndarray, shape (..., 3)
        ``alpha`` [rad], ``beta`` [rad], ``Omega`` [rad/s].
    """
    F_B = np.asarray(F_B, dtype=float)
    fxy = np.hypot(F_B[..., 0], F_B[..., 1])
    alpha = np.arctan2(fxy, F_B[..., 2])
    beta = np.arctan2(F_B[..., 1], F_B[..., 0])
    rotor = np.sqrt(np.linalg.norm(F_B, axis=-1) / k_f)
    return np.stack([alpha, beta, rotor], axis=-1)
