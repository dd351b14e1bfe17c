"""Tests of ``spinlin simulate`` (:func:`spinlin.cli.main`, in-process; every run <= 1 s simulated).

The JSON summary must agree with a direct :func:`spinlin.sim.simulation.simulate` call, ``--out``
must hold ``SimResult.as_arrays()``, the ``--reference-code`` configuration must reproduce the
reference CSV of SPEC §7, and bad input must exit with status 2 and one ``spinlin: error:`` line.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from spinlin import cli

from cli_helpers import run  # noqa: E402 (tests/ is on sys.path under pytest)
from spinlin.model.attitude import middle_normal_vector
from spinlin.model.catalogue import bernardes2023, monospinner
from spinlin.sim.controllers import MNVController
from spinlin.analysis.frames import initial_state, to_cl
from spinlin.analysis.hover import solve_hover
from spinlin.model.rotations import quat_from_axis_angle
from spinlin.data.reference import load_reference_csv
from spinlin.sim.simulation import simulate




def run_json(capsys, *argv):
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    assert err == "" and out.count("\n") == 1
    return json.loads(out)


# ---------------------------------------------------------------------------- parser and help
def test_parser_defaults():
    a = cli.parse_args(["simulate", "bernardes2023", "--controller", "mnv"])
    assert (a.command, a.controller, a.kappa, a.reference_code, a.duration, a.dt, a.seed, a.initial, a.noise,
            a.out, a.figure) == ("simulate", "mnv", None, False, 3.0, None, 0, [], False, None, None)
    a = cli.parse_args(["simulate", "m", "--controller", "lqr", "--initial", "tilt_deg=3", "rate_scale=0.5", "--json"])
    assert a.initial == ["tilt_deg=3", "rate_scale=0.5"] and a.json


def test_help_documents_initial_keys(capsys):
    code, out, _ = run(capsys, "simulate", "--help")
    assert code == 0
    for key in ("tilt_deg", "tilt_axis", "rate_scale", "roll_deg", "pitch_deg", "s_x", "omega_z", "--reference-code",
                "lqr-discrete", "lqr-attitude"):
        assert key in out
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "simulate" in out


# ---------------------------------------------------------------------------- initial state
def test_initial_state_keys():
    """``--initial`` keys as :func:`spinlin.analysis.frames.initial_state` applies them."""
    hb = solve_hover(bernardes2023())
    x = initial_state(hb, tilt_deg=45.0, omega_z=5.0)
    assert np.allclose(x[6:10], quat_from_axis_angle([0, 1, 0], math.radians(45)), atol=1e-15)
    assert np.allclose(x[10:13], [0, 0, 5.0])
    x = initial_state(hb, tilt_deg=10.0, tilt_axis="x", rate_scale=0.0)
    assert np.allclose(x[6:10], quat_from_axis_angle([1, 0, 0], math.radians(10)), atol=1e-15)
    assert np.allclose(x[10:13], 0.0)
    hm = solve_hover(monospinner())
    x = initial_state(hm, roll_deg=5.0, pitch_deg=-3.0, s_x=0.1, rate_scale=0.7)
    cl = to_cl(hm, x, 0.0)
    assert np.allclose(np.degrees(cl[6:8]), [5.0, -3.0], atol=1e-9)
    assert cl[0] == pytest.approx(0.1, abs=1e-12)
    assert np.allclose(x[10:13], 0.7 * hm.omega_B, atol=1e-12)
    with pytest.raises(ValueError, match="tilt_axis needs tilt_deg"):
        initial_state(hb, tilt_axis="x")


# ---------------------------------------------------------------------------- runs
def test_json_matches_library(capsys, tmp_path):
    npz = tmp_path / "run.npz"
    d = run_json(capsys, "simulate", "bernardes2023", "--controller", "mnv", "--kappa", "0", "--duration", "0.5",
                 "--initial", "tilt_deg=20", "rate_scale=0.5", "--out", str(npz))
    for k in ("status", "t_end", "final_tilt_deg", "max_position_error", "saturation_frequency"):
        assert k in d
    assert d["status"] == "completed" and d["t_end"] == 0.5 and d["kappa"] == 0
    b = bernardes2023()
    hb = solve_hover(b)
    x0 = initial_state(hb, tilt_deg=20.0, rate_scale=0.5)
    r = simulate(b, MNVController(b, kappa=0), x0, 0.5)
    tilt = np.degrees(r.tilt()[0])
    assert d["final_tilt_deg"] == pytest.approx(tilt[-1], abs=1e-9)
    assert d["max_tilt_deg"] == pytest.approx(20.0, abs=1e-9)
    assert d["max_position_error"] == pytest.approx(np.linalg.norm(r.x[0, :, 0:3], axis=-1).max(), abs=1e-12)
    assert d["saturation_frequency"] == pytest.approx(float(r.saturation_frequency[0]))
    with np.load(npz) as z:
        arrays = r.as_arrays()
        assert set(z.files) == set(arrays)
        for k, v in arrays.items():
            np.testing.assert_array_equal(z[k], v)
    assert d["out"] == str(npz.resolve())


def test_text_output_and_figure(capsys, tmp_path, mplcleanup):
    fig = tmp_path / "sub" / "f.png"
    code, out, err = run(capsys, "simulate", "monospinner", "--controller", "lqr", "--duration", "0.3",
                         "--initial", "roll_deg=5", "--figure", str(fig))
    assert code == 0 and err == ""
    assert "status" in out and "completed" in out and "max_position_error" in out and "saturation_frequency" in out
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and fig.stat().st_size > 3000
    fig2 = tmp_path / "g.png"
    assert run(capsys, "simulate", "bernardes2023", "--controller", "mnv", "--duration", "0.2",
               "--initial", "tilt_deg=10", "--figure", str(fig2))[0] == 0
    assert fig2.stat().st_size > 3000


@pytest.mark.parametrize("vehicle,ctrl", [("monospinner", "lqr-discrete"), ("bernardes2023", "lqr-discrete"),
                                          ("monospinner", "lqr-attitude"), ("bernardes2023", "lqr-attitude"),
                                          ("bernardes2023", "lqr")])
def test_lqr_controllers_hold_hover(capsys, vehicle, ctrl):
    d = run_json(capsys, "simulate", vehicle, "--controller", ctrl, "--duration", "0.5", "--initial", "pitch_deg=3")
    assert d["status"] == "completed"
    assert d["final_tilt_deg"] < 3.0
    assert d["max_position_error"] < 0.2


def test_noise_is_seeded(capsys):
    argv = ["simulate", "monospinner", "--controller", "lqr-discrete", "--noise", "--duration", "0.3"]
    a = run_json(capsys, *argv, "--seed", "3")
    b = run_json(capsys, *argv, "--seed", "3")
    c = run_json(capsys, *argv, "--seed", "4")
    assert a == b
    assert a["final_tilt_deg"] != c["final_tilt_deg"]
    assert a["noise"] is True and a["seed"] == 3


def test_reference_code_reproduces_csv(capsys, tmp_path):
    """SPEC §7: the reference-code configuration matches the reference simulator's CSV (first 0.3 s)."""
    npz = tmp_path / "ref.npz"
    d = run_json(capsys, "simulate", "bernardes2023", "--controller", "mnv", "--reference-code", "--duration", "0.3",
                 "--initial", "tilt_deg=45", "omega_z=5.30405206", "--out", str(npz))
    assert (d["dt"], d["integrator"], d["gyro"], d["kappa"]) == (1e-4, "euler-body", "reference-code", 0)
    ref = load_reference_csv()
    with np.load(npz) as z:
        t, x = z["t"], z["x"][0]
    n = len(t)
    assert np.allclose(t, ref[:n, 0], atol=1e-12)
    assert np.abs(middle_normal_vector(x[:, 6:10]) - ref[:n, 1:4]).max() < 1e-8
    assert np.abs(x[:, 10:13] - ref[:n, 4:7]).max() < 1e-6


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("argv,needle", [
    (["bernardes2023", "--controller", "mnv", "--initial", "foo=1"], "unknown key 'foo'"),
    (["bernardes2023", "--controller", "mnv", "--initial", "tilt_deg"], "KEY=VALUE"),
    (["bernardes2023", "--controller", "mnv", "--initial", "tilt_deg=abc"], "not a number"),
    (["bernardes2023", "--controller", "mnv", "--initial", "tilt_deg=nan"], "finite"),
    (["bernardes2023", "--controller", "mnv", "--initial", "tilt_deg=1", "tilt_deg=2"], "twice"),
    (["bernardes2023", "--controller", "mnv", "--initial", "tilt_deg=5", "tilt_axis=z"], "x or y"),
    (["bernardes2023", "--controller", "lqr", "--kappa", "1"], "--kappa applies"),
    (["bernardes2023", "--controller", "lqr", "--reference-code"], "--reference-code applies"),
    (["bernardes2023", "--controller", "mnv", "--reference-code", "--kappa", "1"], "cannot be combined"),
    (["bernardes2023", "--controller", "mnv", "--kappa", "-1"], ">= 0"),
    (["monospinner", "--controller", "mnv"], "swashplateless"),
    (["bernardes2023", "--controller", "mnv", "--dt", "0.002"], "not a multiple"),
    (["bernardes2023", "--controller", "mnv", "--dt", "0"], "--dt"),
    (["bernardes2023", "--controller", "mnv", "--duration", "0"], "--duration"),
    (["bernardes2023", "--controller", "mnv", "--out", "x.txt"], ".npz"),
    (["bernardes2023", "--controller", "mnv", "--figure", "x.jpg"], ".png"),
    (["nosuch", "--controller", "mnv"], "unknown vehicle"),
])
def test_bad_input_exit_2(capsys, argv, needle):
    code, out, err = run(capsys, "simulate", *argv)  # all rejected before any step is simulated
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("spinlin: error: ")
    assert needle in lines[0] and "Traceback" not in err


@pytest.mark.parametrize("argv", [["bernardes2023"], ["bernardes2023", "--controller", "pid"],
                                  ["bernardes2023", "--controller", "mnv", "--kappa", "1.5"],
                                  ["bernardes2023", "--controller", "mnv", "--duration", "abc"]])
def test_usage_errors_exit_2(capsys, argv):
    code, out, err = run(capsys, "simulate", *argv)
    assert code == 2 and out == ""
    assert "error:" in err and "Traceback" not in err


def test_debug_reraises():
    with pytest.raises(ValueError, match="unknown key"):
        cli.main(["simulate", "bernardes2023", "--controller", "mnv", "--initial", "foo=1", "--debug"])


def test_unwritable_output_is_one_line(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, out, err = run(capsys, "simulate", "bernardes2023", "--controller", "mnv", "--duration", "0.01",
                         "--out", str(blocker / "sub" / "r.npz"))
    assert code == 2 and err.startswith("spinlin: error: ") and err.count("\n") == 1


# ---------------------------------------------------------------------------- inputs refused (issue #10)
@pytest.mark.parametrize("argv,needles", [
    (["bernardes2023", "--controller", "mnv", "--duration", "0.0004"],
     ["--duration = 0.0004", "at least one plant step dt = 0.001 s"]),  # was: "completed" with 0 steps
    (["bernardes2023", "--controller", "mnv", "--duration", "0.0015"],
     ["--duration = 0.0015", "whole number of plant steps", "1.5 steps"]),  # was: ran 2 ms
    (["bernardes2023", "--controller", "mnv", "--reference-code", "--duration", "0.00015"],
     ["--duration", "dt = 0.0001 s"]),
    (["bernardes2023", "--controller", "mnv", "--duration", "1e6"],
     ["--duration = 1000000.0", "GiB", "1000000001 records", "max_record_bytes = 8 GiB"]),  # was: 104 GiB, killed
    (["bernardes2023", "--controller", "mnv", "--seed", "-1"], ["--seed = -1", ">= 0"]),
    (["bernardes2023", "--controller", "mnv", "--initial", "f_P=0.1"],
     ["--initial f_P=0.1", "'bernardes2023' (swashplateless) has no motor lag (tau_mot = 0)"]),  # was ignored
    (["monospinner", "--controller", "lqr", "--initial", "rate_scale=0.5", "omega_x=0", "omega_y=0", "omega_z=20"],
     ["--initial rate_scale=0.5", "would be ignored"]),
])
def test_refused_inputs_leave_outputs_alone(capsys, tmp_path, argv, needles):
    """Exactly one ``spinlin: error:`` line naming the option, exit 2, and the files an earlier run wrote at the
    --out / --figure paths stay byte-identical (nothing new in the folder)."""
    npz, png = tmp_path / "r.npz", tmp_path / "r.png"
    npz.write_bytes(b"good npz")
    png.write_bytes(b"good png")
    code, out, err = run(capsys, "simulate", *argv, "--out", str(npz), "--figure", str(png))
    assert code == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("spinlin: error: ") and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.npz", "r.png"]
    assert npz.read_bytes() == b"good npz" and png.read_bytes() == b"good png"


def test_initial_keys_that_do_not_apply(mono, mono_hover, bern, bern_hover):
    """``f_P`` needs motor lag (tau_mot > 0): refused for bernardes2023 (swashplateless, no lag), applied for the
    Monospinner (tau_mot = 75 ms); rate keys that all three omega_* would overwrite are refused."""
    from spinlin.errors import InputError

    with pytest.raises(InputError, match="'f_P' = 0.1: vehicle 'bernardes2023'.*no motor lag"):
        initial_state(bern_hover, vehicle=bern, f_P=0.1)
    x = initial_state(mono_hover, vehicle=mono, f_P=0.1)
    assert x[13] == pytest.approx(mono_hover.thrust + 0.1, abs=1e-12)
    with pytest.raises(InputError, match="'q' = 0.2: omega_x, omega_y and omega_z set every body rate"):
        initial_state(mono_hover, q=0.2, omega_x=0.0, omega_y=0.0, omega_z=1.0)
    x = initial_state(mono_hover, q=0.2, omega_z=1.0)  # one component overridden: documented, kept
    assert x[12] == 1.0
