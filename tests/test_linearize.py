"""Linearisation about the relaxed hover (Zhang2019 (21)-(34), (42)-(43), (46), (56); SPEC §1, §2.1, §4).

What is checked, and against what (never against values produced by the code under test):

(a) the block structure of Zhang2019 (34), entry by entry, with the expected blocks built
    here by hand from the hover solution (omega_bar, s_bar^C, v_bar^C, n_P^C, m) and with
    A_S^C, B_S^C from an independent implementation of Euler's equation (2) (SPEC §2, written
    below from the text of the spec) differentiated by central differences;
(b) the complex-step Jacobian of ``cl_vector_field(params, hover, x, u, motor)`` against central differences;
(c) linear against nonlinear: the E-frame model integrated with ``solve_ivp`` (DOP853, tight
    tolerances; cross-checked with a hand-written RK4) and converted with ``to_cl`` differs from
    the linear model by a second-order term;
(d) the monospinner motor-augmented reduced ``A_c`` against the independent values of SPEC §2.1
    and, as documentation, against the published Zhang2019 (56);
(e) ``discretize`` against ``scipy.linalg.expm`` of the augmented matrix (Zhang2019 (46)).

ERRATA / convention (Zhang2019 (34)): the gravity block of the velocity rows is printed as
``-[g^E x]``.  With SPEC §1's ``g^E = (0, 0, -9.81)`` the numerical matrix of Zhang2019 (56)
shows ``+9.81`` at (v_x, theta) and ``-9.81`` at (v_y, phi), i.e. the block is ``+[g^E x]``
(equivalently ``-[g x]`` with ``g = +9.81 e_z``, the magnitude-up reading of the paper's
Appendix A (A.12), which writes ``||g||``).  ``test_block_structure_34`` verifies the ``+[g^E x]``
form numerically and that it reproduces the signs of (56).
"""

from __future__ import annotations

import numpy as np

from spinlin.data.published import ZHANG2019_A_C, ZHANG2019_EIG
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp
from scipy.optimize import linear_sum_assignment

from spinlin.model.catalogue import bernardes2023, monospinner
from spinlin.model.dynamics import ModelParams, state_derivative
from spinlin.analysis.frames import from_cl, hover_state, to_cl, wrap_angle
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.linearize import cl_vector_field, discretize, linearize

G = 9.81  # SPEC §1: g^E = (0, 0, -9.81) m/s^2
G_E = np.array([0.0, 0.0, -G])


# --------------------------------------------------------------------------- helpers (independent)
def skew(a) -> np.ndarray:
    """[a x] written out here (independent of spinlin.model.rotations.skew)."""
    a = np.asarray(a, dtype=float)
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def euler_rhs(v, w_B: np.ndarray, F_B: np.ndarray) -> np.ndarray:
    """d omega^B/dt from SPEC §2 / Zhang2019 (2), written independently of spinlin.model.dynamics.

    ``(I_B + I_P(a)) w' = r_P x F + kappa F + tau_d - w x h``, ``h = I_B w + I_P w_PE``,
    ``I_P w_PE = I_Pd (1 - a a^T) w + I_Pz (w_PE . a) a`` (transverse propeller rates are the
    body's), ``w_PE . a = -sqrt(f/k_f)`` ("inertial") or ``w . a - sqrt(f/k_f)`` ("relative"),
    left-handed rotor (body torque ``+kappa F``), motor acceleration ``I_Pz Omega'`` neglected.
    Only the options used by the catalogue vehicles tested here (gyro "full", left-handed).
    """
    assert v.gyro == "full" and v.handedness == "left"
    f = np.linalg.norm(F_B)
    a = F_B / f
    P = np.outer(a, a)
    I_tot = v.inertia + v.I_Pd * (np.eye(3) - P) + v.I_Pz * P
    rotor = np.sqrt(f / v.k_f)
    axial = -rotor if v.thrust_speed == "inertial" else w_B @ a - rotor
    h = v.inertia @ w_B + v.I_Pd * (np.eye(3) - P) @ w_B + v.I_Pz * axial * a
    if v.drag_model == "norm":
        tau_d = -np.linalg.norm(w_B) * v.K_d * w_B
    else:  # Zhang2019 (41)
        tau_d = np.array([0.0, 0.0, -v.K_d[2] * w_B[2] * abs(w_B[2])])
    tau = np.cross(v.r_P, F_B) + v.kappa * F_B + tau_d - np.cross(w_B, h)
    return np.linalg.solve(I_tot, tau)


def independent_AS_BS(v, h, step=1e-6):
    """A_S^C, B_S^C by central differences of :func:`euler_rhs`, rotated to C with R^CB.

    Fixed-axis input: delta f_P (B_S^C has shape (3,)); swashplateless: delta F^C (shape (3, 3)).
    """
    R = h.R_CB
    w0 = h.omega_B
    F0 = h.thrust * (R.T @ h.n_P_C)
    A_B = np.zeros((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = step
        A_B[:, j] = (euler_rhs(v, w0 + e, F0) - euler_rhs(v, w0 - e, F0)) / (2 * step)
    A_S = R @ A_B @ R.T
    if v.kind == "fixed-axis":
        n_B = v.n_P
        B_B = (euler_rhs(v, w0, F0 + step * n_B) - euler_rhs(v, w0, F0 - step * n_B)) / (2 * step)
        return A_S, R @ B_B
    B_S = np.zeros((3, 3))
    for j in range(3):
        e_C = np.zeros(3)
        e_C[j] = step
        d_B = R.T @ e_C
        B_S[:, j] = R @ ((euler_rhs(v, w0, F0 + d_B) - euler_rhs(v, w0, F0 - d_B)) / (2 * step))
    return A_S, B_S


@pytest.fixture(scope="module")
def vehicles():
    out = {}
    for v in (monospinner(), bernardes2023()):
        out[v.name] = (v, solve_hover(v))
    return out


@pytest.fixture(scope="module", params=["monospinner", "bernardes2023"])
def vh(request, vehicles):
    return vehicles[request.param]


#: (vehicle, motor state) combinations; the motor state exists for fixed-axis vehicles only (SPEC §1)
MODEL_CASES = [("monospinner", False), ("monospinner", True), ("bernardes2023", False)]


S_, V_, ANG, W_ = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)


# --------------------------------------------------------------------------- (a) structure of (34)
def test_block_structure_34(vh):
    """Zhang2019 (34): every 3x3 block of A and every 3x1 (3x3) block of B, entry by entry."""
    v, h = vh
    lm = linearize(v, h)
    A, B = lm.A, lm.B
    assert lm.states == ("s_x", "s_y", "s_z", "v_x", "v_y", "v_z", "phi", "theta", "psi", "p", "q", "r")  # (32)
    wbar, m = h.omega_bar, v.mass
    # hover quantities used below satisfy (25)-(26) (checked by hand, rel 1e-12)
    f, nx = h.thrust, h.n_P_C[0]
    np.testing.assert_allclose(h.s_C, [-f * nx / (wbar**2 * m), 0, 0], rtol=1e-12, atol=1e-15)  # (26)
    np.testing.assert_allclose(h.v_C, [0, -f * nx / (wbar * m), 0], rtol=1e-12, atol=1e-15)  # (25)
    assert abs(h.n_P_C[1]) <= 1e-14  # (14): thrust axis has no C-y component

    W = skew([0.0, 0.0, wbar])  # [omega_bar_CE^C x], omega_bar^C = (0, 0, omega_bar) (27)
    I3, Z = np.eye(3), np.zeros((3, 3))
    A_S_ind, B_S_ind = independent_AS_BS(v, h)
    expected = [
        (S_, S_, -W), (S_, V_, I3), (S_, ANG, Z), (S_, W_, skew(h.s_C)),          # (21)
        (V_, S_, Z), (V_, V_, -W), (V_, ANG, +skew(G_E)), (V_, W_, skew(h.v_C)),  # (23); ERRATA: +[g^E x]
        (ANG, S_, Z), (ANG, V_, Z), (ANG, ANG, -W), (ANG, W_, I3),                # (31)
        (W_, S_, Z), (W_, V_, Z), (W_, ANG, Z),                                   # (2): rates only
    ]
    scale = np.abs(A).max()
    for r, c, blk in expected:
        # complex step is exact: these blocks agree to rounding (abs 1e-12 |A|_max)
        np.testing.assert_allclose(A[r, c], blk, rtol=0, atol=1e-12 * scale, err_msg=f"block rows {r} cols {c}")
    # A_S^C against the independent Euler equation (central differences: rel 1e-7 of |A_S|)
    np.testing.assert_allclose(A[W_, W_], A_S_ind, rtol=0, atol=1e-7 * np.abs(A_S_ind).max())
    # B = (0, n_P^C / m, 0, B_S^C)  (34); swashplateless input delta F^C: (0, I/m, 0, B_S^C)
    n_in = B.shape[1]
    B_v = (h.n_P_C / m)[:, None] if v.kind == "fixed-axis" else np.eye(3) / m
    B_S_exp = B_S_ind[:, None] if v.kind == "fixed-axis" else B_S_ind
    np.testing.assert_allclose(B[S_], np.zeros((3, n_in)), rtol=0, atol=1e-12 * np.abs(B).max())
    np.testing.assert_allclose(B[V_], B_v, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(B[ANG], np.zeros((3, n_in)), rtol=0, atol=1e-12 * np.abs(B).max())
    np.testing.assert_allclose(B[W_], B_S_exp, rtol=0, atol=1e-7 * np.abs(B_S_exp).max())
    # ERRATA/convention record: the gravity entries are +9.81 at (v_x, theta) and -9.81 at (v_y, phi),
    # as printed in (56); (34)'s "-[g^E x]" gives these only when read with g = +9.81 e_z.
    assert A[lm.index("v_x"), lm.index("theta")] == pytest.approx(+G, rel=1e-12)
    assert A[lm.index("v_y"), lm.index("phi")] == pytest.approx(-G, rel=1e-12)
    np.testing.assert_allclose(A[V_, ANG], -skew([0.0, 0.0, +G]), rtol=0, atol=1e-12 * scale)  # (34) so read
    # Zhang2019 Sec. 3.2.1: the 3rd (s_z) and 9th (psi) columns of A vanish
    assert np.all(np.abs(A[:, [2, 8]]) <= 1e-14 * scale)


def test_reduced_and_motor_models_are_submatrices(vh):
    """Zhang2019 (36): the reduced model deletes the psi row/column; (43): the motor column equals B/ tau."""
    v, h = vh
    full = linearize(v, h)
    red = linearize(v, h, reduced=True)
    keep = [i for i in range(12) if i != 8]
    np.testing.assert_array_equal(red.A, full.A[np.ix_(keep, keep)])
    np.testing.assert_array_equal(red.B, full.B[keep])
    # (36): psi does not feed back into the other states (its column is zero)
    assert np.all(full.A[:, 8] == 0.0)
    if v.kind == "fixed-axis":
        mot = linearize(v, h, reduced=True, motor=True)
        assert mot.states[-1] == "f_P" and mot.inputs == ("f_com",)
        n = red.n_states
        np.testing.assert_allclose(mot.A[:n, :n], red.A, rtol=0, atol=1e-12 * np.abs(red.A).max())
        np.testing.assert_allclose(mot.A[:n, n], red.B[:, 0], rtol=1e-12, atol=1e-15)  # f_P enters as u did
        assert mot.A[n, n] == pytest.approx(-1.0 / v.tau_mot, rel=1e-12)  # (42)
        np.testing.assert_allclose(mot.B[:, 0], np.r_[np.zeros(n), 1.0 / v.tau_mot], rtol=1e-12, atol=0)


# --------------------------------------------------------------------------- (b) complex step vs central differences
def _cd_jacobian(params, h, x0, u0, motor, step=1e-6):
    n, m = x0.size, u0.size
    J = np.zeros((n, n + m))
    for j in range(n + m):
        e = np.zeros(n + m)
        e[j] = step
        fp = cl_vector_field(params, h, x0 + e[:n], u0 + e[n:], motor=motor)
        fm = cl_vector_field(params, h, x0 - e[:n], u0 - e[n:], motor=motor)
        J[:, j] = (fp - fm) / (2 * step)
    return J


def _cs_jacobian(params, h, x0, u0, motor, step=1e-30):
    n, m = x0.size, u0.size
    E = 1j * step * np.eye(n + m)
    d = cl_vector_field(params, h, x0[None, :] + E[:, :n], u0[None, :] + E[:, n:], motor=motor)
    return d.imag.T / step


@pytest.mark.parametrize("name,motor", MODEL_CASES)
def test_complex_step_matches_central_differences(vehicles, name, motor, rng):
    """SPEC §4: Jacobians exact (complex step), checked against central differences (<= 1e-6 relative).

    At the hover (x = 0: the A, B of :func:`linearize`) and at a random off-hover point (seeded),
    which checks that ``cl_vector_field`` is complex-safe away from the equilibrium too.
    Tolerance: |J_cs - J_cd| <= 1e-6 |J_cd| + 1e-8 |J|_max entrywise (central-difference
    truncation h^2 ~ 1e-12 and rounding eps/h ~ 1e-10 relative).
    """
    v, h = vehicles[name]
    params = ModelParams.from_vehicle(v)
    n = 13 if motor else 12
    m = v.n_inputs
    lm = linearize(v, h, motor=motor)
    for x0, u0 in [(np.zeros(n), np.zeros(m)), (1e-2 * rng.normal(size=n), 1e-2 * rng.normal(size=m))]:
        J_cd = _cd_jacobian(params, h, x0, u0, motor)
        J_cs = _cs_jacobian(params, h, x0, u0, motor)
        tol = 1e-6 * np.abs(J_cd) + 1e-8 * np.abs(J_cd).max()
        assert np.all(np.abs(J_cs - J_cd) <= tol), np.abs(J_cs - J_cd).max()
        if not x0.any():
            np.testing.assert_allclose(np.hstack([lm.A, lm.B]), J_cs, rtol=0, atol=1e-14 * np.abs(J_cs).max())


def test_hover_is_equilibrium_of_cl_field(vh):
    """Zhang2019 (27): the relaxed hover is an equilibrium of (21), (23), (31), (2) in C/L coordinates."""
    v, h = vh
    params = ModelParams.from_vehicle(v)
    f0 = cl_vector_field(params, h, np.zeros(12), np.zeros(v.n_inputs))
    assert np.abs(f0).max() <= 1e-9  # [SI units]; hover residual tolerance of solve_hover is 1e-10 rad/s^2


# --------------------------------------------------------------------------- (c) linear vs nonlinear
def _simulate_E(v, h, X0, t_eval, rtol=1e-12):
    """E-frame nonlinear model (dynamics.state_derivative), batch of initial states, constant hover input."""
    params = ModelParams.from_vehicle(v)
    nb = X0.shape[0]
    if v.kind == "fixed-axis":
        u = np.full((nb, 1), h.thrust)
    else:
        u = np.tile(h.thrust * (h.R_CB.T @ h.n_P_C), (nb, 1))  # thrust vector in B at hover
    sol = solve_ivp(lambda t, y: state_derivative(params, y.reshape(nb, 14), u).ravel(),
                    (t_eval[0], t_eval[-1]), X0.ravel(), method="DOP853", rtol=rtol, atol=1e-15, t_eval=t_eval)
    assert sol.success
    return sol.y.T.reshape(len(t_eval), nb, 14)


def _rk4_E(v, h, X0, dt, n_steps):
    """Classical RK4 written here (fixed step), with the quaternion re-normalised each step."""
    params = ModelParams.from_vehicle(v)
    nb = X0.shape[0]
    u = np.full((nb, 1), h.thrust) if v.kind == "fixed-axis" else np.tile(h.thrust * (h.R_CB.T @ h.n_P_C), (nb, 1))
    f = lambda x: state_derivative(params, x, u)  # noqa: E731
    x = X0.copy()
    for _ in range(n_steps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[:, 6:10] /= np.linalg.norm(x[:, 6:10], axis=1, keepdims=True)
    return x


def test_rk4_and_dop853_agree(mono, mono_hover):
    """The integrator used in the linear-vs-nonlinear test: hand-written RK4 (dt 1e-4 s) and DOP853
    (rtol 1e-12) agree to 1e-11 in every C/L coordinate after 0.2 s (perturbation 1e-4)."""
    v, h = mono, mono_hover
    d = np.random.default_rng(7).normal(size=12)
    X0 = from_cl(h, 1e-4 * d / np.linalg.norm(d), 0.0)[None, :]
    T = 0.2
    x_rk = to_cl(h, _rk4_E(v, h, X0, 1e-4, 2000), T)
    x_dp = to_cl(h, _simulate_E(v, h, X0, np.array([0.0, T]))[-1], T)
    assert np.abs(x_rk - x_dp).max() <= 1e-11


def _lin_vs_nonlin(v, h, motor, sizes, seed, psi0=0.0, T=2.0):
    lm = linearize(v, h, motor=motor)
    n = lm.n_states
    d = np.random.default_rng(seed).normal(size=n)
    d /= np.linalg.norm(d)
    ts = np.linspace(0.0, T, 201)
    Phi = np.array([scipy.linalg.expm(lm.A * t) for t in ts])
    if psi0 == "straddle-pi":
        # yaw offset chosen so that the predicted yaw of the largest perturbation crosses +pi mid-run
        psi_lin = (Phi @ (sizes[0] * d))[:, 8]
        psi0 = np.pi - 0.5 * (psi_lin.min() + psi_lin.max())
    base = np.zeros(n)
    base[8] = psi0  # a yaw offset is an exact relative equilibrium (psi column of A is zero)
    X0 = np.stack([from_cl(h, base + s * d, 0.0) for s in sizes] + [hover_state(h, 0.0)])
    Y = _simulate_E(v, h, X0, ts)
    cl = to_cl(h, Y, ts[:, None])[..., :n]  # (T, batch, n); psi wrapped to (-pi, pi]
    errs, lin_max = [], []
    for i, s in enumerate(sizes):
        lin = base + Phi @ (s * d)
        e = cl[:, i, :] - lin
        e[:, 8] = wrap_angle(e[:, 8])  # yaw difference taken modulo 2 pi
        errs.append(np.abs(e).max())
        lin_max.append(np.abs(lin - base).max())
    drift = np.abs(cl[:, -1, :]).max()  # unperturbed hover (no yaw offset) in C/L coordinates
    return np.array(errs), np.array(lin_max), drift, cl


@pytest.mark.parametrize("name,motor", MODEL_CASES)
def test_linear_vs_nonlinear_second_order(vehicles, name, motor):
    """Zhang2019 (33): x' = A x + B u approximates the nonlinear model to second order.

    Random direction (seeded), |delta x| = 1e-4 and 5e-5, constant input at hover, 2 s.
    Asserted: (i) the unperturbed hover stays an equilibrium in C/L (<= 1e-10);
    (ii) the error ratio e(delta)/e(delta/2) is 4 within 5 % (second order);
    (iii) e(delta) <= C delta^2 with C = 10 (mixed SI units; observed ~4.3);
    (iv) the error is <= 1e-3 of the linear response itself.
    The 12-state model includes the yaw psi (difference wrapped modulo 2 pi).
    """
    v, h = vehicles[name]
    sizes = (1e-4, 5e-5)
    errs, lin_max, drift, _ = _lin_vs_nonlin(v, h, motor, sizes, seed=11)
    assert drift <= 1e-10
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.05)
    assert errs[0] <= 10.0 * sizes[0] ** 2
    assert np.all(errs <= 1e-3 * lin_max)


def test_linear_vs_nonlinear_yaw_wrapping(mono, mono_hover):
    """Same as above about a yaw offset psi0 ~ pi (an equilibrium by yaw symmetry, (36)), chosen so
    that the yaw crosses +-pi during the run (to_cl wraps it): the wrapped difference is still second order."""
    v, h = mono, mono_hover
    sizes = (1e-4, 5e-5)
    errs, lin_max, _, cl = _lin_vs_nonlin(v, h, False, sizes, seed=11, psi0="straddle-pi")
    psi_raw = cl[:, 0, 8]
    assert psi_raw.max() > 3.14 and psi_raw.min() < -3.14  # it did wrap
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.05)
    assert errs[0] <= 10.0 * sizes[0] ** 2


# --------------------------------------------------------------------------- (d) monospinner A_c: SPEC §2.1 and (56)
#: SPEC §2.1, independent implementation (not this code).
SPEC_A_S = np.array([[-3.717, -16.735, 1.508], [19.916, 0.443, 10.905], [-0.098, -6.781, -0.521]])
SPEC_B_S = np.array([-9.130, -66.041, 3.153])
SPEC_EIGS = np.array([0, 0, 25.66j, 25.66j, 25.66j, -25.66j, -25.66j, -25.66j,
                      -1.114 + 20.068j, -1.114 - 20.068j, -1.568, -13.333])

#: Zhang2019 (56) and its printed eigenvalues (states (58)), typed once in spinlin.data.published.
PUBLISHED_56 = ZHANG2019_A_C
PUBLISHED_EIGS = ZHANG2019_EIG


def _match(a, b):
    """Optimal pairing of two eigenvalue lists (Hungarian); returns |a_i - b_pi(i)|."""
    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    r, c = linear_sum_assignment(cost)
    return cost[r, c]


@pytest.fixture(scope="module")
def mono_Ac():
    v = monospinner()
    return linearize(v, solve_hover(v), reduced=True, motor=True)


def test_monospinner_Ac_matches_spec(mono_Ac):
    """SPEC §2.1 independent values of A_S^C, B_S^C (1e-3 relative, plus 6e-4 absolute for the
    three printed decimals) and the eigenvalues of A_c (1e-3 relative to max|lambda|)."""
    Ac = mono_Ac
    assert Ac.states == ("s_x", "s_y", "s_z", "v_x", "v_y", "v_z", "phi", "theta", "p", "q", "r", "f_P")  # (58)
    np.testing.assert_allclose(Ac.A_S, SPEC_A_S, rtol=1e-3, atol=6e-4)
    np.testing.assert_allclose(Ac.B_S, SPEC_B_S, rtol=1e-3, atol=6e-4)
    np.testing.assert_allclose(Ac.B_S, Ac.A[8:11, 11], rtol=0, atol=0)  # (43): B_S^C is the f_P column
    eig = np.linalg.eigvals(Ac.A)
    # triple +-25.66i are Jordan-coupled (numerical splitting ~ eps^(1/3) |A| ~ 1e-4): well inside 1e-3
    assert _match(eig, SPEC_EIGS).max() <= 1e-3 * np.abs(SPEC_EIGS).max()
    assert np.all(eig.real <= 1e-6)  # no unstable open-loop mode; the marginal ones are 0 and +-omega_bar i


def test_monospinner_Ac_vs_published_56(mono_Ac, capsys):
    """Documentation (SPEC §2.1): the published (56) differs from the identified model by up to 0.31
    in single entries of A_S^C (the paper's drag/propeller data are unknown); asserted <= 0.35."""
    A = mono_Ac.A
    diff = np.abs(A - PUBLISHED_56)
    with capsys.disabled():
        print("\nZhang2019 (56) vs spinlin (rows p, q, r | cols p, q, r, f_P):")
        for i in range(8, 11):
            print("  published", np.array2string(PUBLISHED_56[i, 8:], precision=3),
                  " spinlin", np.array2string(A[i, 8:], precision=3),
                  " |diff|", np.array2string(diff[i, 8:], precision=3))
    assert diff.max() <= 0.35
    i, j = np.unravel_index(diff.argmax(), diff.shape)
    assert (i, j) == (8, 8) and diff[i, j] == pytest.approx(0.31, abs=0.01)  # (p, p): -3.41 vs -3.717
    # everything outside A_S^C / B_S^C agrees to the printed precision (2 decimals, 3 for 0.004)
    mask = np.ones_like(diff, dtype=bool)
    mask[8:11, 8:12] = False
    assert diff[mask].max() <= 0.015  # 25.65 printed vs 25.664
    # published eigenvalue list vs ours: equal to within 0.25 (largest: -0.9 vs -1.114 real part)
    eig = np.unique(np.round(np.linalg.eigvals(A), 6))
    assert _match(PUBLISHED_EIGS, eig).max() <= 0.25


def test_doc_zhang2019_56_is_self_consistent():
    """Documents the paper; checks no spinlin code (only the data typed in spinlin.data.published).
    The eigenvalues of the printed (56) equal the printed eigenvalue list to its precision (0.06;
    -0.861 +- 20.02i, -1.579, +-25.65i, -13.33 vs -0.9 +- 20.0i, -1.6, +-25.6i, -13.3)."""
    eig56 = np.unique(np.round(np.linalg.eigvals(PUBLISHED_56), 6))
    assert _match(PUBLISHED_EIGS, eig56).max() <= 0.06


# --------------------------------------------------------------------------- (e) ZOH discretisation
@pytest.mark.parametrize("dt", [1e-3, 1e-2])
@pytest.mark.parametrize("which", ["mono_motor", "bern_full"])
def test_discretize_equals_expm(which, dt, mono, mono_hover, bern, bern_hover):
    """Zhang2019 (46): ZOH, [[A_d, B_d], [0, I]] = expm([[A, B], [0, 0]] dt), to 1e-12."""
    lm = (linearize(mono, mono_hover, reduced=True, motor=True) if which == "mono_motor"
          else linearize(bern, bern_hover))
    n, m = lm.B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = lm.A, lm.B
    E = scipy.linalg.expm(M * dt)
    d = discretize(lm, dt)
    assert d.dt == dt and d.states == lm.states and d.inputs == lm.inputs
    np.testing.assert_allclose(d.A, E[:n, :n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.B, E[:n, n:], rtol=0, atol=1e-12 * max(1.0, np.abs(E[:n, n:]).max()))


def test_discretize_rejects_bad_input(mono, mono_hover):
    """(46) needs dt > 0 and a continuous model (ValueError naming the problem)."""
    lm = linearize(mono, mono_hover, reduced=True)
    for bad in (0.0, -1e-3):
        with pytest.raises(ValueError, match="dt"):
            discretize(lm, bad)
    with pytest.raises(ValueError, match="discrete"):
        discretize(discretize(lm, 1e-3), 1e-3)
