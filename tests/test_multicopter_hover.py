"""Relaxed hover of multicopters (SPEC-multicopter §3, §5.2, §6-§8, §10; Mueller2016 (15)-(19), (60)-(61)).

Expected values are SPEC-multicopter §10's independent column (printed parameters, g = 9.81) or closed forms
written here; tolerances are half a unit of the last printed digit (the value must round to the printed one).
"""

import math

import numpy as np
import pytest
from multicopter_helpers import catalogue_hover

from spinlin.analysis.hover import solve_hover
from spinlin.analysis.multicopter_family import hover_family
from spinlin.analysis.multicopter_hover import (SpeedRatio, conventional_thrusts, hover_residual,
                                                solve_multicopter_hover)
from spinlin.errors import InputError, NoHoverSolution
from spinlin.model.catalogue import get_vehicle, monospinner
from spinlin.model.multicopter import Propeller, as_multicopter
from spinlin.model.multicopter_catalogue import eccentric_quadrotor, quadrotor

G = 9.81
KF, KT, IP = 6.41e-6, 1.1e-7, 1.5e-5

# SPEC-multicopter §10, independent column, as printed (strings keep the printed digits):
# Omega_bar (printed sense) [rad/s]; omega_bar [rad/s]; P [W]; r_hvr [mm]
SPEC10 = {
    "quadrotor": (["437.4"] * 4, ["0", "0", "0"], "36.82", "0"),
    "quadrotor-fail4": (["583.7", "363.6", "583.7", "0"], ["0.16", "4.28", "19.40"], "46.77", "5.5"),
    "quadrotor-fail24": (["643.1", "0", "643.1", "0"], ["0", "0", "24.52"], "54.13", "0"),
    "quadrotor-fail34": (["1060.7", "219.4", "0", "0"], ["25.44", "0.06", "23.21"], "127.0", "9.1"),
    "quadrotor-fail234": (["1102.1", "0", "0", "0"], ["27.94", "-1.61", "24.52"], "140.8", "8.1"),
}


def _check(got: float, printed: str, zero_tol: float, what: str) -> None:
    """``got`` rounds to ``printed``: within half a unit of its last digit ("0": within ``zero_tol``)."""
    want = float(printed)
    tol = zero_tol if want == 0 else 0.5 * 10.0 ** -(len(printed.split(".")[1]) if "." in printed else 0)
    assert abs(got - want) <= tol, (what, got, printed)


@pytest.fixture(scope="module")
def hovers():
    return {name: catalogue_hover(name)[1] for name in SPEC10}


@pytest.mark.parametrize("name", list(SPEC10))
def test_spec10_quadrotor_cases(name, hovers):
    # SPEC-multicopter §10 (Mueller2016 (31)-(50), independent values); thrust/torque at the air-relative speed
    # (§2.4), power (7) with the body-relative speed (§2.6), radius (19)
    speeds, rates, power, radius_mm = SPEC10[name]
    h = hovers[name]
    for got, want in zip(h.rotor_speeds, speeds):
        _check(got, want, 0.0, f"{name} speeds")  # failed propellers exactly at rest
    for got, want in zip(h.omega_B, rates):
        _check(got, want, 1e-6, f"{name} rates")  # "0": p = q = 0 exactly in (59), omega = 0 in (32)
    _check(h.power, power, 0.0, f"{name} power")
    _check(1e3 * h.hover_radius, radius_mm, 1e-6, f"{name} radius")
    # every working propeller in its intended sense, failed ones at rest; (15) and (17) hold
    v = get_vehicle(name)
    assert all((h.rotor_speeds[i] > 0) != v.propellers[i].failed for i in range(4))
    res = hover_residual(v, h.rotor_speeds, h.omega_B)
    assert np.all(np.abs(res) <= 1e-12 * v.weight), res


def test_spec10_feasibility_verdicts(hovers):
    # SPEC-multicopter §10 / §5.2: two adjacent (6.90 N) and three failed (7.44 N) exceed 3.8 N; the others fly
    assert abs(max(hovers["quadrotor-fail34"].thrusts) - 6.90) <= 0.005
    assert abs(max(hovers["quadrotor-fail234"].thrusts) - 7.44) <= 0.005
    assert {n: h.feasible for n, h in hovers.items()} == {
        "quadrotor": True, "quadrotor-fail4": True, "quadrotor-fail24": True,
        "quadrotor-fail34": False, "quadrotor-fail234": False}


def test_two_opposing_closed_forms(hovers):
    # Mueller2016 (60)-(61) and SPEC-multicopter §2.4: r = sqrt(kappa_tau m g / (kappa_f K_zz)); air speed
    # sqrt(m g / (2 kappa_f)); printed (body-relative) speed = air speed + r (618.6 + 24.5 = 643)
    h = hovers["quadrotor-fail24"]
    mg = 0.5 * G
    r = math.sqrt(KT * mg / (KF * 1.4e-4))
    air = math.sqrt(mg / (2 * KF))
    np.testing.assert_allclose(h.omega_B, [0, 0, r], rtol=0, atol=1e-9 * r)
    np.testing.assert_allclose(h.rotor_speeds, [air + r, 0, air + r, 0], rtol=1e-12)
    np.testing.assert_allclose(h.air_speeds[[0, 2]], air, rtol=1e-12)
    assert abs(h.power - 2 * KT * air**2 * (air + r)) <= 1e-12 * h.power  # (7): tau(air) x Omega(body)


@pytest.mark.parametrize("name", ["quadspinner", "trispinner", "bispinner"])
def test_spinners_equal_speeds_are_min_power(name):
    # SPEC-multicopter §3.4 (checked): all speeds equal coincides with min power; then omega || z_B with
    # N kappa_tau w^2 = K_zz r^2 and N kappa_f w^2 = m g (closed form written here)
    v, h = catalogue_hover(name)
    sym = solve_hover(v, rule="symmetric")
    N, mg, kzz = v.n_propellers, v.weight, v.K_d[2, 2]
    air = math.sqrt(mg / (N * KF))
    r = math.sqrt(KT * mg / (KF * kzz))
    for hh in (h, sym):
        np.testing.assert_allclose(hh.omega_B, [0, 0, r], rtol=0, atol=1e-7 * r)
        np.testing.assert_allclose(hh.rotor_speeds, air + r, rtol=1e-9)
    assert abs(h.power - sym.power) <= 1e-9 * sym.power and h.feasible


def test_two_adjacent_branch_and_mirror(hovers):
    # Mueller2016 Sec. 5.2: min power on the branch |Omega_1| > |Omega_2|; the mirror (Omega_2 > Omega_1) has the
    # same power and opposite spin; no solution has equal speeds
    v = get_vehicle("quadrotor-fail34")
    h = hovers["quadrotor-fail34"]
    x1, x2 = h.rotor_speeds[:2]
    assert x1 > x2
    m = solve_hover(v, rule=SpeedRatio(2, 1, x1 / x2))
    assert abs(m.power - h.power) <= 1e-9 * h.power
    # reflection through the plane x = y (props 1 <-> 2, handedness reversed): (p, q, r) -> (-q, -p, -r)
    np.testing.assert_allclose(m.omega_B, [-h.omega_B[1], -h.omega_B[0], -h.omega_B[2]], atol=1e-7)
    np.testing.assert_allclose(m.rotor_speeds[:2], [x2, x1], rtol=1e-9)
    with pytest.raises(NoHoverSolution):
        solve_hover(v, rule="symmetric")


def test_fig5_two_opposing_family():
    # Mueller2016 Fig. 5 / §3.4: along Omega_3/Omega_1 the least power is at 1 (then omega || z_B); power rises on
    # both sides; r stays at (60) (the yaw balance does not depend on the split); thrust limit 3.8 N exceeded
    # by propeller 1 at ratio 0.6 (f1 = m g/(1 + 0.6^2 ...) > 3.8 N) but not at 0.8
    v = get_vehicle("quadrotor-fail24")
    vals = [0.6, 0.8, 0.9, 1.0, 1.1, 1.25]
    fam = hover_family(v, vals, n_starts=2)
    assert fam.exists.all() and (fam.num, fam.den) == (3, 1)
    i1 = vals.index(1.0)
    assert int(np.argmin(fam.power)) == i1 and abs(fam.power[i1] - 54.13) <= 0.005
    assert np.all(np.diff(fam.power[: i1 + 1]) < 0) and np.all(np.diff(fam.power[i1:]) > 0)
    np.testing.assert_allclose(fam.rotor_speeds[:, 2] / fam.rotor_speeds[:, 0], vals, rtol=1e-9)
    np.testing.assert_allclose(fam.omega_B[:, 2], math.sqrt(KT * 0.5 * G / (KF * 1.4e-4)), rtol=1e-9)
    assert abs(fam.omega_B[i1, 0]) < 1e-6 and np.all(np.abs(np.delete(fam.omega_B[:, 0], i1)) > 1.0)
    assert fam.feasible.tolist() == [False, True, True, True, True, True]


def test_eccentric_conventional_needs_reversal_beyond_3l():
    # SPEC-multicopter §6: conventional hover thrust of the far propeller m g (l - 2c) / (4 l), c = rho/6, vanishes
    # at rho = 3 l = 0.51 m; beyond it the conventional hover would need a reversed propeller
    for rho in (0.2, 0.5, 0.52, 0.9):
        f, res = conventional_thrusts(eccentric_quadrotor(rho))
        c = rho / 6
        assert res <= 1e-12 and abs(f[2] - 0.6 * G * (0.17 - 2 * c) / (4 * 0.17)) <= 1e-12
    assert solve_hover(eccentric_quadrotor(0.5), rule="conventional").omega_B.tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(NoHoverSolution):
        solve_hover(eccentric_quadrotor(0.52), rule="conventional")


@pytest.mark.parametrize("rho", [0.6, 1.2])
def test_eccentric_min_power_within_5_percent(rho):
    # SPEC-multicopter §6 (Mueller2016 Sec. 6, Fig. 10): min-power relaxed hover within 5 % of the nominal power up
    # to rho = 1.2 m, speeds close to nominal; nominal = CoM at the centre: 4 kappa_tau (m g / (4 kappa_f))^1.5
    v = eccentric_quadrotor(rho)
    h = solve_multicopter_hover(v, n_starts=4)
    x0 = math.sqrt(0.6 * G / (4 * KF))
    P0 = 4 * KT * x0**3
    assert 1.0 <= h.power / P0 <= 1.05, h.power / P0
    assert np.all(np.abs(h.rotor_speeds / x0 - 1) <= 0.15), h.rotor_speeds / x0


def _rounding_box_draw(rng):
    """Three-failed quadrotor with every printed parameter drawn inside its rounding box (SPEC-multicopter §8.4)."""
    u = lambda c, h: c + rng.uniform(-h, h)  # noqa: E731
    l = u(0.17, 0.005)
    kf, kt, ip = u(6.41e-6, 0.005e-6), u(1.1e-7, 0.05e-7), u(1.5e-5, 0.05e-5)
    q = quadrotor((2, 3, 4))
    props = [Propeller(position=p.position / 0.17 * l, spin=p.spin, kappa_f=kf, kappa_tau=kt, I_P=ip, f_min=0.2,
                       f_max=3.8, failed=p.failed) for p in q.propellers]
    inertia = np.diag([u(2.7e-3, 0.05e-3), u(2.7e-3, 0.05e-3), u(5.2e-3, 0.05e-3)])
    K = [u(0.7e-4, 0.05e-4), u(0.7e-4, 0.05e-4), u(1.4e-4, 0.05e-4)]
    return q.replace(mass=u(0.5, 0.005), inertia=inertia, K_d=K, propellers=tuple(props))


def test_three_failed_fragility_refuses_sideways_roots():
    # SPEC-multicopter §8.4: for some draws inside the rounding box the physical single-propeller hover disappears
    # and only a root spinning almost sideways remains (|q| ~ 500 rad/s); it must raise, not be returned
    rng = np.random.default_rng(np.random.SeedSequence(6))
    outcomes = []
    for _ in range(10):
        v = _rounding_box_draw(rng)
        try:
            h = solve_multicopter_hover(v, n_starts=6)
        except NoHoverSolution:
            outcomes.append((v, None))
            continue
        outcomes.append((v, h))
        tilt = math.degrees(math.acos(h.omega_B[2] / np.linalg.norm(h.omega_B)))
        assert 40 < tilt < 60 and h.rotor_speeds[0] > 0 and abs(h.omega_B[1]) < 20  # the physical branch (~49 deg)
    failed = [v for v, h in outcomes if h is None]
    assert 1 <= len(failed) <= 5, len(failed)
    v = failed[0]
    guess = ([4000.0, 0, 0, 0], [0.0, -500.0, 24.0])
    with pytest.raises(NoHoverSolution):
        solve_multicopter_hover(v, n_starts=2, guess=guess)
    side = solve_multicopter_hover(v, n_starts=2, guess=guess, max_tilt_deg=90)  # the root exists ...
    assert abs(side.omega_B[1]) > 300 and np.all(np.abs(hover_residual(v, side.rotor_speeds, side.omega_B)) < 1e-9)
    assert math.degrees(math.acos(side.omega_B[2] / np.linalg.norm(side.omega_B))) > 85  # ... spinning sideways


@pytest.mark.slow
def test_three_failed_fragility_rate():
    # SPEC-multicopter §8.4 says "about 1 in 8"; this implementation finds 13 of 200 (6.5 %) with seed 13
    rng = np.random.default_rng(np.random.SeedSequence(13))
    n_fail = 0
    for _ in range(200):
        try:
            solve_multicopter_hover(_rounding_box_draw(rng))
        except NoHoverSolution:
            n_fail += 1
    assert 0.03 <= n_fail / 200 <= 0.2, n_fail


def test_monospinner_through_the_multicopter_path():
    # issue #13 "one model, not two": the monospinner as a one-propeller multicopter (I_Pd, kappa = kappa_tau /
    # kappa_f, Zhang2019's inertial speed = the air-relative speed) hovers exactly as solve_hover(monospinner())
    m = monospinner()
    h0 = solve_hover(m)
    h1 = solve_hover(as_multicopter(m))
    scale = np.linalg.norm(h0.omega_B)
    assert np.max(np.abs(h1.omega_B - h0.omega_B)) <= 1e-9 * scale
    assert abs(h1.thrusts[0] - h0.thrust) <= 1e-9 * h0.thrust
    assert abs(h1.rotor_speeds[0] - h0.rotor_speed) <= 1e-9 * h0.rotor_speed  # body-relative speed, (5)
    np.testing.assert_allclose(h1.n, h0.n_a_B, atol=1e-9)


def test_rule_and_argument_errors():
    v = get_vehicle("quadrotor-fail24")
    for bad in ("fastest", "ratio:3/1", "ratio:a/b=1", 3):
        with pytest.raises(InputError) as exc:
            solve_hover(v, rule=bad)
        assert exc.value.field == "rule"
    with pytest.raises(InputError, match="failed"):
        solve_hover(v, rule=SpeedRatio(2, 1, 1.0))
    with pytest.raises(InputError):
        solve_hover(monospinner(), rule="min-power")
    with pytest.raises(InputError):
        solve_hover(v, all_solutions=True)
    with pytest.raises(InputError):
        solve_multicopter_hover(v, guess=([1, 2], [0, 0, 1]))
    # same seed, same result
    a = solve_multicopter_hover(get_vehicle("quadrotor-fail4"), seed=3, n_starts=3)
    b = solve_multicopter_hover(get_vehicle("quadrotor-fail4"), seed=3, n_starts=3)
    assert a.as_dict() == b.as_dict()


def test_max_margin_and_conventional_rules(hovers):
    # SPEC-multicopter §3.4: "maximum margin of the hover thrusts to the actuator limits" -- its smallest margin is at
    # least the min-power hover's; the nominal quadrotor's conventional hover is m g / 4 per propeller, omega = 0
    v = get_vehicle("quadrotor-fail4")
    mm = solve_hover(v, rule="max-margin")
    margin = lambda h: min(min(h.thrusts[i] - 0.2, 3.8 - h.thrusts[i]) for i in v.working)  # noqa: E731
    assert margin(mm) >= margin(hovers["quadrotor-fail4"]) - 1e-9 and mm.feasible and mm.rule == "max-margin"
    assert np.all(np.abs(hover_residual(v, mm.rotor_speeds, mm.omega_B)) <= 1e-12 * v.weight)
    c = solve_hover(get_vehicle("quadrotor"), rule="conventional")
    np.testing.assert_allclose(c.thrusts, 0.5 * G / 4, rtol=1e-12)
    assert c.omega_B.tolist() == [0.0, 0.0, 0.0] and c.hover_radius == 0.0
    assert abs(c.power - hovers["quadrotor"].power) <= 1e-9 * c.power  # §3.4: min power = conventional here
