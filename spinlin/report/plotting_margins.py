"""Figures of the disk stability margins (issue #11 §3): :mod:`spinlin.analysis.margins` and the design grid of
:mod:`spinlin.studies.design_margins`.

Like :mod:`spinlin.report.plotting`: each function builds a :class:`matplotlib.figure.Figure` directly
(no ``pyplot``), saves a PNG to ``path`` atomically and returns the path.  Nothing is computed here
(the rank correlations come from :func:`spinlin.studies.design_margins.failures_vs_margins`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..errors import InputError
from .plotting import _COLORS, _save

__all__ = ["plot_loop_margins", "plot_margin_maps", "plot_failures_vs_margin"]

_FIELDS = ("frequencies", "sensitivity", "alpha_curve", "alpha", "omega", "gain_margin", "phase_margin_deg", "skew")


def _label(name: str, m: Any) -> str:
    g_lo, g_hi = m.gain_margin
    hi = "inf" if not math.isfinite(g_hi) else f"{g_hi:.3g}"
    return (f"{name}: alpha = {m.alpha:.3f}, gain [{g_lo:.3f}, {hi}], "
            f"phase {m.phase_margin_deg:.1f} deg at {m.omega:.3g} rad/s")


def plot_loop_margins(loops: Mapping[str, Any], path, *, title: str | None = None) -> Path:
    """``|S|`` and the disk margin ``alpha`` vs frequency for several loops broken at the plant input.

    Parameters
    ----------
    loops : mapping label -> LoopMargins
        E.g. ``{"LQR state feedback": r["state_feedback"][0], "LQR + Kalman": r["lqg"][0], ...}`` of a
        :class:`spinlin.analysis.margins.MarginsResult` ``r`` (any object with the attributes
        ``frequencies`` [rad/s], ``sensitivity`` [-], ``alpha_curve`` [-], ``alpha``, ``omega`` [rad/s],
        ``gain_margin``, ``phase_margin_deg`` [deg] and ``skew``).
    path : path-like or binary file
        PNG written (atomically).
    title : str, optional

    Returns
    -------
    Path

    Raises
    ------
    InputError
        Naming ``loops`` when it is empty or an entry lacks one of the attributes.
    """
    if not isinstance(loops, Mapping) or not loops:
        raise InputError("loops", type(loops).__name__, "must be a non-empty mapping label -> LoopMargins")
    for name, m in loops.items():
        missing = [f for f in _FIELDS if not hasattr(m, f)]
        if missing:
            raise InputError("loops", str(name)[:80], f"entry lacks the LoopMargins attributes {missing}")
    fig = Figure(figsize=(8.0, 6.4))
    ax_s, ax_a = fig.subplots(2, 1, sharex=True)
    for i, (name, m) in enumerate(loops.items()):
        c = _COLORS[i % len(_COLORS)]
        w = np.asarray(m.frequencies, dtype=float)
        ax_s.loglog(w, np.asarray(m.sensitivity, dtype=float), color=c, lw=1.4, label=str(name))
        ax_a.semilogx(w, np.asarray(m.alpha_curve, dtype=float), color=c, lw=1.4, label=_label(str(name), m))
        ax_a.plot([m.omega], [m.alpha], "o", color=c, ms=5)
    ax_s.axhline(1.0, color="k", ls="--", lw=0.8, label="|S| = 1 (continuous LQR bound)")
    ax_s.set_ylabel("|S(e^{j w dt})|  [-]")
    ax_s.grid(True, which="both", alpha=0.3)
    ax_s.legend(fontsize=7, loc="best")
    skews = sorted({float(m.skew) for m in loops.values()})
    ax_a.set_ylabel(f"disk margin alpha(w)  [-] (skew {', '.join(f'{s:g}' for s in skews)})")
    ax_a.set_xlabel("frequency w  [rad/s] (up to the Nyquist frequency pi/dt)")
    top = max(float(np.nanmax(np.asarray(m.alpha_curve, dtype=float))) for m in loops.values())
    ax_a.set_ylim(0.0, min(top * 1.05, 3.0))  # alpha > 2 only near the notches of |S|: clipped at 3
    ax_a.grid(True, which="both", alpha=0.3)
    ax_a.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


# --------------------------------------------------------------------------- design grid
_MAP_FIELDS = ("xs", "ys", "loops", "status")


def _edges(a: np.ndarray) -> np.ndarray:
    """Cell edges of a grid axis (half a spacing beyond the end points)."""
    d = np.diff(a)
    step = d[0] if d.size else 0.01
    return np.concatenate([[a[0] - step / 2], a[:-1] + d / 2, [a[-1] + step / 2]])


def _map_panel(fig, ax, xs, ys, Z, status, norm, cmap, chosen, markers, annotate, above):
    """One map in the style of the Fig. 6-7 design maps: no hover hatched, other failures grey, chosen starred."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    xe, ye = _edges(xs), _edges(ys)
    ax.add_patch(Rectangle((xe[0], ye[0]), xe[-1] - xe[0], ye[-1] - ye[0], facecolor="white", edgecolor="0.45",
                           hatch="///", linewidth=0.0, zorder=0))
    ok = status == "ok"
    pc = ax.pcolormesh(xe, ye, np.ma.masked_where(~ok | ~np.isfinite(Z), Z), cmap=cmap, norm=norm, zorder=1)
    grey = (status != "ok") & (status != "no_hover")
    if grey.any():
        ax.pcolormesh(xe, ye, np.ma.masked_where(~grey, np.ones_like(Z)), cmap=ListedColormap(["0.55"]), zorder=1.5)
    for i, j in np.argwhere(above & ok):  # hover above f_max: the margin of a loop the propeller cannot fly
        w, h = xe[j + 1] - xe[j], ye[i + 1] - ye[i]
        ax.add_patch(Rectangle((xe[j] + 0.06 * w, ye[i] + 0.06 * h), 0.88 * w, 0.88 * h, fill=False, edgecolor="red",
                               linestyle="--", linewidth=1.4, zorder=1.6))
    if annotate:
        for i, j in np.argwhere(ok & np.isfinite(Z)):
            light = norm(Z[i, j]) < 0.5
            ty = ys[i]
            if chosen is not None and xe[j] <= chosen[0] < xe[j + 1] and ye[i] <= chosen[1] < ye[i + 1]:
                ty = ye[i] + 0.8 * (ye[i + 1] - ye[i])  # above the star
            ax.text(xs[j], ty, f"{Z[i, j]:.2f}", ha="center", va="center", fontsize=7,
                    color="white" if light else "black", zorder=2)
    ax.plot([0], [0], "k+", ms=10, zorder=3)
    for name, (mx, my) in (markers or {}).items():
        ax.plot([mx], [my], "s", color="tab:blue", mec="k", ms=7, zorder=3)
        ax.annotate(str(name), (mx, my), xytext=(6, 4), textcoords="offset points", fontsize=8)
    if chosen is not None:
        ax.plot([chosen[0]], [chosen[1]], "*", color="red", mec="k", ms=15, zorder=4)
        ax.annotate(f"chosen ({chosen[0]:.2f}, {chosen[1]:.2f})", chosen, xytext=(9, -13),
                    textcoords="offset points", fontsize=8, color="darkred", fontweight="bold", zorder=4)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("electronics position x [m]")
    return pc, grey.any(), bool((above & ok).any())


def plot_margin_maps(grid: Any, path, *, field: str = "alpha", labels: Mapping[str, str] | None = None,
                     chosen: tuple[float, float] | None = None, markers: Mapping[str, tuple[float, float]] | None = None,
                     annotate: bool | None = None, title: str | None = None) -> Path:
    """Maps of a margin over the electronics position, one panel per loop, on one colour scale.

    Parameters
    ----------
    grid : MarginsGrid
        :class:`spinlin.studies.design_margins.MarginsGrid` (or any object with ``xs``, ``ys`` [m],
        ``loops``, ``status`` (ny, nx) and ``field`` (n_loops, ny, nx)).
    path : path-like or binary file
        PNG written (atomically).
    field : str
        ``"alpha"`` (disk margin [-], default), ``"phase_margin_deg"``, ``"peak_sensitivity"``, ...
    labels : mapping loop -> str, optional
        Panel titles (default: the loop names).
    chosen : (x, y), optional
        Design marked with a red star [m] (e.g. the chosen design (-0.32, -0.03) of Zhang2019 Sec. 5.2.3).
    markers : mapping label -> (x, y), optional
        Further points marked with a square [m] (e.g. the battery).
    annotate : bool, optional
        Write the value in each cell (default: when the grid has at most 200 cells).

    Cells whose hover needs more than ``f_max`` (``grid.thrust_fraction > 1``, when the grid has it)
    are outlined (dashed red).
    title : str, optional

    Returns
    -------
    Path

    Raises
    ------
    InputError
        Naming ``grid`` (an attribute missing or of the wrong shape) or ``field``.
    """
    from matplotlib.colors import Normalize

    missing = [f for f in _MAP_FIELDS if not hasattr(grid, f)]
    if missing:
        raise InputError("grid", type(grid).__name__, f"lacks the MarginsGrid attributes {missing}")
    if not isinstance(field, str) or not hasattr(grid, field):
        raise InputError("field", field, "must name a per-loop array of the grid, e.g. 'alpha'")
    xs, ys = np.asarray(grid.xs, dtype=float), np.asarray(grid.ys, dtype=float)
    status = np.asarray(grid.status, dtype=object)
    Z = np.asarray(getattr(grid, field), dtype=float)
    loops = tuple(grid.loops)
    if status.shape != (len(ys), len(xs)) or Z.shape != (len(loops),) + status.shape:
        raise InputError("grid", type(grid).__name__,
                         f"status must be (ny, nx) = {(len(ys), len(xs))} and {field} (n_loops, ny, nx)")
    vals = Z[:, status == "ok"]
    vals = vals[np.isfinite(vals)]
    lo, hi = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 1.0)
    lo, hi = math.floor(lo * 20) / 20, math.ceil(hi * 20) / 20
    norm = Normalize(vmin=lo, vmax=hi if hi > lo else lo + 0.05)
    annotate = status.size <= 200 if annotate is None else bool(annotate)
    fig = Figure(figsize=(4.6 * len(loops) + 1.2, 5.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(loops), sharey=True))
    frac = getattr(grid, "thrust_fraction", None)
    above = np.zeros(status.shape, dtype=bool) if frac is None else np.nan_to_num(
        np.asarray(frac, dtype=float), nan=0.0) > 1.0
    if above.shape != status.shape:
        raise InputError("grid", type(grid).__name__, f"thrust_fraction must be (ny, nx) = {status.shape}")
    any_grey = any_above = False
    for k, (ax, name) in enumerate(zip(axes, loops)):
        pc, grey, ab = _map_panel(fig, ax, xs, ys, Z[k], status, norm, "viridis", chosen, markers, annotate, above)
        any_grey |= grey
        any_above |= ab
        ax.set_title((labels or {}).get(name, name), fontsize=10)
    axes[0].set_ylabel("electronics position y [m]")
    cb = fig.colorbar(pc, ax=list(axes), shrink=0.8, pad=0.02)
    skew = getattr(grid, "skew", None)
    cb.set_label(f"{field} [-]" + (f" (skew {float(skew):g})" if field == "alpha" and skew is not None else ""))
    from matplotlib.patches import Patch

    handles = [Patch(facecolor="white", edgecolor="0.45", hatch="///", label="no hover solution")]
    if any_grey:
        handles.append(Patch(facecolor="0.55", label="hover, no margin (not stabilisable / failed)"))
    if any_above:
        handles.append(Patch(facecolor="none", edgecolor="red", linestyle="--", linewidth=1.4,
                             label="hover above f_max (margin of a loop the propeller cannot fly)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def _corr_fields(c: Any) -> tuple[float, float, int]:
    if isinstance(c, Mapping):
        rho, p, n = c.get("rho"), c.get("pvalue"), c.get("n")
    else:
        rho, p, n = getattr(c, "rho"), getattr(c, "pvalue"), getattr(c, "n")
    f = lambda v: math.nan if v is None else float(v)  # noqa: E731
    return f(rho), f(p), int(n)


def plot_failures_vs_margin(margins: Mapping[str, Any], failures: Mapping[str, Any], correlations: Mapping[str, Any],
                            path, *, n_vehicles: int | None = None, xlabel: str = "disk margin alpha (skew 0) [-]",
                            title: str | None = None) -> Path:
    """Scatter of Fig. 7 failure counts against a margin, one colour per loop, Spearman's rho in the legend.

    Parameters
    ----------
    margins : mapping label -> array_like
        Margin of each grid point for each loop (e.g. ``MarginsGrid.loop(name)``) [-].
    failures : mapping label -> array_like
        Fig. 7 failures of the same points for that loop (same shape; NaN where none).
    correlations : mapping label -> SpearmanResult or mapping
        ``rho``, ``pvalue``, ``n`` of :func:`spinlin.studies.design_margins.failure_correlation` (computed
        there, only written here).
    path : path-like or binary file
    n_vehicles : int, optional
        Vehicles per point (y-axis limit and label).
    xlabel, title : str

    Returns
    -------
    Path

    Raises
    ------
    InputError
        Naming ``margins`` (empty), ``failures`` / ``correlations`` (keys differing from those of ``margins``,
        shapes differing, a correlation without ``rho``, ``pvalue``, ``n``).
    """
    if not isinstance(margins, Mapping) or not margins:
        raise InputError("margins", type(margins).__name__, "must be a non-empty mapping label -> array")
    for name, other in (("failures", failures), ("correlations", correlations)):
        if not isinstance(other, Mapping) or set(other) != set(margins):
            raise InputError(name, sorted(map(str, other)) if isinstance(other, Mapping) else type(other).__name__,
                             f"must be a mapping with the keys of margins {sorted(map(str, margins))}")
    corr = {}
    for k in margins:
        if np.shape(margins[k]) != np.shape(failures[k]):
            raise InputError("failures", str(k), f"shape {np.shape(failures[k])} differs from the margin's "
                                                 f"{np.shape(margins[k])}")
        try:
            corr[k] = _corr_fields(correlations[k])
        except (AttributeError, TypeError, ValueError):
            raise InputError("correlations", str(k), "entry must have rho, pvalue and n") from None
    fig = Figure(figsize=(7.0, 5.0))
    ax = fig.add_subplot()
    markers = "osD^v<>"
    for i, k in enumerate(margins):
        a = np.asarray(margins[k], dtype=float).ravel()
        f = np.asarray(failures[k], dtype=float).ravel()
        m = np.isfinite(a) & np.isfinite(f)
        rho, p, n = corr[k]
        txt = (f"rho undefined (n = {n})" if not math.isfinite(rho)
               else f"Spearman rho = {rho:+.2f} (p = {p:.2g}, n = {n})")
        ax.scatter(a[m], f[m], s=28, marker=markers[i % len(markers)], color=_COLORS[i % len(_COLORS)],
                   edgecolor="k", linewidth=0.4, alpha=0.85, label=f"{k}: {txt}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("Fig. 7 failures" + (f" [of {int(n_vehicles)} vehicles]" if n_vehicles else " [-]"))
    if n_vehicles:
        ax.set_ylim(-0.03 * n_vehicles, 1.03 * n_vehicles)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7.5, loc="best")
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
