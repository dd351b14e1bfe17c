"""spinlin: analysis toolbox for spinning single-rotor aircraft and multicopters with parallel propellers.

The package is laid out as its pipeline, each layer importing only the ones before it:

``spinlin.model``     vehicle parameters, catalogue, nonlinear dynamics, rotations, state layout
``spinlin.analysis``  relaxed hover -> linearisation -> PBH controllability -> LQR -> Kalman ->
                      saturation probability (``analysis.batch``: the same for N vehicles at once)
``spinlin.sim``       closed-loop nonlinear simulation, compiled kernels, controllers
``spinlin.studies``   LQR-vs-MNV benchmark, region of attraction, design maps, sweeps
``spinlin.report``    tables, JSON and figures of the reports
``spinlin.cli``       the ``spinlin`` command

The names below are the public API; they are loaded on first use (``import spinlin`` itself is
cheap, and ``import spinlin.studies.sweep`` in a worker process loads only what the sweep needs).
"""

from __future__ import annotations

import importlib
import os as _os
import sys as _sys

# One BLAS thread unless the user chose otherwise.  spinlin's matrices are at most a few dozen rows, so
# threads only cost, and OpenBLAS rounds differently with 1 and 2 threads (last digits of, e.g., log10 P):
# with one thread everywhere a table is the same bytes on every machine and in every sweep executor (dask
# workers run with one thread by default).  Only effective when spinlin is imported before numpy; the
# Makefile sets the same for `make report` and `make test`.
if "numpy" not in _sys.modules:
    for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        _os.environ.setdefault(_var, "1")

from ._version import __version__

#: public name -> module that defines it (relative to the package)
_EXPORTS = {
    # model
    "Vehicle": "model.vehicle", "load_toml": "model.vehicle", "dump_toml": "model.vehicle",
    "get_vehicle": "model.catalogue", "monospinner": "model.catalogue", "bernardes2023": "model.catalogue",
    "case1": "model.catalogue", "case2": "model.catalogue", "case3": "model.catalogue",
    "quat_from_axis_angle": "model.rotations", "load_reference_yaml": "model.reference_yaml",
    "Multicopter": "model.multicopter", "Propeller": "model.multicopter", "as_multicopter": "model.multicopter",
    "eccentric_quadrotor": "model.multicopter_catalogue",
    # analysis
    "solve_hover": "analysis.hover", "HoverSolution": "analysis.hover",
    "MulticopterHover": "analysis.multicopter_hover", "SpeedRatio": "analysis.multicopter_hover",
    "hover_family": "analysis.multicopter_family", "attitude_model": "analysis.multicopter_attitude",
    "hover_state": "analysis.frames", "from_cl": "analysis.frames",
    "linearize": "analysis.linearize", "discretize": "analysis.linearize", "LinearModel": "analysis.linearize",
    "pbh": "analysis.controllability", "analyze": "analysis.controllability",
    "reduced_tests": "analysis.controllability",
    "design_lqr": "analysis.lqr", "lqr_for_vehicle": "analysis.lqr", "LQRDesign": "analysis.lqr",
    "NoiseModel": "model.noise", "saturation_analysis": "analysis.saturation", "loop_margins": "analysis.margins",
    "kalman_gain": "analysis.estimation",
    # simulation
    "simulate": "sim.simulation", "SimOptions": "sim.simulation", "SimResult": "sim.simulation",
    "SensorModel": "model.noise", "ActuatorModel": "model.noise", "ExitStatus": "sim.simulation",
    "LQRController": "sim.controllers", "DiscreteLQRKalman": "sim.controllers", "MNVController": "sim.controllers",
    "make_controller": "sim.controllers.factory", "run_reference": "sim.reference_run",
    # errors
    "SpinlinError": "errors", "VehicleValidationError": "errors", "UnknownVehicleError": "errors",
    "NoHoverSolution": "errors", "NotStabilizableError": "errors",
    "InputError": "errors", "InfeasibleHover": "errors",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    """Load a public name from its module on first use (PEP 562)."""
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'spinlin' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
