"""Helpers of the hand-launch study (Zhang2019 Sec. 7.2): launch states and the saturated linear loop.

:func:`hand_launch_deviation` builds the model deviations of tilted, spinning launches;
:func:`simulate_saturated_linear` is a fixed-step RK4 of ``x' = A x + B sat(-K x)`` for a batch
(settling times and Wilson intervals come from :func:`spinlin.studies.benchmark.settling_time`
and :func:`spinlin.studies.stats.proportion`).
"""

from __future__ import annotations

import numpy as np

from ...analysis.linearize import LinearModel
from .inputs import ROAInputError

__all__ = ["hand_launch_deviation", "simulate_saturated_linear"]


def hand_launch_deviation(model: LinearModel, roll: np.ndarray, pitch: np.ndarray, spin_factor: np.ndarray,
                          velocity: np.ndarray | None = None) -> np.ndarray:
    """Model deviations of hand launches: tilted by ``(roll, pitch)``, spinning at
    ``spin_factor * omega_bar`` about the hover axis, optionally with a velocity (Zhang2019 Sec. 7.2).

    Parameters
    ----------
    model : LinearModel
        The LQR model (states named as Zhang2019 (32)/(58)).
    roll, pitch : array_like, shape (N,)
        ``delta phi``, ``delta theta`` [rad].
    spin_factor : array_like, shape (N,)
        Angular velocity ``= spin_factor * omega_bar_B`` [-], i.e. ``delta r = (spin_factor - 1) omega_bar``.
    velocity : array_like, shape (N, 3), optional
        Velocity deviation ``delta v^C`` [m/s] (at ``t = 0`` C is horizontal: x, y are horizontal).

    Returns
    -------
    ndarray, shape (N, n)
        SI units; other states zero (motor at hover thrust, at the hover position).
    """
    roll, pitch, k = np.broadcast_arrays(np.atleast_1d(np.asarray(roll, float)), np.atleast_1d(np.asarray(pitch, float)),
                                         np.atleast_1d(np.asarray(spin_factor, float)))
    x = np.zeros((roll.shape[0], model.n_states))
    x[:, model.index("phi")] = roll
    x[:, model.index("theta")] = pitch
    x[:, model.index("r")] = (k - 1.0) * model.hover.omega_bar
    if velocity is not None:
        v = np.broadcast_to(np.asarray(velocity, float), (roll.shape[0], 3))
        for i, name in enumerate(("v_x", "v_y", "v_z")):
            x[:, model.index(name)] = v[:, i]
    return x


def simulate_saturated_linear(A: np.ndarray, B: np.ndarray, K: np.ndarray, u_max: np.ndarray, x0: np.ndarray,
                              duration: float, dt: float = 1e-3, record_every: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Fixed-step RK4 of ``x' = A x + B sat(-K x)`` for a batch of initial states (numpy).

    Parameters
    ----------
    A, B, K : ndarray
        As :func:`lmi_roa` (SI units).
    u_max : ndarray, shape (m,)
        [N].
    x0 : ndarray, shape (N, n)
        Initial deviations.
    duration, dt : float
        [s].
    record_every : int
        Record every this many steps.

    Returns
    -------
    t : ndarray, shape (T,)
        [s].
    X : ndarray, shape (N, T, n)
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    K = np.asarray(K, float).reshape(B.shape[1], A.shape[0])
    u_max = np.atleast_1d(np.asarray(u_max, float))
    x = np.array(x0, dtype=float, ndmin=2)
    if x.shape[1] != A.shape[0]:
        raise ROAInputError("x0", x.shape, f"must have shape (N, {A.shape[0]})")
    if not (duration > 0 and dt > 0):
        raise ROAInputError("duration", (duration, dt), "duration and dt must be > 0 s")

    def f(xx):
        u = np.clip(-xx @ K.T, -u_max, u_max)
        return xx @ A.T + u @ B.T

    n_steps = int(round(duration / dt))
    rec = [x.copy()]
    for k in range(1, n_steps + 1):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if k % record_every == 0:
            rec.append(x.copy())
    t = np.arange(len(rec)) * record_every * dt
    return t, np.stack(rec, axis=1)
