"""Controller wrappers for batch studies: several controllers in one batch, per-member spin-angle
errors (BernardesThesis (9.21)) and attitude goals for a regulator (rotated world frame).

They implement the :class:`~spinlin.sim.controllers.base.Controller` protocol, so a whole benchmark
grid (controllers x initial conditions x spin errors) advances in one :func:`spinlin.sim.simulation.simulate`
call; member ``i`` sees exactly what a separate run with its own controller would.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ...model.attitude import apply_spin_error
from ...model.rotations import quat_from_axis_angle, quat_mul, quat_to_rotmat
from ...model.state import POSITION, QUATERNION, VELOCITY
from .base import Controller, clamp_flags

__all__ = ["StackedController", "SpinErrorController", "GoalFrameController", "goal_frame_quaternion", "EffortMeter",
           "ReferenceController", "step_reference"]


class StackedController(Controller):
    """Several controllers for consecutive blocks of one simulated batch (same period and kind).

    Parameters
    ----------
    parts : sequence of (controller, n_members)
        Block ``k`` of ``n_members`` consecutive rows is driven by ``controller`` ``k``.

    Raises
    ------
    ValueError
        If the parts differ in ``period`` [s] or ``kind``, or the batch size does not match.
    """

    def __init__(self, parts):
        self.parts = [(c, int(k)) for c, k in parts]
        if not self.parts or any(k < 1 for _, k in self.parts):
            raise ValueError("StackedController: parts must be a non-empty list of (controller, n >= 1)")
        periods = {c.period for c, _ in self.parts}
        kinds = {c.kind for c, _ in self.parts}
        if len(periods) != 1 or len(kinds) != 1:
            raise ValueError(f"StackedController: all parts need the same period and kind, got periods "
                             f"{sorted(periods)} s and kinds {sorted(kinds)}")
        self.period = periods.pop()
        self.kind = kinds.pop()
        self.n = sum(k for _, k in self.parts)

    def initial_state(self, n):
        if n != self.n:
            raise ValueError(f"StackedController: built for {self.n} members, got {n}")
        return [c.initial_state(k) for c, k in self.parts]

    def command(self, t, y, state):
        out, new, i = [], [], 0
        for (c, k), s in zip(self.parts, state):
            cmd, s2 = c.command(t, y[i:i + k], s)
            out.append(np.asarray(cmd, dtype=float).reshape(k, -1))
            new.append(s2)
            i += k
        return np.concatenate(out, axis=0), new

    def saturation_flags(self, state) -> np.ndarray | None:
        """The parts' own clamp flags (see :class:`spinlin.sim.controllers.base.Controller`), stacked
        (parts without flags count as not clamped; None when no part reports any)."""
        flags = [clamp_flags(c, s) for (c, _), s in zip(self.parts, state)]
        if all(f is None for f in flags):
            return None
        return np.concatenate([np.zeros(k, dtype=bool) if f is None else f for (_, k), f in zip(self.parts, flags)])


class SpinErrorController(Controller):
    """Per-member spin-angle error ``psi_i + drift t`` on the measured attitude (BernardesThesis (9.21)).

    For one member this is exactly ``SensorModel(spin_error=psi, spin_drift=drift)``; the wrapper
    lets a whole psi sweep run as one batch.

    Parameters
    ----------
    inner : Controller
    psi : array_like (n,)
        Constant spin-angle error per member [rad].
    drift : float or array_like (n,)
        Drift rate of the error [rad/s], common or per member (thesis Sim. 4: 25 deg/s).
    """

    def __init__(self, inner, psi, drift: float = 0.0):
        self.inner = inner
        self.psi = np.atleast_1d(np.asarray(psi, dtype=float))
        d = np.asarray(drift, dtype=float)
        self.drift = float(d) if d.ndim == 0 else d  # a common rate or one per member
        self.period = inner.period
        self.kind = inner.kind

    def initial_state(self, n):
        if self.psi.size not in (1, n):
            raise ValueError(f"SpinErrorController: {self.psi.size} spin errors for {n} members")
        return self.inner.initial_state(n)

    def command(self, t, y, state):
        y = y.copy()
        y[:, QUATERNION] = apply_spin_error(y[:, QUATERNION], np.broadcast_to(self.psi + self.drift * t, (y.shape[0],)))
        return self.inner.command(t, y, state)

    def saturation_flags(self, state) -> np.ndarray | None:
        """The inner controller's own clamp flags (n,), or None when it reports none."""
        return clamp_flags(self.inner, state)


def goal_frame_quaternion(goal_E: np.ndarray) -> np.ndarray:
    """Quaternion of the smallest rotation ``R_g`` that takes the unit vector ``goal_E`` to ``e_z``.

    Parameters
    ----------
    goal_E : ndarray (3,)
        Goal body z-axis in E [-] (normalised here).  For ``goal_E = -e_z`` the rotation is
        about ``e_x`` by pi.

    Returns
    -------
    ndarray (4,)
        ``(w, x, y, z)``, scalar first, as in :mod:`spinlin.model.rotations`.
    """
    g = np.asarray(goal_E, dtype=float)
    g = g / np.linalg.norm(g)
    axis = np.cross(g, [0.0, 0.0, 1.0])
    s = np.linalg.norm(axis)
    angle = float(np.arctan2(s, g[2]))
    if s < 1e-12:
        return np.array([1.0, 0, 0, 0]) if g[2] > 0 else quat_from_axis_angle(np.array([1.0, 0, 0]), np.pi)
    return quat_from_axis_angle(axis / s, angle)


class GoalFrameController(Controller):
    """Make a hover regulator track a goal body axis by measuring in a rotated world frame.

    The measured state is expressed in the frame ``E'`` obtained by the smallest rotation that takes
    the goal axis ``n_bar(t)`` to ``e_z``: positions, velocities and the attitude are rotated, body
    rates and the rotor state are unchanged.  The attitude dynamics of the spinning vehicle do not
    depend on the direction of gravity (it acts at the centre of mass), so a regulator of the
    reduced attitude (e.g. the attitude-only LQR) then drives the body axis to ``n_bar``; the
    commands are body-frame quantities and need no rotation.  This is the LQR counterpart of the
    MNV goal ``m_bar`` (Bernardes2023 (54), (93)) used for the Table 3 waypoints.

    Parameters
    ----------
    inner : Controller
    goal : ndarray (3,) or callable t -> ndarray (3,)
        Goal body z-axis in E [-].
    """

    def __init__(self, inner, goal: np.ndarray | Callable[[float], np.ndarray]):
        self.inner = inner
        self.goal = goal
        self.period = inner.period
        self.kind = inner.kind

    def initial_state(self, n):
        return self.inner.initial_state(n)

    def command(self, t, y, state):
        g = np.asarray(self.goal(t) if callable(self.goal) else self.goal, dtype=float)
        key = g.tobytes()
        if getattr(self, "_key", None) != key:  # goals are piecewise constant: rotate once per goal
            self._key = key
            self._qg = goal_frame_quaternion(g)
            self._Rg = quat_to_rotmat(self._qg)
        qg, Rg = self._qg, self._Rg
        y = y.copy()
        y[:, POSITION] = y[:, POSITION] @ Rg.T
        y[:, VELOCITY] = y[:, VELOCITY] @ Rg.T
        y[:, QUATERNION] = quat_mul(np.broadcast_to(qg, y[:, QUATERNION].shape), y[:, QUATERNION])
        return self.inner.command(t, y, state)

    def saturation_flags(self, state) -> np.ndarray | None:
        """The inner controller's own clamp flags (n,), or None when it reports none."""
        return clamp_flags(self.inner, state)


class EffortMeter(Controller):
    """Accumulate the control effort of a swashplateless controller at every control period.

    From the command limited as the actuator limits it (``alpha <= alpha_max``, rotor speed in the
    band; no actuator noise), per member: ``int |f_c|^2 dt`` with ``|f_c| = k_f Omega^2 sin(alpha)``
    the thrust component normal to the body axis (BernardesThesis (8.35)) [N^2 s], and the time
    spent at ``alpha_max`` [s].  Summation is exact on the zero-order-hold commands (no
    record-rate sampling).  Fixed-axis commands have no ``f_c``: the meter then integrates
    ``(f - f_bar)^2`` with ``f_bar`` given and counts the time at ``f_min`` or ``f_max``.

    Parameters
    ----------
    inner : Controller
    vehicle : Vehicle
        Nominal vehicle (limits, ``k_f``).
    f_bar : float
        Hover thrust [N] (fixed-axis only).
    t_stop : float
        Stop accumulating at this time [s] (the run length).

    Attributes
    ----------
    effort : ndarray (n,)
        ``int |f_c|^2 dt`` so far [N^2 s] (after the run: the totals).
    t_limit : ndarray (n,)
        Time at the limit so far [s].
    """

    def __init__(self, inner, vehicle, f_bar: float = 0.0, t_stop: float = np.inf):
        self.inner = inner
        self.period = inner.period
        self.kind = inner.kind
        self.k_f = float(vehicle.k_f)
        self.alpha_max = float(vehicle.alpha_max)
        self.f_lim = (float(vehicle.f_min), float(vehicle.f_max))
        self.f_bar = float(f_bar)
        self.t_stop = float(t_stop)
        self._band = None
        if vehicle.kind == "swashplateless":
            self._band = np.asarray(vehicle.rotor_speed_band, dtype=float) * vehicle.hover_rotor_speed

    def initial_state(self, n):
        self.effort, self.t_limit = np.zeros(n), np.zeros(n)
        return {"inner": self.inner.initial_state(n), "effort": self.effort, "t_limit": self.t_limit}

    def command(self, t, y, state):
        cmd, inner = self.inner.command(t, y, state["inner"])
        cmd = np.asarray(cmd, dtype=float).reshape(y.shape[0], -1)
        effort, t_lim = state["effort"], state["t_limit"]
        if t < self.t_stop - 1e-12:
            # np.minimum/np.maximum instead of np.clip, np.where instead of np.nan_to_num: same values
            # (f_c is finite or nan), a fraction of the per-call overhead (this runs every control period)
            if self.kind == "swashplateless":
                alpha = np.minimum(np.maximum(cmd[:, 0], 0.0), self.alpha_max)
                rotor = np.minimum(np.maximum(cmd[:, 2], self._band[0]), self._band[1])
                f_c = self.k_f * rotor**2 * np.sin(alpha)
                at = cmd[:, 0] >= self.alpha_max * (1 - 1e-12)
            else:
                f = np.minimum(np.maximum(cmd[:, 0], self.f_lim[0]), self.f_lim[1])
                f_c = f - self.f_bar
                at = (cmd[:, 0] <= self.f_lim[0]) | (cmd[:, 0] >= self.f_lim[1])
            f2 = f_c * f_c
            effort = effort + np.where(np.isnan(f2), 0.0, f2) * self.period
            t_lim = t_lim + at * self.period
        self.effort, self.t_limit = effort, t_lim  # the simulator does not return controller states
        return cmd, {"inner": inner, "effort": effort, "t_limit": t_lim}

    def saturation_flags(self, state) -> np.ndarray | None:
        """The inner controller's own clamp flags (n,), or None when it reports none."""
        return clamp_flags(self.inner, state["inner"])


def step_reference(start, steps=()) -> Callable[[float], np.ndarray]:
    """Piecewise-constant reference position ``t -> s_ref(t)`` [m] in E.

    Parameters
    ----------
    start : array_like (3,)
        Reference before the first step [m].
    steps : sequence of (t [s], array_like (3,) [m])
        From time ``t`` on, the reference is the given position (times in increasing order).

    Returns
    -------
    callable
        ``s_ref(t)`` (3,) [m].
    """
    start = np.asarray(start, dtype=float).reshape(3)
    times = [float(t) for t, _ in steps]
    refs = [np.asarray(r, dtype=float).reshape(3) for _, r in steps]
    if any(b <= a for a, b in zip(times, times[1:])):
        raise ValueError(f"step_reference: step times {times} must increase")

    def ref(t: float) -> np.ndarray:
        out = start
        for tk, rk in zip(times, refs):
            if t >= tk - 1e-12:
                out = rk
        return out

    return ref


class ReferenceController(Controller):
    """Track a time-varying reference position with a regulator about ``s_ref = 0``.

    The measured positions are shifted by the reference, ``y_s <- y_s - s_ref(t)``, which is exactly
    the deviation a regulator with reference ``s_ref(t)`` forms (``s - s_ref``, Zhang2019 (58));
    every other measured state is passed unchanged.

    Parameters
    ----------
    inner : Controller
        A position-holding regulator with reference 0 (e.g. the discrete LQR + Kalman of (46)-(50)).
    reference : ndarray (3,) or callable t -> ndarray (3,)
        Reference position in E [m] (:func:`step_reference` for steps).
    """

    def __init__(self, inner, reference: np.ndarray | Callable[[float], np.ndarray]):
        self.inner = inner
        self.reference = reference
        self.period = inner.period
        self.kind = inner.kind

    def initial_state(self, n):
        return self.inner.initial_state(n)

    def command(self, t, y, state):
        r = self.reference(t) if callable(self.reference) else self.reference
        y = y.copy()
        y[:, POSITION] = y[:, POSITION] - np.asarray(r, dtype=float)
        return self.inner.command(t, y, state)

    def saturation_flags(self, state) -> np.ndarray | None:
        """The inner controller's own clamp flags (n,), or None when it reports none."""
        return clamp_flags(self.inner, state)
