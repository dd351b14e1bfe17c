"""How late may the failsafe switch come?  Mueller2016 Sec. 5.4's propeller loss in hover, flown with a range of
detection delays (the paper does not give one) on the nonlinear plant of :mod:`spinlin.sim.multicopter_sim`
(issue #13).  The sentences of the report are written here from the data alone.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..model.catalogue import get_vehicle
from ..sim.multicopter_sim import MulticopterSim, failsafe_flight, hover_controller, rate_components

__all__ = ["delay_sweep", "delay_sentence", "DELAYS"]

#: Detection delays of the sweep [s].
DELAYS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)


def delay_sweep(failed: Sequence[int] = (4,), delays: Sequence[float] = DELAYS, *, dt: float = 0.005, T: float = 10.0,
                t_fail: float = 1.0, band: float = 0.02) -> dict:
    """The quadrotor loses ``failed`` in its conventional hover at ``t_fail``; the switch follows after each delay.

    Parameters
    ----------
    failed : sequence of int
        Failed propellers (1-based).
    delays : sequence of float
        Detection delays [s] (multiples of ``dt``).
    dt, T, t_fail : float
        RK4 step, duration and failure time [s].
    band : float
        Recovered: in the last second the rate about the failed vehicle's ``n`` is within ``band`` of its
        ``|omega_bar|`` and the position within 0.1 m of the reference [-].

    Returns
    -------
    dict
        Per delay: ``recovered``, ``t_recover`` [s after the loss], ``min_z`` [m], ``max_position_error`` [m],
        ``time_at_f_max`` [s], the height and spin series; and the settings.
    """
    quad = get_vehicle("quadrotor")
    nominal = hover_controller(quad, rule="conventional")
    mode = hover_controller(quad.with_failed(failed))
    flights = [failsafe_flight(failed, t_fail=t_fail, delay=d, nominal=nominal, failed_mode=mode) for d in delays]
    run = MulticopterSim(flights, dt=dt).run(T, record_every=max(1, int(round(0.01 / dt))))
    target = float(np.linalg.norm(mode.hover.omega_B))
    along, _ = rate_components(run, mode.hover.n)
    after = run.t > t_fail
    last = run.t >= T - 1.0 - 1e-9
    working = [i for i, f in enumerate(mode.hover.thrusts) if f > 0]
    f_max = max(p.f_max for p in quad.propellers)
    out = {"failed": list(failed), "dt": dt, "duration": T, "t_fail": t_fail, "band": band, "target_spin": target,
           "t": run.t.tolist(), "flights": []}
    for b, d in enumerate(delays):
        err = np.linalg.norm(run.position[b], axis=-1)
        outside = after & ~(np.abs(along[b] - target) <= band * target)
        ok = bool(not run.diverged[b] and np.all(np.abs(along[b][last] - target) <= band * target)
                  and np.nanmax(err[last]) < 0.1)
        at_max = np.any(run.thrusts[b][:, working] >= f_max - 0.01, axis=-1) & after
        out["flights"].append({
            "delay": float(d), "diverged": bool(run.diverged[b]), "recovered": ok,
            "t_recover": float(run.t[outside].max() - t_fail) if outside.any() else 0.0,
            "min_z": float(np.nanmin(run.position[b, :, 2])), "max_position_error": float(np.nanmax(err)),
            "final_position_error": float(err[-1]),
            "time_at_f_max": float(at_max.sum() * (run.t[1] - run.t[0])),
            "z": run.position[b, :, 2].tolist(), "spin": along[b].tolist()})
    return out


def delay_sentence(data: dict) -> str:
    """Which delays the vehicle survives, and what a longer delay costs (height, time, saturation)."""
    fl = data["flights"]
    ok = [f for f in fl if f["recovered"]]
    lost = [f for f in fl if not f["recovered"]]
    props = ", ".join(str(k) for k in data["failed"])
    ms = {id(f): f"{1e3 * f['delay']:g}" for f in fl}
    s = (f"Propeller{'s' if len(data['failed']) > 1 else ''} {props} lost at t = {data['t_fail']:g} s, the switch "
         f"after {', '.join(ms[id(f)] for f in fl)} ms: {len(ok)} of {len(fl)} flights recover "
         f"(last second: spin within {100 * data['band']:g} % of {data['target_spin']:.4g} rad/s, within 0.1 m)")
    if ok:
        hi = max(ok, key=lambda f: f["delay"])
        s += (f"; the longest delay recovered is {1e3 * hi['delay']:g} ms ({-hi['min_z']:.2f} m of height lost, spin "
              f"back after {hi['t_recover']:.2f} s, {hi['time_at_f_max']:.2f} s with a thrust at f_max)")
    if lost:
        lo = min(lost, key=lambda f: f["delay"])
        T = data["duration"] - data["t_fail"]
        s += (f"; not recovered within {T:g} s of the loss from {1e3 * lo['delay']:g} ms on"
              if all(f["delay"] >= lo["delay"] for f in lost)
              else f"; not recovered within {T:g} s of the loss: {', '.join(ms[id(f)] for f in lost)} ms")
        s += (f" ({1e3 * lo['delay']:g} ms: " + ("diverged" if lo["diverged"] else
              f"lowest z {lo['min_z']:.3g} m, {lo['final_position_error']:.3g} m from the reference at the end") + ")")
    drops = [-f["min_z"] for f in ok]
    if len(ok) >= 2:
        s += (f". Height lost grows from {min(drops):.2f} m to {max(drops):.2f} m over the recovered delays")
    return s + "."
