"""spinlin.analysis.saturation: the covariance analysis of Zhang2019 Sec. 5.2.1, eq. (46)-(54).

Checks, with the tolerance of each and where it comes from:

(a) Monte Carlo of the *recursions* (46)-(50) (not of the extended matrices (53)): empirical
    covariance of ``(x, x_hat)`` vs (54a) (relative Frobenius error <= 3 %, justified from the
    sample size by the exact variance of a sample covariance of a Gaussian AR process, see
    ``_expected_cov_error``), input variance vs (54b), saturation frequency vs the predicted
    probability within 4 standard errors (batch means over independent chains).  The same run
    verifies the ERRATUM of (52) documented in :mod:`spinlin.analysis.saturation`: the printed
    ``B_d w_act[k-1]`` gives a covariance outside the acceptance bound; one step of the
    recursions reproduces the corrected ``K_f C_d B_d w_act`` exactly.
(b) log-probabilities: SPEC §5 numbers (default noise: log10 P ~ -12.0; actuator sigma 0.2 N:
    input sigma 0.201 N, log10 P(f > 2.83 N) ~ -3.7) and no underflow (sigma 0.01 N: log10 P << -300).
(c) (54a) residual of the ``control.dlyap`` solution <= 1e-10 relative; closed loop stable.
(d) ``log_quadform_tail_2d`` vs closed forms and Monte Carlo; swashplateless limits vs Monte
    Carlo of the linearised maps (implementation, 4 SE) and of the non-linear maps
    ``alpha = atan2(|F_xy|, F_z)``, ``|F|`` (approximation error, stated below).
(e) the nonlinear closed loop (``simulate`` + ``DiscreteLQRKalman``, sensor and actuator noise) vs
    the predicted saturation frequency: 200 vehicles x 3 s in the default selection (exact
    binomial interval), 200 x 10 s ``@slow``.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.special

from spinlin.sim.controllers import DiscreteLQRKalman, thrust_vector_to_actuator
from spinlin.analysis.estimation import measured_states
from spinlin.analysis.frames import hover_state
from spinlin.analysis.lqr import lqr_for_vehicle
from spinlin.analysis.saturation import NoiseModel, extended_system, log_quadform_tail_2d, saturation_analysis
from spinlin.sim.simulation import ActuatorModel, SensorModel, SimOptions, simulate

LOG10E = np.log10(np.e)

# (a) Monte Carlo set-up: 2000 independent chains x 6000 steps = 1.2e7 samples after a burn-in of
# 5000 steps from x = x_hat = 0.  200 chains x 6000 steps would not be enough: the slow closed-loop
# modes (|z| = 0.99907, time constant ~1000 steps) leave an expected relative Frobenius error of
# ~2 % (measured over 20 seeds: rms 1.6 %, max 3.0 %) -- the 3 % bound would be a coin toss.
MC_CHAINS = 2000
MC_STEPS = 6000
MC_BURN = 3000  # slowest mode |z| = 0.99907: the zero start leaves |z|^(2 MC_BURN) = 0.4 % of P (tolerance 3 %)
MC_SIGMA_ACT = 0.3  # [N]: predicted per-step probability 9.5e-3 (>= 1e-3)
COV_RTOL = 0.03


@pytest.fixture(scope="module")
def mono_sat(mono, mono_hover):
    return saturation_analysis(mono, NoiseModel(sigma_actuator=MC_SIGMA_ACT), hover=mono_hover)


def _rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def _expected_cov_error(A_e, P, T, n_chains):
    """rms of ``|P_hat - P|_F / |P|_F`` for ``P_hat = (1/(n T)) sum x x^T`` over ``n`` independent
    stationary chains of ``x[k+1] = A_e x[k] + noise`` (zero mean, Gaussian).

    Isserlis: ``Cov(x_i x_j, x'_i x'_j) = R_ii R_jj + R_ij R_ji`` with ``R(tau) = A_e^tau P``, so
    ``E |P_hat - P|_F^2 = (1/(n T)) sum_{|tau| < T} (1 - |tau|/T) [(tr R)^2 + tr(R R)]``.
    """
    R = P.copy()
    tot = np.trace(R) ** 2 + np.trace(R @ R)
    for tau in range(1, T):
        R = A_e @ R
        tot += 2 * (1 - tau / T) * (np.trace(R) ** 2 + np.trace(R @ R))
    return np.sqrt(tot / (n_chains * T)) / np.linalg.norm(P)


@pytest.fixture(scope="module")
def recursions(mono, mono_sat):
    """Simulate Zhang2019 (46)-(50) directly for MC_CHAINS chains (vectorised over the chains).

    Per step k (all chains at once)::

        u[k]      = -K_d x_hat[k]                                  commanded input, (50) without noise
        u_true[k] = u[k] + w_act[k]                                (50)
        x[k+1]    = A_d x[k] + B_d u_true[k]                       (46)
        z[k+1]    = C_d x[k+1] + w_meas[k+1]                       (47), (48)
        x_hat[k+1] = (I - K_f C_d)(A_d x_hat[k] + B_d u[k]) + K_f z[k+1]   (49)

    The filter is fed the *commanded* input ``u`` (it cannot know ``w_act``).
    """
    r = mono_sat
    M = r.matrices
    A, B, C, K, Kf = M["A_d"], M["B_d"], M["C_d"], r.K, r.K_f
    n, p = A.shape[0], C.shape[0]
    sig_meas = np.sqrt(np.diag(M["W"])[:p])
    sa = r.noise.sigma_actuator
    rng = np.random.default_rng(20190611)
    x = np.zeros((MC_CHAINS, n))
    xh = np.zeros((MC_CHAINS, n))
    S = np.zeros((2 * n, 2 * n))  # sum of x_ext x_ext^T
    Su = 0.0
    sat = np.zeros(MC_CHAINS)
    AT, BT, CT, KT, KfT = A.T, B.T, C.T, K.T, Kf.T
    one_step = None
    for k in range(MC_BURN + MC_STEPS):
        u = -xh @ KT
        w_act = sa * rng.standard_normal((MC_CHAINS, 1))
        ut = u + w_act
        if k >= MC_BURN:
            Xe = np.hstack([x, xh])
            S += Xe.T @ Xe
            Su += float(ut[:, 0] @ ut[:, 0])
            f = ut[:, 0] + r.thrust
            sat += (f > mono.f_max) | (f < mono.f_min)
        x_new = x @ AT + ut @ BT  # (46)
        w_meas = rng.standard_normal((MC_CHAINS, p)) * sig_meas
        z = x_new @ CT + w_meas  # (47)
        pred = xh @ AT + u @ BT
        xh_new = pred + (z - pred @ CT) @ KfT  # (49)
        if k == MC_BURN:  # keep one step for the algebraic check of (52)
            pred_true = xh @ AT + ut @ BT  # the same filter fed u_true instead of u
            one_step = dict(x=x.copy(), xh=xh.copy(), w_act=w_act, w_meas=w_meas, xh_new=xh_new.copy(),
                            xh_new_true_input=pred_true + (z - pred_true @ CT) @ KfT)
        x, xh = x_new, xh_new
    T_tot = MC_CHAINS * MC_STEPS
    return dict(P=S / T_tot, var_u=Su / T_tot, sat_per_chain=sat / MC_STEPS, one_step=one_step)


# ------------------------------------------------------------------ (a) Monte Carlo of (46)-(50)
def test_zhang2019_covariance_54a_matches_recursions(mono_sat, recursions):
    """Empirical covariance of (x, x_hat) from (46)-(50) vs the Lyapunov solution (54a)."""
    r = mono_sat
    A_e = r.matrices["A_e"]
    # justification of COV_RTOL: expected error of the estimator for this sample size ...
    expected = _expected_cov_error(A_e, r.P_ext, MC_STEPS, MC_CHAINS)
    assert expected <= COV_RTOL / 4, expected  # ~0.63 %: the bound is > 4 rms
    # ... and the burn-in bias (start at 0: Cov_k = P - A^k P A^kT) is negligible
    Ak = np.linalg.matrix_power(A_e, MC_BURN)
    assert _rel(Ak @ r.P_ext @ Ak.T + r.P_ext, r.P_ext) <= 1e-3
    err = _rel(recursions["P"], r.P_ext)
    print(f"\n(54a) vs recursions: relative Frobenius error {err:.2e} (expected rms {expected:.2e}, bound {COV_RTOL})")
    assert err <= COV_RTOL
    # (54b): the input variance, dominated by the white w_act (relative SE ~ sqrt(2 / 1.2e7) = 4e-4)
    print(f"(54b) vs recursions: input variance ratio {recursions['var_u'] / r.P_u[0, 0]:.5f}")
    assert abs(recursions["var_u"] / r.P_u[0, 0] - 1) <= 0.005


def test_zhang2019_52_erratum_printed_form_does_not_match(mono_sat, recursions):
    """ERRATUM Zhang2019 (52): the printed ``B_d w_act[k-1]`` term of the estimate row is what the
    filter would give if it were fed ``u_true`` (it cannot know ``w_act``); with the commanded
    input of (49) the term is ``K_f C_d B_d w_act[k-1]`` (:func:`spinlin.analysis.saturation.extended_system`).
    """
    r = mono_sat
    M = r.matrices
    A, B, C, K, Kf = M["A_d"], M["B_d"], M["C_d"], r.K, r.K_f
    n, p = A.shape[0], C.shape[0]
    # exact algebra on one simulated step: x_hat[k+1] - K_f C A x[k] - ((I - K_f C) A - B K) x_hat[k]
    s = recursions["one_step"]
    det = s["x"] @ (Kf @ C @ A).T + s["xh"] @ ((np.eye(n) - Kf @ C) @ A - B @ K).T
    noise_part = s["xh_new"] - det
    corrected = s["w_act"] @ (Kf @ C @ B).T + s["w_meas"] @ Kf.T  # corrected (52)
    printed = s["w_act"] @ B.T + s["w_meas"] @ Kf.T  # printed (52)
    assert _rel(noise_part, corrected) <= 1e-9
    assert _rel(noise_part, printed) >= 0.3
    assert _rel(s["xh_new_true_input"] - det, printed) <= 1e-9  # the printed form = filter fed u_true
    # statistically: the printed form's covariance fails the acceptance test the corrected one passes
    A_e, B_e, _, _ = extended_system(A, B, K, Kf, C)
    B_printed = B_e.copy()
    B_printed[n:, p:] = B
    P_printed = np.asarray(control.dlyap(A_e, B_printed @ M["W"] @ B_printed.T))
    err_printed = _rel(recursions["P"], P_printed)
    print(f"\nprinted (52) vs recursions: relative Frobenius error {err_printed:.2e} (bound {COV_RTOL})")
    assert err_printed > COV_RTOL
    assert _rel(P_printed, r.P_ext) > 1.5 * COV_RTOL  # 6.0 %


def test_zhang2019_saturation_frequency_matches_probability(mono_sat, recursions):
    """Fraction of steps with f_com + w_act outside [f_min, f_max] vs exp(log_p), within 4 SE.

    SE from batch means over the independent chains (each chain's frequency over 6000 steps), so the
    autocorrelation of the saturation indicator within a chain is accounted for.
    """
    p_pred = mono_sat.probability
    assert p_pred >= 1e-3
    f = recursions["sat_per_chain"]
    p_obs = f.mean()
    se = f.std(ddof=1) / np.sqrt(f.size)
    z = (p_obs - p_pred) / se
    print(f"\nsaturation per step: observed {p_obs:.5e} +- {se:.1e}, predicted {p_pred:.5e} (z = {z:+.2f})")
    assert abs(z) <= 4


# ------------------------------------------------------------------ (b) log-probabilities
def test_spec5_default_noise_monospinner(mono, mono_hover):
    r = saturation_analysis(mono, NoiseModel(), hover=mono_hover)
    assert np.isfinite(r.log_p) and all(np.isfinite(v) for v in r.log_p_parts.values())
    assert r.log10_p == pytest.approx(-12.0, abs=0.05)  # SPEC §5: ~1e-12 (here -12.011)
    assert r.log_p_parts["f_max"] > r.log_p_parts["f_min"]  # hover at 75 % of f_max: the upper limit dominates


def test_spec5_independent_check_sigma_0p2(mono, mono_hover):
    """SPEC §5: actuator sigma 0.2 N -> input sigma 0.201 N, log10 P(f > 2.83 N) ~ -3.7 per step."""
    r = saturation_analysis(mono, NoiseModel(sigma_actuator=0.2), hover=mono_hover)
    assert r.sigma_u[0] == pytest.approx(0.201, abs=5e-4)
    assert r.log_p_parts["f_max"] * LOG10E == pytest.approx(-3.7, abs=0.05)
    assert r.limits["f_max"] == pytest.approx(2.83, abs=0.005)


def test_log_probabilities_do_not_underflow(mono, mono_hover, bern, bern_hover):
    r = saturation_analysis(mono, NoiseModel(sigma_actuator=0.01), hover=mono_hover)
    assert np.isfinite(r.log_p) and r.log10_p < -300  # about -1069
    assert r.probability == 0.0  # the plain probability does underflow; log_p must not
    assert all(np.isfinite(v) and v < -300 / LOG10E for v in r.log_p_parts.values())
    rb = saturation_analysis(bern, NoiseModel(sigma_actuator=0.01), hover=bern_hover)
    assert np.isfinite(rb.log_p) and rb.log10_p < -300
    assert all(np.isfinite(v) for v in rb.log_p_parts.values())


# ------------------------------------------------------------------ (c) Lyapunov solution
@pytest.mark.parametrize("vehicle", ["monospinner", "bernardes2023"])
def test_dlyap_solution_and_closed_loop(vehicle, mono, mono_hover, bern, bern_hover):
    v, h = (mono, mono_hover) if vehicle == "monospinner" else (bern, bern_hover)
    r = saturation_analysis(v, NoiseModel(), hover=h)
    M = r.matrices
    A_e, B_e, C_e, D_e, W = M["A_e"], M["B_e"], M["C_e"], M["D_e"], M["W"]
    P = r.P_ext
    res = A_e @ P @ A_e.T - P + B_e @ W @ B_e.T  # (54a)
    assert np.linalg.norm(res) <= 1e-10 * np.linalg.norm(P)
    assert np.allclose(P, P.T, rtol=0, atol=1e-14 * np.abs(P).max())
    assert np.linalg.eigvalsh(P).min() >= -1e-10 * np.abs(P).max()
    np.testing.assert_allclose(r.P_u, C_e @ P @ C_e.T + D_e @ W @ D_e.T, rtol=1e-12)  # (54b)
    rho = np.abs(np.linalg.eigvals(A_e)).max()
    assert r.closed_loop_spectral_radius == pytest.approx(rho, rel=1e-12)
    assert rho < 1
    # separation: spectrum of A_e = spectrum(A - B K) u spectrum((I - K_f C) A)
    A, B, C = M["A_d"], M["B_d"], M["C_d"]
    sep = max(np.abs(np.linalg.eigvals(A - B @ r.K)).max(), np.abs(np.linalg.eigvals(A - r.K_f @ C @ A)).max())
    assert sep == pytest.approx(rho, rel=1e-10)


# ------------------------------------------------------------------ (d) tails
def test_log_quadform_tail_2d_closed_forms():
    # equal eigenvalues: lam (z1^2 + z2^2) = lam chi2_2, P(> t) = exp(-t / (2 lam)) exactly
    for lam in (0.3, 1.0, 2.5):
        for s in (0.01, 0.5, 3.0, 40.0, 700.0, 5000.0):
            t = s * lam
            assert log_quadform_tail_2d(lam, lam, t) == pytest.approx(-t / (2 * lam), rel=1e-10, abs=1e-13)
    # one eigenvalue zero: P(lam z^2 > t) = erfc(sqrt(t / (2 lam)))
    for t in (0.1, 1.0, 10.0):
        assert log_quadform_tail_2d(2.0, 0.0, t) == pytest.approx(np.log(scipy.special.erfc(np.sqrt(t / 4.0))), rel=1e-12)
    assert log_quadform_tail_2d(1.0, 0.5, 0.0) == 0.0
    # order of the eigenvalues does not matter; monotone in t
    assert log_quadform_tail_2d(0.5, 1.0, 3.0) == log_quadform_tail_2d(1.0, 0.5, 3.0)
    vals = [log_quadform_tail_2d(1.0, 0.4, t) for t in (0.5, 1, 2, 4, 8, 16)]
    assert np.all(np.diff(vals) < 0)


def test_log_quadform_tail_2d_polar_representation():
    """Independent representation: P = (1/pi) int_{-pi/2}^{pi/2} exp(-t / (2 q(phi))) dphi with
    ``q = lam1 cos^2 + lam2 sin^2`` (polar coordinates; the squared radius is chi-square(2))."""
    for lam1, lam2, t in ((1.0, 0.3, 2.0), (2.0, 1.5, 30.0), (0.7, 0.05, 5.0), (1.0, 0.9, 200.0)):
        f = lambda ph: np.exp(-t / (2 * (lam1 * np.cos(ph) ** 2 + lam2 * np.sin(ph) ** 2)) + t / (2 * lam1))  # noqa: E731
        val, _ = scipy.integrate.quad(f, -np.pi / 2, np.pi / 2, epsabs=0, epsrel=1e-13, limit=400)
        assert log_quadform_tail_2d(lam1, lam2, t) == pytest.approx(np.log(val / np.pi) - t / (2 * lam1), rel=1e-10)


def test_log_quadform_tail_2d_thin_cone():
    """lam2 / lam1 = 1e-6, t = 100 lam1: the exact value is within 1e-6 of the lam2 = 0 limit
    ``log erfc(sqrt(50)) = -52.538`` (``P`` is continuous and monotone in ``lam2``).  Regression:
    integrating over |z2| < sqrt(t/lam2) missed the peak (-284.45; -1048.1 instead of -1004.03 at 1e-4)."""
    limit = np.log(scipy.special.erfc(np.sqrt(50.0)))
    assert log_quadform_tail_2d(1.0, 1e-6, 100.0) == pytest.approx(limit, abs=1e-4)
    assert log_quadform_tail_2d(1.0, 1e-4, 2000.0) == pytest.approx(-1004.03, abs=0.05)
    assert np.isfinite(log_quadform_tail_2d(0.15073926540947286, 3.6214821734243896e-08, 351.95601474130365))


def test_log_quadform_tail_2d_monte_carlo(rng):
    n = 2_000_000
    z = rng.standard_normal((n, 2))
    for lam1, lam2, t in ((1.0, 0.3, 4.0), (2.0, 1.0, 12.0), (0.5, 0.05, 3.0)):
        q = lam1 * z[:, 0] ** 2 + lam2 * z[:, 1] ** 2
        p_mc = np.mean(q > t)
        p = np.exp(log_quadform_tail_2d(lam1, lam2, t))
        assert p >= 1e-3
        assert abs(p_mc - p) <= 4 * np.sqrt(p * (1 - p) / n), (lam1, lam2, t, p_mc, p)


SWASH_SIGMA_ACT = 0.6  # [N]: bernardes2023 per-step P = 8.9e-3, every part >= 4.9e-4
SWASH_SAMPLES = 2_000_000


@pytest.fixture(scope="module")
def swash_mc(bern, bern_hover):
    """u ~ N(0, P_u) (the steady-state input of (54b)) for bernardes2023 mapped to the limits by the
    non-linear swashplate maps (alpha = atan2(|F_xy|, F_z), rotor speed sqrt(|F|/k_f))."""
    r = saturation_analysis(bern, NoiseModel(sigma_actuator=SWASH_SIGMA_ACT), hover=bern_hover)
    h = bern_hover
    rng = np.random.default_rng(7)
    u = rng.standard_normal((SWASH_SAMPLES, 3)) @ np.linalg.cholesky(r.P_u).T  # in C
    F_B = (h.thrust * h.n_P_C + u) @ h.R_CB  # R^CB^T F^C
    alpha, _, rotor = thrust_vector_to_actuator(F_B, bern.k_f).T
    omega_h = np.sqrt(bern.weight / bern.k_f)
    lo, hi = bern.rotor_speed_band * omega_h
    nonlin = {"rotor_low": rotor < lo, "rotor_high": rotor > hi, "alpha_max": alpha > bern.alpha_max}
    return r, nonlin


def test_swashplateless_nonlinear_limits_within_10_percent(swash_mc):
    """Monte Carlo of the non-linear maps (2e6 samples, sigma_act = 0.6 N, every part >= 4.9e-4):
    each part of saturation.py's approximation (sphere and cone curvature corrections,
    :func:`spinlin.analysis.saturation.swashplate_corrections`) within 10 %, the union within 10 %.
    Observed ratios MC / predicted: rotor_low 0.925, rotor_high 1.013, alpha_max 0.995 (the
    first-order planar limits gave 0.59, 1.50, 5.7)."""
    r, nonlin = swash_mc
    assert r.probability >= 1e-3
    for k, ev in nonlin.items():
        assert ev.mean() == pytest.approx(np.exp(r.log_p_parts[k]), rel=0.1), k
    p_any = np.mean(nonlin["rotor_low"] | nonlin["rotor_high"] | nonlin["alpha_max"])
    assert p_any == pytest.approx(r.probability, rel=0.1)


def test_swashplate_corrections_isotropic_closed_form():
    """Cone ``|u_perp| > tan(a) (f + u_par)`` with isotropic u: E[exp(-tan^2 (f+u)^2 / (2 s^2))] =
    (1 + tan^2)^(-1/2) exp(-f^2 sin^2(a) / (2 s^2)) exactly (Gaussian integral), i.e. threshold
    t = f^2 sin^2(a) and factor cos(a); the sphere factors are (1 + d/b)^(-1) and (1 - d/b)^(-1)
    for lam1 = lam2 = var_par (1e-12)."""
    from spinlin.analysis.saturation import swashplate_corrections

    f, s2, a = 4.0, 0.3, np.radians(30.0)
    c_lo, c_hi, t, c_a = swashplate_corrections(f, s2, s2, s2, 2.5, 5.9, a)
    assert float(t) == pytest.approx(f**2 * np.sin(a) ** 2, rel=1e-12)
    assert float(c_a) == pytest.approx(np.log(np.cos(a)), rel=1e-12)
    assert float(c_lo) == pytest.approx(-np.log1p((f - 2.5) / 2.5), rel=1e-12)
    assert float(c_hi) == pytest.approx(-np.log(1 - (5.9 - f) / 5.9), rel=1e-12)


# ------------------------------------------------------------------ (e) nonlinear closed loop
@pytest.mark.slow
def test_nonlinear_closed_loop_saturation_frequency(mono, mono_hover):
    """200 monospinners x 10 s, RK4 plant with motor lag, DiscreteLQRKalman at 1 kHz, sensor noise
    (SPEC §5 sigmas) and actuator noise 0.3 N on f_com (Zhang2019 (47), (50)), seeded.

    The linear analysis ignores the non-linear dynamics, the clipping itself and the start-up
    transient (the loop starts at the exact hover with x_hat = 0).  Observed: 9.396e-3 +- 0.065e-3
    per step vs 9.472e-3 predicted (ratio 0.992, 1.2 SE).  Asserted within the generous factor 1.25.
    """
    noise = NoiseModel(sigma_actuator=MC_SIGMA_ACT)
    r = saturation_analysis(mono, noise, hover=mono_hover)
    design = lqr_for_vehicle(mono, dt=r.dt, hover=mono_hover)
    ctrl = DiscreteLQRKalman(design, meas_sigma={s: noise.sigma_of(s) for s in measured_states(design.model)},
                             act_sigma=noise.sigma_actuator)
    np.testing.assert_allclose(ctrl.K_f, r.K_f, rtol=1e-12)
    n = 200
    sensor = SensorModel(sigma_position=noise.sigma_position, sigma_attitude=noise.sigma_attitude,
                         sigma_rates=noise.sigma_rates, sigma_motor=noise.sigma_motor)
    res = simulate(mono, ctrl, np.tile(hover_state(mono_hover, 0.0), (n, 1)), 10.0, rng=20190612, sensor=sensor,
                   actuator=ActuatorModel(sigma=noise.sigma_actuator),
                   options=SimOptions(record_every=100, record_measured=False))
    assert (res.status == 0).all()
    f = res.saturation_frequency
    p_obs, se = f.mean(), f.std(ddof=1) / np.sqrt(n)
    print(f"\nnonlinear closed loop: saturation frequency {p_obs:.4e} +- {se:.1e} per step, predicted "
          f"{r.probability:.4e}, ratio {p_obs / r.probability:.3f}, difference {p_obs - r.probability:+.2e}")
    assert 1 / 1.25 <= p_obs / r.probability <= 1.25


FAST_N, FAST_T, FAST_BURN = 200, 3.0, 0.5  # vehicles, duration [s], discarded start [s]: 5e5 vehicle-steps


def test_nonlinear_closed_loop_saturation_frequency_fast(mono, mono_hover):
    """Zhang2019 (47)-(54) on the nonlinear closed loop, cheaply (~2 s): 200 monospinners x 3 s, RK4 plant with
    motor lag, DiscreteLQRKalman at 1 kHz, SPEC §5 sensor noise and actuator noise 0.3 N (NoiseModel
    .sensor() / .actuator()), seeded; predicted per-step probability 9.47e-3.

    Saturated control periods are read from the applied thrust (clipped exactly to f_max or f_min by
    ActuatorModel) and must equal ``saturation_count``.  The first 0.5 s are discarded (start at the
    exact hover with x_hat = 0; the slow modes build up in ~1 s, but the input variance is 99 % the white
    w_act: in trial runs the discard changed the fraction by 0.1 %).  The saturated fraction of the
    5e5 vehicle-steps is compared with the prediction by the exact (Clopper-Pearson) 99.99 % binomial
    interval of the count (+-6 % of p; 1 SE = 1.5 %).  Independence of the steps is checked rather than
    assumed: the batch-means SE over vehicles is within 0.7-1.3x of the binomial SE (observed 0.90x).
    Observed 9.508e-3 (ratio 1.004; the slow test's 0.992 +- 0.007 bounds the bias of the linear analysis,
    which ignores the nonlinear dynamics and the clipping)."""
    from scipy.stats import binomtest

    noise = NoiseModel(sigma_actuator=MC_SIGMA_ACT)
    r = saturation_analysis(mono, noise, hover=mono_hover)
    assert r.probability == pytest.approx(9.47e-3, rel=1e-3)  # 9.4717e-3, as the slow test's print
    design = lqr_for_vehicle(mono, dt=r.dt, hover=mono_hover)
    ctrl = DiscreteLQRKalman(design, meas_sigma=noise.meas_sigma(), act_sigma=noise.sigma_actuator)
    res = simulate(mono, ctrl, np.tile(hover_state(mono_hover, 0.0), (FAST_N, 1)), FAST_T, rng=20190613,
                   sensor=noise.sensor(), actuator=noise.actuator(),
                   options=SimOptions(record_every=1, record_measured=False))
    assert (res.status == 0).all()
    f_app = res.applied[:, :-1, 0]  # record k at t = k ms: the thrust applied over [t_k, t_k + 1 ms]; the last
    # record's command (at t = T) is never applied nor counted
    assert f_app.shape[1] == res.n_control_steps == round(FAST_T / 1e-3)
    clipped = (f_app == mono.f_max) | (f_app == mono.f_min)
    assert f_app.max() <= mono.f_max and f_app.min() >= mono.f_min
    np.testing.assert_array_equal(clipped.sum(axis=1), res.saturation_count)
    keep = res.t[:-1] >= FAST_BURN
    k, n = int(clipped[:, keep].sum()), int(clipped[:, keep].size)
    ci = binomtest(k, n).proportion_ci(confidence_level=0.9999)
    se_binom = np.sqrt(r.probability * (1 - r.probability) / n)
    per_vehicle = clipped[:, keep].mean(axis=1)
    se_batch = per_vehicle.std(ddof=1) / np.sqrt(FAST_N)
    print(f"\nnonlinear closed loop (fast): {k} of {n} steps saturated = {k / n:.4e} "
          f"(99.99 % CI {ci.low:.4e} .. {ci.high:.4e}), predicted {r.probability:.4e}, "
          f"ratio {k / n / r.probability:.3f}; "
          f"batch-means SE / binomial SE = {se_batch / se_binom:.2f}")
    assert 0.7 <= se_batch / se_binom <= 1.3
    assert ci.low <= r.probability <= ci.high


# ------------------------------------------------------------------ (f) filter design noise vs true noise (issue #11 §4)
# Numbers of the monospinner / bernardes2023 at SPEC §5 default noise, dt = 1 ms, computed with
# saturation_analysis at commit cc0d7789 (before design_noise / process_noise existed), numpy 2.3.  Compared to
# 1e-12 relative: a numpy / OpenBLAS upgrade (2.4.6, 0.3.31) moves the last digits (-48.87280926185026 ->
# -48.872809261850115); a change of the default design would move them by far more.  Byte identity of the
# default against design_noise=NoiseModel() in the same run is asserted exactly below.
PINNED = {"monospinner": (-12.011229519717144, [0.1005520690871703]),
          "bernardes2023": (-48.87280926185026, [0.10096621738773097, 0.10094713897586667, 0.10008779218130873])}


@pytest.mark.parametrize("vehicle", ["monospinner", "bernardes2023"])
def test_default_design_noise_is_byte_identical(vehicle, mono, mono_hover, bern, bern_hover):
    v, h = (mono, mono_hover) if vehicle == "monospinner" else (bern, bern_hover)
    r = saturation_analysis(v, NoiseModel(), hover=h)
    assert r.log10_p == pytest.approx(PINNED[vehicle][0], rel=1e-12, abs=0)
    np.testing.assert_allclose(r.sigma_u, PINNED[vehicle][1], rtol=1e-12, atol=0)
    r2 = saturation_analysis(v, NoiseModel(), hover=h, design_noise=NoiseModel(), process_noise=None)
    assert np.array_equal(r2.P_ext, r.P_ext) and np.array_equal(r2.K_f, r.K_f) and r2.log_p == r.log_p
    assert "design_noise" not in r.as_dict() and "process_noise" not in r.as_dict()


def test_design_noise_designs_the_filter_true_noise_the_covariance(mono, mono_hover):
    true, design = NoiseModel(), NoiseModel(sigma_actuator=0.4, sigma_attitude=2e-2)
    r = saturation_analysis(mono, true, hover=mono_hover, design_noise=design)
    r_design = saturation_analysis(mono, design, hover=mono_hover)
    r_true = saturation_analysis(mono, true, hover=mono_hover)
    np.testing.assert_array_equal(r.K_f, r_design.K_f)  # the gain of the design noise ...
    np.testing.assert_array_equal(r.matrices["W"], r_true.matrices["W"])  # ... the noise intensity of the truth
    A_e, B_e = r.matrices["A_e"], r.matrices["B_e"]
    resid = A_e @ r.P_ext @ A_e.T - r.P_ext + B_e @ r.matrices["W"] @ B_e.T
    assert np.linalg.norm(resid) <= 1e-10 * np.linalg.norm(r.P_ext)
    assert r.as_dict()["design_noise"] == design.as_dict()


def _estimation_error_cov(r):
    n = r.K.shape[1]
    T = np.hstack([np.eye(n), -np.eye(n)])
    return T @ r.P_ext @ T.T


@pytest.mark.parametrize("kw", [{"design_noise": NoiseModel(sigma_actuator=0.5)},
                                {"design_noise": NoiseModel(sigma_position=1e-2, sigma_rates=0.005)},
                                {"process_noise": 1e-3}])
def test_matched_kalman_filter_has_the_smallest_error_covariance(kw, mono, mono_hover):
    """Independent fact: the Kalman filter of the true noise minimises the error covariance of the
    current estimate in the positive semi-definite order, whatever the mistuning."""
    E_opt = _estimation_error_cov(saturation_analysis(mono, NoiseModel(), hover=mono_hover))
    E_mis = _estimation_error_cov(saturation_analysis(mono, NoiseModel(), hover=mono_hover, **kw))
    lam = np.linalg.eigvalsh(E_mis - E_opt)
    assert lam[0] >= -1e-9 * np.linalg.norm(E_opt, 2) and lam[-1] > 1e-6 * np.linalg.norm(E_opt, 2)


def test_process_noise_enters_the_filter_design(mono, mono_hover):
    import scipy.linalg

    from spinlin.analysis.linearize import discretize
    from spinlin.analysis.lqr import design_model

    r = saturation_analysis(mono, NoiseModel(), hover=mono_hover, process_noise=1e-3)
    md = r.matrices
    n = md["A_d"].shape[0]
    np.testing.assert_array_equal(r.process_noise, np.eye(n) * 1e-6)
    # independent: the a-priori Riccati solution with G = I, Q = B s_a^2 B^T + Q_w (scipy, not control.dlqe)
    C = md["C_d"]
    meas = measured_states(discretize(design_model(mono, mono_hover), 1e-3))
    RN = np.diag(np.array([NoiseModel().sigma_of(s) for s in meas]) ** 2)
    QN = md["B_d"] @ md["B_d"].T * 0.1**2 + np.eye(n) * 1e-6
    P = scipy.linalg.solve_discrete_are(md["A_d"].T, C.T, QN, RN)
    np.testing.assert_allclose(r.K_f, P @ C.T @ np.linalg.inv(C @ P @ C.T + RN), rtol=1e-7, atol=1e-10)
    assert r.as_dict()["process_noise"] == r.process_noise.tolist()


@pytest.mark.parametrize("vehicle", ["monospinner", "bernardes2023"])
def test_input_covariance_parts_add_up(vehicle, mono, mono_hover, bern, bern_hover):
    v, h = (mono, mono_hover) if vehicle == "monospinner" else (bern, bern_hover)
    r = saturation_analysis(v, NoiseModel(), hover=h, design_noise=NoiseModel(sigma_actuator=0.3))
    parts = r.input_covariance_parts()
    np.testing.assert_allclose(parts["measurement"] + parts["actuator"], r.P_u, rtol=1e-10, atol=1e-10 * np.abs(r.P_u).max())
    s = r.sigma_u_parts
    np.testing.assert_allclose(s["measurement"] ** 2 + s["actuator"] ** 2, r.sigma_u**2, rtol=1e-10)
    assert np.all(s["actuator"] > 0) and np.all(s["measurement"] > 0)
    # the actuator part alone is at least the direct term sigma_act^2 of (54b)
    assert np.all(s["actuator"] >= 0.1 * (1 - 1e-12))


def test_design_noise_bad_arguments(mono, mono_hover):
    from spinlin.errors import InputError

    with pytest.raises(InputError, match="field 'design_noise' ") as e:
        saturation_analysis(mono, NoiseModel(), hover=mono_hover, design_noise={"sigma_actuator": 0.1})
    assert "\n" not in str(e.value)
    with pytest.raises(InputError, match=r"field 'design_noise\.sigma_actuator' = 10\.0: must lie in"):
        saturation_analysis(mono, NoiseModel(), hover=mono_hover, design_noise=NoiseModel(sigma_actuator=10.0))
    with pytest.raises(InputError, match="field 'process_noise' "):
        saturation_analysis(mono, NoiseModel(), hover=mono_hover, process_noise=[1.0, 2.0])
