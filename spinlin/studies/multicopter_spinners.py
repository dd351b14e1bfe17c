"""Spinners in closed loop: Mueller2016 Sec. 7's quadspinner, trispinner and bispinner through hover -> (27) -> PBH
-> LQR -> nonlinear simulation (issue #13, SPEC-multicopter §4, §7).

Each spinner starts at its min-power hover (:func:`~spinlin.sim.multicopter_sim.hover_state`; for the spinners it
is the symmetric one, ``omega_bar`` along ``z_B``) with the primary axis tilted by each angle of ``tilts`` about
the inertial ``x_E`` axis (horizontal) and the position offset by ``offset`` along ``x_E``, and flies the paper's
cascade (:class:`~spinlin.sim.multicopter_sim.MulticopterSim`, one
:class:`~spinlin.sim.multicopter_sim.HoverController`, no failure).  Recovered: in the last second the rate about
``n`` stays within ``band`` of ``|omega_bar|`` and the position within ``pos_tol`` of the reference.

The bispinner's (27) has a real eigenvalue ``> 0`` (open-loop unstable).  Its open-loop flight (constant hover
commands) starts from a small tilt *and* a small roll-rate kick: gravity exerts no moment about the CoM, so a tilt
alone leaves the rotational state on the hover and only rounding error would excite the unstable mode.  The growth
rate of ``|omega - omega_bar|`` is fitted on the window where it is between ``1e-3`` and ``1e-1`` rad/s (linear
regime) and set beside the eigenvalue.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..analysis.multicopter_attitude import attitude_model
from ..analysis.multicopter_hover import solve_multicopter_hover
from ..errors import InputError
from ..model.catalogue import get_vehicle
from ..model.rotations import quat_from_axis_angle, quat_mul, quat_to_rotmat
from ..sim.multicopter_sim import Flight, MulticopterSim, hover_controller, hover_state, rate_components

__all__ = ["SPINNERS", "tilted_state", "primary_axis_tilt", "spinner_flights", "open_loop_growth"]

#: The Sec. 7 vehicles of the catalogue.
SPINNERS = ("quadspinner", "trispinner", "bispinner")
#: Window of ``|omega - omega_bar|`` [rad/s] on which the open-loop growth rate is fitted.
GROWTH_WINDOW = (1e-3, 1e-1)
_LIMIT_TOL = 0.01  # N: a thrust within this of f_min or f_max counts as at the limit


def tilted_state(x0: np.ndarray, tilt_deg: float, offset: float = 0.0, rate_kick: float = 0.0) -> np.ndarray:
    """``x0`` with the attitude rotated by ``tilt_deg`` [deg] about ``x_E``, ``offset`` [m] added to ``d_x`` and
    ``rate_kick`` [rad/s] added to the body rate ``p``.

    Returns
    -------
    ndarray, shape like ``x0``
    """
    if not all(math.isfinite(float(v)) for v in (tilt_deg, offset, rate_kick)):
        raise InputError("tilt_deg", (tilt_deg, offset, rate_kick), "tilt [deg], offset [m] and kick must be finite")
    x = np.array(x0, dtype=float)
    qa = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), np.radians(float(tilt_deg)))
    x[6:10] = quat_mul(qa, x[6:10])  # C^{EB} <- R_x(tilt) C^{EB}: a rotation about the inertial x axis
    x[0] += float(offset)
    x[10] += float(rate_kick)
    return x


def primary_axis_tilt(q: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Angle [deg] between the primary axis ``C^{EB} n`` and the vertical, for quaternions ``q`` (..., 4)."""
    nE = np.einsum("...ij,j->...i", quat_to_rotmat(q), np.asarray(n, dtype=float))
    return np.degrees(np.arccos(np.clip(nE[..., 2] / np.linalg.norm(nE, axis=-1), -1.0, 1.0)))


def _flight_record(run, b: int, mode, band: float, pos_tol: float) -> dict:
    h, mc = mode.hover, mode.vehicle
    target = float(np.linalg.norm(h.omega_B))
    along = rate_components(run, h.n)[0][b]
    err = np.linalg.norm(run.position[b], axis=-1)
    tilt = primary_axis_tilt(run.x[b, :, 6:10], h.n)
    ok = (np.abs(along - target) <= band * target) & (err <= pos_tol)
    last = run.t >= run.t[-1] - 1.0 - 1e-9
    recovered = bool(not run.diverged[b] and np.all(ok[last]))
    fmin = np.array([p.f_min for p in mc.propellers])
    fmax = np.array([p.f_max for p in mc.propellers])
    f = run.thrusts[b]
    at_lim = np.any((f >= fmax - _LIMIT_TOL) | (f <= fmin + _LIMIT_TOL), axis=-1)
    rec_dt = float(run.t[1] - run.t[0])
    return {"diverged": bool(run.diverged[b]), "recovered": recovered, "target_spin": target,
            "t_recover": (float(run.t[~ok].max()) if (~ok).any() else 0.0) if recovered else None,
            "peak_tilt_deg": float(np.nanmax(tilt)), "time_at_thrust_limit": float(at_lim.sum() * rec_dt),
            "final_spin": [float(np.nanmin(along[last])), float(np.nanmax(along[last]))],
            "final_error": float(np.nanmax(err[last])),
            "tilt_deg": tilt, "position_error": err}


def open_loop_growth(t: np.ndarray, dev: np.ndarray, window: Sequence[float] = GROWTH_WINDOW) -> dict:
    """Least-squares slope [1/s] of ``log dev`` on the first stretch of ``t`` where ``dev`` is inside ``window``.

    Returns
    -------
    dict
        ``rate`` [1/s] (None with fewer than 3 points), ``t_window`` [s] and ``points``.
    """
    lo, hi = window
    inside = (dev >= lo) & (dev <= hi)
    idx = np.flatnonzero(inside)
    if idx.size == 0:
        return {"rate": None, "t_window": None, "points": 0}
    stop = idx[0] + np.argmax(~inside[idx[0]:]) if not inside[idx[0]:].all() else dev.size
    sel = np.arange(idx[0], stop)
    if sel.size < 3:
        return {"rate": None, "t_window": None, "points": int(sel.size)}
    slope = float(np.polyfit(t[sel], np.log(dev[sel]), 1)[0])
    return {"rate": slope, "t_window": [float(t[sel[0]]), float(t[sel[-1]])], "points": int(sel.size)}


def spinner_flights(tilts: Sequence[float] = (10.0, 15.0, 20.0, 30.0), *, offset: float = 0.5, dt: float = 0.005,
                    T: float = 8.0, band: float = 0.02, pos_tol: float = 0.1, record: float = 0.02,
                    ol_tilt: float = 1.0, ol_kick: float = 1e-4, ol_T: float = 1.0, names: Sequence[str] = SPINNERS) -> dict:
    """The closed-loop spinner flights and the bispinner's open-loop flight (module docstring), JSON-ready.

    Parameters
    ----------
    tilts : sequence of float
        Initial tilts of the primary axis [deg].
    offset : float
        Initial horizontal position offset [m].
    dt, T, record : float
        RK4 step, duration and record interval [s] of the closed-loop flights.
    band, pos_tol : float
        Recovery criterion: relative spin band [-], position tolerance [m].
    ol_tilt, ol_kick, ol_T : float
        Open-loop flight: tilt [deg], roll-rate kick [rad/s], duration [s] (recorded every step).
    names : sequence of str
        Catalogue spinners.

    Returns
    -------
    dict
        Per vehicle: ``eigenvalues`` of (27) (``[re, im]`` [1/s]), ``max_real``, ``hover_spin`` [rad/s],
        ``flights`` (one per tilt); and ``open_loop`` for the bispinner.
    """
    if not tilts or T < 1.0 + record:
        raise InputError("T", T, "needs at least one tilt and a flight longer than 1 s plus one record")
    every = max(1, int(round(record / dt)))
    out = {"tilts": [float(a) for a in tilts], "offset": float(offset), "dt": float(dt), "duration": float(T),
           "band": float(band), "pos_tol": float(pos_tol), "vehicles": {}, "order": list(names)}
    for name in names:
        mc = get_vehicle(name)
        h = solve_multicopter_hover(mc)
        ev = np.linalg.eigvals(attitude_model(mc, h).A)
        ev = ev[np.lexsort((ev.imag, -ev.real))]
        mode = hover_controller(mc, h)
        x0 = hover_state(mc, h)
        flights = [Flight(plant=[(0.0, mc)], control=[(0.0, mode)], x0=tilted_state(x0, a, offset)) for a in tilts]
        run = MulticopterSim(flights, dt=dt).run(T, record_every=every)
        rec = {"eigenvalues": [[float(e.real), float(e.imag)] for e in ev], "max_real": float(np.max(ev.real)),
               "hover_spin": float(np.linalg.norm(h.omega_B)), "n": h.n.tolist(), "t": run.t,
               "flights": [{"tilt": float(a), **_flight_record(run, b, mode, band, pos_tol)}
                           for b, a in enumerate(tilts)]}
        if float(np.max(ev.real)) > 0:
            ol = Flight(plant=[(0.0, mc)], control=[(0.0, None)], x0=tilted_state(x0, ol_tilt, 0.0, ol_kick))
            orun = MulticopterSim([ol], dt=dt).run(ol_T, record_every=1)
            dev = np.linalg.norm(orun.rates[0] - h.omega_B, axis=-1)
            tilt = primary_axis_tilt(orun.x[0, :, 6:10], h.n)
            above = np.flatnonzero(tilt > 30.0)
            rec["open_loop"] = {"tilt": float(ol_tilt), "kick": float(ol_kick), "duration": float(ol_T),
                                "growth": open_loop_growth(orun.t, dev), "t": orun.t, "tilt_deg": tilt,
                                "rate_deviation": dev, "diverged": bool(orun.diverged[0]),
                                "t_tilt_30": float(orun.t[above[0]]) if above.size else None}
        out["vehicles"][name] = rec
    return out
