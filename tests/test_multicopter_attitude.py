"""Reduced-attitude model (27) and PBH verdicts of multicopters (SPEC-multicopter §4.4, §5.3, §7, §10;
Mueller2016 (27), (60)-(69)).
"""

import json
import math

import numpy as np
import pytest
from multicopter_helpers import catalogue_hover
from scipy.optimize import minimize_scalar

from spinlin import cli
from spinlin.analysis.controllability import pbh
from spinlin.analysis.linearize import linearize
from spinlin.analysis.multicopter_attitude import attitude_model, control_frame
from spinlin.errors import InputError
from spinlin.model.catalogue import get_vehicle, monospinner
from spinlin.model.multicopter import as_multicopter

G = 9.81
KF, KT, IP, L = 6.41e-6, 1.1e-7, 1.5e-5, 0.17
IXX, IZZ, KXX, KZZ = 2.7e-3, 5.2e-3, 0.7e-4, 1.4e-4


@pytest.fixture(scope="module")
def opposing():
    return attitude_model(*catalogue_hover("quadrotor-fail24"))


def test_two_opposing_entries_spec10(opposing):
    # SPEC-multicopter §10: a11 = -0.636, a12 = -15.83, a33 = -1.320, |B(4)| = 125.9 (half a unit of the last digit);
    # B(4) < 0 (errata §8.2: l (f3 - f1) in q'); (65): a13 = a23 = a31 = a32 = 0
    A, B = opposing.A, opposing.B
    assert abs(A[2, 2] - (-0.636)) <= 5e-4 and abs(A[3, 3] - (-0.636)) <= 5e-4
    assert abs(A[2, 3] - (-15.83)) <= 5e-3 and abs(A[3, 2] - 15.83) <= 5e-3
    assert abs(A[4, 4] - (-1.320)) <= 5e-4
    assert abs(abs(B[3, 0]) - 125.9) <= 0.05 and B[3, 0] < 0
    np.testing.assert_allclose(B[[0, 1, 2, 4], 0], 0, atol=1e-9)
    np.testing.assert_allclose(A[[2, 3, 4, 4], [4, 4, 2, 3]], 0, atol=1e-9)


def test_two_opposing_closed_forms_exact(opposing):
    # (60), (62)-(66) are exact in the full model with thrust inputs (SPEC-multicopter §5.3 "Checked"); the gyro term
    # of (64) uses the air-relative speed of (61); rows 1-2 of (27) with s |omega| = r_bar
    mg = 0.5 * G
    r = math.sqrt(KT * mg / (KF * KZZ))
    a11 = -KXX * r / IXX
    a12 = math.sqrt(2 * mg) * IP / (math.sqrt(KF) * IXX) + (IXX - IZZ) * r / IXX
    A_expected = np.array([[0, r, 0, -1, 0], [-r, 0, 1, 0, 0], [0, 0, a11, a12, 0], [0, 0, -a12, a11, 0],
                           [0, 0, 0, 0, -2 * KZZ * r / IZZ]])
    np.testing.assert_allclose(opposing.A, A_expected, rtol=0, atol=1e-9 * abs(a12))
    np.testing.assert_allclose(opposing.B[:, 0], [0, 0, 0, -2 * L / IXX, 0], rtol=0, atol=1e-9 * 2 * L / IXX)


def _spec_jacobians(v, hv):
    """J_omega and J_f of SPEC-multicopter §4.4 written out (independent of the complex-step code)."""
    w = hv.omega_B
    wn = np.linalg.norm(w)
    K = np.asarray(v.K_d)
    I = v.inertia
    z = np.array([0.0, 0.0, 1.0])
    sk = lambda a: np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])  # noqa: E731
    work = list(v.working)
    w_air = np.array([v.propellers[i].spin * hv.air_speeds[i] for i in work])  # signed air-relative speeds
    hbar = sum(v.propellers[i].I_P * wa for i, wa in zip(work, w_air)) * z
    Jw = np.linalg.solve(I, -wn * K - K @ np.outer(w, w) / wn - sk(w) @ I + sk(I @ w + hbar))
    cols = []
    for i, wa in zip(work, w_air):
        p = v.propellers[i]
        kfi = p.spin * p.kappa_f
        cols.append(np.linalg.solve(I, np.cross(p.position, z) - z * p.kappa_tau / kfi
                                    - np.cross(w, z) * p.I_P / (2 * kfi * abs(wa))))
    return Jw, np.array(cols).T


@pytest.mark.parametrize("name", ["quadrotor-fail4", "quadrotor-fail34", "quadrotor-fail234", "bispinner"])
def test_rate_block_equals_spec_jacobians(name):
    # SPEC-multicopter §4.4: [a_ij] = C^CB J_omega C^BC, B_alpha = C^CB J_f T, T = [I; -1^T] (one input if N = 1)
    v, hv = catalogue_hover(name)
    m = attitude_model(v, hv)
    Jw, Jf = _spec_jacobians(v, m.hover)
    R = control_frame(m.hover.n)
    nw = len(v.working)
    T = np.ones((1, 1)) if nw == 1 else np.vstack([np.eye(nw - 1), -np.ones((1, nw - 1))])
    np.testing.assert_allclose(m.A[2:, 2:], R @ Jw @ R.T, rtol=0, atol=1e-9 * np.abs(Jw).max())
    np.testing.assert_allclose(m.B[2:], R @ Jf @ T, rtol=0, atol=1e-9 * np.abs(Jf).max())
    np.testing.assert_allclose(R @ m.hover.n, [0, 0, 1], atol=1e-12)  # (21): n^C = z
    assert m.B.shape == (5, max(nw - 1, 1))


def test_pbh_verdicts_quadrotor_and_spinners():
    # SPEC-multicopter §5.2/§10: stabilisable in all five cases, controllable in all but two opposing (yaw rate
    # uncontrollable at a33 = -1.320); §7: every spinner's yaw-rate mode is uncontrollable -> stabilisable;
    # the bispinner is open-loop unstable
    verdicts = {}
    for name in ["quadrotor", "quadrotor-fail4", "quadrotor-fail24", "quadrotor-fail34", "quadrotor-fail234",
                 "quadspinner", "trispinner", "bispinner"]:
        m = linearize(*catalogue_hover(name), model="attitude")
        rep = pbh(m.A, m.B)
        verdicts[name] = (rep.controllable, rep.stabilizable)
        if not rep.controllable:
            (lam,) = rep.uncontrollable
            assert abs(lam.imag) < 1e-9 and abs(lam.real - m.A[4, 4]) < 1e-6 * abs(lam.real)  # the yaw-rate mode
        if name == "quadrotor-fail24":
            assert abs(rep.uncontrollable[0].real - (-1.320)) <= 5e-4
        if name == "bispinner":
            assert max(np.linalg.eigvals(m.A).real) > 1.0
    assert verdicts == {"quadrotor": (True, True), "quadrotor-fail4": (True, True),
                        "quadrotor-fail24": (False, True), "quadrotor-fail34": (True, True),
                        "quadrotor-fail234": (True, True), "quadspinner": (False, True),
                        "trispinner": (False, True), "bispinner": (False, True)}


def _min_sigma(v, hv, Izz, Kxx=KXX):
    """Smallest PBH sigma of the 4-state subsystem (eta1, eta2, alpha1, alpha2) of (27); alpha3 is decoupled (65)."""
    vv = v.replace(K_d=[Kxx, Kxx, KZZ])
    # (69) needs I_zz > I_xx + I_yy, which no rigid body has (the paper's condition is algebraic): the validated
    # constructor refuses such an inertia, so it is set directly on this throw-away copy
    object.__setattr__(vv, "inertia", np.diag([IXX, IXX, Izz]))
    m = attitude_model(vv, hv)  # p = q = 0: the hover does not depend on the inertia (59)-(61) nor on K_xx
    return min(md.sigma_min for md in pbh(m.A[:4, :4], m.B[:4]).modes)


@pytest.mark.parametrize("Kxx, Izz_expected", [(KXX, 3.457e-3), (0.0, 6.157e-3)])
def test_rank_drops_67_and_68_69(Kxx, Izz_expected):
    # SPEC-multicopter §5.3 / §10: (67) I_P sqrt(2 K_zz) = (I_zz - I_xx) sqrt(kappa_tau) drops the PBH rank at
    # I_zz = 3.457e-3; (68)+(69) K_xx = 0 and I_P sqrt(2 K_zz) = (I_zz - 2 I_xx) sqrt(kappa_tau) at 6.157e-3 kg m^2
    v, hv = catalogue_hover("quadrotor-fail24")
    res = minimize_scalar(lambda I: _min_sigma(v, hv, I * 1e-3, Kxx), bounds=(Izz_expected * 1e3 - 0.15,
                          Izz_expected * 1e3 + 0.15), method="bounded", options={"xatol": 1e-8})
    assert abs(res.x * 1e-3 - Izz_expected) <= 0.5e-6, res.x
    assert res.fun < 1e-7
    assert _min_sigma(v, hv, Izz_expected + 0.1e-3, Kxx) > 1e-4  # away from the condition the pair is fine


def test_69_alone_with_drag_does_not_drop():
    # SPEC-multicopter §5.3: (69) alone with K_xx > 0 does not lose controllability of the 4-state subsystem
    v, hv = catalogue_hover("quadrotor-fail24")
    Izz69 = 2 * IXX + IP * math.sqrt(2 * KZZ / KT)
    assert abs(Izz69 - 6.157e-3) < 0.5e-6
    assert _min_sigma(v, hv, Izz69, KXX) > 1e-4


def test_monospinner_rate_block_equals_zhang_model():
    # issue #13 "one model": with the propeller's axial inertia in the effective inertia (Zhang2019's I_P w'_PE ~
    # I_P w', SPEC.md §2) the multicopter rate block equals the rate block A_S^C, B_S^C of Zhang2019 (34)
    # (C frames differ by a rotation about n: compare after it)
    z = linearize(monospinner())
    m = attitude_model(as_multicopter(monospinner()), axial_inertia=True)
    T = control_frame(m.hover.n) @ z.hover.R_CB.T
    np.testing.assert_allclose(m.A[2:, 2:], T @ z.A_S @ T.T, rtol=0, atol=1e-9 * np.abs(z.A_S).max())
    np.testing.assert_allclose(m.B[2:, 0], T @ z.B_S, rtol=0, atol=1e-9 * np.abs(z.B_S).max())
    assert abs(m.A[0, 1] - z.hover.omega_bar) <= 1e-9 * z.hover.omega_bar
    # without it (thrusts held exactly) only the axial inertia term differs: a33 changes by < 1 %
    m0 = attitude_model(as_multicopter(monospinner()))
    assert 0 < np.abs(m0.A - m.A).max() <= 0.01 * np.abs(m.A[2:, 2:]).max()


def test_errors_and_cli(capsys):
    with pytest.raises(InputError):
        linearize(get_vehicle("quadrotor"), model="attitude", reduced=True)  # (27) has no reduced variant
    with pytest.raises(InputError):
        linearize(monospinner(), model="attitude")
    with pytest.raises(InputError):
        attitude_model(get_vehicle("quadrotor-fail24"), catalogue_hover("quadrotor-fail4")[1])
    assert cli.main(["controllability", "quadrotor-fail24", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    att = d["attitude"]
    assert (att["controllable"], att["stabilizable"]) == (False, True) and att["n_states"] == 5
    assert cli.main(["linearize", "quadrotor", "--attitude", "--motor", "--json"]) == 2  # no motor variant of (27)
    assert "--motor" in capsys.readouterr().err
