"""Studies built on the simulator and the analysis: LQR-vs-MNV benchmark and scenarios, region of
attraction, design maps, the sweep runner and its point studies, perturbations, statistics.

Submodules are imported on demand (``import spinlin.studies.sweep`` does not load the others).
"""
