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


def test_not_checked_mutants_are_left_out_of_the_total():
    text = TEXT + "    spinlin.analysis.lqr.x_design_lqr__mutmut_9: not checked\n"
    table = {m: (k, n) for m, k, n, _c in ms.scores(ms.parse(text))}
    assert table["spinlin.analysis.lqr"] == (2, 4)  # the unrun mutant counts neither way


def test_wilson_interval_known_values():
    # Wilson (1927) score interval, z = 1.959964; 34 of 40 killed: 0.850 in [0.7093, 0.9294] (by hand)
    lo, hi = ms.wilson(34, 40)
    assert abs(lo - 0.70928) < 1e-4 and abs(hi - 0.92939) < 1e-4
    assert all(x != x for x in ms.wilson(0, 0))  # nan for no data
    assert abs(ms.wilson(10, 10)[1] - 1.0) < 1e-12 and ms.wilson(10, 10)[0] < 1.0


def test_sample_is_seeded_per_module_and_takes_all_of_a_small_module(tmp_path):
    src = tmp_path / "mutants" / "pkg"
    src.mkdir(parents=True)
    (src / "big.py").write_text("".join(f"def x_f__mutmut_{i}(a):\n    pass\n" for i in range(1, 51)))
    (src / "small.py").write_text("def xǁCǁm__mutmut_1(self):\n    pass\ndef xǁCǁm__mutmut_2(self):\n    pass\n")
    files = [Path("pkg/big.py"), Path("pkg/small.py")]
    a = ms.sample_names(tmp_path / "mutants", files, 10, seed=1)
    assert sum(n.startswith("pkg.big.x_f__mutmut_") for n in a) == 10
    assert [n for n in a if n.startswith("pkg.small.")] == ["pkg.small.xǁCǁm__mutmut_1", "pkg.small.xǁCǁm__mutmut_2"]
    assert ms.sample_names(tmp_path / "mutants", files[::-1], 10, seed=1) == [n for n in a if "small" in n] + [
        n for n in a if "big" in n]  # per-module streams: the file order does not change a module's draw
    assert ms.sample_names(tmp_path / "mutants", files, 10, seed=2) != a
    b = ms.sample_names(tmp_path / "mutants", files, 20, seed=1)
    assert set(a) < set(b) and sum("big" in n for n in b) == 20  # nested: the 10-sample is part of the 20-sample
