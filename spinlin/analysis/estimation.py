"""Steady-state Kalman filter of Zhang2019 (47)-(49) (numeric core, no controller logic)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .linearize import LinearModel

__all__ = ["kalman_gain", "measured_states", "process_covariance"]


def measured_states(model: LinearModel) -> tuple[str, ...]:
    """States measured on the platform: all except the velocities, Zhang2019 (47)-(48)."""
    return tuple(s for s in model.states if not s.startswith("v_"))


def process_covariance(process_noise, model: LinearModel) -> np.ndarray | None:
    """Validated process-noise covariance ``Q_w`` on every state of ``model`` (or None).

    Parameters
    ----------
    process_noise : None, float, array_like (n,) or array_like (n, n)
        ``None``: no process noise besides the actuator noise.  A float or an ``(n,)`` vector:
        standard deviations per sample step of a white noise added to every state, in the
        units of each state (``model.states``: [m], [m/s], [rad], [rad/s], [N]),
        ``Q_w = diag(sigma^2)``.  An ``(n, n)`` array: ``Q_w`` itself (symmetric, ``>= 0``).

    Returns
    -------
    ndarray (n, n) or None

    Raises
    ------
    InputError
        Naming ``process_noise`` (wrong shape, not finite, negative, not symmetric or not ``>= 0``).
    """
    if process_noise is None:
        return None
    n = model.n_states
    rule = (f"must be None, a standard deviation >= 0 (float or {n} values, units of the states "
            f"{model.states}) or a symmetric positive semi-definite ({n}, {n}) covariance")
    if isinstance(process_noise, (bool, np.bool_)):
        raise InputError("process_noise", process_noise, rule)
    try:
        q = np.asarray(process_noise, dtype=float)
    except (TypeError, ValueError):
        raise InputError("process_noise", process_noise, rule) from None
    if q.ndim <= 1:
        if q.shape not in ((), (n,)) or not np.all(np.isfinite(q)) or np.any(q < 0):
            raise InputError("process_noise", process_noise, rule)
        return np.diag(np.broadcast_to(q, (n,)) ** 2)
    if q.shape != (n, n) or not np.all(np.isfinite(q)):
        raise InputError("process_noise", process_noise, rule)
    scale = max(float(np.linalg.norm(q, 2)), np.finfo(float).tiny)
    if np.linalg.norm(q - q.T, 2) > 1e-10 * scale or np.linalg.eigvalsh(0.5 * (q + q.T))[0] < -1e-10 * scale:
        raise InputError("process_noise", process_noise, rule)
    return 0.5 * (q + q.T)


def kalman_gain(model_d: LinearModel, meas_sigma, act_sigma, meas_states: tuple[str, ...], *,
                process_cov: np.ndarray | None = None):
    """Steady-state current-estimate Kalman gain ``K_f`` of Zhang2019 (49).

    Process noise is the actuator noise entering through ``B_d`` ((51): ``G = B_d``),
    plus, when ``process_cov`` is given, a white noise ``Q_w`` on every state (process noise
    covariance ``B_d diag(act_sigma^2) B_d^T + Q_w``, ``G = I``);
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
    process_cov : ndarray (n, n), optional
        ``Q_w`` per sample step in state units squared (see :func:`process_covariance`,
        which validates it); ``None``: none (the form above, unchanged).

    Returns
    -------
    K_f : ndarray, shape (n, p)
    C : ndarray, shape (p, n)
    P : ndarray, shape (n, n)
        A-priori error covariance.

    Raises
    ------
    InputError
        Naming ``model_d`` (not a discrete LinearModel), ``meas_states`` (unknown names),
        ``meas_sigma`` or ``act_sigma`` (wrong shape, not finite and > 0).
    """
    import control  # deferred: python-control imports matplotlib at import time

    if not isinstance(model_d, LinearModel) or model_d.dt is None:
        raise InputError("model_d", model_d if not isinstance(model_d, LinearModel) else "continuous LinearModel",
                         "kalman_gain: needs a discrete LinearModel (model.dt set)")
    unknown = [s for s in meas_states if s not in model_d.states]
    if unknown:
        raise InputError("meas_states", unknown, f"kalman_gain: not states of the model {model_d.states}")
    idx = [model_d.index(s) for s in meas_states]
    C = np.eye(model_d.n_states)[idx]
    m = model_d.B.shape[1]
    try:
        sig = np.asarray(meas_sigma, dtype=float)
        act = np.broadcast_to(np.asarray(act_sigma, dtype=float), (m,))
    except (TypeError, ValueError):
        raise InputError("meas_sigma, act_sigma", (meas_sigma, act_sigma),
                         f"kalman_gain: must be {len(idx)} and 1 or {m} real numbers") from None
    if sig.shape != (len(idx),) or np.any(~np.isfinite(sig)) or np.any(sig <= 0):
        raise InputError("meas_sigma", meas_sigma, f"kalman_gain: must be {len(idx)} finite values > 0")
    if np.any(~np.isfinite(act)) or np.any(act <= 0):
        raise InputError("act_sigma", act_sigma, "kalman_gain: must be finite and > 0 N")
    RN = np.diag(sig**2)
    QN = np.atleast_2d(np.diag(act ** 2))
    if process_cov is None:
        _, P, _ = control.dlqe(model_d.A, model_d.B, C, QN, RN)
    else:
        Qw = process_covariance(process_cov, model_d)
        QN = model_d.B @ QN @ model_d.B.T + Qw
        _, P, _ = control.dlqe(model_d.A, np.eye(model_d.n_states), C, 0.5 * (QN + QN.T), RN)
    P = np.asarray(P)
    K_f = P @ C.T @ np.linalg.inv(C @ P @ C.T + RN)
    return K_f, C, P
