"""Design maps of Zhang2019 Sec. 5.2 (Figs. 6-7): geometry, hover continuation, saturation, Monte Carlo seeding.

Small grids and short simulations only; the full maps are produced by
``analyses/zhang2019_design_maps.py`` (``make report`` / ``make report-full``).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from analysis_helpers import load_analysis
from spinlin.studies import design_maps as dm
from spinlin.model.design import DesignPoint, design_mass_properties, design_vehicle, load_design_geometry
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.saturation import NoiseModel, saturation_analysis
from spinlin.studies.sweep_executors import ProcessExecutor, SerialExecutor

CHOSEN = (-0.32, -0.03)  # Zhang2019 Sec. 5.2.3


# ---- geometry ---------------------------------------------------------------------------------
def test_geometry_file_values():
    g = load_design_geometry()
    assert (g.m_motor, g.m_battery, g.m_electronics, g.rod_density) == (0.04, 0.06, 0.045, 0.06)  # Sec. 5.1
    assert g.default_electronics == CHOSEN
    assert np.allclose(g.p_motor, (0.15, 0.0))
    assert np.allclose(g.p_battery, (0.15 * np.cos(np.radians(120)), 0.15 * np.sin(np.radians(120))))
    # battery and motor: two vertices of an equilateral triangle of circumradius 0.15 m (side 0.15 sqrt(3))
    assert np.hypot(g.p_motor[0] - g.p_battery[0], g.p_motor[1] - g.p_battery[1]) == pytest.approx(0.15 * np.sqrt(3))


def test_mass_com_inertia_by_hand():
    """Electronics at the chosen position: point masses + thin rods from the frame centre, integrated
    numerically (midpoint rule along each rod) instead of the library's closed forms."""
    x, y = CHOSEN
    lam = 0.06
    pts = [(0.04, np.array([0.15, 0.0])), (0.06, 0.15 * np.array([-0.5, np.sqrt(3) / 2])),
           (0.045, np.array([x, y]))]
    # by hand: total mass = 0.145 kg + 0.06 kg/m * (0.15 + 0.15 + sqrt(0.32^2 + 0.03^2)) m
    m_hand = 0.145 + 0.06 * (0.3 + np.hypot(0.32, 0.03))
    assert m_hand == pytest.approx(0.1822842, abs=1e-7)
    elems = []  # (mass, position) of point masses and rod slices
    K = 4000
    for m, P in pts:
        elems.append((m, P))
        L = np.linalg.norm(P)
        s = (np.arange(K) + 0.5) / K
        elems.extend((lam * L / K, si * P) for si in s)
    M = sum(m for m, _ in elems)
    c = sum(m * P for m, P in elems) / M
    I = np.zeros((3, 3))
    for m, P in elems:
        r = np.array([P[0] - c[0], P[1] - c[1], 0.0])
        I += m * (r @ r * np.eye(3) - np.outer(r, r))
    mass, com, inertia = design_mass_properties(x, y)
    assert mass == pytest.approx(m_hand, rel=1e-12)
    assert M == pytest.approx(m_hand, rel=1e-12)
    np.testing.assert_allclose(com[:2], c, rtol=0, atol=1e-12)
    assert com[2] == 0.0
    np.testing.assert_allclose(inertia, I, rtol=0, atol=1e-8 * np.abs(I).max())  # midpoint rule: 1/(12 K^2)
    v = design_vehicle(x, y)
    np.testing.assert_allclose(v.r_P, [0.15 - c[0], -c[1], 0.0], atol=1e-12)
    assert v.mass == mass


def test_perpendicular_axis_theorem(rng):
    """Planar body: I_zz = I_xx + I_yy and no xz / yz products, at any electronics position."""
    xy = rng.uniform([-0.4, -0.3], [0.1, 0.3], size=(50, 2))
    _, com, I = design_mass_properties(xy[:, 0], xy[:, 1])
    np.testing.assert_allclose(I[:, 2, 2], I[:, 0, 0] + I[:, 1, 1], rtol=1e-13)
    assert np.all(I[:, 0, 2] == 0) and np.all(I[:, 1, 2] == 0) and np.all(com[:, 2] == 0)


# ---- hover existence with continuation --------------------------------------------------------
@pytest.fixture(scope="module")
def band_grid():
    """1 cm grid across the no-hover band of the upper half (and the points where the independent
    multi-start lands on a high-thrust branch, e.g. (-0.28, 0.15), (-0.30, 0.16))."""
    xs, ys = dm.grid_axes(0.01, (-0.32, -0.26), (0.12, 0.20))
    return dm.hover_grid(xs, ys)


def test_continuation_grid_no_isolated_failures_and_no_zeros(band_grid):
    hg = band_grid
    ex = hg.exists
    assert ex.any() and (~ex).any(), "the window must contain both regions"
    assert not hg.isolated_failures().any()
    # every failure that has a solved 8-neighbour was retried from it: no failure is surrounded
    ny, nx = hg.shape
    for i, j in np.argwhere(~ex):
        nb = [ex[a, b] for a in range(max(0, i - 1), min(ny, i + 2)) for b in range(max(0, j - 1), min(nx, j + 2))
              if (a, b) != (i, j)]
        assert not all(nb), (hg.xs[j], hg.ys[i])
    # missing points are NaN, never zeros; present points are physical
    assert np.all(np.isnan(hg.thrust[~ex])) and np.all(np.isnan(hg.omega_B[~ex]))
    assert np.all(hg.thrust[ex] > 0) and np.all(np.isfinite(hg.omega_B[ex]))
    assert np.all(hg.source[~ex] == dm.SOURCE_NONE)
    # every stored solution satisfies the hover equations (solve_hover from it returns it)
    for i, j in np.argwhere(ex)[::7]:
        h = solve_hover(design_vehicle(hg.xs[j], hg.ys[i]), guess=hg.omega_B[i, j])
        np.testing.assert_allclose(h.omega_B, hg.omega_B[i, j], rtol=1e-8)


def test_continuation_repairs_branch_jumps(band_grid):
    """Without continuation the independent solves leave a line of high-thrust (f > f_max) points inside
    the region of the low-thrust branch; continuation brings them back (smooth thrust map)."""
    from spinlin.analysis.batch.hover import solve_hover_batch

    hg = band_grid
    pts = [(-0.28, 0.15), (-0.30, 0.16)]
    direct = solve_hover_batch([design_vehicle(x, y) for x, y in pts])
    assert np.all(direct.thrust_fraction > 1.05)  # the independent multi-start lands on the other branch
    for x, y in pts:
        ij = hg.index_of(x, y)
        assert hg.source[ij] == dm.SOURCE_CONTINUATION and hg.thrust_fraction[ij] < 0.8
    # no point has a thrust more than 30 % above all of its solved 4-neighbours
    f = np.where(hg.exists, hg.thrust, np.nan)
    ny, nx = f.shape
    for i, j in np.argwhere(hg.exists):
        nb = [f[a, b] for a, b in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1))
              if 0 <= a < ny and 0 <= b < nx and np.isfinite(f[a, b])]
        if nb:
            assert f[i, j] <= 1.3 * min(nb), (hg.xs[j], hg.ys[i])


def test_continuation_fills_scattered_failure():
    """(-0.08, -0.10): the independent solve fails; continuation from the neighbours solves it."""
    xs, ys = dm.grid_axes(0.01, (-0.10, -0.06), (-0.12, -0.08))
    hg = dm.hover_grid(xs, ys)
    ij = hg.index_of(-0.08, -0.10)
    assert hg.n_direct_failures >= 1
    assert hg.exists.all() and hg.source[ij] == dm.SOURCE_CONTINUATION


def test_continue_hover_restores_knocked_out_point():
    xs, ys = dm.grid_axes(0.01, (-0.34, -0.30), (-0.05, -0.01))
    w = np.array([[solve_hover(design_vehicle(x, y)).omega_B for x in xs] for y in ys])
    w2 = w.copy()
    w2[2, 2] = np.nan
    w2[0, 4] = np.nan
    out, cont, passes = dm.continue_hover(xs, ys, w2)
    np.testing.assert_allclose(out, w, rtol=1e-9)
    assert cont[2, 2] and cont[0, 4] and cont.sum() == 2 and passes >= 1


# ---- Fig. 6 -----------------------------------------------------------------------------------
def test_fig6_value_at_chosen_design_equals_saturation_analysis():
    x, y = CHOSEN
    v = design_vehicle(x, y)
    h = solve_hover(v)
    direct = saturation_analysis(v, NoiseModel(), 1e-3, hover=h)
    at = dm.saturation_at(x, y, h.omega_B)
    assert at["ok"] and at["method"] == "batch"
    assert at["log10_p"] == pytest.approx(direct.log10_p, rel=1e-9)
    assert at["sigma_u"] == pytest.approx(float(direct.sigma_u[0]), rel=1e-9)
    # and on a grid containing it (same hover branch from the continuation grid)
    xs, ys = dm.grid_axes(0.01, (-0.33, -0.31), (-0.04, -0.02))
    hg = dm.hover_grid(xs, ys)
    sg = dm.saturation_grid(hg)
    ij = hg.index_of(x, y)
    assert sg.log10_p[ij] == pytest.approx(direct.log10_p, rel=1e-9)
    assert -30 < direct.log10_p < -15  # tiny with the SPEC §5 noise (hover at 64 % of f_max)


def test_fig6_missing_points_are_nan_and_batch_failures_recomputed():
    """A point without hover is NaN (not 0); a batch failure at an extreme hover (f_bar ~ 136 N, the
    batch dual DARE does not converge) is recomputed per point: log10 P = 0 (certain saturation)."""
    om = solve_hover(design_vehicle(0.02, -0.30), check_limits=False).omega_B.tolist()  # f_bar >> f_max
    r = dm.saturation_chunk_point({"x": [0.02], "y": [-0.30], "omega": [om]})
    assert r["ok"] == [True] and r["method"] == ["direct"] and r["log10_p"][0] == pytest.approx(0.0, abs=1e-12)
    xs, ys = dm.grid_axes(0.01, (-0.30, -0.28), (0.19, 0.21))
    hg = dm.hover_grid(xs, ys)
    assert (~hg.exists).any()
    sg = dm.saturation_grid(hg)
    assert np.all(np.isnan(sg.log10_p[~hg.exists])) and np.all(np.isfinite(sg.log10_p[hg.exists]))


# ---- Fig. 7 Monte Carlo -----------------------------------------------------------------------
MC_KW = dict(n_vehicles=4, duration=1.0, perturbation=0.10)


def test_perturbation_bounds(rng):
    """Fig. 7 perturbations (issue #11, "components" rule): each vehicle rebuilt from perturbed components is a
    planar rigid body (I_zz = I_xx + I_yy to 1e-15 of the trace); K_d factors uniform on [0.9, 1.1]; the total
    mass within (1 -+ 0.1)^2 (rods: density x length) with a spread below a single factor's; the CoM moves, so
    r_P changes (the old per-entry rule kept it and broke the triangle inequality in half the draws)."""
    v = design_vehicle(*CHOSEN)
    ps = dm.perturb_vehicles(DesignPoint(*CHOSEN), 100, 0.1, rng)
    m = np.array([p.mass for p in ps]) / v.mass
    kd = np.array([p.K_d for p in ps]) / v.K_d
    assert kd.min() >= 0.9 and kd.max() <= 1.1 and kd.std() > 0.04  # uniform on [0.9, 1.1]: std 0.0577
    assert m.min() >= 0.9**2 and m.max() <= 1.1**2 and 0.01 < m.std() < 0.05
    for p in ps:
        I = p.inertia
        assert abs(I[2, 2] - I[0, 0] - I[1, 1]) <= 1e-15 * np.trace(I)  # still planar
        assert I[0, 2] == I[1, 2] == 0.0 and np.linalg.eigvalsh(I)[0] > 0
    assert all(not np.array_equal(p.r_P, v.r_P) for p in ps)  # the CoM moves with the components


def test_montecarlo_chunk_perturbs_components(monkeypatch):
    """montecarlo_chunk (Fig. 7) draws its vehicles by the component rule: it passes a DesignPoint (not the
    Vehicle, which would select the principal-moment rule) of its grid point to perturb_vehicles."""
    seen = []
    real = dm.perturb_vehicles

    def spy(target, *a, **kw):
        seen.append(target)
        return real(target, *a, **kw)

    monkeypatch.setattr(dm, "perturb_vehicles", spy)
    x, y = CHOSEN
    om = solve_hover(design_vehicle(x, y)).omega_B.tolist()
    dm.montecarlo_chunk([x], [y], [0], [om], 3, n_vehicles=2, duration=0.01, perturbation=0.1)
    assert seen == [DesignPoint(x, y)]


@pytest.fixture(scope="module")
def mc_points():
    pts = [(-0.32, -0.03), (-0.20, -0.20), (-0.40, 0.10)]
    om = [solve_hover(design_vehicle(x, y)).omega_B.tolist() for x, y in pts]
    return pts, om


def test_montecarlo_chunk_equals_single_points(mc_points):
    pts, om = mc_points
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    idx = [5, 17, 3]
    chunk = dm.montecarlo_chunk(xs, ys, idx, om, 11, **MC_KW)
    for k in range(3):
        one = dm.montecarlo_chunk([xs[k]], [ys[k]], [idx[k]], [om[k]], 11, **MC_KW)
        for key in ("status", "failures", "n_diverged", "n_left", "n_far", "median_final_distance"):
            assert one[key][0] == chunk[key][k], (k, key)
    assert chunk["status"] == ["ok"] * 3
    # the seed matters, the index matters
    other = dm.montecarlo_chunk(xs[:1], ys[:1], [6], om[:1], 11, **MC_KW)
    assert other["median_final_distance"][0] != chunk["median_final_distance"][0]
    nohover = dm.montecarlo_chunk([-0.30], [0.20], [0], [None], 11, **MC_KW)
    assert nohover["status"] == ["no_hover"] and nohover["failures"] == [None]


def test_montecarlo_failure_rule():
    """Without perturbation the nominal loop holds hover (no failures, mm-level error); with a large
    perturbation vehicles fail (farther than 5 m at the end, or beyond the 50 m exit radius)."""
    x, y = CHOSEN
    om = solve_hover(design_vehicle(x, y)).omega_B.tolist()
    r0 = dm.montecarlo_chunk([x], [y], [0], [om], 3, n_vehicles=8, duration=2.0, perturbation=0.0)
    assert r0["failures"] == [0] and r0["median_final_distance"][0] < 0.02
    r1 = dm.montecarlo_chunk([x], [y], [0], [om], 3, n_vehicles=8, duration=2.0, perturbation=0.0,
                             fail_radius=0.001)
    assert r1["failures"][0] == r1["n_far"][0] and r1["failures"][0] > 0  # the end-distance rule counts


@pytest.fixture(scope="module")
def tiny_hover_grid():
    xs, ys = dm.grid_axes(0.1, (-0.40, -0.30), (-0.10, 0.10))
    return dm.hover_grid(xs, ys)


def test_montecarlo_serial_equals_two_workers(tiny_hover_grid, tmp_path):
    hg = tiny_hover_grid
    extra = [(CHOSEN[0], CHOSEN[1], solve_hover(design_vehicle(*CHOSEN)).omega_B.tolist())]
    a, ea = dm.montecarlo_grid(hg, seed=7, executor=SerialExecutor(), extra_points=extra, **MC_KW)
    with ProcessExecutor(2) as ex:
        b, eb = dm.montecarlo_grid(hg, seed=7, executor=ex, out_dir=tmp_path / "mc", chunk=1, extra_points=extra,
                                   **MC_KW)
    for name in ("failures", "n_diverged", "n_left", "n_far", "median_final_distance"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert ea == eb
    assert np.array_equal(a.status, b.status) and (a.status == "ok").all()
    # the points of the sweep: records on disk, one per chunk (grid row, or point with chunk=1)
    assert len(list((tmp_path / "mc" / "points").glob("*.json"))) == hg.exists.sum() + 1


# ---- end to end -------------------------------------------------------------------------------
def _load_analysis():
    return load_analysis("zhang2019_design_maps")


def test_analysis_end_to_end_deterministic(tmp_path):
    mod = _load_analysis()
    argv = ["--fig6-step", "0.05", "--workers", "1", "--quiet", "--x-range", "-0.4", "-0.2", "--y-range", "-0.1", "0.2"]
    outs = [tmp_path / "a", tmp_path / "b"]
    for o in outs:
        assert mod.main(["--out", str(o)] + argv) == 0
    a, b = [(o / "data.json").read_bytes() for o in outs]
    assert a == b
    md = (outs[0] / "report.md").read_text(encoding="utf-8")
    figs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert len(figs) == 2
    for f in figs:
        assert (outs[0] / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    d = json.loads(a)
    assert d["chosen_design"]["position"] == list(CHOSEN)
    assert d["geometry"]["source"] == "spinlin/data/design_geometry.toml"
    thrust = np.array(d["hover"]["thrust"], dtype=float)  # None -> nan
    src = np.array(d["hover"]["source"])
    assert np.all(np.isnan(thrust[src == 0])) and np.all(thrust[src != 0] > 0)
    assert (src == 0).any()  # the window crosses the no-hover band
    # resume reuses every record
    assert mod.main(["--out", str(outs[0]), "--resume"] + argv) == 0
    assert (outs[0] / "data.json").read_bytes() == a


def test_montecarlo_rows_joined_into_one_simulation(tiny_hover_grid, tmp_path):
    """rows_per_chunk joins grid rows into one grouped simulation (fewer, larger batches); every point draws
    from its own stream, so the counts equal the row-by-row run; one sweep record for the joined rows."""
    hg = tiny_hover_grid
    a, _ = dm.montecarlo_grid(hg, seed=7, executor=SerialExecutor(), **MC_KW)
    b, _ = dm.montecarlo_grid(hg, seed=7, executor=SerialExecutor(), out_dir=tmp_path / "mc", rows_per_chunk=hg.ys.size,
                              **MC_KW)
    for name in ("failures", "n_left", "n_far", "median_final_distance"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert len(list((tmp_path / "mc" / "points").glob("*.json"))) == 1
