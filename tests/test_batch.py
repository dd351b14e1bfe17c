"""spinlin.analysis.batch.pipeline: the vectorised pipeline equals the per-vehicle library path.

Reference for every quantity is the library (``solve_hover``, ``linearize``, ``pbh``,
``control.lqr``) run vehicle by vehicle on the same seeded batch of perturbed monospinners
(principal moments, mass and drag each scaled by an independent factor in [0.9, 1.1], principal
axes turned by at most 0.02 rad: :func:`spinlin.studies.perturb.perturb_vehicles`).

Tolerances (relative unless stated):

- hover, Zhang2019 (11)-(12) and derived (25)-(27): 1e-10 (both paths run the same damped
  Newton to |d omega/dt| <= 1e-10; only rounding differs);
- A, B of Zhang2019 (34) [reduced (36), motor-augmented (43)]: 1e-10 of max|A| resp. max|B|
  (same complex-step construction);
- PBH verdicts, Zhang2019 Sec. 3.2.1: equal; margins 1e-6 relative where > 1e-12;
- LQR gain of Zhang2019 Sec. 4: |K - K_control|_F <= 1e-9 |K_control|_F (hand-written batched
  CARE vs ``control.lqr`` -> ``scipy.linalg.solve_continuous_are``).
"""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg

from spinlin.analysis.batch import pipeline as batch
from spinlin.model.catalogue import CATALOGUE, bernardes2023, monospinner
from spinlin.analysis.controllability import pbh
from spinlin.model.dynamics import ModelParams
from spinlin.errors import NoHoverSolution
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.linearize import cl_vector_field, linearize
from spinlin.analysis.lqr import lqr_for_vehicle, zhang_costs
from spinlin.studies.perturb import perturb_vehicles

N_VEH = 20
SEED = 20190611
HOVER_RTOL = 1e-10
AB_RTOL = 1e-10
K_RTOL = 1e-9


def _perturbed(v, rng, n, rel=0.1, **kw):
    """``n`` copies of ``v`` with principal moments, mass and drag scaled by factors in [1 - rel, 1 + rel]."""
    return perturb_vehicles(v, n, rel, rng, **kw)


@pytest.fixture(scope="module")
def fleet():
    return _perturbed(monospinner(), np.random.default_rng(SEED), N_VEH)


@pytest.fixture(scope="module")
def library(fleet):
    """Per-vehicle library path (design model = reduced + motor state, Zhang2019 (43))."""
    out = []
    for v in fleet:
        h = solve_hover(v)
        m = linearize(v, h, reduced=True, motor=True)
        Q, R = zhang_costs(m)
        K, S, E = control.lqr(m.A, m.B, Q, R)
        out.append(dict(hover=h, model=m, pbh=pbh(m.A, m.B), K=np.asarray(K), S=np.asarray(S), E=np.asarray(E), Q=Q, R=R))
    return out


@pytest.fixture(scope="module")
def batched(fleet):
    params = ModelParams.from_vehicles(fleet)
    hov = batch.solve_hover_batch(fleet)
    A, B = batch.linearize_batch(params, hov, reduced=True, motor=True)
    Q, R = batch.zhang_costs_batch(batch.state_names(reduced=True, motor=True), 1)
    return dict(params=params, hover=hov, A=A, B=B, pbh=batch.pbh_batch(A, B), lqr=batch.lqr_batch(A, B, Q, R), Q=Q, R=R)


def _rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300)


# ------------------------------------------------------------------ hover, Zhang2019 (11)-(12)
def test_hover_batch_equals_solve_hover_zhang2019_eq11_12(fleet, library, batched):
    hov = batched["hover"]
    assert hov.ok.all() and len(hov) == N_VEH
    for i, ref in enumerate(lib["hover"] for lib in library):
        for name in ("omega_B", "R_CB", "n_a_B", "n_P_C", "s_C", "v_C"):
            assert _rel(getattr(hov, name)[i], getattr(ref, name)) <= HOVER_RTOL, (i, name)
        for name in ("thrust", "omega_bar", "rotor_speed", "thrust_fraction"):
            assert abs(getattr(hov, name)[i] - getattr(ref, name)) <= HOVER_RTOL * abs(getattr(ref, name)), (i, name)
        assert hov.residual[i] <= 1e-10
        assert bool(hov.degenerate_c_frame[i]) == ref.degenerate_c_frame
        # member access gives back a HoverSolution
        h_i = hov[i]
        assert _rel(h_i.omega_B, ref.omega_B) <= HOVER_RTOL and h_i.vehicle_name == fleet[i].name


def test_hover_arrays_feed_cl_vector_field_directly(batched):
    """HoverArrays has HoverSolution's attribute names: at the hover (x = 0, u = 0) the C/L vector
    field of Zhang2019 (21), (23), (31), (2) vanishes for every member."""
    hov, params = batched["hover"], batched["params"]
    d = cl_vector_field(params, hov, np.zeros((N_VEH, 13)), np.zeros((N_VEH, 1)), motor=True)
    assert d.shape == (N_VEH, 13)
    assert np.max(np.abs(d)) <= 1e-9  # [SI units of the state derivatives]; hover residual is <= 1e-10 rad/s^2


def test_hover_batch_guess_and_catalogue():
    """Every catalogue vehicle alone (incl. the degenerate upright C-frame of bernardes2023 and the
    case-2 vehicle whose hover needs the multi-start search) matches solve_hover; a guess is used."""
    for name, make in CATALOGUE.items():
        v = make()
        ref = solve_hover(v)
        hov = batch.solve_hover_batch([v])
        assert hov.ok[0], name
        assert _rel(hov.omega_B[0], ref.omega_B) <= HOVER_RTOL, name
        assert _rel(hov.R_CB[0], ref.R_CB) <= HOVER_RTOL, name
        assert bool(hov.degenerate_c_frame[0]) == ref.degenerate_c_frame, name
    v = monospinner()
    ref = solve_hover(v)
    hov = batch.solve_hover_batch([v, v], guess=ref.omega_B * 1.05)
    assert _rel(hov.omega_B[1], ref.omega_B) <= HOVER_RTOL


# ------------------------------------------------------------------ A, B: Zhang2019 (34)
def test_linearize_batch_equals_linearize_zhang2019_eq34(library, batched):
    for i, lib in enumerate(library):
        m = lib["model"]
        assert np.max(np.abs(batched["A"][i] - m.A)) <= AB_RTOL * np.max(np.abs(m.A)), i
        assert np.max(np.abs(batched["B"][i] - m.B)) <= AB_RTOL * np.max(np.abs(m.B)), i


@pytest.mark.parametrize("reduced,motor", [(False, False), (True, False), (False, True)])
def test_linearize_batch_other_models(fleet, batched, reduced, motor):
    A, B = batch.linearize_batch(batched["params"], batched["hover"], reduced=reduced, motor=motor)
    for i in range(0, N_VEH, 7):
        m = linearize(fleet[i], batched["hover"][i], reduced=reduced, motor=motor)
        assert A.shape[1:] == m.A.shape and B.shape[1:] == m.B.shape
        assert np.max(np.abs(A[i] - m.A)) <= AB_RTOL * np.max(np.abs(m.A))
        assert np.max(np.abs(B[i] - m.B)) <= AB_RTOL * np.max(np.abs(m.B))
        assert batch.state_names(reduced, motor) == m.states


def test_linearize_batch_swashplateless():
    """Three thrust-vector inputs (SPEC §4) and the degenerate C-frame of an upright spin."""
    fl = _perturbed(bernardes2023(), np.random.default_rng(SEED + 1), 4, tilt=0.0)  # axes kept: upright spin
    hov = batch.solve_hover_batch(fl)
    A, B = batch.linearize_batch(ModelParams.from_vehicles(fl), hov, reduced=True)
    assert B.shape == (4, 11, 3)
    for i, v in enumerate(fl):
        m = linearize(v, solve_hover(v), reduced=True)
        assert np.max(np.abs(A[i] - m.A)) <= AB_RTOL * np.max(np.abs(m.A))
        assert np.max(np.abs(B[i] - m.B)) <= AB_RTOL * np.max(np.abs(m.B))


# ------------------------------------------------------------------ PBH: Zhang2019 Sec. 3.2.1
def test_pbh_batch_equals_pbh_on_fleet(fleet, library, batched):
    rep = batched["pbh"]
    for i, lib in enumerate(library):
        r = lib["pbh"]
        assert rep.controllable[i] == r.controllable and rep.stabilizable[i] == r.stabilizable
        assert abs(rep.margin[i] - r.margin) <= 1e-6 * r.margin
        assert int(np.count_nonzero(rep.multiplicity[i])) == len(r.modes)
        assert sorted(rep.multiplicity[i][rep.multiplicity[i] > 0]) == sorted(md.multiplicity for md in r.modes)
    # full 12-state model: never stabilisable (Zhang2019 Sec. 3.2.2)
    A, B = batch.linearize_batch(batched["params"], batched["hover"])
    full = batch.pbh_batch(A, B)
    assert not full.stabilizable.any() and not full.controllable.any()
    for i in (0, 9):
        r = pbh(A[i], B[i])
        assert full.controllable[i] == r.controllable and full.stabilizable[i] == r.stabilizable


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_pbh_batch_verdicts_on_catalogue(name):
    """The batched balancing (gebal transcription) gives scipy's scales and pbh's verdicts."""
    v = CATALOGUE[name]()
    h = solve_hover(v)
    variants = [(False, False), (True, False)] + ([(False, True), (True, True)] if v.tau_mot > 0 else [])
    for reduced, motor in variants:
        m = linearize(v, h, reduced=reduced, motor=motor)
        r = pbh(m.A, m.B)
        rb = batch.pbh_batch(m.A[None], m.B[None])
        assert (rb.controllable[0], rb.stabilizable[0]) == (r.controllable, r.stabilizable), (name, reduced, motor)
        if r.margin > 1e-12:
            assert abs(rb.margin[0] - r.margin) <= 1e-6 * r.margin
        n, k = m.B.shape
        M = np.zeros((n + k, n + k))
        M[:n, :n], M[:n, n:] = m.A, m.B  # the system matrix balanced by controllability._balance
        _, (scale, _) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
        np.testing.assert_array_equal(batch.balance_batch(M[None])[0], scale)


def test_balance_batch_random_matrices():
    rng = np.random.default_rng(SEED + 2)
    A = rng.standard_normal((50, 7, 7)) * 10.0 ** rng.integers(-4, 5, (50, 7, 1)) * 10.0 ** rng.integers(-4, 5, (50, 1, 7))
    D = batch.balance_batch(A)
    for k in range(50):
        _, (scale, _) = scipy.linalg.matrix_balance(A[k], permute=False, separate=True)
        np.testing.assert_array_equal(D[k], scale)


# ------------------------------------------------------------------ LQR: Zhang2019 Sec. 4
@pytest.mark.parametrize("method", ["sda", "eig"])
def test_lqr_batch_equals_control_lqr_zhang2019_sec4(library, batched, method):
    """Both batched CARE solvers (doubling; Hamiltonian eigenvectors + Newton-Kleinman) vs control.lqr."""
    res = batched["lqr"] if method == "sda" else batch.lqr_batch(batched["A"], batched["B"], batched["Q"], batched["R"],
                                                                 method="eig")
    assert res.ok.all() and (res.method == method).all()
    for i, lib in enumerate(library):
        assert _rel(res.K[i], lib["K"]) <= K_RTOL, i
        assert _rel(res.S[i], lib["S"]) <= K_RTOL, i
        E = np.sort_complex(res.closed_loop_eigenvalues[i])
        assert np.max(np.abs(E - np.sort_complex(lib["E"]))) <= 1e-8 * np.max(np.abs(lib["E"]))
    np.testing.assert_array_equal(batched["Q"], library[0]["Q"])


def test_lqr_batch_closed_form_integrator():
    """x' = u, cost q x^2 + r u^2: S = sqrt(q r), K = sqrt(q / r) (exact)."""
    q = np.array([0.5, 1.0, 7.0])
    A = np.zeros((3, 1, 1))
    B = np.ones((3, 1, 1))
    for method in ("sda", "eig"):
        res = batch.lqr_batch(A, B, q[:, None, None], np.eye(1), method=method)
        np.testing.assert_allclose(res.S[:, 0, 0], np.sqrt(q), rtol=1e-13)
        np.testing.assert_allclose(res.K[:, 0, 0], np.sqrt(q), rtol=1e-13)
        np.testing.assert_allclose(res.closed_loop_eigenvalues[:, 0], -np.sqrt(q), rtol=1e-13)


def test_lqr_batch_refuses_unstabilisable_pair(batched):
    """Full 12-state model (uncontrollable +-omega_bar i modes): no stabilising solution -> NaN, ok False."""
    A, B = batch.linearize_batch(batched["params"], batched["hover"], motor=True)
    Q, R = batch.zhang_costs_batch(batch.state_names(motor=True))
    res = batch.lqr_batch(A[:3], B[:3], Q, R)
    assert not res.ok.any() and np.isnan(res.K).all() and (res.method == "").all()
    # mixed batch (same dimensions): design pairs + the full 12-state pair without motor state
    A12, B12 = batch.linearize_batch(batched["params"], batched["hover"])
    A_mix = np.concatenate([batched["A"][:2], A12[:1]])
    B_mix = np.concatenate([batched["B"][:2], B12[:1]])
    mix = batch.lqr_batch(A_mix, B_mix, batched["Q"], batched["R"])
    assert mix.ok.tolist() == [True, True, False]
    np.testing.assert_allclose(mix.K[:2], batched["lqr"].K[:2], rtol=1e-12, atol=0)
    assert np.isnan(mix.K[2]).all()


def test_design_batch_equals_lqr_for_vehicle(fleet):
    d = batch.design_batch(fleet[:5])
    assert d.ok.all() and d.states == lqr_for_vehicle(fleet[0]).model.states
    for i in range(5):
        assert _rel(d.K[i], lqr_for_vehicle(fleet[i]).K) <= K_RTOL


# ------------------------------------------------------------------ failures and validation
def test_member_without_hover_is_flagged_not_raised(fleet, batched):
    """The nominal monospinner without drag (K_d = 0) has no relaxed hover (solve_hover's full
    multi-start search fails; the batch searches the same start set)."""
    bad = monospinner().replace(name="no-drag", K_d=[0.0, 0.0, 0.0])
    with pytest.raises(NoHoverSolution):
        solve_hover(bad)
    vs = list(fleet[:6])
    vs[3] = bad
    d = batch.design_batch(vs)
    assert d.hovers.ok.tolist() == [True, True, True, False, True, True]
    assert d.ok.tolist() == [True, True, True, False, True, True]
    for name in ("omega_B", "thrust", "R_CB", "s_C", "v_C", "n_P_C", "omega_bar"):
        assert np.isnan(getattr(d.hovers, name)[3]).all(), name  # NaN, never zeros
    assert np.isnan(d.A[3]).all() and np.isnan(d.B[3]).all() and np.isnan(d.K[3]).all()
    assert not d.pbh.valid[3] and not d.pbh.stabilizable[3] and np.isnan(d.pbh.margin[3])
    with pytest.raises(NoHoverSolution):
        d.hovers[3]
    good = [0, 1, 2, 4, 5]
    for i in good:  # the others are unaffected
        assert _rel(d.K[i], batched["lqr"].K[i]) <= 1e-12
        assert _rel(d.hovers.omega_B[i], batched["hover"].omega_B[i]) <= 1e-14


def test_validation_errors(fleet, batched):
    with pytest.raises(ValueError, match="at least one"):
        batch.solve_hover_batch([])
    with pytest.raises(ValueError, match="kind"):
        batch.solve_hover_batch([monospinner(), bernardes2023()])
    with pytest.raises(ValueError, match="guess"):
        batch.solve_hover_batch(fleet[:2], guess=np.ones(4))
    with pytest.raises(ValueError, match="motor"):
        bv = [bernardes2023()]
        batch.linearize_batch(ModelParams.from_vehicles(bv), batch.solve_hover_batch(bv), motor=True)
    with pytest.raises(ValueError, match="batch"):
        batch.linearize_batch(ModelParams.from_vehicles(fleet[:2]), batched["hover"])
    with pytest.raises(ValueError, match="A must have shape"):
        batch.pbh_batch(np.zeros((3, 4)), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="B must have shape"):
        batch.pbh_batch(np.zeros((2, 4, 4)), np.zeros((2, 3, 1)))
    A, B = batched["A"][:2], batched["B"][:2]
    Q, R = batched["Q"], batched["R"]
    with pytest.raises(ValueError, match="Q must have shape"):
        batch.lqr_batch(A, B, Q[:-1, :-1], R)
    with pytest.raises(ValueError, match="positive definite"):
        batch.lqr_batch(A, B, Q, -R)
    with pytest.raises(ValueError, match="symmetric"):
        batch.lqr_batch(A, B, Q + np.triu(np.ones_like(Q), 1), R)


def test_pbh_batch_clusters_like_pbh_in_any_basis(mono, mono_hover):
    """Defaults follow controllability.pbh; after an orthogonal change of basis (which splits the
    defective +-omega_bar i triple by ~eps^(1/3)) both group the eigenvalues identically."""
    m = linearize(mono, mono_hover)
    rng = np.random.default_rng(SEED + 3)
    T = np.linalg.qr(rng.standard_normal((12, 12)))[0]
    A = np.stack([m.A, T @ m.A @ T.T])
    B = np.stack([m.B, T @ m.B])
    rb = batch.pbh_batch(A, B)
    for k in range(2):
        r = pbh(A[k], B[k])
        assert (rb.controllable[k], rb.stabilizable[k]) == (r.controllable, r.stabilizable)
        assert sorted(rb.multiplicity[k][rb.multiplicity[k] > 0]) == sorted(md.multiplicity for md in r.modes)
