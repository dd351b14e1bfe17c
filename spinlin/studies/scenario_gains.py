"""Benchmark scenario 7: gain sweeps, Pareto fronts and the LQR/MNV settling-time ratio along the effort
axis (issue #5 §7, issue #12 §2).

Every gain of the MNV grid (orders kappa x P [1/s] x K_p [N s]) and of the LQR grids (attitude-only and
position-holding, roll/pitch weight x input weight) recovers from the same seeded 60 deg tilts (common
random numbers: the comparison is paired).  Per gain: median settling time to 2 deg (never: +inf) and
median effort ``int |f_c|^2 dt`` over all draws.  A family's sweep *turns* when its fastest gain is not on
the edge of its grid; a sweep whose fastest gain lies on an edge is extended by one grid step beyond that
edge (``gain_extend`` rounds at most) and the report says whether it turned.

The ratio: the MNV front (all MNV gains of every order, the tables' and the code's gains included) and
the LQR front (both LQR grids) are Pareto fronts of (median effort, median settling); each is
interpolated linearly in (log effort, log settling) between its front points, and
``T_LQR(e) / T_MNV(e)`` is evaluated at log-spaced efforts over the range both fronts cover.  Its 95 %
interval is a paired percentile bootstrap: resample the draws (the same indices for every gain),
recompute every median, both fronts and the interpolation.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from . import stats
from .benchmark import ControllerSpec, Plant, run_batch, tilted_states
from .scenario_common import child, est, recovery_metrics, scenario_doc, swashplateless

__all__ = ["gain_specs", "pareto_front", "interp_front", "front_ratio", "turn_check", "extend_grid",
           "ratio_verdict", "scenario_gains", "N_LEVELS"]

N_LEVELS = 20  # log-spaced efforts of the ratio


def _mnv_key(k: int, P: float, K: float) -> str:
    return f"mnv_k{k}_P{P:g}_K{K:g}"


def _lqr_key(fam: str, rp: float, R: float) -> str:
    return f"{fam}_q{rp:g}_r{R:g}"


def gain_specs(size: dict) -> list[ControllerSpec]:
    """The gain grid of the fairness sweep: MNV (orders ``gain_kappa``, default 0 and 1) over P [1/s] x
    K_p [N s], the position-holding LQR over roll/pitch [1/rad^2] x input weights [1/N^2] and the
    attitude-only LQR over their distinct ratios (its only weights; R = 1) (keys ``gain_P``, ``gain_K``,
    ``gain_rp``, ``gain_R`` of ``size``)."""
    out = []
    for k in size.get("gain_kappa", (0, 1)):
        for P in size["gain_P"]:
            for K in size["gain_K"]:
                out.append(ControllerSpec(_mnv_key(k, P, K), f"MNV κ={k} P={P:g} K_p={K:g}", "mnv", kappa=k, P=P, K_p=K))
    # the attitude-only LQR has no other weight, so its gain depends on Q_phi_theta / R alone: one gain per ratio
    for ratio in sorted({float(f"{rp / R:.6g}") for rp in size["gain_rp"] for R in size["gain_R"]}):
        out.append(ControllerSpec(_lqr_key("lqr_att", ratio, 1.0), f"lqr_att Q_φθ/R={ratio:g}", "lqr_att",
                                  roll_pitch=ratio, input_weight=1.0))
    for rp in size["gain_rp"]:
        for R in size["gain_R"]:
            out.append(ControllerSpec(_lqr_key("lqr_pos", rp, R), f"lqr_pos Q_φθ={rp:g} R={R:g}", "lqr_pos",
                                      roll_pitch=rp, input_weight=R))
    return out


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the points not dominated in (x, y), both minimised, sorted by x (nan/inf excluded)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    idx = [i for i in np.lexsort((y, x)) if np.isfinite(x[i]) and np.isfinite(y[i])]  # ties in x: lowest y first
    front, best = [], np.inf
    for i in idx:
        if y[i] < best:
            front.append(int(i))
            best = y[i]
    return np.array(front, dtype=int)


def interp_front(effort: np.ndarray, settle: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """Settling time of the Pareto front of (``effort``, ``settle``) at the efforts ``levels``, linear in
    (log effort, log settling) between front points; nan outside the front's effort range [s].

    Parameters
    ----------
    effort, settle : ndarray (G,)
        Median effort [N^2 s] and median settling time [s] per gain (inf/nan: excluded).
    levels : ndarray (L,)
        Efforts [N^2 s].
    """
    effort, settle = np.asarray(effort, float), np.asarray(settle, float)
    ok = np.isfinite(effort) & np.isfinite(settle) & (effort > 0) & (settle > 0)
    idx = np.flatnonzero(ok)
    fr = idx[pareto_front(effort[ok], settle[ok])]
    out = np.full(np.shape(levels), np.nan)
    if fr.size == 0:
        return out
    le, ls = np.log(effort[fr]), np.log(settle[fr])
    lv = np.log(np.asarray(levels, float))
    inside = (lv >= le[0] - 1e-12) & (lv <= le[-1] + 1e-12)
    out[inside] = np.exp(np.interp(lv[inside], le, ls)) if fr.size > 1 else np.exp(ls[0])
    return out


def _front_range(effort, settle) -> tuple[float, float]:
    effort, settle = np.asarray(effort, float), np.asarray(settle, float)
    fr = pareto_front(effort, settle)
    fr = fr[effort[fr] > 0] if fr.size else fr
    return (float(effort[fr[0]]), float(effort[fr[-1]])) if fr.size else (math.nan, math.nan)


def front_ratio(settle: np.ndarray, effort: np.ndarray, lqr: np.ndarray, rng: np.random.Generator,
                n_boot: int = 1000, n_levels: int = N_LEVELS, confidence: float = 0.95) -> dict:
    """``T_LQR(e)/T_MNV(e)`` of the interpolated fronts over their common effort range, with a paired
    percentile bootstrap interval (module docstring).

    Parameters
    ----------
    settle, effort : ndarray (G, n)
        Per gain and draw: settling time [s] (nan: never, counted as +inf) and effort [N^2 s]; every gain
        flew the same ``n`` draws.
    lqr : ndarray (G,) of bool
        LQR gains (the others are MNV).
    rng : numpy.random.Generator
        Bootstrap stream.
    n_boot : int
        Bootstrap resamples.
    n_levels : int
        Log-spaced efforts.
    confidence : float

    Returns
    -------
    dict
        ``range`` [N^2 s] (common effort range of the point-estimate fronts, nan if they do not overlap),
        ``effort`` (levels), ``ratio``/``lqr``/``mnv`` as ``{"value", "low", "high"}`` lists (front settling
        times [s] and their ratio), ``coverage`` (fraction of resamples defining each level), ``n_boot``.
    """
    S = np.where(np.isnan(settle), np.inf, np.asarray(settle, float))
    E = np.asarray(effort, float)
    lqr = np.asarray(lqr, bool)
    medS, medE = np.median(S, axis=1), np.median(E, axis=1)
    (l0, l1), (m0, m1) = _front_range(medE[lqr], medS[lqr]), _front_range(medE[~lqr], medS[~lqr])
    e0, e1 = max(l0, m0), min(l1, m1)
    out = {"range": [e0, e1], "lqr_range": [l0, l1], "mnv_range": [m0, m1], "n_boot": int(n_boot),
           "confidence": confidence}
    if not (np.isfinite(e0) and np.isfinite(e1) and e1 > e0):
        out.update(effort=[], ratio={"value": [], "low": [], "high": []}, lqr={"value": [], "low": [], "high": []},
                   mnv={"value": [], "low": [], "high": []}, coverage=[])
        return out
    lv = np.geomspace(e0, e1, n_levels)
    tl, tm = interp_front(medE[lqr], medS[lqr], lv), interp_front(medE[~lqr], medS[~lqr], lv)
    n = S.shape[1]
    idx = rng.integers(0, n, size=(n_boot, n))
    bS, bE = np.median(S[:, idx], axis=2), np.median(E[:, idx], axis=2)  # (G, B)
    bl = np.array([interp_front(bE[lqr, b], bS[lqr, b], lv) for b in range(n_boot)])
    bm = np.array([interp_front(bE[~lqr, b], bS[~lqr, b], lv) for b in range(n_boot)])
    br = bl / bm
    a = 100 * (1 - confidence) / 2

    def band(point, boot):
        ok = np.isfinite(boot)
        lo = [float(np.percentile(boot[ok[:, j], j], a)) if ok[:, j].any() else math.nan for j in range(lv.size)]
        hi = [float(np.percentile(boot[ok[:, j], j], 100 - a)) if ok[:, j].any() else math.nan for j in range(lv.size)]
        return {"value": [float(x) for x in point], "low": lo, "high": hi}

    out.update(effort=[float(x) for x in lv], ratio=band(tl / tm, br), lqr=band(tl, bl), mnv=band(tm, bm),
               coverage=[float(x) for x in np.isfinite(br).mean(axis=0)])
    return out


def _grid_of(spec: ControllerSpec) -> tuple[str, float, float]:
    """(family, first, second) grid coordinates: MNV ``('mnv_k<kappa>', P, K_p)``, LQR ``(family, Q, R)``."""
    if spec.family == "mnv":
        return f"mnv_k{spec.kappa}", spec.P, spec.K_p
    if spec.family == "lqr_att":  # one coordinate: Q_phi_theta / R
        return spec.family, spec.roll_pitch / spec.input_weight, 1.0
    return spec.family, spec.roll_pitch, spec.input_weight


def turn_check(specs: Sequence[ControllerSpec], settle_med: dict) -> dict:
    """Per grid family, the fastest gain and the grid edges it lies on.

    Parameters
    ----------
    specs : sequence of ControllerSpec
        Grid gains (MNV families by order, LQR families by kind).
    settle_med : dict key -> float
        Median settling time [s] per gain key.

    Returns
    -------
    dict family -> {"fastest": key, "settle": s, "edges": [...], "turns": bool}
        ``edges`` among ``'P max'``, ``'P min'``, ``'K_p max'``, ``'K_p min'`` (MNV), ``'Q max'``,
        ``'Q min'``, ``'R max'``, ``'R min'`` (position-holding LQR), ``'Q/R max'``, ``'Q/R min'``
        (attitude-only LQR); ``turns`` when there is none.
    """
    fams: dict = {}
    for s in specs:
        f, a, b = _grid_of(s)
        fams.setdefault(f, []).append((a, b, s.key))
    out = {}
    for f, pts in fams.items():
        A, Bv = sorted({p[0] for p in pts}), sorted({p[1] for p in pts})
        finite = [p for p in pts if math.isfinite(settle_med.get(p[2], math.inf))]
        if not finite:
            out[f] = {"fastest": None, "settle": math.inf, "edges": [], "turns": False}
            continue
        a, b, key = min(finite, key=lambda p: (settle_med[p[2]], -p[0], p[1]))
        na, nb = ("P", "K_p") if f.startswith("mnv") else ("Q", "R")
        if f == "lqr_att":
            na = "Q/R"
        # a coordinate with one value is not swept (the attitude-only LQR's second one): no edge there
        edges = ([f"{na} min"] if a == A[0] and len(A) > 1 else []) + ([f"{na} max"] if a == A[-1] and len(A) > 1
                                                                      else []) \
            + ([f"{nb} min"] if b == Bv[0] and len(Bv) > 1 else []) + ([f"{nb} max"] if b == Bv[-1] and len(Bv) > 1
                                                                      else [])
        out[f] = {"fastest": key, "settle": float(settle_med[key]), "edges": edges, "turns": not edges}
    return out


def extend_grid(specs: Sequence[ControllerSpec], turns: dict) -> list[ControllerSpec]:
    """New gains one grid step beyond every edge a family's fastest gain lies on (P, K_p by x2, /2; Q, R by
    x10, /10), for all values of the other coordinate; [] when every family turns."""
    have = {s.key for s in specs}
    new = []
    for f, t in turns.items():
        if t["turns"] or t["fastest"] is None:
            continue
        pts = [_grid_of(s)[1:] for s in specs if _grid_of(s)[0] == f]
        A, Bv = sorted({p[0] for p in pts}), sorted({p[1] for p in pts})
        step = 2.0 if f.startswith("mnv") else 10.0
        na, nb = ("P", "K_p") if f.startswith("mnv") else ("Q/R" if f == "lqr_att" else "Q", "R")
        add_a = [A[-1] * step] * (f"{na} max" in t["edges"]) + [A[0] / step] * (f"{na} min" in t["edges"])
        add_b = [Bv[-1] * step] * (f"{nb} max" in t["edges"]) + [Bv[0] / step] * (f"{nb} min" in t["edges"])
        cand = [(a, b) for a in add_a for b in Bv + add_b] + [(a, b) for a in A for b in add_b]
        for a, b in cand:
            if f.startswith("mnv"):
                k = int(f[5:])
                s = ControllerSpec(_mnv_key(k, a, b), f"MNV κ={k} P={a:g} K_p={b:g}", "mnv", kappa=k, P=a, K_p=b)
            elif f == "lqr_att":
                s = ControllerSpec(_lqr_key(f, a, 1.0), f"{f} Q_φθ/R={a:g}", f, roll_pitch=a, input_weight=1.0)
            else:
                s = ControllerSpec(_lqr_key(f, a, b), f"{f} Q_φθ={a:g} R={b:g}", f, roll_pitch=a, input_weight=b)
            if s.key not in have:
                have.add(s.key)
                new.append(s)
    return new


def _span(e: np.ndarray) -> str:
    return f"{e.min():.2g}–{e.max():.2g} N² s" if e.size > 1 else f"{e[0]:.2g} N² s"


def _ratio_clause(plant: str, r: dict) -> str:
    """The ratio statement for one plant (see :func:`ratio_verdict`)."""
    if not r["effort"]:
        return f"the {plant} plant's fronts share no effort range"
    e = np.asarray(r["effort"], float)
    v, lo, hi = (np.asarray(r["ratio"][k], float) for k in ("value", "low", "high"))
    faster_l, faster_m = hi < 1.0, lo > 1.0
    und = ~(faster_l | faster_m)
    parts = []
    for mask, what in ((faster_l, "the LQR is faster"), (faster_m, "the MNV is faster")):
        if mask.any():
            parts.append(f"at 95 % {what} at {int(mask.sum())} of {e.size} levels ({_span(e[mask])})")
    if und.any():
        parts.append(f"the fronts cannot be told apart at {int(und.sum())} of {e.size} levels ({_span(e[und])})")
    return (f"{np.nanmin(v):.2f}–{np.nanmax(v):.2f} on the {plant} plant over {_span(e)} ("
            + ", ".join(parts) + ")")


def ratio_verdict(analysis: dict) -> str:
    """One sentence: the LQR/MNV settling-time ratio along the common effort axis per plant, computed from
    ``analysis`` (plant -> ``{"ratio": front_ratio(...)}``); every number comes from the ratio dicts."""
    plants = [p for p in ("complete", "reference") if p in analysis] + \
        [p for p in analysis if p not in ("complete", "reference")]
    if not plants:
        return ""
    clauses = [_ratio_clause(p, analysis[p]["ratio"]) for p in plants]
    return ("Along the common effort range of the interpolated Pareto fronts (median settling time from 60° "
            "against median effort; paired bootstrap 95 % intervals), the LQR/MNV settling-time ratio is "
            + "; and ".join(clauses) + ".")


@scenario_doc()
def scenario_gains(size: dict, seed: int, plants: Sequence[Plant], specs: Sequence[ControllerSpec]) -> dict:
    """Fairness: every gain of :func:`gain_specs` (extended until the sweeps turn) and the MNV/LQR gains of
    ``specs`` from a 60 deg tilt; Pareto fronts and the LQR/MNV ratio along the effort axis (module docstring).
    """
    grid0 = gain_specs(size)
    n, T = size["gain_n"], size["gain_T"]
    out = {"config": {"initial_tilt_deg": 60.0, "draws": n, "duration": T, "kappa": list(size.get("gain_kappa", (0, 1))),
                      "P": size["gain_P"], "K_p": size["gain_K"], "roll_pitch": size["gain_rp"],
                      "input_weight": size["gain_R"], "extend_rounds": size.get("gain_extend", 0),
                      "bootstrap": size.get("bootstrap", 1000), "levels": N_LEVELS,
                      "table_gains": [s.as_dict() for s in specs]}, "rows": [], "raw": {}, "analysis": {}}
    for plant in plants:
        if not swashplateless(plant):
            continue
        rng = child(seed, "gains", plant.key)
        x0 = tilted_states(plant.hover(), np.full(n, math.radians(60.0)), rng.uniform(-math.pi, math.pi, n),
                           rng.uniform(0.7, 1.3, n), rng.uniform(0, 2 * math.pi, n))
        grid = list(grid0)
        todo = grid + [s for s in specs if s.key not in {g.key for g in grid}]
        settle, effort, success, allspecs = {}, {}, {}, []
        for rnd in range(1 + int(size.get("gain_extend", 0))):
            run = run_batch(plant, todo, x0, T)  # the same draws in every round: still paired
            met = recovery_metrics(run)
            for s in todo:
                i = run.select(s.key)
                settle[s.key], effort[s.key], success[s.key] = met["settle"][i], met["effort"][i], met["success"][i]
            allspecs += todo
            med = {k: float(np.median(np.where(np.isnan(v), np.inf, v))) for k, v in settle.items()}
            turns = turn_check(grid, med)
            todo = extend_grid(grid, turns) if rnd < int(size.get("gain_extend", 0)) else []
            if not todo:
                break
            grid += todo
        for s in allspecs:
            out["rows"].append({"plant": plant.key, "controller": s.key, "family": s.family,
                                "kappa": s.kappa if s.family == "mnv" else None, **s.as_dict(),
                                "grid": s in grid, "success": est(stats.proportion(success[s.key])),
                                "settle": est(stats.median(settle[s.key])), "effort": est(stats.median(effort[s.key]))})
        keys = [s.key for s in allspecs]
        is_lqr = np.array([s.family != "mnv" for s in allspecs])
        ratio = front_ratio(np.array([settle[k] for k in keys]), np.array([effort[k] for k in keys]), is_lqr,
                            child(seed, "gains-bootstrap", plant.key), n_boot=int(size.get("bootstrap", 1000)))
        out["analysis"][plant.key] = {"turns": turn_check(grid, med), "ratio": ratio,
                                      "extended": sorted({s.key for s in grid} - {s.key for s in grid0})}
    out["verdict"] = ratio_verdict(out["analysis"])
    return out
