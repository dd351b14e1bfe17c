"""The simulation report scripts run end to end, write their files, are deterministic, and hold their key numbers.

``analyses/bernardes2023_simulations.py`` and ``analyses/reference_code_defects.py`` are loaded from
their paths and their ``main(argv)`` is run with ``--smoke`` (smallest sizes) into temporary
directories, twice each.  Key numbers asserted at smoke size: the defects report's CSV agreement,
nutation pairs, gravity mirror and Euler growth (test_defects_key_numbers); the simulations report's
Sim. 3 stability limit |psi| < 90 deg and (9.30) fits, and Sim. 2 impulse rejection
(test_sims_smoke_key_numbers).  The paper-size runs (``--quick``, what ``make report`` runs) are
marked slow.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from analysis_helpers import load_analysis



_load = load_analysis


def _strict_json(path: Path) -> dict:
    def bad(c):
        raise ValueError(f"non-standard JSON constant {c} in {path}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=bad)


def _check_files(out: Path, n_min: int) -> None:
    md = (out / "report.md").read_text(encoding="utf-8")
    figs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert len(figs) >= n_min, f"report.md references {len(figs)} figures"
    for f in figs:
        p = out / f
        assert p.is_file() and p.stat().st_size > 3000, f"figure {f} missing or empty"
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "data.json").is_file()


def _runs(tmp_path_factory, name, argv):
    """One run of ``name`` (the second run of the determinism tests is slow: ``make test-all``)."""
    mod = _load(name)
    out = tmp_path_factory.mktemp(f"{name}0")
    assert mod.main(["--out", str(out)] + argv) == 0
    return [out]


def _second_run_identical(tmp_path, name, argv, first):
    """Issue #5: the same arguments give byte-identical data.json and report.md."""
    assert _load(name).main(["--out", str(tmp_path)] + argv) == 0
    for f in ("data.json", "report.md"):
        assert (tmp_path / f).read_bytes() == (first / f).read_bytes(), f


@pytest.fixture(scope="module")
def defects_runs(tmp_path_factory):
    return _runs(tmp_path_factory, "reference_code_defects", ["--smoke"])


@pytest.fixture(scope="module")
def sims_runs(tmp_path_factory):
    return _runs(tmp_path_factory, "bernardes2023_simulations", ["--smoke"])


# ------------------------------------------------------------------ reference-code defects
def test_defects_files(defects_runs, mplcleanup):
    _check_files(defects_runs[0], 5)


@pytest.mark.slow
def test_defects_determinism(defects_runs, tmp_path, mplcleanup):
    _second_run_identical(tmp_path, "reference_code_defects", ["--smoke"], defects_runs[0])


def test_defects_key_numbers(defects_runs, mplcleanup):
    d = _strict_json(defects_runs[0] / "data.json")
    assert d["meta"]["mode"] == "smoke"
    csv = d["csv"]
    if csv is not None:  # SPEC §7: the reference-code configuration reproduces the CSV to its print precision
        assert csv["max_err_m"] < 1e-9
        assert csv["max_err_w"] < 1e-6
        assert csv["max_err_alpha"] < 1e-8
        assert csv["max_err_rotor_previous_step"] < 1e-4 < csv["max_err_rotor_same_step"]
    # SPEC §7: nutation pairs of the reduced C-frame model
    pairs = {g: complex(*z) for g, z in d["gyro"]["nutation_pair"].items()}
    assert pairs["full"] == pytest.approx(complex(-2.13, 42.24), abs=0.01)
    assert pairs["off"] == pytest.approx(complex(-2.13, 15.43), abs=0.01)
    assert pairs["wrong-sign"] == pytest.approx(complex(-2.13, 12.44), abs=0.01)
    assert abs(pairs["reference-code"].imag - 14.87) < 0.01
    # defect 2: the mirror changes translation only
    gm = d["gravity_mirror"]
    assert gm["rk4_attitude_diff"] == 0.0
    assert gm["gravity_E_mirrored_t0"] == pytest.approx([-9.81, 0.0, 0.0], abs=1e-9)
    # defect 3: |v_B| grows by |1 + i w dt| per step with the body-frame Euler step, not otherwise
    wbar = d["euler"]["omega_bar"]
    hv = d["euler"]["hover"]
    for lab, r in hv.items():
        if r["integrator"] == "euler-body":
            assert r["growth_per_step"] == pytest.approx(math.hypot(1.0, wbar * r["dt"]), rel=1e-15)
            n = round(d["meta"]["sizes"]["euler_duration"] / r["dt"])
            assert r["speed_end"] == pytest.approx(r["growth_per_step"] ** n, rel=1e-6)
        else:
            assert r["speed_end"] == pytest.approx(1.0, abs=1e-9)
    tf = d["euler"]["torque_free"]
    assert tf["rk4 1 ms"]["dL_end"] < 1e-7 and tf["rk4 1 ms"]["dE_end"] < 1e-7
    assert tf["euler-body 1 ms"]["dE_end"] > 1e-3


def test_defects_parse_args():
    mod = _load("reference_code_defects")
    a = mod.parse_args([])
    assert (str(a.out), a.mode) == ("reports/reference_code_defects", "quick")
    assert mod.parse_args(["--full"]).mode == "full"
    with pytest.raises(SystemExit):
        mod.parse_args(["--full", "--smoke"])


# ------------------------------------------------------------------ Bernardes2023 simulations
@pytest.mark.slow
def test_sims_determinism(sims_runs, tmp_path, mplcleanup):
    _second_run_identical(tmp_path, "bernardes2023_simulations", ["--smoke"], sims_runs[0])


def test_sims_files(sims_runs, mplcleanup):
    a = sims_runs[0]
    _check_files(a, 13)
    md = (a / "report.md").read_text(encoding="utf-8")
    assert "Ambiguity of κ, P and Ω" in md and "P_code" in md
    assert "sim3_spiral_prediction.png" in md and "ep_crosscheck.png" in md


def test_sims_structure(sims_runs, mplcleanup):
    d = _strict_json(sims_runs[0] / "data.json")
    assert d["meta"]["mode"] == "smoke"
    assert len(d["sim1"]["metrics"]["complete/code"]) == 5  # Table 3 waypoints
    assert set(d["sim1"]["variants"]) >= {"code", "table2_k1", "table2_k0"}
    assert all(s == "completed" for s in d["sim1"]["status"].values())
    assert d["sim2"]["impulses"] and all(abs(i["magnitude"]) <= 26.0 for i in d["sim2"]["impulses"])
    psi = d["sim3"]["psi_deg"]
    assert 0.0 in psi and 85.0 in psi and 95.0 in psi
    assert set(d["sim4"]["metrics"]) == {"complete", "ref_gyro"}
    # thesis Fig. 9.12: (9.31) against the Sim 3 runs, psi = 80 deg in the sweep, both start times
    assert 80.0 in psi
    pred = d["sim3_prediction"]
    assert pred["starts"] == [0.002, 1.25] and set(pred["plants"]) == {"complete", "ref_gyro"}
    rows = pred["plants"]["ref_gyro"]["rows"]
    assert {r["psi_deg"] for r in rows} == {p for p in psi if abs(p) < 90.0}
    # Bernardes2023 (44)-(46) against the CoM model: round-off agreement for every gyro option
    ep = d["euler_poincare"]
    assert set(ep["derivative"]) == {"full", "off", "reference-code"}
    assert all(v["acc_max"] <= ep["tol"] and v["wdot_max"] <= ep["tol"] for v in ep["derivative"].values())
    assert all(ep["trajectory"]["max_ep"][k] <= ep["trajectory"]["max_solver"][k] for k in "svRw")


def test_sims_smoke_key_numbers(sims_runs, mplcleanup):
    """Smoke sizes (0.6 s per Sim. 3 run, 45 deg psi steps plus 15, 75, 85, 90, 95 deg; one Sim. 2 impulse).

    BernardesThesis Fig. 9.8 / (9.30): with a constant spin error psi the MNV spiral converges for
    |psi| < 90 deg: every |psi| <= 85 deg converges and the first failure is at 90 deg, on the complete
    plant and with the reference code's gyro.  The fitted spiral angle atan2(b, a) follows psi to within
    10 deg for |psi| <= 60 deg in the 0.6 s runs (observed at most 8.0 deg, complete plant, psi = 60;
    the slow paper-size test holds it to 3 deg) and has the sign of psi.  The fitted decay rate a of the
    spiral is proportional to cos psi ((9.30): a = lambda cos psi): a(psi)/a(0) - cos psi within 0.015 for
    every |psi| <= 90 deg with the reference code's gyro (observed at most 0.0092, psi = -45), within 0.05
    for |psi| <= 60 deg on the complete plant, whose rotor gyro slows the spiral (observed -0.038 at 60).
    Sim. 2: the 8.7 N m impulse
    raises the body rate error more than 50x above its baseline (observed 2.55 / 0.023 rad/s) and the
    loop brings it back within 0.05 s (t_90 observed 9, 12 and 19 ms)."""
    d = _strict_json(sims_runs[0] / "data.json")
    for key in ("complete", "ref_gyro"):
        assert d["sim3"]["bounds"][key]["all_converge_up_to_abs_psi"] == 85.0, key
        assert d["sim3"]["bounds"][key]["first_failure_abs_psi"] == 90.0, key
        rows = {r["psi_deg"]: r for r in d["sim3"]["metrics"][key]}
        for p in (-45.0, 0.0, 15.0, 30.0, 45.0, 60.0):
            fit = rows[p]["fit"]["atan2_b_a_deg"]
            assert rows[p]["converges"] and abs(fit - p) <= 10.0, (key, p, fit)
            assert p == 0.0 or np.sign(fit) == np.sign(p), (key, p, fit)
        for p in (120.0, 135.0, 150.0, 180.0):
            assert not rows[p]["converges"], (key, p)
        a0 = rows[0.0]["fit"]["a"]
        psis, tol = ((-90.0, -45.0, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0, 90.0), 0.015) if key == "ref_gyro" else \
            ((-45.0, 15.0, 30.0, 45.0, 60.0), 0.05)
        for p in psis:
            ratio = rows[p]["fit"]["a"] / a0
            assert abs(ratio - np.cos(np.radians(p))) <= tol, (key, p, ratio)
    for key, runs in d["sim2"]["rejection"].items():
        for ev in runs:
            assert ev["rate"]["peak"] > 50.0 * ev["rate"]["baseline"], (key, ev["rate"])
            assert ev["rate"]["t_90"] is not None and ev["rate"]["t_90"] < 0.05, (key, ev["rate"])


def test_sims_plants_are_the_library_plant():
    """The script's three plants are spinlin.studies.benchmark.Plant; their numerics become SimOptions/ActuatorModel."""
    from spinlin.sim.simulation import ActuatorModel, SimOptions
    from spinlin.studies.benchmark import PLANTS, BenchmarkError, Plant

    mod = _load("bernardes2023_simulations")
    assert all(isinstance(p, Plant) for p in (mod.COMPLETE, mod.REF_GYRO, mod.REF_EXACT))
    assert mod.COMPLETE.sim_options() == SimOptions(dt=1e-3) == PLANTS["complete"].sim_options()
    assert mod.COMPLETE.actuator() == ActuatorModel() and mod.REF_GYRO.vehicle().gyro == "reference-code"
    ex = mod.REF_EXACT
    assert ex.sim_options(record_every=10) == SimOptions(dt=1e-4, integrator="euler-body", gravity_mirror=True,
                                                        record_every=10)
    assert ex.actuator(ActuatorModel(sigma=0.1)) == ActuatorModel(sigma=0.1, direction_delay=1)
    assert (ex.ctrl_period, ex.vehicle().gyro) == (1e-4, "reference-code")
    for bad in ({"ctrl_period": 1.5e-3}, {"dt": 0.0}, {"integrator": "rk45"}, {"direction_delay": 2}):
        with pytest.raises(BenchmarkError, match=next(iter(bad))):
            Plant("x", "x", **bad)


def test_spin_error_wrapper_matches_sensor_model():
    """The per-member spin-error wrapper equals SensorModel(spin_error=psi) for one member."""
    mod = _load("bernardes2023_simulations")
    from spinlin.model.catalogue import bernardes2023
    from spinlin.sim.controllers import MNVController
    from spinlin.sim.simulation import SensorModel, simulate

    v = bernardes2023()
    x0 = mod._state(np.array([math.cos(0.4), 0.0, math.sin(0.4), 0.0]), np.array([0.0, 0.0, 5.0]), v)
    psi = np.radians([30.0, 70.0])
    wrapped = simulate(v, mod.SpinErrorController(MNVController(v, reference_code=True), psi, 0.2),
                       np.tile(x0, (2, 1)), 0.2)
    for i in range(2):
        ref = simulate(v, MNVController(v, reference_code=True), x0, 0.2,
                       sensor=SensorModel(spin_error=psi[i], spin_drift=0.2))
        np.testing.assert_array_equal(wrapped.x[i], ref.x[0])


def test_stacked_controller_matches_separate_runs():
    mod = _load("bernardes2023_simulations")
    from spinlin.model.catalogue import bernardes2023
    from spinlin.sim.controllers import MNVController
    from spinlin.sim.simulation import simulate

    v = bernardes2023()
    x0 = mod._state(np.array([math.cos(0.3), math.sin(0.3), 0.0, 0.0]), np.zeros(3), v)
    ca, cb = MNVController(v, reference_code=True), MNVController(v, kappa=1, P=v.weight, K_p=6.0)
    both = simulate(v, mod.StackedController([(ca, 1), (cb, 1)]), np.tile(x0, (2, 1)), 0.2)
    for i, c in enumerate((ca, cb)):
        np.testing.assert_array_equal(both.x[i], simulate(v, c, x0, 0.2).x[0])


def test_sims_parse_args():
    mod = _load("bernardes2023_simulations")
    a = mod.parse_args([])
    assert (str(a.out), a.mode, a.seed) == ("reports/bernardes2023_simulations", "quick", 2023)
    with pytest.raises(SystemExit):
        mod.parse_args(["--quick", "--full"])


@pytest.mark.slow
def test_sims_quick_key_numbers(tmp_path, mplcleanup):
    """``make report`` sizes: Sim 1 settles, Sim 3 reproduces (9.30) and the 90° stability limit."""
    mod = _load("bernardes2023_simulations")
    assert mod.main(["--out", str(tmp_path)]) == 0
    d = _strict_json(tmp_path / "data.json")
    for wp in d["sim1"]["metrics"]["complete/code"][1:]:
        assert wp["settle_5deg"] is not None and wp["settle_5deg"] < 1.6
    for key in ("complete", "ref_gyro"):
        rows = {r["psi_deg"]: r for r in d["sim3"]["metrics"][key]}
        for p in (-60.0, -30.0, 0.0, 30.0, 60.0):
            assert rows[p]["converges"]
            assert rows[p]["fit"]["atan2_b_a_deg"] == pytest.approx(p, abs=3.0)  # thesis (9.30)
        for p in (120.0, 150.0, 180.0):
            assert not rows[p]["converges"]
        assert d["sim3"]["bounds"][key]["all_converge_up_to_abs_psi"] == 85.0
    assert d["sim4"]["metrics"]["ref_gyro"]["median_abs_error_safe_deg"] < 3.0
    # thesis Fig. 9.12 / (9.31): from t = 1.25 s the reference-code-gyro paths follow the spiral within 5 % of
    # r_0 up to |psi| = 75 deg (observed), the later start is better for most psi (observed 34 of 35), and
    # with the fitted angle atan2(b, a) the path is a log spiral within 5 % of the local radius (observed 2.0 %)
    sm = d["sim3_prediction"]["plants"]["ref_gyro"]["summary"]
    assert sm["by_start"]["1.25"]["follow_up_to_abs_psi"] >= 60.0
    assert sm["later_better"] > 0.8 * sm["n_pairs"]
    assert sm["by_start"]["1.25"]["fitted_worst_rel"][1] <= 0.05
