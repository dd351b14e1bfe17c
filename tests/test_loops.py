"""The four loops of the Fig. 7 Monte Carlo (issue #11 §2): measured states, steady-state Kalman
(Zhang2019 (46)-(50)), Kalman with process noise Q_w, and the multi-rate Kalman filter of the
experiment (Zhang2019 Sec. 7: pose at 50 Hz, rates and motor force at 1 kHz).

Fast and seeded; the expected values come from hand-written recursions in this file, from
python-control (``dlqe`` through ``kalman_gain``) or from the code before the loop option existed.
"""

from __future__ import annotations

import numpy as np
import pytest

from spinlin.analysis.estimation import kalman_gain, measured_states, periodic_kalman_gains
from spinlin.analysis.frames import hover_state
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.saturation import NoiseModel
from spinlin.errors import InputError
from spinlin.model.design import design_vehicle
from spinlin.model.state import POSITION, QUATERNION, RATES
from spinlin.sim.controllers import GroupedDiscreteLQRKalman, GroupedLQR
from spinlin.sim.controllers.estimators import GroupedDiscreteLQRMeasured, GroupedMultirateLQRKalman, multirate_pattern
from spinlin.sim.controllers.factory import position_lqr_design
from spinlin.sim.simulation import SimOptions, simulate
from spinlin.studies import design_maps as dm
from spinlin.studies.sweep_records import SweepMismatchError

CHOSEN = (-0.32, -0.03)  # Zhang2019 Sec. 5.2.3
NOISE = NoiseModel()
DT = 1e-3


@pytest.fixture(scope="module")
def designs():
    """Discrete designs (ZOH at 1 kHz, Zhang2019 (46)) at the chosen and one other design point."""
    out = []
    for x, y in (CHOSEN, (-0.25, 0.0)):
        v = design_vehicle(x, y)
        out.append((v, position_lqr_design(v, solve_hover(v), dt=DT)))
    return out


@pytest.fixture(scope="module")
def multirate_filters(designs):
    """Periodic gains of the 50 Hz pose / 1 kHz rates pattern for both designs (computed once)."""
    meas = measured_states(designs[0][1].model)
    pat = multirate_pattern(designs[0][1].model, 20)
    return [periodic_kalman_gains(d.model, NOISE.meas_sigma(meas), NOISE.sigma_actuator, pat) for _, d in designs]


def _scaled(P, Pref):
    d = np.sqrt(np.diag(Pref))
    return np.max(np.abs(P - Pref) / np.outer(d, d))


# ---------------------------------------------------------------------------- periodic Kalman gains
def test_periodic_gains_of_period_one_are_the_steady_state_filter(designs):
    """Pattern of period 1 (every measured state every step): the periodic filter is the steady-state
    filter of Zhang2019 (49).  Its covariance solves the DARE (residual computed here, scaled by
    sqrt(P_ii P_jj): 1e-11; observed 9e-14) and its gain equals kalman_gain's (python-control dlqe)
    to 1e-8 of max |K_f| (observed 3.5e-10: dlqe's own DARE residual is 2e-10 at this design, so
    the brief's 1e-10 cannot be asserted against it)."""
    m = designs[0][1].model
    meas = measured_states(m)
    sig = NOISE.meas_sigma(meas)
    K, C, P = kalman_gain(m, np.array(list(sig.values())), NOISE.sigma_actuator, meas)
    pk = periodic_kalman_gains(m, sig, NOISE.sigma_actuator, [meas])
    assert pk.period == 1 and pk.spectral_radius < 1
    R = np.diag(np.array(list(sig.values())) ** 2)
    Q = m.B @ m.B.T * NOISE.sigma_actuator ** 2
    Pp = pk.P_prior[0]
    dare = m.A @ (Pp - Pp @ C.T @ np.linalg.solve(C @ Pp @ C.T + R, C @ Pp)) @ m.A.T + Q  # Zhang2019 (49)
    assert _scaled(dare, Pp) < 1e-11
    assert np.max(np.abs(pk.gains[0] - K)) < 1e-8 * np.max(np.abs(K))


def test_periodic_covariance_recursion_is_periodic(designs, multirate_filters):
    """Pose every 20th step: the returned a-priori covariances P_j and gains K_j are those of the
    time-varying Kalman recursion (standard form, written here) started from P_0, and the recursion
    returns to P_0 after one period (scaled 1e-9); the error monodromy is stable."""
    m = designs[0][1].model
    pk = multirate_filters[0]
    sig = NOISE.meas_sigma(measured_states(m))
    Q = m.B @ m.B.T * NOISE.sigma_actuator ** 2
    P = pk.P_prior[0]
    Phi = np.eye(m.n_states)
    assert len(pk.pattern) == 20 and pk.pattern[0] == measured_states(m)
    assert all(ph == ("p", "q", "r", "f_P") for ph in pk.pattern[1:])
    for j, ph in enumerate(pk.pattern):
        assert _scaled(pk.P_prior[j], P) < 1e-9, j
        C = np.eye(m.n_states)[[m.index(s) for s in ph]]
        R = np.diag([sig[s] ** 2 for s in ph])
        K = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        np.testing.assert_allclose(pk.gains[j], K, rtol=0, atol=1e-9 * np.max(np.abs(K)))
        P = m.A @ (P - K @ C @ P) @ m.A.T + Q
        Phi = m.A @ (np.eye(m.n_states) - K @ C) @ Phi
    assert _scaled(P, pk.P_prior[0]) < 1e-9
    rho = np.max(np.abs(np.linalg.eigvals(Phi)))
    assert rho < 1 and rho == pytest.approx(pk.spectral_radius, rel=1e-6)


def test_periodic_gains_refuse_bad_input_and_non_convergence(designs):
    m = designs[0][1].model
    sig = NOISE.meas_sigma(measured_states(m))
    with pytest.raises(InputError, match="max_periods.*did not converge"):
        periodic_kalman_gains(m, sig, 0.1, [measured_states(m)], max_periods=3)
    with pytest.raises(InputError, match="pattern"):
        periodic_kalman_gains(m, sig, 0.1, [("s_x", "psi")])
    with pytest.raises(InputError, match="pattern"):
        periodic_kalman_gains(m, sig, 0.1, [])
    with pytest.raises(InputError, match="meas_sigma"):
        periodic_kalman_gains(m, {"p": 0.02}, 0.1, [("p", "q")])


# ---------------------------------------------------------------------------- controllers
def test_measured_loop_on_noise_free_plant_is_state_feedback(designs):
    """Loop (a) without noise: u = -K z with z the exact deviation is the state feedback (44)-(46) of
    GroupedLQR flying the same discrete gain (each of two designs on its own hover, 2 vehicles each);
    trajectories equal to 1e-12 m."""
    vs = [v for v, _ in designs]
    ds = [d for _, d in designs]
    x0 = np.vstack([np.tile(hover_state(d.model.hover, 0.0), (2, 1)) for d in ds])
    x0[:, POSITION] += [0.05, -0.03, 0.02]
    x0[:, RATES] *= 1.02
    plants = [vs[0]] * 2 + [vs[1]] * 2
    opts = SimOptions(dt=DT, record_every=10)
    r = simulate(plants, GroupedDiscreteLQRMeasured(ds, 2), x0, 0.3, options=opts)
    for g in range(2):
        ref = simulate([vs[g]] * 2, GroupedLQR([ds[g]], 2, period=DT), x0[2 * g:2 * g + 2], 0.3, options=opts)
        np.testing.assert_allclose(r.x[2 * g:2 * g + 2], ref.x, rtol=0, atol=1e-12)
    assert np.abs(r.x[:, -1, POSITION] - r.x[:, 0, POSITION]).max() > 1e-3  # the loop moved the vehicles


def test_multirate_controller_ignores_pose_between_updates(designs, multirate_filters):
    """Pose updates on the control steps k = 0, 20, 40, ... (phase counter in the state, not from t):
    a different pose measurement at step 1 leaves the command and the estimate unchanged (exactly);
    at step 0 and step 20 it changes them."""
    _, d = designs[0]
    ctrl = GroupedMultirateLQRKalman([d], 1, NOISE.meas_sigma(measured_states(d.model)), NOISE.sigma_actuator,
                                     filters=multirate_filters[:1])
    y = hover_state(d.model.hover, 0.0)[None].copy()
    y[:, RATES] += 0.01
    y_pose = y.copy()
    y_pose[:, POSITION] += [0.3, -0.2, 0.1]
    y_pose[:, QUATERNION] = [np.cos(0.05), np.sin(0.05), 0.0, 0.0]  # roll 0.1 rad

    def run(k_pose):
        st = ctrl.initial_state(1)
        cmds = []
        for k in range(21):
            c, st = ctrl.command(0.0, y_pose if k == k_pose else y, st)  # t = 0 always: phase from the state
            cmds.append(c.copy())
        return np.array(cmds), st

    base, st = run(-1)
    assert st["k"] == 21
    one, _ = run(1)
    np.testing.assert_array_equal(one, base)
    zero, _ = run(0)
    assert np.abs(zero[0] - base[0]).max() > 1e-3
    twenty, _ = run(20)
    np.testing.assert_array_equal(twenty[:20], base[:20])
    assert np.abs(twenty[20] - base[20]).max() > 1e-3


def test_grouped_multirate_equals_separate_controllers(designs, multirate_filters):
    """Two multi-rate designs in one batch give exactly the trajectories of two separate runs (seeded noise)."""
    vs = [v for v, _ in designs]
    ds = [d for _, d in designs]
    sig = NOISE.meas_sigma(measured_states(ds[0].model))
    x0 = np.vstack([np.tile(hover_state(d.model.hover, 0.0), (2, 1)) for d in ds])
    kw = dict(sensor=NOISE.sensor(), actuator=NOISE.actuator(), options=SimOptions(dt=DT, record_every=50))
    g = GroupedMultirateLQRKalman(ds, 2, sig, NOISE.sigma_actuator, filters=multirate_filters)
    r = simulate([vs[0]] * 2 + [vs[1]] * 2, g, x0, 0.2,
                 rng=[np.random.default_rng(1), np.random.default_rng(2)], **kw)
    for i in range(2):
        one = GroupedMultirateLQRKalman([ds[i]], 2, sig, NOISE.sigma_actuator, filters=multirate_filters[i:i + 1])
        ri = simulate([vs[i]] * 2, one, x0[2 * i:2 * i + 2], 0.2, rng=[np.random.default_rng(i + 1)], **kw)
        np.testing.assert_array_equal(r.x[2 * i:2 * i + 2], ri.x)


def test_process_noise_filter_is_designed_with_Qw(designs):
    """Loop (c): the filter gain is kalman_gain's with Q_w = q^2 I (q = 1e-3 per step, SI units); it
    trusts the measurements more than (49) (larger position gain); Q_w = 0 gives (49) back (1e-9 of
    max |K_f|, observed 9e-11: dlqe with G = I and B Q B^T instead of G = B)."""
    _, d = designs[0]
    m = d.model
    meas = measured_states(m)
    sig = NOISE.meas_sigma(meas)
    g0 = GroupedDiscreteLQRKalman([d], 1, sig, NOISE.sigma_actuator)
    gq = GroupedDiscreteLQRKalman([d], 1, sig, NOISE.sigma_actuator, process_noise=1e-3)
    gz = GroupedDiscreteLQRKalman([d], 1, sig, NOISE.sigma_actuator, process_noise=0.0)
    K_ref, _, _ = kalman_gain(m, np.array(list(sig.values())), NOISE.sigma_actuator, meas,
                              process_cov=1e-6 * np.eye(m.n_states))
    np.testing.assert_allclose(gq.K_fs[0], K_ref, rtol=0, atol=1e-12 * np.abs(K_ref).max())
    i, j = m.index("s_x"), meas.index("s_x")
    assert gq.K_fs[0][i, j] > 2 * g0.K_fs[0][i, j]
    np.testing.assert_allclose(gz.K_fs[0], g0.K_fs[0], rtol=0, atol=1e-9 * np.abs(g0.K_fs[0]).max())
    with pytest.raises(InputError, match="process_noise"):
        GroupedDiscreteLQRKalman([d], 1, sig, NOISE.sigma_actuator, process_noise=[1e-3, 1e-3])


# ---------------------------------------------------------------------------- Monte Carlo option
@pytest.fixture(scope="module")
def chosen_omega():
    return solve_hover(design_vehicle(*CHOSEN)).omega_B.tolist()


def test_kalman_loop_results_unchanged(chosen_omega):
    """The default loop is the loop of before the option (values recorded with the code of commit
    3bfeff6: chosen design, grid index 3, seed 2019, 30 vehicles, 3 s, 10 %), and loop='kalman' is it."""
    kw = dict(n_vehicles=30, duration=3.0, perturbation=0.10)
    a = dm.montecarlo_chunk([CHOSEN[0]], [CHOSEN[1]], [3], [chosen_omega], 2019, **kw)
    b = dm.montecarlo_chunk([CHOSEN[0]], [CHOSEN[1]], [3], [chosen_omega], 2019, loop="kalman", **kw)
    assert a == b
    assert a["failures"] == [0]
    assert a["median_final_distance"][0] == pytest.approx(0.22704410529721547, rel=1e-9)


def test_loops_fly_differently_on_the_same_draws(chosen_omega):
    """The option reaches the simulation: on the same draws (seed, index) the four loops end at
    different median distances, and a multi-rate chunk of two points equals the two points alone."""
    kw = dict(n_vehicles=3, duration=0.3, perturbation=0.05)
    med = {}
    for loop in ("measured", "kalman", "process_noise", "multirate"):
        r = dm.montecarlo_chunk([CHOSEN[0]], [CHOSEN[1]], [0], [chosen_omega], 5, loop=loop, **kw)
        assert r["status"] == ["ok"], loop
        med[loop] = r["median_final_distance"][0]
    assert len(set(med.values())) == 4, med
    r = dm.montecarlo_chunk([CHOSEN[0]] * 2, [CHOSEN[1]] * 2, [0, 4], [chosen_omega] * 2, 5, loop="measured", **kw)
    one = dm.montecarlo_chunk([CHOSEN[0]], [CHOSEN[1]], [4], [chosen_omega], 5, loop="measured", **kw)
    # equal to round-off: the batch's size changes numpy's stacked-matmul kernel (numpy 2.4: last digit)
    np.testing.assert_allclose(r["median_final_distance"], [med["measured"], one["median_final_distance"][0]],
                               rtol=1e-12, atol=0)


def test_loop_option_changes_the_sweep_fingerprint(chosen_omega, tmp_path):
    """The loop is a sweep-point option: resuming a 'kalman' sweep directory as 'measured' (or with
    another process noise) is refused; as 'kalman' it is accepted.  The sweep's point function flies
    the loop of the point (equal to montecarlo_chunk with that loop, index 0)."""
    kw = dict(n_vehicles=2, duration=0.05, out_dir=tmp_path / "lv")
    a = dm.montecarlo_levels(*CHOSEN, chosen_omega, [0.05], **kw)
    dm.montecarlo_levels(*CHOSEN, chosen_omega, [0.05], resume=True, loop="kalman", **kw)
    with pytest.raises(SweepMismatchError):
        dm.montecarlo_levels(*CHOSEN, chosen_omega, [0.05], resume=True, loop="measured", **kw)
    kw["out_dir"] = tmp_path / "m"
    m = dm.montecarlo_levels(*CHOSEN, chosen_omega, [0.05], loop="measured", **kw)
    direct = dm.montecarlo_chunk([CHOSEN[0]], [CHOSEN[1]], [0], [chosen_omega], 0, n_vehicles=2, duration=0.05,
                                 perturbation=0.05, loop="measured")
    assert m[0]["median_final_distance"] == direct["median_final_distance"][0] != a[0]["median_final_distance"]
    kw["out_dir"] = tmp_path / "pn"
    dm.montecarlo_levels(*CHOSEN, chosen_omega, [0.0], loop="process_noise", process_noise=1e-3, **kw)
    with pytest.raises(SweepMismatchError):
        dm.montecarlo_levels(*CHOSEN, chosen_omega, [0.0], resume=True, loop="process_noise", process_noise=1e-4, **kw)


def test_invalid_loop_options_are_refused(chosen_omega):
    """An unknown loop name, a process noise on a loop without one, a process noise of the wrong shape
    and a pose period < 1 raise InputError naming the option (before any simulation; never recorded
    as a point without a filter)."""
    args = ([CHOSEN[0]], [CHOSEN[1]], [0], [chosen_omega], 1)
    kw = dict(n_vehicles=1, duration=0.01)
    with pytest.raises(InputError, match="'loop'") as e:
        dm.montecarlo_chunk(*args, loop="lqg", **kw)
    assert e.value.field == "loop"
    with pytest.raises(InputError, match="'loop'"):
        dm.montecarlo_levels(*CHOSEN, chosen_omega, [0.0], loop="Kalman", **kw)
    with pytest.raises(InputError, match="'process_noise'"):
        dm.montecarlo_chunk(*args, loop="kalman", process_noise=1e-3, **kw)
    with pytest.raises(InputError, match="'process_noise'"):
        dm.montecarlo_chunk(*args, loop="process_noise", process_noise=[1e-3, 1e-3], **kw)
    with pytest.raises(InputError, match="'pose_every'"):
        dm.montecarlo_chunk(*args, loop="multirate", pose_every=0, **kw)


def test_process_noise_choice_rule():
    """Fewest failures; ties -> the smallest q; points without a filter (None / -1) never win."""
    qs = [1e-6, 1e-5, 1e-4, 1e-3]
    assert dm.choose_process_noise(qs, [5, 3, 3, 4]) == 1e-5
    assert dm.choose_process_noise(qs, [None, 9, -1, 9]) == 1e-5
    assert dm.choose_process_noise(qs, [None, None, -1, None]) is None
    assert dm.choose_process_noise(qs[::-1], [2, 2, 7, 7]) == 1e-4
    assert dm.CALIBRATION_SEED != 2019  # not the map's seed (analyses/zhang2019_design_maps.py)


def test_calibrate_process_noise_small(chosen_omega):
    """The calibration runs the 'kalman' baseline and every q on the same draws and applies the rule."""
    cal = dm.calibrate_process_noise(*CHOSEN, chosen_omega, [1e-4, 1e-2], n_vehicles=2, duration=0.05,
                                     perturbation=0.05)
    assert list(cal.qs) == [1e-4, 1e-2] and cal.status == ("ok", "ok") and cal.baseline["status"] == "ok"
    assert cal.chosen_q == dm.choose_process_noise(cal.qs, cal.failures)
    assert cal.seed == dm.CALIBRATION_SEED and cal.n_vehicles == 2
    assert len(set(cal.median_final_distance.tolist() + [cal.baseline["median_final_distance"]])) == 3


def test_memoised_designs_fly_as_fresh_ones(chosen_omega):
    """The per-process memo of the nominal design and filter (design_maps._mc_design) changes nothing:
    a multi-rate chunk flown on memoised designs equals the same chunk after the memo is cleared, and a
    second size reuses the first's filter object (the memo is hit)."""
    kw = dict(n_vehicles=3, duration=0.3)
    dm._mc_design_cached.cache_clear()
    a = dm.montecarlo_chunk([CHOSEN[0]], [CHOSEN[1]], [0], [chosen_omega], 5, loop="multirate", perturbation=0.05, **kw)
    hits = dm._mc_design_cached.cache_info().hits
    b = dm.montecarlo_chunk([CHOSEN[0]], [CHOSEN[1]], [0], [chosen_omega], 5, loop="multirate", perturbation=0.10, **kw)
    assert dm._mc_design_cached.cache_info().hits == hits + 1
    dm._mc_design_cached.cache_clear()
    b2 = dm.montecarlo_chunk([CHOSEN[0]], [CHOSEN[1]], [0], [chosen_omega], 5, loop="multirate", perturbation=0.10, **kw)
    assert b == b2 and a != b
    a2 = dm.montecarlo_chunk([CHOSEN[0]], [CHOSEN[1]], [0], [chosen_omega], 5, loop="multirate", perturbation=0.05, **kw)
    assert a == a2
