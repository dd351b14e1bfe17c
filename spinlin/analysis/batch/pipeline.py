"""The hover -> linearise -> PBH -> LQR pipeline vectorised over a batch of vehicles.

For N vehicles that share ``kind``, ``gyro``, ``thrust_speed`` and ``drag_model`` (e.g.
1000 perturbed monospinners of a Monte Carlo or design study) every stage runs as a few
numpy calls on arrays with a leading batch axis instead of a Python loop over vehicles:

1. :func:`solve_hover_batch` -- relaxed hover, Zhang2019 (11)-(12): one batched damped
   Newton iteration (the fast path of :func:`spinlin.analysis.hover.solve_hover`).
2. :func:`linearize_batch` -- ``A (N, n, n)``, ``B (N, n, m)`` of Zhang2019 (33)-(34)
   [(36), (43)] from one complex-step call of :func:`spinlin.analysis.linearize.cl_vector_field`.
3. :func:`pbh_batch` -- PBH test of Zhang2019 Sec. 3.2.1 with batched balancing,
   eigenvalues and SVDs.
4. :func:`lqr_batch` -- continuous LQR (Zhang2019 Sec. 4) from a hand-written batched
   CARE solver (structure-preserving doubling; Hamiltonian eigenvectors + Newton-Kleinman
   as fallback).  No library batches CARE solves.

:func:`design_batch` chains them like :func:`spinlin.analysis.lqr.lqr_for_vehicle`.  Members
that fail at some stage (no hover, not stabilisable, no stabilising Riccati solution)
are flagged by boolean masks and carry NaN in every float output -- never zeros and
never an exception for the whole batch.  Input validation errors are ``ValueError``.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field, fields, replace
from typing import Sequence

import numpy as np

from ..controllability import pbh as _pbh
from ...model.dynamics import ModelParams
from ...errors import NoHoverSolution
from ..hover import HoverSolution, _fibonacci_hemisphere, _newton
from ..linearize import FULL_STATES, cl_vector_field
from ...model.rotations import cross as _cross
from ...model.vehicle import GRAVITY, Vehicle

__all__ = [
    "HoverArrays",
    "solve_hover_batch",
    "linearize_batch",
    "state_names",
    "zhang_costs_batch",
    "PBHBatch",
    "pbh_batch",
    "balance_batch",
    "LQRBatch",
    "lqr_batch",
    "BatchDesign",
    "design_batch",
]

_EPS = np.finfo(float).eps
#: Defaults of :func:`spinlin.analysis.controllability.pbh` (tol, stab_tol, cluster_tol), used by :func:`pbh_batch`.
_PBH_DEFAULTS = {k: p.default for k, p in inspect.signature(_pbh).parameters.items() if p.default is not inspect.Parameter.empty}


# --------------------------------------------------------------------------- helpers
def _batched_params(params: ModelParams, where: str) -> int:
    """Batch size of ``params`` (must have exactly one leading batch axis)."""
    if not isinstance(params, ModelParams):
        raise ValueError(f"{where}: params must be a ModelParams (from ModelParams.from_vehicles), got {type(params).__name__}")
    if np.ndim(params.mass) != 1:
        raise ValueError(
            f"{where}: params must carry exactly one leading batch axis (mass shape (N,)), got mass shape {np.shape(params.mass)}"
        )
    return int(np.shape(params.mass)[0])


def _take_params(params: ModelParams, idx) -> ModelParams:
    """Members ``idx`` of a batched ``ModelParams``."""
    return replace(params, **{f.name: getattr(params, f.name)[idx] for f in fields(params)
                              if isinstance(getattr(params, f.name), np.ndarray)})


def _expand_params(params: ModelParams, k: int = 1) -> ModelParams:
    """Insert ``k`` axes after the batch axis of every array field, so that (N, ...) broadcasts
    with arrays of shape (N, *k_axes, ...)."""
    def ex(a):
        a = np.asarray(a)
        return a.reshape(a.shape[:1] + (1,) * k + a.shape[1:])
    return replace(params, **{f.name: ex(getattr(params, f.name)) for f in fields(params)
                              if isinstance(getattr(params, f.name), np.ndarray)})


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _mT(a):
    return np.swapaxes(a, -1, -2)


def _norm2(M: np.ndarray) -> np.ndarray:
    """Spectral norms of a batch of real matrices (N, p, q): sqrt of the largest eigenvalue of
    the Gram matrix (relative accuracy ~eps for the largest singular value; cheaper than SVD)."""
    G = _mT(M) @ M if M.shape[-1] <= M.shape[-2] else M @ _mT(M)
    return np.sqrt(np.maximum(np.linalg.eigvalsh(G)[..., -1], 0.0))


# --------------------------------------------------------------------------- hover
@dataclass(frozen=True, eq=False)
class HoverArrays:
    """Relaxed hovers of a batch of vehicles (leading batch axis N on every array).

    The attribute names are those of :class:`spinlin.analysis.hover.HoverSolution`, so that
    :func:`spinlin.analysis.linearize.cl_vector_field` accepts a ``HoverArrays`` (with
    :meth:`expand_dims` for extra sample axes).  Members without a solution have
    ``ok = False`` and NaN in every float attribute.

    Attributes
    ----------
    omega_B : ndarray, shape (N, 3)
        Body rates ``omega_bar_BE^B`` [rad/s].
    thrust : ndarray, shape (N,)
        Hover thrust ``f_bar_P`` [N], Zhang2019 (11).
    omega_bar : ndarray, shape (N,)
        Spin rate ``|omega_bar|`` [rad/s].
    rotor_speed : ndarray, shape (N,)
        Rotor speed relative to the body [rad/s].
    n_a_B : ndarray, shape (N, 3)
        Averaged thrust direction ``n_a`` in B [-], Zhang2019 (9).
    R_CB : ndarray, shape (N, 3, 3)
        Rotation B -> C (C axes in B as rows) [-], SPEC §1.
    n_P_C : ndarray, shape (N, 3)
        Thrust direction in C [-].
    s_C, v_C : ndarray, shape (N, 3)
        Equilibrium position [m] and velocity [m/s] in C, Zhang2019 (25)-(26).
    residual : ndarray, shape (N,)
        ``|d omega/dt|`` at the returned point [rad/s^2] (best value reached when failed).
    thrust_fraction : ndarray, shape (N,)
        ``f_bar / f_max`` [-].
    degenerate_c_frame : ndarray of bool, shape (N,)
        ``n_P || n_a`` (C-frame completion of :func:`spinlin.analysis.hover.c_frame` used).
    vehicle_name : tuple of str
        Names of the N vehicles.
    ok : ndarray of bool, shape (N,)
        A physical solution (``n_P . omega > 0``, ``f > 0``, residual <= tol) was found.
    """

    omega_B: np.ndarray
    thrust: np.ndarray
    omega_bar: np.ndarray
    rotor_speed: np.ndarray
    n_a_B: np.ndarray
    R_CB: np.ndarray
    n_P_C: np.ndarray
    s_C: np.ndarray
    v_C: np.ndarray
    residual: np.ndarray
    thrust_fraction: np.ndarray
    degenerate_c_frame: np.ndarray
    vehicle_name: tuple[str, ...] = field(default_factory=tuple)
    ok: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = np.shape(self.thrust)[0] if np.ndim(self.thrust) else None
        if n is None:
            raise ValueError("HoverArrays: thrust must have a leading batch axis (shape (N,))")
        for name in ("omega_B", "omega_bar", "rotor_speed", "n_a_B", "R_CB", "n_P_C", "s_C", "v_C",
                     "residual", "thrust_fraction", "degenerate_c_frame"):
            a = getattr(self, name)
            if np.shape(a)[:1] != (n,):
                raise ValueError(f"HoverArrays: {name} has shape {np.shape(a)}, expected a leading batch axis of {n}")
        if self.ok is None:
            object.__setattr__(self, "ok", np.isfinite(self.thrust).reshape(n, -1).all(axis=-1))

    def __len__(self) -> int:
        return int(np.shape(self.thrust)[0])

    @property
    def n_failed(self) -> int:
        """Number of members without a hover solution."""
        return int(np.count_nonzero(~self.ok))

    def __getitem__(self, i: int) -> HoverSolution:
        """Member ``i`` as a :class:`~spinlin.analysis.hover.HoverSolution` (``NoHoverSolution`` if it failed)."""
        i = int(i)
        if not self.ok.reshape(len(self), -1)[i].all():
            raise NoHoverSolution(f"batch member {i} ({self.vehicle_name[i] if self.vehicle_name else '?'}): "
                                  f"Newton did not converge (best |d omega/dt| = {float(np.ravel(self.residual[i])[0]):.3g} rad/s^2)")
        return HoverSolution(
            omega_B=np.array(self.omega_B[i]).reshape(3), thrust=float(np.ravel(self.thrust[i])[0]),
            omega_bar=float(np.ravel(self.omega_bar[i])[0]), rotor_speed=float(np.ravel(self.rotor_speed[i])[0]),
            n_a_B=np.array(self.n_a_B[i]).reshape(3), R_CB=np.array(self.R_CB[i]).reshape(3, 3),
            n_P_C=np.array(self.n_P_C[i]).reshape(3), s_C=np.array(self.s_C[i]).reshape(3),
            v_C=np.array(self.v_C[i]).reshape(3), residual=float(np.ravel(self.residual[i])[0]),
            thrust_fraction=float(np.ravel(self.thrust_fraction[i])[0]),
            degenerate_c_frame=bool(np.ravel(self.degenerate_c_frame[i])[0]),
            vehicle_name=self.vehicle_name[i] if self.vehicle_name else "",
        )

    def take(self, idx) -> "HoverArrays":
        """Sub-batch ``idx`` (index array or boolean mask)."""
        idx = np.asarray(idx)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        kw = {f.name: getattr(self, f.name)[idx] for f in fields(self) if f.name != "vehicle_name"}
        names = tuple(self.vehicle_name[i] for i in idx) if self.vehicle_name else ()
        return HoverArrays(vehicle_name=names, **kw)

    def expand_dims(self, k: int = 1) -> "HoverArrays":
        """Copy with ``k`` axes inserted after the batch axis (``R_CB`` (N, 1, 3, 3), ``thrust``
        (N, 1), ...), so that it broadcasts with states of shape (N, *k_axes, n)."""
        def ex(a):
            a = np.asarray(a)
            return a.reshape(a.shape[:1] + (1,) * k + a.shape[1:])
        kw = {f.name: ex(getattr(self, f.name)) for f in fields(self) if f.name != "vehicle_name"}
        return HoverArrays(vehicle_name=self.vehicle_name, **kw)


def _newton_batch(params: ModelParams, w0: np.ndarray, scale2: np.ndarray, maxiter: int = 60, tol: float = 1e-13):
    """Batched damped Newton on Zhang2019 (12), one start per member with its own parameters.

    :func:`spinlin.analysis.hover._newton` with per-member parameters and convergence scale ``scale2``
    [(rad/s)^2].  Returns ``(omega (N, 3) [rad/s], residual norm (N,) [rad/s^2])``.
    """
    N = np.shape(w0)[0]
    n_P_all = np.asarray(params.n_P)

    def take(idx):
        sub = params if idx.size == N else _take_params(params, idx)
        n_P = n_P_all[idx]
        return _expand_params(sub), n_P[:, None, :], sub.mass, n_P

    return _newton(params, None, None, w0, maxiter=maxiter, tol=tol, scale2=scale2, take=take)


def _c_frame_batch(n_a: np.ndarray, n_P: np.ndarray, tol: float = 1e-9):
    """Vectorised :func:`spinlin.analysis.hover.c_frame`: ``R^CB (N, 3, 3)`` and the degenerate flags."""
    z = n_a / np.linalg.norm(n_a, axis=-1, keepdims=True)
    y = _cross(n_P, z)
    ny = np.linalg.norm(y, axis=-1)
    degenerate = ny < tol
    y_reg = y / np.where(degenerate, 1.0, ny)[:, None]
    x_reg = _cross(y_reg, z)
    # completion of SPEC §1 when n_P || n_a (same as hover.c_frame)
    e = np.where((np.abs(z[:, 0]) < 0.9)[:, None], np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    x_deg = e - _dot(e, z)[:, None] * z
    x_deg = x_deg / np.linalg.norm(x_deg, axis=-1, keepdims=True)
    y_deg = _cross(z, x_deg)
    x = np.where(degenerate[:, None], x_deg, x_reg)
    y = np.where(degenerate[:, None], y_deg, y_reg)
    return np.stack([x, y, z], axis=-2), degenerate


def solve_hover_batch(vehicles: Sequence[Vehicle], guess: np.ndarray | None = None, *, search: bool = True,
                      n_starts: int = 24, tol: float = 1e-10, params: ModelParams | None = None) -> HoverArrays:
    """Relaxed hovers of N vehicles at once (Zhang2019 (11)-(12); derived quantities (24)-(27)).

    Parameters
    ----------
    vehicles : sequence of Vehicle
        N vehicles sharing ``kind``, ``gyro``, ``thrust_speed`` and ``drag_model``.
    guess : array_like, shape (3,) or (N, 3), optional
        Starting body rates [rad/s] (e.g. the hover of the nominal vehicle).  Members not
        converging from it fall back to the spin starts below.
    search : bool
        Members that fail the fast path are searched from the library's multi-start set
        (``n_starts`` directions on the hemisphere ``n_P . omega > 0`` at three rate scales,
        all failed members in one batched call) and get the lowest-thrust physical solution,
        as :func:`~spinlin.analysis.hover.solve_hover` does.  ``False``: fast path only.
    n_starts : int
        Number of start directions of that search.
    tol : float
        Acceptance threshold on ``|d omega/dt|`` [rad/s^2] (as :func:`~spinlin.analysis.hover.solve_hover`).
    params : ModelParams, optional
        ``ModelParams.from_vehicles(vehicles)`` if already built (saves re-stacking the list).

    Returns
    -------
    HoverArrays
        ``ok[i]`` False (and NaN in every float array) for members without a solution.

    Raises
    ------
    ValueError
        Empty list, mixed string options, or a ``guess`` of the wrong shape.

    Notes
    -----
    This is the fast path of :func:`spinlin.analysis.hover.solve_hover` vectorised: Newton from a spin
    about ``n_P`` at the rate scale ``w_s = sqrt(kappa m g / (n_P . K_d n_P))``; members that
    do not converge are retried (in one further batched call) from ``2 w_s`` and ``0.5 w_s``
    and the first converged start in the library's order ``(1, 2, 0.5) w_s`` is taken.  The
    convergence scale of each member is the library's, ``|2 w_s|^2``.  In the usual case
    (every member converges from ``w_s n_P``) this is a single batched Newton iteration; the
    optional search touches only the failed members.  Members still without a physical
    solution are flagged (``ok`` False, NaN), never raised.
    """
    vehicles = list(vehicles)
    if not vehicles:
        raise ValueError("solve_hover_batch: need at least one vehicle")
    N = len(vehicles)
    if params is None:
        params = ModelParams.from_vehicles(vehicles)  # raises ValueError for mixed options
    elif _batched_params(params, "solve_hover_batch") != N:
        raise ValueError(f"solve_hover_batch: params has batch size {np.shape(params.mass)[0]}, but {N} vehicles were given")
    n_P = params.n_P
    mass = params.mass
    weight = mass * GRAVITY
    kz = _dot(n_P, params.K_d * n_P)
    spin_torque = params.kappa * weight
    pos = (kz > 0) & (spin_torque > 0)
    w_scale = np.where(pos, np.sqrt(np.where(pos, spin_torque, 1.0) / np.where(pos, kz, 1.0)), 10.0)

    w = np.full((N, 3), np.nan)
    res = np.full(N, np.inf)
    found = np.zeros(N, dtype=bool)

    def accept(idx, w_new, r_new):
        with np.errstate(invalid="ignore"):
            good = np.isfinite(r_new) & (r_new <= tol) & (_dot(w_new, n_P[idx]) > 0)
        better = ~found[idx] & (good | (np.nan_to_num(r_new, nan=np.inf) < res[idx]))
        w[idx[better]] = w_new[better]
        res[idx[better]] = r_new[better]
        found[idx[good & ~found[idx]]] = True

    if guess is not None:
        g = np.asarray(guess, dtype=float)
        if g.shape == (3,):
            g = np.broadcast_to(g, (N, 3))
        if g.shape != (N, 3) or not np.all(np.isfinite(g)):
            raise ValueError(f"solve_hover_batch: guess must be finite with shape (3,) or ({N}, 3), got shape {np.shape(guess)}")
        idx = np.arange(N)
        wg, rg = _newton_batch(params, g, np.sum(g * g, axis=-1) + 1e-300)
        accept(idx, wg, rg)
    idx = np.flatnonzero(~found)
    if idx.size:
        sub = params if idx.size == N else _take_params(params, idx)
        wn, rn = _newton_batch(sub, n_P[idx] * w_scale[idx, None], (2.0 * w_scale[idx]) ** 2 + 1e-300)
        accept(idx, wn, rn)
    idx = np.flatnonzero(~found)
    if idx.size:
        # retry the failed members from the library's other two rate scales, one batched call
        idx2 = np.concatenate([idx, idx])
        fac = np.concatenate([np.full(idx.size, 2.0), np.full(idx.size, 0.5)])
        wn, rn = _newton_batch(_take_params(params, idx2), n_P[idx2] * (fac * w_scale[idx2])[:, None],
                               (2.0 * w_scale[idx2]) ** 2 + 1e-300)
        accept(idx2[: idx.size], wn[: idx.size], rn[: idx.size])
        accept(idx2[idx.size:], wn[idx.size:], rn[idx.size:])
    idx = np.flatnonzero(~found)
    if idx.size and search:
        _multistart(params, idx, w_scale, n_starts, tol, w, res, found)
    return _build_batch(vehicles, params, w, res, found)


def _multistart(params: ModelParams, idx: np.ndarray, w_scale: np.ndarray, n_starts: int, tol: float,
                w: np.ndarray, res: np.ndarray, found: np.ndarray) -> None:
    """Library multi-start search (``solve_hover`` without fast path) for members ``idx``, in place.

    Starts: ``n_P`` and ``n_starts - 1`` Fibonacci directions on the hemisphere, each at
    ``(1, 2, 0.5) w_s``; among the converged physical candidates the lowest thrust is kept.
    """
    if int(n_starts) != n_starts or n_starts < 1:
        raise ValueError(f"solve_hover_batch: n_starts = {n_starts!r} must be an integer >= 1")
    n_P = params.n_P
    starts, owner = [], []
    for i in idx:  # failed members only (rare): building the start sets is not in the hot path
        d = np.vstack([n_P[i][None, :], _fibonacci_hemisphere(n_starts - 1, n_P[i])]) if n_starts > 1 else n_P[i][None, :]
        starts.append(np.vstack([d * w_scale[i], d * 2.0 * w_scale[i], d * 0.5 * w_scale[i]]))
        owner.append(np.full(3 * d.shape[0], i))
    starts = np.vstack(starts)
    owner = np.concatenate(owner)
    ws, rs = _newton_batch(_take_params(params, owner), starts, (2.0 * w_scale[owner]) ** 2 + 1e-300)
    with np.errstate(invalid="ignore", divide="ignore"):
        dn = _dot(ws, n_P[owner])
        f = params.mass[owner] * GRAVITY * np.linalg.norm(ws, axis=-1) / dn
        good = np.isfinite(rs) & (rs <= tol) & (dn > 0) & (f > 0)
    key = np.where(good, f, np.inf)
    for i in idx:
        sel = np.flatnonzero(owner == i)
        k = sel[np.argmin(key[sel])]
        if good[k]:
            w[i], res[i], found[i] = ws[k], rs[k], True
        else:
            r_i = rs[sel][np.isfinite(rs[sel])]
            res[i] = np.min(r_i) if r_i.size else np.inf


def _build_batch(vehicles, params: ModelParams, w: np.ndarray, res: np.ndarray, ok: np.ndarray) -> HoverArrays:
    """Vectorised :func:`spinlin.analysis.hover._build` (Zhang2019 (9), (11), (25)-(27)); NaN where not ``ok``."""
    N = w.shape[0]
    n_P = params.n_P
    m = params.mass
    w_ok = np.where(ok[:, None], w, n_P)  # harmless placeholder for failed members, NaN-ed below
    wbar = np.linalg.norm(w_ok, axis=-1)
    f = m * GRAVITY * wbar / _dot(n_P, w_ok)
    n_a = w_ok / wbar[:, None]
    R_CB, degenerate = _c_frame_batch(n_a, n_P)
    n_P_C = np.einsum("nij,nj->ni", R_CB, n_P)
    n_P_C[:, 1] = np.where(np.abs(n_P_C[:, 1]) < 1e-14, 0.0, n_P_C[:, 1])
    zero = np.zeros(N)
    s_C = np.stack([-f * n_P_C[:, 0] / (wbar**2 * m), zero, zero], axis=-1)  # (26)
    v_C = np.stack([zero, -f * n_P_C[:, 0] / (wbar * m), zero], axis=-1)  # (25)
    rotor = np.sqrt(f / params.k_f) + (params.spin_sign * _dot(n_P, w_ok) if params.thrust_speed == "inertial"
                                        else 0.0)  # relative to the body, as hover._build
    f_max = np.array([v.f_max for v in vehicles])
    nan = lambda a: np.where(ok.reshape((N,) + (1,) * (np.ndim(a) - 1)), a, np.nan)  # noqa: E731
    return HoverArrays(
        omega_B=nan(w_ok), thrust=nan(f), omega_bar=nan(wbar), rotor_speed=nan(rotor), n_a_B=nan(n_a),
        R_CB=nan(R_CB), n_P_C=nan(n_P_C), s_C=nan(s_C), v_C=nan(v_C), residual=np.where(np.isfinite(res), res, np.nan),
        thrust_fraction=nan(f / f_max), degenerate_c_frame=degenerate & ok,
        vehicle_name=tuple(v.name for v in vehicles), ok=ok.copy(),
    )


# --------------------------------------------------------------------------- linearisation
def state_names(reduced: bool = False, motor: bool = False) -> tuple[str, ...]:
    """State names of the linear model (order of Zhang2019 (32), (36), (43)/(58))."""
    names = FULL_STATES + (("f_P",) if motor else ())
    return tuple(nm for nm in names if not (reduced and nm == "psi"))


def linearize_batch(params: ModelParams, hovers: HoverArrays, reduced: bool = False, motor: bool = False,
                    *, h: float = 1e-30) -> tuple[np.ndarray, np.ndarray]:
    """Exact Jacobians ``A, B`` of N vehicles about their hovers (Zhang2019 (33)-(34), (36), (43)).

    Parameters
    ----------
    params : ModelParams
        From ``ModelParams.from_vehicles(vehicles)`` (leading batch axis N).
    hovers : HoverArrays
        From :func:`solve_hover_batch` for the same vehicles.
    reduced : bool
        Remove the yaw state ``psi`` (36).
    motor : bool
        Append the motor-force state, input ``f_com - f_bar`` (42)-(43); fixed-axis vehicles
        with ``tau_mot > 0`` only.
    h : float
        Complex-step size [-].

    Returns
    -------
    A : ndarray, shape (N, n, n)
        [1/s and mixed SI units of :func:`state_names`]; NaN for members without hover.
    B : ndarray, shape (N, n, m)
        Input matrix ([N] input(s)); NaN for members without hover.

    Notes
    -----
    One call of :func:`~spinlin.analysis.linearize.cl_vector_field` with states of shape
    ``(N, n + m, n)`` (all complex-step directions of all vehicles) and the parameter and
    hover arrays expanded to ``(N, 1, ...)``, exactly the per-vehicle construction of
    :func:`spinlin.analysis.linearize.linearize`.
    """
    N = _batched_params(params, "linearize_batch")
    if not isinstance(hovers, HoverArrays):
        raise ValueError(f"linearize_batch: hovers must be a HoverArrays (from solve_hover_batch), got {type(hovers).__name__}")
    if len(hovers) != N or np.ndim(hovers.thrust) != 1:
        raise ValueError(f"linearize_batch: hovers has batch shape {np.shape(hovers.thrust)}, params has ({N},)")
    if motor and params.kind != "fixed-axis":
        raise ValueError(f"linearize_batch: motor-augmented model needs fixed-axis vehicles (kind={params.kind!r})")
    if motor and not np.all(params.tau_mot > 0):
        bad = np.flatnonzero(~(params.tau_mot > 0))
        raise ValueError(f"linearize_batch: motor-augmented model needs tau_mot > 0; members {bad[:5].tolist()} have "
                         f"tau_mot = {params.tau_mot[bad[:5]].tolist()} s")
    n = 13 if motor else 12
    m = 1 if params.kind == "fixed-axis" else 3
    A = np.full((N, n, n), np.nan)
    B = np.full((N, n, m), np.nan)
    idx = np.flatnonzero(hovers.ok)
    if idx.size:
        sub_p = params if idx.size == N else _take_params(params, idx)
        sub_h = hovers if idx.size == N else hovers.take(idx)
        E = np.broadcast_to(np.eye(n + m) * (1j * h), (idx.size, n + m, n + m))
        d = cl_vector_field(_expand_params(sub_p), sub_h.expand_dims(), E[..., :n], E[..., n:], motor=motor)
        J = _mT(d.imag) / h  # (N, n, n + m)
        A[idx], B[idx] = J[..., :n], J[..., n:]
    if reduced:
        keep = [i for i, nm in enumerate(FULL_STATES + (("f_P",) if motor else ())) if nm != "psi"]
        A = A[:, keep][:, :, keep]
        B = B[:, keep]
    return A, B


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


# --------------------------------------------------------------------------- PBH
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


def _as_batch_pair(A, B, where: str) -> tuple[np.ndarray, np.ndarray]:
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise ValueError(f"{where}: A must have shape (N, n, n), got {A.shape}")
    if B.ndim == 2 and B.shape == A.shape[:2]:
        B = B[..., None]
    if B.ndim != 3 or B.shape[:2] != A.shape[:2]:
        raise ValueError(f"{where}: B must have shape (N, n, m) = ({A.shape[0]}, {A.shape[1]}, m), got {B.shape}")
    return A, B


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
    Av, Bv = A[iv], B[iv]
    K = iv.size
    # --- balancing, as controllability._balance
    d = balance_batch(Av)
    Ab = Av * (d[:, None, :] / d[:, :, None])
    Bb = Bv / d[:, :, None]
    nA = _norm2(Ab)
    nb = np.linalg.norm(Bb, axis=1)  # (K, m)
    fac = np.where((nb > 0) & (nA[:, None] > 0), nA[:, None] / np.where(nb > 0, nb, 1.0), 1.0)
    Bb = Bb * fac[:, None, :]
    nAB = _norm2(np.concatenate([Ab, Bb], axis=2))
    # --- eigenvalues and greedy clustering (same order as controllability._cluster)
    eigs = np.linalg.eigvals(Ab)  # (K, n)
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
    # --- sigma_min of the PBH matrices of all clusters: one batched real SVD for the real
    # clusters, one complex SVD for the clusters with Im > 0 (and any without a conjugate
    # partner); a cluster with Im < 0 takes the value of its conjugate partner, since
    # [conj(lam) I - A, B] = conj([lam I - A, B]) has the same singular values (A, B real).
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


# --------------------------------------------------------------------------- LQR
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
        Av, Bv, Qv = A[todo], B[todo], Qb[todo]
        RinvBT = np.linalg.solve(Rb[todo], _mT(Bv))  # (K, m, n)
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
        idx = todo[acc]
        K_out[idx], S_out[idx], E_out[idx] = K[acc], X[acc], E[acc]
        res_out[todo] = np.where(fin, rel, np.nan)
        meth[idx] = solver
        ok[idx] = True
        todo = todo[~acc]
    return LQRBatch(K_out, S_out, E_out, res_out, ok, meth)


# --------------------------------------------------------------------------- the pipeline
@dataclass(frozen=True, eq=False)
class BatchDesign:
    """Result of :func:`design_batch` (hover -> design model -> PBH -> LQR) for N vehicles.

    Attributes
    ----------
    hovers : HoverArrays
    A, B : ndarray, shapes (N, n, n), (N, n, m)
        Design model (reduced, motor-augmented for fixed-axis vehicles with motor lag).
    states : tuple of str
    pbh : PBHBatch
    lqr : LQRBatch
        Only for stabilisable members (others: ``ok`` False, NaN).
    Q, R : ndarray
        Weights used.
    """

    hovers: HoverArrays
    A: np.ndarray
    B: np.ndarray
    states: tuple[str, ...]
    pbh: PBHBatch
    lqr: LQRBatch
    Q: np.ndarray
    R: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """Members with hover, stabilisable design model and LQR gain."""
        return self.hovers.ok & self.pbh.stabilizable & self.lqr.ok

    @property
    def K(self) -> np.ndarray:
        return self.lqr.K


def design_batch(vehicles: Sequence[Vehicle], Q: np.ndarray | None = None, R: np.ndarray | None = None,
                 guess: np.ndarray | None = None) -> BatchDesign:
    """Vectorised :func:`spinlin.analysis.lqr.lqr_for_vehicle` (continuous) for N vehicles.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        Sharing kind, gyro, thrust_speed, drag_model and whether ``tau_mot > 0``.
    Q, R : ndarray, optional
        Weights; default :func:`zhang_costs_batch` (Zhang2019 Sec. 4).
    guess : array_like, optional
        Starting body rates for :func:`solve_hover_batch` [rad/s].

    Returns
    -------
    BatchDesign
    """
    vehicles = list(vehicles)
    params = ModelParams.from_vehicles(vehicles)
    motor_flags = {v.kind == "fixed-axis" and v.tau_mot > 0 for v in vehicles}
    if len(motor_flags) > 1:
        raise ValueError("design_batch: some vehicles have tau_mot > 0 and some not; the design model "
                         "(motor-augmented or not) must be shared across the batch")
    motor = motor_flags.pop()
    hovers = solve_hover_batch(vehicles, guess, params=params)
    A, B = linearize_batch(params, hovers, reduced=True, motor=motor)
    states = state_names(reduced=True, motor=motor)
    Q0, R0 = zhang_costs_batch(states, B.shape[2])
    Q = Q0 if Q is None else Q
    R = R0 if R is None else R
    rep = pbh_batch(A, B)
    Al = np.where(rep.stabilizable[:, None, None], A, np.nan)  # as design_lqr: refuse non-stabilisable pairs
    res = lqr_batch(Al, B, Q, R)
    return BatchDesign(hovers=hovers, A=A, B=B, states=states, pbh=rep, lqr=res, Q=np.asarray(Q), R=np.asarray(R))
