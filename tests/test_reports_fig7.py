"""``analyses/zhang2019_fig7.py`` (issue #11 §2-3): smoke run, the data behind its verdicts, bad input.

The study's numbers are checked where they are computed (tests/test_loops.py, test_fig7_shape.py,
test_design_margins.py); here: the script runs end to end, its verdicts are the ones its data.json
implies (recomputed here from the stored maps), and bad input is one error line with exit status 2.
"""

import json
import re

import numpy as np
import pytest

from analysis_helpers import load_analysis
from spinlin.studies.fig7_shape import reproduces_shape, shape_metrics

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig7")
    assert load_analysis("zhang2019_fig7").main(["--smoke", "--workers", "1", "--quiet", "--out", str(out)]) == 0
    return out


def test_smoke_files_and_grid_through_the_chosen_design(smoke, mplcleanup):
    md = (smoke / "report.md").read_text(encoding="utf-8")
    figs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert len(figs) == 6  # loops x sizes, levels, margin maps, failures vs margin, 2 margin curves
    for f in figs:
        assert (smoke / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    d = json.loads((smoke / "data.json").read_text(encoding="utf-8"))
    assert d["mode"] == "smoke" and d["settings"]["loops"] == ["kalman", "process_noise"]
    xs, ys = np.array(d["grid"]["xs"]), np.array(d["grid"]["ys"])
    assert np.isclose(xs, -0.32).any() and np.isclose(ys, -0.03).any()  # Zhang2019 Sec. 5.2.3 chosen design
    assert np.allclose(np.diff(xs), 0.2) and np.allclose(np.diff(ys), 0.2)


def test_stored_verdicts_follow_from_the_stored_maps(smoke):
    """Every 'reproduces' entry of data.json is recomputed from the stored map and Fig. 6 values."""
    d = json.loads((smoke / "data.json").read_text(encoding="utf-8"))
    g = d["grid"]
    f6 = np.array(g["fig6_log10_p"], dtype=float)
    feas = np.array(g["exists"], dtype=bool) & (np.array(g["thrust_fraction"], dtype=float) <= 1.0)
    ix = int(np.argmin(np.abs(np.array(g["xs"]) + 0.32)))
    iy = int(np.argmin(np.abs(np.array(g["ys"]) + 0.03)))
    n = d["settings"]["vehicles"]
    hits = []
    for key, m in d["maps"].items():
        f = np.array(m["failures"], dtype=float)
        f[np.array(m["status"]) != "ok"] = np.nan
        sm = shape_metrics(f, f6, n, g["xs"], g["ys"], chosen_failures=f[iy, ix], feasible=feas)
        assert sm["n_good"] == d["shape"][key]["n_good"] and sm["flat"] == d["shape"][key]["flat"]
        if reproduces_shape(sm):
            hits.append(key)
    assert hits == d["reproduces"]
    md = (smoke / "report.md").read_text(encoding="utf-8")
    assert ("No loop at any of these sizes has the paper's shape" in md) == (not hits)


@pytest.mark.parametrize("argv, word", [
    (["--vehicles", "0"], "--vehicles"),
    (["--sizes", "0.1,1.5"], "sizes"),
    (["--loops", "kalman,nope"], "loops"),
    (["--process-noise", "-1"], "--process-noise"),
    (["--full", "--smoke"], "not allowed"),
])
def test_bad_input_is_one_line(argv, word, tmp_path, capsys):
    assert load_analysis("zhang2019_fig7").main(argv + ["--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("zhang2019_fig7: error:") and word in err[0], err
