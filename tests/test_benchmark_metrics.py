"""Benchmark metrics on constructed signals whose answers are known by construction (issue #14).

Covers :func:`spinlin.studies.benchmark.settling_time`, :func:`~spinlin.studies.benchmark.attitude_error`,
:func:`~spinlin.studies.benchmark.completed` and, in :mod:`spinlin.studies.scenarios`,
:func:`recovery_metrics` (on a hand-built :class:`BatchRun`), :func:`rejection_time` (the 90 % rejection
time), :func:`pareto_front`, ``_nanmean`` and ``_summary``.  No simulation: every trajectory is written
down here, and every expected number follows from the construction (stated next to each assertion).
Quaternion helpers are written out in this file (Hamilton product, scalar first), not taken from
:mod:`spinlin.model.rotations`.
"""

from __future__ import annotations

import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from spinlin.sim.simulation import ExitStatus, SimResult
from spinlin.studies import benchmark as B
from spinlin.studies import scenarios as S

DT = 0.01
T = np.arange(1001) * DT  # 0 .. 10 s, exact multiples of 0.01 (k * 0.01 is the float nearest k/100)


# ----------------------------------------------------------------------------- quaternion helpers
def _qmul(p, q):
    """Hamilton product p (x) q, scalar first (written out here)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array([pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw])


def _qaxis(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.r_[math.cos(angle / 2), math.sin(angle / 2) * a]


def _rotmat(q):
    """R^EB of a unit quaternion q_B^E (standard formula)."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


# A C frame tilted away from B (rows = C axes in B, SPEC §1), not symmetric, so that R_CB and R_CB^T differ.
Q_CB = _qaxis([0.3, -0.8, 0.5], 0.7)
R_CB = _rotmat(Q_CB).T  # v_C = R_CB v_B  <=>  R_CB = (R^BC)^T with R^BC = rotmat(Q_CB)
HOVER = SimpleNamespace(R_CB=R_CB)  # attitude_error only reads hover.R_CB


def _states_with_tilt(tilt, azimuth):
    """(len(tilt), 14) states whose C-frame z axis is tilted by ``tilt`` [rad] from e_z^E towards ``azimuth``.

    R_EB = M R_CB with M the rotation by ``tilt`` about the horizontal axis (-sin a, cos a, 0): then
    R_EB z_C^B = M R_CB R_CB^T e_z = M e_z, at angle ``tilt`` from e_z.
    """
    tilt, azimuth = np.broadcast_arrays(np.atleast_1d(tilt), np.atleast_1d(azimuth))
    x = np.zeros(tilt.shape + (14,))
    q_BC_inv = np.r_[Q_CB[0], -Q_CB[1:]]  # quaternion of R_CB = rotmat(Q_CB)^T
    for i, (th, a) in enumerate(zip(tilt, azimuth)):
        x[i, 6:10] = _qmul(_qaxis([-math.sin(a), math.cos(a), 0.0], th), q_BC_inv)
    return x


# ----------------------------------------------------------------------------- attitude_error
def test_attitude_error_is_the_tilt_of_the_c_frame_axis():
    """attitude_error = angle(R_EB z_C^B, e_z^E) with z_C^B = R_CB^T e_z (SPEC §1; benchmark docstring):
    constructed attitudes with C-frame tilts 0..180 deg in several directions are returned to 1e-7 rad
    (arccos is ill-conditioned at 0 and 180 deg: 1e-16 round-off in cos -> ~1.5e-8 rad)."""
    rng = np.random.default_rng(14)
    tilt = np.r_[0.0, np.radians([1.0, 30.0, 89.0, 90.0, 120.0, 179.0]), math.pi, rng.uniform(0, math.pi, 8)]
    az = rng.uniform(-math.pi, math.pi, tilt.size)
    x = _states_with_tilt(tilt, az)
    np.testing.assert_allclose(B.attitude_error(HOVER, x), tilt, rtol=0, atol=1e-7)
    # batch shape (N, T, 14) -> (N, T)
    xx = np.stack([x, x[::-1]])
    np.testing.assert_allclose(B.attitude_error(HOVER, xx), np.stack([tilt, tilt[::-1]]), rtol=0, atol=1e-7)
    # the body z axis is *not* the measured axis: upright body (q = 1) has C tilted by angle(z_C^B, e_z)
    body_up = np.zeros((1, 14))
    body_up[0, 6] = 1.0
    expected = math.acos(R_CB[2, 2])  # z_C^B . e_z = (R_CB^T e_z)_z = R_CB[2, 2]
    assert expected > 0.3  # the construction separates body z and C z
    np.testing.assert_allclose(B.attitude_error(HOVER, body_up), [expected], rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- settling_time
def test_settling_time_is_the_last_entry_into_the_band():
    """settling time: first time after which |e| < tol for good (benchmark.settling_time docstring).

    Rows (tolerance 2, samples every 0.01 s):
      0: 30 until 2.00 s, then 1           -> 2.00 s (entry)
      1: dips below at 1.00 s, leaves again at 3.00-3.49 s, back below from 3.50 s -> 3.50 s (the
         *last* entry; a 'first time below' metric would give 1.00 s)
      2: always below                      -> 0 s
      3: above at the last sample          -> nan
      4: exactly tol from 4.00 s on        -> nan ('below' is strict: e < tol)
      5: nan from 6.00 s to 6.99 s, 0 elsewhere -> 7.00 s (nan counts as above)
    """
    e = np.full((6, T.size), 30.0)
    e[0, 200:] = 1.0
    e[1, 100:] = 1.0
    e[1, 300:350] = 5.0
    e[2, :] = 0.5
    e[3, :-1] = 0.0
    e[4, 400:] = 2.0
    e[5, :] = 0.0
    e[5, 600:700] = np.nan
    st = B.settling_time(T, e, 2.0)
    np.testing.assert_allclose(st[[0, 1, 2, 5]], [2.0, 3.5, 0.0, 7.0], rtol=0, atol=1e-12)
    assert math.isnan(st[3]) and math.isnan(st[4])


def test_settling_time_window():
    """Window [t0, t1) (used per waypoint segment): the time is counted from t0, samples outside the
    window are ignored.  Row 0: above until 2.50 s inside the window [2, 5) -> 0.50 s; a spike at 6 s
    (outside) does not matter.  Row 1: above at 4.99 s (last sample in the window) -> nan, although it
    is below from 5.00 s on.  Row 2: below over the whole window but above before t0 -> 0 s."""
    e = np.zeros((3, T.size))
    e[0, :250] = 9.0
    e[0, 600] = 9.0
    e[1, 499] = 9.0
    e[2, :200] = 9.0
    st = B.settling_time(T, e, 1.0, t0=2.0, t1=5.0)
    np.testing.assert_allclose(st[[0, 2]], [0.5, 0.0], rtol=0, atol=1e-12)
    assert math.isnan(st[1])


# ----------------------------------------------------------------------------- completed
def test_completed_only_counts_runs_that_reached_the_end():
    """completed: status == COMPLETED (DIVERGED, LEFT_RADIUS and OVER_SPIN all count as not completed)."""
    res = SimpleNamespace(status=np.array([ExitStatus.COMPLETED, ExitStatus.DIVERGED, ExitStatus.LEFT_RADIUS,
                                           ExitStatus.OVER_SPIN, ExitStatus.COMPLETED]))
    ok = B.completed(res)
    assert ok.dtype == bool
    assert ok.tolist() == [True, False, False, False, True]


# ----------------------------------------------------------------------------- recovery_metrics
def _batch_run():
    """A BatchRun of 5 hand-made members on T (10 s), tolerance 2 deg.

    member  tilt history [deg]                          status        horizontal path [m]
      0     40 until 2.00 s, then 1                     COMPLETED     (3t, 4t) for t <= 1, then (3, 4)
      1     40 until 8.90 s, then 1 (inside 0.9*10 s)   COMPLETED     none
      2     40 until 9.50 s, then 1 (late: > 9 s)       COMPLETED     none
      3     40 until 1.00 s, then 1                     LEFT_RADIUS   none
      4     170 at 5 s, 40 otherwise, never settles     COMPLETED     none
    All members start at a different (x, y, z) and climb 100 m in z (not part of the drift).
    """
    tilt = np.full((5, T.size), 40.0)
    tilt[0, 200:] = 1.0
    tilt[1, 890:] = 1.0
    tilt[2, 950:] = 1.0
    tilt[3, 100:] = 1.0
    tilt[4, 500] = 170.0
    az = np.linspace(-3.0, 3.0, T.size)  # the tilt direction wanders: only the angle matters
    x = np.stack([_states_with_tilt(np.radians(tilt[i]), az) for i in range(5)])
    start = np.array([[10.0, -20.0, 3.0], [1.0, 2.0, 3.0], [0.0, 0.0, 0.0], [-5.0, 5.0, 0.0], [7.0, 7.0, 7.0]])
    x[:, :, 0:3] = start[:, None, :]
    x[:, :, 2] += 10.0 * T  # vertical motion: not horizontal drift
    s = np.minimum(T, 1.0)
    x[0, :, 0] += 3.0 * s
    x[0, :, 1] += 4.0 * s
    status = np.array([ExitStatus.COMPLETED, ExitStatus.COMPLETED, ExitStatus.COMPLETED, ExitStatus.LEFT_RADIUS,
                       ExitStatus.COMPLETED])
    res = SimResult(t=T, x=x, y=None, cmd=np.zeros((5, T.size, 3)), applied=np.zeros((5, T.size, 3)),
                    status=status, t_end=np.full(5, T[-1]), saturation_count=np.array([0, 10, 250, 0, 1000]),
                    n_control_steps=1000, kind="swashplateless")
    run = B.BatchRun(res=res, plant=B.PLANTS["complete"], hover=HOVER,
                     controller=np.array(["a", "a", "a", "b", "b"]), case=np.array([0, 1, 2, 0, 1]),
                     effort=np.array([1.0, 2.0, 3.0, 4.0, 5.0]), t_limit=np.array([0.0, 0.1, 0.2, 0.3, 0.4]))
    return run


def test_recovery_metrics_on_constructed_run():
    """scenarios.recovery_metrics: success = completed & settled (tilt < 2 deg for good) by 0.9 T;
    settle [s]; peak, final tilt [deg]; drift = max horizontal distance from the start [m]; effort and
    t_limit passed through; sat_frequency = saturated periods / control periods.  Angles to 1e-6 deg."""
    met = S.recovery_metrics(_batch_run())
    assert met["success"].tolist() == [True, True, False, False, False]
    np.testing.assert_allclose(met["settle"][:4], [2.0, 8.9, 9.5, 1.0], rtol=0, atol=1e-9)
    assert math.isnan(met["settle"][4])
    np.testing.assert_allclose(met["peak_tilt"], [40.0, 40.0, 40.0, 40.0, 170.0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(met["final_tilt"], [1.0, 1.0, 1.0, 1.0, 40.0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(met["drift"], [5.0, 0.0, 0.0, 0.0, 0.0], rtol=0, atol=1e-12)  # |(3, 4)| = 5 m
    np.testing.assert_array_equal(met["effort"], [1.0, 2.0, 3.0, 4.0, 5.0])
    np.testing.assert_array_equal(met["t_limit"], [0.0, 0.1, 0.2, 0.3, 0.4])
    np.testing.assert_allclose(met["sat_frequency"], [0.0, 0.01, 0.25, 0.0, 1.0], rtol=0, atol=1e-15)
    # a looser tolerance (45 deg) makes every tilt history 'settled' from t = 0 except member 4 (170 at 5 s)
    loose = S.recovery_metrics(_batch_run(), tol_deg=45.0)
    np.testing.assert_allclose(loose["settle"], [0.0, 0.0, 0.0, 0.0, 5.01], rtol=0, atol=1e-9)
    assert loose["success"].tolist() == [True, True, True, False, True]


def test_summary_medians_are_over_all_members():
    """scenarios._summary (issue #12 §1: no cell "[—, —]" where an interval can be computed): success =
    Wilson proportion over the selection; settle, peak_tilt, drift, effort and t_limit = medians over *all*
    selected members (a never-settled run counts as +inf, stats.median), so they exist at any success rate."""
    run = _batch_run()
    met = S.recovery_metrics(run)
    sel = np.arange(5)
    out = S._summary(met, sel)
    assert out["success"]["value"] == pytest.approx(2 / 5) and out["success"]["n"] == 5
    assert out["success"]["method"] == "wilson"
    # settle: {2.0, 8.9, 9.5, 1.0, inf} -> median 8.9 s
    assert out["settle"]["value"] == pytest.approx(8.9, abs=1e-9) and out["settle"]["n"] == 5
    assert out["peak_tilt"]["value"] == pytest.approx(40.0, abs=1e-6)
    # all members: drift {5, 0, 0, 0, 0} -> 0 m; effort {1, ..., 5} -> 3; t_limit {0, ..., 0.4} -> 0.2
    assert out["drift"]["value"] == pytest.approx(0.0, abs=1e-12) and out["drift"]["n"] == 5
    assert out["effort"]["value"] == pytest.approx(3.0, abs=1e-12) and out["effort"]["n"] == 5
    assert out["t_limit"]["value"] == pytest.approx(0.2, abs=1e-12)
    # a block selection (controller 'b' = members 3, 4): no success, settle {1.0, inf} -> inf, effort still defined
    ob = S._summary(met, run.select("b"))
    assert ob["success"]["value"] == 0.0 and ob["success"]["n"] == 2
    assert ob["settle"]["value"] == "inf"  # Estimate.as_dict writes +inf as the string "inf" (JSON)
    assert ob["effort"]["n"] == 2 and ob["effort"]["value"] == pytest.approx(4.5, abs=1e-12)


# ----------------------------------------------------------------------------- rejection_time
def test_rejection_time_90_percent():
    """scenarios.rejection_time: peak of y above its value just before t0, and the time from t0 until
    y - base <= (1 - 0.9) peak (90 % of the peak rejected).  Constructed on a 0.01 s grid, t0 = 1 s:
      base 3 before t0; y - base rises as 20 s over 0.5 s to 10 (peak at s = 0.5 s after t0), then
      falls as 10 - 5 (s - 0.5) + 0.0025 (crossings between samples).
      90 %: 10 - 5 (s - 0.5) + 0.0025 <= 1  <=>  s >= 2.3005 -> first sample 2.31 s.
      10 % (a wrong fraction) would give s >= 0.7005 -> 0.71 s.
    Row 1: the same shape scaled by 2 and never falling below 10 % of its peak (floor 3) -> nan.
    """
    t = np.arange(0, 601) * DT
    s = t - 1.0
    shape = np.where(s < 0, 0.0, np.where(s <= 0.5, 20.0 * s, 10.0 - 5.0 * (s - 0.5) + 0.0025))
    shape = np.clip(shape, 0.0, None)
    y = np.stack([3.0 + shape, -1.0 + np.maximum(2.0 * shape, np.where(s > 0.5, 3.0, 0.0))])
    peak, t_rej = S.rejection_time(t, y, 1.0)
    np.testing.assert_allclose(peak, [10.0, 20.0], rtol=0, atol=1e-9)
    assert t_rej[0] == pytest.approx(2.31, abs=1e-9)
    assert math.isnan(t_rej[1])
    # frac is a parameter: 50 % -> 10 - 5 (s - 0.5) + 0.0025 <= 5  <=>  s >= 1.5005 -> 1.51 s
    _, t50 = S.rejection_time(t, y, 1.0, frac=0.5)
    assert t50[0] == pytest.approx(1.51, abs=1e-9)


def test_rejection_time_ignores_the_history_before_t0():
    """A larger excursion before t0 is not the peak (the window starts at t0), and the baseline is the
    last sample before t0 (here 7, after a 50-high bump that ended at 0.5 s): peak 4, rejected when
    y - 7 <= 0.4, i.e. at the sample where the step ends (2.00 s after t0)."""
    t = np.arange(0, 601) * DT
    y = np.full((1, t.size), 7.0)
    y[0, 20:50] = 57.0
    y[0, 100:300] = 11.0  # t0 = 1.00 s .. 2.99 s
    peak, t_rej = S.rejection_time(t, y, 1.0)
    assert peak[0] == pytest.approx(4.0, abs=1e-12)
    assert t_rej[0] == pytest.approx(2.0, abs=1e-9)


# ----------------------------------------------------------------------------- pareto_front
def test_pareto_front_on_constructed_points():
    """pareto_front: indices of the points no other point dominates (both coordinates minimised), sorted
    by x, nan/inf excluded.  Points (x, y): the staircase (1, 9), (2, 5), (4, 2), (8, 1) is the front;
    (3, 6), (5, 5), (9, 9) and (2.5, 5) (same y as (2, 5), larger x) are dominated; (0.5, nan), (inf, 0)
    and (nan, 0) are excluded."""
    pts = [(3, 6), (8, 1), (0.5, np.nan), (1, 9), (5, 5), (np.inf, 0), (4, 2), (9, 9), (2, 5), (np.nan, 0),
           (2.5, 5)]
    x, y = np.array(pts, float).T
    assert S.pareto_front(x, y).tolist() == [3, 8, 6, 1]
    # independent brute force: i is on the front iff no j has x_j <= x_i, y_j <= y_i with one strict
    ok = np.isfinite(x) & np.isfinite(y)
    brute = [i for i in range(len(x)) if ok[i] and not any(
        ok[j] and x[j] <= x[i] and y[j] <= y[i] and (x[j] < x[i] or y[j] < y[i]) for j in range(len(x)))]
    assert sorted(brute, key=lambda i: x[i]) == [3, 8, 6, 1]
    assert S.pareto_front([], []).tolist() == []


def test_pareto_front_random_against_brute_force():
    """pareto_front equals the brute-force non-dominated set on 200 seeded random clouds (distinct x)."""
    rng = np.random.default_rng(1414)
    for _ in range(200):
        n = int(rng.integers(1, 25))
        x, y = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
        brute = [i for i in range(n) if not any(x[j] <= x[i] and y[j] <= y[i] and (x[j] < x[i] or y[j] < y[i])
                                                for j in range(n))]
        assert S.pareto_front(x, y).tolist() == sorted(brute, key=lambda i: x[i])


def test_pareto_front_tie_in_x_keeps_only_the_lower_y():
    """(1, 5) is dominated by (1, 3) (same x, lower y): the front is [1] alone."""
    assert S.pareto_front([1.0, 1.0], [5.0, 3.0]).tolist() == [1]


# ----------------------------------------------------------------------------- _nanmean
def test_nanmean_over_finite_entries_without_warnings():
    """scenarios._nanmean: mean over the finite entries along an axis (nan and +-inf dropped), nan where
    none is finite, and no RuntimeWarning (numpy.nanmean warns on an all-nan slice)."""
    a = np.array([[1.0, np.nan, 3.0, np.inf],
                  [np.nan, np.nan, np.nan, np.nan],
                  [-np.inf, 2.0, 4.0, 9.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = S._nanmean(a, axis=1)
        m0 = S._nanmean(a, axis=0)
        assert math.isnan(float(S._nanmean(np.array([np.nan, np.inf]))))
    np.testing.assert_allclose(m[[0, 2]], [2.0, 5.0], rtol=0, atol=1e-15)  # (1 + 3)/2, (2 + 4 + 9)/3
    assert math.isnan(m[1])
    np.testing.assert_allclose(m0, [1.0, 2.0, 3.5, 9.0], rtol=0, atol=1e-15)
    # default axis is the last one
    np.testing.assert_array_equal(S._nanmean(a), m)
    # complex input (the circular mean of the spin-error scenario): mean of exp(i psi) over the finite ones
    z = np.exp(1j * np.array([0.1, 0.3, np.nan]))
    assert abs(S._nanmean(z) - (np.exp(0.1j) + np.exp(0.3j)) / 2) <= 1e-15
