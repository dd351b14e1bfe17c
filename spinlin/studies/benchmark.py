"""LQR versus MNV closed-loop benchmark: plants, controllers, initial conditions and metrics.

Both controllers fly the same swashplateless vehicle (bernardes2023) on two plants: the
physically complete model (rotor gyro "full") and the reference-code plant (rotor gyro as in the
public simulator, SPEC §7 item 1; RK4 at 1 ms, 1 kHz control, no gravity mirror or direction
delay, so that only the gyroscopic term differs).  The monospinner flies with its LQR alone.
Each scenario builds one batch per plant in which every controller sees the same seeded draws
(common random numbers, so differences between controllers are paired), and returns plain
arrays; :mod:`spinlin.studies.stats` turns them into estimates with confidence intervals.

Controllers (:func:`default_specs`):

* ``mnv_k0`` / ``mnv_k1``: the MNV law (Bernardes2023 Sec. 6, BernardesThesis (8.30)-(8.36), (9.6))
  with the BernardesThesis/Bernardes2023 Table 2 gains ``P = 1``, ``K_p = 0.7``, ``K_d = K_i = 0``,
  for kappa = 0 and kappa = 1 (SPEC §6: the tables' "kappa = 1" may be the code's kappa = 0), and
  ``Omega`` = the hover rotor speed ``sqrt(m g / k_f)`` (Table 2's 945 rad/s would give 1.14 m g);
  :func:`kappa_specs` adds the orders kappa = 4 and 9 of BernardesThesis Fig. 8.1 with the same gains.
* ``mnv_code``: the reference code's MNV (SPEC §7 item 4, the gains that produced the paper's figures:
  ``order = 1`` = thesis kappa = 0, ``P = m g``, ``K_p = 0.5`` on ``tau_c``, i.e. ``0.5/h_P`` on
  ``tau_c/h_P``, and the code's rotor-speed rule), flown as a :class:`GroupedMNV` group equal to
  :class:`~spinlin.sim.controllers.mnv_reference.ReferenceMNV` (tested).
* ``lqr_att``: LQR on the attitude sub-model ``(phi, theta, p, q, r)`` of the reduced linearisation
  (Zhang2019 Sec. 4 weights: roll/pitch 10, inputs 1), no position feedback.
* ``lqr_pos``: LQR on the reduced 11-state system (positions 1, roll/pitch 10, inputs 1).
Both LQRs are continuous designs applied at 1 kHz on the plant's own linearisation.  The table-gain MNV
and the LQRs are built by :mod:`spinlin.sim.controllers.factory`, as ``spinlin simulate --controller mnv |
lqr-attitude | lqr`` builds them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..model.catalogue import bernardes2023, monospinner
from ..sim.controllers import LQRController
from ..sim.controllers.factory import MNV_GAINS, attitude_lqr_design, mnv_controller, position_lqr_design
from ..sim.controllers.lqr_control import GroupedLQR
from ..sim.controllers.mnv import GroupedMNV
from ..sim.controllers.mnv_reference import ReferenceMNV
from ..sim.controllers.wrappers import EffortMeter, GoalFrameController, SpinErrorController, StackedController
from ..analysis.frames import tilted_states
from ..analysis.hover import HoverSolution, solve_hover
from ..model.rotations import quat_to_rotmat
from ..model.state import QUATERNION
from ..sim.simulation import ActuatorModel, Disturbances, ExitStatus, SensorModel, SimOptions, simulate
from ..model.vehicle import GRAVITY, Vehicle

__all__ = ["Plant", "PLANTS", "ControllerSpec", "default_specs", "kappa_specs", "code_gains", "build_controller",
           "nominal_vehicle",
           "tilted_states", "attitude_error", "settling_time", "run_batch", "BatchRun", "BenchmarkError", "completed",
           "nutation_pair", "open_loop_nutation"]


class BenchmarkError(InputError):
    """Invalid benchmark input (:class:`spinlin.errors.InputError`: field, value and rule in the message)."""

    what = "benchmark"
    max_value_chars = 200


# --------------------------------------------------------------------------- plants
@dataclass(frozen=True)
class Plant:
    """A simulated plant: vehicle model and numerics.

    The defaults are the benchmark's numerics (RK4 at 1 ms, controller at 1 kHz, no gravity mirror,
    no direction delay); the reference code's exact numerics (SPEC §7 items 2-3) are
    ``dt=1e-4, integrator='euler-body', gravity_mirror=True, direction_delay=1, ctrl_period=1e-4``.
    :func:`run_batch` flies every field (:meth:`sim_options`, :meth:`actuator`, and the grouped
    controllers at ``ctrl_period``); :func:`build_controller` takes its period as an argument.

    Attributes
    ----------
    key, label : str
    vehicle_name : str
        'bernardes2023' or 'monospinner'.
    gyro : str
        Rotor gyro mode of the vehicle ('full' or 'reference-code', SPEC §7 item 1).
    dt : float
        Plant step [s].
    integrator : {'rk4', 'euler', 'euler-body'}
        Integrator of :class:`~spinlin.sim.simulation.SimOptions` ('euler-body': the reference code's
        explicit Euler on the body-frame velocity, SPEC §7 item 3).
    gravity_mirror : bool
        The reference code's ``R g^E`` gravity in body axes (SPEC §7 item 2).
    direction_delay : int
        Swashplate direction applied this many commands late (0 or 1; 1 in the reference code).
    ctrl_period : float
        Controller period [s] (a multiple of ``dt``).
    """

    key: str
    label: str
    vehicle_name: str = "bernardes2023"
    gyro: str = "full"
    dt: float = 1e-3
    integrator: str = "rk4"
    gravity_mirror: bool = False
    direction_delay: int = 0
    ctrl_period: float = 1e-3

    def __post_init__(self):
        for k in ("dt", "ctrl_period"):
            if not (math.isfinite(getattr(self, k)) and getattr(self, k) > 0):
                raise BenchmarkError(f"Plant.{k}", getattr(self, k), "must be finite and > 0 s")
        ratio = self.ctrl_period / self.dt
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise BenchmarkError("Plant.ctrl_period", self.ctrl_period, f"must be a multiple of dt = {self.dt!r} s")
        if self.integrator not in ("rk4", "euler", "euler-body"):
            raise BenchmarkError("Plant.integrator", self.integrator, "must be 'rk4', 'euler' or 'euler-body'")
        if self.direction_delay not in (0, 1):
            raise BenchmarkError("Plant.direction_delay", self.direction_delay, "must be 0 or 1")

    def vehicle(self) -> Vehicle:
        """The nominal vehicle of this plant."""
        return nominal_vehicle(self.vehicle_name, self.gyro)

    def hover(self) -> HoverSolution:
        """Relaxed hover of the nominal vehicle (cached)."""
        return _hover(self.vehicle_name, self.gyro)

    def sim_options(self, **overrides) -> SimOptions:
        """:class:`~spinlin.sim.simulation.SimOptions` of this plant's numerics.

        Parameters
        ----------
        **overrides
            Further ``SimOptions`` fields (``record_every``, ``exit_radius`` [m], ``max_rate`` [rad/s], ...);
            ``dt``, ``integrator`` and ``gravity_mirror`` come from the plant.

        Returns
        -------
        SimOptions
        """
        return SimOptions(dt=self.dt, integrator=self.integrator, gravity_mirror=self.gravity_mirror, **overrides)

    def actuator(self, base: ActuatorModel = ActuatorModel()) -> ActuatorModel:
        """``base`` (noise ``sigma`` [N], ``saturate``) with this plant's direction delay [commands]."""
        return replace(base, direction_delay=self.direction_delay)


PLANTS = {
    "complete": Plant("complete", "complete (rotor gyro full)", "bernardes2023", "full"),
    "reference": Plant("reference", "reference-code gyro", "bernardes2023", "reference-code"),
    "monospinner": Plant("monospinner", "monospinner (complete)", "monospinner", "full"),
}


@lru_cache(maxsize=None)
def nominal_vehicle(name: str, gyro: str = "full") -> Vehicle:
    """Catalogue vehicle ``name`` with rotor gyro mode ``gyro`` (cached)."""
    makers = {"bernardes2023": bernardes2023, "monospinner": monospinner}
    if name not in makers:
        raise BenchmarkError("vehicle", name, f"must be one of {sorted(makers)}")
    v = makers[name]()
    return v if v.gyro == gyro else v.replace(gyro=gyro)


@lru_cache(maxsize=None)
def _hover(name: str, gyro: str) -> HoverSolution:
    return solve_hover(nominal_vehicle(name, gyro))


# --------------------------------------------------------------------------- controllers
@dataclass(frozen=True)
class ControllerSpec:
    """One controller configuration of the benchmark.

    Attributes
    ----------
    key, label : str
    family : {'mnv', 'lqr_att', 'lqr_pos'}
    kappa : int
        MNV order (8.30).
    P : float
        MNV attitude gain [1/s] (thesis form).
    K_p : float
        MNV rate gain of (8.32), ``tau_c/h_P`` per rad/s [N s].
    roll_pitch, position, input_weight : float
        LQR weights (Zhang2019 Sec. 4 form: Q = diag(position on s, roll_pitch on phi, theta), R = input_weight I).
    code_rotor : bool
        MNV only: the reference code's rotor-speed rule (SPEC §7 item 4) instead of (9.6).
    """

    key: str
    label: str
    family: str
    kappa: int = 1
    P: float = 1.0
    K_p: float = 0.7
    roll_pitch: float = 10.0
    position: float = 1.0
    input_weight: float = 1.0
    code_rotor: bool = False

    def __post_init__(self):
        if self.family not in ("mnv", "lqr_att", "lqr_pos"):
            raise BenchmarkError("ControllerSpec.family", self.family, "must be 'mnv', 'lqr_att' or 'lqr_pos'")
        for k in ("P", "K_p", "roll_pitch", "input_weight"):
            if not (math.isfinite(getattr(self, k)) and getattr(self, k) > 0):
                raise BenchmarkError(f"ControllerSpec.{k}", getattr(self, k), "must be finite and > 0")

    def as_dict(self) -> dict:
        d = {"key": self.key, "label": self.label, "family": self.family}
        if self.family == "mnv":
            d.update(kappa=self.kappa, P=self.P, K_p=self.K_p)
            if self.code_rotor:
                d["code_rotor"] = True
        else:
            d.update(roll_pitch=self.roll_pitch, input_weight=self.input_weight)
            if self.family == "lqr_pos":
                d["position"] = self.position
        return d


#: BernardesThesis Table 9.2 / Bernardes2023 Table 2 gains (Omega replaced by the hover speed).
THESIS_GAINS = MNV_GAINS


#: The reference code's MNV gains (SPEC §7 item 4): ``tau_c = 0.5 (w_r - w)`` on ``tau_c``, propeller height
#: [m] of (8.35) in the code and in :class:`~spinlin.sim.controllers.mnv.MNVController` (Bernardes2023 Table 1).
CODE_TAU_GAIN, CODE_H_P = 0.5, 0.083


def code_gains(vehicle_name: str = "bernardes2023") -> dict:
    """The reference code's MNV gains in the thesis form of :class:`ControllerSpec`: ``kappa = 0`` (code
    ``order = 1``), ``P = m g`` [1/s] (the code scales P = 1 by m g), ``K_p = 0.5/h_P`` [N s]."""
    v = nominal_vehicle(vehicle_name)
    return {"kappa": 0, "P": float(v.mass * GRAVITY), "K_p": CODE_TAU_GAIN / CODE_H_P, "code_rotor": True}


def default_specs() -> list[ControllerSpec]:
    """The five benchmark controllers (module docstring): MNV with the tables' gains (kappa 0, 1) and with the
    code's gains, the attitude-only and the position-holding LQR."""
    return [
        ControllerSpec("mnv_k0", "MNV κ=0 (P=1, K_p=0.7)", "mnv", kappa=0, **THESIS_GAINS),
        ControllerSpec("mnv_k1", "MNV κ=1 (P=1, K_p=0.7)", "mnv", kappa=1, **THESIS_GAINS),
        ControllerSpec("mnv_code", "MNV (code gains: P = m g, K_p = 0.5, order 1)", "mnv", **code_gains()),
        ControllerSpec("lqr_att", "attitude-only LQR", "lqr_att"),
        ControllerSpec("lqr_pos", "position-holding LQR (11-state)", "lqr_pos"),
    ]


def kappa_specs(kappas=(4, 9)) -> list[ControllerSpec]:
    """MNV with the tables' gains at the further orders of BernardesThesis Fig. 8.1 (kappa 4 and 9)."""
    return [ControllerSpec(f"mnv_k{k}", f"MNV κ={k} (P=1, K_p=0.7)", "mnv", kappa=k, **THESIS_GAINS) for k in kappas]


@lru_cache(maxsize=None)
def _lqr_design(name: str, gyro: str, family: str, roll_pitch: float, position: float, input_weight: float):
    """The LQR of ``family`` (:mod:`spinlin.sim.controllers.factory`), cached per plant and weights."""
    v = nominal_vehicle(name, gyro)
    h = _hover(name, gyro)
    if family == "lqr_att":
        if v.kind != "swashplateless":
            raise BenchmarkError("family", "lqr_att", f"needs a swashplateless vehicle, got {v.name!r}")
        return attitude_lqr_design(v, h, roll_pitch=roll_pitch, input_weight=input_weight)
    return position_lqr_design(v, h, position=position, roll_pitch=roll_pitch, input_weight=input_weight)


def build_controller(spec: ControllerSpec, plant: Plant, *, goal=None, period: float = 1e-3):
    """Controller of ``spec`` for ``plant`` (LQR designed on the plant's own linearisation).

    Parameters
    ----------
    spec : ControllerSpec
    plant : Plant
    goal : ndarray (3,) or callable t -> (3,), optional
        Goal body z-axis in E [-] (attitude tracking): the MNV goal becomes ``m_bar`` of
        Bernardes2023 (54); the attitude-only LQR measures in the goal frame
        (:class:`~spinlin.sim.controllers.wrappers.GoalFrameController`).  Not for ``lqr_pos``.
    period : float
        Control period [s].
    """
    v = plant.vehicle()
    if spec.family == "mnv":
        if v.kind != "swashplateless":
            raise BenchmarkError("plant", plant.key, f"flies {v.name!r}; MNV needs a swashplateless vehicle")
        m_bar = None
        if goal is not None:
            m_bar = (lambda t: _mnv_goal(goal(t))) if callable(goal) else _mnv_goal(goal)
        if spec.code_rotor:  # the code's law itself (GroupedMNV flies the same, tested)
            return ReferenceMNV(v, order=spec.kappa + 1, P=(spec.P / (v.mass * GRAVITY),) * 3,
                                K_p=spec.K_p * CODE_H_P, h_P=CODE_H_P, period=period,
                                **({} if m_bar is None else {"m_bar": m_bar}))
        return mnv_controller(v, kappa=spec.kappa, P=spec.P, K_p=spec.K_p, period=period, m_bar=m_bar)
    design = _lqr_design(v.name, v.gyro, spec.family, spec.roll_pitch, spec.position, spec.input_weight)
    ctrl = LQRController(design, period=period)
    if goal is not None:
        if spec.family == "lqr_pos":
            raise BenchmarkError("family", "lqr_pos", "the position-holding LQR regulates the hover; attitude "
                                 "goals are for 'mnv' and 'lqr_att'")
        ctrl = GoalFrameController(ctrl, goal)
    return ctrl


def _mnv_goal(n_bar: np.ndarray) -> np.ndarray:
    """Goal middle normal vector ``m_bar = (n_bar + e_z)/|n_bar + e_z|`` for a goal axis (Bernardes2023 (54)).

    Raises
    ------
    BenchmarkError
        For a goal axis within 1e-6 of ``-e_z`` (upside down: ``m_bar`` is any horizontal vector; give
        it explicitly, e.g. :func:`spinlin.model.attitude.goal_mnv` of the goal angles).
    """
    n = np.asarray(n_bar, dtype=float) / np.linalg.norm(n_bar)
    m = n + np.array([0.0, 0.0, 1.0])
    if np.linalg.norm(m) < 1e-6:
        raise BenchmarkError("goal", n.tolist(), "upside down, m_bar of (54) is ambiguous; pass m_bar "
                             "(spinlin.model.attitude.goal_mnv of the goal angles)")
    return m / np.linalg.norm(m)


# --------------------------------------------------------------------------- initial conditions, metrics
# tilted_states (the benchmark's initial conditions) is spinlin.analysis.frames.tilted_states, re-exported here.


def attitude_error(hover: HoverSolution, x: np.ndarray) -> np.ndarray:
    """Angle between the C-frame z axis and ``e_z^E`` [rad] (reduced-attitude error from hover), (...)."""
    R_EB = quat_to_rotmat(x[..., QUATERNION])
    zc = R_EB @ np.asarray(hover.R_CB).T[:, 2]
    return np.arccos(np.clip(zc[..., 2], -1.0, 1.0))


def settling_time(t: np.ndarray, err: np.ndarray, tol: float, t0: float = 0.0, t1: float | None = None) -> np.ndarray:
    """First time after which ``err`` stays below ``tol`` until ``t1`` (per row), minus ``t0`` [s].

    ``nan`` where the error is above ``tol`` (or not finite) at the last sample of the window.

    Parameters
    ----------
    t : ndarray (T,) [s]
    err : ndarray (N, T)
    tol : float
    t0, t1 : float
        Window [s] (default the whole record).
    """
    t = np.asarray(t, dtype=float)
    t1 = t[-1] + 1e-9 if t1 is None else t1
    sel = (t >= t0 - 1e-12) & (t < t1 - 1e-12)
    tt, ee = t[sel], np.asarray(err, dtype=float)[:, sel]
    above = ~(ee < tol)  # nan counts as above
    any_above = above.any(axis=1)
    last = np.where(any_above, tt.size - 1 - np.argmax(above[:, ::-1], axis=1), -1)
    out = np.where(last + 1 < tt.size, tt[np.minimum(last + 1, tt.size - 1)] - t0, np.nan)
    return np.where(any_above, out, 0.0)


@dataclass
class BatchRun:
    """Result of :func:`run_batch` on one plant: the simulation and per-member labels.

    Attributes
    ----------
    res : SimResult
    plant : Plant
    hover : HoverSolution
        Nominal hover of the plant.
    controller : ndarray (N,) of str
        Spec key of each member (blocks of ``n`` consecutive members).
    case : ndarray (N,) of int
        Index of the member's draw within its controller block.
    effort, t_limit : ndarray (N,)
        ``int |f_c|^2 dt`` [N^2 s] and time at ``alpha_max`` [s] (:class:`EffortMeter`).
    """

    res: object
    plant: Plant
    hover: HoverSolution
    controller: np.ndarray
    case: np.ndarray
    effort: np.ndarray
    t_limit: np.ndarray

    def select(self, controller: str) -> np.ndarray:
        """Member indices of one controller block, in draw order."""
        return np.where(self.controller == controller)[0]

    def attitude_error(self) -> np.ndarray:
        """Reduced-attitude error from hover [rad], (N, T) (:func:`attitude_error`)."""
        return attitude_error(self.hover, self.res.x)


def run_batch(plant: Plant, specs: Sequence[ControllerSpec], x0: np.ndarray, duration: float, *,
              vehicles: Sequence[Vehicle] | None = None, goal=None, m_bar=None, psi=None, drift=0.0,
              rng=None,
              sensor: SensorModel = SensorModel(), actuator: ActuatorModel = ActuatorModel(),
              disturbances: Disturbances = Disturbances(), record_every: int = 10,
              exit_radius: float = 1e6, max_rate: float = 500.0, controllers: dict | None = None,
              progress: bool = False) -> BatchRun:
    """Fly every controller of ``specs`` on ``plant`` from the same ``n`` initial states, in one batch.

    Parameters
    ----------
    plant : Plant
    specs : sequence of ControllerSpec
    x0 : ndarray (n, 14)
        Initial states (the same draws for every controller: paired comparisons).
    duration : float
        [s]
    vehicles : sequence of n Vehicle, optional
        Per-draw plant vehicles (parameter perturbations; same rotor gyro mode); default the plant's
        nominal vehicle.  Controllers are always built for the nominal vehicle.
    goal : callable or ndarray, optional
        Attitude goal (:func:`build_controller`).
    m_bar : callable or ndarray, optional
        The MNV goal ``m_bar`` (default: from ``goal`` by Bernardes2023 (54); needed for an upside-down goal).
    psi : ndarray (n,), optional
        Per-draw spin-angle error of the measured attitude [rad] (BernardesThesis (9.21)); ``drift``
        [rad/s] (scalar or per draw, (n,)) adds ``drift * t``.
    rng : int or Generator, optional
        Noise/disturbance seed (one stream for the whole batch).
    sensor, actuator, disturbances :
        As :func:`spinlin.sim.simulation.simulate`.  Per-draw impulse torques (n, 3) are tiled over the
        controller blocks.
    record_every : int
        Record every this many plant steps.
    exit_radius, max_rate : float
        Stop members beyond this distance [m] or body rate [rad/s] (they count as failures).  The
        MNV law has no position loop, so a tilted MNV flight travels far: the default radius (1000 km)
        only guards against numerical blow-up.
    controllers : dict spec key -> callable(plant) -> Controller, optional
        Override :func:`build_controller` (e.g. the discrete LQR + Kalman of the noise scenario).
    progress : bool
        tqdm progress bar.

    Returns
    -------
    BatchRun
    """
    specs = list(specs)
    if not specs:
        raise BenchmarkError("specs", specs, "run_batch needs at least one controller")
    X0 = np.atleast_2d(np.asarray(x0, dtype=float))
    if X0.ndim != 2 or X0.shape[1] != 14:
        raise BenchmarkError("x0", X0.shape, "run_batch needs initial states of shape (n, 14)")
    n = X0.shape[0]
    if vehicles is not None and len(vehicles) != n:
        raise BenchmarkError("vehicles", len(vehicles), f"run_batch needs one vehicle per draw ({n} draws)")
    vnom, h = plant.vehicle(), plant.hover()
    blocks = _controller_blocks(plant, specs, n, goal, controllers, m_bar)  # [(controller, [spec keys])]
    parts, order = [], []
    for c, keys in blocks:
        parts.append((c, n * len(keys)))
        order += keys
    k = len(order)
    ctrl = StackedController(parts) if len(parts) > 1 else parts[0][0]
    if psi is not None:  # one wrapper and one meter for the whole batch (per-period overhead, not per block)
        dr = np.asarray(drift, dtype=float)
        ctrl = SpinErrorController(ctrl, np.tile(np.broadcast_to(np.asarray(psi, float), (n,)), k),
                                   float(dr) if dr.ndim == 0 else np.tile(np.broadcast_to(dr, (n,)), k))
    meter = EffortMeter(ctrl, vnom, f_bar=h.thrust, t_stop=duration)
    if disturbances.impulses:
        imps = []
        for t0, tq, d in disturbances.impulses:
            tq = np.asarray(tq, dtype=float)
            imps.append((t0, np.tile(tq, (k, 1)) if tq.shape == (n, 3) else tq, d))
        disturbances = replace(disturbances, impulses=tuple(imps))
    vs = list(vehicles) * k if vehicles is not None else vnom
    opts = plant.sim_options(record_every=record_every, record_measured=False, exit_radius=exit_radius,
                             max_rate=max_rate)
    res = simulate(vs, meter, np.tile(X0, (k, 1)), duration, rng=rng, sensor=sensor,
                   actuator=plant.actuator(actuator), disturbances=disturbances, options=opts, progress=progress)
    return BatchRun(res=res, plant=plant, hover=h, controller=np.repeat(order, n),
                    case=np.tile(np.arange(n), k), effort=np.asarray(meter.effort), t_limit=np.asarray(meter.t_limit))


def _controller_blocks(plant: Plant, specs, n: int, goal, overrides, m_bar=None):
    """Group the specs into as few controller evaluations per period as possible.

    All MNV specs share one :class:`GroupedMNV`, all LQR specs one :class:`GroupedLQR` (attitude-only
    gains embedded with zero position columns); overrides stay separate.
    """
    overrides = overrides or {}
    keys = [s.key for s in specs]
    if len(set(keys)) != len(keys):
        raise BenchmarkError("specs", keys, "run_batch needs distinct controller keys")
    v = plant.vehicle()
    mnv = [s for s in specs if s.family == "mnv" and s.key not in overrides]
    lqr = [s for s in specs if s.family != "mnv" and s.key not in overrides]
    blocks = []
    if mnv:
        if v.kind != "swashplateless":
            raise BenchmarkError("plant", plant.key, f"flies {v.name!r}; MNV needs a swashplateless vehicle")
        if m_bar is None and goal is not None:
            m_bar = (lambda t: _mnv_goal(goal(t))) if callable(goal) else _mnv_goal(goal)
        blocks.append((GroupedMNV(v, [(s.kappa, s.P, s.K_p) for s in mnv], n, m_bar=m_bar, period=plant.ctrl_period,
                                  code_rotor=[s.code_rotor for s in mnv]), [s.key for s in mnv]))
    if lqr:
        if goal is not None and any(s.family == "lqr_pos" for s in lqr):
            raise BenchmarkError("family", "lqr_pos", "the position-holding LQR regulates the hover; attitude "
                                 "goals are for 'mnv' and 'lqr_att'")
        designs = [_lqr_design(v.name, v.gyro, s.family, s.roll_pitch, s.position, s.input_weight) for s in lqr]
        c = GroupedLQR(designs, n, period=plant.ctrl_period)
        blocks.append((GoalFrameController(c, goal) if goal is not None else c, [s.key for s in lqr]))
    for s in specs:
        if s.key in overrides:
            blocks.append((overrides[s.key](plant), [s.key]))
    return blocks


def nutation_pair(eigenvalues) -> complex:
    """The complex eigenvalue with the largest positive imaginary part (the nutation mode of the reduced
    attitude block ``A_S``) [1/s]; ``nan`` if there is none."""
    cands = [complex(z) for z in np.ravel(eigenvalues) if complex(z).imag > 1e-9]
    return max(cands, key=lambda z: z.imag) if cands else complex("nan")


def open_loop_nutation(plant: Plant) -> complex:
    """Nutation pair of the plant's reduced linearisation ``A_S`` (Zhang2019 (36), C frame) [1/s]."""
    from ..analysis.linearize import linearize

    return nutation_pair(np.linalg.eigvals(linearize(plant.vehicle(), plant.hover(), reduced=True).A_S))


def completed(res) -> np.ndarray:
    """Members that ran to the end (no divergence, exit or over-spin), (N,) bool."""
    return np.array([s == ExitStatus.COMPLETED for s in res.status])
