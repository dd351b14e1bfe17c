"""spinlin: analysis toolbox for spinning single-rotor aircraft.

Pipeline (modules in this order): :mod:`~spinlin.vehicle` / :mod:`~spinlin.catalogue`
-> :mod:`~spinlin.dynamics` -> :mod:`~spinlin.hover` -> :mod:`~spinlin.linearize`
-> :mod:`~spinlin.controllability` -> :mod:`~spinlin.lqr`.
"""

from .catalogue import bernardes2023, case1, case2, case3, get_vehicle, monospinner
from .controllability import analyse, pbh, reduced_tests
from .errors import NoHoverSolution, NotStabilizableError, SpinlinError, UnknownVehicleError, VehicleValidationError
from .hover import HoverSolution, solve_hover
from .linearize import LinearModel, discretize, linearize
from .lqr import LQRDesign, design_lqr, lqr_for_vehicle
from .vehicle import Vehicle, dump_toml, load_toml

__version__ = "0.1.0"

__all__ = [
    "Vehicle", "load_toml", "dump_toml", "get_vehicle", "monospinner", "bernardes2023", "case1", "case2", "case3",
    "solve_hover", "HoverSolution", "linearize", "discretize", "LinearModel", "pbh", "analyse", "reduced_tests",
    "design_lqr", "lqr_for_vehicle", "LQRDesign", "SpinlinError", "VehicleValidationError", "UnknownVehicleError",
    "NoHoverSolution", "NotStabilizableError",
]
