"""Region of attraction (ROA) of the saturated LQR closed loop.

Two estimates of the set of initial deviations from hover from which the LQR closed loop with
input saturation returns to hover:

1. **LMI certificate** (:func:`lmi_roa`, :func:`design_roa`): an ellipsoid
   ``E(P) = {x : x^T P x <= 1}`` that is contractively invariant for the *linearised* plant
   with a symmetric box saturation, ``x' = A x + B sat(-K x)``, ``|u_i| <= u_max_i``.  Method of
   Hu & Lin (2001), *Control Systems with Actuator Saturation*, Thm 7.1.2 (the auxiliary-feedback
   form of the generalized sector condition of Tarbouriech et al. (2011), Sec. 3): with
   ``Q = P^{-1}`` and ``Y = H Q``, for every vertex ``D_i`` of the ``2^m`` diagonal 0/1 matrices

   .. math:: \\mathrm{sym}(A Q + B(-D_i K Q - (I - D_i) Y)) \\preceq -2 \\varepsilon Q

   (``sym(M) = M + M^T``; the margin ``eps`` [1/s] makes ``V = x^T P x`` decay at least like
   ``exp(-2 eps t)``), and ``E(P)`` inside the linear region of ``H``,
   ``[[u_max_j^2, y_j], [y_j^T, Q]] >= 0`` (``y_j`` row ``j`` of ``Y``).  Inside ``E(P)``,
   ``sat(-K x)`` lies in the convex hull of ``-D_i K x - (I - D_i) H x``, hence the decay.
   Solved with cvxpy (CLARABEL, SCS fallback) in scaled coordinates ``x = S z``,
   ``u = U w`` (``S = diag(scales)``, ``U = diag(u_max)``).
2. **Empirical ROA** (:func:`empirical_radii`): along unit directions ``d`` of the scaled
   deviation space, the largest radius ``r`` such that the *nonlinear* closed loop
   (:func:`spinlin.sim.simulation.simulate`, real actuator limits) started at hover ``+ S r d``
   converges; a geometric grid of radii in one batch, then batched bisection rounds.

Plus the helpers of the hand-launch study (Zhang2019 Sec. 7.2): launch states and a fixed-step
RK4 of the saturated linear loop (settling times and Wilson intervals come from
:func:`spinlin.studies.benchmark.settling_time` and :func:`spinlin.studies.stats.proportion`).

This module is numeric only (no matplotlib); figures are in :mod:`spinlin.report.plotting_roa`.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..analysis.frames import from_cl
from ..analysis.hover import HoverSolution
from ..analysis.linearize import LinearModel
from ..analysis.lqr import LQRDesign
from ..model.state import CL
from ..model.vehicle import Vehicle

__all__ = [
    "ROAInputError",
    "InputBox",
    "EllipsoidROA",
    "ConvergenceCriterion",
    "EmpiricalROA",
    "input_box",
    "default_scales",
    "default_caps",
    "lmi_roa",
    "design_roa",
    "simulate_saturated_linear",
    "deviation_to_state",
    "state_to_deviation",
    "converges",
    "direction_caps",
    "empirical_radii",
    "random_directions",
    "hand_launch_deviation",
    "cl_tilt",
]


# --------------------------------------------------------------------------- errors
class ROAInputError(InputError):
    """Bad input to the ROA tools, or an infeasible LMI (:class:`spinlin.errors.InputError`).

    ``field`` names the offending argument (e.g. ``"u_max"``, ``"K"``, or ``"lmi"`` with the
    solver status as the value); values longer than 200 characters are shortened in the message.
    """

    what = "ROA input"
    max_value_chars = 200


# --------------------------------------------------------------------------- input box
@dataclass(frozen=True, eq=False)
class InputBox:
    """A symmetric box ``|u_i| <= u_max_i`` around the hover input, inside the admissible set.

    Attributes
    ----------
    u_max : ndarray, shape (m,)
        Half-widths [N] (``f_com - f_bar`` or the thrust-vector deviation ``F^C - f_bar n_P^C``).
    inputs : tuple of str
        Input names of the LQR model.
    rule : str
        How the box was derived (for reports).
    limits : dict
        The actuator limits it was derived from (SI units).
    """

    u_max: np.ndarray
    inputs: tuple
    rule: str
    limits: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {"u_max": self.u_max.tolist(), "inputs": list(self.inputs), "rule": self.rule,
                "limits": dict(self.limits)}


def _swash_box(f_bar: float, f_lo: float, f_hi: float, alpha_max: float) -> tuple[float, float, dict]:
    """Max-volume box ``|u_x|, |u_y| <= a``, ``|u_z| <= c`` around ``f_bar e_z`` inside the set
    ``{F : f_lo <= |F| <= f_hi, angle(F, e_z) <= alpha_max}``.

    For a box point ``F = (u_x, u_y, f_bar + u_z)``: tilt ``<= sqrt(2) a / (f_bar - c)`` (largest
    horizontal part over the smallest vertical one), ``|F| >= f_bar - c`` and ``|F| <= sqrt(2 a^2 +
    (f_bar + c)^2)`` (the corners), so the box is inside iff ``c <= f_bar - f_lo``,
    ``sqrt(2) a <= tan(alpha_max) (f_bar - c)`` and ``2 a^2 + (f_bar + c)^2 <= f_hi^2``.  The
    volume ``a(c)^2 c`` is maximised over ``c`` (bounded scalar search, scipy).
    """
    from scipy.optimize import minimize_scalar

    c_max = min(f_bar - f_lo, f_hi - f_bar)
    if not c_max > 0:
        raise ROAInputError("thrust", f_bar, f"hover thrust must lie strictly inside the limits [{f_lo}, {f_hi}] N")

    def a_of(c):
        a_tilt = math.tan(alpha_max) * (f_bar - c) / math.sqrt(2.0)
        a_mag = math.sqrt(max(f_hi**2 - (f_bar + c) ** 2, 0.0) / 2.0)
        return min(a_tilt, a_mag)

    res = minimize_scalar(lambda c: -(a_of(c) ** 2) * c, bounds=(0.0, c_max), method="bounded",
                          options={"xatol": 1e-12 * f_bar})
    c = float(res.x)
    a = a_of(c)
    return a, c, {"c_max": c_max}


def input_box(vehicle: Vehicle, hover: HoverSolution, inputs: Sequence[str] | None = None) -> InputBox:
    """Conservative symmetric input box of the LQR model (inside the true admissible set).

    - fixed-axis (input ``f_com - f_bar``, Zhang2019 (43)): the actuator clips the command to
      ``[f_min, f_max]``, so ``u_max = min(f_bar - f_min, f_max - f_bar)`` [N].
    - swashplateless (inputs ``F^C - f_bar n_P^C``, SPEC §4): thrust tilt from the body z axis
      ``<= alpha_max`` and rotor speed in ``rotor_speed_band * Omega_h`` with
      ``Omega_h = sqrt(m g / k_f)`` (as :func:`spinlin.sim.simulation.simulate` applies them), i.e.
      ``|F|`` in ``k_f (band Omega_h)^2``; the box ``|F_x|, |F_y| <= a``, ``|F_z| <= c`` of maximum
      volume inside that set (see ``_swash_box``).  Requires the hover thrust along the C z axis
      and the C z axis along the body z axis (upright hover, as bernardes2023).

    Parameters
    ----------
    vehicle : Vehicle
    hover : HoverSolution
        The hover the LQR model is linearised about.
    inputs : sequence of str, optional
        Input names (default ``("f_com",)`` or ``("F_x^C", "F_y^C", "F_z^C")``).

    Returns
    -------
    InputBox

    Raises
    ------
    ROAInputError
        Hover thrust outside the limits, or a swashplateless hover that is not upright.
    """
    f_bar = float(hover.thrust)
    if vehicle.kind == "fixed-axis":
        lo, hi = float(vehicle.f_min), float(vehicle.f_max)
        u = min(f_bar - lo, hi - f_bar)
        if not u > 0:
            raise ROAInputError("thrust", f_bar, f"hover thrust must lie strictly inside [f_min, f_max] = [{lo}, {hi}] N")
        return InputBox(np.array([u]), tuple(inputs or ("f_com",)),
                        "u_max = min(f_bar - f_min, f_max - f_bar) (command clipped to [f_min, f_max])",
                        {"f_bar": f_bar, "f_min": lo, "f_max": hi})
    z_B_C = np.asarray(hover.R_CB, float)[:, 2]
    n_P_C = np.asarray(hover.n_P_C, float)
    e_z = np.array([0.0, 0.0, 1.0])
    if np.linalg.norm(n_P_C - e_z) > 1e-9 or np.linalg.norm(z_B_C - e_z) > 1e-9:
        raise ROAInputError("hover.n_P_C", n_P_C.tolist(),
                            "box derivation needs an upright hover (n_P^C = body z in C = e_z)")
    omega_h = vehicle.hover_rotor_speed
    band = np.asarray(vehicle.rotor_speed_band, float)
    f_lo = vehicle.k_f * (band[0] * omega_h) ** 2
    f_hi = vehicle.k_f * (band[1] * omega_h) ** 2 if np.isfinite(band[1]) else math.inf
    a, c, extra = _swash_box(f_bar, f_lo, f_hi, float(vehicle.alpha_max))
    return InputBox(np.array([a, a, c]), tuple(inputs or ("F_x^C", "F_y^C", "F_z^C")),
                    "max-volume box |F_x|,|F_y| <= a, |F_z| <= c about f_bar e_z inside "
                    "{tilt <= alpha_max, k_f (band Omega_h)^2 bounds on |F|}",
                    {"f_bar": f_bar, "f_lo": f_lo, "f_hi": f_hi, "alpha_max": float(vehicle.alpha_max),
                     "rotor_speed_band": band.tolist(), "Omega_h": omega_h, **extra})


# --------------------------------------------------------------------------- scaling
def default_scales(states: Sequence[str], omega_bar: float, u_max: np.ndarray | None = None) -> np.ndarray:
    """Scale of each state for the LMI and for the random directions.

    Positions 1 m, velocities 1 m/s, angles 1 rad, body rates ``omega_bar`` [rad/s] (so a
    scaled rate of 0.3 is a 30 % spin-rate error), motor force ``u_max[0]`` [N] (else 1 N).

    Parameters
    ----------
    states : sequence of str
        Model state names (:attr:`LinearModel.states`).
    omega_bar : float
        Hover spin rate [rad/s].
    u_max : ndarray, optional
        Input box half-widths [N].

    Returns
    -------
    ndarray, shape (n,)
        In the units of each state.
    """
    out = []
    for s in states:
        if s.startswith("s_") or s.startswith("v_") or s in ("phi", "theta", "psi"):
            out.append(1.0)
        elif s in ("p", "q", "r"):
            out.append(float(omega_bar))
        elif s == "f_P":
            out.append(float(u_max[0]) if u_max is not None else 1.0)
        else:
            raise ROAInputError("states", s, "unknown state name (expected Zhang2019 (32) names or f_P)")
    return np.array(out)


def default_caps(states: Sequence[str], omega_bar: float, u_max: np.ndarray | None = None) -> np.ndarray:
    """Largest physically meaningful initial deviation per state (the search stops there).

    Positions 10 m, velocities 10 m/s, roll/pitch 90 deg (on its side), transverse rates
    ``p, q`` 2 ``omega_bar``, spin-rate error ``r`` 0.9 ``omega_bar`` (the spin never reverses),
    motor force ``u_max[0]`` (the motor state stays inside its limits).

    Parameters
    ----------
    states : sequence of str
    omega_bar : float
        [rad/s].
    u_max : ndarray, optional
        [N].

    Returns
    -------
    ndarray, shape (n,)
        In the units of each state.
    """
    out = []
    for s in states:
        if s.startswith("s_"):
            out.append(10.0)
        elif s.startswith("v_"):
            out.append(10.0)
        elif s in ("phi", "theta", "psi"):
            out.append(math.radians(90.0))
        elif s in ("p", "q"):
            out.append(2.0 * float(omega_bar))
        elif s == "r":
            out.append(0.9 * float(omega_bar))
        elif s == "f_P":
            out.append(float(u_max[0]) if u_max is not None else 1.0)
        else:
            raise ROAInputError("states", s, "unknown state name")
    return np.array(out)


# --------------------------------------------------------------------------- LMI ellipsoid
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
        (``max_j h_j Q h_j^T / u_max_j^2``, <= 1 by construction).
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
                "checks": dict(self.checks)}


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
    objective : {'shape', 'logdet'}
        ``'shape'``: maximise ``beta = alpha^2`` s.t. ``Q_z >= beta I`` (the ball of radius
        ``alpha`` in scaled coordinates is inside ``E``; Hu & Lin (2001) Sec. 7.1.2 with the
        shape reference set a ball).  ``'logdet'``: maximise ``log det Q_z`` (volume).
    eps : float
        Decay margin [1/s] >= 0: ``sym(A_i Q) <= -2 eps Q`` at every vertex.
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
    linear-region condition hold exactly.
    """
    import cvxpy as cp

    A, B, K, u_max, scales = _check_inputs(A, B, K, u_max, scales)
    if objective not in ("shape", "logdet"):
        raise ROAInputError("objective", objective, "must be 'shape' or 'logdet'")
    if not (np.isfinite(eps) and eps >= 0):
        raise ROAInputError("eps", eps, "must be finite and >= 0 (1/s)")
    n, m = B.shape
    S = np.diag(scales)
    Si = np.diag(1.0 / scales)
    Az = Si @ A @ S
    Bz = Si @ B @ np.diag(u_max)
    Kz = np.diag(1.0 / u_max) @ K @ S

    Q = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((m, n))
    cons = []
    for bits in itertools.product((0.0, 1.0), repeat=m):
        D = np.diag(bits)
        M = Az @ Q + Bz @ (-(D @ Kz) @ Q - (np.eye(m) - D) @ Y)
        cons.append(M + M.T + 2 * eps * Q << 0)
    for j in range(m):
        blk = cp.bmat([[np.ones((1, 1)), Y[j:j + 1, :]], [Y[j:j + 1, :].T, Q]])
        cons.append(0.5 * (blk + blk.T) >> 0)
    if objective == "shape":
        beta = cp.Variable()
        cons.append(Q - beta * np.eye(n) >> 0)
        prob = cp.Problem(cp.Maximize(beta), cons)
    else:
        prob = cp.Problem(cp.Maximize(cp.log_det(Q)), cons)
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
    Qz = np.asarray(Q.value, float)
    Qz = 0.5 * (Qz + Qz.T)
    Yz = np.asarray(Y.value, float)
    w = np.linalg.eigvalsh(Qz)
    if w[0] <= 0:
        raise ROAInputError("lmi", f"lambda_min(Q) = {w[0]:.3g}", "solver returned a Q that is not positive definite")
    # exact linear-region containment (homogeneous rescale of (Q, Y), see Notes)
    lin = np.array([Yz[j] @ np.linalg.solve(Qz, Yz[j]) for j in range(m)])
    c = float(np.max(lin))
    if c > 1.0:
        Qz, Yz = Qz / c, Yz / c
        lin = lin / c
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
                        solver=used, checks={"max_vertex_eig": worst, "certified_decay": decay,
                                             "max_linear_region": float(np.max(lin)), "rescaled_by": max(c, 1.0)})


def _vertices_feasible(cp, Az, Bz, Kz, eps, solver) -> bool:
    """Is there ``Q >= I``, ``Y`` with ``sym(A Q + B(-D_i K Q - (I - D_i) Y)) <= -2 eps Q`` at every vertex?
    (The vertex inequalities are homogeneous in ``(Q, Y)``, so ``Q >= I`` only fixes the scale.)"""
    n, m = Bz.shape
    Q = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((m, n))
    cons = [Q >> np.eye(n)]
    for bits in itertools.product((0.0, 1.0), repeat=m):
        D = np.diag(bits)
        M = Az @ Q + Bz @ (-(D @ Kz) @ Q - (np.eye(m) - D) @ Y)
        cons.append(M + M.T + 2 * eps * Q << 0)
    prob = cp.Problem(cp.Minimize(0), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        try:
            prob.solve(solver=solver)
        except cp.error.SolverError:  # pragma: no cover
            return False
    return prob.status in ("optimal", "optimal_inaccurate")


def design_roa(design: LQRDesign, *, box: InputBox | None = None, scales: np.ndarray | None = None,
               objective: str = "shape", eps: float = 1e-3, solver: str | None = None) -> EllipsoidROA:
    """:func:`lmi_roa` for a continuous :class:`spinlin.analysis.lqr.LQRDesign`.

    Parameters
    ----------
    design : LQRDesign
        Continuous design (``design.model.dt is None``).
    box : InputBox, optional
        Default :func:`input_box` of the design's vehicle and hover.
    scales : ndarray, optional
        Default :func:`default_scales`.
    objective, eps, solver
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
                   objective=objective, eps=eps, solver=solver)


# --------------------------------------------------------------------------- saturated linear loop
def simulate_saturated_linear(A: np.ndarray, B: np.ndarray, K: np.ndarray, u_max: np.ndarray, x0: np.ndarray,
                              duration: float, dt: float = 1e-3, record_every: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Fixed-step RK4 of ``x' = A x + B sat(-K x)`` for a batch of initial states (numpy).

    Parameters
    ----------
    A, B, K : ndarray
        As :func:`lmi_roa` (SI units).
    u_max : ndarray, shape (m,)
        [N].
    x0 : ndarray, shape (N, n)
        Initial deviations.
    duration, dt : float
        [s].
    record_every : int
        Record every this many steps.

    Returns
    -------
    t : ndarray, shape (T,)
        [s].
    X : ndarray, shape (N, T, n)
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    K = np.asarray(K, float).reshape(B.shape[1], A.shape[0])
    u_max = np.atleast_1d(np.asarray(u_max, float))
    x = np.array(x0, dtype=float, ndmin=2)
    if x.shape[1] != A.shape[0]:
        raise ROAInputError("x0", x.shape, f"must have shape (N, {A.shape[0]})")
    if not (duration > 0 and dt > 0):
        raise ROAInputError("duration", (duration, dt), "duration and dt must be > 0 s")

    def f(xx):
        u = np.clip(-xx @ K.T, -u_max, u_max)
        return xx @ A.T + u @ B.T

    n_steps = int(round(duration / dt))
    rec = [x.copy()]
    for k in range(1, n_steps + 1):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if k % record_every == 0:
            rec.append(x.copy())
    t = np.arange(len(rec)) * record_every * dt
    return t, np.stack(rec, axis=1)


# --------------------------------------------------------------------------- nonlinear closed loop
def deviation_to_state(model: LinearModel, x_dev: np.ndarray) -> np.ndarray:
    """E-frame 14-state at ``t = 0`` of hover + a deviation in the model's states.

    Maps the model's state names into the 13-vector of :func:`spinlin.analysis.frames.from_cl`
    (``s, v, phi, theta, psi, p, q, r, df``); states the model lacks are 0 (yaw ``psi``;
    ``df`` when there is no ``f_P`` state).

    Parameters
    ----------
    model : LinearModel
    x_dev : ndarray, shape (..., n)
        Deviation in SI units.

    Returns
    -------
    ndarray, shape (..., 14)
    """
    x_dev = np.asarray(x_dev, dtype=float)
    if x_dev.shape[-1] != model.n_states:
        raise ROAInputError("x_dev", x_dev.shape, f"last axis must have length {model.n_states} ({model.states})")
    x13 = np.zeros(x_dev.shape[:-1] + (CL.N_STATES,))
    for i, name in enumerate(model.states):
        x13[..., CL.NAMES.index(name)] = x_dev[..., i]
    return from_cl(model.hover, x13)


def state_to_deviation(model: LinearModel, x_cl13: np.ndarray) -> np.ndarray:
    """The model's states picked from a C/L deviation (inverse of the mapping of :func:`deviation_to_state`).

    Parameters
    ----------
    model : LinearModel
    x_cl13 : ndarray, shape (..., 13)
        :meth:`spinlin.sim.simulation.SimResult.to_cl` output ``(s, v, phi, theta, psi, p, q, r, df)``
        [m, m/s, rad, rad/s, N].

    Returns
    -------
    ndarray, shape (..., n)
        In the model's state order (yaw dropped).
    """
    idx = [CL.NAMES.index(name) for name in model.states]
    return np.asarray(x_cl13)[..., idx]


def cl_tilt(x_cl13: np.ndarray) -> np.ndarray:
    """Tilt of the spin axis ``z_C`` from ``z_E`` (SPEC §1: ``e_z^E`` in C has z component ``cos phi cos theta``).

    Parameters
    ----------
    x_cl13 : ndarray, shape (..., 13)
        C/L deviation (:class:`spinlin.model.state.CL`; uses ``delta phi, delta theta`` [rad]).

    Returns
    -------
    ndarray, shape (...)
        ``arccos(cos phi cos theta)`` [rad].
    """
    x = np.asarray(x_cl13)
    return np.arccos(np.clip(np.cos(x[..., CL.PHI]) * np.cos(x[..., CL.THETA]), -1.0, 1.0))


@dataclass(frozen=True)
class ConvergenceCriterion:
    """When a nonlinear run counts as converged to hover.

    Parameters
    ----------
    duration : float
        Simulated time [s].
    tol : float
        Final deviation (model states, divided by the scales) must have Euclidean norm below this [-].
    tilt_deg : float
        Final tilt of the spin axis (:func:`cl_tilt`) below this [deg].
    exit_radius : float
        Runs farther than this from the origin stop early (:class:`~spinlin.sim.simulation.SimOptions`) [m].
    max_rate_factor : float
        Runs with ``|omega| > max_rate_factor * omega_bar`` stop early [-].
    record_every : int
        Plant steps between records (1 ms each).
    """

    duration: float = 10.0
    tol: float = 0.05
    tilt_deg: float = 2.0
    exit_radius: float = 50.0
    max_rate_factor: float = 10.0
    record_every: int = 50

    def __post_init__(self):
        for k in ("duration", "tol", "tilt_deg", "exit_radius", "max_rate_factor"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v > 0):
                raise ROAInputError(k, v, "must be finite and > 0")
        if not (isinstance(self.record_every, (int, np.integer)) and self.record_every >= 1):
            raise ROAInputError("record_every", self.record_every, "must be an integer >= 1")

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {k: getattr(self, k) for k in ("duration", "tol", "tilt_deg", "exit_radius", "max_rate_factor",
                                              "record_every")}


def converges(design: LQRDesign, x_dev: np.ndarray, scales: np.ndarray, criterion: ConvergenceCriterion = ConvergenceCriterion(),
              *, vehicle: Vehicle | None = None, return_result: bool = False):
    """Simulate the nonlinear LQR closed loop from hover + ``x_dev`` (one batch) and test convergence.

    Plant :func:`spinlin.sim.simulation.simulate` (RK4, 1 ms, the vehicle's real actuator limits),
    controller :class:`spinlin.sim.controllers.LQRController` (1 kHz, ideal sensors).  A member
    converged when it completed (no exit, finite), and at the end its scaled model deviation has
    norm ``< criterion.tol`` and its tilt ``< criterion.tilt_deg``.

    Parameters
    ----------
    design : LQRDesign
    x_dev : ndarray, shape (N, n)
        Initial deviations in the model's states (SI units).
    scales : ndarray, shape (n,)
        State scales for the final-deviation test.
    criterion : ConvergenceCriterion
    vehicle : Vehicle, optional
        Plant (default the design's vehicle).
    return_result : bool
        Also return the :class:`~spinlin.sim.simulation.SimResult` and its (N, T, 13) C/L deviation.

    Returns
    -------
    ok : ndarray of bool, shape (N,)
    (result, x_cl) : only with ``return_result``
    """
    from ..sim.controllers import LQRController
    from ..sim.simulation import ExitStatus, SimOptions, simulate

    model = design.model
    x_dev = np.array(x_dev, dtype=float, ndmin=2)
    x0 = deviation_to_state(model, x_dev)
    opts = SimOptions(exit_radius=criterion.exit_radius, max_rate=criterion.max_rate_factor * model.hover.omega_bar,
                      record_every=int(criterion.record_every), record_measured=False)
    res = simulate(vehicle if vehicle is not None else model.vehicle, LQRController(design), x0, criterion.duration,
                   options=opts)
    x_cl = res.to_cl(model.hover)
    final = x_cl[:, -1]
    dev = state_to_deviation(model, final) / np.asarray(scales, float)
    with np.errstate(invalid="ignore"):
        ok = ((res.status == ExitStatus.COMPLETED) & np.all(np.isfinite(final), axis=1)
              & (np.linalg.norm(dev, axis=1) < criterion.tol) & (np.degrees(cl_tilt(final)) < criterion.tilt_deg))
    if return_result:
        return ok, (res, x_cl)
    return ok


def random_directions(n_dir: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Unit vectors uniform on the sphere (normalised Gaussians).

    Parameters
    ----------
    n_dir, n : int
        Number of directions and dimension.
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n_dir, n)
        Unit rows [-] (scaled coordinates when used with :func:`empirical_radii`).
    """
    d = rng.standard_normal((n_dir, n))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def direction_caps(directions_z: np.ndarray, scales: np.ndarray, caps: np.ndarray) -> np.ndarray:
    """Largest scaled radius along each direction that keeps every state within ``caps``.

    Parameters
    ----------
    directions_z : ndarray, shape (n_dir, n)
        Directions in scaled coordinates.
    scales, caps : ndarray, shape (n,)
        State scales and caps (state units).

    Returns
    -------
    ndarray, shape (n_dir,)
        ``min_i caps_i / |scales_i d_i|`` [-] (``inf`` for a zero direction).
    """
    x = np.abs(np.asarray(directions_z, float) * np.asarray(scales, float)[None, :])
    with np.errstate(divide="ignore"):
        r = np.where(x > 0, np.asarray(caps, float)[None, :] / x, np.inf)
    return np.min(r, axis=1)


@dataclass(frozen=True, eq=False)
class EmpiricalROA:
    """Empirical ROA radii along directions of the scaled deviation space.

    Attributes
    ----------
    directions : ndarray, shape (n_dir, n)
        Unit directions in scaled coordinates ``z = x / scales``.
    scales : ndarray, shape (n,)
        State scales (state units).
    radius : ndarray, shape (n_dir,)
        Largest scaled radius found with every smaller tried radius converging [-]
        (0 when the smallest tried radius failed).
    upper : ndarray, shape (n_dir,)
        Smallest failing radius tried above ``radius`` [-] (``inf`` when none failed).
    cap : ndarray, shape (n_dir,)
        Physical cap of the search (:func:`direction_caps`) [-].
    censored : ndarray of bool, shape (n_dir,)
        True when every radius up to the cap converged (``radius`` is a lower bound).
    grid : ndarray, shape (n_dir, n_grid)
        Radii of the grid round [-].
    grid_ok : ndarray of bool, shape (n_dir, n_grid)
    n_simulated : int
        Nonlinear runs in total.
    criterion : ConvergenceCriterion
    """

    directions: np.ndarray
    scales: np.ndarray
    radius: np.ndarray
    upper: np.ndarray
    cap: np.ndarray
    censored: np.ndarray
    grid: np.ndarray
    grid_ok: np.ndarray
    n_simulated: int
    criterion: ConvergenceCriterion

    def points(self) -> np.ndarray:
        """Empirical boundary points.

        Returns
        -------
        ndarray, shape (n_dir, n)
            ``scales * radius * d`` in SI units.
        """
        return self.directions * self.radius[:, None] * self.scales[None, :]

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {"directions": self.directions.tolist(), "radius": self.radius.tolist(),
                "upper": [float(u) if np.isfinite(u) else None for u in self.upper], "cap": self.cap.tolist(),
                "censored": self.censored.tolist(), "n_simulated": self.n_simulated,
                "criterion": self.criterion.as_dict()}


def empirical_radii(design: LQRDesign, directions_z: np.ndarray, scales: np.ndarray, *, r_start: np.ndarray,
                    caps: np.ndarray | None = None, n_grid: int = 8, refine: int = 3,
                    criterion: ConvergenceCriterion = ConvergenceCriterion(),
                    vehicle: Vehicle | None = None) -> EmpiricalROA:
    """Largest converging radius along each direction (nonlinear closed loop).

    Round 0: a geometric grid of ``n_grid`` radii from ``r_start`` to the cap per direction, all
    directions and radii in ONE :func:`converges` batch; ``radius`` = the largest grid radius with
    all smaller ones converging, ``upper`` = the next one.  Then ``refine`` batched bisection
    rounds (geometric mean of the bracket; one batch per round over all directions).  When the
    first grid radius fails the bracket is ``(0, r_start)`` and the rounds halve it.

    Parameters
    ----------
    design : LQRDesign
    directions_z : ndarray, shape (n_dir, n)
        Unit directions in scaled coordinates.
    scales : ndarray, shape (n,)
        State scales (state units).
    r_start : ndarray, shape (n_dir,) or float
        Smallest radius of the grid [-] (e.g. half the LMI radius).
    caps : ndarray, shape (n,), optional
        Physical caps per state (default :func:`default_caps`).
    n_grid, refine : int
        Grid size (>= 2) and bisection rounds (>= 0).
    criterion : ConvergenceCriterion
    vehicle : Vehicle, optional
        Plant (default the design's vehicle).

    Returns
    -------
    EmpiricalROA
    """
    model = design.model
    D = np.array(directions_z, dtype=float, ndmin=2)
    n_dir, n = D.shape
    if n != model.n_states:
        raise ROAInputError("directions_z", D.shape, f"must have shape (n_dir, {model.n_states})")
    norms = np.linalg.norm(D, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-9):
        raise ROAInputError("directions_z", norms.tolist(), "rows must be unit vectors")
    if n_grid < 2 or refine < 0:
        raise ROAInputError("n_grid", (n_grid, refine), "need n_grid >= 2 and refine >= 0")
    scales = np.asarray(scales, float)
    if caps is None:
        box = input_box(model.vehicle, model.hover, model.inputs)
        caps = default_caps(model.states, model.hover.omega_bar, box.u_max)
    cap = direction_caps(D, scales, caps)
    r0 = np.broadcast_to(np.asarray(r_start, float), (n_dir,)).copy()
    if np.any(~np.isfinite(r0)) or np.any(r0 <= 0):
        raise ROAInputError("r_start", r0.tolist(), "must be finite and > 0")
    r0 = np.minimum(r0, cap / 4.0)
    grid = np.exp(np.linspace(np.log(r0), np.log(cap), n_grid, axis=1))  # (n_dir, n_grid)
    pts = (D[:, None, :] * grid[:, :, None] * scales[None, None, :]).reshape(-1, n)
    ok = converges(design, pts, scales, criterion, vehicle=vehicle).reshape(n_dir, n_grid)
    n_sim = n_dir * n_grid
    first_fail = np.where(ok.all(axis=1), n_grid, np.argmin(ok, axis=1))
    lo = np.where(first_fail > 0, grid[np.arange(n_dir), np.maximum(first_fail - 1, 0)], 0.0)
    hi = np.where(first_fail < n_grid, grid[np.arange(n_dir), np.minimum(first_fail, n_grid - 1)], np.inf)
    for _ in range(refine):
        todo = np.isfinite(hi)
        if not todo.any():
            break
        mid = np.where(lo > 0, np.sqrt(lo * np.where(np.isfinite(hi), hi, 1.0)), 0.5 * hi)
        idx = np.flatnonzero(todo)
        pts = D[idx] * mid[idx, None] * scales[None, :]
        ok_mid = converges(design, pts, scales, criterion, vehicle=vehicle)
        n_sim += idx.size
        lo[idx] = np.where(ok_mid, mid[idx], lo[idx])
        hi[idx] = np.where(ok_mid, hi[idx], mid[idx])
    return EmpiricalROA(directions=D, scales=scales, radius=lo, upper=hi, cap=cap, censored=~np.isfinite(hi),
                        grid=grid, grid_ok=ok, n_simulated=n_sim, criterion=criterion)


# --------------------------------------------------------------------------- hand launch (Zhang2019 Sec. 7.2)
def hand_launch_deviation(model: LinearModel, roll: np.ndarray, pitch: np.ndarray, spin_factor: np.ndarray,
                          velocity: np.ndarray | None = None) -> np.ndarray:
    """Model deviations of hand launches: tilted by ``(roll, pitch)``, spinning at
    ``spin_factor * omega_bar`` about the hover axis, optionally with a velocity (Zhang2019 Sec. 7.2).

    Parameters
    ----------
    model : LinearModel
        The LQR model (states named as Zhang2019 (32)/(58)).
    roll, pitch : array_like, shape (N,)
        ``delta phi``, ``delta theta`` [rad].
    spin_factor : array_like, shape (N,)
        Angular velocity ``= spin_factor * omega_bar_B`` [-], i.e. ``delta r = (spin_factor - 1) omega_bar``.
    velocity : array_like, shape (N, 3), optional
        Velocity deviation ``delta v^C`` [m/s] (at ``t = 0`` C is horizontal: x, y are horizontal).

    Returns
    -------
    ndarray, shape (N, n)
        SI units; other states zero (motor at hover thrust, at the hover position).
    """
    roll, pitch, k = np.broadcast_arrays(np.atleast_1d(np.asarray(roll, float)), np.atleast_1d(np.asarray(pitch, float)),
                                         np.atleast_1d(np.asarray(spin_factor, float)))
    x = np.zeros((roll.shape[0], model.n_states))
    x[:, model.index("phi")] = roll
    x[:, model.index("theta")] = pitch
    x[:, model.index("r")] = (k - 1.0) * model.hover.omega_bar
    if velocity is not None:
        v = np.broadcast_to(np.asarray(velocity, float), (roll.shape[0], 3))
        for i, name in enumerate(("v_x", "v_y", "v_z")):
            x[:, model.index(name)] = v[:, i]
    return x
