"""Defaults of the design study of Zhang2019 Sec. 5.2 (Figs. 6-7).

Shared by :mod:`spinlin.studies.design_maps` (which also exports them) and
:mod:`spinlin.studies.design_mismatch`.  Units in brackets.
"""

__all__ = ["DEFAULT_PERTURBATION", "N_VEHICLES", "DURATION", "FAIL_RADIUS", "EXIT_RADIUS", "DT"]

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
