"""Discrete-time design of a batch of pairs: ZOH (Zhang2019 (46)) and discrete LQR from the DARE.

1. :func:`zoh_batch` -- zero-order hold (46): the exponential of the stacked ``(N, n+m, n+m)``
   block matrices ``[[A, B], [0, 0]] dt`` (:func:`expm_batch`, equal to ``scipy.linalg.expm``
   to rounding and 5x faster on the stack);
2. :func:`dlqr_batch` -- discrete LQR (Zhang2019 Sec. 4 weights) from the DARE solved by the
   structure-preserving doubling algorithm :func:`dare_sda` (also the solver of the Kalman
   filter's dual DARE, :func:`spinlin.analysis.batch.kalman.dlqe_batch`).

Each doubling step needs batched matrix products and one small batched inverse (compiled with
numba when available, ``_inv``).  Stages of :func:`spinlin.analysis.batch.saturation.saturation_batch`;
checked against python-control in ``tests/test_batch_saturation.py``.
"""

from __future__ import annotations

import numpy as np

from ._arrays import _as_batch_pair, _finite, _fro, _mT, _sym, _trace, _weights

__all__ = ["expm_batch", "zoh_batch", "dare_sda", "dlqr_batch"]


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


