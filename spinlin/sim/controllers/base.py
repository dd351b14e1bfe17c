"""Controller interface and the thrust-vector -> swashplate mapping (SPEC §4)."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from ...model.actuation import thrust_vector_to_actuator

__all__ = ["Controller", "clamp_flags", "thrust_vector_to_actuator"]


@runtime_checkable
class Controller(Protocol):
    """What :func:`spinlin.sim.simulation.simulate` needs from a controller.

    The package's controllers derive from this class (and so inherit the default
    :meth:`saturation_flags`); any object with the same members works too (``isinstance``
    checks the members; :func:`clamp_flags` also accepts objects without ``saturation_flags``).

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

    def saturation_flags(self, state: Any) -> np.ndarray | None:
        """Members whose last command the controller clamped itself.

        Controllers that limit their own commands (the MNV law, (9.6)) return an (n,) bool
        array; the simulator counts these control periods as saturated, like the actuator
        limits.  The default, for controllers that do not clamp, is None (no flags).

        Parameters
        ----------
        state : Any
            The controller state returned by the last :meth:`command`.

        Returns
        -------
        ndarray (n,) of bool, or None
        """
        return None


def clamp_flags(controller, state: Any) -> np.ndarray | None:
    """The controller's own clamp flags as an (n,) bool array, or None when it reports none.

    Parameters
    ----------
    controller : Controller
        A :class:`Controller` subclass, or any object with its members (one without a
        ``saturation_flags`` method reports none).
    state : Any
        Its state after the last command.

    Returns
    -------
    ndarray (n,) of bool, or None
    """
    method = getattr(controller, "saturation_flags", None)  # structural controllers may omit it
    flags = None if method is None else method(state)
    return None if flags is None else np.asarray(flags, dtype=bool)
