"""Relaxed hover (SPEC §3; Zhang2019 (9)-(12), (24)-(27), App. B; Bernardes2023 (32)-(33))."""

import math

import numpy as np
import pytest
from scipy.optimize import fsolve

from spinlin.model.catalogue import bernardes2023, case1, case3, monospinner
from spinlin.errors import NoHoverSolution
from spinlin.analysis.hover import solve_hover

G = 9.81


def euler_residual(v, w):
    """d omega/dt at body rates ``w`` with the hover thrust (11), written here from Zhang2019 (2)-(7).

    Independent of spinlin.model.dynamics / spinlin.analysis.hover.  Fixed axis (or alpha = 0) ``n_P = e_z``, gyro
    "full": ``w_PE^B = (p, q, -sqrt(f/k_f))`` ("inertial", Zhang2019 (3)-(5)) or
    ``(p, q, r - sqrt(f/k_f))`` ("relative", Bernardes2023 (24)); ``I_P = diag(I_Pd, I_Pd, I_Pz)``;
    left side ``(I_B + I_P) w'`` (SPEC §2: ``I_P w'_PE ~ I_P w'``).
    """
    assert np.array_equal(v.n_P, [0.0, 0.0, 1.0]) and v.gyro == "full" and v.handedness == "left"
    w = np.asarray(w, dtype=float)
    f = v.mass * G * np.linalg.norm(w) / w[2]  # Zhang2019 (11)
    Om = math.sqrt(f / v.k_f)
    w_PE = np.array([w[0], w[1], -Om if v.thrust_speed == "inertial" else w[2] - Om])
    I_P = np.diag([v.I_Pd, v.I_Pd, v.I_Pz])
    F = np.array([0.0, 0.0, f])
    if v.drag_model == "norm":
        tau_d = -np.linalg.norm(w) * v.K_d * w  # Zhang2019 (7)
    else:
        tau_d = np.array([0.0, 0.0, -v.K_d[2] * w[2] * abs(w[2])])  # Zhang2019 (41)
    tau = np.cross(v.r_P, F) + v.kappa * F + tau_d - np.cross(w, v.inertia @ w + I_P @ w_PE)
    return np.linalg.solve(v.inertia + I_P, tau)


def _close(actual, expected, rtol, scale):
    """|a - e| <= rtol |e| entry-wise, or <= rtol * scale for (near-)zero expected entries."""
    actual, expected = np.atleast_1d(actual), np.atleast_1d(expected)
    tol = np.where(np.abs(expected) > 0, rtol * np.abs(expected), rtol * scale)
    assert np.all(np.abs(actual - expected) <= tol), (actual, expected)


# ----------------------------------------------------------------------------- monospinner
def test_monospinner_hover_spec_values(mono, mono_hover):
    # SPEC §2.1 (independent implementation of Zhang2019 (9)-(12), (25)-(27) with the identified
    # parameters): omega_B = (6.616, -2.029, 24.713) rad/s, f = 2.1190 N, n_P^C = (-0.2697, 0, 0.9630),
    # s_x^C = 4.17 mm, v_y^C = 0.107 m/s.  Tolerance 1e-3 relative (1e-3 * scale for zero entries).
    h = mono_hover
    _close(h.omega_B, [6.616, -2.029, 24.713], 1e-3, 24.713)
    _close(h.thrust, 2.1190, 1e-3, 2.119)
    _close(h.n_P_C, [-0.2697, 0.0, 0.9630], 1e-3, 1.0)
    _close(h.s_C, [4.17e-3, 0.0, 0.0], 1e-3, 4.17e-3)
    _close(h.v_C, [0.0, 0.107, 0.0], 1e-3, 0.107)
    # Zhang2019 (11) by hand: f = m g |w| / (n_P . w)
    w = h.omega_B
    assert abs(h.thrust - 0.208 * 9.81 * math.sqrt(w @ w) / w[2]) <= 1e-12 * h.thrust
    # Zhang2019 (25)-(26): circle of radius -f n_x^C/(m w^2) travelled at speed -f n_x^C/(m w)
    wbar = math.sqrt(w @ w)
    assert abs(h.s_C[0] - (-h.thrust * h.n_P_C[0] / (0.208 * wbar**2))) <= 1e-12
    assert abs(h.v_C[1] - (-h.thrust * h.n_P_C[0] / (0.208 * wbar))) <= 1e-12
    # SPEC §2.1: hover thrust ~75 % of f_max = 2.12/0.75 N
    assert abs(h.thrust / (2.12 / 0.75) - 0.7496) <= 1e-3


def test_monospinner_residual_independent(mono, mono_hover):
    # Zhang2019 (12): all derivatives zero; checked with the independent residual above (<= 1e-10 rad/s^2).
    assert np.linalg.norm(euler_residual(mono, mono_hover.omega_B)) <= 1e-10
    assert mono_hover.residual <= 1e-10


def test_c_frame_conventions(mono_hover, bern_hover):
    # SPEC §1 / Zhang2019 (13)-(14): z_C = n_a = w/|w|, R^CB orthonormal (rows = C axes in B),
    # n_P^C has no y-component and n_P,x^C <= 0.  Tolerance 1e-14.
    for h, n_P in [(mono_hover, np.array([0.0, 0.0, 1.0])), (bern_hover, np.array([0.0, 0.0, 1.0]))]:
        R = h.R_CB
        np.testing.assert_allclose(R @ R.T, np.eye(3), rtol=0, atol=1e-14)
        assert abs(np.linalg.det(R) - 1.0) <= 1e-14
        np.testing.assert_allclose(R[2], h.omega_B / np.linalg.norm(h.omega_B), rtol=0, atol=1e-14)
        np.testing.assert_allclose(R @ n_P, h.n_P_C, rtol=0, atol=1e-14)
        assert abs(h.n_P_C[1]) <= 1e-14
        assert h.n_P_C[0] <= 1e-14
    # the monospinner is the non-degenerate case: n_P,x^C strictly negative (Zhang2019 (56) signs)
    assert mono_hover.n_P_C[0] < -0.2 and not mono_hover.degenerate_c_frame


# ----------------------------------------------------------------------------- bernardes2023
def test_bernardes_upright_spin(bern, bern_hover):
    # SPEC §2.1 / Bernardes2023 (32)-(33): upright spin w = (0, 0, 17.3335) rad/s, f = m g, where the
    # propeller torque k f balances the drag K_z w^2:  w = sqrt(kappa m g / K_z).
    m = 0.210018 + 0.200685 + 0.006719
    kappa = 1.08e-8 / 5.24e-6
    K_z = 1.08e-8 * (1.0 / 0.02 + 1.0) ** 2
    w_hand = math.sqrt(kappa * m * 9.81 / K_z)  # = sqrt(300.4523...) = 17.33350 rad/s
    assert abs(w_hand - 17.3335) <= 1e-4
    np.testing.assert_allclose(bern_hover.omega_B, [0.0, 0.0, w_hand], rtol=0, atol=1e-9 * w_hand)
    assert abs(bern_hover.omega_B[2] - 17.3335) <= 1e-3 * 17.3335  # SPEC value, 1e-3 relative
    assert abs(bern_hover.thrust - m * 9.81) <= 1e-12 * m * 9.81
    assert np.linalg.norm(euler_residual(bern, bern_hover.omega_B)) <= 1e-10
    # rotor speed relative to the body sqrt(m g / k_f) ~ 884.0 rad/s (SPEC §2.1 Omega_h)
    assert abs(bern_hover.rotor_speed - math.sqrt(m * 9.81 / 5.24e-6)) <= 1e-9 * 884.0
    assert abs(bern_hover.rotor_speed - 884.0) <= 0.1


# ----------------------------------------------------------------------------- case 1 (App. B1)
CASE1_SETS = [
    # Theta_x, Theta_y, l, K, kappa, f_bar
    (1.0e-3, 3.0e-3, 0.15, 7e-5, 0.016, 2.1),
    (2.0e-3, 2.5e-3, 0.10, 2e-4, 0.010, 3.0),
    (5.0e-4, 4.0e-3, 0.20, 5e-5, 0.025, 1.2),
    (1.5e-3, 1.0e-3, 0.05, 1e-4, 0.020, 2.5),  # Theta_x > Theta_y as well
]


def _case1_b4_b6(Tx, Ty, l, K, kappa, f, w):
    """Right-hand sides of Zhang2019 (B.4)-(B.6) (case 1 equilibrium conditions)."""
    p, q, r = w
    return np.array([q * r,
                     p * r - l / Ty * f,
                     (Tx - Ty) / (Tx + Ty) * p * q - K / (Tx + Ty) * r**2 + kappa / (Tx + Ty) * f])


@pytest.mark.parametrize("Tx, Ty, l, K, kappa, f", CASE1_SETS)
def test_case1_corrected_closed_form(Tx, Ty, l, K, kappa, f):
    # Zhang2019 App. B1 with the SPEC §4 erratum: r = sqrt(kappa f / K), p = (l/Theta_y) sqrt(K f / kappa),
    # q = 0.  Tolerance 1e-9 relative.
    v = case1(Theta_x=Tx, Theta_y=Ty, l=l, K=K, kappa=kappa, f_bar=f)
    h = solve_hover(v)
    r_bar = math.sqrt(kappa * f / K)
    p_bar = l / Ty * math.sqrt(K * f / kappa)
    np.testing.assert_allclose(h.omega_B, [p_bar, 0.0, r_bar], rtol=1e-9, atol=1e-9 * r_bar)
    assert abs(h.thrust - f) <= 1e-9 * f  # (11) with the factory's mass
    np.testing.assert_allclose(_case1_b4_b6(Tx, Ty, l, K, kappa, f, [p_bar, 0.0, r_bar]), 0.0, atol=1e-9)
    # ERRATA Zhang2019 (B.7): printed p = (l/Theta_y) sqrt(f/kappa), r = sqrt(kappa f) drop K; they
    # violate (B.6) by orders of magnitude for these (K != 1) parameters.
    r_printed = math.sqrt(kappa * f)
    p_printed = l / Ty * math.sqrt(f / kappa)
    bad = _case1_b4_b6(Tx, Ty, l, K, kappa, f, [p_printed, 0.0, r_printed])
    assert abs(bad[2]) > 1.0  # rad/s^2: (B.7) as printed is not an equilibrium
    assert abs(bad[1]) <= 1e-9 * l / Ty * f  # ... though it satisfies (B.5) (p r = l f / Theta_y)


# ----------------------------------------------------------------------------- case 3
@pytest.mark.parametrize("Tx, Ty, Tz, Kx, Ky, Kz, kappa, f", [
    (1.0e-3, 3.0e-3, 4.0e-3, 8e-5, 9e-5, 7e-5, 0.016, 2.1),
    (2.0e-3, 2.0e-3, 3.0e-3, 1e-4, 1e-4, 3e-5, 0.010, 4.0),
])
def test_case3_equilibrium(Tx, Ty, Tz, Kx, Ky, Kz, kappa, f):
    # Zhang2019 Sec. 3.2.3 case 3: r_P = 0, equilibrium (0, 0, sqrt(kappa f / K_zz)), f = m g.
    h = solve_hover(case3(Tx, Ty, Tz, Kx, Ky, Kz, kappa, f))
    r_bar = math.sqrt(kappa * f / Kz)
    np.testing.assert_allclose(h.omega_B, [0.0, 0.0, r_bar], rtol=0, atol=1e-9 * r_bar)
    assert abs(h.thrust - f) <= 1e-9 * f
    assert h.residual <= 1e-10


# ----------------------------------------------------------------------------- no solution
def test_no_hover_without_drag_and_offset():
    # Thrust through the CoM (r_P = 0) and no drag: the only torque is kappa f n_P, whose power
    # kappa f (n_P . w) is > 0 on the physical half space n_P . w > 0, while the gyroscopic term
    # w x h does no work: w . (I w') = kappa f (n_P . w) > 0, no steady rotation exists (Zhang2019 (12)).
    v = case3(1.0e-3, 3.0e-3, 4.0e-3, 8e-5, 9e-5, 7e-5, 0.016, 2.1).replace(K_d=[0.0, 0.0, 0.0])
    with pytest.raises(NoHoverSolution) as exc_info:
        solve_hover(v)
    assert isinstance(exc_info.value, ValueError) and exc_info.value.reason
    with pytest.raises(NoHoverSolution):
        solve_hover(v, all_solutions=True)


def test_no_hover_without_spin_torque():
    # kappa = 0 and r_P = 0: the thrust exerts no torque; with drag the power w . (I w') = -|w| w.K w < 0
    # for every w != 0, so only w = 0 is steady, where n_a = w/|w| (9) is undefined: no relaxed hover.
    v = case3(1.0e-3, 3.0e-3, 4.0e-3, 8e-5, 9e-5, 7e-5, 0.016, 2.1).replace(kappa=0.0)
    with pytest.raises(NoHoverSolution):
        solve_hover(v)


# ----------------------------------------------------------------------------- several solutions
# Monospinner geometry with a larger offset and other drag (found to have three relaxed hovers).
MULTI = dict(r_P=[0.083, -0.05, 0.0], K_d=[1.8e-4, 2.8e-4, 1.15e-5], kappa=0.033)


def test_all_solutions_distinct_and_valid():
    # SPEC §3: all distinct physical solutions (n_P . w > 0, f > 0), sorted by thrust; each satisfies
    # Zhang2019 (12) (independent residual, <= 1e-10 rad/s^2 relative to |w|^2) and (11).
    v = monospinner().replace(**MULTI)
    sols = solve_hover(v, all_solutions=True)
    assert len(sols) >= 2
    for s in sols:
        w = s.omega_B
        assert w[2] > 0 and s.thrust > 0
        assert np.linalg.norm(euler_residual(v, w)) <= 1e-10 * max(1.0, w @ w / 100.0)
        assert abs(s.thrust - v.mass * G * np.linalg.norm(w) / w[2]) <= 1e-12 * s.thrust
    for i in range(len(sols)):
        for j in range(i):
            assert np.linalg.norm(sols[i].omega_B - sols[j].omega_B) > 1e-3 * np.linalg.norm(sols[j].omega_B)
    assert all(a.thrust <= b.thrust for a, b in zip(sols, sols[1:]))
    # the default call returns one of them (the one reached from a spin about n_P)
    h = solve_hover(v)
    assert min(np.linalg.norm(h.omega_B - s.omega_B) for s in sols) <= 1e-9 * np.linalg.norm(h.omega_B)


def test_continuation_guess_returns_same_solution(mono, mono_hover):
    # SPEC §3 continuation: a guess near a solution returns that solution (1e-9 relative).
    rng = np.random.default_rng(3)
    h2 = solve_hover(mono, guess=mono_hover.omega_B * (1 + 0.02 * rng.normal(size=3)))
    np.testing.assert_allclose(h2.omega_B, mono_hover.omega_B, rtol=1e-9)
    # also for a non-default branch of a vehicle with several hovers
    v = monospinner().replace(**MULTI)
    sols = solve_hover(v, all_solutions=True)
    for s in sols:  # the higher-thrust branches exceed f_max: continuation is tested without the limit check
        hs = solve_hover(v, guess=s.omega_B * (1 + 0.01 * rng.normal(size=3)), check_limits=False)
        np.testing.assert_allclose(hs.omega_B, s.omega_B, rtol=1e-9)
    # continuation along a small design change stays on the branch
    v2 = mono.replace(kappa=mono.kappa * 1.01)
    h3 = solve_hover(v2, guess=mono_hover.omega_B)
    assert np.linalg.norm(euler_residual(v2, h3.omega_B)) <= 1e-10
    assert np.linalg.norm(h3.omega_B - mono_hover.omega_B) <= 0.05 * np.linalg.norm(mono_hover.omega_B)


def test_monospinner_all_solutions_includes_high_thrust_branch(mono):
    # SPEC §3: "return all distinct physical solutions (n_P . w > 0, f > 0)".  A second solution of
    # Zhang2019 (11)-(12) exists (found by an independent fsolve search, polished here):
    w2 = fsolve(lambda w: euler_residual(mono, w), [-10.4130549, -164.88658235, 24.35716369], xtol=1e-14)
    assert np.linalg.norm(euler_residual(mono, w2)) <= 1e-9
    assert w2[2] > 0 and mono.mass * G * np.linalg.norm(w2) / w2[2] > 0
    sols = solve_hover(mono, all_solutions=True)
    assert any(np.linalg.norm(s.omega_B - w2) <= 1e-6 * np.linalg.norm(w2) for s in sols)


# ----------------------------------------------------------------------------- thrust_speed option
# SPEC §2: which rotor speed enters f_P = k_f Omega^2.  "inertial" (Zhang2019 (3)-(5)): the rotor's
# inertial axial rate is w_PE . n_P = -sqrt(f/k_f) (left-handed), so relative to a body spinning at
# n_P . w it turns at sqrt(f/k_f) + n_P . w.  "relative" (Bernardes2023 (24)): the speed relative to the
# body is sqrt(f/k_f) itself.  The option also changes the propeller gyro term (euler_residual above).
@pytest.mark.parametrize("maker", [monospinner, bernardes2023])
def test_thrust_speed_changes_hover_rotor_speed(maker):
    # HoverSolution.rotor_speed = sqrt(f/k_f) + n_P . w ("inertial") or sqrt(f/k_f) ("relative"), 1e-12
    # relative; each hover solves its own mode's Zhang2019 (12) (independent residual, 1e-10 rad/s^2).
    v0 = maker()
    for mode in ("inertial", "relative"):
        v = v0.replace(thrust_speed=mode, gyro="full")
        h = solve_hover(v)
        base = math.sqrt(h.thrust / v.k_f)
        expected = base + (float(v.n_P @ h.omega_B) if mode == "inertial" else 0.0)
        assert abs(h.rotor_speed - expected) <= 1e-12 * expected, (mode, h.rotor_speed, expected)
        assert np.linalg.norm(euler_residual(v, h.omega_B)) <= 1e-10


def test_thrust_speed_changes_the_monospinner_hover(mono, mono_hover):
    # The propeller gyro term differs between the modes by w x (I_Pz (w . n_P) n_P) (SPEC §2), so the
    # monospinner hover moves: the inertial hover violates the "relative" equations by > 0.1 rad/s^2
    # (observed 0.52 rad/s^2, 5e9 x the 1e-10 solver tolerance) and
    # the two hovers differ by > 1e-4 |w| (observed 0.037 rad/s of 25.7 rad/s); the rotor speeds differ by
    # n_P . w to 0.1 % (observed 24.71 rad/s: 619.0 against 594.3 rad/s).
    rel = mono.replace(thrust_speed="relative")
    h_rel = solve_hover(rel)
    assert mono.thrust_speed == "inertial"
    assert np.linalg.norm(euler_residual(rel, mono_hover.omega_B)) > 0.1
    assert np.linalg.norm(h_rel.omega_B - mono_hover.omega_B) > 1e-4 * mono_hover.omega_bar
    d_rotor = mono_hover.rotor_speed - h_rel.rotor_speed
    assert abs(d_rotor - mono_hover.omega_B[2]) <= 1e-3 * mono_hover.omega_B[2]


def test_cli_hover_thrust_speed_flag(capsys, mono):
    # `spinlin hover monospinner --thrust-speed relative --json`: the JSON hover is the "relative" one
    # (independent residual 1e-10 rad/s^2), rotor_speed = sqrt(thrust/k_f) (1e-12), and the default
    # (inertial) run reports sqrt(thrust/k_f) + omega_B[2] (n_P = e_z).
    import json

    from spinlin import cli

    out = {}
    for flag in ([], ["--thrust-speed", "relative"], ["--thrust-speed", "inertial"]):
        assert cli.main(["hover", "monospinner", *flag, "--json"]) == 0
        out[tuple(flag)] = json.loads(capsys.readouterr().out)
    d_rel = out[("--thrust-speed", "relative")]
    w = np.array(d_rel["omega_B"])
    assert np.linalg.norm(euler_residual(mono.replace(thrust_speed="relative"), w)) <= 1e-10
    assert abs(d_rel["rotor_speed"] - math.sqrt(d_rel["thrust"] / mono.k_f)) <= 1e-12 * d_rel["rotor_speed"]
    for key in ((), ("--thrust-speed", "inertial")):
        d = out[key]
        expected = math.sqrt(d["thrust"] / mono.k_f) + d["omega_B"][2]
        assert abs(d["rotor_speed"] - expected) <= 1e-12 * expected
        assert np.linalg.norm(euler_residual(mono, np.array(d["omega_B"]))) <= 1e-10
    assert abs(out[()]["rotor_speed"] - d_rel["rotor_speed"]) > 20.0  # rad/s: the flag took effect


def test_rotor_speed_relative_to_body_right_handed(mono):
    # dynamics.py: rotor = s sqrt(f/k_f) with s = -1 (right-handed); "inertial": w_PE . a = -rotor, so the
    # rotor turns relative to the body at (w_PE - w) . a = sqrt(f/k_f) - w . a, whose magnitude is the
    # "rotor speed relative to the body" of HoverSolution (0.1 % tolerance).
    v = mono.replace(handedness="right")
    h = solve_hover(v)
    wa = float(v.n_P @ h.omega_B)
    assert wa > 1.0  # the right-handed hover still spins with n_P . w > 0 (observed 13.8 rad/s)
    expected = abs(math.sqrt(h.thrust / v.k_f) - wa)
    assert abs(h.rotor_speed - expected) <= 1e-3 * expected


# ------------------------------------------------------------------------------------- mirror symmetry
MIRRORS = [np.diag([-1.0, 1.0, 1.0]), np.diag([1.0, -1.0, 1.0]), np.diag([1.0, 1.0, -1.0])]


def _mirrored(v, M):
    """The mirror image of ``v`` through a body plane: positions and axes (vectors) x M, inertia M I M,
    propeller handedness swapped (a mirror turns a left-handed screw into a right-handed one)."""
    other = {"left": "right", "right": "left"}[v.handedness]
    return v.replace(r_P=M @ v.r_P, n_P=M @ v.n_P, inertia=M @ v.inertia @ M, handedness=other)


@pytest.mark.parametrize("maker", [monospinner, bernardes2023])
@pytest.mark.parametrize("k", range(3))
def test_mirror_image_hovers_with_mirrored_rates(maker, k):
    """Mirror symmetry of Zhang2019 (2)-(7) (a right-handed vehicle is the mirror image of a left-handed one):
    angular velocity is a pseudovector, so the mirror vehicle's relative equilibrium is omega' = det(M) M omega
    = -M omega at the same thrust f along M n_P; d omega/dt there is zero to rounding (1e-9 of the torque scale).
    With the handedness NOT swapped (a reflected body keeping a left-handed propeller) it is not an equilibrium.
    Seeded +-10 % perturbations of the principal moments make the vehicle generic (no accidental symmetry)."""
    from spinlin.model.dynamics import ModelParams, body_angular_acceleration

    rng = np.random.default_rng(100 + k)
    v = maker()
    lam, V = np.linalg.eigh(v.inertia)
    lam = lam * (1 + 0.1 * rng.uniform(-1, 1, 3))
    lam[2] = min(lam[2], 0.99 * (lam[0] + lam[1]))  # keep the triangle inequality of principal moments
    v = v.replace(inertia=V @ np.diag(lam) @ V.T)
    h = solve_hover(v)
    scale = float(np.linalg.norm(v.inertia @ h.omega_B) * h.omega_bar)  # |I w| |w| [N m], torque scale
    for M in MIRRORS:
        w = _mirrored(v, M)
        wm = -M @ h.omega_B
        acc = body_angular_acceleration(ModelParams.from_vehicle(w), wm, np.asarray(h.thrust), M @ v.n_P)
        assert np.linalg.norm(w.inertia @ acc) <= 1e-9 * scale, acc
        same_hand = w.replace(handedness=v.handedness)
        acc2 = body_angular_acceleration(ModelParams.from_vehicle(same_hand), wm, np.asarray(h.thrust), M @ v.n_P)
        assert np.linalg.norm(same_hand.inertia @ acc2) >= 1e-3 * scale


@pytest.mark.xfail(strict=True, reason="solver limitation: solve_hover searches only spins with n_P . omega > 0 "
                   "(Zhang2019 (11) with n_a = omega/|omega| up); the mirror image of a left-handed vehicle hovers "
                   "with omega pointing down (n_P . omega < 0) and is not found")
def test_solver_finds_the_mirror_image_hover(mono):
    h = solve_hover(mono)
    M = MIRRORS[1]
    sols = solve_hover(_mirrored(mono, M), all_solutions=True)
    assert any(np.allclose(s.omega_B, -M @ h.omega_B, rtol=1e-6) for s in sols)
