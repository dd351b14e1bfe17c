"""spinlin.studies.saturation_check / saturation_observed: the saturation validation of issue #11 §4.

Closed forms and textbook values, each independent of the code under test:

* the margin-only predictor against the normal table (two-sided 5 % at z = 1.959964) and the
  Mills-ratio asymptote in the far tail;
* the split of (54b) by noise source on a scalar loop whose covariances are computed by hand
  (filter gain K_f = 1: x_hat = z; K_f = 0: x_hat = 0);
* the split over design points against ``SaturationResult.input_covariance_parts`` (control.dlyap);
* the referee's sigma_u table (paper's filter, sigma_act = 0.01 N, sensors x10, x20, x40);
* the Wilson interval against Newcombe (1998) Table I, the batch-means interval against the t table;
* the counting of simulate_case on scripted command sequences (commands far beyond / inside the
  limits, and commands exactly on f_max where the actuator noise saturates half of the steps);
* the filter with process noise, the bisection for the noise scale (sigma_u is linear in the noise
  scale for a fixed filter), the transient at step 0 and the verdict rules.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.special

from spinlin.analysis.frames import hover_state
from spinlin.analysis.saturation import NoiseModel, saturation_analysis
from spinlin.errors import InputError
from spinlin.sim.controllers.lqr_control import measured_deviation
from spinlin.studies import saturation_check as sc
from spinlin.studies.saturation_observed import observed_frequency, saturated_steps, simulate_case, wilson_interval

BASE = NoiseModel(sigma_actuator=0.01)  # SPEC §5 sensor sigmas, sigma_act = 0.01 N
Q = 1e-3  # Q_w = q^2 I per step


# ------------------------------------------------------------------ predictors
def test_margin_only_against_the_normal_table():
    z = 1.959963984540054  # 97.5 % quantile of N(0, 1) (normal table)
    # two-sided: P(|X| > 1.96 sigma) = 0.05; one-sided (no lower limit): 0.025
    assert 10 ** float(sc.margin_only_log10_p(0.0, 1.0, -z, z)) == pytest.approx(0.05, rel=1e-12)
    assert 10 ** float(sc.margin_only_log10_p(2.0, 0.5, -math.inf, 2.0 + z * 0.5)) == pytest.approx(0.025, rel=1e-12)
    # far tail, no underflow: Q(40) = phi(40)/40 (1 - 1/40^2 + 3/40^4 ...), Mills ratio
    log10_q40 = (-800.0 - math.log(40.0 * math.sqrt(2 * math.pi)) + math.log1p(-1 / 1600 + 3 / 40**4)) / math.log(10)
    assert float(sc.margin_only_log10_p(0.0, 0.01, -math.inf, 0.4)) == pytest.approx(log10_q40, abs=1e-6)
    with pytest.raises(InputError, match="sigma"):
        sc.margin_only_log10_p(0.0, 0.0, -1.0, 1.0)


def _scalar_loop(kappa):
    a, b, k, s_v, s_w = 0.9, 0.5, 0.8, 0.3, 0.2
    A, B, K, Kf, C = (np.array([[[a]]]), np.array([[[b]]]), np.array([[[k]]]), np.array([[[kappa]]]), np.array([[1.0]]))
    Pm, Pa, ok = sc.input_covariance_split(A, B, K, Kf, C, [s_v], s_w)
    return (a, b, k, s_v, s_w), float(Pm[0, 0, 0]), float(Pa[0, 0, 0]), bool(ok[0])


def test_input_covariance_split_scalar_closed_form():
    """Zhang2019 (51)-(54) on x[k+1] = a x + b u_true, z = x + v, u_true = -k x_hat + w.

    K_f = 1: x_hat[k] = z[k] = x[k] + v[k], so x[k+1] = phi x[k] + b k e + b w with phi = a - b k and
    e = -v[k] white: var x = b^2 (k^2 s_v^2 + s_w^2) / (1 - phi^2) and
    var u_true = k^2 var x + k^2 s_v^2 + s_w^2, the s_v terms from the measurement, the s_w terms from
    the actuator.  K_f = 0 (|a| < 1): x_hat = 0 and u_true = w."""
    (a, b, k, s_v, s_w), Pm, Pa, ok = _scalar_loop(1.0)
    phi2 = (a - b * k) ** 2
    assert ok
    assert Pm == pytest.approx(k**2 * b**2 * k**2 * s_v**2 / (1 - phi2) + k**2 * s_v**2, rel=1e-10)
    assert Pa == pytest.approx(k**2 * b**2 * s_w**2 / (1 - phi2) + s_w**2, rel=1e-10)
    (_, _, _, _, s_w), Pm0, Pa0, ok0 = _scalar_loop(0.0)
    assert ok0 and Pm0 == pytest.approx(0.0, abs=1e-14) and Pa0 == pytest.approx(s_w**2, rel=1e-12)


@pytest.fixture(scope="module")
def tiny_map():
    from spinlin.studies import design_maps as dm

    hg = dm.hover_grid([-0.32, 0.06], [0.02])  # (0.06, 0.02): sigma_u = 14 sigma_act (2 cm map)
    return hg, sc.sigma_u_map(hg, NoiseModel())


def test_sigma_u_map_matches_the_scalar_pipeline(tiny_map):
    """Batched split (doubling on the 2n extended loop) against SaturationResult.input_covariance_parts
    (control.dlyap) at every grid point, and the margin-only column against margin_only_log10_p."""
    from spinlin.analysis.hover import solve_hover
    from spinlin.model.design import design_vehicle

    hg, m = tiny_map
    assert m.ok.sum() == hg.exists.sum() == 2
    assert np.nanmax(m.sigma_u) > 2 * 0.1  # a cell where the loop amplifies the measurement noise
    for i, j in np.argwhere(m.ok):
        v = design_vehicle(float(m.xs[j]), float(m.ys[i]))
        h = solve_hover(v, guess=np.asarray(hg.guess(i, j)), check_limits=False)
        r = saturation_analysis(v, NoiseModel(), 1e-3, hover=h)
        parts = r.sigma_u_parts
        assert m.sigma_u_meas[i, j] == pytest.approx(parts["measurement"][0], rel=1e-7)
        assert m.sigma_u_act[i, j] == pytest.approx(parts["actuator"][0], rel=1e-8)
        assert m.sigma_u[i, j] == pytest.approx(r.sigma_u[0], rel=1e-8)
        assert m.sigma_u_meas[i, j] ** 2 + m.sigma_u_act[i, j] ** 2 == pytest.approx(m.sigma_u[i, j] ** 2, rel=1e-9)
        assert m.log10_p_margin[i, j] == pytest.approx(float(sc.margin_only_log10_p(h.thrust, 0.1, v.f_min, v.f_max)),
                                                       rel=1e-12)
    a = sc.map_agreement(m)
    assert a.n_cells == int(m.ok.sum()) and 0 <= a.n_within <= a.n_cells
    assert a.max_abs_difference == pytest.approx(float(np.nanmax(np.abs(m.difference))), rel=1e-15)


def test_paper_filter_blocks_measurement_noise_referee_table(mono, mono_hover):
    """The referee's numbers (issue #11 §4): sigma_act = 0.01 N, every sensor sigma x10, x20, x40 through the
    paper's filter (49): sigma_u = 0.0104, 0.0106, 0.0110 N; the measurement share of sigma_u^2 stays below
    20 %.  With Q_w = (1e-3)^2 I in the filter design the measurement noise is most of sigma_u^2 (> 75 %)."""
    rows = sc.sensor_scale_table(mono, mono_hover, (10.0, 20.0, 40.0), 0.01)
    assert [round(p.sigma_u, 4) for p in rows] == [0.0104, 0.0106, 0.0110]
    assert all(p.measurement_fraction < 0.2 for p in rows)
    q_rows = sc.sensor_scale_table(mono, mono_hover, (1.0,), 0.01, process_noise=Q)
    assert q_rows[0].measurement_fraction > 0.75
    assert q_rows[0].sigma_u_meas**2 + q_rows[0].sigma_u_act**2 == pytest.approx(q_rows[0].sigma_u**2, rel=1e-9)


# ------------------------------------------------------------------ intervals and counting
@pytest.mark.parametrize("k, n, lo, hi", [(81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605),
                                          (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718)])
def test_wilson_interval_newcombe_1998(k, n, lo, hi):
    """Newcombe (1998), Stat. Med. 17:857, Table I, method 3 (Wilson score, no continuity correction)."""
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=5e-5) and b == pytest.approx(hi, abs=5e-5)


def test_observed_frequency_on_a_constructed_sequence():
    """4 members x 10 steps with 1, 2, 3, 4 saturated steps: k = 10 of 40; 4 groups of one member:
    frequencies 0.1 .. 0.4, mean 0.25, sd 0.129099, t(0.975, 3) = 3.182446 (t table): 0.25 +- 0.205426;
    Wilson for 10/40 by the score formula (z = 1.959964)."""
    f_min, f_max = 0.0, 2.0
    applied = np.full((4, 10), 1.0)
    applied[0, 3] = f_max
    applied[1, [0, 9]] = [f_max, f_min]
    applied[2, [2, 4, 6]] = [f_min, f_max, f_max]
    applied[3, [1, 2, 3, 8]] = f_max
    applied[3, 5] = f_max * (1 - 1e-12)  # just inside: not saturated
    s = saturated_steps(applied, f_min, f_max)
    assert s.sum(axis=1).tolist() == [1, 2, 3, 4]
    o = observed_frequency(s, 4)
    assert (o["k"], o["n"], o["frequency"]) == (10, 40, 0.25)
    assert o["batch_frequencies"] == pytest.approx([0.1, 0.2, 0.3, 0.4], rel=1e-15)
    assert o["batch"] == pytest.approx((0.25 - 0.205426, 0.25 + 0.205426), abs=2e-6)
    z, p, n = 1.959964, 0.25, 40
    c = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    h = z / (1 + z**2 / n) * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2))
    assert o["wilson"] == pytest.approx((c - h, c + h), abs=1e-6)
    assert observed_frequency(s, 2)["batch_frequencies"] == pytest.approx([0.15, 0.35], rel=1e-15)
    with pytest.raises(InputError, match="n_batches"):
        observed_frequency(s, 3)


class _Scripted:
    """Fixed-axis controller that plays a thrust sequence [N] (cyclically), one entry per control period."""

    kind = "fixed-axis"

    def __init__(self, seq, period=1e-3):
        self.seq, self.period = np.asarray(seq, dtype=float), period

    def initial_state(self, n):
        return {"k": 0}

    def command(self, t, y, state):
        k = state["k"]
        return np.full((y.shape[0], 1), self.seq[k % self.seq.size]), {"k": k + 1}


def test_simulate_case_counts_the_event_of_54(mono, mono_hover):
    """Commands 50 sigma_act beyond f_max, below f_min (< 0), and inside: saturated exactly when beyond a limit,
    whatever the noise (burn-in 5 of 40 steps); commands exactly on f_max: with the actuator noise added
    before the clip (50) half of the steps saturate (binomial, 4 SE), and averaging the noise out of the
    commands gives exactly Phi(0) = 1/2 (normal-table values 1 and 2 sigma_act inside the limits)."""
    noise = NoiseModel(sigma_actuator=0.01)
    f_max, f_bar = mono.f_max, mono_hover.thrust
    seq = [f_max + 0.5, f_bar, -0.5, f_bar, f_max - 0.5]  # 2 of every 5 saturate
    o = simulate_case(mono, mono_hover, _Scripted(seq), noise, n_vehicles=4, duration=0.04, burn=0.005, seed=3,
                      n_batches=2)
    assert o.n == 4 * 35 and o.k == 4 * sum(1 for k in range(5, 40) if k % 5 in (0, 2))
    on = simulate_case(mono, mono_hover, _Scripted([f_max]), noise, n_vehicles=8, duration=0.25, burn=0.0, seed=4,
                       n_batches=2)
    assert on.n == 2000 and abs(on.frequency - 0.5) <= 4 * math.sqrt(0.25 / on.n)
    assert on.frequency_from_commands == pytest.approx(0.5, rel=1e-12)
    assert on.seed == (4,)
    # commands 1 sigma_act below f_max and 2 sigma_act above f_min = 0: Q(1) = 0.158655, Q(2) = 0.022750 (table)
    near = simulate_case(mono, mono_hover, _Scripted([f_max - 0.01, 0.02]), noise, n_vehicles=2, duration=0.01,
                         burn=0.0, seed=5, n_batches=2)
    assert near.frequency_from_commands == pytest.approx((0.158655 + 0.022750) / 2, abs=1e-6)


# ------------------------------------------------------------------ the loop with Q_w
def test_process_noise_controller_uses_the_filter_of_saturation_analysis(mono, mono_hover):
    """K_f of ProcessNoiseLQRKalman = K_f of saturation_analysis(design_noise=, process_noise=), not the
    paper's; one command from x_hat = 0 is f_bar - K K_f z (49)-(50) with that gain."""
    ctrl = sc.validation_controller(mono, mono_hover, BASE, Q)
    r = saturation_analysis(mono, BASE.scaled(5.0), 1e-3, hover=mono_hover, design_noise=BASE, process_noise=Q)
    r0 = saturation_analysis(mono, BASE, 1e-3, hover=mono_hover)
    np.testing.assert_allclose(ctrl.K_f, r.K_f, rtol=1e-12, atol=1e-15)
    assert np.abs(ctrl.K_f - r0.K_f).max() > 0.1 * np.abs(r0.K_f).max()
    y = hover_state(mono_hover, 0.0)[None].copy()
    y[0, 0] += 0.01  # 1 cm off in x
    z = measured_deviation(mono_hover, y)[:, ctrl._idx][:, ctrl._meas_idx]
    cmd, _ = ctrl.command(0.0, y, ctrl.initial_state(1))
    expected = mono_hover.thrust - (r.K @ (r.K_f @ z[0]))[0]
    assert float(cmd[0, 0]) == pytest.approx(float(expected), rel=1e-12)


def test_solve_scale_closed_form(mono, mono_hover):
    """Fixed filter, every sigma x s: (54) is linear in the noise, sigma_u(s) = s sigma_u(1), so for a target P
    s = (f_max - f_bar) / (sigma_u(1) z), z = Phi^-1(1 - P), when the lower tail is negligible: f_bar / sigma_u
    is 3x the upper margin, P(f < 0) / P <= 2e-10 for P <= 1e-2 (not at 10^-1.5: 4e-7)."""
    s1 = saturation_analysis(mono, BASE, 1e-3, hover=mono_hover, design_noise=BASE, process_noise=Q).sigma_u[0]
    for target in (-2.0,):
        s = sc.solve_scale(mono, mono_hover, BASE, target, design_noise=BASE, process_noise=Q)
        z = -float(scipy.special.ndtri(10.0**target))
        assert s == pytest.approx((mono.f_max - mono_hover.thrust) / (s1 * z), rel=1e-9)
    with pytest.raises(InputError, match="target_log10_p"):
        sc.solve_scale(mono, mono_hover, BASE, -0.01, design_noise=BASE, process_noise=Q, bracket=(0.1, 1.0))


def test_transient_sigma_ratio(mono, mono_hover):
    """From x = x_hat = 0 the first input is u_true[0] = w_act[0]: sigma = sigma_act (only the D_e term of
    (54b)); the recursion tends to (54)."""
    r = saturation_analysis(mono, BASE.scaled(3.0), 1e-3, hover=mono_hover, design_noise=BASE, process_noise=Q)
    t0 = sc.transient_sigma_ratio(mono, mono_hover, BASE.scaled(3.0), 0, design_noise=BASE, process_noise=Q)
    assert t0 == pytest.approx(0.03 / r.sigma_u[0], rel=1e-12)
    t = sc.transient_sigma_ratio(mono, mono_hover, BASE.scaled(3.0), 5000, design_noise=BASE, process_noise=Q)
    assert t == pytest.approx(1.0, abs=2e-4)


# ------------------------------------------------------------------ verdicts
def _pred(p54, pm):
    return sc.Prediction(sigma_u=0.2, sigma_u_meas=0.15, sigma_u_act=0.1, log10_p=math.log10(p54),
                         log10_p_margin=math.log10(pm), sigma_act=0.1, thrust=0.0, f_min=-math.inf, f_max=1.0)


def _obs(freq, lo, hi):
    from spinlin.studies.saturation_observed import Observed

    return Observed(k=1, n=1, frequency=freq, wilson=(lo, hi), batch=(lo, hi), batch_frequencies=(), sigma_u_empirical=0.2,
                    skewness=0.0, frequency_from_commands=freq, n_vehicles=2, n_batches=2, duration=1.0, burn=0.0,
                    seed=(0,), all_completed=True)


def test_judge_outcomes():
    o = _obs(1e-3, 0.9e-3, 1.1e-3)
    v = sc.judge(_pred(1e-3, 1e-5), o)
    assert (v.inside_54, v.inside_margin, v.outcome) == (True, False, "(54) passes, margin-only fails")
    v = sc.judge(_pred(1.3e-3, 1.05e-3), o)  # 1.3e-3 <= 1.25 x 1.1e-3: consistent, outside the interval
    assert (v.inside_54, v.consistent_54, v.inside_margin, v.outcome) == (False, True, True, "does not discriminate")
    assert sc.judge(_pred(1.4e-3, 1e-3), o).outcome == "(54) fails, margin-only passes"
    assert sc.judge(_pred(0.7e-3, 2e-3), o).outcome == "both fail"
    assert v.ratio_54 == pytest.approx(1.3, rel=1e-12)
    # the observed 0.05 of limits +-1.96 is the tail of sigma = 1 (normal table)
    assert sc.equivalent_sigma(0.05, 0.0, -1.959963984540054, 1.959963984540054) == pytest.approx(1.0, rel=1e-9)
