"""spinlin.studies.design_margins: loop margins over the design grid of Zhang2019 Sec. 5.2 (issue #11 §3).

Checked: the grid equals :func:`spinlin.analysis.margins.loop_margins` point by point (the grid's
hover branch), NaN / None where there is no hover, the JSON round trip, the statuses, the Spearman
rank correlation against its closed form, the anchored grid axes against hand-written values, and
the figures.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types

import numpy as np
import pytest

from spinlin.analysis.hover import solve_hover
from spinlin.analysis.margins import LOOPS, loop_margins
from spinlin.errors import InputError, NotStabilizableError
from spinlin.model.design import design_vehicle
from spinlin.studies import design_maps as dm
from spinlin.studies.design_hover import grid_axes
from spinlin.studies.design_margins import (MARGIN_FIELDS, MarginsGrid, failure_correlation, failures_vs_margins,
                                            margins_chunk, margins_grid)

N_FREQ = 200
# 2 x 2 grid at the edge of the no-hover band of the upper half: (-0.27, 0.20) has no hover, the others have
XS, YS = (-0.27, -0.26), (0.20, 0.21)
NO_HOVER = (-0.27, 0.20)


@pytest.fixture(scope="module")
def hgrid():
    return dm.hover_grid(np.array(XS), np.array(YS))


@pytest.fixture(scope="module")
def mgrid(hgrid, tmp_path_factory):
    return margins_grid(hgrid, n_freq=N_FREQ, quiet=True, out_dir=tmp_path_factory.mktemp("margins") / "sweep")


# ----------------------------------------------------------------------------- anchored axes
def test_grid_axes_anchored_on_the_chosen_design():
    xs, ys = grid_axes(0.1, (-0.40, 0.10), (-0.30, 0.30), anchor=(-0.32, -0.03))  # Zhang2019 Sec. 5.2.3
    np.testing.assert_array_equal(xs, [-0.32, -0.22, -0.12, -0.02, 0.08])
    np.testing.assert_array_equal(ys, [-0.23, -0.13, -0.03, 0.07, 0.17, 0.27])
    # an end point reached up to rounding is kept (-0.32 - 2 * 0.04 = -0.4000000000000001)
    xs, _ = grid_axes(0.04, (-0.40, -0.30), (-0.30, 0.30), anchor=(-0.32, -0.03))
    np.testing.assert_array_equal(xs, [-0.40, -0.36, -0.32])
    xs, ys = grid_axes(0.01, (-0.30, -0.28), (-0.05, -0.03), anchor=(-0.32, -0.03))  # (lo - x) / step = 2 + 2e-15
    np.testing.assert_array_equal(xs, [-0.30, -0.29, -0.28])
    np.testing.assert_array_equal(ys, [-0.05, -0.04, -0.03])
    # anchored at the lower ends: the unanchored grid; an anchor outside the range shifts the same way
    for anchor in ((-0.40, -0.30), (-0.90, 0.70)):
        for a, b in zip(grid_axes(0.1, anchor=anchor), grid_axes(0.1)):
            np.testing.assert_array_equal(a, b)


def test_grid_axes_anchor_refused():
    for kw in ({"anchor": (0.0,)}, {"anchor": (0.0, math.nan)}, {"anchor": "ab"}, {"anchor": (0.0, 0.0), "n": 3},
               {"anchor": (0.095, 0.0)}):  # 0.095 + 0.1 k misses [0, 0.09]
        with pytest.raises(InputError, match="field 'anchor' "):
            grid_axes(0.1, (0.0, 0.09), (0.0, 0.3), **kw)


# ----------------------------------------------------------------------------- the grid
def test_grid_equals_loop_margins_point_by_point(hgrid, mgrid):
    assert mgrid.loops == LOOPS and mgrid.shape == (2, 2)
    assert hgrid.exists.sum() == 3, "the window must hold three hovers and one point without"
    np.testing.assert_array_equal(mgrid.thrust_fraction, hgrid.thrust_fraction)  # NaN where no hover
    assert np.array_equal(mgrid.feasible, hgrid.feasible & mgrid.ok)
    frac = mgrid.thrust_fraction.copy()
    frac[1, 1] = 1.2  # f_bar > f_max: margins computed, not feasible
    assert np.array_equal(dataclasses.replace(mgrid, thrust_fraction=frac).feasible, mgrid.ok & (np.arange(4) != 3).reshape(2, 2))
    for i, y in enumerate(YS):
        for j, x in enumerate(XS):
            if (x, y) == NO_HOVER:
                continue
            v = design_vehicle(x, y)
            h = solve_hover(v, guess=hgrid.omega_B[i, j], check_limits=False)
            r = loop_margins(v, h, 1e-3, process_noise=1e-3, n_freq=N_FREQ)
            assert mgrid.status[i, j] == "ok" and mgrid.error[i, j] is None
            for li, name in enumerate(LOOPS):
                m = r[name][0]
                want = {"alpha": m.alpha, "gain_min": m.gain_margin[0], "gain_max": m.gain_margin[1],
                        "phase_margin_deg": m.phase_margin_deg, "peak_sensitivity": m.peak_sensitivity,
                        "omega": m.omega}
                for f, val in want.items():
                    assert getattr(mgrid, f)[li, i, j] == pytest.approx(val, rel=1e-12, abs=0), (x, y, name, f)
                assert mgrid.stable[li, i, j] and mgrid.at(x, y)["loops"][name]["alpha"] == m.alpha


def test_no_hover_point_is_nan_and_none(hgrid, mgrid):
    i, j = hgrid.index_of(*NO_HOVER)
    assert not hgrid.exists[i, j] and mgrid.status[i, j] == "no_hover"
    for f in MARGIN_FIELDS:
        assert np.all(np.isnan(getattr(mgrid, f)[:, i, j])), f
    assert not mgrid.stable[:, i, j].any()
    d = mgrid.as_dict()
    for name in LOOPS:
        assert all(d["margins"][name][f][i][j] is None for f in MARGIN_FIELDS + ("stable",))
    ok = mgrid.ok
    assert ok.sum() == 3 and all(np.all(np.isfinite(getattr(mgrid, f)[:, ok])) for f in MARGIN_FIELDS)


def _assert_same(a: MarginsGrid, b: MarginsGrid):
    for f in ("xs", "ys", "stable", "thrust_fraction") + MARGIN_FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert np.array_equal(a.status, b.status) and np.array_equal(a.error, b.error)
    assert (a.loops, a.dt, a.noise, a.process_noise, a.skew, a.n_freq) == (b.loops, b.dt, b.noise, b.process_noise,
                                                                           b.skew, b.n_freq)


def test_as_dict_round_trip(mgrid):
    text = json.dumps(mgrid.as_dict(), allow_nan=False)  # strict JSON
    back = MarginsGrid.from_dict(json.loads(text))
    _assert_same(back, mgrid)
    # an infinite upper gain margin (alpha >= 2) survives as None -> inf; NaN stays NaN
    g = mgrid.gain_max.copy()
    g[0, 1, 1] = np.inf
    inf_grid = dataclasses.replace(mgrid, gain_max=g)
    d = json.loads(json.dumps(inf_grid.as_dict(), allow_nan=False))
    assert d["margins"]["state_feedback"]["gain_max"][1][1] is None
    _assert_same(MarginsGrid.from_dict(d), inf_grid)


def test_resume_reuses_the_records(hgrid, mgrid, tmp_path):
    out = tmp_path / "sweep"
    a = margins_grid(hgrid, n_freq=N_FREQ, quiet=True, out_dir=out)
    assert len(list((out / "points").glob("*.json"))) == 2  # one sweep point per grid row with a hover
    b = margins_grid(hgrid, n_freq=N_FREQ, quiet=True, out_dir=out, resume=True)
    _assert_same(a, b)
    _assert_same(a, mgrid)


def test_statuses_of_a_chunk(hgrid, monkeypatch):
    import spinlin.analysis.margins as margins

    i, j = hgrid.index_of(-0.26, 0.21)
    om = hgrid.guess(i, j)
    r = margins_chunk([-0.27, -0.26], [0.20, 0.21], [None, om], process_noise=None, n_freq=N_FREQ)
    assert r["status"] == ["no_hover", "ok"] and set(r["margins"]) == set(LOOPS[:2])
    assert math.isnan(r["margins"]["lqg"]["alpha"][0]) and r["margins"]["lqg"]["alpha"][1] > 0

    def raiser(exc):
        def f(*a, **k):
            raise exc
        return f

    for exc, status in ((NotStabilizableError([0.1 + 0j]), "not_stabilizable"),
                        (np.linalg.LinAlgError("DARE"), "failed")):
        monkeypatch.setattr(margins, "loop_margins", raiser(exc))
        r = margins_chunk([-0.26], [0.21], [om], n_freq=N_FREQ)
        assert r["status"] == [status] and r["error"][0].startswith(type(exc).__name__)
        assert math.isnan(r["margins"]["state_feedback"]["alpha"][0])


def test_arguments_refused_before_the_sweep(hgrid):
    for kw, name in (({"process_noise": -1.0}, "process_noise"), ({"process_noise": np.ones(2)}, "process_noise"),
                     ({"skew": 2.0}, "skew"), ({"n_freq": 5}, "n_freq"), ({"dt": 0.0}, "dt"), ({"noise": 1}, "noise")):
        with pytest.raises(InputError, match=f"field '{name}' "):
            margins_grid(hgrid, quiet=True, **kw)
    with pytest.raises(InputError, match="field 'hgrid' "):
        margins_grid("grid")


# ----------------------------------------------------------------------------- failures against margins
def test_spearman_closed_form():
    # rho = 1 - 6 sum d^2 / (n (n^2 - 1)); ranks of f: 2 1 4 3 5, d = (-1, 1, -1, 1, 0): 1 - 24 / 120 = 0.8
    # (values not linear in their ranks: Pearson's r differs, 0.65)
    r = failure_correlation([0.1, 0.2, 0.3, 0.4, 0.5], [2.0, 1.0, 40.0, 3.0, 50.0])
    assert r.rho == pytest.approx(0.8, abs=1e-14) and r.n == 5 and 0 < r.pvalue < 1
    r = failure_correlation([[0.1, np.nan], [0.3, 0.5]], [[9.0, 0.0], [5.0, np.nan]])
    assert r.n == 2 and math.isnan(r.rho) and r.as_dict() == {"rho": None, "pvalue": None, "n": 2}
    assert failure_correlation([1.0, 2.0, 3.0], [4.0, 4.0, 4.0]).n == 3  # constant: undefined, no warning
    assert math.isnan(failure_correlation([1.0, 2.0, 3.0], [4.0, 4.0, 4.0]).rho)
    with pytest.raises(InputError, match="field 'failures' "):
        failure_correlation([1.0, 2.0], [1.0])


def test_failures_vs_margins_per_loop(mgrid):
    fails = np.array([[np.nan, 1.0], [3.0, 2.0]])  # ranks against alpha of each loop
    c = failures_vs_margins(mgrid, fails)
    assert set(c) == set(LOOPS)
    for name in LOOPS:
        a = mgrid.loop(name)
        assert c[name] == failure_correlation(a, fails)
    one = failures_vs_margins(mgrid, {"lqg": -fails})
    assert set(one) == {"lqg"} and one["lqg"].rho == pytest.approx(-c["lqg"].rho, abs=1e-15)
    with pytest.raises(InputError, match="field 'failures' "):
        failures_vs_margins(mgrid, {"lqr": fails})


# ----------------------------------------------------------------------------- figures
def test_plots(tmp_path, mgrid):
    from spinlin.report.plotting_margins import plot_failures_vs_margin, plot_margin_maps

    out = plot_margin_maps(mgrid, tmp_path / "maps.png", chosen=(-0.265, 0.205), labels={"lqg": "LQR + Kalman"})
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 3000
    above = dataclasses.replace(mgrid, thrust_fraction=np.where(mgrid.ok, 1.5, np.nan))  # outlined cells
    out = plot_margin_maps(above, tmp_path / "above.png", markers={"battery": (-0.265, 0.2)})
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 3000
    fails = {n: np.array([[np.nan, 1.0], [3.0, 2.0]]) for n in mgrid.loops}
    corr = failures_vs_margins(mgrid, fails)
    out = plot_failures_vs_margin({n: mgrid.loop(n) for n in mgrid.loops}, fails, corr, tmp_path / "sc.png",
                                  n_vehicles=50)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 3000
    with pytest.raises(InputError, match="field 'grid' "):
        plot_margin_maps(object(), tmp_path / "bad.png")
    bad = types.SimpleNamespace(xs=mgrid.xs, ys=mgrid.ys, loops=mgrid.loops, status=mgrid.status,
                                alpha=mgrid.alpha[:, :1])
    with pytest.raises(InputError, match="field 'grid' "):
        plot_margin_maps(bad, tmp_path / "bad.png")
    with pytest.raises(InputError, match="field 'field' "):
        plot_margin_maps(mgrid, tmp_path / "bad.png", field="nope")
    with pytest.raises(InputError, match="field 'correlations' "):
        plot_failures_vs_margin({"a": [1.0]}, {"a": [1.0]}, {"b": corr["lqg"]}, tmp_path / "bad.png")
    with pytest.raises(InputError, match="field 'failures' "):
        plot_failures_vs_margin({"a": [1.0]}, {"a": [1.0, 2.0]}, {"a": corr["lqg"]}, tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()
