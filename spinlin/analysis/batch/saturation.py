"""The saturation analysis of Zhang2019 Sec. 5.2.1 ((46)-(54)) batched over N design points.

:func:`saturation_batch` is :func:`spinlin.analysis.saturation.saturation_analysis` for N vehicles that
share ``kind``, ``gyro``, ``thrust_speed``, ``drag_model`` and whether ``tau_mot > 0`` (e.g. the
points of a design sweep or a Monte Carlo over parameters).  Every stage is a few numpy calls on
arrays with a leading batch axis:

1. hover and linearisation -- :func:`spinlin.analysis.batch.hover.solve_hover_batch`,
   :func:`spinlin.analysis.batch.hover.linearize_batch` (reduced, motor-augmented model (43) for fixed-axis
   vehicles with motor lag, as :func:`spinlin.analysis.lqr.design_model`);
2. :func:`~spinlin.analysis.batch.discrete.zoh_batch` -- zero-order hold (46): the exponential of the
   stacked ``(N, n+m, n+m)`` block matrices ``[[A, B], [0, 0]] dt``
   (:func:`~spinlin.analysis.batch.discrete.expm_batch`, equal to ``scipy.linalg.expm`` to rounding
   and 5x faster on the stack);
3. :func:`~spinlin.analysis.batch.discrete.dlqr_batch` -- discrete LQR (Zhang2019 Sec. 4 weights)
   from the DARE solved by the structure-preserving doubling algorithm
   :func:`~spinlin.analysis.batch.discrete.dare_sda`;
4. :func:`~spinlin.analysis.batch.kalman.dlqe_batch` -- steady-state Kalman filter (47)-(49) from the
   dual DARE (same solver);
5. extended closed loop (51)-(53) (:func:`~spinlin.analysis.batch.kalman.extended_system_batch`, with
   the corrected (52) of :mod:`spinlin.analysis.saturation`: ``K_f C_d B_d w_act`` in the estimate row)
   and the discrete Lyapunov equation (54a) by doubling (``P = sum_k A^k Q A^kT`` summed by repeated
   squaring, :func:`~spinlin.analysis.batch.kalman.dlyap_batch`; the pipeline runs it on the
   block-triangular form of the separation principle, ``_lyap_separated``), input covariance (54b);
6. log-probabilities of leaving the actuator limits per step (``scipy.special.log_ndtr`` and, for
   the swashplate cone, :func:`log_quadform_tail_2d_batch`, in this module).

Why hand-written: python-control (``dlqr``, ``dlqe``, ``dlyap``), scipy
(``solve_discrete_are``, ``solve_discrete_lyapunov``) and slycot solve one system per call (QZ /
Schur based, not vectorised over a batch), and none of them offers a batched DARE or Stein
solver.  The doubling algorithms used here need only batched matrix products and one small
batched inverse per step (compiled with numba when available, ``discrete._inv``).  Each solver is
checked against python-control in ``tests/test_batch_saturation.py`` (relative difference
<= 1e-9) and every member's result is verified (convergence, residual), so no result is
returned unchecked.

Cost (``analyses/bench_saturation.py``, 2000 perturbed monospinners, one core of the 2-core
test machine): ~200 us per point in total -- hover 25, linearise 20, ZOH 5, each DARE ~45
(16 doubling steps for the closed-loop radius 0.999 at 1 kHz), Lyapunov ~60 -- against 6-8 ms per
point for :func:`~spinlin.analysis.saturation.saturation_analysis`.

Members that fail at some stage (no hover, DARE not converged / not stabilising, Lyapunov
doubling not converging = extended loop not stable, non-finite values) are flagged by boolean
masks and carry NaN in every float output; the batch never raises for a member.  Input
validation errors are ``ValueError``.

The stage functions live in :mod:`.discrete` and :mod:`.kalman`; their public names are also
available here, the saturation pipeline's public API.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Sequence

import numpy as np
import scipy.special

from ...model.dynamics import ModelParams
from ...model.vehicle import Vehicle
from ..saturation import LOG10E, NoiseModel, SaturationResult, swashplate_corrections
from ._arrays import _finite, _mT, _sym
from .controllability import pbh_batch
from .discrete import dare_sda, dlqr_batch, expm_batch, zoh_batch
from .hover import HoverArrays, linearize_batch, solve_hover_batch, state_names
from .kalman import _lyap_separated, dlqe_batch, dlyap_batch, extended_system_batch
from .lqr import zhang_costs_batch

__all__ = [
    "expm_batch",
    "zoh_batch",
    "dare_sda",
    "dlqr_batch",
    "dlqe_batch",
    "dlyap_batch",
    "extended_system_batch",
    "log_quadform_tail_2d_batch",
    "SaturationBatch",
    "saturation_batch",
]


# --------------------------------------------------------------------------- tails
_GH_X, _GH_W = np.polynomial.hermite.hermgauss(40)


def log_quadform_tail_2d_batch(lam1, lam2, t, *, min_nodes: int = 32, max_nodes: int = 8192,
                               rtol: float = 1e-14) -> np.ndarray:
    """Vectorised ``log P(lam1 z1^2 + lam2 z2^2 > t)`` for independent standard normals.

    The quantity of :func:`spinlin.analysis.saturation.log_quadform_tail_2d` (the swashplate cone limit),
    by two quadratures chosen per member, both with the dominant factor ``exp(-t / (2 lam1))``
    (``lam1 >= lam2``) kept analytically so that the result never underflows:

    * polar coordinates (``z = rho (cos phi, sin phi)``, ``rho^2`` chi-square with 2 degrees of
      freedom, ``P(rho^2 > s) = exp(-s/2)``)::

          P = exp(-t / (2 lam1)) (1/pi) int_{-pi/2}^{pi/2} exp(-b sin^2 phi / (cos^2 phi + r sin^2 phi)) dphi

      with ``r = lam2 / lam1``, ``b = t (1 - r) / (2 lam1)``.  The integrand is periodic and
      analytic: the trapezoid rule converges geometrically.  Start with ``max(min_nodes,
      8 sqrt(b))`` nodes (the peak at ``phi = 0`` has width ``~ 1/sqrt(2 b)``, the rule's error for
      such a peak is ``~ exp(-M^2 / b)``), rounded up to a power of two, and double (reusing the
      nodes) until two successive sums agree to ``rtol``;
    * thin cones (``r < 1e-4`` and ``z_max = sqrt(t / lam2) >= 15``): conditioning on ``z2``,
      ``P = E[erfc(sqrt((t - lam2 z2^2) / (2 lam1)))] + P(|z2| > z_max)``, with 40-point
      Gauss-Hermite quadrature (the conditional term is nearly constant over the Gaussian's support).

    Members for which neither applies or the trapezoid does not converge by ``max_nodes`` are
    integrated adaptively (``scipy.integrate.quad`` on the polar form with break points at the
    peak).  (The scalar ``log_quadform_tail_2d`` integrates over ``|z2| < z_max`` adaptively and
    misses the peak for thin cones, e.g. ``(1, 1e-6, 100)`` gives -284 instead of -52.54; not used here.)

    Parameters
    ----------
    lam1, lam2 : array_like, shape (N,)
        Variances (order irrelevant; the larger must be > 0) [N^2].
    t : array_like, shape (N,)
        Threshold [N^2].

    Returns
    -------
    ndarray, shape (N,)
        Natural logs (0 where ``t <= 0``, NaN where an input is NaN or both variances are 0).
    """
    l1, l2, tt = np.broadcast_arrays(np.asarray(lam1, dtype=float), np.asarray(lam2, dtype=float),
                                     np.asarray(t, dtype=float))
    shape = l1.shape
    with np.errstate(invalid="ignore"):
        hi = np.maximum(l1, l2).ravel()
        lo = np.maximum(np.minimum(l1, l2), 0.0).ravel()
    tt = tt.ravel()
    out = np.full(hi.shape, np.nan)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(hi) & np.isfinite(lo) & np.isfinite(tt) & (hi > 0)
    out[valid & (tt <= 0)] = 0.0
    work = np.flatnonzero(valid & (tt > 0))
    r = lo[work] / hi[work]
    with np.errstate(divide="ignore"):
        zmax = np.sqrt(tt[work] / lo[work])  # inf for lam2 = 0
    thin = (r < 1e-4) & (zmax >= 15)
    fallback = []
    # thin cones: Gauss-Hermite in z2 (z2 = sqrt(2) x)
    idx = work[thin]
    if idx.size:
        x2 = _GH_X**2
        y = (tt[idx, None] - 2 * lo[idx, None] * x2) / (2 * hi[idx, None])
        inner = (np.exp(r[thin, None] * x2) * scipy.special.erfcx(np.sqrt(y))) @ _GH_W / np.sqrt(np.pi)
        with np.errstate(divide="ignore"):
            xo = zmax[thin] / np.sqrt(2)
            log_outer = np.where(np.isfinite(xo), np.log(scipy.special.erfcx(xo)) - xo * xo, -np.inf)
        out[idx] = np.logaddexp(np.log(inner) - tt[idx] / (2 * hi[idx]), log_outer)
    # the others: trapezoid rule on the polar form
    work, r = work[~thin], r[~thin]
    b = tt[work] * (1 - r) / (2 * hi[work])
    M0 = np.maximum(min_nodes, 2.0 ** np.ceil(np.log2(np.maximum(8 * np.sqrt(b), 1.0)))).astype(int)
    for M in np.unique(M0):  # members grouped by their starting node count
        sel = np.flatnonzero(M0 == M)
        rs, bs = r[sel], b[sel]
        T = _trapezoid_mean(bs, rs, int(M), 0.0)
        val = np.full(sel.size, np.nan)
        todo = np.arange(sel.size)
        Mk = int(M)
        while todo.size and Mk <= max_nodes:
            T2 = 0.5 * (T + _trapezoid_mean(bs[todo], rs[todo], Mk, 0.5))  # 2 Mk nodes
            conv = np.abs(T2 - T) <= rtol * T2
            val[todo[conv]] = T2[conv]
            todo, T = todo[~conv], T2[~conv]
            Mk *= 2
        with np.errstate(divide="ignore"):
            out[work[sel]] = np.log(val) - tt[work[sel]] / (2 * hi[work[sel]])
        fallback.extend(work[sel[todo]])
    for i in fallback:  # rare: adaptive quadrature of the polar form
        out[i] = _log_tail_polar_quad(float(hi[i]), float(lo[i]), float(tt[i]))
    return out.reshape(shape)


def _trapezoid_mean(b: np.ndarray, r: np.ndarray, M: int, offset: float) -> np.ndarray:
    """Mean of ``exp(-b sin^2/(cos^2 + r sin^2))`` at ``phi_j = -pi/2 + (j + offset) pi / M``, j < M."""
    phi = -0.5 * np.pi + (np.arange(M) + offset) * (np.pi / M)
    s2 = np.sin(phi) ** 2
    c2 = np.cos(phi) ** 2
    return np.exp(-b[:, None] * (s2 / (c2 + r[:, None] * s2))).mean(axis=1)


def _log_tail_polar_quad(lam1: float, lam2: float, t: float) -> float:
    """Adaptive-quadrature version of the polar form of :func:`log_quadform_tail_2d_batch` (lam1 >= lam2)."""
    import scipy.integrate

    r = lam2 / lam1
    b = t * (1 - r) / (2 * lam1)
    w = 1 / np.sqrt(max(b, 1e-300))
    pts = sorted({0.0, *(s * k * w for k in (1, 3, 10, 30) for s in (-1, 1) if k * w < 1.5)})
    val, _ = scipy.integrate.quad(lambda ph: np.exp(-b * np.sin(ph) ** 2 / (np.cos(ph) ** 2 + r * np.sin(ph) ** 2)),
                                  -np.pi / 2, np.pi / 2, points=pts, epsabs=0.0, epsrel=1e-13, limit=1000)
    return float(np.log(val / np.pi) - t / (2 * lam1))


def _log_tails(mean, sigma, lo, hi):
    """Vectorised :func:`spinlin.analysis.saturation.log_gaussian_tails` -> (log P(X < lo), log P(X > hi))."""
    with np.errstate(invalid="ignore", divide="ignore"):
        l_lo = np.where(np.isfinite(lo), scipy.special.log_ndtr((lo - mean) / sigma), -np.inf)
        l_hi = np.where(np.isfinite(hi), scipy.special.log_ndtr((mean - hi) / sigma), -np.inf)
    return l_lo, l_hi


# --------------------------------------------------------------------------- the pipeline
@dataclass(frozen=True, eq=False)
class SaturationBatch:
    """Result of :func:`saturation_batch`: :class:`~spinlin.analysis.saturation.SaturationResult` for N points.

    Float arrays carry NaN for members with ``ok`` False.

    Attributes
    ----------
    vehicle_name : tuple of str
    kind : str
    dt : float
        Sample time [s].
    noise : NoiseModel
    states : tuple of str
        Design-model states (reduced [+ ``f_P``]).
    meas_states : tuple of str
        Measured states (48).
    hovers : HoverArrays
    A_d, B_d : ndarray, shapes (N, n, n), (N, n, m)
        ZOH model (46).
    K : ndarray, shape (N, m, n)
        Discrete LQR gain.
    K_f : ndarray, shape (N, n, p)
        Kalman gain of (49).
    C : ndarray, shape (p, n)
        Measurement matrix (48).
    P_ext : ndarray, shape (N, 2n, 2n)
        Covariance of ``(x, x_hat)``, (54a).
    P_u : ndarray, shape (N, m, m)
        Input covariance (54b) [N^2].
    sigma_u : ndarray, shape (N, m)
        [N].
    thrust : ndarray, shape (N,)
        Hover thrust ``f_bar`` [N].
    log_p : ndarray, shape (N,)
        Natural log of the per-step probability of saturating any limit.
    log_p_parts : dict of str -> ndarray (N,)
        Per limit, as ``SaturationResult.log_p_parts``.
    limits : dict of str -> ndarray (N,)
    lqr_ok, kalman_ok, lyapunov_ok : ndarray of bool, shape (N,)
        Stage verdicts (``hovers.ok`` for the hover).
    lqr_residual, kalman_residual, lyapunov_residual : ndarray, shape (N,)
        Relative residuals of the two DAREs and of (54a).
    """

    vehicle_name: tuple
    kind: str
    dt: float
    noise: NoiseModel
    states: tuple
    meas_states: tuple
    hovers: HoverArrays
    A_d: np.ndarray
    B_d: np.ndarray
    K: np.ndarray
    K_f: np.ndarray
    C: np.ndarray
    P_ext: np.ndarray
    P_u: np.ndarray
    sigma_u: np.ndarray
    thrust: np.ndarray
    log_p: np.ndarray
    log_p_parts: dict
    limits: dict
    lqr_ok: np.ndarray
    kalman_ok: np.ndarray
    lyapunov_ok: np.ndarray
    lqr_residual: np.ndarray
    kalman_residual: np.ndarray
    lyapunov_residual: np.ndarray
    stage_times: dict = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.vehicle_name)

    @property
    def ok(self) -> np.ndarray:
        """Members through every stage (hover, LQR, Kalman filter, Lyapunov)."""
        return self.hovers.ok & self.lqr_ok & self.kalman_ok & self.lyapunov_ok

    @property
    def n_failed(self) -> int:
        return int(np.count_nonzero(~self.ok))

    @property
    def log10_p(self) -> np.ndarray:
        """``log10`` of the per-step saturation probabilities."""
        return self.log_p * LOG10E

    @property
    def probability(self) -> np.ndarray:
        """Per-step probabilities (may underflow to 0 below ~1e-308; use ``log_p``)."""
        return np.exp(self.log_p)

    @cached_property
    def closed_loop_spectral_radius(self) -> np.ndarray:
        """``max |eig(A_e)|`` per member (computed on first access).

        By the separation principle ``A_e`` is similar to ``[[A - B K, B K], [0, (I - K_f C) A]]``
        (coordinates ``(x, x - x_hat)``), so its spectrum is the union of two n x n spectra.
        """
        out = np.full(len(self), np.nan)
        idx = np.flatnonzero(self.ok)
        if idx.size:
            A, B, K, Kf = self.A_d[idx], self.B_d[idx], self.K[idx], self.K_f[idx]
            e1 = np.abs(np.linalg.eigvals(A - B @ K)).max(axis=1)
            e2 = np.abs(np.linalg.eigvals(A - Kf @ self.C @ A)).max(axis=1)
            out[idx] = np.maximum(e1, e2)
        return out

    def __getitem__(self, i: int) -> SaturationResult:
        """Member ``i`` as a :class:`~spinlin.analysis.saturation.SaturationResult` (``ValueError`` if it failed)."""
        i = int(i)
        if not self.ok[i]:
            stage = ("hover" if not self.hovers.ok[i] else "LQR (DARE)" if not self.lqr_ok[i]
                     else "Kalman filter (dual DARE)" if not self.kalman_ok[i] else "Lyapunov equation (54a)")
            raise ValueError(f"batch member {i} ({self.vehicle_name[i]}): failed at the {stage} stage")
        A_e, B_e, C_e, D_e = extended_system_batch(self.A_d[i:i + 1], self.B_d[i:i + 1], self.K[i:i + 1],
                                                   self.K_f[i:i + 1], self.C)
        m = self.B_d.shape[2]
        sig = np.array([self.noise.sigma_of(s) for s in self.meas_states])
        W = np.diag(np.concatenate([sig**2, np.full(m, self.noise.sigma_actuator**2)]))
        return SaturationResult(
            vehicle_name=self.vehicle_name[i], dt=self.dt, noise=self.noise, K=self.K[i], K_f=self.K_f[i],
            P_ext=self.P_ext[i], P_u=self.P_u[i], sigma_u=self.sigma_u[i], thrust=float(self.thrust[i]),
            log_p=float(self.log_p[i]), log_p_parts={k: float(v[i]) for k, v in self.log_p_parts.items()},
            limits={k: (None if not np.isfinite(v[i]) else float(v[i])) for k, v in self.limits.items()},
            closed_loop_spectral_radius=float(self.closed_loop_spectral_radius[i]),
            matrices={"A_d": self.A_d[i], "B_d": self.B_d[i], "C_d": self.C, "A_e": A_e[0], "B_e": B_e[0],
                      "C_e": C_e[0], "D_e": D_e, "W": W},
        )


def saturation_batch(
    vehicles: Sequence[Vehicle],
    noise: NoiseModel = NoiseModel(),
    dt: float = 1e-3,
    *,
    Q: np.ndarray | None = None,
    R: np.ndarray | None = None,
    guess: np.ndarray | None = None,
    check_pbh: bool = False,
    timing: bool = False,
) -> SaturationBatch:
    """Vectorised :func:`spinlin.analysis.saturation.saturation_analysis` for N vehicles (Zhang2019 (46)-(54)).

    Parameters
    ----------
    vehicles : sequence of Vehicle
        Sharing ``kind``, ``gyro``, ``thrust_speed``, ``drag_model`` and whether ``tau_mot > 0``.
    noise : NoiseModel
        Measurement and actuator noise (SPEC §5 defaults), shared by the batch.
    dt : float
        Sample time [s] (1 kHz in Zhang2019).
    Q, R : ndarray, optional
        Discrete LQR weights, (n, n) / (m, m) or per member; default Zhang2019 Sec. 4.
    guess : array_like, optional
        Starting body rates for :func:`spinlin.analysis.batch.hover.solve_hover_batch` [rad/s].
    check_pbh : bool
        Also run the discrete PBH test of :func:`spinlin.analysis.lqr.design_lqr`
        (:func:`spinlin.analysis.batch.controllability.pbh_batch`, about 40 % more run time) and flag
        members it calls not stabilisable.  Without it a non-stabilisable member is still flagged,
        by the DARE (no stabilising solution: the doubling does not converge).
    timing : bool
        Record the wall time of each stage in ``stage_times`` [s].

    Returns
    -------
    SaturationBatch

    Raises
    ------
    ValueError
        Empty or mixed batch, bad ``dt`` or weights.
    """
    clock = _StageClock()
    vehicles, params, motor = _checked_batch(vehicles, noise, dt)
    N = len(vehicles)
    # hover and design model (Zhang2019 (11)-(12), (34)/(36)/(43))
    hov = solve_hover_batch(vehicles, guess, params=params)
    clock.lap("hover")
    Ac, Bc = linearize_batch(params, hov, reduced=True, motor=motor)
    states = state_names(reduced=True, motor=motor)
    clock.lap("linearize")
    Ad, Bd = zoh_batch(Ac, Bc, float(dt))  # (46)
    clock.lap("zoh")
    K, lqr_ok, lqr_res = _discrete_lqr(hov, Ad, Bd, states, Q, R, check_pbh, clock)
    meas, C, sig, K_f, kal_ok, kal_res = _kalman_filter(Ad, Bd, states, lqr_ok, noise)  # (47)-(49)
    clock.lap("dlqe")
    P_ext, P_u, sigma_u, lyap_ok, lyap_res = _covariances(Ad, Bd, K, K_f, C, sig, lqr_ok & kal_ok, noise)
    clock.lap("lyapunov")
    ok = hov.ok & lqr_ok & kal_ok & lyap_ok
    parts, limits, log_p = _log_probabilities(vehicles, params, hov, P_u, sigma_u, ok)
    nan1 = lambda a: np.where(ok.reshape((N,) + (1,) * (a.ndim - 1)), a, np.nan)  # noqa: E731
    parts = {k: nan1(v) for k, v in parts.items()}
    clock.lap("probability")
    times = clock.finish()
    return SaturationBatch(
        vehicle_name=tuple(v.name for v in vehicles), kind=params.kind, dt=float(dt), noise=noise, states=states,
        meas_states=meas, hovers=hov, A_d=Ad, B_d=Bd, K=nan1(K), K_f=nan1(K_f), C=C, P_ext=nan1(P_ext),
        P_u=nan1(P_u), sigma_u=nan1(sigma_u), thrust=hov.thrust, log_p=nan1(log_p), log_p_parts=parts,
        limits=limits, lqr_ok=lqr_ok, kalman_ok=kal_ok, lyapunov_ok=lyap_ok, lqr_residual=lqr_res,
        kalman_residual=kal_res, lyapunov_residual=lyap_res, stage_times=times if timing else {},
    )


class _StageClock:
    """Wall time of consecutive stages [s]: ``lap(name)`` closes a stage, ``finish()`` adds ``total``."""

    def __init__(self) -> None:
        self.times: dict = {}
        self._t0 = self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        self.times[name] = time.perf_counter() - self._t
        self._t = time.perf_counter()

    def finish(self) -> dict:
        self.times["total"] = time.perf_counter() - self._t0
        return self.times


def _checked_batch(vehicles, noise, dt):
    """``(vehicles as a list, ModelParams, motor-augmented?)`` of a valid :func:`saturation_batch` call."""
    vehicles = list(vehicles)
    if not vehicles:
        raise ValueError("saturation_batch: need at least one vehicle")
    if not isinstance(noise, NoiseModel):
        raise ValueError(f"saturation_batch: noise must be a NoiseModel, got {type(noise).__name__}")
    if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
        raise ValueError(f"saturation_batch: dt = {dt!r} must be > 0 s")
    params = ModelParams.from_vehicles(vehicles)  # ValueError for mixed options
    motor_flags = {v.kind == "fixed-axis" and v.tau_mot > 0 for v in vehicles}
    if len(motor_flags) > 1:
        raise ValueError("saturation_batch: some vehicles have tau_mot > 0 and some not; the design model "
                         "(motor-augmented or not) must be shared across the batch")
    return vehicles, params, motor_flags.pop()


def _discrete_lqr(hov, Ad, Bd, states, Q, R, check_pbh: bool, clock: _StageClock):
    """Discrete LQR (Zhang2019 Sec. 4 weights, as ``design_lqr`` on the discrete model): ``(K, ok, residual)``.

    Members without hover or with a non-finite ZOH model (and, with ``check_pbh``, those the
    discrete PBH test calls not stabilisable) are NaN-ed out before the DARE.
    """
    Q0, R0 = zhang_costs_batch(states, Bd.shape[2])
    Q = Q0 if Q is None else Q
    R = R0 if R is None else R
    alive = hov.ok & _finite(Ad) & _finite(Bd)
    if check_pbh:
        rep = pbh_batch(np.where(alive[:, None, None], Ad, np.nan), np.where(alive[:, None, None], Bd, np.nan),
                        discrete=True)
        alive &= rep.stabilizable
        clock.lap("pbh")
    Al = np.where(alive[:, None, None], Ad, np.nan)
    K, _, lqr_ok, lqr_res = dlqr_batch(Al, Bd, Q, R)
    clock.lap("dlqr")
    return K, lqr_ok, lqr_res


def _kalman_filter(Ad, Bd, states, lqr_ok, noise: NoiseModel):
    """(47)-(49) on the members with an LQR gain: ``(measured states, C, their sigmas, K_f, ok, residual)``."""
    n, m = Bd.shape[1], Bd.shape[2]
    meas = tuple(s for s in states if not s.startswith("v_"))  # (48), as estimation.measured_states
    C = np.eye(n)[[states.index(s) for s in meas]]
    sig = np.array([noise.sigma_of(s) for s in meas])
    Al = np.where(lqr_ok[:, None, None], Ad, np.nan)
    K_f, _, kal_ok, kal_res = dlqe_batch(Al, Bd, C, np.eye(m) * noise.sigma_actuator**2, np.diag(sig**2))
    return meas, C, sig, K_f, kal_ok, kal_res


def _covariances(Ad, Bd, K, K_f, C, sig, good, noise: NoiseModel):
    """(51)-(53) extended system, (54a) Lyapunov and (54b) input covariance of the members ``good``.

    Returns ``(P_ext (N, 2n, 2n), P_u (N, m, m) [N^2], sigma_u (N, m) [N], lyapunov ok, residual)``.
    """
    N, n, m = Bd.shape
    P_ext = np.full((N, 2 * n, 2 * n), np.nan)
    lyap_ok = np.zeros(N, dtype=bool)
    lyap_res = np.full(N, np.nan)
    idx = np.flatnonzero(good)
    if idx.size:
        A_, B_, K_, Kf_ = Ad[idx], Bd[idx], K[idx], K_f[idx]
        BK = B_ @ K_
        KfC = Kf_ @ C
        F2 = A_ - KfC @ A_
        B2 = B_ - KfC @ B_  # (I - K_f C) B
        sa2 = noise.sigma_actuator**2
        Q11 = sa2 * (B_ @ _mT(B_))
        Q21 = sa2 * (B2 @ _mT(B_))
        Q22 = (Kf_ * sig**2) @ _mT(Kf_) + sa2 * (B2 @ _mT(B2))
        P11, P21, P22, lyap_ok[idx], lyap_res[idx] = _lyap_separated(A_ - BK, BK, F2, Q11, Q21, Q22)
        Pe = np.empty((idx.size, 2 * n, 2 * n))
        Pe[:, :n, :n] = P11  # P_ext = T P' T^T, T = [[I, 0], [I, -I]]
        Pe[:, :n, n:] = P11 - _mT(P21)
        Pe[:, n:, :n] = P11 - P21
        Pe[:, n:, n:] = P11 - P21 - _mT(P21) + P22
        P_ext[idx] = np.where(lyap_ok[idx, None, None], _sym(Pe), np.nan)
    with np.errstate(invalid="ignore"):
        # (54b): u_true = C_e x_ext + D_e w_ext = -K x_hat + w_act
        Pxh = P_ext[:, n:, n:]
        P_u = K @ Pxh @ _mT(K) + np.eye(m) * noise.sigma_actuator**2
        P_u = _sym(P_u)
        sigma_u = np.sqrt(np.diagonal(P_u, axis1=1, axis2=2))
    return P_ext, P_u, sigma_u, lyap_ok, lyap_res


def _log_probabilities(vehicles, params: ModelParams, hov: HoverArrays, P_u, sigma_u, ok):
    """Per-step log-probabilities of leaving each actuator limit, their union and the limits.

    Fixed-axis: Gaussian tails of the thrust command at ``[f_min, f_max]``.  Swashplateless: the
    rotor-speed band along ``n_P`` (with the sphere / cone corrections of
    :func:`spinlin.analysis.saturation.swashplate_corrections`) and the tilt cone ``alpha_max``
    (:func:`log_quadform_tail_2d_batch`).  Returns ``(parts, limits, log_p)``.
    """
    N = len(vehicles)
    f_bar = hov.thrust
    with np.errstate(invalid="ignore", divide="ignore"):
        if params.kind == "fixed-axis":
            f_lo = np.array([v.f_min for v in vehicles])
            f_hi = np.array([v.f_max for v in vehicles])
            l_lo, l_hi = _log_tails(f_bar, sigma_u[:, 0], f_lo, f_hi)
            parts = {"f_min": l_lo, "f_max": l_hi}
            limits = {"f_min": f_lo, "f_max": f_hi}
        else:
            n_hat = hov.n_P_C / np.linalg.norm(hov.n_P_C, axis=1, keepdims=True)
            var_par = np.einsum("ni,nij,nj->n", n_hat, P_u, n_hat)
            k_f = params.k_f
            omega_h = np.array([v.hover_rotor_speed for v in vehicles])
            band = np.array([v.rotor_speed_band for v in vehicles])
            lo_f = k_f * (band[:, 0] * omega_h) ** 2
            hi_f = k_f * (band[:, 1] * omega_h) ** 2
            l_lo, l_hi = _log_tails(f_bar, np.sqrt(var_par), lo_f, hi_f)
            Pr = np.eye(3) - n_hat[:, :, None] * n_hat[:, None, :]
            lam = np.full((N, 3), np.nan)
            iv = np.flatnonzero(ok)
            if iv.size:
                lam[iv] = np.linalg.eigvalsh(Pr[iv] @ P_u[iv] @ Pr[iv])[:, ::-1]
            a_max = np.array([v.alpha_max for v in vehicles])
            lam2 = np.maximum(lam[:, 1], 0.0)
            c_lo, c_hi, t_alpha, c_alpha = swashplate_corrections(f_bar, var_par, lam[:, 0], lam2, lo_f, hi_f, a_max)
            l_lo, l_hi = l_lo + c_lo, np.minimum(l_hi + c_hi, 0.0)
            l_alpha = log_quadform_tail_2d_batch(lam[:, 0], lam2, t_alpha) + c_alpha
            parts = {"rotor_low": l_lo, "rotor_high": l_hi, "alpha_max": l_alpha}
            limits = {"thrust_low": lo_f, "thrust_high": hi_f, "alpha_max": a_max}
        log_p = np.logaddexp.reduce(np.stack(list(parts.values())), axis=0)
    return parts, limits, log_p
