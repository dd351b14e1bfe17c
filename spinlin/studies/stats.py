"""Confidence intervals for Monte Carlo tables (numeric core; thin wrappers over scipy.stats).

Every benchmark cell is an estimate with a 95 % interval: success rates use the Wilson score
interval (``scipy.stats.binomtest(...).proportion_ci``), medians the distribution-free
order-statistic interval (``scipy.stats.quantile_test``; no seed, no bootstrap), means the
Student-t interval.  Runs that never settle enter the medians as ``+inf`` (a median time is then
only finite when more than half of the runs settled), so failures are never silently dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["Estimate", "proportion", "median", "mean"]


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its confidence interval.

    Attributes
    ----------
    value, low, high : float
        Estimate and interval bounds (units of the data; ``nan`` bound: too few samples for the
        requested confidence, ``inf``: unbounded).
    n : int
        Sample size.
    method : str
        'wilson', 'order-statistic' or 't'.
    """

    value: float
    low: float
    high: float
    n: int
    method: str
    confidence: float = 0.95

    def as_dict(self) -> dict:
        """JSON-ready dict; infinities become the strings ``"inf"``/``"-inf"`` (JSON has no infinity and
        ``nan`` is written as ``null``), so ``float()`` of every entry restores the estimate exactly."""
        def enc(x):
            return ("inf" if x > 0 else "-inf") if math.isinf(x) else x
        return {"value": enc(self.value), "low": enc(self.low), "high": enc(self.high), "n": self.n,
                "method": self.method}

    @classmethod
    def from_dict(cls, d: dict) -> "Estimate":
        """Inverse of :meth:`as_dict` (also for a dict read back from JSON: ``null`` -> nan, ``"inf"`` -> inf)."""
        def dec(x):
            return math.nan if x is None else float(x)
        return cls(dec(d["value"]), dec(d["low"]), dec(d["high"]), int(d["n"]), d["method"])

    def format(self, fmt: str = ".3g", scale: float = 1.0) -> str:
        """``value [low, high]`` for a table cell (``—`` for a missing value, ``∞`` for unbounded)."""
        def f(x):
            if x is None or (isinstance(x, float) and math.isnan(x)):
                return "—"
            if math.isinf(x):
                return "∞" if x > 0 else "−∞"
            return format(x * scale, fmt)
        return f"{f(self.value)} [{f(self.low)}, {f(self.high)}]"


def _check_conf(confidence: float) -> None:
    if not 0 < confidence < 1:
        raise ValueError(f"confidence = {confidence!r} must be in (0, 1)")


def proportion(successes, confidence: float = 0.95) -> Estimate:
    """Success rate of boolean outcomes with the Wilson score interval.

    Parameters
    ----------
    successes : array_like of bool
        One entry per Monte Carlo run.
    confidence : float
        Two-sided confidence level [-].
    """
    _check_conf(confidence)
    s = np.asarray(successes, dtype=bool).ravel()
    n, k = int(s.size), int(s.sum())
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0, "wilson", confidence)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return Estimate(k / n, float(ci.low), float(ci.high), n, "wilson", confidence)


def median(values, confidence: float = 0.95) -> Estimate:
    """Median with the distribution-free order-statistic interval.

    Parameters
    ----------
    values : array_like of float
        ``nan`` entries are treated as ``+inf`` (e.g. a settling time that was never reached).
    confidence : float
    """
    _check_conf(confidence)
    x = np.asarray(values, dtype=float).ravel()
    x = np.where(np.isnan(x), np.inf, x)
    n = int(x.size)
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0, "order-statistic", confidence)
    med = float(np.median(x)) if np.isfinite(np.sort(x)[(n - 1) // 2 : n // 2 + 1]).all() else math.inf
    ci = stats.quantile_test(x, q=np.median(x[np.isfinite(x)]) if np.isfinite(x).any() else 0.0,
                             p=0.5).confidence_interval(confidence)
    return Estimate(med, float(ci.low), float(ci.high), n, "order-statistic", confidence)


def mean(values, confidence: float = 0.95) -> Estimate:
    """Mean with the Student-t interval (``nan`` entries dropped; ``n`` counts the rest)."""
    _check_conf(confidence)
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0, "t", confidence)
    m = float(x.mean())
    if n == 1:
        return Estimate(m, math.nan, math.nan, 1, "t", confidence)
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return Estimate(m, m - half, m + half, n, "t", confidence)
