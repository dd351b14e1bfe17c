"""The Mueller2016 multicopter report (analyses/mueller2016_multicopters.py) at smoke size: files, key numbers
against SPEC-multicopter §10 (tolerance: half a unit of the last printed digit), verdict sentences from data."""

import copy
import json
import re

import pytest

import spinlin.report.multicopter_sections as sections
import spinlin.studies.multicopter_pipeline as pipe
from analysis_helpers import load_analysis


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    mod = load_analysis("mueller2016_multicopters")
    out = tmp_path_factory.mktemp("mueller")
    assert mod.main(["--smoke", "--out", str(out)]) == 0
    return mod, out, json.loads((out / "data.json").read_text(encoding="utf-8"))


def test_files(run, mplcleanup):
    _, out, data = run
    md = (out / "report.md").read_text(encoding="utf-8")
    figs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert len(figs) == 8
    for f in figs:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert data["settings"]["mode"] == "smoke"
    assert "## Failsafe flights (Sec. 5.4) in simulation" in md
    assert "## Spinners in closed loop" in md
    assert "## The single-rotor pipeline on multicopters (L-frame models)" in md
    assert "## How late may the failsafe switch come? (detection delay)" in md
    from spinlin.studies.multicopter_failsafe import delay_sentence
    for sw in data["delays"].values():  # smoke: 0 and 100 ms, 2 s
        assert [f["delay"] for f in sw["flights"]] == [0.0, 0.1] and delay_sentence(sw) in md


def test_spinner_section_from_data(run):
    # issue #13 "Done when": spinners and the open-loop-unstable bispinner through to simulation; smoke size (1.2 s)
    # is too short to settle the 0.5 m offset, so the sentences are checked for their dependence on the data
    mod, out, data = run
    md = (out / "report.md").read_text(encoding="utf-8")
    sp = data["spinners"]
    assert sp["order"] == ["quadspinner", "trispinner", "bispinner"] and sp["tilts"] == [10.0, 20.0]
    assert sections.spinner_sentence(sp) in md and sections.open_loop_sentence(sp) in md
    # SPEC-multicopter §7: only the bispinner's (27) is unstable; its growth rate 33.81 1/s (0.5 %)
    assert "Open-loop unstable: bispinner." in sections.open_loop_sentence(sp)
    assert sp["vehicles"]["bispinner"]["open_loop"]["growth"]["rate"] == pytest.approx(33.81, rel=5e-3)
    good = copy.deepcopy(sp)
    for v in good["vehicles"].values():
        for f in v["flights"]:
            f.update(recovered=True, t_recover=1.0)
    assert "All 3 spinners recover from every tilt tried." in sections.spinner_sentence(good)
    good["vehicles"]["bispinner"]["flights"][1]["recovered"] = False
    s = sections.spinner_sentence(good)
    assert "bispinner recovers from 1 of 2 (10 deg" in s and "All 3 recover from 10 deg" in s
    assert s.endswith("not recovered from every tilt: bispinner.")
    bad = copy.deepcopy(sp)
    bad["vehicles"]["bispinner"]["max_real"] = -1.0
    assert "Open-loop unstable: none." in sections.open_loop_sentence(bad)


def test_lframe_section_from_data(run):
    # issue #13: the L-frame pipeline section; the sentences are in the report as the data give them
    mod, out, data = run
    md = (out / "report.md").read_text(encoding="utf-8")
    lf, lqg = data["lframe"], data["lqg"]
    assert lf["order"] == ["quadrotor-fail34", "bispinner"]
    for f in (pipe.lframe_pbh_sentence, pipe.lframe_lqr_sentence, pipe.lframe_flight_sentence,
              pipe.lframe_validation_sentence):
        assert f(lf, mod.LABEL.get) in md
    assert pipe.lqg_sentence(lqg, mod.LABEL.get) in md
    assert "infeasible hover" in md  # props 3, 4 failed: PBH only
    assert [c["vehicle"] for c in lqg["cases"]] == ["quadrotor-fail4", "quadspinner"]


def test_failsafe_section_from_data(run):
    # issue #13: the Sec. 5.4 flights in the report; smoke size (3 s) is too short to settle, the numbers are the
    # targets (SPEC-multicopter §8.5 |omega_bar| = 19.86, §10 24.52 rad/s) and the sentences' dependence on the data
    mod, out, data = run
    md = (out / "report.md").read_text(encoding="utf-8")
    fs = data["failsafe"]
    assert [(f["case"], f["delay"]) for f in fs["flights"]] == [("quadrotor-fail4", 0.0), ("quadrotor-fail4", 0.05),
                                                               ("quadrotor-fail24", 0.0), ("quadrotor-fail24", 0.05)]
    assert not any(f["diverged"] for f in fs["flights"])
    assert fs["flights"][0]["target_spin"] == pytest.approx(19.86, abs=0.005)
    assert fs["flights"][2]["target_spin"] == pytest.approx(24.52, abs=0.005)
    assert mod.failsafe_sentence(fs) in md and mod.paper_comparison_sentence(fs) in md
    n_ok = sum(f["recovered"] for f in fs["flights"])
    assert mod.failsafe_sentence(fs).startswith(f"{n_ok} of 4 flights recover")
    good = copy.deepcopy(fs)
    for f in good["flights"]:
        f["recovered"] = True
    assert mod.failsafe_sentence(good).startswith("4 of 4") and "settle at" in mod.paper_comparison_sentence(good)
    good["flights"][1]["recovered"] = False
    assert "do not all settle" in mod.paper_comparison_sentence(good)


# SPEC-multicopter §10, independent values: (speeds, omega, P, r_hvr [mm]) and the printed decimals of each
SPEC10 = {
    "quadrotor": ((437.4, 437.4, 437.4, 437.4), (0, 0, 0), 36.82, 0.0, (1, 2, 2, 1)),
    "quadrotor-fail4": ((583.7, 363.6, 583.7, 0), (0.16, 4.28, 19.40), 46.77, 5.5, (1, 2, 2, 1)),
    "quadrotor-fail24": ((643.1, 0, 643.1, 0), (0, 0, 24.52), 54.13, 0.0, (1, 2, 2, 1)),
    "quadrotor-fail34": ((1060.7, 219.4, 0, 0), (25.44, 0.06, 23.21), 127.0, 9.1, (1, 2, 1, 1)),
    "quadrotor-fail234": ((1102.1, 0, 0, 0), (27.94, -1.61, 24.52), 140.8, 8.1, (1, 2, 1, 1)),
}


@pytest.mark.parametrize("name", list(SPEC10))
def test_hover_numbers_spec10(run, name):
    data = run[2]
    h = data["cases"][name]["hover"]
    sp, w, P, r, dec = SPEC10[name]
    half = [0.5 * 10.0 ** -d for d in dec]
    assert all(abs(a - b) <= half[0] + 1e-9 for a, b in zip(h["rotor_speeds"], sp)), h["rotor_speeds"]
    assert all(abs(a - b) <= half[1] + 1e-9 for a, b in zip(h["omega_B"], w)), h["omega_B"]
    assert abs(h["power"] - P) <= half[2] + 1e-9
    assert abs(1e3 * h["hover_radius"] - r) <= half[3] + 1e-9


def test_feasibility_verdicts_and_eccentric_marks(run):
    # SPEC-multicopter §10: two adjacent (6.90 N) and three failed (7.44 N) exceed 3.8 N; §6: 0.51 m = 3 l, 1.02 m = 6 l
    data = run[2]
    infeasible = {k for k, c in data["cases"].items() if not c["hover"]["feasible"]}
    assert infeasible == {"quadrotor-fail34", "quadrotor-fail234"}
    assert abs(data["cases"]["quadrotor-fail34"]["max_thrust"] - 6.90) <= 0.005
    assert abs(data["cases"]["quadrotor-fail234"]["max_thrust"] - 7.44) <= 0.005
    ecc = data["eccentric"]
    assert abs(ecc["rho_reverse"] - 0.51) <= 1e-9 and abs(ecc["rho_hull"] - 1.02) <= 1e-9
    # Sec. 5.3 / 7 (SPEC §5.2, §7): controllable except two opposing and the spinners, stabilisable everywhere
    verdicts = {k: (c["attitude"]["pbh"]["controllable"], c["attitude"]["pbh"]["stabilizable"])
                for k, c in data["cases"].items()}
    assert verdicts == {k: (k not in ("quadrotor-fail24", "quadspinner", "trispinner", "bispinner"), True)
                        for k in data["cases"]}
    # errata §8.3: the printed two-adjacent point leaves 0.0145 N m in (17) (printed precision of the SPEC number)
    res = data["cases"]["quadrotor-fail34"]["printed_point_residual"]["moment_Nm"]
    assert abs(max(abs(x) for x in res) - 0.0145) <= 0.00005


def test_verdict_sentences_come_from_data(run):
    mod, out, data = run
    md = (out / "report.md").read_text(encoding="utf-8")
    for s in mod.hover_sentences(data) + mod.eccentric_sentences(data["eccentric"]):
        assert s in md
    for s in (mod.controllability_sentence(data), mod.lqr_sentence(data), mod.family_sentence(data["family"])):
        assert s in md
    assert "is reproduced" in mod.eccentric_sentences(data["eccentric"])[0]
    bad = copy.deepcopy(data)
    for r in bad["eccentric"]["relaxed"]:
        r["power"] *= 1.1  # 10 % above the centred power: the 5 % claim must fail
    assert "not reproduced" in mod.eccentric_sentences(bad["eccentric"])[0]
    bad = copy.deepcopy(data)
    bad["cases"]["quadrotor-fail24"]["attitude"]["pbh"]["controllable"] = True
    assert "for 7 of 8 vehicles" in mod.controllability_sentence(bad)


def test_bad_option_one_line(capsys):
    mod = load_analysis("mueller2016_multicopters")
    assert mod.main(["--seed", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--seed" in err[0]
