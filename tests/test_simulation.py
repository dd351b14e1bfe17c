"""Closed-loop simulation engine (SPEC §2, §5-§7).

* cross-validation against the public reference code's trajectory
  ``shared/reference/bernardes_code_tilt45.csv`` (SPEC §7 items 1-5) and how far the physically
  complete plant departs from it (SPEC §7 "Checks made while writing this spec");
* hover holds (Zhang2019 (44)-(50), Bernardes2023 Sec. 6), the Monospinner hand launch
  (Zhang2019 Sec. 7.2, Fig. 9), linear vs nonlinear closed loops, Bernardes2023 Simulation 1
  (Sec. 7.2, Table 3);
* engine behaviour: compiled kernel == numpy reference, batches == single runs, seeding, exit
  statuses, input validation, saturation counting, momentum conservation of the integrators.

Observed numbers are quoted next to each assertion; the tight bounds are regression guards.
"""

from __future__ import annotations


import numpy as np
import pytest
import scipy.linalg

from spinlin.model.attitude import goal_mnv, tilt_angle
from spinlin.model.catalogue import bernardes2023
from spinlin.sim.controllers import DiscreteLQRKalman, LQRController, MNVController
from spinlin.analysis.frames import from_cl, hover_state
from spinlin.analysis.linearize import discretize, linearize
from spinlin.analysis.lqr import lqr_for_vehicle
from spinlin.data.reference import load_reference_csv
from spinlin.model.rotations import quat_from_axis_angle
from spinlin.model.state import POSITION, QUATERNION, RATES, VELOCITY
from spinlin.sim.simulation import (ActuatorModel, Disturbances, ExitStatus, SensorModel, SimOptions, simulate)
from spinlin.studies.perturb import perturb_vehicles


G = 9.81

# Zhang2019 Sec. 5 / SPEC §5 default noise levels
MEAS_SIGMA = dict(s_x=1e-3, s_y=1e-3, s_z=1e-3, phi=np.radians(0.5), theta=np.radians(0.5),
                  p=0.02, q=0.02, r=0.02, f_P=0.01)
SENSOR = SensorModel(sigma_position=1e-3, sigma_attitude=np.radians(0.5), sigma_rates=0.02, sigma_motor=0.01)


def settle_time(t, tilt_deg, limit=2.0):
    """First record time after which ``tilt_deg`` stays below ``limit`` (None if it never does)."""
    above = np.nonzero(~(tilt_deg < limit))[0]
    if len(above) == 0:
        return float(t[0])
    if above[-1] == len(t) - 1:
        return None
    return float(t[above[-1] + 1])


def reference_initial_state(v):
    """SPEC §7 item 5: q0 = 45 deg about y, omega0 = (0, 0, 0.3 0.02 Omega_h), at rest, f_P = m g."""
    Oh = np.sqrt(v.mass * G / v.k_f)
    return np.concatenate([np.zeros(6), quat_from_axis_angle([0.0, 1.0, 0.0], np.radians(45.0)),
                           [0.0, 0.0, 0.3 * 0.02 * Oh], [v.mass * G]])


@pytest.fixture(scope="module")
def ref_csv():
    return load_reference_csv()  # shared/reference/bernardes_code_tilt45.csv, shipped as package data


@pytest.fixture(scope="module")
def mono_lqr(mono, mono_hover):
    return LQRController(lqr_for_vehicle(mono, hover=mono_hover))


# ----------------------------------------------------------------------------------------------
# 1. Cross-validation against the reference code (SPEC §7)
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("T", [0.5, pytest.param(4.0, marks=pytest.mark.slow)])
def test_reference_code_reproduces_csv(ref_csv, T):
    """SPEC §7 items 1-5: gyro 'reference-code', mirrored gravity, explicit Euler (body-frame velocity,
    Bernardes2023 (86)-(87)) at 1e-4 s, controller every step, direction applied one command late,
    MNV as coded.  Required: m within 3e-3 and body rates within 2 % of their peak over 0-4 s (default run:
    the first 0.5 s; the whole 4 s is marked slow).
    Observed: |dm| = 5.0e-10 and |dw| = 5.0e-8 rad/s, i.e. the CSV's 9-significant-digit rounding;
    asserted 2e-9 / 2e-7 as a regression guard.  Also alpha (4e-10), beta (1.2e-8) and the rotor
    speed (3.7e-6 rad/s; CSV rounding 5e-6) columns.
    The CSV's rotor_speed at row k >= 1 is the command of plant step 10k - 1 (logged one plant step
    before it is applied); alpha/beta are the applied, one-command-late direction; row 0 holds the
    initial Omega_h and alpha = beta = 0."""
    b = bernardes2023().replace(gyro="reference-code")
    ctrl = MNVController(b, reference_code=True, period=1e-4)
    ref_csv = ref_csv[:int(round(T / 1e-3)) + 1]  # 1 ms rows; the default run keeps the first 0.5 s
    r = simulate(b, ctrl, reference_initial_state(b), T, actuator=ActuatorModel(direction_delay=1),
                 options=SimOptions(dt=1e-4, integrator="euler-body", gravity_mirror=True, record_every=1,
                                    record_measured=False))
    assert r.status[0] == ExitStatus.COMPLETED
    sel = slice(None, None, 10)  # 1 ms rows of the CSV
    np.testing.assert_allclose(r.t[sel], ref_csv[:, 0], rtol=0, atol=1e-12)
    m = r.m()[0][sel]
    w = r.rates[0, sel]
    dm = np.abs(m - ref_csv[:, 1:4]).max()
    dw = np.abs(w - ref_csv[:, 4:7]).max()
    w_peak = np.abs(ref_csv[:, 4:7]).max()  # 17.33 rad/s
    assert dm <= 3e-3 and dw <= 0.02 * w_peak  # SPEC §7 / brief tolerances
    assert dm <= 2e-9, dm  # observed 5.0e-10
    assert dw <= 2e-7, dw  # observed 5.0e-8
    app = r.applied[0]
    assert np.abs(app[sel, 0] - ref_csv[:, 7]).max() <= 1e-8  # alpha, observed 4.2e-10
    dbeta = np.angle(np.exp(1j * (app[sel, 1] - ref_csv[:, 8])))
    assert np.abs(dbeta).max() <= 1e-7  # beta, observed 1.2e-8
    assert np.abs(app[9::10, 2] - ref_csv[1:, 9]).max() <= 2e-5  # rotor speed, observed 3.7e-6
    assert abs(ref_csv[0, 9] - ctrl.Omega_h) <= 1e-5  # row 0: Omega_h = sqrt(m g / k_f) = 884.0087


def _reference_loop_on(gyro, dt, T=6.0):
    """The reference MNV law (SPEC §7 item 4) on a plant with correct gravity, RK4, no direction delay."""
    b = bernardes2023().replace(gyro=gyro)
    ctrl = MNVController(b, reference_code=True, period=dt)
    return simulate(b, ctrl, reference_initial_state(b), T,
                    options=SimOptions(dt=dt, integrator="rk4", record_every=int(round(1e-3 / dt)),
                                       record_measured=False))


def test_complete_plant_departs_from_reference(ref_csv):
    """SPEC §7 checks: same closed loop with the rotor gyro restored.  Physical sign (rotor opposite to
    the body's spin, gyro 'full'): tilt below 2 deg after ~1.51 s (observed 1.513 s at RK4 1e-3), as
    without gyro (observed 1.513 s); the trajectory of m departs from the CSV by max|dm| = 7.7e-3
    (more than the 3e-3 cross-validation tolerance: the missing rotor speed in the reference code's
    gyro term is visible), while the gyro-free plant stays within 3e-4 (observed 2.3e-4).  Wrong
    sign: the tilt grows to ~67 deg in 6 s (observed 64.8 deg at RK4 1e-3, 65.2 at 1e-4, 66.0 with the
    reference Euler integrator)."""
    n = len(ref_csv)
    res = {g: _reference_loop_on(g, 1e-3) for g in ("full", "off", "wrong-sign")}
    for g, r in res.items():
        assert r.status[0] == ExitStatus.COMPLETED, g
    tilt = {g: np.degrees(r.tilt()[0]) for g, r in res.items()}
    dm = {g: np.abs(r.m()[0][:n] - ref_csv[:, 1:4]).max() for g, r in res.items()}
    t_full = settle_time(res["full"].t, tilt["full"])
    t_off = settle_time(res["off"].t, tilt["off"])
    assert t_full is not None and abs(t_full - 1.51) <= 0.1, t_full
    assert t_off is not None and abs(t_off - 1.51) <= 0.1, t_off
    assert tilt["full"][-1] < 0.01  # observed 2.1e-4 deg at 6 s
    assert 3e-3 < dm["full"] < 1.5e-2, dm["full"]  # observed 7.67e-3
    assert dm["off"] < 3e-4, dm["off"]  # observed 2.3e-4
    assert abs(tilt["wrong-sign"][-1] - 67.0) <= 5.0, tilt["wrong-sign"][-1]  # observed 64.8
    assert settle_time(res["wrong-sign"].t, tilt["wrong-sign"]) is None
    assert dm["wrong-sign"] > 0.3  # observed 0.39


@pytest.mark.slow
def test_complete_plant_departs_from_reference_dt_1e4(ref_csv):
    """As above at RK4 1e-4 s, controller every 1e-4 s (SPEC §7 checks; ~26 s): settle 1.513 s,
    max|dm| vs CSV 7.68e-3; wrong sign 65.2 deg at 6 s."""
    n = len(ref_csv)
    r = _reference_loop_on("full", 1e-4)
    t_full = settle_time(r.t, np.degrees(r.tilt()[0]))
    assert t_full is not None and abs(t_full - 1.51) <= 0.1
    assert 3e-3 < np.abs(r.m()[0][:n] - ref_csv[:, 1:4]).max() < 1.5e-2
    r = _reference_loop_on("wrong-sign", 1e-4)
    assert abs(np.degrees(r.tilt()[0, -1]) - 67.0) <= 5.0


def test_integrators_momentum(bern, bern_hover):
    """SPEC §7: the reference code's explicit Euler on the body-frame velocity makes the speed grow by
    |1 + i w dt| per step; ours ('rk4', 'euler' on v^E) conserves it.  Upright spin at hover under MNV
    (f = m g exactly along e_z, translational drag neglected), initial horizontal velocity 1 m/s,
    dt = 1e-3 s, 5 s: rk4 and euler keep |v| = 1 to 1e-12 (observed exact), euler-body reaches
    (1 + (w dt)^2)^(n/2) = 2.1191 (observed to 4e-13)."""
    x0 = hover_state(bern_hover, 0.0)
    x0[VELOCITY] = [1.0, 0.0, 0.0]
    wbar = bern_hover.omega_bar
    for integ in ("rk4", "euler", "euler-body"):
        r = simulate(bern, MNVController(bern), x0, 5.0, options=SimOptions(dt=1e-3, integrator=integ))
        speed = np.linalg.norm(r.velocity[0, -1])
        expect = 1.0 if integ != "euler-body" else (1.0 + (wbar * 1e-3) ** 2) ** (5000 / 2)
        assert abs(speed - expect) <= 1e-9 * expect, (integ, speed, expect)
    assert expect > 2.1


# ----------------------------------------------------------------------------------------------
# 2. Hover holds
# ----------------------------------------------------------------------------------------------

def _hold_deviation(r, hover, member=0, after=0.0):
    """max |C/L position| [m] and max |C/L roll, pitch| [rad] of ``member`` over the records at t >= ``after``."""
    cl = r.to_cl(hover)[member][r.t >= after]
    return np.abs(cl[:, 0:3]).max(), np.abs(cl[:, 6:8]).max()


#: C/L deviation (SPEC §1 order s, v, phi, theta, psi, omega, f_P) of the perturbed hover-hold member:
#: 5 cm / 2 cm/s / 2 deg / 0.3 rad/s / 0.05 N.  Without feedback (u = f_bar) the position offset and the
#: velocity never decay (the monospinner's open loop has the marginal modes 0 and +-omega_bar i, SPEC §2.1),
#: so a controller that does not act leaves >= 5 cm where the closed loop leaves < 0.2 mm.
HOLD_DEV = np.r_[0.05, -0.03, 0.02, 0.02, 0.01, -0.02, np.radians([2.0, -1.5]), 0.0, 0.3, -0.2, 0.1, 0.05]


#: attitude-only perturbation for the attitude-only MNV law: C/L roll/pitch (3, -2) deg, rates (0.5, -0.3, 0.2) rad/s.
MNV_HOLD_DEV = np.r_[np.zeros(6), np.radians([3.0, -2.0]), 0.0, 0.5, -0.3, 0.2, 0.0]


def _hold_pair(hover, dev=HOLD_DEV):
    """The exact relaxed hover and the perturbation ``dev`` (C/L, 13) of it (2 members)."""
    return np.array([hover_state(hover, 0.0), from_cl(hover, dev, 0.0)])


def test_hover_holds_monospinner_lqr(mono, mono_hover, mono_lqr):
    """Zhang2019 (44)-(45): the continuous LQR at 1 kHz, no noise, 10 s.  (a) Starting exactly at the relaxed
    hover the C/L deviation stays within 1 mm / 1e-4 rad (observed 2.0e-10 m, 2.8e-11 rad).  (b) From the
    HOLD_DEV perturbation (5 cm, 2 deg) it returns: over 9-10 s within 2e-4 m / 5e-5 rad (observed
    3.9e-5 m, 1.0e-5 rad), which the open loop (K = 0, position offset kept) cannot give."""
    r = simulate(mono, mono_lqr, _hold_pair(mono_hover), 10.0, options=SimOptions(record_measured=False))
    assert list(r.status) == [ExitStatus.COMPLETED] * 2
    pos, att = _hold_deviation(r, mono_hover)
    assert pos <= 1e-3 and att <= 1e-4
    assert pos <= 1e-8 and att <= 1e-9, (pos, att)  # regression guard
    pos, att = _hold_deviation(r, mono_hover, member=1, after=9.0)
    assert pos <= 2e-4 and att <= 5e-5, (pos, att)


def test_hover_holds_monospinner_discrete_lqr_kalman(mono, mono_hover):
    """Zhang2019 (46)-(50): discrete LQR at 1 kHz with the steady-state Kalman filter (49), noise off, 10 s.
    (a) From hover: within 1 mm / 1e-4 rad (observed ~1e-10).  (b) From HOLD_DEV with the estimate starting
    at 0 (the filter must find the deviation): over 9-10 s within 2e-4 m / 5e-5 rad (observed 6.5e-5 m,
    1.7e-5 rad); without feedback or without filter gain the 5 cm offset stays."""
    d = lqr_for_vehicle(mono, hover=mono_hover, dt=1e-3)
    c = DiscreteLQRKalman(d, meas_sigma=MEAS_SIGMA, act_sigma=0.1)
    r = simulate(mono, c, _hold_pair(mono_hover), 10.0, options=SimOptions(record_measured=False))
    assert list(r.status) == [ExitStatus.COMPLETED] * 2
    pos, att = _hold_deviation(r, mono_hover)
    assert pos <= 1e-3 and att <= 1e-4
    assert pos <= 1e-8 and att <= 1e-9, (pos, att)
    pos, att = _hold_deviation(r, mono_hover, member=1, after=9.0)
    assert pos <= 2e-4 and att <= 5e-5, (pos, att)


@pytest.mark.parametrize("kw", [dict(), pytest.param(dict(kappa=0), marks=pytest.mark.slow), dict(reference_code=True)],
                         ids=["kappa1", "kappa0", "code"])  # kappa 0 decays like kappa 1 (-0.469 1/s): slow
def test_hover_holds_bernardes_mnv(bern, bern_hover, kw):
    """Bernardes2023 Sec. 6 / BernardesThesis (8.30)-(8.36): upright spin at hover, MNV (Table 2 gains,
    or the reference code's), no noise, 10 s.  (a) From the hover: within 1 mm / 1e-4 rad (observed 9e-14 m,
    0 rad).  (b) From MNV_HOLD_DEV (C/L roll/pitch (3, -2) deg, rate errors (0.5, -0.3, 0.2) rad/s; tilt 3.61 deg):
    the tilt decays; the Table 2 gains with the slowest closed-loop mode -0.469 1/s of
    test_linear_vs_nonlinear_bernardes_mnv: tilt(10 s) / tilt(5 s) = exp(-0.469 * 5) (rate fitted from
    the two: -0.469 observed for kappa 0 and 1, asserted within 0.01), 0.036 deg at 10 s (asserted
    < 0.1 deg); the reference-code gains are ~4x faster: rate -2.05 1/s fitted over 2-5 s (observed
    -2.045, asserted within 0.03), < 1e-3 deg at 10 s (observed 0).  Without the rate loop (K_p = 0) the
    tilt stays at ~4 deg."""
    r = simulate(bern, MNVController(bern, **kw), _hold_pair(bern_hover, MNV_HOLD_DEV), 10.0,
                 options=SimOptions(record_measured=False))
    assert list(r.status) == [ExitStatus.COMPLETED] * 2
    pos, att = _hold_deviation(r, bern_hover)
    assert pos <= 1e-3 and att <= 1e-4
    assert pos <= 1e-10 and att <= 1e-10, (pos, att)
    tilt = np.degrees(r.tilt()[1])
    assert tilt[0] == pytest.approx(3.605, abs=1e-3)
    k2, k5 = np.searchsorted(r.t, [2.0 - 1e-9, 5.0 - 1e-9])
    if kw.get("reference_code"):
        rate = np.log(tilt[k5] / tilt[k2]) / (r.t[k5] - r.t[k2])
        assert rate == pytest.approx(-2.05, abs=0.03), rate
        assert tilt[-1] <= 1e-3, tilt[-1]
    else:
        rate = np.log(tilt[-1] / tilt[k5]) / (r.t[-1] - r.t[k5])
        assert rate == pytest.approx(-0.469, abs=0.01), rate
        assert tilt[-1] <= 0.1, tilt[-1]


# ----------------------------------------------------------------------------------------------
# 3. Monospinner hand launch (Zhang2019 Sec. 7.2, Fig. 9)
# ----------------------------------------------------------------------------------------------

def test_monospinner_hand_launch(mono, mono_hover, mono_lqr):
    """Zhang2019 Fig. 9: initial rates 30 % off the equilibrium (0.7 and 1.3 omega_bar) and roll and pitch
    20 deg off; the continuous LQR recovers.  Observed (8 s, RK4 1 ms): roll/pitch within 2 deg from
    4.74 s (0.7) and 5.66 s (1.3); max position deviation after 5 s 0.081 m and 0.237 m; thrust
    saturated in 18.0 % and 25.3 % of the control periods.  Asserted: position within 0.5 m of the hover
    circle after 5 s for both (and the observed 0.081 / 0.237 m within 0.02 m); roll/pitch within 2 deg after
    5 s for 0.7 omega_bar and after 6 s for 1.3 omega_bar (it needs 5.66 s, longer than the 5 s of the
    brief); the saturated fractions within 2 points of the observed (regression guards)."""
    x0 = []
    for fac in (0.7, 1.3):
        dev = np.zeros(13)
        dev[6] = dev[7] = np.radians(20.0)
        x = from_cl(mono_hover, dev, 0.0)
        x[RATES] = fac * mono_hover.omega_B
        x0.append(x)
    r = simulate(mono, mono_lqr, np.array(x0), 8.0, options=SimOptions(record_measured=False))
    assert list(r.status) == [ExitStatus.COMPLETED] * 2
    cl = r.to_cl(mono_hover)
    rp = np.degrees(np.abs(cl[:, :, 6:8]).max(axis=2))
    pos = np.linalg.norm(cl[:, :, 0:3], axis=2)
    after5 = r.t >= 5.0
    after6 = r.t >= 6.0
    assert pos[:, after5].max() <= 0.5, pos[:, after5].max(axis=1)
    np.testing.assert_allclose(pos[:, after5].max(axis=1), [0.081, 0.237], rtol=0, atol=0.02)
    assert rp[0, after5].max() <= 2.0, rp[0, after5].max()  # observed 1.33 deg
    assert rp[1, after6].max() <= 2.0, rp[1, after6].max()
    ts = [settle_time(r.t, rp[k]) for k in range(2)]
    assert ts[0] is not None and 4.2 <= ts[0] <= 5.0, ts  # observed 4.74 s
    assert ts[1] is not None and 5.1 <= ts[1] <= 6.0, ts  # observed 5.66 s
    assert rp[:, -1].max() <= 0.5  # still converging at 8 s
    assert np.all(r.saturation_frequency > 0.05)  # the launch transient saturates the thrust
    np.testing.assert_allclose(r.saturation_frequency, [0.180, 0.253], rtol=0, atol=0.02)


# ----------------------------------------------------------------------------------------------
# 4. Linear vs nonlinear closed loops
# ----------------------------------------------------------------------------------------------

CL_REDUCED = [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12]  # to_cl order without delta psi = (58) order


def test_linear_vs_nonlinear_monospinner_lqr(mono, mono_hover, mono_lqr):
    """Zhang2019 (43)-(46): the nonlinear closed loop from a C/L perturbation of size delta follows the
    sampled linear closed loop x[k+1] = (A_d - B_d K) x[k] (ZOH at 1 kHz, the controller's rate) with an
    error of second order: max|x/delta - x_lin| = 6.8e-3, 3.4e-3, 1.7e-3 for delta = 1e-3, 5e-4,
    2.5e-4 (ratio 4.00); plant RK4 at 5e-4 s.  The continuous expm((A - B K) t) differs by ~0.1
    (relative): the 1 ms ZOH is not negligible at ~25 rad/s."""
    d = mono_lqr.design
    md = discretize(d.model, 1e-3)
    Acl = md.A - md.B @ d.K
    direction = np.random.default_rng(1).standard_normal(12)
    direction /= np.abs(direction).max()
    scales = (1e-3, 5e-4, 2.5e-4)
    x0 = []
    for s in scales:
        dev = np.zeros(13)
        dev[CL_REDUCED] = s * direction
        x0.append(from_cl(mono_hover, dev, 0.0))
    r = simulate(mono, mono_lqr, np.array(x0), 3.0, options=SimOptions(dt=5e-4, record_every=2, record_measured=False))
    assert list(r.status) == [ExitStatus.COMPLETED] * 3
    cl = r.to_cl(mono_hover)[:, :, CL_REDUCED]
    pred = np.empty((len(r.t), 12))
    xk = direction.copy()
    for k in range(len(r.t)):
        pred[k] = xk
        xk = Acl @ xk
    rel = [np.abs(cl[j] / s - pred).max() for j, s in enumerate(scales)]
    assert rel[0] <= 1.5e-2, rel  # observed 6.8e-3
    ratios = [rel[0] * scales[0] / (rel[1] * scales[1]), rel[1] * scales[1] / (rel[2] * scales[2])]
    assert all(3.0 <= q <= 5.0 for q in ratios), ratios  # observed 4.00, 4.00
    Ac = d.model.A - d.model.B @ d.K
    cont = np.array([scipy.linalg.expm(Ac * t) @ direction for t in r.t])
    assert 0.03 < np.abs(cl[0] / scales[0] - cont).max() < 0.3  # observed 0.099


def _sampled_mnv_loop(v, hover, ctrl, T):
    """x[k+1] = (A_d + B_d J) x[k]: ZOH (period T [s]) of spinlin.analysis.linearize's 12-state C/L model with
    input delta F^C, J = dF^C/dx of the MNV command at hover (central differences, 1e-6), F^C = R^CB k_f
    Omega^2 (s_a c_b, s_a s_b, c_a) (Bernardes2023 (19), (24))."""
    md = discretize(linearize(v, hover), T)
    eps = 1e-6
    dev = np.zeros((24, 13))
    dev[:12, :12], dev[12:, :12] = eps * np.eye(12), -eps * np.eye(12)
    cmd, _ = ctrl.command(0.0, from_cl(hover, dev, 0.0), ctrl.initial_state(24))
    a, b, w = cmd.T
    F_B = (v.k_f * w**2)[:, None] * np.column_stack([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)])
    F_C = F_B @ hover.R_CB.T
    J = (F_C[:12] - F_C[12:]).T / (2 * eps)
    return md.A + md.B @ J


def test_linear_vs_nonlinear_bernardes_mnv(bern, bern_hover):
    """BernardesThesis (8.30)-(8.36) on bernardes2023 (Table 2 gains, kappa = 1): linearise the sampled
    closed loop about the upright hover by central differences (one 1 ms control period, C/L
    coordinates of SPEC §1 with the fixed completion of the upright spin) and propagate it; the
    nonlinear response from perturbations of size delta follows with a second-order error (observed
    max|x/delta - x_lin| = 4.9e-4, 2.4e-4, 1.2e-4, ratio 4.00), and doubling the perturbation doubles
    the deviation to 1 % (observed 2.8e-5 relative).  The same sampled loop built from the linear plant
    (linearize + ZOH) and the Jacobian of the MNV command agrees entrywise (1e-6 of max|Phi|; observed
    3.2e-9).  Closed-loop modes s = log(z)/T of the linearisation, asserted to half a unit of the printed
    digits: the nutation pair -118.7 +- 44.4i (shifted by the 17.33 rad/s frame rotation), -2.02,
    -0.469 +- 17.23i (observed -118.743 +- 44.423i, -2.0204, -0.4688 +- 17.2290i), and 7 neutral modes,
    0 (x3) and +-omega_bar i (x2) within 1e-3 1/s (positions, velocities and spin phase are not
    controlled by the attitude-only MNV)."""
    c = MNVController(bern)
    direction = np.random.default_rng(2).standard_normal(12)
    direction /= np.abs(direction).max()
    scales = (1e-3, 5e-4, 2.5e-4)
    eps = 1e-6
    x0 = []
    for s in scales:
        dev = np.zeros(13)
        dev[:12] = s * direction
        x0.append(from_cl(bern_hover, dev, 0.0))
    for i in range(12):
        for sg in (1.0, -1.0):
            dev = np.zeros(13)
            dev[i] = sg * eps
            x0.append(from_cl(bern_hover, dev, 0.0))
    r = simulate(bern, c, np.array(x0), 3.0, options=SimOptions(record_measured=False))
    assert np.all(r.status == ExitStatus.COMPLETED)
    cl = r.to_cl(bern_hover)[:, :, :12]  # tau_mot = 0: f_P carries no dynamics
    Phi = np.empty((12, 12))
    for i in range(12):
        Phi[:, i] = (cl[3 + 2 * i, 1] - cl[4 + 2 * i, 1]) / (2 * eps)
    mu = np.abs(np.linalg.eigvals(Phi))
    assert mu.max() <= 1.0 + 1e-6 and np.sum(mu < 0.999) >= 3  # stable attitude, neutral rest
    # the same sampled loop from the linear plant (SPEC §4 linearize, ZOH over the 1 ms period) and the
    # Jacobian of the MNV command (as the thrust vector F^C), by another path than the simulation
    Phi_lin = _sampled_mnv_loop(bern, bern_hover, c, 1e-3)
    assert np.abs(Phi - Phi_lin).max() <= 1e-6 * np.abs(Phi).max(), np.abs(Phi - Phi_lin).max()
    modes = np.log(np.linalg.eigvals(Phi).astype(complex)) / 1e-3  # s = log(z) / T
    wbar = bern_hover.omega_bar  # 17.33 rad/s
    for want, tol in ((-118.7 + 44.4j, 0.07), (-118.7 - 44.4j, 0.07), (-2.02, 0.005),
                      (-0.469 + 17.23j, 0.005), (-0.469 - 17.23j, 0.005)):  # printed digits, half a unit
        assert np.min(np.abs(modes - want)) <= tol, (want, modes)
    neutral = np.abs(modes.real) <= 1e-3
    assert neutral.sum() == 7, modes
    assert np.all(np.minimum(np.abs(modes[neutral]), np.abs(np.abs(modes[neutral].imag) - wbar)) <= 1e-3), modes
    pred = np.empty((len(r.t), 12))
    xk = direction.copy()
    for k in range(len(r.t)):
        pred[k] = xk
        xk = Phi @ xk
    rel = [np.abs(cl[j] / s - pred).max() for j, s in enumerate(scales)]
    assert rel[0] <= 2e-3, rel  # observed 4.9e-4
    ratios = [rel[0] * scales[0] / (rel[1] * scales[1]), rel[1] * scales[1] / (rel[2] * scales[2])]
    assert all(3.0 <= q <= 5.0 for q in ratios), ratios  # observed 4.00
    d1, d2 = cl[1], cl[0]  # delta = 5e-4 and 1e-3
    assert np.abs(d2 - 2 * d1).max() <= 0.01 * np.abs(d2).max()  # observed 2.8e-5


# ----------------------------------------------------------------------------------------------
# 5. Bernardes2023 Simulation 1 (Sec. 7.2, Table 3)
# ----------------------------------------------------------------------------------------------

SIM1_WAYPOINTS = np.radians([[45.0, 0.0], [45.0, 90.0], [45.0, 180.0], [45.0, -90.0], [45.0, 0.0]])  # Table 3
SIM1_SEGMENT = 2.5  # s per waypoint (the paper does not state the timing; Fig. 8 spans ~10 s)


def sim1_goal(t):
    """Goal middle normal vector (Bernardes2023 (93)-(94)) of Table 3's waypoints, switching every 2.5 s."""
    i = min(int(t // SIM1_SEGMENT), len(SIM1_WAYPOINTS) - 1)
    return goal_mnv(*SIM1_WAYPOINTS[i])


def _run_sim1(v, ctrl, T):
    Oh = np.sqrt(v.mass * G / v.k_f)
    x0 = np.array([0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0.3 * 0.02 * Oh, v.mass * G])  # at rest, upright
    r = simulate(v, ctrl, x0, T, options=SimOptions(record_measured=False))
    m = r.m()[0]
    errs = []
    for i in range(4):
        j = np.searchsorted(r.t, (i + 1) * SIM1_SEGMENT - 1e-9) - 1  # last record before the switch
        errs.append(np.linalg.norm(m[j] - goal_mnv(*SIM1_WAYPOINTS[i])))
    return r, np.array(errs)


def test_bernardes_simulation1_reference_gains(bern):
    """Bernardes2023 Sec. 7.2 / Table 3 on the complete plant (gyro 'full', correct gravity, RK4 1 ms),
    MNV with the reference code's gains (SPEC §7 item 4: P = m g, K_p = 0.5, order 1 = thesis kappa 0):
    status COMPLETED; |m - m_bar| before each switch = 0, 4.3e-3, 2.65e-2 (theta_2 = 180 deg, upside
    down), 4.6e-3 (observed), asserted < 0.05; final tilt 0.49 deg 2.5 s after returning to 0 deg
    (asserted < 2 deg).  The reference law clamps alpha and the rotor speed itself (SPEC §7 item 4);
    the simulator counts those clamps through ``MNVController.saturation_flags``: every waypoint
    switch drives alpha to its 30 deg clamp for some control periods."""
    c = MNVController(bern, reference_code=True, m_bar=sim1_goal)
    r, errs = _run_sim1(bern, c, 5 * SIM1_SEGMENT)
    assert r.status[0] == ExitStatus.COMPLETED
    assert np.all(errs < 0.05), errs
    assert np.degrees(r.tilt()[0, -1]) < 2.0
    assert np.degrees(r.tilt()[0]).max() > 175.0  # the 180 deg waypoint is (nearly) reached
    assert 4 <= r.saturation_count[0] <= 0.05 * r.n_control_steps  # clamps at the switches only


def test_bernardes_simulation1_thesis_gains(bern):
    """Same with BernardesThesis Table 9.2 / Bernardes2023 Table 2 (kappa = 1, P = I, K_p = 0.7,
    Omega = sqrt(m g/k_f)).  These gains are ~4x slower (tilt decays like exp(-0.47 t), vs exp(-2.05 t)
    for the code gains; both asserted in test_hover_holds_bernardes_mnv): observed |m - m_bar| before
    the switches 0, 0.198, 0.285, 0.246 (asserted < 0.35 and > 0.1: they do not reach the goals in
    2.5 s), tilt 24.7 deg at the return to 0 deg; with the last goal held 8.5 s the final tilt is
    1.46 deg (asserted < 2 deg)."""
    c = MNVController(bern, kappa=1, m_bar=sim1_goal)
    r, errs = _run_sim1(bern, c, 4 * SIM1_SEGMENT + 8.5)
    assert r.status[0] == ExitStatus.COMPLETED
    assert np.all(errs[1:] < 0.35) and np.all(errs[1:] > 0.1), errs
    tilt = np.degrees(r.tilt()[0])
    j = np.searchsorted(r.t, 5 * SIM1_SEGMENT)
    assert 15.0 < tilt[j] < 35.0, tilt[j]  # observed 24.7 deg
    assert tilt[-1] < 2.0, tilt[-1]  # observed 1.46 deg


# ----------------------------------------------------------------------------------------------
# 6. Engine behaviour
# ----------------------------------------------------------------------------------------------

def test_kernel_equals_numpy_monospinner_noise(mono, mono_hover, mono_lqr):
    """The compiled plant kernel integrates exactly spinlin.model.dynamics.state_derivative: with sensor noise,
    actuator noise, random torques/forces and an impulse (same seed), 1 s, 3 members: the two
    backends agree to 1e-10 (observed 2.5e-14)."""
    x0 = from_cl(mono_hover, np.r_[np.zeros(6), np.radians([5.0, -3.0, 0.0]), np.zeros(4)], 0.0)
    x0 = np.tile(x0, (3, 1))
    dist = Disturbances(torque_sigma=1e-3, force_sigma=0.01, impulses=((0.3, (0.01, 0.0, 0.0), 0.05),))
    kw = dict(rng=7, sensor=SENSOR, actuator=ActuatorModel(sigma=0.1), disturbances=dist)
    ra = simulate(mono, mono_lqr, x0, 1.0, backend="auto", **kw)
    rn = simulate(mono, mono_lqr, x0, 1.0, backend="numpy", **kw)
    assert np.abs(ra.x - rn.x).max() <= 1e-10
    assert np.abs(ra.cmd - rn.cmd).max() <= 1e-10
    assert np.array_equal(ra.saturation_count, rn.saturation_count)


def test_kernel_equals_numpy_bernardes_mnv(bern, bern_hover):
    """Kernel == numpy for the swashplateless plant under MNV, with random torques (Bernardes2023
    Sec. 7.3 type, scaled down) and sensor noise, 1 s: 1e-10 (observed 9e-16)."""
    x0 = hover_state(bern_hover, 0.0)
    x0[QUATERNION] = quat_from_axis_angle([1.0, 1.0, 0.0], np.radians(20.0))
    x0 = np.tile(x0, (2, 1))
    kw = dict(rng=11, sensor=SensorModel(sigma_rates=0.02, sigma_attitude=np.radians(0.2)),
              disturbances=Disturbances(torque_max=0.01))
    ra = simulate(bern, MNVController(bern), x0, 1.0, backend="auto", **kw)
    rn = simulate(bern, MNVController(bern), x0, 1.0, backend="numpy", **kw)
    assert np.abs(ra.x - rn.x).max() <= 1e-10
    assert np.abs(ra.applied - rn.applied).max() <= 1e-10


def _perturbed(v, rng, n):
    return perturb_vehicles(v, n, 0.05, rng)  # mass, principal moments and drag within 5 %, axes turned <= 0.01 rad


def test_batch_of_perturbed_vehicles_equals_single_runs(mono, mono_hover, mono_lqr, bern, bern_hover):
    """Zhang2019 Sec. 5.2.2 style batch (mass, inertia, drag perturbed by 5 %): a batch of N different
    vehicles gives the same trajectories as N single runs (1e-12; observed 6e-15 for the monospinner,
    0 for bernardes2023)."""
    rng = np.random.default_rng(3)
    vs = _perturbed(mono, rng, 3)
    x0 = np.tile(hover_state(mono_hover, 0.0), (3, 1))
    rb = simulate(vs, mono_lqr, x0, 1.0)
    for i in range(3):
        ri = simulate(vs[i], mono_lqr, x0[i], 1.0)
        assert np.abs(ri.x[0] - rb.x[i]).max() <= 1e-12
        assert np.abs(ri.cmd[0] - rb.cmd[i]).max() <= 1e-12
    assert np.abs(rb.x[0] - rb.x[1]).max() > 1e-3  # the members really differ
    bs = _perturbed(bern, rng, 3)
    xb = np.tile(hover_state(bern_hover, 0.0), (3, 1))
    xb[:, QUATERNION] = quat_from_axis_angle([0.0, 1.0, 0.0], np.radians(30.0))
    c = MNVController(bern)
    rb = simulate(bs, c, xb, 1.0)
    for i in range(3):
        ri = simulate(bs[i], c, xb[i], 1.0)
        assert np.abs(ri.x[0] - rb.x[i]).max() <= 1e-12


def test_seeding(mono, mono_hover, mono_lqr):
    """All randomness flows from rng: the same seed gives identical arrays, a different seed different
    ones; a Generator and its int seed are equivalent."""
    x0 = np.tile(hover_state(mono_hover, 0.0), (2, 1))
    kw = dict(sensor=SENSOR, actuator=ActuatorModel(sigma=0.1), disturbances=Disturbances(torque_sigma=1e-4))
    r1 = simulate(mono, mono_lqr, x0, 0.3, rng=5, **kw)
    r2 = simulate(mono, mono_lqr, x0, 0.3, rng=np.random.default_rng(5), **kw)
    r3 = simulate(mono, mono_lqr, x0, 0.3, rng=6, **kw)
    for a in ("x", "y", "cmd", "applied"):
        assert np.array_equal(getattr(r1, a), getattr(r2, a)), a
    assert np.abs(r1.x - r3.x).max() > 1e-6
    assert np.abs(r1.y - r3.y).max() > 1e-4
    assert np.abs(r1.x[0] - r1.x[1]).max() > 1e-6  # members get independent draws


def test_exit_statuses(mono, mono_hover, mono_lqr):
    """Each member ends with its own ExitStatus and t_end, never an exception: (0) hover -> COMPLETED at
    2 s; (1) rates 1e200 rad/s -> non-finite after the first step -> DIVERGED, t_end = 1 ms; (2) 9.9 m
    from the origin flying outward at 5 m/s, exit radius 10 m -> LEFT_RADIUS at t_end = 21 ms
    (observed); (3) hand-launch state (20 deg roll/pitch, 0.7 omega_bar; |w| = 18 rad/s at start,
    transient peak 28.75 rad/s at 1.08 s), max_rate = 27 rad/s (hover |w| = 25.66) -> OVER_SPIN
    at 0 < t_end < 1.1 s.  Records after t_end are NaN; the last valid state is finite."""
    x0 = np.tile(hover_state(mono_hover, 0.0), (4, 1))
    x0[1, RATES] = 1e200
    x0[2, POSITION] = [9.9, 0.0, 0.0]
    x0[2, VELOCITY] = [5.0, 0.0, 0.0]
    dev = np.zeros(13)
    dev[6] = dev[7] = np.radians(20.0)
    x0[3] = from_cl(mono_hover, dev, 0.0)
    x0[3, RATES] = 0.7 * mono_hover.omega_B
    r = simulate(mono, mono_lqr, x0, 2.0, options=SimOptions(exit_radius=10.0, max_rate=27.0))
    assert list(r.status) == [ExitStatus.COMPLETED, ExitStatus.DIVERGED, ExitStatus.LEFT_RADIUS,
                              ExitStatus.OVER_SPIN]
    assert r.status.dtype.kind == "i"  # integer codes of the IntEnum
    assert (r.status == ExitStatus.COMPLETED).tolist() == r.completed.tolist() == [True, False, False, False]
    assert [ExitStatus(int(s)).name for s in r.status] == ["COMPLETED", "DIVERGED", "LEFT_RADIUS", "OVER_SPIN"]
    assert r.t_end[0] == pytest.approx(2.0)
    assert r.t_end[1] == pytest.approx(1e-3)
    assert r.t_end[2] == pytest.approx(0.021, abs=1.5e-3)
    assert 0.0 < r.t_end[3] < 1.1
    assert np.all(np.isfinite(r.x[0]))
    for i in (2, 3):
        last = np.nonzero(np.isfinite(r.x[i, :, 0]))[0][-1]
        assert r.t[last] <= r.t_end[i] + 1e-9
        assert np.all(np.isnan(r.x[i, last + 1:]))
        assert np.all(np.isfinite(r.x[i, last]))
    assert np.linalg.norm(r.position[2, np.isfinite(r.x[2, :, 0])], axis=1).max() <= 10.0
    assert np.linalg.norm(r.rates[3, np.isfinite(r.x[3, :, 0])], axis=1).max() <= 27.0


def test_input_validation(mono, mono_hover, mono_lqr, bern, bern_hover):
    """Noise or disturbances without rng -> ValueError; controller period not a multiple of dt ->
    ValueError (SimOptions docs)."""
    x0 = hover_state(mono_hover, 0.0)
    with pytest.raises(ValueError, match="rng"):
        simulate(mono, mono_lqr, x0, 0.1, sensor=SENSOR)
    with pytest.raises(ValueError, match="rng"):
        simulate(mono, mono_lqr, x0, 0.1, actuator=ActuatorModel(sigma=0.1))
    with pytest.raises(ValueError, match="rng"):
        simulate(mono, mono_lqr, x0, 0.1, disturbances=Disturbances(torque_max=0.01))
    with pytest.raises(ValueError, match="multiple"):
        simulate(mono, LQRController(mono_lqr.design, period=1.5e-3), x0, 0.1)
    with pytest.raises(ValueError, match="multiple"):
        simulate(mono, mono_lqr, x0, 0.1, options=SimOptions(dt=3e-4))
    with pytest.raises(ValueError, match="multiple"):
        simulate(bern, MNVController(bern, period=1e-3), hover_state(bern_hover, 0.0), 0.1,
                 options=SimOptions(dt=7e-4))
    # controller / plant kind mismatch
    with pytest.raises(ValueError):
        simulate(bern, mono_lqr, hover_state(bern_hover, 0.0), 0.1)


def test_saturation_counting(mono, mono_hover, mono_lqr):
    """Zhang2019 (50)/(54b): hover f = 2.119 N, f_max = 2.83 N, f_min = 0.  With actuator noise sigma = 0.5 N
    the thrust limit is active in some control periods: P(f_bar + w > f_max) = Q(1.415) = 7.85 % for the noise
    alone (normal tail; f_min is 4.2 sigma away, 1e-5); the closed loop's own response to the noise only
    adds variance.  Observed 8.85 % and 8.30 %; asserted for the mean over the 4000 periods: at least
    7.85 % - 5 binomial SE (SE = 0.43 %), at most 12 %.  With the limits off the count is 0 and the
    applied thrust exceeds f_max."""
    x0 = np.tile(hover_state(mono_hover, 0.0), (2, 1))
    r = simulate(mono, mono_lqr, x0, 2.0, rng=3, actuator=ActuatorModel(sigma=0.5))
    assert r.n_control_steps == 2000
    assert np.all(r.saturation_count > 0)
    p_noise = 0.0785
    se = np.sqrt(p_noise * (1 - p_noise) / 4000)
    assert p_noise - 5 * se <= r.saturation_frequency.mean() <= 0.12, r.saturation_frequency
    assert np.nanmax(r.applied) <= mono.f_max + 1e-12
    r0 = simulate(mono, mono_lqr, x0, 2.0, rng=3, actuator=ActuatorModel(sigma=0.5, saturate=False))
    assert np.all(r0.saturation_count == 0)
    assert np.nanmax(r0.applied) > mono.f_max
    rq = simulate(mono, mono_lqr, x0, 2.0)  # noise-free hover never saturates
    assert np.all(rq.saturation_count == 0)


def test_block_rng_members_independent_of_batch_composition(mono, mono_hover, mono_lqr):
    """A sequence of generators gives each contiguous block its own stream (design sweeps, issue
    'every point has its own seed'): block 2 of a 3-block batch equals that block simulated alone
    (exactly, 0 difference), with sensor, actuator and disturbance noise on."""
    from spinlin.sim.simulation import BlockRNG

    sens = SensorModel(sigma_position=1e-3, sigma_attitude=0.01, sigma_rates=0.02, sigma_motor=0.01)
    kw = dict(sensor=sens, actuator=ActuatorModel(sigma=0.1), disturbances=Disturbances(torque_sigma=1e-3))
    x0 = np.tile(hover_state(mono_hover, 0.0), (6, 1))
    r = simulate(mono, mono_lqr, x0, 0.3, rng=[np.random.default_rng(s) for s in (1, 2, 3)], **kw)
    r2 = simulate(mono, mono_lqr, x0[2:4], 0.3, rng=[np.random.default_rng(2)], **kw)
    np.testing.assert_array_equal(r.x[2:4], r2.x)
    assert np.abs(r.x[0] - r.x[2]).max() > 0  # different seeds, different noise
    with pytest.raises(ValueError, match="equal blocks"):
        BlockRNG([np.random.default_rng(0)] * 4, 6)


def test_result_labels(mono, mono_hover, mono_lqr):
    """SimResult names the blocks of the state (spinlin.model.state): position, velocity, quaternion, rates
    and motor_force are views of x with shapes (N, T, 3/3/4/3) and (N, T); m(), tilt() use the quaternion."""
    x0 = np.tile(hover_state(mono_hover, 0.0), (2, 1))
    r = simulate(mono, mono_lqr, x0, 0.05)
    N, T = r.x.shape[:2]
    for name, sl, k in (("position", POSITION, 3), ("velocity", VELOCITY, 3), ("quaternion", QUATERNION, 4),
                        ("rates", RATES, 3)):
        a = getattr(r, name)
        assert a.shape == (N, T, k), name
        assert np.shares_memory(a, r.x), name
        np.testing.assert_array_equal(a, r.x[..., sl])
    assert r.motor_force.shape == (N, T)
    np.testing.assert_array_equal(r.motor_force, r.x[..., 13])
    np.testing.assert_array_equal(r.rates, r.x[..., 10:13])  # the layout itself (SPEC §2)
    np.testing.assert_array_equal(r.tilt(), tilt_angle(r.quaternion))


def test_models_reexported_and_backend_checked(mono, mono_hover, mono_lqr):
    """The sensor/actuator/disturbance models live in spinlin.model.noise and stay importable from
    spinlin.sim.simulation; an unknown backend is a ValueError."""
    from spinlin.model import noise as models
    from spinlin.sim import simulation

    for name in ("SensorModel", "ActuatorModel", "ActuatorLimits", "Disturbances", "BlockRNG"):
        assert getattr(simulation, name) is getattr(models, name)
    with pytest.raises(ValueError, match="backend"):
        simulate(mono, mono_lqr, hover_state(mono_hover, 0.0), 0.01, backend="cuda")


# ----------------------------------------------------------------------------------------------
# Argument checks of simulate() and SimOptions (issue #10): InputError (a ValueError) naming the
# field, raised before the first step; never IndexError / ZeroDivisionError / AttributeError / TypeError.
# ----------------------------------------------------------------------------------------------

def _input_error(fn, *needles):
    from spinlin.errors import InputError

    with pytest.raises(InputError) as info:
        fn()
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 400, msg
    for n in needles:
        assert n in msg, (n, msg)
    return info.value


def test_zero_or_non_unit_quaternion_is_refused(mono, mono_hover, mono_lqr):
    """A zero quaternion made the compiled kernel raise ZeroDivisionError (and the numpy backend run NaN);
    a non-unit one is recorded and measured as given.  Both are refused naming x0 and the member."""
    for backend in ("auto", "numpy"):
        x0 = np.tile(hover_state(mono_hover, 0.0), (3, 1))
        x0[2, QUATERNION] = 0.0
        e = _input_error(lambda x0=x0, backend=backend: simulate(mono, mono_lqr, x0, 0.01, backend=backend),
                         "initial_state[2] quaternion", "x0[6:10]", "norm 0")
        assert e.field == "initial_state[2] quaternion"
    x0 = hover_state(mono_hover, 0.0)
    x0[QUATERNION] *= 1.01
    _input_error(lambda: simulate(mono, mono_lqr, x0, 0.01), "unit quaternion", "norm 1.01")
    x0 = hover_state(mono_hover, 0.0)
    x0[RATES.start] = np.nan
    _input_error(lambda: simulate(mono, mono_lqr, x0, 0.01), "initial_state[0]", "finite")
    _input_error(lambda: simulate(mono, mono_lqr, np.zeros((0, 14)), 0.01), "initial_state", "N >= 1")
    _input_error(lambda: simulate(mono, mono_lqr, np.zeros(13), 0.01), "initial_state", "(14,)")
    _input_error(lambda: simulate(mono, mono_lqr, "hover", 0.01), "initial_state", "numbers")


@pytest.mark.parametrize("duration,needle", [
    (0.0004, "at least one plant step dt = 0.001 s"),  # was: "completed" with 0 steps
    (0.0015, "whole number of plant steps dt = 0.001 s (it is 1.5 steps"),  # was: ran 2 ms
    (0.0, "must be > 0 s"), (-1.0, "must be > 0 s"), (np.inf, "finite"), (np.nan, "finite"), ("1", "real number"),
])
def test_duration_is_a_whole_number_of_steps(mono, mono_hover, mono_lqr, duration, needle):
    e = _input_error(lambda: simulate(mono, mono_lqr, hover_state(mono_hover, 0.0), duration), "'duration'", needle)
    assert e.field == "duration"


def test_duration_stops_exactly(mono, mono_hover, mono_lqr):
    """A duration that is a whole number of steps but not of control periods stops exactly at it."""
    r = simulate(mono, mono_lqr, hover_state(mono_hover, 0.0), 0.0125, options=SimOptions(dt=5e-4))
    assert r.t_end[0] == pytest.approx(0.0125, abs=1e-15) and r.completed[0]
    assert r.t[-1] <= 0.0125 + 1e-15


def test_records_that_cannot_fit_are_refused(mono, mono_hover, mono_lqr):
    """--duration 1e6 allocated 104 GiB for x alone and died: the records are estimated first
    (record_bytes: 8 T (1 + N (14 (1 + y) + 2 nc)) with T = n_steps // record_every + 1) and refused over
    SimOptions.max_record_bytes (8 GiB) with the estimate in the message."""
    from spinlin.sim.simulation import MAX_RECORD_BYTES, record_bytes

    assert MAX_RECORD_BYTES == 8 * 2**30
    assert record_bytes(1, 10, 1, "fixed-axis", True) == 8 * 11 * (1 + 30)
    assert record_bytes(4, 100, 10, "swashplateless", False) == 8 * 11 * (1 + 4 * 20)
    x0 = hover_state(mono_hover, 0.0)
    need = record_bytes(1, 10**9, 1, "fixed-axis", True) / 2**30
    e = _input_error(lambda: simulate(mono, mono_lqr, x0, 1e6), "'duration'", f"{need:.3g} GiB",
                     "1000000001 records x 1 member(s) x 30 floats", "max_record_bytes = 8 GiB", "record_every")
    assert e.field == "duration"
    # the limit is the stated one: just over it refuses, just under it runs
    n = record_bytes(2, 100, 1, "fixed-axis", True)
    x2 = np.tile(x0, (2, 1))
    _input_error(lambda: simulate(mono, mono_lqr, x2, 0.1, options=SimOptions(record_every=1, max_record_bytes=n - 1)),
                 "max_record_bytes")
    r = simulate(mono, mono_lqr, x2, 0.1, options=SimOptions(record_every=1, max_record_bytes=n))
    assert sum(a.nbytes for a in (r.t, r.x, r.y, r.cmd, r.applied)) == n


@pytest.mark.parametrize("kw,needle", [
    ({"exit_radius": 0.0}, "'exit_radius' = 0.0: must be > 0 m (None: no limit)"),
    ({"exit_radius": np.inf}, "'exit_radius' = inf: must be finite (None: no limit)"),
    ({"exit_radius": np.nan}, "'exit_radius' = nan: must be finite"),
    ({"max_rate": -1.0}, "'max_rate' = -1.0: must be > 0 rad/s"),
    ({"max_rate": "fast"}, "'max_rate' = 'fast': must be a real number"),
    ({"dt": "1e-3"}, "'dt' = '1e-3': must be a real number"),
    ({"dt": 0.0}, "'dt' = 0.0: must be > 0 s"),
    ({"integrator": ["rk4"]}, "'integrator'"),
    ({"record_every": 0}, "'record_every' = 0"), ({"record_every": 1.5}, "'record_every' = 1.5"),
    ({"gravity_mirror": "no"}, "'gravity_mirror'"), ({"record_measured": None}, "'record_measured'"),
    ({"max_record_bytes": 0}, "'max_record_bytes'"), ({"max_record_bytes": np.nan}, "'max_record_bytes'"),
])
def test_sim_options_checked(kw, needle):
    e = _input_error(lambda: SimOptions(**kw), "SimOptions field", needle)
    assert e.field == next(iter(kw))


def test_sim_options_limits_off_by_none(mono, mono_hover, mono_lqr):
    """None (the default) is the documented "no limit"; a finite limit still stops the member."""
    assert SimOptions().exit_radius is None and SimOptions().max_rate is None
    x0 = hover_state(mono_hover, 0.0)
    x0[VELOCITY] = [5.0, 0.0, 0.0]
    for backend in ("auto", "numpy"):
        r = simulate(mono, mono_lqr, x0, 0.2, backend=backend)
        assert r.completed[0]
        r = simulate(mono, mono_lqr, x0, 0.2, options=SimOptions(exit_radius=0.1), backend=backend)
        assert r.status[0] == ExitStatus.LEFT_RADIUS


def test_simulate_argument_types(mono, mono_hover, mono_lqr, bern):
    x0 = hover_state(mono_hover, 0.0)

    def run(v=mono, c=mono_lqr, **kw):
        return lambda: simulate(v, c, x0, 0.01, **kw)

    _input_error(run(rng=-1), "'rng' = -1", ">= 0")
    _input_error(run(rng=1.5), "'rng'", "Generator")
    _input_error(run(rng=True), "'rng'")
    _input_error(run(sensor=None), "'sensor'", "SensorModel")
    _input_error(run(actuator="ideal"), "'actuator'", "ActuatorModel")
    _input_error(run(disturbances={}), "'disturbances'")
    _input_error(run(options={"dt": 1e-3}), "'options'", "SimOptions")
    _input_error(run(c=object()), "'controller'")
    _input_error(run(v=[]), "'vehicles'")
    _input_error(run(v=[mono, "x"]), "'vehicles[1]'")
    _input_error(run(v=[mono, mono]), "'vehicles'", "one per initial state (1)")
    _input_error(run(v=bern), "'controller.kind'", "'swashplateless'")
    _input_error(run(backend="cuda"), "'backend'")
    x2 = np.tile(x0, (2, 1))
    _input_error(lambda: simulate(mono, mono_lqr, x2, 0.01, rng=[np.random.default_rng(0), 3]), "BlockRNG",
                 "'generators[1]' = 'int'", "Generator")
