"""Figure of the disk stability margins of :mod:`spinlin.analysis.margins` (issue #11 §3).

Like :mod:`spinlin.report.plotting`: the function builds a :class:`matplotlib.figure.Figure` directly
(no ``pyplot``), saves a PNG to ``path`` atomically and returns the path.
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

__all__ = ["plot_loop_margins"]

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
