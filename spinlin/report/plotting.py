"""Figures for the reports (with the other ``plotting_*`` modules, the only spinlin code that imports matplotlib).

All functions build a :class:`matplotlib.figure.Figure` directly (no ``pyplot``, no global
figure registry, no interactive backend), save it as PNG to ``path`` and return the path,
so they work head-less whatever ``MPLBACKEND`` is.  Saving is atomic (:func:`save_figure`): the
PNG is rendered into a temporary file beside ``path`` and renamed over it, so a failed render or
write leaves a previous figure intact; ``path`` may also be an open binary file (written as PNG,
e.g. a handle of :class:`spinlin._io.AtomicFiles` that publishes several outputs together).
Inputs are plain arrays or the ``as_dict()``/dataclass objects of :mod:`spinlin.analysis.controllability`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from matplotlib.colors import SymLogNorm, TwoSlopeNorm
from matplotlib.figure import Figure

from .._io import atomic_open
from ..errors import InputError
from ..model.state import MOTOR, RATES

__all__ = [
    "save_figure",
    "plot_sigma_min",
    "plot_sigma_min_panels",
    "plot_matrix_comparison",
    "plot_eigenvalues",
    "plot_margins",
    "plot_time_panels",
    "simulation_panels",
    "plot_simulation",
    "break_wraps",
    "plot_top_views",
]

_DPI = 130
_FLOOR = 1e-18  # sigma_min values below this are drawn at the floor (log axis)
_MARKERS = ("o", "s", "^", "D", "v", "p")
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray")


def _default_dpi() -> int:
    """``SPINLIN_FIGURE_DPI`` when set (the test suite draws at 40 dpi: a third of its render time), else 130."""
    raw = os.environ.get("SPINLIN_FIGURE_DPI")
    if raw is None:
        return _DPI
    try:
        dpi = int(raw)
    except ValueError:
        dpi = 0
    if not 10 <= dpi <= 1200:
        raise InputError("SPINLIN_FIGURE_DPI", raw, "must be an integer from 10 to 1200 [dots per inch]")
    return dpi


def save_figure(fig: Figure, path, *, dpi: int | None = None):
    """Save ``fig`` (tight bounding box unless it has a layout engine, no ``Software`` metadata) atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : path-like or binary file object
        A path: the format is its suffix (``.png`` when none), the figure is rendered into a
        temporary file in the same directory (parents created) that then replaces ``path``; a
        render or write error leaves ``path`` as it was.  A file object: written as PNG.
    dpi : int, optional
        Resolution [dots per inch]; default 130, or the environment variable ``SPINLIN_FIGURE_DPI``.

    Returns
    -------
    Path or file object
        ``Path(path)``, or the file object that was given.
    """
    # A figure with a layout engine (constrained layout) already fits its artists: "tight" would draw it
    # once more only to measure it (measured: 19.4 -> 17.1 s of savefig in the bernardes smoke run).
    tight = None if fig.get_layout_engine() is not None else "tight"
    kw = {"dpi": _default_dpi() if dpi is None else dpi, "bbox_inches": tight, "metadata": {"Software": None}}
    if hasattr(path, "write"):
        fig.savefig(path, format="png", **kw)
        return path
    p = Path(path)
    fmt = p.suffix[1:].lower() or "png"
    with atomic_open(p, "wb") as fh:
        fig.savefig(fh, format=fmt, **kw)
    return p


def _save(fig: Figure, path) -> Path:
    return save_figure(fig, path)


def _complex(ev: Any) -> complex:
    if isinstance(ev, (list, tuple, np.ndarray)) and len(ev) == 2:
        return complex(float(ev[0]), float(ev[1]))
    return complex(ev)


def _mode_fields(item: Any) -> dict:
    """``eigenvalue``, ``sigma_min``, ``controllable``, optional ``x`` of a Mode, dict or (lambda, sigma) pair."""
    if isinstance(item, Mapping):
        d = dict(item)
    elif hasattr(item, "eigenvalue") and hasattr(item, "sigma_min"):
        d = {"eigenvalue": item.eigenvalue, "sigma_min": item.sigma_min,
             "controllable": getattr(item, "controllable", None)}
    else:
        lam, s = item
        d = {"eigenvalue": lam, "sigma_min": s}
    d["eigenvalue"] = _complex(d["eigenvalue"])
    d["sigma_min"] = float(d["sigma_min"])
    return d


def _sigma_axes(ax, modes_by_system: Mapping[str, Iterable[Any]], tol: float, x: str, xlabel: str | None) -> None:
    ymin = 0.0
    for k, (label, modes) in enumerate(modes_by_system.items()):
        color = _COLORS[k % len(_COLORS)]
        pts_c, pts_u = [], []
        for i, item in enumerate(modes):
            d = _mode_fields(item)
            if "x" in d and d["x"] is not None:
                xv = float(d["x"])
            elif x == "index":
                xv = float(i)
            else:
                xv = d["eigenvalue"].imag
            yv = math.log10(max(d["sigma_min"], _FLOOR))
            ctrl = d.get("controllable")
            ctrl = (d["sigma_min"] > tol) if ctrl is None else bool(ctrl)
            (pts_c if ctrl else pts_u).append((xv, yv))
            ymin = min(ymin, yv)
        if pts_c:
            a = np.array(pts_c)
            ax.scatter(a[:, 0], a[:, 1], s=30 + 14 * (k % 4), marker=_MARKERS[k % len(_MARKERS)], facecolors="none",
                       edgecolors=color, linewidths=1.2, alpha=0.85, label=f"{label}: controllable")
        if pts_u:
            a = np.array(pts_u)
            ax.scatter(a[:, 0], a[:, 1], s=34, color=color, marker="x", linewidths=1.2, alpha=0.9,
                       label=f"{label}: uncontrollable")
    ax.axhline(math.log10(tol), color="k", ls="--", lw=1.0, label=f"tolerance {tol:g}")
    ax.set_ylabel(r"$\log_{10}\,\sigma_{\min}([\lambda I - A,\ B]) / \|[A\ B]\|$  [-]")
    ax.set_xlabel(xlabel or ("mode index [-]" if x == "index" else r"Im $\lambda$  [rad/s]"))
    ax.set_ylim(min(ymin, math.log10(tol)) - 1.0, 0.5)
    ax.grid(True, alpha=0.3)


def plot_sigma_min(modes_by_system: Mapping[str, Iterable[Any]], path, *, tol: float = 1e-9, x: str = "imag",
                   title: str | None = None, xlabel: str | None = None) -> Path:
    """PBH ``sigma_min`` of every mode, one colour per system.

    Parameters
    ----------
    modes_by_system : mapping label -> iterable of modes
        A mode is a :class:`spinlin.analysis.controllability.Mode`, a dict with ``eigenvalue``
        (complex or ``[re, im]``), ``sigma_min`` and optionally ``controllable`` and ``x``
        (explicit abscissa), or a ``(lambda, sigma_min)`` pair.
    path : path-like
        PNG file to write.
    tol : float
        Decision threshold, drawn as a dashed line [-].
    x : {'imag', 'index'}
        Abscissa: imaginary part of the eigenvalue [rad/s] or the mode index.
    title, xlabel : str, optional

    Returns
    -------
    Path
        ``path``.  Uncontrollable modes are drawn as crosses; values below 1e-18 at 1e-18.
    """
    fig = Figure(figsize=(7.5, 4.8))
    ax = fig.add_subplot()
    _sigma_axes(ax, modes_by_system, tol, x, xlabel)
    ax.legend(fontsize=8, loc="best")
    if title:
        ax.set_title(title)
    return _save(fig, path)


def plot_sigma_min_panels(panels: Mapping[str, Mapping[str, Iterable[Any]]], path, *, tol: float = 1e-9,
                          x: str = "imag", xlabel: str | None = None, suptitle: str | None = None) -> Path:
    """Several :func:`plot_sigma_min` panels side by side (same y-axis), one per key of ``panels``."""
    n = len(panels)
    fig = Figure(figsize=(6.2 * n, 5.0))
    axes = fig.subplots(1, n, sharey=True, squeeze=False)[0]
    for ax, (ptitle, mbs) in zip(axes, panels.items()):
        _sigma_axes(ax, mbs, tol, x, xlabel)
        ax.set_title(ptitle)
    for ax in axes[1:]:
        ax.set_ylabel("")
    # one legend below all panels (handles of the panel with most entries)
    best = max(axes, key=lambda a: len(a.get_legend_handles_labels()[1]))
    h, lab = best.get_legend_handles_labels()
    fig.legend(h, lab, loc="lower center", ncol=min(4, len(lab)), fontsize=8, bbox_to_anchor=(0.5, -0.08))
    if suptitle:
        fig.suptitle(suptitle)
    return _save(fig, path)


def _annotate(ax, M: np.ndarray, fmt: str, fontsize: float, norm) -> None:
    n, m = M.shape
    for i in range(n):
        for j in range(m):
            v = M[i, j]
            if v == 0:
                continue
            dark = abs(float(norm(v)) - 0.5) > 0.33  # white text on saturated cells
            ax.text(j, i, format(v, fmt), ha="center", va="center", fontsize=fontsize, color="w" if dark else "k")


def plot_matrix_comparison(A_ours, A_pub, path, *, row_labels: Sequence[str] | None = None,
                           col_labels: Sequence[str] | None = None,
                           titles: Sequence[str] = ("spinlin", "published", "spinlin − published"),
                           suptitle: str | None = None, annotate: bool = True,
                           diff_blank_below: float = 5e-3) -> Path:
    """Heat maps of two matrices and of their difference.

    Parameters
    ----------
    A_ours, A_pub : array_like, shape (n, m)
        Matrices to compare (same units).
    path : path-like
        PNG file.
    row_labels, col_labels : sequence of str, optional
        Tick labels (state names with units, for instance).
    titles : three str
        Panel titles.
    annotate : bool
        Write the (rounded) value in every non-zero cell.
    diff_blank_below : float
        Difference cells with ``|diff|`` below this are not annotated (they would print
        as ``0.00``).

    Notes
    -----
    The two matrices share a symmetric-log colour scale (linear within ±0.01); the
    difference uses a linear diverging scale centred on zero.
    """
    A = np.asarray(A_ours, dtype=float)
    P = np.asarray(A_pub, dtype=float)
    if A.shape != P.shape:
        raise ValueError(f"plot_matrix_comparison: shapes differ, {A.shape} vs {P.shape}")
    D = A - P
    n, m = A.shape
    fs = 7.0 if max(n, m) > 8 else 9.0
    fig = Figure(figsize=(6.4 * 3, 6.0), layout="constrained")
    axes = fig.subplots(1, 3)
    vmax = max(float(np.max(np.abs(A))), float(np.max(np.abs(P))), 1e-12)
    norm = SymLogNorm(linthresh=1e-2, vmin=-vmax, vmax=vmax, base=10)
    dmax = max(float(np.max(np.abs(D))), 1e-12)
    dnorm = TwoSlopeNorm(vcenter=0.0, vmin=-dmax, vmax=dmax)
    panels = ((axes[0], A, titles[0], norm, ".3g", "entry (symmetric log scale)"),
              (axes[1], P, titles[1], norm, ".3g", "entry (symmetric log scale)"),
              (axes[2], D, titles[2], dnorm, ".2f", "difference (linear scale)"))
    for ax, M, t, nm, fmt, cblabel in panels:
        im = ax.imshow(M, cmap="RdBu_r", norm=nm, aspect="equal")
        cb = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.03)
        cb.ax.tick_params(labelsize=7)
        cb.set_label(cblabel, fontsize=8)
        if annotate:
            shown = np.where(np.abs(M) < diff_blank_below, 0.0, M) if ax is axes[2] else M
            _annotate(ax, shown, fmt, fs, nm)
        ax.set_title(t, fontsize=10)
        ax.set_xticks(range(m))
        ax.set_yticks(range(n))
        ax.set_xticklabels(col_labels if col_labels is not None else [str(j + 1) for j in range(m)],
                           rotation=90, fontsize=8)
        ax.set_yticklabels(row_labels if row_labels is not None else [str(i + 1) for i in range(n)], fontsize=8)
        ax.set_xlabel("column j (A_ij = ∂ẋ_i/∂x_j)", fontsize=8)
    axes[0].set_ylabel("row i", fontsize=8)
    if suptitle:
        fig.suptitle(suptitle)
    return _save(fig, path)


def plot_eigenvalues(sets: Mapping[str, Any], path, *, title: str | None = None,
                     zoom_xlim: tuple[float, float] | None = None, discrete: bool = False) -> Path:
    """Eigenvalues in the complex plane, one marker/colour per set.

    Parameters
    ----------
    sets : mapping label -> array of complex (or list of ``[re, im]``)
        E.g. ``{"open loop": eig(A), "closed loop (continuous LQR)": ..., ...}``.
    path : path-like
        PNG file.
    zoom_xlim : (float, float), optional
        Adds a second panel with this real-axis range [1/s] (to separate clusters near
        the imaginary axis).
    discrete : bool
        Draw the unit circle instead of the imaginary axis (z-plane).
    """
    markers = ("o", "x", "+", "D", "s", "^", "v", "*")
    sizes = (46, 46, 70, 30, 30, 30, 30, 50)
    npan = 2 if zoom_xlim is not None else 1
    fig = Figure(figsize=(6.4 * npan, 5.2))
    axes = fig.subplots(1, npan, squeeze=False)[0]
    for pi, ax in enumerate(axes):
        for k, (label, ev) in enumerate(sets.items()):
            z = np.array([_complex(e) for e in ev]) if len(ev) else np.zeros(0, complex)
            mk = markers[k % len(markers)]
            kw = dict(facecolors="none", edgecolors=_COLORS[k % len(_COLORS)]) if mk in "oDs^v" else dict(color=_COLORS[k % len(_COLORS)])
            ax.scatter(z.real, z.imag, marker=mk, s=sizes[k % len(sizes)], linewidths=1.2, label=label, **kw)
        if discrete:
            t = np.linspace(0, 2 * np.pi, 400)
            ax.plot(np.cos(t), np.sin(t), color="0.5", lw=0.8)
            ax.set_aspect("equal")
        else:
            ax.axvline(0.0, color="0.4", lw=0.8)
        ax.axhline(0.0, color="0.7", lw=0.6)
        ax.grid(True, alpha=0.3)
        unit = "[-]" if discrete else "[1/s]"
        ax.set_xlabel(f"Re $\\lambda$  {unit}")
        ax.set_ylabel(f"Im $\\lambda$  {unit if discrete else '[rad/s]'}")
        if pi == 1:
            ax.set_xlim(*zoom_xlim)
            ax.set_title(f"zoom: Re λ in [{zoom_xlim[0]:g}, {zoom_xlim[1]:g}]", fontsize=10)
    axes[0].legend(fontsize=8, loc="best")
    if title:
        if npan == 1:
            axes[0].set_title(title)
        else:
            fig.suptitle(title)
    return _save(fig, path)


def plot_margins(margins: Mapping[str, Mapping[str, Sequence[float]]], path, *, tol: float = 1e-9,
                 title: str | None = None, seed: int = 0) -> Path:
    """Strip plot of controllability margins (log scale) per group and system.

    Parameters
    ----------
    margins : mapping group -> mapping system -> sequence of float
        E.g. ``{"case 1": {"full 12-state": [...], "reduced 11-state": [...]}, ...}``;
        ``None``/non-finite entries are skipped, zeros drawn at 1e-18.
    path : path-like
    tol : float
        Decision threshold, drawn as a dashed line.
    seed : int
        Seed of the horizontal jitter (deterministic figures).
    """
    rng = np.random.default_rng(seed)
    fig = Figure(figsize=(7.5, 4.6))
    ax = fig.add_subplot()
    groups = list(margins)
    systems: list[str] = []
    for g in groups:
        for s in margins[g]:
            if s not in systems:
                systems.append(s)
    w = 0.8 / max(len(systems), 1)
    for si, s in enumerate(systems):
        first = True
        for gi, g in enumerate(groups):
            vals = [float(v) for v in margins[g].get(s, []) if v is not None and math.isfinite(float(v))]
            if not vals:
                continue
            y = np.log10(np.maximum(vals, _FLOOR))
            xc = gi - 0.4 + w * (si + 0.5)
            xj = xc + rng.uniform(-0.3 * w, 0.3 * w, size=len(y))
            ax.scatter(xj, y, s=16, color=_COLORS[si % len(_COLORS)], alpha=0.7, edgecolors="none",
                       label=s if first else None)
            first = False
    ax.axhline(math.log10(tol), color="k", ls="--", lw=1.0, label=f"tolerance {tol:g}")
    ax.set_xticks(range(len(groups)))
    ax.set_xticklabels(groups)
    ax.set_ylabel(r"$\log_{10}$ margin  [-]")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    if title:
        ax.set_title(title)
    return _save(fig, path)


# --------------------------------------------------------------------------- time series (simulations)
def _series_items(series: Mapping[str, Any], t_default):
    for label, val in series.items():
        if isinstance(val, tuple) and len(val) == 2:
            tt, yy = val
        else:
            tt, yy = t_default, val
        yield label, np.asarray(tt, dtype=float), np.asarray(yy, dtype=float)


def break_wraps(y, period: float) -> np.ndarray:
    """Copy of ``y`` (T,) with NaN where consecutive samples jump by more than half a ``period``."""
    y = np.asarray(y, dtype=float).copy()
    if y.size > 1:
        jump = np.abs(np.diff(y)) > 0.5 * period
        y[1:][jump] = np.nan
    return y


def plot_time_panels(t, panels: Sequence[Mapping[str, Any]], path, *, ncols: int = 1, title: str | None = None,
                     vlines: Sequence[float] = (), panel_size: tuple[float, float] = (6.4, 2.3),
                     xlabel: str = "t  [s]", sharex: bool = True) -> Path:
    """Stacked time-series panels (row-major grid of ``ncols`` columns), one legend per panel.

    Parameters
    ----------
    t : array_like, shape (T,)
        Default time axis [s].
    panels : sequence of mapping
        Each panel: ``series`` (mapping label -> ``y`` of shape (T,) or ``(t_i, y_i)`` pair),
        ``ylabel`` (with unit), and optionally ``title``, ``ylim``, ``logy`` (bool),
        ``styles`` (mapping label -> matplotlib line kwargs), ``hlines`` (sequence of
        ``(y, label)``), ``legend`` (False to hide), ``legend_loc``, ``wrap`` (period of
        wrapped angles, e.g. 360: no vertical line is drawn across a wrap).
    path : path-like
        PNG file.
    ncols : int
        Number of columns of the grid.
    vlines : sequence of float
        Times [s] marked by thin dotted lines in every panel (e.g. goal changes).
    panel_size : (float, float)
        Width and height of one panel [in].
    """
    n = len(panels)
    nrows = max(1, math.ceil(n / ncols))
    fig = Figure(figsize=(panel_size[0] * ncols, panel_size[1] * nrows + 0.4), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=sharex)
    for k in range(nrows * ncols):
        ax = axes[k // ncols][k % ncols]
        if k >= n:
            ax.set_visible(False)
            continue
        pan = panels[k]
        styles = pan.get("styles", {})
        wrap = pan.get("wrap")
        for i, (label, tt, yy) in enumerate(_series_items(pan["series"], t)):
            if wrap:
                yy = break_wraps(yy, wrap)
            kw = {"lw": 1.1, "color": _COLORS[i % len(_COLORS)]}
            kw.update(styles.get(label, {}))
            ax.plot(tt, yy, label=label, **kw)
        for y, lab in pan.get("hlines", ()):
            ax.axhline(y, color="0.3", ls="--", lw=0.8, label=lab)
        for tv in vlines:
            ax.axvline(tv, color="0.6", ls=":", lw=0.8)
        if pan.get("logy"):
            ax.set_yscale("log")
        if pan.get("ylim") is not None:
            ax.set_ylim(*pan["ylim"])
        ax.set_ylabel(pan.get("ylabel", ""), fontsize=9)
        if pan.get("title"):
            ax.set_title(pan["title"], fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
        if pan.get("legend", True):
            ax.legend(fontsize=7.5, loc=pan.get("legend_loc", "best"), ncol=pan.get("legend_ncol", 1),
                      framealpha=0.85)
        if k // ncols == nrows - 1 or (k + ncols >= n):
            ax.set_xlabel(xlabel, fontsize=9)
            ax.tick_params(labelbottom=True)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def simulation_panels(vehicle, hover, result, member: int = 0) -> list[dict]:
    """Panels of :func:`plot_time_panels` for one closed-loop run (``spinlin simulate --figure``).

    Swashplateless: middle normal vector ``m`` (Bernardes2023 (54)), body rates, the applied
    swashplate angles ``alpha, beta`` [deg] (with ``alpha_max``) and the rotor speed [rad/s].
    Fixed-axis: roll/pitch deviation in C/L [deg] (Zhang2019 (17)), body rates, the applied thrust
    and the motor-force state [N] (with ``f_max``).

    Parameters
    ----------
    vehicle : Vehicle
    hover : HoverSolution
        Relaxed hover of ``vehicle`` (C/L deviation of fixed-axis vehicles).
    result : SimResult
    member : int
        Batch member.

    Returns
    -------
    list of dict
    """
    x = result.x[member]
    w = x[:, RATES]
    panels = []
    if vehicle.kind == "swashplateless":
        m = result.m()[member]
        panels.append({"series": {"m_x": m[:, 0], "m_y": m[:, 1], "m_z": m[:, 2]}, "ylabel": "m  [-]",
                       "title": "middle normal vector (Bernardes2023 (54))"})
    else:
        cl = result.to_cl(hover)[member]
        panels.append({"series": {"δφ (roll)": np.degrees(cl[:, 6]), "δθ (pitch)": np.degrees(cl[:, 7])},
                       "ylabel": "deviation  [deg]", "title": "roll / pitch deviation in C/L (Zhang2019 (17))"})
    panels.append({"series": {"ω_x": w[:, 0], "ω_y": w[:, 1], "ω_z": w[:, 2]}, "ylabel": "body rate  [rad/s]",
                   "title": "body rates (B)"})
    a = result.applied[member]
    if vehicle.kind == "swashplateless":
        panels.append({"series": {"α": np.degrees(a[:, 0]), "β": np.degrees(a[:, 1])}, "ylabel": "angle  [deg]",
                       "title": "swashplate command applied", "hlines": [(math.degrees(vehicle.alpha_max), "α_max")],
                       "wrap": 360.0, "styles": {"β": {"lw": 0.6}}})
        panels.append({"series": {"rotor speed": a[:, 2]}, "ylabel": "rotor speed  [rad/s]", "title": ""})
    else:
        panels.append({"series": {"f applied": a[:, 0], "f_P (state)": x[:, MOTOR]}, "ylabel": "thrust  [N]",
                       "title": "thrust", "hlines": [(vehicle.f_max, "f_max")]})
    return panels


def plot_simulation(path, vehicle, hover, result, *, title: str | None = None, member: int = 0) -> Path:
    """Figure of one closed-loop run: :func:`simulation_panels` drawn by :func:`plot_time_panels`.

    Parameters
    ----------
    path : path-like
        PNG file.
    vehicle, hover, result, member :
        As :func:`simulation_panels`.
    title : str, optional
    """
    return plot_time_panels(result.t, simulation_panels(vehicle, hover, result, member), path, title=title)


def plot_top_views(panels: Mapping[str, Mapping[str, Any]], path, *, circles: Sequence[tuple[float, str, str]] = (),
                   arrows_at: float | None = None, goal: Sequence[float] | None = (0.0, 0.0), ncols: int | None = None,
                   lim: float = 1.05, title: str | None = None, panel_size: float = 4.6,
                   jump: float | None = 0.3) -> Path:
    """Top views ``(m_x, m_y)`` of the middle normal vector (BernardesThesis Figs. 9.3, 9.6-9.8).

    Parameters
    ----------
    panels : mapping title -> mapping label -> (t (T,), xy (T, 2))
        One panel per key; one curve per label.
    path : path-like
        PNG file.
    circles : sequence of (radius, colour, label)
        Dashed reference circles (e.g. radius 1 for ``theta_2 = pi``, ``sin(pi/4)`` for
        ``theta_2 = pi/2``).
    arrows_at : float, optional
        Time [s] at which an arrow shows the direction of motion of every curve.
    goal : (float, float) or None
        Goal ``(m_x, m_y)``, drawn as a black star.
    lim : float
        Axis half-width [-].
    jump : float, optional
        Consecutive points farther apart than this are not joined (m jumps across the
        circle when the body passes upside down).
    """
    n = len(panels)
    ncols = ncols or n
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(panel_size * ncols, panel_size * nrows + 0.3), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    th = np.linspace(0.0, 2.0 * np.pi, 361)
    for k in range(nrows * ncols):
        ax = axes[k // ncols][k % ncols]
        if k >= n:
            ax.set_visible(False)
            continue
        ptitle = list(panels)[k]
        curves = panels[ptitle]
        for rad, col, lab in circles:
            ax.plot(rad * np.cos(th), rad * np.sin(th), ls="--", color=col, lw=0.9, label=lab)
        cmap_n = max(len(curves), 1)
        for i, (label, (tt, xy)) in enumerate(curves.items()):
            tt = np.asarray(tt, dtype=float)
            xy = np.array(xy, dtype=float)
            if len(xy) > 1 and jump is not None:  # do not draw a chord across a jump of m (upside down)
                far = np.hypot(*np.diff(xy, axis=0).T) > jump
                xy[1:][far] = np.nan
            color = _COLORS[i % len(_COLORS)] if cmap_n <= len(_COLORS) else None
            line, = ax.plot(xy[:, 0], xy[:, 1], lw=1.0, color=color, label=label)
            ax.plot(xy[0, 0], xy[0, 1], "o", ms=4, color=line.get_color())
            if arrows_at is not None and tt[0] <= arrows_at < tt[-1]:
                j = int(np.searchsorted(tt, arrows_at))
                j2 = min(j + max(1, len(tt) // 400), len(tt) - 1)
                d = xy[j2] - xy[j]
                if np.all(np.isfinite(d)) and np.hypot(*d) > 0:
                    d = 0.06 * d / np.hypot(*d)
                    ax.annotate("", xy=(xy[j, 0] + d[0], xy[j, 1] + d[1]), xytext=(xy[j, 0], xy[j, 1]),
                                arrowprops=dict(arrowstyle="-|>", color=line.get_color(), lw=1.2, mutation_scale=14))
        if goal is not None:
            ax.plot([goal[0]], [goal[1]], marker="*", ms=11, color="k", ls="none", label="goal")
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel(r"$m_x$  [-]", fontsize=9)
        ax.set_ylabel(r"$m_y$  [-]", fontsize=9)
        ax.set_title(ptitle, fontsize=10)
        ax.tick_params(labelsize=8)
        ax.legend(fontsize=7, loc="upper right", framealpha=0.85, ncol=2 if len(curves) > 6 else 1)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)
