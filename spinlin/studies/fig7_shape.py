"""Shape of a Fig. 7 failure map, compared with what Zhang2019 Sec. 5.2.3 says of its Figs. 6-7.

The paper's geometry and perturbation range are unpublished, so a spinlin failure map cannot be
compared with Fig. 7 cell by cell or by level; what the paper does state is a *shape*:

    "in both Figs. 6 and 7, there is a good, relatively flat region of electronics positions which
    have a similar small number of failure cases (respectively a low probability of input
    saturation). The electronics' position was chosen as (-0.32, -0.03, 0) m [...] based on good
    performance in both metrics"  (Zhang2019 Sec. 5.2.3)

:func:`shape_metrics` turns that sentence into numbers that a map either has or has not:

* **good region** (:func:`good_region`): the simulated cells whose failure count is "similar" to the
  best cell's -- not above the upper bound of the best cell's 95 % Wilson interval of the failure
  fraction (a cell the Monte Carlo cannot tell from the best one).  "Flat" = the region holds at
  least ``min_good_fraction`` (default 10 %) of the simulated cells and is not all of them (a map
  where everything fails, or nothing does, has no shape to compare); "small" = no cell of the region
  loses more than ``small_fraction`` (default 25 %) of its vehicles (a region of cells that all lose
  half their vehicles is flat but not good);
* **agreement with Fig. 6**: Spearman's rank correlation between the failure counts and Fig. 6's
  ``log10 P`` over the cells where both exist (``scipy.stats.spearmanr``; > 0: positions that
  saturate more often also fail more often), and the overlap of the good region with the same
  number of lowest-``log10 P`` cells (threshold-free: the fraction of the good region among the
  ``k`` best Fig. 6 cells, ``k`` = size of the good region).  Cells whose hover thrust exceeds
  ``f_max`` fail in both maps for a trivial reason (log10 P ~ 0, every vehicle saturates), so the
  correlation is also given over the cells with ``f_bar <= f_max`` only (``feasible``), a harder
  test that a coarse grid may not decide;
* **chosen design inside**: the chosen position's own Monte Carlo count is within the good-region
  threshold.

:func:`reproduces_shape` combines them: a flat and small good region exists, the rank correlation with
Fig. 6 (all hover cells) is positive at the 5 % level, and the chosen design lies in the good region.  The level
(how many of the good cells' vehicles fail) is reported, never used: it depends on the unpublished
perturbation range.

Numeric core of the studies layer: no plotting.  Units: positions [m]; counts [-].
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .stats import proportion

__all__ = ["good_region", "shape_metrics", "reproduces_shape", "MIN_GOOD_FRACTION", "SMALL_FRACTION", "ALPHA"]

#: A good region must hold at least this fraction of the simulated cells to count as a region [-].
MIN_GOOD_FRACTION = 0.10
#: No cell of a good region may lose more than this fraction of its vehicles ("a small number") [-].
SMALL_FRACTION = 0.25
#: Significance level of the rank correlation with Fig. 6 [-].
ALPHA = 0.05


def _counts(failures, n_vehicles) -> tuple[np.ndarray, int]:
    f = np.asarray(failures, dtype=float)
    n = int(n_vehicles)
    if n < 1:
        raise InputError("n_vehicles", n_vehicles, "must be an integer >= 1")
    fin = f[np.isfinite(f)]
    if np.any(fin < 0) or np.any(fin > n) or np.any(fin != np.round(fin)):
        raise InputError("failures", failures, f"must be whole counts in [0, {n}] (NaN: not simulated)")
    return f, n


def good_region(failures, n_vehicles: int, confidence: float = 0.95) -> tuple[np.ndarray, float]:
    """Cells whose failure fraction is not above the best cell's Wilson upper bound.

    Parameters
    ----------
    failures : array_like
        Failure counts per cell [-]; NaN where nothing was simulated (no hover, no controller).
    n_vehicles : int
        Vehicles per cell [-].
    confidence : float
        Level of the best cell's two-sided Wilson interval [-].

    Returns
    -------
    mask : ndarray of bool
        Same shape as ``failures``; False where NaN.
    threshold : float
        The largest failure count [-] inside the region (NaN when no cell was simulated).
    """
    f, n = _counts(failures, n_vehicles)
    ok = np.isfinite(f)
    if not ok.any():
        return np.zeros(f.shape, dtype=bool), math.nan
    best = int(np.min(f[ok]))
    hi = proportion([True] * best + [False] * (n - best), confidence).high
    threshold = float(math.floor(hi * n + 1e-9))
    return ok & (np.nan_to_num(f, nan=np.inf) <= threshold), threshold


def _spearman(a, b, mask):
    from scipy.stats import spearmanr

    if mask.sum() >= 3 and np.ptp(a[mask]) > 0 and np.ptp(b[mask]) > 0:
        r = spearmanr(a[mask], b[mask])
        return float(r.statistic), float(r.pvalue)
    return None, None


def shape_metrics(failures, log10_p, n_vehicles: int, xs, ys, chosen_failures=None, *, feasible=None,
                  min_good_fraction: float = MIN_GOOD_FRACTION, small_fraction: float = SMALL_FRACTION) -> dict:
    """Numbers that describe a Fig. 7 map's shape (see the module docstring).

    Parameters
    ----------
    failures : array_like (ny, nx)
        Failure counts [-], NaN where not simulated.
    log10_p : array_like (ny, nx)
        Fig. 6 ``log10 P`` on the same cells (NaN where unknown).
    n_vehicles : int
        Vehicles per cell [-].
    xs, ys : array_like
        Cell positions [m] (``failures[iy, ix]`` is at ``(xs[ix], ys[iy])``).
    chosen_failures : int, optional
        The chosen design's own Monte Carlo count [-] (None: not evaluated).
    feasible : array_like of bool (ny, nx), optional
        Cells with ``f_bar <= f_max`` (for ``spearman_rho_feasible``; None: not computed).
    min_good_fraction, small_fraction : float
        See :data:`MIN_GOOD_FRACTION`, :data:`SMALL_FRACTION`.

    Returns
    -------
    dict
        ``n_simulated``, ``n_good``, ``good_fraction``, ``good_threshold`` (count), ``best_failures``,
        ``median_failures``, ``good_x`` / ``good_y`` ([min, max] m), ``good_centroid`` ([x, y] m),
        ``flat``, ``small`` (bool), ``spearman_rho``, ``spearman_p``, ``n_compared``,
        ``spearman_rho_feasible``, ``spearman_p_feasible``, ``n_compared_feasible``, ``fig6_overlap`` (fraction of
        the good region among as many lowest-``log10 P`` cells), ``chosen_failures``, ``chosen_in_good``
        (None when not evaluated), ``chosen_percentile`` (fraction of simulated cells with fewer
        failures than the chosen design).  None replaces NaN.
    """
    f, n = _counts(failures, n_vehicles)
    lp = np.asarray(log10_p, dtype=float)
    if lp.shape != f.shape:
        raise InputError("log10_p", lp.shape, f"must have the shape of failures {f.shape}")
    xs, ys = np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)
    if f.shape != (ys.size, xs.size):
        raise InputError("xs, ys", (xs.size, ys.size), f"must match failures[iy, ix] of shape {f.shape}")
    sim = np.isfinite(f)
    good, thr = good_region(f, n)
    n_sim, n_good = int(sim.sum()), int(good.sum())
    out: dict = {"n_simulated": n_sim, "n_good": n_good, "good_threshold": None if math.isnan(thr) else thr,
                 "good_fraction": n_good / n_sim if n_sim else None,
                 "best_failures": float(np.min(f[sim])) if n_sim else None,
                 "median_failures": float(np.median(f[sim])) if n_sim else None}
    iy, ix = np.nonzero(good)
    out["good_x"] = [float(xs[ix].min()), float(xs[ix].max())] if n_good else None
    out["good_y"] = [float(ys[iy].min()), float(ys[iy].max())] if n_good else None
    out["good_centroid"] = [float(xs[ix].mean()), float(ys[iy].mean())] if n_good else None
    out["flat"] = bool(n_sim and n_good < n_sim and n_good >= max(2, math.ceil(min_good_fraction * n_sim)))
    out["small"] = bool(n_good and thr <= small_fraction * n)
    both = sim & np.isfinite(lp)
    out["n_compared"] = int(both.sum())
    out["spearman_rho"], out["spearman_p"] = _spearman(f, lp, both)
    if feasible is None:
        out.update(spearman_rho_feasible=None, spearman_p_feasible=None, n_compared_feasible=None)
    else:
        fe = np.asarray(feasible, dtype=bool)
        if fe.shape != f.shape:
            raise InputError("feasible", fe.shape, f"must have the shape of failures {f.shape}")
        out["n_compared_feasible"] = int((both & fe).sum())
        out["spearman_rho_feasible"], out["spearman_p_feasible"] = _spearman(f, lp, both & fe)
    overlap = None
    if n_good and both.any():
        k = min(n_good, int(both.sum()))
        cells = np.argwhere(both)
        order = np.argsort(lp[both], kind="stable")[:k]
        low6 = np.zeros(f.shape, dtype=bool)
        low6[tuple(cells[order].T)] = True
        overlap = float(np.count_nonzero(low6 & good) / k)
    out["fig6_overlap"] = overlap
    if chosen_failures is None or (isinstance(chosen_failures, float) and math.isnan(chosen_failures)):
        out.update(chosen_failures=None, chosen_in_good=None, chosen_percentile=None)
    else:
        c = float(chosen_failures)
        out.update(chosen_failures=c, chosen_in_good=bool(not math.isnan(thr) and c <= thr),
                   chosen_percentile=float(np.count_nonzero(f[sim] < c) / n_sim) if n_sim else None)
    return out


def reproduces_shape(metrics: dict, alpha: float = ALPHA) -> bool:
    """True when a map has the paper's Fig. 7 shape: a flat and small good region, rank-correlated with
    Fig. 6 (Spearman ρ > 0 with p < ``alpha``, all hover cells) and the chosen design inside the good region."""
    rho, p = metrics.get("spearman_rho"), metrics.get("spearman_p")
    return bool(metrics.get("flat") and metrics.get("small") and rho is not None and rho > 0 and p is not None and p < alpha
                and metrics.get("chosen_in_good"))
