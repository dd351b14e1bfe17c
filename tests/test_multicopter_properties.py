"""Property tests of the closed forms of SPEC-multicopter §5.3 ((56)-(69); Mueller2016 Sec. 5.5) over random
quadrotors (issue #13).

Every draw satisfies the assumptions of §5.3: ``I_B = diag(I_xx, I_xx, I_zz)`` a valid rigid body [51]
(``I_xx <= I_zz <= 2 I_xx``), ``I_P,zz <= 1 % of I_zz`` [52], four identical propellers but handedness
(``spin = (-1, 1, -1, 1)``, (53)-(54)), ``K_d = diag(K_xx, K_xx, K_zz)`` [55], arm ``l``.  Ranges bracket the
printed quadrocopter of §5.1 (m 0.50 kg, l 0.17 m, I_xx 2.7e-3, I_zz/I_xx 1.93, I_P/I_zz 2.9e-3, kappa_f 6.41e-6,
kappa_tau/kappa_f 0.017 m, K_xx 0.7e-4, K_zz/K_xx 2): see :func:`quad_params`.  ``||g|| = 9.81`` (§9).

Expected values are the SPEC's closed forms evaluated here from the drawn parameters, never values computed by the
code under test.  Hypothesis runs derandomised (fixed examples, no database); each default test has a ``@slow``
twin with more examples.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spinlin.analysis.controllability import pbh
from spinlin.analysis.multicopter_attitude import attitude_model
from spinlin.analysis.multicopter_hover import MulticopterHover, hover_residual, solve_multicopter_hover
from spinlin.model.multicopter import Multicopter, Propeller

G = 9.81  # SPEC-multicopter §9
HYP = settings(max_examples=40, derandomize=True, deadline=None, database=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
SIGMA_DROP = 1e-7  # brief of issue #13: PBH sigma_min (relative, spinlin.analysis.controllability.pbh) at (67)/(69)
SIGMA_CLEAR = 1e-5  # 100x SIGMA_DROP: "clearly larger" 5 % away from (67)/(69) (smallest in a seeded scan while
#                     writing, numpy default_rng(1), 150 draws of quad_params' ranges: 4.0e-3 at (67) +-5 %,
#                     2.8e-4 at (69) +-5 %)
SIGMA_SAFE = 1e-6  # controllable with 3 decades to spinlin's 1e-9 decision: (69) alone with K_xx > 0 and the single
#                    failure scale with the drag (same scan: smallest 1.5e-5 and 4.5e-5 at K_xx = 2e-5)


def _logu(lo, hi):
    return st.floats(math.log(lo), math.log(hi)).map(math.exp)


@st.composite
def quad_params(draw):
    """Random §5.3 quadrotor parameters (SI units) around §5.1.

    m 0.3-1.2 kg; l 0.1-0.3 m; I_xx 1e-3-8e-3 kg m^2 (log); I_zz/I_xx 1-2 (rigid body [51]); I_P/I_zz 5e-4-1e-2
    (log, I_P << I_zz [52]); kappa_f 3e-6-1.5e-5 N s^2 (log); kappa = kappa_tau/kappa_f 0.008-0.04 m;
    K_xx 2e-5-3e-4 N m s^2 (log); K_zz/K_xx 1-3.
    """
    Ixx = draw(_logu(1e-3, 8e-3))
    Izz = Ixx * draw(st.floats(1.0, 2.0))
    kf = draw(_logu(3e-6, 1.5e-5))
    Kxx = draw(_logu(2e-5, 3e-4))
    return dict(m=draw(st.floats(0.3, 1.2)), l=draw(st.floats(0.1, 0.3)), Ixx=Ixx, Izz=Izz,
                IP=Izz * draw(_logu(5e-4, 1e-2)), kf=kf, kt=kf * draw(st.floats(0.008, 0.04)),
                Kxx=Kxx, Kzz=Kxx * draw(st.floats(1.0, 3.0)))


def make_quad(p: dict, failed=(2, 4)) -> Multicopter:
    """The §5.3 quadrotor of parameters ``p``: propeller 1 at +x, 2 at +y, 3 at -x, 4 at -y (SPEC §1), spins
    (-1, 1, -1, 1) (53)-(54), no thrust limits (feasibility is not part of §5.3)."""
    l = p["l"]
    pos = [[l, 0, 0], [0, l, 0], [-l, 0, 0], [0, -l, 0]]
    props = tuple(Propeller(position=r, spin=s, kappa_f=p["kf"], kappa_tau=p["kt"], I_P=p["IP"], f_min=0.0,
                            f_max=math.inf, failed=(i + 1) in failed)
                  for i, (r, s) in enumerate(zip(pos, (-1, 1, -1, 1))))
    return Multicopter(name="random-quad", mass=p["m"], inertia=np.diag([p["Ixx"], p["Ixx"], p["Izz"]]),
                       K_d=[p["Kxx"], p["Kxx"], p["Kzz"]], propellers=props)


def closed_forms(p: dict) -> dict:
    """(60)-(66) of SPEC-multicopter §5.3 evaluated from the parameters (B with the sign of erratum §8.2)."""
    mg = p["m"] * G
    r = math.sqrt(p["kt"] * mg / (p["kf"] * p["Kzz"]))  # (60)
    gyro = math.sqrt(2 * mg) * p["IP"] / (math.sqrt(p["kf"]) * p["Ixx"])  # first term of (64)
    inert = (p["Ixx"] - p["Izz"]) * r / p["Ixx"]  # second term of (64)
    return dict(r=r, air=math.sqrt(mg / (2 * p["kf"])), a11=-p["Kxx"] * r / p["Ixx"],  # (61), (62)
                a33=-2 * p["Kzz"] * r / p["Izz"], a12=gyro + inert, a12_scale=abs(gyro) + abs(inert),  # (63), (64)
                b4=-2 * p["l"] / p["Ixx"])  # (66) with erratum §8.2


def with_inertia(mc: Multicopter, Ixx: float, Izz: float, Kxx: float | None = None) -> Multicopter:
    """A throw-away copy of ``mc`` with ``I_B = diag(Ixx, Ixx, Izz)`` (and ``K_xx = K_yy = Kxx`` if given).

    (69) needs ``I_zz > 2 I_xx``, which no rigid body has (the paper's condition is algebraic), and the 5 % points
    around (67) may leave the triangle inequality too: the validated constructor refuses such an inertia, so it
    is set directly on this copy (as tests/test_multicopter_attitude.py does).  The p = q = 0 hover does not
    depend on the inertia nor on K_xx ((59)-(61)), so the hover of ``mc`` stays a hover of the copy.
    """
    K = np.array(mc.K_d)
    if Kxx is not None:
        K[0, 0] = K[1, 1] = Kxx
    vv = mc.replace(K_d=K)
    object.__setattr__(vv, "inertia", np.diag([Ixx, Ixx, Izz]))
    return vv


def sigma4(mc: Multicopter, hv: MulticopterHover) -> float:
    """Smallest PBH sigma_min (relative) of the 4-state subsystem (eta1, eta2, alpha1, alpha2) of (27)."""
    m = attitude_model(mc, hv)
    return min(md.sigma_min for md in pbh(m.A[:4, :4], m.B[:4]).modes)


# --------------------------------------------------------------------------------------- (60), (61)
@settings(HYP, max_examples=40)
@given(p=quad_params())
def test_hover_60_61_equal_symmetric_solver(p):
    """(60) r = sqrt(kappa_tau m g/(kappa_f K_zz)), (61) air speed sqrt(m g/(2 kappa_f)) [SPEC §5.3, §8.1]; (59)
    p = q = 0; body-relative printed speed = air speed + r (spin -1, §8.1).  Tolerance 1e-9 relative (the solver
    converges to 1e-14 of its scales); p, q to 1e-9 r."""
    mc = make_quad(p)
    cf = closed_forms(p)
    hv = solve_multicopter_hover(mc, "symmetric")
    assert abs(hv.omega_B[2] - cf["r"]) <= 1e-9 * cf["r"]
    assert np.abs(hv.omega_B[:2]).max() <= 1e-9 * cf["r"]
    np.testing.assert_allclose(hv.air_speeds[[0, 2]], cf["air"], rtol=1e-9, atol=0)
    np.testing.assert_allclose(hv.rotor_speeds[[0, 2]], cf["air"] + cf["r"], rtol=1e-9, atol=0)
    np.testing.assert_allclose(hv.thrusts[[0, 2]], p["m"] * G / 2, rtol=1e-9, atol=0)


@pytest.mark.slow
@settings(HYP, max_examples=300)
@given(p=quad_params())
def test_hover_60_61_equal_symmetric_solver_many(p):
    test_hover_60_61_equal_symmetric_solver.hypothesis.inner_test(p)


# --------------------------------------------------------------------------------------- (62)-(66)
def _check_entries(p):
    mc = make_quad(p)
    cf = closed_forms(p)
    m = attitude_model(mc, solve_multicopter_hover(mc, "symmetric"))
    A, B = m.A, m.B
    r = cf["r"]
    tol = 1e-9
    # (27) rows 1-2 with C = B and s|omega| = r: eta1' = r eta2 - alpha2, eta2' = -r eta1 + alpha1 (SPEC §4.4)
    np.testing.assert_allclose(A[:2], [[0, r, 0, -1, 0], [-r, 0, 1, 0, 0]], rtol=0, atol=tol * r)
    scale = np.abs(A[2:, 2:]).max()
    assert abs(A[2, 2] - cf["a11"]) <= tol * abs(cf["a11"]) and abs(A[3, 3] - cf["a11"]) <= tol * abs(cf["a11"])  # (62)
    assert abs(A[4, 4] - cf["a33"]) <= tol * abs(cf["a33"])  # (63)
    # (64): relative to the sum of the magnitudes of its two terms (they cancel near (67))
    assert abs(A[2, 3] - cf["a12"]) <= tol * cf["a12_scale"] and abs(A[3, 2] + cf["a12"]) <= tol * cf["a12_scale"]
    np.testing.assert_allclose(A[[2, 3, 4, 4], [4, 4, 2, 3]], 0, rtol=0, atol=tol * scale)  # (65)
    assert B.shape == (5, 1)  # u = (f1 - f3)/2: T = [1; -1] over propellers 1, 3
    np.testing.assert_allclose(B[:, 0], [0, 0, 0, cf["b4"], 0], rtol=0, atol=tol * abs(cf["b4"]))  # (66), §8.2
    return A, B, cf


@settings(HYP, max_examples=40)
@given(p=quad_params())
def test_attitude_entries_62_66_exact(p):
    """(62)-(66) equal attitude_model's A, B to 1e-9 relative (SPEC §5.3 "Checked": exact in the full model with
    thrust inputs; B(4) = -2l/I_xx by erratum §8.2)."""
    _check_entries(p)


@pytest.mark.slow
@settings(HYP, max_examples=300)
@given(p=quad_params())
def test_attitude_entries_62_66_exact_many(p):
    test_attitude_entries_62_66_exact.hypothesis.inner_test(p)


# --------------------------------------------------------------------------------------- alpha3 decoupled
@settings(HYP, max_examples=40)
@given(p=quad_params())
def test_alpha3_decoupled_stable_uncontrollable(p):
    """SPEC §5.3 after (65): alpha3 (= r) is decoupled, stable (a33 = -2 K_zz r/I_zz < 0) and uncontrollable; PBH
    (spinlin pbh) lists it and the pair stays stabilisable.  The rank drop is checked here too: sigma_min of
    [a33 I - A, B] (numpy SVD, relative to |[A B]|) <= 1e-12."""
    mc = make_quad(p)
    m = attitude_model(mc, solve_multicopter_hover(mc, "symmetric"))
    cf = closed_forms(p)
    rep = pbh(m.A, m.B)
    hit = [lam for lam in rep.uncontrollable if abs(lam - cf["a33"]) <= 1e-6 * abs(cf["a33"])]
    assert len(hit) == 1 and hit[0].real < 0
    assert rep.stabilizable and not rep.controllable
    M = np.hstack([cf["a33"] * np.eye(5) - m.A, m.B])
    s = np.linalg.svd(M, compute_uv=False)
    assert s[-1] <= 1e-12 * np.linalg.norm(np.hstack([m.A, m.B]), 2)


@pytest.mark.slow
@settings(HYP, max_examples=300)
@given(p=quad_params())
def test_alpha3_decoupled_stable_uncontrollable_many(p):
    test_alpha3_decoupled_stable_uncontrollable.hypothesis.inner_test(p)


# --------------------------------------------------------------------------------------- (67), (68)+(69)
def izz_67(p):
    """I_zz solving (67) I_P sqrt(2 K_zz) = (I_zz - I_xx) sqrt(kappa_tau)."""
    return p["Ixx"] + p["IP"] * math.sqrt(2 * p["Kzz"] / p["kt"])


def izz_69(p):
    """I_zz solving (69) I_P sqrt(2 K_zz) = (I_zz - 2 I_xx) sqrt(kappa_tau)."""
    return 2 * p["Ixx"] + p["IP"] * math.sqrt(2 * p["Kzz"] / p["kt"])


@settings(HYP, max_examples=25)
@given(p=quad_params())
def test_rank_drop_67(p):
    """(67): at I_zz of (67) the 4-state subsystem's PBH sigma_min <= 1e-7 (a12 = 0: roll rate uncontrollable);
    at I_zz x (1 +- 5 %) it is > 1e-5 (SPEC §5.3; §10 gives 3.457e-3 for §5.1)."""
    mc = make_quad(p)
    hv = solve_multicopter_hover(mc, "symmetric")
    I0 = izz_67(p)
    assert sigma4(with_inertia(mc, p["Ixx"], I0), hv) <= SIGMA_DROP
    for f in (0.95, 1.05):
        assert sigma4(with_inertia(mc, p["Ixx"], f * I0), hv) > SIGMA_CLEAR


@pytest.mark.slow
@settings(HYP, max_examples=200)
@given(p=quad_params())
def test_rank_drop_67_many(p):
    test_rank_drop_67.hypothesis.inner_test(p)


@settings(HYP, max_examples=25)
@given(p=quad_params())
def test_rank_drop_68_69(p):
    """(68)+(69): with K_xx = 0 and I_zz of (69) the 4-state sigma_min <= 1e-7 (a12 = -r: two uncontrollable
    modes); at I_zz x (1 +- 5 %) with K_xx = 0, and at I_zz of (69) with the drawn K_xx > 0 ((69) alone), it is
    > 1e-5 resp. > 1e-6 (SPEC §5.3; §10 gives 6.157e-3 for §5.1)."""
    mc = make_quad(p)
    hv = solve_multicopter_hover(mc, "symmetric")
    I0 = izz_69(p)
    m = attitude_model(with_inertia(mc, p["Ixx"], I0, Kxx=0.0), hv)
    rep = pbh(m.A[:4, :4], m.B[:4])
    r = closed_forms(p)["r"]
    # the two uncontrollable modes p + a12 eta1, eta2 span the eigenvalues +-i r (a11 = 0, a12 = -r): PBH lists
    # exactly those two as low, and [lam I - A, B] (numpy SVD here) loses exactly one rank at each
    low = sorted((md.eigenvalue for md in rep.modes if md.sigma_min <= SIGMA_DROP), key=lambda z: z.imag)
    assert len(low) == 2 and np.abs(np.array(low) - np.array([-1j * r, 1j * r])).max() <= 1e-6 * r
    nAB = np.linalg.norm(np.hstack([m.A[:4, :4], m.B[:4]]), 2)
    for lam in (1j * r, -1j * r):
        sv = np.linalg.svd(np.hstack([lam * np.eye(4) - m.A[:4, :4], m.B[:4]]), compute_uv=False) / nAB
        assert sv[-1] <= SIGMA_DROP < SIGMA_CLEAR < sv[-2]
    for f in (0.95, 1.05):
        assert sigma4(with_inertia(mc, p["Ixx"], f * I0, Kxx=0.0), hv) > SIGMA_CLEAR
    assert sigma4(with_inertia(mc, p["Ixx"], I0), hv) > SIGMA_SAFE


@pytest.mark.slow
@settings(HYP, max_examples=200)
@given(p=quad_params())
def test_rank_drop_68_69_many(p):
    test_rank_drop_68_69.hypothesis.inner_test(p)


# --------------------------------------------------------------------------------------- one failed propeller
def single_failure_pq0(p):
    """Prop 4 failed, the p = q = 0 point of SPEC §5.3's last paragraph, built from (60)-(61): f1 = f3 = m g/2,
    f2 = 0 (roll moment l f2 = 0 at p = q = 0), so propeller 2 is at rest in the air, i.e. turns at -r relative to
    the body (printed speed -r; the solver refuses it: every solver hover has printed speeds >= 0)."""
    mc = make_quad(p, failed=(4,))
    cf = closed_forms(p)
    r, s = cf["r"], cf["air"]
    x = np.array([s + r, -r, s + r, 0.0])
    w = np.array([0.0, 0.0, r])
    f = np.array([p["m"] * G / 2, 0.0, p["m"] * G / 2, 0.0])
    res = hover_residual(mc, x, w)
    assert abs(res[0]) <= 1e-9 * p["m"] * G and np.abs(res[1:]).max() <= 1e-9 * p["m"] * G * p["l"]
    hv = MulticopterHover(omega_B=w, rotor_speeds=x, air_speeds=np.array([s, 0.0, s, 0.0]), thrusts=f,
                          power=float("nan"), powers=np.full(4, np.nan), hover_radius=0.0, n=np.array([0.0, 0, 1]),
                          feasible=True, rule="closed form (60)-(61), f2 = 0", residual=0.0,
                          total_thrust=float(f.sum()), vehicle_name=mc.name)
    return mc, hv


@settings(HYP, max_examples=20)
@given(p=quad_params(), which=st.sampled_from(["drawn", "67", "69"]))
def test_single_failure_controllable(p, which):
    """SPEC §5.3: with one failed propeller (4) and the p = q = 0 solution the extra input (f2) acts on p
    directly and (27) is controllable for all mass distributions -- drawn inertias and the ones where the
    two-opposing case loses controllability ((67); (69) with K_xx = 0).  B's f2 column (T = [I; -1^T]: u2 = df2,
    df3 = -u1 - u2) is the closed form I^-1 (r2 x z_B - r3 x z_B - 2 kappa z_B) (reaction torques -spin kappa f;
    the gyro term vanishes at omega || z_B) to 1e-9 relative; PBH controllable with every sigma_min > 1e-6.

    Note: f2 = 0 is where w2 = sqrt(f2/kappa_f) is not differentiable; the thrust-input model (27) stays finite only
    because omega_bar x z_B = 0 multiplies d h/d f2.  In speed inputs d f2/d Omega2 = 0 there."""
    mc, hv = single_failure_pq0(p)
    Kxx = None
    Izz = p["Izz"]
    if which == "67":
        Izz = izz_67(p)
    elif which == "69":
        Izz, Kxx = izz_69(p), 0.0
    mc = with_inertia(mc, p["Ixx"], Izz, Kxx)
    m = attitude_model(mc, hv)
    assert m.B.shape == (5, 2)
    l, kap = p["l"], p["kt"] / p["kf"]
    col = np.array([l / p["Ixx"], -l / p["Ixx"], -2 * kap / Izz])  # r2 x z = (l, 0, 0), r3 x z = (0, l, 0)
    np.testing.assert_allclose(m.B[2:, 1], col, rtol=0, atol=1e-9 * np.abs(col).max())
    np.testing.assert_allclose(m.B[:2], 0, atol=0)
    rep = pbh(m.A, m.B)
    assert rep.controllable and min(md.sigma_min for md in rep.modes) > SIGMA_SAFE


@pytest.mark.slow
@settings(HYP, max_examples=200)
@given(p=quad_params(), which=st.sampled_from(["drawn", "67", "69"]))
def test_single_failure_controllable_many(p, which):
    test_single_failure_controllable.hypothesis.inner_test(p, which)


@pytest.mark.slow
@settings(HYP, max_examples=40)
@given(p=quad_params())
def test_single_failure_min_power_hover_controllable(p):
    """SPEC §5.2/§10 (prop 4 failed: controllable) over random quadrotors, at the solver's min-power hover (which
    is not the p = q = 0 point: omega_bar has p, q != 0), when the solver finds one: PBH controllable with every
    sigma_min > 1e-6.  Slow: ~1 s CPU per draw."""
    from hypothesis import assume

    from spinlin.errors import NoHoverSolution
    mc = make_quad(p, failed=(4,))
    try:
        hv = solve_multicopter_hover(mc)
    except NoHoverSolution:
        assume(False)
    m = attitude_model(mc, hv)
    rep = pbh(m.A, m.B)
    assert rep.controllable and min(md.sigma_min for md in rep.modes) > SIGMA_SAFE
