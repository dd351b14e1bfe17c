"""Continuous LQR of a batch of pairs (stage 4 of :mod:`.pipeline`, Zhang2019 Sec. 4).

:func:`lqr_batch` solves N continuous algebraic Riccati equations with a hand-written batched
solver (structure-preserving doubling; Hamiltonian eigenvectors + Newton-Kleinman as fallback):
no library batches CARE solves.  :func:`zhang_costs_batch` gives the Zhang2019 Sec. 4 weights.
Members without a stabilising solution are flagged (``LQRBatch.ok``) and carry NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ._arrays import _as_batch_pair, _mT

__all__ = ["zhang_costs_batch", "LQRBatch", "lqr_batch"]


def zhang_costs_batch(states: Sequence[str], n_inputs: int = 1, position: float = 1.0, roll_pitch: float = 10.0,
                      input_weight: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Zhang2019 Sec. 4 weights for the states ``states`` (as :func:`spinlin.analysis.lqr.zhang_costs`).

    Positions ``position`` [1/m^2], roll and pitch ``roll_pitch`` [1/rad^2], others 0, input
    ``input_weight`` [1/N^2].  Returns ``Q (n, n)``, ``R (m, m)``.
    """
    states = list(states)
    q = np.zeros(len(states))
    for i, nm in enumerate(states):
        if nm in ("s_x", "s_y", "s_z"):
            q[i] = position
        elif nm in ("phi", "theta"):
            q[i] = roll_pitch
    return np.diag(q), input_weight * np.eye(int(n_inputs))


@dataclass(frozen=True, eq=False)
class LQRBatch:
    """Continuous LQR gains of N pairs (``u = -K x``), as :class:`~spinlin.analysis.lqr.LQRDesign`.

    Attributes
    ----------
    K : ndarray, shape (N, m, n)
        Gains [input units / state units]; NaN where ``ok`` is False.
    S : ndarray, shape (N, n, n)
        Stabilising solutions of the CARE.
    closed_loop_eigenvalues : ndarray, complex, shape (N, n)
        Eigenvalues of ``A - B K`` [1/s], sorted by real part.
    residual : ndarray, shape (N,)
        ``|A^T S + S A - S B R^-1 B^T S + Q|_F / max(|Q|_F, |A^T S|_F)`` [-].
    ok : ndarray of bool, shape (N,)
        A stabilising solution was found (finite, residual < 1e-8, ``A - B K`` stable).
    method : ndarray of str, shape (N,)
        Solver that produced each member (``"sda"``, ``"eig"``; ``""`` when failed).
    """

    K: np.ndarray
    S: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    residual: np.ndarray
    ok: np.ndarray
    method: np.ndarray


def _care_sda(A: np.ndarray, G: np.ndarray, Q: np.ndarray, tol: float = 1e-14, maxiter: int = 60):
    """Structure-preserving doubling algorithm (SDA) for ``A^T X + X A - X G X + Q = 0``, batched.

    Cayley transform of the Hamiltonian with shift ``gamma`` (per member
    ``|A|_F / sqrt(n)``), written in the first standard symplectic form
    ``M = [[E, 0], [-H, I]]``, ``L = [[I, G], [0, E^T]]``::

        A_g = A - gamma I,   W = A_g^T + Q A_g^-1 G,
        E_0 = I + 2 gamma W^-T,   G_0 = 2 gamma A_g^-1 G W^-1,   H_0 = 2 gamma W^-1 Q A_g^-1,

    then doubling ``E' = E (I + G H)^-1 E``, ``G' = G + E (I + G H)^-1 G E^T``,
    ``H' = H + E^T H (I + G H)^-1 E`` with ``H_k -> X`` quadratically (rate
    ``max |(lambda + gamma)/(lambda - gamma)|^(2^k)`` over the closed-loop eigenvalues).
    Each step is one batched 12x12 solve and a few batched matmuls (no eigen-decomposition).
    Only unconverged members are iterated.  Returns ``(X, converged)``.
    """
    N, n, _ = A.shape
    I = np.eye(n)
    gamma = np.maximum(np.linalg.norm(A, "fro", axis=(1, 2)) / np.sqrt(n), 1e-3)[:, None, None]
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        Ag = A - gamma * I
        Agi = np.linalg.inv(Ag)
        W = _mT(Ag) + Q @ Agi @ G
        Wi = np.linalg.inv(W)
        E = I + 2 * gamma * _mT(Wi)
        Gk = 2 * gamma * (Agi @ G @ Wi)
        Hk = 2 * gamma * (Wi @ Q @ Agi)
        Gk = 0.5 * (Gk + _mT(Gk))
        Hk = 0.5 * (Hk + _mT(Hk))
        conv = np.zeros(N, dtype=bool)
        act = np.flatnonzero(np.isfinite(Hk).all(axis=(1, 2)) & np.isfinite(Gk).all(axis=(1, 2)) & np.isfinite(E).all(axis=(1, 2)))
        Ea, Ga, Ha = E[act], Gk[act], Hk[act]
        for _ in range(maxiter):
            if act.size == 0:
                break
            Zi = np.linalg.inv(I + Ga @ Ha)  # batched inverse + matmul: faster than solve with 2n columns
            Y1, Y2 = Zi @ Ea, Zi @ Ga
            ET = _mT(Ea)
            Hn = Ha + ET @ Ha @ Y1
            Ga = Ga + Ea @ Y2 @ ET
            Ea = Ea @ Y1
            Hn = 0.5 * (Hn + _mT(Hn))
            Ga = 0.5 * (Ga + _mT(Ga))
            dH = np.linalg.norm(Hn - Ha, axis=(1, 2))
            nH = np.linalg.norm(Hn, axis=(1, 2))
            Ha = Hn
            Hk[act] = Ha
            fin = np.isfinite(dH) & np.isfinite(nH)
            done = fin & (dH <= tol * nH)
            conv[act[done]] = True
            keep = fin & ~done
            act, Ea, Ga, Ha = act[keep], Ea[keep], Ga[keep], Ha[keep]
    return Hk, conv


def _lyap_eig(U: np.ndarray, Uinv: np.ndarray, lam: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Solve ``F^T X + X F = -C`` for ``F = U diag(lam) U^-1`` (batched, Re lam < 0).

    With ``X~ = U^T X U``: ``lam_i X~_ij + X~_ij lam_j = -(U^T C U)_ij``.
    """
    Ct = _mT(U) @ C @ U
    Xt = -Ct / (lam[:, :, None] + lam[:, None, :])
    X = (_mT(Uinv) @ Xt @ Uinv).real
    return 0.5 * (X + _mT(X))


def _care_eig(A: np.ndarray, G: np.ndarray, Q: np.ndarray, refine: int = 2, gap_tol: float = 1e-10):
    """CARE from the stable invariant subspace of the Hamiltonian plus Newton-Kleinman refinement.

    ``H = [[A, -G], [-Q, -A^T]]``; one batched ``np.linalg.eig``; the n eigenvectors ``[U; W]``
    with Re < 0 give ``X_0 = W U^-1``; then ``refine`` steps
    ``(A - G X_k)^T D + D (A - G X_k) = -Res(X_k)``, ``X_{k+1} = X_k + D``, the Lyapunov
    equation solved in the eigenbasis ``U`` of ``A - G X_0 = U diag(lambda_s) U^-1`` (the first
    step is an exact Newton step, later ones chord steps with the same factorisation).
    Returns ``(X, ok)``; ``ok`` False when the spectrum has no clean stable/unstable split.
    """
    N, n, _ = A.shape
    AT = _mT(A)
    H = np.concatenate([np.concatenate([A, -G], axis=2), np.concatenate([-Q, -AT], axis=2)], axis=1)
    w, V = np.linalg.eig(H)
    order = np.argsort(w.real, axis=-1, kind="stable")
    w = np.take_along_axis(w, order, axis=-1)
    V = np.take_along_axis(V, order[:, None, :n], axis=-1)  # the n stable eigenvectors
    nH = np.linalg.norm(H, "fro", axis=(1, 2))
    good = (w[:, n - 1].real < -gap_tol * nH) & (w[:, n].real > gap_tol * nH)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        # placeholders keep the batched solves of bad members regular; a singular U shows up
        # in the residual check of the caller
        U = np.where(good[:, None, None], V[:, :n], np.eye(n))
        Wv = np.where(good[:, None, None], V[:, n:], 0.0)
        lam = np.where(good[:, None], w[:, :n], -1.0)
        Uinv = np.linalg.inv(U)
        X = (Wv @ Uinv).real
        X = 0.5 * (X + _mT(X))
        for _ in range(int(refine)):
            X = X + _lyap_eig(U, Uinv, lam, AT @ X + X @ A - X @ G @ X + Q)
    return X, good


def lqr_batch(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, *, method: str = "sda",
              refine: int = 2, gap_tol: float = 1e-10) -> LQRBatch:
    """Continuous LQR of N pairs: a batched solver of the algebraic Riccati equation.

    ``A^T S + S A - S B R^-1 B^T S + Q = 0``, ``K = R^-1 B^T S`` (as ``control.lqr``, no cross term).

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
        State matrices [1/s].
    B : ndarray, shape (N, n, m)
        Input matrices.
    Q : ndarray, shape (n, n) or (N, n, n)
        State weights (symmetric positive semidefinite).
    R : ndarray, shape (m, m) or (N, m, m)
        Input weights (symmetric positive definite).
    method : {'sda', 'eig'}
        ``'sda'``: structure-preserving doubling (fast, default), members it fails on are
        redone with ``'eig'``; ``'eig'``: Hamiltonian eigenvectors + Newton-Kleinman.
    refine : int
        Newton-Kleinman steps of the ``'eig'`` solver (>= 0).
    gap_tol : float
        ``'eig'``: Hamiltonian eigenvalues with ``|Re| <= gap_tol |H|_F`` count as imaginary [-].

    Returns
    -------
    LQRBatch
        ``ok`` False and NaN for members without a stabilising solution (not stabilisable,
        non-finite input).

    Notes
    -----
    Hand-written because no library (python-control, scipy, slycot) solves a batch of CAREs
    in one call; ``control.lqr`` calls ``scipy.linalg.solve_continuous_are`` (QZ of the
    extended pencil) once per system.  Both solvers here (:func:`_care_sda`,
    :func:`_care_eig`) are checked against ``control.lqr`` in ``tests/test_batch.py``
    (relative difference of K <= 1e-9; about 1e-13 is observed).  Every member is verified:
    finite, relative residual < 1e-8 and ``A - B K`` stable (batched ``eigvals``).
    """
    A, B = _as_batch_pair(A, B, "lqr_batch")
    N, n, m = B.shape
    Q, R = _check_lqr_weights(Q, R, N, n, m)
    if method not in ("sda", "eig"):
        raise ValueError(f"lqr_batch: method = {method!r} must be 'sda' or 'eig'")
    if int(refine) != refine or refine < 0:
        raise ValueError(f"lqr_batch: refine = {refine!r} must be an integer >= 0")
    K_out = np.full((N, m, n), np.nan)
    S_out = np.full((N, n, n), np.nan)
    E_out = np.full((N, n), np.nan + 0j)
    res_out = np.full(N, np.nan)
    meth = np.full(N, "", dtype="<U3")
    ok = np.zeros(N, dtype=bool)
    todo = np.flatnonzero(np.isfinite(A).all(axis=(1, 2)) & np.isfinite(B).all(axis=(1, 2)))
    Qb = Q if Q.ndim == 3 else np.broadcast_to(Q, (N, n, n))
    Rb = R if R.ndim == 3 else np.broadcast_to(R, (N, m, m))
    for solver in (("sda", "eig") if method == "sda" else ("eig",)):
        if todo.size == 0:
            break
        acc, K, X, E, rel, fin = _care_round(solver, A[todo], B[todo], Qb[todo], Rb[todo], refine, gap_tol)
        idx = todo[acc]
        K_out[idx], S_out[idx], E_out[idx] = K[acc], X[acc], E[acc]
        res_out[todo] = np.where(fin, rel, np.nan)
        meth[idx] = solver
        ok[idx] = True
        todo = todo[~acc]
    return LQRBatch(K_out, S_out, E_out, res_out, ok, meth)


def _check_lqr_weights(Q, R, N: int, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """``Q`` ((n, n) or (N, n, n), symmetric positive semidefinite) and ``R`` ((m, m) or (N, m, m),
    symmetric positive definite) as float arrays; ``ValueError`` naming the rule otherwise."""
    Q = np.asarray(Q, dtype=float)
    R = np.asarray(R, dtype=float)
    if Q.shape not in ((n, n), (N, n, n)):
        raise ValueError(f"lqr_batch: Q must have shape ({n}, {n}) or ({N}, {n}, {n}), got {Q.shape}")
    if R.shape not in ((m, m), (N, m, m)):
        raise ValueError(f"lqr_batch: R must have shape ({m}, {m}) or ({N}, {m}, {m}), got {R.shape}")
    if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(R))):
        raise ValueError("lqr_batch: Q and R must be finite")
    if not np.allclose(Q, _mT(Q), rtol=0, atol=1e-12 * max(np.max(np.abs(Q)), 1e-300)):
        raise ValueError("lqr_batch: Q must be symmetric")
    if not np.allclose(R, _mT(R), rtol=0, atol=1e-12 * max(np.max(np.abs(R)), 1e-300)):
        raise ValueError("lqr_batch: R must be symmetric")
    q_min = float(np.min(np.linalg.eigvalsh(Q)))
    if q_min < -1e-12 * max(np.max(np.abs(Q)), 1e-300):
        raise ValueError(f"lqr_batch: Q must be positive semidefinite (smallest eigenvalue {q_min:.3g})")
    r_min = float(np.min(np.linalg.eigvalsh(R)))
    if r_min <= 0:
        raise ValueError(f"lqr_batch: R must be positive definite (smallest eigenvalue {r_min:.3g})")
    return Q, R


def _care_round(solver: str, Av, Bv, Qv, Rv, refine: int, gap_tol: float):
    """One solver pass of :func:`lqr_batch` over the members still to do, with the acceptance checks.

    Returns ``(accepted, K, X, closed-loop eigenvalues sorted by real part, relative residual,
    finite)``, all over the members passed in.
    """
    RinvBT = np.linalg.solve(Rv, _mT(Bv))  # (K, m, n)
    G = Bv @ RinvBT
    if solver == "sda":
        X, good = _care_sda(Av, G, Qv)
    else:
        X, good = _care_eig(Av, G, Qv, refine=refine, gap_tol=gap_tol)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        fin = good & np.isfinite(X).all(axis=(1, 2))
        X = np.where(fin[:, None, None], X, 0.0)  # placeholders for the checks below
        AtX = _mT(Av) @ X
        Res = AtX + _mT(AtX) - X @ G @ X + Qv
        scale = np.maximum(np.linalg.norm(Qv, "fro", axis=(1, 2)), np.linalg.norm(AtX, "fro", axis=(1, 2)))
        rel = np.linalg.norm(Res, "fro", axis=(1, 2)) / np.maximum(scale, 1e-300)
        K = RinvBT @ X
        E = np.linalg.eigvals(Av - Bv @ K)
        stable = (E.real < 0).all(axis=1)
    E = np.take_along_axis(E, np.argsort(E.real, axis=1, kind="stable"), axis=1)
    acc = fin & (rel < 1e-8) & stable
    return acc, K, X, E, rel, fin
