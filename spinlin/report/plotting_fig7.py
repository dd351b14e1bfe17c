"""Figures of the Fig. 7 loop study (``analyses/zhang2019_fig7.py``): failure maps per loop and size.

Like :mod:`spinlin.report.plotting`, figures are built without ``pyplot`` and saved atomically.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from .plotting import save_figure

__all__ = ["plot_failure_panels", "plot_failure_levels"]


def _edges(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    d = np.diff(a)
    step = d[0] if d.size else 0.01
    return np.concatenate([[a[0] - step / 2], a[:-1] + d / 2, [a[-1] + step / 2]])


def plot_failure_panels(xs, ys, maps: Mapping[tuple[str, float], np.ndarray], no_hover: np.ndarray,
                        loops: Sequence[str], sizes: Sequence[float], n_vehicles: int, path, *,
                        chosen: tuple[float, float], labels: Mapping[str, str] | None = None,
                        good: Mapping[tuple[str, float], np.ndarray] | None = None, title: str = ""):
    """Grid of Fig. 7 failure maps: one row per loop, one column per perturbation size.

    Parameters
    ----------
    xs, ys : array_like
        Electronics positions [m] (``maps[k][iy, ix]``).
    maps : mapping (loop, size) -> ndarray (ny, nx)
        Failure counts [-]; NaN where nothing was simulated.
    no_hover : ndarray of bool (ny, nx)
        Cells without a hover solution (hatched).
    loops, sizes : sequence
        Row and column order; sizes as fractions [-].
    n_vehicles : int
        Vehicles per cell (top of the colour scale).
    path : path-like
    chosen : (x, y)
        Chosen design [m] (red star).
    labels : mapping loop -> str, optional
        Row titles.
    good : mapping (loop, size) -> ndarray of bool, optional
        Good-region cells (outlined in white).
    title : str
    """
    from matplotlib.patches import Patch, Rectangle

    labels = dict(labels or {})
    xe, ye = _edges(xs), _edges(ys)
    nr, nc = len(loops), len(sizes)
    fig = Figure(figsize=(2.6 * nc + 1.2, 2.9 * nr + 0.6))
    axes = fig.subplots(nr, nc, squeeze=False, sharex=True, sharey=True)
    pc = None
    for r, loop in enumerate(loops):
        for c, size in enumerate(sizes):
            ax = axes[r][c]
            ax.add_patch(Rectangle((xe[0], ye[0]), xe[-1] - xe[0], ye[-1] - ye[0], facecolor="white",
                                   edgecolor="0.45", hatch="///", linewidth=0.0, zorder=0))
            Z = np.asarray(maps[(loop, size)], dtype=float)
            grey = ~np.isfinite(Z) & ~no_hover
            pc = ax.pcolormesh(xe, ye, np.ma.masked_where(~np.isfinite(Z), Z), cmap="viridis", vmin=0,
                               vmax=n_vehicles, zorder=1)
            if grey.any():
                ax.pcolormesh(xe, ye, np.ma.masked_where(~grey, np.ones_like(Z)), cmap="Greys", vmin=0, vmax=2,
                              zorder=1)
            if good is not None and (loop, size) in good:
                for iy, ix in np.argwhere(good[(loop, size)]):
                    ax.add_patch(Rectangle((xe[ix], ye[iy]), xe[ix + 1] - xe[ix], ye[iy + 1] - ye[iy], fill=False,
                                           edgecolor="white", linewidth=1.2, zorder=2))
            ax.plot([chosen[0]], [chosen[1]], "*", color="red", mec="k", ms=11, zorder=4)
            ax.set_aspect("equal")
            ax.set_xlim(xe[0], xe[-1])
            ax.set_ylim(ye[0], ye[-1])
            if r == 0:
                ax.set_title(f"±{100 * size:g} %", fontsize=10)
            if c == 0:
                ax.set_ylabel(f"{labels.get(loop, loop)}\ny [m]", fontsize=9)
            if r == nr - 1:
                ax.set_xlabel("x [m]", fontsize=9)
            ax.tick_params(labelsize=7)
    if pc is not None:
        cb = fig.colorbar(pc, ax=[a for row in axes for a in row], shrink=0.6, pad=0.02)
        cb.set_label(f"failures out of {n_vehicles}")
    fig.legend(handles=[Patch(facecolor="white", edgecolor="0.45", hatch="///", label="no hover solution"),
                        Patch(facecolor="none", edgecolor="k", label="good region (outlined white)")],
               loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=2, fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=11)
    return save_figure(fig, path)


def plot_failure_levels(levels: Mapping[str, Sequence[dict]], path, *, labels: Mapping[str, str] | None = None,
                        title: str = ""):
    """Failure fraction at one design against the perturbation size, one line per loop, 95 % intervals.

    Parameters
    ----------
    levels : mapping loop -> sequence of dict
        Rows with ``perturbation`` [-], ``fraction``, ``low``, ``high`` [-] (``fraction`` None: not flown).
    path : path-like
    labels : mapping loop -> str, optional
    title : str
    """
    labels = dict(labels or {})
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot()
    for k, (loop, rows) in enumerate(levels.items()):
        rows = [r for r in rows if r.get("fraction") is not None]
        if not rows:
            continue
        x = np.array([100 * r["perturbation"] for r in rows]) + 0.08 * (k - 1.5)
        y = np.array([r["fraction"] for r in rows])
        err = np.array([[r["fraction"] - r["low"] for r in rows], [r["high"] - r["fraction"] for r in rows]])
        ax.errorbar(x, y, yerr=err, marker="os^D"[k % 4], capsize=3, label=labels.get(loop, loop))
    ax.set_xlabel("perturbation size ± [%]")
    ax.set_ylabel("failure fraction (95 % Wilson)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    return save_figure(fig, path)
