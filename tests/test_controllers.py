"""Controllers: LQR deviation and Kalman filter (Zhang2019 (44)-(50)), the MNV law
(Bernardes2023 Sec. 6, BernardesThesis (8.30)-(8.40), (9.6)), the reference code's variant
(SPEC §7 item 4), and the spin-drift observer (BernardesThesis (9.21)-(9.36)).

Everything is recomputed here by hand from the papers' formulas (own quaternion -> rotation
matrix, own middle normal vector), not with the package's helpers.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from spinlin.model.attitude import goal_mnv, spin_drift_estimate
from spinlin.sim.controllers import DiscreteLQRKalman, LQRController, MNVController, thrust_vector_to_actuator
from spinlin.sim.controllers.lqr_control import measured_deviation
from spinlin.model.state import MOTOR, QUATERNION, RATES
from spinlin.analysis.estimation import kalman_gain, measured_states
from spinlin.analysis.frames import from_cl, hover_state, to_cl
from spinlin.analysis.lqr import lqr_for_vehicle
from spinlin.sim.simulation import ExitStatus, SensorModel, simulate

G = 9.81
EZ = np.array([0.0, 0.0, 1.0])
MEAS_SIGMA = dict(s_x=1e-3, s_y=1e-3, s_z=1e-3, phi=np.radians(0.5), theta=np.radians(0.5),
                  p=0.02, q=0.02, r=0.02, f_P=0.01)  # SPEC §5 defaults


# ---- hand formulas ---------------------------------------------------------------------------

def R_of(q):
    """Rotation matrix of a Hamilton unit quaternion (w, x, y, z), q = q_B^E (B components -> E)."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def mnv_of(q):
    """Bernardes2023 (54): m = (n + e_z)/|n + e_z|, n = R e_z."""
    n = R_of(q) @ EZ
    return (n + EZ) / np.linalg.norm(n + EZ)


def random_quats(rng, n, max_tilt_deg=150.0):
    """Random attitudes with tilt below ``max_tilt_deg`` (m is singular upside down)."""
    out = []
    while len(out) < n:
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        if np.degrees(np.arccos(np.clip(R_of(q)[2, 2], -1, 1))) < max_tilt_deg:
            out.append(q)
    return np.array(out)


def hand_desired_rates(q, m_bar, kappa, P=np.eye(3)):
    """BernardesThesis (8.30) with omega_s dropped (8.38): P R^T (m x m_bar) / (|m.m_bar|^kappa (m.m_bar))."""
    m = mnv_of(q)
    d = m @ m_bar
    return P @ (R_of(q).T @ (np.cross(m, m_bar) / (abs(d) ** kappa * d)))


def states_with(q, w, v):
    """E-frame 14-states with attitude q (n, 4), body rates w (n, 3), hover thrust of ``v``."""
    n = len(q)
    x = np.zeros((n, 14))
    x[:, QUATERNION] = q
    x[:, RATES] = w
    x[:, MOTOR] = v.mass * G
    return x


# ---- LQR deviation (Zhang2019 (32), (58); SPEC §1) ---------------------------------------------

@pytest.mark.parametrize("which", ["mono", "bern"])
def test_measured_deviation_zero_at_hover(request, which):
    """SPEC §1: the measured deviation of the relaxed hover itself is 0 at every phase of the L-frame
    (controllers do not know the phase): <= 1e-12 for t in [0, 100] s (observed ~1e-15)."""
    h = request.getfixturevalue(f"{which}_hover")
    t = np.array([0.0, 0.013, 0.5, 1.0, 3.7, 12.25, 99.9])
    dev = measured_deviation(h, hover_state(h, t))
    assert dev.shape == (len(t), 12)
    assert np.abs(dev).max() <= 1e-12


def test_measured_deviation_equals_to_cl(mono_hover, rng):
    """SPEC §1 / Zhang2019 (32): phi, theta from gravity seen in C equal the C/L-frame angles of to_cl
    at any L-frame phase, and positions, velocities, rates and motor force agree: <= 1e-10 for
    random perturbed states (angles up to 0.5 rad, observed ~1e-15)."""
    n = 200
    dev = np.zeros((n, 13))
    dev[:, 0:3] = rng.uniform(-0.5, 0.5, (n, 3))
    dev[:, 3:6] = rng.uniform(-1, 1, (n, 3))
    dev[:, 6:8] = rng.uniform(-0.5, 0.5, (n, 2))
    dev[:, 8] = rng.uniform(-np.pi, np.pi, n)
    dev[:, 9:12] = rng.uniform(-5, 5, (n, 3))
    dev[:, 12] = rng.uniform(-0.5, 0.5, n)
    t = rng.uniform(0, 20, n)
    x = from_cl(mono_hover, dev, t)
    cl = to_cl(mono_hover, x, t)
    np.testing.assert_allclose(cl, dev, rtol=0, atol=1e-10)  # the round trip itself
    md = measured_deviation(mono_hover, x)
    np.testing.assert_allclose(md, cl[:, [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12]], rtol=0, atol=1e-10)


def test_lqr_command_is_hover_thrust_minus_Kx(mono, mono_hover, rng):
    """Zhang2019 (44)-(45): f_com = f_bar - K x with x the measured deviation (58)."""
    d = lqr_for_vehicle(mono, hover=mono_hover)
    c = LQRController(d)
    dev = np.zeros((5, 13))
    dev[:, [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12]] = 0.05 * rng.standard_normal((5, 12))
    y = from_cl(mono_hover, dev, rng.uniform(0, 5, 5))
    cmd, _ = c.command(0.0, y, c.initial_state(5))
    expect = mono_hover.thrust - dev[:, [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12]] @ d.K.T
    np.testing.assert_allclose(cmd, expect, rtol=0, atol=1e-10)


# ---- Kalman filter (Zhang2019 (47)-(49)) --------------------------------------------------------

def test_kalman_gain_matches_dlqe_and_dare(mono, mono_hover):
    """Zhang2019 (49): the current-estimate gain K_f and python-control's predictor gain satisfy
    L = A_d K_f (observed 7e-12 absolute, |L| ~ 0.11); P solves the filter DARE (scipy, dual form,
    G = B_d (51)); measured states are all but the velocities (48)."""
    import control

    d = lqr_for_vehicle(mono, hover=mono_hover, dt=1e-3)
    m = d.model
    ms = measured_states(m)
    assert ms == ("s_x", "s_y", "s_z", "phi", "theta", "p", "q", "r", "f_P")
    sig = np.array([MEAS_SIGMA[s] for s in ms])
    K_f, C, P = kalman_gain(m, sig, 0.1, ms)
    RN = np.diag(sig ** 2)
    L, P2, _ = control.dlqe(m.A, m.B, C, np.atleast_2d(0.1 ** 2), RN)
    assert np.abs(np.asarray(L) - m.A @ K_f).max() <= 1e-10
    P_ref = scipy.linalg.solve_discrete_are(m.A.T, C.T, 0.1 ** 2 * m.B @ m.B.T, RN)
    assert np.abs(P - P_ref).max() <= 1e-8 * np.abs(P_ref).max()
    np.testing.assert_allclose(K_f, P_ref @ C.T @ np.linalg.inv(C @ P_ref @ C.T + RN), rtol=1e-6, atol=1e-12)
    c = DiscreteLQRKalman(d, meas_sigma=MEAS_SIGMA, act_sigma=0.1)
    np.testing.assert_allclose(c.K_f, K_f, rtol=0, atol=1e-14)


def test_discrete_lqr_kalman_step_by_hand(mono, mono_hover, rng):
    """Zhang2019 (49)-(50): x_hat[k] = (I - K_f C)(A_d x_hat[k-1] + B_d u[k-1]) + K_f z[k],
    u[k] = -K_d x_hat[k]; two steps by hand from random estimates (1e-12)."""
    d = lqr_for_vehicle(mono, hover=mono_hover, dt=1e-3)
    c = DiscreteLQRKalman(d, meas_sigma=MEAS_SIGMA, act_sigma=0.1)
    A, B, K = d.model.A, d.model.B, d.K
    I = np.eye(A.shape[0])
    st = {"xhat": 1e-2 * rng.standard_normal((3, 12)), "u": 1e-2 * rng.standard_normal((3, 1))}
    for _ in range(2):
        dev = np.zeros((3, 13))
        dev[:, [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12]] = 0.02 * rng.standard_normal((3, 12))
        y = from_cl(mono_hover, dev, rng.uniform(0, 1, 3))
        z = measured_deviation(mono_hover, y)[:, [0, 1, 2, 6, 7, 8, 9, 10, 11]]
        xh = (st["xhat"] @ A.T + st["u"] @ B.T) @ (I - c.K_f @ c.C).T + z @ c.K_f.T
        cmd, st2 = c.command(0.0, y, st)
        np.testing.assert_allclose(st2["xhat"], xh, rtol=0, atol=1e-12)
        np.testing.assert_allclose(cmd, mono_hover.thrust - xh @ K.T, rtol=0, atol=1e-12)
        st = st2


# ---- MNV law (BernardesThesis Ch. 8-9) ----------------------------------------------------------

@pytest.mark.parametrize("kappa", [0, 1, 2])
def test_mnv_desired_rates_by_hand(bern, rng, kappa):
    """BernardesThesis (8.30)/(8.38) for kappa = 0, 1 (and 2): omega_r = P R^T (m x m_bar) /
    (|m.m_bar|^kappa (m.m_bar)) against the hand formula with a non-diagonal SPD P, random attitudes
    and goals ((93)-(94)): 1e-12 relative."""
    A = rng.standard_normal((3, 3))
    P = A @ A.T + np.eye(3)
    c = MNVController(bern, kappa=kappa, P=P)
    q = random_quats(rng, 50, 120.0)
    for mb in (EZ, goal_mnv(np.radians(45), np.radians(60)), goal_mnv(np.radians(-120), np.radians(-30))):
        got = c.desired_rates(q, mb)
        want = np.array([hand_desired_rates(qq, mb, kappa, P) for qq in q])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("kappa", [0, 1, 4, 9])
def test_mnv_magnitude_840(bern, rng, kappa):
    """BernardesThesis (8.39)-(8.40): |m'| = tan(psi/2) sec^kappa(psi/2) (Fig. 8.1: kappa = 0, 1, 4, 9).
    Holds exactly (1e-10) with psi = 2 angle(m, m_bar), the angle of q_Delta (8.16); with m_bar = e_z
    this psi is the tilt (the angle between n and n_bar = e_z).
    Erratum: (8.39) calls psi "the error angle between n and n_bar", which is true only when n, n_bar
    and e_z are coplanar; e.g. n = e_x, n_bar = e_y: angle(n, n_bar) = 90 deg but 2 angle(m, m_bar)
    = 120 deg (checked below)."""
    c = MNVController(bern, kappa=kappa, P=1.0)
    q = random_quats(rng, 100, 150.0)
    tilt = np.array([np.arccos(np.clip(R_of(qq)[2, 2], -1, 1)) for qq in q])
    mag = np.linalg.norm(c.desired_rates(q, EZ), axis=1)
    want = np.tan(tilt / 2) / np.cos(tilt / 2) ** kappa
    np.testing.assert_allclose(mag, want, rtol=1e-10)
    mb = goal_mnv(np.radians(30), np.radians(70))
    mags = np.linalg.norm(c.desired_rates(q, mb), axis=1)
    psi = 2 * np.array([np.arccos(np.clip(mnv_of(qq) @ mb, -1, 1)) for qq in q])
    # beyond psi = 180 deg (m.m_bar < 0) the magnitude is |tan(psi/2)| |sec(psi/2)|^kappa
    np.testing.assert_allclose(mags, np.abs(np.tan(psi / 2)) / np.abs(np.cos(psi / 2)) ** kappa, rtol=1e-9)
    # the counterexample of the erratum, on spinlin's law: body axis n = e_x (90 deg about y), goal
    # m_bar = m(n_bar = e_y): angle(n, n_bar) = 90 deg, but 2 angle(m, m_bar) = 120 deg sets the magnitude,
    # tan(60 deg) sec^kappa(60 deg) = sqrt(3) 2^kappa (not tan(45 deg) sec^kappa(45 deg) = sqrt(2)^kappa)
    q_x = np.array([[np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0]])
    m_y = (np.array([0, 1.0, 0]) + EZ) / np.sqrt(2)
    got = np.linalg.norm(c.desired_rates(q_x, m_y))
    assert got == pytest.approx(np.sqrt(3) * 2.0**kappa, rel=1e-12)
    assert abs(got - np.sqrt(2) ** kappa) > 0.5


def _hand_thesis_command(v, y, m_bar, kappa, P, Kp, Omega, Lam=1.2, alpha_max=np.radians(30)):
    """BernardesThesis (8.31)-(8.36), (9.6) with K_d = K_i = 0."""
    out = []
    for yy in y:
        dw = hand_desired_rates(yy[QUATERNION], m_bar, kappa, P * np.eye(3)) - yy[RATES]
        f_c = np.cross(Kp * dw, EZ)  # (8.35): tau_c/h_P x e_z
        f = f_c + v.k_f * Omega ** 2 * EZ  # (8.36)
        alpha = min(np.arctan(np.linalg.norm(f_c) / (v.k_f * Omega ** 2)), alpha_max)
        beta = np.arctan2(f[1], f[0])
        rotor = Omega * min(1 / np.sqrt(np.cos(alpha)), Lam)
        out.append([alpha, beta, rotor])
    return np.array(out)


def test_mnv_command_and_limits_96(bern, rng):
    """BernardesThesis (9.6): alpha = min(atan(|f_c|/(k_f Omega^2)), alpha_max), beta = atan2(f_y, f_x),
    rotor = Omega min(1/sqrt(cos alpha), Lambda); commands by hand (1e-12) for small and large errors
    (random attitudes up to 150 deg tilt, rates up to 30 rad/s), and the limits hold: alpha <= 30 deg,
    rotor <= 1.2 Omega (reached for large errors), rotor >= Omega."""
    Omega = np.sqrt(bern.mass * G / bern.k_f)
    for kappa in (0, 1):
        c = MNVController(bern, kappa=kappa)
        q = random_quats(rng, 300, 150.0)
        scale = np.r_[np.full(100, 0.05), np.full(200, 30.0)]
        y = states_with(q, rng.uniform(-1, 1, (300, 3)) * scale[:, None], bern)
        mb = goal_mnv(np.radians(10), np.radians(20))
        c.m_bar = mb
        cmd, _ = c.command(0.0, y, c.initial_state(300))
        want = _hand_thesis_command(bern, y, mb, kappa, 1.0, 0.7, Omega)
        np.testing.assert_allclose(cmd[:, [0, 2]], want[:, [0, 2]], rtol=1e-12, atol=1e-12)
        dbeta = np.angle(np.exp(1j * (cmd[:, 1] - want[:, 1])))
        assert np.abs(dbeta).max() <= 1e-12
        assert cmd[:, 0].min() >= 0 and cmd[:, 0].max() <= np.radians(30) + 1e-15
        assert np.isclose(cmd[:, 0].max(), np.radians(30))  # the inclination limit is reached
        assert cmd[:, 2].max() <= 1.2 * Omega * (1 + 1e-15) and cmd[:, 2].min() >= Omega * (1 - 1e-15)
        # alpha = 30 deg gives 1/sqrt(cos 30) = 1.0746 < Lambda: rotor <= 1.0746 Omega
        assert cmd[:, 2].max() == pytest.approx(Omega / np.sqrt(np.cos(np.radians(30))), rel=1e-12)
    # Lambda binds when alpha_max is larger (alpha = 60 deg -> 1/sqrt(cos) = 1.414 > 1.2)
    b60 = bern.replace(alpha_max=np.radians(60))
    c = MNVController(b60, kappa=1, Lambda=1.2)
    y = states_with(random_quats(rng, 50, 150.0), rng.uniform(-30, 30, (50, 3)), b60)
    cmd, _ = c.command(0.0, y, c.initial_state(50))
    assert cmd[:, 0].max() <= np.radians(60) + 1e-15
    assert cmd[:, 2].max() == pytest.approx(1.2 * Omega, rel=1e-12)


def test_mnv_pid_terms(bern, rng):
    """BernardesThesis (8.32): tau_c/h_P = K_p dw + K_d d(dw)/dt + K_i int dw (backward difference and
    rectangle rule at the control period; the first derivative is 0)."""
    T = 1e-3
    Kp, Kd, Ki = 0.7, 0.01, 0.3
    c = MNVController(bern, kappa=1, K_p=Kp, K_d=Kd, K_i=Ki, period=T)
    Omega = c.Omega
    y1 = states_with(random_quats(rng, 4, 60.0), rng.uniform(-1, 1, (4, 3)), bern)
    y2 = y1.copy()
    y2[:, RATES] += rng.uniform(-0.1, 0.1, (4, 3))
    st = c.initial_state(4)
    dws = []
    for y in (y1, y2):
        cmd, st = c.command(0.0, y, st)
        dws.append(np.array([hand_desired_rates(yy[QUATERNION], EZ, 1) - yy[RATES] for yy in y]))
        tau = Kp * dws[-1] + Ki * T * sum(dws) + (Kd * (dws[-1] - dws[-2]) / T if len(dws) == 2 else 0.0)
        f_c = np.cross(tau, EZ)
        alpha = np.minimum(np.arctan(np.linalg.norm(f_c, axis=1) / (bern.k_f * Omega ** 2)), bern.alpha_max)
        np.testing.assert_allclose(cmd[:, 0], alpha, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(cmd[:, 1], np.arctan2(f_c[:, 1], f_c[:, 0]), rtol=0, atol=1e-12)


def test_mnv_reference_code_mode_by_hand(bern, rng):
    """SPEC §7 item 4 by hand: omega_r = m g R^T (m x m_bar)/(m.m_bar) (order 1 = thesis kappa 0),
    tau_c = 0.5 (omega_r - omega), f = tau_c x e_z / h_P + m g e_z, rotor = sqrt(|f|/k_f) clamped to
    [0.8, 1.2] Omega_h, alpha = acos(f_z/|f|) clamped to [0, 30 deg], beta = atan2(f_y, f_x)."""
    c = MNVController(bern, reference_code=True, kappa=3, P=7.0, K_p=9.0)  # the mode overrides the gains
    assert c.kappa == 0
    mg = bern.mass * G
    Oh = np.sqrt(mg / bern.k_f)
    q = random_quats(rng, 300, 150.0)
    scale = np.r_[np.full(100, 0.05), np.full(200, 30.0)]
    y = states_with(q, rng.uniform(-1, 1, (300, 3)) * scale[:, None], bern)
    for mb in (EZ, goal_mnv(np.radians(45), np.radians(90))):
        c.m_bar = mb
        cmd, _ = c.command(0.0, y, c.initial_state(300))
        want = []
        for yy in y:
            m = mnv_of(yy[QUATERNION])
            w_r = mg * R_of(yy[QUATERNION]).T @ (np.cross(m, mb) / (m @ mb))
            tau = 0.5 * (w_r - yy[RATES])
            f = np.cross(tau, EZ) / 0.083 + mg * EZ
            fn = np.linalg.norm(f)
            want.append([np.clip(np.arccos(f[2] / fn), 0, np.radians(30)), np.arctan2(f[1], f[0]),
                         np.clip(np.sqrt(fn / bern.k_f), 0.8 * Oh, 1.2 * Oh)])
        want = np.array(want)
        np.testing.assert_allclose(cmd[:, [0, 2]], want[:, [0, 2]], rtol=1e-12, atol=1e-12)
        assert np.abs(np.angle(np.exp(1j * (cmd[:, 1] - want[:, 1])))).max() <= 1e-12
        assert np.isclose(cmd[:, 2].max(), 1.2 * Oh) and np.isclose(cmd[:, 0].max(), np.radians(30))


def test_thrust_vector_to_actuator_round_trip(rng):
    """Bernardes2023 (19), (24): F = k_f Omega^2 r(alpha, beta), r = (s_a c_b, s_a s_b, c_a)."""
    k_f = 5.24e-6
    F = rng.standard_normal((100, 3))
    F[:, 2] = np.abs(F[:, 2]) + 0.1
    a, b, Om = thrust_vector_to_actuator(F, k_f).T
    r = np.stack([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)], axis=1)
    np.testing.assert_allclose(k_f * Om[:, None] ** 2 * r, F, rtol=1e-12, atol=1e-14)


# ---- spin drift (BernardesThesis Sec. 9.7) --------------------------------------------------------

@pytest.mark.parametrize("psi_deg", [30.0, 60.0, 85.0, 120.0, -45.0])
@pytest.mark.parametrize("goal", ["ez", "tilted"])
def test_spin_drift_observer_on_synthetic_spiral(psi_deg, goal):
    """BernardesThesis (9.29)-(9.30), (9.36): on a spiral Delta rho(t) = r0 e^{-a t}(cos b t, sin b t)
    around the goal (with m on the unit sphere, m_z = sqrt(1 - |rho|^2)) the observer returns
    atan2(b, a) to 1e-6 (interior points; central differences at 1e-4 s), for converging (a > 0) and
    diverging (a < 0, |psi| > 90 deg) spirals, around m_bar = e_z and a tilted goal."""
    psi = np.radians(psi_deg)
    lam = 2.0
    a, b = lam * np.cos(psi), lam * np.sin(psi)
    t = np.arange(0.0, 1.0, 1e-4)
    mb = EZ if goal == "ez" else goal_mnv(np.radians(45), np.radians(40))
    r0 = 0.05
    rho = mb[:2] + r0 * np.exp(-a * t)[:, None] * np.stack([np.cos(b * t + 0.3), np.sin(b * t + 0.3)], axis=1)
    m = np.column_stack([rho, np.sqrt(1 - np.sum(rho ** 2, axis=1))])
    est = spin_drift_estimate(t, m, mb)
    assert np.abs(est[1:-1] - np.arctan2(b, a)).max() <= 1e-6
    # converged (r < r_min): undefined, NaN (thesis Fig. 9.14, red region)
    est0 = spin_drift_estimate(t, np.tile(mb, (len(t), 1)), mb)
    assert np.all(np.isnan(est0))


def _spin_error_run(bern, psi_deg, reference=True, T=3.0):
    """BernardesThesis Sim. 3: start tilted 90 deg (about y), at rest with the reference code's initial
    spin, goal e_z, constant spin-angle error psi in the measured attitude (9.21)-(9.22); complete
    plant (gyro 'full'), RK4 at 1 ms."""
    Oh = np.sqrt(bern.mass * G / bern.k_f)
    x0 = np.r_[np.zeros(6), np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0, 0.0, 0.0, 0.3 * 0.02 * Oh, bern.mass * G]
    c = MNVController(bern, reference_code=True) if reference else MNVController(bern, kappa=1)
    return simulate(bern, c, x0, T, sensor=SensorModel(spin_error=np.radians(psi_deg)))


def _median_estimate(r, member=0):
    """Median of (9.36) over the converging part: after 0.2 s, 1e-4 < r = |Delta rho| < 0.3."""
    m = r.m()[member]
    est = np.degrees(spin_drift_estimate(r.t, m, EZ))
    rr = np.hypot(m[:, 0], m[:, 1])
    sel = (r.t > 0.2) & (rr > 1e-4) & (rr < 0.3)
    assert sel.sum() > 500
    return float(np.nanmedian(est[sel]))


@pytest.mark.parametrize("psi_deg, observed", [(0.0, 1.6), (30.0, 31.6), (60.0, 61.9)])
def test_spin_drift_estimate_on_simulation(bern, psi_deg, observed):
    """BernardesThesis Sim. 3 + (9.36): with a constant spin error psi the closed loop (reference-code
    gains, SPEC §7 item 4, which converge in ~2 s as in Fig. 9.6) spirals into the goal, and the
    observer's median over the converging part (3 s run) is within 5 deg of psi: observed 1.6 deg
    (psi = 0: the rotor gyro of the complete plant adds a small twist), 31.6 deg (psi = 30) and 61.9 deg
    (psi = 60), each asserted within 1 deg.  The measured m is unaffected by the spin error (m does not
    depend on the spin)."""
    r = _spin_error_run(bern, psi_deg)
    assert r.status[0] == ExitStatus.COMPLETED
    est = _median_estimate(r)
    assert abs(est - psi_deg) <= 5.0, est
    assert abs(est - observed) <= 1.0, est  # regression guard
    m_meas = np.array([mnv_of(q) for q in r.y[0, ::50, QUATERNION]])
    np.testing.assert_allclose(m_meas, r.m()[0, ::50], rtol=0, atol=1e-12)
    assert np.degrees(r.tilt()[0, -1]) < 15.0  # converging (observed 0.18 / 0.45 / 4.6 deg at 3 s)


def test_spin_drift_estimate_thesis_gains_bias(bern):
    """Same with the thesis gains (Table 9.2: kappa = 1, P = I, K_p = 0.7), slower by ~4x (tilt decay rates
    -0.469 vs -2.05 1/s, asserted in test_simulation.py::test_hover_holds_bernardes_mnv): the median
    estimate is biased by the rotor/body gyroscopic precession of the complete plant: observed 12.9 deg
    for psi = 0 (asserted 5-25 deg) and 43.7 deg for psi = 30 (the same bias, 13.7 deg; asserted 5-25
    deg), each also within 1 deg of the observed value.  Reported, not a defect of (9.36): the observer
    assumes the gyro-free spiral geometry of Sec. 9.7.6.  Both errors fly in one batch through the
    per-member spin-error wrapper (equal to SensorModel(spin_error=psi) for one member, tested in
    test_reports_sim)."""
    from spinlin.sim.controllers.wrappers import SpinErrorController

    Oh = np.sqrt(bern.mass * G / bern.k_f)
    x0 = np.r_[np.zeros(6), np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0, 0.0, 0.0, 0.3 * 0.02 * Oh, bern.mass * G]
    ctrl = SpinErrorController(MNVController(bern, kappa=1), np.radians([0.0, 30.0]))
    r = simulate(bern, ctrl, np.tile(x0, (2, 1)), 5.0)
    assert list(r.status) == [ExitStatus.COMPLETED] * 2
    est = [_median_estimate(r, i) for i in range(2)]
    assert 5.0 < est[0] < 25.0 and 5.0 < est[1] - 30.0 < 25.0, est
    assert abs(est[0] - 12.9) <= 1.0 and abs(est[1] - 43.7) <= 1.0, est  # regression guard


@pytest.mark.parametrize("psi_deg", [100.0, 120.0])
def test_spin_error_beyond_90_deg_does_not_converge(bern, psi_deg):
    """BernardesThesis Fig. 9.8: spin errors beyond 90 deg make the MNV loop unstable: from 90 deg tilt the
    tilt grows instead of decaying (observed min tilt over 2-3 s 149.5 / 145.3 deg, 166 / 155 deg at 3 s)."""
    r = _spin_error_run(bern, psi_deg)
    tilt = np.degrees(r.tilt()[0])
    late = r.t >= 2.0
    assert tilt[late].min() > 120.0, tilt[late].min()


def test_grouped_discrete_lqr_kalman_equals_separate_controllers():
    """A design sweep flies G designs in one batch (Zhang2019 Sec. 5.2.2, (46)-(50)): the grouped
    controller gives exactly (0 difference) the trajectories of G separate DiscreteLQRKalman runs."""
    from spinlin.sim.controllers import GroupedDiscreteLQRKalman
    from spinlin.model.design import design_vehicle
    from spinlin.sim.simulation import simulate

    vs = [design_vehicle(-0.32, -0.03), design_vehicle(-0.25, 0.0)]
    ds = [lqr_for_vehicle(v, dt=1e-3) for v in vs]
    g = GroupedDiscreteLQRKalman(ds, 3, MEAS_SIGMA, 0.1)
    x0 = np.vstack([np.tile(hover_state(d.model.hover, 0.0), (3, 1)) for d in ds])
    x0[:, RATES] *= 1.02
    r = simulate([vs[0]] * 3 + [vs[1]] * 3, g, x0, 0.5)
    for i, (v, d) in enumerate(zip(vs, ds)):
        ri = simulate(v, DiscreteLQRKalman(d, MEAS_SIGMA, 0.1), x0[3 * i:3 * i + 3], 0.5)
        np.testing.assert_array_equal(r.x[3 * i:3 * i + 3], ri.x)
    with pytest.raises(ValueError, match="expected 2 x 3"):
        g.initial_state(5)


def test_zyz_precession_is_inclination_azimuth(rng):
    """Bernardes2023 (89)/(91)/(93): for q = q_z(a) q_y(b) q_z(c) the body z-axis is
    n_E = (cos a sin b, sin a sin b, cos b), so precession theta_1 = a (the azimuth of (93);
    ERRATUM: (89) as printed returns c), nutation theta_2 = b, spin theta_s = a + c (1e-12)."""
    from spinlin.model.attitude import zyz_angles
    from spinlin.model.rotations import quat_from_axis_angle, quat_mul, quat_to_rotmat

    for _ in range(20):
        a, c = rng.uniform(-np.pi, np.pi, 2)
        b = rng.uniform(0.05, np.pi - 0.05)
        q = quat_mul(quat_mul(quat_from_axis_angle([0, 0, 1], a), quat_from_axis_angle([0, 1, 0], b)),
                     quat_from_axis_angle([0, 0, 1], c))
        th1, th2, ths = zyz_angles(q)
        n_E = quat_to_rotmat(q)[:, 2]
        np.testing.assert_allclose(n_E, [np.cos(a) * np.sin(b), np.sin(a) * np.sin(b), np.cos(b)], atol=1e-12)
        assert abs(np.angle(np.exp(1j * (th1 - a)))) < 1e-12
        assert abs(th2 - b) < 1e-12
        assert abs(np.angle(np.exp(1j * (ths - a - c)))) < 1e-12


def test_controller_protocol_saturation_flags(mono, mono_hover, bern, bern_hover):
    """Every controller derives from Controller and declares saturation_flags: None (no own clamps) by
    default, the clamp flags for the MNV laws, forwarded by the wrappers (a stack fills parts without
    flags with False); a structural controller without the method reports none, one with it is counted
    by simulate like the actuator limits."""
    from spinlin.sim.controllers import Controller, GroupedMNV, clamp_flags
    from spinlin.sim.controllers.wrappers import GoalFrameController, SpinErrorController, StackedController

    import spinlin.sim.controllers.lqr_control as lq
    import spinlin.sim.controllers.mnv as mn
    import spinlin.sim.controllers.wrappers as wr

    for cls in (lq.LQRController, lq.GroupedDiscreteLQRKalman, lq.DiscreteLQRKalman, lq.GroupedLQR, mn.MNVController,
                mn.GroupedMNV, wr.StackedController, wr.SpinErrorController, wr.GoalFrameController, wr.EffortMeter):
        assert Controller in cls.__mro__, cls
    lqr = LQRController(lqr_for_vehicle(mono, hover=mono_hover))
    assert isinstance(lqr, Controller) and lqr.saturation_flags(None) is None
    assert clamp_flags(lqr, None) is None
    mnv = MNVController(bern)
    y = np.tile(hover_state(bern_hover, 0.0), (2, 1))
    y[1, RATES] += [30.0, 0.0, 0.0]  # a large rate error: alpha clamps at alpha_max
    _, st = mnv.command(0.0, y, mnv.initial_state(2))
    assert mnv.saturation_flags(st).tolist() == [False, True]
    grouped = GroupedMNV(bern, [(1, 1.0, 0.7)], 2)
    _, gst = grouped.command(0.0, y, grouped.initial_state(2))
    assert grouped.saturation_flags(gst).tolist() == [False, True]
    for wrapper in (SpinErrorController(mnv, [0.0, 0.0]), GoalFrameController(mnv, EZ)):
        _, ws = wrapper.command(0.0, y, wrapper.initial_state(2))
        assert wrapper.saturation_flags(ws).tolist() == [False, True]
    stack = StackedController([(mnv, 2), (SpinErrorController(MNVController(bern, reference_code=True), [0.0]), 1)])
    _, sst = stack.command(0.0, np.vstack([y, y[:1]]), stack.initial_state(3))
    assert stack.saturation_flags(sst).tolist() == [False, True, False]

    class Clamping:  # structural controller (not a Controller subclass) that reports every period
        period, kind = 1e-3, "swashplateless"

        def initial_state(self, n):
            return None

        def command(self, t, y, state):
            return np.tile([0.0, 0.0, bern.hover_rotor_speed], (y.shape[0], 1)), state

        def saturation_flags(self, state):
            return np.array([True])

    class Silent(Clamping):
        saturation_flags = None

    r = simulate(bern, Clamping(), hover_state(bern_hover, 0.0), 0.01)
    assert r.saturation_count.tolist() == [10]
    assert clamp_flags(Silent(), None) is None
    assert StackedController([(Silent(), 1), (Clamping(), 1)]).saturation_flags([None, None]).tolist() == [
        False, True]
    assert SpinErrorController(Silent(), [0.0]).saturation_flags(None) is None
    assert simulate(bern, Silent(), hover_state(bern_hover, 0.0), 0.01).saturation_count.tolist() == [0]
