"""Vehicle models: parameters, catalogue, design family, nonlinear dynamics, rotations, attitude.

The lowest layer of spinlin: it imports nothing above it (see ``tests/test_layers.py``).
"""
