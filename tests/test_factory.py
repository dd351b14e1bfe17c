"""One controller factory, one noise source, one tilted-state builder, one input-error hierarchy.

The CLI (``spinlin simulate``), the benchmark and the design maps must fly the same controllers
(:mod:`spinlin.sim.controllers.factory`), draw the same SPEC §5 noise (:class:`NoiseModel`,
:meth:`NoiseModel.sensor` / :meth:`NoiseModel.actuator`) and build tilted initial states the same way
(:mod:`spinlin.analysis.frames`).
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from spinlin.analysis.estimation import measured_states
from spinlin.analysis.frames import hover_state, horizontal_axis, initial_state, tilt_attitude, tilted_states
from spinlin.analysis.lqr import lqr_for_vehicle
from spinlin.analysis.saturation import MEASURED_STATES, NoiseModel
from spinlin.errors import InputError, SpinlinError, VehicleValidationError
from spinlin.model.attitude import spin_axis_tilt, tilt_angle
from spinlin.model.rotations import quat_from_axis_angle
from spinlin.model.state import QUATERNION, RATES
from spinlin.sim.controllers import DiscreteLQRKalman, LQRController, MNVController
from spinlin.sim.controllers import factory as F
from spinlin.sim.metrics import at_limit_fraction
from spinlin.sim.simulation import simulate
from spinlin.studies import benchmark as B
from spinlin.studies.roa import ROAInputError


# --------------------------------------------------------------------------- controller factory
def test_make_controller_kinds(mono, mono_hover, bern, bern_hover):
    c = F.make_controller("lqr", mono, mono_hover)
    assert isinstance(c, LQRController) and c.period == F.CONTROL_PERIOD
    np.testing.assert_array_equal(c.design.K, lqr_for_vehicle(mono, hover=mono_hover).K)
    c = F.make_controller("lqr-discrete", mono, mono_hover)
    assert isinstance(c, DiscreteLQRKalman) and c.period == F.CONTROL_PERIOD
    np.testing.assert_array_equal(c.design.K, lqr_for_vehicle(mono, dt=1e-3, hover=mono_hover).K)
    c = F.make_controller("lqr-attitude", mono, mono_hover)
    assert c.design.model.states == F.ATTITUDE_STATES + ("f_P",)  # the motor state stays (tau_mot > 0)
    c = F.make_controller("mnv", bern, kappa=0)
    assert isinstance(c, MNVController) and (c.kappa, c.P, c.K_p) == (0, 1.0, 0.7)
    c = F.make_controller("mnv", bern, reference_code=True, period=1e-4)
    assert c.reference_code and c.kappa == 0 and c.period == 1e-4
    with pytest.raises(ValueError, match="must be one of"):
        F.make_controller("pid", mono, mono_hover)
    with pytest.raises(ValueError, match="swashplateless"):
        F.make_controller("mnv", mono)


def test_benchmark_flies_the_factory_controllers(bern, bern_hover):
    """``spinlin simulate --controller lqr|lqr-attitude|mnv`` and the benchmark specs are the same laws."""
    plant = B.PLANTS["complete"]
    specs = {s.key: s for s in B.default_specs()}
    att = B.build_controller(specs["lqr_att"], plant)
    pos = B.build_controller(specs["lqr_pos"], plant)
    np.testing.assert_array_equal(att.design.K, F.make_controller("lqr-attitude", bern, bern_hover).design.K)
    np.testing.assert_array_equal(pos.design.K, F.make_controller("lqr", bern, bern_hover).design.K)
    for key, kappa in (("mnv_k0", 0), ("mnv_k1", 1)):
        m = B.build_controller(specs[key], plant)
        f = F.make_controller("mnv", bern, kappa=kappa)
        assert (m.kappa, m.P, m.K_p, m.period) == (f.kappa, f.P, f.K_p, f.period)
    assert B.THESIS_GAINS == F.MNV_GAINS == {"P": MNVController.P, "K_p": MNVController.K_p}


def test_grouped_lqr_kalman_matches_single(mono, mono_hover):
    d = F.position_lqr_design(mono, mono_hover, dt=1e-3)
    g = F.grouped_lqr_kalman([d, d], 3, NoiseModel())
    s = F.discrete_lqr_kalman(d, NoiseModel())
    np.testing.assert_array_equal(g.K_fs[1], s.K_f)


# --------------------------------------------------------------------------- noise
def test_noise_model_is_the_one_source():
    n = NoiseModel()
    assert (n.sigma_position, n.sigma_attitude, n.sigma_rates, n.sigma_motor, n.sigma_actuator) == \
        (1e-3, math.radians(0.5), 0.02, 0.01, 0.1)  # SPEC §5
    ms = n.meas_sigma()
    assert tuple(ms) == MEASURED_STATES
    assert ms["s_y"] == 1e-3 and ms["theta"] == n.sigma_attitude and ms["r"] == 0.02 and ms["f_P"] == 0.01
    assert n.meas_sigma(("phi", "q")) == {"phi": n.sigma_attitude, "q": 0.02}
    assert n.scaled(3.0).as_dict() == {k: 3.0 * v for k, v in n.as_dict().items()}
    s = n.sensor(spin_error=0.1)
    assert (s.sigma_position, s.sigma_velocity, s.sigma_attitude, s.sigma_rates, s.sigma_motor, s.spin_error) == \
        (1e-3, 0.0, n.sigma_attitude, 0.02, 0.01, 0.1)
    a = n.actuator(direction_delay=1)
    assert (a.sigma, a.direction_delay, a.saturate) == (0.1, 1, True)
    with pytest.raises(ValueError, match="no measurement noise"):
        n.meas_sigma(("v_x",))


def test_lqr_discrete_filter_uses_measured_states(mono, mono_hover):
    c = F.make_controller("lqr-discrete", mono, mono_hover, noise=NoiseModel(sigma_motor=0.05))
    assert set(c.meas_sigma) == set(measured_states(c.design.model))
    assert c.meas_sigma["f_P"] == 0.05


# --------------------------------------------------------------------------- tilted states
def test_one_tilt_builder(bern_hover):
    h = bern_hover
    # the benchmark's tilt towards azimuth 0 is the CLI's tilt_deg about e_y
    x_b = tilted_states(h, [math.radians(20.0)], [0.0], [1.0], [0.0])[0]
    x_c = initial_state(h, tilt_deg=20.0)
    np.testing.assert_allclose(x_b, x_c, atol=1e-15)
    np.testing.assert_allclose(horizontal_axis([0.0, math.pi / 2]), [[0, 1, 0], [-1, 0, 0]], atol=1e-16)
    x = tilt_attitude(hover_state(h), 0.3, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(x[QUATERNION], quat_from_axis_angle([1, 0, 0], 0.3), atol=1e-15)
    # spin factor and phase
    x = tilted_states(h, np.zeros(2), np.zeros(2), [0.5, 2.0], [0.0, 1.0])
    np.testing.assert_allclose(x[:, RATES], np.outer([0.5, 2.0], h.omega_B))
    np.testing.assert_allclose(x[1], hover_state(h, 1.0 / h.omega_bar) * np.r_[np.ones(10), 2, 2, 2, 1])


def test_initial_state_rejects_bad_keys(bern_hover):
    with pytest.raises(InputError, match="unknown key"):
        initial_state(bern_hover, tilt=3.0)
    with pytest.raises(InputError, match="x or y"):
        initial_state(bern_hover, tilt_deg=3.0, tilt_axis="z")


def test_spin_axis_tilt(mono_hover):
    q = quat_from_axis_angle([0.0, 1.0, 0.0], np.array([0.0, 0.2, -0.4]))
    np.testing.assert_allclose(spin_axis_tilt(np.array([0.0, 0.0, 1.0]), q), tilt_angle(q), atol=1e-15)
    x = hover_state(mono_hover, np.linspace(0.0, 1.0, 5))
    np.testing.assert_allclose(spin_axis_tilt(mono_hover.n_a_B, x[:, QUATERNION]), 0.0, atol=1e-7)


def test_at_limit_fraction(mono, mono_hover):
    ctrl = F.make_controller("lqr", mono, mono_hover)
    x0 = initial_state(mono_hover, roll_deg=25.0)
    r = simulate(mono, ctrl, x0, 0.2)
    frac = at_limit_fraction(mono, r, ctrl)
    assert 0.0 < frac < 1.0  # a 25 deg roll error drives the thrust to its limits for a while
    # the LQR does not clamp itself, so the records on a limit are the simulator's own saturation count
    # (records at every control instant; observed 149 of 200 periods)
    assert frac == r.saturation_count[0] / r.n_control_steps
    r1 = simulate(mono, ctrl, initial_state(mono_hover), 0.1)
    assert at_limit_fraction(mono, r1, ctrl) == 0.0


def test_at_limit_fraction_swashplateless(bern, bern_hover):
    # MNV clamps alpha and the rotor speed itself and reports those clamps as saturation_flags: the records
    # on a limit equal the simulator's count of saturated periods (a 120 deg tilt saturates at the start)
    ctrl = F.make_controller("mnv", bern, bern_hover)
    r = simulate(bern, ctrl, initial_state(bern_hover, tilt_deg=120.0), 0.5)
    frac = at_limit_fraction(bern, r, ctrl)
    assert frac > 0.0
    assert frac == r.saturation_count[0] / r.n_control_steps


# --------------------------------------------------------------------------- errors
@pytest.mark.parametrize("cls,what", [(VehicleValidationError, "vehicle"), (ROAInputError, "ROA input"),
                                      (B.BenchmarkError, "benchmark"), (InputError, "input")])
def test_input_error_hierarchy(cls, what):
    e = cls("x", 1.5, "must be > 2")
    assert isinstance(e, InputError) and isinstance(e, SpinlinError) and isinstance(e, ValueError)
    assert str(e) == f"{what} field 'x' = 1.5: must be > 2"
    assert (e.field, e.value, e.rule) == ("x", 1.5, "must be > 2")
    e2 = pickle.loads(pickle.dumps(e))
    assert type(e2) is cls and str(e2) == str(e)


def test_long_values_are_shortened():
    assert len(str(ROAInputError("K", "k" * 500, "r"))) < 240
    # every InputError is bounded (issue #10: a 2-million-element TOML array gave a 10 MB message)
    msg = str(VehicleValidationError("name", "k" * 500, "r"))
    assert len(msg) < 240 and msg.startswith("vehicle field 'name' = 'kkk") and msg.endswith(": r")


def test_benchmark_errors_name_field():
    with pytest.raises(B.BenchmarkError) as ei:
        B.ControllerSpec("a", "a", "pid")
    assert ei.value.field == "ControllerSpec.family" and ei.value.value == "pid"
    with pytest.raises(B.BenchmarkError, match="upside down") as ei:
        B.build_controller(B.default_specs()[0], B.PLANTS["complete"], goal=np.array([0.0, 0.0, -1.0]))
    assert ei.value.field == "goal"
