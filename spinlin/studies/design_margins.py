"""Loop margins at the plant input over the design grid of Zhang2019 Sec. 5.2 (issue #11 §3).

For every electronics position ``(x_e, y_e)`` of a :class:`~spinlin.studies.design_hover.HoverGrid`
with a hover, the nominal design of Fig. 7 (Zhang2019 Sec. 4 costs, ZOH at ``dt`` (46), the
steady-state Kalman filter (47)-(49) of ``noise``) is built on the grid's hover branch and
:func:`spinlin.analysis.margins.loop_margins` gives, for each loop broken at the plant input
(the thrust command ``f_P``; the design family has one input),

``state_feedback``
    LQR on the exactly measured state, ``L = K (zI - A_d)^-1 B_d``.  This is also the loop
    transfer of "LQR on noisy measured states" (loop (a) of issue #11 §2, ``u = -K (x + v)``):
    the measurement noise ``v`` is an exogenous input of that loop and does not enter ``L``.
``lqg``
    LQR + the Kalman filter (47)-(49) designed for ``noise`` (the controller Fig. 7 flies).
``lqg_process_noise``
    LQR + a Kalman filter designed with extra process noise ``Q_w`` on every state
    (``process_noise``: per-step sigmas in state units, or the covariance); absent when
    ``process_noise`` is None.

the disk margin ``alpha`` (skew ``sigma``, default 0: the balanced disk), the gain-margin interval
``[gamma_min, gamma_max]`` and the phase margin of that disk [deg], ``max |S|`` and the frequency of
the smallest margin [rad/s].  A loop whose filter runs on a period of several control steps
(multi-rate) is periodically time-varying; the LTI disk margins do not apply to it and it is not
covered here.

Points without a value are NaN with a status: ``'no_hover'`` (no hover on the grid, or the hover
solve from the grid's rates failed), ``'not_stabilizable'`` (the LQR refused the design model),
``'failed'`` (another numerical failure, e.g. a Riccati equation; the message is kept in
``error``).  The grid runs as a sweep through :mod:`spinlin.studies.sweep` (one sweep point per
grid row, like the maps of :mod:`spinlin.studies.design_maps`), so executors, resume and progress
come from the sweep runner; the computation is deterministic (no random draws).

:func:`failure_correlation` / :func:`failures_vs_margins`: Spearman's rank correlation
(``scipy.stats.spearmanr``) between the margin of a loop and the Fig. 7 failure counts of the
same grid (e.g. :attr:`spinlin.studies.design_maps.MonteCarloGrid.failures`).

Units: positions [m], frequencies [rad/s], phase [deg], margins and gains [-].
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..analysis.margins import LOOPS
from ..errors import InputError, NoHoverSolution, NotStabilizableError, SpinlinError
from ..model.design import design_vehicle
from ..model.noise import NoiseModel
from .design_defaults import DT
from .design_hover import HoverGrid
from .design_maps import _noise_from, _rows_as_chunks, _run_sweep

__all__ = ["MARGIN_FIELDS", "STATUSES", "margins_chunk", "margins_chunk_point", "MarginsGrid", "margins_grid",
           "SpearmanResult", "failure_correlation", "failures_vs_margins"]

#: Per-loop quantities of :class:`MarginsGrid` (arrays ``[loop, iy, ix]``).
MARGIN_FIELDS = ("alpha", "gain_min", "gain_max", "phase_margin_deg", "peak_sensitivity", "omega")
#: Point statuses of :class:`MarginsGrid`.
STATUSES = ("ok", "no_hover", "not_stabilizable", "failed")
#: Default ``Q_w`` of the third loop: 1e-3 (state units) per step on every state.
DEFAULT_PROCESS_NOISE = 1e-3


# --------------------------------------------------------------------------- one chunk of points
def margins_chunk(xs: Sequence[float], ys: Sequence[float], omegas: Sequence, *, dt: float = DT,
                  noise: NoiseModel = NoiseModel(), process_noise=DEFAULT_PROCESS_NOISE, skew: float = 0.0,
                  n_freq: int = 1000) -> dict:
    """Loop margins of a chunk of design points (:func:`spinlin.analysis.margins.loop_margins` at each).

    Parameters
    ----------
    xs, ys : sequence of float
        Electronics positions [m].
    omegas : sequence of 3-lists or None
        Hover rates of each point [rad/s] (guess of :func:`spinlin.analysis.hover.solve_hover`, so the
        grid's hover branch is analysed); None: no hover.
    dt : float
        Sample time [s] (Zhang2019 (46)).
    noise : NoiseModel
        Noise the Kalman filters (49) are designed for.
    process_noise : float, array_like or None
        ``Q_w`` of the ``lqg_process_noise`` loop (see :func:`~spinlin.analysis.estimation.process_covariance`).
    skew : float
        Disk skew in ``[-1, 1]`` [-].
    n_freq : int
        Frequency grid points up to ``pi / dt``.

    Returns
    -------
    dict
        ``status`` and ``error`` (lists, one per point) and ``margins``:
        ``{loop: {field: [value per point]}}`` for the fields of :data:`MARGIN_FIELDS` and
        ``stable`` (NaN / None where the point has no value).
    """
    from ..analysis.hover import solve_hover
    from ..analysis.margins import loop_margins

    K = len(xs)
    if not (len(ys) == len(omegas) == K):
        raise ValueError("margins_chunk: xs, ys and omegas must have the same length")
    loops = _loop_names(process_noise)
    status, error = ["no_hover"] * K, [None] * K
    out = {name: {f: [math.nan] * K for f in MARGIN_FIELDS} | {"stable": [None] * K} for name in loops}
    for k in range(K):
        if omegas[k] is None:
            continue
        v = design_vehicle(float(xs[k]), float(ys[k]))
        try:
            h = solve_hover(v, guess=np.asarray(omegas[k], dtype=float), check_limits=False)
            r = loop_margins(v, h, dt, noise, process_noise, skew=skew, n_freq=n_freq)
        except NoHoverSolution as e:
            error[k] = f"{type(e).__name__}: {e}"
            continue
        except NotStabilizableError as e:
            status[k], error[k] = "not_stabilizable", f"{type(e).__name__}: {e}"
            continue
        except (SpinlinError, ArithmeticError, np.linalg.LinAlgError) as e:  # e.g. a DARE without solution
            status[k], error[k] = "failed", f"{type(e).__name__}: {e}"
            continue
        status[k] = "ok"
        for name in loops:
            (m,) = r[name]  # one input (f_P) on the design family
            vals = {"alpha": m.alpha, "gain_min": m.gain_margin[0], "gain_max": m.gain_margin[1],
                    "phase_margin_deg": m.phase_margin_deg, "peak_sensitivity": m.peak_sensitivity,
                    "omega": m.omega, "stable": bool(m.stable)}
            for f, val in vals.items():
                out[name][f][k] = val
    return {"status": status, "error": error, "margins": out}


def margins_chunk_point(point: dict, rng: np.random.Generator | None = None) -> dict:
    """Sweep point function of :func:`margins_chunk`.

    Parameters
    ----------
    point : dict
        ``x``, ``y`` (lists [m]), ``omega`` (hover rates or None per point), ``ij`` (echoed),
        ``dt``, ``process_noise``, ``skew``, ``n_freq`` and the noise sigmas.
    rng : numpy.random.Generator
        Unused (deterministic).
    """
    out = margins_chunk(point["x"], point["y"], point["omega"], dt=float(point.get("dt", DT)),
                        noise=_noise_from(point), process_noise=point.get("process_noise"),
                        skew=float(point.get("skew", 0.0)), n_freq=int(point.get("n_freq", 1000)))
    out["ij"] = point.get("ij")
    return out


def _loop_names(process_noise) -> tuple[str, ...]:
    return LOOPS if process_noise is not None else LOOPS[:2]


# --------------------------------------------------------------------------- the grid
def _none_for_nan(a) -> list:
    return [[None if (isinstance(v, float) and math.isnan(v)) else v for v in row] for row in np.asarray(a).tolist()]


@dataclass(frozen=True, eq=False)
class MarginsGrid:
    """Loop margins over a design grid (arrays ``[iy, ix]``, per loop ``[loop, iy, ix]``).

    Attributes
    ----------
    xs, ys : ndarray
        Grid axes [m].
    loops : tuple of str
        Loop names (:data:`spinlin.analysis.margins.LOOPS`, the last only with ``process_noise``).
    status : ndarray of str (ny, nx)
        One of :data:`STATUSES`.
    error : ndarray of object (ny, nx)
        ``"Type: message"`` of the failure where the status is not 'ok' and an error was raised, else None.
    alpha : ndarray (n_loops, ny, nx)
        Disk margin [-] (0 where the nominal loop is unstable); NaN where no value.
    gain_min, gain_max : ndarray (n_loops, ny, nx)
        Gain-margin interval of the disk [-] (``gain_max`` may be inf); NaN where no value.
    phase_margin_deg : ndarray (n_loops, ny, nx)
        Phase margin of the disk [deg].
    peak_sensitivity : ndarray (n_loops, ny, nx)
        ``max |S|`` [-].
    omega : ndarray (n_loops, ny, nx)
        Frequency of the smallest margin [rad/s].
    stable : ndarray of bool (n_loops, ny, nx)
        Nominal closed loop stable (False where no value).
    thrust_fraction : ndarray (ny, nx)
        ``f_bar / f_max`` of the grid's hover (NaN where none): above 1 the margins are those of a
        loop the propeller cannot fly (Fig. 7 counts every vehicle there as failing).
    dt : float
        Sample time [s].
    noise : NoiseModel
    process_noise : float, ndarray or None
        ``Q_w`` argument of the third loop.
    skew : float
    n_freq : int
    """

    xs: np.ndarray
    ys: np.ndarray
    loops: tuple
    status: np.ndarray
    error: np.ndarray
    alpha: np.ndarray
    gain_min: np.ndarray
    gain_max: np.ndarray
    phase_margin_deg: np.ndarray
    peak_sensitivity: np.ndarray
    omega: np.ndarray
    stable: np.ndarray
    thrust_fraction: np.ndarray
    dt: float
    noise: NoiseModel
    process_noise: Any
    skew: float
    n_freq: int

    @property
    def shape(self) -> tuple[int, int]:
        return self.status.shape

    @property
    def ok(self) -> np.ndarray:
        """Boolean map: margins computed."""
        return self.status == "ok"

    @property
    def feasible(self) -> np.ndarray:
        """Boolean map: margins computed at a hover with ``f_bar <= f_max``."""
        return self.ok & (np.nan_to_num(self.thrust_fraction, nan=np.inf) <= 1.0)

    def loop(self, name: str, field: str = "alpha") -> np.ndarray:
        """The map ``(ny, nx)`` of ``field`` (one of :data:`MARGIN_FIELDS` or 'stable') for loop ``name``."""
        if name not in self.loops:
            raise InputError("name", name, f"must be one of the loops {self.loops}")
        if field not in MARGIN_FIELDS + ("stable",):
            raise InputError("field", field, f"must be one of {MARGIN_FIELDS + ('stable',)}")
        return getattr(self, field)[self.loops.index(name)]

    def at(self, x: float, y: float, tol: float = 1e-9) -> dict:
        """Status and ``{loop: {field: value}}`` at the grid point ``(x, y)`` [m] (InputError if not on the grid)."""
        jx, iy = int(np.argmin(np.abs(self.xs - x))), int(np.argmin(np.abs(self.ys - y)))
        if abs(self.xs[jx] - x) > tol or abs(self.ys[iy] - y) > tol:
            raise InputError("(x, y)", (x, y), "is not a point of the grid")
        return {"x": float(self.xs[jx]), "y": float(self.ys[iy]), "status": str(self.status[iy, jx]),
                "loops": {name: {f: float(getattr(self, f)[li, iy, jx]) for f in MARGIN_FIELDS}
                          | {"stable": bool(self.stable[li, iy, jx])} for li, name in enumerate(self.loops)}}

    def as_dict(self) -> dict:
        """JSON-ready (strict JSON): None for NaN; an infinite ``gain_max`` is None too (status 'ok')."""
        pn = self.process_noise
        pn = None if pn is None else (float(pn) if np.ndim(pn) == 0 else np.asarray(pn, dtype=float).tolist())
        margins = {}
        for li, name in enumerate(self.loops):
            d = {f: _none_for_nan(np.where(np.isinf(getattr(self, f)[li]), np.nan, getattr(self, f)[li]))
                 for f in MARGIN_FIELDS}
            d["stable"] = np.where(self.ok, self.stable[li], None).tolist()
            margins[name] = d
        return {"xs": self.xs.tolist(), "ys": self.ys.tolist(), "loops": list(self.loops), "dt": self.dt,
                "noise": self.noise.as_dict(), "process_noise": pn, "skew": self.skew, "n_freq": self.n_freq,
                "status": self.status.tolist(), "error": self.error.tolist(),
                "thrust_fraction": _none_for_nan(self.thrust_fraction), "margins": margins}

    @classmethod
    def from_dict(cls, d: Mapping) -> "MarginsGrid":
        """Inverse of :meth:`as_dict` (``gain_max`` None at an 'ok' point is inf)."""
        status = np.array(d["status"], dtype=object)
        loops = tuple(d["loops"])
        ok = status == "ok"

        def arr(v):
            return np.array([[math.nan if x is None else float(x) for x in row] for row in v], dtype=float)

        fields = {f: np.stack([arr(d["margins"][n][f]) for n in loops]) for f in MARGIN_FIELDS}
        fields["gain_max"] = np.where(np.isnan(fields["gain_max"]) & ok, np.inf, fields["gain_max"])
        stable = np.stack([np.array([[bool(x) for x in row] for row in d["margins"][n]["stable"]]) for n in loops])
        pn = d["process_noise"]
        return cls(xs=np.asarray(d["xs"], dtype=float), ys=np.asarray(d["ys"], dtype=float), loops=loops,
                   status=status, error=np.array(d["error"], dtype=object), stable=stable,
                   thrust_fraction=arr(d["thrust_fraction"]), dt=float(d["dt"]),
                   noise=NoiseModel(**d["noise"]), process_noise=pn if pn is None or np.ndim(pn) == 0 else np.asarray(pn),
                   skew=float(d["skew"]), n_freq=int(d["n_freq"]), **fields)


def _check_arguments(hgrid, dt, noise, process_noise, skew, n_freq) -> None:
    """InputError for the caller's arguments (before the sweep, so that no point is recorded as failed for them)."""
    from ..analysis.hover import solve_hover
    from ..analysis.estimation import process_covariance
    from ..analysis.linearize import discretize
    from ..analysis.lqr import design_model

    if not isinstance(hgrid, HoverGrid):
        raise InputError("hgrid", type(hgrid).__name__, "must be a HoverGrid (spinlin.studies.design_maps.hover_grid)")
    if not isinstance(noise, NoiseModel):
        raise InputError("noise", noise, "must be a NoiseModel")
    if isinstance(skew, (bool, np.bool_)) or not isinstance(skew, numbers.Real) or not -1.0 <= skew <= 1.0:
        raise InputError("skew", skew, "must be a number in [-1, 1]")
    if isinstance(n_freq, (bool, np.bool_)) or not isinstance(n_freq, numbers.Integral) or n_freq < 10:
        raise InputError("n_freq", n_freq, "must be an integer >= 10")
    if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, numbers.Real) or not (math.isfinite(dt) and dt > 0):
        raise InputError("dt", dt, "sample time must be a finite number > 0 s")
    pts = np.argwhere(hgrid.exists)
    if process_noise is not None and len(pts):  # shape / sign rules need the design model's states
        i, j = pts[0]
        v = design_vehicle(float(hgrid.xs[j]), float(hgrid.ys[i]))
        try:
            h = solve_hover(v, guess=np.asarray(hgrid.guess(i, j)), check_limits=False)
        except NoHoverSolution:  # the point will say so; the rules are then checked point by point
            return
        process_covariance(process_noise, discretize(design_model(v, h), float(dt)))


def margins_grid(hgrid: HoverGrid, *, dt: float = DT, noise: NoiseModel = NoiseModel(),
                 process_noise=DEFAULT_PROCESS_NOISE, skew: float = 0.0, n_freq: int = 1000, executor=None,
                 out_dir=None, resume: bool = False, quiet: bool = False) -> MarginsGrid:
    """Loop margins at every point of ``hgrid`` with a hover (one sweep point per grid row).

    Parameters
    ----------
    hgrid : HoverGrid
        Grid and hovers (:func:`spinlin.studies.design_maps.hover_grid`); each point is analysed on
        the grid's hover (its rates are the guess of the hover solve).
    dt : float
        Sample time [s] (Zhang2019 (46); default 1 ms).
    noise : NoiseModel
        Noise the Kalman filters (47)-(49) are designed for (default SPEC §5).
    process_noise : float, array_like (n,) or (n, n), or None
        ``Q_w`` of the ``lqg_process_noise`` loop: per-step sigmas in state units (default 1e-3 on
        every state) or the covariance; None: that loop is not computed.
    skew : float
        Disk skew in ``[-1, 1]`` [-] (0: balanced).
    n_freq : int
        Frequency grid points up to ``pi / dt`` (:func:`spinlin.analysis.margins.disk_margin`).
    executor : spinlin.studies.sweep_executors.Executor, optional
        Default serial.
    out_dir : path, optional
        Sweep directory (default: a temporary directory).
    resume, quiet : bool
        As :func:`spinlin.studies.sweep.run_sweep`.

    Returns
    -------
    MarginsGrid

    Raises
    ------
    InputError
        Naming ``hgrid``, ``noise``, ``skew``, ``n_freq``, ``dt`` or ``process_noise``.
    """
    _check_arguments(hgrid, dt, noise, process_noise, skew, n_freq)
    pn = None if process_noise is None else (
        float(process_noise) if np.ndim(process_noise) == 0 else np.asarray(process_noise, dtype=float).tolist())
    opts = {"dt": float(dt), "process_noise": pn, "skew": float(skew), "n_freq": int(n_freq), **noise.as_dict()}
    chunks = _rows_as_chunks(hgrid.xs, hgrid.ys, hgrid.exists,
                             extra=lambda i, js: {"omega": [hgrid.guess(i, j) for j in js], **opts})
    res = _run_sweep("design-margins", margins_chunk_point, chunks, 0, out_dir, executor, resume, quiet)
    loops = _loop_names(process_noise)
    ny, nx = hgrid.shape
    status = np.full((ny, nx), "no_hover", dtype=object)
    error = np.full((ny, nx), None, dtype=object)
    vals = {f: np.full((len(loops), ny, nx), np.nan) for f in MARGIN_FIELDS}
    stable = np.zeros((len(loops), ny, nx), dtype=bool)
    for rec in res.records:
        r = rec["result"]
        for k, (i, j) in enumerate(rec["point"]["ij"]):
            status[i, j], error[i, j] = r["status"][k], r["error"][k]
            for li, name in enumerate(loops):
                for f in MARGIN_FIELDS:
                    vals[f][li, i, j] = r["margins"][name][f][k]
                stable[li, i, j] = bool(r["margins"][name]["stable"][k])
    return MarginsGrid(xs=np.asarray(hgrid.xs, dtype=float), ys=np.asarray(hgrid.ys, dtype=float), loops=loops,
                       status=status, error=error, stable=stable, dt=float(dt), noise=noise,
                       thrust_fraction=np.array(hgrid.thrust_fraction, dtype=float),
                       process_noise=process_noise, skew=float(skew), n_freq=int(n_freq), **vals)


# --------------------------------------------------------------------------- margins against Fig. 7 failures
@dataclass(frozen=True)
class SpearmanResult:
    """Spearman's rank correlation of a margin and a failure count over the grid points with both.

    Attributes
    ----------
    rho : float
        Rank correlation in ``[-1, 1]`` (NaN with fewer than 3 points or a constant variable).
    pvalue : float
        Two-sided p-value of ``scipy.stats.spearmanr`` (null: no monotonic association).
    n : int
        Points used.
    """

    rho: float
    pvalue: float
    n: int

    def as_dict(self) -> dict:
        """JSON-ready (None for NaN)."""
        f = lambda v: None if math.isnan(v) else float(v)  # noqa: E731
        return {"rho": f(self.rho), "pvalue": f(self.pvalue), "n": self.n}


def failure_correlation(margin, failures) -> SpearmanResult:
    """Spearman's rank correlation between a margin map and a failure-count map (``scipy.stats.spearmanr``).

    Parameters
    ----------
    margin, failures : array_like of float, same shape
        E.g. :meth:`MarginsGrid.loop` ``(name, 'alpha')`` [-] and Fig. 7 failures (out of ``n_vehicles``);
        points where either is NaN are left out.

    Returns
    -------
    SpearmanResult
        A robust loop should fail less: a negative ``rho`` is the expected sign.

    Raises
    ------
    InputError
        Naming ``failures`` when the shapes differ.
    """
    import scipy.stats

    a, f = np.asarray(margin, dtype=float), np.asarray(failures, dtype=float)
    if a.shape != f.shape:
        raise InputError("failures", f.shape, f"must have the shape of the margin map {a.shape}")
    m = np.isfinite(a) & np.isfinite(f)
    n = int(np.count_nonzero(m))
    if n < 3 or np.ptp(a[m]) == 0 or np.ptp(f[m]) == 0:
        return SpearmanResult(math.nan, math.nan, n)
    r = scipy.stats.spearmanr(a[m], f[m])
    return SpearmanResult(float(r.statistic), float(r.pvalue), n)


def failures_vs_margins(mgrid: MarginsGrid, failures, field: str = "alpha") -> dict[str, SpearmanResult]:
    """:func:`failure_correlation` of each loop's ``field`` map with the failures of that loop.

    Parameters
    ----------
    mgrid : MarginsGrid
    failures : array_like (ny, nx) or mapping loop -> array_like (ny, nx)
        One Fig. 7 failure map for every loop, or one per loop (loops missing from the mapping are skipped).
    field : str
        One of :data:`MARGIN_FIELDS`.

    Returns
    -------
    dict
        ``{loop: SpearmanResult}``.
    """
    per_loop = failures if isinstance(failures, Mapping) else {name: failures for name in mgrid.loops}
    unknown = [k for k in per_loop if k not in mgrid.loops]
    if unknown:
        raise InputError("failures", unknown, f"keys must be loops of the grid {mgrid.loops}")
    return {name: failure_correlation(mgrid.loop(name, field), per_loop[name]) for name in mgrid.loops
            if name in per_loop}
