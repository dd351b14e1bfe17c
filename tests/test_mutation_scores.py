"""The per-module score table of ``make mutation`` (tests/mutation_scores.py) on constructed mutmut output."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mutation_scores as ms  # noqa: E402

TEXT = """\
    spinlin.analysis.lqr.x_design_lqr__mutmut_1: killed
    spinlin.analysis.lqr.x_design_lqr__mutmut_2: survived
    spinlin.analysis.lqr.xǁLQRDesignǁas_dict__mutmut_1: no tests
    spinlin.analysis.lqr.x_zhang_costs__mutmut_3: timeout
    spinlin.model.vehicle.xǁVehicleǁ__post_init____mutmut_7: killed
    spinlin.model.vehicle.x_load_toml__mutmut_2: skipped
some progress line that is not a result
"""


def test_parse_groups_mutants_by_module():
    rows = ms.parse(TEXT)
    assert [r[0] for r in rows] == ["spinlin.analysis.lqr"] * 4 + ["spinlin.model.vehicle"] * 2
    assert rows[2] == ("spinlin.analysis.lqr", "spinlin.analysis.lqr.xǁLQRDesignǁas_dict__mutmut_1", "no tests")


def test_scores_count_timeouts_as_killed_and_untested_against():
    table = {m: (k, n) for m, k, n, _c in ms.scores(ms.parse(TEXT))}
    assert table["spinlin.analysis.lqr"] == (2, 4)  # killed + timeout of killed, survived, no tests, timeout
    assert table["spinlin.model.vehicle"] == (1, 1)  # skipped mutants are not counted


def test_main_writes_both_files(tmp_path, monkeypatch):
    import subprocess

    class Done:
        stdout = TEXT

    monkeypatch.setattr(subprocess, "run", lambda *a, **k: Done())
    s, v = tmp_path / "scores.txt", tmp_path / "survivors.txt"
    assert ms.main(["--scores", str(s), "--survivors", str(v)]) == 0
    assert "spinlin.analysis.lqr" in s.read_text() and " 50.0%" in s.read_text()
    assert v.read_text().splitlines() == ["spinlin.analysis.lqr.x_design_lqr__mutmut_2: survived",
                                          "spinlin.analysis.lqr.xǁLQRDesignǁas_dict__mutmut_1: no tests"]
