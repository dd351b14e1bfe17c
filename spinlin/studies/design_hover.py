"""Hover existence over the design grid (map 1 of :mod:`spinlin.studies.design_maps`).

The grid of electronics positions ``(x_e, y_e)`` of :func:`spinlin.model.design.design_vehicle`
(:func:`grid_axes`), the relaxed hovers on it (:class:`HoverGrid`, arrays indexed ``[iy, ix]``) and
the *continuation from neighbours* (:func:`continue_hover`) that repairs the independent solves:
a point without a solution, or with a markedly higher thrust than a neighbour, is retried from
that neighbour's solution (8-neighbourhood), repeatedly, until nothing changes.  The independent
solves themselves run as a sweep (:func:`spinlin.studies.design_maps.hover_grid`).

Units: positions [m], rates [rad/s], thrust [N].
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..model.design import design_vehicle, load_design_geometry

__all__ = ["SOURCE_NONE", "SOURCE_DIRECT", "SOURCE_CONTINUATION", "grid_axes", "HoverGrid", "continue_hover"]

SOURCE_NONE = 0  #: no hover solution found
SOURCE_DIRECT = 1  #: found by the point's own solve
SOURCE_CONTINUATION = 2  #: found by continuation from a neighbour's solution

# 8-neighbourhood, fixed order (determines which neighbour's solution a point inherits first)
_NEIGHBOURS = ((0, -1), (0, 1), (-1, 0), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1))


# --------------------------------------------------------------------------- grids
def grid_axes(step: float, x_range: Sequence[float] | None = None, y_range: Sequence[float] | None = None,
              *, n: int | None = None, anchor: Sequence[float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Grid axes over the design extent (default: ``[grid]`` of the geometry file) [m].

    Parameters
    ----------
    step : float
        Grid spacing [m]; the axes are ``lo + k step`` (rounded to 1e-9 m) up to ``hi``.  Ignored
        when ``n`` is given.
    x_range, y_range : (lo, hi), optional
    n : int, optional
        Instead of a step: ``n`` equally spaced points on each axis (end points included).
    anchor : (x, y), optional
        A point the grid passes through [m] (e.g. the chosen design): the axes are ``x + k step``
        (resp. ``y + k step``), ``k`` any integer, from the first ``>= lo`` to the last ``<= hi``
        (tolerance 1e-9 step), rounded to 1e-9 m.  The anchor itself may lie outside the
        range.  Not with ``n``.

    Raises
    ------
    ValueError
        A range with ``hi <= lo``, ``step <= 0``, ``n < 2``; :class:`~spinlin.errors.InputError`
        naming ``anchor`` (not two finite numbers, given with ``n``, or no grid point in a range).
    """
    g = load_design_geometry()
    xr = tuple(x_range) if x_range is not None else g.grid_x
    yr = tuple(y_range) if y_range is not None else g.grid_y
    if anchor is not None:
        a = np.asarray(anchor, dtype=float) if _is_pair(anchor) else None
        if a is None or not np.all(np.isfinite(a)):
            raise InputError("anchor", anchor, "must be two finite numbers (x, y) [m]")
        if n is not None:
            raise InputError("anchor", anchor, "anchors a grid of spacing step; not with n")

    def axis(lo, hi, a0=None):
        lo, hi = float(lo), float(hi)
        if not hi > lo:
            raise ValueError(f"grid range ({lo}, {hi}) must have hi > lo")
        if n is not None:
            if n < 2:
                raise ValueError(f"grid n = {n} must be >= 2")
            return np.round(np.linspace(lo, hi, int(n)), 9)
        if not (np.isfinite(step) and step > 0):
            raise ValueError(f"grid step = {step!r} must be > 0 m")
        if a0 is None:
            k = int(math.floor((hi - lo) / step + 1e-9))
            return np.round(lo + step * np.arange(k + 1), 9)
        k_lo = int(math.ceil((lo - a0) / step - 1e-9))
        k_hi = int(math.floor((hi - a0) / step + 1e-9))
        if k_hi < k_lo:
            raise InputError("anchor", anchor, f"no point {a0:g} + k * {step:g} lies in [{lo:g}, {hi:g}] m")
        return np.round(a0 + step * np.arange(k_lo, k_hi + 1), 9)

    if anchor is None:
        return axis(*xr), axis(*yr)
    return axis(*xr, a[0]), axis(*yr, a[1])


def _is_pair(v) -> bool:
    try:
        return len(v) == 2 and all(isinstance(c, numbers.Real) and not isinstance(c, (bool, np.bool_)) for c in v)
    except TypeError:
        return False


@dataclass(frozen=True, eq=False)
class HoverGrid:
    """Relaxed hovers over a grid of electronics positions (arrays indexed ``[iy, ix]``).

    Attributes
    ----------
    xs, ys : ndarray
        Grid axes [m] (design frame D).
    omega_B : ndarray (ny, nx, 3)
        Hover body rates [rad/s]; NaN where no solution.
    thrust : ndarray (ny, nx)
        Hover thrust ``f_bar`` [N] (Zhang2019 (11)); NaN where no solution.
    thrust_fraction : ndarray (ny, nx)
        ``f_bar / f_max``; NaN where no solution.
    source : ndarray of int (ny, nx)
        :data:`SOURCE_NONE`, :data:`SOURCE_DIRECT` or :data:`SOURCE_CONTINUATION`.
    f_max : float
        Thrust limit of the design family [N].
    passes : int
        Continuation passes run.
    direct_ok : ndarray of bool (ny, nx)
        The point's own (independent) solve found a solution (before continuation).
    """

    xs: np.ndarray
    ys: np.ndarray
    omega_B: np.ndarray
    thrust: np.ndarray
    thrust_fraction: np.ndarray
    source: np.ndarray
    f_max: float
    passes: int = 0
    direct_ok: np.ndarray | None = None

    @property
    def n_direct_failures(self) -> int:
        """Points the independent solves missed (before continuation)."""
        return int(np.count_nonzero(~self.direct_ok)) if self.direct_ok is not None else 0

    @property
    def shape(self) -> tuple[int, int]:
        return self.thrust.shape

    @property
    def exists(self) -> np.ndarray:
        """Boolean map: a hover solution was found."""
        return self.source != SOURCE_NONE

    @property
    def feasible(self) -> np.ndarray:
        """Boolean map: a hover exists with ``f_bar <= f_max``."""
        return self.exists & (np.nan_to_num(self.thrust, nan=np.inf) <= self.f_max)

    @property
    def existence_fraction(self) -> float:
        return float(np.mean(self.exists))

    @property
    def feasible_fraction(self) -> float:
        return float(np.mean(self.feasible))

    @property
    def n_continued(self) -> int:
        return int(np.count_nonzero(self.source == SOURCE_CONTINUATION))

    def index_of(self, x: float, y: float, tol: float = 1e-9) -> tuple[int, int] | None:
        """Grid indices ``(iy, ix)`` of ``(x, y)`` or None when it is not a grid point."""
        jx = int(np.argmin(np.abs(self.xs - x)))
        iy = int(np.argmin(np.abs(self.ys - y)))
        if abs(self.xs[jx] - x) <= tol and abs(self.ys[iy] - y) <= tol:
            return iy, jx
        return None

    def isolated_failures(self) -> np.ndarray:
        """Boolean map of points without a solution whose 4 neighbours (inside the grid) all have one."""
        ok = self.exists
        pad = np.pad(ok, 1, constant_values=True)
        nb = pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:]
        return ~ok & nb

    def subgrid(self, xs: Sequence[float], ys: Sequence[float]) -> "HoverGrid":
        """The grid restricted to the axes ``xs``, ``ys`` (which must be grid points)."""
        jx = [self.index_of(float(x), float(self.ys[0])) for x in xs]
        iy = [self.index_of(float(self.xs[0]), float(y)) for y in ys]
        if any(v is None for v in jx + iy):
            raise ValueError("HoverGrid.subgrid: the requested axes are not on this grid")
        jx = np.array([v[1] for v in jx])
        iy = np.array([v[0] for v in iy])
        sel = np.ix_(iy, jx)
        return HoverGrid(xs=self.xs[jx].copy(), ys=self.ys[iy].copy(), omega_B=self.omega_B[sel].copy(),
                         thrust=self.thrust[sel].copy(), thrust_fraction=self.thrust_fraction[sel].copy(),
                         source=self.source[sel].copy(), f_max=self.f_max, passes=self.passes,
                         direct_ok=None if self.direct_ok is None else self.direct_ok[sel].copy())

    def guess(self, iy: int, ix: int):
        """Hover rates of a point as a list (None where no solution)."""
        return None if not self.exists[iy, ix] else [float(v) for v in self.omega_B[iy, ix]]

    def summary(self) -> dict:
        return {"shape": list(self.shape), "n_points": int(self.thrust.size),
                "n_exists": int(np.count_nonzero(self.exists)), "existence_fraction": self.existence_fraction,
                "n_feasible": int(np.count_nonzero(self.feasible)), "feasible_fraction": self.feasible_fraction,
                "n_direct_failures": self.n_direct_failures, "n_continued": self.n_continued,
                "continuation_passes": self.passes,
                "n_isolated_failures": int(np.count_nonzero(self.isolated_failures()))}


def continue_hover(xs, ys, omega_B: np.ndarray, max_passes: int | None = None,
                   rel_improvement: float = 1e-6, retry_ratio: float = 0.95,
                   block: int = 20000) -> tuple[np.ndarray, np.ndarray, int]:
    """Continuation from neighbours on a grid of hover rates (flood fill + branch repair).

    Each pass retries, from the rates of every neighbour (8-neighbourhood) changed in the previous
    pass, each point that has no solution or a thrust above that neighbour's by more than the factor
    ``1 / retry_ratio`` (damped Newton from the guess, :func:`spinlin.analysis.batch.pipeline.solve_hover_batch` with
    ``search=False``).  A point takes
    the lowest-thrust converged result when it has no solution yet or when that result lowers its
    thrust by more than ``rel_improvement``.  Passes repeat until nothing changes.

    So a point gets the lowest-thrust hover reachable by continuation from its neighbours: the
    scattered failures of the independent solves inside solvable regions are filled, and isolated
    points where the independent multi-start landed on another (higher-thrust) branch are brought
    back to their neighbours' branch (the choice :func:`spinlin.analysis.hover.solve_hover` also makes
    among several solutions: the lowest thrust).

    Parameters
    ----------
    xs, ys : ndarray
        Axes [m].
    omega_B : ndarray (ny, nx, 3)
        Rates of the independent solves [rad/s] (NaN where none).
    max_passes : int, optional
        Limit on the passes (default: until nothing changes).
    rel_improvement : float
        Relative thrust decrease needed to replace an existing solution.
    retry_ratio : float
        A solved point is retried from a neighbour whose thrust is below ``retry_ratio`` times its own
        (branch jumps are jumps of tens of per cent; smooth variation between neighbours is not retried).
    block : int
        Newton solves per batched call (memory bound).

    Returns
    -------
    omega_B : ndarray (ny, nx, 3)
        Updated copy.
    continued : ndarray of bool (ny, nx)
        Points whose solution came from continuation.
    passes : int
    """
    w = np.array(omega_B, dtype=float)
    ny, nx = w.shape[:2]
    ok = np.all(np.isfinite(w), axis=-1)
    f, _, _ = _hover_fields(xs, ys, w)
    f = np.where(ok, f, np.inf)
    continued = np.zeros((ny, nx), dtype=bool)
    fresh = ok.copy()
    passes = 0
    while fresh.any() and (max_passes is None or passes < max_passes):
        passes += 1
        pairs = _retry_pairs(fresh, ok, f, retry_ratio)
        if pairs is None:
            break
        best, best_w = _best_from_neighbours(xs, ys, w, *pairs, block)
        fresh = np.isfinite(best) & (~ok | (best < f * (1 - rel_improvement)))
        w[fresh] = best_w[fresh]
        f[fresh] = best[fresh]
        ok |= fresh
        continued |= fresh
    return w, continued, passes


def _retry_pairs(fresh: np.ndarray, ok: np.ndarray, f: np.ndarray, retry_ratio: float):
    """Grid indices ``(targets (K, 2), sources (K, 2))`` of one continuation pass, or None.

    A target ``(i, j)`` is retried from its neighbour ``(i + dy, j + dx)`` (8-neighbourhood, fixed
    order) when the neighbour changed in the previous pass (``fresh``) and the target has no
    solution or a thrust above the neighbour's by more than ``1 / retry_ratio``.
    """
    ny, nx = f.shape
    targets, sources = [], []
    for dy, dx in _NEIGHBOURS:
        # target (i, j) whose neighbour (i + dy, j + dx) is fresh and has a lower thrust (or target unsolved)
        src = np.zeros((ny, nx), dtype=bool)
        fs = np.full((ny, nx), np.inf)
        i0, i1 = max(0, -dy), min(ny, ny - dy)
        j0, j1 = max(0, -dx), min(nx, nx - dx)
        src[i0:i1, j0:j1] = fresh[i0 + dy:i1 + dy, j0 + dx:j1 + dx]
        fs[i0:i1, j0:j1] = f[i0 + dy:i1 + dy, j0 + dx:j1 + dx]
        with np.errstate(invalid="ignore"):
            t = np.argwhere(src & (~ok | (fs < f * retry_ratio)))
        if t.size:
            targets.append(t)
            sources.append(t + np.array([dy, dx]))
    if not targets:
        return None
    return np.vstack(targets), np.vstack(sources)


def _best_from_neighbours(xs, ys, w: np.ndarray, T: np.ndarray, S: np.ndarray, block: int):
    """Damped Newton (no search) at every target ``T`` from the rates of its source ``S``, ``block``
    solves per batched call; per target the lowest converged thrust [N] and its rates [rad/s]
    (``inf`` / NaN where none converged)."""
    from ..analysis.batch.hover import solve_hover_batch

    ny, nx = w.shape[:2]
    cache: dict = {}
    best = np.full((ny, nx), np.inf)
    best_w = np.full((ny, nx, 3), np.nan)
    for a in range(0, len(T), block):
        Tb, Sb = T[a:a + block], S[a:a + block]
        vs = []
        for i, j in Tb:
            key = (int(i), int(j))
            if key not in cache:
                cache[key] = design_vehicle(float(xs[j]), float(ys[i]))
            vs.append(cache[key])
        h = solve_hover_batch(vs, guess=w[Sb[:, 0], Sb[:, 1]], search=False)
        for k in np.flatnonzero(h.ok):  # neighbour order: ties go to the first
            i, j = Tb[k]
            if h.thrust[k] < best[i, j]:
                best[i, j] = h.thrust[k]
                best_w[i, j] = h.omega_B[k]
    return best, best_w


def _hover_fields(xs, ys, w):
    """Thrust (11) and thrust fraction of the rates ``w`` (ny, nx, 3); NaN where NaN."""
    g = load_design_geometry()
    from ..model.design import design_mass_properties
    from ..model.vehicle import GRAVITY

    X, Y = np.meshgrid(xs, ys)
    mass, _, _ = design_mass_properties(X, Y, g)
    v0 = design_vehicle(float(xs[0]), float(ys[0]))
    n_P = v0.n_P
    with np.errstate(invalid="ignore", divide="ignore"):
        f = mass * GRAVITY * np.linalg.norm(w, axis=-1) / (w @ n_P)
    return f, f / v0.f_max, float(v0.f_max)

