"""Tests of the ``spinlin`` command line (:mod:`spinlin.cli`).

Every subcommand is run in-process through ``main([...])`` in both output modes
(tables and ``--json``); the JSON numbers must agree with the library to 1e-12.
Bad input must give exit status 2 and exactly one ``spinlin: error: ...`` line on
stderr (no traceback) unless ``--debug`` is given.  One test runs the installed
console script (and ``python -m spinlin``) end to end in a subprocess.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spinlin import cli

from cli_helpers import run  # noqa: E402 (tests/ is on sys.path under pytest)
from spinlin.model.catalogue import CATALOGUE, bernardes2023, monospinner
from spinlin.analysis.controllability import pbh, reduced_tests
from spinlin.cli.common import OptionError
from spinlin.errors import (InfeasibleHover, NoHoverSolution, NotStabilizableError, UnknownVehicleError,
                            VehicleValidationError)
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.linearize import FULL_STATES, discretize, linearize
from spinlin.analysis.lqr import lqr_for_vehicle
from spinlin.model.vehicle import dump_toml

ATOL = 1e-12




def run_json(capsys, *argv):
    """Run with ``--json``; check that stdout is exactly one JSON object and return it."""
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    assert err == ""
    assert out.count("\n") == 1 and out.endswith("\n")
    obj = json.loads(out)  # raises on trailing garbage
    assert isinstance(obj, dict)
    return obj


def close(a, b, atol=ATOL):
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=0, atol=atol)


def cplx_pairs(values):
    return [[complex(v).real, complex(v).imag] for v in values]


# ---------------------------------------------------------------------------- parser
class TestParser:
    def test_subcommands_and_defaults(self):
        a = cli.parse_args(["hover", "monospinner"])
        assert (a.command, a.vehicle, a.all, a.json, a.debug, a.gyro) == ("hover", "monospinner", False, False, False, None)
        a = cli.parse_args(["linearize", "x.toml", "--reduced", "--motor", "--dt", "0.001"])
        assert (a.reduced, a.motor, a.dt) == (True, True, 0.001)
        a = cli.parse_args(["lqr", "case1"])
        assert a.dt is None
        assert cli.parse_args(["vehicles"]).command == "vehicles"
        assert cli.parse_args(["controllability", "case3"]).vehicle == "case3"

    @pytest.mark.parametrize("argv", [["--json", "--debug", "hover", "m"], ["hover", "m", "--json", "--debug"],
                                      ["--json", "hover", "m", "--debug"]])
    def test_global_flags_either_side(self, argv):
        a = cli.parse_args(argv)
        assert a.json and a.debug

    def test_choices(self):
        assert cli.parse_args(["hover", "m", "--gyro", "off"]).gyro == "off"
        assert cli.parse_args(["lqr", "m", "--thrust-speed", "relative"]).thrust_speed == "relative"
        with pytest.raises(SystemExit) as e:
            cli.parse_args(["hover", "m", "--gyro", "bogus"])
        assert e.value.code == 2

    @pytest.mark.parametrize("argv", [[], ["fly", "monospinner"], ["hover"], ["lqr", "monospinner", "--dt", "abc"],
                                      ["hover", "monospinner", "--gyro", "bogus"], ["vehicles", "--all"]])
    def test_usage_errors_exit_2(self, capsys, argv):
        code, out, err = run(capsys, *argv)
        assert code == 2 and out == ""
        assert "spinlin" in err and "error:" in err and "Traceback" not in err

    def test_help_and_version_exit_0(self, capsys):
        code, out, _ = run(capsys, "--help")
        assert code == 0 and "controllability" in out
        code, out, _ = run(capsys, "--version")
        assert code == 0 and out.startswith("spinlin ")

    def test_main_reads_sys_argv(self, capsys, monkeypatch):
        monkeypatch.setattr(sys, "argv", ["spinlin", "hover", "monospinner", "--json"])
        assert cli.main() == 0
        assert "omega_B" in json.loads(capsys.readouterr().out)


# ---------------------------------------------------------------------------- vehicles
def test_vehicles_text(capsys):
    code, out, err = run(capsys, "vehicles")
    assert code == 0 and err == ""
    lines = out.split("\n\n")[0].splitlines()
    assert "mass [kg]" in lines[0] and "hover thrust [N]" in lines[0] and "thrust/f_max [%]" in lines[0]
    assert set(lines[1]) <= {"-", " "}
    assert len(lines) == 2 + len(CATALOGUE)
    for name, line in zip(CATALOGUE, lines[2:]):
        assert line.split()[0] == name
    mono = next(l for l in lines if l.startswith("monospinner"))
    assert "75.0" in mono  # hover thrust ~ 75 % of f_max, Zhang2019 Sec. 5.2.1 / SPEC §2.1


# issue #13: the multicopter catalogue in the listing (Mueller2016 Sec. 5.1, 5.2, 7: masses 0.50, 0.44, 0.38 kg)
MULTI = {"quadrotor": ("4/4", 0.5), "quadrotor-fail4": ("3/4", 0.5), "quadrotor-fail24": ("2/4", 0.5),
         "quadrotor-fail34": ("2/4", 0.5), "quadrotor-fail234": ("1/4", 0.5), "quadspinner": ("4/4", 0.5),
         "trispinner": ("3/3", 0.44), "bispinner": ("2/2", 0.38)}


def test_vehicles_lists_multicopters(capsys):
    code, out, err = run(capsys, "vehicles")
    assert code == 0 and err == ""
    block = out.split("\n\n")[1].splitlines()
    assert block[0].startswith("multicopters") and "propellers working/total" in block[1]
    assert set(block[2]) <= {"-", " "}
    assert [l.split()[0] for l in block[3:]] == list(MULTI)
    for line in block[3:]:
        name, kind, wt, mass = line.split()[:4]
        assert kind == "multicopter" and (wt, float(mass)) == MULTI[name]
        assert "Mueller2016 Sec. " in line
    assert "propellers 2, 4 failed" in next(l for l in block if l.startswith("quadrotor-fail24 "))
    assert "propeller 4 failed" in next(l for l in block if l.startswith("quadrotor-fail4 "))
    d = run_json(capsys, "vehicles")
    assert [m["name"] for m in d["multicopters"]] == list(MULTI)
    for m in d["multicopters"]:
        wt, mass = MULTI[m["name"]]
        assert f"{m['propellers_working']}/{m['propellers_total']}" == wt and m["mass"] == mass
        assert m["kind"] == "multicopter" and m["source"].startswith("Mueller2016 Sec. ")


def test_vehicles_json(capsys):
    d = run_json(capsys, "vehicles")
    assert [v["name"] for v in d["vehicles"]] == list(CATALOGUE)
    for item in d["vehicles"]:
        v = CATALOGUE[item["name"]]()
        h = solve_hover(v)
        assert item["kind"] == v.kind
        close(item["mass"], v.mass)
        close(item["hover_thrust"], h.thrust)
        close(item["omega_bar"], h.omega_bar)
        if math.isfinite(v.f_max):
            close(item["thrust_fraction"], h.thrust_fraction)
        else:
            assert item["f_max"] is None and item["thrust_fraction"] is None  # inf is not JSON


# ---------------------------------------------------------------------------- hover
HOVER_KEYS = {"omega_B": (3,), "thrust": (), "omega_bar": (), "n_a_B": (3,), "R_CB": (3, 3), "s_C": (3,),
              "v_C": (3,), "residual": ()}


def check_hover_dict(d, h):
    for k, shape in HOVER_KEYS.items():
        assert np.shape(d[k]) == shape, k
    ref = h.as_dict()
    for k in HOVER_KEYS:
        close(d[k], ref[k])


def test_hover_json_monospinner(capsys):
    d = run_json(capsys, "hover", "monospinner")
    h = solve_hover(monospinner())
    check_hover_dict(d, h)
    assert d["thrust"] == pytest.approx(h.thrust, abs=ATOL)
    # SPEC §2.1 (independent implementation): omega_bar_B = (6.616, -2.029, 24.713) rad/s,
    # f_bar_P = 2.1190 N, n_P^C = (-0.2697, 0, 0.9630), s_x^C = 4.17 mm, v_y^C = 0.107 m/s.
    close(d["omega_B"], [6.616, -2.029, 24.713], atol=1e-3)
    close(d["thrust"], 2.1190, atol=1e-3)
    close(d["n_P_C"], [-0.2697, 0.0, 0.9630], atol=1e-3)
    close(d["s_C"][0], 4.17e-3, atol=1e-5)
    close(d["v_C"][1], 0.107, atol=1e-3)
    close(np.array(d["R_CB"]) @ np.array(d["R_CB"]).T, np.eye(3))
    assert d["vehicle"] == "monospinner" and d["residual"] < 1e-10


def test_hover_json_bernardes2023(capsys):
    d = run_json(capsys, "hover", "bernardes2023")
    v = bernardes2023()
    check_hover_dict(d, solve_hover(v))
    # SPEC §2.1: upright spin (0, 0, 17.3335) rad/s, f = m g
    close(d["omega_B"], [0.0, 0.0, 17.3335], atol=1e-3)
    close(d["thrust"], v.weight, atol=1e-9)
    assert d["degenerate_c_frame"] is True


def test_hover_all_json(capsys):
    d = run_json(capsys, "hover", "monospinner", "--all")
    sols = solve_hover(monospinner(), all_solutions=True)
    assert d["count"] == len(sols) == len(d["solutions"]) >= 1
    for s_json, s in zip(d["solutions"], sols):
        check_hover_dict(s_json, s)
    # top level is the default solution, as without --all
    check_hover_dict(d, solve_hover(monospinner()))


def test_hover_text(capsys):
    code, out, err = run(capsys, "hover", "monospinner")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0].startswith("relaxed hover of monospinner")
    assert lines[1].split()[:2] == ["quantity", "value"] and "unit" in lines[1]
    row = next(l for l in lines if l.startswith("omega_B"))
    assert row.split()[1:5] == ["6.6163", "-2.0291", "24.713", "rad/s"]
    assert next(l for l in lines if l.startswith("thrust ")).split()[1:3] == ["2.119", "N"]
    code, out, _ = run(capsys, "hover", "monospinner", "--all")
    assert code == 0 and "solution 1 of" in out


def test_hover_from_toml_path(capsys, tmp_path):
    p = tmp_path / "mono.toml"
    dump_toml(monospinner(), p)
    d_file = run_json(capsys, "hover", str(p))
    d_cat = run_json(capsys, "hover", "monospinner")
    check_hover_dict(d_file, solve_hover(monospinner()))
    assert d_file == d_cat


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_vehicles_toml_round_trip(capsys, tmp_path, name):
    """``spinlin vehicles --toml NAME`` prints a file that ``spinlin hover FILE`` reads back as NAME."""
    code, out, err = run(capsys, "vehicles", "--toml", name)
    assert code == 0 and err == "" and out.startswith("# spinlin vehicle; units: ")
    p = tmp_path / f"{name}.toml"
    p.write_text(out)
    d_file = run_json(capsys, "hover", str(p))
    d_cat = run_json(capsys, "hover", name)
    assert {k: v for k, v in d_file.items() if k != "vehicle"} == {k: v for k, v in d_cat.items() if k != "vehicle"}
    d = run_json(capsys, "vehicles", "--toml", name)
    assert d["vehicle"] == name and d["toml"] == out
    # an edited copy is a new vehicle: 10 % more mass, 10 % more hover thrust
    mono = tmp_path / "heavy.toml"
    mono.write_text(out.replace(f'name = "{name}"', 'name = "heavy"'))
    if name == "monospinner":
        mono.write_text(mono.read_text().replace("mass = 0.208\n", "mass = 0.2288\n"))
        heavy = run_json(capsys, "hover", str(mono))
        assert heavy["vehicle"] == "heavy"
        assert heavy["thrust"] == pytest.approx(1.1 * d_cat["thrust"], rel=1e-9)


def test_vehicles_toml_unknown(capsys):
    check_one_line_error(*run(capsys, "vehicles", "--toml", "nope"), "unknown vehicle 'nope'")


def test_gyro_override(capsys):
    d = run_json(capsys, "hover", "monospinner", "--gyro", "off")
    check_hover_dict(d, solve_hover(monospinner().replace(gyro="off")))
    assert abs(d["thrust"] - solve_hover(monospinner()).thrust) > 1e-6  # the switch does something


# ---------------------------------------------------------------------------- linearize
@pytest.mark.parametrize("reduced,motor", [(False, False), (True, False), (False, True), (True, True)])
def test_linearize_json_monospinner(capsys, mono, mono_hover, reduced, motor):
    flags = (["--reduced"] if reduced else []) + (["--motor"] if motor else [])
    d = run_json(capsys, "linearize", "monospinner", *flags)
    m = linearize(mono, mono_hover, reduced=reduced, motor=motor)
    n = 12 - reduced + motor
    states = [s for s in FULL_STATES if not (reduced and s == "psi")] + (["f_P"] if motor else [])
    assert d["states"] == states == list(m.states)
    assert d["inputs"] == (["f_com"] if motor else ["f_P"])
    assert np.shape(d["A"]) == (n, n) and np.shape(d["B"]) == (n, 1)
    close(d["A"], m.A)
    close(d["B"], m.B)
    if not motor:
        # SPEC §2.1: A_S^C and B_S^C of the independent implementation (<= 1e-3)
        idx = [states.index(s) for s in "pqr"]
        A = np.array(d["A"])
        close(A[np.ix_(idx, idx)], [[-3.717, -16.735, 1.508], [19.916, 0.443, 10.905], [-0.098, -6.781, -0.521]],
              atol=1e-3)
        close(np.array(d["B"])[idx, 0], [-9.130, -66.041, 3.153], atol=1e-3)


def test_linearize_json_bernardes_and_dt(capsys, bern, bern_hover):
    d = run_json(capsys, "linearize", "bernardes2023")
    assert d["inputs"] == ["F_x^C", "F_y^C", "F_z^C"] and np.shape(d["B"]) == (12, 3)
    close(d["A"], linearize(bern, bern_hover).A)
    d = run_json(capsys, "linearize", "bernardes2023", "--reduced", "--dt", "0.001")
    md = discretize(linearize(bern, bern_hover, reduced=True), 0.001)
    assert d["dt"] == 0.001 and d["discrete"] is True and len(d["states"]) == 11
    close(d["A"], md.A)
    close(d["B"], md.B)


def test_linearize_text(capsys):
    code, out, err = run(capsys, "linearize", "monospinner", "--reduced")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert "11 states" in lines[0] and "continuous" in lines[0]
    header = next(l for l in lines if l.strip().startswith("state ") and "s_x" in l)
    assert header.split() == ["state"] + [s for s in FULL_STATES if s != "psi"]
    assert any("f_P [N]" in l for l in lines)  # B column with unit
    row_p = next(l for l in lines if l.strip().startswith("p ") and "state" not in l)
    assert row_p.split()[-3:] == ["-3.717", "-16.73", "1.508"]  # A_S^C first row, SPEC §2.1
    code, out, _ = run(capsys, "linearize", "monospinner", "--dt", "0.001")
    assert code == 0 and "discrete (ZOH, dt = 0.001 s)" in out


# ---------------------------------------------------------------------------- controllability
REPORT_KEYS = {"controllable", "stabilizable", "margin", "modes"}


def check_report(d, rep):
    assert REPORT_KEYS <= set(d)
    assert d["controllable"] is rep.controllable and d["stabilizable"] is rep.stabilizable
    assert len(d["modes"]) == len(rep.modes)
    for mj, m in zip(d["modes"], rep.modes):
        assert {"eigenvalue", "sigma_min", "controllable"} <= set(mj)
        close(mj["eigenvalue"], [m.eigenvalue.real, m.eigenvalue.imag])
        close(mj["sigma_min"], m.sigma_min)
        assert mj["controllable"] is bool(m.controllable)
    if math.isfinite(rep.margin):
        close(d["margin"], rep.margin)
    else:
        assert d["margin"] is None


def test_controllability_json_monospinner(capsys, mono, mono_hover):
    d = run_json(capsys, "controllability", "monospinner")
    full = linearize(mono, mono_hover)
    red = linearize(mono, mono_hover, reduced=True)
    check_report(d["full"], pbh(full.A, full.B))
    check_report(d["reduced"], pbh(red.A, red.B))
    # SPEC §4 / Zhang2019 Sec. 3.2: the full 12-state system is never stabilisable; the
    # monospinner's reduced system is controllable.
    assert d["full"]["stabilizable"] is False and d["full"]["controllable"] is False
    assert d["reduced"]["controllable"] is True and d["reduced"]["stabilizable"] is True
    assert d["full"]["margin"] < d["tol"] < d["reduced"]["margin"]
    # the three-fold +-omega_bar i eigenvalue (SPEC §2.1: +-25.66i (x3)) is one mode of multiplicity 3
    spin = [m for m in d["reduced"]["modes"] if abs(abs(m["eigenvalue"][1]) - 25.66) < 1e-2]
    assert [m["multiplicity"] for m in spin] == [3, 3]
    rt = reduced_tests(red).as_dict()
    assert set(d["reduced_tests"]) >= {"det_U0", "det_Ui", "U0_sigma", "Ui_sigma", "Us"}
    close(d["reduced_tests"]["det_U0"], rt["det_U0"], atol=1e-9)  # |det| ~ 3e3
    close(d["reduced_tests"]["det_Ui"], rt["det_Ui"], atol=1e-9)
    close(d["reduced_tests"]["U0_sigma"], rt["U0_sigma"])
    close(d["reduced_tests"]["Ui_sigma"], rt["Ui_sigma"])
    assert len(d["reduced_tests"]["Us"]) == 3
    for a, b in zip(d["reduced_tests"]["Us"], rt["Us"]):
        close(a["eigenvalue"], b["eigenvalue"])
        close(a["sigma_min"], b["sigma_min"])


def test_controllability_json_bernardes2023(capsys, bern, bern_hover):
    d = run_json(capsys, "controllability", "bernardes2023")
    red = linearize(bern, bern_hover, reduced=True)
    check_report(d["reduced"], pbh(red.A, red.B))
    # SPEC §4: both catalogue vehicles: full not stabilisable, reduced controllable
    assert d["full"]["stabilizable"] is False and d["reduced"]["controllable"] is True
    assert "reduced_tests" not in d  # single-input tests (37)-(39) are for fixed-axis vehicles


def test_controllability_json_case2(capsys):
    # Zhang2019 case 2: never stabilisable (modes +-omega_bar i), SPEC §4
    d = run_json(capsys, "controllability", "case2")
    assert d["reduced"]["stabilizable"] is False
    off = d["reduced"]["offending_modes"]
    assert off and all(abs(re) < 1e-9 and abs(im) > 1 for re, im in off)


def test_controllability_text(capsys, mono, mono_hover):
    code, out, err = run(capsys, "controllability", "monospinner")
    assert code == 0 and err == ""
    lines = out.splitlines()
    headers = [i for i, l in enumerate(lines) if "Re lambda [1/s]" in l]
    assert len(headers) == 2
    for h in headers:
        assert all(k in lines[h] for k in ("Im lambda [rad/s]", "mult", "sigma_min [-]", "controllable", "stable"))
    # one row per mode (clusters of repeated eigenvalues are one row)
    red = linearize(mono, mono_hover, reduced=True)
    n_modes = len(pbh(red.A, red.B).modes)
    rows = lines[headers[1] + 2: headers[1] + 2 + n_modes]
    assert all(len(r.split()) == 6 for r in rows)
    assert lines[headers[1] + 2 + n_modes].strip().startswith("verdict:")
    verdicts = [l for l in lines if "verdict:" in l]
    assert "NOT stabilisable" in verdicts[0] and verdicts[1].strip() == "verdict: controllable, stabilisable"
    assert sum("decades to threshold" in l for l in lines) == 2
    assert any(l.strip().startswith("U0 (37)") for l in lines)


# ---------------------------------------------------------------------------- lqr
def test_lqr_json_monospinner(capsys, mono):
    d = run_json(capsys, "lqr", "monospinner")
    ref = lqr_for_vehicle(mono)
    assert np.shape(d["K"]) == (1, 12)  # reduced + motor state, Zhang2019 (43)
    close(d["K"], ref.K)
    ev = np.array(d["closed_loop_eigenvalues"])
    assert ev.shape == (12, 2)
    close(ev, cplx_pairs(ref.closed_loop_eigenvalues))
    assert np.all(ev[:, 0] < 0)
    assert d["states"][-1] == "f_P" and d["inputs"] == ["f_com"]


def test_lqr_json_discrete_and_bernardes(capsys, mono, bern):
    d = run_json(capsys, "lqr", "monospinner", "--dt", "0.001")
    ref = lqr_for_vehicle(mono, dt=0.001)
    close(d["K"], ref.K)
    ev = np.array(d["closed_loop_eigenvalues"])
    close(ev, cplx_pairs(ref.closed_loop_eigenvalues))
    assert np.all(np.hypot(ev[:, 0], ev[:, 1]) < 1) and d["dt"] == 0.001
    d = run_json(capsys, "lqr", "bernardes2023")
    ref = lqr_for_vehicle(bern)
    assert np.shape(d["K"]) == (3, 11)
    close(d["K"], ref.K)
    close(d["closed_loop_eigenvalues"], cplx_pairs(ref.closed_loop_eigenvalues))


def test_lqr_text(capsys):
    code, out, err = run(capsys, "lqr", "monospinner")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert "motor-augmented reduced model (12 states" in lines[0]
    assert any("K[f_com]" in l and "K unit" in l for l in lines)
    assert next(l for l in lines if l.strip().startswith("phi ")).split()[1] == "N/rad"
    i = next(i for i, l in enumerate(lines) if "Re lambda [1/s]" in l)
    assert len(lines) - (i + 2) == 12  # one row per closed-loop eigenvalue
    code, out, _ = run(capsys, "lqr", "monospinner", "--dt", "0.001")
    assert code == 0 and "|z| [-]" in out


# ---------------------------------------------------------------------------- bad input
def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text) if isinstance(text, str) else p.write_bytes(text)
    return str(p)


@pytest.fixture
def bad_files(tmp_path):
    good = dump_toml(monospinner())
    assert "mass = 0.208\n" in good and good.startswith("# spinlin vehicle") and "\ninertia = [[0.00103," in good
    return {
        "negative_mass": _write(tmp_path, "neg.toml", good.replace("mass = 0.208\n", "mass = -0.208\n")),
        "unknown_key": _write(tmp_path, "unk.toml", good.replace("mass = 0.208\n", "mass = 0.208\ncolour = 'red'\n")),
        "syntax": _write(tmp_path, "syntax.toml", 'name = "x"\nkind = \n'),
        "non_unit_axis": _write(tmp_path, "axis.toml", good.replace("n_P = [0.0, 0.0, 1.0]", "n_P = [0.0, 0.0, 2.0]")),
        # issue #11: principal moments (1, 1, 3) e-3 violate the triangle inequality (no rigid body has them)
        "triangle": _write(tmp_path, "triangle.toml", re.sub(r"inertia = .*\n", "inertia = [[1e-3, 0.0, 0.0], "
                                                            "[0.0, 1e-3, 0.0], [0.0, 0.0, 3e-3]]\n", good, count=1)),
        "binary": _write(tmp_path, "binary.toml", b"\xff\xfe\x00mass = 1\n"),
        "missing": str(tmp_path / "does_not_exist.toml"),
        # no drag: nothing balances the propeller torque -> NoHoverSolution (SPEC §3)
        "no_hover": _write(tmp_path, "nohover.toml", good.replace("K_d = [8.3e-05, 9.4e-05, 6.7e-05]", "K_d = [0.0, 0.0, 0.0]")),
        # infeasible hovers (issue #10): the hover needs 2.12 N, or 163 N at 16 kg
        "weak_motor": _write(tmp_path, "weak.toml", good.replace("f_max = 2.8266666666666667\n", "f_max = 1.0\n", 1)),
        "heavy": _write(tmp_path, "heavy.toml", good.replace("mass = 0.208\n", "mass = 16.0\n", 1)),
        "deep": _write(tmp_path, "deep.toml", "K_d = " + "[" * 2000 + "]" * 2000 + "\n"),  # 8 KB, 2000 levels
        "huge": _write(tmp_path, "huge.toml", good.replace("K_d = [8.3e-05, 9.4e-05, 6.7e-05]",
                                                           "K_d = [" + "1.0, " * 100_000 + "1.0]")),
    }


def check_one_line_error(code, out, err, *needles):
    assert code == 2
    assert out == ""
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and err.endswith("\n"), err
    assert lines[0].startswith("spinlin: error: ")
    for n in needles:
        assert n in lines[0]


@pytest.mark.parametrize("json_flag", [[], ["--json"]])
@pytest.mark.parametrize("argv,needles", [
    (["hover", "nope"], ["unknown vehicle 'nope'"]),
    (["controllability", "monospinne"], ["unknown vehicle"]),
    (["lqr", "case2"], ["not stabilisable"]),  # Zhang2019 case 2: uncontrollable +-omega_bar i modes
    (["lqr", "case3"], ["not stabilisable"]),  # case 3 (thrust through the CoM)
    (["linearize", "bernardes2023", "--motor"], ["motor"]),  # no motor lag (and thrust-vector input)
    (["linearize", "case1", "--motor"], ["tau_mot"]),
    (["linearize", "monospinner", "--dt", "-1"], ["--dt"]),
    (["lqr", "monospinner", "--dt", "0"], ["--dt"]),
    (["linearize", "monospinner", "--dt", "nan"], ["--dt"]),
    (["lqr", "monospinner", "--dt", "inf"], ["--dt"]),
    # issue #10: the sample time must resolve the fastest mode (library parameter dt, named as the option)
    (["linearize", "monospinner", "--dt", "1e300"], ["--dt = 1e+300", "<= pi / max|lambda(A)| = 0.1224 s"]),
    (["lqr", "monospinner", "--dt", "1e300"], ["--dt = 1e+300", "Nyquist"]),
    (["saturation", "monospinner", "--dt", "1e300"], ["--dt = 1e+300", "Nyquist"]),
    (["lqr", "bernardes2023", "--dt", "0.1"], ["--dt = 0.1", "0.07428 s"]),
    # noise sigmas: physical ranges of spinlin.analysis.saturation.noise_bounds
    (["saturation", "monospinner", "--sigma-actuator", "1000"], ["--sigma-actuator = 1000.0", "hover thrust f_bar"]),
    (["saturation", "monospinner", "--sigma-actuator", "1e-300"], ["--sigma-actuator = 1e-300", "numerically singular"]),
    (["saturation", "monospinner", "--sigma-position", "1e8"], ["--sigma-position = 100000000.0", "1 km"]),
    (["saturation", "monospinner", "--sigma-attitude", "100"], ["--sigma-attitude = 100.0 deg", "57.3 deg"]),
    (["saturation", "monospinner", "--sigma-rates", "1e5"], ["--sigma-rates", "spin rate omega_bar"]),
    (["saturation", "monospinner", "--sigma-motor", "0"], ["--sigma-motor = 0.0", "finite number > 0"]),
])
def test_bad_input_catalogue(capsys, argv, needles, json_flag):
    check_one_line_error(*run(capsys, *argv, *json_flag), *needles)


@pytest.mark.parametrize("key,cmd,needles", [
    ("negative_mass", "hover", ["'mass'", "-0.208", "> 0"]),
    ("unknown_key", "linearize", ["'colour'", "unknown key"]),
    ("syntax", "hover", ["not valid TOML"]),
    ("non_unit_axis", "controllability", ["'n_P'", "unit vector"]),
    *[("triangle", cmd, ["'inertia'", "[[0.001, 0.0, 0.0], [0.0, 0.001, 0.0], [0.0, 0.0, 0.003]]",
                         "violate the triangle inequality I_max <= I_min + I_mid", "tolerance 1e-09 of the trace"])
      for cmd in ("hover", "linearize", "controllability", "lqr", "saturation")],
    ("binary", "hover", ["binary.toml", "not UTF-8"]),
    ("missing", "lqr", ["does not exist"]),
    ("no_hover", "hover", ["no relaxed hover solution"]),
    ("no_hover", "controllability", ["no relaxed hover solution"]),
    *[("weak_motor", cmd, ["no feasible relaxed hover", "f_bar = 2.11897 N > f_max = 1 N"])
      for cmd in ("hover", "linearize", "controllability", "lqr", "saturation")],
    ("heavy", "lqr", ["no feasible relaxed hover", "f_bar = 162.998 N > f_max = 2.82667 N"]),
    ("heavy", "saturation", ["no feasible relaxed hover", "f_bar = 162.998 N"]),
    ("deep", "hover", ["deep.toml", "nested too deeply"]),
    ("huge", "hover", ["'K_d'", "must have shape (3,), got (100001,)"]),
])
def test_bad_input_files(capsys, bad_files, key, cmd, needles):
    code, out, err = run(capsys, cmd, bad_files[key])
    check_one_line_error(code, out, err, *needles)
    assert len(err) < 500  # bounded (a huge array gave a 10 MB line)


def test_simulate_refuses_infeasible_hover(capsys, bad_files):
    # issue #10: simulate said "completed" at 100 % saturation
    check_one_line_error(*run(capsys, "simulate", bad_files["weak_motor"], "--controller", "lqr"),
                         "no feasible relaxed hover", "f_max = 1 N")


def test_symlink_loop_is_named(capsys, tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.symlink_to(b)
    b.symlink_to(a)
    code, out, err = run(capsys, "hover", str(a))
    check_one_line_error(code, out, err, "a.toml", "symbolic link loop")
    assert "does not exist" not in err


def test_os_error_is_one_line(capsys, monkeypatch):
    def unreadable(name):
        raise PermissionError(13, "Permission denied", name)

    from spinlin.cli import common  # where the subcommands resolve VEHICLE

    monkeypatch.setattr(common, "get_vehicle", unreadable)
    check_one_line_error(*run(capsys, "hover", "secret.toml"), "Permission denied")
    with pytest.raises(PermissionError):
        cli.main(["--debug", "hover", "secret.toml"])


@pytest.mark.parametrize("argv,exc", [
    (["--debug", "hover", "nope"], UnknownVehicleError),
    (["hover", "nope", "--debug"], UnknownVehicleError),
    (["--debug", "lqr", "case2"], NotStabilizableError),
    (["linearize", "bernardes2023", "--motor", "--debug"], ValueError),
])
def test_debug_reraises(capsys, argv, exc):
    with pytest.raises(exc):
        cli.main(argv)


def test_debug_reraises_file_errors(bad_files):
    with pytest.raises(VehicleValidationError, match="mass"):
        cli.main(["--debug", "hover", bad_files["negative_mass"]])
    with pytest.raises(NoHoverSolution):
        cli.main(["--debug", "hover", bad_files["no_hover"]])
    with pytest.raises(InfeasibleHover):
        cli.main(["--debug", "lqr", bad_files["weak_motor"]])
    with pytest.raises(OptionError, match="--dt"):
        cli.main(["--debug", "lqr", "monospinner", "--dt", "1e300"])


# ---------------------------------------------------------------------------- end to end
def test_subprocess_end_to_end():
    """The installed console script (``python -m spinlin`` as fallback) and ``python -m spinlin``.

    Two subprocesses only: each pays the ~2 s import of python-control.
    """
    script = Path(sys.executable).with_name("spinlin")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "spinlin"]
    r = subprocess.run(cmd + ["hover", "monospinner", "--json"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("\n") == 1
    check_hover_dict(json.loads(r.stdout), solve_hover(monospinner()))
    r = subprocess.run([sys.executable, "-m", "spinlin", "hover", "nope"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("spinlin: error: unknown vehicle")
    assert "Traceback" not in r.stderr
