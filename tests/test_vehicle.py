"""Vehicle validation, TOML I/O, units and sources, and the three-body -> CoM conversion (SPEC §2, §2.1)."""

import dataclasses
import math
import warnings

import numpy as np
import pytest

from spinlin.model.catalogue import (BERNARDES2023_TABLE1, CATALOGUE, bernardes2023, get_vehicle, monospinner,
                               three_body_to_com)
from spinlin.errors import UnknownVehicleError, VehicleValidationError
from spinlin.model.design import design_vehicle, load_design_geometry
from spinlin.model.vehicle import (FIELD_DOCS, FIELD_UNITS, TRIANGLE_RTOL, Vehicle, dump_toml, inertia_triangle_excess,
                                   load_toml, vehicle_from_dict, vehicle_to_dict)

FIELDS = [f.name for f in dataclasses.fields(Vehicle)]
NUMERIC = {"mass", "inertia", "r_P", "n_P", "I_Pd", "I_Pz", "k_f", "kappa", "K_d", "tau_mot", "f_min", "f_max",
           "alpha_max", "rotor_speed_band", "body_origin_z"}


def _check_error(exc_info, field, value_text):
    """SPEC §2.1: a ValueError subclass whose message names the field, its value and the rule."""
    err = exc_info.value
    assert isinstance(err, ValueError)
    assert isinstance(err, VehicleValidationError)
    msg = str(err)
    assert err.field == field
    assert repr(field) in msg, msg
    assert value_text in msg, msg
    assert err.rule and err.rule in msg


# (id, field changed, new value, text of the value expected in the message)
MALFORMED = [
    ("non-SPD inertia", "inertia", np.diag([1e-3, -2e-3, 3e-3]), "-0.002"),
    ("singular inertia", "inertia", np.diag([1e-3, 0.0, 3e-3]), "0.0"),
    ("asymmetric inertia", "inertia", np.array([[1e-3, 2e-4, 0], [0, 2e-3, 0], [0, 0, 3e-3]]), "0.0002"),
    ("inertia wrong shape", "inertia", np.eye(2) * 1e-3, "0.001"),
    ("inertia NaN", "inertia", np.diag([1e-3, np.nan, 1e-3]), "nan"),
    # issue #11: principal moments of a rigid body satisfy I_max <= I_min + I_mid (any axis may be the max)
    ("triangle inequality I_zz", "inertia", np.diag([1e-3, 1e-3, 3e-3]), "0.003"),
    ("triangle inequality I_xx", "inertia", np.diag([4.5e-3, 1e-3, 3e-3]), "0.0045"),
    ("non-unit axis", "n_P", [0.0, 0.0, 2.0], "2.0"),
    ("zero axis", "n_P", [0.0, 0.0, 0.0], "[0.0, 0.0, 0.0]"),
    ("negative mass", "mass", -0.2, "-0.2"),
    ("zero mass", "mass", 0.0, "0.0"),
    ("NaN mass", "mass", float("nan"), "nan"),
    ("string mass", "mass", "heavy", "'heavy'"),
    ("bool mass", "mass", True, "True"),
    ("negative kappa", "kappa", -0.01, "-0.01"),
    ("zero k_f", "k_f", 0.0, "0.0"),
    ("negative I_Pz", "I_Pz", -1e-6, "-1e-06"),
    ("negative drag", "K_d", [1e-5, -1e-5, 1e-5], "-1e-05"),
    ("drag wrong shape", "K_d", [1e-5, 1e-5], "[1e-05, 1e-05]"),
    ("r_P wrong shape", "r_P", [0.1, 0.0], "[0.1, 0.0]"),
    ("negative tau_mot", "tau_mot", -0.1, "-0.1"),
    ("f_max <= f_min", "f_max", 0.5, "0.5"),  # with f_min = 1.0 below
    ("f_max -inf", "f_max", -math.inf, "-inf"),
    ("alpha_max too large", "alpha_max", 2.0, "2.0"),
    ("rotor band reversed", "rotor_speed_band", [1.2, 0.8], "[1.2, 0.8]"),
    ("rotor band excludes 1", "rotor_speed_band", [1.1, 1.5], "[1.1, 1.5]"),
    ("rotor band 3 entries", "rotor_speed_band", [0.5, 1.5, 2.0], "[0.5, 1.5, 2.0]"),
    ("unknown kind", "kind", "rotary", "'rotary'"),
    ("unknown gyro", "gyro", "on", "'on'"),
    ("unknown thrust_speed", "thrust_speed", "absolute", "'absolute'"),
    ("unknown drag_model", "drag_model", "quadratic", "'quadratic'"),
    ("unknown handedness", "handedness", "up", "'up'"),
    ("empty name", "name", "", "''"),
    ("sources not a mapping", "sources", ["Zhang2019"], "['Zhang2019']"),
    ("sources unknown field", "sources", {"colour": "red"}, "['colour']"),
]


@pytest.mark.parametrize("label, field, value, text", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_field_raises(label, field, value, text):
    # SPEC §2.1 last paragraph: invalid input raises a ValueError subclass naming field, value, rule.
    base = monospinner()
    extra = {"f_min": 1.0} if label == "f_max <= f_min" else {}
    with pytest.raises(ValueError) as exc_info:
        base.replace(**{field: value}, **extra)
    _check_error(exc_info, field, text)


def test_triangle_inequality_rule_and_tolerance():
    """Issue #11: the message states the rule and its tolerance (1e-9 of the trace); a planar body (on the
    boundary I_zz = I_xx + I_yy), also turned to arbitrary axes, is accepted; an excess of 1.5e-9 of the trace
    is refused, one of 0.5e-9 accepted (the tolerance is relative to the trace, whatever the units)."""
    base = monospinner()
    with pytest.raises(VehicleValidationError) as ei:
        base.replace(inertia=np.diag([1e-3, 1e-3, 3e-3]))
    msg = str(ei.value)
    assert "triangle inequality I_max <= I_min + I_mid" in msg and "excess 0.2 of the trace" in msg, msg
    assert "tolerance 1e-09 of the trace" in msg and len(msg.splitlines()) == 1
    assert TRIANGLE_RTOL == 1e-9
    a, b = 1.03e-3, 3.07e-3
    R = np.linalg.qr(np.random.default_rng(4).normal(size=(3, 3)))[0]
    for scale in (1.0, 1e-6, 1e6):  # kg m^2 or any other unit: the same verdicts
        planar = np.diag([a, b, a + b]) * scale
        assert np.array_equal(base.replace(inertia=planar).inertia, planar)
        base.replace(inertia=R @ planar @ R.T)  # planar body in turned axes: accepted
        tr = 2 * (a + b) * scale
        base.replace(inertia=np.diag([a * scale, b * scale, (a + b) * scale + 0.5e-9 * tr]))
        with pytest.raises(VehicleValidationError, match="triangle inequality"):
            base.replace(inertia=np.diag([a * scale, b * scale, (a + b) * scale + 1.5e-9 * tr]))
        with pytest.raises(VehicleValidationError, match="triangle inequality"):
            base.replace(inertia=R @ np.diag([a, b, 1.01 * (a + b)]) @ R.T * scale)


def test_inertia_triangle_excess():
    """(I_3 - I_1 - I_2) / trace of the sorted principal moments, also on stacks; basis independent."""
    R = np.linalg.qr(np.random.default_rng(5).normal(size=(3, 3)))[0]
    assert inertia_triangle_excess(np.diag([1.0, 1.0, 3.0])) == pytest.approx(0.2, rel=1e-15)
    assert inertia_triangle_excess(R @ np.diag([3.0, 1.0, 1.0]) @ R.T) == pytest.approx(0.2, rel=1e-12)
    assert inertia_triangle_excess(np.diag([1.0, 2.0, 2.0])) == pytest.approx(-0.2, rel=1e-15)
    st = inertia_triangle_excess(np.stack([np.diag([1.0, 1.0, 3.0]), np.diag([1.0, 2.0, 3.0])]))
    np.testing.assert_allclose(st, [0.2, 0.0], rtol=0, atol=1e-15)


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_catalogue_vehicles_are_rigid_bodies(name):
    """Issue #11: every catalogue vehicle validates; case 1 (planar) sits on the boundary, the others inside."""
    ex = inertia_triangle_excess(CATALOGUE[name]().inertia)
    assert ex <= TRIANGLE_RTOL
    if name in ("case1", "case3"):  # case 1: diag(Tx, Ty, Tx + Ty); case 3 default diag(1, 3, 4) e-3
        assert abs(ex) <= 1e-15
    else:
        assert ex < -0.01


def test_design_family_is_planar_and_validates():
    """Issue #11: every member of the design family on its default grid (0.02 m) validates, planar to
    rounding: |excess| <= 1e-15 of the trace (observed 3e-16), 10^6 below the tolerance."""
    g = load_design_geometry()
    xs = np.arange(g.grid_x[0], g.grid_x[1] + 1e-9, 0.02)
    ys = np.arange(g.grid_y[0], g.grid_y[1] + 1e-9, 0.02)
    ex = np.array([inertia_triangle_excess(design_vehicle(x, y).inertia) for x in xs for y in ys])
    assert len(ex) == len(xs) * len(ys) > 700
    assert np.abs(ex).max() <= 1e-15


def test_unknown_key_raises():
    # SPEC §2.1: unknown keys raise, naming the key and its value.
    d = vehicle_to_dict(monospinner())
    d["max_speed"] = 42.0
    with pytest.raises(ValueError) as exc_info:
        vehicle_from_dict(d)
    _check_error(exc_info, "max_speed", "42.0")


def test_missing_key_raises():
    # A required field missing from a TOML table: named, value None.
    d = vehicle_to_dict(monospinner())
    del d["inertia"]
    with pytest.raises(ValueError) as exc_info:
        vehicle_from_dict(d)
    _check_error(exc_info, "inertia", "None")


def test_bad_toml_syntax_raises(tmp_path):
    # TOML syntax errors are reported as VehicleValidationError naming the file (field '<toml>').
    p = tmp_path / "broken.toml"
    p.write_text('name = "x"\nmass = = 0.2\n')
    with pytest.raises(ValueError) as exc_info:
        load_toml(p)
    _check_error(exc_info, "<toml>", str(p))


def test_toml_string_where_number(tmp_path):
    # SPEC §2.1 (invalid TOML input). A quoted number in TOML is a string, not a number.
    text = dump_toml(monospinner()).replace("mass = 0.208", 'mass = "0.208"')
    p = tmp_path / "strmass.toml"
    p.write_text(text)
    with pytest.raises(ValueError) as exc_info:
        load_toml(p)
    _check_error(exc_info, "mass", "'0.208'")


def test_toml_wrong_shape(tmp_path):
    # SPEC §2.1: wrong shapes raise, naming field and value.
    text = dump_toml(monospinner()).replace("r_P = [0.184, -0.0343, 0.0]", "r_P = [0.184, -0.0343]")
    p = tmp_path / "shape.toml"
    p.write_text(text)
    with pytest.raises(ValueError) as exc_info:
        load_toml(p)
    _check_error(exc_info, "r_P", "[0.184, -0.0343]")


def test_rotor_band_non_numeric_names_field():
    # SPEC §2.1: the message must name the field and its value (here the rotor band of Table 2).
    with pytest.raises(ValueError) as exc_info:
        monospinner().replace(rotor_speed_band=["fast", 1.2])
    _check_error(exc_info, "rotor_speed_band", "'fast'")


def test_complex_inertia_rejected():
    # SPEC §2.1: invalid inertia must raise (a complex matrix is not a real SPD inertia).
    # Outside pytest's warning filter the cast only warns; reproduce that here.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError) as exc_info:
            monospinner().replace(inertia=np.diag([1e-3, 2e-3, 3e-3]) * (1 + 1j))
    _check_error(exc_info, "inertia", "j")


# ----------------------------------------------------------------------------- TOML round trip
@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_toml_round_trip_exact(name, tmp_path):
    # SPEC §2.1 "Vehicles load from TOML files as well"; vehicle.dump_toml docstring (exact round trip).
    # dump_toml -> load_toml reproduces every field bit for bit (floats written with repr).
    v = CATALOGUE[name]()
    p = tmp_path / f"{name}.toml"
    dump_toml(v, p)
    w = load_toml(p)
    assert w == v
    for k in FIELDS:
        a, b = getattr(v, k), getattr(w, k)
        if k in NUMERIC:
            a, b = np.asarray(a), np.asarray(b)
            assert a.shape == b.shape and a.dtype == b.dtype
            assert np.array_equal(a, b), k  # exact (tolerance 0)
        else:
            assert a == b, k
    assert get_vehicle(str(p)) == v  # the file path form of get_vehicle


# ----------------------------------------------------------------------------- units and sources
@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_every_numeric_field_has_a_unit(name):
    # SPEC §2 "Parameters (SI units)"; STYLE: a unit on every entry.
    v = CATALOGUE[name]()
    assert set(FIELDS) - {"sources"} == set(FIELD_DOCS)  # every field documented
    assert set(FIELD_UNITS) == NUMERIC
    for k in NUMERIC:
        assert FIELD_UNITS[k].strip(), k
        assert np.asarray(getattr(v, k)).dtype == float, k




@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_every_field_has_a_source(name):
    # STYLE "Models and parameters": a source on every entry; vehicle.py module docstring.
    v = CATALOGUE[name]()
    missing = sorted(k for k in FIELDS if k != "sources" and not str(v.sources.get(k, "")).strip())
    assert missing == []


# ----------------------------------------------------------------------------- three-body -> CoM
def test_three_body_to_com_by_hand():
    # Bernardes2023 Table 1, (6)-(7) (J = J_b + J_s + J_p + J_m, J_m = (m_s h_S^2 + m_p h_P^2) diag(1,1,0)),
    # (18) (Delta_m = m_s h_S - m_p h_P), parallel-axis shift to the CoM (SPEC §2.1).
    tb = three_body_to_com(**BERNARDES2023_TABLE1)
    m = 0.210018 + 0.200685 + 0.006719  # = 0.417422 kg
    delta_m = 0.200685 * 0.145 - 0.006719 * 0.083  # = 0.029099325 - 0.000557677 = 0.028541648 kg m
    z_c = -delta_m / m  # = -0.068376003 m (CoM below the main-body origin)
    J_m = 0.200685 * 0.145**2 + 0.006719 * 0.083**2  # = 0.004219402 + 0.000046287 = 0.004265689 kg m^2
    I_xx = 0.0010026 + 0.0001794 + J_m - m * z_c**2  # = 0.001182 + 0.004265689 - 0.001951564 = 0.003496126 kg m^2
    # (about the CoM, without the propeller, whose inertia I_P enters separately)
    I_yy = 0.0010026 + 0.0000387 + J_m - m * z_c**2  # = 0.003355426 kg m^2
    I_zz = 0.0001831 + 0.0001928  # no parallel-axis term about the spin axis
    # spinlin's conversion against the hand formulas (rounding) and against the decimals worked out in
    # the comments (their printed precision, 1e-9)
    assert abs(tb["mass"] - m) <= 1e-15 and abs(tb["mass"] - 0.417422) <= 1e-15  # tolerance: rounding
    assert abs(tb["Delta_m"] - delta_m) <= 1e-15 and abs(tb["Delta_m"] - 0.028541648) <= 1e-15
    assert abs(tb["z_c"] - z_c) <= 1e-15 and abs(tb["z_c"] - (-0.068376003)) <= 1e-9
    np.testing.assert_allclose(tb["inertia"], np.diag([I_xx, I_yy, I_zz]), rtol=1e-13, atol=1e-18)
    assert abs(tb["inertia"][0, 0] - 0.003496126) <= 1e-9 and abs(tb["inertia"][1, 1] - 0.003355426) <= 1e-9
    np.testing.assert_allclose(tb["r_P"], [0.0, 0.0, 0.083 - z_c], rtol=1e-15, atol=1e-15)  # r_P = (h_P - z_c) e_z
    assert tb["I_Pd"] == 0.5 * (0.0 + 1.05e-5) and tb["I_Pz"] == 1.061e-4  # (4): J_pd = (J_px + J_py)/2
    # the catalogue vehicle uses these values (SPEC §2.1)
    v = bernardes2023()
    assert abs(v.mass - m) <= 1e-15 and abs(v.body_origin_z - (-z_c)) <= 1e-15
    assert abs(v.kappa - 1.08e-8 / 5.24e-6) <= 1e-18  # (25) k = k_tau / k_f
    K_z = 1.08e-8 * (1 / 0.02 + 1) ** 2  # (33): 2.80908e-5
    np.testing.assert_allclose(v.K_d, [15 * K_z, 15 * K_z, K_z], rtol=1e-15)
    assert abs(v.K_d[2] - 2.80908e-5) <= 1e-12  # the printed decimals of the comment


def test_three_body_inertia_is_parallel_axis_of_point_masses():
    # Independent route: inertia about the CoM of the point-mass battery/propeller plus own inertias.
    T = BERNARDES2023_TABLE1
    tb = three_body_to_com(**T)
    z_c = tb["z_c"]
    pts = [(T["m_b"], 0.0), (T["m_s"], -T["h_S"]), (T["m_p"], T["h_P"])]
    transverse = sum(mi * (zi - z_c) ** 2 for mi, zi in pts)
    I = np.diag(T["J_b"]) + np.diag(T["J_s"]) + transverse * np.diag([1.0, 1.0, 0.0])
    np.testing.assert_allclose(tb["inertia"], I, rtol=1e-13, atol=1e-18)
    # CoM definition: sum m_i (z_i - z_c) = 0
    assert abs(sum(mi * (zi - z_c) for mi, zi in pts)) <= 1e-16


# ----------------------------------------------------------------------------- get_vehicle
def test_get_vehicle_unknown_name():
    # catalogue.get_vehicle: neither a catalogue name (SPEC §2.1) nor a TOML file -> UnknownVehicleError.
    with pytest.raises(UnknownVehicleError) as exc_info:
        get_vehicle("no_such_vehicle")
    assert isinstance(exc_info.value, ValueError)
    assert "no_such_vehicle" in str(exc_info.value)
    with pytest.raises(UnknownVehicleError):
        get_vehicle("/nonexistent/dir/vehicle.toml")


def test_get_vehicle_catalogue_names():
    # SPEC §2.1 catalogue names resolve to the factories.
    for name in CATALOGUE:
        assert get_vehicle(name) == CATALOGUE[name]()
        assert get_vehicle(name).name == name


def test_hover_rotor_speed_balances_the_weight():
    """Bernardes2023 (79): k_f Omega_h^2 = m g."""
    from spinlin.model.catalogue import bernardes2023, monospinner
    from spinlin.model.vehicle import GRAVITY

    for v in (bernardes2023(), monospinner()):
        assert v.k_f * v.hover_rotor_speed**2 == pytest.approx(v.mass * GRAVITY, rel=1e-14)
