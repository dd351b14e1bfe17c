"""Figures of the Mueller2016 multicopter study (``analyses/mueller2016_multicopters.py``).

Like :mod:`spinlin.report.plotting`: each function builds a :class:`matplotlib.figure.Figure` directly (no
``pyplot``), saves a PNG to ``path`` atomically and returns the path.  Inputs are plain arrays (from data.json).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from .plotting import _COLORS, _save

__all__ = ["plot_lframe_pipeline", "plot_family_power", "plot_eccentric", "plot_rank_scan", "plot_closed_loop", "plot_spinner_flights"]


def _arr(v) -> np.ndarray:
    return np.array([np.nan if x is None else x for x in v], dtype=float)


def plot_family_power(ratio: Sequence[float], power: Sequence[float | None], feasible: Sequence[bool], path, *,
                      xlabel: str, title: str | None = None) -> Path:
    """Power along a one-parameter hover family (Mueller2016 Fig. 5), feasible points filled.

    Parameters
    ----------
    ratio : sequence of float
        Abscissa, a propeller-speed ratio [-].
    power : sequence of float or None
        Total mechanical power [W] (None: no hover).
    feasible : sequence of bool
        Thrusts within limits.
    path : path-like
        PNG file.
    xlabel : str
    title : str, optional
    """
    x, p, ok = np.asarray(ratio, float), _arr(power), np.asarray(feasible, bool)
    fig = Figure(figsize=(6.0, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(x, p, "-", color=_COLORS[0], lw=1.2)
    ax.plot(x[ok], p[ok], "o", color=_COLORS[0], ms=5, label="thrusts within 0.2-3.8 N")
    ax.plot(x[~ok], p[~ok], "o", mfc="white", color=_COLORS[3], ms=5, label="a thrust outside the range")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("total mechanical power P [W]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, path)


def plot_eccentric(x: Sequence[float], curves: Mapping[str, Mapping[str, Sequence]], marks: Sequence[tuple[float, str]],
                   path, *, title: str | None = None) -> Path:
    """Eccentric CoM (Mueller2016 Fig. 10): normalised power (top) and propeller speeds (bottom) vs ``rho / l``.

    Parameters
    ----------
    x : sequence of float
        ``rho / l`` [-].
    curves : mapping
        Label -> ``{"power": (K,), "speeds": (K, N), "style": "-"}``: power and speeds normalised by the CoM-centred
        hover [-]; a negative speed is a reversed propeller.
    marks : sequence of (float, str)
        Vertical lines at ``rho / l`` with labels.
    path : path-like
    title : str, optional
    """
    x = np.asarray(x, float)
    fig = Figure(figsize=(7.0, 6.4))
    ax1 = fig.add_subplot(2, 1, 1)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax1)
    for k, (label, c) in enumerate(curves.items()):
        st = c.get("style", "-")
        ax1.plot(x, _arr(c["power"]), st, color=_COLORS[k], lw=1.4, label=label)
        S = np.array([_arr(r) for r in c["speeds"]])
        for j in range(S.shape[1]):
            ax2.plot(x, S[:, j], st, color=_COLORS[k], lw=1.0, marker="os^v"[j % 4], ms=3,
                     label=f"{label}: propeller {j + 1}")
    for ax in (ax1, ax2):
        for xv, lab in marks:
            ax.axvline(xv, color="k", ls=":", lw=0.9)
            ax.text(xv, 1.0, " " + lab, transform=ax.get_xaxis_transform(), fontsize=7, va="top", rotation=90)
        ax.grid(alpha=0.3)
    ax1.axhline(1.05, color=_COLORS[2], ls="--", lw=0.8, label="nominal power + 5 %")
    ax1.set_ylabel("power / centred-CoM power [-]")
    ax2.axhline(0.0, color="k", lw=0.6)
    ax2.set_ylabel("speed / centred-CoM speed [-]")
    ax2.set_xlabel("point-mass distance / arm length  ρ/l [-]")
    ax1.legend(fontsize=7)
    ax2.legend(fontsize=6, ncol=2)
    if title:
        ax1.set_title(title, fontsize=10)
    return _save(fig, path)


def plot_rank_scan(curves: Mapping[str, tuple[Sequence[float], Sequence[float]]], marks: Sequence[tuple[float, str]],
                   tol: float, path, *, title: str | None = None) -> Path:
    """Smallest PBH ``sigma_min`` vs ``I_zz`` (rank drops of (67) and (68)+(69)), log scale.

    Parameters
    ----------
    curves : mapping
        Label -> ``(I_zz [kg m^2], smallest relative sigma_min [-])``, sorted by ``I_zz``.
    marks : sequence of (float, str)
        Closed-form ``I_zz`` of the conditions [kg m^2].
    tol : float
        PBH threshold [-] (drawn).
    path : path-like
    title : str, optional
    """
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    for k, (label, (x, s)) in enumerate(curves.items()):
        ax.semilogy(np.asarray(x, float) * 1e3, np.maximum(_arr(s), 1e-18), "-", color=_COLORS[k], lw=1.2,
                    label=label)
    for xv, lab in marks:
        ax.axvline(xv * 1e3, color="k", ls=":", lw=0.9)
        ax.text(xv * 1e3, 0.02, " " + lab, transform=ax.get_xaxis_transform(), fontsize=7, rotation=90)
    ax.axhline(tol, color=_COLORS[3], ls="--", lw=0.8, label=f"PBH threshold {tol:g}")
    ax.set_xlabel("I_zz [10^-3 kg m^2]")
    ax.set_ylabel("smallest sigma_min of (27) without α3 [-]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, path)


def plot_closed_loop(eigs: Mapping[str, Sequence[Sequence[float]]], path, *, title: str | None = None) -> Path:
    """Closed-loop eigenvalues per vehicle in the complex plane.

    Parameters
    ----------
    eigs : mapping
        Label -> list of ``[re, im]`` [1/s].
    path : path-like
    title : str, optional
    """
    fig = Figure(figsize=(6.4, 4.4))
    ax = fig.add_subplot(1, 1, 1)
    for k, (label, ev) in enumerate(eigs.items()):
        e = np.asarray(ev, float).reshape(-1, 2)
        ax.plot(e[:, 0], e[:, 1], "xos^v+Dp"[k % 8], color=_COLORS[k % len(_COLORS)], ms=6, mfc="none", label=label)
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_xlabel("Re λ [1/s]")
    ax.set_ylabel("Im λ [rad/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, path)


def plot_spinner_flights(vehicles: Mapping[str, Mapping], path, *, title: str | None = None) -> Path:
    """Spinners in closed loop: tilt of the primary axis (top) and position error (bottom, log) per vehicle.

    Parameters
    ----------
    vehicles : mapping
        Label -> ``{"t": times [s], "flights": {label: (tilt [deg], position error [m])}, "open_loop":
        optional (t [s], tilt [deg])}``; the open-loop tilt is drawn dashed in black on the top panel.
    path : path-like
    title : str, optional
    """
    n = max(1, len(vehicles))
    fig = Figure(figsize=(3.6 * n, 5.2), layout="constrained")
    axes = fig.subplots(2, n, squeeze=False, sharex="col")
    for j, (name, v) in enumerate(vehicles.items()):
        t = np.asarray(v["t"], float)
        top, bot = axes[0][j], axes[1][j]
        for k, (label, (tilt, err)) in enumerate(v["flights"].items()):
            c = _COLORS[k % len(_COLORS)]
            top.plot(t, _arr(tilt), color=c, lw=1.1, label=label)
            bot.semilogy(t, np.maximum(_arr(err), 1e-6), color=c, lw=1.1)
        if v.get("open_loop") is not None:
            to, tl = v["open_loop"]
            top.plot(np.asarray(to, float), _arr(tl), "--", color="k", lw=1.0, label="open loop")
        top.set_title(name, fontsize=9)
        top.set_ylabel("tilt of n [deg]")
        bot.set_ylabel("|d - d_ref| [m]")
        bot.set_xlabel("t  [s]")
        for ax in (top, bot):
            ax.grid(alpha=0.3)
        top.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def plot_lframe_pipeline(t: Mapping[str, Sequence[float]], deviation: Mapping[str, Sequence[float]],
                         limits: Sequence[tuple[str, float, float, float, float]], path, *,
                         title: str | None = None) -> Path:
    """The L-frame LQR on the nonlinear plant: deviation over time per vehicle, and saturation per limit.

    Parameters
    ----------
    t, deviation : mapping
        Label -> times [s] and a positive quantity to show on a log scale (e.g. the tilt [deg]).
    limits : sequence of (label, predicted, shifted, observed, standard error)
        Per thrust limit: the per-step probability of (54), the same with the tail shifted by the predicted mean
        command offset, and the observed frequency with its standard error [-].
    path : path-like
    title : str, optional
    """
    fig = Figure(figsize=(10.0, 4.0), layout="constrained")
    ax, bx = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for k, (label, dev) in enumerate(deviation.items()):
        ax.semilogy(t[label], np.maximum(_arr(dev), 1e-6), color=_COLORS[k % len(_COLORS)], label=label)
    _labels(ax, "t [s]", "tilt of n from the vertical [deg]", "LQR from the tilted hover (nonlinear plant)")
    if limits:
        pred = np.array([x[1] for x in limits])
        shift = np.array([x[2] for x in limits])
        obs = np.array([x[3] for x in limits])
        se = np.array([x[4] for x in limits])
        lo, hi = min(pred.min(), obs.min()) * 0.7, max(pred.max(), obs.max()) * 1.4
        bx.plot([lo, hi], [lo, hi], color="k", lw=0.6)
        bx.errorbar(pred, obs, yerr=1.96 * se, fmt="o", mfc="none", color=_COLORS[0], label="(54) tail")
        bx.errorbar(shift, obs, yerr=1.96 * se, fmt="s", color=_COLORS[1], ms=4, label="tail shifted by the offset")
        bx.set_xscale("log")
        bx.set_yscale("log")
        for axis in (bx.xaxis, bx.yaxis):
            axis.set_minor_formatter(NullFormatter())
    _labels(bx, "predicted per-step probability [-]", "observed frequency (95 %) [-]",
            "LQR + Kalman: saturation per thrust limit", legend=bool(limits))
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _labels(ax, xlabel: str, ylabel: str, title: str, legend: bool = True) -> None:
    """Axis labels, a grid on both tick levels, the legend and a small title."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which="both")
    if legend:
        ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
