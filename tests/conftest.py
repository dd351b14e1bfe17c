"""Shared fixtures: headless matplotlib, catalogue vehicles and their hovers (computed once)."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as `import spinlin` does (numpy is imported first here)
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("SPINLIN_FIGURE_DPI", "40")  # the tests check that figures exist and are not blank, not pixels

import numpy as np
import pytest

from spinlin.model.catalogue import bernardes2023, monospinner
from spinlin.analysis.hover import solve_hover


@pytest.fixture(scope="session")
def mono():
    return monospinner()


@pytest.fixture(scope="session")
def mono_hover(mono):
    return solve_hover(mono)


@pytest.fixture(scope="session")
def bern():
    return bernardes2023()


@pytest.fixture(scope="session")
def bern_hover(bern):
    return solve_hover(bern)


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


@pytest.fixture
def mplcleanup():
    import matplotlib.pyplot as plt

    yield
    plt.close("all")
