"""LQR synthesis (Zhang2019 Sec. 4 (42)-(45), (46); SPEC §5).

The weights are rebuilt here from the text of Zhang2019 Sec. 4 (positions 1, roll and pitch 10,
input 1, others 0) and the Riccati equations are solved independently with
``scipy.linalg.solve_continuous_are`` / ``solve_discrete_are``.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import linear_sum_assignment

from spinlin.model.catalogue import bernardes2023, case2, monospinner
from spinlin.errors import NotStabilizableError
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.linearize import discretize, linearize
from spinlin.analysis.lqr import design_lqr, lqr_for_vehicle, zhang_costs


def zhang_Q_R(model):
    """Zhang2019 Sec. 4 weights, built here from the state names (58)."""
    q = {"s_x": 1.0, "s_y": 1.0, "s_z": 1.0, "phi": 10.0, "theta": 10.0}
    return np.diag([q.get(s, 0.0) for s in model.states]), np.eye(model.B.shape[1])


def care_residual(A, B, Q, R, S):
    """|A^T S + S A - S B R^-1 B^T S + Q| relative to the sum of the norms of its terms."""
    G = S @ B @ np.linalg.solve(R, B.T @ S)
    res = A.T @ S + S @ A - G + Q
    return np.linalg.norm(res) / (2 * np.linalg.norm(A.T @ S) + np.linalg.norm(G) + np.linalg.norm(Q))


def match_err(a, b):
    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    r, c = linear_sum_assignment(cost)
    return cost[r, c].max()


@pytest.fixture(scope="module")
def mono_design():
    v = monospinner()
    return v, lqr_for_vehicle(v)


def test_design_model_is_motor_augmented_reduced(mono_design):
    """Zhang2019 (43)/(58): the monospinner LQR is designed on (s, v, phi, theta, p, q, r, f_P), u = f_com - f_bar,
    with the Sec. 4 weights."""
    v, d = mono_design
    assert d.model.states == ("s_x", "s_y", "s_z", "v_x", "v_y", "v_z", "phi", "theta", "p", "q", "r", "f_P")
    assert d.model.inputs == ("f_com",) and d.model.motor and d.model.reduced and d.dt is None
    Q, R = zhang_Q_R(d.model)
    np.testing.assert_array_equal(d.Q, Q)
    np.testing.assert_array_equal(d.R, R)
    Qz, Rz = zhang_costs(d.model)
    np.testing.assert_array_equal(Qz, Q)
    np.testing.assert_array_equal(Rz, R)


def test_continuous_lqr_monospinner(mono_design):
    """Zhang2019 (44): u = -K x stabilises (43): max Re eig(A - B K) <= -0.5 1/s (observed -0.93);
    K = R^-1 B^T P with P from scipy's CARE solver (1e-8 relative); the returned S solves the CARE
    (residual <= 1e-8 relative); two designs are identical (bitwise)."""
    v, d = mono_design
    A, B = d.model.A, d.model.B
    Q, R = zhang_Q_R(d.model)
    ev = np.linalg.eigvals(A - B @ d.K)
    assert ev.real.max() <= -0.5
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(d.closed_loop_eigenvalues), rtol=1e-8)
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K_ref = np.linalg.solve(R, B.T @ P)
    assert np.linalg.norm(d.K - K_ref) <= 1e-8 * np.linalg.norm(K_ref)
    assert np.linalg.norm(d.S - P) <= 1e-8 * np.linalg.norm(P)
    assert care_residual(A, B, Q, R, d.S) <= 1e-8
    np.testing.assert_allclose(d.S, d.S.T, rtol=0, atol=1e-10 * np.abs(d.S).max())
    assert np.linalg.eigvalsh(0.5 * (d.S + d.S.T)).min() >= -1e-9 * np.abs(d.S).max()  # S >= 0
    d2 = lqr_for_vehicle(v)
    np.testing.assert_array_equal(d2.K, d.K)
    np.testing.assert_array_equal(d2.S, d.S)


def test_discrete_lqr_1khz(mono_design):
    """Zhang2019 (46): ZOH at 1 kHz, discrete LQR with the same weights: max |eig(A_d - B_d K_d)|
    <= 1 - 5e-4 (observed 0.99907); K_d from scipy's DARE solver (1e-8 relative)."""
    v, dc = mono_design
    dd = lqr_for_vehicle(v, dt=1e-3)
    assert dd.dt == 1e-3
    Ad, Bd = dd.model.A, dd.model.B
    Q, R = zhang_Q_R(dd.model)
    assert np.abs(np.linalg.eigvals(Ad - Bd @ dd.K)).max() <= 1 - 5e-4
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K_ref = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    assert np.linalg.norm(dd.K - K_ref) <= 1e-8 * np.linalg.norm(K_ref)
    # the discrete model is the ZOH of the continuous design model (expm of the augmented matrix, 1e-12)
    n, m = dc.model.B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = dc.model.A, dc.model.B
    E = scipy.linalg.expm(M * 1e-3)
    np.testing.assert_allclose(Ad, E[:n, :n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(Bd, E[:n, n:], rtol=0, atol=1e-12)


def test_discrete_tends_to_continuous(mono_design):
    """As dt -> 0 the discrete LQR (per-step weights Q, R; a common 1/dt factor does not change the
    gain) tends to the continuous one at first order: e(dt) = |K_d - K_c| / |K_c| for dt = 1e-2, 1e-3,
    1e-4 drops by 10 per decade within [8, 12.5] (observed 9.9), e(dt)/dt in [5, 30] 1/s (observed 14);
    the continuous equivalents log(z)/dt of the closed-loop eigenvalues approach those of A - B K_c:
    the max pairing error drops by >= 30 per decade (observed 100: second order, 4.3e-3, 4.3e-5,
    4.3e-7 1/s) and is <= 1e-6 max|lambda| at dt = 1e-4 s."""
    v, dc = mono_design
    lam_c = dc.closed_loop_eigenvalues
    errs, eig_errs = [], []
    for dt in (1e-2, 1e-3, 1e-4):
        dd = lqr_for_vehicle(v, dt=dt)
        errs.append(np.linalg.norm(dd.K - dc.K) / np.linalg.norm(dc.K))
        lam_eq = np.log(np.linalg.eigvals(dd.model.A - dd.model.B @ dd.K).astype(complex)) / dt
        np.testing.assert_allclose(np.sort_complex(lam_eq), np.sort_complex(dd.continuous_equivalent_eigenvalues),
                                   rtol=1e-8)
        eig_errs.append(match_err(lam_eq, lam_c))
    errs, eig_errs = np.array(errs), np.array(eig_errs)
    ratios = errs[:-1] / errs[1:]
    assert np.all((ratios >= 8) & (ratios <= 12.5)), ratios
    assert np.all((errs / np.array([1e-2, 1e-3, 1e-4]) >= 5) & (errs / np.array([1e-2, 1e-3, 1e-4]) <= 30))
    assert np.all(eig_errs[:-1] / eig_errs[1:] >= 30), eig_errs
    assert eig_errs[-1] <= 1e-6 * np.abs(lam_c).max()


def test_bernardes2023_lqr():
    """SPEC §5 / §4: bernardes2023 reduced 11-state model, 3 inputs (thrust vector in C): the LQR with
    the Sec. 4 weights stabilises it (max Re <= -0.5 1/s, observed -1.09) and solves the CARE (1e-8)."""
    v = bernardes2023()
    d = lqr_for_vehicle(v)
    assert d.model.n_states == 11 and not d.model.motor and d.model.reduced
    assert d.K.shape == (3, 11)
    A, B = d.model.A, d.model.B
    Q, R = zhang_Q_R(d.model)
    assert np.linalg.eigvals(A - B @ d.K).real.max() <= -0.5
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    assert np.linalg.norm(d.K - np.linalg.solve(R, B.T @ P)) <= 1e-8 * np.linalg.norm(d.K)
    assert care_residual(A, B, Q, R, d.S) <= 1e-8


@pytest.mark.parametrize("params", [
    dict(Phi=1.0e-3, Theta=3.0e-3, l=0.15, J=8e-5, K=8e-5, kappa=0.016, f_bar=2.1),  # catalogue default
    dict(Phi=2.0e-3, Theta=2.0e-3, l=0.10, J=5e-5, K=1e-4, kappa=0.02, f_bar=1.5),   # sphere-like
])
def test_case2_refused(params):
    """Zhang2019 App. B2: case 2 is not stabilisable; the LQR refuses with NotStabilizableError whose
    .modes are +-omega_bar i (1e-8 relative) and whose message names them (4 significant digits)."""
    v = case2(**params)
    h = solve_hover(v)
    w = h.omega_bar
    with pytest.raises(NotStabilizableError) as exc:
        lqr_for_vehicle(v, hover=h)
    modes = np.array(exc.value.modes, dtype=complex)
    assert len(modes) == 2
    np.testing.assert_allclose(np.sort(modes.imag), [-w, w], rtol=1e-8)
    assert np.all(np.abs(modes.real) <= 1e-8 * w)
    msg = str(exc.value)
    assert "not stabilisable" in msg
    assert f"{-w:+.4g}j" in msg and f"{w:+.4g}j" in msg
    # the same refusal for the discrete design: the uncontrollable pair maps to exp(+-i omega dt), |z| = 1
    with pytest.raises(NotStabilizableError) as exc_d:
        lqr_for_vehicle(v, dt=1e-3, hover=h)
    z = np.array(exc_d.value.modes, dtype=complex)
    np.testing.assert_allclose(np.sort(np.angle(z)), [-w * 1e-3, w * 1e-3], rtol=1e-8)
    np.testing.assert_allclose(np.abs(z), 1.0, rtol=0, atol=1e-9)


def test_full_model_refused(mono_design):
    """Zhang2019 Sec. 3.2.1: the full 12-state model is not stabilisable; design_lqr refuses it and
    names the mode 0 (|lambda| <= 1e-9 |A|)."""
    v, d = mono_design
    full = linearize(v, d.model.hover)
    with pytest.raises(NotStabilizableError) as exc:
        design_lqr(full)
    assert any(abs(complex(l)) <= 1e-9 * np.linalg.norm(full.A, 2) for l in exc.value.modes)
    with pytest.raises(NotStabilizableError):
        design_lqr(discretize(full, 1e-3))


# ----------------------------------------------------------------------------- non-default weights
def test_zhang_costs_non_default_weights(mono_design):
    """zhang_costs(position, roll_pitch, input_weight): Q = diag(position on s_x, s_y, s_z, roll_pitch on
    phi, theta, 0 elsewhere), R = input_weight I (Zhang2019 Sec. 4 form), checked entry by entry against
    the state names (exact), on the monospinner (12 states, 1 input) and bernardes2023 (11, 3)."""
    models = [mono_design[1].model, lqr_for_vehicle(bernardes2023()).model]
    for model in models:
        Q, R = zhang_costs(model, position=2.5, roll_pitch=40.0, input_weight=0.3)
        want = {"s_x": 2.5, "s_y": 2.5, "s_z": 2.5, "phi": 40.0, "theta": 40.0}
        np.testing.assert_array_equal(Q, np.diag([want.get(s, 0.0) for s in model.states]))
        np.testing.assert_array_equal(R, 0.3 * np.eye(model.B.shape[1]))


def _care_gain(model, Q, R):
    """K = R^-1 B^T P with P from scipy's CARE solver (independent of spinlin.analysis.lqr)."""
    P = scipy.linalg.solve_continuous_are(model.A, model.B, Q, R)
    return np.linalg.solve(R, model.B.T @ P), P


def test_heavier_weights_move_the_lqr_gain_the_expected_way(mono_design):
    """Non-default weights reach the gain (Zhang2019 (44)), and move it the expected way:

    * design_lqr with zhang_costs(...) equals the CARE gain of Q, R built here (1e-8 relative);
    * scaling Q and R together leaves K unchanged (the CARE solution scales, R^-1 B^T P does not): the
      weights (c, 10 c, c) give the default gain (1e-8 relative);
    * heavier roll/pitch weight (10 -> 100): the Riccati matrix grows in the Loewner order (P_100 - P_10
      >= 0, min eigenvalue >= -1e-9 |P|: monotonicity of the CARE in Q) and the feedback on phi, theta grows
      (|K[:, phi, theta]| up by > 1.5x; observed 1.9x);
    * heavier input weight (1 -> 100): a gentler controller, |K| down by > 2x (observed 2.9x) and the
      slowest closed-loop pole slower (max Re eig -0.93 -> -0.42 1/s).
    """
    model = mono_design[1].model
    ip = [model.index("phi"), model.index("theta")]
    K = {}
    for pos, rp, r in ((1.0, 10.0, 1.0), (1.0, 100.0, 1.0), (1.0, 10.0, 100.0), (7.0, 70.0, 7.0)):
        Q, R = zhang_costs(model, position=pos, roll_pitch=rp, input_weight=r)
        d = design_lqr(model, Q, R)
        Qh = np.diag([{"s_x": pos, "s_y": pos, "s_z": pos, "phi": rp, "theta": rp}.get(s, 0.0) for s in model.states])
        K_ref, P_ref = _care_gain(model, Qh, r * np.eye(model.B.shape[1]))
        assert np.linalg.norm(d.K - K_ref) <= 1e-8 * np.linalg.norm(K_ref)
        K[(pos, rp, r)] = (d.K, P_ref, np.linalg.eigvals(model.A - model.B @ d.K).real.max())
    K0, P0, e0 = K[(1.0, 10.0, 1.0)]
    assert np.linalg.norm(K[(7.0, 70.0, 7.0)][0] - K0) <= 1e-8 * np.linalg.norm(K0)
    K_rp, P_rp, _ = K[(1.0, 100.0, 1.0)]
    assert np.linalg.eigvalsh(0.5 * ((P_rp - P0) + (P_rp - P0).T)).min() >= -1e-9 * np.abs(P_rp).max()
    assert np.linalg.norm(K_rp[:, ip]) > 1.5 * np.linalg.norm(K0[:, ip])
    K_r, _, e_r = K[(1.0, 10.0, 100.0)]
    assert np.linalg.norm(K_r) < np.linalg.norm(K0) / 2.0
    assert e_r > e0
    assert e_r < 0  # still stabilising


def test_lqr_design_as_dict_round_trips_its_fields(mono):
    # The CLI's `lqr --json` payload: every field of the design, JSON-serialisable, in the model's order
    import json

    from spinlin.analysis.lqr import lqr_for_vehicle

    for dt in (None, 1e-3):
        d = lqr_for_vehicle(mono, dt=dt)
        out = json.loads(json.dumps(d.as_dict()))
        np.testing.assert_array_equal(np.array(out["K"]), d.K)
        ev = np.array([complex(re, im) for re, im in out["closed_loop_eigenvalues"]])
        np.testing.assert_array_equal(ev, d.closed_loop_eigenvalues.astype(complex))
        assert out["states"] == list(d.model.states) and out["inputs"] == list(d.model.inputs)
        assert out.get("dt") == dt and (("dt" in out) == (dt is not None))
