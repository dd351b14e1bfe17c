"""Metrics of a closed-loop simulation record (:class:`spinlin.sim.simulation.SimResult`)."""

from __future__ import annotations

import numpy as np

from ..model.noise import ActuatorLimits
from ..model.vehicle import Vehicle

__all__ = ["at_limit_fraction"]


def at_limit_fraction(vehicle: Vehicle, result, controller, member: int = 0) -> float:
    """Fraction of the recorded control instants whose applied command sits on a limit.

    Unlike ``SimResult.saturation_frequency`` (limits the actuator model had to apply) this also
    counts limits the controller applied itself (the MNV controller clamps alpha and the rotor speed).

    Parameters
    ----------
    vehicle : Vehicle
        The (nominal) vehicle: thrust limits ``f_min, f_max`` [N] (fixed-axis), or ``alpha_max``
        [rad] and the rotor-speed band about ``hover_rotor_speed`` [rad/s] (swashplateless).
    result : SimResult
        Record with times ``t`` [s] and applied commands ``applied`` (N, T, nc).
    controller : Controller
        Its ``period`` [s] must divide the record spacing into whole control periods.
    member : int
        Batch member.

    Returns
    -------
    float
        Fraction in [0, 1] [-]; NaN when the records are not at control instants (or fewer than 2).
    """
    if len(result.t) < 2:
        return float("nan")
    ratio = (result.t[1] - result.t[0]) / controller.period
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        return float("nan")
    app = result.applied[member, :-1]
    app = app[np.all(np.isfinite(app), axis=-1)]
    if app.size == 0:
        return float("nan")
    lim = ActuatorLimits.of([vehicle], vehicle.k_f)  # the simulator's own limits (thrust or rotor-speed band)
    lo, hi = float(lim.lower[0]), float(lim.upper[0])
    if vehicle.kind == "fixed-axis":
        f = app[:, 0]
        hit = (f <= lo * (1 + 1e-9)) | (f >= hi * (1 - 1e-9))
    else:
        hit = (app[:, 0] >= vehicle.alpha_max - 1e-9) | (app[:, 2] <= lo * (1 + 1e-9)) | (app[:, 2] >= hi * (1 - 1e-9))
    return float(np.mean(hit))
