"""Further discrete LQR loops of the Fig. 7 Monte Carlo: no filter, and a multi-rate Kalman filter.

Both fly ``G`` designs with ``per`` vehicles each in one batch, as
:class:`~spinlin.sim.controllers.lqr_control.GroupedDiscreteLQRKalman` (the loop of Zhang2019
(46)-(50), whose process-noise variant is that class with ``process_noise``):

* :class:`GroupedDiscreteLQRMeasured` -- the discrete LQR gain (46) on the measured deviation of
  every state, ``u[k] = -K z[k]``, no filter.  The simulated sensor
  (:meth:`~spinlin.model.noise.NoiseModel.sensor`) measures the velocity *exactly*
  (``sigma_velocity = 0``): an idealisation, since the platform of Zhang2019 (48) does not measure
  the velocity at all; the other states carry the sensor's noise.
* :class:`GroupedMultirateLQRKalman` -- the LQR gain on the estimate of a multi-rate Kalman filter
  (the experiment of Zhang2019 Sec. 7: motion-capture position and attitude at 50 Hz, control at
  1 kHz, motor speed from the ESC giving ``f_P`` through (5); the paper does not say where the
  body rates come from: *assumed* here an onboard gyroscope at the control rate).  Predict every
  control step; correct every step with the fast measurements (``p, q, r`` and ``f_P``), and on
  every ``pose_every``-th
  step additionally with the pose (:data:`~spinlin.analysis.estimation.POSE_STATES`: position and
  ``phi, theta``), with the periodic steady-state gains of
  :func:`~spinlin.analysis.estimation.periodic_kalman_gains`.  The pose update happens on the
  control steps ``k = 0, N, 2N, ...`` (``N = pose_every``, ``t = k dt``; ``k = 0`` is the first
  command); the controller keeps ``k`` in its state (never inferred from ``t``).  The simulated
  sensor still measures the pose every step; the filter uses it only on the pose steps (no latency
  modelled).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ...analysis.estimation import POSE_STATES, PeriodicKalman, measured_states, periodic_kalman_gains
from .lqr_control import GroupedDiscreteLQR

__all__ = ["GroupedDiscreteLQRMeasured", "GroupedMultirateLQRKalman", "POSE_EVERY", "multirate_pattern"]

#: Control steps per pose measurement: motion capture at 50 Hz, control at 1 kHz (Zhang2019 Sec. 7).
POSE_EVERY = 20


class GroupedDiscreteLQRMeasured(GroupedDiscreteLQR):
    """``G`` discrete LQR gains (Zhang2019 (46)) on the measured states, no filter.

    ``u[k] = -K z[k]`` with ``z[k]`` the deviation of the measured state (every state of the design
    model; the velocity as the simulated sensor gives it: exact with
    :meth:`~spinlin.model.noise.NoiseModel.sensor`, ``sigma_velocity = 0``, an idealisation).

    Parameters
    ----------
    designs : sequence of LQRDesign
        Discrete designs with the same states, inputs and sample time [s].
    per : int or None
        Vehicles per design; None (one design only) accepts any batch size.
    s_ref : array_like (3,), optional
        Reference position in E [m].
    """

    _name = "GroupedDiscreteLQRMeasured"

    def initial_state(self, n: int):
        self._groups(n)
        return None

    def command(self, t: float, y: np.ndarray, state):
        G, per = self._groups(y.shape[0])
        z = self._deviation(y, per).reshape(G, per, -1)
        u = -z @ np.swapaxes(self.K, 1, 2)
        return self._command(u), state


def multirate_pattern(model, pose_every: int = POSE_EVERY) -> tuple[tuple[str, ...], ...]:
    """Measurement pattern of the multi-rate filter: phase 0 every measured state, phases ``1 .. N-1``
    the fast ones (the measured states of Zhang2019 (48) but :data:`~spinlin.analysis.estimation.POSE_STATES`).

    Parameters
    ----------
    model : LinearModel
        Design model (its :func:`~spinlin.analysis.estimation.measured_states`).
    pose_every : int
        ``N`` [control steps] (>= 1).

    Returns
    -------
    tuple of tuple of str
        ``N`` phases.
    """
    meas = measured_states(model)
    fast = tuple(s for s in meas if s not in POSE_STATES)
    return (meas,) + (fast,) * (int(pose_every) - 1)


class GroupedMultirateLQRKalman(GroupedDiscreteLQR):
    """``G`` discrete LQR designs on a multi-rate (periodic) Kalman filter, flown at once.

    Phase ``j = k mod N`` of control step ``k`` (``k`` counted from 0 in the state): predict
    ``x_pred = A x_hat[k-1] + B u[k-1]``, correct ``x_hat = x_pred + K_f[j] (z_j - C_j x_pred)``
    with the measured states of phase ``j`` (:func:`multirate_pattern`: the pose only on
    ``j = 0``), ``u[k] = -K x_hat[k]`` (Zhang2019 (49)-(50) with a periodic gain).

    Parameters
    ----------
    designs : sequence of LQRDesign
        Discrete designs with the same states, inputs and sample time [s].
    per : int or None
        Vehicles per design; None (one design only) accepts any batch size.
    meas_sigma : dict
        Measurement noise standard deviations by state name (units of the state).
    act_sigma : float
        Actuator noise standard deviation [N] (50), the filter's process noise through ``B``.
    pose_every : int
        ``N``: control steps per pose measurement (default 20: 50 Hz at 1 kHz).
    process_noise : float, array_like (n,) or (n, n), optional
        Further process noise ``Q_w`` on every state (per-step sigmas in state units, or the
        covariance); None: the actuator noise only (as the steady-state filter of (49)).
    filters : sequence of PeriodicKalman, optional
        :func:`~spinlin.analysis.estimation.periodic_kalman_gains` of each design with these noises
        and pattern, when the caller has them already (not recomputed).
    s_ref : array_like (3,), optional
        Reference position in E [m].
    """

    _name = "GroupedMultirateLQRKalman"

    def __init__(self, designs, per: int | None, meas_sigma: dict, act_sigma: float, *,
                 pose_every: int = POSE_EVERY, process_noise=None, filters: Sequence[PeriodicKalman] | None = None,
                 s_ref=None):
        super().__init__(designs, per, s_ref)
        if isinstance(pose_every, (bool, np.bool_)) or not isinstance(pose_every, (int, np.integer)) \
                or pose_every < 1:
            raise ValueError(f"{self._name}: pose_every = {pose_every!r} must be an integer >= 1")
        m0 = self.designs[0].model
        self.pose_every = int(pose_every)
        self.pattern = multirate_pattern(m0, self.pose_every)
        if filters is None:
            filters = [periodic_kalman_gains(d.model, meas_sigma, act_sigma, self.pattern, process_cov=process_noise)
                       for d in self.designs]
        filters = list(filters)
        if len(filters) != len(self.designs) or any(f.pattern != self.pattern for f in filters):
            raise ValueError(f"{self._name}: need one filter of the pattern {self.pattern} per design")
        self.filters = filters
        # per phase: measured columns of the deviation, C_j (p_j, n) and the stacked gains (G, n, p_j)
        self._phases = [([m0.index(s) for s in ph], filters[0].C[j], np.array([f.gains[j] for f in filters]))
                        for j, ph in enumerate(self.pattern)]

    def initial_state(self, n: int):
        self._groups(n)
        return {"xhat": np.zeros((n, self.A.shape[1])), "u": np.zeros((n, self.B.shape[2])), "k": 0}

    def command(self, t: float, y: np.ndarray, state):
        G, per = self._groups(y.shape[0])
        k = int(state["k"])
        idx, C, K_f = self._phases[k % self.pose_every]
        z = self._deviation(y, per)[:, idx].reshape(G, per, -1)
        n, m = self.A.shape[1], self.B.shape[2]
        xh0 = np.asarray(state["xhat"]).reshape(G, per, n)
        u0 = np.asarray(state["u"]).reshape(G, per, m)
        pred = xh0 @ np.swapaxes(self.A, 1, 2) + u0 @ np.swapaxes(self.B, 1, 2)
        xhat = pred + (z - pred @ C.T) @ np.swapaxes(K_f, 1, 2)  # (49), gain of phase k mod N
        u = -xhat @ np.swapaxes(self.K, 1, 2)  # (50) without w_act (added by the actuator model)
        return self._command(u), {"xhat": xhat.reshape(-1, n), "u": u.reshape(-1, m), "k": k + 1}
