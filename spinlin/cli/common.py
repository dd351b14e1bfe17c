"""Helpers shared by the ``spinlin`` subcommands: vehicle loading, option checks, number cells."""

from __future__ import annotations

import argparse
import contextlib
import math
from collections.abc import Iterator, Mapping

from ..errors import InputError, short_repr
from ..model.catalogue import get_vehicle
from ..model.multicopter import Multicopter
from ..model.vehicle import Vehicle
from ..report import fmt_complex, fmt_num

__all__ = ["PROG", "OptionError", "as_options", "load_vehicle", "check_dt", "num", "cplx", "labels"]

PROG = "spinlin"


class OptionError(InputError):
    """A command-line option violates its rule; the message is ``"--dt = 1e+300: rule"``.

    Parameters
    ----------
    field : str
        The option as typed (``"--dt"``).
    value : object
        Its value in the option's unit.
    rule : str
        The rule, in words.
    unit : str, optional
        Unit written after the value (``"deg"``).
    """

    what = "option"

    def __init__(self, field: str, value: object, rule: str, *, what: str | None = None, unit: str = ""):
        super().__init__(field, value, rule, what=what)
        self.unit = unit
        self.args = (f"{field} = {short_repr(value)}{' ' + unit if unit else ''}: {rule}",)


@contextlib.contextmanager
def as_options(options: Mapping[str, str | tuple[str, float, str]]) -> Iterator[None]:
    """Re-raise the library's :class:`~spinlin.errors.InputError` of a parameter as an :class:`OptionError`
    naming the command-line option it came from.

    Parameters
    ----------
    options : mapping
        Library parameter name -> option (``{"dt": "--dt"}``), or -> ``(option, scale, unit)`` when the
        option's unit differs (the value is shown as ``value / scale`` followed by ``unit``, e.g. an
        attitude sigma in deg).  Errors of other parameters (and of vehicle fields) pass unchanged.
    """
    try:
        yield
    except OptionError:
        raise
    except InputError as exc:
        spec = options.get(exc.field) if type(exc) is InputError else None
        if spec is None:
            raise
        option, scale, unit = (spec, 1.0, "") if isinstance(spec, str) else spec
        if scale != 1.0 and isinstance(exc.value, (int, float)) and not isinstance(exc.value, bool):
            raise OptionError(option, exc.value / scale, exc.rule, unit=unit) from exc
        raise OptionError(option, exc.value, exc.rule) from exc


def num(x, sig: int = 5) -> str:
    """Table cell of the real number ``x`` with ``sig`` significant digits (``fmt_num``)."""
    return fmt_num(float(x), f".{sig}g")


def cplx(z, sig: int = 5) -> str:
    """Table cell of the complex number ``z`` with ``sig`` significant digits (``fmt_complex``)."""
    return fmt_complex(complex(z), f".{sig}g")


#: what the one-line refusal of a multicopter lists as the commands that handle one
MULTICOPTER_COMMANDS = "hover, linearize, controllability, lqr, saturation, simulate"


def refuse_multicopter(vehicle, option: str, given: str, what: str = "this command handles") -> None:
    """Raise :class:`OptionError` naming ``option`` = ``given`` when ``vehicle`` is a multicopter (the commands
    not yet extended to them); return otherwise."""
    if isinstance(vehicle, Multicopter):
        raise OptionError(option, given, f"is a multicopter; {what} single-rotor vehicles only so far "
                          f"(multicopters: {MULTICOPTER_COMMANDS})")


def load_vehicle(args: argparse.Namespace, *, multicopter: bool = False) -> Vehicle | Multicopter:
    """Resolve ``args.vehicle`` and apply the ``--gyro`` / ``--thrust-speed`` overrides (single-rotor only).

    ``multicopter``: the command handles :class:`~spinlin.model.multicopter.Multicopter` vehicles (``hover``,
    ``linearize``, ``controllability``, ``lqr``, ``saturation``, ``simulate``); other commands (``sweep``) refuse
    them with a one-line error.
    """
    vehicle = get_vehicle(args.vehicle)
    if not multicopter:
        refuse_multicopter(vehicle, "VEHICLE", args.vehicle)
    if isinstance(vehicle, Multicopter):
        for opt, key in (("--gyro", "gyro"), ("--thrust-speed", "thrust_speed")):
            if getattr(args, key, None) is not None:
                raise OptionError(opt, getattr(args, key), f"applies to single-rotor vehicles only ({vehicle.name} "
                                  "is a multicopter: thrust at the air-relative speed, SPEC-multicopter §2.4)")
        return vehicle
    changes = {}
    if getattr(args, "gyro", None) is not None:
        changes["gyro"] = args.gyro
    if getattr(args, "thrust_speed", None) is not None:
        changes["thrust_speed"] = args.thrust_speed
    return vehicle.replace(**changes) if changes else vehicle


def check_dt(dt: float | None) -> float | None:
    """Validate a sample time [s]: ``None`` or finite and > 0 (raises :class:`OptionError` naming ``--dt``).

    The upper bound (``pi / max|lambda(A)|``, :func:`spinlin.analysis.linearize.discretize`) needs the
    model; run the discretisation under ``as_options({"dt": "--dt"})``.
    """
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise OptionError("--dt", dt, "the sample time must be a finite number > 0 s")
    return dt


def labels(names, units) -> list[str]:
    """``"name [unit]"`` column labels."""
    return [f"{n} [{u}]" for n, u in zip(names, units)]
