"""Kalman filter, extended closed loop and its covariance for a batch (Zhang2019 (47)-(54a)).

1. :func:`dlqe_batch` -- steady-state Kalman filter (47)-(49) from the dual DARE
   (:func:`spinlin.analysis.batch.discrete.dare_sda`);
2. :func:`extended_system_batch` -- the extended closed loop (51)-(53), with the corrected (52) of
   :mod:`spinlin.analysis.saturation` (``K_f C_d B_d w_act`` in the estimate row);
3. :func:`dlyap_batch` -- the discrete Lyapunov equation (54a) by doubling (``P = sum_k A^k Q A^kT``
   summed by repeated squaring); the saturation pipeline runs it on the block-triangular form of
   the separation principle (``_lyap_separated``).

Stages of :func:`spinlin.analysis.batch.saturation.saturation_batch`; members whose iteration
does not converge are flagged and carry NaN.
"""

from __future__ import annotations

import numpy as np

from ._arrays import _check_batch, _finite, _fro, _mT, _sym, _trace, _weights
from .discrete import _dare_residual, dare_sda

__all__ = ["dlqe_batch", "dlyap_batch", "extended_system_batch"]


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


