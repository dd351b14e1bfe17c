"""Figures of the Zhang2019 experiments study (:mod:`spinlin.studies.experiments`, ``analyses/zhang2019_experiments.py``).

Like :mod:`spinlin.report.plotting`: each function builds a :class:`matplotlib.figure.Figure`
directly (no ``pyplot``), saves a PNG to ``path`` and returns the path.  The flight figures use the
variables of Zhang2019 Figs. 8-9: position against the reference, body rates
``omega_BE^B = (p_B, q_B, r_B)``, roll and pitch of the (1,2,3) Euler sequence from E to B
(:func:`spinlin.model.rotations.euler123_from_quat`) and the propeller thrust.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..model.rotations import euler123_from_quat
from ..model.state import MOTOR, POSITION, QUATERNION, RATES
from .plotting import _COLORS, _save, plot_time_panels

__all__ = ["flight_panels", "plot_flight", "plot_height_errors", "plot_fit_changes"]


def flight_panels(x: np.ndarray, reference: np.ndarray | None, *, f_bar: float | None = None,
                  f_max: float | None = None) -> list[dict]:
    """Panels of one flight in the variables of Zhang2019 Figs. 8-9.

    Parameters
    ----------
    x : ndarray (T, 14)
        True E-frame states.
    reference : ndarray (T, 3) or None
        Reference position [m] (drawn dashed).
    f_bar, f_max : float, optional
        Nominal hover thrust and thrust limit [N] (horizontal lines).

    Returns
    -------
    list of dict
        For :func:`~spinlin.report.plotting.plot_time_panels`.
    """
    s, w = x[:, POSITION], x[:, RATES]
    eul = np.degrees(euler123_from_quat(x[:, QUATERNION]))
    series = {lab: s[:, i] for i, lab in enumerate(("x", "y", "z"))}
    styles = {}
    if reference is not None:
        for i, lab in enumerate(("x", "y", "z")):
            series[f"{lab}_ref"] = reference[:, i]
            styles[f"{lab}_ref"] = {"ls": "--", "lw": 0.9, "color": _COLORS[i]}
    for i, lab in enumerate(("x", "y", "z")):
        styles[lab] = {"color": _COLORS[i]}
    hl = [(v, f"{lab} = {v:.3g} N") for v, lab in ((f_bar, "f̄ (nominal)"), (f_max, "f_max")) if v is not None]
    return [
        {"series": series, "styles": styles, "ylabel": "position  [m]", "title": "position (E) and reference",
         "legend_ncol": 2},
        {"series": {"p_B": w[:, 0], "q_B": w[:, 1], "r_B": w[:, 2]}, "ylabel": "body rate  [rad/s]",
         "title": "angular velocity ω_BE^B = (p_B, q_B, r_B)", "legend_ncol": 3},
        {"series": {"roll": eul[:, 0], "pitch": eul[:, 1]}, "ylabel": "angle  [deg]",
         "title": "roll and pitch: Euler (1,2,3) angles E → B", "styles": {"roll": {"lw": 0.6}, "pitch": {"lw": 0.6}},
         "legend_ncol": 2},
        {"series": {"f_P": x[:, MOTOR]}, "ylabel": "thrust  [N]", "title": "propeller thrust f_P", "hlines": hl},
    ]


def plot_flight(path, t: np.ndarray, x: np.ndarray, reference: np.ndarray | None, *, title: str | None = None,
                vlines: Sequence[float] = (), f_bar: float | None = None, f_max: float | None = None,
                xlabel: str = "t  [s]") -> Path:
    """One flight (:func:`flight_panels`) as four stacked panels; ``t`` [s] on the paper's time axis."""
    return plot_time_panels(t, flight_panels(x, reference, f_bar=f_bar, f_max=f_max), path, title=title,
                            vlines=vlines, xlabel=xlabel, panel_size=(7.2, 2.2))


def plot_height_errors(path, t: np.ndarray, errors: Mapping[str, np.ndarray], *, predicted: float | None = None,
                       windows: Sequence[tuple[float, float]] = (), vlines: Sequence[float] = (),
                       ylim: tuple[float, float] | None = None, title: str | None = None,
                       xlabel: str = "t  [s]") -> Path:
    """Height error ``z - z_ref`` [m] of several loops, the predicted steady offset and the averaging windows.

    Parameters
    ----------
    path : path-like
    t : ndarray (T,)
        [s].
    errors : mapping label -> ndarray (T,)
        ``z - z_ref`` [m].
    predicted : float, optional
        Closed-form steady offset [m] (dashed line).
    windows : sequence of (t0, t1)
        Shaded averaging windows [s].
    ylim : (float, float), optional
        [m].
    """
    fig = Figure(figsize=(7.2, 3.0), layout="constrained")
    ax = fig.subplots()
    for i, (lab, e) in enumerate(errors.items()):
        ax.plot(t, e, lw=0.8, color=_COLORS[i % len(_COLORS)], label=lab)
    if predicted is not None:
        ax.axhline(predicted, color="k", ls="--", lw=0.9, label=f"closed-form offset {100 * predicted:.1f} cm")
    ax.axhline(0.0, color="0.5", lw=0.6)
    for w0, w1 in windows:
        ax.axvspan(w0, w1, color="0.85", alpha=0.6, lw=0)
    for tv in vlines:
        ax.axvline(tv, color="0.6", ls=":", lw=0.8)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.set_xlabel(xlabel, fontsize=9)
    ax.set_ylabel("z − z_ref  [m]", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.tick_params(labelsize=8)
    ax.legend(fontsize=7.5, framealpha=0.85)
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, path)


def plot_fit_changes(path, labels: Sequence[str], fits: Mapping[str, np.ndarray], *, bound: float | None = None,
                     title: str | None = None) -> Path:
    """Grouped bars of parameter changes [scales], one group per parameter and one colour per fit.

    Parameters
    ----------
    labels : sequence of str
        Parameter labels (x axis).
    fits : mapping name -> ndarray (len(labels),)
        Changes in scales (NaN: parameter not in that fit).
    bound : float, optional
        Bound of the fits [scales] (dotted lines at +-bound).
    """
    n, k = len(labels), max(len(fits), 1)
    fig = Figure(figsize=(max(6.5, 0.6 * n + 2), 3.4), layout="constrained")
    ax = fig.subplots()
    width = 0.8 / k
    xs = np.arange(n)
    for i, (name, d) in enumerate(fits.items()):
        ax.bar(xs - 0.4 + width * (i + 0.5), np.nan_to_num(np.asarray(d, float)), width, label=name,
               color=_COLORS[i % len(_COLORS)])
    if bound is not None:
        for b in (bound, -bound):
            ax.axhline(b, color="0.4", ls=":", lw=0.8)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xticks(xs, labels, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("change  [scales]", fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax.tick_params(labelsize=8)
    ax.legend(fontsize=7.5, framealpha=0.85)
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, path)
