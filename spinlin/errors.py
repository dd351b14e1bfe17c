"""Exception types of spinlin.

Every validation error subclasses :class:`ValueError` (as python-control's
``ControlDimension``) so that callers can catch bad input generically.
"""

from __future__ import annotations

__all__ = [
    "SpinlinError",
    "InputError",
    "VehicleValidationError",
    "NoHoverSolution",
    "NotStabilizableError",
    "UnknownVehicleError",
]


class SpinlinError(ValueError):
    """Base class of all spinlin input and feasibility errors."""


class InputError(SpinlinError):
    """An input value violates its rule; names the field, the value and the rule.

    The message is ``"<what> field 'x' = value: rule"`` (``what`` is the subclass's
    :attr:`what`, e.g. ``"vehicle"``); the value is its ``repr``, shortened to
    :attr:`max_value_chars` characters when that is set.

    Parameters
    ----------
    field : str
        Name of the offending parameter.
    value : object
        The value that was given.
    rule : str
        The rule it violates, in words.
    what : str, optional
        Overrides the class's :attr:`what` for this error.
    """

    #: What the field belongs to (first word(s) of the message).
    what: str = "input"
    #: Longest ``repr`` of the value in the message (None: never shortened).
    max_value_chars: int | None = None

    def __init__(self, field: str, value: object, rule: str, *, what: str | None = None):
        self.field = field
        self.value = value
        self.rule = rule
        if what is not None:
            self.what = what
        txt = repr(value)
        n = self.max_value_chars
        if n is not None and len(txt) > n:
            txt = txt[:n - 3] + "..."
        super().__init__(f"{self.what} field {field!r} = {txt}: {rule}")

    def __reduce__(self):  # picklable (process pools) although __init__ takes three arguments
        return _rebuild_input_error, (type(self), self.field, self.value, self.rule, self.what)


def _rebuild_input_error(cls, field, value, rule, what):
    return cls(field, value, rule, what=what)


class VehicleValidationError(InputError):
    """A vehicle parameter violates its rule (``"vehicle field 'mass' = -1.0: must be > 0"``)."""

    what = "vehicle"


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
