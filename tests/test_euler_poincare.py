"""Cross-check of the CoM model (spinlin.model.dynamics) against Bernardes2023's Euler–Poincaré model.

The Euler–Poincaré (EP) equations (44)-(46) of Bernardes2023 are written about the
main-body origin F_B (``spinlin.model.euler_poincare``) from the three-body data of Table 1;
``spinlin.model.dynamics`` works about the total CoM from the CoM-form vehicle of SPEC §2.1.
For random states both must give the same CoM acceleration in E and the same angular
acceleration.

Mapping of the gyro options (dynamics ``Vehicle.gyro`` -> EP model):

- ``"full"``          -> EP ``gyro="full"`` (term ``gamma_dot J_pz omega x r`` of (44)) with
  ``gamma_dot = -sqrt(f/k_f)`` (rotor opposite to the body's spin, SPEC §2; speed relative to the
  body, Bernardes2023 (24) = ``thrust_speed="relative"``);
- ``"off"``           -> EP with ``J_pz = 0`` (dynamics' "off" gives the rotor *no* axial angular
  momentum: ``I_Pz`` is dropped from the inertia too, so the EP ``J`` (6) must lose ``J_pz r r^T``);
  the EP gyro term then vanishes whatever its switch (``"off"`` used);
- ``"reference-code"`` -> EP ``gyro="reference-code"`` (``J_pz omega x r``, SPEC §7 item 1).
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spinlin.model import euler_poincare as ep
from spinlin.model.catalogue import BERNARDES2023_TABLE1, bernardes2023
from spinlin.model.dynamics import ModelParams, state_derivative
from spinlin.model.vehicle import GRAVITY

N_STATES = 60
G_E = np.array([0.0, 0.0, -9.81])


def _random_case(rng, mass):
    """Random state: attitude, body rates, CoM velocity, thrust 0.5-1.5 m g, alpha <= 30 deg, any beta."""
    quat_xyzw = rng.normal(size=4)
    quat_xyzw /= np.linalg.norm(quat_xyzw)
    # scipy (scalar last) gives R_B^E independently of spinlin.model.rotations
    R_EB = Rotation.from_quat(quat_xyzw).as_matrix()
    q_wxyz = np.r_[quat_xyzw[3], quat_xyzw[:3]]
    omega = rng.uniform(-8.0, 8.0, 3) + np.array([0.0, 0.0, rng.uniform(-30.0, 30.0)])
    v_com_E = rng.uniform(-3.0, 3.0, 3)
    f = rng.uniform(0.5, 1.5) * mass * 9.81
    alpha = rng.uniform(0.0, math.radians(30.0))
    beta = rng.uniform(-math.pi, math.pi)
    return R_EB, q_wxyz, omega, v_com_E, f, alpha, beta


@pytest.mark.parametrize("gyro", ["full", "off", "reference-code"])
def test_ep_matches_com_model_random_states(gyro):
    # Bernardes2023 (44)-(46) about F_B vs SPEC §2 / Zhang2019 (1)-(2) about the CoM.
    rng = np.random.default_rng(44)
    veh = bernardes2023().replace(gyro=gyro)
    assert veh.thrust_speed == "relative"
    params = ModelParams.from_vehicle(veh)
    tb = ep.ThreeBodyParams.bernardes2023()
    ep_gyro = gyro
    if gyro == "off":
        tb = tb.replace(J_pz=0.0)
    # vehicle.body_origin_z is F_B seen from the CoM, the EP z_c is the CoM seen from F_B.
    assert abs(veh.body_origin_z + tb.z_c) <= 1e-15
    assert abs(veh.mass - tb.mass) <= 1e-15
    worst_a = worst_w = 0.0
    for _ in range(N_STATES):
        R_EB, q, omega, v_com_E, f, alpha, beta = _random_case(rng, tb.mass)
        r = ep.thrust_direction(alpha, beta)
        # --- CoM model: u = thrust vector in B
        x = np.concatenate([rng.normal(size=3), v_com_E, q, omega, [f]])
        xd = state_derivative(params, x, f * r, g_E=G_E)
        a_com, wdot_com = xd[3:6], xd[10:13]
        # --- EP model about F_B: origin velocity in B from the CoM velocity
        v_O = ep.origin_velocity_B(tb, omega, R_EB.T @ v_com_E)
        gamma_dot = ep.rotor_speed(tb, f)
        assert gamma_dot < 0  # SPEC §2: rotor opposite to the body's +z spin
        wdot_ep, vdot_ep = ep.accelerations(tb, omega, v_O, R_EB, f, alpha, beta, gamma_dot, ep_gyro, g_E=G_E)
        a_ep = ep.com_acceleration_E(tb, R_EB, omega, v_O, wdot_ep, vdot_ep)
        worst_a = max(worst_a, np.linalg.norm(a_ep - a_com) / np.linalg.norm(a_com))
        worst_w = max(worst_w, np.linalg.norm(wdot_ep - wdot_com) / np.linalg.norm(wdot_com))
    # tolerance: 1e-10 relative (both are exact models of the same rigid system)
    print(f"{gyro}: worst relative CoM-acceleration {worst_a:.2e}, angular {worst_w:.2e}")
    assert worst_a <= 1e-10, worst_a
    assert worst_w <= 1e-10, worst_w


def test_gyro_term_matters():
    # Guard against a vacuous comparison: the three gyro options of Bernardes2023 (44) / SPEC §7
    # must give different angular accelerations (difference >> 1e-10 relative).
    rng = np.random.default_rng(7)
    tb = ep.ThreeBodyParams.bernardes2023()
    R_EB, _, omega, v_com_E, f, alpha, beta = _random_case(rng, tb.mass)
    v_O = ep.origin_velocity_B(tb, omega, R_EB.T @ v_com_E)
    gd = ep.rotor_speed(tb, f)
    w = {g: ep.accelerations(tb, omega, v_O, R_EB, f, alpha, beta, gd, g)[0] for g in ep.GYRO_MODES}
    scale = np.linalg.norm(w["full"])
    assert np.linalg.norm(w["full"] - w["off"]) > 1e-3 * scale
    assert np.linalg.norm(w["full"] - w["reference-code"]) > 1e-3 * scale


def test_mass_matrix_is_the_kinetic_energy_of_three_bodies():
    # Bernardes2023 (38)-(39): T = 1/2 [eta; Omega]^T M [eta; Omega], checked against the kinetic
    # energy summed body by body (main body at F_B, battery at -h_S e_z, propeller at +h_P e_z,
    # propeller angular velocity omega + R_P Omega, (14)-(16)); D is the (eta, eta) block (44).
    rng = np.random.default_rng(39)
    T = BERNARDES2023_TABLE1
    tb = ep.ThreeBodyParams.bernardes2023()
    for _ in range(10):
        omega, v = rng.normal(size=3) * 10, rng.normal(size=3)
        alpha, beta, gd = rng.uniform(0, 0.5), rng.uniform(-3, 3), -rng.uniform(500, 1000)
        R_P = Rotation.from_euler("ZY", [beta, alpha]).as_matrix()  # R_z(beta) R_y(alpha), (12)
        J_p_B = R_P @ np.diag([T["J_pd"], T["J_pd"], T["J_pz"]]) @ R_P.T  # (5)
        w_p = omega + R_P @ np.array([0.0, 0.0, gd])
        v_s = v + np.cross(omega, [0.0, 0.0, -T["h_S"]])
        v_p = v + np.cross(omega, [0.0, 0.0, T["h_P"]])
        T_hand = (0.5 * T["m_b"] * v @ v + 0.5 * omega @ np.diag(T["J_b"]) @ omega
                  + 0.5 * T["m_s"] * v_s @ v_s + 0.5 * omega @ np.diag(T["J_s"]) @ omega
                  + 0.5 * T["m_p"] * v_p @ v_p + 0.5 * w_p @ J_p_B @ w_p)
        T_ep = ep.kinetic_energy(tb, np.r_[omega, v], alpha, beta, gd)
        assert abs(T_ep - T_hand) <= 1e-12 * T_hand  # (38)
        np.testing.assert_allclose(ep.rotor_rotation(alpha, beta), R_P, rtol=0, atol=1e-15)  # (12)
        M = ep.mass_matrix(tb, alpha, beta)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-20)  # (39) symmetric (to rounding)
        np.testing.assert_allclose(ep.D_matrix(tb, alpha, beta), M[:6, :6], rtol=0, atol=0)  # (44)


def test_momentum_and_C_matrix_identities():
    # Bernardes2023 (40): dT/d eta = D eta + (gamma_dot J_pz r, 0); (45): C = -ad_eta^T D,
    # and for SE(3) -ad_eta^T (Pi, P) = (omega x Pi + v x P, omega x P).
    rng = np.random.default_rng(40)
    tb = ep.ThreeBodyParams.bernardes2023()
    omega, v = rng.normal(size=3) * 5, rng.normal(size=3)
    alpha, beta, gd = 0.3, 1.1, -880.0
    eta = np.r_[omega, v]
    h = 1e-6
    grad = np.array([(ep.kinetic_energy(tb, eta + h * e, alpha, beta, gd)
                      - ep.kinetic_energy(tb, eta - h * e, alpha, beta, gd)) / (2 * h) for e in np.eye(6)])
    mom = ep.momentum(tb, eta, alpha, beta, gd)
    np.testing.assert_allclose(mom, grad, rtol=1e-8, atol=1e-10)  # (40), central differences
    np.testing.assert_allclose(mom[:3] - ep.D_matrix(tb, alpha, beta)[:3] @ eta,
                               gd * tb.J_pz * ep.thrust_direction(alpha, beta), rtol=1e-14, atol=1e-18)
    De = ep.D_matrix(tb, alpha, beta) @ eta
    expect = np.r_[np.cross(omega, De[:3]) + np.cross(v, De[3:]), np.cross(omega, De[3:])]
    np.testing.assert_allclose(ep.C_matrix(tb, eta, alpha, beta) @ eta, expect, rtol=1e-13, atol=1e-15)


def test_three_body_inertia_matches_com_form_plus_parallel_axis():
    # Bernardes2023 (6)-(7) about F_B == SPEC §2.1 CoM inertia + propeller (5) + m z_c^2 diag(1,1,0).
    tb = ep.ThreeBodyParams.bernardes2023()
    veh = bernardes2023()
    alpha, beta = 0.4, -2.0
    r = ep.thrust_direction(alpha, beta)
    I_P = veh.I_Pd * (np.eye(3) - np.outer(r, r)) + veh.I_Pz * np.outer(r, r)
    J_com = veh.inertia + I_P
    J_hand = J_com + tb.mass * tb.z_c**2 * np.diag([1.0, 1.0, 0.0])
    np.testing.assert_allclose(ep.inertia_J(tb, alpha, beta), J_hand, rtol=1e-13, atol=1e-18)


def test_errata_gravity_signs_of_eq45():
    # ERRATA Bernardes2023 (34)/(45): printed "+Delta_m e_z x g^B" and "-m g^B" contradict (18)
    # ("-Delta_m e_z x g^B", "+m g^B") for g^B = R^T g^E, g^E = (0, 0, -g).  A body at rest,
    # upright, with no thrust and no rotation must fall at -g (Zhang2019 (1) / Newton):
    tb = ep.ThreeBodyParams.bernardes2023()
    z3 = np.zeros(3)
    wdot, vdot = ep.accelerations(tb, z3, z3, np.eye(3), 0.0, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(vdot, [0.0, 0.0, -GRAVITY], rtol=0, atol=1e-14)  # (18): falls
    np.testing.assert_allclose(wdot, z3, rtol=0, atol=1e-14)
    _, vdot_printed = ep.accelerations(tb, z3, z3, np.eye(3), 0.0, 0.0, 0.0, 0.0, as_printed=True)
    np.testing.assert_allclose(vdot_printed, [0.0, 0.0, +GRAVITY], rtol=0, atol=1e-14)  # (45) as printed: rises
    # tilted body: the gravity torque about F_B of (18) is r_c x m g^B with r_c = z_c e_z the CoM.
    R = Rotation.from_rotvec([0.3, 0.0, 0.0]).as_matrix()
    tau = ep.external_wrench(tb, z3, 0.0, np.array([0.0, 0.0, 1.0]), ep.gravity_B(R))[:3]
    tau_hand = np.cross([0.0, 0.0, tb.z_c], tb.mass * (R.T @ np.array([0.0, 0.0, -9.81])))
    np.testing.assert_allclose(tau, tau_hand, rtol=1e-14, atol=1e-16)  # (18)
