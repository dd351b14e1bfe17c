"""Defaults of the design study of Zhang2019 Sec. 5.2 (Figs. 6-7).

Shared by :mod:`spinlin.studies.design_maps` (which also exports them) and
:mod:`spinlin.studies.design_mismatch`.  Units in brackets.
"""

__all__ = ["DEFAULT_PERTURBATION", "N_VEHICLES", "DURATION", "FAIL_RADIUS", "EXIT_RADIUS", "DT", "CALIBRATION_SEED",
           "PROCESS_NOISE_GRID", "DEFAULT_PROCESS_NOISE"]

#: Relative half-width of the uniform parameter perturbation (Zhang2019 Sec. 5.2.2 gives no value).
DEFAULT_PERTURBATION = 0.10
#: Perturbed vehicles per design point (Zhang2019 Sec. 5.2.2).
N_VEHICLES = 200
#: Simulated time [s] (Zhang2019 Sec. 5.2.2).
DURATION = 10.0
#: A vehicle ending farther than this from the reference position is a failure [m] (Zhang2019 Sec. 5.2.2).
FAIL_RADIUS = 5.0
#: The simulation stops a member farther than this from the origin (counted as failed) [m].
EXIT_RADIUS = 50.0
#: Controller sample time and plant step [s] (Zhang2019 (46): 1 kHz).
DT = 1e-3
#: Seed of :func:`spinlin.studies.design_loops.calibrate_process_noise`: not the map's seed (2019, the
#: default of ``analyses/zhang2019_design_maps.py``), so the calibrated filter is judged on other draws.
CALIBRATION_SEED = 7
#: Decade grid of per-step process-noise sigmas ``q`` of the calibration (``Q_w = q^2 I``, SI unit of
#: each state per step).
PROCESS_NOISE_GRID = (1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1)
#: Per-step process-noise sigma ``q`` of the ``"process_noise"`` loop, ``Q_w = q^2 I`` (SI unit of each
#: state per step: [m], [m/s], [rad], [rad/s], [N]).  Calibrated by
#: ``calibrate_process_noise(-0.32, -0.03, perturbation=0.10, n_vehicles=50, seed=CALIBRATION_SEED = 7)``
#: over :data:`PROCESS_NOISE_GRID` (Zhang2019 Sec. 5.2.3 chosen design, 10 s, 1 kHz, SPEC §5 noise);
#: failures of 50: q = 1e-7: 26, 1e-6: 26, 1e-5: 18, 1e-4: 0, 1e-3: 0, 1e-2: 0, 1e-1: 0 (median final
#: distance 4.86, 5.00, 1.69, 0.389, 0.224, 0.313, 0.310 m); the 'kalman' loop (no Q_w) on the same draws:
#: 26 failures, median 4.87 m.  Rule: fewest failures, ties -> smallest q: q = 1e-4.
DEFAULT_PROCESS_NOISE = 1e-4
