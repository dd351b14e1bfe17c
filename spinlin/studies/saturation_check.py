"""Does the loop matter?  A validation of the saturation probability of Zhang2019 (46)-(54) that can fail.

Zhang2019 Sec. 5.2.1 predicts the per-step probability that the true thrust
``u_true = f_bar - K_d x_hat + w_act`` (50) leaves ``[f_min, f_max]`` from the steady-state input
covariance (54b) of the discrete LQR + steady-state Kalman loop.  This module asks whether that
prediction is more than the *margin-only* (trivial) predictor, which ignores the loop:
``sigma_u = sigma_act``, i.e. the thrust margins ``f_max - f_bar`` and ``f_bar - f_min`` against
``N(0, sigma_act^2)`` (:func:`margin_only_log10_p`).  Both use the per-step definition of
:mod:`spinlin.analysis.saturation` (fixed-axis vehicle: the true thrust outside ``[f_min, f_max]``).

1. The method (no simulation).  :func:`predict` splits ``sigma_u^2`` into the parts due to the
   measurement noise and to the actuator noise (:meth:`SaturationResult.input_covariance_parts`; the
   sources are independent, so the variances add).  :func:`sensor_scale_table` scales the sensor
   sigmas with the actuator sigma fixed; :func:`sigma_u_map` does the split over the design grid of
   Fig. 6 (batched: :func:`spinlin.analysis.batch.saturation.saturation_batch` and
   :func:`input_covariance_split`), and :func:`map_agreement` compares ``log10 P`` of (54) with the
   margin-only formula cell by cell.
2. A validation where the loop matters.  A Kalman filter designed with extra process noise
   ``Q_w = q^2 I`` per step on every state (:class:`ProcessNoiseLQRKalman`; the filter trusts the
   measurements, so measurement noise reaches the thrust) is flown, fixed, in true noise
   ``s x base`` (:meth:`NoiseModel.scaled`); the scales ``s`` are solved (:func:`solve_scale`,
   ``scipy.optimize.brentq`` on ``log s``) so that (54) predicts given per-step probabilities.
   :func:`simulate_case` flies the nonlinear closed loop (:func:`spinlin.sim.simulation.simulate`,
   RK4 plant with motor lag, thrust clipped to ``[f_min, f_max]``) and counts the saturated control
   steps; :func:`judge` compares both predictors with the observed frequency.

Counting.  :class:`spinlin.model.noise.ActuatorModel` adds ``w_act`` to the command and clips:
``sat = clip(f) != f`` with ``f = f_com + w_act``, the event of (54).  The applied thrust is clipped
exactly to a limit, so a step is saturated iff its applied thrust sits on ``f_min`` or ``f_max``
(:func:`saturated_steps`; an unclipped thrust lands exactly on a limit with probability 0); the total
over all steps is checked against the simulator's own ``saturation_count``.  The first ``burn``
seconds are discarded (the loop starts at the exact hover with ``x_hat = 0``;
:func:`transient_sigma_ratio` gives the linear model's ``sigma_u`` after the burn-in relative to (54)).

Intervals.  Wilson score interval of ``k`` saturated steps out of ``n`` (:func:`wilson_interval`;
it treats the steps as independent, they are not: the loop correlates them) and the Student-t
interval of the frequencies of ``n_batches`` independent groups of vehicles (batch means; each
group's frequency averages over its correlated steps).  The verdict interval is the envelope of the
two (:func:`judge`).  A predictor is *consistent* when it lies in the verdict interval widened by the
factor :data:`TOLERANCE` (1.25, the acceptance factor of the slow closed-loop test of
``tests/test_saturation.py``: a linear-Gaussian tail probability is not expected to be better).

Units: thrust [N], sigmas in the units of each state, times [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.special

from ..analysis.batch.kalman import dlyap_batch, extended_system_batch
from ..analysis.estimation import kalman_gain, measured_states, process_covariance
from ..analysis.hover import HoverSolution, solve_hover
from ..analysis.lqr import lqr_for_vehicle
from ..analysis.saturation import LOG10E, SaturationResult, saturation_analysis
from ..errors import InputError
from ..model.design import design_vehicle
from ..model.noise import NoiseModel
from ..model.vehicle import Vehicle
from ..sim.controllers import DiscreteLQRKalman
from .design_defaults import DEFAULT_PROCESS_NOISE as _FIG7_PROCESS_NOISE
from .saturation_observed import Observed, observed_frequency, saturated_steps, simulate_case, wilson_interval

__all__ = ["DT", "DEFAULT_PROCESS_NOISE", "FIG7_PROCESS_NOISE", "SENSOR_SCALES", "TABLE_SIGMA_ACT", "TARGET_LOG10_P", "TOLERANCE",
           "MAP_TOL_DECADES", "margin_only_log10_p", "sensor_noise", "Prediction", "predict", "sensor_scale_table",
           "input_covariance_split", "SigmaUMap", "sigma_u_map", "MapAgreement", "map_agreement",
           "ProcessNoiseLQRKalman", "validation_controller", "solve_scale", "transient_sigma_ratio",
           "wilson_interval", "saturated_steps", "observed_frequency", "Observed", "simulate_case",
           "equivalent_sigma", "Verdict", "judge", "ValidationLevel", "run_level", "validation_levels"]

DT = 1e-3  #: control period [s] (Zhang2019: 1 kHz)
#: q of ``Q_w = q^2 I`` per step, state units: a filter of the kind of loop (c) of the Fig. 7 study.  Its
#: calibration (``design_defaults``) loses 0 of 50 vehicles for every q >= 1e-4 and picks the smallest,
#: 1e-4 (:data:`FIG7_PROCESS_NOISE`); with q = 1e-4 the measurement noise is only 30 % of sigma_u^2 here, so
#: the validation, which needs sensor noise to dominate (issue #11 §4), takes q = 1e-3 (81 %).
DEFAULT_PROCESS_NOISE = 1e-3
#: The Fig. 7 study's calibrated q (for the report's comparison).
FIG7_PROCESS_NOISE = _FIG7_PROCESS_NOISE
SENSOR_SCALES = (1.0, 10.0, 20.0, 40.0)  #: sensor-sigma factors of the sigma_u table
TABLE_SIGMA_ACT = 0.01  #: actuator sigma of the sigma_u table [N]
TARGET_LOG10_P = (-4.0, -3.25, -2.5, -1.75, -1.0)  #: predicted log10 P of the validation levels
TOLERANCE = 1.25  #: factor within which a predicted probability is called consistent
MAP_TOL_DECADES = 0.2  #: map agreement threshold [decades of P]


# --------------------------------------------------------------------------- predictors
def margin_only_log10_p(f_bar, sigma, f_min, f_max) -> np.ndarray:
    """``log10 P(X < f_min or X > f_max)``, ``X ~ N(f_bar, sigma^2)``: the per-step tail of (54) for a given sigma.

    With ``sigma = sigma_act`` it is the margin-only predictor (the loop ignored).  Tails by
    ``scipy.special.log_ndtr`` (no underflow); elementwise.

    Parameters
    ----------
    f_bar : array_like
        Mean thrust [N].
    sigma : array_like
        Standard deviation of the true thrust [N] (> 0).
    f_min, f_max : array_like
        Thrust limits [N] (``-inf`` / ``inf``: no limit).

    Returns
    -------
    ndarray
        ``log10`` of the probability [-].
    """
    f_bar, sigma, f_min, f_max = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (f_bar, sigma, f_min, f_max)))
    if np.any(~(sigma > 0)):
        raise InputError("sigma", sigma.tolist() if sigma.size < 8 else "array", "must be > 0 N")
    with np.errstate(invalid="ignore", divide="ignore"):
        lo = np.where(np.isfinite(f_min), scipy.special.log_ndtr((f_min - f_bar) / sigma), -np.inf)
        hi = np.where(np.isfinite(f_max), scipy.special.log_ndtr((f_bar - f_max) / sigma), -np.inf)
    return np.logaddexp(lo, hi) * LOG10E


def sensor_noise(base: NoiseModel, scale: float, sigma_act: float) -> NoiseModel:
    """``base`` with every sensor sigma times ``scale`` [-] and the actuator sigma set to ``sigma_act`` [N]."""
    return NoiseModel(sigma_position=base.sigma_position * scale, sigma_attitude=base.sigma_attitude * scale,
                      sigma_rates=base.sigma_rates * scale, sigma_motor=base.sigma_motor * scale,
                      sigma_actuator=sigma_act)


@dataclass(frozen=True)
class Prediction:
    """Per-step saturation prediction of one loop and noise (fixed-axis vehicle, one input).

    Attributes
    ----------
    sigma_u, sigma_u_meas, sigma_u_act : float
        Standard deviation of the true thrust (54b) and its parts due to the measurement and the
        actuator noise alone [N] (``sigma_u^2 = sigma_u_meas^2 + sigma_u_act^2``).
    log10_p : float
        (54): ``log10`` of the per-step probability.
    log10_p_margin : float
        Margin-only predictor (``sigma_u = sigma_act``).
    sigma_act, thrust, f_min, f_max : float
        [N].
    """

    sigma_u: float
    sigma_u_meas: float
    sigma_u_act: float
    log10_p: float
    log10_p_margin: float
    sigma_act: float
    thrust: float
    f_min: float
    f_max: float

    @property
    def measurement_fraction(self) -> float:
        """Share of ``sigma_u^2`` due to the measurement noise [-]."""
        return self.sigma_u_meas**2 / self.sigma_u**2

    def as_dict(self) -> dict:
        return {**{k: getattr(self, k) for k in self.__dataclass_fields__},
                "measurement_fraction": self.measurement_fraction}


def _prediction(vehicle: Vehicle, r: SaturationResult) -> Prediction:
    parts = r.sigma_u_parts
    s_act = r.noise.sigma_actuator
    return Prediction(sigma_u=float(r.sigma_u[0]), sigma_u_meas=float(parts["measurement"][0]),
                      sigma_u_act=float(parts["actuator"][0]), log10_p=float(r.log10_p),
                      log10_p_margin=float(margin_only_log10_p(r.thrust, s_act, vehicle.f_min, vehicle.f_max)),
                      sigma_act=s_act, thrust=float(r.thrust), f_min=float(vehicle.f_min), f_max=float(vehicle.f_max))


def _fixed_axis(vehicle: Vehicle) -> None:
    if not isinstance(vehicle, Vehicle) or vehicle.kind != "fixed-axis":
        raise InputError("vehicle", getattr(vehicle, "name", vehicle), "must be a fixed-axis Vehicle (one thrust input)")


def predict(vehicle: Vehicle, hover: HoverSolution, noise: NoiseModel, *, design_noise: NoiseModel | None = None,
            process_noise=None, dt: float = DT) -> Prediction:
    """(54) and the margin-only predictor for one loop (:func:`spinlin.analysis.saturation.saturation_analysis`).

    Parameters
    ----------
    vehicle : Vehicle
        Fixed-axis.
    hover : HoverSolution
    noise : NoiseModel
        True noise.
    design_noise : NoiseModel, optional
        Noise the Kalman filter is designed for (default: ``noise``, Zhang2019).
    process_noise : float or array, optional
        ``Q_w`` of the filter design (per-step sigma in state units; default None: none).
    dt : float
        [s].
    """
    _fixed_axis(vehicle)
    r = saturation_analysis(vehicle, noise, dt, hover=hover, design_noise=design_noise, process_noise=process_noise)
    return _prediction(vehicle, r)


def sensor_scale_table(vehicle: Vehicle, hover: HoverSolution, scales=SENSOR_SCALES, sigma_act: float = TABLE_SIGMA_ACT,
                       *, base: NoiseModel = NoiseModel(), process_noise=None, dt: float = DT) -> list[Prediction]:
    """:func:`predict` with the sensor sigmas of ``base`` times each of ``scales`` and actuator sigma ``sigma_act`` [N].

    The filter is designed for the true noise of each row (Zhang2019), with ``Q_w`` when
    ``process_noise`` is given.
    """
    return [predict(vehicle, hover, sensor_noise(base, float(s), sigma_act), process_noise=process_noise, dt=dt)
            for s in scales]


# --------------------------------------------------------------------------- the design grid
def input_covariance_split(A_d, B_d, K, K_f, C, meas_sigma, act_sigma):
    """(54a)-(54b) for each noise source alone, batched: ``(P_u_meas, P_u_act, ok)``.

    The extended loop (53) (:func:`spinlin.analysis.batch.kalman.extended_system_batch`) with
    ``W = diag(meas_sigma^2, 0)`` and ``W = diag(0, act_sigma^2)``; each Lyapunov equation
    ``A_e P A_e^T - P + B_e W B_e^T = 0`` solved by :func:`~spinlin.analysis.batch.kalman.dlyap_batch`,
    ``P_u = C_e P C_e^T + D_e W D_e^T``.  The sources are independent: the parts add to (54b).

    Parameters
    ----------
    A_d (N, n, n), B_d (N, n, m), K (N, m, n), K_f (N, n, p), C (p, n)
        ZOH model (46), LQR gain, Kalman gain (49), measurement matrix (48).
    meas_sigma : array_like (p,)
        Measurement sigmas (units of the measured states).
    act_sigma : float
        [N].

    Returns
    -------
    P_u_meas, P_u_act : ndarray (N, m, m)
        [N^2]; NaN where a Lyapunov solve failed.
    ok : ndarray (N,) of bool
    """
    A_e, B_e, C_e, D_e = extended_system_batch(np.asarray(A_d, float), np.asarray(B_d, float), np.asarray(K, float),
                                               np.asarray(K_f, float), np.asarray(C, float))
    sig = np.asarray(meas_sigma, dtype=float)
    m = np.shape(B_d)[2]
    out, ok = [], np.ones(A_e.shape[0], dtype=bool)
    for w in (np.concatenate([sig**2, np.zeros(m)]), np.concatenate([np.zeros(sig.size), np.full(m, act_sigma**2)])):
        P, ok_i, _ = dlyap_batch(A_e, (B_e * w) @ np.swapaxes(B_e, 1, 2))
        out.append(C_e @ P @ np.swapaxes(C_e, 1, 2) + (D_e * w) @ D_e.T)
        ok &= ok_i
    return out[0], out[1], ok


@dataclass(frozen=True, eq=False)
class SigmaUMap:
    """``sigma_u`` of (54b) and its parts over the design grid (arrays ``[iy, ix]``, NaN without a hover).

    Attributes
    ----------
    xs, ys : ndarray
        Electronics position axes [m].
    thrust : ndarray
        Hover thrust ``f_bar`` [N].
    sigma_u, sigma_u_meas, sigma_u_act : ndarray
        [N].
    log10_p, log10_p_margin : ndarray
        (54) and the margin-only predictor.
    gain_norm : ndarray
        Euclidean norm of the discrete LQR gain row ``K_d`` in SI state units (a scale-dependent
        diagnostic of how hard the loop acts on the measured state).
    ok : ndarray of bool
        The pipeline gave a value.
    method : ndarray of str
        'batch', 'direct' (per point after a batch failure), 'failed' or '' (no hover).
    f_min, f_max : float
        Thrust limits of the family [N] (the propulsion is shared).
    noise : NoiseModel
    dt : float
    """

    xs: np.ndarray
    ys: np.ndarray
    thrust: np.ndarray
    sigma_u: np.ndarray
    sigma_u_meas: np.ndarray
    sigma_u_act: np.ndarray
    log10_p: np.ndarray
    log10_p_margin: np.ndarray
    gain_norm: np.ndarray
    ok: np.ndarray
    method: np.ndarray
    f_min: float
    f_max: float
    noise: NoiseModel
    dt: float

    @property
    def measurement_fraction(self) -> np.ndarray:
        """Share of ``sigma_u^2`` due to the measurement noise [-]."""
        return self.sigma_u_meas**2 / self.sigma_u**2

    @property
    def difference(self) -> np.ndarray:
        """``log10 P`` of (54) minus the margin-only one [decades]."""
        return self.log10_p - self.log10_p_margin


def sigma_u_map(hgrid, noise: NoiseModel = NoiseModel(), dt: float = DT) -> SigmaUMap:
    """:class:`SigmaUMap` on the hovers of a :class:`spinlin.studies.design_hover.HoverGrid` (Fig. 6 grid).

    All points in one :func:`~spinlin.analysis.batch.saturation.saturation_batch` call (hover rates of
    the grid as the guess, so the same branch is analysed), split by :func:`input_covariance_split`;
    members the batch flags as failed are recomputed with ``saturation_analysis`` (as
    :func:`spinlin.studies.design_maps.saturation_chunk_point` does).
    """
    from ..analysis.batch.saturation import saturation_batch

    shape = hgrid.shape
    arrays = {k: np.full(shape, np.nan) for k in ("sigma_u", "sigma_u_meas", "sigma_u_act", "log10_p", "gain_norm")}
    ok = np.zeros(shape, dtype=bool)
    method = np.full(shape, "", dtype=object)
    idx = np.argwhere(hgrid.exists)
    vs = [design_vehicle(float(hgrid.xs[j]), float(hgrid.ys[i])) for i, j in idx]
    guess = np.array([hgrid.guess(i, j) for i, j in idx], dtype=float).reshape(-1, 3)
    f_lo, f_hi = np.full(shape, np.nan), np.full(shape, np.nan)
    for (i, j), v in zip(idx, vs):
        f_lo[i, j], f_hi[i, j] = v.f_min, v.f_max
    if vs:
        s = saturation_batch(vs, noise, dt, guess=guess)
        good = s.ok.copy()
        sig = np.array([noise.sigma_of(st) for st in s.meas_states])
        g = np.flatnonzero(good)
        Pm, Pa, split_ok = input_covariance_split(s.A_d[g], s.B_d[g], s.K[g], s.K_f[g], s.C, sig, noise.sigma_actuator)
        good[g[~split_ok]] = False
        rows = {"sigma_u": s.sigma_u[:, 0], "log10_p": s.log10_p, "gain_norm": np.linalg.norm(s.K, axis=(1, 2)),
                "sigma_u_meas": np.full(len(vs), np.nan), "sigma_u_act": np.full(len(vs), np.nan)}
        rows["sigma_u_meas"][g], rows["sigma_u_act"][g] = np.sqrt(Pm[:, 0, 0]), np.sqrt(Pa[:, 0, 0])
        for k, (i, j) in enumerate(idx):
            if good[k]:
                for name in arrays:
                    arrays[name][i, j] = rows[name][k]
                ok[i, j], method[i, j] = True, "batch"
                continue
            method[i, j] = "failed"
            try:
                h = solve_hover(vs[k], guess=guess[k], check_limits=False)
                r = saturation_analysis(vs[k], noise, dt, hover=h)
                p = _prediction(vs[k], r)
            except (ValueError, ArithmeticError):  # recorded as failed (NaN); InputError is a ValueError
                continue
            arrays["sigma_u"][i, j], arrays["sigma_u_meas"][i, j] = p.sigma_u, p.sigma_u_meas
            arrays["sigma_u_act"][i, j], arrays["log10_p"][i, j] = p.sigma_u_act, p.log10_p
            arrays["gain_norm"][i, j] = float(np.linalg.norm(r.K))
            ok[i, j], method[i, j] = True, "direct"
    ex = hgrid.exists
    thrust = np.where(ex, hgrid.thrust, np.nan)
    margin = np.full(shape, np.nan)
    margin[ex] = margin_only_log10_p(thrust[ex], noise.sigma_actuator, f_lo[ex], f_hi[ex])
    return SigmaUMap(xs=np.asarray(hgrid.xs), ys=np.asarray(hgrid.ys), thrust=thrust, log10_p_margin=margin, ok=ok,
                     method=method, f_min=float(np.nanmin(f_lo)) if vs else math.nan,
                     f_max=float(hgrid.f_max), noise=noise, dt=float(dt), **arrays)


@dataclass(frozen=True)
class MapAgreement:
    """Cell-by-cell comparison of ``log10 P`` of (54) with the margin-only predictor.

    Attributes
    ----------
    n_cells : int
        Cells with a value of both.
    n_within : int
        Cells with ``|difference| <= tol_decades``.
    tol_decades : float
    max_abs_difference : float
        [decades]; at ``argmax_xy`` [m], where (54) gives ``argmax_log10_p`` and the margin-only
        formula ``argmax_log10_p_margin``.
    max_relative_difference : float
        ``max |difference| / |log10 P_margin|`` over the cells with ``P_margin < 1/2`` [-].
    max_measurement_fraction : float
        Largest share of ``sigma_u^2`` due to the measurement noise [-].
    sigma_ratio_range : (float, float)
        Range of ``sigma_u / sigma_act`` [-].
    """

    n_cells: int
    n_within: int
    tol_decades: float
    max_abs_difference: float
    argmax_xy: tuple[float, float]
    argmax_log10_p: float
    argmax_log10_p_margin: float
    max_relative_difference: float
    max_measurement_fraction: float
    sigma_ratio_range: tuple[float, float]

    @property
    def fraction_within(self) -> float:
        return self.n_within / self.n_cells if self.n_cells else math.nan

    def as_dict(self) -> dict:
        return {**{k: getattr(self, k) for k in self.__dataclass_fields__}, "fraction_within": self.fraction_within}


def map_agreement(m: SigmaUMap, tol_decades: float = MAP_TOL_DECADES) -> MapAgreement:
    """:class:`MapAgreement` of a :class:`SigmaUMap` (threshold ``tol_decades`` [decades])."""
    good = m.ok & np.isfinite(m.log10_p) & np.isfinite(m.log10_p_margin)
    if not good.any():
        raise InputError("m", "SigmaUMap without values", "needs at least one cell with both predictions")
    d = np.abs(np.where(good, m.difference, np.nan))
    i, j = np.unravel_index(int(np.nanargmax(d)), d.shape)
    tail = good & (m.log10_p_margin < math.log10(0.5))
    rel = float(np.nanmax(d[tail] / np.abs(m.log10_p_margin[tail]))) if tail.any() else math.nan
    ratio = m.sigma_u[good] / m.noise.sigma_actuator
    return MapAgreement(n_cells=int(good.sum()), n_within=int(np.count_nonzero(d[good] <= tol_decades)),
                        tol_decades=float(tol_decades), max_abs_difference=float(d[i, j]),
                        argmax_xy=(float(m.xs[j]), float(m.ys[i])), argmax_log10_p=float(m.log10_p[i, j]),
                        argmax_log10_p_margin=float(m.log10_p_margin[i, j]), max_relative_difference=rel,
                        max_measurement_fraction=float(np.nanmax(m.measurement_fraction[good])),
                        sigma_ratio_range=(float(ratio.min()), float(ratio.max())))


# --------------------------------------------------------------------------- the loop with Q_w
class ProcessNoiseLQRKalman(DiscreteLQRKalman):
    """:class:`~spinlin.sim.controllers.DiscreteLQRKalman` whose filter (49) is designed with extra process noise.

    The steady-state gain is :func:`spinlin.analysis.estimation.kalman_gain` with
    ``process_cov = Q_w`` (process noise ``B_d sigma_act^2 B_d^T + Q_w``): the gain of
    ``saturation_analysis(..., process_noise=)``.  Everything else (deviation, predictor, (50)) is
    the parent's.

    Parameters
    ----------
    design : LQRDesign
        Discrete design.
    meas_sigma : dict
        Measurement sigmas of the filter design by state name.
    act_sigma : float
        Actuator sigma of the filter design [N].
    process_noise : float, array (n,) or (n, n)
        ``Q_w`` (see :func:`~spinlin.analysis.estimation.process_covariance`).
    s_ref : array_like (3,), optional
        [m].
    """

    def __init__(self, design, meas_sigma: dict, act_sigma: float, process_noise, s_ref=None):
        super().__init__(design, meas_sigma, act_sigma, s_ref)
        self.process_cov = process_covariance(process_noise, design.model)
        sig = np.array([self.meas_sigma[s] for s in self.meas_states], dtype=float)
        K_f, _, P = kalman_gain(design.model, sig, self.act_sigma, self.meas_states, process_cov=self.process_cov)
        self.K_fs, self.Ps = K_f[None], P[None]
        self.K_f, self.P = K_f, P


def validation_controller(vehicle: Vehicle, hover: HoverSolution, design_noise: NoiseModel, process_noise=None,
                          dt: float = DT) -> DiscreteLQRKalman:
    """Discrete LQR (Zhang2019 Sec. 4 weights, ZOH at ``dt``) + the filter of ``design_noise`` [+ ``Q_w``]."""
    design = lqr_for_vehicle(vehicle, dt=dt, hover=hover)
    meas = design_noise.meas_sigma(measured_states(design.model))
    if process_noise is None:
        return DiscreteLQRKalman(design, meas_sigma=meas, act_sigma=design_noise.sigma_actuator)
    return ProcessNoiseLQRKalman(design, meas, design_noise.sigma_actuator, process_noise)


def solve_scale(vehicle: Vehicle, hover: HoverSolution, base: NoiseModel, target_log10_p: float, *,
                design_noise: NoiseModel | None = None, process_noise=None, dt: float = DT,
                bracket: tuple[float, float] = (0.1, 100.0)) -> float:
    """Scale ``s`` of the true noise ``base.scaled(s)`` at which (54) predicts ``log10 P = target_log10_p``.

    ``scipy.optimize.brentq`` on ``log s`` (``xtol`` 1e-12): ``log10 P`` of (54) increases with the
    noise.  The filter is designed for ``design_noise`` (fixed; None: the true noise of each trial).

    Raises
    ------
    InputError
        Naming ``target_log10_p`` when the bracket [-] does not contain it.
    """
    def g(log_s: float) -> float:
        r = saturation_analysis(vehicle, base.scaled(math.exp(log_s)), dt, hover=hover, design_noise=design_noise,
                                process_noise=process_noise)
        return float(r.log10_p) - target_log10_p

    a, b = (math.log(v) for v in bracket)
    ga, gb = g(a), g(b)
    if not ga < 0 < gb:
        raise InputError("target_log10_p", target_log10_p, f"must lie between the predictions at the scales {bracket} "
                         f"({ga + target_log10_p:.4g}, {gb + target_log10_p:.4g})")
    return math.exp(scipy.optimize.brentq(g, a, b, xtol=1e-12, rtol=4 * np.finfo(float).eps))


def transient_sigma_ratio(vehicle: Vehicle, hover: HoverSolution, noise: NoiseModel, steps: int, *,
                          design_noise: NoiseModel | None = None, process_noise=None, dt: float = DT) -> float:
    """``sigma_u`` after ``steps`` control steps from ``x = x_hat = 0``, relative to (54b) [-].

    The covariance recursion of (53), ``P_{k+1} = A_e P_k A_e^T + B_e W B_e^T`` from ``P_0 = 0``
    (what the simulations start from), ``steps`` times.
    """
    r = saturation_analysis(vehicle, noise, dt, hover=hover, design_noise=design_noise, process_noise=process_noise)
    A_e, B_e, C_e, D_e, W = (r.matrices[k] for k in ("A_e", "B_e", "C_e", "D_e", "W"))
    Q = B_e @ W @ B_e.T
    P = np.zeros_like(A_e)
    for _ in range(int(steps)):
        P = A_e @ P @ A_e.T + Q
    return float(np.sqrt((C_e @ P @ C_e.T + D_e @ W @ D_e.T)[0, 0]) / r.sigma_u[0])


# --------------------------------------------------------------------------- verdicts
def equivalent_sigma(frequency: float, f_bar: float, f_min: float, f_max: float) -> float:
    """The thrust sigma [N] whose Gaussian tail (:func:`margin_only_log10_p`) equals ``frequency`` (NaN for 0 or >= 1)."""
    if not 0 < frequency < 1:
        return math.nan
    target = math.log10(frequency)
    lo, hi = 1e-6 * max(abs(f_bar), 1.0), 1e6 * max(abs(f_bar), 1.0)

    def g(log_s):
        return float(margin_only_log10_p(f_bar, math.exp(log_s), f_min, f_max)) - target

    if not g(math.log(lo)) < 0 < g(math.log(hi)):
        return math.nan
    return math.exp(scipy.optimize.brentq(g, math.log(lo), math.log(hi), xtol=1e-13))


@dataclass(frozen=True)
class Verdict:
    """Both predictors against one observation.

    Attributes
    ----------
    inside_54, inside_margin : bool
        The prediction lies in the verdict interval (:attr:`Observed.interval`).
    consistent_54, consistent_margin : bool
        It lies in the interval widened by the factor ``tolerance``.
    ratio_54, ratio_margin : float
        Predicted / observed frequency [-].
    outcome : str
        'does not discriminate' (both consistent), '(54) passes, margin-only fails',
        '(54) fails, margin-only passes' or 'both fail'.
    sigma_equivalent : float
        Thrust sigma reproducing the observed frequency (:func:`equivalent_sigma`) [N].
    tolerance : float
    """

    inside_54: bool
    inside_margin: bool
    consistent_54: bool
    consistent_margin: bool
    ratio_54: float
    ratio_margin: float
    outcome: str
    sigma_equivalent: float
    tolerance: float


def judge(pred: Prediction, obs: Observed, tolerance: float = TOLERANCE) -> Verdict:
    """:class:`Verdict` of the predictions ``pred`` against ``obs``."""
    lo, hi = obs.interval
    p54, pm = 10.0**pred.log10_p, 10.0**pred.log10_p_margin
    inside = [lo <= p <= hi for p in (p54, pm)]
    cons = [lo / tolerance <= p <= hi * tolerance for p in (p54, pm)]
    outcome = {(True, True): "does not discriminate", (True, False): "(54) passes, margin-only fails",
               (False, True): "(54) fails, margin-only passes", (False, False): "both fail"}[tuple(cons)]
    f = obs.frequency
    return Verdict(inside_54=inside[0], inside_margin=inside[1], consistent_54=cons[0], consistent_margin=cons[1],
                   ratio_54=p54 / f if f > 0 else math.inf, ratio_margin=pm / f if f > 0 else math.inf,
                   outcome=outcome, sigma_equivalent=equivalent_sigma(f, pred.thrust, pred.f_min, pred.f_max),
                   tolerance=float(tolerance))


# --------------------------------------------------------------------------- the validation study
@dataclass(frozen=True)
class ValidationLevel:
    """One simulated case: its loop, noise, predictions, observation and verdict.

    Attributes
    ----------
    label : str
    scale : float
        Factor of the true noise on ``base`` (NaN for a case not built by scaling).
    noise, design_noise : NoiseModel
        True noise and the noise the filter was designed for.
    process_noise : float or None
        ``q`` of the filter's ``Q_w = q^2 I``.
    prediction : Prediction
    observed : Observed
    verdict : Verdict
    transient_ratio : float
        :func:`transient_sigma_ratio` at the end of the burn-in [-].
    """

    label: str
    scale: float
    noise: NoiseModel
    design_noise: NoiseModel
    process_noise: float | None
    prediction: Prediction
    observed: Observed
    verdict: Verdict
    transient_ratio: float

    def as_dict(self) -> dict:
        return {"label": self.label, "scale": self.scale, "noise": self.noise.as_dict(),
                "design_noise": self.design_noise.as_dict(), "process_noise": self.process_noise,
                "prediction": self.prediction.as_dict(), "observed": self.observed.as_dict(),
                "verdict": {k: getattr(self.verdict, k) for k in self.verdict.__dataclass_fields__},
                "transient_ratio": self.transient_ratio}


def run_level(vehicle: Vehicle, hover: HoverSolution, label: str, noise: NoiseModel, design_noise: NoiseModel,
              process_noise=None, *, scale: float = math.nan, n_vehicles: int, duration: float, burn: float, seed,
              n_batches: int = 20, dt: float = DT, tolerance: float = TOLERANCE) -> ValidationLevel:
    """Predict (:func:`predict`), fly (:func:`simulate_case`) and judge (:func:`judge`) one case.

    The filter is designed for ``design_noise`` [+ ``Q_w = process_noise^2 I``], the covariance
    and the simulation use the true ``noise``.
    """
    dn = None if design_noise == noise else design_noise
    pred = predict(vehicle, hover, noise, design_noise=dn, process_noise=process_noise, dt=dt)
    ctrl = validation_controller(vehicle, hover, design_noise, process_noise, dt)
    obs = simulate_case(vehicle, hover, ctrl, noise, n_vehicles=n_vehicles, duration=duration, burn=burn, seed=seed,
                        n_batches=n_batches)
    ratio = transient_sigma_ratio(vehicle, hover, noise, round(burn / dt), design_noise=dn,
                                  process_noise=process_noise, dt=dt)
    return ValidationLevel(label=label, scale=float(scale), noise=noise, design_noise=design_noise,
                           process_noise=None if process_noise is None else float(process_noise), prediction=pred,
                           observed=obs, verdict=judge(pred, obs, tolerance), transient_ratio=ratio)


def validation_levels(vehicle: Vehicle, hover: HoverSolution, base: NoiseModel, process_noise: float, *,
                      targets=TARGET_LOG10_P, n_vehicles: int, duration: float, burn: float, seed: int,
                      n_batches: int = 20, dt: float = DT, tolerance: float = TOLERANCE) -> list[ValidationLevel]:
    """The validation where the loop matters: the filter of ``base`` with ``Q_w = process_noise^2 I``, fixed,
    flown in ``base.scaled(s)`` for the scales at which (54) predicts ``10**targets`` (:func:`solve_scale`).

    Level ``i`` is seeded with ``(seed, i)``.
    """
    out = []
    for i, t in enumerate(targets):
        s = solve_scale(vehicle, hover, base, float(t), design_noise=base, process_noise=process_noise, dt=dt)
        out.append(run_level(vehicle, hover, f"Q_w filter, noise × {s:.4g}", base.scaled(s), base, process_noise,
                             scale=s, n_vehicles=n_vehicles, duration=duration, burn=burn, seed=(seed, i),
                             n_batches=n_batches, dt=dt, tolerance=tolerance))
    return out
