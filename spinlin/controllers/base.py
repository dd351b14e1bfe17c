"""Controller interface and the thrust-vector -> swashplate mapping (SPEC §4)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

__all__ = ["Controller", "thrust_vector_to_actuator"]


class Controller(Protocol):
    """What :func:`spinlin.simulation.simulate` needs from a controller.

    Attributes
    ----------
    period : float
        Sample period [s]; the command is held (zero-order hold) in between.
    kind : str
        'fixed-axis' (command ``f_com``) or 'swashplateless' (``alpha, beta, Omega``).
    """

    period: float
    kind: str

    def initial_state(self, n: int) -> Any:
        """Internal state for ``n`` vehicles."""

    def command(self, t: float, y: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        """Command from the measured state ``y`` (n, 14) at time ``t`` [s]."""

    # Optional: ``saturation_flags(state) -> (n,) bool`` for controllers that clamp their
    # own commands (the MNV law); the simulator counts them as saturated control periods.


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
