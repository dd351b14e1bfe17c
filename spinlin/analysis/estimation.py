"""Kalman filters of Zhang2019 (47)-(49) (numeric core, no controller logic).

:func:`kalman_gain`: the steady-state filter of (49) (every measured state at every step).
:func:`periodic_kalman_gains`: the periodic steady-state filter of a periodic measurement
pattern (multi-rate sensors: e.g. motion-capture pose every 20th step, gyroscope and motor
speed every step, Zhang2019 Sec. 7), by iterating the Riccati recursion to periodic convergence.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ..errors import InputError
from .linearize import LinearModel

__all__ = ["kalman_gain", "measured_states", "process_covariance", "PeriodicKalman", "periodic_kalman_gains",
           "POSE_STATES"]

#: States a motion-capture system measures (Zhang2019 Sec. 7): position and roll/pitch of the reduced model.
POSE_STATES = ("s_x", "s_y", "s_z", "phi", "theta")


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


@dataclass(frozen=True, eq=False)
class PeriodicKalman:
    """Periodic steady-state Kalman filter of a period-``N`` measurement pattern.

    Phase ``j`` (step ``k`` with ``k mod N = j``) measures ``pattern[j]`` and updates with
    ``x_hat = x_pred + K_f[j] (z_j - C_j x_pred)``, ``x_pred = A x_hat[k-1] + B u[k-1]``
    (the current-estimate form of Zhang2019 (49), gain per phase).

    Attributes
    ----------
    pattern : tuple of tuple of str
        Measured states of each phase (``len(pattern) = N``).
    gains : tuple of ndarray (n, p_j)
        ``K_f[j] = P_j C_j^T (C_j P_j C_j^T + R_j)^-1``.
    C : tuple of ndarray (p_j, n)
        Identity rows of the measured states of phase ``j``.
    P_prior : ndarray (N, n, n)
        Periodic a-priori error covariance before the update of phase ``j`` [state units^2].
    periods : int
        Periods of the recursion iterated.
    residual : float
        Scaled periodicity residual of the last period,
        ``max |P_0(after) - P_0(before)| / sqrt(P_ii P_jj)`` [-].
    spectral_radius : float
        Of the monodromy matrix ``prod_j A (I - K_f[j] C_j)`` of the a-priori estimation error over
        one period (< 1: the periodic filter is stable).
    """

    pattern: tuple
    gains: tuple
    C: tuple
    P_prior: np.ndarray
    periods: int
    residual: float
    spectral_radius: float

    @property
    def period(self) -> int:
        """``N`` [steps]."""
        return len(self.pattern)


def _check_pattern(model_d: LinearModel, meas_sigma, pattern) -> tuple[tuple[tuple[str, ...], ...], dict]:
    """Validated ``pattern`` (tuple of tuples of state names) and the sigmas of its states."""
    rule = "must be a non-empty sequence of non-empty tuples of state names of the model " + str(model_d.states)
    if isinstance(pattern, (str, bytes)) or not isinstance(pattern, Sequence) or not pattern:
        raise InputError("pattern", pattern, rule)
    out = []
    for ph in pattern:
        if isinstance(ph, (str, bytes)) or not isinstance(ph, Sequence) or not ph:
            raise InputError("pattern", pattern, rule)
        if any(not isinstance(s, str) or s not in model_d.states for s in ph) or len(set(ph)) != len(ph):
            raise InputError("pattern", pattern, rule + " (each once per phase)")
        out.append(tuple(ph))
    names = sorted({s for ph in out for s in ph}, key=model_d.index)
    if not isinstance(meas_sigma, Mapping) or any(s not in meas_sigma for s in names):
        raise InputError("meas_sigma", meas_sigma, f"must map every measured state {tuple(names)} to its sigma")
    sig = {}
    for s in names:
        v = meas_sigma[s]
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real) or not (math.isfinite(v) and v > 0):
            raise InputError(f"meas_sigma[{s!r}]", v, "must be a finite number > 0 (units of the state)")
        sig[s] = float(v)
    return tuple(out), sig


def periodic_kalman_gains(model_d: LinearModel, meas_sigma: Mapping[str, float], act_sigma, pattern, *,
                          process_cov=None, rtol: float = 1e-12, max_periods: int = 20000) -> PeriodicKalman:
    """Periodic steady-state Kalman gains of a periodic measurement pattern (multi-rate filter).

    Hand-written: python-control (``dlqe``) and scipy solve only the time-invariant Riccati
    equation; the periodic one is solved here by iterating the recursion of the time-varying
    Kalman filter (covariance of the a-priori error, Joseph form of the update)::

        K_j   = P_j C_j^T (C_j P_j C_j^T + R_j)^-1
        P_j+  = (I - K_j C_j) P_j (I - K_j C_j)^T + K_j R_j K_j^T
        P_j+1 = A P_j+ A^T + Q,   Q = B diag(act_sigma^2) B^T (+ Q_w)

    with the process noise of :func:`kalman_gain` (actuator noise through ``B_d``, Zhang2019 (50),
    plus ``process_cov``), phase ``j = k mod N`` measuring ``pattern[j]`` with
    ``R_j = diag(sigma^2)``, starting from ``P_0 = Q``, until the covariance at phase 0 repeats after
    one period: ``max_ij |P_0(after) - P_0(before)| / sqrt(P_0,ii P_0,jj) <= rtol`` for two periods
    in a row (the error left is about ``residual / (1 - rho^2)`` with ``rho`` the spectral radius
    returned).  With ``N = 1`` the result is the steady-state filter of :func:`kalman_gain`.

    Parameters
    ----------
    model_d : LinearModel
        Discrete model (ZOH, Zhang2019 (46)).
    meas_sigma : mapping
        Measurement noise standard deviation of every state in ``pattern`` (units of the state).
    act_sigma : float or array_like (m,)
        Actuator noise standard deviation [N] (50).
    pattern : sequence of sequence of str
        Measured states of phase ``0 .. N-1``.
    process_cov : float, array_like (n,) or (n, n), optional
        ``Q_w`` on every state (:func:`process_covariance`; per-step sigmas in state units, or the
        covariance).
    rtol : float
        Scaled periodicity tolerance [-] (> 0).
    max_periods : int
        Periods iterated at most (>= 1).

    Returns
    -------
    PeriodicKalman

    Raises
    ------
    InputError
        Naming ``model_d``, ``pattern``, ``meas_sigma``, ``act_sigma``, ``process_cov``, ``rtol`` or
        ``max_periods`` (invalid), or ``max_periods`` when the recursion has not converged within
        it (the message gives the residual reached) or the periodic filter is unstable.
    """
    if not isinstance(model_d, LinearModel) or model_d.dt is None:
        raise InputError("model_d", model_d if not isinstance(model_d, LinearModel) else "continuous LinearModel",
                         "periodic_kalman_gains: needs a discrete LinearModel (model.dt set)")
    pattern, sig = _check_pattern(model_d, meas_sigma, pattern)
    if isinstance(rtol, (bool, np.bool_)) or not isinstance(rtol, numbers.Real) or not (0 < rtol < 1):
        raise InputError("rtol", rtol, "must be a number in (0, 1)")
    if isinstance(max_periods, (bool, np.bool_)) or not isinstance(max_periods, numbers.Integral) or max_periods < 1:
        raise InputError("max_periods", max_periods, "must be an integer >= 1")
    m = model_d.B.shape[1]
    try:
        act = np.broadcast_to(np.asarray(act_sigma, dtype=float), (m,))
    except (TypeError, ValueError):
        raise InputError("act_sigma", act_sigma, f"must be 1 or {m} real numbers [N]") from None
    if np.any(~np.isfinite(act)) or np.any(act <= 0):
        raise InputError("act_sigma", act_sigma, "must be finite and > 0 N")
    A, B, n = model_d.A, model_d.B, model_d.n_states
    Q = B @ np.diag(act ** 2) @ B.T
    Qw = process_covariance(process_cov, model_d)
    if Qw is not None:
        Q = Q + Qw
    Q = 0.5 * (Q + Q.T)
    eye = np.eye(n)
    Cs = tuple(eye[[model_d.index(s) for s in ph]] for ph in pattern)
    Rs = tuple(np.diag([sig[s] ** 2 for s in ph]) for ph in pattern)

    def sweep(P):  # one period from the a-priori covariance at phase 0; gains and a-priori covariances
        Ks, Ps = [], []
        for C, R in zip(Cs, Rs):
            Ps.append(P)
            K = np.linalg.solve(C @ P @ C.T + R, C @ P).T  # S symmetric: (S^-1 C P)^T = P C^T S^-1
            IKC = eye - K @ C
            P = A @ (IKC @ P @ IKC.T + K @ R @ K.T) @ A.T + Q
            P = 0.5 * (P + P.T)
            Ks.append(K)
        return P, Ks, Ps

    P, ok, res = Q.copy(), 0, math.inf
    for it in range(1, int(max_periods) + 1):
        P_new, Ks, Ps = sweep(P)
        d = np.sqrt(np.abs(np.diag(P_new)))
        scale = np.outer(d, d)
        res = float(np.max(np.abs(P_new - P) / np.where(scale > 0, scale, 1.0)))
        P = P_new
        ok = ok + 1 if res <= rtol else 0
        if ok >= 2:
            break
    else:
        raise InputError("max_periods", max_periods,
                         f"periodic_kalman_gains: the periodic Riccati recursion did not converge within "
                         f"{max_periods} periods of {len(pattern)} steps (scaled residual {res:.3g} > rtol {rtol:g})")
    _, Ks, Ps = sweep(P)  # gains of the converged periodic covariance
    Phi = eye
    for K, C in zip(Ks, Cs):
        Phi = A @ (eye - K @ C) @ Phi
    rho = float(np.max(np.abs(np.linalg.eigvals(Phi))))
    if not rho < 1.0:
        raise InputError("max_periods", max_periods, f"periodic_kalman_gains: the converged periodic filter is "
                         f"unstable (spectral radius {rho:.6g} of the error monodromy >= 1)")
    return PeriodicKalman(pattern=pattern, gains=tuple(Ks), C=Cs, P_prior=np.array(Ps), periods=it,
                          residual=res, spectral_radius=rho)
