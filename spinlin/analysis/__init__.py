"""Analysis of one vehicle: relaxed hover, frames, linearisation, controllability, LQR, estimation, saturation.

:mod:`spinlin.analysis.batch` runs the same pipeline vectorised over many vehicles.
Imports only :mod:`spinlin.model` below it.
"""
