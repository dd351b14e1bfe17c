"""Which loop the Fig. 7 Monte Carlo flies, and the calibration of the process-noise filter.

Zhang2019 Sec. 5.2.2 flies "the" LQR controller with a Kalman filter; the loops that the Monte
Carlo of :mod:`spinlin.studies.design_maps` can fly (option ``loop``; the factory's
:data:`~spinlin.sim.controllers.factory.MONTE_CARLO_LOOPS`), all with the discrete LQR gain of
Zhang2019 (46) (Sec. 4 weights, ZOH at 1 kHz):

``"measured"``
    ``u = -K z`` on the measured states, no filter.  The simulated sensor
    (:meth:`~spinlin.model.noise.NoiseModel.sensor`) measures the velocity exactly
    (``sigma_velocity = 0``): an idealisation (the platform of (48) has no velocity measurement).
``"kalman"`` (default)
    The steady-state Kalman filter of (47)-(50), process noise the actuator noise through ``B``.
``"process_noise"``
    That filter designed with a further white process noise ``Q_w`` on every state
    (``process_noise``: per-step sigma(s) in the SI unit of each state, or the covariance); default
    :data:`~spinlin.studies.design_defaults.DEFAULT_PROCESS_NOISE` (:func:`calibrate_process_noise`).
``"multirate"``
    The experiment's sensors (Sec. 7): pose (position, ``phi``, ``theta``, motion capture) every
    ``pose_every``-th control step (50 Hz at 1 kHz), motor force (ESC motor speed) and body rates
    (assumed a gyroscope: the paper does not name the rate sensor) every step; periodic
    steady-state Kalman gains (:func:`~spinlin.analysis.estimation.periodic_kalman_gains`); optional
    ``Q_w``.  Measurement sigmas those of SPEC §5 at both rates; no latency modelled.

:func:`loop_options` checks these options and gives them as the sweep-point keys, so the sweep
fingerprint (and resume) tells the loops apart.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..model.noise import NoiseModel
from .design_defaults import (CALIBRATION_SEED, DEFAULT_PROCESS_NOISE, DT, DURATION, EXIT_RADIUS, FAIL_RADIUS,
                              PROCESS_NOISE_GRID)

__all__ = ["LOOP_DEFAULT", "loop_options", "ProcessNoiseCalibration", "choose_process_noise",
           "calibrate_process_noise"]

#: The loop of Zhang2019 (46)-(50), the default.
LOOP_DEFAULT = "kalman"


def _json_noise(process_noise):
    """``process_noise`` as a JSON value (float or nested list of floats), or None."""
    if process_noise is None:
        return None
    if isinstance(process_noise, (bool, np.bool_, str, bytes)):
        raise InputError("process_noise", process_noise, "must be None, a number or an array of numbers")
    if isinstance(process_noise, numbers.Real):
        return float(process_noise)
    try:
        return np.asarray(process_noise, dtype=float).tolist()
    except (TypeError, ValueError):
        raise InputError("process_noise", process_noise, "must be None, a number or an array of numbers") from None


def loop_options(loop: str = LOOP_DEFAULT, process_noise=None, pose_every: int | None = None) -> dict:
    """The loop options of a Monte Carlo point, checked, as JSON values.

    Parameters
    ----------
    loop : str
        ``"measured"``, ``"kalman"``, ``"process_noise"`` or ``"multirate"`` (module docstring).
    process_noise : float, array_like (n,) or (n, n), optional
        ``Q_w`` of the filter: per-step standard deviation(s) in the SI unit of each state
        ([m], [m/s], [rad], [rad/s], [N]) or the covariance.  ``"process_noise"`` defaults to
        :data:`~spinlin.studies.design_defaults.DEFAULT_PROCESS_NOISE`; ``"multirate"`` uses it when
        given; ``"measured"`` and ``"kalman"`` refuse it.
    pose_every : int, optional
        Control steps per pose measurement (``"multirate"`` only; default
        :data:`spinlin.sim.controllers.estimators.POSE_EVERY`, 20: 50 Hz at 1 kHz).

    Returns
    -------
    dict
        ``{"loop": loop}``, plus ``"process_noise"`` when there is one and ``"pose_every"`` for
        ``"multirate"``.

    Raises
    ------
    InputError
        Naming ``loop``, ``process_noise`` or ``pose_every``
        (:func:`spinlin.sim.controllers.factory.check_loop`); the shape and values of
        ``process_noise`` are checked against the design model when the controller is built.
    """
    from ..sim.controllers.factory import POSE_EVERY, check_loop

    if pose_every is None:
        pose_every = POSE_EVERY
    if loop == "process_noise" and process_noise is None:
        process_noise = DEFAULT_PROCESS_NOISE
    check_loop(loop, process_noise, pose_every)
    out: dict = {"loop": loop}
    pn = _json_noise(process_noise)
    if pn is not None:
        out["process_noise"] = pn
    if loop == "multirate":
        out["pose_every"] = int(pose_every)
    return out


@dataclass(frozen=True, eq=False)
class ProcessNoiseCalibration:
    """Result of :func:`calibrate_process_noise`.

    Attributes
    ----------
    qs : ndarray
        Per-step process-noise sigmas tried, ``Q_w = q^2 I`` [SI unit of each state per step].
    failures : ndarray (int)
        Failures out of ``n_vehicles`` per ``q`` (-1 where the filter did not exist).
    median_final_distance : ndarray [m]
        Median final distance of the completed vehicles per ``q`` (NaN when none).
    status : tuple of str
        Monte Carlo status per ``q`` ('ok', 'no_filter', ...).
    chosen_q : float or None
        :func:`choose_process_noise` of ``failures``.
    baseline : dict
        The ``"kalman"`` loop (no ``Q_w``) on the same draws: ``failures``, ``median_final_distance``.
    rule : str
        The choice rule in words.
    x, y, perturbation, n_vehicles, seed, loop :
        The calibration point [m], perturbation [-], vehicles, seed and loop.
    """

    qs: np.ndarray
    failures: np.ndarray
    median_final_distance: np.ndarray
    status: tuple
    chosen_q: float | None
    baseline: dict
    rule: str
    x: float
    y: float
    perturbation: float
    n_vehicles: int
    seed: int
    loop: str


#: The choice rule of :func:`choose_process_noise`.
CHOICE_RULE = "fewest failures; ties -> the smallest q (the filter closest to the nominal one of Zhang2019 (49))"


def choose_process_noise(qs: Sequence[float], failures: Sequence) -> float | None:
    """The ``q`` of :data:`CHOICE_RULE`: fewest failures, ties -> smallest ``q``.

    Parameters
    ----------
    qs : sequence of float
        Candidate sigmas (> 0).
    failures : sequence of int or None
        Failures per ``q``; None or a negative count (no filter) never wins.

    Returns
    -------
    float or None
        None when no candidate has a count.
    """
    cand = [(int(f), float(q)) for q, f in zip(qs, failures) if f is not None and int(f) >= 0]
    return min(cand)[1] if cand else None


def calibrate_process_noise(x: float, y: float, omega=None, qs: Sequence[float] = PROCESS_NOISE_GRID, *,
                            perturbation: float = 0.10, n_vehicles: int = 50, seed: int = CALIBRATION_SEED,
                            loop: str = "process_noise", pose_every: int | None = None, duration: float = DURATION,
                            fail_radius: float = FAIL_RADIUS, exit_radius: float = EXIT_RADIUS,
                            noise: NoiseModel = NoiseModel(), dt: float = DT, executor=None, out_dir=None,
                            resume: bool = False, quiet: bool = True) -> ProcessNoiseCalibration:
    """Monte Carlo of one design point for ``Q_w = q^2 I`` at each ``q``, and the ``q`` of the choice rule.

    Shape: ``Q_w = q^2 I``, the same per-step standard deviation ``q`` on every state in its SI unit
    ([m], [m/s], [rad], [rad/s], [N] per step), added to the actuator noise through ``B`` (Zhang2019
    (51)) in the filter design only (the simulated plant is unchanged).  Every ``q`` (and the
    ``"kalman"`` baseline, run in the same sweep) uses grid index 0 of ``seed``: the same perturbed
    vehicles and noise (common random numbers), so the counts differ by the filter only.  Use a
    ``seed`` other than the map's (default :data:`~spinlin.studies.design_defaults.CALIBRATION_SEED`),
    so the calibration is not fitted to the draws it is then judged on.

    Parameters
    ----------
    x, y : float
        Electronics position [m] (:func:`spinlin.model.design.design_vehicle`).
    omega : array_like (3,), optional
        Hover rates guess [rad/s] (default: :func:`~spinlin.analysis.hover.solve_hover`).
    qs : sequence of float
        Per-step sigmas to try (> 0), e.g. a decade grid (default
        :data:`~spinlin.studies.design_defaults.PROCESS_NOISE_GRID`).
    perturbation : float
        Relative perturbation half-width [-] (default 10 %).
    n_vehicles, seed : int
        Vehicles per ``q`` and Monte Carlo seed.
    loop : str
        ``"process_noise"`` (default) or ``"multirate"`` (the loop whose ``Q_w`` is calibrated).
    pose_every : int, optional
        ``"multirate"`` only (:func:`loop_options`).
    duration, fail_radius, exit_radius, noise, dt, executor, out_dir, resume, quiet
        As :func:`spinlin.studies.design_maps.montecarlo_levels`.

    Returns
    -------
    ProcessNoiseCalibration
    """
    from . import design_maps as dm  # deferred: design_maps imports this module

    if loop not in ("process_noise", "multirate"):
        raise InputError("loop", loop, "calibrate_process_noise: must be 'process_noise' or 'multirate'")
    qs = [float(q) for q in qs]
    if not qs or any(not (np.isfinite(q) and q > 0) for q in qs):
        raise InputError("qs", qs, "must be a non-empty sequence of finite sigmas > 0")
    if omega is None:
        from ..analysis.hover import solve_hover
        from ..model.design import design_vehicle

        omega = solve_hover(design_vehicle(float(x), float(y)), check_limits=False).omega_B.tolist()
    base = {"x": [float(x)], "y": [float(y)], "ij": [[0, 0]], "index": [0], "omega": [[float(v) for v in omega]]}
    opts = (noise, seed, n_vehicles, perturbation, duration, fail_radius, exit_radius, dt)
    pts = [dm._mc_point_extra(dict(base), *opts, loop_options("kalman"))]
    pts += [dm._mc_point_extra(dict(base), *opts, loop_options(loop, q, pose_every)) for q in qs]
    res = dm._run_sweep("design-process-noise-calibration", dm.montecarlo_chunk_point, pts, seed, out_dir, executor,
                        resume, quiet)
    recs = [rec["result"] for rec in res.records]
    fails = [r["failures"][0] for r in recs]
    med = [r["median_final_distance"][0] for r in recs]
    return ProcessNoiseCalibration(
        qs=np.array(qs), failures=np.array([-1 if f is None else f for f in fails[1:]], dtype=int),
        median_final_distance=np.array([np.nan if m is None else m for m in med[1:]], dtype=float),
        status=tuple(r["status"][0] for r in recs[1:]), chosen_q=choose_process_noise(qs, fails[1:]),
        baseline={"failures": fails[0], "median_final_distance": med[0], "status": recs[0]["status"][0]},
        rule=CHOICE_RULE, x=float(x), y=float(y), perturbation=float(perturbation), n_vehicles=int(n_vehicles),
        seed=int(seed), loop=loop)
