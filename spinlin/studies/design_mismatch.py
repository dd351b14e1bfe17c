"""Robustness diagnostic of the design study: the nominal loop closed around a mismatched plant.

Why the Fig. 7 failure counts of :mod:`spinlin.studies.design_maps` are high with 10 % parameter
errors: :func:`mismatch_spectral_radius` closes the nominal discrete LQR + Kalman loop (46)-(50)
around the linearised plant of a vehicle with one parameter off (:func:`perturb_design_one`); a spectral
radius above 1 means the Monte Carlo vehicle diverges (linearly).  The sweep over parameters and
sizes is :func:`spinlin.studies.design_maps.mismatch_table`.
"""

from __future__ import annotations

import numpy as np

from ..analysis.saturation import NoiseModel
from ..model.design import DesignPoint, design_vehicle
from .design_defaults import DT
from .perturb import COMPONENT_PARAMS, perturb_component

__all__ = ["mismatch_spectral_radius", "perturb_design_one", "perturb_one"]


def mismatch_spectral_radius(nominal, perturbed, noise: NoiseModel = NoiseModel(), dt: float = DT,
                             hover=None, loop: str = "lqg", process_noise=None) -> float:
    """Spectral radius of the nominal discrete LQR + Kalman loop (46)-(50) closed around a perturbed plant.

    The plant is the ZOH model of ``perturbed`` linearised about its own hover; the controller is the
    nominal design (gain ``K`` and filter (49) with the nominal ``A_d``, ``B_d``, ``K_f``).  The
    state coordinates of the two models are identified (their C-frames differ by the small tilt
    of the hover axis, neglected).  ``> 1``: the Monte Carlo vehicle diverges (linearly).

    Loop ``'lqg'``: ``x+ = A' x - B' K xh``, ``xh+ = (I - K_f C)(A xh - B K xh) + K_f C x+``;
    ``'state'``: the same gain on the true state, ``x+ = (A' - B' K) x`` (no filter), for comparison;
    ``'lqg_process_noise'``: as ``'lqg'`` with the filter designed with ``Q_w`` = ``process_noise``
    (per-step sigma(s) in state units or the covariance, :func:`spinlin.analysis.estimation.kalman_gain`;
    default :data:`~spinlin.studies.design_defaults.DEFAULT_PROCESS_NOISE`), the loop (c) of the Fig. 7 study.
    """
    if loop not in ("lqg", "state", "lqg_process_noise"):
        raise ValueError(f"loop = {loop!r} must be 'lqg', 'state' or 'lqg_process_noise'")
    from ..analysis.estimation import kalman_gain, measured_states
    from ..analysis.hover import solve_hover
    from ..analysis.linearize import discretize
    from ..analysis.lqr import design_model
    from ..sim.controllers.factory import position_lqr_design

    h = solve_hover(nominal, check_limits=False) if hover is None else hover
    design = position_lqr_design(nominal, h, dt=dt)  # the Monte Carlo's controller (montecarlo_chunk)
    md, K = design.model, design.K
    meas = measured_states(md)
    qw = None
    if loop == "lqg_process_noise":
        from .design_defaults import DEFAULT_PROCESS_NOISE

        qw = DEFAULT_PROCESS_NOISE if process_noise is None else process_noise
    K_f, C, _ = kalman_gain(md, np.array(list(noise.meas_sigma(meas).values())), noise.sigma_actuator, meas,
                            process_cov=qw)
    mp = discretize(design_model(perturbed, solve_hover(perturbed, guess=h.omega_B, check_limits=False)), dt)
    A, B, Ap, Bp = md.A, md.B, mp.A, mp.B
    if loop == "state":
        return float(np.max(np.abs(np.linalg.eigvals(Ap - Bp @ K))))
    n = A.shape[0]
    pred = (np.eye(n) - K_f @ C) @ (A - B @ K)
    M = np.block([[Ap, -Bp @ K], [K_f @ C @ Ap, pred - K_f @ C @ Bp @ K]])
    return float(np.max(np.abs(np.linalg.eigvals(M))))


#: Parameters of the design study's mismatch table: the components of the design family
#: (:data:`spinlin.studies.perturb.COMPONENT_PARAMS`, vehicle rebuilt) and three single-field changes
#: that a rigid body can have: ``I_xy`` (keeps the planar body planar), ``mass`` (a point mass at the
#: CoM) and ``K_d``.  ``I_xx``, ``I_yy``, ``I_zz`` alone are not among them: on a planar body a decrease
#: of ``I_xx`` or ``I_yy`` or an increase of ``I_zz`` violates the triangle inequality (issue #11).
_MISMATCH_PARAMS = tuple(COMPONENT_PARAMS) + ("I_xy", "mass", "K_d")


def perturb_one(vehicle, param: str, rel: float):
    """``vehicle`` with one parameter scaled by ``1 + rel`` (``I_xx``, ``I_yy``, ``I_zz``, ``I_xy``, ``mass``,
    ``K_d`` = all three drag coefficients).

    Raises
    ------
    VehicleValidationError
        If the result is not a rigid body (e.g. ``I_zz`` increased on a planar body: triangle inequality).
    """
    if param == "mass":
        return vehicle.replace(mass=vehicle.mass * (1 + rel))
    if param == "K_d":
        return vehicle.replace(K_d=np.asarray(vehicle.K_d) * (1 + rel))
    idx = {"I_xx": (0, 0), "I_yy": (1, 1), "I_zz": (2, 2), "I_xy": (0, 1)}.get(param)
    if idx is None:
        raise ValueError(f"param = {param!r} must be one of I_xx, I_yy, I_zz, I_xy, mass, K_d")
    I = np.array(vehicle.inertia, dtype=float)
    I[idx] *= 1 + rel
    I[idx[::-1]] = I[idx]
    return vehicle.replace(inertia=I)



def perturb_design_one(x_e: float, y_e: float, param: str, rel: float):
    """The design vehicle at ``(x_e, y_e)`` [m] with one parameter scaled by ``1 + rel``.

    A component parameter (:data:`spinlin.studies.perturb.COMPONENT_PARAMS`) rebuilds the vehicle from
    the changed component (:func:`spinlin.studies.perturb.perturb_component`); any other goes to
    :func:`perturb_one` on the nominal vehicle.
    """
    if param in COMPONENT_PARAMS:
        return perturb_component(DesignPoint(float(x_e), float(y_e)), param, rel)
    if param not in ("I_xx", "I_yy", "I_zz", "I_xy", "mass", "K_d"):
        raise ValueError(f"param = {param!r} must be one of {', '.join(_MISMATCH_PARAMS)}, I_xx, I_yy, I_zz")
    return perturb_one(design_vehicle(float(x_e), float(y_e)), param, rel)
