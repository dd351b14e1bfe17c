"""Shared helper of the multicopter tests: catalogue hovers solved once per test session."""

import functools

from spinlin.analysis.hover import solve_hover
from spinlin.model.catalogue import get_vehicle


@functools.lru_cache(maxsize=None)
def catalogue_hover(name: str):
    """``(vehicle, min-power hover)`` of the catalogue multicopter ``name`` (callers must not modify them)."""
    v = get_vehicle(name)
    return v, solve_hover(v)
