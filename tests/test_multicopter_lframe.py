"""L-frame models of multicopters through the existing pipeline (issue #13: "the L-frame 12/11-state models of the
existing path for any multicopter, so the full pipeline (PBH, LQR, Kalman, saturation, simulation) applies
unchanged"; Zhang2019 (32)-(36), (42)-(54); Mueller2016 (27)).
"""

import functools
import json

import numpy as np
import pytest
import scipy.linalg
from cli_helpers import run
from multicopter_helpers import catalogue_hover

import spinlin.analysis.multicopter_lframe as mlf
from spinlin.analysis.controllability import pbh
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.linearize import linearize
from spinlin.analysis.lqr import RATE_FIX_WEIGHT, lqr_for_vehicle
from spinlin.analysis.multicopter_attitude import attitude_model
from spinlin.analysis.multicopter_lframe import lframe_hover, lframe_model, multicopter_cl_vector_field
from spinlin.analysis.saturation import saturation_analysis
from spinlin.errors import InputError
from spinlin.model.catalogue import monospinner
from spinlin.model.multicopter import as_multicopter
from spinlin.sim.multicopter_lframe_sim import LFrameLQRSim, lframe_initial_state
from spinlin.studies.multicopter_pipeline import yaw_thrust_independent

NAMES = ("quadrotor", "quadrotor-fail4", "quadrotor-fail24", "quadrotor-fail34", "quadrotor-fail234",
         "quadspinner", "trispinner", "bispinner")
FEASIBLE = ("quadrotor", "quadrotor-fail4", "quadrotor-fail24", "quadspinner", "trispinner", "bispinner")


@pytest.mark.parametrize("reduced, motor", [(False, False), (True, False), (False, True), (True, True)])
def test_monospinner_through_the_multicopter_path_equals_linearize(reduced, motor):
    """Issue #13: one model, not two -- the one-propeller multicopter's L-frame models equal Zhang2019 (33), (36),
    (43) of the single-rotor path to 1e-9 (with Zhang2019's conventions: thrust lag (42), I_P w'_PE ~ I_P w')."""
    v = monospinner()
    mc = as_multicopter(v)
    a = linearize(v, solve_hover(v), reduced=reduced, motor=motor)
    b = lframe_model(mc, solve_hover(mc), reduced=reduced, motor=motor, motor_model="thrust", axial_inertia=True)
    assert a.states[:11] == b.states[:11] and a.A.shape == b.A.shape
    assert np.max(np.abs(a.A - b.A)) <= 1e-9 * np.max(np.abs(a.A))
    assert np.max(np.abs(a.B - b.B)) <= 1e-9 * np.max(np.abs(a.B))


@pytest.mark.parametrize("name", NAMES)
def test_hover_is_an_equilibrium_and_its_circle_is_19(name):
    """The C/L vector field vanishes at the hover (both motor models), and ``|s^C|`` is the hover radius (19)."""
    mc, h = catalogue_hover(name)
    hv = lframe_hover(mc, h)
    nw = len(mc.working)
    scale = max(abs(hv.omega_bar), 1.0)
    for motor, model in ((False, "speed"), (True, "speed"), (True, "thrust")):
        x = np.zeros(12 + (nw if motor else 0))
        d = multicopter_cl_vector_field(mc, hv, x, np.zeros(nw), motor=motor, motor_model=model)
        assert np.max(np.abs(d[:12])) <= 1e-9 * 9.81 * scale, (motor, model)
    assert np.linalg.norm(hv.s_C) == pytest.approx(h.hover_radius, rel=1e-9, abs=1e-12)  # Mueller2016 (19)
    assert hv.thrust == pytest.approx(float(np.sum(h.thrusts)), rel=1e-14)


@pytest.mark.parametrize("name", ["quadrotor-fail4", "quadrotor-fail34", "quadrotor-fail234", "quadspinner",
                                  "bispinner"])
def test_rotation_block_has_the_eigenvalues_of_27(name):
    """Mueller2016 (27) and the L-frame rotation block (phi, theta, psi, p, q, r) linearise the same rotation about
    the same relative equilibrium in two frames built by different code: eig = eig(27) and the 0 of psi (1e-8)."""
    mc, h = catalogue_hover(name)
    L = linearize(mc, h)
    idx = [L.index(s) for s in ("phi", "theta", "psi", "p", "q", "r")]
    ev = np.linalg.eigvals(L.A[np.ix_(idx, idx)])
    ev27 = np.append(np.linalg.eigvals(attitude_model(mc, h).A), 0.0)
    scale = np.max(np.abs(ev27))
    for lam in ev27:  # match as multisets
        k = int(np.argmin(np.abs(ev - lam)))
        assert abs(ev[k] - lam) <= 1e-8 * scale, (lam, ev)
        ev = np.delete(ev, k)


@pytest.mark.parametrize("name", NAMES)
def test_pbh_of_the_lframe_models(name):
    """Zhang2019 Sec. 3.2 on a multicopter: the reduced 11-state model is controllable for every catalogue vehicle
    (margin >= 1e-3, six decades above the 1e-9 threshold; the controllability matrix has full rank); the full
    12-state model keeps psi (the spin phase, eigenvalue 0) controllable exactly when the yaw torque can be set
    independently of the total thrust.  Wrong change guarded: balancing A without B (the bispinner, trispinner,
    quadspinner and props-2,4 reduced models then read 'not stabilisable' at sigma ~ 1e-10 with full ctrb rank)."""
    mc, h = catalogue_hover(name)
    red = linearize(mc, h, reduced=True)
    r = pbh(red.A, red.B)
    assert r.controllable and r.ctrb_rank == 11
    assert r.margin >= 1e-3
    full = linearize(mc, h)
    rf = pbh(full.A, full.B)
    assert rf.controllable == yaw_thrust_independent(mc)  # independent of the model: rank of [1; spin kappa]
    assert rf.stabilizable == rf.controllable  # the only candidate is the psi integrator at 0
    if not rf.controllable:
        assert rf.offending == (0j,) and rf.margin <= 1e-15


@pytest.mark.parametrize("name", FEASIBLE)
def test_lqr_and_saturation_on_the_lframe_model(name):
    """Zhang2019 Sec. 4 and (46)-(54) on the reduced motor-augmented L-frame model: the LQR is asymptotically
    stable (the non-spinning quadrotor only with the stated rate weight on p, q, r: its yaw rate is an integrator
    the weights do not see), and the per-step saturation probability is the union bound over the propellers:
    ``max_k P_k <= P <= 2 n max_k P_k``."""
    mc, h = catalogue_hover(name)
    d = lqr_for_vehicle(mc, hover=h)
    assert d.model.motor and d.model.reduced and d.model.inputs == tuple(f"f_com{k + 1}" for k in mc.working)
    assert np.max(d.closed_loop_eigenvalues.real) < -1e-3
    rates = [d.Q[d.model.index(s), d.model.index(s)] for s in "pqr"]
    assert rates == ([RATE_FIX_WEIGHT] * 3 if name == "quadrotor" else [0.0] * 3)
    res = saturation_analysis(mc, hover=h)
    n = len(mc.working)
    lo = res.log_p_parts["max"]
    assert lo <= res.log_p <= lo + np.log(2 * n) + 1e-12
    assert res.sigma_u.shape == (n,) and np.all(res.sigma_u >= 0.1)  # at least the actuator noise (50)
    assert res.closed_loop_spectral_radius < 1.0


def test_monospinner_saturation_through_the_multicopter_path(monkeypatch):
    """The whole covariance pipeline (46)-(54) on the one-propeller multicopter equals the single-rotor one to 1e-9
    when the multicopter model uses Zhang2019's conventions; the default 'speed' motor model (the motor's reaction
    torque on the body, rotor-speed lag) moves log10 P by 2.5e-3 of -12.01."""
    v = monospinner()
    a = saturation_analysis(v)
    b = saturation_analysis(as_multicopter(v))
    assert 1e-3 <= abs(b.log10_p - a.log10_p) <= 5e-3
    monkeypatch.setattr(mlf, "lframe_model", functools.partial(mlf.lframe_model, motor_model="thrust",
                                                               axial_inertia=True))
    c = saturation_analysis(as_multicopter(v))
    assert c.log10_p == pytest.approx(a.log10_p, rel=1e-9)
    np.testing.assert_allclose(c.sigma_u, a.sigma_u, rtol=1e-9)
    np.testing.assert_allclose(c.K, a.K, rtol=1e-7, atol=1e-9 * np.max(np.abs(a.K)))


def test_infeasible_hover_and_bad_arguments_are_refused():
    mc, h = catalogue_hover("quadrotor-fail34")
    with pytest.raises(InputError, match="hover"):
        saturation_analysis(mc, hover=h)  # thrust 6.9 N > f_max = 3.8 N
    with pytest.raises(InputError, match="motor_model"):
        lframe_model(mc, h, motor=True, motor_model="speeds")
    with pytest.raises(InputError, match="vehicle"):
        lframe_model(monospinner())
    with pytest.raises(InputError, match="hover"):
        lframe_model(mc, catalogue_hover("quadrotor-fail4")[1])  # a hover of another vehicle


def test_speed_motor_model_linearises_the_simulated_plant():
    """The default motor model is the plant of spinlin.sim.multicopter_sim (speed lag, propeller acceleration
    reacting on the body): from a 0.05 deg tilt the nonlinear closed loop follows exp((A - BK) t) to 3e-3 of the
    initial deviation at 0.5 s (measured 7e-4, the rest RK4 error at 2 ms).  Wrong change guarded: Zhang2019's
    thrust lag (42) as the design model (motor_model='thrust': 0.11, the motors' reaction torque on yaw missing)."""
    mc, h = catalogue_hover("quadrotor-fail4")
    hv = lframe_hover(mc, h)
    x = np.zeros(12)
    x[6] = np.radians(0.05)
    sim = LFrameLQRSim(mc, lframe_initial_state(mc, hv, x)[None], hover=h, dt=0.002)
    d0 = sim.state_deviation(sim.x0)[0]
    runr = sim.run(0.5, record_every=250)
    dev = sim.state_deviation(runr.x[:, -1])[0]
    Acl = sim.design.model.A - sim.design.model.B @ sim.design.K
    lin = scipy.linalg.expm(Acl * runr.t[-1]) @ d0
    assert np.linalg.norm(dev - lin) <= 3e-3 * np.linalg.norm(d0)


@pytest.mark.slow
def test_bispinner_lframe_lqr_recovers_on_the_nonlinear_plant():
    """Issue #13 'Done when': the bispinner (open-loop unstable: eigenvalue +33.8 1/s of its rotation) goes through
    hover -> L-frame model -> PBH -> LQR -> nonlinear simulation: from 20 deg of tilt and from 0.5 m of position
    error the Zhang2019-weighted LQR brings the deviation below 1 % of its start within 6 s (measured 0.21 % and
    0.22 %; the slowest closed-loop mode decays at 1.2 1/s)."""
    mc, h = catalogue_hover("bispinner")
    L = linearize(mc, h)
    assert np.max(np.linalg.eigvals(L.A).real) > 30.0  # open-loop unstable
    hv = lframe_hover(mc, h)
    x1, x2 = np.zeros(12), np.zeros(12)
    x1[6], x2[0] = np.radians(20.0), 0.5
    sim = LFrameLQRSim(mc, np.array([lframe_initial_state(mc, hv, x1), lframe_initial_state(mc, hv, x2)]), hover=h,
                       dt=0.005)
    d0 = np.linalg.norm(sim.state_deviation(sim.x0), axis=-1)
    runr = sim.run(6.0, record_every=1200)
    assert not runr.diverged.any()
    assert np.all(np.linalg.norm(sim.state_deviation(runr.x[:, -1]), axis=-1) <= 1e-2 * d0)


def test_cli_lframe_commands(capsys):
    """CLI: linearize (L-frame by default for a multicopter), controllability (full/reduced/attitude), lqr --lframe,
    saturation; one-line refusals."""
    code, out, _ = run(capsys, "linearize", "quadrotor-fail4", "--reduced", "--motor", "--json")
    d = json.loads(out)
    assert code == 0 and len(d["states"]) == 14 and d["inputs"] == ["f_com1", "f_com2", "f_com3"]
    code, out, _ = run(capsys, "controllability", "bispinner", "--json")
    d = json.loads(out)
    assert code == 0 and d["reduced"]["controllable"] and not d["full"]["stabilizable"]
    assert (d["attitude"]["controllable"], d["attitude"]["stabilizable"]) == (False, True)
    code, out, _ = run(capsys, "lqr", "quadrotor", "--lframe", "--json")
    d = json.loads(out)
    assert code == 0 and d["Q_diag"][d["states"].index("r")] == RATE_FIX_WEIGHT
    code, out, _ = run(capsys, "saturation", "quadrotor-fail4", "--json")
    d = json.loads(out)
    assert code == 0 and d["limits"]["propellers"] == [1, 2, 3] and d["inputs"] == ["f_com1", "f_com2", "f_com3"]
    code, _, err = run(capsys, "lqr", "monospinner", "--lframe")
    assert code == 2 and "--lframe" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "saturation", "quadrotor-fail234")
    assert code == 2 and "hover" in err and len(err.strip().splitlines()) == 1


def test_multicopter_saturation_against_the_recursions():
    """Zhang2019 (46)-(50) simulated directly for the quadspinner (4 inputs, 15 states) with sigma_act = 0.33 N:
    each propeller limit's empirical per-step frequency matches its predicted Gaussian tail within 4 standard
    errors (batch means over 400 independent chains), and the frequency of 'any limit' lies between the lower bound
    (largest single limit) and the union bound that ``log_p`` reports."""
    mc, h = catalogue_hover("quadspinner")
    from spinlin.analysis.saturation import NoiseModel
    r = saturation_analysis(mc, NoiseModel(sigma_actuator=0.33), hover=h)
    M = r.matrices
    A, B, C, K, Kf = M["A_d"], M["B_d"], M["C_d"], r.K, r.K_f
    n, p, m = A.shape[0], C.shape[0], B.shape[1]
    sig_meas = np.sqrt(np.diag(M["W"])[:p])
    chains, burn, steps = 400, 3000, 4000  # slowest mode |z| = 0.99878: burn-in leaves 7e-4 of the covariance
    rng = np.random.default_rng(13)
    x, xh = np.zeros((chains, n)), np.zeros((chains, n))
    fbar = np.asarray(r.limits["thrusts"])[None, :]
    lo, hi = np.asarray(r.limits["f_min"]), np.asarray(r.limits["f_max"])
    hits_lo, hits_hi, hits_any = np.zeros((chains, m)), np.zeros((chains, m)), np.zeros(chains)
    for k in range(burn + steps):
        u = -xh @ K.T
        ut = u + r.noise.sigma_actuator * rng.standard_normal((chains, m))
        if k >= burn:
            f = ut + fbar
            hits_lo += f < lo
            hits_hi += f > hi
            hits_any += np.any((f < lo) | (f > hi), axis=-1)
        x_new = x @ A.T + ut @ B.T
        z = x_new @ C.T + rng.standard_normal((chains, p)) * sig_meas
        pred = xh @ A.T + u @ B.T
        xh = pred + (z - pred @ C.T) @ Kf.T
        x = x_new
    for j, num in enumerate(r.limits["propellers"]):
        for hits, key in ((hits_lo[:, j], f"f_min{num}"), (hits_hi[:, j], f"f_max{num}")):
            freq = hits / steps
            pred = np.exp(r.log_p_parts[key])
            se = freq.std(ddof=1) / np.sqrt(chains)
            assert abs(freq.mean() - pred) <= 4 * se + 1e-12, (key, freq.mean(), pred, se)
    any_freq = hits_any / steps
    se = any_freq.std(ddof=1) / np.sqrt(chains)
    assert np.exp(r.log_p_parts["max"]) - 4 * se <= any_freq.mean() <= np.exp(r.log_p) + 4 * se


@pytest.mark.slow
def test_lqg_on_the_nonlinear_plant_saturates_as_predicted():
    """Zhang2019 (46)-(50) flown on the nonlinear quadspinner (LFrameLQGSim, 1 kHz, 40 flights x 3 s): the mean
    noisy command sits above the hover thrust by the square-law offset (within 20 % of the predicted
    K (I - A_d + B_d K)^-1 B_d sigma^2 / (4 f_bar), measured 0.0229 vs 0.0215 N), and with the tails of (54) shifted
    by it every limit's observed frequency lies within 4 standard errors."""
    from spinlin.studies.multicopter_pipeline import study_lqg
    d = study_lqg([("quadspinner", 0.33)], 40, 3.0, seed=7)
    c = d["cases"][0]
    assert c["diverged"] == 0 and c["max_final_position_error"] < 0.5
    np.testing.assert_allclose(c["offset_observed"], c["offset_predicted"], rtol=0.2)
    assert len(c["limit_z_shifted"]) == 4 and max(abs(z) for z in c["limit_z_shifted"].values()) <= 4.0
    assert c["predicted_lower"] <= c["interval"][1] and c["interval"][0] <= c["predicted_union"]


def test_a_vehicle_spinning_clockwise_about_n():
    """All propellers reversed: the bispinner's hover spins at -29.81 rad/s about n.  The L-frame then turns the
    other way (signed omega_bar = n . omega_bar), the hover is still an equilibrium of the C/L field (both motor
    models) and the reduced model is controllable.  Wrong change guarded: |omega_bar| for the L-frame rate."""
    import dataclasses
    from spinlin.model.catalogue import get_vehicle
    b = get_vehicle("bispinner")
    mc = b.replace(propellers=tuple(dataclasses.replace(p, spin=-p.spin) for p in b.propellers), name="bispinner-cw")
    h = solve_hover(mc)
    hv = lframe_hover(mc, h)
    assert hv.omega_bar == pytest.approx(-29.8076, abs=1e-3) and h.n[2] > 0.99
    for motor in (False, True):
        d = multicopter_cl_vector_field(mc, hv, np.zeros(14 if motor else 12), np.zeros(2), motor=motor)
        assert np.max(np.abs(d)) <= 1e-9 * 9.81 * abs(hv.omega_bar)
    red = linearize(mc, h, reduced=True)
    assert pbh(red.A, red.B).controllable
