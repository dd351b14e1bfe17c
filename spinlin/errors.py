"""Exception types of spinlin.

Every validation error subclasses :class:`ValueError` (as python-control's
``ControlDimension``) so that callers can catch bad input generically.
"""

from __future__ import annotations

__all__ = [
    "SpinlinError",
    "VehicleValidationError",
    "NoHoverSolution",
    "NotStabilizableError",
    "UnknownVehicleError",
]


class SpinlinError(ValueError):
    """Base class of all spinlin input and feasibility errors."""


class VehicleValidationError(SpinlinError):
    """A vehicle parameter violates its rule.

    Parameters
    ----------
    field : str
        Name of the offending parameter.
    value : object
        The value that was given.
    rule : str
        The rule it violates, in words.
    """

    def __init__(self, field: str, value: object, rule: str):
        self.field = field
        self.value = value
        self.rule = rule
        super().__init__(f"vehicle field {field!r} = {value!r}: {rule}")


class UnknownVehicleError(SpinlinError):
    """A name that is neither a catalogue vehicle nor a readable TOML file."""


class NoHoverSolution(SpinlinError):
    """No relaxed-hover solution exists (or none was found); ``reason`` says why."""

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(f"no relaxed hover solution: {reason}")


class NotStabilizableError(SpinlinError):
    """LQR refused: the pair (A, B) has uncontrollable modes with Re(lambda) >= 0.

    Parameters
    ----------
    modes : list of complex
        The offending eigenvalues [1/s].
    """

    def __init__(self, modes, what: str = "system"):
        self.modes = list(modes)
        txt = ", ".join(f"{complex(l).real:+.4g}{complex(l).imag:+.4g}j" for l in self.modes)
        super().__init__(
            f"{what} is not stabilisable: uncontrollable modes with Re >= 0 at {txt}"
        )
