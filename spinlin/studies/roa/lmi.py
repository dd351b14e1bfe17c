"""LMI certificate of the region of attraction: an invariant ellipsoid of the saturated linear loop.

:func:`lmi_roa` (:func:`design_roa` for an :class:`~spinlin.analysis.lqr.LQRDesign`): an ellipsoid
``E(P) = {x : x^T P x <= 1}`` that is contractively invariant for ``x' = A x + B sat(-K x)``,
``|u_i| <= u_max_i``, by Hu & Lin (2001), *Control Systems with Actuator Saturation*, Thm 7.1.2
(the auxiliary-feedback form of the generalized sector condition of Tarbouriech et al. (2011),
Sec. 3); see :mod:`spinlin.studies.roa`.  Solved with cvxpy (CLARABEL, SCS fallback) in scaled
coordinates, with a-posteriori checks of the solver's answer.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ...analysis.lqr import LQRDesign
from .inputs import InputBox, ROAInputError, StateBox, default_scales, input_box

__all__ = ["EllipsoidROA", "lmi_roa", "design_roa", "decay_margin", "DECAY_FRACTION"]

#: Default decay margin of the LMI as a fraction of the slowest closed-loop decay (issue #12 §3).
DECAY_FRACTION = 0.2


@dataclass(frozen=True, eq=False)
class EllipsoidROA:
    """An invariant ellipsoid ``E(P) = {x : x^T P x <= 1}`` inside the ROA of the saturated loop.

    Attributes
    ----------
    P : ndarray, shape (n, n)
        Shape matrix in the model's SI units (m, m/s, rad, rad/s, N).
    H : ndarray, shape (m, n)
        Auxiliary feedback of the generalized sector condition [N / state unit]; ``E(P)`` lies
        in its linear region ``|h_j x| <= u_max_j``.
    K : ndarray, shape (m, n)
        The LQR gain certified.
    u_max : ndarray, shape (m,)
        Input box half-widths [N].
    scales : ndarray, shape (n,)
        State scaling used for the solve and for ``alpha`` (state units).
    states : tuple of str
        State names (may be empty).
    objective : str
        ``'shape'`` (maximise ``alpha``: ``alpha * unit ball of the scaled states`` inside ``E``)
        or ``'logdet'`` (maximise ``log det`` of the scaled ``Q``: volume).
    objective_value : float
        Optimal value as returned by the solver (``alpha^2`` or ``log det Q_z``).
    eps : float
        Decay margin [1/s].
    status : str
        cvxpy status (``'optimal'`` or ``'optimal_inaccurate'``).
    solver : str
    checks : dict
        A-posteriori checks on the returned ``P, H``: ``max_vertex_eig`` (largest eigenvalue of
        ``Q_z^{-1/2} (sym(...) + 2 eps Q_z) Q_z^{-1/2}`` over the vertices, ~0 or below),
        ``certified_decay`` (``eps - max_vertex_eig / 2`` [1/s]: ``V`` decays at least like
        ``exp(-2 certified_decay t)``; > 0 or the solve is rejected) and ``max_linear_region``
        (``max_j h_j Q h_j^T / u_max_j^2``, <= 1 by construction); with a state box also
        ``max_state_box`` (``max_k sqrt(c_k^T Q c_k) / b_k``, <= 1 by construction).
    state_box : StateBox or None
        The state constraints ``|c_k^T x| <= b_k`` imposed on ``E`` (None: none).
    """

    P: np.ndarray
    H: np.ndarray
    K: np.ndarray
    u_max: np.ndarray
    scales: np.ndarray
    states: tuple
    objective: str
    objective_value: float
    eps: float
    status: str
    solver: str
    checks: dict = field(default_factory=dict)
    state_box: StateBox | None = None

    @property
    def n(self) -> int:
        """Number of states."""
        return self.P.shape[0]

    @property
    def P_scaled(self) -> np.ndarray:
        """``S P S``: the shape matrix in scaled coordinates ``z = x / scales`` [-]."""
        return self.scales[:, None] * self.P * self.scales[None, :]

    @property
    def alpha(self) -> float:
        """Radius of the largest scaled ball inside ``E``: ``1/sqrt(lambda_max(S P S))`` [-]."""
        return float(1.0 / math.sqrt(np.linalg.eigvalsh(self.P_scaled)[-1]))

    @property
    def volume_radius(self) -> float:
        """Volume-equivalent radius in scaled coordinates, ``det(S P S)^(-1/(2n))`` [-]
        (geometric mean of the semi-axes)."""
        sign, logdet = np.linalg.slogdet(self.P_scaled)
        return float(math.exp(-logdet / (2 * self.n)))

    def semi_axes_scaled(self) -> np.ndarray:
        """Semi-axes of ``E`` in scaled coordinates.

        Returns
        -------
        ndarray, shape (n,)
            ``1/sqrt(eig(S P S))``, ascending [-].
        """
        return np.sort(1.0 / np.sqrt(np.linalg.eigvalsh(self.P_scaled)))

    def value(self, x: np.ndarray) -> np.ndarray:
        """Lyapunov function ``V(x) = x^T P x``.

        Parameters
        ----------
        x : ndarray, shape (..., n)
            Deviations in SI units (m, m/s, rad, rad/s, N).

        Returns
        -------
        ndarray, shape (...)
            ``V`` [-]; ``<= 1`` inside ``E``.
        """
        x = np.asarray(x, dtype=float)
        if x.shape[-1] != self.n:
            raise ROAInputError("x", x.shape, f"last axis must have length n = {self.n}")
        return np.einsum("...i,ij,...j->...", x, self.P, x)

    def contains(self, x: np.ndarray) -> np.ndarray:
        """Membership in ``E``.

        Parameters
        ----------
        x : ndarray, shape (..., n)
            Deviations in SI units.

        Returns
        -------
        ndarray of bool, shape (...)
            ``x^T P x <= 1``.
        """
        return self.value(x) <= 1.0

    def radius_along(self, d: np.ndarray) -> np.ndarray:
        """Largest ``t`` with ``t d`` in ``E``: ``1/sqrt(d^T P d)``.

        Parameters
        ----------
        d : ndarray, shape (..., n)
            Direction(s) in SI units (not normalised: for a unit vector ``t`` is the radius in
            the units of ``d``; for ``d = scales * d_z`` with a unit ``d_z`` it is the scaled radius).

        Returns
        -------
        ndarray, shape (...)
            ``t`` [-].
        """
        return 1.0 / np.sqrt(self.value(d))

    def slice_form(self, U: np.ndarray) -> np.ndarray:
        """Quadratic form of the slice of ``E`` by the plane ``{U c}`` (other coordinates zero).

        Parameters
        ----------
        U : ndarray, shape (n, k)
            Columns: the physical vector (SI units) of one display unit along each plane axis.

        Returns
        -------
        ndarray, shape (k, k)
            ``U^T P U`` [1/display unit^2]: the slice is ``{c : c^T (U^T P U) c <= 1}``.
        """
        U = np.asarray(U, dtype=float)
        return U.T @ self.P @ U

    def boundary_points(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Random points on the boundary ``x^T P x = 1``.

        ``x = L^{-T} e`` with ``P = L L^T`` and ``e`` uniform on the unit sphere (these favour the
        long axes of ``E``).

        Parameters
        ----------
        n : int
            Number of points.
        rng : numpy.random.Generator

        Returns
        -------
        ndarray, shape (n, n_states)
            SI units.
        """
        L = np.linalg.cholesky(self.P)
        e = rng.standard_normal((n, self.n))
        e /= np.linalg.norm(e, axis=1, keepdims=True)
        return np.linalg.solve(L.T, e.T).T

    def as_dict(self) -> dict:
        """JSON-ready dict (matrices as nested lists, SI units)."""
        return {"P": self.P.tolist(), "H": self.H.tolist(), "K": self.K.tolist(), "u_max": self.u_max.tolist(),
                "scales": self.scales.tolist(), "states": list(self.states), "objective": self.objective,
                "objective_value": self.objective_value, "eps": self.eps, "status": self.status,
                "solver": self.solver, "alpha": self.alpha, "volume_radius": self.volume_radius,
                "checks": dict(self.checks),
                "state_box": None if self.state_box is None else {
                    **self.state_box.as_dict(), "reach": self.state_box.reach(np.linalg.inv(self.P)).tolist()}}


def _check_inputs(A, B, K, u_max, scales):
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    K = np.asarray(K, dtype=float)
    u_max = np.atleast_1d(np.asarray(u_max, dtype=float))
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ROAInputError("A", A.shape, "must be a square (n, n) matrix")
    n = A.shape[0]
    if B.ndim == 1:
        B = B[:, None]
    if B.ndim != 2 or B.shape[0] != n:
        raise ROAInputError("B", B.shape, f"must have shape (n, m) with n = {n}")
    m = B.shape[1]
    if K.ndim == 1 and m == 1:
        K = K[None, :]
    if K.shape != (m, n):
        raise ROAInputError("K", K.shape, f"must have shape (m, n) = ({m}, {n})")
    if u_max.shape != (m,):
        raise ROAInputError("u_max", u_max.tolist(), f"must have {m} entries (one per input)")
    if not np.all(np.isfinite(u_max)) or np.any(u_max <= 0):
        raise ROAInputError("u_max", u_max.tolist(), "entries must be finite and > 0")
    for name, M in (("A", A), ("B", B), ("K", K)):
        if not np.all(np.isfinite(M)):
            raise ROAInputError(name, "non-finite entries", "must be finite")
    if scales is None:
        scales = np.ones(n)
    scales = np.asarray(scales, dtype=float)
    if scales.shape != (n,) or not np.all(np.isfinite(scales)) or np.any(scales <= 0):
        raise ROAInputError("scales", scales.tolist(), f"must be {n} finite positive numbers")
    ev = np.linalg.eigvals(A - B @ K)
    if np.max(ev.real) >= 0:
        raise ROAInputError("K", f"max Re eig(A - B K) = {np.max(ev.real):.4g}",
                            "must stabilise the linear loop (all Re < 0)")
    return A, B, K, u_max, scales


def lmi_roa(A: np.ndarray, B: np.ndarray, K: np.ndarray, u_max: np.ndarray, *, scales: np.ndarray | None = None,
            states: Sequence[str] = (), objective: str = "shape", eps: float = 1e-3,
            state_box: StateBox | None = None, reference: np.ndarray | None = None,
            solver: str | None = None) -> EllipsoidROA:
    """Invariant ellipsoid of ``x' = A x + B sat(-K x)``, ``|u_i| <= u_max_i`` (Hu & Lin (2001) Thm 7.1.2).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        [1/s] (SI state units).
    B : ndarray, shape (n, m)
        [state unit / (s N)].
    K : ndarray, shape (m, n)
        Gain [N / state unit]; ``A - B K`` must be Hurwitz.
    u_max : ndarray, shape (m,)
        Symmetric saturation levels [N], > 0.
    scales : ndarray, shape (n,), optional
        State scales (state units, default 1): the problem is solved for ``z = x / scales`` and
        ``w = u / u_max`` (conditioning) and ``'shape'`` refers to the unit ball in ``z``.
    states : sequence of str, optional
        State names (stored).
    objective : {'shape', 'logdet', 'reference'}
        ``'shape'``: maximise ``beta = alpha^2`` s.t. ``Q_z >= beta I`` (the ball of radius
        ``alpha`` in scaled coordinates is inside ``E``; Hu & Lin (2001) Sec. 7.1.2 with the
        shape reference set a ball).  ``'logdet'``: maximise ``log det Q_z`` (volume).
        ``'reference'``: maximise ``beta`` with ``beta X_R`` inside ``E``, ``X_R`` the convex hull of
        ``+-reference`` (Hu & Lin (2001) Sec. 7.1.2, polytopic shape reference set):
        ``[[1/beta^2, x_i^T], [x_i, Q]] >= 0``; ``objective_value = 1/beta^2``.
    eps : float
        Decay margin [1/s] >= 0: ``sym(A_i Q) <= -2 eps Q`` at every vertex.
    state_box : StateBox, optional
        State constraints ``|c_k^T x| <= b_k`` on ``E`` (issue #12 §3): ``c_k^T Q c_k <= b_k^2``
        (:func:`~spinlin.studies.roa.inputs.state_box`).
    reference : ndarray, shape (k, n), optional
        Vertices of the shape reference set (SI units), objective ``'reference'`` only.
    solver : str, optional
        cvxpy solver (default CLARABEL, then SCS if CLARABEL fails).

    Returns
    -------
    EllipsoidROA

    Raises
    ------
    ROAInputError
        Shape mismatch, non-positive ``u_max`` or ``scales``, ``A - B K`` not Hurwitz, unknown
        objective, or the LMI infeasible / not solved (``field='lmi'``).

    Notes
    -----
    The vertex enumeration, the scaling and the a-posteriori checks are written here by hand
    (no library states this LMI); the semidefinite program itself is cvxpy's.  After the solve,
    ``(Q, Y)`` is divided by ``max_j y_j Q^{-1} y_j^T / u_max_j^2`` when that exceeds 1 (solver
    tolerance), which keeps the vertex inequalities (homogeneous in ``(Q, Y)``) and makes the
    linear-region condition hold exactly; likewise for the state box.
    """
    import cvxpy as cp

    A, B, K, u_max, scales = _check_inputs(A, B, K, u_max, scales)
    if objective not in ("shape", "logdet", "reference"):
        raise ROAInputError("objective", objective, "must be 'shape', 'logdet' or 'reference'")
    Rz = None
    if objective == "reference":
        R = np.atleast_2d(np.asarray(reference if reference is not None else np.zeros((0, A.shape[0])), dtype=float))
        if R.ndim != 2 or R.shape[1] != A.shape[0] or R.shape[0] == 0 or not np.all(np.isfinite(R)) \
                or np.any(np.all(R == 0, axis=1)):
            raise ROAInputError("reference", R.shape, f"objective 'reference' needs finite non-zero points (k, {A.shape[0]})")
        Rz = R / scales[None, :]
    elif reference is not None:
        raise ROAInputError("reference", "given", "only with objective='reference'")
    if not (np.isfinite(eps) and eps >= 0):
        raise ROAInputError("eps", eps, "must be finite and >= 0 (1/s)")
    S = np.diag(scales)
    Si = np.diag(1.0 / scales)
    Az = Si @ A @ S
    Bz = Si @ B @ np.diag(u_max)
    Kz = np.diag(1.0 / u_max) @ K @ S
    Cz = None
    if state_box is not None:
        if not isinstance(state_box, StateBox) or state_box.C.shape[1] != A.shape[0]:
            raise ROAInputError("state_box", getattr(state_box, "C", state_box),
                                f"must be a StateBox with rows of length n = {A.shape[0]}")
        Cz = (state_box.C * scales[None, :]) / state_box.bounds[:, None]  # c^T x / b = (S c / b)^T z
    prob, Q, Y = _lmi_problem(cp, Az, Bz, Kz, eps, objective, Cz, Rz)
    status, used = _solve(cp, prob, Q, solver)
    Qz, Yz, lin, c, worst, decay, box = _certify(Az, Bz, Kz, np.asarray(Q.value, float), np.asarray(Y.value, float),
                                                 eps, Cz)
    if decay < eps * (1 - 1e-6) and not _vertices_feasible(cp, Az, Bz, Kz, eps, used):
        # a (near-)degenerate Q satisfies the vertex inequalities trivially: ask the homogeneous
        # problem (Q >= I, no size bound) whether the requested margin is attainable at all
        raise ROAInputError("lmi", f"margin eps = {eps:g} 1/s not attainable (status {status})",
                            "the vertex inequalities of Hu & Lin (2001) Thm 7.1.2 are infeasible")
    if not decay > 0:
        raise ROAInputError("lmi", f"max vertex eigenvalue {worst:.3g} (status {status})",
                            "the solver's (Q, Y) does not satisfy the vertex inequalities (no certified decay)")
    Pz = np.linalg.inv(Qz)
    Pz = 0.5 * (Pz + Pz.T)
    Hz = Yz @ Pz
    P = Si @ Pz @ Si
    H = np.diag(u_max) @ Hz @ Si
    return EllipsoidROA(P=0.5 * (P + P.T), H=H, K=K, u_max=u_max, scales=scales, states=tuple(states),
                        objective=objective, objective_value=float(prob.value), eps=float(eps), status=status,
                        solver=used, state_box=state_box,
                        checks={"max_vertex_eig": worst, "certified_decay": decay,
                                "max_linear_region": float(np.max(lin)), "rescaled_by": max(c, 1.0),
                                **({} if box is None else {"max_state_box": float(np.max(box))})})


def _vertex_lmis(cp, Az, Bz, Kz, Q, Y, eps) -> list:
    """``sym(A Q + B(-D_i K Q - (I - D_i) Y)) + 2 eps Q <= 0`` for the ``2^m`` vertices ``D_i`` (scaled form)."""
    m = Bz.shape[1]
    cons = []
    for bits in itertools.product((0.0, 1.0), repeat=m):
        D = np.diag(bits)
        M = Az @ Q + Bz @ (-(D @ Kz) @ Q - (np.eye(m) - D) @ Y)
        cons.append(M + M.T + 2 * eps * Q << 0)
    return cons


def _lmi_problem(cp, Az, Bz, Kz, eps, objective: str, Cz=None, Rz=None):
    """The semidefinite program of :func:`lmi_roa` in scaled coordinates: ``(problem, Q, Y)``.

    Vertex inequalities, the linear region of ``H`` (``[[1, y_j], [y_j^T, Q]] >= 0``, ``u`` scaled
    to ``w = u / u_max``), the state box (rows ``Cz`` already divided by their bounds:
    ``c^T Q c <= 1``) and the objective (``'shape'``: ``max beta`` with ``Q >= beta I``;
    ``'logdet'``: ``max log det Q``; ``'reference'``: ``min g`` with ``[[g, z_i^T], [z_i, Q]] >= 0`` for the
    scaled reference points ``Rz``, i.e. ``z_i^T P z_i <= g = 1/beta^2``).
    """
    n, m = Bz.shape
    Q = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((m, n))
    cons = _vertex_lmis(cp, Az, Bz, Kz, Q, Y, eps)
    for j in range(m):
        blk = cp.bmat([[np.ones((1, 1)), Y[j:j + 1, :]], [Y[j:j + 1, :].T, Q]])
        cons.append(0.5 * (blk + blk.T) >> 0)
    for c in ([] if Cz is None else Cz):
        cons.append(c @ Q @ c <= 1.0)
    if objective == "shape":
        beta = cp.Variable()
        cons.append(Q - beta * np.eye(n) >> 0)
        prob = cp.Problem(cp.Maximize(beta), cons)
    elif objective == "reference":
        g = cp.Variable()
        for z in Rz:
            blk = cp.bmat([[cp.reshape(g, (1, 1), order="C"), z[None, :]], [z[:, None], Q]])
            cons.append(0.5 * (blk + blk.T) >> 0)
        prob = cp.Problem(cp.Minimize(g), cons)
    else:
        prob = cp.Problem(cp.Maximize(cp.log_det(Q)), cons)
    return prob, Q, Y


def _solve(cp, prob, Q, solver: str | None) -> tuple[str, str]:
    """Solve with ``solver`` (default CLARABEL, then SCS): ``(status, solver used)``; ``ROAInputError``
    (``field='lmi'``) when no solver returns an optimal point."""
    tried = [solver] if solver else ["CLARABEL", "SCS"]
    status, used, last_exc = None, None, None
    for s in tried:
        try:
            with warnings.catch_warnings():  # "solution may be inaccurate": reported in status, re-checked below
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=s)
        except cp.error.SolverError as exc:  # pragma: no cover - depends on the solver
            last_exc = exc
            continue
        status, used = prob.status, s
        if status in ("optimal", "optimal_inaccurate"):
            break
    if status not in ("optimal", "optimal_inaccurate") or Q.value is None:
        raise ROAInputError("lmi", status if status else str(last_exc),
                            "the LMI of Hu & Lin (2001) Thm 7.1.2 is infeasible or was not solved")
    return status, used


def _certify(Az, Bz, Kz, Qz, Yz, eps, Cz=None):
    """A-posteriori checks of the solver's scaled ``(Q, Y)`` (see the Notes of :func:`lmi_roa`).

    Symmetrises ``Q``, rescales ``(Q, Y)`` so that the linear-region and state-box conditions hold
    exactly and evaluates the vertex inequalities normalised by ``Q``.  Returns ``(Q, Y,
    linear-region values, rescale factor c, largest vertex eigenvalue, certified decay rate of
    sqrt(V) [1/s], state-box reach sqrt(c^T Q c) / b or None)``.
    """
    m = Bz.shape[1]
    Qz = 0.5 * (Qz + Qz.T)
    w = np.linalg.eigvalsh(Qz)
    if w[0] <= 0:
        raise ROAInputError("lmi", f"lambda_min(Q) = {w[0]:.3g}", "solver returned a Q that is not positive definite")
    # exact linear-region containment (homogeneous rescale of (Q, Y), see Notes)
    lin = np.array([Yz[j] @ np.linalg.solve(Qz, Yz[j]) for j in range(m)])
    box2 = None if Cz is None else np.einsum("ki,ij,kj->k", Cz, Qz, Cz)
    c = max(float(np.max(lin)), float(np.max(box2)) if box2 is not None else 0.0)
    if c > 1.0:
        Qz, Yz = Qz / c, Yz / c
        lin = lin / c
        box2 = None if box2 is None else box2 / c
    # a-posteriori vertex check, normalised by Q_z
    w2, V2 = np.linalg.eigh(Qz)
    Qih = V2 @ np.diag(1.0 / np.sqrt(w2)) @ V2.T
    worst = -np.inf
    for bits in itertools.product((0.0, 1.0), repeat=m):
        D = np.diag(bits)
        M = Az @ Qz + Bz @ (-(D @ Kz) @ Qz - (np.eye(m) - D) @ Yz)
        L = Qih @ (M + M.T + 2 * eps * Qz) @ Qih
        worst = max(worst, float(np.linalg.eigvalsh(0.5 * (L + L.T))[-1]))
    decay = float(eps - 0.5 * worst)  # certified decay rate of sqrt(V) [1/s]
    return Qz, Yz, lin, c, worst, decay, None if box2 is None else np.sqrt(box2)


def _vertices_feasible(cp, Az, Bz, Kz, eps, solver) -> bool:
    """Is there ``Q >= I``, ``Y`` with ``sym(A Q + B(-D_i K Q - (I - D_i) Y)) <= -2 eps Q`` at every vertex?
    (The vertex inequalities are homogeneous in ``(Q, Y)``, so ``Q >= I`` only fixes the scale.)"""
    n, m = Bz.shape
    Q = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((m, n))
    cons = [Q >> np.eye(n)] + _vertex_lmis(cp, Az, Bz, Kz, Q, Y, eps)
    prob = cp.Problem(cp.Minimize(0), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        try:
            prob.solve(solver=solver)
        except cp.error.SolverError:  # pragma: no cover
            return False
    return prob.status in ("optimal", "optimal_inaccurate")


def decay_margin(A: np.ndarray, B: np.ndarray, K: np.ndarray, fraction: float = DECAY_FRACTION) -> float:
    """Decay margin ``eps = fraction * min_i |Re lambda_i(A - B K)|`` [1/s] of the LMI.

    The slowest closed-loop mode of the linear loop decays like ``exp(-min|Re lambda| t)``; asking
    ``V = x^T P x`` to decay at least like ``exp(-2 eps t)`` with ``eps`` a stated fraction of it
    makes the certificate non-trivial (issue #12 §3: "a decay rate that is not negligible").

    Parameters
    ----------
    A, B, K : ndarray
        As :func:`lmi_roa`.
    fraction : float
        In (0, 1).

    Returns
    -------
    float
        [1/s].
    """
    if not (np.isfinite(fraction) and 0 < fraction < 1):
        raise ROAInputError("fraction", fraction, "must be in (0, 1)")
    ev = np.linalg.eigvals(np.asarray(A, float) - np.asarray(B, float).reshape(len(A), -1) @ np.atleast_2d(K))
    if np.max(ev.real) >= 0:
        raise ROAInputError("K", f"max Re eig(A - B K) = {np.max(ev.real):.4g}", "must stabilise the linear loop")
    return float(fraction * np.min(np.abs(ev.real)))


def design_roa(design: LQRDesign, *, box: InputBox | None = None, scales: np.ndarray | None = None,
               objective: str = "shape", eps: float = 1e-3, state_box: StateBox | None = None,
               reference: np.ndarray | None = None, solver: str | None = None) -> EllipsoidROA:
    """:func:`lmi_roa` for a continuous :class:`spinlin.analysis.lqr.LQRDesign`.

    Parameters
    ----------
    design : LQRDesign
        Continuous design (``design.model.dt is None``).
    box : InputBox, optional
        Default :func:`input_box` of the design's vehicle and hover.
    scales : ndarray, optional
        Default :func:`default_scales`.
    objective, eps, state_box, reference, solver
        As :func:`lmi_roa`.

    Returns
    -------
    EllipsoidROA
    """
    model = design.model
    if model.dt is not None:
        raise ROAInputError("design.model.dt", model.dt, "the LMI is for a continuous design (dt = None)")
    box = input_box(model.vehicle, model.hover, model.inputs) if box is None else box
    scales = default_scales(model.states, model.hover.omega_bar, box.u_max) if scales is None else scales
    return lmi_roa(model.A, model.B, design.K, box.u_max, scales=scales, states=model.states,
                   objective=objective, eps=eps, state_box=state_box, reference=reference,
                   solver=solver)
