"""The two report scripts run end to end, write their files, and are deterministic.

``analyses/`` is not a package: the scripts are loaded from their paths and their
``main(argv)`` is called with a temporary ``--out`` directory.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from analysis_helpers import load_analysis
from spinlin.report import ReportWriter, dumps_json, md_matrix, md_table, to_jsonable

ROOT = Path(__file__).resolve().parents[1]


_load = load_analysis


def _strict_json(path: Path) -> dict:
    def bad(c):
        raise ValueError(f"non-standard JSON constant {c} in {path}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=bad)


def _check_files(out: Path) -> None:
    md = (out / "report.md").read_text(encoding="utf-8")
    figs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert figs, "report.md references no figure"
    for f in figs:
        p = out / f
        assert p.is_file() and p.stat().st_size > 3000, f"figure {f} missing or empty"
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "data.json").is_file()


@pytest.fixture(scope="module")
def mono_runs(tmp_path_factory):
    mod = _load("zhang2019_monospinner")
    outs = [tmp_path_factory.mktemp(f"mono{i}") for i in range(2)]
    for o in outs:
        assert mod.main(["--out", str(o)]) == 0
    return outs


@pytest.fixture(scope="module")
def cases_runs(tmp_path_factory):
    mod = _load("special_cases")
    outs = [tmp_path_factory.mktemp(f"cases{i}") for i in range(2)]
    for o in outs:
        assert mod.main(["--out", str(o), "--draws", "5", "--seed", "7"]) == 0
    return outs


def test_monospinner_report_files_and_determinism(mono_runs, mplcleanup):
    a, b = mono_runs
    _check_files(a)
    assert (a / "data.json").read_bytes() == (b / "data.json").read_bytes()
    assert (a / "report.md").read_bytes() == (b / "report.md").read_bytes()


def test_monospinner_report_numbers(mono_runs, mplcleanup):
    d = _strict_json(mono_runs[0] / "data.json")
    hov = d["hover"]["spinlin"]
    # SPEC §2.1 independent values (tolerances per quantity)
    assert hov["thrust"] == pytest.approx(2.1190, abs=1e-3)
    assert hov["omega_B"] == pytest.approx([6.616, -2.029, 24.713], abs=1e-3)
    assert hov["s_C"][0] == pytest.approx(4.17e-3, abs=1e-5)
    assert hov["v_C"][1] == pytest.approx(0.107, abs=1e-3)
    ctrl = d["controllability"]
    assert ctrl["reduced"]["controllable"] is True
    assert ctrl["Ac"]["controllable"] is True
    assert ctrl["full"]["stabilizable"] is False
    assert np.allclose(d["A_c"]["A_S"], [[-3.717, -16.735, 1.508], [19.916, 0.443, 10.905], [-0.098, -6.781, -0.521]],
                       atol=1e-3)
    assert np.allclose(d["A_c"]["B_S"], [-9.130, -66.041, 3.153], atol=1e-3)
    # the published (56) is stored as printed and differs by at most ~0.31 (SPEC §2.1)
    assert d["A_c"]["zhang2019_A"][8][8] == -3.41
    assert 0.25 < d["A_c"]["max_abs_difference"] < 0.32
    ev = np.array([complex(*z) for z in d["eigenvalues"]["spinlin"]])
    assert np.sum(np.abs(ev) < 1e-8) == 2
    assert np.sum(np.abs(ev - 25.664j) < 1e-3) == 3
    assert np.min(np.abs(ev - (-1.114 + 20.068j))) < 1e-3
    # LQR: every closed-loop pole stable, discrete poles map back close to the continuous ones
    cl = np.array([complex(*z) for z in d["lqr"]["continuous"]["closed_loop_eigenvalues"]])
    sd = np.array([complex(*z) for z in d["lqr"]["discrete"]["log_z_over_dt"]])
    assert np.all(cl.real < 0) and np.all(sd.real < 0)
    assert max(np.min(np.abs(cl - s)) for s in sd) < 1e-3
    assert d["bernardes2023"]["controllability_reduced"]["controllable"] is True
    assert d["bernardes2023"]["controllability_full"]["stabilizable"] is False


def test_special_cases_report(cases_runs, mplcleanup):
    a, b = cases_runs
    _check_files(a)
    assert (a / "data.json").read_bytes() == (b / "data.json").read_bytes()
    d = _strict_json(a / "data.json")
    assert d["meta"]["draws"] == 5 and d["meta"]["seed"] == 7
    cases = d["cases"]
    for name in ("case1", "case2", "case3"):
        draws = cases[name]["draws"]
        assert len(draws) == 5 and all(x["status"] == "ok" for x in draws)
        assert all(x["full"]["stabilizable"] is False for x in draws)  # Zhang2019 Sec. 3.2.1
    assert all(x["reduced"]["stabilizable"] for x in cases["case1"]["draws"])
    assert not any(x["reduced"]["stabilizable"] for x in cases["case2"]["draws"])
    assert all("±ω̄i" in x["reduced"]["offending_kinds"] for x in cases["case2"]["draws"])
    assert not any(x["reduced"]["controllable"] for x in cases["case3"]["draws"])
    for x in cases["case1"]["draws"]:
        cf = x["closed_forms"]
        assert cf["B19_det_U0"] < 1e-9 and cf["B21_det_Ui"] < 1e-9 and cf["B7_corrected_hover"] < 1e-9
        assert cf["B7_printed_hover"] > 0.1  # the erratum is real


def test_special_cases_seed_changes_draws(tmp_path, mplcleanup):
    mod = _load("special_cases")
    p1 = mod.draw_params(np.random.default_rng(1), "case3")
    p2 = mod.draw_params(np.random.default_rng(2), "case3")
    assert p1 != p2
    lo, hi = mod.RANGES["inertia"][:2]
    assert all(lo <= p1[k] <= hi for k in ("Theta_x", "Theta_y", "Theta_z"))
    T = sorted(p1[k] for k in ("Theta_x", "Theta_y", "Theta_z"))
    assert T[2] <= T[0] + T[1]  # triangle inequality enforced


def test_parse_args_defaults():
    mono = _load("zhang2019_monospinner")
    cases = _load("special_cases")
    assert str(mono.parse_args([]).out) == "reports/zhang2019_monospinner"
    a = cases.parse_args([])
    assert (a.draws, str(a.out)) == (50, "reports/special_cases")
    with pytest.raises(SystemExit):
        cases.parse_args(["--draws", "0"])


# ------------------------------------------------------------------ report helpers
def test_md_table_and_matrix():
    t = md_table(["a", "b"], [[1.23456, -0.0001], [2, None]], floatfmt=".2f")
    assert t.splitlines()[2] == "| 1.23 | 0.00 |"  # no '-0.00'
    assert t.splitlines()[3] == "| 2 | — |"
    m = md_matrix([[1 + 2j]], ["r"], ["c"], floatfmt=".1f")
    assert "1.0 + 2.0i" in m
    with pytest.raises(ValueError, match="row 0 has 1 cells"):
        md_table(["a", "b"], [[1]])


def test_json_conversion_is_deterministic():
    data = {"z": np.complex128(1 - 2j), "a": np.arange(3, dtype=np.int64), "n": np.float64(np.nan),
            "neg0": -0.0, "t": (np.bool_(True), 1.5)}
    s1 = dumps_json(data)
    s2 = dumps_json(dict(reversed(list(data.items()))))
    assert s1 == s2
    back = json.loads(s1)
    assert back == {"a": [0, 1, 2], "n": None, "neg0": 0.0, "t": [True, 1.5], "z": [1.0, -2.0]}
    assert to_jsonable(np.float64(0.1)) == 0.1  # full precision kept
    with pytest.raises(TypeError, match="cannot convert"):
        to_jsonable(object())


def test_report_writer(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rw = ReportWriter("r", "T")  # relative output directory
    (tmp_path / "r" / "f.png").write_bytes(b"png")
    rw.figure(rw.figure_path("f.png"), "a figure")
    rw.figure("f.png", "same figure, relative to out_dir")
    assert "![a figure](f.png)" in rw.markdown()
    rw.section("S")
    rw.table(["x"], [[1.0]])
    with pytest.raises(FileNotFoundError):
        rw.figure("missing.png", "nope")
    rw.data["x"] = np.float64(1.0)
    md, js = rw.write()
    assert md.read_text().startswith("# T\n")
    assert json.loads(js.read_text()) == {"x": 1.0}


def _plot_import_offenders(root: Path) -> list[str]:
    """Imports of matplotlib or of a ``plotting*`` module outside ``spinlin/report/plotting*.py``.

    The CLI package may import ``spinlin.report.plotting`` lazily *inside a function* (``spinlin
    simulate --figure``); a module-level import there is still an offence (``import spinlin.cli``
    stays free of it), and matplotlib itself is never imported outside the figure layer.
    """
    import ast

    def names(node):
        return ([a.name for a in node.names] if isinstance(node, ast.Import)
                else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])

    def is_mpl(node):
        return any(n == "matplotlib" or n.startswith("matplotlib.") for n in names(node))

    def is_plotting(node):
        return any(n.split(".")[-1].startswith("plotting") for n in names(node))

    def module_level(tree):
        stack = list(ast.iter_child_nodes(tree))
        while stack:
            node = stack.pop()
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                continue
            yield node
            stack.extend(ast.iter_child_nodes(node))

    offenders = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel.startswith("report/plotting"):  # the figure layer
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        in_cli = rel.startswith("cli/")
        offenders += [f"{rel}:{n.lineno}" for n in ast.walk(tree) if is_mpl(n)]
        offenders += [f"{rel}:{n.lineno}" for n in (module_level(tree) if in_cli else ast.walk(tree))
                      if is_plotting(n)]
    return offenders


def test_only_plotting_imports_matplotlib(tmp_path):
    """Static check: no spinlin module except the figure layer (``report/plotting*.py``) imports matplotlib.

    (A runtime check is not possible: python-control, used by linearize/controllability/lqr,
    imports matplotlib on its own.)  The check must be able to fail: a copy of the package with a
    probe module that imports matplotlib, and a CLI module with a module-level plotting import.
    """
    import shutil

    assert _plot_import_offenders(ROOT / "spinlin") == []
    assert len(list((ROOT / "spinlin").rglob("*.py"))) > 40  # the walk reaches the subpackages
    copy = tmp_path / "spinlin"
    shutil.copytree(ROOT / "spinlin", copy, ignore=shutil.ignore_patterns("__pycache__", "*.csv"))
    (copy / "analysis" / "_probe.py").write_text("def f():\n    import matplotlib.pyplot as plt\n")
    (copy / "cli" / "_probe.py").write_text("from ..report.plotting import plot_simulation\n")
    assert sorted(_plot_import_offenders(copy)) == ["analysis/_probe.py:2", "cli/_probe.py:1"]


def test_reports_index_rows_have_two_cells():
    # reports/README.md is a two-column table (report, finding): a "|" inside a finding (|ψ|, |Re λ|) must be
    # escaped or it splits the row (seen twice)
    import re
    from pathlib import Path

    rows = [ln for ln in (Path(__file__).parents[1] / "reports" / "README.md").read_text(encoding="utf-8").splitlines()
            if ln.startswith("| [")]
    assert len(rows) >= 11
    bad = [ln[:60] for ln in rows if len(re.findall(r"(?<!\\)\|", ln)) != 3]
    assert not bad, bad
