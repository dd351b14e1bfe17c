"""Zhang2019 Sec. 6-7 study: Euler (1,2,3) angles, the measured-hover fit, and integral action on the height.

* ``euler123_from_quat`` against rotations built from known angles and against scipy's extrinsic
  ``xyz`` Euler angles (Zhang2019 Figs. 8-9: "standard Euler sequence (1,2,3) angles from the E-frame
  to the B-frame", R^BE = R_x(phi) R_y(theta) R_z(psi) with the passive rotations (18)-(20)).
* The as-flown fit reproduces (62)-(63); the inertia alone cannot (omega . (omega x I omega) = 0); the
  hover sensitivity to the mass follows the exact scaling omega ~ sqrt(m), f ~ m.
* A constant thrust-model error (plant 2 % heavier than the model): the LQR + Kalman loop (46)-(50)
  settles at the offset of the closed-form steady state; with the height integral the offset vanishes.
* The integral controller with a plain design is the loop (46)-(50) itself; a reference step applied
  after the filter does not kick the thrust like a step fed through the filter's measurement.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spinlin.analysis.frames import hover_state
from spinlin.analysis.hover import solve_hover
from spinlin.model.catalogue import monospinner
from spinlin.model.dynamics import ModelParams, body_angular_acceleration
from spinlin.model.noise import NoiseModel
from spinlin.model.rotations import euler123_from_quat, quat_from_axis_angle, quat_mul
from spinlin.model.vehicle import GRAVITY
from spinlin.sim.controllers.factory import discrete_lqr_kalman, position_lqr_design
from spinlin.sim.controllers.integral import IntegralLQRKalman, integral_lqr_kalman
from spinlin.sim.controllers.lqr_control import LQRController
from spinlin.sim.controllers.wrappers import ReferenceController, StackedController, step_reference
from spinlin.sim.simulation import SimOptions, simulate
from spinlin.studies import experiment_flights as fl
from spinlin.studies import experiments as ex

EX, EY, EZ = np.eye(3)


# ------------------------------------------------------------------ Euler (1,2,3) E -> B
def test_euler123_single_axis_rotations():
    # a body turned actively by a about x (y, z) has roll (pitch, yaw) a: R^BE = R_x(a) passive, Zhang2019 (18)
    for axis, k in ((EX, 0), (EY, 1), (EZ, 2)):
        for a in (-1.2, 0.3, 1.0):
            want = np.zeros(3)
            want[k] = a
            np.testing.assert_allclose(euler123_from_quat(quat_from_axis_angle(axis, a)), want, atol=1e-12)


def test_euler123_composed_and_batched_against_scipy():
    phi, theta, psi = 0.4, -0.7, 2.5
    q = quat_mul(quat_from_axis_angle(EZ, psi), quat_mul(quat_from_axis_angle(EY, theta), quat_from_axis_angle(EX, phi)))
    np.testing.assert_allclose(euler123_from_quat(q), [phi, theta, psi], atol=1e-12)
    rng = np.random.default_rng(11)
    qs = rng.standard_normal((50, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    # scipy: extrinsic x-y-z angles of the active rotation R^EB = R_z R_y R_x (quaternion scalar last)
    ref = Rotation.from_quat(qs[:, [1, 2, 3, 0]]).as_euler("xyz")
    got = euler123_from_quat(qs.reshape(5, 10, 4))
    assert got.shape == (5, 10, 3)
    np.testing.assert_allclose(got.reshape(50, 3), ref, atol=1e-10)


# ------------------------------------------------------------------ measured hover (62)-(63)
@pytest.fixture(scope="module")
def nominal():
    v = monospinner()
    return v, solve_hover(v)


@pytest.fixture(scope="module")
def as_flown_fit(nominal):
    return ex.fit_hover(nominal[0])


def test_as_flown_vehicle_hovers_at_the_measured_rates(as_flown_fit):
    fit = as_flown_fit
    assert fit.success and fit.within_bounds and np.max(np.abs(fit.delta)) <= ex.FIT_BOUND
    v = fit.vehicle
    h = solve_hover(v)  # no guess: the default branch is the measured one
    np.testing.assert_allclose(h.omega_B, [6.9, -1.2, 24.8], atol=1e-6)  # Zhang2019 (62)
    assert abs(h.thrust - 2.12) <= 0.005  # (63), printed to 0.01 N
    # independent check of the equilibrium: d omega/dt = 0 at (62) with the thrust (11)
    w = np.array([6.9, -1.2, 24.8])
    f = v.mass * GRAVITY * np.linalg.norm(w) / w[2]
    assert np.max(np.abs(body_angular_acceleration(ModelParams.from_vehicle(v), w, f, v.n_P))) < 1e-8
    # the smallest change: the nominal vehicle does not hover there, the fit moves parameters by ~1 scale
    assert 0.5 < fit.distance < 3.0


def test_inertia_alone_cannot_explain_the_measured_hover(nominal):
    # omega . (omega x I omega) = 0: the inertia moves only 2 of the 3 equations (12)
    fit = ex.fit_hover(nominal[0], ("I_xx", "I_yy", "I_zz", "I_xy", "I_xz", "I_yz"))
    assert fit.rank == 2 and not fit.success and fit.unconstrained_residual > 1e-4
    # the drag alone needs a negative coefficient (unique solution of 3 equations in 3 unknowns)
    fit = ex.fit_hover(nominal[0], ("K_d_x", "K_d_y", "K_d_z"))
    values = fit.values
    assert fit.rank == 3 and not fit.success and np.min(values) < 0


def test_mass_sensitivity_is_the_sqrt_scaling(nominal):
    # every torque of (12) scales with f ~ m and every rate term with omega^2: omega ~ sqrt(m), f ~ m,
    # direction of n_a unchanged.  Per scale s of the mass: d omega = omega s / (2 m), d f = f s / m.
    v, h = nominal
    s = ex.hover_parameters(v)["mass"].scale
    row = ex.hover_sensitivities(v, ["mass"])[0]
    np.testing.assert_allclose(row[:3], h.omega_B * s / (2 * v.mass), rtol=1e-5)
    assert row[3] == pytest.approx(h.thrust * s / v.mass, rel=1e-6)
    assert abs(row[5]) < 1e-6 and abs(row[6]) < 1e-6  # tilt and azimuth of n_a [deg]


# ------------------------------------------------------------------ integral action
@pytest.fixture(scope="module")
def heavy_plant_runs(nominal):
    """Plant 2 % heavier than the model (a constant thrust-model error), started at the nominal hover; 5 s."""
    v, h = nominal
    plant = v.replace(mass=1.02 * v.mass)
    design = position_lqr_design(v, h, dt=1e-3)
    plain = discrete_lqr_kalman(design)
    integ = integral_lqr_kalman(v, h, integral_weight=10.0)
    res = simulate(plant, StackedController([(plain, 1), (integ, 1)]), np.repeat(hover_state(h)[None], 2, 0), 5.0,
                   options=SimOptions(record_every=10, record_measured=False))
    return plant, design, plain, integ, res


def test_lqr_offset_matches_the_closed_form_and_the_integral_removes_it(heavy_plant_runs):
    plant, design, plain, integ, res = heavy_plant_runs
    assert np.all(res.completed)
    predicted = fl.static_height_offset(design, plain.K_f, plain.C, plant)
    z_plain = fl.height_offset(res, 0, (4.0, 5.0), 0.0)["mean"]
    z_int = fl.height_offset(res, 1, (4.0, 5.0), 0.0)["mean"]
    # 2 % too little thrust: the nominal loop sags by the closed-form offset (Zhang2019 Fig. 8 caption) ...
    assert predicted < -0.05
    assert z_plain == pytest.approx(predicted, rel=0.01)
    # ... and with the height integral the offset is gone (< 3 % of it, 4 mm)
    assert abs(z_int) < 0.03 * abs(predicted)
    assert integ.K_i > 0


def test_closed_form_terms_add_up_and_contain_the_thrust_gap(nominal, heavy_plant_runs):
    plant, design, plain, _, _ = heavy_plant_runs
    terms = fl.static_height_offset_terms(design, plain.K_f, plain.C, plant)
    assert sum(v for k, v in terms.items() if k != "offset") == pytest.approx(terms["offset"], rel=1e-12)
    # a heavier plant needs more thrust (11): the thrust term pulls down
    assert solve_hover(plant).thrust > nominal[1].thrust and terms["thrust"] < 0


def test_plain_design_is_the_paper_loop(nominal):
    # IntegralLQRKalman with the plain discrete design = DiscreteLQRKalman (46)-(50), command by command
    v, h = nominal
    design = position_lqr_design(v, h, dt=1e-3)
    a = discrete_lqr_kalman(design)
    nm = NoiseModel()
    b = IntegralLQRKalman(design, nm.meas_sigma(), nm.sigma_actuator)
    assert b.K_i == 0.0
    rng = np.random.default_rng(5)
    y0 = np.repeat(hover_state(h)[None], 3, axis=0)
    sa, sb = a.initial_state(3), b.initial_state(3)
    for k in range(20):
        y = y0 + 1e-3 * rng.standard_normal(y0.shape) * (np.arange(14) != 6)
        y[:, 6:10] /= np.linalg.norm(y[:, 6:10], axis=1, keepdims=True)
        ca, sa = a.command(k * 1e-3, y, sa)
        cb, sb = b.command(k * 1e-3, y, sb)
        np.testing.assert_allclose(cb, ca, rtol=0, atol=1e-12)


def test_reference_step_after_the_filter_does_not_kick_the_thrust(nominal):
    # 0.3 m step in y at 0.2 s, nominal plant: the loop with the step applied after the filter commands about
    # what the same gain on the exact state commands; fed through the filter's measurement, the step kicks the
    # thrust several times harder (the filter reads it as a jump of the vehicle).
    v, h = nominal
    design = position_lqr_design(v, h, dt=1e-3)
    ref = step_reference([0.0, 0.0, 0.0], [(0.2, [0.0, 0.3, 0.0])])
    nm = NoiseModel()
    after = IntegralLQRKalman(design, nm.meas_sigma(), nm.sigma_actuator, reference=ref)
    through = ReferenceController(discrete_lqr_kalman(design), ref)
    exact = ReferenceController(LQRController(design), ref)
    res = simulate(v, StackedController([(after, 1), (through, 1), (exact, 1)]), np.repeat(hover_state(h)[None], 3, 0),
                   1.5, options=SimOptions(record_every=1, record_measured=False))
    kick = np.max(np.abs(res.applied[:, :, 0] - h.thrust), axis=1)
    assert kick[0] < 1.3 * kick[2]
    assert kick[1] > 3.0 * kick[2]
