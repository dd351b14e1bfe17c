"""Relaxed hover and linearisation of a batch of vehicles (stages 1-2 of :mod:`.pipeline`).

For N vehicles that share ``kind``, ``gyro``, ``thrust_speed`` and ``drag_model``:

1. :func:`solve_hover_batch` -- relaxed hover, Zhang2019 (11)-(12): one batched damped
   Newton iteration (the fast path of :func:`spinlin.analysis.hover.solve_hover`), the library's
   multi-start search for the members it misses;
2. :func:`linearize_batch` -- ``A (N, n, n)``, ``B (N, n, m)`` of Zhang2019 (33)-(34)
   [(36), (43)] from one complex-step call of :func:`spinlin.analysis.linearize.cl_vector_field`.

Members without a hover are flagged (``HoverArrays.ok``) and carry NaN, never raise.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Sequence

import numpy as np

from ...errors import NoHoverSolution
from ...model.dynamics import ModelParams
from ...model.rotations import cross as _cross
from ...model.vehicle import GRAVITY, Vehicle
from ..hover import HoverSolution, _fibonacci_hemisphere, _newton
from ..linearize import FULL_STATES, cl_vector_field
from ._arrays import _batched_params, _dot, _expand_params, _mT, _take_params

__all__ = ["HoverArrays", "solve_hover_batch", "state_names", "linearize_batch"]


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
    w_scale = _rate_scale(params)
    w, res, found = _fast_path(params, guess, w_scale, tol)
    idx = np.flatnonzero(~found)
    if idx.size and search:
        _multistart(params, idx, w_scale, n_starts, tol, w, res, found)
    return _build_batch(vehicles, params, w, res, found)


def _rate_scale(params: ModelParams) -> np.ndarray:
    """Rate scale ``w_s = sqrt(kappa m g / (n_P . K_d n_P))`` of each member [rad/s] (10 rad/s without drag)."""
    n_P = params.n_P
    mass = params.mass
    weight = mass * GRAVITY
    kz = _dot(n_P, params.K_d * n_P)
    spin_torque = params.kappa * weight
    pos = (kz > 0) & (spin_torque > 0)
    return np.where(pos, np.sqrt(np.where(pos, spin_torque, 1.0) / np.where(pos, kz, 1.0)), 10.0)


def _fast_path(params: ModelParams, guess, w_scale: np.ndarray, tol: float):
    """Newton from ``guess`` (if given), then from ``w_s n_P``, then ``(2, 0.5) w_s n_P`` for the members
    still failing; the first converged physical start is kept.

    Returns ``(omega (N, 3) [rad/s], residual (N,) [rad/s^2], found (N,))`` (best residual reached
    where not found).
    """
    N = np.shape(params.mass)[0]
    n_P = params.n_P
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
    return w, res, found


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

