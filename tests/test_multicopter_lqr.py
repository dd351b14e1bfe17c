"""LQR on the reduced-attitude model (27) with the Mueller2016 weights and the yaw-rate fix (SPEC-multicopter §4.5)."""

import json

import numpy as np
import pytest
from multicopter_helpers import catalogue_hover

from spinlin import cli

from spinlin.analysis.multicopter_attitude import attitude_model
from spinlin.analysis.multicopter_lqr import mueller_costs, multicopter_lqr
from spinlin.errors import InputError


def _riccati_residual(model, S, Q, R):
    A, B = model.A, model.B
    return A.T @ S + S @ A - S @ B @ np.linalg.solve(R, B.T @ S) + Q


def test_paper_weights_two_opposing():
    # SPEC-multicopter §4.5: Q = diag(20, 20, 0, 0, 0) on (eta1, eta2, alpha1..3), R = I [N^-2]; one input for the
    # two-opposing case (§4.3).  The weights are checked through the Riccati equation with Q, R written here.
    m = attitude_model(*catalogue_hover("quadrotor-fail24"))
    lq = multicopter_lqr(m)
    Q, R = np.diag([20.0, 20.0, 0.0, 0.0, 0.0]), np.eye(1)
    res = _riccati_residual(m, lq.design.S, Q, R)
    assert np.max(np.abs(res)) <= 1e-8 * 20.0
    assert not lq.rate_fix and lq.rate_weight == 0.0 and lq.hurwitz
    # SPEC §10: the yaw-rate mode at -1.320 1/s is uncontrollable: the closed loop keeps it (half a unit of the
    # last printed digit)
    ev = lq.closed_loop_eigenvalues
    assert np.min(np.abs(ev - (-1.320))) <= 5e-4


def test_nominal_quadrotor_yaw_mode_needs_the_fix():
    # SPEC-multicopter §4.5: with zero rate weights the nominal quadrotor's yaw-rate integrator (eigenvalue 0, not
    # seen by the cost) stays at 0; the fix puts 1e-6 on the rates and the closed loop becomes Hurwitz
    m = attitude_model(*catalogue_hover("quadrotor"))
    paper = multicopter_lqr(m, fix=False)
    assert not paper.hurwitz and abs(paper.decay_rate) <= 1e-9
    lq = multicopter_lqr(m)
    assert lq.rate_fix and lq.rate_weight == 1e-6 and lq.hurwitz
    assert np.all(lq.closed_loop_eigenvalues.real < -1e-3)
    Q = np.diag([20.0, 20.0, 1e-6, 1e-6, 1e-6])
    assert np.max(np.abs(_riccati_residual(m, lq.design.S, Q, np.eye(3)))) <= 1e-8 * 20.0
    # the slow yaw mode scales with sqrt(q) (scalar Riccati of an integrator: lambda = -b sqrt(q/r)); the four
    # attitude modes stay within 1e-3 relative of the paper's design
    lq4 = multicopter_lqr(m, fix_weight=4e-6)
    assert lq4.closed_loop_eigenvalues[-1].real / lq.closed_loop_eigenvalues[-1].real == pytest.approx(2.0, rel=0.01)
    fast, fast0 = lq.closed_loop_eigenvalues[:4], paper.closed_loop_eigenvalues[:4]
    assert np.max(np.abs(fast - fast0) / np.abs(fast0)) <= 1e-3


@pytest.mark.parametrize("name", ["quadrotor-fail4", "bispinner"])
def test_paper_weights_stabilise_without_fix(name):
    # Mueller2016 Sec. 5.3 / 7: the same weights stabilise the failure cases and the (open-loop unstable) bispinner
    m = attitude_model(*catalogue_hover(name))
    lq = multicopter_lqr(m)
    assert not lq.rate_fix and lq.hurwitz and lq.decay_rate > 0.5
    nu = m.B.shape[1]
    assert np.allclose(np.diag(lq.design.Q), [20, 20, 0, 0, 0]) and np.allclose(lq.design.R, np.eye(nu))


def test_bad_weights_are_refused():
    m = attitude_model(*catalogue_hover("quadrotor-fail24"))
    with pytest.raises(InputError, match="eta"):
        mueller_costs(m, eta=-1.0)
    with pytest.raises(InputError, match="input_weight"):
        mueller_costs(m, input_weight=0.0)
    with pytest.raises(InputError, match="fix_weight"):
        multicopter_lqr(m, fix_weight=0.0)


def test_cli_lqr_multicopter(capsys):
    # `spinlin lqr VEHICLE --json` for a multicopter: the (27) design with the paper's weights; --dt refused in one line
    assert cli.main(["--json", "lqr", "quadrotor-fail24"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["model"] == "attitude" and d["Q_diag"] == [20.0, 20.0, 0.0, 0.0, 0.0] and d["R_diag"] == [1.0]
    assert not d["rate_fix"] and min(abs(complex(*e) - (-1.320)) for e in d["closed_loop_eigenvalues"]) <= 5e-4
    assert cli.main(["lqr", "quadrotor-fail24", "--dt", "0.001"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--dt" in err
