"""Relaxed hover (SPEC §3; Zhang2019 (9)-(12), (24)-(27)).

Unknowns: the body rates ``omega_bar^B``; the thrust follows from (11),
``f_bar = m g |omega| / (n_P . omega)``, and (12) (all derivatives zero) leaves three
equations in three unknowns.  They are solved by a batched damped Newton iteration
from many starting points at once (Jacobian by complex step), then polished.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from ..model.dynamics import ModelParams, body_angular_acceleration
from ..errors import InfeasibleHover, InputError, NoHoverSolution
from ..model.multicopter import Multicopter
from ..model.vehicle import GRAVITY, Vehicle
from .multicopter_hover import solve_multicopter_hover

__all__ = ["HoverSolution", "solve_hover", "c_frame", "check_thrust_limits"]


@dataclass(frozen=True, eq=False)
class HoverSolution:
    """A relaxed-hover equilibrium; unpacks as ``omega_B, thrust = hover``.

    Attributes
    ----------
    omega_B : ndarray, shape (3,)
        Body rates ``omega_bar_BE^B`` [rad/s].
    thrust : float
        Hover thrust ``f_bar_P`` [N], Zhang2019 (11).
    omega_bar : float
        Spin rate ``|omega_bar|`` [rad/s].
    rotor_speed : float
        Rotor speed relative to the body ``Omega_bar`` [rad/s].
    n_a_B : ndarray, shape (3,)
        Averaged thrust direction ``n_a = omega/|omega|`` in B, (9).
    R_CB : ndarray, shape (3, 3)
        Rotation B -> C (C axes in B as rows), SPEC §1.
    n_P_C : ndarray, shape (3,)
        Thrust direction in C, ``(n_x <= 0, 0, n_z)``.
    s_C, v_C : ndarray, shape (3,)
        Equilibrium position [m] and velocity [m/s] in C, (27).
    residual : float
        ``|d omega/dt|`` at the solution [rad/s^2].
    thrust_fraction : float
        ``f_bar / f_max`` [-].
    degenerate_c_frame : bool
        True when ``n_P || n_a`` and the C-frame completion of SPEC §1 was used.
    """

    omega_B: np.ndarray
    thrust: float
    omega_bar: float
    rotor_speed: float
    n_a_B: np.ndarray
    R_CB: np.ndarray
    n_P_C: np.ndarray
    s_C: np.ndarray
    v_C: np.ndarray
    residual: float
    thrust_fraction: float
    degenerate_c_frame: bool = False
    vehicle_name: str = field(default="")

    def __iter__(self):
        yield self.omega_B
        yield self.thrust

    def as_dict(self) -> dict:
        """JSON-ready dict with the CLI keys (``omega_B``, ``thrust``, ...)."""
        return {
            "omega_B": self.omega_B.tolist(),
            "thrust": float(self.thrust),
            "omega_bar": float(self.omega_bar),
            "n_a_B": self.n_a_B.tolist(),
            "R_CB": self.R_CB.tolist(),
            "s_C": self.s_C.tolist(),
            "v_C": self.v_C.tolist(),
            "residual": float(self.residual),
        }


def c_frame(n_a: np.ndarray, n_P: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, bool]:
    """``R^CB`` of SPEC §1: ``z_C = n_a``, ``y_C = n_P x z_C / |.|``, ``x_C = y_C x z_C``.

    If ``|n_P x n_a| < tol`` the y-axis is undefined; the completion used is
    ``x_C = unit(e_x - (e_x . z_C) z_C)`` (``e_y`` if ``e_x || z_C``), ``y_C = z_C x x_C``,
    which gives ``R^CB = I`` for an upright spin about ``e_z``.

    Returns
    -------
    R_CB : ndarray, shape (3, 3)
    degenerate : bool
    """
    z = n_a / np.linalg.norm(n_a)
    y = np.cross(n_P, z)
    ny = np.linalg.norm(y)
    if ny >= tol:
        y = y / ny
        x = np.cross(y, z)
        return np.array([x, y, z]), False
    e = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = e - (e @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.array([x, y, z]), True


def _residual(params: ModelParams, n_P: np.ndarray, omega: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """(12) with (11) substituted: d omega/dt at the candidate hover [rad/s^2] (batched, complex-safe)."""
    wn = np.sqrt(np.sum(omega * omega, axis=-1))
    f = mass * GRAVITY * wn / np.sum(n_P * omega, axis=-1)
    a = np.broadcast_to(n_P, omega.shape)
    return body_angular_acceleration(params, omega, f, a)


def _jacobian(params, n_P, omega, mass, h=1e-30):
    """Complex-step Jacobian of :func:`_residual`, shape (..., 3, 3)."""
    pert = omega[..., None, :] + 1j * h * np.eye(3)  # (..., 3 [column], 3)
    r = _residual(params, n_P, pert, mass[..., None] if np.ndim(mass) else mass)
    return np.swapaxes(r.imag / h, -1, -2), r.real[..., 0, :]


def _newton(params, n_P, mass, w0, maxiter=60, tol=1e-13, scale2=None, take=None):
    """Batched damped Newton on (12) from starts ``w0`` (S, 3); returns (omega, residual_norm).

    Only unconverged members are iterated; a member stops when ``|r| <= tol scale2``
    (default ``scale2 = max |omega_start|^2``) or after ``maxiter`` steps.  Steps are
    limited to half the current rate magnitude and candidates leaving ``n_P . omega > 0``
    are reflected back.  ``take(idx) -> (params, n_P, mass, n_P_rows)`` supplies per-member
    parameters for a batch of different vehicles (:mod:`spinlin.analysis.batch.pipeline`); by default all
    starts share ``params``, ``n_P`` and ``mass``.
    """
    w = np.array(w0, dtype=float)
    S = w.shape[0]
    if scale2 is None:
        scale2 = np.full(S, float(np.max(np.sum(w * w, axis=-1))) + 1e-300)
    scale2 = np.broadcast_to(np.asarray(scale2, dtype=float), (S,))
    res_norm = np.full(S, np.inf)
    active = np.ones(S, dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for it in range(maxiter + 1):
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            if take is None:
                p_, nP_, m_, rows = params, n_P, mass, np.broadcast_to(n_P, (idx.size, 3))
            else:
                p_, nP_, m_, rows = take(idx)
            J, r = _jacobian(p_, nP_, w[idx], m_)
            rn = np.linalg.norm(r, axis=-1)
            res_norm[idx] = rn
            done = ~np.isfinite(rn) | (rn <= tol * scale2[idx])
            active[idx[done]] = False
            keep = ~done
            idx, J, r, rows = idx[keep], J[keep], r[keep], rows[keep]
            if idx.size == 0 or it == maxiter:
                break
            det = np.linalg.det(J)
            ok = np.isfinite(det) & (np.abs(det) > 0)
            active[idx[~ok]] = False
            idx, J, r, rows = idx[ok], J[ok], r[ok], rows[ok]
            step = np.linalg.solve(J, r[..., None])[..., 0]
            wa = w[idx]
            lim = 0.5 * np.linalg.norm(wa, axis=-1, keepdims=True)
            sn = np.linalg.norm(step, axis=-1, keepdims=True)
            wa = wa - step * np.minimum(1.0, lim / np.maximum(sn, 1e-300))
            dn = np.sum(wa * rows, axis=-1)
            bad = dn <= 0
            if bad.any():
                wa[bad] = wa[bad] - 2 * dn[bad, None] * rows[bad] + 1e-3 * np.sqrt(scale2[idx][bad, None]) * rows[bad]
            w[idx] = wa
    return w, res_norm


def _physical(w, res, n_P, tol, w_scale):
    """Converged, ``n_P . omega > 0`` and not the spurious ``omega -> 0`` limit.

    Near ``omega = 0`` every torque term scales like ``|omega|^2``, so an absolute
    residual test alone accepts a vanishing spin; the residual is also required to
    be small relative to ``|omega|^2`` [rad/s^2].
    """
    wn2 = np.sum(w * w, axis=-1)
    return (np.isfinite(res) & (res <= tol) & (w @ n_P > 0) & (wn2 > (1e-6 * w_scale) ** 2)
            & (res <= 1e-10 * np.maximum(wn2, 1e-300)))


def _rate_scales(vehicle: Vehicle) -> tuple[float, list[float]]:
    """Spin-rate scales [rad/s] for the Newton starts.

    ``sqrt(kappa m g / K_zz)`` balances propeller torque and yaw drag about ``n_P``
    (the fast-path scale); ``sqrt((|r_P x n_P| + kappa) m g / min K_d)`` covers spins far
    from ``n_P`` where the thrust offset torque dominates (e.g. Zhang2019 case 2).
    """
    n_P = vehicle.n_P
    mg = vehicle.weight
    kz = float(n_P @ (vehicle.K_d * n_P))
    kpos = vehicle.K_d[vehicle.K_d > 0]
    first = np.sqrt(vehicle.kappa * mg / kz) if kz > 0 and vehicle.kappa > 0 else 10.0
    scales = [first]
    if kpos.size:
        arm = float(np.linalg.norm(np.cross(vehicle.r_P, n_P))) + vehicle.kappa
        if arm > 0:
            second = float(np.sqrt(arm * mg / kpos.min()))
            if abs(np.log(second / first)) > np.log(2.0):
                scales.append(second)
    return float(first), scales


def _equator_ring(axis: np.ndarray, n_az: int = 8, heights=(0.03, 0.01, 0.003)) -> np.ndarray:
    """Start directions close to perpendicular to ``axis`` (spins almost across n_P)."""
    e1 = np.cross(axis, [1.0, 0.0, 0.0])
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.cross(axis, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    out = []
    for h in heights:
        r = np.sqrt(1 - h * h)
        for k in range(n_az):
            a = 2 * np.pi * (k + 0.5 * (h == heights[1])) / n_az
            out.append(h * axis + r * (np.cos(a) * e1 + np.sin(a) * e2))
    return np.array(out)


def _fibonacci_hemisphere(n: int, axis: np.ndarray) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1 - i / n * 0.95  # cos of polar angle from 1 to 0.05
    phi = np.pi * (1 + 5**0.5) * i
    r = np.sqrt(1 - z**2)
    d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)
    # rotate e_z onto axis
    ez = np.array([0.0, 0.0, 1.0])
    v = np.cross(ez, axis)
    c = ez @ axis
    if np.linalg.norm(v) < 1e-12:
        return d if c > 0 else -d
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    Rm = np.eye(3) + vx + vx @ vx / (1 + c)
    return d @ Rm.T


def _build(vehicle: Vehicle, params: ModelParams, w: np.ndarray, res: float) -> HoverSolution:
    n_P = vehicle.n_P
    wbar = float(np.linalg.norm(w))
    f = vehicle.weight * wbar / float(n_P @ w)
    n_a = w / wbar
    R_CB, degenerate = c_frame(n_a, n_P)
    n_P_C = R_CB @ n_P
    n_P_C[1] = 0.0 if abs(n_P_C[1]) < 1e-14 else n_P_C[1]
    m = vehicle.mass
    s_C = np.array([-f * n_P_C[0] / (wbar**2 * m), 0.0, 0.0])  # (26)
    v_C = np.array([0.0, -f * n_P_C[0] / (wbar * m), 0.0])  # (25)
    rotor_abs = np.sqrt(f / vehicle.k_f)
    # "inertial" thrust speed: the rotor turns at -s sqrt(f/k_f) about n_P in E (dynamics.py), so relative
    # to the body at sqrt(f/k_f) + s n_P . w (s = +1 left-handed, -1 right-handed)
    rotor = rotor_abs + (vehicle.spin_sign * float(n_P @ w) if vehicle.thrust_speed == "inertial" else 0.0)
    return HoverSolution(
        omega_B=w.copy(), thrust=float(f), omega_bar=wbar, rotor_speed=float(rotor), n_a_B=n_a,
        R_CB=R_CB, n_P_C=n_P_C, s_C=s_C, v_C=v_C, residual=float(res),
        thrust_fraction=float(f / vehicle.f_max), degenerate_c_frame=degenerate, vehicle_name=vehicle.name,
    )


def check_thrust_limits(vehicle: Vehicle, hover: HoverSolution) -> HoverSolution:
    """Refuse a hover the propeller cannot produce: ``f_min <= f_bar <= f_max`` must hold.

    Parameters
    ----------
    vehicle : Vehicle
        Supplies the thrust limits ``f_min``, ``f_max`` [N].
    hover : HoverSolution
        Its ``thrust`` is the hover thrust ``f_bar`` [N], Zhang2019 (11).

    Returns
    -------
    HoverSolution
        ``hover`` itself when it is feasible.

    Raises
    ------
    InfeasibleHover
        (a :class:`~spinlin.errors.NoHoverSolution`) naming ``f_bar`` and the violated limit.
    """
    if not (vehicle.f_min <= hover.thrust <= vehicle.f_max):
        raise InfeasibleHover(vehicle.name, float(hover.thrust), vehicle.f_min, vehicle.f_max, hover)
    return hover


def _check_solve_args(vehicle, guess, all_solutions, n_starts, tol, check_limits):
    """Argument checks of :func:`solve_hover` (InputError naming the argument); returns the guess array."""
    if not isinstance(vehicle, Vehicle):
        raise InputError("vehicle", vehicle, "must be a spinlin.model.vehicle.Vehicle")
    for name, flag in (("all_solutions", all_solutions), ("check_limits", check_limits)):
        if not isinstance(flag, (bool, np.bool_)):
            raise InputError(name, flag, "must be True or False")
    if isinstance(n_starts, (bool, np.bool_)) or not isinstance(n_starts, numbers.Integral) or n_starts < 1:
        raise InputError("n_starts", n_starts, "must be an integer >= 1 (number of start directions)")
    if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, numbers.Real) or not (math.isfinite(tol) and tol > 0):
        raise InputError("tol", tol, "must be a finite number > 0 rad/s^2")
    if guess is None:
        return None
    try:
        g = np.array(guess, dtype=float)
    except (TypeError, ValueError):
        raise InputError("guess", guess, "must be 3 body rates [rad/s]") from None
    if g.shape != (3,):
        raise InputError("guess", guess, f"must have shape (3,) (body rates [rad/s]), got shape {g.shape}")
    if not np.all(np.isfinite(g)) or not np.any(g != 0):
        raise InputError("guess", guess, "must be finite and non-zero (body rates [rad/s])")
    return g


def solve_hover(
    vehicle: Vehicle,
    guess: np.ndarray | None = None,
    *,
    all_solutions: bool = False,
    n_starts: int = 24,
    tol: float = 1e-10,
    check_limits: bool = True,
    rule=None,
):
    """Find the relaxed hover of ``vehicle`` (Zhang2019 (11)-(12)).

    A :class:`~spinlin.model.multicopter.Multicopter` is solved by
    :func:`spinlin.analysis.multicopter_hover.solve_multicopter_hover` (Mueller2016 (15)-(17)) and returns a
    :class:`~spinlin.analysis.multicopter_hover.MulticopterHover`: ``rule`` selects within the N - 1 family
    (default ``"min-power"``), ``guess`` is ``(rotor_speeds, omega_B)``; the thrust range is reported in
    ``feasible``, not imposed (SPEC-multicopter §2.9), so ``check_limits`` does not apply, nor do
    ``all_solutions`` (use :func:`spinlin.analysis.multicopter_family.hover_family`), ``n_starts`` and ``tol``.

    Parameters
    ----------
    vehicle : Vehicle or Multicopter
        The vehicle (swashplateless: thrust along ``n_P``, i.e. ``alpha = 0``).
    guess : array_like, shape (3,), optional
        Starting body rates [rad/s] (continuation from a neighbouring design). The
        solution reached from it is returned when it converges.
    all_solutions : bool
        Return every distinct physical solution (``n_P . omega > 0``, ``f > 0``) found
        from all starts, sorted by thrust.  Otherwise the solution reached from
        ``guess`` or, failing that, from a spin about ``n_P`` is returned (the
        lowest-thrust solution of the full search if neither converges).
    n_starts : int
        Number of starting directions on the hemisphere ``n_P . omega > 0`` (>= 1).
    tol : float
        Acceptance threshold on ``|d omega/dt|`` [rad/s^2] (finite, > 0).
    check_limits : bool
        Refuse a hover whose thrust lies outside ``[f_min, f_max]`` (:func:`check_thrust_limits`).
        With ``all_solutions`` every physical solution is still listed (SPEC §3; ``thrust_fraction``
        tells which exceed ``f_max``) unless none is feasible.  ``False`` returns infeasible hovers
        too, for callers that mark them themselves (the design maps of Zhang2019 Figs. 6-7).
    rule : str or SpeedRatio, optional
        Multicopters only: the selection rule (see above); must be None for a single-rotor vehicle.

    Returns
    -------
    HoverSolution or list of HoverSolution

    Raises
    ------
    NoHoverSolution
        When no start converges to a physical solution; the reason says what was tried.
    InfeasibleHover
        (a ``NoHoverSolution``) with ``check_limits`` when the hover found (with ``all_solutions``:
        every hover found) needs a thrust outside ``[f_min, f_max]``; the message names ``f_bar`` and the limit.
    InputError
        For a ``vehicle`` that is not a :class:`~spinlin.model.vehicle.Vehicle`, a ``guess`` that is not
        3 finite non-zero rates, ``n_starts`` not an integer >= 1 or ``tol`` not finite and > 0.
    """
    if isinstance(vehicle, Multicopter):
        if all_solutions:
            raise InputError("all_solutions", all_solutions, "is not available for multicopters (N - 1 free "
                             "parameters); use spinlin.analysis.multicopter_family.hover_family")
        return solve_multicopter_hover(vehicle, "min-power" if rule is None else rule, guess=guess)
    if rule is not None:
        raise InputError("rule", rule, "applies to multicopters only (a single-rotor hover has no free parameter)")
    g = _check_solve_args(vehicle, guess, all_solutions, n_starts, tol, check_limits)
    sols = _solve(vehicle, g, all_solutions, int(n_starts), float(tol))
    if not check_limits:
        return sols
    if not all_solutions:
        return check_thrust_limits(vehicle, sols)
    if not any(vehicle.f_min <= s.thrust <= vehicle.f_max for s in sols):
        check_thrust_limits(vehicle, sols[0])  # raises: not even the lowest-thrust solution is feasible
    return sols


def _solve(vehicle: Vehicle, guess, all_solutions: bool, n_starts: int, tol: float):
    """:func:`solve_hover` without the argument and thrust-limit checks."""
    params = ModelParams.from_vehicle(vehicle)
    n_P = vehicle.n_P
    mass = np.asarray(vehicle.mass)
    w_scale, w_scales = _rate_scales(vehicle)
    if guess is not None:
        g = np.asarray(guess, dtype=float).reshape(1, 3)
        w, res = _newton(params, n_P, mass, g)
        if _physical(w, res, n_P, tol, w_scale)[0] and not all_solutions:
            return _build(vehicle, params, w[0], res[0])
    if not all_solutions:
        # fast path: continue from a spin about the thrust axis at three rate scales
        w, res = _newton(params, n_P, mass, np.outer([1.0, 2.0, 0.5], n_P) * w_scale)
        ok = np.flatnonzero(_physical(w, res, n_P, tol, w_scale))
        if ok.size:
            return _build(vehicle, params, w[ok[0]], res[ok[0]])
    dirs = np.vstack([n_P[None, :], _fibonacci_hemisphere(n_starts - 1, n_P), _equator_ring(n_P)])
    starts = np.vstack([dirs * (c * ws) for ws in w_scales for c in (1.0, 2.0, 0.5, 4.0, 8.0)])
    w, res = _newton(params, n_P, mass, starts)
    ok = _physical(w, res, n_P, tol, w_scale)
    if not ok.any():
        best = np.nanmin(np.where(np.isfinite(res), res, np.nan)) if np.isfinite(res).any() else np.inf
        raise NoHoverSolution(
            f"{vehicle.name}: none of {len(starts)} Newton starts (|omega| = 0.5-8 x "
            f"{', '.join(f'{ws:.3g}' for ws in w_scales)} rad/s on the "
            f"hemisphere n_P.omega > 0) reached |d omega/dt| <= {tol:g} rad/s^2 (best {best:.3g})"
        )
    cand = w[ok]
    cres = res[ok]
    # distinct solutions (relative tolerance 1e-6)
    uniq: list[int] = []
    for i in np.argsort(cres):
        if all(np.linalg.norm(cand[i] - cand[j]) > 1e-6 * np.linalg.norm(cand[j]) for j in uniq):
            uniq.append(i)
    sols = [_build(vehicle, params, cand[i], cres[i]) for i in uniq]
    sols = [s for s in sols if s.thrust > 0]
    sols.sort(key=lambda s: s.thrust)
    if not sols:
        raise NoHoverSolution(f"{vehicle.name}: only non-physical solutions (f <= 0) found")
    return sols if all_solutions else sols[0]
