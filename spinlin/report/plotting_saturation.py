"""Figures of the saturation validation of :mod:`spinlin.studies.saturation_check` (issue #11 §4).

Like :mod:`spinlin.report.plotting`: every function builds a :class:`matplotlib.figure.Figure`
directly (no ``pyplot``), saves a PNG to ``path`` atomically and returns the path.  Inputs are the
study's objects (:class:`~spinlin.studies.saturation_check.SigmaUMap`,
:class:`~spinlin.studies.saturation_check.ValidationLevel`) or anything with the same attributes.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Rectangle

from ..errors import InputError
from .plotting import _COLORS, _save

__all__ = ["plot_sigma_u_maps", "plot_map_comparison", "plot_validation"]


def _edges(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    d = np.diff(a)
    step = d[0] if d.size else 0.01
    return np.concatenate([[a[0] - step / 2], a[:-1] + d / 2, [a[-1] + step / 2]])


def _map_axes(fig, ax, m, Z, *, norm=None, cmap="viridis", vmin=None, vmax=None, label="", title="", chosen=None):
    """One map over the electronics position: hatched where there is no value, chosen design starred."""
    xe, ye = _edges(m.xs), _edges(m.ys)
    ax.add_patch(Rectangle((xe[0], ye[0]), xe[-1] - xe[0], ye[-1] - ye[0], facecolor="white", edgecolor="0.5",
                           hatch="///", linewidth=0.0, zorder=0))
    Zm = np.ma.masked_where(~np.isfinite(Z), Z)
    pc = ax.pcolormesh(xe, ye, Zm, cmap=cmap, norm=norm, vmin=None if norm else vmin, vmax=None if norm else vmax,
                       zorder=1)
    cb = fig.colorbar(pc, ax=ax, shrink=0.85, pad=0.02)
    cb.set_label(label, fontsize=8)
    if chosen is not None:
        ax.plot([chosen[0]], [chosen[1]], "*", color="red", mec="k", ms=12, zorder=4)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("electronics x [m]", fontsize=8)
    ax.set_ylabel("electronics y [m]", fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)


def _check_map(m) -> None:
    missing = [a for a in ("xs", "ys", "sigma_u", "sigma_u_act", "measurement_fraction", "log10_p", "log10_p_margin",
                           "noise") if not hasattr(m, a)]
    if missing:
        raise InputError("m", type(m).__name__, f"lacks the SigmaUMap attributes {missing}")


def plot_sigma_u_maps(m, path, *, chosen: tuple[float, float] | None = None, title: str | None = None) -> Path:
    """Three maps: ``sigma_u`` of (54b) / ``sigma_act``, its actuator part / ``sigma_act`` and the measurement share.

    Parameters
    ----------
    m : SigmaUMap
        ``sigma_u``, ``sigma_u_act`` [N], ``measurement_fraction`` [-] on the grid ``xs``, ``ys`` [m];
        ``noise.sigma_actuator`` [N].
    path : path-like
    chosen : (x, y), optional
        Design to mark [m].
    title : str, optional
    """
    _check_map(m)
    sa = m.noise.sigma_actuator
    r, ra = m.sigma_u / sa, m.sigma_u_act / sa
    fig = Figure(figsize=(16.5, 5.6))
    axs = fig.subplots(1, 3, gridspec_kw={"wspace": 0.45})
    hi = float(np.nanmax(r)) if np.isfinite(r).any() else 2.0
    norm = LogNorm(vmin=1.0, vmax=max(hi, 1.01))
    _map_axes(fig, axs[0], m, r, norm=norm, cmap="magma_r", label="σ_u / σ_act [-] (log)",
              title=f"σ_u of (54b) / σ_act (σ_act = {sa:g} N)", chosen=chosen)
    _map_axes(fig, axs[1], m, ra, norm=norm, cmap="magma_r", label="σ_u,act / σ_act [-] (log)",
              title="actuator-noise part / σ_act", chosen=chosen)
    mf = m.measurement_fraction
    lo = max(float(np.nanmin(mf[mf > 0])) if np.any(mf > 0) else 1e-6, 1e-8)
    _map_axes(fig, axs[2], m, np.where(mf > 0, mf, np.nan), norm=LogNorm(vmin=lo, vmax=1.0), cmap="viridis",
              label="σ_u,meas² / σ_u² [-] (log)", title="measurement-noise share of the variance", chosen=chosen)
    fig.legend(handles=[Patch(facecolor="white", edgecolor="0.5", hatch="///", label="no hover solution")],
               loc="lower center", ncol=1, fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def plot_map_comparison(m, path, *, tol_decades: float = 0.2, chosen: tuple[float, float] | None = None,
                        title: str | None = None) -> Path:
    """``log10 P`` of (54) against the margin-only predictor: scatter over the cells and the difference map.

    Parameters
    ----------
    m : SigmaUMap
    path : path-like
    tol_decades : float
        Half-width of the band drawn about the identity [decades].
    chosen : (x, y), optional
    title : str, optional
    """
    _check_map(m)
    good = np.isfinite(m.log10_p) & np.isfinite(m.log10_p_margin)
    fig = Figure(figsize=(13.0, 5.6))
    ax, ax2 = fig.subplots(1, 2, gridspec_kw={"wspace": 0.35})
    x, y = m.log10_p_margin[good], m.log10_p[good]
    c = (m.sigma_u / m.noise.sigma_actuator)[good]
    sc = ax.scatter(x, y, c=c, s=10, cmap="magma_r", norm=LogNorm(vmin=1.0, vmax=max(float(c.max()), 1.01)), zorder=2)
    cb = fig.colorbar(sc, ax=ax, shrink=0.85, pad=0.02)
    cb.set_label("σ_u / σ_act [-] (log)", fontsize=8)
    lo = float(min(x.min(), y.min())) if x.size else -10.0
    t = np.array([lo, 0.0])
    ax.plot(t, t, "k-", lw=0.8, label="identity")
    ax.fill_between(t, t - tol_decades, t + tol_decades, color="0.6", alpha=0.4, label=f"±{tol_decades:g} decades")
    ax.set_xlabel("log10 P, margin-only (σ_u = σ_act)", fontsize=8)
    ax.set_ylabel("log10 P, Zhang2019 (54)", fontsize=8)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("per cell of the design grid", fontsize=9)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    d = m.log10_p - m.log10_p_margin
    dmax = float(np.nanmax(np.abs(d))) if np.isfinite(d).any() else 1.0
    _map_axes(fig, ax2, m, np.where(good, d, np.nan), norm=LogNorm(vmin=min(1e-3, max(dmax, 1e-3) / 10),
                                                                   vmax=max(dmax, 1e-3)),
              cmap="cividis", label="log10 P (54) − log10 P margin-only [decades] (log)",
              title="difference (54) − margin-only", chosen=chosen)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _interval(level) -> tuple[float, float]:
    lo, hi = level.observed.interval
    return float(lo), float(hi)


def plot_validation(levels: Sequence, path, *, tolerance: float = 1.25, title: str | None = None) -> Path:
    """Predicted against observed per-step saturation frequency (log axes), both predictors, identity line.

    Parameters
    ----------
    levels : sequence of ValidationLevel
        ``prediction.log10_p``, ``prediction.log10_p_margin`` and ``observed.frequency``,
        ``observed.interval`` (the horizontal bars), ``label``.
    path : path-like
    tolerance : float
        Factor of the band drawn about the identity [-].
    title : str, optional
    """
    levels = list(levels)
    if not levels:
        raise InputError("levels", "[]", "need at least one ValidationLevel")
    fig = Figure(figsize=(7.6, 6.6))
    ax = fig.add_subplot()
    obs = np.array([lv.observed.frequency for lv in levels])
    ivs = np.array([_interval(lv) for lv in levels])
    p54 = np.array([10.0 ** lv.prediction.log10_p for lv in levels])
    pm = np.array([10.0 ** lv.prediction.log10_p_margin for lv in levels])
    vals = np.concatenate([obs[obs > 0], ivs[:, 0][ivs[:, 0] > 0], p54[p54 > 0]])
    floor = 10.0 ** max(math.floor(math.log10(vals.min())) - 1 if vals.size else -5, -12)
    shown = np.maximum(pm, floor)
    xerr = np.abs(np.vstack([obs - ivs[:, 0], ivs[:, 1] - obs]))
    ax.errorbar(obs, p54, xerr=xerr, fmt="o", color=_COLORS[0], ms=7, capsize=3, label="Zhang2019 (54)", zorder=3)
    ax.errorbar(obs, shown, xerr=xerr, fmt="s", color=_COLORS[1], mfc="none", ms=7, capsize=3,
                label="margin-only (σ_u = σ_act)", zorder=3)
    below = pm < floor
    if below.any():
        ax.plot(obs[below], shown[below], "v", color=_COLORS[1], ms=9, zorder=4, label=f"margin-only < {floor:.0e}")
    for lv, o, p in zip(levels, obs, p54):
        ax.annotate(lv.label, (o, p), xytext=(6, -10), textcoords="offset points", fontsize=7)
    lo, hi = floor, 1.0
    t = np.array([lo, hi])
    ax.plot(t, t, "k-", lw=0.8, label="identity")
    ax.fill_between(t, t / tolerance, t * tolerance, color="0.6", alpha=0.35, label=f"factor {tolerance:g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("observed saturated fraction of control steps (95 % interval: Wilson ∪ batch means)", fontsize=8)
    ax.set_ylabel("predicted per-step probability", fontsize=8)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left")
    if title:
        ax.set_title(title, fontsize=9)
    return _save(fig, path)
