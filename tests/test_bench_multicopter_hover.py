"""analyses/bench_multicopter_hover.py (issue #13 benchmark): the vectorised Newton of the symmetric rule agrees with
solve_multicopter_hover per vehicle, and bad options are one line.  No timing is asserted."""

import numpy as np
import pytest
from analysis_helpers import load_analysis

from spinlin.analysis.multicopter_hover import solve_multicopter_hover


@pytest.fixture(scope="module")
def bench():
    return load_analysis("bench_multicopter_hover")


def test_vectorised_symmetric_agrees_with_the_solver(bench):
    # issue #13 brief: the batched Newton agrees with the loop to 1e-10 (relative); +-1 % draws make every member a
    # different vehicle (the draws move the speeds by ~0.5 %, far above the tolerance)
    vs = bench.perturbed_spinners(4, 5)
    sp, w = bench.vectorised_symmetric(vs)
    ref = [solve_multicopter_hover(v, "symmetric") for v in vs]
    for k, h in enumerate(ref):
        assert np.allclose(sp[k], h.rotor_speeds, rtol=1e-10, atol=0)
        assert np.linalg.norm(w[k] - h.omega_B) <= 1e-10 * np.linalg.norm(h.omega_B)
    assert np.ptp(sp[:, 0]) / sp[0, 0] > 1e-3  # the members differ


def test_bad_option_one_line(bench, capsys):
    assert bench.main(["--batch", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--batch" in err[0]
