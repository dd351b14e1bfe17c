"""The report section "Spinners in closed loop" of the Mueller2016 multicopter study (issue #13): the figure and
the verdict sentences, computed from the data dict of :func:`spinlin.studies.multicopter_spinners.spinner_flights`
alone (``analyses/mueller2016_multicopters.py`` calls :func:`render_spinners`)."""

from __future__ import annotations

import math

from .plotting_multicopter import plot_spinner_flights

__all__ = ["spinner_sentence", "open_loop_sentence", "render_spinners"]


def _tilts(fl) -> str:
    return ", ".join(f"{f['tilt']:g}" for f in fl) + " deg"


def spinner_sentence(sp: dict) -> str:
    """The verdict of the spinners' closed-loop flights, from the data."""
    parts, all_ok = [], None
    for name in sp["order"]:
        fl = sp["vehicles"][name]["flights"]
        ok, bad = [f for f in fl if f["recovered"]], [f for f in fl if not f["recovered"]]
        s = f"{name} recovers from {len(ok)} of {len(fl)}"
        if ok:
            s += (f" ({_tilts(ok)}: within {max(f['t_recover'] for f in ok):.2f} s, peak tilt "
                  f"{max(f['peak_tilt_deg'] for f in ok):.3g} deg, at most {max(f['time_at_thrust_limit'] for f in ok):.2f} s "
                  "at a thrust limit)")
        if bad:
            s += (f", not from {_tilts(bad)} (peak tilt {max(f['peak_tilt_deg'] for f in bad):.3g} deg, up to "
                  f"{max(f['time_at_thrust_limit'] for f in bad):.2f} s at a thrust limit"
                  + (", diverged" if any(f["diverged"] for f in bad) else "") + ")")
        parts.append(s)
        all_ok = set(f["tilt"] for f in ok) if all_ok is None else all_ok & set(f["tilt"] for f in ok)
    worst = [n for n in sp["order"] if not all(f["recovered"] for f in sp["vehicles"][n]["flights"])]
    return (f"Recovered (last second: spin within {100 * sp['band']:g} % of ‖ω̄‖, position within {sp['pos_tol']:g} m): "
            + "; ".join(parts) + ". "
            + (f"All {len(sp['order'])} spinners recover from every tilt tried." if not worst else
               (f"All {len(sp['order'])} recover from {_tilts([{'tilt': a} for a in sorted(all_ok)])}" if all_ok else
                f"No tilt tried is recovered from by all {len(sp['order'])}")
               + f"; not recovered from every tilt: {', '.join(worst)}."))


def open_loop_sentence(sp: dict) -> str:
    """(27)'s largest real eigenvalue per spinner and the open-loop flight of the unstable ones, from the data."""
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


def render_spinners(rw, sp: dict) -> None:
    """The section "Spinners in closed loop" (figure and sentences from ``sp`` only)."""
    rw.section("Spinners in closed loop")
    rw.para(f"Hover -> (27) -> PBH -> LQR -> simulation for the Sec. 7 spinners: each starts at its min-power hover "
            f"(equal speeds, ω̄ along z_B) with the primary axis n tilted by {_tilts([{'tilt': a} for a in sp['tilts']])} "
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
    p = plot_spinner_flights(veh, rw.figure_path("spinners_closed_loop.png"),
                             title="Spinners from a tilted, offset hover under the cascade")
    rw.figure(p, "Tilt of the primary axis from the vertical and position error per spinner and initial tilt; "
              "dashed: the bispinner's open-loop flight")
    rw.para(open_loop_sentence(sp) + " Gravity exerts no moment about the CoM, so a tilt alone leaves the rotational "
            "state on the hover: the kick is what excites the unstable mode. What this cannot decide: the tilt grid only "
            "brackets a vehicle's recoverable tilt between the largest recovered and the smallest lost one; whether "
            "thrust saturation or the outer loop's demand for the offset is what loses the lost flights is not "
            "separated; one tilt axis and one offset direction; no sensor noise, estimation or motor limits beyond the "
            "first-order lag, and no comparison with the paper's spinner experiments.")
