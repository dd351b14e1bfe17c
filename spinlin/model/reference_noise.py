"""The reference simulator's noise models, seeded (SPEC §7; :mod:`spinlin.model.reference_yaml`).

The public Bernardes2023 simulator (``Simulator/monospinner.py`` of
``evbernardes/monospinner_simulator``, commit ``c8cc03ed``) draws its noise from the unseeded
global ``numpy.random``; spinlin draws the same distributions from a seeded generator
(``numpy.random.default_rng(seed)``), so a run is repeatable but not the simulator's own draw:

* ``noise_random = [a, b]``: every step a torque ``a (2U - 1)`` on the body x and y axes (z: 0)
  and a force ``b (2U - 1)`` on each body axis, ``U ~ uniform[0, 1)``;
* ``noise_impulses = [a, b]``, ``number_impulses``: at the samples
  ``linspace(0, N - 1, number_impulses).astype(int)`` one step of torque ``a (2U - 1)`` (x, y)
  and force ``b (2U - 1)`` (x, y, z), drawn once before the run; the step into sample ``k`` uses
  entry ``k``, so the impulse at sample 0 is never applied (as in the code);
* ``noise_measures = [a, b]``: measured rates ``omega + a (2U - 1)`` per axis; measured attitude
  ``normalize(q + b u)`` with ``u`` a uniformly random unit quaternion (the code's
  ``quaternionic.array.random(normalize=1)``: four standard normals, normalised), i.e. *not* a
  uniform box;
* ``drift_angle_init_deg``, ``drift_rate_rads``: the spin-angle measurement error ``q' = q (x) q_psi``,
  ``psi = psi_0 + rate t`` (BernardesThesis (9.21); :class:`~spinlin.model.noise.SensorModel`).

The code's forces act at the main-body origin (the joint), ``body_origin_z`` above the CoM along
body z (``Delta_m/m``, Bernardes2023 (18)); in spinlin's CoM form a force ``f^B`` there is the
same force at the CoM plus the torque ``body_origin_z e_z x f^B``, which :class:`ReferenceDisturbances`
adds.  The force is in body axes: the simulator turns it into E with the attitude at the start of
each plant step (:meth:`ReferenceDisturbances.inertial_forces`), exact when the backend advances
one plant step per call (the reference configuration: controller and records every step).

Order of the draws: the impulses when the run is built, then per control step the measurement
(rates, then attitude) and per plant step the disturbance (torque, then force).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .noise import Disturbances, SensorModel, check_real
from .rotations import quat_to_rotmat
from .state import QUATERNION, RATES

__all__ = ["ReferenceSensor", "ReferenceDisturbances", "draw_impulses"]


@dataclass(frozen=True)
class ReferenceSensor(SensorModel):
    """The reference simulator's measurement noise (uniform rates, random-unit-quaternion attitude).

    Parameters
    ----------
    rate_bound : float
        Rate noise uniform in ``[-rate_bound, rate_bound)`` per body axis [rad/s] (``noise_measures[0]``).
    quaternion_noise : float
        Size of the uniformly random unit quaternion added to ``q`` before normalisation [-]
        (``noise_measures[1]``).
    spin_error, spin_drift
        As :class:`~spinlin.model.noise.SensorModel` [rad], [rad/s] (``drift_angle_init_deg``,
        ``drift_rate_rads``); the Gaussian sigmas of the base class are available but unused by the
        reference configuration.

    Notes
    -----
    The code measures ``normalize((q + b u) (x) q_psi)``; spinlin applies the spin error first and
    adds ``b u'`` after.  ``u' = u (x) q_psi`` is again uniform on the unit sphere of quaternions
    (right multiplication by a unit quaternion is an isometry), so the two have the same distribution.
    """

    rate_bound: float = 0.0
    quaternion_noise: float = 0.0

    def __post_init__(self):
        super().__post_init__()
        check_real("ReferenceSensor", "rate_bound", self.rate_bound, low=0.0, unit="rad/s")
        check_real("ReferenceSensor", "quaternion_noise", self.quaternion_noise, low=0.0)

    @property
    def noisy(self) -> bool:
        """Whether any channel draws random numbers (then the simulator needs an ``rng``)."""
        return super().noisy or self.rate_bound > 0 or self.quaternion_noise > 0

    def measure(self, x: np.ndarray, t: float, rng) -> np.ndarray:
        """Measured 14-states of ``x`` (n, 14) at time ``t`` [s]: base model, then rates, then attitude."""
        y = super().measure(x, t, rng)
        n = x.shape[0]
        if self.rate_bound > 0:
            y[:, RATES] += rng.uniform(-self.rate_bound, self.rate_bound, (n, 3))
        if self.quaternion_noise > 0:
            u = rng.standard_normal((n, 4))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            qn = y[:, QUATERNION] + self.quaternion_noise * u
            y[:, QUATERNION] = qn / np.linalg.norm(qn, axis=1, keepdims=True)
        return y


def draw_impulses(rng, n_impulses: int, torque: float, force: float) -> tuple[np.ndarray, np.ndarray]:
    """Impulse torques (x, y; z = 0) [N m] and forces [N] in body axes, as the code draws them once.

    Parameters
    ----------
    rng : numpy.random.Generator
    n_impulses : int
        ``number_impulses``.
    torque, force : float
        ``noise_impulses`` bounds [N m], [N].

    Returns
    -------
    (torques, forces) : ndarray (n_impulses, 3) each
        ``torque (2U - 1)`` on x, y (two draws per impulse) and ``force (2U - 1)`` on x, y, z.
    """
    t_xy = 2.0 * rng.uniform(0.0, 1.0, (n_impulses, 2)) - 1.0
    f = 2.0 * rng.uniform(0.0, 1.0, (n_impulses, 3)) - 1.0
    return torque * np.column_stack([t_xy, np.zeros(n_impulses)]), force * f


@dataclass(frozen=True, eq=False)
class ReferenceDisturbances(Disturbances):
    """The reference simulator's per-step noise and one-step impulses (body axes, at the main-body origin).

    Parameters
    ----------
    torque_bound : float
        Per-step torque uniform in ``[-torque_bound, torque_bound)`` on body x and y [N m] (``noise_random[0]``).
    force_bound : float
        Per-step force uniform in ``[-force_bound, force_bound)`` on each body axis [N] (``noise_random[1]``).
    impulse_steps : tuple of int
        Plant steps ``k`` (from ``x_k`` to ``x_{k+1}``) that carry an impulse: the code's sample minus 1.
    impulse_torques, impulse_forces : ndarray (len(impulse_steps), 3)
        Their torques [N m] and forces [N] in B (:func:`draw_impulses`).
    lever : float
        Height of the force's point of application above the CoM on body z [m]
        (``Vehicle.body_origin_z``); adds the torque ``lever e_z x f^B``.

    Raises
    ------
    InputError
        A negative bound, impulse arrays of the wrong shape, a step < 0.
    """

    torque_bound: float = 0.0
    force_bound: float = 0.0
    impulse_steps: tuple = ()
    impulse_torques: np.ndarray | None = None
    impulse_forces: np.ndarray | None = None
    lever: float = 0.0

    def __post_init__(self):
        super().__post_init__()
        what = "ReferenceDisturbances"
        check_real(what, "torque_bound", self.torque_bound, low=0.0, unit="N m")
        check_real(what, "force_bound", self.force_bound, low=0.0, unit="N")
        check_real(what, "lever", self.lever, unit="m")
        steps = tuple(int(k) for k in self.impulse_steps)
        if any(k < 0 for k in steps):
            raise InputError("impulse_steps", list(steps), "plant steps must be >= 0", what=what)
        object.__setattr__(self, "impulse_steps", steps)
        for name in ("impulse_torques", "impulse_forces"):
            a = np.zeros((len(steps), 3)) if getattr(self, name) is None else np.array(getattr(self, name), float)
            if a.shape != (len(steps), 3) or not np.all(np.isfinite(a)):
                raise InputError(name, f"array of shape {a.shape}", f"must be finite of shape ({len(steps)}, 3)",
                                 what=what)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def active(self) -> bool:
        """Whether any disturbance is on (then the simulator needs an ``rng``)."""
        return super().active or self.torque_bound > 0 or self.force_bound > 0 or bool(self.impulse_steps)

    def sample(self, k0: int, n_sub: int, n: int, dt: float, rng, pulses) -> tuple:
        """Torques in B [N m] (at the CoM) and forces in B [N], (n_sub, n, 3) each, for steps ``k0 ..``.

        The base model's disturbances (none in the reference configuration) come first; the forces
        are turned into E by :meth:`inertial_forces`.
        """
        tau0, force0 = super().sample(k0, n_sub, n, dt, rng, pulses)
        if force0 is not None:
            raise InputError("force_sigma", self.force_sigma, "must be 0: ReferenceDisturbances forces are in B",
                             what="ReferenceDisturbances")
        tau = np.zeros((n_sub, n, 3)) if tau0 is None else tau0
        force = np.zeros((n_sub, n, 3))
        if self.torque_bound > 0:
            tau[..., :2] += rng.uniform(-self.torque_bound, self.torque_bound, (n_sub, n, 2))
        if self.force_bound > 0:
            force += rng.uniform(-self.force_bound, self.force_bound, (n_sub, n, 3))
        for j, k in enumerate(self.impulse_steps):
            if k0 <= k < k0 + n_sub:
                tau[k - k0] += self.impulse_torques[j]
                force[k - k0] += self.impulse_forces[j]
        tau[..., 0] -= self.lever * force[..., 1]  # lever e_z x f = lever (-f_y, f_x, 0)
        tau[..., 1] += self.lever * force[..., 0]
        return tau, force

    def inertial_forces(self, force: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The body-axis forces of :meth:`sample` in E, ``R(q) f^B`` with the attitude of ``x`` (n, 14).

        Raises
        ------
        InputError
            More than one plant step per call (the attitude would be held over several steps).
        """
        if force.shape[0] != 1:
            raise InputError("n_sub", force.shape[0], "ReferenceDisturbances needs one plant step per backend call "
                             "(controller and records every plant step)", what="ReferenceDisturbances")
        R = quat_to_rotmat(x[:, QUATERNION])
        return np.einsum("nij,snj->sni", R, force)
