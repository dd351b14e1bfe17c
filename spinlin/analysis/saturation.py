"""Input-saturation probability from the Lyapunov covariance analysis (Zhang2019 Sec. 5.2.1, (46)-(54)).

Pipeline: hover -> reduced (motor-augmented) model -> ZOH at ``dt`` (46) -> discrete LQR ->
steady-state Kalman filter (47)-(49) -> extended closed loop (51)-(53) -> discrete
Lyapunov equation (54a) (``control.dlyap``) -> input covariance (54b) -> Gaussian tail
probability per time step of leaving the actuator limits, kept as log-probabilities
(``scipy.special.log_ndtr``) so that values of 1e-12 and far below never underflow.

Extended system.  With ``u[k] = -K x_hat[k]`` (commanded), ``u_true = u + w_act`` (50),
measurement ``z[k] = C x[k] + w_meas[k]`` (47) and the filter (49), the state
``x_ext[k] = (x[k], x_hat[k])`` and noise ``w_ext[k] = (w_meas[k+1], w_act[k])`` obey::

    x[k+1]     = A x[k] - B K x_hat[k] + B w_act[k]                                   (51)
    x_hat[k+1] = K_f C A x[k] + ((I - K_f C) A - B K) x_hat[k] + K_f C B w_act[k] + K_f w_meas[k+1]

ERRATUM: Zhang2019 (52) writes the actuator-noise term of the estimate as ``B_d w_act[k-1]``;
substituting (51) into (47) and (49) gives ``K_f C_d B_d w_act[k-1]`` (the estimator sees
the actuator noise only through the measurement).  The Monte Carlo test simulates the
recursions (46)-(50) directly and confirms the corrected form.

Swashplateless vehicles (input: thrust vector in C).  The limits are non-linear in
``u = (u_par, u_perp)`` (components along and across the hover thrust direction): the
rotor-speed band bounds ``|F| = sqrt((f_bar + u_par)^2 + |u_perp|^2)`` to
``[k_f (lo Omega_h)^2, k_f (hi Omega_h)^2]`` (spheres) and ``alpha > alpha_max`` is the cone
``|u_perp| > tan(alpha_max) (f_bar + u_par)``.  Approximation (:func:`swashplate_corrections`):
``u_par`` and ``u_perp`` are treated as independent (their covariance vanishes at the
upright hover by symmetry); the sphere is expanded to first order in ``|u_perp|^2`` about the
nearest point on the axis, ``sqrt(b^2 - s) ~ b - s/(2b)``, and the Gaussian average over
``s = |u_perp|^2`` done exactly, giving the axial Gaussian tail times
``prod_i (1 +- lam_i d / (b sigma_par^2))^(-1/2)``; for the cone the average over ``u_par``
is done by Laplace's method (exact when ``u_perp`` is isotropic), which moves the threshold
from ``f_bar tan(alpha_max)`` to ``f_bar tan(alpha_max) / sqrt(1 + tan^2 sigma_par^2 / lam_1)``
(``f_bar sin(alpha_max)`` when isotropic) times ``(1 + tan^2 sigma_par^2 / lam_1)^(-1/2)``.
The 2-D tail of ``u_perp`` (a generalised chi-square) is integrated exactly in one dimension.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import scipy.integrate
import scipy.special

from ..errors import InputError
from .estimation import kalman_gain, measured_states, process_covariance
from .hover import HoverSolution, solve_hover
from .linearize import discretize
from .lqr import design_lqr, design_model
from ..model.noise import MEASURED_STATES, NoiseModel  # noqa: F401 (re-exported: spinlin.analysis.saturation.NoiseModel)
from ..model.multicopter import Multicopter
from ..model.vehicle import Vehicle

__all__ = ["NoiseModel", "MEASURED_STATES", "SaturationResult", "extended_system", "saturation_analysis", "log_gaussian_tails",
           "log_quadform_tail_2d", "swashplate_corrections", "noise_bounds", "check_noise", "NOISE_RANGE"]

LOG10E = np.log10(np.e)

#: Dynamic range of every noise sigma below its physical bound (:func:`noise_bounds`) [-].
NOISE_RANGE = 1e-6


def noise_bounds(vehicle: Vehicle, hover: HoverSolution) -> dict[str, tuple[float, float, str]]:
    """Admissible range ``(lo, hi, rule)`` of each :class:`NoiseModel` sigma at ``hover`` (SI units).

    The covariance analysis (47)-(54) is linear about the hover, so each noise must be small against
    the physical scale of the quantity it perturbs (upper bound ``hi``).  It must also be positive:
    with zero measurement noise ``R_N`` of the filter (49) is singular, with zero actuator noise the
    marginal modes (positions) get no process noise and no stabilising steady-state filter exists.
    The lower bound (``NOISE_RANGE = 1e-6`` of the scale, 1 um for the position: far below any real
    sensor or motor) keeps the filter's Riccati equation solvable in double precision against the
    other sigmas (``control.dlqe`` was observed to fail from ~1e-9 of the scale down).

    ===================  ==================  ================  =========================================
    sigma                lower bound         upper bound       scale
    ===================  ==================  ================  =========================================
    ``sigma_position``   1e-6 m              1e3 m             noisier is no position measurement
    ``sigma_attitude``   1e-6 rad            1 rad (57.3 deg)  roll/pitch deviations are linearised
    ``sigma_rates``      1e-6 ``omega_bar``  ``omega_bar``     the spin rate ``|omega_bar|`` [rad/s] (1 rad/s
                                                              for a hover without spin)
    ``sigma_motor``      1e-6 ``f_bar``      ``f_bar``         the hover thrust [N]
    ``sigma_actuator``   1e-6 ``f_bar``      ``f_bar``         the hover thrust [N] (50)
    ===================  ==================  ================  =========================================

    Parameters
    ----------
    vehicle : Vehicle
    hover : HoverSolution
        Gives ``omega_bar`` [rad/s] and ``f_bar`` [N].

    Returns
    -------
    dict
        ``{field: (lo, hi, rule)}``; ``rule`` is the sentence of the error message.
    """
    del vehicle  # the scales are the hover's; kept in the signature for vehicle-specific bounds
    wbar, f = abs(float(hover.omega_bar)), float(hover.thrust)
    wbar = wbar if wbar > 0 else 1.0  # a multicopter's conventional hover does not spin: 1 rad/s
    table = {  # field: (lo, hi, unit, what hi is)
        "sigma_position": (1e-6, 1e3, "m", "1 km (noisier is no position measurement)"),
        "sigma_attitude": (NOISE_RANGE, 1.0, "rad", "1 rad = 57.3 deg (the roll/pitch deviations are linearised)"),
        "sigma_rates": (NOISE_RANGE * wbar, wbar, "rad/s", f"the spin rate omega_bar = {wbar:.4g} rad/s"),
        "sigma_motor": (NOISE_RANGE * f, f, "N", f"the hover thrust f_bar = {f:.4g} N"),
        "sigma_actuator": (NOISE_RANGE * f, f, "N", f"the hover thrust f_bar = {f:.4g} N"),
    }
    return {k: (lo, hi, (f"must lie in [{lo:.4g}, {hi:.4g}] {unit}: at most {what}, as the covariance analysis "
                         f"(47)-(54) is linear; at least {lo:.4g} {unit}, or the Kalman filter (49) is numerically "
                         "singular"))
            for k, (lo, hi, unit, what) in table.items()}


def check_noise(noise: NoiseModel, vehicle: Vehicle, hover: HoverSolution) -> NoiseModel:
    """Refuse noise sigmas outside :func:`noise_bounds` (InputError naming the sigma).

    Parameters
    ----------
    noise : NoiseModel
    vehicle : Vehicle
    hover : HoverSolution

    Returns
    -------
    NoiseModel
        ``noise`` itself.
    """
    if not isinstance(noise, NoiseModel):
        raise InputError("noise", noise, "must be a NoiseModel")
    for k, (lo, hi, rule) in noise_bounds(vehicle, hover).items():
        if k == "sigma_motor" and not (vehicle.kind in ("fixed-axis", "multicopter") and vehicle.tau_mot > 0):
            continue  # no motor-force state is measured
        value = getattr(noise, k)
        if not (isinstance(value, numbers.Real) and math.isfinite(value) and lo <= value <= hi):
            raise InputError(k, value, rule)
    return noise


def _numerics(step: str, noise: NoiseModel, dt: float):
    """InputError for a failed or non-finite numerical step (the sigmas and dt are the inputs it depends on)."""
    return InputError("noise", noise.as_dict(), f"with dt = {dt:g} s the {step} has no finite numerical solution "
                      "(the noise sigmas are too far apart for double precision)")


def extended_system(A: np.ndarray, B: np.ndarray, K: np.ndarray, K_f: np.ndarray, C: np.ndarray):
    """Matrices of (53): ``x_ext[k+1] = A_e x_ext[k] + B_e w_ext[k]``, ``u_true = C_e x_ext + D_e w_ext``.

    Noise order ``w_ext = (w_meas (p), w_act (m))``.

    Returns
    -------
    A_e (2n, 2n), B_e (2n, p + m), C_e (m, 2n), D_e (m, p + m)
    """
    n, m = B.shape
    p = C.shape[0]
    I = np.eye(n)
    A_e = np.block([[A, -B @ K], [K_f @ C @ A, (I - K_f @ C) @ A - B @ K]])
    B_e = np.block([[np.zeros((n, p)), B], [K_f, K_f @ C @ B]])
    C_e = np.hstack([np.zeros((m, n)), -K])
    D_e = np.hstack([np.zeros((m, p)), np.eye(m)])
    return A_e, B_e, C_e, D_e


def log_gaussian_tails(mean: float, sigma: float, lo: float, hi: float) -> tuple[float, float, float]:
    """Natural logs of ``P(X < lo)``, ``P(X > hi)`` and their sum for ``X ~ N(mean, sigma^2)``.

    Uses ``log_ndtr`` so that tails far below 1e-300 stay finite.
    """
    if not sigma > 0:
        raise ValueError(f"log_gaussian_tails: sigma = {sigma!r} must be > 0")
    l_lo = float(scipy.special.log_ndtr((lo - mean) / sigma)) if np.isfinite(lo) else -np.inf
    l_hi = float(scipy.special.log_ndtr((mean - hi) / sigma)) if np.isfinite(hi) else -np.inf
    return l_lo, l_hi, float(np.logaddexp(l_lo, l_hi))


def log_quadform_tail_2d(lam1: float, lam2: float, t: float) -> float:
    """``log P(lam1 z1^2 + lam2 z2^2 > t)`` for independent standard normals (``lam1 >= lam2 >= 0``).

    The dominant factor ``exp(-t / (2 lam1))`` is taken out analytically and the rest
    integrated over ``z2`` with ``erfcx`` (no underflow).
    """
    lam1, lam2 = max(lam1, lam2), min(lam1, lam2)
    if not lam1 > 0:
        raise ValueError("log_quadform_tail_2d: need a positive variance")
    if t <= 0:
        return 0.0
    if lam2 <= 1e-300:
        return float(np.log(scipy.special.erfc(np.sqrt(t / (2 * lam1)))) if t / (2 * lam1) < 700
                     else np.log(scipy.special.erfcx(np.sqrt(t / (2 * lam1)))) - t / (2 * lam1))
    zmax = np.sqrt(t / lam2)

    def g(z2):  # integrand times exp(t/(2 lam1)), for |z2| < zmax
        y = (t - lam2 * z2 * z2) / (2 * lam1)
        return np.exp(-0.5 * z2 * z2 * (1 - lam2 / lam1)) * scipy.special.erfcx(np.sqrt(max(y, 0.0))) / np.sqrt(2 * np.pi)

    # the integrand is a Gaussian of width 1/sqrt(1 - lam2/lam1) in z2 (times a slowly varying
    # erfcx): integrate over at most 40 widths so that quad cannot miss the peak at 0
    width = 1.0 / np.sqrt(max(1.0 - lam2 / lam1, 1e-300))
    zlim = min(zmax, 40.0 * width)
    inner, _ = scipy.integrate.quad(g, -zlim, zlim, points=[0.0], epsabs=0.0, epsrel=1e-11, limit=200)
    log_inner = np.log(inner) - t / (2 * lam1)
    # |z2| > zmax: P = erfc(zmax / sqrt 2)
    x = zmax / np.sqrt(2)
    log_outer = np.log(scipy.special.erfcx(x)) - x * x
    return float(np.logaddexp(log_inner, log_outer))


def swashplate_corrections(f_bar, var_par, lam1, lam2, lo_f, hi_f, alpha_max):
    """Curvature corrections of the swashplate limits (see the module docstring); elementwise.

    Parameters
    ----------
    f_bar : array_like
        Hover thrust [N].
    var_par : array_like
        Variance of the true input along the hover thrust [N^2].
    lam1, lam2 : array_like
        Eigenvalues (``lam1 >= lam2 >= 0``) of the across-thrust covariance [N^2].
    lo_f, hi_f : array_like
        Thrust-magnitude band [N].
    alpha_max : array_like
        [rad].

    Returns
    -------
    corr_low, corr_high : ndarray
        Natural-log factors added to the axial Gaussian tails below ``lo_f`` / above ``hi_f``
        (``-inf`` for the upper one when the expansion breaks down, i.e. no finite bound).
    t_alpha : ndarray
        Threshold ``t`` for the 2-D tail ``P(lam1 z1^2 + lam2 z2^2 > t)`` of the cone [N^2].
    corr_alpha : ndarray
        Natural-log factor added to that tail.
    """
    f_bar, var_par, lam1, lam2, lo_f, hi_f, alpha_max = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (f_bar, var_par, lam1, lam2, lo_f, hi_f, alpha_max)))
    with np.errstate(invalid="ignore", divide="ignore"):
        d_lo = f_bar - lo_f
        d_hi = hi_f - f_bar
        c_lo = d_lo / (lo_f * var_par)
        c_hi = d_hi / (hi_f * var_par)
        corr_low = -0.5 * (np.log1p(lam1 * c_lo) + np.log1p(lam2 * c_lo))
        a1, a2 = 1.0 - lam1 * c_hi, 1.0 - lam2 * c_hi
        corr_high = np.where((a1 > 0) & (a2 > 0), -0.5 * (np.log(np.abs(a1)) + np.log(np.abs(a2))), np.inf)
        T2 = np.tan(alpha_max) ** 2
        g = 1.0 + T2 * var_par / lam1
        t_alpha = T2 * f_bar**2 / g
        corr_alpha = -0.5 * np.log(g)
    return corr_low, corr_high, t_alpha, corr_alpha


@dataclass(frozen=True, eq=False)
class SaturationResult:
    """Covariance analysis of one design (Zhang2019 (54)).

    Attributes
    ----------
    P_ext : ndarray (2n, 2n)
        Steady-state covariance of ``(x, x_hat)``, (54a).
    P_u : ndarray (m, m)
        Covariance of the true input, (54b) [N^2].
    sigma_u : ndarray (m,)
        Its standard deviations [N].
    log_p : float
        Natural log of the per-step probability of saturating any limit.
    log_p_parts : dict
        Per limit (``'f_min'``, ``'f_max'`` or ``'rotor_low'``, ``'rotor_high'``, ``'alpha_max'``).
    thrust : float
        Mean thrust ``f_bar`` [N].
    design_noise : NoiseModel or None
        Noise the Kalman gain was designed for when it differs from the true ``noise`` (None: the same).
    process_noise : ndarray (n, n) or None
        Extra process noise ``Q_w`` on every state of the filter design [state units^2 per step].
    """

    vehicle_name: str
    dt: float
    noise: NoiseModel
    K: np.ndarray
    K_f: np.ndarray
    P_ext: np.ndarray
    P_u: np.ndarray
    sigma_u: np.ndarray
    thrust: float
    log_p: float
    log_p_parts: dict
    limits: dict
    closed_loop_spectral_radius: float
    matrices: dict = field(repr=False, default_factory=dict)
    design_noise: NoiseModel | None = None
    process_noise: np.ndarray | None = field(repr=False, default=None)

    def input_covariance_parts(self) -> dict[str, np.ndarray]:
        """``P_u`` (54b) split by noise source: ``{'measurement': P_u_m, 'actuator': P_u_a}`` [N^2].

        Two Lyapunov solves (54a) of the same closed loop, each with one noise source (``W`` with
        the other block zeroed).  The sources are independent, so the parts add:
        ``P_u_m + P_u_a = P_u`` (to rounding).

        Returns
        -------
        dict
            ``(m, m)`` covariances of the true input [N^2].
        """
        import control  # deferred: python-control imports matplotlib at import time

        A_e, B_e, C_e, D_e, W = (self.matrices[k] for k in ("A_e", "B_e", "C_e", "D_e", "W"))
        p = self.matrices["C_d"].shape[0]
        out = {}
        for name, sl in (("measurement", slice(0, p)), ("actuator", slice(p, W.shape[0]))):
            Wi = np.zeros_like(W)
            Wi[sl, sl] = W[sl, sl]
            Pi = np.asarray(control.dlyap(A_e, B_e @ Wi @ B_e.T))
            Pi = 0.5 * (Pi + Pi.T)
            out[name] = C_e @ Pi @ C_e.T + D_e @ Wi @ D_e.T
        return out

    @property
    def sigma_u_parts(self) -> dict[str, np.ndarray]:
        """Standard deviations of the true input due to each noise source alone [N]
        (:meth:`input_covariance_parts`); they add in variance to ``sigma_u``."""
        return {k: np.sqrt(np.diag(v)) for k, v in self.input_covariance_parts().items()}

    @property
    def log10_p(self) -> float:
        """``log10`` of the per-step saturation probability."""
        return self.log_p * LOG10E

    @property
    def probability(self) -> float:
        """Per-step probability (may underflow to 0 below ~1e-308; use ``log_p``)."""
        return float(np.exp(self.log_p))

    def as_dict(self) -> dict:
        return {"vehicle": self.vehicle_name, "dt": self.dt, "noise": self.noise.as_dict(),
                "sigma_u": self.sigma_u.tolist(), "P_u": self.P_u.tolist(), "thrust": self.thrust,
                "log_p": self.log_p, "log10_p": self.log10_p,
                "log10_p_parts": {k: v * LOG10E for k, v in self.log_p_parts.items()},
                "limits": self.limits, "closed_loop_spectral_radius": self.closed_loop_spectral_radius,
                **({} if self.design_noise is None else {"design_noise": self.design_noise.as_dict()}),
                **({} if self.process_noise is None else {"process_noise": self.process_noise.tolist()})}


def _limit_tails(vehicle: Vehicle, hover: HoverSolution, P_u: np.ndarray, sigma_u: np.ndarray):
    """``(l_tot, parts, limits)``: log tail probabilities of the actuator limits for the input covariance ``P_u``."""
    f_bar = hover.thrust
    if isinstance(vehicle, Multicopter):
        return _multicopter_tails(vehicle, hover, sigma_u)
    if vehicle.kind == "fixed-axis":
        l_lo, l_hi, l_tot = log_gaussian_tails(f_bar, sigma_u[0], vehicle.f_min, vehicle.f_max)
        parts = {"f_min": l_lo, "f_max": l_hi}
        limits = {"f_min": vehicle.f_min, "f_max": vehicle.f_max if np.isfinite(vehicle.f_max) else None}
    else:
        n_hat = hover.n_P_C / np.linalg.norm(hover.n_P_C)
        var_par = float(n_hat @ P_u @ n_hat)
        omega_h = vehicle.hover_rotor_speed
        lo_f = vehicle.k_f * (vehicle.rotor_speed_band[0] * omega_h) ** 2
        hi_f = vehicle.k_f * (vehicle.rotor_speed_band[1] * omega_h) ** 2
        l_lo, l_hi, _ = log_gaussian_tails(f_bar, np.sqrt(var_par), lo_f, hi_f)
        Pp = (np.eye(3) - np.outer(n_hat, n_hat)) @ P_u @ (np.eye(3) - np.outer(n_hat, n_hat))
        lam = np.sort(np.linalg.eigvalsh(Pp))[::-1][:2]
        lam2 = max(lam[1], 0.0)
        c_lo, c_hi, t_alpha, c_alpha = swashplate_corrections(f_bar, var_par, lam[0], lam2, lo_f, hi_f,
                                                              vehicle.alpha_max)
        l_lo, l_hi = l_lo + float(c_lo), min(l_hi + float(c_hi), 0.0)
        l_alpha = log_quadform_tail_2d(lam[0], lam2, float(t_alpha)) + float(c_alpha)
        parts = {"rotor_low": l_lo, "rotor_high": l_hi, "alpha_max": l_alpha}
        l_tot = float(np.logaddexp.reduce([l_lo, l_hi, l_alpha]))
        limits = {"thrust_low": lo_f, "thrust_high": hi_f, "alpha_max": vehicle.alpha_max}
    return l_tot, parts, limits


def _multicopter_tails(mc: Multicopter, hover, sigma_u: np.ndarray):
    """Per-propeller Gaussian tails of ``[f_min,k, f_max,k]`` and their union bound (log, natural).

    ``P(any thrust saturates) <= sum_k P_k`` (Boole): exact for one working propeller (the two tails of one input
    are disjoint); for several it exceeds the exact value by at most the overlaps and is at least ``max_k P_k``
    (``log_p_parts["max"]``, the lower bound).  The joint box probability of the correlated inputs is not computed:
    probabilities of 1e-12 and below would need a multivariate normal CDF far more accurate than scipy's
    (``scipy.stats.multivariate_normal.cdf``, Genz's method, absolute error about 1e-5 by default).
    """
    a = mc.working_arrays()
    nums = [k + 1 for k in mc.working]
    parts, logs = {}, []
    for j, k in enumerate(nums):
        lo, hi, _ = log_gaussian_tails(float(hover.thrusts[j]), float(sigma_u[j]), float(a["f_min"][j]),
                                       float(a["f_max"][j]))
        parts[f"f_min{k}"], parts[f"f_max{k}"] = lo, hi
        logs += [lo, hi]
    l_tot = float(np.logaddexp.reduce(logs))
    parts["max"] = float(np.max(logs))
    limits = {"f_min": a["f_min"].tolist(), "f_max": a["f_max"].tolist(), "propellers": nums,
              "thrusts": np.asarray(hover.thrusts, dtype=float).tolist(), "bound": "union (Boole) upper bound"}
    return l_tot, parts, limits


def checked_design_model(vehicle: Vehicle, noise: NoiseModel, dt, hover: HoverSolution | None):
    """Check the arguments shared by the discrete LQR + Kalman analyses; the hover and the ZOH design model.

    Parameters
    ----------
    vehicle : Vehicle or Multicopter
    noise : NoiseModel
        Checked against :func:`noise_bounds` of the hover.
    dt : float
        Sample time [s] (range checked by :func:`~spinlin.analysis.linearize.discretize`).
    hover : HoverSolution or None
        Solved here when None (an infeasible hover is refused).  For a multicopter a MulticopterHover (default
        the min-power hover), returned as its :class:`~spinlin.analysis.multicopter_lframe.MulticopterLFrameHover`.

    Returns
    -------
    hover : HoverSolution
    model_d : LinearModel
        ``discretize(design_model(vehicle, hover), dt)``.

    Raises
    ------
    InputError
        Naming ``vehicle``, ``noise``, ``dt``, ``hover`` or a sigma.
    """
    if not isinstance(vehicle, (Vehicle, Multicopter)):
        raise InputError("vehicle", vehicle, "must be a spinlin.model.vehicle.Vehicle or a Multicopter")
    if not isinstance(noise, NoiseModel):
        raise InputError("noise", noise, "must be a NoiseModel")
    if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, numbers.Real):
        raise InputError("dt", dt, "sample time must be a finite number > 0 s")
    if isinstance(vehicle, Multicopter):
        from .multicopter_lframe import lframe_hover  # deferred: it imports this package's linearize
        hover = lframe_hover(vehicle, hover)
        if not hover.source.feasible:
            raise InputError("hover", vehicle.name, f"thrusts {np.round(hover.thrusts, 4).tolist()} N outside "
                             "[f_min, f_max]: the saturation analysis needs a feasible hover")
    elif hover is not None and not isinstance(hover, HoverSolution):
        raise InputError("hover", hover, "must be None or a HoverSolution")
    hover = solve_hover(vehicle) if hover is None else hover
    model_d = discretize(design_model(vehicle, hover), dt)
    check_noise(noise, vehicle, hover)
    return hover, model_d


def saturation_analysis(
    vehicle: Vehicle | Multicopter,
    noise: NoiseModel = NoiseModel(),
    dt: float = 1e-3,
    *,
    hover: HoverSolution | None = None,
    Q: np.ndarray | None = None,
    R: np.ndarray | None = None,
    design_noise: NoiseModel | None = None,
    process_noise=None,
) -> SaturationResult:
    """Per-step saturation probability of the discrete LQR + Kalman loop (Zhang2019 Sec. 5.2.1).

    Parameters
    ----------
    vehicle : Vehicle or Multicopter
        A multicopter (issue #13) is analysed on its reduced L-frame model with one thrust state per working
        propeller; ``log_p`` is then the union bound over the propellers' limits (``_multicopter_tails``).
    noise : NoiseModel
        Measurement and actuator noise (SPEC §5 defaults); each sigma within :func:`noise_bounds`.
    dt : float
        Sample time [s] (1 kHz in Zhang2019); at most ``pi / max|lambda(A)|`` of the design model
        (:func:`~spinlin.analysis.linearize.discretize`).
    hover : HoverSolution, optional
    Q, R : ndarray, optional
        LQR weights (default Zhang2019 Sec. 4).
    design_noise : NoiseModel, optional
        Noise the Kalman gain (49) is designed for, when it differs from the true ``noise``
        (a mistuned or deliberately robustified filter); the covariance (54a) always uses the
        true ``noise``.  Default None: the filter is designed for ``noise`` (Zhang2019).
    process_noise : float, array_like (n,) or (n, n), optional
        Extra process noise ``Q_w`` on every state in the filter *design* only (see
        :func:`~spinlin.analysis.estimation.process_covariance`: per-step sigmas in state units, or the
        covariance); the true plant still has only the actuator noise.  Default None: none.

    Returns
    -------
    SaturationResult

    Raises
    ------
    NoHoverSolution, NotStabilizableError
        From the pipeline (an infeasible hover, ``f_bar`` outside ``[f_min, f_max]``, is refused when
        the hover is solved here; a given ``hover`` is used as it is).
    InputError
        Naming ``vehicle`` / ``noise`` / ``design_noise`` / ``hover`` of the wrong type, ``process_noise``, ``dt`` (see
        :func:`~spinlin.analysis.linearize.discretize`), a sigma outside :func:`noise_bounds`, ``Q`` / ``R``
        (see :func:`~spinlin.analysis.lqr.check_weights`), or ``noise`` when the Kalman filter or the
        Lyapunov equation has no finite numerical solution.
    """
    import control  # deferred: python-control imports matplotlib at import time

    hover, model_d = checked_design_model(vehicle, noise, dt, hover)
    if design_noise is not None:
        if not isinstance(design_noise, NoiseModel):
            raise InputError("design_noise", design_noise, "must be None or a NoiseModel")
        try:
            check_noise(design_noise, vehicle, hover)
        except InputError as exc:  # name the filter's noise, not the true one
            raise InputError(f"design_noise.{exc.field}", exc.value, exc.rule) from None
    Q_w = process_covariance(process_noise, model_d)
    fnoise = noise if design_noise is None else design_noise
    design = design_lqr(model_d, Q, R)
    meas = measured_states(model_d)
    sig = np.array([noise.sigma_of(s) for s in meas])
    sig_f = np.array([fnoise.sigma_of(s) for s in meas])
    try:
        K_f, C, _ = kalman_gain(model_d, sig_f, fnoise.sigma_actuator, meas, process_cov=Q_w)
    except (ValueError, ArithmeticError, control.ControlArgument) as exc:
        raise _numerics("steady-state Kalman filter (49)", fnoise, dt) from exc
    if not np.all(np.isfinite(K_f)):
        raise _numerics("steady-state Kalman filter (49)", fnoise, dt)
    A_e, B_e, C_e, D_e = extended_system(model_d.A, model_d.B, design.K, K_f, C)
    m = model_d.B.shape[1]
    W = np.diag(np.concatenate([sig**2, np.full(m, noise.sigma_actuator**2)]))
    rho = float(np.max(np.abs(np.linalg.eigvals(A_e))))
    try:
        P_ext = np.asarray(control.dlyap(A_e, B_e @ W @ B_e.T))  # (54a): A P A^T - P + B W B^T = 0
    except (ValueError, ArithmeticError, control.ControlArgument) as exc:
        raise _numerics("Lyapunov equation (54a)", noise, dt) from exc
    P_ext = 0.5 * (P_ext + P_ext.T)
    P_u = C_e @ P_ext @ C_e.T + D_e @ W @ D_e.T  # (54b)
    if not (np.all(np.isfinite(P_ext)) and np.all(np.isfinite(P_u)) and np.all(np.diag(P_u) > 0)):
        raise _numerics("Lyapunov equation (54a)", noise, dt)
    sigma_u = np.sqrt(np.diag(P_u))
    f_bar = hover.thrust
    l_tot, parts, limits = _limit_tails(vehicle, hover, P_u, sigma_u)
    if np.isnan(l_tot) or any(np.isnan(v) for v in parts.values()):
        raise _numerics("saturation probability (Gaussian tails)", noise, dt)
    return SaturationResult(
        vehicle_name=vehicle.name, dt=dt, noise=noise, K=design.K, K_f=K_f, P_ext=P_ext, P_u=P_u,
        sigma_u=sigma_u, thrust=f_bar, log_p=l_tot, log_p_parts=parts, limits=limits,
        closed_loop_spectral_radius=rho,
        matrices={"A_d": model_d.A, "B_d": model_d.B, "C_d": C, "A_e": A_e, "B_e": B_e, "C_e": C_e, "D_e": D_e, "W": W},
        design_noise=design_noise, process_noise=Q_w,
    )
