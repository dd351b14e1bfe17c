"""Helpers shared by the benchmark scenarios (:mod:`spinlin.studies.scenarios`, :mod:`.scenario_gains`,
:mod:`.scenario_perturbation`): seeded streams, per-member recovery metrics and their summary estimates."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from . import stats
from .benchmark import BatchRun, ControllerSpec, Plant, completed, settling_time

__all__ = ["SETTLE_DEG", "recovery_metrics", "summary", "child", "est", "nanmean", "specs_for", "scenario_doc",
           "swashplateless"]

SETTLE_DEG = 2.0  # issue #5: settling of the tilt to 2 deg

_PARAMS_DOC = """

    Parameters
    ----------
    size : dict
        Monte Carlo sizes (an entry of :data:`spinlin.studies.scenarios.SIZES`).
    seed : int
        Master seed; the draws come from a ``SeedSequence`` child per (scenario, plant).
    plants : sequence of Plant
        Plants to fly (:data:`spinlin.studies.benchmark.PLANTS`); ``size`` may restrict a scenario to
        some of them (key ``plants_<scenario>``).
    specs : sequence of ControllerSpec
        Controllers (:func:`spinlin.studies.benchmark.default_specs`).{extra}

    Returns
    -------
    dict
        ``config`` (what was run, SI units / degrees as named), ``rows`` (summary rows, estimates as
        ``{{"value", "low", "high", "n", "method"}}``) and ``raw`` (per-draw arrays for the figures).
"""


def scenario_doc(extra: str = ""):
    """Append the shared numpydoc Parameters/Returns of the scenario functions to a docstring."""
    def deco(f):
        if f.__doc__ is not None:  # None under python -OO
            f.__doc__ = f.__doc__.rstrip() + _PARAMS_DOC.format(extra=extra)
        return f
    return deco


def nanmean(a: np.ndarray, axis: int = -1) -> np.ndarray:
    """Mean over the finite entries along ``axis`` (nan where there are none; no warning)."""
    a = np.asarray(a)
    ok = np.isfinite(a)
    cnt = ok.sum(axis=axis)
    tot = np.where(ok, a, 0).sum(axis=axis)
    return np.where(cnt > 0, tot / np.maximum(cnt, 1), np.nan)


def est(e: stats.Estimate) -> dict:
    """JSON-ready dict of an estimate."""
    return e.as_dict()


def child(seed: int, scenario: str, plant: str) -> np.random.Generator:
    """Independent, reproducible stream per (scenario, plant) (same stream for every controller)."""
    key = [seed] + [ord(c) for c in f"{scenario}/{plant}"]
    return np.random.default_rng(np.random.SeedSequence(key))


def swashplateless(plant: Plant) -> bool:
    """The plant flies the swashplateless vehicle (MNV and the attitude-only LQR need its three inputs)."""
    return plant.vehicle().kind == "swashplateless"


def specs_for(plant: Plant, specs: Sequence[ControllerSpec]) -> list[ControllerSpec]:
    """The monospinner flies the position-holding LQR alone (MNV and attitude-only need three inputs)."""
    if swashplateless(plant):
        return list(specs)
    return [s for s in specs if s.family == "lqr_pos"]


def recovery_metrics(run: BatchRun, tol_deg: float = SETTLE_DEG) -> dict:
    """Per-member recovery metrics of a :class:`BatchRun`.

    Parameters
    ----------
    run : BatchRun
    tol_deg : float
        Settling tolerance of the attitude error [deg].

    Returns
    -------
    dict of ndarray (N,)
        ``success`` (ran to the end and the tilt stays below ``tol_deg`` from a settling time <= 90 % of
        the run on), ``settle`` [s] (nan: never), ``peak_tilt`` [deg], ``drift`` (max horizontal distance
        from the start) [m], ``final_tilt`` [deg], ``effort`` [N^2 s], ``t_limit`` [s], ``sat_frequency``
        [-] (fraction of control periods with a saturated input).
    """
    t = run.res.t
    err = np.degrees(run.attitude_error())
    st = settling_time(t, err, tol_deg)
    ok = completed(run.res) & np.isfinite(st) & (st <= 0.9 * t[-1])
    s = run.res.position
    d = np.hypot(s[:, :, 0] - s[:, :1, 0], s[:, :, 1] - s[:, :1, 1])
    with np.errstate(all="ignore"):
        peak, drift = np.nanmax(err, axis=1), np.nanmax(d, axis=1)
    return {"success": ok, "settle": st, "peak_tilt": peak, "final_tilt": err[:, -1],
            "drift": drift, "effort": run.effort, "t_limit": run.t_limit,
            "sat_frequency": np.asarray(run.res.saturation_frequency, dtype=float)}


def summary(met: dict, sel: np.ndarray) -> dict:
    """Estimates over the members ``sel``: success rate (Wilson), medians (order-statistic) of settling
    (never: +inf), peak tilt, drift, effort and time at the limit, every one over *all* members (so
    each is defined whatever the success rate; a diverged run's drift counts as +inf)."""
    sel = np.asarray(sel)
    drift = np.where(np.isfinite(met["drift"][sel]), met["drift"][sel], np.inf)
    return {"success": est(stats.proportion(met["success"][sel])), "settle": est(stats.median(met["settle"][sel])),
            "peak_tilt": est(stats.median(met["peak_tilt"][sel])), "drift": est(stats.median(drift)),
            "effort": est(stats.median(met["effort"][sel])), "t_limit": est(stats.median(met["t_limit"][sel]))}
