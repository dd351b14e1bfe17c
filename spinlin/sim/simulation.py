"""Closed-loop simulation engine (SPEC §2, §5-§7).

Fixed-step plant integration (RK4 by default; explicit Euler variants for the
reference-code cross-validation), controller sampled at its own period with
zero-order hold, sensor model (white Gaussian noise per channel, spin-angle error
BernardesThesis (9.21)), actuator model (motor lag in the plant, thrust limits or
swashplate limits, actuator noise Zhang2019 (50)) and disturbances
(:mod:`spinlin.model.noise`).  ``N`` vehicles (possibly with different parameters)
advance in one vectorised loop; each member ends with an :class:`ExitStatus`, never
an exception.

:func:`simulate` runs in four parts: :func:`spinlin.sim.request.prepare` validates the
request (every argument, once, before the first step) and derives the step counts; each
control period measures (:meth:`SensorModel.measure`), commands and actuates
(:meth:`ActuatorModel.apply`, plus the controller's own clamp flags); between commands and
records, :meth:`Disturbances.sample` draws the disturbances and a backend
(:func:`_kernel_backend`, compiled, or :func:`_numpy_backend`, the reference) advances the
plant; :class:`_Recorder` keeps the records.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError
from ..model.attitude import middle_normal_vector, tilt_angle, zyz_angles
from ..model.dynamics import state_derivative
from ..model.noise import ActuatorLimits, ActuatorModel, BlockRNG, Disturbances, SensorModel
from ..model.rotations import quat_to_rotmat
from ..model.state import MOTOR, N_STATES, POSITION, QUATERNION, RATES, VELOCITY
from ..model.vehicle import Vehicle
from .controllers.base import clamp_flags
from .kernels import HAVE_NUMBA, KernelParams, advance
from .request import MAX_RECORD_BYTES, Run, SimOptions, prepare, record_bytes

__all__ = ["ExitStatus", "SensorModel", "ActuatorModel", "ActuatorLimits", "Disturbances", "SimOptions", "SimResult",
           "BlockRNG", "MAX_RECORD_BYTES", "record_bytes", "simulate"]


class ExitStatus(enum.IntEnum):
    """How a batch member's run ended (the integer codes of :attr:`SimResult.status`)."""

    COMPLETED = 0
    DIVERGED = 1  #: NaN/Inf in the state
    LEFT_RADIUS = 2  #: farther than ``SimOptions.exit_radius`` from the origin
    OVER_SPIN = 3  #: body rate above ``SimOptions.max_rate``


@dataclass(frozen=True, eq=False)
class SimResult:
    """Recorded trajectories (leading batch axis ``N``).

    The state arrays are labelled through properties (views of ``x``, layout
    :mod:`spinlin.model.state`): :attr:`position`, :attr:`velocity`, :attr:`quaternion`,
    :attr:`rates` and :attr:`motor_force`.

    Attributes
    ----------
    t : ndarray (T,)
        Record times [s].
    x, y : ndarray (N, T, 14)
        True and measured states (``y`` is None unless ``SimOptions.record_measured``).
    cmd : ndarray (N, T, nc)
        Controller commands (``f_com`` or ``alpha, beta, Omega``).
    applied : ndarray (N, T, nc)
        Commands after noise and limits (what the plant received).
    status : ndarray (N,) of int
        :class:`ExitStatus` codes (an IntEnum, so ``res.status == ExitStatus.COMPLETED`` is a
        bool array and ``ExitStatus(int(res.status[i])).name`` names member ``i``'s ending).
    t_end : ndarray (N,)
        Time at which each member stopped [s]; its records after ``t_end`` are NaN.
    saturation_count : ndarray (N,)
        Control periods in which a limit was active (actuator limits, or the
        controller's own clamps when it reports them via ``saturation_flags``).
    n_control_steps : int
    kind : str
        'fixed-axis' or 'swashplateless'.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    cmd: np.ndarray
    applied: np.ndarray
    status: np.ndarray
    t_end: np.ndarray
    saturation_count: np.ndarray
    n_control_steps: int
    kind: str

    @property
    def position(self) -> np.ndarray:
        """``s^E`` [m], (N, T, 3)."""
        return self.x[..., POSITION]

    @property
    def velocity(self) -> np.ndarray:
        """``v^E`` [m/s], (N, T, 3)."""
        return self.x[..., VELOCITY]

    @property
    def quaternion(self) -> np.ndarray:
        """``q_B^E`` [-] (scalar first), (N, T, 4)."""
        return self.x[..., QUATERNION]

    @property
    def rates(self) -> np.ndarray:
        """Body rates ``omega^B`` [rad/s], (N, T, 3)."""
        return self.x[..., RATES]

    @property
    def motor_force(self) -> np.ndarray:
        """Motor force state ``f_P`` [N], (N, T)."""
        return self.x[..., MOTOR]

    @property
    def completed(self) -> np.ndarray:
        """Members that ran to the end (``status == ExitStatus.COMPLETED``), (N,) bool."""
        return self.status == ExitStatus.COMPLETED

    @property
    def saturation_frequency(self) -> np.ndarray:
        """Fraction of control periods with an active limit, per member."""
        return self.saturation_count / max(self.n_control_steps, 1)

    def m(self) -> np.ndarray:
        """Middle normal vector (Bernardes2023 (54)), (N, T, 3)."""
        return middle_normal_vector(self.quaternion)

    def zyz(self) -> np.ndarray:
        """Precession, nutation, spin (Bernardes2023 (89), (91)) [rad], (N, T, 3)."""
        return zyz_angles(self.quaternion)

    def tilt(self) -> np.ndarray:
        """Angle between body z and z_E [rad], (N, T)."""
        return tilt_angle(self.quaternion)

    def to_cl(self, hover) -> np.ndarray:
        """States in the C/L frames of ``hover`` (Zhang2019 (32) + df, :class:`spinlin.model.state.CL`), (N, T, 13)."""
        from ..analysis.frames import to_cl

        return to_cl(hover, self.x, self.t)

    def as_arrays(self) -> dict:
        """Dict of arrays for ``np.savez``."""
        out = {"t": self.t, "x": self.x, "cmd": self.cmd, "applied": self.applied,
               "status": self.status.astype(int), "t_end": self.t_end, "saturation_count": self.saturation_count,
               "n_control_steps": np.array(self.n_control_steps)}
        if self.y is not None:
            out["y"] = self.y
        return out


def simulate(
    vehicles: Vehicle | Sequence[Vehicle],
    controller,
    initial_state: np.ndarray,
    duration: float,
    *,
    rng: np.random.Generator | int | None = None,
    sensor: SensorModel = SensorModel(),
    actuator: ActuatorModel = ActuatorModel(),
    disturbances: Disturbances = Disturbances(),
    options: SimOptions = SimOptions(),
    progress: bool = False,
    backend: str = "auto",
) -> SimResult:
    """Simulate ``N`` vehicles in closed loop with ``controller``.

    Parameters
    ----------
    vehicles : Vehicle or sequence of N Vehicles
        Plant(s); one vehicle is shared by all initial states.
    controller : Controller
        See :mod:`spinlin.sim.controllers` (period must be a multiple of ``options.dt``).
    initial_state : ndarray, shape (14,) or (N, 14)
        ``(s^E [m], v^E [m/s], q_B^E, omega^B [rad/s], f_P [N])`` (:mod:`spinlin.model.state`).
    duration : float
        Simulated time [s]: a whole number of plant steps ``options.dt`` (within ``1e-9``
        relative), so the run stops exactly at ``duration``; shorter than one step, or between two
        steps, is refused rather than rounded (``t_end = duration`` for a member that completes).
    rng : numpy.random.Generator, int, or sequence of Generators
        Source of every random draw (required when any noise or disturbance is on); a
        sequence of ``G`` generators gives each contiguous block of ``N / G`` members its
        own stream (:class:`BlockRNG`).
    sensor, actuator, disturbances, options
        Models (defaults: ideal sensor and actuator with limits, no disturbance, RK4 at 1 ms).
    progress : bool
        Show a tqdm progress bar (if tqdm is installed).
    backend : {'auto', 'numpy'}
        'auto' uses the compiled kernel (:mod:`spinlin.sim.kernels`) when numba is
        available; 'numpy' forces the reference numpy integrator.

    Returns
    -------
    SimResult

    Raises
    ------
    InputError
        (a ``ValueError``; every check is done before the first step, O(1) or O(N)) An initial
        state of the wrong shape, not finite or with a quaternion that is not of unit norm (a zero
        quaternion included); vehicle counts or kinds that do not match; a duration that is not
        a whole number >= 1 of plant steps; a controller period that is not a multiple of
        ``options.dt``; noise without ``rng`` or a negative int seed; models of the wrong type;
        recorded arrays larger than ``options.max_record_bytes`` (the message gives the
        estimate, :func:`record_bytes`); an unknown backend.
    """
    if backend not in ("auto", "numpy"):
        raise InputError("backend", backend, "must be 'auto' or 'numpy'", what="simulate")
    run = prepare(vehicles, controller, initial_state, duration, rng, sensor, actuator, disturbances, options)
    step = _kernel_backend(run, options) if HAVE_NUMBA and backend != "numpy" else _numpy_backend(run, options)
    return _closed_loop(run, controller, sensor, actuator, disturbances, step, progress)


#: ``step(x, u, tau, force, active, n_sub) -> (x, code, steps)``: advance the active members by
#: ``n_sub`` plant steps with the held input ``u``; ``code`` (N,) are :class:`ExitStatus` values of
#: the members that stopped (0: still running), ``steps`` the plant steps they took.
Backend = Callable[..., tuple]


def _kernel_backend(run: Run, options: SimOptions) -> Backend:
    """The compiled plant kernel :func:`spinlin.sim.kernels.advance` (advances ``x`` in place)."""
    kp = KernelParams(run.params, run.n)

    def step(x, u, tau, force, active, n_sub):
        code, steps = advance(kp, x, u, tau, force, active, n_sub, run.dt, options.integrator, options.gravity_mirror,
                              exit_radius=options.exit_radius_or_inf, max_rate=options.max_rate_or_inf)
        return x, code, steps

    return step


def _numpy_backend(run: Run, options: SimOptions) -> Backend:
    """The reference integrator on :func:`spinlin.model.dynamics.state_derivative` (one numpy step at a time)."""

    def deriv(xx, uu, tau, force):
        return state_derivative(run.params, xx, uu, tau_ext=tau, force_ext=force, gravity_mirror=options.gravity_mirror)

    def step(x, u, tau, force, active, n_sub):
        code = np.zeros(x.shape[0], dtype=np.int64)
        steps = np.full(x.shape[0], n_sub)
        for j in range(n_sub):
            running = active & (code == 0)
            if not running.any():
                break
            x_new = _step(deriv, x, u, None if tau is None else tau[j], None if force is None else force[j],
                          run.dt, options.integrator)
            c = _exit_codes(x_new, options)
            hit = running & (c != 0)
            code[hit] = c[hit]
            steps[hit] = j + 1
            ok = running & (c == 0)
            x = np.where(ok[:, None], x_new, x)  # stopped members keep their last valid state
        return x, code, steps

    return step


def _exit_codes(x: np.ndarray, options: SimOptions) -> np.ndarray:
    """:class:`ExitStatus` code per member of the states ``x`` (N, 14) (0: may continue)."""
    finite = np.all(np.isfinite(x), axis=1)
    xs = np.where(finite[:, None], x, 0.0)
    left = np.sum(xs[:, POSITION] ** 2, axis=1) > options.exit_radius_or_inf ** 2
    over = np.sum(xs[:, RATES] ** 2, axis=1) > options.max_rate_or_inf ** 2
    return np.where(~finite, ExitStatus.DIVERGED, np.where(left, ExitStatus.LEFT_RADIUS,
                    np.where(over, ExitStatus.OVER_SPIN, ExitStatus.COMPLETED)))


class _Recorder:
    """True and measured states, commands and applied inputs every ``rec_every`` plant steps."""

    def __init__(self, run: Run):
        N, T = run.n, run.n_rec
        self.x = np.full((N, T, N_STATES), np.nan)
        self.y = np.full((N, T, N_STATES), np.nan) if run.record_measured else None
        self.cmd = np.full((N, T, run.nc), np.nan)
        self.applied = np.full((N, T, run.nc), np.nan)
        self.t = np.arange(T) * run.rec_every * run.dt

    def store(self, j: int, x, y, cmd, applied):
        """Record ``j``."""
        self.x[:, j] = x
        if self.y is not None:
            self.y[:, j] = y
        self.cmd[:, j] = cmd
        self.applied[:, j] = applied

    def blank_after(self, t_end: np.ndarray, dt: float):
        """Records after a member stopped at ``t_end`` [s] become NaN."""
        after = self.t[None, :] > t_end[:, None] + 0.5 * dt
        for arr in (self.x, self.y, self.cmd, self.applied):
            if arr is not None:
                arr[after] = np.nan


def _chunk_starts(run: Run, progress: bool):
    """Plant steps at which a command or a record is due (optionally under a tqdm bar)."""
    ks = range(0, run.n_steps + 1, run.chunk)
    if progress:
        try:
            from tqdm import tqdm

            ks = tqdm(ks, desc="simulate", unit="chunk", mininterval=0.5)
        except ImportError:  # pragma: no cover
            pass
    return ks


def _closed_loop(run: Run, controller, sensor: SensorModel, actuator: ActuatorModel, disturbances: Disturbances,
                 step: Backend, progress: bool) -> SimResult:
    """The sampled-data loop: measure, command and actuate each control period, record, advance the plant."""
    N, dt, n_steps = run.n, run.dt, run.n_steps
    x = run.x0.copy()  # the kernel backend advances it in place
    rec = _Recorder(run)
    status = np.full(N, ExitStatus.COMPLETED, dtype=int)
    t_end = np.full(N, n_steps * dt)
    sat_count = np.zeros(N, dtype=int)
    active = np.ones(N, dtype=bool)
    cstate = controller.initial_state(N)
    prev_dir = np.zeros((N, 2))
    u = cmd = applied = y = None
    n_ctrl = 0
    with np.errstate(all="ignore"):
        for k in _chunk_starts(run, progress):
            t = k * dt
            if k % run.every == 0:
                y = sensor.measure(x, t, run.rng)
                cmd, cstate = controller.command(t, y, cstate)
                cmd = np.asarray(cmd, dtype=float).reshape(N, run.nc)
                u, applied, sat, prev_dir = actuator.apply(cmd, run.limits, prev_dir, run.rng)
                own = clamp_flags(controller, cstate)
                if own is not None:
                    sat = sat | own
                if k < n_steps:
                    sat_count += sat & active
                    n_ctrl += 1
            if k % run.rec_every == 0:
                rec.store(k // run.rec_every, x, y, cmd, applied)
            if k == n_steps:
                break
            n_sub = min(run.chunk, n_steps - k)
            tau, force = disturbances.sample(k, n_sub, N, dt, run.rng, run.pulses)
            if force is not None:
                force = disturbances.inertial_forces(force, x)
            x, code, steps = step(x, u, tau, force, active, n_sub)
            hit = active & (code != 0)
            if hit.any():
                status[hit] = code[hit]
                t_end[hit] = t + steps[hit] * dt
                active &= ~hit
    rec.blank_after(t_end, dt)
    return SimResult(t=rec.t, x=rec.x, y=rec.y, cmd=rec.cmd, applied=rec.applied, status=status, t_end=t_end,
                     saturation_count=sat_count, n_control_steps=n_ctrl, kind=run.kind)


def _normalize_q(x):
    x[:, QUATERNION] /= np.linalg.norm(x[:, QUATERNION], axis=1, keepdims=True)
    return x


def _step(deriv, x, u, tau, force, dt, integrator):
    """One plant step of ``dt`` [s] with the numpy model ``deriv(x, u, tau, force)``."""
    if integrator == "rk4":
        k1 = deriv(x, u, tau, force)
        k2 = deriv(x + 0.5 * dt * k1, u, tau, force)
        k3 = deriv(x + 0.5 * dt * k2, u, tau, force)
        k4 = deriv(x + dt * k3, u, tau, force)
        return _normalize_q(x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))
    d = deriv(x, u, tau, force)
    if integrator == "euler":
        return _normalize_q(x + dt * d)
    # 'euler-body': Bernardes2023 (86)-(87): Euler on the body-frame velocity
    #   v_B+ = v_B + dt (F/m + g_B - w x v_B),  s+ = s + dt R(q_k) v_B
    R = quat_to_rotmat(x[:, QUATERNION])
    v_B = np.einsum("nji,nj->ni", R, x[:, VELOCITY])
    a_E = d[:, VELOCITY]
    a_B = np.einsum("nji,nj->ni", R, a_E)  # (R^T a_E) = F/m + g_B (+ mirrored gravity when asked)
    w = x[:, RATES]
    v_B_new = v_B + dt * (a_B - np.cross(w, v_B))  # d(v_B)/dt = R^T a_E - w x v_B
    out = x + dt * d
    out[:, POSITION] = x[:, POSITION] + dt * np.einsum("nij,nj->ni", R, v_B)
    out = _normalize_q(out)
    R_new = quat_to_rotmat(out[:, QUATERNION])
    out[:, VELOCITY] = np.einsum("nij,nj->ni", R_new, v_B_new)
    return out
