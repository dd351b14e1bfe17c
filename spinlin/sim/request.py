"""The request of :func:`spinlin.sim.simulation.simulate`: :class:`SimOptions` and its validation.

:func:`prepare` checks every argument of ``simulate`` once, before the first step (O(1) or O(N)
in the members, nothing per step), and derives the step counts of the run (:class:`Run`):
the initial states (shape, finite, unit quaternions), the vehicles and controller, the duration
(a whole number >= 1 of plant steps, so a run stops exactly at its duration), the random source
and the size of the records (refused beyond :attr:`SimOptions.max_record_bytes`, the estimate
:func:`record_bytes` in the message).  Errors are :class:`spinlin.errors.InputError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..model.dynamics import ModelParams
from ..model.noise import ActuatorLimits, ActuatorModel, BlockRNG, Disturbances, SensorModel, check_real
from ..model.state import N_STATES, QUATERNION
from ..model.vehicle import Vehicle

__all__ = ["MAX_RECORD_BYTES", "Run", "SimOptions", "prepare", "record_bytes"]

#: Default of :attr:`SimOptions.max_record_bytes`: 8 GiB of recorded arrays.
MAX_RECORD_BYTES = 8 * 2**30


@dataclass(frozen=True)
class SimOptions:
    """Integrator and exit options.

    Parameters
    ----------
    dt : float
        Plant step [s] (default 1e-3; the controller period and the duration must be multiples).
    integrator : {'rk4', 'euler', 'euler-body'}
        'euler-body' is the reference code's explicit Euler with body-frame velocity
        (Bernardes2023 (86)-(87), SPEC §7 item 3).
    gravity_mirror : bool
        SPEC §7 item 2 (reference code only).
    exit_radius : float or None
        A member farther than this from the origin stops with ``LEFT_RADIUS`` [m] (finite, > 0);
        None (default): no limit.
    max_rate : float or None
        A member with ``|omega| >`` this stops with ``OVER_SPIN`` [rad/s] (finite, > 0); None
        (default): no limit.
    record_every : int, optional
        Record every this many plant steps (default: one control period).  Memory is
        ``N x T x 14`` floats per recorded array: use a coarser record for big batches.
    record_measured : bool
        Also record the measured states ``y`` (doubles the memory).
    max_record_bytes : float
        :func:`simulate` refuses a run whose recorded arrays (``t``, ``x``, ``y``, ``cmd``,
        ``applied``) would take more than this [bytes] (default :data:`MAX_RECORD_BYTES`, 8 GiB;
        ``math.inf``: no limit).

    Raises
    ------
    InputError
        A field of the wrong type or out of its range (message ``SimOptions field 'dt' = ...``).
    """

    dt: float = 1e-3
    integrator: str = "rk4"
    gravity_mirror: bool = False
    exit_radius: float | None = None
    max_rate: float | None = None
    record_every: int | None = None
    record_measured: bool = True
    max_record_bytes: float = MAX_RECORD_BYTES

    def __post_init__(self):
        what = "SimOptions"
        r = self.record_every
        if r is not None and (isinstance(r, (bool, np.bool_)) or not isinstance(r, (int, np.integer)) or r < 1):
            raise InputError("record_every", r, "must be an integer >= 1 (plant steps) or None", what=what)
        check_real(what, "dt", self.dt, low=0.0, strict=True, unit="s")
        if not isinstance(self.integrator, str) or self.integrator not in ("rk4", "euler", "euler-body"):
            raise InputError("integrator", self.integrator, "must be 'rk4', 'euler' or 'euler-body'", what=what)
        for k in ("gravity_mirror", "record_measured"):
            if not isinstance(getattr(self, k), (bool, np.bool_)):
                raise InputError(k, getattr(self, k), "must be True or False", what=what)
        for k, unit in (("exit_radius", "m"), ("max_rate", "rad/s")):
            if getattr(self, k) is not None:
                try:
                    check_real(what, k, getattr(self, k), low=0.0, strict=True, unit=unit)
                except InputError as exc:
                    raise InputError(k, getattr(self, k), exc.rule + " (None: no limit)", what=what) from None
        check_real(what, "max_record_bytes", self.max_record_bytes, low=0.0, strict=True, allow_inf=True,
                    unit="bytes")

    @property
    def exit_radius_or_inf(self) -> float:
        """:attr:`exit_radius` [m], ``inf`` when None (no limit)."""
        return math.inf if self.exit_radius is None else float(self.exit_radius)

    @property
    def max_rate_or_inf(self) -> float:
        """:attr:`max_rate` [rad/s], ``inf`` when None (no limit)."""
        return math.inf if self.max_rate is None else float(self.max_rate)


@dataclass(frozen=True, eq=False)
class Run:
    """A validated simulation request: the batch, its limits, the random source and the step counts."""

    x0: np.ndarray  # (N, 14) initial states
    params: ModelParams
    limits: ActuatorLimits
    rng: object  # numpy Generator or BlockRNG
    pulses: list  # Disturbances.pulses(N)
    dt: float  # plant step [s]
    every: int  # plant steps per control period
    rec_every: int  # plant steps per record
    n_steps: int
    record_measured: bool

    @property
    def n(self) -> int:
        return self.x0.shape[0]

    @property
    def kind(self) -> str:
        return self.params.kind

    @property
    def nc(self) -> int:
        """Command width: ``f_com`` (1) or ``(alpha, beta, Omega)`` (3)."""
        return 1 if self.kind == "fixed-axis" else 3

    @property
    def n_rec(self) -> int:
        return self.n_steps // self.rec_every + 1

    @property
    def chunk(self) -> int:
        """Plant steps per backend call: up to the next command or record."""
        return math.gcd(self.every, self.rec_every)


#: Largest ``| |q| - 1 |`` of an initial quaternion that :func:`simulate` accepts.
_QUAT_TOL = 1e-6


def _batch_states(initial_state) -> np.ndarray:
    """``initial_state`` as an (N, 14) float array of finite states with unit quaternions (else InputError)."""
    try:
        x = np.array(initial_state, dtype=float)
    except (TypeError, ValueError):
        raise InputError("initial_state", initial_state, "must be an array of numbers, shape (14,) or (N, 14)",
                         what="simulate") from None
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != N_STATES or x.shape[0] < 1:
        raise InputError("initial_state", f"array of shape {np.shape(initial_state)}",
                         "must have shape (14,) or (N, 14) with N >= 1", what="simulate")
    bad = ~np.all(np.isfinite(x), axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"initial_state[{i}]", x[i].tolist(), "the state x0 must be finite", what="simulate")
    err = np.abs(np.linalg.norm(x[:, QUATERNION], axis=1) - 1.0)
    if np.any(err > _QUAT_TOL):
        i = int(np.argmax(err))
        q = x[i, QUATERNION]
        raise InputError(f"initial_state[{i}] quaternion", q.tolist(),
                         f"x0[6:10] = q_B^E must be a unit quaternion (norm {np.linalg.norm(q):.6g}, "
                         f"tolerance {_QUAT_TOL:g})", what="simulate")
    return x


def _check_models(controller, sensor, actuator, disturbances, options) -> None:
    """Types of the models of :func:`simulate` (a wrong object would fail deep in the loop)."""
    for name, obj, cls in (("sensor", sensor, SensorModel), ("actuator", actuator, ActuatorModel),
                           ("disturbances", disturbances, Disturbances), ("options", options, SimOptions)):
        if not isinstance(obj, cls):
            raise InputError(name, type(obj).__name__, f"must be a {cls.__name__}", what="simulate")
    if not all(hasattr(controller, a) for a in ("kind", "period", "command", "initial_state")):
        raise InputError("controller", type(controller).__name__,
                         "must be a controller (kind, period, command, initial_state; spinlin.sim.controllers)",
                         what="simulate")
    check_real("simulate", "controller.period", controller.period, low=0.0, strict=True, unit="s")


def _plant_steps(duration, dt: float) -> int:
    """Plant steps of a run of ``duration`` [s]: a whole number >= 1 of steps ``dt`` (else InputError)."""
    check_real("simulate", "duration", duration, low=0.0, strict=True, unit="s")
    ratio = duration / dt
    n = round(ratio)
    if n < 1:
        raise InputError("duration", duration, f"must be at least one plant step dt = {dt:g} s", what="simulate")
    if abs(ratio - n) > 1e-9 * n:
        raise InputError("duration", duration, f"must be a whole number of plant steps dt = {dt:g} s "
                         f"(it is {ratio:.10g} steps; a run is not rounded to a longer one)", what="simulate")
    return n


def record_bytes(n: int, n_steps: int, rec_every: int, kind: str, record_measured: bool) -> int:
    """Bytes of the recorded arrays of a run (what :attr:`SimOptions.max_record_bytes` bounds).

    Parameters
    ----------
    n : int
        Members.
    n_steps, rec_every : int
        Plant steps of the run and plant steps per record.
    kind : {'fixed-axis', 'swashplateless'}
        Command width 1 or 3.
    record_measured : bool
        Whether ``y`` is recorded.

    Returns
    -------
    int
        ``8 T (1 + N (14 (1 + record_measured) + 2 nc))`` with ``T = n_steps // rec_every + 1`` records
        (float64 ``t``, ``x``, ``y``, ``cmd``, ``applied``).
    """
    nc = 1 if kind == "fixed-axis" else 3
    n_rec = n_steps // rec_every + 1
    return 8 * n_rec * (1 + n * (N_STATES * (2 if record_measured else 1) + 2 * nc))


def _check_memory(run: Run, limit: float, duration: float) -> None:
    need = record_bytes(run.n, run.n_steps, run.rec_every, run.kind, run.record_measured)
    if need > limit:
        per = (need // (8 * run.n_rec) - 1) // run.n
        raise InputError("duration", duration, f"the records would take {need / 2**30:.3g} GiB ({run.n_rec} records "
                         f"x {run.n} member(s) x {per} floats), over SimOptions.max_record_bytes = "
                         f"{limit / 2**30:.3g} GiB: shorten the run, record less often (record_every), "
                         "drop y (record_measured=False) or raise max_record_bytes", what="simulate")


def _random_source(rng, n: int, needed: bool):
    """The Generator or :class:`BlockRNG` of ``rng`` (int seed >= 0, Generator, sequence of Generators, None)."""
    if isinstance(rng, (bool, np.bool_)):
        raise InputError("rng", rng, "must be a numpy Generator, an int seed >= 0 or a sequence of Generators",
                         what="simulate")
    if isinstance(rng, (int, np.integer)):
        if rng < 0:
            raise InputError("rng", int(rng), "an int seed must be >= 0", what="simulate")
        return np.random.default_rng(int(rng))
    if isinstance(rng, (list, tuple)):
        return BlockRNG(rng, n)
    if rng is None:
        if needed:
            raise InputError("rng", None, "noise or disturbances are on; pass rng= (a seeded numpy Generator or an "
                             "int seed)", what="simulate")
        return np.random.default_rng(0)
    if not isinstance(rng, (np.random.Generator, BlockRNG)):
        raise InputError("rng", type(rng).__name__, "must be a numpy Generator, an int seed >= 0 or a sequence of "
                         "Generators", what="simulate")
    return rng


def prepare(vehicles, controller, initial_state, duration, rng, sensor, actuator, disturbances,
             options: SimOptions) -> Run:
    """Validate the arguments of :func:`simulate` and derive the batch parameters and step counts.

    Every check is O(1) or O(N) (members), none per step: the loop itself does not check again.
    """
    _check_models(controller, sensor, actuator, disturbances, options)
    x = _batch_states(initial_state)
    N = x.shape[0]
    if isinstance(vehicles, Vehicle):
        vlist = [vehicles]
        params = ModelParams.from_vehicle(vehicles)
    else:
        try:
            vlist = [] if isinstance(vehicles, (str, bytes)) else list(vehicles)
        except TypeError:
            vlist = []
        if not vlist:
            raise InputError("vehicles", type(vehicles).__name__, "must be a Vehicle or a sequence of N Vehicles",
                             what="simulate")
        bad = [i for i, v in enumerate(vlist) if not isinstance(v, Vehicle)]
        if bad:
            raise InputError(f"vehicles[{bad[0]}]", type(vlist[bad[0]]).__name__, "must be a Vehicle",
                             what="simulate")
        if len(vlist) != N:
            raise InputError("vehicles", f"{len(vlist)} vehicles", f"must be one per initial state ({N})",
                             what="simulate")
        params = ModelParams.from_vehicles(vlist)
    if controller.kind != params.kind:
        raise InputError("controller.kind", controller.kind, f"must match the plant's kind {params.kind!r}",
                         what="simulate")
    dt = options.dt
    ratio = controller.period / dt
    every = round(ratio)
    if every < 1 or abs(ratio - every) > 1e-9 * max(ratio, 1):
        raise InputError("controller.period", controller.period, f"is not a multiple of dt = {dt} s",
                         what="simulate")
    n_steps = _plant_steps(duration, dt)
    rng = _random_source(rng, N, sensor.noisy or actuator.sigma > 0 or disturbances.active)
    run = Run(x0=x, params=params, limits=ActuatorLimits.of(vlist, params.k_f), rng=rng,
              pulses=disturbances.pulses(N), dt=dt, every=every, rec_every=options.record_every or every,
              n_steps=n_steps, record_measured=options.record_measured)
    _check_memory(run, options.max_record_bytes, duration)
    return run
