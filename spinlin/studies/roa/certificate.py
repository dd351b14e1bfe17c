"""Certificate of the region of attraction for the NONLINEAR saturated loop (issue #12 §3).

The LMI of :mod:`.lmi` gives ``V(x) = x^T P x`` and the ellipsoid ``E = {V <= 1}`` that is
contractively invariant for the *linearised* loop.  Here ``V`` is checked along the nonlinear
closed loop: the vehicle's own dynamics (:func:`spinlin.model.dynamics.state_derivative`), its real
actuator limits (:class:`spinlin.model.noise.ActuatorModel`) and the LQR of the simulations
(:class:`spinlin.sim.controllers.LQRController`), evaluated as the *continuous-time* loop
``u = sat(-K x)`` on the current state (no zero-order hold; the 1 kHz sampled loop is what the
validation simulations fly).

:func:`deviation_rate` gives ``dx/dt`` of the model deviation ``x`` (Zhang2019 (32)/(58) without yaw)
along that loop: the deviation map is the controller's own (:func:`~spinlin.sim.controllers.lqr_control.measured_deviation`),
its derivative along the flow a central finite difference ``(x(X + h f) - x(X - h f)) / 2h`` with
``h = 1e-6`` s in the E-frame state ``X`` (second-order accurate; the truncation error ``O(h^2)`` and
the rounding ``~1e-16/h`` are both below 1e-9 relative, see the test against ``A - B K``).

Why the 12/11-state deviation without yaw is enough: rotating the whole E-frame state about
``z_E`` (through the reference position) maps solutions to solutions (gravity is along ``z_E``, the
controller sees positions and velocities in C, ``phi, theta`` from gravity, rates in the body), and it
leaves the deviation unchanged and only shifts ``delta psi``.  So ``dx/dt`` is a function of ``x``
alone (the reduced dynamics are autonomous) and the slice ``delta psi = 0`` used here loses nothing.

:func:`certify_level` samples shells ``V = c_k`` of ``{V <= c_max}`` (seeded, ``x = sqrt(c) L^{-T} e``
with ``P = L L^T``, ``e`` uniform on the sphere), evaluates ``dV/dt / V`` and returns the largest
level ``c*`` below which no sample violates ``dV/dt <= -gamma V`` (then refines between the last clean and
the first violating shell); the worst samples of each clean shell start a local search for violations
(:func:`climb`).  This is **evidence, not a proof**: no Lipschitz bound covers the gaps
between samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...analysis.lqr import LQRDesign
from ...model.vehicle import Vehicle
from .empirical import deviation_to_state
from .inputs import ROAInputError
from .lmi import EllipsoidROA

__all__ = ["ClosedLoopField", "deviation_rate", "LevelCertificate", "certify_level", "sample_shell",
           "sample_inside", "vdot_ratio", "set_sizes", "climb", "FD_STEP",
           "N_CLIMB", "CLIMB_ITERS"]

#: Step [s] of the central difference along the flow.
FD_STEP = 1e-6
#: Samples per shell that start a local search for violations (:func:`climb`), and its iterations.
N_CLIMB = 50
CLIMB_ITERS = 10


class ClosedLoopField:
    """The continuous-time nonlinear closed loop ``X' = f(X, sat(u_LQR(X)))`` in the E-frame state.

    Parameters
    ----------
    design : LQRDesign
        Continuous LQR (the gain of the simulations' :class:`~spinlin.sim.controllers.LQRController`).
    vehicle : Vehicle, optional
        Plant (default the design's vehicle).
    saturate : bool
        Apply the vehicle's actuator limits (default True; False only for comparisons).
    """

    def __init__(self, design: LQRDesign, vehicle: Vehicle | None = None, saturate: bool = True):
        from ...model.dynamics import ModelParams
        from ...model.noise import ActuatorLimits, ActuatorModel
        from ...sim.controllers import LQRController

        self.design = design
        self.model = design.model
        v = self.model.vehicle if vehicle is None else vehicle
        self.params = ModelParams.from_vehicle(v)
        self.limits = ActuatorLimits.of([v], self.params.k_f)
        self.actuator = ActuatorModel(saturate=saturate)
        self.controller = LQRController(design)

    def deviation(self, X: np.ndarray) -> np.ndarray:
        """Model deviation (N, n) of E-frame states ``X`` (N, 14) (the controller's map)."""
        return self.controller.deviation(X)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """``dX/dt`` (N, 14) of E-frame states ``X`` (N, 14) under ``u = sat(-K x(X))``."""
        from ...model.dynamics import state_derivative

        X = np.ascontiguousarray(X, dtype=float)
        cmd, _ = self.controller.command(0.0, X, None)
        u, _, _, _ = self.actuator.apply(np.asarray(cmd, float).reshape(X.shape[0], -1), self.limits,
                                         np.zeros((X.shape[0], 2)), None)
        return state_derivative(self.params, X, u)


def deviation_rate(field: ClosedLoopField, x_dev: np.ndarray, *, dynamics: str = "nonlinear",
                   box_u_max: np.ndarray | None = None, h: float = FD_STEP) -> np.ndarray:
    """Rate of the model deviation ``dx/dt`` along the closed loop at deviations ``x_dev``.

    Parameters
    ----------
    field : ClosedLoopField
    x_dev : ndarray, shape (N, n)
        Deviations in the model's states (SI units), at ``delta psi = 0``.
    dynamics : {'nonlinear', 'linear'}
        ``'nonlinear'``: central difference of the deviation along the nonlinear flow (module
        docstring).  ``'linear'``: ``A x + B sat_box(-K x)`` with the symmetric input box
        ``box_u_max`` (the plant the LMI certifies), for comparison only.
    box_u_max : ndarray, shape (m,), optional
        Input box of ``'linear'`` [N].
    h : float
        Finite-difference step [s].

    Returns
    -------
    ndarray, shape (N, n)
        [state unit / s].
    """
    x_dev = np.array(x_dev, dtype=float, ndmin=2)
    m = field.model
    if dynamics == "linear":
        if box_u_max is None:
            raise ROAInputError("box_u_max", None, "required with dynamics='linear'")
        u = np.clip(-x_dev @ field.design.K.T, -np.asarray(box_u_max, float), np.asarray(box_u_max, float))
        return x_dev @ m.A.T + u @ m.B.T
    if dynamics != "nonlinear":
        raise ROAInputError("dynamics", dynamics, "must be 'nonlinear' or 'linear'")
    X = deviation_to_state(m, x_dev)
    with np.errstate(invalid="ignore"):  # f_P < 0 (outside any physical state): NaN rates, counted as violations
        F = field(X)
        return (field.deviation(X + h * F) - field.deviation(X - h * F)) / (2.0 * h)


def sample_shell(E: EllipsoidROA, level: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """Seeded points on the shell ``V(x) = level``: ``x = sqrt(level) L^{-T} e``, ``e`` uniform on the sphere.

    Parameters
    ----------
    E : EllipsoidROA
    level : float
        ``c > 0`` [-].
    n : int
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n, n_states)
        SI units.
    """
    return np.sqrt(level) * E.boundary_points(n, rng)


def sample_inside(E: EllipsoidROA, level: float, n: int, rng: np.random.Generator,
                  shell: tuple[float, float] = (0.0, 1.0)) -> np.ndarray:
    """Seeded points uniform in volume in ``{level * s0 <= V <= level * s1}`` (``shell = (s0, s1)``).

    ``x = sqrt(level) rho L^{-T} e`` with ``rho^n`` uniform in ``[s0^(n/2), s1^(n/2)]`` (uniform in volume).

    Parameters
    ----------
    E : EllipsoidROA
    level : float
        ``c > 0`` [-].
    n : int
    rng : numpy.random.Generator
    shell : (float, float)
        Fractions of ``level`` bounding ``V`` [-], ``0 <= s0 < s1 <= 1``.

    Returns
    -------
    ndarray, shape (n, n_states)
        SI units.
    """
    s0, s1 = shell
    if not (0.0 <= s0 < s1 <= 1.0):
        raise ROAInputError("shell", shell, "need 0 <= s0 < s1 <= 1")
    d = E.n
    e = E.boundary_points(n, rng)
    w = rng.uniform(s0 ** (d / 2), s1 ** (d / 2), n)
    rho = w ** (1.0 / d)
    return np.sqrt(level) * rho[:, None] * e


@dataclass(frozen=True, eq=False)
class LevelCertificate:
    """Sampled certificate ``dV/dt <= -gamma V`` on ``{V <= c*}`` for the nonlinear loop.

    Attributes
    ----------
    c_star : float
        Certified level [-] (0: the first shell already violates).
    gamma : float
        Required decay margin of ``V`` [1/s].
    levels : ndarray, shape (k,)
        Levels of all shells sampled (grid and refinement), ascending [-].
    worst : ndarray, shape (k,)
        Largest ``(dV/dt)/V`` per shell [1/s].
    median : ndarray, shape (k,)
        Median ``(dV/dt)/V`` per shell [1/s].
    n_violating : ndarray of int, shape (k,)
        Samples with ``dV/dt > -gamma V`` per shell.
    n_per_shell : int
    n_samples : int
        Samples evaluated in total.
    c_violation : float or None
        Lowest level with a violating sample (None: none up to ``c_max``).
    c_max : float
        Top of the search [-].
    worst_point : ndarray or None
        The violating sample at ``c_violation`` with the largest ``(dV/dt)/V`` (SI units).
    dynamics : str
    """

    c_star: float
    gamma: float
    levels: np.ndarray
    worst: np.ndarray
    median: np.ndarray
    n_violating: np.ndarray
    n_per_shell: int
    n_samples: int
    c_violation: float | None
    c_max: float
    worst_point: np.ndarray | None
    dynamics: str

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {"c_star": self.c_star, "gamma": self.gamma, "levels": self.levels.tolist(),
                "worst_ratio": self.worst.tolist(),
                "median_ratio": self.median.tolist(), "n_violating": self.n_violating.tolist(),
                "n_per_shell": self.n_per_shell, "n_samples": self.n_samples, "c_violation": self.c_violation,
                "c_max": self.c_max, "worst_point": None if self.worst_point is None else self.worst_point.tolist(),
                "dynamics": self.dynamics}


def vdot_ratio(E: EllipsoidROA, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
    """``(dV/dt) / V = 2 x^T P xdot / x^T P x`` [1/s] per row."""
    return 2.0 * np.einsum("ni,ij,nj->n", x, E.P, xdot) / E.value(x)


def climb(E: EllipsoidROA, field: ClosedLoopField, level: float, e: np.ndarray, r: np.ndarray,
          rng: np.random.Generator, *, iters: int = CLIMB_ITERS, step: float = 0.05, dynamics: str = "nonlinear"):
    """Local search for larger ``(dV/dt)/V`` on the shell ``V = level`` from the unit vectors ``e`` (whitened).

    Random-perturbation hill climbing (no library does a batched, derivative-free ascent on a sphere with a
    finite-difference objective; this is the simplest): ``e <- normalise(e + step N(0, I))``, accepted where
    the ratio grows; the step halves every ``iters / 3`` iterations.  Falsification only: it finds violations
    the random sample misses, it proves nothing.

    Parameters
    ----------
    E, field : as :func:`certify_level`
    level : float
    e : ndarray, shape (k, n)
        Start points, unit rows in whitened coordinates (``x = sqrt(level) L^{-T} e``).
    r : ndarray, shape (k,)
        Their ratios [1/s].
    rng : numpy.random.Generator
    iters : int
    step : float
    dynamics : str

    Returns
    -------
    e, r : the improved points and ratios.
    """
    L = np.linalg.cholesky(E.P)
    e, r = e.copy(), r.copy()
    for it in range(iters):
        st = step * 0.5 ** (3 * it // max(iters, 1))
        en = e + st * rng.standard_normal(e.shape)
        en /= np.linalg.norm(en, axis=1, keepdims=True)
        x = np.sqrt(level) * np.linalg.solve(L.T, en.T).T
        rn = vdot_ratio(E, x, deviation_rate(field, x, dynamics=dynamics, box_u_max=E.u_max))
        rn = np.where(np.isfinite(rn), rn, np.inf)
        up = rn > r
        e[up], r[up] = en[up], rn[up]
    return e, r


def certify_level(E: EllipsoidROA, field: ClosedLoopField, rng: np.random.Generator, *, gamma: float,
                  n_shells: int = 30, n_per_shell: int = 1000, c_max: float = 1.0, refine: int = 4,
                  dynamics: str = "nonlinear", n_climb: int = N_CLIMB) -> LevelCertificate:
    """Largest level ``c*`` with ``dV/dt <= -gamma V`` on every sample of ``{V <= c*}``.

    Shells ``c_k = c_max (k / n_shells)^2`` (radii equally spaced), ``n_per_shell`` fresh seeded
    points each (:func:`sample_shell`); ``c*`` is the highest shell below the first violating one.
    Then ``refine`` bisection rounds on the level between ``c*`` and the first violating shell (new
    samples at each midpoint: clean -> ``c*`` moves up, violating -> the upper end moves down).  Every
    sample below ``c*`` satisfies the condition.

    Parameters
    ----------
    E : EllipsoidROA
        ``V = x^T P x``.
    field : ClosedLoopField
    rng : numpy.random.Generator
    gamma : float
        Margin [1/s], >= 0.
    n_shells, n_per_shell, refine : int
    c_max : float
        Top level [-] (1: the LMI ellipsoid itself).
    dynamics : {'nonlinear', 'linear'}
        As :func:`deviation_rate` (``'linear'`` uses the ellipsoid's input box).
    n_climb : int
        The ``n_climb`` samples of each shell with the largest ratio start a :func:`climb` (0: none).

    Returns
    -------
    LevelCertificate
    """
    if not (np.isfinite(gamma) and gamma >= 0):
        raise ROAInputError("gamma", gamma, "must be finite and >= 0 (1/s)")
    if n_shells < 1 or n_per_shell < 1 or refine < 0 or not c_max > 0:
        raise ROAInputError("n_shells", (n_shells, n_per_shell, refine, c_max),
                            "need n_shells, n_per_shell >= 1, refine >= 0, c_max > 0")
    levels, worst, median, nviol, pts = [], [], [], [], {}

    L = np.linalg.cholesky(E.P)

    def check(c):
        x = sample_shell(E, c, n_per_shell, rng)
        r = vdot_ratio(E, x, deviation_rate(field, x, dynamics=dynamics, box_u_max=E.u_max))
        r = np.where(np.isfinite(r), r, np.inf)
        if n_climb > 0 and not np.any(r > -gamma):
            top = np.argsort(-r)[:n_climb]
            e0 = (x[top] @ L) / np.sqrt(c)  # whitened: x = sqrt(c) L^-T e  <=>  e = L^T x / sqrt(c)
            e1, r1 = climb(E, field, c, e0, r[top], rng, dynamics=dynamics)
            x = np.concatenate([x, np.sqrt(c) * np.linalg.solve(L.T, e1.T).T])
            r = np.concatenate([r, r1])
        bad = r > -gamma
        levels.append(c)
        worst.append(float(np.max(r)))
        median.append(float(np.median(r)))
        nviol.append(int(bad.sum()))
        if bad.any():
            pts[c] = x[int(np.argmax(r))]
        return not bad.any()

    grid = c_max * (np.arange(1, n_shells + 1) / n_shells) ** 2
    clean = [check(float(c)) for c in grid]  # every grid shell (the figure shows all of them)
    first = next((k for k, ok in enumerate(clean) if not ok), None)
    lo = 0.0 if first in (None, 0) else float(grid[first - 1])
    if first is None:
        lo = float(grid[-1])
    hi = None if first is None else float(grid[first])
    if hi is not None:
        for _ in range(refine):
            mid = 0.25 * (np.sqrt(lo) + np.sqrt(hi)) ** 2  # midpoint in radius
            if check(float(mid)):
                lo = float(mid)
            else:
                hi = float(mid)
    order = np.argsort(levels)
    lv = np.array(levels)[order]
    return LevelCertificate(c_star=lo, gamma=float(gamma), levels=lv, worst=np.array(worst)[order],
                            median=np.array(median)[order], n_violating=np.array(nviol)[order], n_per_shell=int(n_per_shell),
                            n_samples=int(len(levels) * n_per_shell), c_violation=hi, c_max=float(c_max),
                            worst_point=None if hi is None else pts[hi], dynamics=dynamics)


def set_sizes(E: EllipsoidROA, level: float, states, omega_bar: float) -> dict:
    """Sizes of ``{V <= level}`` in the named coordinates (other states zero, and projections).

    Parameters
    ----------
    E : EllipsoidROA
    level : float
        ``c`` [-] (the set ``{x^T P x <= c}``).
    states : sequence of str
        Model state names.
    omega_bar : float
        [rad/s].

    Returns
    -------
    dict
        ``tilt_deg`` (smallest radius in the ``(delta phi, delta theta)`` slice [deg]), ``spin_fraction``
        (radius along ``delta r`` [.omega_bar]), ``speed`` (smallest radius in the ``(v_x, v_y)`` slice
        [m/s]), and the extents over the whole set (projections: ``tilt_projection_deg`` (largest in the
        ``phi, theta`` plane), ``spin_projection_fraction``, ``speed_projection``) [same units].
    """
    states = tuple(states)
    n = len(states)
    eye = np.eye(n)
    s = float(np.sqrt(level))
    if s == 0.0:
        return {k: 0.0 for k in ("tilt_deg", "spin_fraction", "speed", "tilt_projection_deg",
                                 "spin_projection_fraction", "speed_projection")}

    def slice_min(a, b):
        M = E.slice_form(np.stack([eye[states.index(a)], eye[states.index(b)]], axis=1))
        return s / float(np.sqrt(np.linalg.eigvalsh(M)[-1]))

    Q = np.linalg.inv(E.P)

    def proj(names):
        idx = [states.index(k) for k in names]
        return s * float(np.sqrt(np.linalg.eigvalsh(Q[np.ix_(idx, idx)])[-1]))

    ir = states.index("r")
    return {"tilt_deg": float(np.degrees(slice_min("phi", "theta"))),
            "spin_fraction": s * float(E.radius_along(eye[ir])) / omega_bar,
            "speed": slice_min("v_x", "v_y"),
            "tilt_projection_deg": float(np.degrees(proj(("phi", "theta")))),
            "spin_projection_fraction": proj(("r",)) / omega_bar,
            "speed_projection": proj(("v_x", "v_y"))}
