"""Shape metrics of a Fig. 7 map (spinlin.studies.fig7_shape), on hand-made maps.

Zhang2019 Sec. 5.2.3: "a good, relatively flat region [...] which have a similar small number of
failure cases"; the chosen design lies in it, and Figs. 6 and 7 agree.
"""

import math

import numpy as np
import pytest

from spinlin.errors import InputError
from spinlin.studies.fig7_shape import good_region, reproduces_shape, shape_metrics

NAN = math.nan


def test_good_region_uses_the_wilson_upper_bound_of_the_best_cell():
    # Wilson 95 % upper bound of 0/20: z^2 / (n + z^2) = 3.8415 / 23.8415 = 0.16113 -> 3.22 of 20 -> 3
    f = np.array([[0, 3, 4], [NAN, 20, 1]])
    mask, thr = good_region(f, 20)
    assert thr == 3.0
    assert mask.tolist() == [[True, True, False], [False, False, True]]
    # best cell 10/20: Wilson upper (p=0.5, n=20) = 0.7196 -> 14
    mask, thr = good_region(np.array([10.0, 14.0, 15.0]), 20)
    assert thr == 14.0 and mask.tolist() == [True, True, False]


def test_good_region_rejects_impossible_counts():
    with pytest.raises(InputError, match="failures"):
        good_region([1, 21], 20)
    with pytest.raises(InputError, match="failures"):
        good_region([1.5], 20)
    with pytest.raises(InputError, match="n_vehicles"):
        good_region([0], 0)


def _map():
    xs = np.array([-0.4, -0.3, -0.2, -0.1])
    ys = np.array([-0.1, 0.0, 0.1])
    lp = np.array([[-20, -18, -16, -14], [-19, -17, -15, -13], [-12, -10, -8, NAN]], dtype=float)
    f = np.array([[0, 1, 2, 9], [1, 3, 8, 12], [14, 18, 20, NAN]], dtype=float)  # rises with lp
    return xs, ys, lp, f


def test_shape_metrics_of_a_map_ranked_like_fig6():
    xs, ys, lp, f = _map()
    m = shape_metrics(f, lp, 20, xs, ys, chosen_failures=2)
    assert m["n_simulated"] == 11 and m["n_good"] == 5 and m["good_threshold"] == 3.0
    assert m["good_x"] == [-0.4, -0.2] and m["good_y"] == [-0.1, 0.0]
    assert m["good_centroid"] == pytest.approx([(-0.4 - 0.3 - 0.2 - 0.4 - 0.3) / 5, (-0.1 * 3 + 0) / 5])
    assert m["flat"] is True and m["small"] is True  # threshold 3 <= 0.25 * 20
    assert m["spearman_rho"] > 0.95 and m["spearman_p"] < 1e-4  # same ranking up to two ties
    assert m["fig6_overlap"] == 1.0  # the 5 lowest log10 P (-20 ... -16) are the 5 good cells
    assert m["chosen_in_good"] is True and m["chosen_percentile"] == pytest.approx(3 / 11)
    assert reproduces_shape(m)
    lp2 = lp.copy()
    lp2[1, 1], lp2[1, 3] = lp[1, 3], lp[1, 1]  # good cell (f = 3) now at -13: 4 of the 5 lowest are good
    assert shape_metrics(f, lp2, 20, xs, ys)["fig6_overlap"] == pytest.approx(4 / 5)


def test_shape_fails_when_the_chosen_design_is_outside_or_the_ranking_reversed():
    xs, ys, lp, f = _map()
    assert shape_metrics(f, lp, 20, xs, ys, chosen_failures=3)["chosen_in_good"] is True  # at the threshold
    m = shape_metrics(f, lp, 20, xs, ys, chosen_failures=4)
    assert m["chosen_in_good"] is False and not reproduces_shape(m)
    m = shape_metrics(f, -lp, 20, xs, ys, chosen_failures=0)
    assert m["spearman_rho"] < -0.95 and not reproduces_shape(m)


def test_a_map_where_all_fail_or_none_fails_has_no_flat_region():
    xs, ys, lp, _ = _map()
    for v in (20.0, 0.0):
        f = np.where(np.isnan(lp), NAN, v)
        m = shape_metrics(f, lp, 20, xs, ys, chosen_failures=v)
        assert m["flat"] is False and m["spearman_rho"] is None and not reproduces_shape(m)


def test_shape_metrics_checks_shapes():
    xs, ys, lp, f = _map()
    with pytest.raises(InputError, match="log10_p"):
        shape_metrics(f, lp[:, :3], 20, xs, ys)
    with pytest.raises(InputError, match="xs, ys"):
        shape_metrics(f, lp, 20, xs[:3], ys)
    m = shape_metrics(f, lp, 20, xs, ys)
    assert m["chosen_in_good"] is None and m["chosen_failures"] is None


def test_a_flat_region_of_half_failing_cells_is_not_small():
    """Best cell 10/20 -> threshold 14 > 0.25 * 20: flat, but not the paper's "small number of failure cases"."""
    xs, ys, lp, f = _map()
    m = shape_metrics(f + 10 * (f < 10), lp, 20, xs, ys, chosen_failures=10)
    assert m["good_threshold"] == 14.0 and m["flat"] and m["small"] is False and m["chosen_in_good"]
    assert not reproduces_shape(m)
    # best 1/20 -> Wilson upper 0.236 -> threshold 4: small at 25 % (5) and, at the boundary, at 20 % (4)
    f1 = np.where(np.isnan(f), np.nan, np.maximum(f, 1))
    m = shape_metrics(f1, lp, 20, xs, ys, chosen_failures=1)
    assert m["good_threshold"] == 4.0 and m["small"] is True
    assert shape_metrics(f1, lp, 20, xs, ys, small_fraction=0.2)["small"] is True
    assert shape_metrics(f1, lp, 20, xs, ys, small_fraction=0.19)["small"] is False


def test_correlation_over_the_feasible_cells_only():
    """Cells with f_bar > f_max fail everywhere: leaving them out may change the rank correlation."""
    xs, ys, lp, f = _map()
    feas = np.ones(f.shape, dtype=bool)
    feas[2, :] = False  # the high-log10 P row: the rest is still ranked like Fig. 6
    m = shape_metrics(f, lp, 20, xs, ys, feasible=feas)
    assert m["n_compared_feasible"] == 8 and m["spearman_rho_feasible"] > 0.9
    m2 = shape_metrics(f, np.where(feas, -lp, lp), 20, xs, ys, feasible=feas)
    assert m2["spearman_rho_feasible"] < -0.9 and m2["spearman_rho"] == m2["spearman_rho"]
    with pytest.raises(InputError, match="feasible"):
        shape_metrics(f, lp, 20, xs, ys, feasible=feas[:2])
    assert shape_metrics(f, lp, 20, xs, ys)["spearman_rho_feasible"] is None
