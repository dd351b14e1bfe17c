"""Exception types of spinlin.

Every validation error subclasses :class:`ValueError` (as python-control's
``ControlDimension``) so that callers can catch bad input generically.
"""

from __future__ import annotations

import reprlib

__all__ = [
    "SpinlinError",
    "InputError",
    "VehicleValidationError",
    "NoHoverSolution",
    "InfeasibleHover",
    "NotStabilizableError",
    "UnknownVehicleError",
    "short_repr",
]

#: Default bound on the ``repr`` of a value quoted in an error message [characters].
MAX_VALUE_CHARS = 200


def short_repr(value: object, max_chars: int | None = MAX_VALUE_CHARS) -> str:
    """One-line ``repr`` of ``value`` of at most ``max_chars`` characters (None: unbounded).

    Containers are summarised without building their full ``repr`` (at most 16 items per
    level, 4 levels deep: a 2-million-element list or a 2000-level nesting costs nothing and
    reads ``[1.0, 1.0, ..., ...]`` / ``[[[[...]]]]``); small values read as ``repr``.
    Line breaks (numpy's matrix layout) are folded into single spaces.

    Parameters
    ----------
    value : object
        Value to quote.
    max_chars : int or None
        Longest result; longer text is cut and ends in ``...``.

    Returns
    -------
    str
    """
    if max_chars is None:
        txt = repr(value)
    else:
        r = reprlib.Repr()
        r.maxlevel = 4
        r.maxtuple = r.maxlist = r.maxarray = r.maxdict = r.maxset = r.maxfrozenset = r.maxdeque = 16
        r.maxstring = r.maxother = r.maxlong = max(max_chars - 8, 8)  # reprlib's own cut, inside the final one
        try:
            txt = r.repr(value)
        except Exception:  # noqa: BLE001 - a broken __repr__ must not hide the error being reported
            txt = f"<{type(value).__name__}>"
    if "\n" in txt:
        txt = " ".join(txt.split())
    if max_chars is not None and len(txt) > max_chars:
        txt = txt[:max_chars - 3] + "..."
    return txt


class SpinlinError(ValueError):
    """Base class of all spinlin input and feasibility errors."""


class InputError(SpinlinError):
    """An input value violates its rule; names the field, the value and the rule.

    The message is ``"<what> field 'x' = value: rule"`` (``what`` is the subclass's
    :attr:`what`, e.g. ``"vehicle"``); the value is its one-line ``repr`` (:func:`short_repr`),
    at most :attr:`max_value_chars` characters, and the field name is bounded likewise (it may
    come from a file: an unknown TOML key).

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
    max_value_chars: int | None = MAX_VALUE_CHARS

    def __init__(self, field: str, value: object, rule: str, *, what: str | None = None):
        self.field = field
        self.value = value
        self.rule = rule
        if what is not None:
            self.what = what
        txt = short_repr(value, self.max_value_chars)
        name = short_repr(field, self.max_value_chars) if isinstance(field, str) else repr(field)
        super().__init__(f"{self.what} field {name} = {txt}: {rule}")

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


class InfeasibleHover(NoHoverSolution):
    """A relaxed hover exists but its thrust lies outside the vehicle's limits ``[f_min, f_max]``.

    The vehicle cannot fly it (the propeller cannot produce ``f_bar``), so the pipeline refuses it;
    :func:`spinlin.analysis.hover.solve_hover` with ``check_limits=False`` returns it anyway (the
    design maps mark such points themselves).

    Parameters
    ----------
    vehicle_name : str
    thrust : float
        Hover thrust ``f_bar`` [N].
    f_min, f_max : float
        Thrust limits [N].
    hover : object, optional
        The infeasible :class:`~spinlin.analysis.hover.HoverSolution` (attribute ``hover``).
    """

    def __init__(self, vehicle_name: str, thrust: float, f_min: float, f_max: float, hover=None):
        self.vehicle_name, self.thrust, self.f_min, self.f_max, self.hover = vehicle_name, thrust, f_min, f_max, hover
        if thrust > f_max:
            why = f"f_bar = {thrust:.6g} N > f_max = {f_max:.6g} N ({100 * thrust / f_max:.1f} % of f_max)"
        else:
            why = f"f_bar = {thrust:.6g} N < f_min = {f_min:.6g} N"
        self.reason = f"{vehicle_name}: the relaxed hover needs thrust {why}; the propeller cannot produce it"
        SpinlinError.__init__(self, f"no feasible relaxed hover: {self.reason}")

    def __reduce__(self):  # picklable although __init__ takes several arguments (the hover is dropped)
        return type(self), (self.vehicle_name, self.thrust, self.f_min, self.f_max)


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
