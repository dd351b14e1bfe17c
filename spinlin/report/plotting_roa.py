"""Figures of the region-of-attraction study (:mod:`spinlin.studies.roa`, ``analyses/region_of_attraction.py``).

Like :mod:`spinlin.report.plotting`: each function builds a :class:`matplotlib.figure.Figure` directly
(no ``pyplot``), saves a PNG to ``path`` and returns the path.  Inputs are plain arrays and
dicts, already in display units (degrees, fractions of the spin rate, m/s).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from .plotting import _COLORS, _save

__all__ = ["ellipse_boundary", "plot_roa_planes", "plot_radius_ratios", "plot_certificate", "plot_hand_launch"]


def ellipse_boundary(M: np.ndarray, n: int = 361) -> np.ndarray:
    """Points ``c`` with ``c^T M c = 1`` of a 2x2 positive definite form (display units).

    Parameters
    ----------
    M : ndarray, shape (2, 2)
        Slice form (e.g. :meth:`spinlin.studies.roa.EllipsoidROA.slice_form`) [1/unit^2].
    n : int
        Number of points (closed curve).

    Returns
    -------
    ndarray, shape (n, 2)
    """
    a = np.linspace(0.0, 2 * np.pi, n)
    u = np.stack([np.cos(a), np.sin(a)], axis=1)
    r = 1.0 / np.sqrt(np.einsum("ni,ij,nj->n", u, np.asarray(M, float), u))
    return u * r[:, None]



def _finish(fig, axes, path, title: str | None) -> Path:
    """One legend below the panels (union of the labels, first occurrence wins), the title, atomic save."""
    seen: dict = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    fig.legend(list(seen.values()), list(seen), loc="outside lower center", ncol=min(3, len(seen)), fontsize=8)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)

def plot_roa_planes(panels: Sequence[Mapping[str, Any]], path, *, xlabel: str, ylabel: str,
                    title: str | None = None, panel_size: tuple[float, float] = (5.0, 4.6)) -> Path:
    """Ellipsoid slices and empirical boundary points in a plane, one panel per vehicle.

    Parameters
    ----------
    panels : sequence of mappings
        Each with ``title``; ``ellipses``: list of ``(M (2, 2), label, linestyle)`` slice forms;
        ``points``: (k, 2) empirical boundary points; ``censored``: (k,) bool (all radii up to
        the physical cap converged: drawn as open triangles, the true boundary lies farther out);
        optional ``cap``: (k, 2) cap points (dotted polygon; the axes are limited to 1.12 times its
        extent, so ellipses reaching beyond the cap are clipped); optional ``marks``: list of
        ``(xy (j, 2), label, marker)``.
    path : path-like
        PNG file.
    xlabel, ylabel : str
        Axis labels with units.
    title : str, optional
    panel_size : (float, float)
        Inches per panel.

    Returns
    -------
    Path
    """
    n = len(panels)
    fig = Figure(figsize=(panel_size[0] * n, panel_size[1] + 0.4), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, pan in zip(axes, panels):
        for k, (M, label, ls) in enumerate(pan.get("ellipses", [])):
            c = ellipse_boundary(M)
            ax.plot(c[:, 0], c[:, 1], color=_COLORS[k % len(_COLORS)], ls=ls, lw=1.6, label=label)
        pts = np.asarray(pan.get("points", np.zeros((0, 2))), float)
        cens = np.asarray(pan.get("censored", np.zeros(len(pts), bool)), bool)
        if len(pts):
            order = np.argsort(np.arctan2(pts[:, 1], pts[:, 0]))
            closed = np.concatenate([pts[order], pts[order][:1]])
            ax.plot(closed[:, 0], closed[:, 1], color="k", lw=0.8, alpha=0.5)
            if (~cens).any():
                ax.scatter(pts[~cens, 0], pts[~cens, 1], s=26, color="k", zorder=3,
                           label="nonlinear: largest converging radius")
            if cens.any():
                ax.scatter(pts[cens, 0], pts[cens, 1], s=34, marker="^", facecolors="none", edgecolors="k", zorder=3,
                           label="nonlinear: converged up to the cap (lower bound)")
        cap = pan.get("cap")
        if cap is not None and len(cap):
            cap = np.asarray(cap, float)
            order = np.argsort(np.arctan2(cap[:, 1], cap[:, 0]))
            cc = np.concatenate([cap[order], cap[order][:1]])
            ax.plot(cc[:, 0], cc[:, 1], color="0.5", ls=":", lw=1.0, label="physical cap of the search")
            # the view is the physically meaningful region (ellipses reaching beyond it are clipped)
            lim = 1.12 * np.max(np.abs(cap), axis=0)
            ax.set_xlim(-lim[0], lim[0])
            ax.set_ylim(-lim[1], lim[1])
        for k, (xy, label, marker) in enumerate(pan.get("marks", [])):
            xy = np.asarray(xy, float).reshape(-1, 2)
            ax.scatter(xy[:, 0], xy[:, 1], s=60, marker=marker, color="tab:red", zorder=4, label=label)
        ax.axhline(0, color="0.8", lw=0.6)
        ax.axvline(0, color="0.8", lw=0.6)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(pan.get("title", ""), fontsize=10)
        ax.grid(True, alpha=0.3)
    return _finish(fig, axes, path, title)


def plot_radius_ratios(groups: Mapping[str, Mapping[str, Any]], path, *, title: str | None = None) -> Path:
    """Per-direction ratio of the empirical to the LMI radius, sorted, one colour per vehicle.

    Parameters
    ----------
    groups : mapping label -> {"ratio": (k,), "censored": (k,) bool}
        Ratios [-]; censored entries (all radii up to the cap converged) are lower bounds,
        drawn as open triangles.
    path : path-like
    title : str, optional

    Returns
    -------
    Path
    """
    fig = Figure(figsize=(7.6, 4.6), layout="constrained")
    ax = fig.subplots()
    for k, (label, g) in enumerate(groups.items()):
        r = np.asarray(g["ratio"], float)
        c = np.asarray(g["censored"], bool)
        order = np.argsort(r)
        x = np.linspace(0, 1, len(r)) if len(r) > 1 else np.zeros(1)
        col = _COLORS[k % len(_COLORS)]
        rr, cc = r[order], c[order]
        ax.plot(x, rr, color=col, lw=0.8, alpha=0.6)
        ax.scatter(x[~cc], rr[~cc], s=18, color=col, label=f"{label}")
        if cc.any():
            ax.scatter(x[cc], rr[cc], s=26, marker="^", facecolors="none", edgecolors=col,
                       label=f"{label}: censored at the cap (≥)")
    ax.axhline(1.0, color="k", ls="--", lw=1.0, label="empirical = LMI")
    ax.set_yscale("log")
    ax.set_xlabel("direction (sorted by ratio), fraction  [-]")
    ax.set_ylabel("empirical radius / LMI radius  [-]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7.5, loc="best")
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, path)


def plot_certificate(panels: Sequence[Mapping[str, Any]], path, *, title: str | None = None) -> Path:
    """``(dV/dt)/V`` on the sampled shells against the level ``V``, with the certified level, one panel per vehicle.

    Parameters
    ----------
    panels : sequence of mappings
        ``title``; ``levels`` (k,) [-]; ``worst`` (k,), ``median`` (k,) [1/s] (nonlinear loop);
        optional ``worst_linear`` (k2,) with ``levels_linear`` (saturated linear loop, same samples rule);
        ``gamma`` [1/s]; ``c_star`` [-].
    path : path-like
    title : str, optional

    Returns
    -------
    Path
    """
    n = len(panels)
    fig = Figure(figsize=(5.0 * n, 4.4), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, pan in zip(axes, panels):
        lv = np.asarray(pan["levels"], float)
        w = np.asarray(pan["worst"], float)
        ax.plot(lv, np.clip(w, -50, 50), "o-", ms=3, color="tab:red", label="nonlinear loop: worst sample")
        ax.plot(lv, np.clip(np.asarray(pan["median"], float), -50, 50), ".-", ms=3, color="tab:blue",
                label="nonlinear loop: median")
        if pan.get("worst_linear") is not None:
            ax.plot(np.asarray(pan["levels_linear"], float), np.asarray(pan["worst_linear"], float), "--", color="0.4",
                    label="saturated linear loop: worst sample")
        ax.axhline(-pan["gamma"], color="k", ls=":", lw=1.0, label="required: -γ")
        ax.axvline(pan["c_star"], color="tab:green", lw=1.4, label="certified level c*")
        ax.set_xscale("log")
        ax.set_yscale("symlog", linthresh=0.5)
        ax.set_xlabel("level V = xᵀPx of the shell  [-]")
        ax.set_ylabel("(dV/dt) / V  [1/s]")
        ax.set_title(pan.get("title", ""), fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    return _finish(fig, axes, path, title)


def plot_hand_launch(mc_panels: Sequence[Mapping[str, Any]], tilt_panels: Sequence[Mapping[str, Any]], path, *,
                     tilt_threshold: float, title: str | None = None) -> Path:
    """Hand-launch outcomes (Zhang2019 Sec. 7.2): Monte Carlo scatters and corner tilt histories per loop.

    Parameters
    ----------
    mc_panels : sequence of mappings
        One scatter panel each: ``pitch_deg``, ``roll_deg``, ``spin_factor`` (N,), ``ok`` (N,) bool, ``label``.
    tilt_panels : sequence of mappings
        One panel each: ``t`` (T,) [s], ``tilt_deg`` (8, T), ``labels`` (8,), ``ok`` (8,) bool, ``label``.
    path : path-like
    tilt_threshold : float
        [deg].
    title : str, optional

    Returns
    -------
    Path
    """
    n = len(mc_panels) + len(tilt_panels)
    fig = Figure(figsize=(4.8 * n, 4.8), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax1, mc in zip(axes, mc_panels):
        ok = np.asarray(mc["ok"], bool)
        roll = np.asarray(mc["roll_deg"], float)
        pitch = np.asarray(mc["pitch_deg"], float)
        k = np.asarray(mc["spin_factor"], float)
        for pos, mk, lab in ((True, "o", "φ ≥ 0"), (False, "s", "φ < 0")):
            sel = (roll >= 0) == pos
            ax1.scatter(k[sel & ok], pitch[sel & ok], s=16, marker=mk, color="tab:green", alpha=0.6,
                        label=f"recovered, {lab}")
            ax1.scatter(k[sel & ~ok], pitch[sel & ~ok], s=26, marker=mk, color="tab:red", alpha=0.95,
                        label=f"not recovered, {lab}")
        ax1.set_xlabel("launch angular velocity / ω̄  [-]")
        ax1.set_ylabel("launch pitch δθ  [deg]")
        ax1.set_title(mc.get("label", "Monte Carlo"), fontsize=9)
        ax1.grid(True, alpha=0.3)
        ax1.legend(fontsize=7, loc="best")
    for ax2, tp in zip(axes[len(mc_panels):], tilt_panels):
        t = np.asarray(tp["t"], float)
        for i, (lab, y) in enumerate(zip(tp["labels"], np.asarray(tp["tilt_deg"], float))):
            ax2.plot(t, y, color=_COLORS[i % len(_COLORS)], lw=1.1, ls="-" if tp["ok"][i] else "--", label=lab)
        ax2.axhline(tilt_threshold, color="k", ls=":", lw=1.0)
        ax2.set_xlabel("time after the throw  [s]")
        ax2.set_ylabel("tilt of the hover axis n_a  [deg]")
        ax2.set_ylim(0, 60)
        ax2.set_title(tp.get("label", ""), fontsize=9)
        ax2.grid(True, alpha=0.3)
        ax2.legend(fontsize=6.5, loc="upper right", ncol=2)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)
