"""PBH controllability / stabilisability (Zhang2019 Sec. 3.2, (35)-(39), Appendix A and B; SPEC §4).

Expected verdicts come from the paper's theorems and from closed forms evaluated here
(Appendix B), from controllability-matrix ranks computed here with numpy, and from
hand-made pairs whose answer is known; never from the code under test.

Tolerances (all relative, stated at each assertion): PBH rank decisions use
``sigma_min / |[A B]| <= 1e-9`` (spinlin's default); closed-form determinants agree to
``1e-8`` relative (plus ``1e-12`` of the Hadamard bound for cancellation); matrices to ``1e-9``
of their norm.

ERRATA found while writing these tests (Zhang2019 Appendix B; verified numerically below):

- (B.7) drops ``K`` (SPEC §4): the hover is ``r = sqrt(kappa f/K)``, ``p = (l/Theta_y) sqrt(K f/kappa)``.
- (B.8): the second entry of ``B_S^B`` is ``-l/Theta_y`` (printed ``-1/Theta_y``) and the third is
  ``kappa/(Theta_x + Theta_y)`` (printed without the parentheses).
- (B.25)-(B.27) contain an undefined symbol ``r_2`` (``3 D r_2^2``, ``2 D r_2^2``): it is ``alpha``
  (checked: (B.25) holds entry by entry with ``r_2 = alpha``).
- (B.30): the denominator is ``-2 Theta_y^2 - 2 Theta_x Theta_y - K^2`` (printed ``-2 Theta_y``, the
  square is missing; the printed form is not even dimensionally consistent).
- (B.50) (case 3): ``A_S^B[3, 3]`` is ``-2 k_z omega`` (printed ``-k_z omega``): the derivative of
  ``-K_zz r |omega|`` at ``(0, 0, r)`` is ``-2 K_zz r``.  The conclusion (uncontrollable) is unaffected.
- (B.17), (B.18), (B.19), (B.21), (B.28), (B.31), (B.41)-(B.45) hold exactly as printed with the
  C-frame of SPEC §1 and U_0, U_i built as (37)-(38).

Every closed form is compared with a quantity spinlin computed (its hover, its A_S / B_S, its U matrices,
its PBH modes); identities between closed forms alone were removed (the (B.29) = corrected (B.30) identity
is now checked on spinlin's hover in test_case1_B30_root_loses_attitude_controllability).  Case 1's
"stabilisable, not controllable" branch ((B.28) = 0) and the flat plate Theta_x = Theta_y have their own
tests (test_case1_B30_root_loses_attitude_controllability, test_case1_flat_plate_controllable).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from spinlin.model.catalogue import CATALOGUE, case1, case2, case3
from spinlin.analysis.controllability import distance_to_uncontrollability, pbh, reduced_tests
from spinlin.errors import NoHoverSolution
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.linearize import linearize
from spinlin.model.vehicle import Vehicle

TOL = 1e-9  # PBH relative rank tolerance (spinlin default, SPEC §4)
HYP = settings(max_examples=200, derandomize=True, deadline=None, database=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


# --------------------------------------------------------------------------- independent helpers
def rel_sigma_min(M: np.ndarray) -> float:
    s = np.linalg.svd(M, compute_uv=False)
    return float(s[-1] / s[0])


def pbh_sigma(A, B, lam) -> float:
    """sigma_min([lam I - A, B]) / |[A B]|_2, computed here (no balancing)."""
    n = A.shape[0]
    M = np.hstack([lam * np.eye(n) - A, B.astype(complex)])
    return float(np.linalg.svd(M, compute_uv=False)[-1] / np.linalg.norm(np.hstack([A, B]), 2))


def ctrb_rank(A, B):
    """Rank of [B, AB, ..., A^{n-1}B] of the time-scaled pair (A/|A|, B/|B|), computed here.

    Returns (rank, well_conditioned): the rank is trusted only if there is a clear gap
    (the last kept singular value >= 1e-9, the first dropped one <= 1e-14, relative).
    """
    n = A.shape[0]
    An = A / np.linalg.norm(A, 2)
    Bn = B / np.linalg.norm(B, axis=0)
    blocks = [Bn]
    for _ in range(n - 1):
        blocks.append(An @ blocks[-1])
    s = np.linalg.svd(np.hstack(blocks), compute_uv=False)
    s = s / s[0]
    r = int(np.sum(s > 1e-12))
    ok = s[r - 1] >= 1e-9 and (r == n or s[r] <= 1e-14)
    return r, ok


def find_mode(report, lam, A, rel=1e-6):
    """The PBH modes of ``report`` at eigenvalue ``lam`` (|difference| <= rel |A|)."""
    tol = rel * np.linalg.norm(A, 2)
    ms = [m for m in report.modes if abs(m.eigenvalue - lam) <= tol]
    assert ms, f"no PBH mode at {lam}"
    return ms


def U0_U1_by_hand(model):
    """U_0 (37) and U_i (38) assembled here from the blocks of the model."""
    A_S, B_S, h, m = model.A_S, model.B_S, model.hover, model.vehicle.mass
    U0 = np.zeros((4, 4))
    U0[:3, 0] = [h.v_C[1], 0.0, 0.0]  # V_0 = (v_bar_y^C, 0, 0)
    U0[:3, 1:] = -A_S.T
    U0[3, 0] = h.n_P_C[2] / m
    U0[3, 1:] = B_S
    Ui = np.zeros((4, 4), dtype=complex)
    Ui[:3, 0] = [1.0, -1j, 0.0]  # V_i = (1, -i, 0)
    Ui[:3, 1:] = 1j * h.omega_bar * np.eye(3) - A_S.T
    Ui[3, 1:] = B_S
    return U0, Ui


def hadamard(M):
    return float(np.prod(np.linalg.norm(M, axis=0)))


@pytest.fixture(scope="module")
def catalogue_hovers():
    out = {}
    for name, fac in CATALOGUE.items():
        v = fac()
        out[name] = (v, solve_hover(v))
    return out


def model_variants(v, h):
    """Full 12-state, reduced 11-state and (fixed-axis with motor lag) motor-augmented 12-state."""
    out = {"full": linearize(v, h), "reduced": linearize(v, h, reduced=True)}
    if v.kind == "fixed-axis" and v.tau_mot > 0:
        out["motor"] = linearize(v, h, reduced=True, motor=True)
    return out


# --------------------------------------------------------------------------- catalogue verdicts (SPEC §4)
@pytest.mark.parametrize("name", ["monospinner", "bernardes2023"])
def test_full_never_stabilisable_reduced_controllable(name, catalogue_hovers):
    """Zhang2019 Sec. 3.2.1: full 12-state not stabilisable (uncontrollable mode 0); SPEC §4: the
    reduced 11-state (36) of both catalogue vehicles is controllable (and (43) for the monospinner,
    Sec. 6: "the pair (A_c, B_c) is controllable")."""
    v, h = catalogue_hovers[name]
    models = model_variants(v, h)
    full = models["full"]
    rep = pbh(full.A, full.B)
    assert not rep.stabilizable and not rep.controllable
    assert any(abs(l) <= 1e-9 * np.linalg.norm(full.A, 2) for l in rep.offending)  # the mode 0
    # independent: third and ninth columns of A vanish, so rank [-A B] <= 11 (rel sigma <= 1e-14)
    assert pbh_sigma(full.A, full.B, 0.0) <= 1e-14
    r, ok = ctrb_rank(full.A, full.B)
    assert ok and r == 11  # exactly one uncontrollable direction (psi) with these vehicles
    for key in ("reduced", "motor"):
        if key in models:
            mdl = models[key]
            rr = pbh(mdl.A, mdl.B)
            assert rr.controllable and rr.stabilizable, key
            assert rr.margin_decades >= 3.0  # verdict far (>= 3 decades) from the 1e-9 threshold
            r, ok = ctrb_rank(mdl.A, mdl.B)
            assert ok and r == mdl.n_states


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_catalogue_verdicts(name, catalogue_hovers):
    """Verdicts of every catalogue vehicle, reduced model (Zhang2019 Sec. 3.2.3 for the cases)."""
    v, h = catalogue_hovers[name]
    red = linearize(v, h, reduced=True)
    rep = pbh(red.A, red.B)
    expected = {"monospinner": (True, True), "bernardes2023": (True, True), "case1": (True, True),
                "case2": (False, False), "case3": (False, False)}[name]
    assert (rep.controllable, rep.stabilizable) == expected


# --------------------------------------------------------------------------- unit invariance
def _unit_scaling(model):
    """State scaling m -> mm, m/s -> mm/s, rad -> deg, rad/s -> deg/s, N -> mN."""
    f = {"m": 1e3, "m/s": 1e3, "rad": 180 / math.pi, "rad/s": 180 / math.pi, "N": 1e3}
    return np.array([f[u] for u in model.state_units])


def _verdict(rep):
    return rep.controllable, rep.stabilizable, len(rep.uncontrollable), len(rep.offending)


@pytest.mark.parametrize("name", list(CATALOGUE))
@pytest.mark.parametrize("scaling", ["units", "random-1e3", "units+input"])
def test_verdicts_invariant_under_state_rescaling(name, scaling, catalogue_hovers):
    """SPEC §4: PBH verdicts do not depend on units. A' = T A T^-1, B' = T B (S^-1 for inputs),
    T diagonal: physical units (m -> mm, rad -> deg, ...) or random factors 10^U(-3, 3) (seeded).
    The uncontrollable eigenvalues are the same (1e-8 relative to |A|)."""
    v, h = catalogue_hovers[name]
    rng = np.random.default_rng(12345)
    for key, mdl in model_variants(v, h).items():
        A, B = mdl.A, mdl.B
        T = _unit_scaling(mdl) if scaling.startswith("units") else 10 ** rng.uniform(-3, 3, mdl.n_states)
        S = np.full(B.shape[1], 1e3) if scaling == "units+input" else np.ones(B.shape[1])  # N -> mN
        A2 = T[:, None] * A / T[None, :]
        B2 = T[:, None] * B / S[None, :]
        r1, r2 = pbh(A, B), pbh(A2, B2)
        assert _verdict(r1) == _verdict(r2), (key, _verdict(r1), _verdict(r2))
        # same multiset of eigenvalues: each has a partner within the tolerance, both ways (sort_complex is
        # not usable: real parts of 1e-14 and 0 order the pair +-omega i differently)
        e1 = np.array(r1.uncontrollable, dtype=complex)
        e2 = np.array(r2.uncontrollable, dtype=complex)
        assert e1.shape == e2.shape, (key, e1, e2)
        if e1.size:
            dist = np.abs(e1[:, None] - e2[None, :])
            tol = 1e-8 * np.linalg.norm(A, 2)
            assert dist.min(axis=1).max() <= tol and dist.min(axis=0).max() <= tol, (key, e1, e2)


# --------------------------------------------------------------------------- controllability-matrix cross-check
#: closed-form ranks of [B, AB, ...] (derived in the comments of test_ctrb_rank_cross_check)
CLOSED_FORM_RANK = {("case2", "full"): 7, ("case2", "reduced"): 7, ("case3", "full"): 3, ("case3", "reduced"): 3}


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_ctrb_rank_cross_check(name, catalogue_hovers):
    """PBH vs the controllability-matrix rank, where that rank is well conditioned (clear gap).

    controllable <=> rank = n; otherwise n - rank >= sum over uncontrollable eigenvalues of the PBH
    nullity (computed here, rel sigma <= 1e-9).  Closed forms:
    case 3 (r_P = 0, upright spin): the input reaches only v_z, s_z (double integrator, eigenvalue 0)
    and r (-2 k_z omega), plus psi (eigenvalue 0 again) in the full model; a single input reaches one
    Jordan chain per eigenvalue, so rank = 2 + 1 = 3 in both models.
    case 2: B_S^C = (0, 0, k omega^2/f) (B.45) and the third row of A_S^C (B.42) is (0, 0, -2 k omega), so
    the two eigenvalues of the upper-left 2x2 block of A_S^C and +-omega i are unreachable: 11 - 4 = 7; the
    full model adds psi (0): 12 - 5 = 7.
    """
    v, h = catalogue_hovers[name]
    for key, mdl in model_variants(v, h).items():
        A, B = mdl.A, mdl.B
        n = mdl.n_states
        rep = pbh(A, B)
        r, ok = ctrb_rank(A, B)
        assert ok, f"{name}/{key}: controllability matrix rank not well determined"
        assert (r == n) == rep.controllable
        assert rep.ctrb_rank == r  # spinlin's own cross-check agrees
        if (name, key) in CLOSED_FORM_RANK:
            assert r == CLOSED_FORM_RANK[(name, key)]
        null = 0
        for lam in rep.uncontrollable:
            M = np.hstack([lam * np.eye(n) - A, B.astype(complex)])
            s = np.linalg.svd(M, compute_uv=False) / np.linalg.norm(np.hstack([A, B]), 2)
            null += int(np.sum(s <= 1e-9))
        assert n - r >= null >= len(rep.uncontrollable)


# --------------------------------------------------------------------------- reduced tests vs PBH (Appendix A)
@pytest.mark.parametrize("name", ["monospinner", "case1", "case2", "case3"])
def test_reduced_tests_agree_with_pbh(name, catalogue_hovers):
    """Zhang2019 (37)-(39), Appendix A: rank U_0 <=> PBH at 0, rank U_i <=> PBH at +-omega_bar i,
    rank U_s(lambda) <=> PBH at lambda in spec(A_S^C), for the reduced (A_11, B_1).
    U_0, U_i are also rebuilt here from (37)-(38) and must equal spinlin's exactly."""
    v, h = catalogue_hovers[name]
    red = linearize(v, h, reduced=True)
    rt = reduced_tests(red)
    U0, Ui = U0_U1_by_hand(red)
    np.testing.assert_array_equal(rt.U0, U0)
    np.testing.assert_array_equal(rt.Ui, Ui)
    assert rt.det_U0 == pytest.approx(np.linalg.det(U0), rel=1e-12, abs=1e-12 * hadamard(U0))
    assert abs(rt.det_Ui - np.linalg.det(Ui)) <= 1e-12 * max(abs(np.linalg.det(Ui)), hadamard(Ui))
    rep = pbh(red.A, red.B)
    full_rank = lambda s: s > TOL  # noqa: E731
    for m in find_mode(rep, 0.0, red.A):
        assert m.controllable == full_rank(rel_sigma_min(U0))
    for sgn in (+1, -1):
        for m in find_mode(rep, sgn * 1j * h.omega_bar, red.A):
            assert m.controllable == full_rank(rel_sigma_min(Ui))
    for lam in np.linalg.eigvals(red.A_S):
        Us = np.hstack([lam * np.eye(3) - red.A_S, red.B_S[:, None]])  # (39)
        for m in find_mode(rep, lam, red.A):
            assert m.controllable == full_rank(rel_sigma_min(Us))
    # Appendix A directly: sigma_min([lambda I - A_11, B_1]) (computed here) vanishes iff U does
    for lam, U in ((0.0, U0), (1j * h.omega_bar, Ui)):
        assert (pbh_sigma(red.A, red.B, lam) <= 1e-12) == (rel_sigma_min(U) <= 1e-12)


def test_repeated_eigenvalues(catalogue_hovers):
    """SPEC §4: +-omega_bar i appears three times (Jordan-coupled s, v, attitude blocks of (34)).
    The report merges each triple (multiplicity 3, multiplicities sum to n) and the verdict is right
    both when the repeated mode is controllable (monospinner) and when it is not (case 2); a random
    orthogonal change of basis (which spreads the defective triple by ~eps^(1/3) |A| ~ 1e-5 |A|) does
    not change the verdicts (modes looked up within 1e-4 |A| there)."""
    rng = np.random.default_rng(5)
    for name, ctrl in (("monospinner", True), ("case2", False)):
        v, h = catalogue_hovers[name]
        red = linearize(v, h, reduced=True)
        rep = pbh(red.A, red.B)
        assert sum(m.multiplicity for m in rep.modes) == red.n_states
        for sgn in (+1, -1):
            ms = find_mode(rep, sgn * 1j * h.omega_bar, red.A)
            assert sum(m.multiplicity for m in ms) == 3
            assert all(m.controllable == ctrl for m in ms)
        assert [m.multiplicity for m in find_mode(rep, 0.0, red.A)] == [2]  # s_z, v_z chain
        Q, _ = np.linalg.qr(rng.normal(size=(red.n_states, red.n_states)))
        rq = pbh(Q @ red.A @ Q.T, Q @ red.B)
        assert (rq.controllable, rq.stabilizable) == (rep.controllable, rep.stabilizable)
        for sgn in (+1, -1):
            assert all(m.controllable == ctrl for m in find_mode(rq, sgn * 1j * h.omega_bar, red.A, rel=1e-4))


def test_repeated_eigenvalues_merged_in_any_basis(catalogue_hovers):
    """PBH is basis-invariant, so the report should be too: in a random orthonormal basis the
    monospinner's +-omega_bar i triple should still be one mode of multiplicity 3, not stable."""
    v, h = catalogue_hovers["monospinner"]
    red = linearize(v, h, reduced=True)
    Q, _ = np.linalg.qr(np.random.default_rng(5).normal(size=(red.n_states, red.n_states)))
    rq = pbh(Q @ red.A @ Q.T, Q @ red.B)
    for sgn in (+1, -1):
        ms = find_mode(rq, sgn * 1j * h.omega_bar, red.A, rel=1e-4)
        assert [m.multiplicity for m in ms] == [3]
        assert not ms[0].stable


def test_distance_to_uncontrollability(catalogue_hovers):
    """Eising distance: an upper bound found from the eigenvalues, so it is <= every mode's sigma_min
    (relative, +1e-15); zero (<= 1e-12) for case 2's uncontrollable +-omega_bar i."""
    for name in ("monospinner", "case2"):
        v, h = catalogue_hovers[name]
        red = linearize(v, h, reduced=True)
        rep = pbh(red.A, red.B)
        dist, lam = distance_to_uncontrollability(red.A, red.B)
        assert dist <= min(m.sigma_min for m in rep.modes) + 1e-15
        if name == "case2":
            assert dist <= 1e-12
        else:
            assert dist > 1e-6


# --------------------------------------------------------------------------- hand-made pairs (closed form)
def test_pbh_hand_made_pairs():
    """PBH on pairs whose answer is known in closed form (Hautus; Zhang2019 Sec. 3.2.1)."""
    # diagonal, one mode unreachable
    r = pbh(np.diag([-1.0, 2.0]), np.array([[1.0], [0.0]]))
    assert (r.controllable, r.stabilizable) == (False, False)
    assert r.offending == (2.0 + 0j,) and r.uncontrollable == (2.0 + 0j,)
    r = pbh(np.diag([-1.0, 2.0]), np.array([[0.0], [1.0]]))
    assert (r.controllable, r.stabilizable) == (False, True) and r.uncontrollable == (-1.0 + 0j,)
    # integrator chain x1' = x2, ..., x4' = u: controllable, eigenvalue 0 (x4)
    A = np.diag(np.ones(3), 1)
    r = pbh(A, np.eye(4)[:, [3]])
    assert r.controllable and r.ctrb_rank == 4
    assert [(m.eigenvalue, m.multiplicity) for m in r.modes] == [(0j, 4)]
    # same chain driven at its head: only x1 reachable, rank 1
    r = pbh(A, np.eye(4)[:, [0]])
    assert not r.controllable and r.ctrb_rank == 1
    # two identical integrators, one input: geometric multiplicity 2 > 1 input -> uncontrollable
    r = pbh(np.zeros((2, 2)), np.array([[1.0], [1.0]]))
    assert not r.controllable and not r.stabilizable
    assert pbh(np.zeros((2, 2)), np.eye(2)).controllable
    # harmonic oscillator omega = 3: controllable from either coordinate, not without input
    W = np.array([[0.0, 3.0], [-3.0, 0.0]])
    assert pbh(W, np.array([[0.0], [1.0]])).controllable
    r = pbh(W, np.zeros((2, 1)))
    assert not r.stabilizable
    np.testing.assert_allclose(sorted(l.imag for l in r.offending), [-3.0, 3.0], rtol=1e-12)
    # discrete time: |z| = 1.5 unreachable -> not stabilisable; |z| = 0.5 unreachable -> stabilisable
    assert not pbh(np.diag([0.5, 1.5]), np.array([[1.0], [0.0]]), discrete=True).stabilizable
    r = pbh(np.diag([1.5, 0.5]), np.array([[1.0], [0.0]]), discrete=True)
    assert r.stabilizable and not r.controllable


def test_pbh_scalar_closed_form():
    """Scalar pair (a, b): [lambda - a, b_b] at lambda = a; after the documented input-column scaling
    (|b_b| = |A_b| = |a|) sigma_min/|[A_b B_b]| = |a| / (sqrt(2)|a|) = 1/sqrt(2) for any b != 0
    (rel 1e-12), and 0 for b = 0."""
    for a, b in ((-3.0, 0.2), (5.0, -40.0), (1e-3, 1e3)):
        r = pbh(np.array([[a]]), np.array([[b]]))
        (m,) = r.modes
        assert m.eigenvalue == pytest.approx(a, rel=1e-14)
        assert m.sigma_min == pytest.approx(1 / math.sqrt(2), rel=1e-12)
        assert r.controllable and r.stabilizable
    r = pbh(np.array([[-3.0]]), np.array([[0.0]]))
    assert r.modes[0].sigma_min == 0.0 and not r.controllable and r.stabilizable


def test_pbh_kalman_decomposition_under_similarity():
    """A pair built as the Kalman form [[A11, A12], [0, A22]], [B1; 0] with spec(A22) = {0.7, -2} and
    then hidden by a random similarity: exactly those modes are uncontrollable (1e-8 relative), 0.7
    is offending; the controllable part (a controllable companion pair) is not flagged."""
    rng = np.random.default_rng(3)
    A11 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]])  # poles -1, -2, -3
    B1 = np.array([[0.0], [0.0], [1.0]])
    A22 = np.array([[0.7, 1.0], [0.0, -2.0]])
    A = np.block([[A11, rng.normal(size=(3, 2))], [np.zeros((2, 3)), A22]])
    B = np.vstack([B1, np.zeros((2, 1))])
    T = rng.normal(size=(5, 5))
    A2, B2 = T @ A @ np.linalg.inv(T), T @ B
    r = pbh(A2, B2)
    unc = np.sort(np.array(r.uncontrollable).real)
    np.testing.assert_allclose(unc, [-2.0, 0.7], rtol=1e-8)
    np.testing.assert_allclose(np.array(r.offending).real, [0.7], rtol=1e-8)
    assert r.ctrb_rank == 3


# --------------------------------------------------------------------------- Hypothesis theorem tests
def _logu(lo, hi):
    """Log-uniform floats in [lo, hi]."""
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda x: 10.0**x)


@st.composite
def fixed_axis_vehicles(draw):
    """Random fixed-axis single-input vehicles of monospinner size (Zhang2019 Sec. 2; SPEC §2).

    Principal inertias 5e-4 .. 5e-3 kg m^2 satisfying the triangle inequality, random orientation;
    |r_P| 0.01 .. 0.25 m in any direction; n_P within 60 deg of body z; drag 1e-5 .. 3e-4 N m s^2;
    kappa 0.005 .. 0.03 m; m 0.1 .. 0.5 kg; propeller I_Pd <= 3e-5, I_Pz <= 2e-5 kg m^2;
    k_f 3e-6 .. 1.2e-5 N s^2; thrust speed "inertial" or "relative".
    """
    a = draw(_logu(5e-4, 5e-3))
    b = draw(_logu(5e-4, 5e-3))
    c = draw(st.floats(max(abs(a - b), 1e-4) * 1.001, (a + b) * 0.999))
    eul = [draw(st.floats(-math.pi, math.pi)), draw(st.floats(-math.pi / 2, math.pi / 2)),
           draw(st.floats(-math.pi, math.pi))]
    R = Rotation.from_euler("ZYX", eul).as_matrix()
    inertia = R @ np.diag([a, b, c]) @ R.T
    inertia = 0.5 * (inertia + inertia.T)

    def unit(pol, az):
        return np.array([math.sin(pol) * math.cos(az), math.sin(pol) * math.sin(az), math.cos(pol)])

    n_P = unit(draw(st.floats(0.0, math.radians(60))), draw(st.floats(-math.pi, math.pi)))
    r_P = draw(st.floats(0.01, 0.25)) * unit(draw(st.floats(0.0, math.pi)), draw(st.floats(-math.pi, math.pi)))
    return Vehicle(
        name="random", kind="fixed-axis", mass=draw(st.floats(0.1, 0.5)), inertia=inertia, r_P=r_P,
        n_P=n_P / np.linalg.norm(n_P), I_Pd=draw(st.floats(0.0, 3e-5)), I_Pz=draw(st.floats(0.0, 2e-5)),
        k_f=draw(_logu(3e-6, 1.2e-5)), kappa=draw(st.floats(0.005, 0.03)),
        K_d=[draw(_logu(1e-5, 3e-4)) for _ in range(3)],
        thrust_speed=draw(st.sampled_from(["inertial", "relative"])), gyro="full",
    )


@settings(HYP, max_examples=60)
@given(v=fixed_axis_vehicles())
def test_theorem_full_system_never_stabilisable(v):
    """60 draws here, 400 in the slow twin below.  Zhang2019 Sec. 3.2.1 (i): for every fixed-axis single-input vehicle with a relaxed hover the
    full 12-state pair is not stabilisable: the s_z and psi columns of A vanish (<= 1e-13 |A|),
    rank [-A B] <= 11 (rel sigma_min <= 1e-13, computed here) and spinlin reports mode 0 offending.
    Draws without a hover solution (Figs. 6-7 hatched region) are skipped with ``assume``."""
    try:
        h = solve_hover(v)
    except NoHoverSolution:
        assume(False)
    full = linearize(v, h)
    A, B = full.A, full.B
    nA = np.linalg.norm(A, 2)
    assert np.abs(A[:, [2, 8]]).max() <= 1e-13 * nA
    assert pbh_sigma(A, B, 0.0) <= 1e-13
    rep = pbh(A, B)
    assert not rep.stabilizable
    assert any(abs(l) <= 1e-8 * nA for l in rep.offending)
    # Appendix A on the same vehicle's reduced model: rank U_0 / U_i (built here, (37)-(38)) decide the
    # PBH verdict at 0 / +-omega_bar i whenever both are clear of the threshold (rel sigma > 1e-7 or < 1e-11)
    red = linearize(v, h, reduced=True)
    rr = pbh(red.A, red.B)
    U0, Ui = U0_U1_by_hand(red)
    for lam, U in ((0.0, U0), (1j * h.omega_bar, Ui), (-1j * h.omega_bar, Ui)):
        su = rel_sigma_min(U)
        for m in find_mode(rr, lam, red.A, rel=1e-4):
            if (su > 1e-7 or su < 1e-11) and (m.sigma_min > 1e-7 or m.sigma_min < 1e-11):
                assert m.controllable == (su > TOL)


@pytest.mark.slow
@settings(HYP, max_examples=400)
@given(v=fixed_axis_vehicles())
def test_theorem_full_system_never_stabilisable_many(v):
    test_theorem_full_system_never_stabilisable.hypothesis.inner_test(v)



@st.composite
def case1_params(draw):
    """Case 1 (planar body, r_P = (l, 0, 0), drag (41)) around monospinner size."""
    return dict(Theta_x=draw(_logu(5e-4, 5e-3)), Theta_y=draw(_logu(5e-4, 5e-3)), l=draw(st.floats(0.05, 0.25)),
                K=draw(_logu(3e-5, 2e-4)), kappa=draw(st.floats(0.008, 0.03)), f_bar=draw(st.floats(0.5, 5.0)))


def case1_hover_B7(p):
    """Corrected (B.7) (ERRATA: K dropped in print): (p, q, r) = ((l/Theta_y) sqrt(K f/kappa), 0, sqrt(kappa f/K))."""
    f, K, kap = p["f_bar"], p["K"], p["kappa"]
    return np.array([p["l"] / p["Theta_y"] * math.sqrt(K * f / kap), 0.0, math.sqrt(kap * f / K)])


def case2_hover(p):
    """(B.32)-(B.34) at rest: p = 0, q = -l f/(K w), r = kappa f/(K w), w^2 = f sqrt(l^2 + kappa^2)/K."""
    f, K, l, kap = p["f_bar"], p["K"], p["l"], p["kappa"]
    w = math.sqrt(f * math.hypot(l, kap) / K)
    return np.array([0.0, -l * f / (K * w), kap * f / (K * w)])


def case3_hover(p):
    """Zhang2019 Sec. 3.2.3 case 3: (0, 0, sqrt(kappa f / K_zz))."""
    return np.array([0.0, 0.0, math.sqrt(p["kappa"] * p["f_bar"] / p["K_zz"])])


# The special-case hovers are solved from their closed forms as Newton guesses, so that the theorem
# tests do not depend on the robustness of the global hover search (tested separately in
# test_solve_hover_finds_special_case_hovers).


def _case1_quantities(p):
    v = case1(**p)
    h = solve_hover(v, guess=case1_hover_B7(p))
    Tx, Ty, l, K, kap, f = (p[k] for k in ("Theta_x", "Theta_y", "l", "K", "kappa", "f_bar"))
    w = h.omega_bar
    alpha, beta = h.omega_B[0] / w, h.omega_B[2] / w  # (B.16): alpha = -sin(mu) = p/omega, beta = r/omega
    k, D = K / (Tx + Ty), (Tx - Ty) / (Tx + Ty)  # (B.9)
    return v, h, dict(Tx=Tx, Ty=Ty, l=l, K=K, kap=kap, f=f, w=w, alpha=alpha, beta=beta, k=k, D=D)


@HYP
@given(p=case1_params())
def test_theorem_case1_reduced_always_stabilisable(p):
    """Zhang2019 Sec. 3.2.3 case 1 / App. B1 (ii): the reduced pair is stabilisable for all parameters,
    det(U_0) = (B.19) = -2 k beta^4 omega^3 (beta^2 + alpha^2)^2 / m and
    det(U_i) = (B.21) = -i beta alpha omega^4 / f (-(beta^2 + D alpha^2 - 1)), both to 1e-8 relative
    (+1e-12 of the Hadamard bound), with the corrected hover (B.7) (ERRATA: K dropped in print)."""
    v, h, q = _case1_quantities(p)
    w, al, be, k, D, f, m = q["w"], q["alpha"], q["beta"], q["k"], q["D"], q["f"], v.mass
    # corrected (B.7) is the equilibrium: Newton from it stays there (rel 1e-9), residual <= 1e-10 rad/s^2
    np.testing.assert_allclose(h.omega_B, case1_hover_B7(p), rtol=1e-9, atol=1e-9 * w)
    assert h.residual <= 1e-10
    assert h.thrust == pytest.approx(f, rel=1e-9)  # (11) with the factory's mass
    red = linearize(v, h, reduced=True)
    rep = pbh(red.A, red.B)
    assert rep.stabilizable
    rt = reduced_tests(red)
    U0, Ui = U0_U1_by_hand(red)
    det_U0 = np.linalg.det(U0)
    B19 = -2 * k * be**4 * w**3 * (be**2 + al**2) ** 2 / m
    assert abs(det_U0 - B19) <= 1e-8 * abs(B19) + 1e-12 * hadamard(U0)
    assert rt.det_U0 == pytest.approx(det_U0, rel=1e-12, abs=1e-12 * hadamard(U0))
    B21 = -1j * be * al * w**4 / f * (-(be**2 + D * al**2 - 1))
    det_Ui = np.linalg.det(Ui)
    assert abs(det_Ui - B21) <= 1e-8 * abs(B21) + 1e-12 * hadamard(Ui)
    assert abs(rt.det_Ui - B21) <= 1e-8 * abs(B21) + 1e-12 * hadamard(Ui)
    # (B.22)-(B.23): det U_i = 0 would need Theta_x - Theta_y = Theta_x + Theta_y: never; both nonzero, so
    # spinlin's reduced tests and its PBH verdicts at 0 and +-omega_bar i say "controllable" (Appendix A)
    assert rt.det_U0 < 0 and abs(rt.det_Ui.imag) > 1e-6 * hadamard(Ui)  # signs of (B.19), (B.21) on spinlin's U
    assert rt.U0_sigma > TOL and rt.Ui_sigma > TOL, (rt.U0_sigma, rt.Ui_sigma)
    for lam in (0.0, 1j * w, -1j * w):
        assert all(m.controllable for m in find_mode(rep, lam, red.A, rel=1e-4)), lam


@HYP
@given(p=case1_params())
def test_case1_closed_forms_B8_to_B31(p):
    """Zhang2019 App. B1 closed forms, all to 1e-9 of the matrix norm:
    (B.8) A_S^B, B_S^B (ERRATA: second entry -l/Theta_y, third kappa/(Theta_x + Theta_y)); (B.10);
    (B.15) R^BC a rotation about C-y; (B.17) A_S^C; (B.18) B_S^C; (B.25) with r_2 := alpha (ERRATA);
    (B.24)-(B.25) and (B.28) det C of spinlin's (A_S^B, B_S^B); (B.31) characteristic polynomial of spinlin's
    A_S^C.  (B.29)-(B.30): test_case1_B30_root_loses_attitude_controllability."""
    v, h, q = _case1_quantities(p)
    w, al, be, k, D, f = q["w"], q["alpha"], q["beta"], q["k"], q["D"], q["f"]
    pb, rb = h.omega_B[0], h.omega_B[2]
    red = linearize(v, h, reduced=True)
    R_BC = h.R_CB.T
    np.testing.assert_allclose(R_BC, [[be, 0, al], [0, 1, 0], [-al, 0, be]], rtol=0, atol=1e-12)  # (B.15), mu = -asin(alpha)
    A_B = R_BC @ red.A_S @ R_BC.T
    B_B = R_BC @ red.B_S
    A8 = np.array([[0, -rb, 0], [rb, 0, pb], [0, D * pb, -2 * k * rb]])
    B8 = np.array([0, -q["l"] / q["Ty"], q["kap"] / (q["Tx"] + q["Ty"])])
    nA = np.abs(A8).max()
    np.testing.assert_allclose(A_B, A8, rtol=0, atol=1e-9 * nA)
    np.testing.assert_allclose(B_B, B8, rtol=0, atol=1e-9 * np.abs(B8).max())
    np.testing.assert_allclose(B8, [0, -pb * rb / f, k * rb**2 / f], rtol=1e-9)  # (B.10)
    A17 = w * np.array([[-2 * k * be * al**2, -be**2 - D * al**2, 2 * k * be**2 * al],
                        [be**2 - al**2, 0, 2 * be * al],
                        [2 * k * be**2 * al, -be * al + D * be * al, -2 * k * be**3]])
    np.testing.assert_allclose(red.A_S, A17, rtol=0, atol=1e-9 * nA)
    B18 = w**2 / f * np.array([-k * be**2 * al, -be * al, k * be**3])
    np.testing.assert_allclose(red.B_S, B18, rtol=0, atol=1e-9 * np.abs(B18).max())
    C = np.column_stack([B_B, A_B @ B_B, A_B @ A_B @ B_B])  # (B.24) of spinlin's A_S^B, B_S^B
    r2 = al  # ERRATA: the undefined "r_2" of (B.25)-(B.27) is alpha
    C25 = be * w**2 / f * np.array([
        [0, be * al * w, -k * be**2 * al * w**2],
        [-al, k * be * al * w, al * w**2 * (be**2 - D * al**2 - 2 * k**2 * be**2)],
        [k * be, -(D * al**2 + 2 * k**2 * be**2) * w, k * be * w**2 * (3 * D * r2**2 + 4 * k**2 * be**2)]])
    np.testing.assert_allclose(C, C25, rtol=0, atol=1e-9 * np.abs(C25).max())
    B28 = k * be**5 * al**2 * w**9 / f**3 * (D * al**2 + be**2 + k**2 * be**2)
    assert np.linalg.det(C) == pytest.approx(B28, rel=1e-8, abs=1e-12 * hadamard(C))
    B31 = [1.0, 2 * k * be * w, be**2 * w**2 - al**2 * w**2 * D, 2 * k * be**3 * w**3]
    np.testing.assert_allclose(np.poly(red.A_S), B31, rtol=1e-9, atol=1e-9 * w**3)
    # (B.29)-(B.30) are checked on spinlin's verdicts in test_case1_B30_root_loses_attitude_controllability


def _B30_root(Tx, Ty, K):
    """beta^2 of Zhang2019 (B.30) with the corrected denominator -2 Theta_y^2 - 2 Theta_x Theta_y - K^2."""
    return (Tx**2 - Ty**2) / (-2 * Ty**2 - 2 * Tx * Ty - K**2)


def _B30_printed_root(Tx, Ty, K):
    """beta^2 of (B.30) as printed (denominator -2 Theta_y - 2 Theta_x Theta_y - K^2)."""
    return (Tx**2 - Ty**2) / (-2 * Ty - 2 * Tx * Ty - K**2)


def _case1_with_beta2(Tx, Ty, K, kap, f, beta2):
    """Case 1 parameters whose hover (B.7 corrected) has beta^2 = r^2/omega^2 = ``beta2``: p/r = l K/(Theta_y kappa),
    so l = (Theta_y kappa / K) sqrt(1/beta^2 - 1)."""
    return dict(Theta_x=Tx, Theta_y=Ty, l=Ty * kap / K * math.sqrt(1 / beta2 - 1), K=K, kappa=kap, f_bar=f)


@pytest.mark.parametrize("Tx, Ty, K, kap, f", [(1e-3, 2e-3, 1e-4, 0.01, 2.0), (6e-4, 4e-3, 5e-5, 0.02, 1.0),
                                               (2e-3, 2.5e-3, 2e-4, 0.015, 3.0)])
def test_case1_B30_root_loses_attitude_controllability(Tx, Ty, K, kap, f):
    """Zhang2019 App. B1 (B.28)-(B.30), the branch behind "case 1 is at least *stabilisable*" (not
    "controllable"): det C = 0 (the attitude pair (A_S, B_S) loses controllability) iff
    D alpha^2 + beta^2 + k^2 beta^2 = 0, i.e. (alpha^2 = 1 - beta^2) beta^2 = -D/(k^2 - D + 1) (B.29) =
    (B.30) with the corrected denominator (ERRATUM: printed -2 Theta_y - 2 Theta_x Theta_y - K^2, the
    square missing); possible for Theta_x < Theta_y (D < 0).  At that root the characteristic polynomial
    (B.31) has the real root lambda = -k beta omega (substituting gives
    k beta omega^3 (D alpha^2 + beta^2 + k^2 beta^2) = 0), stable, and all of spec(A_S) is stable
    (Routh-Hurwitz with D < 0): case 1 stays stabilisable (Sec. 3.2.3 (ii)) but is not controllable there.

    Checked on spinlin (hover, linearize, reduced_tests, pbh) for vehicles built to sit on the root:
    the hover's beta satisfies (B.29) (|D + beta^2 (k^2 - D + 1)| <= 1e-6), so beta^2 equals the corrected
    root (1e-6 relative); det C of spinlin's (A_S^B, B_S^B) vanishes (<= 1e-9 of its Hadamard bound; off the
    root it is (B.28) to 1e-8); U_s(lambda) (39) is rank deficient at exactly one eigenvalue of A_S (rel sigma
    <= 1e-12; observed ~5e-18) while the others stay > 1e-3; every eigenvalue of spinlin's A_S has Re < 0;
    PBH on the reduced 11-state pair reports exactly one uncontrollable mode, at -k beta omega (1e-8
    relative to omega), simple and flagged stable (Re lambda < 0), every other mode controllable: verdict
    stabilisable, not controllable.  Off the root (l 10 % larger) and at the printed (B.30)'s root the pair
    is controllable (every U_s sigma >= 1e-6; observed >= 1.4e-6), which also shows the printed root wrong."""
    root = _B30_root(Tx, Ty, K)
    assert 0 < root < 1
    for label, beta2, l_factor in (("root", root, 1.0), ("off", root, 1.1),
                                   ("printed", _B30_printed_root(Tx, Ty, K), 1.0)):
        p = _case1_with_beta2(Tx, Ty, K, kap, f, beta2)
        p["l"] *= l_factor
        v, h, q = _case1_quantities(p)
        red = linearize(v, h, reduced=True)
        rt = reduced_tests(red)
        rep = pbh(red.A, red.B)
        sig = np.array([s for _, s in rt.Us])
        R_BC = h.R_CB.T
        A_B, B_B = R_BC @ red.A_S @ R_BC.T, R_BC @ red.B_S
        C = np.column_stack([B_B, A_B @ B_B, A_B @ A_B @ B_B])  # (B.24) of spinlin's pair
        al, be, k, D, w = q["alpha"], q["beta"], q["k"], q["D"], q["w"]
        B28 = k * be**5 * al**2 * w**9 / f**3 * (D * al**2 + be**2 + k**2 * be**2)
        if label != "root":
            assert sig.min() >= 1e-6 and rep.controllable, (label, sig)
            assert np.linalg.det(C) == pytest.approx(B28, rel=1e-8, abs=1e-12 * hadamard(C))
            continue
        assert abs(D + be**2 * (k**2 - D + 1)) <= 1e-6  # (B.29) on spinlin's hover
        assert be**2 == pytest.approx(root, rel=1e-6)
        assert abs(np.linalg.det(C)) <= 1e-9 * hadamard(C)  # (B.28) = 0
        assert np.all(np.linalg.eigvals(red.A_S).real < 0)  # (B.31) Routh-Hurwitz, D < 0
        assert np.sum(sig <= 1e-12) == 1 and np.sort(sig)[1] > 1e-3, sig
        lam = -k * be * w
        assert not rep.controllable and rep.stabilizable
        assert len(rep.uncontrollable) == 1 and abs(rep.uncontrollable[0] - lam) <= 1e-8 * w, rep.uncontrollable
        assert rep.offending == ()
        (mode,) = [m for m in rep.modes if not m.controllable]
        assert mode.stable and mode.multiplicity == 1 and mode.eigenvalue.real < 0
        assert all(m.controllable for m in rep.modes if m is not mode)
        (bad,) = [l for l, s in rt.Us if s <= 1e-12]
        assert abs(bad - lam) <= 1e-8 * w


# The flat plate Theta_x = Theta_y (Zhang2019 Sec. 3.2.3 after case 1: I = diag(Theta, Theta, 2 Theta), e.g. the
# Maneuverable Piccolissimo): D = 0, so (B.29) would need beta^2 (k^2 + 1) = 0 -- never -- and (B.28) is
# k beta^7 alpha^2 omega^9 (1 + k^2) / f^3 != 0: controllable.  With D = 0, (B.31) factors as
# (lambda^2 + beta^2 omega^2)(lambda + 2 k beta omega): the nutation of the axisymmetric plate is undamped
# (eigenvalues +-i beta omega of A_S, on the imaginary axis) and must be reached by the thrust.
FLAT_PLATES = [dict(Theta_x=10**-3.25, Theta_y=10**-3.25, l=0.25, K=10**-3.75, kappa=0.01171875, f_bar=1.0),
               dict(Theta_x=2e-3, Theta_y=2e-3, l=0.15, K=7e-5, kappa=0.016, f_bar=2.1),
               dict(Theta_x=6e-4, Theta_y=6e-4, l=0.05, K=2e-4, kappa=0.03, f_bar=4.0)]


@st.composite
def flat_plate_params(draw):
    """Case 1 with Theta_x = Theta_y (monospinner size, as case1_params)."""
    p = draw(case1_params())
    p["Theta_y"] = p["Theta_x"]
    return p


def _require(ok: bool) -> None:
    """Fixed cases: a case in the ambiguous cluster band is a broken test case, not a skip."""
    assert ok, "flat-plate case too close to pbh's cluster threshold"


def _check_flat_plate(p, require=_require):
    v, h, q = _case1_quantities(p)
    assert v.inertia[2, 2] == 2 * v.inertia[0, 0] == 2 * v.inertia[1, 1]  # diag(Theta, Theta, 2 Theta)
    np.testing.assert_allclose(h.omega_B, case1_hover_B7(p), rtol=1e-9, atol=1e-9 * q["w"])
    al, be, k, w, f = q["alpha"], q["beta"], q["k"], q["w"], q["f"]
    assert q["D"] == 0.0
    red = linearize(v, h, reduced=True)
    # spec(A_S) = {+-i beta omega, -2 k beta omega}: (B.31) with D = 0, on spinlin's A_S
    eig = np.linalg.eigvals(red.A_S)
    expect = np.array([1j * be * w, -1j * be * w, -2 * k * be * w])
    for lam in expect:
        assert np.min(np.abs(eig - lam)) <= 1e-8 * w, (eig, expect)
    # (B.28) with D = 0 on spinlin's (A_S^B, B_S^B): nonzero, to 1e-8
    R_BC = h.R_CB.T
    A_B, B_B = R_BC @ red.A_S @ R_BC.T, R_BC @ red.B_S
    C = np.column_stack([B_B, A_B @ B_B, A_B @ A_B @ B_B])
    B28 = k * be**7 * al**2 * w**9 * (1 + k**2) / f**3
    assert np.linalg.det(C) == pytest.approx(B28, rel=1e-8, abs=1e-12 * hadamard(C))
    assert abs(B28) > 1e-6 * hadamard(C)
    # spinlin: every U_s, U_0, U_i full rank; the reduced pair controllable, the +-i beta omega modes
    # controllable but not stable (on the imaginary axis: spinlin must not count them as stable)
    rt = reduced_tests(red)
    assert min(s for _, s in rt.Us) > 1e-6 and rt.U0_sigma > 1e-6 and rt.Ui_sigma > 1e-6
    rep = pbh(red.A, red.B)
    assert rep.controllable and rep.stabilizable and rep.uncontrollable == ()
    # pbh lumps eigenvalues closer than cluster_tol |A| (1e-4) into one mode: when beta ~ 1 the nutation pair
    # +-i beta omega meets the triple +-i omega_bar of the hover circle (e.g. the draw Theta = 10^-2.375,
    # l = 0.05, K = 10^-4.52, kappa = 0.0234, f = 1: beta omega = 27.7184, omega = 27.7217, |A| = 33.1), and the
    # mode is then that cluster (multiplicity 1 + 3); it must still be controllable and not stable.
    sep = abs(be * w - w) / (1e-4 * np.linalg.norm(red.A, 2))  # in units of the cluster tolerance
    require(not 0.5 < sep < 2.0)  # too close to the cluster threshold to say whether pbh lumps them
    lumped = sep <= 0.5
    sep *= 1e-4 * np.linalg.norm(red.A, 2)
    for sgn in (+1, -1):
        (m,) = find_mode(rep, sgn * 1j * be * w, red.A, rel=max(1e-6, 2 * sep / np.linalg.norm(red.A, 2)) if lumped
                         else 1e-6)
        assert m.controllable and not m.stable and m.multiplicity == (4 if lumped else 1)
    r, ok = ctrb_rank(red.A, red.B)
    assert not ok or r == red.n_states  # (rank trusted only with a clear gap)
    return rep


@pytest.mark.parametrize("p", FLAT_PLATES, ids=["hover-regression", "monospinner-size", "small-heavy"])
def test_case1_flat_plate_controllable(p):
    """Zhang2019 Sec. 3.2.3 flat plate (Theta_x = Theta_y, comment above): spinlin's reduced pair is
    controllable, its A_S has the undamped nutation +-i beta omega and -2 k beta omega of (B.31) with D = 0
    (1e-8 omega), det C = (B.28) with D = 0 (1e-8), PBH flags +-i beta omega controllable and not stable."""
    rep = _check_flat_plate(p)
    assert rep.margin_decades >= 2.0  # verdict >= 2 decades from the 1e-9 threshold


@settings(max_examples=40, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(p=flat_plate_params())
def test_theorem_case1_flat_plate(p):
    """The same checks over random flat plates (Theta_x = Theta_y drawn as in case1_params)."""
    _check_flat_plate(p, require=assume)


@st.composite
def case2_params(draw):
    """Case 2 (I = diag(Phi, Theta, Theta), K_d = diag(J, K, K), r_P = (l, 0, 0)); Phi <= 2 Theta."""
    Th = draw(_logu(5e-4, 5e-3))
    return dict(Phi=Th * draw(st.floats(0.1, 2.0)), Theta=Th, l=draw(st.floats(0.02, 0.25)),
                J=draw(_logu(1e-5, 3e-4)), K=draw(_logu(1e-5, 3e-4)), kappa=draw(st.floats(0.005, 0.03)),
                f_bar=draw(st.floats(0.5, 5.0)))


@HYP
@given(p=case2_params())
def test_theorem_case2_never_stabilisable(p):
    """Zhang2019 Sec. 3.2.3 case 2 / App. B2 (iii): the reduced pair is never stabilisable; the
    offending modes are +-omega_bar i (1e-8 relative) and det U_i = 0 (B.46) (rel sigma <= 1e-12).
    Closed forms (1e-9 of norms): p_bar = 0; (B.43)-(B.44); B_S^C = (0, 0, k omega^2/f) (B.45);
    A_S^C (B.42), with r_1, r_2, r_3 the first row of R^BC (B.35)."""
    v = case2(**p)
    h = solve_hover(v, guess=case2_hover(p))
    w, f = h.omega_bar, p["f_bar"]
    np.testing.assert_allclose(h.omega_B, case2_hover(p), rtol=1e-9, atol=1e-9 * w)
    assert h.residual <= 1e-10 and h.thrust == pytest.approx(f, rel=1e-9)
    Phi, Th, l, J, K, kap = (p[k] for k in ("Phi", "Theta", "l", "J", "K", "kappa"))
    assert abs(h.omega_B[0]) <= 1e-9 * w  # (B.32): p_bar = 0
    red = linearize(v, h, reduced=True)
    rep = pbh(red.A, red.B)
    assert not rep.stabilizable
    off = np.array(rep.offending, dtype=complex)
    for sgn in (+1, -1):
        assert np.min(np.abs(off - sgn * 1j * w)) <= 1e-8 * w
    assert np.all(np.abs(off.real) <= 1e-8 * w)  # only the imaginary-axis pair offends
    U0, Ui = U0_U1_by_hand(red)
    assert rel_sigma_min(Ui) <= 1e-12  # (B.46)
    k, j, c = K / Th, J / Phi, (Phi - Th) / Th
    R = h.R_CB.T  # R^BC (B.35)
    r1, r2, r3, r6, r9 = R[0, 0], R[0, 1], R[0, 2], R[1, 2], R[2, 2]
    assert abs(r3) <= 1e-12 and abs(R[2, 1]) <= 1e-12  # (B.39) r_3 = 0, (B.40) r_8 = 0
    assert -l / Th == pytest.approx(k * r6 * w**2 / f, rel=1e-9)  # (B.43)
    assert kap / Th == pytest.approx(k * r9 * w**2 / f, rel=1e-9)  # (B.44)
    B45 = np.array([0.0, 0.0, k * w**2 / f])
    np.testing.assert_allclose(red.B_S, B45, rtol=0, atol=1e-9 * B45[2])
    A42 = w * np.array([[-k + c * r1 * r2 + r1**2 * (k - j), r2**2 * c + r1 * r2 * (k - j), r2 * r3 * c],
                        [-r1**2 * c + r1 * r2 * (k - j), -k - c * r1 * r2 + r2**2 * (k - j), r1 * r3 * c],
                        [0.0, 0.0, -2 * k]])
    np.testing.assert_allclose(red.A_S, A42, rtol=0, atol=1e-9 * np.abs(A42).max())


@st.composite
def case3_params(draw):
    """Case 3 (r_P = 0, I = diag(Theta_x, Theta_y, Theta_z) with the triangle inequality)."""
    a = draw(_logu(5e-4, 5e-3))
    b = draw(_logu(5e-4, 5e-3))
    c = draw(st.floats(max(abs(a - b), 1e-4) * 1.001, (a + b) * 0.999))
    return dict(Theta_x=a, Theta_y=b, Theta_z=c, K_xx=draw(_logu(1e-5, 3e-4)), K_yy=draw(_logu(1e-5, 3e-4)),
                K_zz=draw(_logu(1e-5, 3e-4)), kappa=draw(st.floats(0.005, 0.03)), f_bar=draw(st.floats(0.5, 5.0)))


@HYP
@given(p=case3_params())
def test_theorem_case3_uncontrollable(p):
    """Zhang2019 Sec. 3.2.3 case 3 / App. B3 (iv): about (0, 0, sqrt(kappa f/K_zz)) the reduced pair is
    uncontrollable (and not stabilisable): +-omega_bar i uncontrollable (1e-8 relative), det U_i = 0.
    (B.50) with the ERRATA A_S^B[3, 3] = -2 k_z omega; R^BC = I (1e-12); ctrb rank 3 (closed form)."""
    v = case3(**p)
    h = solve_hover(v, guess=case3_hover(p))
    w = h.omega_bar
    np.testing.assert_allclose(h.omega_B, case3_hover(p), rtol=1e-9, atol=1e-9 * w)
    assert h.residual <= 1e-10
    np.testing.assert_allclose(h.R_CB, np.eye(3), rtol=0, atol=1e-12)
    red = linearize(v, h, reduced=True)
    rep = pbh(red.A, red.B)
    assert not rep.controllable and not rep.stabilizable
    unc = np.array(rep.uncontrollable, dtype=complex)
    for sgn in (+1, -1):
        assert np.min(np.abs(unc - sgn * 1j * w)) <= 1e-8 * w
    _, Ui = U0_U1_by_hand(red)
    assert rel_sigma_min(Ui) <= 1e-12
    Tx, Ty, Tz = p["Theta_x"], p["Theta_y"], p["Theta_z"]
    A50 = np.array([[-p["K_xx"] / Tx * w, (Ty - Tz) / Tx * w, 0],
                    [(Tz - Tx) / Ty * w, -p["K_yy"] / Ty * w, 0],
                    [0, 0, -2 * p["K_zz"] / Tz * w]])  # ERRATA: printed -k_z omega
    np.testing.assert_allclose(red.A_S, A50, rtol=0, atol=1e-9 * np.abs(A50).max())
    np.testing.assert_allclose(red.B_S, [0, 0, p["kappa"] / Tz], rtol=1e-9, atol=1e-12)
    r, ok = ctrb_rank(red.A, red.B)
    assert ok and r == 3


@pytest.mark.parametrize("factory,p,closed_form", [
    (case1, dict(Theta_x=10**-3.25, Theta_y=10**-3.25, l=0.25, K=10**-3.75, kappa=0.01171875, f_bar=1.0), case1_hover_B7),
    (case2, dict(Phi=1e-3, Theta=3e-3, l=0.2, J=8e-5, K=8e-5, kappa=0.005, f_bar=2.1), case2_hover),
], ids=["case1", "case2"])
def test_solve_hover_finds_special_case_hovers(factory, p, closed_form):
    """SPEC §3: NoHoverSolution only when no solution exists.  The closed forms (B.7 corrected;
    B.32-B.34) are equilibria (checked: Newton from them converges); solve_hover without a guess must
    find them (1e-9 relative).  Regression test: both vehicles (found by the Hypothesis draws above)
    made solve_hover at commit b6788e8 raise NoHoverSolution (24 starts at |omega| ~ sqrt(kappa m g/K_z),
    10-40x below the hover rate, spin axis ~80-90 deg from n_P)."""
    v = factory(**p)
    w0 = closed_form(p)
    assert np.allclose(solve_hover(v, guess=w0).omega_B, w0, rtol=1e-9, atol=1e-9 * np.linalg.norm(w0))
    np.testing.assert_allclose(solve_hover(v).omega_B, w0, rtol=1e-9, atol=1e-9 * np.linalg.norm(w0))
