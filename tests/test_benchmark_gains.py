"""Gain sweeps of the LQR-vs-MNV benchmark: turn check, grid extension, interpolated fronts and the
LQR/MNV ratio along the effort axis (issue #12 §2), on constructed numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinlin.studies import scenario_gains as G
from spinlin.studies.benchmark import ControllerSpec


def test_interp_front_is_log_log_linear_between_front_points():
    """issue #12 §2: the front is interpolated linearly in (log effort, log settling).  Points (0.01, 4 s),
    (1, 1 s) and a dominated (0.1, 5 s): at e = 0.1 (halfway in log) the front gives sqrt(4 * 1) = 2 s;
    outside [0.01, 1] N^2 s it is undefined."""
    e = np.array([0.01, 1.0, 0.1, 0.5])
    t = np.array([4.0, 1.0, 5.0, np.inf])  # the inf point never settles: not on the front
    out = G.interp_front(e, t, np.array([0.005, 0.01, 0.1, 1.0, 2.0]))
    assert math.isnan(out[0]) and math.isnan(out[4])
    np.testing.assert_allclose(out[1:4], [4.0, 2.0, 1.0], rtol=1e-12)


def _families(rng, n=16):
    """MNV gains on T = 0.1 e^-0.5, LQR gains on 0.05 e^-0.5 (ratio 0.5 at every effort), each draw's settling
    time multiplied by a common factor (paired draws: the factor cancels in the ratio)."""
    eff = np.geomspace(0.01, 1.0, 6)
    fac = rng.uniform(0.8, 1.2, n)
    mnv = 0.1 * eff[:, None] ** -0.5 * fac
    lqr = 0.05 * eff[:, None] ** -0.5 * fac
    settle = np.vstack([mnv, lqr])
    effort = np.vstack([np.repeat(eff[:, None], n, 1)] * 2)
    return settle, effort, np.r_[np.zeros(6, bool), np.ones(6, bool)]


def test_front_ratio_recovers_a_constant_ratio_with_a_degenerate_band(rng):
    """issue #12 §2: LQR front = 0.5 x MNV front at every effort -> ratio 0.5 at all 20 levels over the common
    range [0.01, 1] N^2 s; with paired draws the bootstrap cannot move the ratio (band [0.5, 0.5], 1e-9)."""
    settle, effort, lqr = _families(rng)
    r = G.front_ratio(settle, effort, lqr, np.random.default_rng(1), n_boot=200)
    np.testing.assert_allclose(r["range"], [0.01, 1.0], rtol=1e-12)
    assert len(r["effort"]) == G.N_LEVELS
    for k in ("value", "low", "high"):
        np.testing.assert_allclose(r["ratio"][k], 0.5, rtol=1e-9)
    assert min(r["coverage"]) == 1.0


def test_front_ratio_band_widens_with_unpaired_noise(rng):
    """Independent noise per gain (not paired) gives a non-degenerate 95 % band that contains the true 0.5."""
    settle, effort, lqr = _families(rng)
    settle = settle * rng.uniform(0.7, 1.3, settle.shape)
    r = G.front_ratio(settle, effort, lqr, np.random.default_rng(2), n_boot=300)
    lo, hi = np.array(r["ratio"]["low"]), np.array(r["ratio"]["high"])
    assert np.all(hi - lo > 0.01)
    assert np.mean((lo <= 0.5) & (0.5 <= hi)) >= 0.75


def test_front_ratio_without_overlap_says_so():
    settle = np.array([[1.0, 1.0], [0.5, 0.5]])
    effort = np.array([[0.01, 0.01], [10.0, 10.0]])  # single-point fronts at different efforts
    r = G.front_ratio(settle, effort, np.array([False, True]), np.random.default_rng(0), n_boot=10)
    assert r["effort"] == [] and "share no effort range" in G.ratio_verdict({"complete": {"ratio": r}})


def _mnv(P, K, k=0):
    return ControllerSpec(f"mnv_k{k}_P{P:g}_K{K:g}", "x", "mnv", kappa=k, P=P, K_p=K)


def test_turn_check_and_extension():
    """issue #12 §2: a sweep turns when its fastest gain is not on a grid edge.  Grid P in {1, 2, 4} x K in
    {0.5, 1, 2}: fastest at (2, 1) -> turns; fastest at (4, 0.5) -> edges 'P max' and 'K_p min', and the
    extension adds P = 8 (x2) for every K plus K = 0.25 (/2) for every P (3 + 3 + 1 corner = 7 gains)."""
    grid = [_mnv(P, K) for P in (1.0, 2.0, 4.0) for K in (0.5, 1.0, 2.0)]
    med = {s.key: 5.0 for s in grid}
    med["mnv_k0_P2_K1"] = 1.0
    t = G.turn_check(grid, med)["mnv_k0"]
    assert t == {"fastest": "mnv_k0_P2_K1", "settle": 1.0, "edges": [], "turns": True}
    assert G.extend_grid(grid, {"mnv_k0": t}) == []
    med["mnv_k0_P4_K0.5"] = 0.5
    t = G.turn_check(grid, med)["mnv_k0"]
    assert t["fastest"] == "mnv_k0_P4_K0.5" and sorted(t["edges"]) == ["K_p min", "P max"] and not t["turns"]
    new = {(s.P, s.K_p) for s in G.extend_grid(grid, {"mnv_k0": t})}
    assert new == {(8.0, 0.25), (8.0, 0.5), (8.0, 1.0), (8.0, 2.0), (1.0, 0.25), (2.0, 0.25), (4.0, 0.25)}


def test_attitude_lqr_grid_is_one_dimensional_in_the_weight_ratio():
    """The attitude-only LQR's only weights are Q_phi_theta and R, so its gain depends on their ratio: the grid
    keeps the distinct ratios (rp in {1, 10}, R in {0.1, 1} -> ratios 1, 10, 100), the turn check has no
    R edge for it and an edge ratio extends x10."""
    size = {"gain_kappa": [0], "gain_P": [1.0], "gain_K": [1.0], "gain_rp": [1.0, 10.0], "gain_R": [0.1, 1.0]}
    att = [s for s in G.gain_specs(size) if s.family == "lqr_att"]
    assert sorted(s.roll_pitch / s.input_weight for s in att) == [1.0, 10.0, 100.0]
    med = {s.key: 1.0 / (s.roll_pitch / s.input_weight) for s in att}  # fastest at the largest ratio
    t = G.turn_check(att, med)["lqr_att"]
    assert t["edges"] == ["Q/R max"]
    (new,) = G.extend_grid(att, {"lqr_att": t})
    assert new.roll_pitch / new.input_weight == pytest.approx(1000.0)


def test_ratio_verdict_is_computed_from_the_ratio_bands():
    """The verdict sentence counts the levels whose 95 % band lies below 1 (LQR faster), above 1 (MNV faster)
    or contains 1, and gives the ratio range and the effort span (issue #12 §2)."""
    e = [0.01, 0.1, 1.0]
    r = {"effort": e, "ratio": {"value": [0.7, 0.95, 1.2], "low": [0.6, 0.85, 1.1], "high": [0.8, 1.05, 1.3]},
         "coverage": [1.0] * 3}
    s = G.ratio_verdict({"complete": {"ratio": r}})
    assert "the LQR/MNV settling-time ratio is 0.70–1.20 on the complete plant over 0.01–1 N² s" in s
    assert "at 95 % the LQR is faster at 1 of 3 levels (0.01 N² s)" in s
    assert "at 95 % the MNV is faster at 1 of 3 levels (1 N² s)" in s
    assert "the fronts cannot be told apart at 1 of 3 levels (0.1 N² s)" in s
    assert s.count(".") >= 1 and s.endswith(").")
