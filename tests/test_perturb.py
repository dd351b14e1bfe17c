"""Perturbations a rigid body can have (issue #11, part 1): spinlin.studies.perturb.

Every perturbed inertia must be symmetric positive definite with principal moments satisfying the
triangle inequality ``I_max <= I_min + I_mid`` (the independent check here: sorted ``eigvalsh``,
``I_3 - I_1 - I_2 <= 1e-12`` of the trace, i.e. rounding; the Vehicle's own tolerance is 1e-9).
Rules: ``"components"`` for the design family (masses, positions, rod density perturbed, vehicle
rebuilt), ``"principal"`` for any vehicle (principal moments and axes, violating draws redrawn).

Measured (documented in spinlin.studies.perturb): the rule before issue #11 (six inertia entries each
x U(0.9, 1.1)) gives an impossible body in 50 % of the draws on the design family's chosen design,
40 % on the monospinner and 25 % on bernardes2023 (20000 draws; sampling sd <= 0.4 %).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from spinlin.errors import InputError, VehicleValidationError
from spinlin.model.catalogue import CATALOGUE, bernardes2023, monospinner
from spinlin.model.design import (
    DesignPoint,
    design_mass_properties,
    design_vehicle,
    load_design_geometry,
)
from spinlin.studies import perturb as P
from spinlin.studies.design_mismatch import _MISMATCH_PARAMS, perturb_design_one
from spinlin.studies.sweep_records import point_rng
from spinlin.studies.sweep_studies import montecarlo_point

CHOSEN = (-0.32, -0.03)  # Zhang2019 Sec. 5.2.3
PROP = settings(max_examples=60, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow])


def is_rigid_body(inertia, rtol=1e-12) -> bool:
    """Independent check: symmetric (exactly), positive definite, I_3 <= I_1 + I_2 + rtol * trace."""
    inertia = np.asarray(inertia)
    if not np.array_equal(inertia, inertia.T):
        return False
    lam = np.sort(np.linalg.eigvalsh(inertia))
    return bool(lam[0] > 0 and lam[2] - lam[0] - lam[1] <= rtol * lam.sum())


def axis_angle(R) -> float:
    """Rotation angle of a rotation matrix [rad]."""
    return float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)))


# --------------------------------------------------------------------------- property tests
@PROP
@given(name=st.sampled_from(sorted(CATALOGUE) + ["design"]), rel=st.floats(0.0, 0.6),
       seed=st.integers(0, 2**32 - 1))
def test_every_perturbed_vehicle_is_a_rigid_body(name, rel, seed):
    """Issue #11: whatever the vehicle (catalogue or design family, default rule), size and seed, every
    perturbed inertia is symmetric, positive definite and satisfies the triangle inequality."""
    target = DesignPoint(*CHOSEN) if name == "design" else CATALOGUE[name]()
    vs = P.perturb_vehicles(target, 25, rel, np.random.default_rng(seed))
    assert len(vs) == 25
    assert all(is_rigid_body(v.inertia) for v in vs)


@st.composite
def body_inertias(draw):
    """Random rigid-body inertias: moment a in 1e-4..1e-2 kg m^2, b in [0.05, 1] a, c in [a - b, a + b] (both
    boundaries included: planar bodies with either a or c the largest moment), every moment >= 0.05 of the
    largest (a needle, I_min ~ 0, leaves independent moment factors almost no acceptable draw: the rule gives up
    after MAX_REDRAWS, test_draw_moments_gives_up_naming_the_option), random principal axes."""
    a = 10 ** draw(st.floats(-4, -2))
    b = a * draw(st.floats(0.05, 1.0))
    t = draw(st.sampled_from([0.0, 1.0, None]))
    t = draw(st.floats(0.0, 1.0)) if t is None else t
    c = max(a - b + t * 2 * b, 0.05 * a)  # in [a - b, a + b]: t = 0 planar with I_max = a, t = 1 planar with c
    R = Rotation.from_rotvec(draw(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))).as_matrix()
    inertia = R @ np.diag([a, b, c]) @ R.T
    return 0.5 * (inertia + inertia.T)


@PROP
@given(inertia=body_inertias(), rel=st.floats(0.0, 0.9), tilt=st.floats(0.0, math.pi), seed=st.integers(0, 2**32 - 1))
def test_perturb_inertia_property(inertia, rel, tilt, seed):
    """The "principal" rule on arbitrary rigid bodies (also planar ones, on the boundary), up to +-90 % and any
    tilt: every draw is a body's (checked on the arrays, independently of the Vehicle's validation)."""
    Is = P.perturb_inertia(inertia, 20, rel, np.random.default_rng(seed), tilt=tilt)
    assert Is.shape == (20, 3, 3)
    assert all(is_rigid_body(I) for I in Is)


def test_principal_rule_redraws_half_of_a_planar_body():
    """A planar body sits on the boundary, so about half of the independent moment draws violate the
    inequality and are redrawn: the accepted ones are never flatter than a plate (I_3 <= I_1 + I_2) and the
    generator advances by ~2 tries per vehicle (observed 1.97 tries per accepted draw at +-10 %)."""
    lam = np.array([1e-3, 3e-3, 4e-3])  # case 1 default: planar
    tries = [0]
    rng = np.random.default_rng(0)

    def factors():
        tries[0] += 1
        return 1 + rng.uniform(-0.1, 0.1, 3)

    out = np.array([P.draw_moments(lam, factors) for _ in range(4000)])
    assert np.all(out[:, 2] <= out[:, 0] + out[:, 1])
    assert 1.85 <= tries[0] / 4000 <= 2.1


def test_draw_moments_gives_up_naming_the_option():
    with pytest.raises(InputError) as ei:
        P.draw_moments(np.array([1.0, 2.0, 3.0]), lambda: [1.0, 1.0, 5.0], what="rel_sigma_inertia")
    assert ei.value.field == "rel_sigma_inertia" and "1000 draws" in str(ei.value)


# --------------------------------------------------------------------------- the old rule (documented fraction)
@pytest.mark.parametrize("name, lo, hi", [("design", 0.48, 0.52), ("monospinner", 0.38, 0.42),
                                          ("bernardes2023", 0.23, 0.27)])
def test_old_entrywise_rule_violates_triangle_inequality(name, lo, hi):
    """The rule before issue #11 (entries x U(0.9, 1.1)): measured fraction of impossible bodies, 20000 draws:
    design 50.0 %, monospinner 39.6 %, bernardes2023 24.7 % (the Vehicle refuses every one of them);
    the physical default on the same vehicles: 0 %."""
    target = DesignPoint(*CHOSEN) if name == "design" else CATALOGUE[name]()
    nominal = target.vehicle() if name == "design" else target
    E = P.entrywise_inertias(nominal.inertia, 20000, 0.1, np.random.default_rng(0))
    lam = np.sort(np.linalg.eigvalsh(E), axis=-1)
    assert np.all(lam[:, 0] > 0)  # the old rule did ensure positive definiteness
    frac = np.mean(lam[:, 2] - lam[:, 0] - lam[:, 1] > 1e-9 * lam.sum(axis=1))
    assert lo <= frac <= hi, frac
    bad = E[np.argmax(lam[:, 2] - lam[:, 0] - lam[:, 1])]
    with pytest.raises(VehicleValidationError, match="triangle inequality"):
        nominal.replace(inertia=bad)
    new = P.perturb_vehicles(target, 300, 0.1, np.random.default_rng(0))
    assert all(is_rigid_body(v.inertia) for v in new)


# --------------------------------------------------------------------------- zero perturbation is the nominal vehicle
@pytest.mark.parametrize("xy", [CHOSEN, (0.05, 0.2), (-0.4, -0.3), (0.0, 0.0)])
def test_components_at_zero_perturbation_reproduce_the_nominal_exactly(xy):
    """The component rule rebuilds the vehicle from its components: with rel = 0 every field equals the nominal
    design vehicle's bit for bit (name, mass, inertia, r_P, K_d, ...)."""
    nominal = design_vehicle(*xy)
    vs = P.perturb_vehicles(DesignPoint(*xy), 4, 0.0, np.random.default_rng(1))
    for v in vs:
        assert v == nominal
        for f in ("inertia", "r_P", "K_d"):
            assert np.array_equal(getattr(v, f), getattr(nominal, f)), f
        assert v.mass == nominal.mass
    for param in P.COMPONENT_PARAMS:
        assert P.perturb_component(DesignPoint(*xy), param, 0.0) == nominal, param


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_principal_rule_at_zero_perturbation_reproduces_the_nominal_exactly(name):
    v0 = CATALOGUE[name]()
    for v in P.perturb_vehicles(v0, 3, 0.0, np.random.default_rng(2)):
        assert v == v0 and np.array_equal(v.inertia, v0.inertia)


# --------------------------------------------------------------------------- perturbation sizes as documented
def test_component_draw_sizes():
    """design_draws: every component mass and the rod density x U(1 - rel, 1 + rel) (mean 1, sd rel/sqrt(3)
    to 5 % relative), distances from the centre x U(1 - rel, 1 + rel) with the direction turned by U(-rel, rel)
    rad, K_d factors likewise; components stay in the plane."""
    rel, n = 0.1, 3000
    pt = DesignPoint(*CHOSEN)
    g = load_design_geometry()
    pts, kd = P.design_draws(pt, n, rel, np.random.default_rng(3))
    sd = rel / math.sqrt(3)

    def check(fac, what):
        fac = np.asarray(fac)
        assert fac.min() >= 1 - rel and fac.max() <= 1 + rel, what
        assert abs(fac.mean() - 1) <= 0.005 and abs(fac.std() / sd - 1) <= 0.05, (what, fac.std())

    for attr in ("m_motor", "m_battery", "m_electronics", "rod_density"):
        check([getattr(p.geometry, attr) / getattr(g, attr) for p in pts], attr)
    for k in range(3):
        check(kd[:, k], f"K_d[{k}]")
    nominal = {"motor": g.p_motor, "battery": g.p_battery, "electronics": CHOSEN}
    for what, p0 in nominal.items():
        p1 = np.array([p.geometry.p_motor if what == "motor" else p.geometry.p_battery if what == "battery"
                       else (p.x_e, p.y_e) for p in pts])
        check(np.hypot(p1[:, 0], p1[:, 1]) / math.hypot(*p0), f"distance of {what}")
        turn = np.angle((p1[:, 0] + 1j * p1[:, 1]) / complex(*p0))
        assert np.abs(turn).max() <= rel + 1e-12 and abs(np.abs(turn).mean() / (rel / 2) - 1) <= 0.05, what


def test_component_rule_vehicle_sizes():
    """The vehicles of the component rule (rel = 0.1, chosen design): total mass = components + rods
    (design_mass_properties of the drawn components, exactly), within (1 -+ rel)^2 of the nominal, standard
    deviation 3 % as perturb_design states (2.5 .. 3.5 %; observed 3.0 %) -- below a single factor's 5.8 %
    because it averages independent factors; the body stays planar; the CoM and r_P move."""
    rel, n = 0.1, 1000
    pt = DesignPoint(*CHOSEN)
    v0 = pt.vehicle()
    pts, _ = P.design_draws(pt, n, rel, np.random.default_rng(4))
    vs = P.perturb_vehicles(pt, n, rel, np.random.default_rng(4))
    assert all(v.name == v0.name for v in vs)  # named as the nominal design, not by the moved electronics
    m = np.array([v.mass for v in vs]) / v0.mass
    assert m.min() >= (1 - rel) ** 2 and m.max() <= (1 + rel) ** 2
    assert 0.025 <= m.std() <= 0.035, m.std()
    for v, p in zip(vs[:50], pts[:50]):
        mass, com, inertia = design_mass_properties(p.x_e, p.y_e, p.geometry)
        assert v.mass == float(mass) and np.array_equal(v.inertia, inertia)
        assert np.array_equal(v.r_P, np.array([*p.geometry.p_motor, 0.0]) - com)
        assert abs(v.inertia[2, 2] - v.inertia[0, 0] - v.inertia[1, 1]) <= 1e-15 * np.trace(v.inertia)
    assert np.std([v.r_P[0] for v in vs]) > 1e-3  # the CoM moves by mm (the old rule kept r_P)


@pytest.mark.parametrize("rel", [0.05, 0.1])
def test_principal_rule_sizes(rel):
    """Principal rule on the monospinner (distinct moments, which cannot cross for rel <= 0.1, so the sorted
    axes correspond): sorted principal moments within their factors
    (1 -+ rel); principal axes turned by at most tilt = 0.2 rel (TILT_PER_REL) and the turn reaching > 0.8 tilt;
    mass and K_d factors uniform on [1 - rel, 1 + rel] (sd rel/sqrt(3) to 10 %); CoM and propeller kept."""
    v0 = monospinner()
    lam0, V0 = np.linalg.eigh(v0.inertia)
    vs = P.perturb_vehicles(v0, 600, rel, np.random.default_rng(5))
    tilt = 0.2 * rel  # as documented (TILT_PER_REL)
    assert P.TILT_PER_REL == 0.2
    turns = []
    for v in vs:
        lam, V = np.linalg.eigh(v.inertia)
        f = lam / lam0
        assert np.all(f >= 1 - rel - 1e-12) and np.all(f <= 1 + rel + 1e-12)
        cosines = np.abs(np.sum(V * V0, axis=0))  # same order: the moments do not cross at these sizes
        turns.append(float(np.arccos(np.clip(cosines.min(), -1, 1))))
        assert np.array_equal(v.r_P, v0.r_P)
    assert max(turns) <= tilt + 1e-9 and max(turns) > 0.8 * tilt
    for fac in (np.array([v.mass for v in vs]) / v0.mass, np.array([v.K_d for v in vs]) / v0.K_d):
        assert fac.min() >= 1 - rel and fac.max() <= 1 + rel
        assert abs(fac.std() / (rel / math.sqrt(3)) - 1) <= 0.1


def test_random_rotations_uniform_in_the_ball():
    """Rotation vectors uniform in the ball of radius tilt: angle <= tilt, P(angle <= tilt/2) = 1/8 (4 sigma);
    proper rotations; tilt = 0 gives identities exactly and consumes the same draws."""
    Rs = P.random_rotations(4000, 0.3, np.random.default_rng(6))
    ang = np.array([axis_angle(R) for R in Rs])
    assert ang.max() <= 0.3 + 1e-12 and abs(np.mean(ang <= 0.15) - 0.125) <= 4 * math.sqrt(0.125 * 0.875 / 4000)
    np.testing.assert_allclose(Rs @ np.transpose(Rs, (0, 2, 1)), np.tile(np.eye(3), (4000, 1, 1)), atol=1e-14)
    assert np.allclose(np.linalg.det(Rs), 1.0)
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    assert np.array_equal(P.random_rotations(5, 0.0, a), np.tile(np.eye(3), (5, 1, 1)))
    P.random_rotations(5, 0.3, b)
    assert a.random() == b.random()


def test_tilt_zero_keeps_principal_axes():
    """tilt = 0: an axisymmetric vehicle's spin axis stays a principal axis (bernardes2023 upright spin)."""
    v0 = bernardes2023()
    for v in P.perturb_vehicles(v0, 20, 0.2, np.random.default_rng(8), tilt=0.0):
        assert v.inertia[0, 2] == v.inertia[1, 2] == 0.0


def test_seeded():
    a = P.perturb_vehicles(DesignPoint(*CHOSEN), 5, 0.1, np.random.default_rng(9))
    b = P.perturb_vehicles(DesignPoint(*CHOSEN), 5, 0.1, np.random.default_rng(9))
    c = P.perturb_vehicles(DesignPoint(*CHOSEN), 5, 0.1, np.random.default_rng(10))
    assert a == b and a != c


# --------------------------------------------------------------------------- API and refusals
def test_rules_and_refusals():
    v = monospinner()
    pt = DesignPoint(*CHOSEN)
    rng = np.random.default_rng(0)
    principal = P.perturb_vehicles(pt, 3, 0.1, np.random.default_rng(1), rule="principal")
    assert any(abs(p.inertia[2, 2] - p.inertia[0, 0] - p.inertia[1, 1]) > 1e-6 * np.trace(p.inertia)
               for p in principal)  # the principal rule on a design point: no longer planar
    cases = [
        (lambda: P.perturb_vehicles(v, 2, 0.1, rng, rule="components"), "rule", "DesignPoint"),
        (lambda: P.perturb_vehicles(v, 2, 0.1, rng, rule="entries"), "rule", "components, principal"),
        (lambda: P.perturb_vehicles(pt, 2, 0.1, rng, tilt=0.1), "tilt", "'principal' rule only"),
        (lambda: P.perturb_vehicles(v, 2, 0.1, rng, tilt=-0.1), "tilt", "[0, pi]"),
        (lambda: P.perturb_vehicles(v, 2, 1.0, rng), "perturbation", "[0, 1)"),
        (lambda: P.perturb_vehicles(v, 2, float("nan"), rng), "perturbation", "[0, 1)"),
        (lambda: P.perturb_vehicles(v, -1, 0.1, rng), "n", ">= 0"),
        (lambda: P.perturb_parameters(v, 2, 0.1, rng, ("speed",)), "groups", "unknown"),
        (lambda: P.perturb_component(pt, "m_frame", 0.1), "param", "m_motor"),
        (lambda: P.perturb_component(pt, "m_motor", -1.0), "rel", "> -1"),
    ]
    for call, field, text in cases:
        with pytest.raises(InputError) as ei:
            call()
        assert ei.value.field == field and text in str(ei.value), str(ei.value)


def test_perturb_component_changes_one_component():
    """A single component off by +10 %: the battery mass adds 0.006 kg (rounding), the vehicle stays planar;
    the motor distance moves the propeller outwards along x."""
    pt = DesignPoint(*CHOSEN)
    v0 = pt.vehicle()
    vb = P.perturb_component(pt, "m_battery", 0.1)
    assert vb.mass - v0.mass == pytest.approx(0.006, rel=1e-12)
    vm = P.perturb_component(pt, "r_motor", 0.1)
    assert vm.r_P[0] > v0.r_P[0] and vm.r_P[2] == 0.0
    for v in (vb, vm):
        assert abs(v.inertia[2, 2] - v.inertia[0, 0] - v.inertia[1, 1]) <= 1e-15 * np.trace(v.inertia)


def test_design_mismatch_parameters_are_rigid_bodies():
    """The design mismatch table's parameters all give rigid bodies at +-10 %; I_zz alone (+10 %) on the planar
    body does not (triangle inequality), which is why it left the table (issue #11)."""
    for param in _MISMATCH_PARAMS:
        for rel in (-0.1, 0.1):
            assert is_rigid_body(perturb_design_one(*CHOSEN, param, rel).inertia, rtol=1e-9), (param, rel)
    assert "I_zz" not in _MISMATCH_PARAMS
    with pytest.raises(VehicleValidationError, match="triangle inequality"):
        perturb_design_one(*CHOSEN, "I_zz", 0.1)
    with pytest.raises(ValueError, match="param"):
        perturb_design_one(*CHOSEN, "I_zx", 0.1)


def test_montecarlo_point_inertia_is_a_rigid_body(monkeypatch):
    """spinlin sweep --study montecarlo: Gaussian moment factors (sigma 10 %) are redrawn until a body's.
    The first try of each point is what the code before issue #11 used: on the monospinner about half of them
    (200 points; observed 97) are impossible bodies, which the Vehicle now refuses (the point would fail).
    The hover solve is stubbed: only the drawn inertia matters here."""
    import types

    import spinlin.analysis.hover as hover_mod

    monkeypatch.setattr(hover_mod, "solve_hover", lambda v: types.SimpleNamespace(omega_bar=0.0, thrust=0.0))
    lam0 = np.linalg.eigvalsh(monospinner().inertia)
    first_bad = 0
    for i in range(200):
        r = montecarlo_point({"vehicle": "monospinner", "analysis": "hover", "rel_sigma_inertia": 0.1},
                             point_rng(11, i))
        assert is_rigid_body(np.asarray(r["inertia"]), rtol=1e-9), i
        rng = point_rng(11, i)
        rng.standard_normal()  # the mass draw
        first = np.sort(lam0 * (1 + 0.1 * rng.standard_normal(3)))
        first_bad += bool(first[0] <= 0 or first[2] > first[0] + first[1])
    assert 80 <= first_bad <= 115, first_bad


def test_mismatch_point_with_a_component_parameter():
    """mismatch_point (design mismatch table) accepts the component parameters: at rel = 0 the plant is the
    nominal vehicle bit for bit, so the spectral radius is the nominal loop's exactly."""
    from spinlin.studies import design_maps as dm

    v = design_vehicle(*CHOSEN)
    r0 = dm.mismatch_point({"x": CHOSEN[0], "y": CHOSEN[1], "param": "m_battery", "rel": 0.0})
    assert r0["spectral_radius"] == dm.mismatch_spectral_radius(v, v)


def test_mismatch_with_process_noise_filter():
    """Loop (c) of the Fig. 7 study in the linear mismatch check: Q_w -> 0 gives the filter (49) back
    (Zhang2019 (49), same spectral radius to 1e-12); with the calibrated Q_w = (1e-4)^2 I a 2 % mass error,
    which destabilises the nominal LQR + Kalman loop (radius > 1), leaves it stable (< 1)."""
    from spinlin.studies import design_maps as dm

    v = design_vehicle(*CHOSEN)
    vp = perturb_design_one(*CHOSEN, "mass", 0.02)
    lqg = dm.mismatch_spectral_radius(v, vp, loop="lqg")
    tiny = dm.mismatch_spectral_radius(v, vp, loop="lqg_process_noise", process_noise=1e-12)
    assert tiny == pytest.approx(lqg, rel=1e-12)
    assert lqg > 1.0 > dm.mismatch_spectral_radius(v, vp, loop="lqg_process_noise", process_noise=1e-4)
    r = dm.mismatch_point({"x": CHOSEN[0], "y": CHOSEN[1], "param": "mass", "rel": 0.02,
                           "loop": "lqg_process_noise", "process_noise": 1e-12})
    assert r["spectral_radius"] == pytest.approx(lqg, rel=1e-12)
    with pytest.raises(ValueError, match="lqg_process_noise"):
        dm.mismatch_spectral_radius(v, vp, loop="lqr")
