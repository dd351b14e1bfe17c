"""Figures of the LQR-vs-MNV benchmark, drawn from the scenario dicts of :mod:`spinlin.studies.scenarios`
(i.e. from ``data.json`` alone: every figure can be redrawn without simulating).

Same conventions as :mod:`spinlin.report.plotting`: a :class:`matplotlib.figure.Figure` per call, saved as PNG.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from .plotting import _COLORS, _save
from ..studies.stats import Estimate

__all__ = ["plot_rate_vs_level", "plot_pareto", "plot_front_ratio", "plot_psi_sweep", "plot_saturation_check",
           "plot_strips"]

_STYLE = {"mnv_k0": ("tab:blue", "o"), "mnv_k1": ("tab:cyan", "s"), "mnv_k4": ("tab:purple", "v"),
          "mnv_k9": ("tab:pink", "<"), "mnv_code": ("tab:green", "P"), "lqr_att": ("tab:orange", "^"),
          "lqr_pos": ("tab:red", "D")}


def _style(key: str, i: int):
    return _STYLE.get(key, (_COLORS[i % len(_COLORS)], "o"))


def _val(e) -> tuple[float, float, float]:
    est = Estimate.from_dict(e)
    return est.value, est.low, est.high


def _errbar(ax, x, ests, color, marker, label, scale=1.0, clip_inf=None):
    vals = np.array([_val(e) for e in ests], dtype=float) * scale
    if clip_inf is not None:
        vals = np.where(np.isinf(vals), clip_inf, vals)
    y, lo, hi = vals.T
    yerr = np.vstack([np.where(np.isfinite(lo), y - lo, 0), np.where(np.isfinite(hi), hi - y, 0)])
    ax.errorbar(x, y, yerr=np.maximum(yerr, 0), color=color, marker=marker, ms=4, lw=1.1, capsize=2.5, label=label)


def plot_rate_vs_level(rows: Sequence[Mapping], path, *, level: str, metrics: Sequence[tuple[str, str, float]],
                       plants: Sequence[str], labels: Mapping[str, str], xlabel: str, title: str | None = None,
                       clip: Mapping[str, float] | None = None) -> Path:
    """Estimates with 95 % intervals against a level (e.g. success rate vs initial tilt), one panel
    per (metric, plant).

    Parameters
    ----------
    rows : sequence of mapping
        Scenario rows with ``plant``, ``controller``, the ``level`` key (numeric) and the metrics.
    metrics : sequence of (key, ylabel, scale)
    plants : sequence of str
        One column per plant.
    labels : mapping controller key -> legend label
    clip : mapping metric -> value drawn for +inf (e.g. the run length for "never settled")
    """
    clip = clip or {}
    fig = Figure(figsize=(4.6 * len(plants), 2.8 * len(metrics) + 0.4), layout="constrained")
    axes = fig.subplots(len(metrics), len(plants), squeeze=False, sharex=True)
    for c, plant in enumerate(plants):
        rr = [r for r in rows if r["plant"] == plant and isinstance(r.get(level), (int, float))]
        ctrls = list(dict.fromkeys(r["controller"] for r in rr))
        for m, (key, ylabel, scale) in enumerate(metrics):
            ax = axes[m][c]
            for i, k in enumerate(ctrls):
                sel = [r for r in rr if r["controller"] == k]
                color, marker = _style(k, i)
                _errbar(ax, [r[level] for r in sel], [r[key] for r in sel], color, marker, labels.get(k, k), scale,
                        clip.get(key))
            if key in clip:
                ax.axhline(clip[key], color="0.5", ls=":", lw=0.8)
            if key == "success":
                ax.set_ylim(-0.04, 1.04)
            ax.set_ylabel(ylabel, fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.tick_params(labelsize=8)
            if m == 0:
                ax.set_title(plant, fontsize=10)
            if m == len(metrics) - 1:
                ax.set_xlabel(xlabel, fontsize=9)
        axes[0][c].legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def plot_pareto(rows: Sequence[Mapping], fronts: Mapping[str, Mapping[str, Sequence[int]]], path, *,
                plants: Sequence[str], table_keys: Sequence[str], title: str | None = None) -> Path:
    """Median settling time against median effort for every gain of the sweep, Pareto fronts as lines.

    Parameters
    ----------
    rows : sequence of mapping
        Rows of the gain scenario (``plant``, ``controller``, ``family``, ``kappa``, ``settle``, ``effort``).
    fronts : mapping plant -> mapping family label -> row indices (into the plant's rows) of the front
    table_keys : sequence of str
        Controllers used in the tables (drawn as large markers).
    """
    fig = Figure(figsize=(5.4 * len(plants), 4.4), layout="constrained")
    axes = fig.subplots(1, len(plants), squeeze=False)[0]
    fam_style = {"MNV κ=0": ("tab:blue", "o"), "MNV κ=1": ("tab:cyan", "s"), "MNV κ=4": ("tab:purple", "v"),
                 "MNV κ=9": ("tab:pink", "<"), "lqr_att": ("tab:orange", "^"), "lqr_pos": ("tab:red", "D")}
    for ax, plant in zip(axes, plants):
        rr = [r for r in rows if r["plant"] == plant]
        for fam, idx in fronts[plant].items():
            color, marker = fam_style.get(fam, ("k", "o"))
            pts = [r for r in rr if _family(r) == fam]
            x = [_val(r["effort"])[0] for r in pts]
            y = [_val(r["settle"])[0] for r in pts]
            ax.scatter(x, np.where(np.isfinite(y), y, np.nan), s=12, color=color, marker=marker, alpha=0.45)
            fx = [_val(rr[i]["effort"])[0] for i in idx]
            fy = [_val(rr[i]["settle"])[0] for i in idx]
            ax.plot(fx, fy, color=color, marker=marker, ms=5, lw=1.4, label=f"{fam} front")
        for r in rr:
            if r["controller"] in table_keys:
                color, marker = _style(r["controller"], 0)
                x, y = _val(r["effort"])[0], _val(r["settle"])[0]
                if np.isfinite(y):
                    ax.scatter([x], [y], s=110, facecolor="none", edgecolor=color, lw=2, marker=marker)
                    ax.annotate(r["controller"], (x, y), fontsize=7, xytext=(4, 4), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("median ∫|f_c|² dt  [N² s]", fontsize=9)
        ax.set_ylabel("median settling time to 2°  [s]", fontsize=9)
        ax.set_title(plant, fontsize=10)
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def plot_front_ratio(ratios: Mapping[str, Mapping], path, *, title: str | None = None) -> Path:
    """The interpolated LQR and MNV fronts with their bootstrap bands (top) and the ratio T_LQR/T_MNV with
    its band against effort (bottom), one column per plant.

    Parameters
    ----------
    ratios : mapping plant -> the ``ratio`` dict of :func:`spinlin.studies.scenario_gains.front_ratio`
        (``effort`` [N^2 s], ``lqr``/``mnv``/``ratio`` as ``{"value", "low", "high"}`` lists).
    """
    plants = list(ratios)
    fig = Figure(figsize=(5.0 * max(1, len(plants)), 6.2), layout="constrained")
    axes = fig.subplots(2, max(1, len(plants)), squeeze=False, sharex="col")
    for j, plant in enumerate(plants):
        r = ratios[plant]
        e = np.asarray(r["effort"], dtype=float)
        top, bot = axes[0, j], axes[1, j]
        for key, color, lab in (("lqr", "tab:red", "LQR front"), ("mnv", "tab:blue", "MNV front")):
            v, lo, hi = (np.asarray(r[key][k], dtype=float) for k in ("value", "low", "high"))
            top.plot(e, v, color=color, lw=1.6, label=lab)
            top.fill_between(e, lo, hi, color=color, alpha=0.2, lw=0)
        v, lo, hi = (np.asarray(r["ratio"][k], dtype=float) for k in ("value", "low", "high"))
        bot.plot(e, v, color="k", lw=1.6, label="T_LQR / T_MNV")
        bot.fill_between(e, lo, hi, color="0.5", alpha=0.3, lw=0, label="95 % (paired bootstrap)")
        bot.axhline(1.0, color="tab:green", lw=1, ls="--")
        for ax in (top, bot):
            ax.set_xscale("log")
            ax.grid(True, alpha=0.3, which="both")
            ax.legend(fontsize=7)
        top.set_yscale("log")
        top.set_ylabel("front settling time [s]", fontsize=9)
        top.set_title(plant, fontsize=10)
        bot.set_ylabel("settling-time ratio LQR / MNV", fontsize=9)
        bot.set_xlabel("median ∫|f_c|² dt  [N² s]", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def _family(r: Mapping) -> str:
    return f"MNV κ={r['kappa']}" if r["family"] == "mnv" else r["family"]


def plot_psi_sweep(psi_deg: Sequence[float], success: Mapping[str, Sequence[float]],
                   observer: Mapping[str, tuple[Sequence[float], Sequence[float]]], path, *,
                   labels: Mapping[str, str], title: str | None = None) -> Path:
    """Success fraction against the spin-angle error and the (9.36) observer estimate against the truth.

    Parameters
    ----------
    psi_deg : sequence of float
        Grid of constant spin errors [deg].
    success : mapping curve label -> fractions (len(psi_deg),)
    observer : mapping curve label -> (true psi per run [deg], estimate per run [deg])
    """
    fig = Figure(figsize=(11.5, 4.0), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    for i, (k, s) in enumerate(success.items()):
        color, marker = _style(k.split("/")[-1], i)
        ls = "-" if k.startswith("complete") else "--"
        a1.plot(psi_deg, s, color=color, marker=marker, ms=4, ls=ls, label=labels.get(k, k))
    a1.set_xlabel("spin-angle error ψ  [deg]", fontsize=9)
    a1.set_ylabel("fraction recovered from 45°", fontsize=9)
    a1.set_xticks(np.arange(-180, 181, 60))
    a1.grid(True, alpha=0.3)
    a1.legend(fontsize=6.5)
    for i, (k, (tru, est)) in enumerate(observer.items()):
        color, marker = _style(k.split("/")[-1], i)
        a2.scatter(tru, est, s=12, color=color, marker=marker, label=labels.get(k, k),
                   alpha=0.8 if k.startswith("complete") else 0.4)
    a2.plot([-180, 180], [-180, 180], color="0.4", lw=0.8, ls=":")
    a2.set_xlabel("true ψ  [deg]", fontsize=9)
    a2.set_ylabel("observer (9.36), circular mean 0.5–3 s  [deg]", fontsize=9)
    a2.grid(True, alpha=0.3)
    a2.legend(fontsize=6.5)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def plot_saturation_check(items: Sequence[Mapping], path, *, title: str | None = None) -> Path:
    """Observed saturation frequency (with 95 % interval) against the predicted per-step probability.

    Parameters
    ----------
    items : sequence of mapping
        ``label``, ``observed`` (Estimate dict), ``predicted`` (float or None).
    """
    fig = Figure(figsize=(7.5, 3.6), layout="constrained")
    ax = fig.subplots()
    floor = 1e-9
    for i, it in enumerate(items):
        y, lo, hi = _val(it["observed"])
        ax.errorbar([i], [max(y, floor)], yerr=[[max(y, floor) - max(lo, floor)], [max(hi, floor) - max(y, floor)]],
                    fmt="o", color="tab:blue", capsize=3, label="observed" if i == 0 else None)
        if it.get("predicted") is not None:
            ax.scatter([i], [max(it["predicted"], floor)], marker="x", s=50, color="tab:red",
                       label="predicted (54)" if i == 0 or not any(j.get("predicted") for j in items[:i]) else None)
    ax.set_yscale("log")
    ax.set_xticks(range(len(items)), [it["label"] for it in items], rotation=35, ha="right", fontsize=7)
    ax.set_ylabel("saturated control periods  [-]", fontsize=9)
    ax.axhline(floor, color="0.6", lw=0.7, ls=":")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, path)


def plot_strips(groups: Mapping[str, Sequence[float]], path, *, ylabel: str, title: str | None = None,
                logy: bool = False) -> Path:
    """One strip of points (+ median bar) per group (e.g. 90 % rejection times per controller)."""
    fig = Figure(figsize=(max(5.0, 0.9 * len(groups) + 2), 3.6), layout="constrained")
    ax = fig.subplots()
    rng = np.random.default_rng(0)  # jitter only (drawing, not data)
    for i, (k, vals) in enumerate(groups.items()):
        v = np.asarray(vals, dtype=float)
        v = v[np.isfinite(v)]
        color, _ = _style(k.split("/")[-1], i)
        ax.scatter(i + rng.uniform(-0.18, 0.18, v.size), v, s=10, color=color, alpha=0.7)
        if v.size:
            ax.plot([i - 0.3, i + 0.3], [np.median(v)] * 2, color="k", lw=1.5)
    ax.set_xticks(range(len(groups)), list(groups), rotation=35, ha="right", fontsize=7)
    ax.set_ylabel(ylabel, fontsize=9)
    if logy:
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, path)
