"""Region of attraction of the saturated LQR loop (spinlin.studies.roa, analyses/region_of_attraction.py).

Closed-form checks of the LMI certificate (Hu & Lin (2001) Thm 7.1.2) on scalar and decoupled
plants, invariance and the linear-region condition on the catalogue vehicles, the nonlinear radius
against the certified one, the input boxes, the hand-launch helpers (Zhang2019 Sec. 7.2) and the
report script (smoke size, determinism, error line).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from analysis_helpers import load_analysis
from spinlin.studies import roa
from spinlin.model.actuation import thrust_vector_to_actuator
from spinlin.studies.benchmark import settling_time
from spinlin.model.catalogue import bernardes2023, monospinner
from spinlin.analysis.lqr import lqr_for_vehicle
from spinlin.model.rotations import quat_to_rotmat
from spinlin.model.vehicle import GRAVITY



@pytest.fixture(scope="module")
def mono_design():
    return lqr_for_vehicle(monospinner())


@pytest.fixture(scope="module")
def bern_design():
    return lqr_for_vehicle(bernardes2023())


@pytest.fixture(scope="module")
def mono_ell(mono_design):
    return roa.design_roa(mono_design)


@pytest.fixture(scope="module")
def bern_ell(bern_design):
    return roa.design_roa(bern_design)


# --------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("objective", ["shape", "logdet"])
@pytest.mark.parametrize("a,b,k,scale", [(1.0, 2.0, 3.0, 1.0), (0.5, 1.0, 4.0, 10.0), (2.0, 0.7, 5.0, 0.1)])
def test_scalar_plant_reaches_exact_roa(a, b, k, scale, objective):
    # Hu & Lin (2001) Thm 7.1.2 on x' = a x + b sat(-k x), |u| <= 1, a > 0, b k > a.
    # Exact ROA: for |x| > b/a the saturated input -sign(x) cannot beat a x, so ROA = (-b/a, b/a).
    # With the margin sym(.) <= -2 eps Q the D = 0 vertex gives y >= (a + eps) q / b and y^2 <= q,
    # so the estimate is b/(a + eps): relative gap eps/a (+ solver tolerance).
    eps = 1e-4
    e = roa.lmi_roa([[a]], [[b]], [[k]], [1.0], scales=[scale], objective=objective, eps=eps)
    r = float(e.radius_along(np.array([1.0])))
    exact = b / a
    assert r <= exact * (1 + 1e-6)
    assert r == pytest.approx(exact, rel=eps / a + 2e-4)
    # the auxiliary H is what reaches it: inside the linear region of K alone the radius is only 1/k
    assert r > 1.0 / k
    assert abs(e.H[0, 0]) * r <= 1.0 + 1e-9  # E inside the linear region of H


def test_scalar_plant_margin_shrinks_estimate():
    # Same scalar plant with a large margin eps: the D = 0 vertex of Hu & Lin (2001) Thm 7.1.2 with
    # sym(.) <= -2 eps Q gives y >= (a + eps) q / b, with y^2 <= q: radius exactly b / (a + eps).
    a, b, k, eps = 1.0, 2.0, 3.0, 1.5
    e = roa.lmi_roa([[a]], [[b]], [[k]], [1.0], eps=eps)
    assert float(e.radius_along(np.array([1.0]))) == pytest.approx(b / (a + eps), rel=1e-5)
    assert e.checks["certified_decay"] == pytest.approx(eps, rel=1e-5)


def test_two_state_decoupled_box_roa():
    # Hu & Lin (2001) Thm 7.1.2, two decoupled scalar loops: the exact ROA is the box |x_i| < b_i/a_i,
    # the largest-volume ellipsoid inside it is axis-aligned with semi-axes b_i/a_i, the largest
    # inscribed ball has radius min_i b_i/a_i.
    a = np.array([1.0, 0.25])
    b = np.array([1.5, 1.0])
    A, B, K = np.diag(a), np.diag(b), np.diag([2.0, 1.0])
    box = b / a  # (1.5, 4.0)
    e = roa.lmi_roa(A, B, K, [1.0, 1.0], objective="logdet", eps=1e-5)
    assert e.radius_along(np.array([1.0, 0.0])) == pytest.approx(box[0], rel=2e-3)
    assert e.radius_along(np.array([0.0, 1.0])) == pytest.approx(box[1], rel=2e-3)
    e2 = roa.lmi_roa(A, B, K, [1.0, 1.0], objective="shape", eps=1e-5)
    assert e2.alpha == pytest.approx(box.min(), rel=2e-3)


# --------------------------------------------------------------------------- catalogue vehicles
@pytest.mark.parametrize("which", ["mono", "bern"])
def test_vehicle_lmi_feasible_and_inside_linear_region(which, mono_ell, bern_ell, rng):
    # Hu & Lin (2001) Thm 7.1.2: E(P) inside L(H) = {|h_j x| <= u_max_j}; checked on sampled boundary
    # points and with the closed form max_{x in E} |h_j x| = sqrt(h_j P^-1 h_j^T).
    e = mono_ell if which == "mono" else bern_ell
    assert e.status in ("optimal", "optimal_inaccurate")
    assert e.checks["certified_decay"] > 0
    xb = e.boundary_points(200, rng)
    np.testing.assert_allclose(e.value(xb), 1.0, rtol=1e-9)
    hx = np.abs(xb @ e.H.T)
    assert np.all(hx <= e.u_max[None, :] * (1 + 1e-7))
    Q = np.linalg.inv(e.P)
    reach = np.sqrt(np.einsum("ji,ik,jk->j", e.H, Q, e.H))
    assert np.all(reach <= e.u_max * (1 + 1e-7))
    assert np.max(reach / e.u_max) > 0.99  # the bound is active (E is as large as the region allows)


@pytest.mark.parametrize("which", ["mono", "bern"])
def test_lyapunov_decreases_on_saturated_linear_loop(which, mono_design, bern_design, mono_ell, bern_ell, rng):
    # Hu & Lin (2001) Thm 7.1.2: V = x^T P x is strictly decreasing along x' = A x + B sat(-K x) on E(P).
    design, e = (mono_design, mono_ell) if which == "mono" else (bern_design, bern_ell)
    A, B, K = design.model.A, design.model.B, design.K
    xb = e.boundary_points(24, rng)
    t, X = roa.simulate_saturated_linear(A, B, K, e.u_max, xb, 6.0, dt=1e-3, record_every=5)
    V = e.value(X)
    assert np.all(np.diff(V, axis=1) <= 1e-12)
    assert np.all(V[:, -1] < 0.5)
    # independent integrator (scipy, adaptive) on two of the points
    for x0 in xb[:2]:
        sol = solve_ivp(lambda _t, x: A @ x + B @ np.clip(-K @ x, -e.u_max, e.u_max), (0.0, 6.0), x0,
                        rtol=1e-9, atol=1e-12, dense_output=True)
        Vs = e.value(sol.sol(np.linspace(0, 6, 301)).T)
        assert np.all(np.diff(Vs) <= 1e-9)
        assert Vs[-1] < 0.5


def test_monospinner_nonlinear_radius_at_least_lmi(mono_design, mono_ell):
    # Ratio empirical/LMI >= 1 along seeded uniform random directions of the scaled space: the
    # nonlinear loop converges from the LMI radius itself (first grid radius = LMI radius).
    e = mono_ell
    D = roa.random_directions(4, mono_design.model.n_states, np.random.default_rng(7))
    r_lmi = e.radius_along(D * e.scales)
    emp = roa.empirical_radii(mono_design, D, e.scales, r_start=r_lmi, n_grid=3, refine=0,
                              criterion=roa.ConvergenceCriterion(duration=10.0))
    assert np.all(emp.grid_ok[:, 0])
    assert np.all(emp.radius / r_lmi >= 1.0)
    # and it is not unbounded: some direction fails before the physical cap
    assert not np.all(emp.censored)


def test_bernardes_lmi_radius_and_nonlinear_search(bern_design, bern_ell):
    # The radius along a direction puts the point on the ellipsoid's boundary x^T P x = 1.
    e = bern_ell
    D = roa.random_directions(3, bern_design.model.n_states, np.random.default_rng(11))
    r_lmi = e.radius_along(D * e.scales)
    x_edge = r_lmi[:, None] * D * e.scales
    np.testing.assert_allclose(np.einsum("ni,ij,nj->n", x_edge, e.P, x_edge), 1.0, rtol=1e-9)
    emp = roa.empirical_radii(bern_design, D, e.scales, r_start=r_lmi, n_grid=3, refine=0,
                              criterion=roa.ConvergenceCriterion(duration=8.0))
    # Along these directions the LMI ellipsoid of bernardes2023 reaches beyond the physical caps
    # (roll/pitch 90 deg, spin error 0.9 omega_bar, ...), so "nonlinear radius >= LMI radius" cannot be
    # compared here (the certificate is not an inner estimate of anything physical; issue #12 adds
    # state-box constraints, tests/test_roa_certificate.py).  What the search shows: the loop converges on the whole grid up to the cap.
    assert np.all(r_lmi > emp.cap)
    assert np.all(emp.grid_ok) and np.all(emp.censored)
    np.testing.assert_allclose(emp.radius, emp.cap, rtol=1e-12)


# --------------------------------------------------------------------------- input boxes
def test_monospinner_input_box(mono_design):
    # SPEC §2.1: hover thrust 75 % of f_max, f_min = 0 -> the upper side is binding.
    v, h = mono_design.model.vehicle, mono_design.model.hover
    box = roa.input_box(v, h)
    assert box.u_max.shape == (1,)
    assert box.u_max[0] == pytest.approx(v.f_max - h.thrust, rel=1e-12)
    assert box.u_max[0] == pytest.approx(2.8266666 - 2.1190, abs=2e-4)


def test_bernardes_box_inside_actuator_limits(bern_design):
    # Bernardes2023 Table 1: alpha <= 30 deg, rotor speed in [0.8, 1.2] Omega_h, Omega_h = sqrt(m g / k_f).
    v, h = bern_design.model.vehicle, bern_design.model.hover
    box = roa.input_box(v, h)
    a, a2, c = box.u_max
    assert a == a2 and a > 0 and c > 0
    corners = np.array([[sx * a, sy * a, h.thrust + sz * c] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    F_B = corners @ h.R_CB  # C -> B (R^CB has the C axes in B as rows)
    act = thrust_vector_to_actuator(F_B, v.k_f)
    omega_h = math.sqrt(v.mass * GRAVITY / v.k_f)
    assert np.all(act[:, 0] <= v.alpha_max * (1 + 1e-12))
    assert np.all(act[:, 2] >= 0.8 * omega_h * (1 - 1e-12)) and np.all(act[:, 2] <= 1.2 * omega_h * (1 + 1e-12))
    # maximal: the tilt limit is active at the low-thrust corners
    assert np.max(act[:, 0]) == pytest.approx(v.alpha_max, rel=1e-6)
    # max-volume (a^2 c with a = tan(alpha_max)(f - c)/sqrt(2)) -> c = f/3 when that is inside the band
    assert c == pytest.approx(h.thrust / 3.0, rel=1e-6)


# --------------------------------------------------------------------------- bad input
def test_bad_input_names_the_field(mono_design):
    A = np.array([[1.0]])
    with pytest.raises(roa.ROAInputError) as ei:
        roa.lmi_roa(A, np.ones((2, 1)), [[3.0]], [1.0])
    assert ei.value.field == "B"
    with pytest.raises(roa.ROAInputError) as ei:
        roa.lmi_roa(A, [[2.0]], [[3.0]], [0.0])
    assert ei.value.field == "u_max" and isinstance(ei.value, ValueError)
    with pytest.raises(roa.ROAInputError) as ei:
        roa.lmi_roa(A, [[2.0]], [[0.1]], [1.0])  # a - b k = 0.8 > 0: not stabilising
    assert ei.value.field == "K"
    with pytest.raises(roa.ROAInputError) as ei:
        roa.lmi_roa(A, [[2.0]], [[3.0]], [1.0], eps=10.0)  # decay 10 > b k - a = 5: infeasible
    assert ei.value.field == "lmi"
    with pytest.raises(roa.ROAInputError) as ei:
        roa.lmi_roa(A, [[2.0]], [[3.0]], [1.0], objective="volume")
    assert ei.value.field == "objective"
    m = mono_design.model
    with pytest.raises(roa.ROAInputError) as ei:
        roa.lmi_roa(m.A, m.B, mono_design.K[:, :5], [0.7])
    assert ei.value.field == "K" and "shape" in ei.value.rule
    with pytest.raises(roa.ROAInputError) as ei:
        roa.input_box(m.vehicle.replace(f_max=2.0), m.hover)  # hover thrust 2.119 N above f_max
    assert ei.value.field == "thrust"
    with pytest.raises(roa.ROAInputError) as ei:
        roa.deviation_to_state(m, np.zeros(11))
    assert ei.value.field == "x_dev"


# --------------------------------------------------------------------------- hand launch helpers
def test_hand_launch_state(mono_design):
    # Zhang2019 Sec. 7.2: launch with the angular velocity scaled by k and tilted by (roll, pitch).
    m = mono_design.model
    h = m.hover
    k = np.array([0.7, 1.3])
    roll = np.radians([20.0, -20.0])
    pitch = np.radians([20.0, 20.0])
    x = roa.hand_launch_deviation(m, roll, pitch, k)
    x14 = roa.deviation_to_state(m, x)
    np.testing.assert_allclose(x14[:, 10:13], k[:, None] * h.omega_B[None, :], rtol=1e-12)
    np.testing.assert_allclose(x14[:, 13], h.thrust)
    # tilt of the spin axis n_a from z_E, from the quaternion (independent of the Euler angles)
    n_a_E = np.einsum("nij,j->ni", quat_to_rotmat(x14[:, 6:10]), h.n_a_B)
    x13 = np.zeros((2, 13))
    x13[:, 6], x13[:, 7] = roll, pitch
    np.testing.assert_allclose(roa.cl_tilt(x13), np.arccos(n_a_E[:, 2]), atol=1e-12)


def test_hand_launch_settling_matches_previous_measurement(mono_design, mono_ell):
    # Zhang2019 Sec. 7.2 launch corners, previously measured with the same plant/controller:
    # 0.7 omega_bar + 20 deg roll/pitch: tilt < 2 deg from 4.74 s; 1.3 omega_bar: 5.66 s.
    m = mono_design.model
    x = roa.hand_launch_deviation(m, np.radians([20.0, 20.0]), np.radians([20.0, 20.0]), [0.7, 1.3])
    crit = roa.ConvergenceCriterion(duration=8.0, record_every=1)
    ok, (res, xcl) = roa.converges(mono_design, x, mono_ell.scales, crit, return_result=True)
    assert ok.all()
    ts = settling_time(res.t, np.degrees(roa.cl_tilt(xcl)), 2.0)
    assert ts[0] == pytest.approx(4.74, abs=0.05)
    assert ts[1] == pytest.approx(5.66, abs=0.05)
    # the launches are outside the certified ellipsoid (the certificate does not cover them)
    assert np.all(mono_ell.value(x) > 1.0)


# --------------------------------------------------------------------------- report script
def _load_script():
    return load_analysis("region_of_attraction")


@pytest.fixture(scope="module")
def script():
    return _load_script()


@pytest.fixture(scope="module")
def smoke_run(script, tmp_path_factory):
    out = tmp_path_factory.mktemp("roa_smoke")
    assert script.main(["--smoke", "--out", str(out), "--seed", "3"]) == 0
    return out


def test_script_smoke_writes_report(smoke_run):
    md = (smoke_run / "report.md").read_text(encoding="utf-8")
    for name in ("roa_phi_theta.png", "roa_tilt_spin.png", "roa_ratio.png", "roa_certificate.png", "hand_launch.png"):
        p = smoke_run / name
        assert f"]({name})" in md
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 3000
    import json

    data = json.loads((smoke_run / "data.json").read_text(encoding="utf-8"))
    assert set(data["vehicles"]) == {"monospinner", "bernardes2023"}
    assert data["settings"]["seed"] == 3
    mc = data["hand_launch"]["monte_carlo"]["A"]["loops"]["lqr_kalman_qw"]
    assert mc["wilson95"][0] <= mc["fraction"] <= mc["wilson95"][1]
    # issue #12 §3: every simulated start inside the certificate recovers
    for k, veh in data["vehicles"].items():
        val = veh["validation"]
        assert val is not None and val["successes"] == val["n"] > 0, k


@pytest.mark.slow  # a second smoke run (12 s); the other studies' determinism re-runs are slow too
def test_script_same_seed_same_data(script, smoke_run, tmp_path):
    # data.json holds no timings: same seed -> identical bytes
    assert script.main(["--smoke", "--out", str(tmp_path), "--seed", "3"]) == 0
    assert (tmp_path / "data.json").read_bytes() == (smoke_run / "data.json").read_bytes()


def test_script_bad_input_one_error_line(script, tmp_path, capsys):
    assert script.main(["--seed", "-1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("region_of_attraction: error:") and "--seed" in err[0]
    f = tmp_path / "file.txt"
    f.write_text("x")
    assert script.main(["--out", str(f)]) == 2
    assert capsys.readouterr().err.startswith("region_of_attraction: error:")
    assert script.main(["--bogus"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("region_of_attraction: error:")
