"""Discrete LQR + Kalman with integral action on the height (Zhang2019 Fig. 8 caption).

Zhang2019 fly the LQR of Sec. 4 discretised at 1 kHz with the steady-state Kalman filter of
(46)-(50) and observe a steady offset between the height and its reference, "due to the
discrepancy between the expected hover solution and the true hover solution", which "may be
readily compensated by adding an integral term to the position control" (caption of Fig. 8).
This module adds that term: the motor-augmented reduced model (43)/(58) is augmented by the
integral of the height error,

    xi' = z^E - z_ref  ~  delta s_z + s_bar_y delta phi - s_bar_x delta theta

(linearised from ``z^E = e_z^E . s^C`` with ``e_z^E`` in C ``= (-sin th, sin phi cos th,
cos phi cos th)``, SPEC §1, and the hover position ``s_bar^C`` of (27)), discretised by ZOH
(46) and an LQR designed on the 13-state model with python-control's ``dlqr``
(:func:`integral_lqr_design`).  :class:`IntegralLQRKalman` runs the same steady-state Kalman
filter (49) on the 12 states of (58) and integrates the *measured* height error.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ...analysis.estimation import kalman_gain, measured_states, process_covariance
from ...analysis.hover import HoverSolution, solve_hover
from ...analysis.linearize import LinearModel, discretize
from ...analysis.lqr import LQRDesign, design_lqr, design_model, zhang_costs
from ...errors import InputError
from ...model.noise import NoiseModel, check_real
from ...model.rotations import quat_to_rotmat
from ...model.state import POSITION, QUATERNION
from ...model.vehicle import Vehicle
from .base import Controller
from .lqr_control import measured_deviation

__all__ = ["INTEGRAL_STATE", "DEVIATION_STATES", "DEFAULT_INTEGRAL_WEIGHT", "height_integral_model",
           "integral_lqr_design", "IntegralLQRKalman", "integral_lqr_kalman"]

#: Name of the integral state ``xi = int (z^E - z_ref) dt`` [m s].
INTEGRAL_STATE = "int_z"
#: Order of :func:`~spinlin.sim.controllers.lqr_control.measured_deviation` (Zhang2019 (58)).
DEVIATION_STATES = ("s_x", "s_y", "s_z", "v_x", "v_y", "v_z", "phi", "theta", "p", "q", "r", "f_P")
#: Default LQR weight on ``xi`` [1/(m^2 s^2)] (positions 1/m^2, Zhang2019 Sec. 4); chosen here so that the
#: height error of the monospinner decays within a few seconds without a large overshoot.
DEFAULT_INTEGRAL_WEIGHT = 1.0


def height_integral_model(model: LinearModel) -> LinearModel:
    """Continuous model ``model`` augmented by ``xi' = delta z^E`` (module docstring).

    Parameters
    ----------
    model : LinearModel
        Continuous reduced model with the states ``s_z``, ``phi``, ``theta`` (e.g. the motor-augmented
        model (43) of :func:`~spinlin.analysis.lqr.design_model`).

    Returns
    -------
    LinearModel
        ``A = [[A, 0], [c, 0]]``, ``B = [[B], [0]]`` with ``c`` the row of ``delta z^E``:
        ``1`` at ``s_z``, ``s_bar_y^C`` at ``phi``, ``-s_bar_x^C`` at ``theta`` [m/rad]; states
        ``model.states + ("int_z",)`` (unit m s).

    Raises
    ------
    InputError
        A discrete model, or one without ``s_z``, ``phi`` and ``theta``.
    """
    if not isinstance(model, LinearModel) or model.dt is not None:
        raise InputError("model", model if not isinstance(model, LinearModel) else f"dt = {model.dt}",
                         "must be a continuous LinearModel (augment before discretising)")
    missing = [s for s in ("s_z", "phi", "theta") if s not in model.states]
    if missing or INTEGRAL_STATE in model.states:
        raise InputError("model.states", model.states, f"must contain s_z, phi, theta and not {INTEGRAL_STATE}")
    n, m = model.A.shape[0], model.B.shape[1]
    c = np.zeros(n)
    s_bar = np.asarray(model.hover.s_C, dtype=float)
    c[model.index("s_z")] = 1.0
    c[model.index("phi")] = s_bar[1]
    c[model.index("theta")] = -s_bar[0]
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = model.A
    A[n, :n] = c
    B = np.vstack([model.B, np.zeros((1, m))])
    return replace(model, A=A, B=B, states=model.states + (INTEGRAL_STATE,),
                   state_units=model.state_units + ("m s",),
                   notes=model.notes + ("integral of the height error appended (Zhang2019 Fig. 8 caption)",))


def integral_lqr_design(vehicle: Vehicle, hover: HoverSolution | None = None, *, dt: float = 1e-3,
                        integral_weight: float = DEFAULT_INTEGRAL_WEIGHT, position: float = 1.0,
                        roll_pitch: float = 10.0, input_weight: float = 1.0) -> LQRDesign:
    """Discrete LQR on the height-integral model (Zhang2019 Sec. 4 weights plus one on ``xi``).

    Parameters
    ----------
    vehicle : Vehicle
        Nominal fixed-axis vehicle with motor lag (``tau_mot > 0``).
    hover : HoverSolution, optional
        Default :func:`~spinlin.analysis.hover.solve_hover` of ``vehicle``.
    dt : float
        Sample time [s] of the ZOH discretisation (46) (default 1 ms, 1 kHz).
    integral_weight : float
        Weight on ``xi`` [1/(m^2 s^2)] (> 0).
    position, roll_pitch, input_weight : float
        Zhang2019 Sec. 4 weights [1/m^2], [1/rad^2], [1/N^2] (:func:`~spinlin.analysis.lqr.zhang_costs`).

    Returns
    -------
    LQRDesign
        On the 13-state discrete model; ``K[:, :12]`` multiplies the deviation (58) and
        ``K[:, 12]`` [N/(m s)] the integral.

    Raises
    ------
    InputError
        ``integral_weight`` not finite and > 0, a vehicle that is not fixed-axis with motor lag.
    """
    check_real("integral_lqr_design", "integral_weight", integral_weight, low=0.0, strict=True, unit="1/(m^2 s^2)")
    if vehicle.kind != "fixed-axis" or not vehicle.tau_mot > 0:
        raise InputError("vehicle", vehicle.name, "needs a fixed-axis vehicle with motor lag (tau_mot > 0), "
                         "the model (43)/(58)", what="integral_lqr_design")
    hover = solve_hover(vehicle) if hover is None else hover
    model = discretize(height_integral_model(design_model(vehicle, hover)), dt)
    Q, R = zhang_costs(model, position=position, roll_pitch=roll_pitch, input_weight=input_weight)
    Q[model.index(INTEGRAL_STATE), model.index(INTEGRAL_STATE)] = integral_weight
    return design_lqr(model, Q, R)


class IntegralLQRKalman(Controller):
    """Discrete LQR + steady-state Kalman filter (Zhang2019 (46)-(50)) with integral action on the height.

    Each control period ``k``: the deviation (58) from the nominal hover at the reference ``r(t_k)``
    is measured (all states but the velocities, (47)-(48)); the filter (49)
    ``x^[k] = (I - K_f C)(A_d x^[k-1] + B_d u[k-1]) + K_f z[k]`` runs on the states of (58); the
    command is ``u[k] = -K_x x^[k] - K_i xi[k]``, ``f_com = f_bar + u`` (45); then
    ``xi[k+1] = xi[k] + T (z^E[k] - r_z(t_k))`` from the measured height (forward Euler; the design
    model integrates the same error over the ZOH interval, a difference of order ``T^2``).  When the
    reference moves by ``dr`` the prediction is re-expressed about the new reference (its position
    entries shifted by ``-R^CE dr``, ``R^CE`` from the measured attitude) before the update, so that
    a step does not reach the filter as a jump of the vehicle (feeding the shifted measurement
    alone, :class:`~spinlin.sim.controllers.wrappers.ReferenceController`, makes the filter read
    the step as a motion), and the filter always works about the point it regulates to (a fixed
    origin far from the vehicle makes the estimate depend on the spin rate of the model, which a
    mismatched plant does not share).

    A design without the ``int_z`` state (e.g. :func:`~spinlin.sim.controllers.factory.position_lqr_design`
    with ``dt``) gives ``K_i = 0``: with the defaults (no reference, no process noise, estimate
    started at 0) this is the controller of (46)-(50), :class:`~spinlin.sim.controllers.DiscreteLQRKalman`.

    Parameters
    ----------
    design : LQRDesign
        Discrete design: from :func:`integral_lqr_design` (last state ``int_z``) or on the model (58).
    meas_sigma : dict
        Measurement noise standard deviations by state name (units of the state), as
        :class:`~spinlin.sim.controllers.DiscreteLQRKalman`.
    act_sigma : float
        Actuator noise standard deviation [N] (50): the filter's process noise through ``B_d``.
    reference : array_like (3,) or callable t -> ndarray (3,), optional
        Reference position ``r(t)`` in E [m] (e.g. :func:`~spinlin.sim.controllers.wrappers.step_reference`);
        default 0.
    integral_band : float
        Integrate only while ``|z^E - r_z| <=`` this [m] (conditional integration, an
        anti-windup; default ``inf``: always).
    process_cov : array_like, optional
        Extra white process noise of the filter on every state of (58), per sample step
        (:func:`~spinlin.analysis.estimation.kalman_gain`; sigmas in state units or an (n, n)
        covariance); None (default): only the actuator noise, as (49)-(51).
    start_from_measurement : bool
        Start the estimate at the first measured deviation (velocities at their hover values), as an
        estimator that ran before the controller was switched on; default False: ``x^ = 0``
        (the vehicle assumed at hover), as :class:`~spinlin.sim.controllers.DiscreteLQRKalman`.

    Attributes
    ----------
    K_x : ndarray (1, 12)
    K_i : float
        Gain on ``xi`` [N/(m s)] (0 without ``int_z``).
    K_f, C, P : ndarray
        Kalman gain, measurement matrix and a-priori covariance of (49) on the model (58).
    """

    def __init__(self, design: LQRDesign, meas_sigma: dict, act_sigma: float, reference=None,
                 integral_band: float = math.inf, process_cov=None, start_from_measurement: bool = False):
        model = design.model
        if model.dt is None or model.vehicle.kind != "fixed-axis":
            raise InputError("design", f"dt = {model.dt}, kind = {model.vehicle.kind}",
                             "must be a discrete design of a fixed-axis vehicle", what="IntegralLQRKalman")
        has_int = INTEGRAL_STATE in model.states
        if has_int and model.states[-1] != INTEGRAL_STATE:
            raise InputError("design", "states " + str(model.states), f"{INTEGRAL_STATE} must be the last state",
                             what="IntegralLQRKalman")
        base_states = model.states[:-1] if has_int else model.states
        if not set(base_states) <= set(DEVIATION_STATES):
            raise InputError("design", "states " + str(model.states), f"must be states of {DEVIATION_STATES}"
                             f" (plus {INTEGRAL_STATE} last)", what="IntegralLQRKalman")
        check_real("IntegralLQRKalman", "integral_band", integral_band, low=0.0, strict=True, allow_inf=True, unit="m")
        n = len(base_states)
        base = replace(model, A=model.A[:n, :n], B=model.B[:n], states=base_states, state_units=model.state_units[:n])
        self.design = design
        self.hover = model.hover
        self.period = float(model.dt)
        self.kind = "fixed-axis"
        self.reference = np.zeros(3) if reference is None else reference
        self.integral_band = float(integral_band)
        self.start_from_measurement = bool(start_from_measurement)
        self.meas_states = measured_states(base)
        missing = [s for s in self.meas_states if s not in meas_sigma]
        if missing:
            raise InputError("meas_sigma", sorted(meas_sigma), f"lacks {missing}", what="IntegralLQRKalman")
        sig = np.array([meas_sigma[s] for s in self.meas_states], dtype=float)
        self.K_f, self.C, self.P = kalman_gain(base, sig, float(act_sigma), self.meas_states,
                                               process_cov=process_covariance(process_cov, base))
        self.A, self.B = base.A, base.B
        self.K_x = design.K[:, :n]
        self.K_i = float(design.K[0, n]) if has_int else 0.0
        self._idx = [DEVIATION_STATES.index(s) for s in base_states]
        self._meas_idx = [base_states.index(s) for s in self.meas_states]
        self._pos_idx = [base_states.index(s) for s in ("s_x", "s_y", "s_z") if s in base_states]
        self._pos_axes = [i for i, s in enumerate(("s_x", "s_y", "s_z")) if s in base_states]

    def initial_state(self, n: int):
        """Zero estimate (or none yet, with ``start_from_measurement``), last input, integral and reference."""
        xhat = None if self.start_from_measurement else np.zeros((n, self.A.shape[0]))
        return {"xhat": xhat, "u": np.zeros((n, 1)), "xi": np.zeros(n), "ref": None}

    def _reference(self, t: float) -> np.ndarray:
        r = self.reference(t) if callable(self.reference) else self.reference
        return np.asarray(r, dtype=float).reshape(3)

    def command(self, t: float, y: np.ndarray, state):
        """``f_com`` (n, 1) [N] from the measured states ``y`` (n, 14)."""
        r = self._reference(t)
        dev = measured_deviation(self.hover, y, r)[:, self._idx]
        z = dev[:, self._meas_idx]
        if state["xhat"] is None:  # estimator started on the first measurement (velocities at hover)
            xhat = z @ self.C
        else:
            pred = state["xhat"] @ self.A.T + state["u"] @ self.B.T
            r_prev = r if state["ref"] is None else state["ref"]
            dr = r - r_prev
            if np.any(dr != 0.0) and self._pos_idx:  # re-express the prediction about the new reference
                R_CE = np.einsum("ij,nkj->nik", self.hover.R_CB, quat_to_rotmat(y[:, QUATERNION]))  # R^CB (R^EB)^T
                pred = pred.copy()
                pred[:, self._pos_idx] -= (R_CE @ dr)[:, self._pos_axes]
            xhat = pred + (z - pred @ self.C.T) @ self.K_f.T  # (49)
        xi = state["xi"]
        u = -xhat @ self.K_x.T - self.K_i * xi[:, None]
        e = y[:, POSITION.start + 2] - r[2]
        xi_next = xi + np.where(np.abs(e) <= self.integral_band, self.period * e, 0.0)
        return self.hover.thrust + u, {"xhat": xhat, "u": u, "xi": xi_next, "ref": r}


def integral_lqr_kalman(vehicle: Vehicle, hover: HoverSolution | None = None, *, noise: NoiseModel = NoiseModel(),
                        dt: float = 1e-3, integral_weight: float = DEFAULT_INTEGRAL_WEIGHT,
                        integral_band: float = math.inf, reference=None, process_cov=None,
                        start_from_measurement: bool = False) -> IntegralLQRKalman:
    """:class:`IntegralLQRKalman` of :func:`integral_lqr_design` with the filter noise of ``noise`` (SPEC §5).

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle (the model the controller believes).
    hover : HoverSolution, optional
    noise : NoiseModel
        Measurement sigmas and actuator sigma [N] of the filter (Zhang2019 (47)-(50)).
    dt : float
        Control period [s].
    integral_weight : float
        [1/(m^2 s^2)]; 0 gives the controller of (46)-(50) without integral action (the design of
        :func:`~spinlin.sim.controllers.factory.position_lqr_design`).
    integral_band : float
        [m], see :class:`IntegralLQRKalman`.
    reference, process_cov, start_from_measurement :
        See :class:`IntegralLQRKalman`.

    Returns
    -------
    IntegralLQRKalman
    """
    from .factory import position_lqr_design  # the plain design, exactly as every other caller flies it

    hover = solve_hover(vehicle) if hover is None else hover
    if integral_weight == 0:
        design = position_lqr_design(vehicle, hover, dt=dt)
    else:
        design = integral_lqr_design(vehicle, hover, dt=dt, integral_weight=integral_weight)
    return IntegralLQRKalman(design, noise.meas_sigma(), noise.sigma_actuator, reference=reference,
                             integral_band=integral_band, process_cov=process_cov,
                             start_from_measurement=start_from_measurement)
