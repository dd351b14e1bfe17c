"""Observed saturation frequency of a simulated closed loop, with its intervals (issue #11 §4).

The counting side of :mod:`spinlin.studies.saturation_check`: :func:`simulate_case` flies the nonlinear
closed loop (:func:`spinlin.sim.simulation.simulate`) and counts the control steps whose true thrust
``f_com + w_act`` left ``[f_min, f_max]`` (the per-step event of Zhang2019 (54), as defined in
:mod:`spinlin.analysis.saturation`), :func:`observed_frequency` gives the Wilson interval of the count
(:func:`wilson_interval`, steps treated as independent) and the Student-t interval of the
frequencies of independent groups of vehicles (batch means, robust to the correlation of the steps).

Units: thrust [N], times [s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.special
import scipy.stats

from ..analysis.frames import hover_state
from ..analysis.hover import HoverSolution
from ..errors import InputError
from ..model.noise import NoiseModel
from ..model.vehicle import Vehicle
from ..sim.simulation import SimOptions, simulate
from .stats import mean as mean_interval

__all__ = ["wilson_interval", "saturated_steps", "observed_frequency", "Observed", "simulate_case"]


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (``scipy.stats.binomtest``)."""
    if not (isinstance(n, (int, np.integer)) and isinstance(k, (int, np.integer)) and 0 <= k <= n and n >= 1):
        raise InputError("k, n", (k, n), "must be integers with 0 <= k <= n, n >= 1")
    ci = scipy.stats.binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def saturated_steps(applied, f_min: float, f_max: float) -> np.ndarray:
    """Control steps whose applied thrust sits on a limit: ``applied <= f_min`` or ``applied >= f_max`` (bool).

    :class:`spinlin.model.noise.ActuatorModel` clips ``f_com + w_act`` to exactly ``f_min`` / ``f_max``,
    so this is the event of (54), ``f_com + w_act`` outside ``[f_min, f_max]``, except for a true thrust
    exactly on a limit (counted here, not by the simulator; probability 0 with actuator noise, and
    :func:`simulate_case` checks that the two counts agree).

    Parameters
    ----------
    applied : array_like
        Applied thrust [N].
    f_min, f_max : float
        Thrust limits [N].

    Returns
    -------
    ndarray of bool
    """
    a = np.asarray(applied, dtype=float)
    return (a <= f_min) | (a >= f_max)


def observed_frequency(saturated, n_batches: int, confidence: float = 0.95) -> dict:
    """Saturated fraction of ``saturated`` (N members, T steps) with two intervals.

    Parameters
    ----------
    saturated : array_like (N, T) of bool
        One row per independent member.
    n_batches : int
        Independent groups of ``N / n_batches`` consecutive members (N must be a multiple, >= 2 groups).
    confidence : float

    Returns
    -------
    dict
        ``k``, ``n``, ``frequency``, ``wilson`` (lo, hi: steps as independent trials), ``batch``
        (lo, hi: Student-t interval of the group frequencies), ``batch_frequencies``.
    """
    s = np.asarray(saturated, dtype=bool)
    N = s.shape[0]
    if s.ndim != 2 or s.size == 0 or n_batches < 2 or N % n_batches:
        raise InputError("n_batches", n_batches, f"must be >= 2 and divide the {N} members (array of shape {s.shape})")
    k, n = int(s.sum()), int(s.size)
    groups = s.reshape(n_batches, -1).mean(axis=1)
    est = mean_interval(groups, confidence)
    return {"k": k, "n": n, "frequency": k / n, "wilson": wilson_interval(k, n, confidence),
            "batch": (est.low, est.high), "batch_frequencies": groups.tolist()}


def _conditional_frequency(f_com: np.ndarray, sigma_act: float, f_min: float, f_max: float) -> float:
    """``mean P(f + w outside [f_min, f_max])`` over the commands ``f`` [N], ``w ~ N(0, sigma_act^2)``."""
    p = scipy.special.ndtr((f_min - f_com) / sigma_act) + scipy.special.ndtr((f_com - f_max) / sigma_act)
    return float(np.mean(p))


@dataclass(frozen=True)
class Observed:
    """Saturation frequency of a simulated closed loop (see :func:`simulate_case`).

    Attributes
    ----------
    k, n : int
        Saturated control steps and all steps after the burn-in.
    frequency : float
    wilson, batch : (float, float)
        95 % intervals (:func:`observed_frequency`).
    batch_frequencies : tuple of float
    sigma_u_empirical : float
        ``sqrt(var(f_com) + sigma_act^2)`` over the counted steps [N] (the variance (54b) checks).
    skewness : float
        Sample skewness of ``f_com`` [-] (0 for the Gaussian of (54); NaN for constant commands).
    frequency_from_commands : float
        ``mean_k P(f_com[k] + w_act outside [f_min, f_max] | f_com[k])`` over the counted steps, ``w_act ~
        N(0, sigma_act^2)``: the saturation probability of the recorded commands with the actuator noise of
        (50) averaged out (agrees with ``frequency`` when the counting and the actuator model are right; its
        difference from (54) is then due to the distribution of ``f_com``).
    n_vehicles, n_batches : int
    seed : tuple of int
        Entropy of the ``numpy.random.SeedSequence`` of the run.
    duration, burn : float
        [s].
    all_completed : bool
        Every member ran to the end.
    """

    k: int
    n: int
    frequency: float
    wilson: tuple
    batch: tuple
    batch_frequencies: tuple
    sigma_u_empirical: float
    skewness: float
    frequency_from_commands: float
    n_vehicles: int
    n_batches: int
    duration: float
    burn: float
    seed: tuple
    all_completed: bool

    @property
    def interval(self) -> tuple[float, float]:
        """Verdict interval: the envelope of the Wilson and the batch intervals."""
        return min(self.wilson[0], self.batch[0]), max(self.wilson[1], self.batch[1])

    def as_dict(self) -> dict:
        return {**{k: getattr(self, k) for k in self.__dataclass_fields__}, "interval": self.interval}


def simulate_case(vehicle: Vehicle, hover: HoverSolution, controller, noise: NoiseModel, *, n_vehicles: int,
                  duration: float, burn: float, seed, n_batches: int = 20, chunk: int = 100) -> Observed:
    """Fly ``n_vehicles`` from the exact hover with ``controller`` in the true ``noise`` and count saturations.

    RK4 plant at ``controller.period``, sensor noise (47) and actuator noise (50) of ``noise``
    (:meth:`NoiseModel.sensor`, :meth:`NoiseModel.actuator`), thrust clipped to ``[f_min, f_max]``.
    Members are flown ``chunk`` at a time (memory: every control step is recorded), chunk ``c``
    seeded by ``SeedSequence(seed).spawn(...)[c]`` (``seed``: an int or a tuple of ints).  Steps
    before ``burn`` [s] are not counted.

    Raises
    ------
    RuntimeError
        When the saturated steps read from the applied thrust disagree with the simulator's
        ``saturation_count`` (the count would not be the event of (54)).
    """
    if not isinstance(vehicle, Vehicle) or vehicle.kind != "fixed-axis":
        raise InputError("vehicle", getattr(vehicle, "name", vehicle), "must be a fixed-axis Vehicle (one thrust input)")
    if n_vehicles % n_batches or n_vehicles < n_batches:
        raise InputError("n_vehicles", n_vehicles, f"must be a positive multiple of n_batches = {n_batches}")
    sizes = [min(chunk, n_vehicles - c) for c in range(0, n_vehicles, chunk)]
    seed = tuple(int(v) for v in np.atleast_1d(seed))
    seeds = np.random.SeedSequence(seed).spawn(len(sizes))
    x0 = hover_state(hover, 0.0)
    sat, cmds, done = [], [], True
    for size, ss in zip(sizes, seeds):
        res = simulate(vehicle, controller, np.tile(x0, (size, 1)), duration, rng=np.random.default_rng(ss),
                       sensor=noise.sensor(), actuator=noise.actuator(),
                       options=SimOptions(dt=controller.period, record_every=1, record_measured=False))
        app = res.applied[:, :-1, 0]  # record j: the thrust over [t_j, t_j + dt]; the last is never applied
        s_all = saturated_steps(app, vehicle.f_min, vehicle.f_max)
        if not np.array_equal(s_all.sum(axis=1), res.saturation_count):
            raise RuntimeError("saturated steps read from the applied thrust differ from saturation_count")
        keep = res.t[:-1] >= burn - 1e-9
        sat.append(s_all[:, keep])
        cmds.append(res.cmd[:, :-1, 0][:, keep])
        done &= bool(np.all(res.completed))
    s = np.concatenate(sat)
    c = np.concatenate(cmds).ravel()
    obs = observed_frequency(s, n_batches)
    return Observed(k=obs["k"], n=obs["n"], frequency=obs["frequency"], wilson=obs["wilson"], batch=obs["batch"],
                    batch_frequencies=tuple(obs["batch_frequencies"]),
                    sigma_u_empirical=float(np.sqrt(c.var() + noise.sigma_actuator**2)),
                    skewness=float(scipy.stats.skew(c)) if np.ptp(c) > 0 else float("nan"),  # constant: undefined
                    frequency_from_commands=_conditional_frequency(c, noise.sigma_actuator, vehicle.f_min,
                                                                   vehicle.f_max),
                    n_vehicles=int(n_vehicles), n_batches=int(n_batches),
                    duration=float(duration), burn=float(burn), seed=seed, all_completed=done)


