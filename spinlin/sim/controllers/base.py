"""Controller interface and the thrust-vector -> swashplate mapping (SPEC §4)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from ...model.actuation import thrust_vector_to_actuator

__all__ = ["Controller", "thrust_vector_to_actuator"]


class Controller(Protocol):
    """What :func:`spinlin.sim.simulation.simulate` needs from a controller.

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
