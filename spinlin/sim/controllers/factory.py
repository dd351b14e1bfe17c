"""One factory for the controllers spinlin flies, so that every caller flies the same ones.

``spinlin simulate`` (:func:`make_controller`), the LQR-vs-MNV benchmark
(:mod:`spinlin.studies.benchmark`, :mod:`spinlin.studies.scenarios`) and the design maps
(:mod:`spinlin.studies.design_maps`) build their controllers here:

* ``"lqr"``: continuous LQR on the reduced (motor-augmented when ``tau_mot > 0``) model with the
  Zhang2019 Sec. 4 weights (positions 1, roll/pitch 10, input 1), applied every ``period``
  (:func:`position_lqr_design`);
* ``"lqr-discrete"``: the same weights on the ZOH model at ``period`` (Zhang2019 (46)) with the
  steady-state Kalman filter (47)-(50) of a :class:`~spinlin.analysis.saturation.NoiseModel`
  (:func:`discrete_lqr_kalman`);
* ``"lqr-attitude"``: LQR on the attitude sub-model ``(phi, theta, p, q, r[, f_P])`` (roll/pitch 10,
  input 1), no position feedback (:func:`attitude_lqr_design`);
* ``"mnv"``: the MNV law of Bernardes2023 Sec. 6 with the Table 2 gains :data:`MNV_GAINS`, or the
  public reference code (SPEC §7 item 4) (:func:`mnv_controller`).

The Fig. 7 Monte Carlo flies one of the loops :data:`MONTE_CARLO_LOOPS` around the discrete LQR
gain of :func:`position_lqr_design` (:func:`grouped_loop`): ``"measured"`` (no filter),
``"kalman"`` (the steady-state filter (47)-(50), :func:`grouped_lqr_kalman`), ``"process_noise"``
(that filter designed with a process noise ``Q_w`` on every state) and ``"multirate"`` (pose at
1/``pose_every`` of the control rate, periodic gains; :mod:`spinlin.sim.controllers.estimators`).

Callers that differ keep their behaviour through the arguments (weights, ``dt``, noise).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ...analysis.estimation import kalman_gain, measured_states, periodic_kalman_gains, process_covariance
from ...analysis.hover import HoverSolution, solve_hover
from ...analysis.linearize import discretize
from ...analysis.lqr import LQRDesign, design_lqr, design_model, zhang_costs
from ...analysis.saturation import NoiseModel
from ...model.vehicle import Vehicle
from ...errors import InputError
from .estimators import POSE_EVERY, GroupedDiscreteLQRMeasured, GroupedMultirateLQRKalman, multirate_pattern
from .lqr_control import DiscreteLQRKalman, GroupedDiscreteLQRKalman, LQRController, attitude_only_model
from .mnv import MNVController

__all__ = ["CONTROLLERS", "CONTROL_PERIOD", "ATTITUDE_STATES", "MNV_GAINS", "MONTE_CARLO_LOOPS", "POSE_EVERY",
           "position_lqr_design", "attitude_lqr_design", "discrete_lqr_kalman", "grouped_lqr_kalman", "check_loop",
           "loop_filter", "grouped_loop", "mnv_controller", "make_controller"]

#: Controller names of :func:`make_controller` (and ``spinlin simulate --controller``).
CONTROLLERS = ("lqr", "lqr-discrete", "lqr-attitude", "mnv")
#: Loops of the Fig. 7 Monte Carlo (:func:`grouped_loop`); ``"kalman"`` is Zhang2019 (46)-(50).
MONTE_CARLO_LOOPS = ("measured", "kalman", "process_noise", "multirate")
#: Control period [s]: 1 kHz (Zhang2019 (46), Bernardes2023).
CONTROL_PERIOD = 1e-3
#: States of the attitude-only LQR (plus ``f_P`` when the design model has the motor state).
ATTITUDE_STATES = ("phi", "theta", "p", "q", "r")
#: MNV gains of Bernardes2023 Table 2 / BernardesThesis Table 9.2 (``P`` [1/s], ``K_p`` [N s]):
#: the defaults of :class:`~spinlin.sim.controllers.MNVController`.
MNV_GAINS = {"P": MNVController.P, "K_p": MNVController.K_p}


def position_lqr_design(vehicle: Vehicle, hover: HoverSolution | None = None, *, dt: float | None = None,
                        position: float = 1.0, roll_pitch: float = 10.0, input_weight: float = 1.0) -> LQRDesign:
    """LQR on the reduced (motor-augmented) design model with Zhang2019 Sec. 4 weights.

    Parameters
    ----------
    vehicle : Vehicle
    hover : HoverSolution, optional
        Default: :func:`~spinlin.analysis.hover.solve_hover` of ``vehicle``.
    dt : float, optional
        Sample time [s] of a discrete design (ZOH, Zhang2019 (46)); continuous when None.
    position, roll_pitch, input_weight : float
        Weights on ``s_x, s_y, s_z`` [1/m^2], on ``phi, theta`` [1/rad^2] and on the inputs [1/N^2]
        (:func:`~spinlin.analysis.lqr.zhang_costs`).

    Returns
    -------
    LQRDesign

    Raises
    ------
    NoHoverSolution, NotStabilizableError
        From the pipeline.
    """
    model = design_model(vehicle, solve_hover(vehicle) if hover is None else hover)
    if dt is not None:
        model = discretize(model, dt)
    Q, R = zhang_costs(model, position=position, roll_pitch=roll_pitch, input_weight=input_weight)
    return design_lqr(model, Q, R)


def attitude_lqr_design(vehicle: Vehicle, hover: HoverSolution | None = None, *, roll_pitch: float = 10.0,
                        input_weight: float = 1.0) -> LQRDesign:
    """Continuous LQR on the attitude sub-model :data:`ATTITUDE_STATES` (no position feedback).

    The motor state ``f_P`` is kept when the design model has it (fixed-axis vehicles with motor lag).

    Parameters
    ----------
    vehicle : Vehicle
    hover : HoverSolution, optional
    roll_pitch, input_weight : float
        Weights on ``phi, theta`` [1/rad^2] (others 0) and on the inputs [1/N^2] (Zhang2019 Sec. 4).

    Returns
    -------
    LQRDesign
    """
    model = design_model(vehicle, solve_hover(vehicle) if hover is None else hover)
    states = ATTITUDE_STATES + (("f_P",) if model.motor else ())
    sub = attitude_only_model(model, states)
    Q = np.diag([roll_pitch if s in ("phi", "theta") else 0.0 for s in states])
    return design_lqr(sub, Q, input_weight * np.eye(model.B.shape[1]))


def discrete_lqr_kalman(design: LQRDesign, noise: NoiseModel = NoiseModel()) -> DiscreteLQRKalman:
    """Discrete LQR + steady-state Kalman filter (Zhang2019 (46)-(50)) of a discrete design.

    Parameters
    ----------
    design : LQRDesign
        Discrete design (``design.model.dt`` [s] is the control period).
    noise : NoiseModel
        Measurement sigmas of the filter (:meth:`~spinlin.analysis.saturation.NoiseModel.meas_sigma`) and
        its process noise ``sigma_actuator`` [N].

    Returns
    -------
    DiscreteLQRKalman
    """
    return DiscreteLQRKalman(design, meas_sigma=noise.meas_sigma(measured_states(design.model)),
                             act_sigma=noise.sigma_actuator)


def grouped_lqr_kalman(designs: Sequence[LQRDesign], per: int,
                       noise: NoiseModel = NoiseModel()) -> GroupedDiscreteLQRKalman:
    """:func:`discrete_lqr_kalman` of several designs flown at once, ``per`` vehicles each.

    Parameters
    ----------
    designs : sequence of LQRDesign
        Discrete designs with the same states and sample time [s].
    per : int
        Vehicles per design.
    noise : NoiseModel

    Returns
    -------
    GroupedDiscreteLQRKalman
    """
    designs = list(designs)
    meas = measured_states(designs[0].model) if designs else ()
    return GroupedDiscreteLQRKalman(designs, per, noise.meas_sigma(meas), noise.sigma_actuator)


def check_loop(loop: str, process_noise=None, pose_every: int = POSE_EVERY) -> None:
    """Raise :class:`~spinlin.errors.InputError` unless ``loop`` and its options go together.

    Parameters
    ----------
    loop : str
        One of :data:`MONTE_CARLO_LOOPS`.
    process_noise : optional
        ``Q_w`` (per-step sigmas in state units, or covariance): required by ``"process_noise"``,
        optional for ``"multirate"``, refused (not None) by ``"measured"`` and ``"kalman"``.  Its
        values are checked against a model by :func:`~spinlin.analysis.estimation.process_covariance`.
    pose_every : int
        Control steps per pose measurement of ``"multirate"`` (integer >= 1).

    Raises
    ------
    InputError
        Naming ``loop``, ``process_noise`` or ``pose_every``.
    """
    if not isinstance(loop, str) or loop not in MONTE_CARLO_LOOPS:
        raise InputError("loop", loop, f"must be one of {', '.join(map(repr, MONTE_CARLO_LOOPS))}")
    if loop == "process_noise" and process_noise is None:
        raise InputError("process_noise", None, "loop 'process_noise' needs a process noise Q_w")
    if loop in ("measured", "kalman") and process_noise is not None:
        raise InputError("process_noise", process_noise, f"loop {loop!r} has no process noise Q_w (must be None; "
                                                         "used by the loops 'process_noise' and 'multirate')")
    if isinstance(pose_every, (bool, np.bool_)) or not isinstance(pose_every, (int, np.integer)) or pose_every < 1:
        raise InputError("pose_every", pose_every, "must be an integer >= 1 (control steps per pose measurement)")


def loop_filter(loop: str, design: LQRDesign, noise: NoiseModel = NoiseModel(), *, process_noise=None,
                pose_every: int = POSE_EVERY):
    """The filter of ``loop`` for one discrete design (computed once, passed to :func:`grouped_loop`).

    Parameters
    ----------
    loop : str
        One of :data:`MONTE_CARLO_LOOPS` (options checked by :func:`check_loop`).
    design : LQRDesign
        Discrete design.
    noise : NoiseModel
        Measurement sigmas and actuator noise [N] of the filter.
    process_noise, pose_every
        As :func:`check_loop`.

    Returns
    -------
    None, tuple or PeriodicKalman
        None for ``"measured"``; ``(K_f, C, P)`` of :func:`~spinlin.analysis.estimation.kalman_gain`
        for ``"kalman"`` / ``"process_noise"``; the
        :func:`~spinlin.analysis.estimation.periodic_kalman_gains` of :func:`multirate_pattern`
        for ``"multirate"``.

    Raises
    ------
    InputError
        From :func:`check_loop`, ``process_covariance`` or the filter computations; and whatever the
        Riccati solvers raise when no filter exists.
    """
    check_loop(loop, process_noise, pose_every)
    model = design.model
    if loop == "measured":
        return None
    qw = process_covariance(process_noise, model)
    if loop == "multirate":
        pattern = multirate_pattern(model, pose_every)
        return periodic_kalman_gains(model, noise.meas_sigma(measured_states(model)), noise.sigma_actuator, pattern,
                                     process_cov=qw)
    meas = measured_states(model)
    return kalman_gain(model, np.array(list(noise.meas_sigma(meas).values())), noise.sigma_actuator, meas,
                       process_cov=qw)


def grouped_loop(loop: str, designs: Sequence[LQRDesign], per: int, noise: NoiseModel = NoiseModel(), *,
                 process_noise=None, pose_every: int = POSE_EVERY, filters: Sequence | None = None):
    """The Monte Carlo loop ``loop`` of several discrete designs flown at once, ``per`` vehicles each.

    Parameters
    ----------
    loop : str
        ``"measured"`` (:class:`~spinlin.sim.controllers.estimators.GroupedDiscreteLQRMeasured`),
        ``"kalman"`` (:func:`grouped_lqr_kalman`, Zhang2019 (46)-(50)), ``"process_noise"``
        (:class:`~spinlin.sim.controllers.GroupedDiscreteLQRKalman` with ``process_noise``) or
        ``"multirate"`` (:class:`~spinlin.sim.controllers.estimators.GroupedMultirateLQRKalman`).
    designs : sequence of LQRDesign
        Discrete designs with the same states and sample time [s].
    per : int
        Vehicles per design.
    noise : NoiseModel
        The filters' measurement sigmas and actuator noise [N].
    process_noise, pose_every
        As :func:`check_loop`.
    filters : sequence, optional
        :func:`loop_filter` of each design with the same arguments (else computed).

    Returns
    -------
    Controller
    """
    check_loop(loop, process_noise, pose_every)
    designs = list(designs)
    if loop == "measured":
        return GroupedDiscreteLQRMeasured(designs, per)
    meas = measured_states(designs[0].model) if designs else ()
    if loop == "kalman" and filters is None:
        return grouped_lqr_kalman(designs, per, noise)
    if loop == "multirate":
        return GroupedMultirateLQRKalman(designs, per, noise.meas_sigma(meas), noise.sigma_actuator,
                                         pose_every=int(pose_every), process_noise=process_noise, filters=filters)
    return GroupedDiscreteLQRKalman(designs, per, noise.meas_sigma(meas), noise.sigma_actuator,
                                    process_noise=process_noise, gains=filters)


def mnv_controller(vehicle: Vehicle, *, kappa: int = 1, P: float = MNV_GAINS["P"], K_p: float = MNV_GAINS["K_p"],
                   reference_code: bool = False, period: float = CONTROL_PERIOD, m_bar=None) -> MNVController:
    """The MNV controller (Bernardes2023 Sec. 6, BernardesThesis (8.30)-(8.36), (9.6)).

    Parameters
    ----------
    vehicle : Vehicle
        Nominal swashplateless vehicle.
    kappa : int
        Order of (8.30) (ignored with ``reference_code``, which fixes kappa = 0).
    P, K_p : float
        Attitude gain [1/s] and rate gain [N s] (default Bernardes2023 Table 2).
    reference_code : bool
        The public reference code's law (SPEC §7 item 4) instead of the thesis form.
    period : float
        Control period [s].
    m_bar : ndarray (3,) or callable t -> (3,), optional
        Goal middle normal vector (default upright ``e_z``).

    Returns
    -------
    MNVController
    """
    kw = {} if m_bar is None else {"m_bar": m_bar}
    if reference_code:
        return MNVController(vehicle, reference_code=True, period=period, **kw)
    return MNVController(vehicle, kappa=kappa, P=P, K_p=K_p, period=period, **kw)


def make_controller(name: str, vehicle: Vehicle, hover: HoverSolution | None = None, *, kappa: int = 1,
                    reference_code: bool = False, period: float = CONTROL_PERIOD,
                    noise: NoiseModel = NoiseModel()):
    """Controller ``name`` (one of :data:`CONTROLLERS`) for ``vehicle`` about ``hover``.

    Parameters
    ----------
    name : str
        ``"lqr"``, ``"lqr-discrete"``, ``"lqr-attitude"`` or ``"mnv"`` (module docstring).
    vehicle : Vehicle
    hover : HoverSolution, optional
        Default: solved.
    kappa, reference_code :
        MNV only (:func:`mnv_controller`).
    period : float
        Control period [s]; also the sample time of the ``"lqr-discrete"`` design.
    noise : NoiseModel
        Filter noise of ``"lqr-discrete"`` (SPEC §5 defaults).

    Returns
    -------
    Controller

    Raises
    ------
    ValueError
        Unknown ``name``; MNV on a fixed-axis vehicle; the pipeline's errors.
    """
    if name not in CONTROLLERS:
        raise ValueError(f"controller {name!r}: must be one of {', '.join(CONTROLLERS)}")
    if name == "mnv":
        return mnv_controller(vehicle, kappa=kappa, reference_code=reference_code, period=period)
    hover = solve_hover(vehicle) if hover is None else hover
    if name == "lqr":
        return LQRController(position_lqr_design(vehicle, hover), period=period)
    if name == "lqr-discrete":
        return discrete_lqr_kalman(position_lqr_design(vehicle, hover, dt=period), noise)
    return LQRController(attitude_lqr_design(vehicle, hover), period=period)
