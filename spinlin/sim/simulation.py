"""Closed-loop simulation engine (SPEC §2, §5-§7).

Fixed-step plant integration (RK4 by default; explicit Euler variants for the
reference-code cross-validation), controller sampled at its own period with
zero-order hold, sensor model (white Gaussian noise per channel, spin-angle error
BernardesThesis (9.21)), actuator model (motor lag in the plant, thrust limits or
swashplate limits, actuator noise Zhang2019 (50)) and disturbances.  ``N``
vehicles (possibly with different parameters) advance in one vectorised loop;
each member ends with an :class:`ExitStatus`, never an exception.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..model.actuation import thrust_vector_to_actuator
from ..model.attitude import apply_spin_error, middle_normal_vector, tilt_angle, zyz_angles
from ..model.dynamics import ModelParams, state_derivative
from .kernels import HAVE_NUMBA, KernelParams, advance
from ..model.rotations import quat_mul, quat_to_rotmat
from ..model.vehicle import GRAVITY, Vehicle

__all__ = ["ExitStatus", "SensorModel", "ActuatorModel", "Disturbances", "SimOptions", "SimResult", "BlockRNG",
           "simulate"]


class ExitStatus(enum.IntEnum):
    """How a batch member's run ended."""

    COMPLETED = 0
    DIVERGED = 1  #: NaN/Inf in the state
    LEFT_RADIUS = 2  #: farther than ``SimOptions.exit_radius`` from the origin
    OVER_SPIN = 3  #: body rate above ``SimOptions.max_rate``


@dataclass(frozen=True)
class SensorModel:
    """Measurement model: white Gaussian noise per channel and a spin-angle error.

    Parameters
    ----------
    sigma_position : float
        Position noise [m] (each axis).
    sigma_velocity : float
        Velocity noise [m/s].
    sigma_attitude : float
        Attitude noise [rad]: a small body-axis rotation ``exp(dtheta/2)``, ``dtheta ~ N(0, sigma^2 I)``.
    sigma_rates : float
        Body-rate noise [rad/s].
    sigma_motor : float
        Motor-force noise [N].
    spin_error : float
        Constant spin-angle error ``psi_0`` [rad], ``q' = q (x) q_psi`` (BernardesThesis (9.21)).
    spin_drift : float
        Drift rate of the spin error [rad/s] (BernardesThesis Sim. 4: 25 deg/s).
    """

    sigma_position: float = 0.0
    sigma_velocity: float = 0.0
    sigma_attitude: float = 0.0
    sigma_rates: float = 0.0
    sigma_motor: float = 0.0
    spin_error: float = 0.0
    spin_drift: float = 0.0

    def __post_init__(self):
        for k in ("sigma_position", "sigma_velocity", "sigma_attitude", "sigma_rates", "sigma_motor"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"SensorModel.{k} = {v!r} must be finite and >= 0")

    @property
    def noisy(self) -> bool:
        return any(getattr(self, k) > 0 for k in ("sigma_position", "sigma_velocity", "sigma_attitude",
                                                  "sigma_rates", "sigma_motor"))

    def psi(self, t: float) -> float:
        """Spin-angle error at time ``t`` [rad]."""
        return self.spin_error + self.spin_drift * t

    def measure(self, x: np.ndarray, t: float, rng: np.random.Generator) -> np.ndarray:
        """Measured 14-state of the true states ``x`` (n, 14)."""
        y = x.copy()
        n = x.shape[0]
        if self.sigma_position > 0:
            y[:, 0:3] += self.sigma_position * rng.standard_normal((n, 3))
        if self.sigma_velocity > 0:
            y[:, 3:6] += self.sigma_velocity * rng.standard_normal((n, 3))
        if self.sigma_attitude > 0:
            dq = np.empty((n, 4))
            dq[:, 0] = 1.0
            dq[:, 1:] = (0.5 * self.sigma_attitude) * rng.standard_normal((n, 3))
            dq /= np.sqrt(np.sum(dq * dq, axis=1))[:, None]
            y[:, 6:10] = quat_mul(y[:, 6:10], dq)
        if self.sigma_rates > 0:
            y[:, 10:13] += self.sigma_rates * rng.standard_normal((n, 3))
        if self.sigma_motor > 0:
            y[:, 13] += self.sigma_motor * rng.standard_normal(n)
        psi = self.psi(t)
        if psi != 0.0:
            y[:, 6:10] = apply_spin_error(y[:, 6:10], np.full(n, psi))
        return y


@dataclass(frozen=True)
class ActuatorModel:
    """Actuator model.

    Parameters
    ----------
    sigma : float
        Additive white actuator noise [N] on the thrust (fixed-axis, Zhang2019 (50)) or on
        each thrust-vector component in B (swashplateless), drawn once per control period and
        added before the limits (the true input saturates, as in the covariance analysis).
    saturate : bool
        Apply thrust limits ``[f_min, f_max]`` (fixed-axis) or ``alpha <= alpha_max`` and
        the rotor-speed band (swashplateless).
    direction_delay : int
        Apply the swashplate direction ``(alpha, beta)`` this many commands late
        (SPEC §7 item 3: 1 in the reference code).
    """

    sigma: float = 0.0
    saturate: bool = True
    direction_delay: int = 0

    def __post_init__(self):
        if not (np.isfinite(self.sigma) and self.sigma >= 0):
            raise ValueError(f"ActuatorModel.sigma = {self.sigma!r} must be finite and >= 0 N")
        if self.direction_delay not in (0, 1):
            raise ValueError(f"ActuatorModel.direction_delay = {self.direction_delay!r} must be 0 or 1")


@dataclass(frozen=True)
class Disturbances:
    """External disturbances.

    Parameters
    ----------
    torque_max : float
        Random torque each plant step, uniform in ``[-torque_max, torque_max]`` per body
        axis [N m] (Bernardes2023 Sim. 2: "random torques of up to 0.09 N m").
    torque_sigma : float
        Gaussian random torque per axis [N m].
    force_sigma : float
        Gaussian random force per axis in E [N].
    impulses : tuple of (t [s], torque_B (3,) or (N, 3) [N m], duration [s])
        Torque pulses (Bernardes2023 Sim. 2: magnitudes up to 26 N m); an (N, 3) torque gives
        each member of a batch its own pulse (Monte Carlo over pulse directions and sizes).
    """

    torque_max: float = 0.0
    torque_sigma: float = 0.0
    force_sigma: float = 0.0
    impulses: tuple = ()

    @property
    def active(self) -> bool:
        return self.torque_max > 0 or self.torque_sigma > 0 or self.force_sigma > 0 or bool(self.impulses)


@dataclass(frozen=True)
class SimOptions:
    """Integrator and exit options.

    Parameters
    ----------
    dt : float
        Plant step [s] (default 1e-3; the controller period must be a multiple).
    integrator : {'rk4', 'euler', 'euler-body'}
        'euler-body' is the reference code's explicit Euler with body-frame velocity
        (Bernardes2023 (86)-(87), SPEC §7 item 3).
    gravity_mirror : bool
        SPEC §7 item 2 (reference code only).
    exit_radius : float
        A member farther than this from the origin stops with ``LEFT_RADIUS`` [m].
    max_rate : float
        A member with ``|omega| >`` this stops with ``OVER_SPIN`` [rad/s].
    record_every : int, optional
        Record every this many plant steps (default: one control period).  Memory is
        ``N x T x 14`` floats per recorded array: use a coarser record for big batches.
    record_measured : bool
        Also record the measured states ``y`` (doubles the memory).
    """

    dt: float = 1e-3
    integrator: str = "rk4"
    gravity_mirror: bool = False
    exit_radius: float = np.inf
    max_rate: float = np.inf
    record_every: int | None = None
    record_measured: bool = True

    def __post_init__(self):
        if self.record_every is not None and not (isinstance(self.record_every, (int, np.integer)) and self.record_every >= 1):
            raise ValueError(f"SimOptions.record_every = {self.record_every!r} must be an integer >= 1")
        if not (self.dt > 0 and np.isfinite(self.dt)):
            raise ValueError(f"SimOptions.dt = {self.dt!r} must be > 0 s")
        if self.integrator not in ("rk4", "euler", "euler-body"):
            raise ValueError(f"SimOptions.integrator = {self.integrator!r} must be 'rk4', 'euler' or 'euler-body'")


@dataclass(frozen=True, eq=False)
class SimResult:
    """Recorded trajectories (leading batch axis ``N``).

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
    status : ndarray (N,) of ExitStatus
    t_end : ndarray (N,)
        Time at which each member stopped [s]; its records after ``t_end`` are NaN.
    saturation_count : ndarray (N,)
        Control periods in which a limit was active (actuator limits, or the
        controller's own clamps when it reports them via ``saturation_flags``).
    n_control_steps : int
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
    def saturation_frequency(self) -> np.ndarray:
        """Fraction of control periods with an active limit, per member."""
        return self.saturation_count / max(self.n_control_steps, 1)

    def m(self) -> np.ndarray:
        """Middle normal vector (Bernardes2023 (54)), (N, T, 3)."""
        return middle_normal_vector(self.x[..., 6:10])

    def zyz(self) -> np.ndarray:
        """Precession, nutation, spin (Bernardes2023 (89), (91)) [rad], (N, T, 3)."""
        return zyz_angles(self.x[..., 6:10])

    def tilt(self) -> np.ndarray:
        """Angle between body z and z_E [rad], (N, T)."""
        return tilt_angle(self.x[..., 6:10])

    def to_cl(self, hover) -> np.ndarray:
        """States in the C/L frames of ``hover`` (Zhang2019 (32) + df), (N, T, 13)."""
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


class BlockRNG:
    """Independent random streams for contiguous blocks of batch members.

    ``BlockRNG(generators, n)``: member block ``b`` (``n / len(generators)`` members) draws
    from ``generators[b]`` only, so a block's trajectories do not depend on which other
    blocks share the batch (design sweeps group several points in one simulation while
    every point keeps its own seed).  Draws have the member axis first (``(n, ...)``) or
    second (``(steps, n, ...)``).
    """

    def __init__(self, generators, n: int):
        self.gens = list(generators)
        if not self.gens or n % len(self.gens):
            raise ValueError(f"BlockRNG: {n} members cannot be split into {len(self.gens)} equal blocks")
        self.n = n
        self.per = n // len(self.gens)

    def _draw(self, method, shape, *args):
        axis = 0 if shape[0] == self.n else 1
        if shape[axis] != self.n:
            raise ValueError(f"BlockRNG: shape {shape} has no member axis of length {self.n}")
        sub = list(shape)
        sub[axis] = self.per
        return np.concatenate([getattr(g, method)(*args, size=tuple(sub)) for g in self.gens], axis=axis)

    def standard_normal(self, shape):
        shape = (shape,) if np.isscalar(shape) else tuple(shape)
        return self._draw("standard_normal", shape)

    def uniform(self, low, high, shape):
        return self._draw("uniform", tuple(shape), low, high)


def _swash_thrust(params: ModelParams, band_lo, band_hi, alpha_max, cmd, prev_dir, act: ActuatorModel, noise):
    """Swashplate actuator: noise on the commanded thrust vector, then the limits (as Zhang2019 (50):
    the true input is command + noise, and it is the true input that saturates)."""
    alpha, beta, rotor = cmd[:, 0], cmd[:, 1], cmd[:, 2]
    if noise is not None:
        r0 = np.stack([np.sin(alpha) * np.cos(beta), np.sin(alpha) * np.sin(beta), np.cos(alpha)], axis=-1)
        F_true = (params.k_f * rotor**2)[..., None] * r0 + noise
        alpha, beta, rotor = np.moveaxis(thrust_vector_to_actuator(F_true, params.k_f), -1, 0)
    sat = np.zeros(cmd.shape[0], dtype=bool)
    if act.saturate:
        a_c = np.clip(alpha, 0.0, alpha_max)
        r_c = np.clip(rotor, band_lo, band_hi)
        sat = (a_c != alpha) | (r_c != rotor)
        alpha, rotor = a_c, r_c
    if act.direction_delay:
        use_a, use_b = prev_dir[:, 0], prev_dir[:, 1]
    else:
        use_a, use_b = alpha, beta
    r = np.stack([np.sin(use_a) * np.cos(use_b), np.sin(use_a) * np.sin(use_b), np.cos(use_a)], axis=-1)
    F = (params.k_f * rotor**2)[..., None] * r
    applied = np.stack([use_a, use_b, rotor], axis=-1)
    return F, applied, sat, np.stack([alpha, beta], axis=-1)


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
        ``(s^E [m], v^E [m/s], q_B^E, omega^B [rad/s], f_P [N])``.
    duration : float
        [s].
    rng : numpy.random.Generator, int, or sequence of Generators
        Source of every random draw; a sequence of ``G`` generators gives each contiguous
        block of ``N / G`` members its own stream (:class:`BlockRNG`).
        Source of every random draw (required when any noise or disturbance is on).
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
    """
    x = np.array(initial_state, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != 14:
        raise ValueError(f"simulate: initial_state must have shape (14,) or (N, 14), got {np.shape(initial_state)}")
    N = x.shape[0]
    if isinstance(vehicles, Vehicle):
        vlist = [vehicles]
        params = ModelParams.from_vehicle(vehicles)
    else:
        vlist = list(vehicles)
        if len(vlist) != N:
            raise ValueError(f"simulate: {len(vlist)} vehicles but {N} initial states")
        params = ModelParams.from_vehicles(vlist)
    kind = params.kind
    if controller.kind != kind:
        raise ValueError(f"simulate: controller is for {controller.kind!r} vehicles, plant is {kind!r}")
    if not (duration > 0 and np.isfinite(duration)):
        raise ValueError(f"simulate: duration = {duration!r} must be > 0 s")
    dt = options.dt
    ratio = controller.period / dt
    every = int(round(ratio))
    if every < 1 or abs(ratio - every) > 1e-9 * max(ratio, 1):
        raise ValueError(f"simulate: controller period {controller.period} s is not a multiple of dt = {dt} s")
    needs_rng = sensor.noisy or actuator.sigma > 0 or disturbances.active
    if isinstance(rng, (int, np.integer)):
        rng = np.random.default_rng(int(rng))
    elif isinstance(rng, (list, tuple)):
        rng = BlockRNG(rng, N)
    if rng is None:
        if needs_rng:
            raise ValueError("simulate: noise or disturbances are on; pass rng= (a seeded numpy Generator or an int seed)")
        rng = np.random.default_rng(0)
    n_steps = int(round(duration / dt))
    rec_every = options.record_every or every
    n_rec = n_steps // rec_every + 1
    nc = 1 if kind == "fixed-axis" else 3

    # per-member limits
    mass = np.array([v.mass for v in vlist]) if len(vlist) > 1 else np.array([vlist[0].mass])
    k_f = np.array([v.k_f for v in vlist]) if len(vlist) > 1 else np.array([vlist[0].k_f])
    if kind == "fixed-axis":
        f_lo = np.array([v.f_min for v in vlist])
        f_hi = np.array([v.f_max for v in vlist])
    else:
        omega_h = np.sqrt(mass * GRAVITY / k_f)
        band = np.array([v.rotor_speed_band for v in vlist])
        band_lo, band_hi = band[:, 0] * omega_h, band[:, 1] * omega_h
        alpha_max = np.array([v.alpha_max for v in vlist])

    X = np.full((N, n_rec, 14), np.nan)
    Y = np.full((N, n_rec, 14), np.nan) if options.record_measured else None
    CMD = np.full((N, n_rec, nc), np.nan)
    APP = np.full((N, n_rec, nc), np.nan)
    status = np.full(N, ExitStatus.COMPLETED, dtype=object)
    t_end = np.full(N, n_steps * dt)
    sat_count = np.zeros(N, dtype=int)
    active = np.ones(N, dtype=bool)
    cstate = controller.initial_state(N)
    prev_dir = np.zeros((N, 2))
    u = None
    cmd = applied = y = None
    n_ctrl = 0
    impulses = [(float(t0), np.asarray(tq, dtype=float), float(d)) for t0, tq, d in disturbances.impulses]
    for t0, tq, d in impulses:
        if tq.shape not in ((3,), (N, 3)):
            raise ValueError(f"Disturbances.impulses: torque of shape {tq.shape} at t = {t0} s must be (3,) or "
                             f"({N}, 3) N m")

    chunk = math.gcd(every, rec_every)
    use_kernel = HAVE_NUMBA and backend != "numpy"
    kp = KernelParams(params, N) if use_kernel else None

    def deriv(xx, uu, tau, force):
        return state_derivative(params, xx, uu, tau_ext=tau, force_ext=force, gravity_mirror=options.gravity_mirror)

    def disturbance_block(k0, n):
        """Torques (n, N, 3) [N m] and forces (n, N, 3) [N] for plant steps k0 .. k0+n-1."""
        if not disturbances.active:
            return None, None
        tau = np.zeros((n, N, 3))
        if disturbances.torque_max > 0:
            tau += rng.uniform(-disturbances.torque_max, disturbances.torque_max, (n, N, 3))
        if disturbances.torque_sigma > 0:
            tau += disturbances.torque_sigma * rng.standard_normal((n, N, 3))
        if impulses:
            tt = (k0 + np.arange(n)) * dt
            for t0, tq, d in impulses:
                on = (tt >= t0 - 1e-12) & (tt < t0 + d - 1e-12)
                tau[on] += tq
        force = disturbances.force_sigma * rng.standard_normal((n, N, 3)) if disturbances.force_sigma > 0 else None
        return tau, force

    ks = range(0, n_steps + 1, chunk)
    if progress:
        try:
            from tqdm import tqdm

            ks = tqdm(ks, desc="simulate", unit="chunk", mininterval=0.5)
        except ImportError:  # pragma: no cover
            pass
    with np.errstate(all="ignore"):
        for k in ks:
            t = k * dt
            if k % every == 0:
                y = sensor.measure(x, t, rng)
                cmd, cstate = controller.command(t, y, cstate)
                cmd = np.asarray(cmd, dtype=float).reshape(N, nc)
                noise = rng.standard_normal((N, 1 if kind == "fixed-axis" else 3)) * actuator.sigma if actuator.sigma > 0 else None
                if kind == "fixed-axis":
                    f = cmd[:, 0] + (noise[:, 0] if noise is not None else 0.0)
                    if actuator.saturate:
                        fc = np.clip(f, f_lo, f_hi)
                        sat = fc != f
                        f = fc
                    else:
                        sat = np.zeros(N, dtype=bool)
                    u = f[:, None]
                    applied = u
                else:
                    u, applied, sat, new_dir = _swash_thrust(params, band_lo, band_hi, alpha_max, cmd, prev_dir,
                                                             actuator, noise)
                    prev_dir = new_dir
                flags = getattr(controller, "saturation_flags", None)
                if flags is not None:
                    sat = sat | np.asarray(flags(cstate), dtype=bool)
                if k < n_steps:
                    sat_count += sat & active
                    n_ctrl += 1
            if k % rec_every == 0:
                j = k // rec_every
                X[:, j] = x
                if Y is not None:
                    Y[:, j] = y
                CMD[:, j] = cmd
                APP[:, j] = applied
            if k == n_steps:
                break
            n_sub = min(chunk, n_steps - k)
            tau, force = disturbance_block(k, n_sub)
            if use_kernel:
                code, steps = advance(kp, x, u, tau, force, active, n_sub, dt, options.integrator,
                                      options.gravity_mirror, exit_radius=options.exit_radius,
                                      max_rate=options.max_rate)
            else:
                code = np.zeros(N, dtype=np.int64)
                steps = np.full(N, n_sub)
                for j in range(n_sub):
                    run = active & (code == 0)
                    if not run.any():
                        break
                    x_new = _step(deriv, x, u, None if tau is None else tau[j], None if force is None else force[j],
                                  dt, options.integrator, params, options.gravity_mirror)
                    finite = np.all(np.isfinite(x_new), axis=1)
                    xs = np.where(finite[:, None], x_new, 0.0)
                    c = np.where(~finite, 1, np.where(np.sum(xs[:, 0:3] ** 2, axis=1) > options.exit_radius ** 2, 2,
                                 np.where(np.sum(xs[:, 10:13] ** 2, axis=1) > options.max_rate ** 2, 3, 0)))
                    hit = run & (c != 0)
                    code[hit] = c[hit]
                    steps[hit] = j + 1
                    ok = run & (c == 0)
                    x = np.where(ok[:, None], x_new, x)  # stopped members keep their last valid state
            hit = active & (code != 0)
            if hit.any():
                status[hit] = np.array([ExitStatus(int(cc)) for cc in code[hit]], dtype=object)
                t_end[hit] = t + steps[hit] * dt
                active &= ~hit
    t_rec = np.arange(n_rec) * rec_every * dt
    after = t_rec[None, :] > t_end[:, None] + 0.5 * dt  # records after a member stopped are NaN
    for arr in (X, Y, CMD, APP):
        if arr is not None:
            arr[after] = np.nan
    return SimResult(t=t_rec, x=X, y=Y, cmd=CMD, applied=APP,
                     status=np.array([ExitStatus(int(s)) for s in status]), t_end=t_end,
                     saturation_count=sat_count, n_control_steps=n_ctrl, kind=kind)


def _normalize_q(x):
    x[:, 6:10] /= np.linalg.norm(x[:, 6:10], axis=1, keepdims=True)
    return x


def _step(deriv, x, u, tau, force, dt, integrator, params, gravity_mirror):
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
    R = quat_to_rotmat(x[:, 6:10])
    v_B = np.einsum("nji,nj->ni", R, x[:, 3:6])
    a_E = d[:, 3:6]
    a_B = np.einsum("nji,nj->ni", R, a_E)  # (R^T a_E) = F/m + g_B (+ mirrored gravity when asked)
    w = x[:, 10:13]
    v_B_new = v_B + dt * (a_B - np.cross(w, v_B))  # d(v_B)/dt = R^T a_E - w x v_B
    out = x + dt * d
    out[:, 0:3] = x[:, 0:3] + dt * np.einsum("nij,nj->ni", R, v_B)
    out = _normalize_q(out)
    R_new = quat_to_rotmat(out[:, 6:10])
    out[:, 3:6] = np.einsum("nij,nj->ni", R_new, v_B_new)
    return out
