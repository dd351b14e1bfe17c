"""Relaxed hover of multicopters with N parallel propellers (SPEC-multicopter §3; Mueller2016 (9)-(19)).

Unknowns: the working propellers' body-relative speeds, in the printed convention ``x_i = spin_i Omega_i``
(>= 0 in the intended sense), and the body rates ``omega_bar``.  Equations: the total thrust (15) in its
well-conditioned form ``(sum f_i) |z_B . omega| / |omega| - m g = 0`` and zero angular acceleration (17), with
thrust and reaction torque at the air-relative speed ``w_i = Omega_i + r`` (§2.4).  That leaves ``N - 1`` free
parameters (N working propellers); a *rule* picks one member of the family (§3.4):

* ``"min-power"`` (default, the paper's): least mechanical power (7), ``P = sum -tau_i Omega_i``, by SLSQP
  from seeded multistarts, compared with the conventional hover ``omega = 0`` where it exists;
* ``"max-margin"``: largest distance of the thrusts to their limits ``[f_min, f_max]``;
* ``"symmetric"``: all working speeds equal (least power if several roots);
* :class:`SpeedRatio` (one or several): fixed speed ratios ``x_a / x_b``; remaining freedoms by least power;
* ``"conventional"``: ``omega = 0`` (least power if the vehicle has more than four working propellers).

Every solution keeps every working propeller in its intended sense, relative to the body (``x_i >= 0``) and
to the air (``f_i >= 0``); failed propellers are removed (§2.8).  The thrust range is *not* imposed (§2.9):
``MulticopterHover.feasible`` reports it.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError, NoHoverSolution
from ..model.multicopter import Multicopter
from ..model.vehicle import GRAVITY

__all__ = ["MulticopterHover", "SpeedRatio", "RULES", "solve_multicopter_hover", "hover_residual", "checked_hover",
           "conventional_thrusts", "primary_axis", "hover_radius", "MAX_TILT_DEG"]

#: Named selection rules (SPEC-multicopter §3.4); a :class:`SpeedRatio` (or a tuple of them) is the fourth kind.
RULES = ("min-power", "max-margin", "symmetric", "conventional")
_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class SpeedRatio:
    """Fix the ratio of two working propellers' printed speeds, ``x_num / x_den = value`` [-].

    Propellers are numbered from 1 as in the paper (e.g. ``SpeedRatio(3, 1, 0.9)``: ``Omega_3 / Omega_1 = 0.9``,
    the abscissa of Mueller2016 Fig. 5).
    """

    num: int
    den: int
    value: float

    def __post_init__(self) -> None:
        for k in ("num", "den"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 1:
                raise InputError(f"SpeedRatio.{k}", v, "must be a propeller number >= 1")
        if self.num == self.den:
            raise InputError("SpeedRatio.num", self.num, "must differ from den")
        v = self.value
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (math.isfinite(v) and v >= 0):
            raise InputError("SpeedRatio.value", v, "must be a finite ratio >= 0")

    def __str__(self) -> str:
        return f"ratio:{self.num}/{self.den}={self.value:g}"


@dataclass(frozen=True, eq=False)
class MulticopterHover:
    """A relaxed hover of a multicopter; unpacks as ``omega_B, thrusts = hover``.

    Attributes
    ----------
    omega_B : ndarray, shape (3,)
        Body rates ``omega_bar`` in B [rad/s].
    rotor_speeds : ndarray, shape (N,)
        Body-relative speeds in the intended sense, ``spin_i Omega_i`` (the paper's printed ``Omega_bar``),
        0 for failed propellers [rad/s].
    air_speeds : ndarray, shape (N,)
        Air-relative speeds in the intended sense, ``spin_i (Omega_i + r)`` [rad/s] (§2.4).
    thrusts : ndarray, shape (N,)
        Propeller thrusts ``f_i`` [N], (4); 0 for failed.
    power : float
        Total mechanical power ``sum -tau_i Omega_i`` [W], (7).
    powers : ndarray, shape (N,)
        Per-propeller power [W].
    hover_radius : float
        Radius of the horizontal circle (19) [m].
    n : ndarray, shape (3,)
        Primary axis (20) in B [-].
    feasible : bool
        Every working thrust within ``[f_min, f_max]`` (§2.9).
    rule : str
        The selection rule used.
    residual : float
        Largest scaled residual of (15), (17) at the solution [-].
    total_thrust : float
        ``sum f_i`` [N].
    vehicle_name : str
    """

    omega_B: np.ndarray
    rotor_speeds: np.ndarray
    air_speeds: np.ndarray
    thrusts: np.ndarray
    power: float
    powers: np.ndarray
    hover_radius: float
    n: np.ndarray
    feasible: bool
    rule: str
    residual: float
    total_thrust: float
    vehicle_name: str = field(default="")

    def __iter__(self):
        yield self.omega_B
        yield self.thrusts

    def as_dict(self) -> dict:
        """JSON-ready dict with the keys of issue #13 (``omega_B``, ``rotor_speeds``, ``thrusts``, ``power``,
        ``hover_radius``, ``n``, ``feasible``, ``rule``) and ``air_speeds``, ``powers``, ``total_thrust``, ``residual``."""
        return {"omega_B": self.omega_B.tolist(), "rotor_speeds": self.rotor_speeds.tolist(),
                "thrusts": self.thrusts.tolist(), "power": float(self.power), "hover_radius": float(self.hover_radius),
                "n": self.n.tolist(), "feasible": bool(self.feasible), "rule": self.rule,
                "air_speeds": self.air_speeds.tolist(), "powers": self.powers.tolist(),
                "total_thrust": float(self.total_thrust), "residual": float(self.residual)}


# ----------------------------------------------------------------------------------------------- physics
class _Problem:
    """Arrays of the working propellers and the scales of the scaled unknowns ``y = (x/X, omega/W)``."""

    def __init__(self, mc: Multicopter):
        a = mc.working_arrays()
        self.mc = mc
        self.n = len(mc.working)
        self.pos, self.spin, self.kf = a["position"], a["spin"], a["kappa_f"]
        self.kt, self.IP, self.fmin, self.fmax = a["kappa_tau"], a["I_P"], a["f_min"], a["f_max"]
        self.kappa = self.kt / self.kf
        self.arm = np.stack([self.pos[:, 1], -self.pos[:, 0], np.zeros(self.n)], axis=-1)  # r_i x z_B
        # transverse inertia of the spinning parts turns with the body: I_eff = I_B + sum I_Pd diag(1, 1, 0)
        self.I = mc.inertia + np.sum(a["I_Pd"]) * np.diag([1.0, 1.0, 0.0])
        self.K = np.asarray(mc.K_d)
        self.mg = mc.weight
        self.X = math.sqrt(self.mg / float(np.sum(self.kf)))  # equal-share speed [rad/s]
        kz = float(self.K[2, 2])
        kap = float(np.mean(self.kappa))
        self.W = math.sqrt(kap * self.mg / kz) if kz > 0 and kap > 0 else 10.0  # (60)-type spin scale [rad/s]
        self.L = max(float(np.max(np.linalg.norm(self.pos, axis=-1))), kap, 1e-3)  # moment arm scale [m]

    def split(self, y):
        return y[..., :self.n] * self.X, y[..., self.n:] * self.W

    def thrusts(self, x, w):
        """``s = spin (Omega + r)`` (air-relative, intended sense) and ``f = kappa_f s|s|`` (complex-safe)."""
        s = x + self.spin * w[..., 2:3]
        return s, self.kf * s * np.sqrt(s * s)

    def equations(self, y):
        """Scaled (15) and (17): shape (..., 4) [-]."""
        x, w = self.split(y)
        s, f = self.thrusts(x, w)
        wn = np.sqrt(np.sum(w * w, axis=-1))
        r = w[..., 2]
        F = np.sum(f, axis=-1)
        safe = np.where(np.real(wn) > 0, wn, 1.0)
        ratio = np.where(np.real(wn) > 0, np.sqrt(r * r) / safe, 1.0)  # |z.w|/|w|; (15) at w = 0: F = m g
        c0 = (F * ratio - self.mg) / self.mg
        h = np.sum(self.IP * self.spin * s, axis=-1)  # sum I_P w_i about z_B (air-relative = inertial rate)
        tau_z = np.sum(-self.spin * self.kappa * f, axis=-1)
        L = w @ self.I.T  # I_eff w, then + h z_B: the angular momentum of (17)
        L = np.concatenate([L[..., :2], L[..., 2:] + h[..., None]], axis=-1)
        wxL = np.stack([w[..., 1] * L[..., 2] - w[..., 2] * L[..., 1], w[..., 2] * L[..., 0] - w[..., 0] * L[..., 2],
                        w[..., 0] * L[..., 1] - w[..., 1] * L[..., 0]], axis=-1)  # np.cross is 3x slower here
        M = f @ self.arm - wn[..., None] * (w @ self.K.T) - wxL
        M = np.concatenate([M[..., :2], M[..., 2:] + tau_z[..., None]], axis=-1)
        return np.concatenate([c0[..., None], M / (self.mg * self.L)], axis=-1)

    def power(self, y):
        """Mechanical power (7) [W]: ``P_i = -tau_i Omega_i = kappa_tau s|s| x``."""
        x, w = self.split(y)
        s, _ = self.thrusts(x, w)
        return np.sum(self.kt * s * np.sqrt(s * s) * x, axis=-1)


def _jac(fun, y, h=1e-30):
    """Complex-step Jacobian of ``fun`` (vector or scalar valued) at ``y``."""
    pert = y[None, :] + 1j * h * np.eye(y.size)
    return np.asarray(fun(pert)).imag.T / h  # (m, n) or (n,)


def hover_residual(mc: Multicopter, rotor_speeds: Any, omega_B: Any) -> np.ndarray:
    """Residuals of the hover conditions (15) [N] and (17) [N m] at given speeds and rates.

    Parameters
    ----------
    mc : Multicopter
    rotor_speeds : array_like, shape (N,)
        Body-relative speeds in the intended sense (printed convention) [rad/s]; entries of failed
        propellers are ignored.
    omega_B : array_like, shape (3,)
        Body rates [rad/s].

    Returns
    -------
    ndarray, shape (4,)
        ``(sum f |z.w|/|w| - m g, M_x, M_y, M_z)``; zero at a hover.
    """
    pb = _Problem(mc)
    x = np.asarray(rotor_speeds, dtype=float)[list(mc.working)]
    y = np.concatenate([x / pb.X, np.asarray(omega_B, dtype=float) / pb.W])
    e = pb.equations(y)
    return np.concatenate([[e[0] * pb.mg], e[1:] * pb.mg * pb.L])


def primary_axis(omega_B: np.ndarray) -> np.ndarray:
    """Primary axis (20): ``n = sgn(z_B . w) w/|w|`` (``z_B`` when ``w = 0``) [-]."""
    w = np.asarray(omega_B, dtype=float)
    wn = float(np.linalg.norm(w))
    if wn == 0.0 or w[2] == 0.0:
        return _Z.copy() if wn == 0.0 else w / wn
    return math.copysign(1.0, w[2]) * w / wn


def hover_radius(omega_B: np.ndarray) -> float:
    """Radius (19) of the horizontal circle [m]: ``g/|w|^2 sqrt((|w|/(z.w))^2 - 1)`` (0 when ``w || z_B``)."""
    w = np.asarray(omega_B, dtype=float)
    wn2 = float(w @ w)
    if wn2 == 0.0:
        return 0.0
    horiz = math.hypot(w[0], w[1])
    if horiz <= 1e-12 * math.sqrt(wn2):  # omega || z_B up to rounding (the symmetric hovers): no circle
        return 0.0
    return GRAVITY * horiz / (abs(w[2]) * wn2) if w[2] != 0 else math.inf  # = g tan(theta) / |w|^2


def conventional_thrusts(mc: Multicopter) -> tuple[np.ndarray, float]:
    """Thrusts of the conventional hover ``omega = 0`` (signed; least squares) and the equation residual.

    Solves ``sum f = m g``, ``sum (r_i x z_B) f_i + z_B sum tau_i = 0`` (linear in the thrusts at ``omega = 0``,
    (15) and (17)); the minimum-norm solution when there are more than four working propellers.  A negative
    entry means that propeller would have to reverse (Mueller2016 Sec. 6: the far propeller for ``rho > 3 l``).

    Returns
    -------
    thrusts : ndarray, shape (N,)
        [N]; 0 for failed propellers.
    residual : float
        ``|A f - b|`` [N or N m]; nonzero when no conventional hover exists (e.g. failed propellers).
    """
    pb = _Problem(mc)
    A = np.vstack([np.ones(pb.n), pb.arm[:, 0], pb.arm[:, 1], -pb.spin * pb.kappa])
    b = np.array([pb.mg, 0.0, 0.0, 0.0])
    f = np.linalg.lstsq(A, b, rcond=None)[0]
    out = np.zeros(mc.n_propellers)
    out[list(mc.working)] = f
    return out, float(np.linalg.norm(A @ f - b))


# ----------------------------------------------------------------------------------------------- solver
def _rule_key(rule) -> tuple[str, tuple]:
    """(kind, ratios): kind in RULES or "ratio"."""
    if isinstance(rule, str):
        if rule in RULES:
            return rule, ()
        if rule.startswith("ratio:"):
            return "ratio", (_parse_ratio(rule),)
        raise InputError("rule", rule, f"must be one of {list(RULES)}, 'ratio:A/B=V' or a SpeedRatio")
    if isinstance(rule, SpeedRatio):
        return "ratio", (rule,)
    if isinstance(rule, (tuple, list)) and rule and all(isinstance(r, SpeedRatio) for r in rule):
        return "ratio", tuple(rule)
    raise InputError("rule", rule, f"must be one of {list(RULES)}, 'ratio:A/B=V' or a SpeedRatio")


def _parse_ratio(text: str) -> SpeedRatio:
    """``"ratio:3/1=0.9"`` -> ``SpeedRatio(3, 1, 0.9)``."""
    try:
        body = text[len("ratio:"):]
        pair, val = body.split("=")
        a, b = pair.split("/")
        return SpeedRatio(int(a), int(b), float(val))
    except (ValueError, TypeError):
        raise InputError("rule", text, "a speed ratio reads 'ratio:A/B=V' (propellers A, B numbered from 1)") from None


def _extra_equations(pb: _Problem, kind: str, ratios: tuple) -> list:
    """Linear equality rows ``E y = 0`` of the rule (symmetric speeds, fixed ratios), in scaled unknowns."""
    rows = []
    nv = pb.n + 3
    if kind == "symmetric":
        for i in range(1, pb.n):
            e = np.zeros(nv)
            e[0], e[i] = 1.0, -1.0
            rows.append(e)
    pos = {k + 1: j for j, k in enumerate(pb.mc.working)}
    for sr in ratios:
        for k in (sr.num, sr.den):
            if k not in pos:
                raise InputError("rule", str(sr), f"propeller {k} is failed or does not exist (working: {sorted(pos)})")
        e = np.zeros(nv)
        e[pos[sr.num]], e[pos[sr.den]] = 1.0, -sr.value
        rows.append(e)
    return rows


def _starts(pb: _Problem, n_starts: int, seed: int, fix_w: bool) -> np.ndarray:
    """Seeded start points in scaled unknowns: speeds 0.6-1.6 x the equal share, rates 0.3-2 x W, both r signs."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    out = []
    for k in range(n_starts):
        x = rng.uniform(0.6, 1.6, pb.n)
        d = rng.normal(size=3)
        d[2] = abs(d[2]) + 0.3
        d *= (1.0 if k % 2 == 0 else -1.0) * rng.uniform(0.3, 2.0) / np.linalg.norm(d)
        if k == 0:  # spin about z_B at the drag-balance rate, equal speeds
            x, d = np.ones(pb.n), np.array([0.0, 0.0, 1.0])
        out.append(np.concatenate([x, np.zeros(3) if fix_w else d]))
    return np.array(out)


def _project(pb: _Problem, y, E, free, maxiter=50):
    """Newton (square) / minimum-norm Gauss-Newton (underdetermined) onto the equations; returns (y, |c|)."""
    y = y.copy()

    def cons(yy):
        c = pb.equations(yy)
        return np.concatenate([c, yy @ E.T], axis=-1) if len(E) else c

    cn = np.inf
    for _ in range(maxiter):
        c = cons(y)
        cn = float(np.max(np.abs(c)))
        if not np.isfinite(cn) or cn < 1e-14:
            break
        J = _jac(cons, y)[:, free]
        step = np.linalg.lstsq(J, c, rcond=None)[0]
        sn = float(np.linalg.norm(step))
        lim = 0.5 * max(float(np.linalg.norm(y)), 1e-3)
        y[free] -= step * min(1.0, lim / max(sn, 1e-300))
    return y, cn


def _physical(pb: _Problem, y, cn, max_tilt: float, tol=1e-9) -> bool:
    """Converged, every working propeller in its intended sense relative to the body and to the air, and
    ``z_B`` within ``max_tilt`` [rad] of the spin axis (see :func:`solve_multicopter_hover`)."""
    if not (np.isfinite(cn) and cn <= tol):
        return False
    x, w = pb.split(y)
    s, _ = pb.thrusts(x, w)
    eps = 1e-9 * pb.X
    wn = float(np.linalg.norm(w))
    upright = wn == 0.0 or abs(w[2]) >= math.cos(max_tilt) * wn
    return bool(np.all(x >= -eps) and np.all(s >= -eps) and upright)


def _power_objective(pb: _Problem):
    """(fun, jac) of the power (7) in scaled unknowns, relative to ``m g X kappa`` [-]."""
    P0 = pb.mg * pb.X * float(np.mean(pb.kappa))
    return (lambda y: pb.power(y) / P0), (lambda y: _jac(lambda z: pb.power(z) / P0, y))


def _optimise(pb, kind, E, y0, free):
    """One SLSQP run from ``y0`` (scaled); returns the final scaled unknowns."""
    from scipy.optimize import minimize  # deferred: importing spinlin.analysis.hover stays free of scipy.optimize
    nv = pb.n + 3
    mm = kind == "max-margin"
    fun, jac = _power_objective(pb)
    fixed = y0.copy()

    def full(z):
        y = np.array(fixed, dtype=z.dtype) if z.ndim == 1 else np.broadcast_to(fixed, z.shape[:-1] + (nv,)).astype(z.dtype)
        y[..., free] = z[..., :free.size]
        return y

    def eq(z):
        y = full(z)
        c = pb.equations(y)
        return np.concatenate([c, y @ E.T], axis=-1) if len(E) else c

    def ineq(z):  # spin sense in the air, f >= 0 (scaled), and the margins for max-margin
        y = full(z)
        x, w = pb.split(y)
        s, f = pb.thrusts(x, w)
        g = [s / pb.X]
        if mm:
            t = z[..., -1:]
            g.append((f - pb.fmin) / pb.mg - t)
            fin = np.isfinite(pb.fmax)
            if fin.any():
                g.append((pb.fmax[fin] - f[..., fin]) / pb.mg - t)
        return np.concatenate(g, axis=-1)

    z0 = y0[free]
    bounds = [(0.0, None) if i < pb.n else (None, None) for i in free]
    if mm:  # maximise the extra unknown t, a lower bound of every thrust margin
        z0 = np.r_[z0, 0.0]
        bounds.append((None, None))
        f_obj = lambda z: -z[-1]  # noqa: E731
        j_obj = lambda z: np.r_[np.zeros(z.size - 1), -1.0]  # noqa: E731
    else:
        f_obj = lambda z: fun(full(z))  # noqa: E731
        j_obj = lambda z: jac(full(z))[free]  # noqa: E731
    cons = [{"type": "eq", "fun": eq, "jac": lambda z: _jac(eq, z)},
            {"type": "ineq", "fun": ineq, "jac": lambda z: _jac(ineq, z)}]
    res = minimize(f_obj, z0, jac=j_obj, method="SLSQP", bounds=bounds, constraints=cons,
                   options={"maxiter": 120, "ftol": 1e-12})
    return full(res.x[:free.size])


def _score(pb, kind, y) -> float:
    """Smaller is better: power [W], or minus the smallest thrust margin [N] for max-margin."""
    if kind != "max-margin":
        return float(pb.power(y))
    x, w = pb.split(y)
    _, f = pb.thrusts(x, w)
    return -float(np.min(np.concatenate([f - pb.fmin, (pb.fmax - f)[np.isfinite(pb.fmax)]])))


def _candidates(pb: _Problem, kind: str, ratios: tuple, n_starts: int, seed: int,
                max_tilt: float, guess: np.ndarray | None = None) -> list[np.ndarray]:
    """Physical hover points reached from the starts (the relaxed family and, if it applies, omega = 0)."""
    nv = pb.n + 3
    rows = _extra_equations(pb, kind, ratios)
    E = np.array(rows).reshape(len(rows), nv)
    found = []
    modes = [False, True] if kind in ("min-power", "max-margin") else [kind == "conventional"]
    for fix_w in modes:
        free = np.arange(pb.n if fix_w else nv)
        n_eq = 4 + len(E)
        if free.size < n_eq - (1 if fix_w else 0):  # omega = 0: (15) and the yaw row need the speeds only
            continue
        square = free.size <= n_eq
        starts = _starts(pb, min(n_starts, 3) if fix_w else n_starts, seed, fix_w)  # omega = 0: few roots
        if guess is not None and not fix_w:
            starts = np.vstack([guess[None, :], starts])
        for y0 in starts:
            y = y0 if square else _optimise(pb, kind, E, y0, free)
            y, cn = _project(pb, y, E, free)
            if _physical(pb, y, cn, max_tilt):
                found.append(y)
    return found


#: Largest angle between z_B and the spin axis of an accepted hover [deg] (thrust <= m g / cos = 5.8 m g).
MAX_TILT_DEG = 80.0


def solve_multicopter_hover(mc: Multicopter, rule: Any = "min-power", *, n_starts: int = 8,
                            seed: int = 0, max_tilt_deg: float = MAX_TILT_DEG,
                            guess: Any = None) -> MulticopterHover:
    """Relaxed hover of a multicopter selected by ``rule`` (SPEC-multicopter §3; Mueller2016 (15)-(19)).

    Parameters
    ----------
    mc : Multicopter
    rule : str or SpeedRatio or tuple of SpeedRatio
        ``"min-power"`` (default), ``"max-margin"``, ``"symmetric"``, ``"conventional"``, ``"ratio:A/B=V"`` or
        :class:`SpeedRatio` objects (remaining freedoms by least power).  See the module docstring.
    n_starts : int
        Seeded start points per search (>= 1).
    seed : int
        Seed of the start points (``numpy.random.SeedSequence``); same seed, same result.
    max_tilt_deg : float
        Refuse hovers whose spin axis is more than this angle from ``z_B`` [deg] (0-90).  Such hovers need a
        total thrust ``m g / cos(tilt)``; the roots that remain when the three-failed quadrotor's physical
        hover disappears (SPEC-multicopter §8.4) spin almost sideways (|q| ~ 500 rad/s, tilt ~ 87 deg, thrust
        ~ 20 m g) and are refused by the default 80 deg; every published hover lies below 50 deg.
    guess : MulticopterHover or (rotor_speeds, omega_B), optional
        An extra first start (continuation along a family): speeds of all N propellers in the printed
        convention [rad/s] (failed entries ignored) and body rates [rad/s].

    Returns
    -------
    MulticopterHover

    Raises
    ------
    NoHoverSolution
        When no start reaches a hover with every propeller in its intended sense (e.g. the three-failed
        case for some parameters, SPEC-multicopter §8.4, or equal speeds with two adjacent failed).
    InputError
        For an unknown rule, a ratio naming a failed propeller, or bad ``n_starts``/``seed``.

    Notes
    -----
    Square problems (no freedom left: one working propeller, ``"symmetric"``, enough ratios) are solved by
    Newton from every start and the least-power root is kept.  Otherwise SLSQP (scipy) minimises the rule's
    objective on the family from every start; each result is projected back onto (15), (17) by minimum-norm
    Newton steps (residual below 1e-14 of the scales) before it is compared.
    """
    if not isinstance(mc, Multicopter):
        raise InputError("vehicle", mc, "must be a spinlin.model.multicopter.Multicopter")
    for name, v, lo in (("n_starts", n_starts, 1), ("seed", seed, 0)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < lo:
            raise InputError(name, v, f"must be an integer >= {lo}")
    if (isinstance(max_tilt_deg, bool) or not isinstance(max_tilt_deg, numbers.Real)
            or not 0 < max_tilt_deg <= 90):
        raise InputError("max_tilt_deg", max_tilt_deg, "must be an angle in (0, 90] deg")
    kind, ratios = _rule_key(rule)
    pb = _Problem(mc)
    y_guess = _guess(pb, guess)
    found = _candidates(pb, kind, ratios, int(n_starts), int(seed), math.radians(max_tilt_deg), y_guess)
    if not found:
        raise NoHoverSolution(
            f"{mc.name}: rule {rule if isinstance(rule, str) else str(rule)!s}: none of {n_starts} seeded starts "
            f"reached a hover with every working propeller {[k + 1 for k in mc.working]} in its intended sense "
            f"and the spin axis within {max_tilt_deg:g} deg of z_B")
    scores = np.array([_score(pb, kind, y) for y in found])
    # ties (within 1e-7 of the best score) go to the least rotation rate (SPEC-multicopter §3.4's "minimum total
    # rotation rate"): the nominal quadrotor's relaxed family reaches the conventional hover only as omega -> 0
    near = [y for y, sc in zip(found, scores) if sc <= scores.min() + 1e-7 * max(abs(scores.min()), 1e-300)]
    rate = np.array([float(np.linalg.norm(pb.split(y)[1])) for y in near])
    near = [y for y, rt in zip(near, rate) if rt <= rate.min() * (1 + 1e-6) + 1e-9 * pb.W]
    # mirror images (same power and rate; Mueller2016 Sec. 5.2, two adjacent failed): the paper's branch, the
    # lowest-numbered propeller fastest (|Omega_1| > |Omega_2|)
    best = min(near, key=lambda y: tuple(-np.round(y[:pb.n], 6)))
    return _build(pb, best, rule if isinstance(rule, str) else ",".join(map(str, ratios)))


def _guess(pb: _Problem, guess) -> np.ndarray | None:
    """Scaled unknowns of a ``guess`` (see :func:`solve_multicopter_hover`)."""
    if guess is None:
        return None
    speeds, rates = (guess.rotor_speeds, guess.omega_B) if isinstance(guess, MulticopterHover) else guess
    try:
        x = np.array(speeds, dtype=float)
        w = np.array(rates, dtype=float)
    except (TypeError, ValueError):
        raise InputError("guess", guess, "must be (rotor_speeds [rad/s], omega_B [rad/s])") from None
    if x.shape != (pb.mc.n_propellers,) or w.shape != (3,) or not (np.all(np.isfinite(x)) and np.all(np.isfinite(w))):
        raise InputError("guess", guess, f"must be {pb.mc.n_propellers} finite speeds and 3 finite rates")
    return np.concatenate([x[list(pb.mc.working)] / pb.X, w / pb.W])


def _build(pb: _Problem, y, rule: str) -> MulticopterHover:
    mc = pb.mc
    x, w = pb.split(y)
    s, f = pb.thrusts(x, w)
    N, idx = mc.n_propellers, list(mc.working)

    def spread(v):
        out = np.zeros(N)
        out[idx] = v
        return out

    powers = pb.kt * s * np.abs(s) * x
    feasible = bool(np.all((f >= pb.fmin) & (f <= pb.fmax)))
    return MulticopterHover(
        omega_B=w.copy(), rotor_speeds=spread(x), air_speeds=spread(s), thrusts=spread(f), power=float(np.sum(powers)),
        powers=spread(powers), hover_radius=hover_radius(w), n=primary_axis(w), feasible=feasible, rule=rule,
        residual=float(np.max(np.abs(pb.equations(y)))), total_thrust=float(np.sum(f)), vehicle_name=mc.name)


def checked_hover(mc: Multicopter, hover: Any = None) -> MulticopterHover:
    """``hover`` checked as a hover of ``mc`` (the min-power hover when None).

    Parameters
    ----------
    mc : Multicopter
    hover : MulticopterHover, optional

    Returns
    -------
    MulticopterHover

    Raises
    ------
    InputError
        For a ``vehicle`` or ``hover`` of the wrong type, or a hover whose residuals of (15) and (17) exceed
        ``1e-6 m g`` [N] and ``1e-6 m g l`` [N m] (``l`` the largest propeller distance, at least 1 mm): a hover of
        another vehicle.
    """
    if not isinstance(mc, Multicopter):
        raise InputError("vehicle", mc, "must be a spinlin.model.multicopter.Multicopter")
    if hover is None:
        return solve_multicopter_hover(mc)
    if not isinstance(hover, MulticopterHover):
        raise InputError("hover", hover, "must be a MulticopterHover (from solve_hover) or None")
    res = hover_residual(mc, hover.rotor_speeds, hover.omega_B)
    arm = max(float(np.max([np.linalg.norm(p.position) for p in mc.propellers])), 1e-3)
    if abs(res[0]) > 1e-6 * mc.weight or np.max(np.abs(res[1:])) > 1e-6 * mc.weight * arm:
        raise InputError("hover", hover.vehicle_name, f"is not a hover of {mc.name} (residual of (15), (17) "
                         f"{np.round(res, 12).tolist()}, tolerance 1e-6 m g [N] and 1e-6 m g l [N m])")
    return hover
