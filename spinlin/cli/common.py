"""Helpers shared by the ``spinlin`` subcommands: vehicle loading, option checks, number cells."""

from __future__ import annotations

import argparse
import math

from ..model.catalogue import get_vehicle
from ..model.vehicle import Vehicle
from ..report import fmt_complex, fmt_num

__all__ = ["PROG", "load_vehicle", "check_dt", "num", "cplx", "labels"]

PROG = "spinlin"


def num(x, sig: int = 5) -> str:
    """Table cell of the real number ``x`` with ``sig`` significant digits (``fmt_num``)."""
    return fmt_num(float(x), f".{sig}g")


def cplx(z, sig: int = 5) -> str:
    """Table cell of the complex number ``z`` with ``sig`` significant digits (``fmt_complex``)."""
    return fmt_complex(complex(z), f".{sig}g")


def load_vehicle(args: argparse.Namespace) -> Vehicle:
    """Resolve ``args.vehicle`` and apply the ``--gyro`` / ``--thrust-speed`` overrides."""
    vehicle = get_vehicle(args.vehicle)
    changes = {}
    if getattr(args, "gyro", None) is not None:
        changes["gyro"] = args.gyro
    if getattr(args, "thrust_speed", None) is not None:
        changes["thrust_speed"] = args.thrust_speed
    return vehicle.replace(**changes) if changes else vehicle


def check_dt(dt: float | None) -> float | None:
    """Validate a sample time [s]: ``None`` or finite and > 0 (raises ``ValueError``)."""
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"--dt = {dt!r}: the sample time must be a finite number > 0 s")
    return dt


def labels(names, units) -> list[str]:
    """``"name [unit]"`` column labels."""
    return [f"{n} [{u}]" for n, u in zip(names, units)]
