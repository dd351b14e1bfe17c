"""Fly a parameter file of the public Bernardes2023 reference simulator (SPEC §7) with spinlin's engine.

:func:`build_reference_run` turns a :class:`~spinlin.model.reference_yaml.ReferenceYaml` into the
arguments of :func:`spinlin.sim.simulation.simulate`; :func:`run_reference` runs it.  The
configuration is the one that reproduces ``shared/reference/bernardes_code_tilt45.csv`` (SPEC §7
items 1-5): vehicle gyro ``"reference-code"``, mirrored gravity, explicit Euler on the body-frame
velocity at the file's step, the controller (:class:`~spinlin.sim.controllers.mnv_reference.ReferenceMNV`)
every step on the previous step's measured state, the swashplate direction one command late, the
goal schedule of the file (:class:`~spinlin.sim.controllers.mnv_reference.SampleSchedule`), and the
simulator's stop rule ``|omega| > 10 Omega_h`` (status ``OVER_SPIN``).  Records are taken every
step, as the simulator stores them.

Noise (:mod:`spinlin.model.reference_noise`) is drawn from ``numpy.random.default_rng(seed)``: the
same distributions as the simulator's unseeded ``numpy.random`` (uniform with the file's bounds;
the attitude noise a random unit quaternion), repeatable, but not the simulator's draw.  ``noise=False``
turns the random noise off (the deterministic spin-angle drift of ``drift_*`` stays).

What differs from the simulator: positions and velocities are those of the CoM (the simulator
integrates the main-body origin, ``body_origin_z`` above it on body z); a NaN state stops a member
(``DIVERGED``) where the simulator would carry on with NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..model.noise import ActuatorModel
from ..model.reference_noise import ReferenceDisturbances, ReferenceSensor, draw_impulses
from ..model.reference_yaml import ReferenceYaml, goal_m_bar, load_reference_yaml
from ..model.vehicle import Vehicle
from .controllers.mnv_reference import ReferenceMNV, SampleSchedule
from .request import SimOptions
from .simulation import SimResult, simulate

__all__ = ["ReferenceRun", "build_reference_run", "run_reference", "MAX_RATE_FACTOR"]

#: The simulator stops when ``|omega| > MAX_RATE_FACTOR * Omega_h`` (``Monospinner.run``).
MAX_RATE_FACTOR = 10.0


@dataclass(frozen=True, eq=False)
class ReferenceRun:
    """Everything :func:`~spinlin.sim.simulation.simulate` needs to fly one parameter file.

    Attributes
    ----------
    config : ReferenceYaml
    vehicle : Vehicle
    controller : ReferenceMNV
    initial_state : ndarray (14,)
    sensor : ReferenceSensor
    actuator : ActuatorModel
    disturbances : ReferenceDisturbances
    options : SimOptions
    duration : float
        Simulated time [s] (the file's ``(N - 1) dt``, or ``stop_after``).
    noise : bool
        Whether the file's random noise is on.
    """

    config: ReferenceYaml
    vehicle: Vehicle
    controller: ReferenceMNV
    initial_state: np.ndarray
    sensor: ReferenceSensor
    actuator: ActuatorModel
    disturbances: ReferenceDisturbances
    options: SimOptions
    duration: float
    noise: bool


def build_reference_run(config: ReferenceYaml, *, rng: np.random.Generator | None = None, noise: bool = True,
                        stop_after: float | None = None) -> ReferenceRun:
    """The vehicle, controller, goal schedule, initial state and noise models of a parameter file.

    Parameters
    ----------
    config : ReferenceYaml
    rng : numpy.random.Generator, optional
        Draws the impulses (before the run, as the simulator); required when ``noise`` is on and the
        file has impulses.  Pass the same generator to ``simulate``.
    noise : bool
        The file's random noise (``noise_random``, ``noise_impulses``, ``noise_measures``) on or off.
    stop_after : float, optional
        Fly only the first ``stop_after`` seconds [s] (a whole number of steps, at most the file's run);
        the goal schedule stays the file's.

    Returns
    -------
    ReferenceRun

    Raises
    ------
    InputError
        ``stop_after`` out of range; the vehicle rules (:meth:`ReferenceYaml.vehicle`); impulses
        without ``rng``.
    """
    if not isinstance(config, ReferenceYaml):
        raise InputError("config", type(config).__name__, "must be a ReferenceYaml", what="build_reference_run")
    v = config.vehicle()
    dt = config.dt
    duration = config.duration
    if stop_after is not None:
        if not (isinstance(stop_after, (int, float)) and math.isfinite(stop_after) and dt <= stop_after + 1e-12
                and stop_after <= duration * (1 + 1e-12)):
            raise InputError("stop_after", stop_after, f"must be between one step ({dt:g} s) and the file's run "
                             f"({duration:g} s)", what="build_reference_run")
        duration = float(stop_after)
    schedule = SampleSchedule(goal_m_bar(config.goal_directions()), config.goal_starts(), dt)
    ctrl = ReferenceMNV(v, order=config.order, P=config.P, K_p=config.Kp, K_d=config.Kd, K_i=config.Ki,
                        window=config.window, alpha_lim=tuple(np.radians(config.alpha_lim_deg)), h_P=config.hp,
                        m_bar=schedule, period=dt)
    drift = dict(spin_error=math.radians(config.drift_angle_init_deg), spin_drift=config.drift_rate_rads)
    rate_b, quat_b = config.noise_measures if noise else (0.0, 0.0)
    sensor = ReferenceSensor(rate_bound=rate_b, quaternion_noise=quat_b, **drift)
    tq_b, f_b = config.noise_random if noise else (0.0, 0.0)
    steps, t_imp, f_imp = (), None, None
    if noise and config.number_impulses > 0 and any(b > 0 for b in config.noise_impulses):
        if rng is None:
            raise InputError("rng", None, "the file has impulses: pass a seeded numpy Generator",
                             what="build_reference_run")
        t_all, f_all = draw_impulses(rng, config.number_impulses, *config.noise_impulses)
        samples = config.impulse_samples()
        keep = samples >= 1  # the step into sample k uses entry k: sample 0 is never applied (as coded)
        steps, t_imp, f_imp = tuple(samples[keep] - 1), t_all[keep], f_all[keep]
    dist = ReferenceDisturbances(torque_bound=tq_b, force_bound=f_b, impulse_steps=steps, impulse_torques=t_imp,
                                 impulse_forces=f_imp, lever=v.body_origin_z)
    options = SimOptions(dt=dt, integrator="euler-body", gravity_mirror=True, record_every=1, record_measured=False,
                         max_rate=MAX_RATE_FACTOR * config.hover_rotor_speed)
    return ReferenceRun(config=config, vehicle=v, controller=ctrl, initial_state=config.initial_state(v),
                        sensor=sensor, actuator=ActuatorModel(direction_delay=1), disturbances=dist,
                        options=options, duration=duration, noise=bool(noise))


def run_reference(config: ReferenceYaml | str | Path, *, seed: int = 0, noise: bool = True,
                  stop_after: float | None = None, backend: str = "auto") -> tuple[SimResult, ReferenceRun]:
    """Simulate a parameter file of the reference simulator (module docstring).

    Parameters
    ----------
    config : ReferenceYaml or path-like
        The parsed file, or its path (:func:`~spinlin.model.reference_yaml.load_reference_yaml`).
    seed : int
        Seed of ``numpy.random.default_rng`` for every random draw (>= 0).
    noise : bool
        The file's random noise on (default) or off.
    stop_after : float, optional
        Fly only the first seconds [s] (same goal schedule).
    backend : {'auto', 'numpy'}
        As :func:`~spinlin.sim.simulation.simulate`.

    Returns
    -------
    (SimResult, ReferenceRun)
        Records every step ``dt`` [s]: ``x`` (CoM state), ``cmd`` / ``applied`` ``(alpha, beta, rotor speed)``.

    Raises
    ------
    InputError, OSError
        From the file, :func:`build_reference_run` or ``simulate``.
    """
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("seed", seed, "must be an integer >= 0", what="run_reference")
    cfg = config if isinstance(config, ReferenceYaml) else load_reference_yaml(config)
    rng = np.random.default_rng(int(seed))
    run = build_reference_run(cfg, rng=rng, noise=noise, stop_after=stop_after)
    res = simulate(run.vehicle, run.controller, run.initial_state, run.duration, rng=rng, sensor=run.sensor,
                   actuator=run.actuator, disturbances=run.disturbances, options=run.options, backend=backend)
    return res, run
