"""Design maps of Zhang2019 Sec. 5.2 (Figs. 6-7) over the electronics position of the design family.

Three maps over a grid of electronics positions ``(x_e, y_e)`` of :func:`spinlin.model.design.design_vehicle`
(geometry in ``spinlin/data/design_geometry.toml``):

1. :func:`hover_grid` -- existence of the relaxed hover (SPEC §3; the hatched region of Figs. 6-7).
   Every grid point is first solved on its own (:func:`spinlin.analysis.batch.pipeline.solve_hover_batch`: spin about
   ``n_P`` at three rate scales, then the library's multi-start search), then by *continuation from
   neighbours* (:func:`continue_hover`): a point without a solution, or with a markedly higher
   thrust than a neighbour, is retried from that neighbour's solution (8-neighbourhood), repeatedly,
   until nothing changes.  This removes the scattered failures of the independent solves inside
   regions that have solutions, and the points where the multi-start landed on another, higher-thrust
   branch (each point keeps the lowest-thrust hover reachable from its neighbours, the choice
   :func:`spinlin.analysis.hover.solve_hover` also makes).  Points still without a solution are recorded as
   such (NaN rates / thrust, ``source == 0``), never as zeros.  A hover may exist with
   ``f_bar > f_max``: it is kept (Fig. 6 then gives log10 P ~ 0, Fig. 7 all vehicles failing).
2. :func:`saturation_grid` -- Fig. 6: the per-step probability of input saturation of the discrete
   LQR + steady-state Kalman loop, Zhang2019 (46)-(54), as ``log10 P`` (log scale: the probability
   is often ~1e-12 and below, SPEC §5), by :func:`spinlin.analysis.batch.saturation.saturation_batch`
   (vectorised :func:`spinlin.analysis.saturation.saturation_analysis`) on the hover of map 1; members the
   batch flags as failed are recomputed with ``saturation_analysis`` itself.
3. :func:`montecarlo_grid` -- Fig. 7: for each position the nominal hover, the nominal discrete LQR
   (Zhang2019 Sec. 4 costs, ZOH at 1 kHz) and Kalman filter, ``n_vehicles`` perturbed vehicles
   (Zhang2019 Sec. 5.2.2; default 200), 10 s nonlinear simulation (RK4, 1 ms) from the nominal
   hover with measurement noise (47) and actuator noise (50); a vehicle fails when it ends farther
   than ``fail_radius`` (5 m) from the reference position or diverges (non-finite state, or beyond
   ``exit_radius`` = 50 m at any time, where the simulation stops the member).  The count of failures
   is the map value.

Robustness diagnostics (why Fig. 7 counts are high with 10 % errors): :func:`montecarlo_levels`
(one point at several perturbation sizes) and :func:`mismatch_spectral_radius` /
:func:`mismatch_table` (the nominal LQR + Kalman loop closed around a linearised plant with one
parameter off).

Perturbation (the paper says only "within a certain percentage range"): each of the six independent
entries of ``I_B``, the mass ``m`` and the three drag coefficients ``K_d,xx, K_d,yy, K_d,zz`` is
multiplied by its own factor ``1 + u``, ``u ~ U(-p, p)``, default ``p = 10 %``
(:data:`DEFAULT_PERTURBATION`).  The CoM, the propeller position and the propeller / motor
parameters are not perturbed.  A draw whose perturbed inertia is not positive definite (possible
only for nearly degenerate inertias) is redrawn from the same stream.

Sweeps and seeds.  Every grid study runs through :mod:`spinlin.studies.sweep` (one sweep point = one
chunk of grid points, usually one grid row), so executors (serial / process / dask), resume and
progress bars are the sweep runner's.  The chunks are evaluated in batches (one
``solve_hover_batch`` / ``saturation_batch`` call per chunk; one :func:`spinlin.sim.simulation.simulate`
call per Monte Carlo chunk with :class:`spinlin.sim.controllers.GroupedDiscreteLQRKalman` flying one
design per grid point).  Monte Carlo grid point ``i`` draws its perturbations and all its noise
from ``spinlin.studies.sweep.point_rng(seed, i)`` -- the generator a one-point-per-grid-point sweep would
give it -- and in a grouped simulation from its own block stream (:class:`spinlin.sim.simulation.BlockRNG`),
so its failure count does not depend on the chunking, the executor or the number of workers.

Units: positions [m], rates [rad/s], thrust [N], times [s].
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..model.design import design_vehicle, load_design_geometry
from .perturb import perturb_vehicles
from ..analysis.saturation import NoiseModel

__all__ = [
    "DEFAULT_PERTURBATION",
    "N_VEHICLES",
    "DURATION",
    "FAIL_RADIUS",
    "EXIT_RADIUS",
    "DT",
    "SOURCE_NONE",
    "SOURCE_DIRECT",
    "SOURCE_CONTINUATION",
    "grid_axes",
    "HoverGrid",
    "hover_chunk_point",
    "continue_hover",
    "hover_grid",
    "SaturationGrid",
    "saturation_chunk_point",
    "saturation_grid",
    "saturation_at",
    "perturb_vehicles",
    "montecarlo_chunk_point",
    "montecarlo_chunk",
    "MonteCarloGrid",
    "montecarlo_grid",
    "mismatch_spectral_radius",
    "montecarlo_levels",
    "perturb_one",
    "mismatch_point",
    "mismatch_table",
]

#: Relative half-width of the uniform parameter perturbation (Zhang2019 Sec. 5.2.2 gives no value).
DEFAULT_PERTURBATION = 0.10
#: Perturbed vehicles per design point (Zhang2019 Sec. 5.2.2).
N_VEHICLES = 200
#: Simulated time [s] (Zhang2019 Sec. 5.2.2).
DURATION = 10.0
#: A vehicle ending farther than this from the reference position is a failure [m] (Zhang2019 Sec. 5.2.2).
FAIL_RADIUS = 5.0
#: The simulation stops a member farther than this from the origin (counted as failed) [m].
EXIT_RADIUS = 50.0
#: Controller sample time and plant step [s] (Zhang2019 (46): 1 kHz).
DT = 1e-3

SOURCE_NONE = 0  #: no hover solution found
SOURCE_DIRECT = 1  #: found by the point's own solve
SOURCE_CONTINUATION = 2  #: found by continuation from a neighbour's solution

# 8-neighbourhood, fixed order (determines which neighbour's solution a point inherits first)
_NEIGHBOURS = ((0, -1), (0, 1), (-1, 0), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1))


# --------------------------------------------------------------------------- grids
def grid_axes(step: float, x_range: Sequence[float] | None = None, y_range: Sequence[float] | None = None,
              *, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Grid axes over the design extent (default: ``[grid]`` of the geometry file) [m].

    Parameters
    ----------
    step : float
        Grid spacing [m]; the axes are ``lo + k step`` (rounded to 1e-9 m) up to ``hi``.  Ignored
        when ``n`` is given.
    x_range, y_range : (lo, hi), optional
    n : int, optional
        Instead of a step: ``n`` equally spaced points on each axis (end points included).
    """
    g = load_design_geometry()
    xr = tuple(x_range) if x_range is not None else g.grid_x
    yr = tuple(y_range) if y_range is not None else g.grid_y

    def axis(lo, hi):
        lo, hi = float(lo), float(hi)
        if not hi > lo:
            raise ValueError(f"grid range ({lo}, {hi}) must have hi > lo")
        if n is not None:
            if n < 2:
                raise ValueError(f"grid n = {n} must be >= 2")
            return np.round(np.linspace(lo, hi, int(n)), 9)
        if not (np.isfinite(step) and step > 0):
            raise ValueError(f"grid step = {step!r} must be > 0 m")
        k = int(math.floor((hi - lo) / step + 1e-9))
        return np.round(lo + step * np.arange(k + 1), 9)

    return axis(*xr), axis(*yr)


def _run_sweep(name, fn, points, seed, out_dir, executor, resume, quiet):
    """Run a sweep (temporary directory when ``out_dir`` is None); raise if a chunk failed."""
    from .sweep import Sweep, run_sweep
    from .sweep_executors import SerialExecutor

    sweep = Sweep(name, fn, points, seed=seed)
    ctx = (tempfile.TemporaryDirectory(prefix="spinlin-design-maps-") if out_dir is None
           else contextlib.nullcontext(out_dir))
    with ctx as d:
        res = run_sweep(sweep, d, executor=executor if executor is not None else SerialExecutor(),
                        resume=resume, quiet=quiet)
    bad = res.failed
    if bad:
        e = bad[0]["error"]
        raise RuntimeError(f"sweep {name!r}: {len(bad)} chunk(s) failed; first (chunk {bad[0]['index']}): "
                           f"{e['type']}: {e['message']}\n{e['traceback']}")
    return res


def _rows_as_chunks(xs, ys, mask=None, extra=None):
    """One chunk per grid row: ``{"x": [...], "y": [...], "ij": [[i, j], ...], ...}`` (rows with points)."""
    chunks = []
    for i, y in enumerate(ys):
        js = [j for j in range(len(xs)) if mask is None or mask[i, j]]
        if not js:
            continue
        c = {"x": [float(xs[j]) for j in js], "y": [float(y)] * len(js), "ij": [[i, j] for j in js]}
        if extra is not None:
            c.update(extra(i, js))
        chunks.append(c)
    return chunks


# --------------------------------------------------------------------------- hover existence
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


def hover_chunk_point(point: dict, rng: np.random.Generator | None = None) -> dict:
    """Sweep point function: independent relaxed-hover solves of a chunk of design points.

    Parameters
    ----------
    point : dict
        ``x``, ``y``: lists of electronics positions [m]; ``ij``: their grid indices (echoed).
    rng : numpy.random.Generator
        Unused (deterministic).

    Returns
    -------
    dict
        ``omega_B`` (list of 3-lists [rad/s], NaN where no solution), ``thrust`` [N] (NaN where none).
    """
    from ..analysis.batch.hover import solve_hover_batch

    vs = [design_vehicle(x, y) for x, y in zip(point["x"], point["y"])]
    h = solve_hover_batch(vs, search=True)
    return {"ij": point.get("ij"), "omega_B": h.omega_B.tolist(), "thrust": h.thrust.tolist()}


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
    from ..analysis.batch.hover import solve_hover_batch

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
            break
        T = np.vstack(targets)
        S = np.vstack(sources)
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
        fresh = np.isfinite(best) & (~ok | (best < f * (1 - rel_improvement)))
        w[fresh] = best_w[fresh]
        f[fresh] = best[fresh]
        ok |= fresh
        continued |= fresh
    return w, continued, passes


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


def hover_grid(xs: Sequence[float], ys: Sequence[float], *, executor=None, out_dir=None, resume: bool = False,
               quiet: bool = True, max_passes: int | None = None) -> HoverGrid:
    """Hover-existence map with continuation from neighbours (see the module docstring).

    Parameters
    ----------
    xs, ys : sequence of float
        Grid axes [m].
    executor : spinlin.studies.sweep.Executor, optional
        For the independent solves (default serial).
    out_dir : path, optional
        Sweep directory of the independent solves (default: a temporary directory).
    resume, quiet : bool
        As :func:`spinlin.studies.sweep.run_sweep`.
    max_passes : int, optional
        Continuation passes (default: until nothing changes).
    """
    xs = np.asarray(xs, dtype=float)
    ys = np.asarray(ys, dtype=float)
    ny, nx = len(ys), len(xs)
    chunks = _rows_as_chunks(xs, ys)
    res = _run_sweep("design-hover", hover_chunk_point, chunks, 0, out_dir, executor, resume, quiet)
    w = np.full((ny, nx, 3), np.nan)
    for rec in res.records:
        for (i, j), om in zip(rec["point"]["ij"], rec["result"]["omega_B"]):
            w[i, j] = om
    direct = np.all(np.isfinite(w), axis=-1)
    w, continued, passes = continue_hover(xs, ys, w, max_passes)
    f, frac, f_max = _hover_fields(xs, ys, w)
    source = np.where(continued, SOURCE_CONTINUATION, np.where(direct, SOURCE_DIRECT, SOURCE_NONE)).astype(int)
    w[source == SOURCE_NONE] = np.nan
    return HoverGrid(xs=xs, ys=ys, omega_B=w, thrust=f, thrust_fraction=frac, source=source, f_max=f_max,
                     passes=passes, direct_ok=direct)


# --------------------------------------------------------------------------- Fig. 6: saturation
_NOISE_KEYS = ("sigma_position", "sigma_attitude", "sigma_rates", "sigma_motor", "sigma_actuator")


def _noise_from(point: dict) -> NoiseModel:
    return NoiseModel(**{k: float(point[k]) for k in _NOISE_KEYS if k in point})


def saturation_chunk_point(point: dict, rng: np.random.Generator | None = None) -> dict:
    """Sweep point function: Fig. 6 saturation probability of a chunk of design points.

    The chunk is evaluated by :func:`spinlin.analysis.batch.saturation.saturation_batch`; members the batch
    flags as failed (e.g. its dual DARE for the Kalman filter not converging at extreme hovers,
    f_bar >> f_max) are recomputed one by one with :func:`spinlin.analysis.saturation.saturation_analysis`
    (``method`` says which was used; 'failed' when both fail).

    Parameters
    ----------
    point : dict
        ``x``, ``y`` [m], ``omega`` (hover rates of each point [rad/s], the continuation grid's, used
        as the hover guess so the same branch is analysed), optional ``dt`` [s] and noise sigmas
        (:class:`spinlin.analysis.saturation.NoiseModel` fields), ``ij`` (echoed).

    Returns
    -------
    dict
        ``log10_p`` (per-step probability of leaving ``[f_min, f_max]``), ``log10_p_f_max``,
        ``sigma_u`` [N], ``thrust`` [N], ``ok``, ``method``; NaN where the pipeline failed.
    """
    from ..analysis.batch.saturation import saturation_batch
    from ..analysis.hover import solve_hover
    from ..analysis.saturation import saturation_analysis

    noise = _noise_from(point)
    dt = float(point.get("dt", DT))
    vs = [design_vehicle(x, y) for x, y in zip(point["x"], point["y"])]
    guess = np.asarray(point["omega"], dtype=float)
    s = saturation_batch(vs, noise, dt, guess=guess)
    ok = s.ok.copy()
    nan = lambda a: np.where(ok, a, np.nan)  # noqa: E731
    lp, lpf, su, th = nan(s.log10_p), nan(s.log_p_parts["f_max"] * np.log10(np.e)), nan(s.sigma_u[:, 0]), nan(s.thrust)
    method = ["batch" if o else "failed" for o in ok]
    for k in np.flatnonzero(~ok):
        try:
            h = solve_hover(vs[k], guess=guess[k])
            r = saturation_analysis(vs[k], noise, dt, hover=h)
        except Exception:  # noqa: BLE001 - recorded as failed (NaN)
            continue
        lp[k], lpf[k] = r.log10_p, r.log_p_parts["f_max"] * np.log10(np.e)
        su[k], th[k] = float(r.sigma_u[0]), r.thrust
        ok[k] = True
        method[k] = "direct"
    return {"ij": point.get("ij"), "ok": ok.tolist(), "method": method, "log10_p": lp.tolist(),
            "log10_p_f_max": lpf.tolist(), "sigma_u": su.tolist(), "thrust": th.tolist()}


@dataclass(frozen=True, eq=False)
class SaturationGrid:
    """Fig. 6 map (arrays ``[iy, ix]``; NaN where there is no hover or the pipeline failed).

    Attributes
    ----------
    log10_p : ndarray
        ``log10`` of the per-step probability of input saturation.
    sigma_u : ndarray
        Standard deviation of the true input ``u_true`` (54b) [N].
    thrust : ndarray
        Hover thrust [N].
    ok : ndarray of bool
        Pipeline (hover, LQR, Kalman, Lyapunov) succeeded.
    method : ndarray of str
        'batch' (:func:`~spinlin.analysis.batch.saturation.saturation_batch`), 'direct' (per-point
        :func:`~spinlin.analysis.saturation.saturation_analysis` after a batch failure), 'failed', or '' (no hover).
    """

    xs: np.ndarray
    ys: np.ndarray
    log10_p: np.ndarray
    sigma_u: np.ndarray
    thrust: np.ndarray
    ok: np.ndarray
    noise: NoiseModel
    dt: float
    method: np.ndarray | None = None


def saturation_grid(hgrid: HoverGrid, noise: NoiseModel = NoiseModel(), dt: float = DT, *, executor=None,
                    out_dir=None, resume: bool = False, quiet: bool = True) -> SaturationGrid:
    """Fig. 6: saturation probability at every grid point with a hover (one chunk per row)."""
    ex = hgrid.exists
    nd = noise.as_dict()
    chunks = _rows_as_chunks(hgrid.xs, hgrid.ys, ex, extra=lambda i, js: {
        "omega": [hgrid.guess(i, j) for j in js], "dt": float(dt), **nd})
    res = _run_sweep("design-saturation", saturation_chunk_point, chunks, 0, out_dir, executor, resume, quiet)
    shape = hgrid.shape
    lp, su, th = np.full(shape, np.nan), np.full(shape, np.nan), np.full(shape, np.nan)
    ok = np.zeros(shape, dtype=bool)
    method = np.full(shape, "", dtype=object)
    for rec in res.records:
        r = rec["result"]
        for k, (i, j) in enumerate(rec["point"]["ij"]):
            lp[i, j], su[i, j], th[i, j], ok[i, j] = r["log10_p"][k], r["sigma_u"][k], r["thrust"][k], r["ok"][k]
            method[i, j] = r["method"][k]
    return SaturationGrid(xs=hgrid.xs, ys=hgrid.ys, log10_p=lp, sigma_u=su, thrust=th, ok=ok, noise=noise, dt=dt,
                          method=method)


def saturation_at(x: float, y: float, omega_guess=None, noise: NoiseModel = NoiseModel(), dt: float = DT) -> dict:
    """Fig. 6 value at one design point (same function as the map; hover from ``omega_guess`` or solved)."""
    from ..analysis.hover import solve_hover

    if omega_guess is None:
        omega_guess = solve_hover(design_vehicle(x, y)).omega_B.tolist()
    r = saturation_chunk_point({"x": [float(x)], "y": [float(y)], "omega": [list(map(float, omega_guess))],
                                "dt": float(dt), **noise.as_dict()})
    return {k: v[0] for k, v in r.items() if k != "ij"}


# --------------------------------------------------------------------------- Fig. 7: Monte Carlo
def montecarlo_chunk(xs: Sequence[float], ys: Sequence[float], indices: Sequence[int], omegas: Sequence, seed: int,
                     *, n_vehicles: int = N_VEHICLES, perturbation: float = DEFAULT_PERTURBATION,
                     duration: float = DURATION, fail_radius: float = FAIL_RADIUS, exit_radius: float = EXIT_RADIUS,
                     noise: NoiseModel = NoiseModel(), dt: float = DT) -> dict:
    """Fig. 7 Monte Carlo of a chunk of design points in one grouped simulation.

    Parameters
    ----------
    xs, ys : sequence of float
        Electronics positions [m] of the chunk's points.
    indices : sequence of int
        Their global grid indices: point ``k`` draws from ``spinlin.studies.sweep.point_rng(seed, indices[k])``.
    omegas : sequence of 3-lists or None
        Nominal hover rates (guess for :func:`spinlin.analysis.hover.solve_hover`); None = no hover.
    seed : int
        Monte Carlo seed.
    n_vehicles, perturbation, duration, fail_radius, exit_radius, noise, dt
        See the module docstring (defaults 200, 10 %, 10 s, 5 m, 50 m, SPEC §5 noise, 1 ms).

    Returns
    -------
    dict
        Per point (lists): ``status`` ('ok', 'no_hover', 'not_stabilizable', 'no_filter'), ``failures``
        (None unless 'ok'), ``n_diverged`` (NaN / Inf state), ``n_left`` (beyond ``exit_radius``),
        ``n_far`` (completed but ``> fail_radius`` at the end), ``median_final_distance`` [m]
        (completed members); and ``n_vehicles``, ``vehicle_steps`` (simulated member-steps).
    """
    from ..sim.controllers.factory import grouped_lqr_kalman, position_lqr_design
    from ..errors import NoHoverSolution, SpinlinError
    from ..analysis.estimation import kalman_gain, measured_states
    from ..analysis.frames import hover_state
    from ..analysis.hover import solve_hover
    from ..model.state import POSITION
    from ..sim.noise import actuator_model, sensor_model
    from ..sim.simulation import ExitStatus, SimOptions, simulate
    from .sweep import point_rng

    K = len(xs)
    if not (len(ys) == len(indices) == len(omegas) == K):
        raise ValueError("montecarlo_chunk: xs, ys, indices and omegas must have the same length")
    n = int(n_vehicles)
    if n < 1:
        raise ValueError(f"n_vehicles = {n_vehicles!r} must be >= 1")
    status = ["no_hover"] * K
    failures: list = [None] * K
    n_div: list = [None] * K
    n_left: list = [None] * K
    n_far: list = [None] * K
    med: list = [None] * K
    designs, plants, x0s, gens, active = [], [], [], [], []
    for k in range(K):
        if omegas[k] is None:
            continue
        v = design_vehicle(float(xs[k]), float(ys[k]))
        try:
            h = solve_hover(v, guess=np.asarray(omegas[k], dtype=float))
            d = position_lqr_design(v, h, dt=dt)
        except NoHoverSolution:
            continue
        except SpinlinError:
            status[k] = "not_stabilizable"
            continue
        try:  # the grouped controller computes the same gain; checked here so one point cannot sink the chunk
            meas = measured_states(d.model)
            kalman_gain(d.model, np.array(list(noise.meas_sigma(meas).values())), noise.sigma_actuator, meas)
        except Exception:  # noqa: BLE001 - e.g. the DARE solver failing: recorded as 'no_filter'
            status[k] = "no_filter"
            continue
        rng = point_rng(seed, int(indices[k]))
        plants.extend(perturb_vehicles(v, n, perturbation, rng))
        designs.append(d)
        x0s.append(np.tile(hover_state(h, 0.0), (n, 1)))  # nominal hover (Zhang2019 Sec. 5.2.2)
        gens.append(rng)
        active.append(k)
    steps = 0
    if active:
        ctrl = grouped_lqr_kalman(designs, n, noise)
        n_steps = int(round(duration / dt))
        opts = SimOptions(dt=dt, record_every=n_steps, record_measured=False, exit_radius=exit_radius)
        r = simulate(plants, ctrl, np.vstack(x0s), duration, rng=gens, sensor=sensor_model(noise),
                     actuator=actuator_model(noise), options=opts)
        st = np.asarray(r.status).reshape(len(active), n)
        dist = np.linalg.norm(r.x[:, -1, POSITION] - ctrl.s_ref, axis=1).reshape(len(active), n)
        steps = int(np.sum(np.round(r.t_end / dt)))
        for g, k in enumerate(active):
            done = st[g] == ExitStatus.COMPLETED
            far = done & (dist[g] > fail_radius)
            status[k] = "ok"
            failures[k] = int(np.count_nonzero(~done | far))
            n_div[k] = int(np.count_nonzero(st[g] == ExitStatus.DIVERGED))
            n_left[k] = int(np.count_nonzero((st[g] == ExitStatus.LEFT_RADIUS) | (st[g] == ExitStatus.OVER_SPIN)))
            n_far[k] = int(np.count_nonzero(far))
            med[k] = float(np.median(dist[g][done])) if done.any() else None
    return {"status": status, "failures": failures, "n_diverged": n_div, "n_left": n_left, "n_far": n_far,
            "median_final_distance": med, "n_vehicles": n, "vehicle_steps": steps}


_MC_OPTIONS = ("n_vehicles", "perturbation", "duration", "fail_radius", "exit_radius", "dt")


def montecarlo_chunk_point(point: dict, rng: np.random.Generator | None = None) -> dict:
    """Sweep point function of :func:`montecarlo_chunk`.

    Parameters
    ----------
    point : dict
        ``x``, ``y``, ``index`` (global grid indices), ``omega`` (hover rates or None), ``seed``,
        optional ``n_vehicles``, ``perturbation``, ``duration``, ``fail_radius``, ``exit_radius``,
        ``dt`` and noise sigmas; ``ij`` (echoed).
    rng : numpy.random.Generator
        Unused: the grid points draw from ``point_rng(point['seed'], index)``, independent of the chunking.
    """
    opts = {k: point[k] for k in _MC_OPTIONS if k in point}
    out = montecarlo_chunk(point["x"], point["y"], point["index"], point["omega"], int(point["seed"]),
                           noise=_noise_from(point), **opts)
    out["ij"] = point.get("ij")
    return out


@dataclass(frozen=True, eq=False)
class MonteCarloGrid:
    """Fig. 7 map (arrays ``[iy, ix]``).

    Attributes
    ----------
    failures : ndarray (float)
        Failures out of ``n_vehicles``; NaN where there is no hover / no controller.
    status : ndarray of str
        'ok', 'no_hover' or 'not_stabilizable'.
    n_diverged, n_left, n_far : ndarray (float, NaN where not simulated)
    median_final_distance : ndarray [m]
    vehicle_steps : int
        Simulated member-steps (for throughput figures).
    """

    xs: np.ndarray
    ys: np.ndarray
    failures: np.ndarray
    status: np.ndarray
    n_diverged: np.ndarray
    n_left: np.ndarray
    n_far: np.ndarray
    median_final_distance: np.ndarray
    n_vehicles: int
    perturbation: float
    seed: int
    vehicle_steps: int = 0
    options: dict = field(default_factory=dict)


def _mc_point_extra(point: dict, noise: NoiseModel, seed: int, n_vehicles, perturbation, duration, fail_radius,
                    exit_radius, dt) -> dict:
    point.update({"seed": int(seed), "n_vehicles": int(n_vehicles), "perturbation": float(perturbation),
                  "duration": float(duration), "fail_radius": float(fail_radius), "exit_radius": float(exit_radius),
                  "dt": float(dt), **noise.as_dict()})
    return point


def montecarlo_grid(hgrid: HoverGrid, *, seed: int = 0, n_vehicles: int = N_VEHICLES,
                    perturbation: float = DEFAULT_PERTURBATION, duration: float = DURATION,
                    fail_radius: float = FAIL_RADIUS, exit_radius: float = EXIT_RADIUS,
                    noise: NoiseModel = NoiseModel(), dt: float = DT, executor=None, out_dir=None,
                    resume: bool = False, quiet: bool = True, extra_points: Sequence[tuple[float, float, Any]] = (),
                    chunk: int | None = None):
    """Fig. 7 over ``hgrid`` (one grouped simulation per grid row, or per ``chunk`` points of a row).

    Grid point ``(iy, ix)`` has the global index ``iy * nx + ix``; ``extra_points`` (``(x, y, omega)``,
    e.g. the chosen design) get the indices ``nx * ny``, ``nx * ny + 1``, ...

    Returns
    -------
    MonteCarloGrid, list of dict
        The map and one result dict per extra point (``failures``, ``status``, ...).
    """
    xs, ys = hgrid.xs, hgrid.ys
    ny, nx = hgrid.shape
    extra = (noise, seed, n_vehicles, perturbation, duration, fail_radius, exit_radius, dt)
    chunks = []
    for c in _rows_as_chunks(xs, ys, hgrid.exists):
        ij = c["ij"]
        size = chunk or len(ij)
        for a in range(0, len(ij), size):
            sub = ij[a:a + size]
            p = {"x": [float(xs[j]) for i, j in sub], "y": [float(ys[i]) for i, j in sub], "ij": sub,
                 "index": [int(i * nx + j) for i, j in sub], "omega": [hgrid.guess(i, j) for i, j in sub]}
            chunks.append(_mc_point_extra(p, *extra))
    for e, (x, y, om) in enumerate(extra_points):
        p = {"x": [float(x)], "y": [float(y)], "ij": [[-1, e]], "index": [nx * ny + e],
             "omega": [None if om is None else [float(v) for v in om]]}
        chunks.append(_mc_point_extra(p, *extra))
    res = _run_sweep("design-montecarlo", montecarlo_chunk_point, chunks, seed, out_dir, executor, resume, quiet)
    shape = (ny, nx)
    fail, ndiv, nleft, nfar, med = (np.full(shape, np.nan) for _ in range(5))
    status = np.full(shape, "no_hover", dtype=object)
    extras: list[dict] = [{} for _ in extra_points]
    steps = 0
    for rec in res.records:
        r = rec["result"]
        steps += int(r["vehicle_steps"])
        for k, (i, j) in enumerate(rec["point"]["ij"]):
            vals = {key: r[key][k] for key in ("status", "failures", "n_diverged", "n_left", "n_far",
                                                "median_final_distance")}
            if i < 0:
                extras[j] = dict(vals, n_vehicles=r["n_vehicles"])
                continue
            status[i, j] = vals["status"]
            for arr, key in ((fail, "failures"), (ndiv, "n_diverged"), (nleft, "n_left"), (nfar, "n_far"),
                             (med, "median_final_distance")):
                arr[i, j] = np.nan if vals[key] is None else vals[key]
    opts = {"n_vehicles": int(n_vehicles), "perturbation": float(perturbation), "duration": float(duration),
            "fail_radius": float(fail_radius), "exit_radius": float(exit_radius), "dt": float(dt),
            "noise": noise.as_dict(), "seed": int(seed)}
    mc = MonteCarloGrid(xs=xs, ys=ys, failures=fail, status=status, n_diverged=ndiv, n_left=nleft, n_far=nfar,
                        median_final_distance=med, n_vehicles=int(n_vehicles), perturbation=float(perturbation),
                        seed=int(seed), vehicle_steps=steps, options=opts)
    return mc, extras


# --------------------------------------------------------------------------- robustness diagnostics
def mismatch_spectral_radius(nominal, perturbed, noise: NoiseModel = NoiseModel(), dt: float = DT,
                             hover=None, loop: str = "lqg") -> float:
    """Spectral radius of the nominal discrete LQR + Kalman loop (46)-(50) closed around a perturbed plant.

    The plant is the ZOH model of ``perturbed`` linearised about its own hover; the controller is the
    nominal design (gain ``K`` and filter (49) with the nominal ``A_d``, ``B_d``, ``K_f``).  The
    state coordinates of the two models are identified (their C-frames differ by the small tilt
    of the hover axis, neglected).  ``> 1``: the Monte Carlo vehicle diverges (linearly).

    Loop ``'lqg'``: ``x+ = A' x - B' K xh``, ``xh+ = (I - K_f C)(A xh - B K xh) + K_f C x+``;
    ``'state'``: the same gain on the true state, ``x+ = (A' - B' K) x`` (no filter), for comparison.
    """
    if loop not in ("lqg", "state"):
        raise ValueError(f"loop = {loop!r} must be 'lqg' or 'state'")
    from ..analysis.estimation import kalman_gain, measured_states
    from ..analysis.hover import solve_hover
    from ..analysis.linearize import discretize
    from ..analysis.lqr import design_model
    from ..sim.controllers.factory import position_lqr_design

    h = solve_hover(nominal) if hover is None else hover
    design = position_lqr_design(nominal, h, dt=dt)  # the Monte Carlo's controller (montecarlo_chunk)
    md, K = design.model, design.K
    meas = measured_states(md)
    K_f, C, _ = kalman_gain(md, np.array(list(noise.meas_sigma(meas).values())), noise.sigma_actuator, meas)
    mp = discretize(design_model(perturbed, solve_hover(perturbed, guess=h.omega_B)), dt)
    A, B, Ap, Bp = md.A, md.B, mp.A, mp.B
    if loop == "state":
        return float(np.max(np.abs(np.linalg.eigvals(Ap - Bp @ K))))
    n = A.shape[0]
    pred = (np.eye(n) - K_f @ C) @ (A - B @ K)
    M = np.block([[Ap, -Bp @ K], [K_f @ C @ Ap, pred - K_f @ C @ Bp @ K]])
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def montecarlo_levels(x: float, y: float, omega, levels: Sequence[float], *, seed: int = 0,
                      n_vehicles: int = N_VEHICLES, duration: float = DURATION, fail_radius: float = FAIL_RADIUS,
                      exit_radius: float = EXIT_RADIUS, noise: NoiseModel = NoiseModel(), dt: float = DT,
                      executor=None, out_dir=None, resume: bool = False, quiet: bool = True) -> list[dict]:
    """Monte Carlo of one design point at several perturbation levels (one sweep point per level).

    Every level uses the grid index 0, i.e. the same uniform draws scaled by the level (common random
    numbers) and the same noise stream, so the levels differ only by the perturbation size.
    """
    pts = []
    for lev in levels:
        p = {"x": [float(x)], "y": [float(y)], "ij": [[0, 0]], "index": [0],
             "omega": [None if omega is None else [float(v) for v in omega]]}
        pts.append(_mc_point_extra(p, noise, seed, n_vehicles, lev, duration, fail_radius, exit_radius, dt))
    res = _run_sweep("design-montecarlo-levels", montecarlo_chunk_point, pts, seed, out_dir, executor, resume, quiet)
    out = []
    for lev, rec in zip(levels, res.records):
        r = rec["result"]
        out.append({"perturbation": float(lev), **{k: r[k][0] for k in ("status", "failures", "n_diverged", "n_left",
                                                                         "n_far", "median_final_distance")},
                    "n_vehicles": r["n_vehicles"]})
    return out


_MISMATCH_PARAMS = ("I_xx", "I_yy", "I_zz", "I_xy", "mass", "K_d")


def perturb_one(vehicle, param: str, rel: float):
    """``vehicle`` with one parameter scaled by ``1 + rel`` (``I_xx``, ``I_yy``, ``I_zz``, ``I_xy``, ``mass``,
    ``K_d`` = all three drag coefficients)."""
    if param == "mass":
        return vehicle.replace(mass=vehicle.mass * (1 + rel))
    if param == "K_d":
        return vehicle.replace(K_d=np.asarray(vehicle.K_d) * (1 + rel))
    idx = {"I_xx": (0, 0), "I_yy": (1, 1), "I_zz": (2, 2), "I_xy": (0, 1)}.get(param)
    if idx is None:
        raise ValueError(f"param = {param!r} must be one of {', '.join(_MISMATCH_PARAMS)}")
    I = np.array(vehicle.inertia, dtype=float)
    I[idx] *= 1 + rel
    I[idx[::-1]] = I[idx]
    return vehicle.replace(inertia=I)


def mismatch_point(point: dict, rng: np.random.Generator | None = None) -> dict:
    """Sweep point function: :func:`mismatch_spectral_radius` of the design at ``(x, y)`` with ``param``
    scaled by ``1 + rel`` (keys ``x``, ``y``, ``param``, ``rel``, optional ``loop``, ``dt`` and noise sigmas)."""
    v = design_vehicle(float(point["x"]), float(point["y"]))
    rho = mismatch_spectral_radius(v, perturb_one(v, point["param"], float(point["rel"])), _noise_from(point),
                                   float(point.get("dt", DT)), loop=point.get("loop", "lqg"))
    return {"spectral_radius": rho, "growth_rate": float(np.log(rho) / float(point.get("dt", DT)))}


def mismatch_table(x: float, y: float, rels: Sequence[float], params: Sequence[str] = _MISMATCH_PARAMS, *,
                   loops: Sequence[str] = ("lqg", "state"), noise: NoiseModel = NoiseModel(), dt: float = DT,
                   executor=None, out_dir=None, resume: bool = False, quiet: bool = True) -> dict:
    """:func:`mismatch_point` for every ``loop`` x ``param`` x ``rel`` (one sweep);
    ``{loop: {param: [spectral radius per rel]}}``."""
    pts = [{"x": float(x), "y": float(y), "param": p, "rel": float(r), "loop": lp, "dt": float(dt), **noise.as_dict()}
           for lp in loops for p in params for r in rels]
    res = _run_sweep("design-mismatch", mismatch_point, pts, 0, out_dir, executor, resume, quiet)
    out: dict = {lp: {p: [] for p in params} for lp in loops}
    for rec in res.records:
        out[rec["point"]["loop"]][rec["point"]["param"]].append(rec["result"]["spectral_radius"])
    return out
