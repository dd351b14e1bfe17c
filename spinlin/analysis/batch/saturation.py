"""The saturation analysis of Zhang2019 Sec. 5.2.1 ((46)-(54)) batched over N design points.

:func:`saturation_batch` is :func:`spinlin.analysis.saturation.saturation_analysis` for N vehicles that
share ``kind``, ``gyro``, ``thrust_speed``, ``drag_model`` and whether ``tau_mot > 0`` (e.g. the
points of a design sweep or a Monte Carlo over parameters).  Every stage is a few numpy calls on
arrays with a leading batch axis:

1. hover and linearisation -- :func:`spinlin.analysis.batch.pipeline.solve_hover_batch`,
   :func:`spinlin.analysis.batch.pipeline.linearize_batch` (reduced, motor-augmented model (43) for fixed-axis
   vehicles with motor lag, as :func:`spinlin.analysis.lqr.design_model`);
2. :func:`zoh_batch` -- zero-order hold (46): the exponential of the stacked ``(N, n+m, n+m)``
   block matrices ``[[A, B], [0, 0]] dt`` (:func:`expm_batch`, equal to ``scipy.linalg.expm``
   to rounding and 5x faster on the stack);
3. :func:`dlqr_batch` -- discrete LQR (Zhang2019 Sec. 4 weights) from the DARE solved by the
   structure-preserving doubling algorithm :func:`dare_sda`;
4. :func:`dlqe_batch` -- steady-state Kalman filter (47)-(49) from the dual DARE (same solver);
5. extended closed loop (51)-(53) (:func:`extended_system_batch`, with the corrected (52) of
   :mod:`spinlin.analysis.saturation`: ``K_f C_d B_d w_act`` in the estimate row) and the discrete
   Lyapunov equation (54a) by doubling (``P = sum_k A^k Q A^kT`` summed by repeated squaring,
   :func:`dlyap_batch`; the pipeline runs it on the block-triangular form of the separation
   principle, ``_lyap_separated``), input covariance (54b);
6. log-probabilities of leaving the actuator limits per step (``scipy.special.log_ndtr`` and, for
   the swashplate cone, :func:`log_quadform_tail_2d_batch`).

Why hand-written: python-control (``dlqr``, ``dlqe``, ``dlyap``), scipy
(``solve_discrete_are``, ``solve_discrete_lyapunov``) and slycot solve one system per call (QZ /
Schur based, not vectorised over a batch), and none of them offers a batched DARE or Stein
solver.  The doubling algorithms used here need only batched matrix products and one small
batched inverse per step (compiled with numba when available, :func:`_inv`).  Each solver is
checked against python-control in ``tests/test_batch_saturation.py`` (relative difference
<= 1e-9) and every member's result is verified (convergence, residual), so no result is
returned unchecked.

Cost (``analyses/bench_saturation.py``, 2000 perturbed monospinners, one core of the 2-core
test machine): ~200 us per point in total -- hover 25, linearise 20, ZOH 5, each DARE ~45
(16 doubling steps for the closed-loop radius 0.999 at 1 kHz), Lyapunov ~60 -- against 6-8 ms per
point for :func:`~spinlin.analysis.saturation.saturation_analysis`.

Members that fail at some stage (no hover, DARE not converged / not stabilising, Lyapunov
doubling not converging = extended loop not stable, non-finite values) are flagged by boolean
masks and carry NaN in every float output; the batch never raises for a member.  Input
validation errors are ``ValueError``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Sequence

import numpy as np
import scipy.special

from .pipeline import HoverArrays, _as_batch_pair, _mT, linearize_batch, pbh_batch, solve_hover_batch, state_names, zhang_costs_batch
from ...model.dynamics import ModelParams
from ..saturation import LOG10E, NoiseModel, SaturationResult, swashplate_corrections
from ...model.vehicle import GRAVITY, Vehicle

__all__ = [
    "expm_batch",
    "zoh_batch",
    "dare_sda",
    "dlqr_batch",
    "dlqe_batch",
    "dlyap_batch",
    "extended_system_batch",
    "log_quadform_tail_2d_batch",
    "SaturationBatch",
    "saturation_batch",
]


def _sym(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + _mT(a))


def _fro(a: np.ndarray) -> np.ndarray:
    """Frobenius norms of a batch (N, p, q) (faster than ``np.linalg.norm(axis=(1, 2))``)."""
    return np.sqrt(np.einsum("nij,nij->n", a, a))


def _trace(a: np.ndarray) -> np.ndarray:
    return np.einsum("nii->n", a)


def _finite(a: np.ndarray) -> np.ndarray:
    return np.isfinite(a).reshape(a.shape[0], -1).all(axis=1)


def _inv_numpy(M: np.ndarray) -> np.ndarray:
    """Batched inverse (LAPACK through numpy); exactly singular members get NaN instead of an
    exception for the whole batch."""
    try:
        return np.linalg.inv(M)
    except np.linalg.LinAlgError:
        out = np.full_like(M, np.nan)
        for i in range(M.shape[0]):  # rare: only when some member is exactly singular
            try:
                out[i] = np.linalg.inv(M[i])
            except np.linalg.LinAlgError:
                pass
        return out


def _inv_kernel_py(M: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled below
    """LU with partial pivoting (``getrf``) and the solve against the identity, member by member.

    numpy's batched ``inv`` calls LAPACK once per 12 x 12 matrix (copy to Fortran order, gesv):
    3-9 us per member on this 2-core machine, the largest single cost of the doubling loops;
    this compiled loop takes 1.5-4 us.  Singular (zero pivot) or non-finite members give NaN.
    """
    N, n, _ = M.shape
    a = np.empty((n, n))
    perm = np.empty(n, np.int64)
    for k in range(N):
        for i in range(n):
            for j in range(n):
                a[i, j] = M[k, i, j]
        singular = False
        for c in range(n):
            p = c
            best = abs(a[c, c])
            for r in range(c + 1, n):
                v = abs(a[r, c])
                if v > best:
                    best = v
                    p = r
            perm[c] = p
            if not best > 0.0:  # zero or NaN pivot
                singular = True
                break
            if p != c:
                for j in range(n):
                    t = a[c, j]
                    a[c, j] = a[p, j]
                    a[p, j] = t
            piv = 1.0 / a[c, c]
            for r in range(c + 1, n):
                a[r, c] *= piv
                f = a[r, c]
                for j in range(c + 1, n):
                    a[r, j] -= f * a[c, j]
        if singular:
            for i in range(n):
                for j in range(n):
                    out[k, i, j] = np.nan
            continue
        for i in range(n):
            for j in range(n):
                out[k, i, j] = 1.0 if i == j else 0.0
        for c in range(n):
            p = perm[c]
            if p != c:
                for j in range(n):
                    t = out[k, c, j]
                    out[k, c, j] = out[k, p, j]
                    out[k, p, j] = t
        for r in range(1, n):  # L y = P e (unit lower triangle)
            for c in range(r):
                f = a[r, c]
                for j in range(n):
                    out[k, r, j] -= f * out[k, c, j]
        for r in range(n - 1, -1, -1):  # U x = y
            for c in range(r + 1, n):
                f = a[r, c]
                for j in range(n):
                    out[k, r, j] -= f * out[k, c, j]
            d = 1.0 / a[r, r]
            for j in range(n):
                out[k, r, j] *= d


try:  # compiled inverse when numba is available (a dependency; numpy fallback otherwise)
    import numba as _numba

    _inv_kernel = _numba.njit(cache=True, fastmath=False)(_inv_kernel_py)
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    _inv_kernel = None
    HAVE_NUMBA = False


def _inv(M: np.ndarray) -> np.ndarray:
    """Batched inverse of (N, n, n); NaN for singular or non-finite members, never an exception."""
    if _inv_kernel is None:
        return _inv_numpy(M)
    M = np.ascontiguousarray(M, dtype=float)
    out = np.empty_like(M)
    _inv_kernel(M, out)
    return out


def _check_batch(name: str, a, shape_tail: tuple, N: int | None = None) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail or (N is not None and a.shape[0] != N):
        want = ("N" if N is None else str(N),) + tuple(str(s) for s in shape_tail)
        raise ValueError(f"{name} must have shape ({', '.join(want)}), got {a.shape}")
    return a


def _weights(name: str, W, N: int, k: int) -> np.ndarray:
    """(k, k) or (N, k, k) symmetric weight, broadcast to (N, k, k)."""
    W = np.asarray(W, dtype=float)
    if W.shape not in ((k, k), (N, k, k)):
        raise ValueError(f"{name} must have shape ({k}, {k}) or ({N}, {k}, {k}), got {W.shape}")
    if not np.all(np.isfinite(W)):
        raise ValueError(f"{name} must be finite")
    scale = max(float(np.max(np.abs(W))), 1e-300)
    if not np.allclose(W, _mT(W), rtol=0, atol=1e-12 * scale):
        raise ValueError(f"{name} must be symmetric")
    if float(np.min(np.linalg.eigvalsh(W))) < -1e-12 * scale:
        raise ValueError(f"{name} must be positive semidefinite")
    return np.broadcast_to(W, (N, k, k))


# --------------------------------------------------------------------------- (46) ZOH
def expm_batch(M: np.ndarray, *, theta: float = 0.25, degree: int = 12) -> np.ndarray:
    """Matrix exponentials of a batch (N, k, k) by Taylor series with scaling and squaring.

    ``exp(M) = exp(M / 2^s)^(2^s)`` with ``s`` chosen (for the whole batch) so that
    ``max |M|_1 / 2^s <= theta``; the truncated series of degree ``q`` then has relative error
    ``<= theta^(q+1) / (q+1)!`` (2.4e-18 for the defaults), evaluated by Horner's rule with
    ``q`` batched products.  For a ZOH at 1 kHz ``|A dt|_1 ~ 0.1``, so ``s = 0``; on 2000 stacked
    13 x 13 monospinner blocks 4 us per member against 12 us for ``scipy.linalg.expm`` (Pade),
    agreeing to 1e-16 (checked in ``tests/test_batch_saturation.py``).
    """
    M = np.asarray(M, dtype=float)
    k = M.shape[-1]
    I = np.eye(k)
    nrm = float(np.max(np.abs(M).sum(axis=-2))) if M.size else 0.0
    s = max(0, int(np.ceil(np.log2(nrm / theta)))) if nrm > theta else 0
    Ms = M / 2.0**s
    E = I + Ms / degree
    for j in range(degree - 1, 0, -1):
        E = I + (Ms @ E) / j
    for _ in range(s):
        E = E @ E
    return E


def zoh_batch(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of N continuous pairs (Zhang2019 (46)).

    ``exp([[A, B], [0, 0]] dt) = [[A_d, B_d], [0, I]]`` for all members at once
    (the construction of ``control.sample_system(..., 'zoh')`` -> ``scipy.signal.cont2discrete``),
    with :func:`expm_batch` on the stacked ``(N, n+m, n+m)`` block matrices.

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
        [1/s].
    B : ndarray, shape (N, n, m)
    dt : float
        Sample time [s] (> 0).

    Returns
    -------
    A_d : ndarray, shape (N, n, n)
    B_d : ndarray, shape (N, n, m)
        NaN for members with non-finite input.
    """
    A, B = _as_batch_pair(A, B, "zoh_batch")
    N, n, _ = A.shape
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"zoh_batch: dt = {dt!r} must be > 0 s")
    m = B.shape[2]
    Ad = np.full((N, n, n), np.nan)
    Bd = np.full((N, n, m), np.nan)
    idx = np.flatnonzero(_finite(A) & _finite(B))
    if idx.size:
        M = np.zeros((idx.size, n + m, n + m))
        M[:, :n, :n] = A[idx] * dt
        M[:, :n, n:] = B[idx] * dt
        E = expm_batch(M)
        Ad[idx], Bd[idx] = E[:, :n, :n], E[:, :n, n:]
    return Ad, Bd


# --------------------------------------------------------------------------- DARE
def dare_sda(A: np.ndarray, G: np.ndarray, H: np.ndarray, *, tol: float = 1e-10, maxiter: int = 64):
    """Stabilising solutions of ``X = A^T X (I + G X)^-1 A + H`` for a batch (structure-preserving doubling).

    With ``G = B R^-1 B^T`` and ``H = Q`` this is the discrete algebraic Riccati equation
    ``X = A^T X A - A^T X B (R + B^T X B)^-1 B^T X A + Q``.  The doubling algorithm (SDA of
    Chu, Fan & Lin 2005) iterates, from ``A_0 = A``, ``G_0 = G``, ``H_0 = H``::

        W_k = I + G_k H_k
        A_{k+1} = A_k W_k^-1 A_k
        G_{k+1} = G_k + A_k W_k^-1 G_k A_k^T
        H_{k+1} = H_k + A_k^T H_k W_k^-1 A_k

    and ``H_k -> X`` quadratically, with error ``O(rho(A_cl)^(2^(k+1)))`` (``A_cl`` the closed
    loop), ``A_k -> 0``.  After ``k`` steps ``H_k`` has summed ``2^k`` steps of the Riccati
    recursion, so a closed loop with ``rho = 0.999`` (1 kHz, slow position modes) needs about
    16 steps.  Each step is one batched n x n inverse (compiled, :func:`_inv`) and eight batched
    products.  Only the members not yet converged are iterated.

    Parameters
    ----------
    A, G, H : ndarray, shape (N, n, n)
        ``G`` and ``H`` symmetric positive semidefinite.
    tol : float
        Stop a member when ``tr(H_{k+1} - H_k) <= tol tr(H_{k+1})`` (the increments are positive
        semidefinite, so traces are nuclear norms).  With quadratic convergence the error of
        ``H_{k+1}`` is then ~``tol^2``: the default 1e-10 gives ~1e-16 in practice (residuals
        ~3e-16 on the monospinner batch).
    maxiter : int

    Returns
    -------
    X : ndarray, shape (N, n, n)
        Last iterate (symmetrised); meaningful where ``converged``.
    converged : ndarray of bool, shape (N,)
        Converged with ``|A_k|_F <= 1e-3 |A|_F`` at exit (the doubling of a stabilising solution).
    """
    N, n, _ = A.shape
    I = np.eye(n)
    X = np.array(H, dtype=float)
    conv = np.zeros(N, dtype=bool)
    act = np.flatnonzero(_finite(A) & _finite(G) & _finite(H))
    nA0 = _fro(A[act]) if act.size else np.zeros(0)
    Ak, Gk, Hk = A[act], np.array(G[act]), np.array(H[act])
    with np.errstate(all="ignore"):
        for _ in range(int(maxiter)):
            if act.size == 0:
                break
            Wi = _inv(I + Gk @ Hk)
            Y1 = Wi @ Ak
            AkT = _mT(Ak)
            dH = AkT @ (Hk @ Y1)
            Gk = Gk + Ak @ (Wi @ Gk) @ AkT
            Ak = Ak @ Y1
            Hk = Hk + dH
            ndH, nH = _trace(dH), _trace(Hk)  # dH, H_k >= 0: traces are nuclear norms
            fin = np.isfinite(ndH) & np.isfinite(nH)
            stop = ~fin | (ndH <= tol * nH)
            if stop.any():  # gather/scatter only when some member leaves
                X[act[stop]] = Hk[stop]
                conv[act[stop]] = fin[stop] & (_fro(Ak[stop]) <= 1e-3 * np.maximum(nA0[stop], 1e-300))
                keep = ~stop
                act, Ak, Gk, Hk, nA0 = act[keep], Ak[keep], Gk[keep], Hk[keep], nA0[keep]
    # members still iterating at maxiter keep conv False
    return _sym(X), conv


def _dare_residual(A, B, Q, R, X):
    """``|A^T X A - X - A^T X B (R + B^T X B)^-1 B^T X A + Q|_F / max(|Q|_F, |A^T X A|_F)`` and the gain."""
    XA = X @ A
    BtXA = _mT(B) @ XA
    S = R + _mT(B) @ X @ B
    S = np.where(_finite(S)[:, None, None], S, np.eye(S.shape[-1]))  # placeholders for failed members
    K = np.linalg.solve(S, BtXA) if S.shape[-1] > 1 else BtXA / S
    AtXA = _mT(A) @ XA
    Res = AtXA - X - _mT(BtXA) @ K + Q
    scale = np.maximum(_fro(Q), _fro(AtXA))
    return _fro(Res) / np.maximum(scale, 1e-300), K


def dlqr_batch(A: np.ndarray, B: np.ndarray, Q, R, *, tol: float = 1e-10, res_tol: float = 1e-8):
    """Discrete LQR of N pairs, as ``control.dlqr`` (``u[k] = -K x[k]``, no cross term).

    ``X = A^T X A - A^T X B (R + B^T X B)^-1 B^T X A + Q``, ``K = (R + B^T X B)^-1 B^T X A``,
    solved by :func:`dare_sda` (``G = B R^-1 B^T``).

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
    B : ndarray, shape (N, n, m)
    Q : ndarray, shape (n, n) or (N, n, n)
        State weights [per step].
    R : ndarray, shape (m, m) or (N, m, m)
        Input weights (positive definite).
    tol : float
        Doubling stop tolerance (:func:`dare_sda`).
    res_tol : float
        Accept a member when the relative DARE residual is below this.

    Returns
    -------
    K : ndarray, shape (N, m, n)
    X : ndarray, shape (N, n, n)
    ok : ndarray of bool, shape (N,)
    residual : ndarray, shape (N,)
        Relative residual (NaN where the doubling failed).

    Notes
    -----
    ``ok`` requires convergence of the doubling (which includes ``A_k -> 0``, i.e. a
    stabilising solution), a finite result and the residual check.  Members with ``ok`` False
    have NaN in ``K`` and ``X``.
    """
    A, B = _as_batch_pair(A, B, "dlqr_batch")
    N, n, _ = A.shape
    m = B.shape[2]
    Qb = _weights("dlqr_batch: Q", Q, N, n)
    Rb = _weights("dlqr_batch: R", R, N, m)
    if np.min(np.linalg.eigvalsh(Rb)) <= 0:
        raise ValueError("dlqr_batch: R must be positive definite")
    with np.errstate(all="ignore"):
        G = B @ np.linalg.solve(Rb, _mT(B))
        X, conv = dare_sda(A, _sym(G), Qb, tol=tol)
        Xz = np.where(conv[:, None, None], X, 0.0)
        res, K = _dare_residual(A, B, Qb, Rb, Xz)
        ok = conv & (res < res_tol) & _finite(K) & _finite(X)
    res = np.where(conv, res, np.nan)
    return (np.where(ok[:, None, None], K, np.nan), np.where(ok[:, None, None], X, np.nan), ok, res)


def dlqe_batch(A: np.ndarray, G: np.ndarray, C: np.ndarray, QN, RN, *, tol: float = 1e-10, res_tol: float = 1e-8):
    """Steady-state Kalman filter of N systems, as :func:`spinlin.analysis.estimation.kalman_gain` (Zhang2019 (49)).

    ``x[k+1] = A x[k] + G w[k]``, ``z[k] = C x[k] + v[k]``, ``cov w = QN``, ``cov v = RN``.
    The a-priori error covariance ``P`` solves the dual DARE (``control.dlqe`` calls
    ``dare(A^T, C^T, G QN G^T, RN)``), here with :func:`dare_sda` on
    ``(A^T, C^T RN^-1 C, G QN G^T)``; the current-estimate gain of (49) is
    ``K_f = P C^T (C P C^T + RN)^-1`` (the predictor gain of ``dlqe`` is ``A K_f``).

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
    G : ndarray, shape (N, n, q)
        Process-noise input (``B_d`` in (51)).
    C : ndarray, shape (p, n) or (N, p, n)
        Measurement matrix (48).
    QN : ndarray, shape (q, q) or (N, q, q)
        Process-noise covariance [N^2].
    RN : ndarray, shape (p, p) or (N, p, p)
        Measurement-noise covariance (positive definite).

    Returns
    -------
    K_f : ndarray, shape (N, n, p)
    P : ndarray, shape (N, n, n)
    ok : ndarray of bool, shape (N,)
    residual : ndarray, shape (N,)
        Relative residual of the dual DARE.
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise ValueError(f"dlqe_batch: A must have shape (N, n, n), got {A.shape}")
    N, n, _ = A.shape
    G = np.asarray(G, dtype=float)
    if G.ndim != 3 or G.shape[:2] != (N, n):
        raise ValueError(f"dlqe_batch: G must have shape ({N}, {n}, q), got {G.shape}")
    C = np.asarray(C, dtype=float)
    if C.ndim == 2:
        C = np.broadcast_to(C, (N,) + C.shape)
    if C.ndim != 3 or C.shape[0] != N or C.shape[2] != n:
        raise ValueError(f"dlqe_batch: C must have shape (p, {n}) or ({N}, p, {n}), got {np.shape(C)}")
    p = C.shape[1]
    QNb = _weights("dlqe_batch: QN", QN, N, G.shape[2])
    RNb = _weights("dlqe_batch: RN", RN, N, p)
    if np.min(np.linalg.eigvalsh(RNb)) <= 0:
        raise ValueError("dlqe_batch: RN must be positive definite")
    with np.errstate(all="ignore"):
        CT = _mT(C)
        At = _mT(A)
        Gd = CT @ np.linalg.solve(RNb, C)
        Hd = G @ QNb @ _mT(G)
        P, conv = dare_sda(At, _sym(Gd), _sym(Hd), tol=tol)
        Pz = np.where(conv[:, None, None], P, 0.0)
        res, _ = _dare_residual(At, CT, _sym(Hd), RNb, Pz)
        PCt = Pz @ CT
        K_f = _mT(np.linalg.solve(C @ PCt + RNb, _mT(PCt)))  # (C P C^T + RN) symmetric
        ok = conv & (res < res_tol) & _finite(K_f) & _finite(P)
    res = np.where(conv, res, np.nan)
    return (np.where(ok[:, None, None], K_f, np.nan), np.where(ok[:, None, None], P, np.nan), ok, res)


# --------------------------------------------------------------------------- (54a) Lyapunov
def dlyap_batch(A: np.ndarray, Q: np.ndarray, *, tol: float = 1e-15, maxiter: int = 64, res_tol: float = 1e-9):
    """Solutions of the discrete Lyapunov (Stein) equations ``A P A^T - P + Q = 0`` for a batch.

    ``P = sum_{k>=0} A^k Q A^kT`` summed by doubling (Smith's squared iteration)::

        P_0 = Q, A_0 = A;   P_{j+1} = P_j + A_j P_j A_j^T,   A_{j+1} = A_j^2

    so that ``P_j`` holds ``2^j`` terms (16 steps for ``rho(A) = 0.999``).  Only batched
    products.  When ``Q`` excites every mode (``(A, Q^1/2)`` controllable, as ``B_e W B_e^T`` in
    (54a)), convergence of the doubling is itself the certificate that ``rho(A) < 1``: a
    non-decaying ``A^(2^j)`` never meets the stop test, an unstable one overflows.

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
    Q : ndarray, shape (N, n, n)
        Symmetric positive semidefinite.
    tol : float
        Stop a member when the increment ``|A_j P_j A_j^T|_F <= tol |P_j|_F``.
    maxiter : int
    res_tol : float
        Accept when ``|A P A^T - P + Q|_F <= res_tol |P|_F``.

    Returns
    -------
    P : ndarray, shape (N, n, n)
        NaN where not ``ok``.
    ok : ndarray of bool, shape (N,)
    residual : ndarray, shape (N,)
        Relative residual.
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise ValueError(f"dlyap_batch: A must have shape (N, n, n), got {A.shape}")
    N, n, _ = A.shape
    Q = _check_batch("dlyap_batch: Q", Q, (n, n), N)
    P = np.array(Q)
    conv = np.zeros(N, dtype=bool)
    act = np.flatnonzero(_finite(A) & _finite(Q))
    Aj, Pj = A[act], P[act]
    with np.errstate(all="ignore"):
        for _ in range(int(maxiter)):
            if act.size == 0:
                break
            inc = Aj @ Pj @ _mT(Aj)
            Pj = _sym(Pj + inc)
            P[act] = Pj
            d, nP = _fro(inc), _fro(Pj)
            fin = np.isfinite(d) & np.isfinite(nP)
            done = fin & (d <= tol * nP)
            conv[act[done]] = True
            keep = fin & ~done
            act, Aj, Pj = act[keep], Aj[keep], Pj[keep]
            Aj = Aj @ Aj
        Pz = np.where(conv[:, None, None], P, 0.0)
        res = _fro(A @ Pz @ _mT(A) - Pz + Q) / np.maximum(_fro(Pz), 1e-300)
        ok = conv & (res <= res_tol)
    return np.where(ok[:, None, None], P, np.nan), ok, np.where(conv, res, np.nan)


def _lyap_separated(F1, G1, F2, Q11, Q21, Q22, *, tol: float = 1e-10, maxiter: int = 64, res_tol: float = 1e-9):
    """(54a) in the coordinates ``(x, e = x - x_hat)``, where the extended matrix is block triangular.

    ``T = [[I, 0], [I, -I]]`` (``T = T^-1``) turns ``A_e`` into ``A' = T A_e T = [[F1, G1], [0, F2]]``
    with ``F1 = A - B K``, ``G1 = B K``, ``F2 = (I - K_f C) A`` (separation principle) and the
    noise input into ``B' = T B_e = [[0, B], [-K_f, (I - K_f C) B]]``.  The doubling of
    :func:`dlyap_batch` runs on the n x n blocks of ``A'^T = [[x, 0], [y, z]]`` (``x = F1^T``,
    ``y = G1^T``, ``z = F2^T``; with the transpose stored, every product has a plain or a
    left-transposed operand, numpy's fast cases): the powers stay block triangular (4 block
    products per squaring instead of one 2n x 2n product = 8 blocks) and the increment
    ``A' P' A'^T`` of the symmetric ``P' = [[P11, P21^T], [P21, P22]]`` takes 9 block products.
    About 2.5x faster than the 2n x 2n iteration.  ``P_ext = T P' T^T``.

    Parameters
    ----------
    F1, G1, F2 : ndarray, shape (N, n, n)
    Q11, Q21, Q22 : ndarray, shape (N, n, n)
        Blocks of ``B' W B'^T`` (``Q21`` the lower-left one).

    Returns
    -------
    P11, P21, P22 : ndarray, shape (N, n, n)
        Blocks of ``P'`` (zero where not ``ok``).
    ok : ndarray of bool, shape (N,)
    residual : ndarray, shape (N,)
        Relative residual of the transformed equation (equivalent to (54a) up to the
        similarity ``T``, ``cond T = 2.6``).
    """
    mT = _mT

    def increment(x, y, z, P11, P21, P22):  # blocks 11, 21, 22 of A' P' A'^T = At^T P' At
        U = P11 @ x + mT(P21) @ y
        V = P21 @ x + P22 @ y
        return mT(x) @ U + mT(y) @ V, mT(z) @ V, mT(z) @ (P22 @ z)

    x0, y0, z0 = (np.ascontiguousarray(mT(a)) for a in (F1, G1, F2))
    N = F1.shape[0]
    out = [Q11.copy(), Q21.copy(), Q22.copy()]
    conv = np.zeros(N, dtype=bool)
    act = np.flatnonzero(_finite(F1) & _finite(G1) & _finite(F2))
    x, y, z = x0[act], y0[act], z0[act]
    P11, P21, P22 = (o[act] for o in out)
    with np.errstate(all="ignore"):
        for _ in range(int(maxiter)):
            if act.size == 0:
                break
            i11, i21, i22 = increment(x, y, z, P11, P21, P22)
            P11, P21, P22 = P11 + i11, P21 + i21, P22 + i22
            d = _trace(i11) + _trace(i22)  # A' P' A'^T and P' are >= 0: traces are nuclear norms
            nP = _trace(P11) + _trace(P22)
            fin = np.isfinite(d) & np.isfinite(nP)
            stop = ~fin | (d <= tol * nP)
            if stop.any():
                for o, b in zip(out, (P11, P21, P22)):
                    o[act[stop]] = b[stop]
                conv[act[stop]] = fin[stop]
                keep = ~stop
                act, x, y, z, P11, P21, P22 = (a[keep] for a in (act, x, y, z, P11, P21, P22))
            x, y, z = x @ x, y @ x + z @ y, z @ z  # At^2 = [[x^2, 0], [y x + z y, z^2]]
        c = conv[:, None, None]
        P11, P21, P22 = (np.where(c, b, 0.0) for b in out)
        P11, P22 = _sym(P11), _sym(P22)
        i11, i21, i22 = increment(x0, y0, z0, P11, P21, P22)
        r = np.sqrt(_fro(i11 - P11 + Q11) ** 2 + 2 * _fro(i21 - P21 + Q21) ** 2 + _fro(i22 - P22 + Q22) ** 2)
        nP = np.sqrt(_fro(P11) ** 2 + 2 * _fro(P21) ** 2 + _fro(P22) ** 2)
        res = r / np.maximum(nP, 1e-300)
        ok = conv & (res <= res_tol)
    return P11, P21, P22, ok, np.where(conv, res, np.nan)


def extended_system_batch(A, B, K, K_f, C):
    """Batched :func:`spinlin.analysis.saturation.extended_system`: the matrices of Zhang2019 (53).

    ``x_ext = (x, x_hat)``, ``w_ext = (w_meas (p), w_act (m))``::

        A_e = [[A, -B K], [K_f C A, (I - K_f C) A - B K]],   B_e = [[0, B], [K_f, K_f C B]]
        C_e = [0, -K],   D_e = [0, I]

    (with the corrected (52): ``K_f C_d B_d w_act``, see :mod:`spinlin.analysis.saturation`).

    Parameters
    ----------
    A (N, n, n), B (N, n, m), K (N, m, n), K_f (N, n, p), C (p, n) or (N, p, n)

    Returns
    -------
    A_e (N, 2n, 2n), B_e (N, 2n, p + m), C_e (N, m, 2n), D_e (m, p + m)
    """
    N, n, m = B.shape
    C = np.broadcast_to(C, (N,) + np.shape(C)[-2:])
    p = C.shape[1]
    KfC = K_f @ C
    BK = B @ K
    A_e = np.empty((N, 2 * n, 2 * n))
    A_e[:, :n, :n] = A
    A_e[:, :n, n:] = -BK
    A_e[:, n:, :n] = KfC @ A
    A_e[:, n:, n:] = A - KfC @ A - BK
    B_e = np.zeros((N, 2 * n, p + m))
    B_e[:, :n, p:] = B
    B_e[:, n:, :p] = K_f
    B_e[:, n:, p:] = KfC @ B
    C_e = np.zeros((N, m, 2 * n))
    C_e[:, :, n:] = -K
    D_e = np.hstack([np.zeros((m, p)), np.eye(m)])
    return A_e, B_e, C_e, D_e


# --------------------------------------------------------------------------- tails
_GH_X, _GH_W = np.polynomial.hermite.hermgauss(40)


def log_quadform_tail_2d_batch(lam1, lam2, t, *, min_nodes: int = 32, max_nodes: int = 8192,
                               rtol: float = 1e-14) -> np.ndarray:
    """Vectorised ``log P(lam1 z1^2 + lam2 z2^2 > t)`` for independent standard normals.

    The quantity of :func:`spinlin.analysis.saturation.log_quadform_tail_2d` (the swashplate cone limit),
    by two quadratures chosen per member, both with the dominant factor ``exp(-t / (2 lam1))``
    (``lam1 >= lam2``) kept analytically so that the result never underflows:

    * polar coordinates (``z = rho (cos phi, sin phi)``, ``rho^2`` chi-square with 2 degrees of
      freedom, ``P(rho^2 > s) = exp(-s/2)``)::

          P = exp(-t / (2 lam1)) (1/pi) int_{-pi/2}^{pi/2} exp(-b sin^2 phi / (cos^2 phi + r sin^2 phi)) dphi

      with ``r = lam2 / lam1``, ``b = t (1 - r) / (2 lam1)``.  The integrand is periodic and
      analytic: the trapezoid rule converges geometrically.  Start with ``max(min_nodes,
      8 sqrt(b))`` nodes (the peak at ``phi = 0`` has width ``~ 1/sqrt(2 b)``, the rule's error for
      such a peak is ``~ exp(-M^2 / b)``), rounded up to a power of two, and double (reusing the
      nodes) until two successive sums agree to ``rtol``;
    * thin cones (``r < 1e-4`` and ``z_max = sqrt(t / lam2) >= 15``): conditioning on ``z2``,
      ``P = E[erfc(sqrt((t - lam2 z2^2) / (2 lam1)))] + P(|z2| > z_max)``, with 40-point
      Gauss-Hermite quadrature (the conditional term is nearly constant over the Gaussian's support).

    Members for which neither applies or the trapezoid does not converge by ``max_nodes`` are
    integrated adaptively (``scipy.integrate.quad`` on the polar form with break points at the
    peak).  (The scalar ``log_quadform_tail_2d`` integrates over ``|z2| < z_max`` adaptively and
    misses the peak for thin cones, e.g. ``(1, 1e-6, 100)`` gives -284 instead of -52.54; not used here.)

    Parameters
    ----------
    lam1, lam2 : array_like, shape (N,)
        Variances (order irrelevant; the larger must be > 0) [N^2].
    t : array_like, shape (N,)
        Threshold [N^2].

    Returns
    -------
    ndarray, shape (N,)
        Natural logs (0 where ``t <= 0``, NaN where an input is NaN or both variances are 0).
    """
    l1, l2, tt = np.broadcast_arrays(np.asarray(lam1, dtype=float), np.asarray(lam2, dtype=float),
                                     np.asarray(t, dtype=float))
    shape = l1.shape
    with np.errstate(invalid="ignore"):
        hi = np.maximum(l1, l2).ravel()
        lo = np.maximum(np.minimum(l1, l2), 0.0).ravel()
    tt = tt.ravel()
    out = np.full(hi.shape, np.nan)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(hi) & np.isfinite(lo) & np.isfinite(tt) & (hi > 0)
    out[valid & (tt <= 0)] = 0.0
    work = np.flatnonzero(valid & (tt > 0))
    r = lo[work] / hi[work]
    with np.errstate(divide="ignore"):
        zmax = np.sqrt(tt[work] / lo[work])  # inf for lam2 = 0
    thin = (r < 1e-4) & (zmax >= 15)
    fallback = []
    # thin cones: Gauss-Hermite in z2 (z2 = sqrt(2) x)
    idx = work[thin]
    if idx.size:
        x2 = _GH_X**2
        y = (tt[idx, None] - 2 * lo[idx, None] * x2) / (2 * hi[idx, None])
        inner = (np.exp(r[thin, None] * x2) * scipy.special.erfcx(np.sqrt(y))) @ _GH_W / np.sqrt(np.pi)
        with np.errstate(divide="ignore"):
            xo = zmax[thin] / np.sqrt(2)
            log_outer = np.where(np.isfinite(xo), np.log(scipy.special.erfcx(xo)) - xo * xo, -np.inf)
        out[idx] = np.logaddexp(np.log(inner) - tt[idx] / (2 * hi[idx]), log_outer)
    # the others: trapezoid rule on the polar form
    work, r = work[~thin], r[~thin]
    b = tt[work] * (1 - r) / (2 * hi[work])
    M0 = np.maximum(min_nodes, 2.0 ** np.ceil(np.log2(np.maximum(8 * np.sqrt(b), 1.0)))).astype(int)
    for M in np.unique(M0):  # members grouped by their starting node count
        sel = np.flatnonzero(M0 == M)
        rs, bs = r[sel], b[sel]
        T = _trapezoid_mean(bs, rs, int(M), 0.0)
        val = np.full(sel.size, np.nan)
        todo = np.arange(sel.size)
        Mk = int(M)
        while todo.size and Mk <= max_nodes:
            T2 = 0.5 * (T + _trapezoid_mean(bs[todo], rs[todo], Mk, 0.5))  # 2 Mk nodes
            conv = np.abs(T2 - T) <= rtol * T2
            val[todo[conv]] = T2[conv]
            todo, T = todo[~conv], T2[~conv]
            Mk *= 2
        with np.errstate(divide="ignore"):
            out[work[sel]] = np.log(val) - tt[work[sel]] / (2 * hi[work[sel]])
        fallback.extend(work[sel[todo]])
    for i in fallback:  # rare: adaptive quadrature of the polar form
        out[i] = _log_tail_polar_quad(float(hi[i]), float(lo[i]), float(tt[i]))
    return out.reshape(shape)


def _trapezoid_mean(b: np.ndarray, r: np.ndarray, M: int, offset: float) -> np.ndarray:
    """Mean of ``exp(-b sin^2/(cos^2 + r sin^2))`` at ``phi_j = -pi/2 + (j + offset) pi / M``, j < M."""
    phi = -0.5 * np.pi + (np.arange(M) + offset) * (np.pi / M)
    s2 = np.sin(phi) ** 2
    c2 = np.cos(phi) ** 2
    return np.exp(-b[:, None] * (s2 / (c2 + r[:, None] * s2))).mean(axis=1)


def _log_tail_polar_quad(lam1: float, lam2: float, t: float) -> float:
    """Adaptive-quadrature version of the polar form of :func:`log_quadform_tail_2d_batch` (lam1 >= lam2)."""
    import scipy.integrate

    r = lam2 / lam1
    b = t * (1 - r) / (2 * lam1)
    w = 1 / np.sqrt(max(b, 1e-300))
    pts = sorted({0.0, *(s * k * w for k in (1, 3, 10, 30) for s in (-1, 1) if k * w < 1.5)})
    val, _ = scipy.integrate.quad(lambda ph: np.exp(-b * np.sin(ph) ** 2 / (np.cos(ph) ** 2 + r * np.sin(ph) ** 2)),
                                  -np.pi / 2, np.pi / 2, points=pts, epsabs=0.0, epsrel=1e-13, limit=1000)
    return float(np.log(val / np.pi) - t / (2 * lam1))


def _log_tails(mean, sigma, lo, hi):
    """Vectorised :func:`spinlin.analysis.saturation.log_gaussian_tails` -> (log P(X < lo), log P(X > hi))."""
    with np.errstate(invalid="ignore", divide="ignore"):
        l_lo = np.where(np.isfinite(lo), scipy.special.log_ndtr((lo - mean) / sigma), -np.inf)
        l_hi = np.where(np.isfinite(hi), scipy.special.log_ndtr((mean - hi) / sigma), -np.inf)
    return l_lo, l_hi


# --------------------------------------------------------------------------- the pipeline
@dataclass(frozen=True, eq=False)
class SaturationBatch:
    """Result of :func:`saturation_batch`: :class:`~spinlin.analysis.saturation.SaturationResult` for N points.

    Float arrays carry NaN for members with ``ok`` False.

    Attributes
    ----------
    vehicle_name : tuple of str
    kind : str
    dt : float
        Sample time [s].
    noise : NoiseModel
    states : tuple of str
        Design-model states (reduced [+ ``f_P``]).
    meas_states : tuple of str
        Measured states (48).
    hovers : HoverArrays
    A_d, B_d : ndarray, shapes (N, n, n), (N, n, m)
        ZOH model (46).
    K : ndarray, shape (N, m, n)
        Discrete LQR gain.
    K_f : ndarray, shape (N, n, p)
        Kalman gain of (49).
    C : ndarray, shape (p, n)
        Measurement matrix (48).
    P_ext : ndarray, shape (N, 2n, 2n)
        Covariance of ``(x, x_hat)``, (54a).
    P_u : ndarray, shape (N, m, m)
        Input covariance (54b) [N^2].
    sigma_u : ndarray, shape (N, m)
        [N].
    thrust : ndarray, shape (N,)
        Hover thrust ``f_bar`` [N].
    log_p : ndarray, shape (N,)
        Natural log of the per-step probability of saturating any limit.
    log_p_parts : dict of str -> ndarray (N,)
        Per limit, as ``SaturationResult.log_p_parts``.
    limits : dict of str -> ndarray (N,)
    lqr_ok, kalman_ok, lyapunov_ok : ndarray of bool, shape (N,)
        Stage verdicts (``hovers.ok`` for the hover).
    lqr_residual, kalman_residual, lyapunov_residual : ndarray, shape (N,)
        Relative residuals of the two DAREs and of (54a).
    """

    vehicle_name: tuple
    kind: str
    dt: float
    noise: NoiseModel
    states: tuple
    meas_states: tuple
    hovers: HoverArrays
    A_d: np.ndarray
    B_d: np.ndarray
    K: np.ndarray
    K_f: np.ndarray
    C: np.ndarray
    P_ext: np.ndarray
    P_u: np.ndarray
    sigma_u: np.ndarray
    thrust: np.ndarray
    log_p: np.ndarray
    log_p_parts: dict
    limits: dict
    lqr_ok: np.ndarray
    kalman_ok: np.ndarray
    lyapunov_ok: np.ndarray
    lqr_residual: np.ndarray
    kalman_residual: np.ndarray
    lyapunov_residual: np.ndarray
    stage_times: dict = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.vehicle_name)

    @property
    def ok(self) -> np.ndarray:
        """Members through every stage (hover, LQR, Kalman filter, Lyapunov)."""
        return self.hovers.ok & self.lqr_ok & self.kalman_ok & self.lyapunov_ok

    @property
    def n_failed(self) -> int:
        return int(np.count_nonzero(~self.ok))

    @property
    def log10_p(self) -> np.ndarray:
        """``log10`` of the per-step saturation probabilities."""
        return self.log_p * LOG10E

    @property
    def probability(self) -> np.ndarray:
        """Per-step probabilities (may underflow to 0 below ~1e-308; use ``log_p``)."""
        return np.exp(self.log_p)

    @cached_property
    def closed_loop_spectral_radius(self) -> np.ndarray:
        """``max |eig(A_e)|`` per member (computed on first access).

        By the separation principle ``A_e`` is similar to ``[[A - B K, B K], [0, (I - K_f C) A]]``
        (coordinates ``(x, x - x_hat)``), so its spectrum is the union of two n x n spectra.
        """
        out = np.full(len(self), np.nan)
        idx = np.flatnonzero(self.ok)
        if idx.size:
            A, B, K, Kf = self.A_d[idx], self.B_d[idx], self.K[idx], self.K_f[idx]
            e1 = np.abs(np.linalg.eigvals(A - B @ K)).max(axis=1)
            e2 = np.abs(np.linalg.eigvals(A - Kf @ self.C @ A)).max(axis=1)
            out[idx] = np.maximum(e1, e2)
        return out

    def __getitem__(self, i: int) -> SaturationResult:
        """Member ``i`` as a :class:`~spinlin.analysis.saturation.SaturationResult` (``ValueError`` if it failed)."""
        i = int(i)
        if not self.ok[i]:
            stage = ("hover" if not self.hovers.ok[i] else "LQR (DARE)" if not self.lqr_ok[i]
                     else "Kalman filter (dual DARE)" if not self.kalman_ok[i] else "Lyapunov equation (54a)")
            raise ValueError(f"batch member {i} ({self.vehicle_name[i]}): failed at the {stage} stage")
        A_e, B_e, C_e, D_e = extended_system_batch(self.A_d[i:i + 1], self.B_d[i:i + 1], self.K[i:i + 1],
                                                   self.K_f[i:i + 1], self.C)
        m = self.B_d.shape[2]
        sig = np.array([self.noise.sigma_of(s) for s in self.meas_states])
        W = np.diag(np.concatenate([sig**2, np.full(m, self.noise.sigma_actuator**2)]))
        return SaturationResult(
            vehicle_name=self.vehicle_name[i], dt=self.dt, noise=self.noise, K=self.K[i], K_f=self.K_f[i],
            P_ext=self.P_ext[i], P_u=self.P_u[i], sigma_u=self.sigma_u[i], thrust=float(self.thrust[i]),
            log_p=float(self.log_p[i]), log_p_parts={k: float(v[i]) for k, v in self.log_p_parts.items()},
            limits={k: (None if not np.isfinite(v[i]) else float(v[i])) for k, v in self.limits.items()},
            closed_loop_spectral_radius=float(self.closed_loop_spectral_radius[i]),
            matrices={"A_d": self.A_d[i], "B_d": self.B_d[i], "C_d": self.C, "A_e": A_e[0], "B_e": B_e[0],
                      "C_e": C_e[0], "D_e": D_e, "W": W},
        )


def saturation_batch(
    vehicles: Sequence[Vehicle],
    noise: NoiseModel = NoiseModel(),
    dt: float = 1e-3,
    *,
    Q: np.ndarray | None = None,
    R: np.ndarray | None = None,
    guess: np.ndarray | None = None,
    check_pbh: bool = False,
    timing: bool = False,
) -> SaturationBatch:
    """Vectorised :func:`spinlin.analysis.saturation.saturation_analysis` for N vehicles (Zhang2019 (46)-(54)).

    Parameters
    ----------
    vehicles : sequence of Vehicle
        Sharing ``kind``, ``gyro``, ``thrust_speed``, ``drag_model`` and whether ``tau_mot > 0``.
    noise : NoiseModel
        Measurement and actuator noise (SPEC §5 defaults), shared by the batch.
    dt : float
        Sample time [s] (1 kHz in Zhang2019).
    Q, R : ndarray, optional
        Discrete LQR weights, (n, n) / (m, m) or per member; default Zhang2019 Sec. 4.
    guess : array_like, optional
        Starting body rates for :func:`spinlin.analysis.batch.pipeline.solve_hover_batch` [rad/s].
    check_pbh : bool
        Also run the discrete PBH test of :func:`spinlin.analysis.lqr.design_lqr`
        (:func:`spinlin.analysis.batch.pipeline.pbh_batch`, about 40 % more run time) and flag members it calls
        not stabilisable.  Without it a non-stabilisable member is still flagged, by the DARE
        (no stabilising solution: the doubling does not converge).
    timing : bool
        Record the wall time of each stage in ``stage_times`` [s].

    Returns
    -------
    SaturationBatch

    Raises
    ------
    ValueError
        Empty or mixed batch, bad ``dt`` or weights.
    """
    import time

    clock = time.perf_counter
    times = {}
    t0 = clock()
    vehicles = list(vehicles)
    if not vehicles:
        raise ValueError("saturation_batch: need at least one vehicle")
    if not isinstance(noise, NoiseModel):
        raise ValueError(f"saturation_batch: noise must be a NoiseModel, got {type(noise).__name__}")
    if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
        raise ValueError(f"saturation_batch: dt = {dt!r} must be > 0 s")
    N = len(vehicles)
    params = ModelParams.from_vehicles(vehicles)  # ValueError for mixed options
    kind = params.kind
    motor_flags = {v.kind == "fixed-axis" and v.tau_mot > 0 for v in vehicles}
    if len(motor_flags) > 1:
        raise ValueError("saturation_batch: some vehicles have tau_mot > 0 and some not; the design model "
                         "(motor-augmented or not) must be shared across the batch")
    motor = motor_flags.pop()

    # hover and design model (Zhang2019 (11)-(12), (34)/(36)/(43))
    hov = solve_hover_batch(vehicles, guess, params=params)
    times["hover"] = clock() - t0
    t1 = clock()
    Ac, Bc = linearize_batch(params, hov, reduced=True, motor=motor)
    states = state_names(reduced=True, motor=motor)
    n, m = Bc.shape[1], Bc.shape[2]
    times["linearize"] = clock() - t1

    # (46) ZOH
    t1 = clock()
    Ad, Bd = zoh_batch(Ac, Bc, float(dt))
    times["zoh"] = clock() - t1

    # discrete LQR (Zhang2019 Sec. 4 weights, as design_lqr on the discrete model)
    t1 = clock()
    Q0, R0 = zhang_costs_batch(states, m)
    Q = Q0 if Q is None else Q
    R = R0 if R is None else R
    alive = hov.ok & _finite(Ad) & _finite(Bd)
    if check_pbh:
        rep = pbh_batch(np.where(alive[:, None, None], Ad, np.nan), np.where(alive[:, None, None], Bd, np.nan),
                        discrete=True)
        alive &= rep.stabilizable
        times["pbh"] = clock() - t1
        t1 = clock()
    Al = np.where(alive[:, None, None], Ad, np.nan)
    K, _, lqr_ok, lqr_res = dlqr_batch(Al, Bd, Q, R)
    times["dlqr"] = clock() - t1

    # (47)-(49) Kalman filter
    t1 = clock()
    meas = tuple(s for s in states if not s.startswith("v_"))  # (48), as estimation.measured_states
    C = np.eye(n)[[states.index(s) for s in meas]]
    sig = np.array([noise.sigma_of(s) for s in meas])
    Al = np.where(lqr_ok[:, None, None], Ad, np.nan)
    K_f, _, kal_ok, kal_res = dlqe_batch(Al, Bd, C, np.eye(m) * noise.sigma_actuator**2, np.diag(sig**2))
    times["dlqe"] = clock() - t1

    # (51)-(53) extended system, (54a) Lyapunov, (54b) input covariance
    t1 = clock()
    good = lqr_ok & kal_ok
    P_ext = np.full((N, 2 * n, 2 * n), np.nan)
    lyap_ok = np.zeros(N, dtype=bool)
    lyap_res = np.full(N, np.nan)
    idx = np.flatnonzero(good)
    if idx.size:
        A_, B_, K_, Kf_ = Ad[idx], Bd[idx], K[idx], K_f[idx]
        BK = B_ @ K_
        KfC = Kf_ @ C
        F2 = A_ - KfC @ A_
        B2 = B_ - KfC @ B_  # (I - K_f C) B
        sa2 = noise.sigma_actuator**2
        Q11 = sa2 * (B_ @ _mT(B_))
        Q21 = sa2 * (B2 @ _mT(B_))
        Q22 = (Kf_ * sig**2) @ _mT(Kf_) + sa2 * (B2 @ _mT(B2))
        P11, P21, P22, lyap_ok[idx], lyap_res[idx] = _lyap_separated(A_ - BK, BK, F2, Q11, Q21, Q22)
        Pe = np.empty((idx.size, 2 * n, 2 * n))
        Pe[:, :n, :n] = P11  # P_ext = T P' T^T, T = [[I, 0], [I, -I]]
        Pe[:, :n, n:] = P11 - _mT(P21)
        Pe[:, n:, :n] = P11 - P21
        Pe[:, n:, n:] = P11 - P21 - _mT(P21) + P22
        P_ext[idx] = np.where(lyap_ok[idx, None, None], _sym(Pe), np.nan)
    with np.errstate(invalid="ignore"):
        # (54b): u_true = C_e x_ext + D_e w_ext = -K x_hat + w_act
        Pxh = P_ext[:, n:, n:]
        P_u = K @ Pxh @ _mT(K) + np.eye(m) * noise.sigma_actuator**2
        P_u = _sym(P_u)
        sigma_u = np.sqrt(np.diagonal(P_u, axis1=1, axis2=2))
    times["lyapunov"] = clock() - t1

    # probabilities per step
    t1 = clock()
    ok = hov.ok & lqr_ok & kal_ok & lyap_ok
    f_bar = hov.thrust
    with np.errstate(invalid="ignore", divide="ignore"):
        if kind == "fixed-axis":
            f_lo = np.array([v.f_min for v in vehicles])
            f_hi = np.array([v.f_max for v in vehicles])
            l_lo, l_hi = _log_tails(f_bar, sigma_u[:, 0], f_lo, f_hi)
            parts = {"f_min": l_lo, "f_max": l_hi}
            limits = {"f_min": f_lo, "f_max": f_hi}
        else:
            n_hat = hov.n_P_C / np.linalg.norm(hov.n_P_C, axis=1, keepdims=True)
            var_par = np.einsum("ni,nij,nj->n", n_hat, P_u, n_hat)
            k_f = params.k_f
            omega_h = np.sqrt(params.mass * GRAVITY / k_f)
            band = np.array([v.rotor_speed_band for v in vehicles])
            lo_f = k_f * (band[:, 0] * omega_h) ** 2
            hi_f = k_f * (band[:, 1] * omega_h) ** 2
            l_lo, l_hi = _log_tails(f_bar, np.sqrt(var_par), lo_f, hi_f)
            Pr = np.eye(3) - n_hat[:, :, None] * n_hat[:, None, :]
            lam = np.full((N, 3), np.nan)
            iv = np.flatnonzero(ok)
            if iv.size:
                lam[iv] = np.linalg.eigvalsh(Pr[iv] @ P_u[iv] @ Pr[iv])[:, ::-1]
            a_max = np.array([v.alpha_max for v in vehicles])
            lam2 = np.maximum(lam[:, 1], 0.0)
            c_lo, c_hi, t_alpha, c_alpha = swashplate_corrections(f_bar, var_par, lam[:, 0], lam2, lo_f, hi_f, a_max)
            l_lo, l_hi = l_lo + c_lo, np.minimum(l_hi + c_hi, 0.0)
            l_alpha = log_quadform_tail_2d_batch(lam[:, 0], lam2, t_alpha) + c_alpha
            parts = {"rotor_low": l_lo, "rotor_high": l_hi, "alpha_max": l_alpha}
            limits = {"thrust_low": lo_f, "thrust_high": hi_f, "alpha_max": a_max}
        log_p = np.logaddexp.reduce(np.stack(list(parts.values())), axis=0)
    nan1 = lambda a: np.where(ok.reshape((N,) + (1,) * (a.ndim - 1)), a, np.nan)  # noqa: E731
    parts = {k: nan1(v) for k, v in parts.items()}
    times["probability"] = clock() - t1
    times["total"] = clock() - t0
    return SaturationBatch(
        vehicle_name=tuple(v.name for v in vehicles), kind=kind, dt=float(dt), noise=noise, states=states,
        meas_states=meas, hovers=hov, A_d=Ad, B_d=Bd, K=nan1(K), K_f=nan1(K_f), C=C, P_ext=nan1(P_ext),
        P_u=nan1(P_u), sigma_u=nan1(sigma_u), thrust=f_bar, log_p=nan1(log_p), log_p_parts=parts,
        limits=limits, lqr_ok=lqr_ok, kalman_ok=kal_ok, lyapunov_ok=lyap_ok, lqr_residual=lqr_res,
        kalman_residual=kal_res, lyapunov_residual=lyap_res, stage_times=times if timing else {},
    )
