"""Multicopter vehicles (issue #13; SPEC-multicopter §2, §5.1, §6, §7): TOML, validation, catalogue, converter."""

import json
import math

import numpy as np
import pytest

from spinlin import cli
from spinlin.errors import InputError, VehicleValidationError
from spinlin.model.catalogue import bernardes2023, get_vehicle, monospinner
from spinlin.model.multicopter import (Multicopter, Propeller, as_multicopter, dump_multicopter_toml,
                                       load_multicopter_toml, multicopter_from_dict)
from spinlin.model.multicopter_catalogue import MULTICOPTER_CATALOGUE, bispinner, eccentric_quadrotor, quadrotor

# The bispinner file of issue #13, verbatim (comments included).
ISSUE_TOML = """\
name = "bispinner"
kind = "multicopter"
mass = 0.38                        # kg
inertia = [[2.7e-4, 6.5e-5, 0.0], [6.5e-5, 3.3e-3, 0.0], [0.0, 0.0, 3.4e-3]]  # kg m^2, without propeller spin inertia
K_d = [0.0, 3.6e-5, 7.2e-5]        # N m s^2: a 3-vector (diagonal) or a 3x3 matrix, body frame
[[propellers]]                     # every propeller axis is z_B
position = [0.17, 0.0, 0.0]        # m, thrust point relative to the CoM, body frame
spin = -1                          # intended sense of rotation about z_B (+1 or -1); thrust is positive in it
kappa_f = 6.41e-6                  # N s^2, magnitude
kappa_tau = 1.1e-7                 # N m s^2
I_P = 1.5e-5                       # kg m^2, spin inertia of propeller + rotor
# I_Pd = 0.0                       # optional, kg m^2: transverse inertia of the spinning part (the monospinner has one)
f_min = 0.2                        # N
f_max = 3.8                        # N
failed = false                     # optional; a failed propeller gives no thrust, torque or inertia
[[propellers]]
position = [-0.17, 0.0, 0.0]
spin = -1
kappa_f = 6.41e-6
kappa_tau = 1.1e-7
I_P = 1.5e-5
f_min = 0.2
f_max = 3.8
"""


def test_issue_toml_is_the_catalogue_bispinner(tmp_path):
    # issue #13 "Vehicle files": the printed file loads and has the parameters of SPEC-multicopter §7 (78)-(79)
    p = tmp_path / "bi.toml"
    p.write_text(ISSUE_TOML)
    v = get_vehicle(p)
    ref = bispinner()
    assert isinstance(v, Multicopter) and v.kind == "multicopter"
    np.testing.assert_array_equal(v.inertia, ref.inertia)
    np.testing.assert_array_equal(v.K_d, np.diag([0.0, 3.6e-5, 7.2e-5]))
    assert [p.position.tolist() for p in v.propellers] == [[0.17, 0.0, 0.0], [-0.17, 0.0, 0.0]]
    assert [(p.spin, p.kappa_f, p.kappa_tau, p.I_P, p.I_Pd, p.f_min, p.f_max, p.failed) for p in v.propellers] == \
        [(-1, 6.41e-6, 1.1e-7, 1.5e-5, 0.0, 0.2, 3.8, False)] * 2


@pytest.mark.parametrize("name", sorted(MULTICOPTER_CATALOGUE))
def test_toml_round_trip_exact(name, tmp_path):
    v = get_vehicle(name)
    p = tmp_path / f"{name}.toml"
    text = dump_multicopter_toml(v, p)
    assert p.read_text() == text and list(tmp_path.iterdir()) == [p]  # atomic write leaves no temporary file
    back = load_multicopter_toml(p)
    assert back == v and back.sources == v.sources
    assert get_vehicle(str(p)) == v  # get_vehicle dispatches on kind = "multicopter"


def test_full_drag_matrix_round_trip(tmp_path):
    K = [[1e-4, 2e-5, 0.0], [2e-5, 1e-4, 0.0], [0.0, 0.0, 2e-4]]
    v = quadrotor().replace(K_d=K)
    p = tmp_path / "k.toml"
    dump_multicopter_toml(v, p)
    assert "K_d = [[" in p.read_text()
    np.testing.assert_array_equal(load_multicopter_toml(p).K_d, K)


def test_catalogue_layout_and_failures():
    # SPEC-multicopter §1 layout, (53)-(54) handedness, §5.1 parameters, §7 spinners
    q = quadrotor()
    assert [p.position.tolist() for p in q.propellers] == [[0.17, 0, 0], [0, 0.17, 0], [-0.17, 0, 0], [0, -0.17, 0]]
    assert [p.spin for p in q.propellers] == [-1, 1, -1, 1]  # kappa_fi = (-1)^i kappa_f
    assert q.mass == 0.5 and np.allclose(np.diag(q.inertia), [2.7e-3, 2.7e-3, 5.2e-3], rtol=0, atol=1e-18)
    for name, working in [("quadrotor-fail4", (0, 1, 2)), ("quadrotor-fail24", (0, 2)),
                          ("quadrotor-fail34", (0, 1)), ("quadrotor-fail234", (0,))]:
        assert get_vehicle(name).working == working
    for name, n in [("quadspinner", 4), ("trispinner", 3), ("bispinner", 2)]:
        v = get_vehicle(name)
        assert v.n_propellers == n and {p.spin for p in v.propellers} == {-1}
    t = get_vehicle("trispinner")
    ang = sorted(math.degrees(math.atan2(p.position[1], p.position[0])) % 360 for p in t.propellers)
    np.testing.assert_allclose(ang, [0, 120, 240], atol=1e-9)
    assert all(k in q.sources for k in ("mass", "inertia", "K_d", "kappa_f", "kappa_tau", "I_P", "f_max"))


@pytest.mark.parametrize("rho", [0.0, 0.3, 1.2])
def test_eccentric_factory_parallel_axis(rho):
    # SPEC-multicopter §6: total 0.6 kg, CoM at rho/6 towards propeller 1, I = I_B + (rho^2/12) diag(0, 1, 1)
    v = eccentric_quadrotor(rho)
    assert abs(v.mass - 0.6) < 1e-15
    np.testing.assert_allclose(v.inertia, np.diag([2.7e-3, 2.7e-3, 5.2e-3]) + rho**2 / 12 * np.diag([0, 1, 1]),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(v.propellers[0].position, [0.17 - rho / 6, 0, 0], atol=1e-15)
    np.testing.assert_allclose(v.propellers[2].position, [-0.17 - rho / 6, 0, 0], atol=1e-15)
    with pytest.raises(InputError, match="rho"):
        eccentric_quadrotor(-0.1)


def test_monospinner_converter():
    m = monospinner()
    mc = as_multicopter(m)
    (p,) = mc.propellers
    # left-handed (Zhang2019 (3)): rotor about -n_P -> spin -1; kappa_tau = kappa k_f; I_P = I_Pz; I_Pd kept
    assert p.spin == -1 and p.kappa_f == m.k_f and abs(p.kappa_tau - m.kappa * m.k_f) <= 1e-22
    assert (p.I_P, p.I_Pd, p.f_min, p.f_max) == (m.I_Pz, m.I_Pd, m.f_min, m.f_max)
    np.testing.assert_array_equal(p.position, m.r_P)
    assert as_multicopter(m.replace(handedness="right")).propellers[0].spin == 1
    for bad, field in [(bernardes2023(), "kind"), (m.replace(thrust_speed="relative"), "thrust_speed"),
                       (m.replace(gyro="off"), "gyro")]:
        with pytest.raises(InputError) as exc:
            as_multicopter(bad)
        assert exc.value.field == field


def _prop(**kw):
    d = dict(position=[0.17, 0, 0], spin=-1, kappa_f=6.41e-6, kappa_tau=1.1e-7, I_P=1.5e-5, f_min=0.2, f_max=3.8)
    d.update(kw)
    return d


@pytest.mark.parametrize("change, field", [
    ({"mass": -1.0}, "mass"),
    ({"inertia": [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 5e-3]]}, "inertia"),  # triangle inequality
    ({"K_d": [-1e-4, 0, 0]}, "K_d"),
    ({"propellers": []}, "propellers"),
    ({"propellers": [_prop(spin=0)]}, "propellers[0].spin"),
    ({"propellers": [_prop(), _prop(kappa_f=-6e-6)]}, "propellers[1].kappa_f"),
    ({"propellers": [_prop(f_max=0.1)]}, "propellers[0].f_max"),
    ({"propellers": [_prop(position=[0.1, 0.0])]}, "propellers[0].position"),
    ({"propellers": [_prop(colour="red")]}, "propellers[0].colour"),
    ({"propellers": [_prop(failed=True)]}, "propellers"),
    ({"wings": 2}, "wings"),
])
def test_validation_names_the_field(change, field):
    base = dict(name="x", kind="multicopter", mass=0.5, inertia=np.diag([2.7e-3, 2.7e-3, 5.2e-3]).tolist(),
                K_d=[0.7e-4, 0.7e-4, 1.4e-4], propellers=[_prop()])
    base.update(change)
    with pytest.raises(VehicleValidationError) as exc:
        multicopter_from_dict(base)
    assert exc.value.field == field


def test_missing_propeller_field_is_one_line_cli_error(tmp_path, capsys):
    bad = ISSUE_TOML.replace("kappa_tau = 1.1e-7                 # N m s^2\n", "", 1)
    p = tmp_path / "bad.toml"
    p.write_text(bad)
    assert cli.main(["hover", str(p)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert "propellers[0].kappa_tau" in err and "is required" in err


def test_cli_hover_json_keys(capsys):
    # issue #13: JSON keys omega_B, rotor_speeds, thrusts, power, hover_radius, n, feasible, rule
    assert cli.main(["hover", "quadrotor-fail24", "--json"]) == 0
    out, err = capsys.readouterr()
    d = json.loads(out)
    assert err == "" and {"omega_B", "rotor_speeds", "thrusts", "power", "hover_radius", "n", "feasible",
                          "rule"} <= set(d)
    # SPEC-multicopter §10 two opposing: (643.1, 0, 643.1, 0) rad/s, P = 54.13 W (half a unit of the last digit)
    np.testing.assert_allclose(d["rotor_speeds"], [643.1, 0, 643.1, 0], atol=0.05)
    assert abs(d["power"] - 54.13) <= 0.005 and d["feasible"] is True and d["rule"] == "min-power"
    assert cli.main(["hover", "quadrotor-fail24", "--rule", "nope"]) == 2
    assert "--rule" in capsys.readouterr().err


def test_propeller_direct_construction():
    p = Propeller(position=[0, 0, 0], spin=1, kappa_f=1e-6, kappa_tau=1e-8, I_P=0.0, f_min=0.0, f_max=math.inf)
    assert p.f_max == math.inf and p.kappa == pytest.approx(1e-2, rel=1e-12)
    with pytest.raises(VehicleValidationError):
        Propeller(position=[0, 0, 0], spin=True, kappa_f=1e-6, kappa_tau=1e-8, I_P=0.0, f_min=0.0, f_max=1.0)


def test_cli_toml_and_unsupported_commands(capsys, tmp_path):
    # `spinlin vehicles --toml NAME` prints a multicopter as an editable file that loads back to the same vehicle
    assert cli.main(["vehicles", "--toml", "quadrotor-fail4"]) == 0
    p = tmp_path / "q.toml"
    p.write_text(capsys.readouterr().out)
    assert load_multicopter_toml(p) == get_vehicle("quadrotor-fail4")
    # a controller that does not apply to multicopters is refused in one line (no traceback)
    assert cli.main(["simulate", "quadrotor", "--controller", "lqr-attitude"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "multicopter" in err
    # ... also the sweep, before anything is written (it tracebacked in vehicle_fingerprint)
    out = tmp_path / "sweep"
    assert cli.main(["sweep", "--study", "saturation", "--vehicle", "quadrotor", "--param", "sigma_actuator=0.1,0.2",
                     "--seed", "1", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "multicopter" in err and "Traceback" not in err
    assert not out.exists()
