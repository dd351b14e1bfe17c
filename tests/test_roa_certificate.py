"""Issue #12 §3: LMI with a state box and decay margin, and the sampled certificate for the NONLINEAR loop.

State-box constraints of the LMI (c^T Q c <= b^2), the decay margin re-checked on the vertex LMIs of
Hu & Lin (2001) Thm 7.1.2, the deviation rate of the nonlinear loop against A - B K at small deviations,
dV/dt <= -gamma V on an independent seeded sample inside the certified level, a known violating point of the
old (linear-only) ellipsoid, and nonlinear simulations from inside the certified set.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from spinlin.analysis.frames import to_cl
from spinlin.analysis.lqr import lqr_for_vehicle
from spinlin.model.catalogue import bernardes2023, monospinner
from spinlin.studies import roa
from spinlin.studies.roa import certificate as cert
from spinlin.studies.roa import nonlinear as nl


@pytest.fixture(scope="module")
def mono():
    d = lqr_for_vehicle(monospinner())
    return d, cert.ClosedLoopField(d)


@pytest.fixture(scope="module")
def mono_cert(mono):
    d, _ = mono
    # small sample (the report's default is 30 shells x 1000 points)
    return nl.certify_design(d, np.random.default_rng(20), n_shells=12, n_per_shell=300, refine=2,
                             rate_candidates=(0.05,), n_verify=4000)


def _box(d, **kw):
    m = d.model
    v = m.vehicle
    band = (m.hover.thrust - v.f_min, v.f_max - m.hover.thrust) if "f_P" in m.states else None
    return roa.state_box(m.states, m.hover.omega_bar, motor_band=band, **kw)


@pytest.mark.parametrize("vehicle", ["mono", "bern"])
def test_state_box_holds_on_the_ellipsoid(vehicle, mono):
    # issue #12 §3: E(P) inside the slabs |c^T x| <= b  <=>  c^T Q c <= b^2 (Q = P^-1); checked on the solution
    # and on sampled boundary points (max over E of c^T x = sqrt(c^T Q c), reached on the boundary).
    d = mono[0] if vehicle == "mono" else lqr_for_vehicle(bernardes2023())
    sb = _box(d, tilt_deg=30.0, spin_fraction=0.3, speed=1.5)
    assert {"phi", "theta", "r", "v_x", "v_y", "v_z"} <= set(sb.names)
    assert ("f_P" in sb.names) == (vehicle == "mono")
    E = roa.design_roa(d, eps=roa.decay_margin(d.model.A, d.model.B, d.K), state_box=sb)
    reach = sb.reach(np.linalg.inv(E.P))
    assert np.all(reach <= 1.0 + 1e-7)
    assert np.max(reach) > 0.99  # some bound is active
    # ... and it is the SDP that honours it: the a-posteriori rescale (lmi_roa Notes) is only solver tolerance
    assert E.checks["rescaled_by"] < 1 + 1e-4
    xb = E.boundary_points(400, np.random.default_rng(3))
    assert np.all(np.abs(xb @ sb.C.T) <= sb.bounds[None, :] * (1 + 1e-7))
    # the tilt bound in degrees, independently: |phi|, |theta| <= 30 deg on E
    i = [d.model.index("phi"), d.model.index("theta")]
    assert np.degrees(np.max(np.abs(xb[:, i]))) <= 30.0 * (1 + 1e-6)


def test_without_box_the_tilt_exceeds_the_bound(mono):
    # wrong-change guard: the old LMI (no state box) reaches 132 deg of tilt projection on the monospinner (issue #12)
    d = mono[0]
    E = roa.design_roa(d, eps=1e-3)
    sb = _box(d, tilt_deg=35.0)
    assert np.max(sb.reach(np.linalg.inv(E.P))) > 2.0


def test_state_box_rejects_bad_bounds(mono):
    d = mono[0]
    m = d.model
    for kw, fld in (({"tilt_deg": 95.0}, "tilt_deg"), ({"spin_fraction": 1.2}, "spin_fraction"),
                    ({"speed": -1.0}, "speed"), ({"motor_bound": 1.0}, "motor_bound"),
                    ({"rate_fraction": 0.0}, "rate_fraction")):
        with pytest.raises(roa.ROAInputError) as ei:
            _box(d, **kw)
        assert ei.value.field == fld and isinstance(ei.value, ValueError)
    with pytest.raises(roa.ROAInputError) as ei:  # motor state without its band
        roa.state_box(m.states, m.hover.omega_bar)
    assert ei.value.field == "motor_band"
    with pytest.raises(roa.ROAInputError) as ei:  # wrong length rows
        roa.lmi_roa(m.A, m.B, d.K, [0.7], state_box=roa.StateBox(np.ones((1, 3)), [1.0], ("x",)))
    assert ei.value.field == "state_box"


def test_decay_margin_honoured_on_the_vertices(mono):
    # Hu & Lin (2001) Thm 7.1.2 with margin: sym(A Q + B(-D K Q - (I - D) Y)) <= -2 eps Q at all 2^m vertices,
    # re-checked here from P, H alone (Q = P^-1, Y = H Q), eps = 0.2 min|Re lambda(A - B K)|.
    d = mono[0]
    m = d.model
    eps = roa.decay_margin(m.A, m.B, d.K)
    lam = np.linalg.eigvals(m.A - m.B @ d.K)
    assert eps == pytest.approx(0.2 * np.min(np.abs(lam.real)), rel=1e-12)
    assert eps > 0.1  # not negligible (0.186 1/s for the monospinner)
    E = roa.design_roa(d, eps=eps, state_box=_box(d))
    Q = np.linalg.inv(E.P)
    Y = E.H @ Q
    Lq = np.linalg.cholesky(E.P)  # normalise by Q: Q^-1/2 M Q^-1/2 ~ L^T M L
    for bits in itertools.product((0.0, 1.0), repeat=m.B.shape[1]):
        D = np.diag(bits)
        M = m.A @ Q + m.B @ (-(D @ d.K) @ Q - (np.eye(len(bits)) - D) @ Y)
        S = Lq.T @ (M + M.T + 2 * eps * Q) @ Lq
        assert np.max(np.linalg.eigvalsh(0.5 * (S + S.T))) <= 1e-6


def test_deviation_rate_matches_linearisation(mono):
    # The central difference of the deviation along the nonlinear flow tends to (A - B K) x (Zhang2019 (58)):
    # relative error O(|x|) (quadratic terms), checked at two scales (x10 smaller -> ~x10 smaller error).
    d, fld = mono
    rng = np.random.default_rng(4)
    x = roa.random_directions(6, d.model.n_states, rng) * roa.default_scales(d.model.states, d.model.hover.omega_bar)
    errs = []
    for s in (1e-3, 1e-4):
        xd = cert.deviation_rate(fld, s * x)
        lin = s * x @ (d.model.A - d.model.B @ d.K).T
        errs.append(np.max(np.abs(xd - lin)) / np.max(np.abs(lin)))
    assert errs[0] < 5e-3 and errs[1] < 0.3 * errs[0]
    # the deviation map is the study's own: to_cl + state_to_deviation (independent route, L-frame at t = 0)
    X = roa.deviation_to_state(d.model, 0.01 * x)
    np.testing.assert_allclose(fld.deviation(X), roa.state_to_deviation(d.model, to_cl(d.model.hover, X, 0.0)),
                               atol=1e-10)


def test_certificate_holds_on_an_independent_sample(mono, mono_cert):
    # issue #12 §3: on a fresh seeded sample (uniform in volume) inside {V <= c*} of the nonlinear saturated
    # loop V strictly decreases everywhere, and the margin dV/dt <= -gamma V holds on >= 99.9 % of it (a sampled
    # certificate cannot exclude thin violating slivers of the margin: evidence, not a proof).
    d, fld = mono
    cr = mono_cert
    E = cr.ellipsoid
    assert cr.c_star > 0.05
    assert cr.gamma == pytest.approx(0.5 * cr.eps)
    x = cert.sample_inside(E, cr.c_star, 4000, np.random.default_rng(99))
    assert np.all(E.value(x) <= cr.c_star * (1 + 1e-9))
    r = cert.vdot_ratio(E, x, cert.deviation_rate(fld, x))
    assert np.all(r < 0)
    assert np.mean(r > -cr.gamma) <= 1e-3
    # sizes of the certified set are sqrt(c*) times the LMI ones
    assert cr.sizes["tilt_deg"] == pytest.approx(math.sqrt(cr.c_star) * cr.lmi_sizes["tilt_deg"], rel=1e-9)


def test_known_violating_point_of_the_old_ellipsoid(mono):
    # wrong-change guard (nonlinear vs linear dynamics): on the old linear-only ellipsoid (eps 1e-3, no box) the
    # saturated LINEAR loop satisfies dV/dt <= -2 eps V everywhere (Hu & Lin Thm 7.1.2), but along the nonlinear
    # loop there are points with dV/dt > 0 well inside it (issue #12 §3: "the nonlinear loop fails inside it").
    d, fld = mono
    E = roa.design_roa(d, eps=1e-3)
    x = cert.sample_shell(E, 0.01, 2000, np.random.default_rng(8))
    r_lin = cert.vdot_ratio(E, x, cert.deviation_rate(fld, x, dynamics="linear", box_u_max=E.u_max))
    assert np.all(r_lin <= -2e-3 * (1 - 1e-6))
    r_nl = cert.vdot_ratio(E, x, cert.deviation_rate(fld, x))
    assert np.nanmax(r_nl) > 1.0  # V grows at a rate > 1 1/s somewhere on the shell V = 0.01
    c = cert.certify_level(E, fld, np.random.default_rng(8), gamma=5e-4, n_shells=10, n_per_shell=300, refine=0)
    assert c.c_violation is not None and c.c_violation < 0.02


def test_certify_level_stops_below_first_violation(mono):
    # c* is the highest shell below the first violating one; refinement only moves it between the two.
    d, fld = mono
    E = roa.design_roa(d, eps=1e-3)
    c = cert.certify_level(E, fld, np.random.default_rng(2), gamma=5e-4, n_shells=8, n_per_shell=200, refine=2)
    below = c.levels <= c.c_star
    assert np.all(c.n_violating[below] == 0)
    assert c.c_violation > c.c_star
    assert c.n_violating[np.argmin(np.abs(c.levels - c.c_violation))] > 0
    with pytest.raises(roa.ROAInputError):
        cert.certify_level(E, fld, np.random.default_rng(2), gamma=-1.0)


def test_validation_starts_recover(mono, mono_cert):
    # issue #12 §3: seeded starts inside the certified set (uniform, and near its boundary), full nonlinear
    # simulation at 1 kHz with the real limits: all recover, and V does not grow along the 1 kHz loop.
    d, _ = mono
    cr = mono_cert
    val = nl.validate(d, cr.ellipsoid, cr.c_star, np.random.default_rng(31), n_inside=6, n_boundary=6,
                      criterion=roa.ConvergenceCriterion(duration=8.0))
    assert val["successes"] == val["n"] == 12
    assert np.all(val["V0"] <= 1.0 + 1e-9) and np.all(val["V0"][6:] >= 0.9 - 1e-9)
    assert np.max(val["max_V_ratio"]) <= 1.0 + 1e-6


@pytest.mark.slow
def test_validation_large_sample_all_vehicles():
    # issue #12 §3, bigger sample: 300 starts per vehicle inside the certificate, all recover.
    for v in (monospinner(), bernardes2023(), bernardes2023().replace(gyro="reference-code")):
        d = lqr_for_vehicle(v)
        cr = nl.certify_design(d, np.random.default_rng(41))
        val = nl.validate(d, cr.ellipsoid, cr.c_star, np.random.default_rng(42), n_inside=200, n_boundary=100)
        assert val["successes"] == val["n"], v.name


def test_certified_level_matches_scalar_closed_form():
    # Closed form on x' = a x + b sat(-k x), |u| <= 1 (linear branch of deviation_rate, V = p x^2): saturated,
    # (dV/dt)/V = 2(a - b/|x|), so dV/dt <= -gamma V  <=>  |x| <= b / (a + gamma/2); unsaturated 2(a - b k) < 0.
    # The shell search must stop at that level (from below, within its refinement).
    from types import SimpleNamespace

    a, b, k = 1.0, 2.0, 3.0
    E = roa.lmi_roa([[a]], [[b]], [[k]], [1.0], eps=1e-4)
    gamma = 0.4
    fld = SimpleNamespace(model=SimpleNamespace(A=np.array([[a]]), B=np.array([[b]])),
                          design=SimpleNamespace(K=np.array([[k]])))
    c = cert.certify_level(E, fld, np.random.default_rng(0), gamma=gamma, n_shells=40, n_per_shell=4, refine=8,
                           dynamics="linear", n_climb=0)
    exact = float(E.value(np.array([b / (a + gamma / 2)])))
    assert exact < 1.0  # inside the LMI ellipsoid (radius ~ b/a)
    assert 0.97 * exact <= c.c_star <= exact
