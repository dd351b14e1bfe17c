"""Checks written for the mutants that survived the seeded mutation sample of ``make mutation-sample``.

Each test names the behaviour a surviving mutant changed without any test failing (the mutant names
are in the closing note of issue #14); the numbers are known answers of constructed inputs or
agreement of two independent implementations (the compiled plant kernel and the numpy reference).
"""

from __future__ import annotations

import numpy as np
import pytest

from spinlin.analysis.frames import hover_state
from spinlin.model.rotations import quat_from_axis_angle
from spinlin.model.state import POSITION, QUATERNION, RATES, VELOCITY
from spinlin.sim.controllers import MNVController
from spinlin.sim.controllers.mnv import GroupedMNV
from spinlin.sim.simulation import Disturbances, ExitStatus, SensorModel, SimOptions, _exit_codes, simulate


# ---------------------------------------------------------------------------- simulation: exit codes
def test_exit_codes_of_constructed_states(mono_hover):
    """Exit status per member (SimOptions docstring): a member 60 m out along -x with exit_radius 50 m
    has left (|s| > r, whatever the sign of s); |omega| = 500 rad/s over max_rate 100 is over-spin; a NaN
    member diverged (and the finite ones are not confused by it)."""
    x = np.tile(hover_state(mono_hover, 0.0), (4, 1))
    x[:, POSITION] = 0.0
    x[1, POSITION] = (-60.0, 0.0, 0.0)
    x[2, RATES] = (0.0, 0.0, -500.0)
    x[3, VELOCITY.start] = np.nan
    codes = _exit_codes(x, SimOptions(exit_radius=50.0, max_rate=100.0))
    assert codes.tolist() == [ExitStatus.COMPLETED, ExitStatus.LEFT_RADIUS, ExitStatus.OVER_SPIN, ExitStatus.DIVERGED]
    assert _exit_codes(x[:3], SimOptions()).tolist() == [ExitStatus.COMPLETED] * 3  # None: no limits


# ---------------------------------------------------------------------------- simulation: backends
def test_kernel_equals_numpy_reference_code_numerics_with_early_exits(bern, bern_hover):
    """The numpy reference backend and the compiled kernel agree for the SPEC §7 numerics (Euler on
    the body velocity, mirrored gravity) with random torques and forces, five plant steps per control
    period, and members that stop inside a control period: one leaves a 1 m exit radius, one exceeds
    max_rate.  Same status, same stop time (the plant step of the exit), same states (1e-10)."""
    x0 = np.tile(hover_state(bern_hover, 0.0), (3, 1))
    x0[:, QUATERNION] = quat_from_axis_angle([1.0, 0.0, 0.0], np.radians(5.0))
    x0[1, VELOCITY] += (-23.2, 0.0, 0.0)  # leaves |s| = 1 m at 43.2 ms, mid control period
    x0[2, RATES] *= 1.3  # 1.3 |omega_bar| against max_rate 1.1 |omega_bar|: over-spin at the first step
    w_max = 1.1 * float(np.linalg.norm(hover_state(bern_hover, 0.0)[RATES]))
    opts = SimOptions(dt=2e-4, integrator="euler-body", gravity_mirror=True, exit_radius=1.0, max_rate=w_max)
    kw = dict(rng=5, sensor=SensorModel(sigma_rates=0.01), options=opts,
              disturbances=Disturbances(torque_sigma=0.02, force_sigma=0.05))
    ra = simulate(bern, MNVController(bern), x0, 0.2, backend="auto", **kw)
    rn = simulate(bern, MNVController(bern), x0, 0.2, backend="numpy", **kw)
    assert ra.status.tolist() == [ExitStatus.COMPLETED, ExitStatus.LEFT_RADIUS, ExitStatus.OVER_SPIN]
    assert ra.status.tolist() == rn.status.tolist()
    assert np.array_equal(ra.t_end, rn.t_end)
    assert ra.t_end.tolist() == pytest.approx([0.2, 0.0432, 2e-4], abs=1e-12)  # 43.2 ms: mid period
    both = np.isfinite(ra.x) & np.isfinite(rn.x)
    assert np.array_equal(np.isfinite(ra.x), np.isfinite(rn.x))
    assert np.abs(ra.x[both] - rn.x[both]).max() <= 1e-10


def test_gravity_mirror_and_torques_reach_the_numpy_backend(bern, bern_hover):
    """The numpy backend uses gravity_mirror and the disturbance torques (each changes the run; the
    mirror only matters off the upright attitude, so the run starts 20 deg tilted)."""
    x0 = hover_state(bern_hover, 0.0)
    x0[QUATERNION] = quat_from_axis_angle([1.0, 0.0, 0.0], np.radians(20.0))
    base = dict(rng=3, backend="numpy")
    plain = simulate(bern, MNVController(bern), x0, 0.05, options=SimOptions(integrator="euler-body"), **base)
    mirror = simulate(bern, MNVController(bern), x0, 0.05,
                      options=SimOptions(integrator="euler-body", gravity_mirror=True), **base)
    torque = simulate(bern, MNVController(bern), x0, 0.05, options=SimOptions(integrator="euler-body"),
                      disturbances=Disturbances(torque_sigma=0.05), **base)
    assert np.abs(mirror.x[0, -1, VELOCITY] - plain.x[0, -1, VELOCITY]).max() > 0.1  # 2 g for 50 ms ~ 1 m/s
    assert np.abs(torque.x[0, -1, RATES] - plain.x[0, -1, RATES]).max() > 1e-3


def test_as_arrays_keys(bern, bern_hover):
    """``SimResult.as_arrays`` is what ``simulate --out`` saves: these names are the file format."""
    r = simulate(bern, MNVController(bern), hover_state(bern_hover, 0.0), 0.01)
    a = r.as_arrays()
    assert sorted(a) == ["applied", "cmd", "n_control_steps", "saturation_count", "status", "t", "t_end", "x", "y"]
    assert a["applied"] is r.applied and a["cmd"] is r.cmd


# ---------------------------------------------------------------------------- controllers: GroupedMNV
def test_grouped_mnv_defaults_and_refusals(bern):
    """GroupedMNV takes MNVController's default period (1 kHz, Bernardes2023 Sec. 7) and the given
    Omega; it refuses empty gains, P = 0 and period = 0 with messages naming them."""
    g = GroupedMNV(bern, [(1, 5.0, 0.05)], per=1)
    assert g.period == MNVController(bern).period == 1e-3
    assert g.Omega == pytest.approx(bern.hover_rotor_speed, rel=1e-15)
    assert GroupedMNV(bern, [(1, 5.0, 0.05)], per=1, Omega=123.0).Omega == 123.0
    with pytest.raises(ValueError, match="GroupedMNV: gains is empty"):
        GroupedMNV(bern, [], per=1)
    with pytest.raises(ValueError, match=r"needs kappa >= 0, P > 0"):
        GroupedMNV(bern, [(1, 0.0, 0.05)], per=1)
    with pytest.raises(ValueError, match="period = 0"):
        GroupedMNV(bern, [(1, 5.0, 0.05)], per=1, period=0.0)


# ---------------------------------------------------------------------------- controllers: factory, EffortMeter
def test_mnv_factory_passes_the_goal(bern):
    """``mnv_controller(m_bar=...)`` flies the given goal middle normal vector (both laws)."""
    from spinlin.sim.controllers.factory import mnv_controller

    goal = np.array([0.0, 0.6, 0.8])
    for ref in (False, True):
        c = mnv_controller(bern, m_bar=goal, reference_code=ref)
        np.testing.assert_array_equal(c.goal(0.0), goal)
    np.testing.assert_array_equal(mnv_controller(bern).goal(0.0), [0.0, 0.0, 1.0])


def test_effort_meter_clips_the_rotor_speed_to_its_band(bern):
    """BernardesThesis (8.35) effort with the rotor speed held in the vehicle's band [0.8, 1.2] Omega_h
    (SPEC §2.1): a 1.5 Omega_h command counts as 1.2 Omega_h, 0.5 Omega_h as 0.8 Omega_h."""
    from spinlin.sim.controllers.wrappers import EffortMeter

    om = bern.hover_rotor_speed

    class Const:
        period, kind = 1e-3, "swashplateless"

        def __init__(self, cmd):
            self.cmd = np.asarray(cmd, float)

        def initial_state(self, n):
            return None

        def command(self, t, y, s):
            return np.tile(self.cmd, (y.shape[0], 1)), s

    for factor, held in ((1.5, 1.2), (0.5, 0.8)):
        m = EffortMeter(Const([0.1, 0.2, factor * om]), bern, t_stop=0.1)
        st = m.initial_state(1)
        for k in range(100):
            _, st = m.command(k * 1e-3, np.zeros((1, 14)), st)
        np.testing.assert_allclose(m.effort, (bern.k_f * (held * om) ** 2 * np.sin(0.1)) ** 2 * 0.1, rtol=1e-12)


# ---------------------------------------------------------------------------- analysis: saturation
def test_saturation_result_as_dict_fields(mono):
    """``SaturationResult.as_dict`` (the CLI's --json and the sweeps' records): every field under its name."""
    from spinlin.analysis.saturation import saturation_analysis

    r = saturation_analysis(mono)
    d = r.as_dict()
    assert sorted(d) == sorted(["vehicle", "dt", "noise", "sigma_u", "P_u", "thrust", "log_p", "log10_p",
                                "log10_p_parts", "limits", "closed_loop_spectral_radius"])
    np.testing.assert_array_equal(d["P_u"], r.P_u)
    assert d["limits"] == r.limits and d["log10_p"] == r.log10_p


def test_make_controller_solves_the_hover_only_when_not_given(mono):
    """``make_controller(name, v)`` designs about ``solve_hover(v)``; a given hover is used as given (the
    controller holds that very object; a hover of another vehicle is refused by linearize)."""
    from spinlin.analysis.hover import solve_hover
    from spinlin.errors import InputError
    from spinlin.sim.controllers.factory import make_controller

    own = make_controller("lqr", mono)
    given_hover = solve_hover(mono)
    given = make_controller("lqr", mono, given_hover)
    assert given.hover is given_hover and own.hover is not given_hover
    np.testing.assert_array_equal(own.design.K, given.design.K)
    with pytest.raises(InputError, match="not an equilibrium"):
        make_controller("lqr", mono, solve_hover(mono.replace(mass=1.05 * mono.mass)))


def test_stacked_controller_blocks_of_several_members(bern, bern_hover):
    """StackedController with blocks of 2 and 3 members: each block's rows are its controller's commands."""
    from spinlin.sim.controllers.wrappers import StackedController

    a, b = MNVController(bern, P=5.0), MNVController(bern, P=9.0)
    y = np.tile(hover_state(bern_hover, 0.0), (5, 1))
    y[:, QUATERNION] = [quat_from_axis_angle([1.0, 0.2 * i, 0.0], np.radians(10.0)) for i in range(5)]
    st = StackedController([(a, 2), (b, 3)])
    cmd, _ = st.command(0.0, y, st.initial_state(5))
    np.testing.assert_array_equal(cmd[:2], a.command(0.0, y[:2], a.initial_state(2))[0])
    np.testing.assert_array_equal(cmd[2:], b.command(0.0, y[2:], b.initial_state(3))[0])


def test_equator_ring_for_an_axis_along_x():
    """Hover start directions about n_P = e_x (the fallback basis): unit vectors at heights 0.03, 0.01,
    0.003 above the plane normal to the axis, 8 azimuths each."""
    from spinlin.analysis.hover import _equator_ring

    for axis in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])):
        d = _equator_ring(axis)
        assert d.shape == (24, 3)
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(d @ axis, np.repeat([0.03, 0.01, 0.003], 8), atol=1e-12)
        assert np.linalg.matrix_rank(d - np.outer(d @ axis, axis), tol=1e-9) == 2  # spread around the ring


def test_deviation_numpy_twin_equals_the_compiled_rows(mono_hover, monkeypatch):
    """The numpy fallback of ``grouped_deviation`` (used without numba) equals the compiled row loop:
    random states about two different hovers (Zhang2019 (32) deviation), 1e-12."""
    from spinlin.analysis.hover import solve_hover
    from spinlin.model.catalogue import monospinner
    from spinlin.sim.controllers import lqr_control as lc

    h2 = solve_hover(monospinner().replace(mass=0.22))
    hs = (mono_hover, h2)
    args = (np.stack([h.R_CB for h in hs]), np.stack([h.s_C for h in hs]), np.stack([h.v_C for h in hs]),
            np.array([h.omega_bar for h in hs]), np.array([h.thrust for h in hs]))
    rng = np.random.default_rng(4)
    y = np.tile(hover_state(mono_hover, 0.3), (6, 1)) + 0.05 * rng.standard_normal((6, 14))
    y[:, QUATERNION] /= np.linalg.norm(y[:, QUATERNION], axis=1, keepdims=True)
    s_ref = np.array([0.1, -0.2, 0.3])
    compiled = lc.grouped_deviation(*args, 3, y, s_ref)
    monkeypatch.setattr(lc, "_HAVE_NUMBA", False)
    fallback = lc.grouped_deviation(*args, 3, y, s_ref)
    assert np.abs(compiled).max() > 0.01  # a real deviation, not zeros
    np.testing.assert_allclose(fallback, compiled, rtol=0, atol=1e-12)


def test_position_lqr_design_passes_its_weights(mono, mono_hover):
    """``position_lqr_design(position=...)`` reaches the Zhang2019 Sec. 4 weights: Q on the positions."""
    from spinlin.sim.controllers.factory import position_lqr_design

    a = position_lqr_design(mono, mono_hover)
    b = position_lqr_design(mono, mono_hover, position=4.0)
    i = list(a.model.states).index("s_x")
    assert (a.Q[i, i], b.Q[i, i]) == (1.0, 4.0)  # Q = diag(position, ..., roll_pitch, ...)
    assert np.abs(b.K - a.K).max() > 1e-3 * np.abs(a.K).max()


def test_grouped_kalman_refuses_a_continuous_design(mono, mono_hover):
    """GroupedDiscreteLQRKalman needs designs with a sample time (Zhang2019 (47)-(49) are discrete)."""
    from spinlin.sim.controllers.factory import position_lqr_design
    from spinlin.sim.controllers.lqr_control import GroupedDiscreteLQRKalman

    with pytest.raises(ValueError, match="DiscreteLQRKalman needs a discrete design"):
        GroupedDiscreteLQRKalman([position_lqr_design(mono, mono_hover)], 1, {}, 0.1)


# ---------------------------------------------------------------------------- analysis: controllability, lqr
def test_distance_to_uncontrollability_known_answer():
    """Eising distance on a hand-solved pair: A = diag(-1, -3), B = [1, 1]^T.  ``_balance`` leaves A and
    scales B to |A|_2 = 3: B_b = (3/sqrt 2)[1, 1]^T, c^2 = 4.5.  By symmetry the minimiser is lambda = -2,
    where [lambda I - A, B_b] = [[-1, 0, c], [0, 1, c]] has sigma_min = 1; |[A_b B_b]|_2^2 is the largest
    eigenvalue of [[5.5, 4.5], [4.5, 13.5]], (19 + sqrt 145)/2.  Distance = 1 / sqrt((19 + sqrt 145)/2)."""
    from spinlin.analysis.controllability import distance_to_uncontrollability

    d, lam = distance_to_uncontrollability(np.diag([-1.0, -3.0]), np.array([[1.0], [1.0]]))
    assert d == pytest.approx(1.0 / np.sqrt((19.0 + np.sqrt(145.0)) / 2.0), rel=1e-10)  # 0.253830
    assert abs(lam - (-2.0)) < 1e-6


def test_lqr_for_vehicle_designs_about_the_given_hover(mono):
    """``lqr_for_vehicle(v, hover=h)`` linearises about that very hover (no second solve)."""
    from spinlin.analysis.hover import solve_hover
    from spinlin.analysis.lqr import lqr_for_vehicle

    h = solve_hover(mono)
    assert lqr_for_vehicle(mono, hover=h).model.hover is h


def test_spin_error_wrapper_passes_the_time(bern, bern_hover):
    """SpinErrorController hands the inner controller the true time: with a moving goal m_bar(t) the
    command at t = 0.5 s is the inner controller's at 0.5 s (not at another time)."""
    from spinlin.sim.controllers.wrappers import SpinErrorController

    goal = lambda t: np.array([np.sin(t), 0.0, np.cos(t)])  # noqa: E731
    inner = MNVController(bern, m_bar=goal)
    w = SpinErrorController(inner, psi=[0.0])
    y = hover_state(bern_hover, 0.0)[None, :]
    got = w.command(0.5, y, w.initial_state(1))[0]
    np.testing.assert_allclose(got, inner.command(0.5, y, inner.initial_state(1))[0], rtol=0, atol=1e-14)
    assert np.abs(got - inner.command(0.0, y, inner.initial_state(1))[0]).max() > 1e-6


def test_saturation_analysis_uses_the_given_hover(mono, mono_hover, monkeypatch):
    """``saturation_analysis(v, hover=h)`` designs about ``h``: no second hover solve (which would also
    hide a caller's hover)."""
    import spinlin.analysis.lqr as lqr_mod
    from spinlin.analysis.saturation import saturation_analysis

    ref = saturation_analysis(mono, hover=mono_hover)

    def no_solve(*a, **k):
        raise AssertionError("solve_hover called although a hover was given")

    monkeypatch.setattr(lqr_mod, "solve_hover", no_solve)
    assert saturation_analysis(mono, hover=mono_hover).log10_p == ref.log10_p


def test_position_lqr_design_passes_the_input_weight(mono, mono_hover):
    """``position_lqr_design(input_weight=...)`` is R of Zhang2019 Sec. 4 (R = input_weight, 1 by default)."""
    from spinlin.sim.controllers.factory import position_lqr_design

    assert np.asarray(position_lqr_design(mono, mono_hover).R).ravel().tolist() == [1.0]
    assert np.asarray(position_lqr_design(mono, mono_hover, input_weight=4.0).R).ravel().tolist() == [4.0]


def test_linear_model_state_units(mono, mono_hover):
    """``LinearModel.state_units`` (the CLI's A/B table headers): SI unit of every Zhang2019 (32) state."""
    from spinlin.analysis.linearize import linearize

    m = linearize(mono, mono_hover, reduced=False)
    units = dict(zip(m.states, m.state_units))
    assert [units[k] for k in ("s_x", "s_y", "s_z", "v_x", "v_z", "phi", "theta", "p", "r")] == [
        "m", "m", "m", "m/s", "m/s", "rad", "rad", "rad/s", "rad/s"]
