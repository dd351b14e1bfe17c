"""PBH controllability test of a batch of pairs (stage 3 of :mod:`.pipeline`, Zhang2019 Sec. 3.2.1).

:func:`pbh_batch` makes the decisions of :func:`spinlin.analysis.controllability.pbh` for N pairs
``(A, B)`` at once: batched balancing (:func:`balance_batch`, LAPACK ``gebal`` transcribed),
eigenvalues, greedy clustering of repeated eigenvalues and SVDs.  Non-finite members are
reported invalid, never raised.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

from ..controllability import pbh as _pbh
from ._arrays import _as_batch_pair, _mT

__all__ = ["balance_batch", "PBHBatch", "pbh_batch"]

_EPS = np.finfo(float).eps
#: Defaults of :func:`spinlin.analysis.controllability.pbh` (tol, stab_tol, cluster_tol), used by :func:`pbh_batch`.
_PBH_DEFAULTS = {k: p.default for k, p in inspect.signature(_pbh).parameters.items() if p.default is not inspect.Parameter.empty}


def _norm2(M: np.ndarray) -> np.ndarray:
    """Spectral norms of a batch of real matrices (N, p, q): sqrt of the largest eigenvalue of
    the Gram matrix (relative accuracy ~eps for the largest singular value; cheaper than SVD)."""
    G = _mT(M) @ M if M.shape[-1] <= M.shape[-2] else M @ _mT(M)
    return np.sqrt(np.maximum(np.linalg.eigvalsh(G)[..., -1], 0.0))


def balance_batch(A: np.ndarray) -> np.ndarray:
    """Diagonal balancing scale ``D`` (N, n) of each ``A[k]`` (LAPACK ``gebal``, job ``'S'``).

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
        Finite real matrices.

    Returns
    -------
    ndarray, shape (N, n)
        Powers of two ``d`` with ``D^-1 A D`` balanced.

    Notes
    -----
    A batched transcription of the scaling loop of LAPACK ``dgebal`` (3.12, no permutation,
    which is what :func:`spinlin.analysis.controllability.pbh` calls through
    ``scipy.linalg.matrix_balance(A, permute=False)``): sweep over the states, compare the
    2-norms ``c`` of column i and ``r`` of row i (diagonal included), scale by the power of two
    that brings ``c`` and ``r`` closest, and accept it when ``c + r`` drops below 0.95 of its
    value; repeat until a sweep changes nothing.  The loop runs over states and sweeps; each
    step is vectorised over the batch.  Equality of the scales with scipy's is checked in
    ``tests/test_batch.py``; the PBH verdicts do not depend on small differences anyway.
    """
    A = np.array(A, dtype=float)
    N, n, _ = A.shape
    sfmin1 = np.finfo(float).tiny / (2 * _EPS)
    sfmax1 = 1.0 / sfmin1
    sfmin2 = sfmin1 * 2.0
    sfmax2 = 1.0 / sfmin2
    scale = np.ones((N, n))
    noconv = np.ones(N, dtype=bool)
    for _sweep in range(200):
        if not noconv.any():
            break
        act = noconv.copy()
        noconv[:] = False
        for i in range(n):
            col = A[:, :, i]
            row = A[:, i, :]
            c = np.sqrt(np.sum(col * col, axis=-1))
            r = np.sqrt(np.sum(row * row, axis=-1))
            ca = np.max(np.abs(col), axis=-1)
            ra = np.max(np.abs(row), axis=-1)
            valid = act & (c != 0) & (r != 0)
            g = r / 2.0
            f = np.ones(N)
            s = c + r
            while True:
                mk = valid & (c < g) & (np.maximum(np.maximum(f, c), ca) < sfmax2) & (np.minimum(np.minimum(r, g), ra) > sfmin2)
                if not mk.any():
                    break
                f[mk] *= 2.0; c[mk] *= 2.0; ca[mk] *= 2.0  # noqa: E702
                r[mk] /= 2.0; g[mk] /= 2.0; ra[mk] /= 2.0  # noqa: E702
            g = c / 2.0
            while True:
                mk = valid & (g >= r) & (np.maximum(r, ra) < sfmax2) & (np.minimum(np.minimum(f, c), np.minimum(g, ca)) > sfmin2)
                if not mk.any():
                    break
                f[mk] /= 2.0; c[mk] /= 2.0; g[mk] /= 2.0; ca[mk] /= 2.0  # noqa: E702
                r[mk] *= 2.0; ra[mk] *= 2.0  # noqa: E702
            sc = scale[:, i]
            upd = valid & ((c + r) < 0.95 * s)
            upd &= ~((f < 1) & (sc < 1) & (f * sc <= sfmin1))
            upd &= ~((f > 1) & (sc > 1) & (sc >= sfmax1 / f))
            if upd.any():
                fu = np.where(upd, f, 1.0)
                scale[:, i] = sc * fu
                A[:, i, :] /= fu[:, None]
                A[:, :, i] *= fu[:, None]
                noconv |= upd
    return scale


@dataclass(frozen=True, eq=False)
class PBHBatch:
    """PBH verdicts of N pairs (Zhang2019 Sec. 3.2.1), as :class:`~spinlin.analysis.controllability.ControllabilityReport`.

    Attributes
    ----------
    controllable, stabilizable : ndarray of bool, shape (N,)
        False for invalid (non-finite) members.
    margin : ndarray, shape (N,)
        Smallest relative ``sigma_min`` over the modes with ``Re >= -stab_tol |A_b|`` [-]
        (``inf`` if there are none, NaN for invalid members).
    eigenvalues : ndarray, complex, shape (N, n)
        Cluster means at the first index of each cluster of repeated eigenvalues (as
        ``pbh``'s modes), NaN elsewhere [1/s].
    multiplicity : ndarray of int, shape (N, n)
        Cluster sizes at the cluster positions, 0 elsewhere.
    sigma_min : ndarray, shape (N, n)
        Relative ``sigma_min([lambda I - A_b, B_b]) / |[A_b B_b]|_2`` per cluster [-], NaN elsewhere.
    stable : ndarray of bool, shape (N, n)
        Per cluster, ``Re lambda < -stab_tol |A_b|`` (``|lambda| < 1 - stab_tol`` if discrete).
    valid : ndarray of bool, shape (N,)
        Finite input.
    tol : float
    """

    controllable: np.ndarray
    stabilizable: np.ndarray
    margin: np.ndarray
    eigenvalues: np.ndarray
    multiplicity: np.ndarray
    sigma_min: np.ndarray
    stable: np.ndarray
    valid: np.ndarray
    tol: float

    def __len__(self) -> int:
        return int(self.controllable.shape[0])


def pbh_batch(A: np.ndarray, B: np.ndarray, tol: float | None = None, *, stab_tol: float | None = None,
              cluster_tol: float | None = None, discrete: bool = False) -> PBHBatch:
    """PBH test of N pairs at once, same decisions as :func:`spinlin.analysis.controllability.pbh`.

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
        State matrices [1/s].
    B : ndarray, shape (N, n, m)
        Input matrices.
    tol : float, optional
        Relative tolerance on ``sigma_min([lambda I - A, B]) / |[A B]|_2`` [-].
    stab_tol : float, optional
        A mode is stable if ``Re lambda < -stab_tol |A_b|_2`` [-].
    cluster_tol : float, optional
        Eigenvalues closer than ``cluster_tol |A_b|_2`` form one repeated eigenvalue [-].
        The defaults of all three are those of :func:`spinlin.analysis.controllability.pbh` (read
        from its signature, so both stay in step).
    discrete : bool
        Discrete-time pair (stable: ``|lambda| < 1 - stab_tol``).

    Returns
    -------
    PBHBatch

    Notes
    -----
    Per member exactly the steps of ``pbh``: balance (:func:`balance_batch`, the ``gebal``
    scaling ``pbh`` uses), scale each input column to ``|A_b|_2``, batched
    ``np.linalg.eigvals``, greedy clustering in the same order as
    ``controllability._cluster`` (vectorised over the batch), then one batched SVD of all
    PBH matrices ``[lambda I - A_b, B_b]`` (real ones separately in real arithmetic).  The
    controllability-matrix cross-check of ``pbh`` is not computed.  Non-finite members are
    reported invalid (all verdicts False, margin NaN).
    """
    A, B = _as_batch_pair(A, B, "pbh_batch")
    tol = _PBH_DEFAULTS["tol"] if tol is None else tol
    stab_tol = _PBH_DEFAULTS["stab_tol"] if stab_tol is None else stab_tol
    cluster_tol = _PBH_DEFAULTS["cluster_tol"] if cluster_tol is None else cluster_tol
    if not (tol > 0 and stab_tol >= 0 and cluster_tol >= 0):
        raise ValueError(f"pbh_batch: tolerances must be tol > 0, stab_tol >= 0, cluster_tol >= 0 (got {tol}, {stab_tol}, {cluster_tol})")
    N, n, m = B.shape
    valid = np.isfinite(A).all(axis=(1, 2)) & np.isfinite(B).all(axis=(1, 2))
    ctrl = np.zeros(N, dtype=bool)
    stabz = np.zeros(N, dtype=bool)
    margin = np.full(N, np.nan)
    eig_out = np.full((N, n), np.nan + 0j)
    mult_out = np.zeros((N, n), dtype=int)
    sig_out = np.full((N, n), np.nan)
    stab_out = np.zeros((N, n), dtype=bool)
    iv = np.flatnonzero(valid)
    if iv.size == 0:
        return PBHBatch(ctrl, stabz, margin, eig_out, mult_out, sig_out, stab_out, valid, tol)
    Ab, Bb, nA, nAB = _balanced_pair(A[iv], B[iv])
    leader, mult, lam, real_lam, ctol = _clusters(np.linalg.eigvals(Ab), nA, cluster_tol)
    sigma = _cluster_sigma(Ab, Bb, nAB, leader, lam, real_lam, ctol)
    if discrete:
        stable = leader & (np.abs(lam) < 1 - stab_tol)
    else:
        stable = leader & (lam.real < -stab_tol * nA[:, None])
    with np.errstate(invalid="ignore"):
        unc = leader & ~(sigma > tol)
    ctrl[iv] = ~unc.any(axis=1)
    stabz[iv] = ~(unc & ~stable).any(axis=1)
    margin[iv] = np.where(leader & ~stable, sigma, np.inf).min(axis=1)
    eig_out[iv] = lam
    mult_out[iv] = mult * leader
    sig_out[iv] = sigma
    stab_out[iv] = stable
    return PBHBatch(ctrl, stabz, margin, eig_out, mult_out, sig_out, stab_out, valid, tol)


def _balanced_pair(Av: np.ndarray, Bv: np.ndarray):
    """Balanced pair as ``controllability._balance``: ``A_b = D^-1 A D``, ``B_b = D^-1 B`` (``D`` balancing
    ``[[A, B], [0, 0]]``) with every
    input column scaled to ``|A_b|_2``.  Returns ``(A_b, B_b, |A_b|_2, |[A_b B_b]|_2)``."""
    K, n, m = Bv.shape
    M = np.zeros((K, n + m, n + m))
    M[:, :n, :n], M[:, :n, n:] = Av, Bv
    d = balance_batch(M)[:, :n]  # the system matrix [[A, B], [0, 0]], as controllability._balance
    Ab = Av * (d[:, None, :] / d[:, :, None])
    Bb = Bv / d[:, :, None]
    nA = _norm2(Ab)
    nb = np.linalg.norm(Bb, axis=1)  # (K, m)
    fac = np.where((nb > 0) & (nA[:, None] > 0), nA[:, None] / np.where(nb > 0, nb, 1.0), 1.0)
    Bb = Bb * fac[:, None, :]
    nAB = _norm2(np.concatenate([Ab, Bb], axis=2))
    return Ab, Bb, nA, nAB


def _clusters(eigs: np.ndarray, nA: np.ndarray, cluster_tol: float):
    """Greedy clustering of the eigenvalues ``eigs (K, n)``, same order as ``controllability._cluster``.

    Returns ``(leader, mult, lam, real_lam, ctol)``: the cluster positions (first index of each
    cluster, bool (K, n)), their sizes, the cluster means at those positions (NaN elsewhere; real
    when ``|Im| <= cluster_tol |A_b|``), the real-cluster mask and the per-member distance ``ctol``.
    """
    K, n = eigs.shape
    ctol = cluster_tol * np.maximum(nA, 1e-300)
    close = np.abs(eigs[:, :, None] - eigs[:, None, :]) <= ctol[:, None, None]  # (K, n, n)
    leader = np.zeros((K, n), dtype=bool)
    owner = np.full((K, n), -1)
    for j in range(n):
        lead = owner[:, j] < 0
        leader[:, j] = lead
        grab = lead[:, None] & (owner < 0) & close[:, j, :]
        owner = np.where(grab, j, owner)
    onehot = owner[:, None, :] == np.arange(n)[None, :, None]  # (K, leader j, member i)
    mult = onehot.sum(axis=-1)
    lam = np.where(leader, (onehot * eigs[:, None, :]).sum(axis=-1) / np.maximum(mult, 1), np.nan)
    real_lam = np.abs(lam.imag) <= (cluster_tol * nA)[:, None]
    lam = np.where(real_lam, lam.real + 0j, lam)
    return leader, mult, lam, real_lam, ctol


def _cluster_sigma(Ab, Bb, nAB, leader, lam, real_lam, ctol) -> np.ndarray:
    """Relative ``sigma_min([lam I - A_b, B_b]) / |[A_b B_b]|_2`` of every cluster (NaN elsewhere).

    One batched real SVD for the real clusters, one complex SVD for the clusters with Im > 0 (and
    any without a conjugate partner); a cluster with Im < 0 takes the value of its conjugate
    partner, since ``[conj(lam) I - A, B] = conj([lam I - A, B])`` has the same singular values
    (A, B real).
    """
    K, n = lam.shape
    lower = leader & ~real_lam & (lam.imag < 0)
    upper = leader & ~real_lam & (lam.imag > 0)
    dist = np.abs(lam[:, :, None] - np.conj(lam)[:, None, :])  # (K, lower j, upper i)
    dist = np.where(lower[:, :, None] & upper[:, None, :], dist, np.inf)
    partner = np.argmin(dist, axis=2)
    has_partner = lower & (np.take_along_axis(dist, partner[:, :, None], axis=2)[..., 0] <= ctol[:, None])
    sigma = np.full((K, n), np.nan)
    I = np.eye(n)
    for sel_mask, dtype in ((leader & real_lam, float), (leader & ~real_lam & ~has_partner, complex)):
        k_s, j_s = np.nonzero(sel_mask)
        if k_s.size == 0:
            continue
        l_s = lam[k_s, j_s].real if dtype is float else lam[k_s, j_s]
        M = np.concatenate([l_s[:, None, None] * I - Ab[k_s], Bb[k_s].astype(dtype)], axis=2)
        sigma[k_s, j_s] = np.linalg.svd(M, compute_uv=False)[:, -1] / nAB[k_s]
    k_p, j_p = np.nonzero(has_partner)
    sigma[k_p, j_p] = sigma[k_p, partner[k_p, j_p]]
    return sigma
