"""Sections of the Mueller2016 multicopter report (issue #13) rendered from their data dicts alone: "Spinners in
closed loop" (:func:`spinlin.studies.multicopter_spinners.spinner_flights`) and "The single-rotor pipeline on
multicopters" (:mod:`spinlin.studies.multicopter_pipeline`).  The figure functions are passed in by
``analyses/mueller2016_multicopters.py`` (only ``report/plotting*`` import the figure layer)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["spinner_sentence", "open_loop_sentence", "tilts_text", "render_spinners", "render_lframe", "render_delays"]


def tilts_text(fl) -> str:
    """``"10, 20 deg"`` from items with a ``tilt`` [deg]."""
    return ", ".join(f"{f['tilt']:g}" for f in fl) + " deg"


def spinner_sentence(sp: dict) -> str:
    """The verdict of the spinners' closed-loop flights, from the data.

    Parameters
    ----------
    sp : dict
        :func:`~spinlin.studies.multicopter_spinners.spinner_flights` output (times [s], tilts [deg], errors [m]).

    Returns
    -------
    str
    """
    parts, all_ok = [], None
    for name in sp["order"]:
        fl = sp["vehicles"][name]["flights"]
        ok, bad = [f for f in fl if f["recovered"]], [f for f in fl if not f["recovered"]]
        s = f"{name} recovers from {len(ok)} of {len(fl)}"
        if ok:
            s += (f" ({tilts_text(ok)}: within {max(f['t_recover'] for f in ok):.2f} s, peak tilt "
                  f"{max(f['peak_tilt_deg'] for f in ok):.3g} deg, at most {max(f['time_at_thrust_limit'] for f in ok):.2f} s "
                  "at a thrust limit)")
        if bad:
            s += (f", not from {tilts_text(bad)} (peak tilt {max(f['peak_tilt_deg'] for f in bad):.3g} deg, up to "
                  f"{max(f['time_at_thrust_limit'] for f in bad):.2f} s at a thrust limit"
                  + (", diverged" if any(f["diverged"] for f in bad) else "") + ")")
        parts.append(s)
        all_ok = set(f["tilt"] for f in ok) if all_ok is None else all_ok & set(f["tilt"] for f in ok)
    worst = [n for n in sp["order"] if not all(f["recovered"] for f in sp["vehicles"][n]["flights"])]
    return (f"Recovered (last second: spin within {100 * sp['band']:g} % of ‖ω̄‖, position within {sp['pos_tol']:g} m): "
            + "; ".join(parts) + ". "
            + (f"All {len(sp['order'])} spinners recover from every tilt tried." if not worst else
               (f"All {len(sp['order'])} recover from {tilts_text([{'tilt': a} for a in sorted(all_ok)])}" if all_ok else
                f"No tilt tried is recovered from by all {len(sp['order'])}")
               + f"; not recovered from every tilt: {', '.join(worst)}."))


def open_loop_sentence(sp: dict) -> str:
    """(27)'s largest real eigenvalue [1/s] per spinner and the open-loop flight of the unstable ones, from the data.

    Parameters
    ----------
    sp : dict
        As :func:`spinner_sentence`.

    Returns
    -------
    str
    """
    parts, unstable = [], []
    for name in sp["order"]:
        v = sp["vehicles"][name]
        scale = max(math.hypot(*e) for e in v["eigenvalues"])
        cls = ("unstable" if v["max_real"] > 1e-9 * scale else "marginal" if v["max_real"] >= -1e-9 * scale
               else "asymptotically stable")
        parts.append(f"{name} {v['max_real']:.4g} 1/s ({cls})")
        if cls == "unstable":
            unstable.append(name)
    s = ("Largest real part of the eigenvalues of (27) (numpy eig of the A of attitude_model): " + ", ".join(parts)
         + f". Open-loop unstable: {', '.join(unstable) or 'none'}.")
    for name in unstable:
        ol = sp["vehicles"][name].get("open_loop")
        if ol is None or ol["growth"]["rate"] is None:
            continue
        g = ol["growth"]
        rel = g["rate"] / sp["vehicles"][name]["max_real"] - 1
        s += (f" Open-loop flight of the {name} (constant hover commands) from a {ol['tilt']:g} deg tilt and a "
              f"{ol['kick']:g} rad/s roll-rate kick: |ω − ω̄| grows at {g['rate']:.4g} 1/s (fit over "
              f"{g['t_window'][0]:.3g}-{g['t_window'][1]:.3g} s, {100 * rel:+.2g} % from the eigenvalue); the tilt of n "
              + (f"passes 30 deg after {ol['t_tilt_30']:.2f} s." if ol["t_tilt_30"] is not None else
                 f"stays below 30 deg for {ol['duration']:g} s."))
    return s


def render_spinners(rw, sp: dict, plot) -> None:
    """Append the section "Spinners in closed loop" (figure and sentences from ``sp`` only) to a report.

    Parameters
    ----------
    rw : spinlin.report.ReportWriter
    sp : dict
        As :func:`spinner_sentence`.
    plot : callable
        :func:`spinlin.report.plotting_multicopter.plot_spinner_flights` (passed in: only the plotting modules
        import the figure layer).
    """
    rw.section("Spinners in closed loop")
    rw.para(f"Hover -> (27) -> PBH -> LQR -> simulation for the Sec. 7 spinners: each starts at its min-power hover "
            f"(equal speeds, ω̄ along z_B) with the primary axis n tilted by {tilts_text([{'tilt': a} for a in sp['tilts']])} "
            f"about a horizontal axis (x_E) and {sp['offset']:g} m of horizontal offset (x_E), and flies the cascade of the "
            f"failsafe section (one mode, no failure) for {sp['duration']:g} s, RK4 at {1e3 * sp['dt']:g} ms. "
            "A thrust within 0.01 N of 0.2 or 3.8 N counts as at a limit. " + spinner_sentence(sp))
    veh = {}
    for name in sp["order"]:
        v = sp["vehicles"][name]
        ol = v.get("open_loop")
        veh[name] = {"t": v["t"], "flights": {f"{f['tilt']:g} deg": (f["tilt_deg"], f["position_error"])
                                              for f in v["flights"]},
                     "open_loop": (ol["t"], ol["tilt_deg"]) if ol else None}
    p = plot(veh, rw.figure_path("spinners_closed_loop.png"),
                             title="Spinners from a tilted, offset hover under the cascade")
    rw.figure(p, "Tilt of the primary axis from the vertical and position error per spinner and initial tilt; "
              "dashed: the bispinner's open-loop flight")
    rw.para(open_loop_sentence(sp) + " Gravity exerts no moment about the CoM, so a tilt alone leaves the rotational "
            "state on the hover: the kick is what excites the unstable mode. What this cannot decide: the tilt grid only "
            "brackets a vehicle's recoverable tilt between the largest recovered and the smallest lost one; whether "
            "thrust saturation or the outer loop's demand for the offset is what loses the lost flights is not "
            "separated; one tilt axis and one offset direction; no sensor noise, estimation or motor limits beyond the "
            "first-order lag, and no comparison with the paper's spinner experiments.")


def render_lframe(rw, lf: dict, lqg: dict, plot, label=str) -> None:
    """Append the section "The single-rotor pipeline on multicopters" (L-frame models, PBH, LQR, saturation,
    nonlinear flights, LQR + Kalman) to a report.

    Parameters
    ----------
    rw : spinlin.report.ReportWriter
    lf, lqg : dict
        :func:`~spinlin.studies.multicopter_pipeline.study_lframe` and
        :func:`~spinlin.studies.multicopter_pipeline.study_lqg` outputs.
    plot : callable
        :func:`spinlin.report.plotting_multicopter.plot_lframe_pipeline`.
    label : callable
        Vehicle name -> label.
    """
    from ..studies.multicopter_pipeline import (lframe_flight_sentence, lframe_lqr_sentence, lframe_pbh_sentence,
                                                lframe_table, lframe_validation_sentence, lqg_sentence)
    rw.section("The single-rotor pipeline on multicopters (L-frame models)")
    rw.para("Zhang2019's C/L coordinates (32) for an N-propeller vehicle (spinlin.analysis.multicopter_lframe): the "
            "L-frame turns at the hover's spin rate about the vertical, z_C is the primary axis n, the force is "
            "(Σ f_i) z_B and the inputs are the thrusts of the working propellers; the motor-augmented model "
            "linearises the simulated plant's rotor-speed lag (the propellers' acceleration reacting on the body). "
            "For the monospinner as a one-propeller multicopter these models equal the single-rotor ones to 1e-9 "
            "(tests). PBH, LQR (Zhang2019's weights: positions 1, roll and pitch 10, R = I), the Kalman filter, the "
            "covariance (54) and the flights below use the single-rotor code unchanged.")
    head, rows = lframe_table(lf, label)
    rw.table(head, rows)
    rw.para(lframe_pbh_sentence(lf, label))
    rw.para(lframe_lqr_sentence(lf, label))
    v = lf["vehicles"]
    sims = [k for k in lf["order"] if "sim" in v[k]]
    t = {label(k): v[k]["sim"]["t"] for k in sims}
    dev = {label(k): v[k]["sim"]["flights"][0]["tilt_series_deg"] for k in sims}
    limits = [(f"{label(c['vehicle'])} {key}", _tail(c, key, False), _tail(c, key, True),
               c["limit_obs"][key][0], c["limit_obs"][key][1]) for c in lqg["cases"] for key in c["limit_z"]]
    p = plot(t, dev, limits, rw.figure_path("lframe_pipeline.png"),
             title="Zhang2019's LQR on the L-frame models of multicopters, flown on the nonlinear plant")
    rw.figure(p, f"Left: tilt of the primary axis from the vertical after a start {lf['tilt_deg']:g}° tilted. "
                 "Right: per-step saturation frequency of each thrust limit (LQR + Kalman, noise) against the (54) tail "
                 "and the tail shifted by the predicted mean command offset")
    rw.para(lframe_flight_sentence(lf, label) + " " + lframe_validation_sentence(lf, label))
    rw.para(lqg_sentence(lqg, label))
    rw.para("What this cannot decide: the union bound brackets the probability that any of several correlated "
            "thrusts saturates but is not that probability (the joint Gaussian box is not computed); the flights start "
            "from one tilt axis and one offset direction; the LQR + Kalman flights start at the hover with the filter "
            "initialised from the first measurement and count the whole flight; the two infeasible failure cases "
            "(thrusts beyond f_max) are analysed (PBH) but not designed or flown.")


def _tail(c: dict, key: str, shifted: bool) -> float:
    """Predicted per-step probability of one limit (``limit_pred`` of the case)."""
    return c["limit_pred"][key][1 if shifted else 0]


def render_delays(rw, sweeps: dict, plot) -> None:
    """Append the detection-delay sweep of the failsafe switch (:mod:`spinlin.studies.multicopter_failsafe`).

    Parameters
    ----------
    rw : spinlin.report.ReportWriter
    sweeps : dict
        Label -> :func:`~spinlin.studies.multicopter_failsafe.delay_sweep` output.
    plot : callable
        :func:`spinlin.report.plotting.plot_time_panels`.
    """
    from ..studies.multicopter_failsafe import delay_sentence
    rw.section("How late may the failsafe switch come? (detection delay)")
    first = next(iter(sweeps.values()))
    rw.para(f"The flights of the failsafe section, with the switch to the failed vehicle's hover and LQR after a "
            f"range of detection delays (the paper publishes none), {first['duration']:g} s, RK4 at "
            f"{1e3 * first['dt']:g} ms.")
    panels = [{"series": {f"{1e3 * f['delay']:g} ms": np.asarray(f["z"]) for f in sw["flights"]},
               "ylabel": "z  [m]", "title": label} for label, sw in sweeps.items()]
    p = plot(np.asarray(first["t"]), panels, rw.figure_path("failsafe_delays.png"), vlines=[first["t_fail"]],
             title="Height after the propeller loss, per detection delay of the failsafe switch")
    rw.figure(p, "Height per detection delay (loss at the dotted line)")
    for sw in sweeps.values():
        rw.para(delay_sentence(sw))
    rw.para("What this cannot decide: the delays are switch delays of an exact-state controller (no detection "
            "algorithm, no sensor noise); during the delay the nominal controller keeps commanding the lost "
            "propeller, which gives nothing; the delay grid only brackets the longest tolerable delay; a flight not "
            "recovered within the run may still settle later.")
