"""spinlin.studies.bernardes_checks: the spiral law of BernardesThesis Sec. 9.7 and the Euler–Poincaré cross-check.

The spiral tests use synthetic paths built by hand from the definitions (9.26)-(9.31): an exact
logarithmic spiral ``r = r_0 exp(-a t)``, ``phi = phi_0 + b t`` with ``atan2(b, a) = psi``.  The
cross-check tests use a few seeded states (the 200-state version runs in the report).
"""

import math

import numpy as np
import pytest

from spinlin.errors import InputError
from spinlin.model.catalogue import bernardes2023
from spinlin.studies import bernardes_checks as bc

LAM = 2.0  # |(a, b)| of the synthetic spiral [1/s]
R0, PHI0 = 0.6, 0.3


def _spiral(psi_deg: float, t_end: float = 4.0, n: int = 4001):
    """Exact spiral (9.29) with b/a = tan psi: m_xy = r (cos phi, sin phi), m_z from |m| = 1."""
    t = np.linspace(0.0, t_end, n)
    psi = math.radians(psi_deg)
    r = R0 * np.exp(-LAM * math.cos(psi) * t)
    phi = PHI0 + LAM * math.sin(psi) * t
    m = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1.0 - r**2)], axis=-1)
    return t, m


@pytest.mark.parametrize("psi_deg", [0.0, 30.0, -60.0, 80.0])
def test_spiral_fit_recovers_slopes(psi_deg):
    # BernardesThesis (9.26)-(9.30): a = -d ln r/dt, b = d phi/dt, atan2(b, a) = psi on an exact spiral.
    t, m = _spiral(psi_deg)
    fit = bc.spiral_fit(t, m)
    assert fit["a"] == pytest.approx(LAM * math.cos(math.radians(psi_deg)), abs=1e-9)
    assert fit["b"] == pytest.approx(LAM * math.sin(math.radians(psi_deg)), abs=1e-9)
    assert fit["atan2_b_a_deg"] == pytest.approx(psi_deg, abs=1e-7)


@pytest.mark.parametrize("psi_deg", [0.0, 30.0, -60.0, 80.0])
def test_prediction_of_an_exact_spiral_is_exact(psi_deg):
    # (9.31) started anywhere on an exact spiral with the right psi reproduces it: delta = 0, distance = 0.
    t, m = _spiral(psi_deg)
    out = bc.spiral_prediction(t, m, math.radians(psi_deg), 0.5)
    assert out["t_start"] == pytest.approx(0.5, abs=1e-12) and out["n"] == 3501
    assert out["rms_rel"] <= 1e-9 and out["max_rel"] <= 1e-9
    assert out["max_pos_r0"] <= 1e-9
    assert out["turns"] == pytest.approx(LAM * math.sin(math.radians(psi_deg)) * 3.5 / (2 * math.pi), abs=1e-9)


@pytest.mark.parametrize("psi_deg", [0.0, 45.0, -75.0])
def test_prediction_with_a_wrong_angle(psi_deg):
    # A spiral of angle psi against (9.31) with psi' = psi + d: in (phi, ln r) the path is the ray
    # lam tau (sin psi, -cos psi), tau = t - t_s, and the predicted line has the normal (cos psi', sin psi'),
    # so delta = lam tau (cos psi' sin psi - sin psi' cos psi) = lam tau sin(psi - psi') (by hand).
    t, m = _spiral(psi_deg)
    d = math.radians(0.1)
    out = bc.spiral_prediction(t, m, math.radians(psi_deg) + d, 1.0)
    tau = t[t >= 1.0 - 1e-12] - 1.0
    delta = LAM * tau * math.sin(-d)
    assert out["rms_rel"] == pytest.approx(float(np.sqrt(np.mean(delta**2))), rel=1e-9)
    assert out["max_rel"] == pytest.approx(float(np.max(np.abs(delta))), rel=1e-9)
    # conformal coordinates: the distance to the spiral is r |delta| to first order in delta (|delta| <= 0.011)
    r = R0 * np.exp(-LAM * math.cos(math.radians(psi_deg)) * t[t >= 1.0 - 1e-12])
    assert out["max_pos_r0"] == pytest.approx(float(np.max(r * np.abs(delta)) / r[0]), rel=0.02)


@pytest.mark.parametrize("psi_deg", [15.0, -50.0])
def test_prediction_distance_to_the_foot_point(psi_deg):
    # The matched point is the foot of the perpendicular from the sample lam tau (sin psi, -cos psi) onto the
    # line of direction (sin psi', -cos psi') in (phi - phi_0, ln r/r_0): lam tau cos(psi - psi') (sin psi',
    # -cos psi') (by hand); its distance from the sample in the plane by the law of cosines, over r_0.
    t, m = _spiral(psi_deg)
    psi, psi_p = math.radians(psi_deg), math.radians(psi_deg + 5.0)
    out = bc.spiral_prediction(t, m, psi_p, 1.0)
    tau = t[t >= 1.0 - 1e-12] - 1.0
    r0 = R0 * math.exp(-LAM * math.cos(psi))
    r_s, ph_s = r0 * np.exp(-LAM * tau * math.cos(psi)), LAM * tau * math.sin(psi)
    k = LAM * tau * math.cos(psi - psi_p)
    r_f, ph_f = r0 * np.exp(-k * math.cos(psi_p)), k * math.sin(psi_p)
    dist = np.sqrt(np.maximum(r_s**2 + r_f**2 - 2 * r_s * r_f * np.cos(ph_s - ph_f), 0.0))
    assert out["r0"] == pytest.approx(r0, rel=1e-12)
    assert out["max_pos_r0"] == pytest.approx(float(np.max(dist)) / r0, rel=1e-6)
    assert out["rms_pos_r0"] == pytest.approx(float(np.sqrt(np.mean(dist**2))) / r0, rel=1e-6)


@pytest.mark.parametrize("psi_deg", [0.0, 20.0, -80.0])
def test_predicted_spiral_points_satisfy_931(psi_deg):
    # BernardesThesis (9.31): r = r_0 exp(-(phi - phi_0)/tan psi) (psi = 0: phi = phi_0), from the simulated
    # point at t_start down to the smallest r of the window.
    t, m = _spiral(psi_deg + 3.0)  # any path: only its start point and its smallest r matter
    xy = bc.predicted_spiral_xy(t, m, math.radians(psi_deg), 1.0)
    j = int(np.searchsorted(t, 1.0 - 1e-12))
    np.testing.assert_allclose(xy[0], m[j, :2], rtol=0, atol=1e-15)
    r, phi = np.hypot(xy[:, 0], xy[:, 1]), np.unwrap(np.arctan2(xy[:, 1], xy[:, 0]))
    assert r[-1] == pytest.approx(float(np.hypot(m[-1, 0], m[-1, 1])), rel=1e-12)
    if psi_deg == 0.0:
        np.testing.assert_allclose(phi, phi[0], rtol=0, atol=1e-12)
    else:
        np.testing.assert_allclose(r, r[0] * np.exp(-(phi - phi[0]) / math.tan(math.radians(psi_deg))), rtol=1e-10)


def test_prediction_domain_and_empty_window():
    t, m = _spiral(30.0)
    for bad in (math.pi / 2, -2.0):
        with pytest.raises(InputError, match="psi"):
            bc.spiral_prediction(t, m, bad, 0.0)
    out = bc.spiral_prediction(t, m, 0.5, 10.0)  # start after the end of the record
    assert out["n"] == 0 and math.isnan(out["rms_rel"]) and math.isnan(out["t_start"])
    # the window ends where r first drops below r_lo
    out = bc.spiral_prediction(t, m, math.radians(30.0), 0.0, r_lo=R0 * math.exp(-1.0))
    assert out["t_stop"] == pytest.approx(1.0 / (LAM * math.cos(math.radians(30.0))), abs=1e-3)


def _row(psi, start, pos, rel=0.0, fit_rel=0.0):
    met = {"rms_pos_r0": pos, "rms_rel": rel}
    return {"psi_deg": psi, "start": start, "true": met, "fitted_psi_deg": psi,
            "fitted": {"rms_pos_r0": pos / 10, "rms_rel": fit_rel}}


def test_prediction_summary_counts():
    # Hand-made rows: tolerance 5 %; psi = 60 does not converge and is not counted.
    rows = [_row(0.0, 0.0, 0.02), _row(0.0, 1.0, 0.01), _row(30.0, 0.0, 0.08), _row(30.0, 1.0, 0.04, rel=0.3),
            _row(-30.0, 0.0, 0.01), _row(-30.0, 1.0, 0.06, fit_rel=0.02), _row(60.0, 0.0, 0.9), _row(60.0, 1.0, 0.9)]
    metrics = [{"psi_deg": p, "converges": p != 60.0, "fit": {"atan2_b_a_deg": p + off}}
               for p, off in ((0.0, 1.0), (30.0, -2.5), (-30.0, 0.5), (60.0, 40.0))]
    s = bc.prediction_summary(rows, metrics, tol=0.05)
    late, early = s["by_start"]["1"], s["by_start"]["0"]
    assert (late["n"], late["n_follow"], late["follow_up_to_abs_psi"]) == (3, 2, 0.0)  # -30 fails
    assert (early["n"], early["n_follow"], early["follow_up_to_abs_psi"]) == (3, 2, 0.0)  # +30 fails
    assert late["worst_pos"] == (-30.0, 0.06) and late["worst_rel"] == (30.0, 0.3)
    assert late["fitted_worst_rel"] == (-30.0, 0.02)
    assert (s["later_better"], s["n_pairs"]) == (2, 3)  # 0 and 30 improve, -30 gets worse
    assert s["max_fit_offset_deg"] == pytest.approx(2.5)


# ------------------------------------------------------------------ Euler–Poincaré cross-check
@pytest.fixture(scope="module")
def cases():
    return bc.ep_random_cases(20, 2023, bernardes2023().mass)


@pytest.mark.parametrize("gyro", list(bc.EP_GYRO_MODES))
def test_ep_derivative_check_agrees(cases, gyro):
    # Bernardes2023 (44)-(46) about F_B against the CoM model: equal to round-off (tolerance 1e-10 relative).
    d = bc.ep_derivative_check(cases, gyro)
    assert d["n"] == 20
    assert d["acc_max"] <= bc.EP_DERIVATIVE_TOL and d["wdot_max"] <= bc.EP_DERIVATIVE_TOL, d


def test_ep_derivative_check_detects_a_wrong_mapping(cases, monkeypatch):
    # The check can fail: the CoM model's "off" has no rotor axial inertia; an EP rotor that keeps J_pz
    # (or the EP gyro term of another option) gives a different angular acceleration, by far more than 1e-3.
    monkeypatch.setitem(bc.EP_GYRO_MODES, "off", ("off", False))
    assert bc.ep_derivative_check(cases, "off")["wdot_max"] > 1e-3
    monkeypatch.setitem(bc.EP_GYRO_MODES, "full", ("reference-code", False))
    assert bc.ep_derivative_check(cases, "full")["wdot_max"] > 1e-3


def test_com_gyro_sensitivity(cases):
    # The gyro options of Bernardes2023 (43) / SPEC §7 change omega_dot by a large fraction at every state
    # (observed min 0.28 over 200 states in the report); a vacuous comparison would show ~0.
    s = bc.com_gyro_sensitivity(cases)
    assert set(s) == {"off", "reference-code"}
    assert all(v["min"] > 0.05 for v in s.values()), s


def test_ep_trajectory_check_short(cases):
    # Both models integrated from one state for 0.05 s: the same initial CoM state (t = 0 differences at
    # round-off), trajectories equal to the integration error, the gyro term's effect far above it.
    tr = bc.ep_trajectory_check(cases[0], duration=0.05, n_out=11, rtol=1e-10)
    assert tr["t"][-1] == pytest.approx(0.05)
    for k in ("s", "v", "R", "w"):
        assert tr["ep"][k][0] <= 1e-13 * max(tr["scale"][k], 1.0), (k, tr["ep"][k][0])
        assert np.max(tr["ep"][k]) <= 1e-7 * tr["scale"][k], (k, np.max(tr["ep"][k]))
    assert np.max(tr["gyro_effect"]["w"]) > 1e-3 * tr["scale"]["w"]
    with pytest.raises(InputError, match="duration"):
        bc.ep_trajectory_check(cases[0], duration=0.0)
