"""spinlin.analysis.batch.saturation: the batched saturation pipeline equals the per-point library path.

References, point by point on a seeded batch of 20 perturbed monospinners (principal moments, mass
and drag each x U[0.9, 1.1], principal axes turned by <= 0.02 rad): python-control (``sample_system``, ``dlqr``, ``dlqe``, ``dlyap``; no
slycot here, so scipy's ``expm`` / ``solve_discrete_are`` / ``solve_discrete_lyapunov``) and
:func:`spinlin.analysis.saturation.saturation_analysis`.

Tolerances (relative Frobenius unless stated) and what is observed:

- ZOH (46): 1e-12 (observed ~1e-17; Taylor vs Pade of a matrix of norm ~0.1);
- discrete LQR gain and Riccati solution: 1e-9 (observed ~2e-11);
- Kalman gain (49) and a-priori covariance: 1e-9 (observed up to 5e-10 for K_f).  The
  difference is scipy's: the relative DARE residual of ``control.dlqe``'s P is ~5e-13, that of the
  doubling solution ~1e-16 (asserted below), and the filter DARE amplifies it (cond ~400);
- (54a): 1e-9 against ``control.dlyap`` (observed ~6e-11);
- ``log10 P`` and its parts: 1e-9 absolute against ``saturation_analysis`` (observed ~3e-12).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.special

from spinlin.analysis.batch import discrete as bd
from spinlin.analysis.batch import saturation as bs
from spinlin.analysis.batch.hover import linearize_batch, solve_hover_batch
from spinlin.model.catalogue import bernardes2023, monospinner
from spinlin.model.dynamics import ModelParams
from spinlin.analysis.saturation import LOG10E, NoiseModel, extended_system, log_quadform_tail_2d, saturation_analysis
from spinlin.studies.perturb import perturb_vehicles

N_VEH = 20
SEED = 20190612
RTOL = 1e-9
LOG10P_ATOL = 1e-9


def _perturbed(v, rng, n, rel=0.1):
    return perturb_vehicles(v, n, rel, rng)


def _rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(np.asarray(b))


@pytest.fixture(scope="module")
def fleet():
    return _perturbed(monospinner(), np.random.default_rng(SEED), N_VEH)


@pytest.fixture(scope="module")
def batched(fleet):
    return bs.saturation_batch(fleet)


@pytest.fixture(scope="module")
def library(fleet):
    return [saturation_analysis(v) for v in fleet]


@pytest.fixture(scope="module")
def noise_mats(batched):
    nz = batched.noise
    sig = np.array([nz.sigma_of(s) for s in batched.meas_states])
    return np.eye(1) * nz.sigma_actuator**2, np.diag(sig**2), sig


# ------------------------------------------------------------------ stages vs python-control
def test_zoh_equals_control_sample_system(fleet, batched):
    params = ModelParams.from_vehicles(fleet)
    hov = solve_hover_batch(fleet, params=params)
    Ac, Bc = linearize_batch(params, hov, reduced=True, motor=True)
    Ad, Bd = bs.zoh_batch(Ac, Bc, 1e-3)
    for i in range(N_VEH):
        sysd = control.sample_system(control.ss(Ac[i], Bc[i], np.eye(12), 0), 1e-3, method="zoh")
        assert _rel(Ad[i], sysd.A) <= 1e-12 and _rel(Bd[i], sysd.B) <= 1e-12
    np.testing.assert_array_equal(Ad, batched.A_d)


def test_expm_batch_equals_scipy(rng):
    """Including norms that need scaling and squaring (up to 20)."""
    for scale in (1e-3, 0.1, 1.0, 20.0):
        M = rng.standard_normal((30, 9, 9)) * scale / 3
        E = bs.expm_batch(M)
        for i in range(30):
            assert _rel(E[i], scipy.linalg.expm(M[i])) <= 1e-12, scale


def test_dlqr_batch_equals_control_dlqr(batched):
    Q, R = np.diag([1, 1, 1, 0, 0, 0, 10, 10, 0, 0, 0, 0.0]), np.eye(1)
    K, S, ok, res = bs.dlqr_batch(batched.A_d, batched.B_d, Q, R)
    assert ok.all() and np.max(res) <= 1e-14
    for i in range(N_VEH):
        Kc, Sc, _ = control.dlqr(batched.A_d[i], batched.B_d[i], Q, R)
        assert _rel(K[i], Kc) <= RTOL and _rel(S[i], Sc) <= RTOL
    np.testing.assert_array_equal(K, batched.K)  # the pipeline uses the Zhang2019 Sec. 4 weights above


def test_dlqe_batch_equals_control_dlqe(batched, noise_mats):
    QN, RN, _ = noise_mats
    A, B, C = batched.A_d, batched.B_d, batched.C
    K_f, P, ok, res = bs.dlqe_batch(A, B, C, QN, RN)
    assert ok.all() and np.max(res) <= 1e-14
    worst = 0.0
    for i in range(N_VEH):
        L, Pc, _ = control.dlqe(A[i], B[i], C, QN, RN)
        Kf_c = Pc @ C.T @ np.linalg.inv(C @ Pc @ C.T + RN)  # as spinlin.analysis.estimation.kalman_gain
        assert _rel(P[i], Pc) <= RTOL
        assert _rel(K_f[i], Kf_c) <= RTOL
        assert _rel(A[i] @ K_f[i], L) <= RTOL  # dlqe's predictor gain L = A K_f
        worst = max(worst, _rel(K_f[i], Kf_c))
    print(f"\nmax relative |K_f - K_f(control.dlqe)| = {worst:.2e}")
    np.testing.assert_array_equal(K_f, batched.K_f)


def test_dlyap_batch_equals_control_dlyap(batched, library):
    """The general doubling solver on the extended matrices (53), and the pipeline's separated
    (block-triangular) solver, against ``control.dlyap``."""
    A_e = np.array([r.matrices["A_e"] for r in library])
    Q_e = np.array([r.matrices["B_e"] @ r.matrices["W"] @ r.matrices["B_e"].T for r in library])
    P, ok, res = bs.dlyap_batch(A_e, Q_e)
    assert ok.all() and np.max(res) <= 1e-13
    for i, r in enumerate(library):
        Pc = np.asarray(control.dlyap(A_e[i], Q_e[i]))
        assert _rel(P[i], Pc) <= RTOL
        assert _rel(batched.P_ext[i], Pc) <= RTOL
    assert np.max(batched.lyapunov_residual) <= 1e-13


def test_extended_system_batch_equals_extended_system(batched):
    A_e, B_e, C_e, D_e = bs.extended_system_batch(batched.A_d, batched.B_d, batched.K, batched.K_f, batched.C)
    for i in range(N_VEH):
        ref = extended_system(batched.A_d[i], batched.B_d[i], batched.K[i], batched.K_f[i], batched.C)
        for a, b in zip((A_e[i], B_e[i], C_e[i], D_e), ref):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-15 * max(np.abs(b).max(), 1.0))


# ------------------------------------------------------------------ the pipeline vs saturation_analysis
@pytest.mark.parametrize("sigma_act", [0.1, 0.2])
def test_log10p_equals_saturation_analysis(fleet, sigma_act):
    nz = NoiseModel(sigma_actuator=sigma_act)
    b = bs.saturation_batch(fleet, nz)
    assert b.ok.all() and b.n_failed == 0
    for i, v in enumerate(fleet):
        r = saturation_analysis(v, nz)
        assert abs(b.log10_p[i] - r.log10_p) <= LOG10P_ATOL
        for k, val in r.log_p_parts.items():
            assert abs(b.log_p_parts[k][i] - val) * LOG10E <= LOG10P_ATOL, k
        assert _rel(b.P_u[i], r.P_u) <= RTOL and _rel(b.sigma_u[i], r.sigma_u) <= RTOL
        assert _rel(b.K[i], r.K) <= RTOL and _rel(b.K_f[i], r.K_f) <= RTOL
        assert _rel(b.P_ext[i], r.P_ext) <= RTOL
        assert b.thrust[i] == pytest.approx(r.thrust, rel=1e-12)


def test_member_as_saturation_result(batched, library):
    for i in (0, 7):
        m, r = batched[i], library[i]
        assert m.vehicle_name == r.vehicle_name and m.dt == r.dt and m.noise == r.noise
        assert abs(m.log10_p - r.log10_p) <= LOG10P_ATOL
        assert m.closed_loop_spectral_radius == pytest.approx(r.closed_loop_spectral_radius, rel=1e-10)
        assert m.limits == pytest.approx(r.limits)
        for k in ("A_d", "B_d", "C_d", "A_e", "B_e", "C_e", "D_e", "W"):
            assert _rel(m.matrices[k], r.matrices[k]) <= RTOL, k
    assert np.all(batched.closed_loop_spectral_radius < 1)


def test_swashplateless_batch_equals_saturation_analysis():
    fleet = _perturbed(bernardes2023(), np.random.default_rng(3), 4, rel=0.05)
    for sa in (0.1, 0.6):
        nz = NoiseModel(sigma_actuator=sa)
        b = bs.saturation_batch(fleet, nz)
        assert b.ok.all() and set(b.log_p_parts) == {"rotor_low", "rotor_high", "alpha_max"}
        for i, v in enumerate(fleet):
            r = saturation_analysis(v, nz)
            assert abs(b.log10_p[i] - r.log10_p) <= LOG10P_ATOL
            for k, val in r.log_p_parts.items():
                assert abs(b.log_p_parts[k][i] - val) * LOG10E <= LOG10P_ATOL, (sa, k)


def test_check_pbh_option_gives_the_same_result(fleet, batched):
    b = bs.saturation_batch(fleet[:5], check_pbh=True, timing=True)
    assert b.ok.all() and "pbh" in b.stage_times
    np.testing.assert_allclose(b.log_p, batched.log_p[:5], rtol=0, atol=1e-13)


# ------------------------------------------------------------------ 2-D tail, vectorised
def test_log_quadform_tail_2d_batch_equals_scalar(rng):
    """Against the scalar routine where it is reliable (lam2 / lam1 >= 1e-2), and against an
    adaptive quadrature of the polar form (and erfc for lam2 = 0) down to lam2 / lam1 = 1e-12, with
    thresholds up to 2e4 lam1 (P ~ exp(-1e4))."""
    n = 300
    l1 = rng.uniform(0.05, 3.0, n)
    l2 = l1 * 10 ** rng.uniform(-2, 0, n)
    t = l1 * 10 ** rng.uniform(-2, 4, n)
    got = bs.log_quadform_tail_2d_batch(l1, l2, t)
    ref = np.array([log_quadform_tail_2d(a, b, c) for a, b, c in zip(l1, l2, t)])
    assert np.max(np.abs(got - ref) / np.maximum(1.0, np.abs(ref))) <= 1e-10
    np.testing.assert_array_equal(bs.log_quadform_tail_2d_batch(l2, l1, t), got)  # order irrelevant
    r = np.repeat([1.0, 0.5, 1e-2, 1e-4, 1e-6, 1e-9, 1e-12, 0.0], 7)
    s = np.tile([1e-3, 0.1, 1.0, 10.0, 100.0, 2000.0, 2e4], 8)
    got = bs.log_quadform_tail_2d_batch(1.3, 1.3 * r, 1.3 * s)
    ref = np.array([bs._log_tail_polar_quad(1.3, 1.3 * ri, 1.3 * si) if ri > 0
                    else np.log(scipy.special.erfc(np.sqrt(si / 2))) if si < 1000
                    else np.log(scipy.special.erfcx(np.sqrt(si / 2))) - si / 2 for ri, si in zip(r, s)])
    assert np.max(np.abs(got - ref) / np.maximum(1.0, np.abs(ref))) <= 1e-10
    # closed form for equal variances exp(-t / (2 lam)); t <= 0; NaN
    lam = np.array([0.5, 1.0, 2.0, 1.0])
    tt = np.array([0.1, 3.0, 80.0, 4000.0])
    np.testing.assert_allclose(bs.log_quadform_tail_2d_batch(lam, lam, tt), -tt / (2 * lam), rtol=1e-12)
    out = bs.log_quadform_tail_2d_batch([1.0, np.nan, 1.0], [0.5, 0.5, 0.5], [0.0, 1.0, -1.0])
    assert out[0] == 0.0 and np.isnan(out[1]) and out[2] == 0.0


# ------------------------------------------------------------------ failures: flagged, never raised
def test_failed_members_are_flagged_not_raised(fleet, batched):
    """Member 2: no hover (no drag, as in tests/test_batch.py); member 4: LQR state weight 0, so the
    integrator modes of the position are unobservable on |z| = 1 and no stabilising DARE solution
    exists.  Everything else equals the clean batch."""
    vs = list(fleet[:6])
    vs[2] = monospinner().replace(name="no-drag", K_d=[0.0, 0.0, 0.0])
    Q0 = np.diag([1, 1, 1, 0, 0, 0, 10, 10, 0, 0, 0, 0.0])
    Q = np.broadcast_to(Q0, (6, 12, 12)).copy()
    Q[4] = 0.0
    b = bs.saturation_batch(vs, Q=Q)
    assert b.hovers.ok.tolist() == [True, True, False, True, True, True]
    assert b.lqr_ok.tolist() == [True, True, False, True, False, True]
    assert b.ok.tolist() == [True, True, False, True, False, True] and b.n_failed == 2
    for i in (2, 4):
        for a in (b.K[i], b.K_f[i], b.P_ext[i], b.P_u[i], b.sigma_u[i], b.log_p[i], b.log10_p[i],
                  b.closed_loop_spectral_radius[i], *(v[i] for v in b.log_p_parts.values())):
            assert np.isnan(a).all()  # NaN, never zeros
    with pytest.raises(ValueError, match="hover"):
        b[2]
    with pytest.raises(ValueError, match="LQR"):
        b[4]
    for i in (0, 1, 3, 5):
        assert b.log_p[i] == pytest.approx(batched.log_p[i], rel=1e-13)
        assert _rel(b.P_ext[i], batched.P_ext[i]) <= 1e-12


def test_solvers_flag_failures():
    rng = np.random.default_rng(1)
    n = 4
    A = np.array([np.eye(n) * 0.9, np.diag([1.2, 0.5, 0.5, 0.5]), np.eye(n) * 0.5])
    B = np.zeros((3, n, 1))
    B[:, 1, 0] = 1.0  # the unstable mode of member 1 (state 0) is not reachable
    K, S, ok, res = bs.dlqr_batch(A, B, np.eye(n), np.eye(1))
    assert ok.tolist() == [True, False, True] and np.isnan(K[1]).all() and np.isnan(S[1]).all()
    # estimator: unstable state 0 of member 1 unobserved
    C = np.zeros((1, n))
    C[0, 1] = 1.0
    K_f, P, ok, _ = bs.dlqe_batch(A, np.broadcast_to(np.eye(n), (3, n, n)), C, np.eye(n), np.eye(1))
    assert ok.tolist() == [True, False, True] and np.isnan(K_f[1]).all()
    # Lyapunov: unstable member 1, non-finite member 2
    A2 = np.array([np.eye(n) * 0.99, np.eye(n) * 1.01, np.full((n, n), np.nan)])
    P, ok, _ = bs.dlyap_batch(A2, np.broadcast_to(np.eye(n), (3, n, n)))
    assert ok.tolist() == [True, False, False] and np.isnan(P[1:]).all()
    np.testing.assert_allclose(P[0], np.eye(n) / (1 - 0.99**2), rtol=1e-12)
    # singular member in a batched inverse: NaN for it, exact for the others
    M = rng.standard_normal((3, 5, 5))
    M[1] = 0.0
    for inv in (bd._inv, bd._inv_numpy):  # compiled kernel and the numpy fallback
        Mi = inv(M)
        assert np.isnan(Mi[1]).all()
        for i in (0, 2):
            np.testing.assert_allclose(Mi[i] @ M[i], np.eye(5), atol=1e-12)


def test_all_members_failing_and_swashplateless_failure():
    """A batch in which every member fails returns NaN without raising; a failed swashplateless member
    (no drag: no hover) leaves the others equal to the clean batch."""
    bad = monospinner().replace(name="no-drag", K_d=[0.0, 0.0, 0.0])
    b = bs.saturation_batch([bad, bad])
    assert not b.ok.any() and np.isnan(b.log_p).all() and np.isnan(b.P_ext).all()
    clean = bs.saturation_batch([bernardes2023()] * 2)
    mixed = bs.saturation_batch([bernardes2023(), bernardes2023().replace(name="b-no-drag", K_d=[0.0, 0.0, 0.0]),
                                 bernardes2023()])
    assert mixed.ok.tolist() == [True, False, True]
    assert all(np.isnan(v[1]) for v in mixed.log_p_parts.values())
    np.testing.assert_allclose(mixed.log_p[[0, 2]], clean.log_p, rtol=1e-13)


def test_closed_form_scalar_dare():
    """Scalar x+ = a x + u, q = r = 1: X = (q + a^2 - 1 + sqrt((q + a^2 - 1)^2 + 4 q)) / 2 (r = 1)."""
    a = np.array([0.5, 1.0, 2.0])
    X_exact = (a**2 + np.sqrt(a**4 + 4)) / 2
    K, X, ok, _ = bs.dlqr_batch(a[:, None, None], np.ones((3, 1, 1)), np.eye(1), np.eye(1))
    assert ok.all()
    np.testing.assert_allclose(X[:, 0, 0], X_exact, rtol=1e-13)
    np.testing.assert_allclose(K[:, 0, 0], X_exact * a / (1 + X_exact), rtol=1e-13)


def test_validation_errors(fleet):
    with pytest.raises(ValueError, match="at least one"):
        bs.saturation_batch([])
    with pytest.raises(ValueError, match="kind"):
        bs.saturation_batch([monospinner(), bernardes2023()])
    with pytest.raises(ValueError, match="tau_mot"):
        bs.saturation_batch([monospinner(), monospinner().replace(tau_mot=0.0)])
    with pytest.raises(ValueError, match="dt"):
        bs.saturation_batch(fleet[:2], dt=0.0)
    with pytest.raises(ValueError, match="NoiseModel"):
        bs.saturation_batch(fleet[:2], noise={"sigma_actuator": 0.1})
    with pytest.raises(ValueError, match="Q must have shape"):
        bs.saturation_batch(fleet[:2], Q=np.eye(3))
    with pytest.raises(ValueError, match="R must be positive"):
        bs.dlqr_batch(np.zeros((1, 2, 2)), np.ones((1, 2, 1)), np.eye(2), -np.eye(1))
    with pytest.raises(ValueError, match="R must be positive definite"):
        bs.dlqr_batch(np.zeros((1, 2, 2)), np.ones((1, 2, 1)), np.eye(2), np.zeros((1, 1)))
    with pytest.raises(ValueError, match="Q must be positive semidefinite"):
        bs.dlqr_batch(np.zeros((1, 2, 2)), np.ones((1, 2, 1)), -np.eye(2), np.eye(1))
    with pytest.raises(ValueError, match="B must have shape"):
        bs.zoh_batch(np.zeros((2, 3, 3)), np.zeros((2, 2, 1)), 1e-3)
    with pytest.raises(ValueError, match="dt"):
        bs.zoh_batch(np.zeros((2, 3, 3)), np.zeros((2, 3, 1)), -1.0)


def test_bench_script_runs(tmp_path):
    """analyses/bench_saturation.py on a small batch: both paths agree (no rate targets at this size)."""
    path = Path(__file__).resolve().parents[1] / "analyses" / "bench_saturation.py"
    spec = importlib.util.spec_from_file_location("bench_saturation", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--n", "40", "--loop-n", "3", "--repeats", "1", "--seed", "2", "--json", str(tmp_path / "b.json")])
    assert out["n_ok"] == 40 and out["same_failures"] and out["max_log10p_diff"] <= LOG10P_ATOL
    assert (tmp_path / "b.json").exists()
    with pytest.raises(SystemExit):
        mod.parse_args(["--n", "3", "--loop-n", "5"])
