"""spinlin: analysis toolbox for spinning single-rotor aircraft.

Pipeline (modules in this order): :mod:`~spinlin.model.vehicle` / :mod:`~spinlin.model.catalogue`
-> :mod:`~spinlin.model.dynamics` -> :mod:`~spinlin.analysis.hover` -> :mod:`~spinlin.analysis.linearize`
-> :mod:`~spinlin.analysis.controllability` -> :mod:`~spinlin.analysis.lqr`.
"""

from .model.catalogue import bernardes2023, case1, case2, case3, get_vehicle, monospinner
from .analysis.controllability import analyse, pbh, reduced_tests
from .errors import NoHoverSolution, NotStabilizableError, SpinlinError, UnknownVehicleError, VehicleValidationError
from .analysis.hover import HoverSolution, solve_hover
from .analysis.linearize import LinearModel, discretize, linearize
from .analysis.lqr import LQRDesign, design_lqr, lqr_for_vehicle
from .model.vehicle import Vehicle, dump_toml, load_toml

from ._version import __version__

__all__ = [
    "Vehicle", "load_toml", "dump_toml", "get_vehicle", "monospinner", "bernardes2023", "case1", "case2", "case3",
    "solve_hover", "HoverSolution", "linearize", "discretize", "LinearModel", "pbh", "analyse", "reduced_tests",
    "design_lqr", "lqr_for_vehicle", "LQRDesign", "SpinlinError", "VehicleValidationError", "UnknownVehicleError",
    "NoHoverSolution", "NotStabilizableError",
]
