"""Verdict sentences of the section "Spinners in closed loop" of the Mueller2016 multicopter study (issue #13),
computed from the data dict of :func:`spinlin.studies.multicopter_spinners.spinner_flights` alone
(``analyses/mueller2016_multicopters.py`` renders the section and its figure)."""

from __future__ import annotations

import math

__all__ = ["spinner_sentence", "open_loop_sentence", "tilts_text"]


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
