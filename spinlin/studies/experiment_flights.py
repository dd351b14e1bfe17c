"""Zhang2019 Sec. 7 flights in simulation: the platform take-off of Fig. 8 and the hand launch of Fig. 9.

The plant is a vehicle that differs from the controller's model (the "as-flown" vehicle of
:mod:`spinlin.studies.experiments`, or any stated mismatch); the controllers are designed on the
nominal model: the paper's discrete LQR + steady-state Kalman filter at 1 kHz (Zhang2019
(46)-(50)) and the same with integral action on the height
(:mod:`spinlin.sim.controllers.integral`).

* :func:`static_height_offset`: the steady height offset of the nominal LQR + Kalman loop around a
  mismatched plant in closed form (the true hover seen through the nominal deviation (58), the
  filter's steady state, and the thrust balance ``f_com = f_bar_true``);
* :func:`fly_takeoff`: take-off (model stated in :class:`TakeoffScenario`), a step of the
  reference in ``y``, both controllers in one batch; :func:`height_offset` and
  :func:`step_metrics` read the results;
* :func:`fly_hand_launches`: thrown states (Fig. 9 caption) with the nominal controller on from
  the throw (:class:`HandLaunchScenario`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..analysis.frames import hover_state, initial_state
from ..analysis.hover import HoverSolution, solve_hover
from ..analysis.lqr import LQRDesign
from ..errors import InputError
from ..model.attitude import spin_axis_tilt
from ..model.noise import NoiseModel
from ..model.state import POSITION, VELOCITY
from ..model.vehicle import Vehicle
from ..sim.controllers.factory import CONTROL_PERIOD, discrete_lqr_kalman, position_lqr_design
from ..sim.controllers.integral import (DEFAULT_INTEGRAL_WEIGHT, DEVIATION_STATES as _DEVIATION, IntegralLQRKalman,
                                        integral_lqr_kalman)
from ..sim.controllers.lqr_control import LQRController, measured_deviation
from ..sim.controllers.wrappers import ReferenceController, StackedController, step_reference
from ..sim.simulation import SimOptions, SimResult, simulate

__all__ = ["static_height_offset", "static_height_offset_terms", "TakeoffScenario", "takeoff_state",
           "TAKEOFF_MEMBERS", "EXIT_RADIUS", "fly_takeoff", "height_offset", "step_metrics", "HandLaunchScenario",
           "hand_launch_corners", "LAUNCH_LOOPS", "fly_hand_launches", "recovery"]


def static_height_offset_terms(design: LQRDesign, K_f: np.ndarray, C: np.ndarray, plant: Vehicle,
                               plant_hover: HoverSolution | None = None) -> dict[str, float]:
    """Steady height offset [m] of the discrete LQR + Kalman loop (Zhang2019 (46)-(50)) around ``plant``, by source.

    In steady state the plant hovers at its own relaxed hover (constant thrust, ``f_com = f_bar'``),
    lifted by ``dz`` above the reference; seen from the controller every state of the deviation
    (58) is then constant and affine in ``dz``: ``z(dz) = C x(dz)``, ``x(dz) = a + dz b``
    (:func:`~spinlin.sim.controllers.lqr_control.measured_deviation` of the plant's hover state).
    The filter (49) with ``u = -K x^`` has the steady state ``x^ = M z``,
    ``M = (I - (I - K_f C)(A_d - B_d K))^-1 K_f``, and (45) requires
    ``-K M z(dz) = f_bar' - f_bar``, one linear equation for ``dz``:
    ``dz = -((f_bar' - f_bar) + g . a) / (g . b)`` with ``g = (K M C)^T``.

    Parameters
    ----------
    design : LQRDesign
        Discrete design on the nominal model (``design.model.hover`` is the controller's hover).
    K_f, C : ndarray
        Kalman gain and measurement matrix of the controller (e.g. ``DiscreteLQRKalman.K_f``, ``.C``).
    plant : Vehicle
        The true vehicle.
    plant_hover : HoverSolution, optional
        Its hover (default: solved from the nominal hover rates).

    Returns
    -------
    dict
        ``"offset"``: ``mean(z) - z_ref`` in steady state [m] (negative: below the reference), and its
        parts [m] (they add up to it): ``"thrust"`` from ``f_bar' - f_bar`` and one entry per state
        of the design model, ``-g_i a_i / (g . b)``, from the constant deviation the controller sees.
    """
    model = design.model
    if model.dt is None:
        raise InputError("design", "continuous design", "must be discrete (the loop of (46)-(50))",
                         what="static_height_offset")
    h = model.hover
    hp = solve_hover(plant, guess=h.omega_B) if plant_hover is None else plant_hover
    A, B, K = model.A, model.B, design.K
    n = A.shape[0]
    M = np.linalg.solve(np.eye(n) - (np.eye(n) - K_f @ C) @ (A - B @ K), K_f)
    idx = [_DEVIATION.index(s) for s in model.states]
    y0 = hover_state(hp)[None]
    y1 = y0.copy()
    y1[0, POSITION.start + 2] += 1.0
    a = measured_deviation(h, y0)[0, idx]
    b = measured_deviation(h, y1)[0, idx] - a
    g = (K @ M @ C).ravel()
    gb = float(g @ b)
    terms = {"thrust": -float(hp.thrust - h.thrust) / gb}
    terms.update({s: -float(g[i] * a[i]) / gb for i, s in enumerate(model.states)})
    return {"offset": float(sum(terms.values())), **terms}


def static_height_offset(design: LQRDesign, K_f: np.ndarray, C: np.ndarray, plant: Vehicle,
                         plant_hover: HoverSolution | None = None) -> float:
    """Steady height offset [m] of the loop (46)-(50) around ``plant``: ``"offset"`` of :func:`static_height_offset_terms`."""
    return static_height_offset_terms(design, K_f, C, plant, plant_hover)["offset"]


@dataclass(frozen=True)
class TakeoffScenario:
    """Simulated take-off of Zhang2019 Sec. 7.1 / Fig. 8.

    Model: the paper spins the vehicle up on a platform (a bearing about ``n_a``) with the thrust
    ramped to the hover value and switches the full control on near the equilibrium.  Here the
    vehicle starts at the nominal hover attitude and body rates with ``f_P = f_bar`` (the
    controller's model), its centre of mass at rest at ``(0, 0, z_start)``; the controller is on
    from ``t = 0`` with the reference ``(0, 0, z_ref)``, which steps by ``step_y`` in ``y`` at
    ``t_step``.  The ground is not modelled (the run stays above it, see the report).

    Attributes
    ----------
    z_start, z_ref : float
        Start height (platform) and reference height [m].
    t_step : float
        Time of the ``y`` step after take-off [s] (Fig. 8: 15 s - 11 s = 4 s).
    step_y : float
        Step size [m] (Fig. 8: 1 m).
    duration : float
        Simulated time [s].
    paper_t0 : float
        Time of the take-off on the axis of Fig. 8 [s] (11 s; plots are shifted by it).
    window : float
        Length of the averaging windows of :func:`height_offset` [s].
    integral_weight : float
        Weight on the height integral [1/(m^2 s^2)] (:func:`~spinlin.sim.controllers.integral.integral_lqr_design`).
    integral_band : float
        Conditional integration: the integral runs while ``|z - z_ref| <=`` this [m] (no wind-up
        during the 1 m climb of the take-off).
    """

    z_start: float = 0.0
    z_ref: float = 1.0
    t_step: float = 4.0
    step_y: float = 1.0
    duration: float = 20.0
    paper_t0: float = 11.0
    window: float = 2.0
    integral_weight: float = DEFAULT_INTEGRAL_WEIGHT
    integral_band: float = 0.1

    def reference(self):
        """``t -> s_ref(t)`` [m] (:func:`~spinlin.sim.controllers.wrappers.step_reference`)."""
        return step_reference([0.0, 0.0, self.z_ref], [(self.t_step, [0.0, self.step_y, self.z_ref])])

    def windows(self) -> dict[str, tuple[float, float]]:
        """Averaging windows [s]: the last ``window`` before the step and the last ``2 window`` of the run."""
        return {"before step": (self.t_step - self.window, self.t_step),
                "end": (self.duration - 2 * self.window, self.duration)}


def takeoff_state(hover: HoverSolution, z_start: float) -> np.ndarray:
    """14-state at the switch-on of the take-off: hover attitude, rates and thrust, at rest at height ``z_start`` [m]."""
    x = hover_state(hover, 0.0)
    x[POSITION] = [0.0, 0.0, float(z_start)]
    x[VELOCITY] = 0.0
    return x


#: A member farther than this from the origin [m] stops (``LEFT_RADIUS``): it has diverged (the flights stay within 2 m).
EXIT_RADIUS = 10.0

#: Members of :func:`fly_takeoff` (one batch): key -> label.
TAKEOFF_MEMBERS = {
    "lqr": "LQR + Kalman (46)-(50)",
    "integral": "LQR + Kalman + height integral",
    "lqr_ref_in_filter": "LQR + Kalman, reference through the filter",
}


def fly_takeoff(nominal: Vehicle, plant: Vehicle, scenario: TakeoffScenario = TakeoffScenario(), *,
                noise: NoiseModel | None = NoiseModel(), seed: int = 0, record_every: int = 10,
                members: tuple[str, ...] = tuple(TAKEOFF_MEMBERS)) -> dict:
    """Take-off and ``y`` step (Fig. 8) of ``plant`` under the nominal controllers, in one batch.

    Members (:data:`TAKEOFF_MEMBERS`): ``"lqr"`` the discrete LQR + Kalman filter of (46)-(50)
    (:class:`~spinlin.sim.controllers.integral.IntegralLQRKalman` with ``K_i = 0``, the reference
    applied after the filter, the estimate started at the first measurement); ``"integral"`` the
    same with the height integral (:func:`~spinlin.sim.controllers.integral.integral_lqr_design`);
    ``"lqr_ref_in_filter"`` :class:`~spinlin.sim.controllers.DiscreteLQRKalman` itself with the
    reference fed through its measurement
    (:class:`~spinlin.sim.controllers.wrappers.ReferenceController`, estimate started at 0).

    Parameters
    ----------
    nominal : Vehicle
        The controller's model.
    plant : Vehicle
        The simulated vehicle.
    scenario : TakeoffScenario
    noise : NoiseModel or None
        Sensor and actuator noise of the simulation (SPEC §5; None: noise-free).  The filters use
        the SPEC §5 sigmas in either case.
    seed : int
        Seed of the noise (``numpy.random.default_rng``).
    record_every : int
        Plant steps (1 ms) per record.
    members : tuple of str
        Which members to fly (keys of :data:`TAKEOFF_MEMBERS`), in this order.

    Returns
    -------
    dict
        ``result`` (SimResult, one member per key), ``members``, ``controllers`` (key -> controller),
        ``design`` (the plain discrete design), ``hover`` (nominal) and ``plant_hover``.
    """
    bad = [m for m in members if m not in TAKEOFF_MEMBERS]
    if bad or not members:
        raise InputError("members", list(members), f"must be keys of {list(TAKEOFF_MEMBERS)}", what="fly_takeoff")
    h = solve_hover(nominal)
    hp = solve_hover(plant, guess=h.omega_B)
    design = position_lqr_design(nominal, h, dt=CONTROL_PERIOD)
    ref = scenario.reference()
    make = {
        "lqr": lambda: IntegralLQRKalman(design, NoiseModel().meas_sigma(), NoiseModel().sigma_actuator,
                                         reference=ref, start_from_measurement=True),
        "integral": lambda: integral_lqr_kalman(nominal, h, integral_weight=scenario.integral_weight, reference=ref,
                                                integral_band=scenario.integral_band, start_from_measurement=True),
        "lqr_ref_in_filter": lambda: ReferenceController(discrete_lqr_kalman(design), ref),
    }
    controllers = {m: make[m]() for m in members}
    ctrl = StackedController([(c, 1) for c in controllers.values()])
    x0 = np.repeat(takeoff_state(h, scenario.z_start)[None], len(members), axis=0)
    kw = {} if noise is None else {"sensor": noise.sensor(), "actuator": noise.actuator(), "rng": int(seed)}
    res = simulate(plant, ctrl, x0, scenario.duration, options=SimOptions(
        record_every=record_every, record_measured=False, exit_radius=EXIT_RADIUS), **kw)
    return {"result": res, "members": tuple(members), "controllers": controllers, "design": design, "hover": h,
            "plant_hover": hp}


def height_offset(res: SimResult, member: int, window: tuple[float, float], z_ref: float) -> dict:
    """Mean and standard deviation of ``z - z_ref`` [m] over ``window`` = (t0, t1) [s] of a run."""
    t = res.t
    sel = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    e = res.position[member, sel, 2] - z_ref
    return {"window": list(window), "mean": float(np.mean(e)), "std": float(np.std(e)), "samples": int(sel.sum())}


def step_metrics(t: np.ndarray, y: np.ndarray, t_step: float, y0: float, step: float, band: float = 0.05) -> dict:
    """Rise time (10 % to 90 %), overshoot and settling time of a step response.

    Parameters
    ----------
    t, y : ndarray (T,)
        Time [s] and the response (e.g. the ``y`` position [m]).
    t_step : float
        Time of the step [s].
    y0, step : float
        Value before and size of the step [m].
    band : float
        Settling band as a fraction of ``step`` [-] (default 5 %).

    Returns
    -------
    dict
        ``rise_time`` [s] (NaN if 90 % is never reached), ``overshoot`` [fraction of the step],
        ``settling_time`` [s] after the step (time of the first sample after the last one outside
        the band; NaN if the last sample is outside).  Non-finite samples (a run that stopped) count
        as outside the band and are left out of the rise time and overshoot.
    """
    sel = t >= t_step - 1e-12
    tt, r = t[sel] - t_step, (y[sel] - y0) / step
    fin = np.isfinite(r)  # records after a member stopped are NaN: they count as outside the band
    i10 = np.flatnonzero(fin & (r >= 0.1))
    i90 = np.flatnonzero(fin & (r >= 0.9))
    rise = float(tt[i90[0]] - tt[i10[0]]) if i90.size and i10.size else math.nan
    out = np.flatnonzero(~fin | (np.abs(r - 1.0) > band))
    if out.size and out[-1] == r.size - 1:
        settle = math.nan
    else:
        settle = float(tt[out[-1] + 1]) if out.size else 0.0
    over = float(max(0.0, np.max(r[fin]) - 1.0)) if fin.any() else math.nan
    return {"rise_time": rise, "overshoot": over, "settling_time": settle, "band": band}


@dataclass(frozen=True)
class HandLaunchScenario:
    """Simulated hand launch of Zhang2019 Sec. 7.2 / Fig. 9.

    Model: the vehicle leaves the hand at ``(0, 0, z0)`` with the plant's hover velocity, its
    attitude the plant's hover attitude turned by ``(roll, pitch)`` in the C/L angles (17), its
    angular velocity ``spin_factor`` times the plant's hover rates and ``f_P`` at the plant's hover
    thrust; the nominal controller (filter estimate 0) is switched on at the throw and the
    reference is the launch point.  Before the throw the vehicle is in the hand (not simulated):
    the throw is placed at ``paper_t0`` on the time axis of Fig. 9.

    Attributes
    ----------
    spin_factor : float
        Angular velocity / equilibrium [-] (Fig. 9: "about 30 % deviation").
    roll_deg, pitch_deg : float
        Deviations [deg] (Fig. 9: "about 20°" each).
    z0 : float
        Launch height [m].
    duration : float
        [s].
    paper_t0 : float
        Time of the throw on the axis of Fig. 9 [s] ("approximately 2 s").
    tilt_tol : float
        Recovery: the plant's hover axis stays within this angle of vertical [deg] ...
    pos_tol : float
        ... and the vehicle ends within this distance of the reference [m].
    """

    spin_factor: float = 0.7
    roll_deg: float = 20.0
    pitch_deg: float = 20.0
    z0: float = 1.5
    duration: float = 8.0
    paper_t0: float = 2.0
    tilt_tol: float = 2.0
    pos_tol: float = 0.5


def hand_launch_corners(scenario: HandLaunchScenario) -> list[tuple[float, float, float]]:
    """The 8 sign combinations ``(1 +- |k - 1|, +-roll, +-pitch)`` of a scenario (k [-], roll and pitch [deg]),
    the scenario's own launch first."""
    dk = abs(scenario.spin_factor - 1.0)
    r, p = abs(scenario.roll_deg), abs(scenario.pitch_deg)
    own = (scenario.spin_factor, scenario.roll_deg, scenario.pitch_deg)
    rest = [c for c in itertools.product((1 - dk, 1 + dk), (r, -r), (p, -p)) if not np.allclose(c, own)]
    return [own] + rest


#: Loops of :func:`fly_hand_launches`: key -> label.
LAUNCH_LOOPS = {
    "lqr_kalman_zero": "LQR + Kalman (46)-(50), estimate started at 0",
    "lqr_kalman": "LQR + Kalman (46)-(50), estimate started at the measurement",
    "state_feedback": "LQR on the exact state (no filter)",
    "lqr_kalman_qw": "LQR + Kalman with Q_w = q^2 I (loop (c) of the Fig. 7 study), estimate started at the measurement",
}


def _launch_controller(loop: str, design: LQRDesign, ref: np.ndarray):
    if loop == "lqr_kalman_zero":
        return ReferenceController(discrete_lqr_kalman(design), ref)
    if loop in ("lqr_kalman", "lqr_kalman_qw"):
        from .design_defaults import DEFAULT_PROCESS_NOISE

        nm = NoiseModel()
        return IntegralLQRKalman(design, nm.meas_sigma(), nm.sigma_actuator, reference=ref, start_from_measurement=True,
                                 process_cov=DEFAULT_PROCESS_NOISE if loop == "lqr_kalman_qw" else None)
    return LQRController(design, period=CONTROL_PERIOD, s_ref=ref)


def fly_hand_launches(nominal: Vehicle, plant: Vehicle, scenario: HandLaunchScenario = HandLaunchScenario(), *,
                      launches=None, loops: tuple[str, ...] = tuple(LAUNCH_LOOPS),
                      noise: NoiseModel | None = NoiseModel(), seed: int = 0, record_every: int = 10,
                      exit_radius: float = EXIT_RADIUS) -> dict:
    """Hand launches (Fig. 9) of ``plant`` under the nominal discrete LQR (46), with and without the filter.

    Parameters
    ----------
    nominal, plant : Vehicle
        The controller's model and the simulated vehicle.
    scenario : HandLaunchScenario
    launches : sequence of (k, roll [deg], pitch [deg]), optional
        Default :func:`hand_launch_corners` (member 0: the scenario's launch).
    loops : tuple of str
        Keys of :data:`LAUNCH_LOOPS`; every launch is flown with every loop (one batch, loop-major).
    noise : NoiseModel or None
        SPEC §5 noise of the simulation (None: noise-free).
    seed : int
        Noise seed.
    record_every : int
        Plant steps (1 ms) per record.
    exit_radius : float
        Members farther than this from the origin stop [m] (default :data:`EXIT_RADIUS`).

    Returns
    -------
    dict
        ``result`` (member ``i L + j``: loop ``i``, launch ``j``), ``launches``, ``loops``, ``hover``,
        ``plant_hover``, ``reference``, ``recovery`` (loop -> list of :func:`recovery` per launch).
    """
    bad = [m for m in loops if m not in LAUNCH_LOOPS]
    if bad or not loops:
        raise InputError("loops", list(loops), f"must be keys of {list(LAUNCH_LOOPS)}", what="fly_hand_launches")
    h = solve_hover(nominal)
    hp = solve_hover(plant, guess=h.omega_B)
    launches = hand_launch_corners(scenario) if launches is None else [tuple(map(float, l)) for l in launches]
    x = np.array([initial_state(hp, rate_scale=k, roll_deg=r, pitch_deg=p) for k, r, p in launches])
    x[:, POSITION.start + 2] += scenario.z0
    ref = np.array([0.0, 0.0, scenario.z0])
    design = position_lqr_design(nominal, h, dt=CONTROL_PERIOD)
    L = len(launches)
    ctrl = StackedController([(_launch_controller(loop, design, ref), L) for loop in loops])
    kw = {} if noise is None else {"sensor": noise.sensor(), "actuator": noise.actuator(), "rng": int(seed)}
    res = simulate(plant, ctrl, np.tile(x, (len(loops), 1)), scenario.duration,
                   options=SimOptions(record_every=record_every, record_measured=False, exit_radius=exit_radius), **kw)
    rec = {loop: [recovery(res, i * L + j, hp, ref, scenario) for j in range(L)] for i, loop in enumerate(loops)}
    return {"result": res, "launches": launches, "loops": tuple(loops), "hover": h, "plant_hover": hp,
            "recovery": rec, "reference": ref}


def recovery(res: SimResult, member: int, plant_hover: HoverSolution, ref: np.ndarray,
             scenario: HandLaunchScenario) -> dict:
    """Whether a launch recovered: completed, the plant's hover axis ``n_a`` within ``tilt_tol`` of vertical
    from some time on, and the end within ``pos_tol`` of the reference.

    Returns
    -------
    dict
        ``recovered`` (bool), ``settle_time`` [s after the throw] (first time after which the tilt
        stays below ``tilt_tol``; NaN if never), ``max_tilt_deg``, ``final_distance`` [m] (NaN when the
        run stopped), ``status`` (:class:`~spinlin.sim.simulation.ExitStatus` code), ``t_end`` [s] and
        ``final_tilt_deg`` (last recorded tilt).
    """
    tilt = np.degrees(spin_axis_tilt(plant_hover.n_a_B, res.quaternion[member]))
    ok = np.isfinite(tilt)
    above = np.flatnonzero(~ok | (tilt > scenario.tilt_tol))
    settle = math.nan if (above.size and above[-1] == tilt.size - 1) else (
        float(res.t[above[-1] + 1]) if above.size else 0.0)
    dist = float(np.linalg.norm(res.position[member, -1] - ref))
    done = bool(res.completed[member])
    return {"recovered": bool(done and math.isfinite(settle) and dist <= scenario.pos_tol),
            "settle_time": settle, "max_tilt_deg": float(np.nanmax(tilt)), "final_distance": dist,
            "status": int(res.status[member]), "t_end": float(res.t_end[member]),
            "final_tilt_deg": float(tilt[ok][-1]) if ok.any() else math.nan}
