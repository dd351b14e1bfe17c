"""Closed-loop nonlinear simulation: the batched simulator, its compiled kernels and the controllers.

Imports :mod:`spinlin.model` and :mod:`spinlin.analysis` below it, nothing above.
"""
