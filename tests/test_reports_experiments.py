"""``analyses/zhang2019_experiments.py`` runs end to end (``--smoke``), writes its files and holds its key numbers.

The hover part of the study runs at full size in every mode, so its numbers are asserted here: the
as-flown vehicle hovers at Zhang2019 (62), the groups that can and cannot reproduce (62), and the
equal Fig. 8 offsets of the candidates (the static offset depends only on the plant's hover).  The
flights are shortened in ``--smoke`` (numbers not meaningful).  Same seed -> same files: slow.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from analysis_helpers import load_analysis


def _strict_json(path):
    def bad(c):
        raise ValueError(f"non-standard JSON constant {c} in {path}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=bad)


@pytest.fixture(scope="module")
def smoke_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("experiments")
    assert load_analysis("zhang2019_experiments").main(["--smoke", "--out", str(out)]) == 0
    return out


def test_files_and_sections(smoke_out, mplcleanup):
    md = (smoke_out / "report.md").read_text(encoding="utf-8")
    for head in ("1. Measured hover (62)–(63)", "2. Take-off with a 1 m step in y", "3. Hand launch", "Notes"):
        assert head in md
    assert "](../region_of_attraction/report.md)" in md
    figs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert set(figs) == {"hover_fit.png", "fig8_lqr.png", "fig8_integral.png", "fig8_height.png",
                         "fig9_state_feedback.png", "fig9_lqr_kalman.png", "fig9_tilt.png"}
    for f in figs:
        p = smoke_out / f
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 3000


def test_key_numbers(smoke_out, mplcleanup):
    d = _strict_json(smoke_out / "data.json")
    assert d["meta"]["mode"] == "smoke"
    hv = d["hover"]
    np.testing.assert_allclose(hv["as_flown"]["omega_B"], [6.9, -1.2, 24.8], atol=1e-6)  # Zhang2019 (62)
    assert abs(hv["as_flown"]["thrust"] - 2.12) <= 0.005  # (63)
    fits = hv["fits"]
    assert fits["all (as-flown)"]["success"] and fits["propeller r_P,x, r_P,y, κ"]["success"]
    assert not fits["drag K_d"]["success"] and not fits["inertia I_B (6 entries)"]["success"]
    assert fits["inertia I_B (6 entries)"]["rank"] == 2
    offs = [f["predicted_fig8_offset"] for f in fits.values() if f["success"]]
    assert len(offs) >= 2 and max(offs) - min(offs) < 1e-6 and offs[0] < 0
    # the take-off data carry the closed-form offset of the as-flown plant and its parts
    terms = d["takeoff"]["closed_form_offset_terms"]
    assert terms["offset"] == pytest.approx(offs[0], abs=1e-9)
    assert set(d["takeoff"]["loops"]) == {"lqr", "integral", "lqr_ref_in_filter"}
    assert set(d["hand_launch"]["recovery"]) == {"lqr_kalman_zero", "lqr_kalman", "state_feedback", "lqr_kalman_qw"}


@pytest.mark.slow
def test_same_seed_same_files(smoke_out, tmp_path, mplcleanup):
    assert load_analysis("zhang2019_experiments").main(["--smoke", "--out", str(tmp_path)]) == 0
    for name in ("data.json", "report.md"):
        assert (tmp_path / name).read_bytes() == (smoke_out / name).read_bytes()
