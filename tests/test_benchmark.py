"""LQR-vs-MNV benchmark building blocks: batched controllers, wrappers, effort metering, statistics,
initial conditions and the scenario runner (issue #5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from spinlin.studies import benchmark as B
from spinlin.studies import scenarios as S
from spinlin.studies import stats
from spinlin.model.catalogue import bernardes2023
from spinlin.sim.controllers import LQRController, MNVController, attitude_only_model
from spinlin.sim.controllers.lqr_control import GroupedLQR
from spinlin.sim.controllers.mnv import GroupedMNV
from spinlin.sim.controllers.wrappers import EffortMeter, GoalFrameController, goal_frame_quaternion
from spinlin.analysis.lqr import design_lqr, design_model, lqr_for_vehicle
from spinlin.studies.perturb import PARAMETER_GROUPS, perturb_parameters
from spinlin.report import dumps_json
from spinlin.model.rotations import quat_from_axis_angle, quat_mul, quat_to_rotmat
from spinlin.sim.simulation import Disturbances, simulate


def _random_states(rng, n, h, tilt_max=2.0):
    return B.tilted_states(h, rng.uniform(0, tilt_max, n), rng.uniform(-np.pi, np.pi, n), rng.uniform(0.5, 1.5, n),
                           rng.uniform(0, 2 * np.pi, n))


# ---- batched controllers equal the per-controller laws ------------------------------------------
def test_grouped_mnv_equals_mnv_controller(bern, bern_hover, rng):
    """BernardesThesis (8.30), (8.32), (8.35)-(8.36), (9.6): one GroupedMNV call = G MNVController calls."""
    gains = [(0, 1.0, 0.7), (1, 1.0, 0.7), (1, 4.0, 6.0), (2, 0.5, 11.2)]
    per = 7
    y = _random_states(rng, per * len(gains), bern_hover, tilt_max=2.8)
    y[:, 10:13] += rng.normal(0, 3.0, (y.shape[0], 3))
    mb = np.array([0.3, -0.2, 1.0])
    grouped = GroupedMNV(bern, gains, per, m_bar=mb)
    cmd, st = grouped.command(0.0, y, grouped.initial_state(y.shape[0]))
    for g, (k, P, K) in enumerate(gains):
        c = MNVController(bern, kappa=k, P=P, K_p=K, m_bar=mb)
        sl = slice(g * per, (g + 1) * per)
        ref, rst = c.command(0.0, y[sl], c.initial_state(per))
        np.testing.assert_allclose(cmd[sl], ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(st["saturated"][sl], rst["saturated"])
    assert st["saturated"].any() and not st["saturated"].all()  # the sample exercises both branches


def test_grouped_lqr_equals_lqr_controllers(bern, bern_hover, rng):
    """Zhang2019 (44)-(45): attitude-only gains embedded with zero columns give the sub-model feedback."""
    model = design_model(bern, bern_hover)
    d_pos = design_lqr(model)
    sub = attitude_only_model(model)
    d_att = design_lqr(sub, np.diag([10.0, 10, 0, 0, 0]), np.eye(3))
    per = 5
    y = _random_states(rng, 2 * per, bern_hover, tilt_max=1.0)
    y[:, 0:3] += rng.normal(0, 0.5, (2 * per, 3))
    cmd, _ = GroupedLQR([d_att, d_pos], per).command(0.0, y, None)
    for g, d in enumerate((d_att, d_pos)):
        ref, _ = LQRController(d).command(0.0, y[g * per:(g + 1) * per], None)
        np.testing.assert_allclose(cmd[g * per:(g + 1) * per], ref, rtol=1e-12, atol=1e-13)


def test_grouped_controllers_reject_bad_input(bern):
    with pytest.raises(ValueError, match="per"):
        GroupedMNV(bern, [(1, 1.0, 0.7)], 0)
    with pytest.raises(ValueError, match="kappa"):
        GroupedMNV(bern, [(-1, 1.0, 0.7)], 2)
    with pytest.raises(ValueError, match="members"):
        GroupedMNV(bern, [(1, 1.0, 0.7)], 2).initial_state(3)
    with pytest.raises(ValueError, match="swashplateless"):
        GroupedMNV(bernardes2023().replace(kind="fixed-axis", n_P=[0, 0, 1.0]), [(1, 1.0, 0.7)], 2)


# ---- wrappers ----------------------------------------------------------------------------------
def test_goal_frame_quaternion_maps_goal_to_ez(rng):
    goals = list(rng.normal(size=(20, 3))) + [np.array([0, 0, 1.0]), np.array([0, 0, -1.0]), np.array([1.0, 0, 0])]
    for g in goals:
        R = quat_to_rotmat(goal_frame_quaternion(g))
        np.testing.assert_allclose(R @ (g / np.linalg.norm(g)), [0, 0, 1], atol=1e-12)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


def test_goal_frame_with_vertical_goal_is_the_inner_controller(bern, bern_hover, rng):
    d = lqr_for_vehicle(bern, hover=bern_hover)
    y = _random_states(rng, 6, bern_hover)
    a, _ = LQRController(d).command(0.0, y, None)
    b, _ = GoalFrameController(LQRController(d), np.array([0, 0, 1.0])).command(0.0, y, None)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)


def test_goal_frame_lqr_reaches_tilted_goal(bern, bern_hover):
    """The attitude-only LQR in the goal frame drives the body axis to a 20 deg goal (rotated-world argument)."""
    sub = attitude_only_model(design_model(bern, bern_hover))
    d = design_lqr(sub, np.diag([10.0, 10, 0, 0, 0]), np.eye(3))
    g = np.array([math.sin(math.radians(20)), 0.0, math.cos(math.radians(20))])
    x0 = B.tilted_states(bern_hover, [0.0], [0.0], [1.0], [0.3])
    r = simulate(bern, GoalFrameController(LQRController(d), g), x0, 3.0)
    n_end = quat_to_rotmat(r.x[0, -1, 6:10])[:, 2]
    assert math.degrees(math.acos(min(1.0, n_end @ g))) < 0.5


def test_effort_meter_integrates_exactly(bern):
    """int |f_c|^2 dt with |f_c| = k_f Omega^2 sin(alpha) (BernardesThesis (8.35)) on ZOH commands."""
    class Const:
        period, kind = 1e-3, "swashplateless"

        def __init__(self, cmd):
            self.cmd = np.asarray(cmd, float)

        def initial_state(self, n):
            return None

        def command(self, t, y, s):
            return np.tile(self.cmd, (y.shape[0], 1)), s

    om = math.sqrt(bern.weight / bern.k_f)
    for alpha in (0.1, 0.6):  # 0.6 rad > alpha_max = 30 deg: clamped like the actuator, counted at the limit
        m = EffortMeter(Const([alpha, 0.2, om]), bern, t_stop=0.5)
        st = m.initial_state(2)
        for k in range(1000):  # 1 s of commands; only the first 0.5 s count
            _, st = m.command(k * 1e-3, np.zeros((2, 14)), st)
        a = min(alpha, bern.alpha_max)
        np.testing.assert_allclose(m.effort, (bern.k_f * om**2 * math.sin(a)) ** 2 * 0.5, rtol=1e-12)
        np.testing.assert_allclose(m.t_limit, 0.5 if alpha > bern.alpha_max else 0.0, atol=1e-12)


def test_per_member_impulses_equal_separate_runs(bern, bern_hover):
    """Disturbances.impulses with an (N, 3) torque: member i sees exactly its own pulse."""
    x0 = np.tile(B.tilted_states(bern_hover, [0.0], [0.0], [1.0], [0.0]), (2, 1))
    tq = np.array([[5.0, 0.0, 0.0], [0.0, -12.0, 0.0]])
    c = MNVController(bern, kappa=1, P=1.0, K_p=0.7)
    both = simulate(bern, c, x0, 0.3, disturbances=Disturbances(impulses=((0.1, tq, 1e-3),)), rng=0)
    for i in range(2):
        one = simulate(bern, c, x0[:1], 0.3, disturbances=Disturbances(impulses=((0.1, tq[i], 1e-3),)), rng=0)
        np.testing.assert_array_equal(both.x[i], one.x[0])
    with pytest.raises(ValueError, match=r"\(2, 3\)"):
        simulate(bern, c, x0, 0.1, disturbances=Disturbances(impulses=((0.05, np.ones((3, 3)), 1e-3),)), rng=0)


# ---- statistics ----------------------------------------------------------------------------------
def test_wilson_interval_closed_form():
    """Wilson (1927) score interval: (p + z^2/2n ± z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)."""
    z = sps.norm.ppf(0.975)
    for k, n in ((7, 20), (0, 12), (12, 12), (33, 40)):
        p = k / n
        c = (p + z * z / (2 * n)) / (1 + z * z / n)
        h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        e = stats.proportion(np.r_[np.ones(k, bool), np.zeros(n - k, bool)])
        assert e.value == pytest.approx(p)
        assert e.low == pytest.approx(max(0.0, c - h), abs=1e-12)
        assert e.high == pytest.approx(min(1.0, c + h), abs=1e-12)


def test_median_interval_is_the_order_statistic_interval():
    """n = 20: the distribution-free 95 % interval for the median is (x_(6), x_(15)) (binomial(20, 1/2))."""
    x = np.arange(1.0, 21.0)[::-1] * 0.1
    e = stats.median(x)
    assert e.value == pytest.approx(1.05)
    assert (e.low, e.high) == (pytest.approx(0.6), pytest.approx(1.5))
    assert sps.binom.cdf(14, 20, 0.5) - sps.binom.cdf(5, 20, 0.5) >= 0.95  # coverage of (x_(6), x_(15))
    # never-settled runs (nan) count as +inf: 11 of 20 missing -> the median itself is unbounded
    e2 = stats.median(np.r_[np.arange(9.0), [np.nan] * 11])
    assert e2.value == math.inf and e2.high == math.inf


def test_mean_interval_student_t():
    x = np.array([1.0, 2.0, 4.0, 7.0])
    e = stats.mean(x)
    half = sps.t.ppf(0.975, 3) * x.std(ddof=1) / 2.0
    assert (e.low, e.high) == (pytest.approx(3.5 - half), pytest.approx(3.5 + half))
    with pytest.raises(ValueError, match="confidence"):
        stats.mean(x, confidence=1.5)


# ---- initial conditions and metrics --------------------------------------------------------------
def test_tilted_states_have_the_requested_tilt(bern_hover, mono_hover, rng):
    for h in (bern_hover, mono_hover):
        tilt = rng.uniform(0, 2.6, 10)
        x = B.tilted_states(h, tilt, rng.uniform(-3, 3, 10), np.full(10, 1.3), rng.uniform(0, 6, 10))
        np.testing.assert_allclose(B.attitude_error(h, x), tilt, atol=1e-12)
        np.testing.assert_allclose(x[:, 10:13], 1.3 * np.tile(h.omega_B, (10, 1)), rtol=1e-14)


def test_settling_time_cases():
    t = np.arange(0, 1.0001, 0.1)
    err = np.array([np.linspace(5, 0, 11), np.full(11, 1.0), np.r_[np.zeros(10), 3.0],
                    np.r_[np.zeros(5), np.nan, np.zeros(5)]])
    st = B.settling_time(t, err, 2.0)
    np.testing.assert_allclose(st[:2], [0.7, 0.0])
    assert math.isnan(st[2])
    assert st[3] == pytest.approx(0.6)  # a NaN sample counts as above the tolerance


def test_recovery_is_invariant_under_world_yaw(bern_hover):
    """The closed loops are invariant under a rotation of E about e_z (gravity is along e_z): rotating the
    tilt direction and the spin phase together gives the same attitude-error history (MNV and LQR)."""
    plant = B.PLANTS["complete"]
    d = 0.7
    x0 = B.tilted_states(bern_hover, [1.0, 1.0], [0.2, 0.2 + d], [1.2, 1.2], [0.4, 0.4 + d])
    R = quat_to_rotmat(quat_from_axis_angle(np.array([0, 0, 1.0]), d))
    np.testing.assert_allclose(quat_to_rotmat(x0[1, 6:10]), R @ quat_to_rotmat(x0[0, 6:10]), atol=1e-12)
    run = B.run_batch(plant, B.default_specs(), x0, 0.5)
    e = run.attitude_error()
    for s in B.default_specs():
        i = run.select(s.key)
        np.testing.assert_allclose(e[i[0]], e[i[1]], atol=1e-9)


def test_perturb_parameters_scales_only_the_named_group(bern):
    v0 = bern
    for g in PARAMETER_GROUPS:
        vs = perturb_parameters(v0, 30, 0.2, np.random.default_rng(3), (g,))
        for v in vs:
            # inertia group: principal moments (sorted) each within its factor (issue #11 "principal" rule)
            lam = np.linalg.eigvalsh(v.inertia) / np.linalg.eigvalsh(v0.inertia)
            f = {"mass": v.mass / v0.mass, "k_f": v.k_f / v0.k_f, "h_P": v.r_P[2] / v0.r_P[2],
                 "drag": v.K_d[0] / v0.K_d[0], "inertia": lam}
            for k, val in f.items():
                if k == g:
                    assert np.all((0.8 <= val) & (val <= 1.2))
                elif k == "inertia":
                    assert np.array_equal(v.inertia, v0.inertia)
                else:
                    assert val == pytest.approx(1.0, abs=1e-15)
        assert np.std([getattr(v, {"h_P": "r_P", "drag": "K_d"}.get(g, g)).__array__().ravel()[-1]
                       if g in ("h_P", "drag") else np.ravel(getattr(v, {"inertia": "inertia"}.get(g, g)))[0]
                       for v in vs]) > 0
    with pytest.raises(ValueError, match="groups"):
        perturb_parameters(v0, 2, 0.2, np.random.default_rng(0), ("speed",))


def test_pareto_front():
    x = np.array([1.0, 2.0, 3.0, 0.5, np.nan, 2.5])
    y = np.array([5.0, 1.0, 0.5, 9.0, 0.1, 2.0])
    assert list(S.pareto_front(x, y)) == [3, 0, 1, 2]


# ---- scenario runner ----------------------------------------------------------------------------
def test_run_scenarios_is_reproducible_and_validates():
    a = S.run_scenarios(["recovery", "disturbance"], "smoke", seed=5, plants=("complete", "monospinner"))
    b = S.run_scenarios(["recovery", "disturbance"], "smoke", seed=5, plants=("complete", "monospinner"))
    assert dumps_json(a) == dumps_json(b)
    keys = {(r["plant"], r["controller"]) for r in a["recovery"]["rows"]}
    assert ("monospinner", "lqr_pos") in keys and ("monospinner", "mnv_k1") not in keys  # MNV needs 3 inputs
    rows = [r for r in a["recovery"]["rows"] if r["success"]["n"] > 0]
    assert len(rows) >= 6
    for r in rows:
        e = r["success"]
        assert 0 <= e["low"] <= e["value"] <= e["high"] <= 1
    with pytest.raises(B.BenchmarkError, match="scenario"):
        S.run_scenarios(["nope"], "smoke")
    with pytest.raises(B.BenchmarkError, match="size"):
        S.run_scenarios(["recovery"], "huge")
    with pytest.raises(B.BenchmarkError, match="plant"):
        S.run_scenarios(["recovery"], "smoke", plants=("mars",))


def test_mnv_spin_error_threshold_is_90_degrees(bern_hover):
    """BernardesThesis (9.30): with a constant spin-angle error psi the MNV spiral converges for
    |psi| < 90 deg and diverges beyond (code gains, 45 deg start); this test checks the threshold only (the
    decay rate proportional to cos psi is asserted in test_reports_sim.py::test_sims_smoke_key_numbers)."""
    plant = B.PLANTS["complete"]
    spec = B.ControllerSpec("mnv_code", "MNV κ=0, code gains", "mnv", kappa=0, P=bernardes2023().weight,
                            K_p=0.5 / 0.083)
    psi = np.radians([60.0, 80.0, 100.0, 120.0])
    x0 = B.tilted_states(bern_hover, np.full(4, math.radians(45.0)), np.zeros(4), np.ones(4), np.zeros(4))
    run = B.run_batch(plant, [spec], x0, 3.0, psi=psi)
    final = np.degrees(run.attitude_error()[:, -1])
    assert final[0] < 10.0 and final[1] < 45.0  # |psi| < 90: converging (slower for 80 deg)
    assert final[2] > 45.0 and final[3] > 45.0  # |psi| > 90: diverging


def test_mnv_goal_from_axis_matches_goal_angles():
    """Bernardes2023 (54) m_bar = (n_bar + e_z)/|n_bar + e_z| equals (93)'s goal_mnv(theta1, theta2) for every
    Table 3 waypoint except the upside-down one, where (54) is undefined and the goal must be given."""
    from spinlin.model.attitude import goal_mnv

    for a, b in S.TABLE3:
        n = S._axis(a, b)
        if abs(b) == 180:
            with pytest.raises(B.BenchmarkError, match="upside down"):
                B._mnv_goal(np.array([0.0, 0.0, -1.0]))
            continue
        np.testing.assert_allclose(B._mnv_goal(n), goal_mnv(math.radians(a), math.radians(b)), atol=1e-15)


def test_body_axis_and_goal_axis(rng):
    """Bernardes2023 (89), (93): the body axis of q_z(th1) q_y(th2) is goal_axis(th1, th2), at the nutation
    angle tilt_angle(q) from e_z."""
    from spinlin.model.attitude import angle_between, body_axis, goal_axis, tilt_angle

    for th1, th2 in rng.uniform([-np.pi, 0.0], [np.pi, np.pi], (10, 2)):
        q = quat_mul(quat_from_axis_angle(np.array([0, 0, 1.0]), th1), quat_from_axis_angle(np.array([0, 1.0, 0]), th2))
        np.testing.assert_allclose(body_axis(q), goal_axis(th1, th2), atol=1e-14)
        assert angle_between(body_axis(q), np.array([0, 0, 1.0])) == pytest.approx(tilt_angle(q), abs=1e-7)


def test_plant_validation_names_field_value_rule():
    # InputError contract (spinlin.errors): "<what> field 'x' = value: rule"
    with pytest.raises(B.BenchmarkError, match=r"benchmark field 'Plant.dt' = -0.001: must be finite and > 0 s"):
        B.Plant("p", "p", dt=-1e-3)
    with pytest.raises(B.BenchmarkError, match=r"'Plant.ctrl_period' = 0.0015: must be a multiple of dt"):
        B.Plant("p", "p", ctrl_period=1.5e-3)
    with pytest.raises(B.BenchmarkError, match=r"'Plant.integrator' = 'rk45'"):
        B.Plant("p", "p", integrator="rk45")
    with pytest.raises(B.BenchmarkError, match=r"'Plant.direction_delay' = 2: must be 0 or 1"):
        B.Plant("p", "p", direction_delay=2)


def test_run_batch_flies_the_plant_numerics():
    # a plant's integrator, delay and control period reach the simulation (run_batch used to read only plant.dt)
    import dataclasses

    base = B.PLANTS["complete"]
    spec = [s for s in B.default_specs() if s.family == "mnv"][:1]
    h = base.hover()
    x0 = B.tilted_states(h, np.radians([20.0]), np.zeros(1), np.ones(1), np.zeros(1))
    rk4 = B.run_batch(base, spec, x0, 0.05)
    euler = B.run_batch(dataclasses.replace(base, integrator="euler"), spec, x0, 0.05)
    delayed = B.run_batch(dataclasses.replace(base, direction_delay=1), spec, x0, 0.05)
    d_euler = np.abs(euler.res.x - rk4.res.x).max()
    d_delay = np.abs(delayed.res.x - rk4.res.x).max()
    assert d_euler > 1e-9 and d_delay > 1e-9, (d_euler, d_delay)
    # and its controller period: 10 kHz control on a 0.1 ms plant differs from 1 kHz control on the same plant
    fine = dataclasses.replace(base, dt=1e-4)
    slow_ctrl = B.run_batch(fine, spec, x0, 0.05, record_every=100)
    fast_ctrl = B.run_batch(dataclasses.replace(fine, ctrl_period=1e-4), spec, x0, 0.05, record_every=100)
    np.testing.assert_allclose(slow_ctrl.res.t, fast_ctrl.res.t)
    assert np.abs(fast_ctrl.res.x - slow_ctrl.res.x).max() > 1e-9


def test_grouped_mnv_compiled_rows_equal_the_numpy_form(bern, bern_hover, rng):
    """The compiled GroupedMNV row loop = its numpy form (8.30), (8.32), (8.35)-(8.36), (9.6), for
    kappa 0, 1, 4, 9 (BernardesThesis Fig. 8.1) and a tilted goal; tolerance 1e-12 (rounding only)."""
    gains = [(0, 1.0, 0.7), (1, 1.0, 0.7), (4, 8.0, 2.8), (9, 32.0, 0.35)]
    per = 9
    y = _random_states(rng, per * len(gains), bern_hover, tilt_max=2.8)
    y[:, 10:13] += rng.normal(0, 3.0, (y.shape[0], 3))
    mb = np.array([0.3, -0.2, 1.0])
    g = GroupedMNV(bern, gains, per, m_bar=mb)
    cmd, st = g.command(0.0, y, g.initial_state(y.shape[0]))
    ref, rst = g._grouped_numpy(y, mb / np.linalg.norm(mb))
    np.testing.assert_allclose(cmd, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(st["saturated"], rst["saturated"])
    assert st["saturated"].any() and not st["saturated"].all()


def test_grouped_mnv_code_rotor_equals_reference_mnv(bern, bern_hover, rng):
    """SPEC §7 item 4: a GroupedMNV group with kappa = 0, P = m g, K_p = 0.5/h_P and the code's rotor rule
    is ReferenceMNV with its defaults (order 1, P = m g, K_p = 0.5) at the same period, saturated members
    included (there the code's rotor speed sqrt(|f|/k_f) differs from (9.6)); 1e-9 rad, 1e-9 rad/s."""
    from spinlin.model.vehicle import GRAVITY
    from spinlin.sim.controllers.mnv_reference import ReferenceMNV

    n = 40
    y = _random_states(rng, n, bern_hover, tilt_max=2.0)  # below ~115 deg: m . e_z well away from the 1e-5 cut
    y[:20] = _random_states(rng, 20, bern_hover, tilt_max=0.05)  # small errors: unsaturated
    y[20:, 10:13] += rng.normal(0, 3.0, (20, 3))
    ref = ReferenceMNV(bern, period=1e-3)
    want, wst = ref.command(0.0, y, ref.initial_state(n))
    g = GroupedMNV(bern, [(0, 1.0, 0.7), (0, bern.mass * GRAVITY, 0.5 / 0.083)], n, code_rotor=[False, True])
    got, st = g.command(0.0, np.vstack([y, y]), g.initial_state(2 * n))
    got = got[n:]
    np.testing.assert_allclose(got[:, [0, 2]], want[:, [0, 2]], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(np.exp(1j * got[:, 1]), np.exp(1j * want[:, 1]), atol=1e-9)  # beta modulo 2 pi
    np.testing.assert_array_equal(st["saturated"][n:], wst["saturated"])
    assert wst["saturated"].any() and not wst["saturated"].all()
    # the thesis rule (9.6) of the same gains caps the rotor at Omega / sqrt(cos alpha_max) when saturated
    thesis = GroupedMNV(bern, [(0, bern.mass * GRAVITY, 0.5 / 0.083)], n).command(0.0, y, None)[0]
    assert np.abs(thesis[wst["saturated"], 2] - want[wst["saturated"], 2]).max() > 10.0
