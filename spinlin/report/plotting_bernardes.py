"""Report sections of ``analyses/bernardes2023_simulations.py`` computed by :mod:`spinlin.studies.bernardes_checks`.

:func:`section_spiral_prediction` (BernardesThesis Sec. 9.7.4, Fig. 9.12: the spiral (9.31)
against the Sim 3 runs) and :func:`section_ep_crosscheck` (Bernardes2023 (44)-(47) against the CoM
model) each write one section, its figures and its ``data.json`` entry into a
:class:`spinlin.report.ReportWriter`.  Every verdict sentence is computed from the numbers.
Figures as in :mod:`spinlin.report.plotting` (no ``pyplot``, saved atomically).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..studies.bernardes_checks import predicted_spiral_xy
from .plotting import _COLORS, _save, plot_time_panels

__all__ = ["plot_spiral_prediction", "section_spiral_prediction", "section_ep_crosscheck"]

_PLANT_LABELS = {"complete": "complete plant", "ref_gyro": "reference-code gyro"}


def plot_spiral_prediction(panels: Mapping[str, Sequence[Mapping[str, Any]]], path, *, lim: float = 0.75,
                           title: str | None = None, ncols: int = 2, panel_size: float = 4.6) -> Path:
    """Top views ``(m_x, m_y)`` of simulated paths and predicted spirals (BernardesThesis Fig. 9.12).

    Parameters
    ----------
    panels : mapping title -> sequence of curves
        Each curve: ``xy`` (K, 2) [-], ``label``, optional ``style`` (matplotlib line kwargs) and
        ``start`` (bool: mark the first point).
    path : path-like
        PNG file.
    lim : float
        Axis half-width [-].
    """
    n = len(panels)
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(panel_size * ncols, panel_size * nrows + 0.3), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for k in range(nrows * ncols):
        ax = axes[k // ncols][k % ncols]
        if k >= n:
            ax.set_visible(False)
            continue
        ptitle = list(panels)[k]
        for i, cur in enumerate(panels[ptitle]):
            xy = np.asarray(cur["xy"], dtype=float)
            kw = {"lw": 1.0, "color": _COLORS[i % len(_COLORS)]}
            kw.update(cur.get("style", {}))
            if xy.size:
                line, = ax.plot(xy[:, 0], xy[:, 1], label=cur["label"], **kw)
                if cur.get("start"):
                    ax.plot(xy[0, 0], xy[0, 1], "o", ms=5, color=line.get_color())
        ax.plot([0.0], [0.0], marker="*", ms=11, color="k", ls="none", label="goal")
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel(r"$m_x$  [-]", fontsize=9)
        ax.set_ylabel(r"$m_y$  [-]", fontsize=9)
        ax.set_title(ptitle, fontsize=10)
        ax.tick_params(labelsize=8)
        ax.legend(fontsize=7, loc="upper right", framealpha=0.85)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def _pct(x) -> float:
    return 100.0 * x if x is not None and math.isfinite(x) else float("nan")


def _row(pred: dict, plant: str, psi: float, start: float) -> dict | None:
    return next((r for r in pred["plants"][plant]["rows"] if r["psi_deg"] == psi and r["start"] == start), None)


def _prediction_table(rw, pred: dict, shown: Sequence[float]) -> None:
    starts = pred["starts"]
    rows = []
    for psi in shown:
        for plant in pred["plants"]:
            cells = [psi, _PLANT_LABELS.get(plant, plant)]
            for ts in starts:
                r = _row(pred, plant, psi, ts)
                m = r["true"] if r else {}
                cells += [f"{m['t_start']:.3f}–{m['t_stop']:.2f}" if r and m["n"] else "—",
                          _pct(m.get("rms_pos_r0")), _pct(m.get("max_pos_r0")), _pct(m.get("rms_rel"))]
            r = _row(pred, plant, psi, starts[-1])
            fit = r.get("fitted") if r else None
            cells += [r["fitted_psi_deg"] if r else math.nan, _pct(fit["rms_pos_r0"]) if fit else math.nan,
                      _pct(fit["rms_rel"]) if fit else math.nan]
            rows.append(cells)
    hdr = ["ψ [deg]", "plant"]
    for ts in starts:
        hdr += [f"from {ts:g} s: window [s]", "RMS distance [% of r₀]", "max distance [% of r₀]", "RMS |δ| [% of r]"]
    hdr += ["ψ̂ = atan2(b, a) [deg]", f"with ψ̂ from {starts[-1]:g} s: RMS distance [% of r₀]", "RMS |δ| [% of r]"]
    rw.table(hdr, rows, floatfmt=[".0f", "s"] + ["s", ".1f", ".1f", ".1f"] * len(starts) + [".1f", ".2f", ".1f"],
             caption="Spiral (9.31) started at the simulated point against the simulated path (selected ψ; every "
                     "converging |ψ| < 90° in data.json; nan = no window, e.g. the run ends before the start time)")


def _prediction_verdict(pred: dict) -> list[str]:
    """One verdict per plant, every clause decided by the numbers of ``pred`` (:func:`sim3_prediction`)."""
    tol, rel_tol = pred["tol"], pred["rel_tol"]
    s0, s1 = (f"{pred['starts'][0]:g}", f"{pred['starts'][-1]:g}")
    parts = []
    for plant, d in pred["plants"].items():
        sm = d["summary"]
        b0, b1 = sm["by_start"].get(s0), sm["by_start"].get(s1)
        lab = _PLANT_LABELS.get(plant, plant)
        if not b1 or not b1["n"]:
            parts.append(f"{lab}: no run reaches t = {s1} s, nothing to decide.")
            continue
        upto = b1["follow_up_to_abs_psi"]
        first = (f"{b0['n_follow']} of {b0['n']} (worst {100 * b0['worst_pos'][1]:.1f} %)" if b0 and b0["n"] else "—")
        better = sm["later_better"] > sm["n_pairs"] / 2
        rel, fit_rel = b1["worst_rel"], b1["fitted_worst_rel"]
        spiral = fit_rel[1] <= rel_tol
        parts.append(
            f"{lab}: from t = {s1} s (9.31) with the true ψ follows {b1['n_follow']} of {b1['n']} converging runs "
            f"within {100 * tol:.0f} % of r₀ RMS "
            + (f"(every |ψ| ≤ {upto:g}°)" if math.isfinite(upto) else "(not even ψ = 0)")
            + f", worst {100 * b1['worst_pos'][1]:.1f} % at ψ = {b1['worst_pos'][0]:g}°; from t = {s0} s {first}. "
            f"The later start is the better one for {sm['later_better']} of {sm['n_pairs']} ψ, "
            + ("as the thesis finds. " if better else "which does not bear out the thesis' remark. ")
            + f"Relative to the local radius the path leaves (9.31) by up to {100 * rel[1]:.0f} % RMS (ψ = {rel[0]:g}°), "
            f"with the fitted ψ̂ in place of ψ by up to {100 * fit_rel[1]:.1f} % (ψ = {fit_rel[0]:g}°; |ψ̂ − ψ| ≤ "
            f"{sm['max_fit_offset_deg']:.1f}° over these runs): the path "
            + ("is" if spiral else "is not") + f" a logarithmic spiral to within {100 * rel_tol:.0f} % of r"
            + ((", and what (9.31) with the true ψ misses is mostly the angle offset ψ̂ − ψ, accumulated along the path."
                if fit_rel[1] < 0.5 * rel[1] else
                "; the fitted angle does not halve the deviation, so it is not only the angle offset ψ̂ − ψ.")))
    return parts


def _fig912(rw, s3: dict, pred: dict) -> Path | None:
    """Fig. 9.12 analogue for psi = ``pred["fig912_psi_deg"]``; None if that psi was not simulated."""
    psi = pred["fig912_psi_deg"]
    psis = list(s3["psi_deg"])
    panels = {}
    fit_by_plant = {k: next((r["fit"]["atan2_b_a_deg"] for r in s3["metrics"][k] if r["psi_deg"] == psi), math.nan)
                    for k in s3["runs"]}
    for plant, run in s3["runs"].items():
        if psi not in psis:
            continue
        t, m = run["t"], run["m"][psis.index(psi)]
        for k, ts in enumerate(pred["starts"]):
            j0 = int(np.searchsorted(t, ts - 1e-12))
            curves = [{"xy": m[j0:, :2], "label": f"simulated m, t ≥ {ts:g} s", "start": True,
                       "style": {"color": "tab:blue", "lw": 1.3}},
                      {"xy": predicted_spiral_xy(t, m, math.radians(psi), ts), "label": f"(9.31), ψ = {psi:g}°",
                       "style": {"color": "k", "ls": "--", "lw": 1.1}}]
            pf = fit_by_plant[plant]
            if math.isfinite(pf) and abs(pf) < 90.0:
                curves.append({"xy": predicted_spiral_xy(t, m, math.radians(pf), ts),
                               "label": f"(9.31), ψ̂ = atan2(b, a) = {pf:.1f}°",
                               "style": {"color": "tab:red", "ls": ":", "lw": 1.3}})
            panels[f"{_PLANT_LABELS.get(plant, plant)}: {'ab'[k] if k < 2 else k}) from t = {ts:g} s"] = curves
    if not panels:
        return None
    return plot_spiral_prediction(panels, rw.figure_path("sim3_spiral_prediction.png"),
                                  title=f"Sim 3, ψ = {psi:g}°, start tilted 90°: (9.31) started at the simulated point "
                                        "(cf. thesis Fig. 9.12)")


def _fig_rms(rw, pred: dict) -> Path:
    panels = []
    s_last = pred["starts"][-1]
    for field, ylab, tol in (("rms_pos_r0", "RMS distance  [% of r₀]", pred["tol"]), ("rms_rel", "RMS |δ|  [% of r]", None)):
        for plant, d in pred["plants"].items():
            ser = {}
            for ts in pred["starts"]:
                rr = [r for r in d["rows"] if r["start"] == ts]
                ser[f"(9.31) with ψ, from {ts:g} s"] = (np.array([r["psi_deg"] for r in rr]),
                                                        np.array([_pct(r["true"][field]) for r in rr]))
            rr = [r for r in d["rows"] if r["start"] == s_last]
            ser[f"(9.31) with ψ̂, from {s_last:g} s"] = (
                np.array([r["psi_deg"] for r in rr]),
                np.array([_pct(r["fitted"][field]) if r.get("fitted") else math.nan for r in rr]))
            panels.append({"series": ser, "ylabel": ylab, "title": _PLANT_LABELS.get(plant, plant), "logy": True,
                           "hlines": [(100 * tol, "'follows' tolerance")] if tol else [],
                           "styles": {k: {"marker": "o", "ms": 2.5, "lw": 0.8} for k in ser}})
    return plot_time_panels(None, panels, rw.figure_path("sim3_prediction_rms.png"), ncols=len(pred["plants"]),
                            xlabel="spin error ψ  [deg]", panel_size=(5.6, 3.0),
                            title="Deviation of the simulated path from (9.31) against ψ (|ψ| < 90°)")


def section_spiral_prediction(rw, s3: dict, pred: dict, shown: Sequence[float]) -> None:
    """Subsection "test of the spiral fit" (BernardesThesis Sec. 9.7.4, Fig. 9.12); writes ``data["sim3_prediction"]``.

    ``s3``: the Sim 3 runs (``psi_deg``, ``runs[plant]["t"/"m"]``, ``metrics``); ``pred``:
    :func:`spinlin.studies.bernardes_checks.sim3_prediction`; ``shown``: psi [deg] of the table.
    """
    st = pred["starts"]
    rw.section("Simulation 3: the spiral (9.31) as a trajectory prediction (thesis Fig. 9.12)", level=3)
    rw.para("BernardesThesis (9.29)–(9.31): with a = −d ln r/dt and b = dφ/dt constant and atan2(b, a) = ψ (9.30), "
            "m_xy moves on the logarithmic spiral r = r₀ exp(−(φ − φ₀)/tan ψ) (9.31). Fig. 9.12 starts it at the "
            f"simulated point at t = {st[0]:g} s and t = {st[-1]:g} s of a ψ = 80° run and finds the later start better "
            "(\"both a and b must first converge\"), without a number. Here (9.31) with the true ψ starts at the "
            f"simulated (r₀, φ₀) at each of these times in every converging Sim 3 run with |ψ| < 90°, and the window runs "
            "until r < 1e-4 or the end of the run. In the plane (φ unwrapped, ln r) the spiral is the straight line "
            "cos ψ (φ − φ₀) + sin ψ ln(r/r₀) = 0 and δ = cos ψ (φ − φ₀) + sin ψ ln(r/r₀) is the (signed) distance of a "
            "simulated sample from it: since (φ, ln r) are conformal coordinates, |δ| is for small values the distance "
            "from m_xy to the predicted spiral divided by the local radius r, and it accumulates any error of the spiral "
            "angle along the path. 'Distance' is the distance from m_xy to the matching point of the spiral (the foot "
            "of that perpendicular) divided by r₀, the amplitude of the motion; RMS and max over the window. ψ̂ = "
            "atan2(b, a) is the Sim 3 fit of the same run (t ≥ 0.3 s), so the ψ̂ columns are an in-sample consistency "
            f"check, not a prediction. 'Follows' = RMS distance ≤ {100 * pred['tol']:.0f} % of r₀ (chosen here).")
    _prediction_table(rw, pred, shown)
    rw.para("Verdict, per plant (computed from the table's numbers):")
    rw.bullets(_prediction_verdict(pred))
    rw.para("The thesis' plant is the reference code (SPEC §7), whose "
            "gyro term the reference-code-gyro runs keep; its run length and the exact start state of Fig. 9.12 are not "
            "published, so the figure itself cannot be matched point by point, only the claim that the later start "
            "predicts better and that (9.31) follows the path.")
    fig = _fig912(rw, s3, pred)
    psi = pred["fig912_psi_deg"]
    if fig is None:
        rw.para(f"ψ = {psi:g}° (thesis Fig. 9.12) is not in this sweep: no figure.")
    else:
        rw.figure(fig, f"Sim 3, ψ = {psi:g}°: simulated m from the start time (blue), (9.31) with the true ψ (black "
                       "dashed) and with the fitted ψ̂ (red dotted), both started at the simulated point (cf. thesis "
                       "Fig. 9.12 a, b)")
    rw.figure(_fig_rms(rw, pred), "RMS distance of the simulated path from (9.31) relative to r₀ (top) and RMS |δ| "
                                  "relative to the local radius (bottom) against ψ, both start times and with ψ̂ (log "
                                  "scale; dashed: the 'follows' tolerance)")
    rw.data["sim3_prediction"] = pred


def _ep_tables(rw, epc: dict) -> list[bool]:
    rows, ok = [], []
    for g, d in epc["derivative"].items():
        good = d["acc_max"] <= epc["tol"] and d["wdot_max"] <= epc["tol"]
        ok.append(good)
        rows.append([g, d["n"], d["acc_max"], d["acc_median"], d["wdot_max"], d["wdot_median"], epc["tol"],
                     "yes" if good else "no"])
    rw.table(["gyro option (CoM model)", "states", "max |Δa_c|/|a_c|", "median", "max |Δω̇|/|ω̇|", "median", "tolerance",
              "agree"], rows, floatfmt=["s", "d", ".1e", ".1e", ".1e", ".1e", ".0e", "s"],
             caption="Accelerations at seeded random states and inputs: Euler–Poincaré (46) about F_B against the CoM "
                     "model (relative differences)")
    return ok


def section_ep_crosscheck(rw, epc: dict) -> None:
    """Section "Euler–Poincaré cross-check" (Bernardes2023 (44)-(47)); writes ``data["euler_poincare"]``.

    ``epc``: :func:`spinlin.studies.bernardes_checks.ep_crosscheck`.
    """
    tr = epc["trajectory"]
    rw.section("Model cross-check: Euler–Poincaré (44)–(47) against the CoM model")
    rw.para("`spinlin.model.euler_poincare` writes Bernardes2023's equations of motion (44)–(46) about the main-body "
            "origin F_B, from the three-body data of Table 1 (6×6 D, C = −ad_ηᵀ D, wrench (18) with the gravity-sign "
            "erratum of (34)/(45)); `spinlin.model.dynamics`, which every simulation of this report uses, works about "
            "the total CoM with the CoM-form vehicle (SPEC §2). The two share no code. At "
            f"{epc['n_states']} random states and inputs (`numpy.random.default_rng({epc['seed']})`: uniform attitude, "
            "body rates ±8 rad/s per axis plus a spin ±30 rad/s, CoM velocity ±3 m/s, thrust 0.5–1.5 m g, α ≤ 30°, any β) the "
            "EP accelerations are converted to the CoM acceleration in E and compared with the CoM model's, for each "
            "gyro option (CoM 'off' = rotor without axial momentum = EP with J_pz = 0). Both are exact models of the same "
            f"rigid system, so agreement means equality to round-off; the tolerance {epc['tol']:.0e} relative is far "
            "above round-off and far below any modelling difference.")
    ok = _ep_tables(rw, epc)
    sens = epc["gyro_sensitivity"]
    worst = max(max(d["acc_max"], d["wdot_max"]) for d in epc["derivative"].values())
    rw.para(f"{sum(ok)} of {len(ok)} gyro options agree (largest relative difference {worst:.1e}). The check is not "
            "vacuous: changing the gyro option of the CoM model alone changes ω̇ by at least " + ", ".join(
                f"{100 * d['min']:.0f} % ('{g}', median {100 * d['median']:.0f} %)" for g, d in sens.items())
            + " of |ω̇| over the same states.")
    q = {"s": ("CoM position", "m"), "v": ("CoM velocity in E", "m/s"), "R": ("attitude: angle θ of R_aᵀR_b, as 2 sin(θ/2)", "rad"),
         "w": ("body rates", "rad/s")}
    rows = []
    for k, (lab, unit) in q.items():
        rows.append([f"{lab} [{unit}]", tr["scale"][k] if k != "R" else "—", float(np.max(tr["ep"][k])), float(np.max(tr["solver"][k])),
                     float(np.max(tr["gyro_effect"][k]))])
    rw.table(["quantity", "max |x| over the run", "max |EP − CoM|", "integration error (100× rtol)",
              "gyro 'off' − 'full' (CoM model)"], rows, floatfmt=["s", ".3g", ".1e", ".1e", ".2g"], align=None,
             caption=f"Trajectories from the first random state, input held constant, {tr['t'][-1]:g} s, gyro "
                     f"'{tr['gyro']}', solve_ivp DOP853 rtol = atol = {tr['rtol']:.0e}")
    below = [float(np.max(tr["ep"][k])) <= float(np.max(tr["solver"][k])) for k in q]
    rel_ep = max(float(np.max(tr["ep"][k])) / tr["scale"][k] for k in q)
    rel_gy = [float(np.max(tr["gyro_effect"][k])) / tr["scale"][k] for k in q]
    rw.para(f"The trajectories of the two models differ by at most {rel_ep:.1e} of each quantity's size (attitude in "
            f"rad); the difference is below the integration error at 100× the tolerance for {sum(below)} of "
            f"{len(below)} quantities, "
            + ("i.e. as far as this comparison can resolve, the trajectories are the same"
               if all(below) else "so for the others it exceeds the integrator's own error estimate and is not explained "
                                  "by the integration")
            + f", while dropping the rotor gyro term changes the same trajectory by {min(rel_gy):.2g}–{max(rel_gy):.2g} "
            "of each quantity's size. What this cannot decide: both models share the assumptions of (16) (α, β frozen, "
            "constant rotor speed) and the parameter values, so an error common to both would pass.")
    t = tr["t"]

    def pos(y):
        y = np.asarray(y, dtype=float)
        return np.where(y > 0, y, np.nan)

    panels = [{"series": {"EP − CoM model": pos(tr["ep"][k]), "integration error (100× rtol)": pos(tr["solver"][k]),
                          "gyro off − full": pos(tr["gyro_effect"][k])},
               "ylabel": f"[{unit}]", "title": lab, "logy": True,
               "styles": {"EP − CoM model": {"color": "k", "lw": 1.4},
                          "integration error (100× rtol)": {"color": "tab:orange", "ls": "--"},
                          "gyro off − full": {"color": "tab:green", "ls": ":"}}} for k, (lab, unit) in q.items()]
    rw.figure(plot_time_panels(t, panels, rw.figure_path("ep_crosscheck.png"), ncols=2, panel_size=(5.6, 2.6),
                               title="Euler–Poincaré model against the CoM model along one trajectory (log scale)"),
              "Difference of the EP and CoM trajectories over time (black), the integration error scale (orange) and "
              "the effect of the rotor gyro term (green)")
    rw.data["euler_poincare"] = {k: v for k, v in epc.items() if k != "trajectory"} | {
        "trajectory": {"duration": float(t[-1]), "gyro": tr["gyro"], "rtol": tr["rtol"], "scale": tr["scale"],
                       "nfev": tr["nfev"], **{f"max_{w}": {k: float(np.max(tr[w][k])) for k in q}
                                              for w in ("ep", "solver", "gyro_effect")}}}
