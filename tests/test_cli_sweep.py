"""Tests of ``spinlin saturation`` and ``spinlin sweep`` (run in-process through ``main([...])``).

* ``saturation``: SPEC §5 values (log10 P ~ -12.0 per step with the default noise; with
  actuator sigma 0.2 N the input sigma is 0.201 N and log10 P ~ -3.7), JSON equal to the
  library, text tables;
* ``sweep``: a tiny grid written into ``tmp_path`` (table equal to the point function
  evaluated directly), resume, identical tables for 1 and 2 local workers and a dask
  ``LocalCluster``, Monte Carlo repeats, progress bar / ``--quiet``;
* bad input: exit status 2 and exactly one ``spinlin: error: ...`` line (no traceback),
  ``--debug`` re-raises.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from spinlin import cli

from cli_helpers import run  # noqa: E402 (tests/ is on sys.path under pytest)
from spinlin.model.catalogue import monospinner
from spinlin.analysis.saturation import NoiseModel, saturation_analysis
from spinlin.studies.sweep_records import load_results, point_rng
from spinlin.studies.sweep_studies import saturation_point




def run_json(capsys, *argv):
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    assert out.count("\n") == 1
    return json.loads(out), err


def assert_bad(capsys, *argv):
    code, out, err = run(capsys, *argv)
    assert code == 2, (out, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("spinlin: error: "), err
    assert "Traceback" not in err
    return lines[0]


# ---------------------------------------------------------------------------- saturation
def test_saturation_spec5_default_noise(capsys):
    """SPEC §5: monospinner, default noise -> log10 P ~ -12 per step (tolerance 0.1)."""
    obj, err = run_json(capsys, "saturation", "monospinner")
    assert err == ""
    assert abs(obj["log10_p"] - (-12.0)) < 0.1
    assert obj["inputs"] == ["f_com"] and obj["kind"] == "fixed-axis"
    ref = saturation_analysis(monospinner())
    assert obj["log10_p"] == pytest.approx(ref.log10_p, abs=1e-12)
    assert obj["sigma_u"] == pytest.approx(ref.sigma_u.tolist(), abs=1e-12)
    assert set(obj["log10_p_parts"]) == {"f_min", "f_max"}
    assert obj["noise"] == NoiseModel().as_dict()


def test_saturation_spec5_actuator_02(capsys):
    """SPEC §5 independent check: actuator sigma 0.2 N -> input sigma 0.201 N (+-0.001), log10 P ~ -3.7 (+-0.1)."""
    obj, _ = run_json(capsys, "saturation", "monospinner", "--sigma-actuator", "0.2")
    assert abs(obj["sigma_u"][0] - 0.201) < 1e-3
    assert abs(obj["log10_p"] - (-3.7)) < 0.1
    assert obj["noise"]["sigma_actuator"] == 0.2


def test_saturation_noise_options_and_text(capsys):
    obj, _ = run_json(capsys, "saturation", "monospinner", "--sigma-attitude", "1.0", "--sigma-rates", "0.05",
                      "--sigma-position", "0.002", "--sigma-motor", "0.02", "--dt", "0.002")
    noise = NoiseModel(sigma_position=0.002, sigma_attitude=math.radians(1.0), sigma_rates=0.05, sigma_motor=0.02)
    ref = saturation_analysis(monospinner(), noise, 2e-3)
    assert obj["dt"] == 0.002 and obj["log10_p"] == pytest.approx(ref.log10_p, abs=1e-12)
    code, out, err = run(capsys, "saturation", "bernardes2023")
    assert code == 0 and err == ""
    for word in ("sigma_u [N]", "F_x^C", "rotor_low", "rotor_high", "alpha_max", "30 deg", "total", "log10 P"):
        assert word in out
    code, out, _ = run(capsys, "saturation", "monospinner", "--sigma-actuator", "0.2")
    total = [line for line in out.splitlines() if line.strip().startswith("total")][0]
    assert float(total.split()[-1]) == pytest.approx(-3.6656, abs=1e-3)
    assert "0.20106" in out


# ---------------------------------------------------------------------------- sweep
@pytest.fixture(scope="module")
def dask_address():
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=2, processes=True, host="127.0.0.1", dashboard_address=None)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


GRID = ["--study", "saturation", "--vehicle", "monospinner", "--param", "sigma_actuator=0.1:0.2:2",
        "--param", "mass=0.2,0.21,-1", "--seed", "3"]


def test_sweep_tiny_grid(tmp_path, capsys, dask_address):
    out = tmp_path / "grid"
    code, text, err = run(capsys, "sweep", *GRID, "--out", str(out), "--workers", "1", "--quiet")
    assert code == 0 and err == ""
    assert f"table: {out / 'results.json'}" in text
    assert "6 points, 6 computed, 0 resumed, 2 failed" in text
    res = load_results(out)
    assert [r["point"] for r in res.records][:3] == [
        {"vehicle": "monospinner", "sigma_actuator": 0.1, "mass": m} for m in (0.2, 0.21, -1.0)]
    for r in res.records:
        if r["point"]["mass"] < 0:
            assert r["status"] == "failed" and "mass" in r["error"]["message"]
        else:
            direct = saturation_point(dict(r["point"]), point_rng(3, r["index"]))
            assert r["result"]["log10_p"] == direct["log10_p"]  # bit for bit
            assert r["result"]["sigma_u"] == direct["sigma_u"]
    sigma02 = [r for r in res.records if r["point"]["sigma_actuator"] == 0.2 and r["point"]["mass"] == 0.2][0]
    assert sigma02["result"]["log10_p"] < -3.0
    # resume of a finished sweep: nothing recomputed, same table
    before = (out / "results.json").read_bytes()
    obj, _ = run_json(capsys, "sweep", *GRID, "--out", str(out), "--resume", "--quiet")
    assert (obj["n_computed"], obj["n_resumed"], obj["n_failed"]) == (0, 6, 2)
    assert obj["table"] == str(out / "results.json") and obj["axes"] == {"sigma_actuator": 2, "mass": 3}
    assert (out / "results.json").read_bytes() == before
    # 2 local workers and a dask cluster give the same bytes
    for extra, name in ((["--workers", "2"], "proc"), (["--dask-scheduler", dask_address], "dask")):
        obj, _ = run_json(capsys, "sweep", *GRID, "--out", str(tmp_path / name), "--quiet", *extra)
        assert (tmp_path / name / "results.json").read_bytes() == before, name
    assert "dask" in obj["executor"]


def test_sweep_montecarlo_repeat_and_progress(tmp_path, capsys):
    argv = ["sweep", "--study", "montecarlo", "--vehicle", "monospinner", "--param", "analysis=hover",
            "--param", "rel_sigma_mass=0.1", "--repeat", "4", "--seed", "11", "--workers", "1"]
    code, text, err = run(capsys, *argv, "--out", str(tmp_path / "mc"))
    assert code == 0
    assert "montecarlo-monospinner" in err and "4/4" in err and "pt/s" in err  # tqdm: desc, count, rate
    res = load_results(tmp_path / "mc")
    masses = res.column("mass")
    assert res.n_points == 4 and res.n_failed == 0 and len(set(masses)) == 4
    assert np.all(np.abs(masses / 0.208 - 1) < 0.5) and np.all(res.column("omega_bar") > 0)
    assert "4 repeats" in text


def test_sweep_vehicle_toml(tmp_path, capsys):
    from spinlin.model.vehicle import dump_toml

    path = tmp_path / "mine.toml"
    dump_toml(monospinner().replace(name="mine"), path)
    obj, _ = run_json(capsys, "sweep", "--study", "saturation", "--vehicle", str(path), "--seed", "0",
                      "--out", str(tmp_path / "t"), "--workers", "1", "--quiet")
    assert obj["name"] == "saturation-mine" and obj["n_points"] == 1 and obj["n_failed"] == 0
    rec = load_results(tmp_path / "t").records[0]
    assert rec["point"]["vehicle"] == str(path.resolve())
    assert abs(rec["result"]["log10_p"] - (-12.0)) < 0.1


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("argv, needle", [
    (["saturation", "nope"], "unknown vehicle"),
    (["saturation", "monospinner", "--sigma-actuator", "-0.1"], "--sigma-actuator"),
    (["saturation", "monospinner", "--sigma-attitude", "nan"], "--sigma-attitude"),
    (["saturation", "monospinner", "--dt", "0"], "--dt"),
    (["sweep", "--study", "saturation", "--vehicle", "nope", "--seed", "1", "--out", "{tmp}/a"], "unknown vehicle"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--param", "mass", "--seed", "1",
      "--out", "{tmp}/a"], "NAME=start:stop:num"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--param", "mass=0.1:0.2", "--seed", "1",
      "--out", "{tmp}/a"], "start:stop:num"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--param", "mass=0.1:0.2:x", "--seed", "1",
      "--out", "{tmp}/a"], "integer"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--param", "mass=heavy", "--seed", "1",
      "--out", "{tmp}/a"], "not a number"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--param", "colour=1", "--seed", "1",
      "--out", "{tmp}/a"], "unknown parameter"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--param", "rel_sigma_mass=1", "--seed", "1",
      "--out", "{tmp}/a"], "unknown parameter"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--param", "mass=1", "--param", "mass=2",
      "--seed", "1", "--out", "{tmp}/a"], "twice"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", "{tmp}/a",
      "--workers", "0"], "--workers"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", "{tmp}/a",
      "--workers", "2", "--dask-scheduler", "tcp://127.0.0.1:9"], "exclusive"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "-1", "--out", "{tmp}/a"], "--seed"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", "{tmp}/a",
      "--repeat", "0"], "--repeat"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", "{tmp}/a",
      "--retry-failed"], "--resume"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", ""], "--out = ''"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", " "], "--out = ' '"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", "{tmp}/a", "--name", ""],
     "--name = ''"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", "{tmp}/a",
      "--param", "sigma_actuator=0:1:10000", "--param", "mass=0.1:0.3:10000"],
     "--param) x --repeat has 100,000,000 points: about 800 GB in memory (8 kB per point), more than the limit"),
    (["sweep", "--study", "montecarlo", "--vehicle", "monospinner", "--seed", "1", "--out", "{tmp}/a",
      "--repeat", "100000000"], "100,000,000 points: about 1 TB"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", "{tmp}/a",
      "--param", "mass=0.1:0.3:100000000000000000"], "100,000,000,000,000,000 points"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", "{tmp}/a",
      "--dask-scheduler", "foo"], "--dask-scheduler: dask scheduler address 'foo' is malformed"),
    (["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", "{tmp}/a",
      "--param", "vehicle_sha256=1"], "unknown parameter"),
])
def test_bad_input_one_line(tmp_path, capsys, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)  # --out "" must not write into the current directory
    t0 = time.monotonic()
    line = assert_bad(capsys, *[a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert needle in line
    assert not (tmp_path / "a").exists() and not (tmp_path / "manifest.json").exists()
    assert not (tmp_path / "points").exists()
    assert time.monotonic() - t0 < 10  # refused up front, nothing materialised


def test_sweep_existing_dir_and_mismatch(tmp_path, capsys):
    def argv(seed):
        return ["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", str(seed),
                "--out", str(tmp_path / "s"), "--workers", "1", "--quiet"]

    base = argv(1)
    assert run(capsys, *base)[0] == 0
    assert "already holds a sweep" in assert_bad(capsys, *base)
    line = assert_bad(capsys, *argv(2), "--resume")
    assert "does not match" in line and "seed" in line
    line = assert_bad(capsys, *base, "--resume", "--param", "mass=0.2")
    assert "points_sha256" in line
    with pytest.raises(ValueError, match="does not match"):
        cli.main([*base, "--resume", "--param", "mass=0.2", "--debug"])


def test_sweep_resume_after_vehicle_edit_refused(tmp_path, capsys):
    """The manifest fingerprints the vehicle's parameters: an edited TOML cannot be resumed into the table."""
    from spinlin.model.vehicle import dump_toml
    from spinlin.studies.sweep_studies import vehicle_fingerprint

    path = tmp_path / "v.toml"
    dump_toml(monospinner(), path)
    argv = ["sweep", "--study", "montecarlo", "--vehicle", str(path), "--param", "analysis=hover", "--repeat", "3",
            "--seed", "2", "--out", str(tmp_path / "s"), "--workers", "1", "--quiet"]
    obj, _ = run_json(capsys, *argv)
    assert obj["manifest"]["inputs"] == {"study": "montecarlo", "vehicle": str(path.resolve()),
                                         "vehicle_sha256": vehicle_fingerprint(monospinner()),
                                         "grid": ["analysis=hover"], "repeat": 3}
    rec = load_results(tmp_path / "s").records[0]
    assert rec["point"]["vehicle_sha256"] == vehicle_fingerprint(monospinner())
    table = (tmp_path / "s" / "results.json").read_bytes()
    dump_toml(monospinner().replace(mass=0.4), path)
    line = assert_bad(capsys, *argv, "--resume")
    assert "inputs.vehicle_sha256" in line and "[the vehicle file was edited]" in line
    assert (tmp_path / "s" / "results.json").read_bytes() == table
    # a catalogue vehicle is fingerprinted too (a catalogue change between versions is caught)
    obj, _ = run_json(capsys, "sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "0",
                      "--out", str(tmp_path / "c"), "--workers", "1", "--quiet")
    assert obj["manifest"]["inputs"]["vehicle_sha256"] == vehicle_fingerprint(monospinner())
    assert "vehicle_sha256" not in load_results(tmp_path / "c").records[0]["point"]


def test_sweep_catalogue_name_wins_over_a_file(tmp_path, capsys, monkeypatch):
    """A file named like a catalogue vehicle in the working directory does not change the sweep."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "monospinner").write_text("not a vehicle")
    obj, _ = run_json(capsys, "sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "0",
                      "--out", "s", "--workers", "1", "--quiet")
    assert obj["n_failed"] == 0 and obj["manifest"]["inputs"]["vehicle"] == "monospinner"


def test_sweep_non_utf8_record_names_the_file(tmp_path, capsys):
    argv = ["sweep", "--study", "montecarlo", "--vehicle", "monospinner", "--param", "analysis=hover", "--repeat", "2",
            "--seed", "2", "--out", str(tmp_path / "s"), "--workers", "1", "--quiet"]
    assert run(capsys, *argv)[0] == 0
    rec = tmp_path / "s" / "points" / "000001.json"
    rec.write_bytes(b"\xff" + rec.read_bytes())
    line = assert_bad(capsys, *argv, "--resume")
    assert f"record '{rec}' is not UTF-8 text" in line and "delete it to recompute" in line
