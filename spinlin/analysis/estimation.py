"""Steady-state Kalman filter of Zhang2019 (47)-(49) (numeric core, no controller logic)."""

from __future__ import annotations

import numpy as np

from .linearize import LinearModel

__all__ = ["kalman_gain", "measured_states"]


def measured_states(model: LinearModel) -> tuple[str, ...]:
    """States measured on the platform: all except the velocities, Zhang2019 (47)-(48)."""
    return tuple(s for s in model.states if not s.startswith("v_"))


def kalman_gain(model_d: LinearModel, meas_sigma, act_sigma, meas_states: tuple[str, ...]):
    """Steady-state current-estimate Kalman gain ``K_f`` of Zhang2019 (49).

    Process noise is the actuator noise entering through ``B_d`` ((51): ``G = B_d``);
    ``control.dlqe`` gives the a-priori covariance ``P`` and the predictor gain
    ``L = A_d K_f``; the filter (49) uses ``K_f = P C^T (C P C^T + R)^-1``.

    Parameters
    ----------
    model_d : LinearModel
        Discrete model (ZOH, (46)).
    meas_sigma : array_like, shape (p,)
        Measurement noise standard deviations in the units of ``meas_states``.
    act_sigma : float or array_like, shape (m,)
        Actuator noise standard deviation [N].
    meas_states : tuple of str
        Measured states (rows of the identity form ``C_d``, (48)).

    Returns
    -------
    K_f : ndarray, shape (n, p)
    C : ndarray, shape (p, n)
    P : ndarray, shape (n, n)
        A-priori error covariance.
    """
    import control  # deferred: python-control imports matplotlib at import time

    if model_d.dt is None:
        raise ValueError("kalman_gain: needs a discrete model (model.dt set)")
    idx = [model_d.index(s) for s in meas_states]
    C = np.eye(model_d.n_states)[idx]
    sig = np.asarray(meas_sigma, dtype=float)
    if sig.shape != (len(idx),) or np.any(~np.isfinite(sig)) or np.any(sig <= 0):
        raise ValueError(f"kalman_gain: meas_sigma must be {len(idx)} finite values > 0, got {meas_sigma!r}")
    RN = np.diag(sig**2)
    QN = np.atleast_2d(np.diag(np.broadcast_to(np.asarray(act_sigma, dtype=float) ** 2, (model_d.B.shape[1],))))
    _, P, _ = control.dlqe(model_d.A, model_d.B, C, QN, RN)
    P = np.asarray(P)
    K_f = P @ C.T @ np.linalg.inv(C @ P @ C.T + RN)
    return K_f, C, P
