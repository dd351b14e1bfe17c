"""Noise, sensor, actuator and disturbance models (SPEC §5-§7).

:class:`NoiseModel` is the one place where the SPEC §5 noise sigmas are typed: the covariance
analysis of Zhang2019 (47)-(54) (:mod:`spinlin.analysis.saturation`) reads them, and
:meth:`NoiseModel.sensor` / :meth:`NoiseModel.actuator` give the simulator's models of the same
noise.

:class:`SensorModel` turns true states into measurements (white Gaussian noise per
channel, spin-angle error BernardesThesis (9.21)); :class:`ActuatorModel` turns
controller commands into the plant input (actuator noise Zhang2019 (50), thrust or
swashplate limits, the reference code's one-command direction delay) using the batch's
:class:`ActuatorLimits`; :class:`Disturbances` draws torques and forces per plant step;
:class:`BlockRNG` gives blocks of batch members independent random streams.  All are used
by :func:`spinlin.sim.simulation.simulate` (and importable from :mod:`spinlin.sim.simulation`).
They are pure data plus the per-step maps, so they sit in the model layer beside the vehicle.

Every field is checked when a model is built (construction is O(1), the per-step maps do not
check again): a value of the wrong type, a non-finite number, a negative sigma or size, or an
impulse of the wrong shape raises :class:`spinlin.errors.InputError` (a ``ValueError``) naming
the class and the field, e.g. ``SensorModel field 'spin_error' = nan: must be finite``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import InputError
from .actuation import thrust_vector_to_actuator
from .attitude import apply_spin_error
from .rotations import quat_mul
from .state import MOTOR, POSITION, QUATERNION, RATES, VELOCITY
from .vehicle import Vehicle

__all__ = ["NoiseModel", "MEASURED_STATES", "SensorModel", "ActuatorModel", "ActuatorLimits", "Disturbances",
           "BlockRNG"]

_SIGMAS = ("sigma_position", "sigma_velocity", "sigma_attitude", "sigma_rates", "sigma_motor")


#: Names of the measured states of Zhang2019 (48) (every state of the largest design model but the
#: velocities); :meth:`NoiseModel.meas_sigma` keys its dictionary by them.
MEASURED_STATES = ("s_x", "s_y", "s_z", "phi", "theta", "p", "q", "r", "f_P")
_SIGMA_FIELDS = ("sigma_position", "sigma_attitude", "sigma_rates", "sigma_motor", "sigma_actuator")


def check_real(what: str, field: str, value, *, low: float | None = None, strict: bool = False,
               allow_inf: bool = False, unit: str = "") -> None:
    """Raise :class:`~spinlin.errors.InputError` unless ``value`` is a real number within its rule.

    Parameters
    ----------
    what, field : str
        Owner and field named in the message (``"SensorModel field 'spin_error' = nan: must be finite"``).
    value : object
        A Python or numpy real number (bools and other types are refused).
    low : float, optional
        Lower bound, ``value >= low`` (``> low`` if ``strict``).
    allow_inf : bool
        Accept ``+-inf`` (NaN never).
    unit : str
        Unit of ``low`` in the message.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(field, value, "must be a real number", what=what)
    if math.isnan(value) or (math.isinf(value) and not allow_inf):
        raise InputError(field, value, "must be finite", what=what)
    if low is not None and (value <= low if strict else value < low):
        raise InputError(field, value, f"must be {'>' if strict else '>='} {low:g}{' ' + unit if unit else ''}",
                         what=what)


@dataclass(frozen=True)
class NoiseModel:
    """Noise standard deviations of SPEC §5 (the paper's measured values are unpublished).

    The one place where the SPEC §5 defaults are typed.  The simulation's sensor and actuator
    models of these sigmas are :meth:`sensor` and :meth:`actuator`, the Kalman filter's
    measurement sigmas :meth:`meas_sigma`.

    Parameters
    ----------
    sigma_position : float
        [m] (default 1 mm).
    sigma_attitude : float
        Roll/pitch [rad] (default 0.5 deg).
    sigma_rates : float
        Body rates [rad/s] (default 0.02).
    sigma_motor : float
        Motor force [N] (default 0.01).
    sigma_actuator : float
        Actuator noise [N] (default 0.1), Zhang2019 (50).
    """

    sigma_position: float = 1e-3
    sigma_attitude: float = float(np.radians(0.5))
    sigma_rates: float = 0.02
    sigma_motor: float = 0.01
    sigma_actuator: float = 0.1

    def __post_init__(self):
        for k in _SIGMA_FIELDS:
            check_real("NoiseModel", k, getattr(self, k), low=0.0, strict=True)

    def sigma_of(self, state: str) -> float:
        """Measurement sigma of a state name (units of the state)."""
        if state.startswith("s_"):
            return self.sigma_position
        if state in ("phi", "theta", "psi"):
            return self.sigma_attitude
        if state in ("p", "q", "r"):
            return self.sigma_rates
        if state == "f_P" or (state.startswith("f_P") and state[3:].isdigit()):  # f_P<k>: multicopter propeller k
            return self.sigma_motor
        raise ValueError(f"NoiseModel: no measurement noise for state {state!r}")

    def meas_sigma(self, states: Sequence[str] = MEASURED_STATES) -> dict[str, float]:
        """Measurement sigmas by state name, Zhang2019 (47)-(48).

        Parameters
        ----------
        states : sequence of str
            Linear-model state names (default :data:`MEASURED_STATES`); e.g.
            ``spinlin.analysis.estimation.measured_states(model)``.

        Returns
        -------
        dict
            ``{name: sigma}`` in the units of each state ([m], [rad], [rad/s], [N]), the form
            :class:`spinlin.sim.controllers.DiscreteLQRKalman` takes.
        """
        return {s: self.sigma_of(s) for s in states}

    def scaled(self, factor: float) -> "NoiseModel":
        """Every sigma multiplied by ``factor`` [-] (> 0)."""
        return NoiseModel(**{k: getattr(self, k) * factor for k in _SIGMA_FIELDS})

    def as_dict(self) -> dict:
        """The five sigmas by field name (SI units)."""
        return {k: getattr(self, k) for k in _SIGMA_FIELDS}

    def sensor(self, **changes) -> "SensorModel":
        """The measurement noise as a :class:`SensorModel` for the simulator.

        Parameters
        ----------
        **changes
            Further :class:`SensorModel` fields, e.g. ``spin_error`` [rad], ``spin_drift`` [rad/s].

        Returns
        -------
        SensorModel
            Position [m], roll/pitch attitude [rad], body-rate [rad/s] and motor-force [N] sigmas
            of this model; the velocity is not measured (Zhang2019 (48)): ``sigma_velocity = 0``.
        """
        return SensorModel(sigma_position=self.sigma_position, sigma_attitude=self.sigma_attitude,
                           sigma_rates=self.sigma_rates, sigma_motor=self.sigma_motor, **changes)

    def actuator(self, **changes) -> "ActuatorModel":
        """The actuator noise as an :class:`ActuatorModel` for the simulator.

        Parameters
        ----------
        **changes
            Further :class:`ActuatorModel` fields, e.g. ``direction_delay`` (SPEC §7 item 3).

        Returns
        -------
        ActuatorModel
            ``sigma = sigma_actuator`` [N], the additive thrust noise of Zhang2019 (50).
        """
        return ActuatorModel(sigma=self.sigma_actuator, **changes)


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
        for k in _SIGMAS:
            check_real("SensorModel", k, getattr(self, k), low=0.0)
        for k in ("spin_error", "spin_drift"):
            check_real("SensorModel", k, getattr(self, k))

    @property
    def noisy(self) -> bool:
        """Whether any channel has noise (then the simulator needs an ``rng``)."""
        return any(getattr(self, k) > 0 for k in _SIGMAS)

    def psi(self, t: float) -> float:
        """Spin-angle error at time ``t`` [s], in [rad]."""
        return self.spin_error + self.spin_drift * t

    def measure(self, x: np.ndarray, t: float, rng: np.random.Generator) -> np.ndarray:
        """Measured 14-states of the true states ``x`` (n, 14) at time ``t`` [s].

        Draws, in this order and only for the channels with noise: position, velocity,
        attitude, rates, motor force; then applies the spin-angle error ``psi(t)``.
        """
        y = x.copy()
        n = x.shape[0]
        if self.sigma_position > 0:
            y[:, POSITION] += self.sigma_position * rng.standard_normal((n, 3))
        if self.sigma_velocity > 0:
            y[:, VELOCITY] += self.sigma_velocity * rng.standard_normal((n, 3))
        if self.sigma_attitude > 0:
            dq = np.empty((n, 4))
            dq[:, 0] = 1.0
            dq[:, 1:] = (0.5 * self.sigma_attitude) * rng.standard_normal((n, 3))
            dq /= np.sqrt(np.sum(dq * dq, axis=1))[:, None]
            y[:, QUATERNION] = quat_mul(y[:, QUATERNION], dq)
        if self.sigma_rates > 0:
            y[:, RATES] += self.sigma_rates * rng.standard_normal((n, 3))
        if self.sigma_motor > 0:
            y[:, MOTOR] += self.sigma_motor * rng.standard_normal(n)
        psi = self.psi(t)
        if psi != 0.0:
            y[:, QUATERNION] = apply_spin_error(y[:, QUATERNION], np.full(n, psi))
        return y


@dataclass(frozen=True, eq=False)
class ActuatorLimits:
    """Per-member actuator limits of a batch (built by :meth:`of`).

    Attributes
    ----------
    kind : str
        'fixed-axis' or 'swashplateless'.
    k_f : float or ndarray (N,)
        Thrust coefficient [N s^2] (``ModelParams.k_f`` of the batch).
    lower, upper : ndarray (N,)
        Thrust band ``[f_min, f_max]`` [N] (fixed-axis) or rotor-speed band
        ``rotor_speed_band * sqrt(m g / k_f)`` [rad/s] (swashplateless).
    alpha_max : ndarray (N,) or None
        Swashplate tilt limit [rad] (swashplateless only).
    """

    kind: str
    k_f: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    alpha_max: np.ndarray | None = None

    @classmethod
    def of(cls, vehicles: Sequence[Vehicle], k_f) -> "ActuatorLimits":
        """Limits of the batch ``vehicles`` (one vehicle or N), thrust coefficient ``k_f`` [N s^2]."""
        vlist = list(vehicles)
        kind = vlist[0].kind
        if kind == "fixed-axis":
            return cls(kind, k_f, np.array([v.f_min for v in vlist]), np.array([v.f_max for v in vlist]))
        omega_h = np.array([v.hover_rotor_speed for v in vlist])
        band = np.array([v.rotor_speed_band for v in vlist])
        return cls(kind, k_f, band[:, 0] * omega_h, band[:, 1] * omega_h, np.array([v.alpha_max for v in vlist]))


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
        check_real("ActuatorModel", "sigma", self.sigma, low=0.0, unit="N")
        if not isinstance(self.saturate, (bool, np.bool_)):
            raise InputError("saturate", self.saturate, "must be True or False", what="ActuatorModel")
        d = self.direction_delay
        if isinstance(d, (bool, np.bool_)) or not isinstance(d, (int, np.integer)) or d not in (0, 1):
            raise InputError("direction_delay", self.direction_delay, "must be the integer 0 or 1",
                             what="ActuatorModel")

    def apply(self, cmd: np.ndarray, limits: ActuatorLimits, prev_dir: np.ndarray, rng):
        """Plant input for the commands ``cmd`` of one control period.

        Parameters
        ----------
        cmd : ndarray (N, 1) or (N, 3)
            ``f_com`` [N] (fixed-axis) or ``(alpha [rad], beta [rad], rotor speed [rad/s])``.
        limits : ActuatorLimits
        prev_dir : ndarray (N, 2)
            Swashplate direction ``(alpha, beta)`` [rad] of the previous command (used with
            ``direction_delay``; unused for fixed-axis vehicles).
        rng : numpy.random.Generator or BlockRNG
            Source of the actuator noise (drawn only when ``sigma > 0``).

        Returns
        -------
        u : ndarray (N, 1) or (N, 3)
            Input of :func:`spinlin.model.dynamics.state_derivative`: thrust [N] or thrust vector in B [N].
        applied : ndarray (N, 1) or (N, 3)
            The command the plant received, in the units of ``cmd``.
        saturated : ndarray (N,) of bool
            Members whose input a limit changed.
        direction : ndarray (N, 2)
            ``(alpha, beta)`` [rad] of this command (the next call's ``prev_dir``).
        """
        n = cmd.shape[0]
        fixed = limits.kind == "fixed-axis"
        noise = rng.standard_normal((n, 1 if fixed else 3)) * self.sigma if self.sigma > 0 else None
        if not fixed:
            return self._swashplate(cmd, limits, prev_dir, noise)
        f = cmd[:, 0] + (noise[:, 0] if noise is not None else 0.0)
        if self.saturate:
            fc = np.clip(f, limits.lower, limits.upper)
            sat = fc != f
            f = fc
        else:
            sat = np.zeros(n, dtype=bool)
        u = f[:, None]
        return u, u, sat, prev_dir

    def _swashplate(self, cmd, limits: ActuatorLimits, prev_dir, noise):
        """Swashplate: noise on the commanded thrust vector, then the limits (as Zhang2019 (50):
        the true input is command + noise, and it is the true input that saturates)."""
        k_f = limits.k_f
        alpha, beta, rotor = cmd[:, 0], cmd[:, 1], cmd[:, 2]
        if noise is not None:
            r0 = np.stack([np.sin(alpha) * np.cos(beta), np.sin(alpha) * np.sin(beta), np.cos(alpha)], axis=-1)
            F_true = (k_f * rotor**2)[..., None] * r0 + noise
            alpha, beta, rotor = np.moveaxis(thrust_vector_to_actuator(F_true, k_f), -1, 0)
        sat = np.zeros(cmd.shape[0], dtype=bool)
        if self.saturate:
            a_c = np.clip(alpha, 0.0, limits.alpha_max)
            r_c = np.clip(rotor, limits.lower, limits.upper)
            sat = (a_c != alpha) | (r_c != rotor)
            alpha, rotor = a_c, r_c
        if self.direction_delay:
            use_a, use_b = prev_dir[:, 0], prev_dir[:, 1]
        else:
            use_a, use_b = alpha, beta
        r = np.stack([np.sin(use_a) * np.cos(use_b), np.sin(use_a) * np.sin(use_b), np.cos(use_a)], axis=-1)
        F = (k_f * rotor**2)[..., None] * r
        applied = np.stack([use_a, use_b, rotor], axis=-1)
        return F, applied, sat, np.stack([alpha, beta], axis=-1)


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
        A list is stored as a tuple.

    Raises
    ------
    InputError
        A size or sigma that is not a finite number >= 0; an impulse that is not a triple, with a
        non-finite start, a duration <= 0, or a torque that is not finite of shape (3,) or (m, 3).
    """

    torque_max: float = 0.0
    torque_sigma: float = 0.0
    force_sigma: float = 0.0
    impulses: tuple = ()

    def __post_init__(self):
        for k in ("torque_max", "torque_sigma", "force_sigma"):
            check_real("Disturbances", k, getattr(self, k), low=0.0, unit="N m" if k != "force_sigma" else "N")
        imp = self.impulses
        if isinstance(imp, (str, bytes, np.ndarray)) or not isinstance(imp, (tuple, list)):
            raise InputError("impulses", imp, "must be a tuple of (t [s], torque [N m], duration [s])",
                             what="Disturbances")
        for i, item in enumerate(imp):
            _check_impulse(i, item)
        object.__setattr__(self, "impulses", tuple(imp))

    @property
    def active(self) -> bool:
        """Whether any disturbance is on (then the simulator needs an ``rng``)."""
        return self.torque_max > 0 or self.torque_sigma > 0 or self.force_sigma > 0 or bool(self.impulses)

    def pulses(self, n: int) -> list[tuple[float, np.ndarray, float]]:
        """The impulses as ``(t0 [s], torque [N m] (3,) or (n, 3), duration [s])``, checked for ``n`` members.

        Raises
        ------
        InputError
            An ``(m, 3)`` torque with ``m != n`` (field ``impulses[i]``).
        """
        out = [(float(t0), np.asarray(tq, dtype=float), float(d)) for t0, tq, d in self.impulses]
        for i, (t0, tq, _) in enumerate(out):
            if tq.shape not in ((3,), (n, 3)):
                raise InputError(f"impulses[{i}]", f"torque of shape {tq.shape} at t = {t0:g} s",
                                 f"the torque must be (3,) or ({n}, 3) N m for {n} members", what="Disturbances")
        return out

    def sample(self, k0: int, n_sub: int, n: int, dt: float, rng, pulses) -> tuple:
        """Torques in B [N m] and forces in E [N], each (n_sub, n, 3) or None, for plant steps ``k0 .. k0 + n_sub - 1``.

        Parameters
        ----------
        k0, n_sub : int
            First plant step and number of steps.
        n : int
            Members.
        dt : float
            Plant step [s].
        rng : numpy.random.Generator or BlockRNG
            Draws (uniform torques, Gaussian torques, Gaussian forces, in this order).
        pulses : list
            :meth:`pulses` of this model.

        Returns
        -------
        (tau, force) : ndarray (n_sub, n, 3) or None each
            ``(None, None)`` when no disturbance is on; ``force`` is None without ``force_sigma``.
        """
        if not self.active:
            return None, None
        tau = np.zeros((n_sub, n, 3))
        if self.torque_max > 0:
            tau += rng.uniform(-self.torque_max, self.torque_max, (n_sub, n, 3))
        if self.torque_sigma > 0:
            tau += self.torque_sigma * rng.standard_normal((n_sub, n, 3))
        if pulses:
            tt = (k0 + np.arange(n_sub)) * dt
            for t0, tq, d in pulses:
                on = (tt >= t0 - 1e-12) & (tt < t0 + d - 1e-12)
                tau[on] += tq
        force = self.force_sigma * rng.standard_normal((n_sub, n, 3)) if self.force_sigma > 0 else None
        return tau, force

    def inertial_forces(self, force: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The forces of :meth:`sample` in E [N], given the states ``x`` (n, 14) at the start of the call.

        They are drawn in E already, so this returns ``force``; a model that draws its forces in
        body axes (:class:`spinlin.model.reference_noise.ReferenceDisturbances`) rotates them here.
        """
        return force


def _check_impulse(i: int, item) -> None:
    """Raise :class:`InputError` unless ``item`` is finite ``(t0 [s], torque (3,)/(m, 3) [N m], duration [s] > 0)``."""
    field = f"impulses[{i}]"
    if isinstance(item, (str, bytes)) or not isinstance(item, (tuple, list)) or len(item) != 3:
        raise InputError(field, item, "must be (t [s], torque [N m], duration [s])", what="Disturbances")
    t0, tq, d = item
    check_real("Disturbances", f"{field} t", t0)
    check_real("Disturbances", f"{field} duration", d, low=0.0, strict=True, unit="s")
    try:
        a = np.asarray(tq, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{field} torque", tq, "must be an array of numbers [N m]", what="Disturbances") from None
    if a.ndim not in (1, 2) or a.shape[-1] != 3 or a.size == 0:
        raise InputError(f"{field} torque", f"array of shape {a.shape}", "must have shape (3,) or (N, 3) N m",
                         what="Disturbances")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{field} torque", "non-finite entries", "must be finite N m", what="Disturbances")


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
            raise InputError("generators", f"{len(self.gens)} generators",
                             f"{n} members cannot be split into {len(self.gens)} equal blocks", what="BlockRNG")
        bad = [i for i, g in enumerate(self.gens) if not isinstance(g, np.random.Generator)]
        if bad:
            raise InputError(f"generators[{bad[0]}]", type(self.gens[bad[0]]).__name__,
                             "must be a numpy.random.Generator", what="BlockRNG")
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
        """Standard normal draws of ``shape`` (member axis first or second)."""
        shape = (shape,) if np.isscalar(shape) else tuple(shape)
        return self._draw("standard_normal", shape)

    def uniform(self, low, high, shape):
        """Uniform draws in ``[low, high)`` of ``shape`` (member axis first or second)."""
        return self._draw("uniform", tuple(shape), low, high)
