"""``analyses/zhang2019_saturation.py`` runs end to end at smoke size, writes its files and holds its key numbers.

One ``--smoke`` run into a temporary directory (about 5 s); the default run (``make report``) is not
repeated here.  Key numbers at smoke size: the referee's sigma_u table of the paper's filter
(sigma_act = 0.01 N, sensors x10, x20, x40: 0.0104, 0.0106, 0.0110 N), sigma_u parts that add in
variance, the map agreement within [0, 1], and a validation level whose predicted probability is the
bisection target.  Bad options exit with status 2 and one error line.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from analysis_helpers import load_analysis


def _strict_json(path: Path) -> dict:
    def bad(c):
        raise ValueError(f"non-standard JSON constant {c} in {path}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=bad)


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    mod = load_analysis("zhang2019_saturation")
    out = tmp_path_factory.mktemp("saturation")
    assert mod.main(["--smoke", "--out", str(out)]) == 0
    return mod, out


def test_saturation_report_files_and_key_numbers(smoke, mplcleanup):
    mod, out = smoke
    md = (out / "report.md").read_text(encoding="utf-8")
    figs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert len(figs) == 3
    for f in figs:
        p = out / f
        assert p.is_file() and p.stat().st_size > 3000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    d = _strict_json(out / "data.json")
    assert d["settings"]["mode"] == "smoke" and d["settings"]["process_noise"] == 1e-3
    rows = d["sigma_u_table"]["paper_filter"]
    assert d["sigma_u_table"]["sensor_scales"] == [1.0, 10.0, 20.0, 40.0]
    assert [round(r["sigma_u"], 4) for r in rows[1:]] == [0.0104, 0.0106, 0.0110]  # the referee's table
    for r in rows + d["sigma_u_table"]["process_noise_filter"]:
        assert r["sigma_u_meas"] ** 2 + r["sigma_u_act"] ** 2 == pytest.approx(r["sigma_u"] ** 2, rel=1e-9)
    a = d["map"]["agreement"]
    assert 0.0 <= a["fraction_within"] <= 1.0 and a["n_cells"] >= 1
    (lv,) = d["validation"]
    assert lv["prediction"]["log10_p"] == pytest.approx(mod.SIZES["smoke"]["targets"][0], abs=1e-8)
    assert lv["observed"]["n"] == 4 * 500 and lv["observed"]["all_completed"]
    assert d["old_case"]["noise"]["sigma_actuator"] == 0.3
    assert "Smoke-test sizes" in md and "## Reproduce" in md


@pytest.mark.parametrize("argv, msg", [(["--process-noise", "-1"], "--process-noise"), (["--seed", "-3"], "--seed"),
                                       (["--smoke", "--full"], "not allowed with")])
def test_saturation_report_bad_options(argv, msg, tmp_path, capsys):
    mod = load_analysis("zhang2019_saturation")
    assert mod.main(argv + ["--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("zhang2019_saturation: error:") and msg in err and "\n" not in err
