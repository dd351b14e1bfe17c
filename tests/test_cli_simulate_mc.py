"""``spinlin simulate MULTICOPTER`` (issue #13: the pipeline through to simulation for any multicopter): the three
controllers fly, outputs are written together, options that do not apply are one-line errors."""

import json

import numpy as np
from cli_helpers import run


def test_lqr_recovers_from_a_roll_and_writes_outputs(capsys, tmp_path):
    # the bispinner is open-loop unstable (+33.8 1/s): from 10 deg of roll its L-frame LQR is back within 0.5 deg
    out, fig = tmp_path / "r.npz", tmp_path / "r.png"
    code, text, err = run(capsys, "simulate", "bispinner", "--controller", "lqr", "--initial", "roll_deg=10",
                          "--duration", "2", "--out", str(out), "--figure", str(fig), "--json")
    assert code == 0, err
    d = json.loads(text)
    assert d["status"] == "ok" and abs(d["max_tilt_deg"] - 10.0) < 0.6 and d["final_tilt_deg"] < 0.5
    assert d["saturation_frequency"] is None and d["out"] == str(out)
    with np.load(out) as z:
        assert set(z.files) == {"t", "x", "thrusts"} and z["x"].shape[1] == 13 + 2
        assert z["t"][-1] == 2.0
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cascade_and_lqr_discrete_fly(capsys):
    code, text, err = run(capsys, "simulate", "quadrotor-fail4", "--controller", "cascade", "--initial", "s_x=0.2",
                          "--duration", "1", "--json")
    assert code == 0, err
    assert json.loads(text)["status"] == "ok"
    code, text, err = run(capsys, "simulate", "quadspinner", "--controller", "lqr-discrete", "--noise",
                          "--duration", "0.3", "--json")
    d = json.loads(text)
    assert code == 0 and d["noise"] and 0.0 <= d["saturation_frequency"] <= 1.0 and d["dt"] == 1e-3


def test_refusals_are_one_line(capsys):
    for argv, needle in ((("bispinner", "--controller", "mnv"), "--controller mnv"),
                         (("bispinner", "--controller", "lqr", "--initial", "tilt_deg=5"), "tilt_deg"),
                         (("bispinner", "--controller", "lqr", "--kappa", "2"), "--kappa"),
                         (("bispinner", "--controller", "cascade", "--noise"), "--noise"),
                         (("quadrotor-fail34", "--controller", "lqr"), "outside [f_min, f_max]"),
                         (("monospinner", "--controller", "cascade"), "multicopters only")):
        code, text, err = run(capsys, "simulate", *argv)
        lines = err.strip().splitlines()
        assert code == 2 and text == "" and len(lines) == 1 and needle in lines[0], (argv, err)
