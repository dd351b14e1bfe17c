"""Reference data shipped with spinlin (cross-validation only, SPEC §7)."""

from __future__ import annotations

from importlib import resources

import numpy as np

__all__ = ["REFERENCE_CSV_COLUMNS", "reference_csv_path", "load_reference_csv"]

REFERENCE_CSV_COLUMNS = ("t", "m_x", "m_y", "m_z", "w_x", "w_y", "w_z", "alpha", "beta", "rotor_speed")


def reference_csv_path():
    """Path of ``bernardes_code_tilt45.csv`` (the public reference simulator's 45° tilt run)."""
    return resources.files("spinlin").joinpath("data/bernardes_code_tilt45.csv")


def load_reference_csv() -> np.ndarray:
    """The reference trajectory as an array (T, 10) with columns :data:`REFERENCE_CSV_COLUMNS`
    (t [s], m in E [-], omega^B [rad/s], alpha [rad], beta [rad], rotor speed [rad/s])."""
    with resources.as_file(reference_csv_path()) as p:
        return np.loadtxt(p, delimiter=",", skiprows=1)
