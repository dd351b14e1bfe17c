"""The LQR-vs-MNV benchmark report script and the ``spinlin benchmark`` command (issue #5)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from analysis_helpers import load_analysis
from cli_helpers import run



_load = load_analysis


@pytest.fixture(scope="module")
def smoke_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    mod = _load("benchmark_lqr_vs_mnv")
    assert mod.main(["--smoke", "--out", str(out), "--seed", "11"]) == 0
    return mod, out


def test_report_has_every_scenario_and_figure(smoke_report, mplcleanup):
    mod, out = smoke_report
    md = (out / "report.md").read_text(encoding="utf-8")
    for head in ("Who wins where", "1. Recovery", "2. Attitude waypoints", "3. Disturbances", "4. Sensor and actuator",
                 "5. Parameter perturbations", "6. Spin-angle error", "7. Fairness"):
        assert head in md
    data = json.loads((out / "data.json").read_text(encoding="utf-8"))
    assert set(data) >= {"recovery", "tracking", "disturbance", "noise", "perturbation", "spin_error", "gains", "meta"}
    for png in ("recovery.png", "waypoints.png", "disturbance_t90.png", "saturation.png", "spin_error.png", "pareto.png",
                "front_ratio.png"):
        assert (out / png).stat().st_size > 3000
    # every success-rate cell is an estimate with a Wilson interval
    rates = [r["success"] for r in data["recovery"]["rows"] if r["success"]["n"] > 0]
    assert rates and all(e["method"] == "wilson" and e["low"] <= e["value"] <= e["high"] for e in rates)


def test_figures_redraw_from_data_json(smoke_report, tmp_path, mplcleanup):
    """Issue #5: every figure is reproducible from data.json (no simulation in --from-data)."""
    mod, out = smoke_report
    assert mod.main(["--from-data", str(out / "data.json"), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "data.json").read_text(encoding="utf-8") == (out / "data.json").read_text(encoding="utf-8")
    assert sorted(p.name for p in tmp_path.glob("*.png")) == sorted(p.name for p in out.glob("*.png"))
    for p in out.glob("*.png"):  # same pixels and bytes: nothing the figures show lives outside data.json
        assert (tmp_path / p.name).read_bytes() == p.read_bytes(), p.name
    # the whole report too: run times go to the console, never into report.md
    assert (tmp_path / "report.md").read_text(encoding="utf-8") == (out / "report.md").read_text(encoding="utf-8")


def test_script_bad_input_is_one_line(tmp_path, capsys):
    mod = _load("benchmark_lqr_vs_mnv")
    assert mod.main(["--smoke", "--scenarios", "recovery,nope", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("benchmark_lqr_vs_mnv: error:") and "nope" in err[0]
    assert mod.main(["--from-data", str(tmp_path / "missing.json"), "--out", str(tmp_path)]) == 2


@pytest.mark.slow
def test_same_seed_same_data_json(tmp_path):
    """Issue #5: same seed -> identical data.json (whole script, smoke size)."""
    mod = _load("benchmark_lqr_vs_mnv")
    for d in ("a", "b"):
        assert mod.main(["--smoke", "--out", str(tmp_path / d), "--seed", "3"]) == 0
    assert (tmp_path / "a" / "data.json").read_bytes() == (tmp_path / "b" / "data.json").read_bytes()


def test_cli_benchmark(capsys):
    code, out, err = run(capsys, "benchmark", "--scenario", "disturbance", "--plant", "complete", "--json")
    assert code == 0, err
    obj = json.loads(out)
    rows = obj["disturbance"]["rows"]
    assert {r["controller"] for r in rows} == {"mnv_k0", "mnv_k1", "mnv_code", "lqr_att", "lqr_pos"}
    assert all(r["plant"] == "complete" for r in rows)
    code, out, err = run(capsys, "benchmark", "--seed", "-3")
    assert code == 2 and err.strip().startswith("spinlin: error:") and "seed" in err
    code, out, err = run(capsys, "benchmark", "--scenario", "recovery", "--plant", "monospinner")
    assert code == 0 and "lqr_pos" in out and "mnv" not in out


REPORT = Path(__file__).resolve().parents[1] / "reports" / "benchmark_lqr_vs_mnv"


def test_committed_report_prints_an_interval_in_every_cell():
    """issue #12 §1: at the default size no table cell of the committed report prints "[—, —]" (an interval that
    could not be computed: >= 16 draws per cell, and the medians run over all draws)."""
    md = (REPORT / "report.md").read_text(encoding="utf-8")
    assert "Size **quick**" in md
    bad = [ln for ln in md.splitlines() if "[—, —]" in ln]
    assert not bad, bad[:3]


def test_readme_row_carries_the_data_json_verdict_verbatim():
    """issue #12 §2: the index row states the gain-sweep verdict generated from data.json, word for word (the
    index and the report can no longer drift apart)."""
    verdict = json.loads((REPORT / "data.json").read_text(encoding="utf-8"))["gains"]["verdict"]
    assert verdict.startswith("Along the common effort range")
    rows = [ln for ln in (REPORT.parent / "README.md").read_text(encoding="utf-8").splitlines()
            if ln.startswith("| [benchmark_lqr_vs_mnv]")]
    assert len(rows) == 1 and verdict in rows[0]
