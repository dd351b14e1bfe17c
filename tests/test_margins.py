"""spinlin.analysis.margins: disk margins at the plant input of the discrete LQR / LQR + Kalman loops.

Independent facts checked (not the implementation against itself):

(a) Discrete LQR, Kalman's identity: ``|1 + L(e^{jw})|^2 >= R / (R + B_d^T S B_d)`` (single input), so
    ``max|S| <= sqrt(1 + B^T S B / R)``; as ``dt -> 0`` this tends to the continuous ``|S| <= 1`` of
    Safonov & Athans (1977): gain margin ``[1/2, inf)``, phase margin ``>= 60 deg``.
(b) Separation: the poles of the closed LQR + Kalman loop are the eigenvalues of the extended system
    (53) of :mod:`spinlin.analysis.saturation`, built from the recursions independently.
(c) Loop transfer recovery (Doyle & Stein 1979): with process noise ``Q_w`` on every state growing,
    the observer-based loop's margin tends to the state-feedback one.
(d) ``|S|`` against a direct numpy evaluation of ``K (zI - A)^-1 B``; the disk's gain/phase margins
    against closed forms and python-control's own worst-case numbers.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from spinlin.analysis.lqr import lqr_for_vehicle
from spinlin.analysis.margins import (
    LOOPS,
    _disk,
    channel_loop,
    disk_margin,
    loop_margins,
    loop_response as margins_loop_response,
    loop_transfers,
)
from spinlin.analysis.saturation import NoiseModel, saturation_analysis
from spinlin.errors import InputError

N_FREQ = 300


@pytest.fixture(scope="module")
def mono_tf(mono, mono_hover):
    return loop_transfers(mono, mono_hover, process_noise=1e-3)


@pytest.fixture(scope="module")
def mono_m1(mono, mono_hover):
    return loop_margins(mono, mono_hover, skew=1.0, n_freq=N_FREQ, process_noise=1e-3)


# ----------------------------------------------------------------------------- (a) LQR margins
def test_discrete_lqr_kalman_identity_bound(mono, mono_hover, mono_m1):
    d = lqr_for_vehicle(mono, dt=1e-3, hover=mono_hover)
    A, B, K, S, R = d.model.A, d.model.B, d.K, d.S, d.R
    bound = math.sqrt(1.0 + (B.T @ S @ B).item() / float(R[0, 0]))
    sf = mono_m1["state_feedback"][0]
    assert sf.stable
    assert 1.0 <= sf.peak_sensitivity <= bound * (1 + 1e-9)
    # direct evaluation of |1 + K (zI - A)^-1 B| on the stored grid
    z = np.exp(1j * sf.frequencies * 1e-3)
    L = np.array([(K @ np.linalg.solve(zk * np.eye(A.shape[0]) - A, B))[0, 0] for zk in z])
    np.testing.assert_allclose(sf.sensitivity, 1.0 / np.abs(1.0 + L), rtol=1e-9)
    assert np.all(np.abs(1.0 + L) ** 2 >= float(R[0, 0]) / (float(R[0, 0]) + (B.T @ S @ B).item()) * (1 - 1e-9))


def test_discrete_lqr_close_to_safonov_athans(mono_m1):
    sf = mono_m1["state_feedback"][0]
    assert sf.peak_sensitivity < 1.01  # (here 1.0073)
    assert sf.gain_margin[0] == pytest.approx(0.5, abs=0.005)  # [1/2, ...)
    assert sf.gain_margin[1] > 100  # -> inf
    assert 59.0 < sf.phase_margin_deg <= 60.0


def test_continuous_lqr_safonov_athans_and_the_discrete_loop_near_it(mono, mono_hover, mono_m1):
    d = lqr_for_vehicle(mono, hover=mono_hover)  # continuous design
    Lc = control.ss(d.model.A, d.model.B, d.K, 0)
    w = mono_m1["state_feedback"][0].frequencies
    alpha_c, _, _ = control.disk_margins(Lc, w, skew=1.0, returnall=True)
    assert np.min(alpha_c) >= 1 - 1e-9  # |S(jw)| <= 1: gain margin [1/2, inf), phase margin >= 60 deg
    assert mono_m1["state_feedback"][0].alpha == pytest.approx(1.0, abs=0.01)  # discrete, 1 kHz (0.9927)


def test_discrete_lqr_tends_to_continuous_as_dt_shrinks(mono, mono_hover):
    ms = [loop_margins(mono, mono_hover, dt=dt, skew=1.0, n_freq=N_FREQ)["state_feedback"][0].peak_sensitivity
          for dt in (4e-3, 1e-3, 2.5e-4)]
    excess = np.array(ms) - 1.0
    assert np.all(excess > 0) and np.all(np.diff(excess) < 0)
    assert excess[2] < 0.3 * excess[1] < 0.3**2 * excess[0] * 1.2  # ~ proportional to dt


def test_lqg_loses_margin(mono, mono_hover, mono_m1):
    m0 = loop_margins(mono, mono_hover, skew=0.0, n_freq=N_FREQ)
    for r in (m0, mono_m1):
        assert r["lqg"][0].alpha < r["state_feedback"][0].alpha - 0.04
        assert r["lqg"][0].phase_margin_deg < r["state_feedback"][0].phase_margin_deg - 2.0


# ----------------------------------------------------------------------------- (b) separation
@pytest.mark.parametrize("vehicle", ["monospinner", "bernardes2023"])
def test_lqg_closed_loop_poles_are_those_of_53(vehicle, mono, mono_hover, bern, bern_hover):
    v, h = (mono, mono_hover) if vehicle == "monospinner" else (bern, bern_hover)
    tf = loop_transfers(v, h)
    L = tf["lqg"]
    p = np.sort_complex(control.feedback(L, np.eye(L.ninputs)).poles())
    e = np.sort_complex(np.linalg.eigvals(saturation_analysis(v, hover=h).matrices["A_e"]))
    np.testing.assert_allclose(p, e, atol=1e-10)
    # state feedback: A_d - B_d K
    Ls = tf["state_feedback"]
    ps = np.sort_complex(control.feedback(Ls, np.eye(Ls.ninputs)).poles())
    np.testing.assert_allclose(ps, np.sort_complex(np.linalg.eigvals(tf["model"].A - tf["model"].B @ tf["K"])), atol=1e-10)


def test_channel_loop_closes_to_the_full_loop(bern, bern_hover):
    L = loop_transfers(bern, bern_hover)["lqg"]
    full = np.sort_complex(control.feedback(L, np.eye(3)).poles())
    for i in range(3):
        li = channel_loop(L, i)
        assert (li.ninputs, li.noutputs) == (1, 1)
        closed = np.sort_complex(control.feedback(li, 1).poles())
        np.testing.assert_allclose(closed, full, atol=1e-9)
    assert channel_loop(loop_transfers(bern, bern_hover)["state_feedback"][:1, :1], 0).ninputs == 1


def test_multi_input_margins_one_per_channel(bern, bern_hover):
    r = loop_margins(bern, bern_hover, n_freq=100)
    assert set(r.loops) == {"state_feedback", "lqg"}
    assert [m.channel for m in r["lqg"]] == ["F_x^C", "F_y^C", "F_z^C"]
    assert all(m.stable and 0 < m.alpha for ms in r.loops.values() for m in ms)
    d = r.as_dict()
    assert d["process_noise"] is None and len(d["loops"]["lqg"]) == 3


# ----------------------------------------------------------------------------- (c) loop transfer recovery
def test_loop_transfer_recovery_with_process_noise(mono, mono_hover):
    sf = None
    gaps = []
    for q in (1e-2, 1.0, 100.0):
        r = loop_margins(mono, mono_hover, skew=1.0, n_freq=N_FREQ, process_noise=q)
        sf = r["state_feedback"][0].alpha
        gaps.append(sf - r["lqg_process_noise"][0].alpha)
    lqg_gap = sf - r["lqg"][0].alpha
    assert lqg_gap > 0.05  # (0.088)
    assert lqg_gap > gaps[0] > gaps[1] > 0 and abs(gaps[2]) < 1e-4  # (0.0089, 1.4e-6, -1e-7)


@pytest.mark.parametrize("vehicle", ["monospinner", "bernardes2023"])
def test_doyle_stein_recovery_with_fictitious_input_noise(vehicle, mono, mono_hover, bern, bern_hover):
    """Doyle & Stein's form ``Q_w = q^2 B_d B_d^T`` (fictitious noise at the plant input): every channel's
    margin recovers the state-feedback one as ``q`` grows (both vehicles' loops are recoverable)."""
    v, h = (mono, mono_hover) if vehicle == "monospinner" else (bern, bern_hover)
    B = loop_transfers(v, h)["model"].B
    gaps = []
    for q in (1.0, 100.0):
        r = loop_margins(v, h, n_freq=200, process_noise=q**2 * B @ B.T)
        gaps.append([a.alpha - b.alpha for a, b in zip(r["state_feedback"], r["lqg_process_noise"])])
    lqg_gap = [a.alpha - b.alpha for a, b in zip(r["state_feedback"], r["lqg"])]
    assert max(map(abs, gaps[1])) < 1e-4 * max(m.alpha for m in r["state_feedback"])
    assert max(map(abs, gaps[0])) > max(map(abs, gaps[1])) and max(lqg_gap) > 0.03


def test_noise_on_every_state_does_not_recover_every_channel(bern, bern_hover):
    """``Q_w = q^2 I`` is not the Doyle-Stein form: for bernardes2023's thrust channel F_z^C the margin
    stays below the state-feedback one however large ``q`` (0.844 vs 1.154, skew 0), below even the
    plain LQR + Kalman loop (1.079)."""
    r = loop_margins(bern, bern_hover, n_freq=200, process_noise=100.0)
    sf, lqg, qw = (r[k][2].alpha for k in LOOPS)
    assert qw < lqg - 0.1 and qw < sf - 0.2


def test_process_noise_forms_agree(mono, mono_hover, mono_tf):
    n = mono_tf["model"].n_states
    for q in (np.full(n, 1e-3), np.eye(n) * 1e-6):
        tf = loop_transfers(mono, mono_hover, process_noise=q)
        np.testing.assert_array_equal(tf["K_f_process_noise"], mono_tf["K_f_process_noise"])


# ----------------------------------------------------------------------------- (d) disk arithmetic
def test_disk_closed_forms():
    assert _disk(1.0, 1.0) == pytest.approx((0.5, math.inf, 60.0))
    assert _disk(2.0, 0.0) == pytest.approx((0.0, math.inf, 90.0))
    g_lo, g_hi, pm = _disk(0.5, 0.0)
    assert g_lo == pytest.approx(0.6) and g_hi == pytest.approx(1 / 0.6)  # (1 - a/2)/(1 + a/2), symmetric
    assert pm == pytest.approx(math.degrees(2 * math.atan(0.25)))  # balanced disk: PM = 2 atan(alpha/2)


def test_refined_margin_against_python_control(mono_tf):
    L = mono_tf["lqg"]
    m = disk_margin(L, skew=0.0, n_freq=N_FREQ)
    # the refinement finds the sharp minimum the coarse grid misses (grid 0.841, refined 0.825) ...
    assert m.alpha <= np.min(m.alpha_curve) and m.alpha >= np.min(m.alpha_curve) * 0.95
    fine = disk_margin(L, skew=0.0, n_freq=20 * N_FREQ)  # ... as a 20x finer grid confirms
    assert np.min(fine.alpha_curve) == pytest.approx(m.alpha, rel=1e-4) and fine.alpha == pytest.approx(m.alpha, rel=1e-9)
    m = fine
    dm, dgm, dpm = control.disk_margins(L, m.frequencies, skew=0.0)
    assert m.alpha == pytest.approx(dm, rel=1e-3)
    assert 20 * math.log10(m.gain_margin[1]) == pytest.approx(dgm, rel=1e-3)
    assert m.phase_margin_deg == pytest.approx(dpm, rel=1e-3)
    assert m.gain_margin_db[0] == pytest.approx(-20 * math.log10(m.gain_margin[1]))



# ----------------------------------------------------------------------------- (e) batched evaluation
def _python_control_response(L, z):
    """The evaluation before the batched solve: python-control's ``L(z)``, one call per frequency."""
    return np.array([complex(np.squeeze(L(zk))) for zk in z])


@pytest.fixture(scope="module")
def design_point():
    from spinlin.analysis.hover import solve_hover
    from spinlin.model.design import design_vehicle

    v = design_vehicle(-0.32, -0.03)  # the chosen design of Zhang2019 Sec. 5.2.3
    return v, solve_hover(v)


@pytest.mark.parametrize("vehicle", ["monospinner", "design"])
def test_batched_response_equals_python_control(vehicle, mono, mono_hover, design_point, monkeypatch):
    import spinlin.analysis.margins as margins

    v, h = (mono, mono_hover) if vehicle == "monospinner" else design_point
    fast = loop_margins(v, h, process_noise=1e-3, n_freq=N_FREQ)
    tf = loop_transfers(v, h, process_noise=1e-3)
    monkeypatch.setattr(margins, "loop_response", _python_control_response)
    slow = loop_margins(v, h, process_noise=1e-3, n_freq=N_FREQ)
    for name in LOOPS:
        a, b = fast[name][0], slow[name][0]
        for f in ("alpha", "phase_margin_deg", "peak_sensitivity"):
            assert getattr(a, f) == pytest.approx(getattr(b, f), rel=1e-9, abs=0), (name, f)
        np.testing.assert_allclose(a.gain_margin, b.gain_margin, rtol=1e-9, atol=0)
        np.testing.assert_allclose(a.sensitivity, b.sensitivity, rtol=1e-9, atol=0)
        # alpha(w) against control.disk_margins itself (its own realisation of S)
        dm, _, _ = control.disk_margins(tf[name], a.frequencies, skew=0.0, returnall=True)
        np.testing.assert_allclose(a.alpha_curve, dm, rtol=1e-9, atol=0)


def test_loop_response_closed_form_and_at_a_pole():
    L = control.ss([[0.5, 0.0], [0.0, -0.25]], [[1.0], [2.0]], [[1.0, 1.0]], [[0.25]], 1e-3)
    z = np.array([2.0, 1j, np.exp(0.3j)])
    expect = 1.0 / (z - 0.5) + 2.0 / (z + 0.25) + 0.25  # C (zI - A)^-1 B + D, A diagonal
    np.testing.assert_allclose(margins_loop_response(L, z), expect, rtol=1e-14)
    r = margins_loop_response(L, [0.5, 2.0])  # z = 0.5 is a pole
    assert np.isinf(r[0]) and r[1] == pytest.approx(expect[0], rel=1e-14)


def test_as_dict_infinite_gain_margin_is_none():
    d = disk_margin(control.ss([], [], [], [[0.5]], 1e-3), n_freq=10, skew=1.0).as_dict()
    assert d["gain_margin"][1] is None and d["stable"]  # |S| = 2/3: alpha 1.5 > 1, no upper limit


def test_unstable_loop_has_zero_margin():
    m = disk_margin(control.ss([[0.5]], [[1.0]], [[-1.0]], 0, 1e-3), n_freq=20)  # closed loop: z = 1.5
    assert not m.stable and m.alpha == 0.0 and m.gain_margin == (1.0, 1.0) and m.phase_margin_deg == 0.0


# ----------------------------------------------------------------------------- bad input
def test_bad_arguments_name_the_field(mono, mono_hover, mono_tf):
    n = mono_tf["model"].n_states
    cases = [
        (lambda: loop_margins("mono"), "vehicle"),
        (lambda: loop_margins(mono, mono_hover, noise="x"), "noise"),
        (lambda: loop_margins(mono, "hover"), "hover"),
        (lambda: loop_margins(mono, mono_hover, dt="1e-3"), "dt"),
        (lambda: loop_margins(mono, mono_hover, process_noise=-1.0), "process_noise"),
        (lambda: loop_margins(mono, mono_hover, process_noise=np.ones(n - 1)), "process_noise"),
        (lambda: loop_margins(mono, mono_hover, process_noise=np.triu(np.ones((n, n)))), "process_noise"),
        (lambda: loop_margins(mono, mono_hover, process_noise=-np.eye(n)), "process_noise"),
        (lambda: loop_margins(mono, mono_hover, process_noise=True), "process_noise"),
        (lambda: loop_margins(mono, mono_hover, process_noise="a"), "process_noise"),
        (lambda: loop_margins(mono, mono_hover, skew=2.0), "skew"),
        (lambda: loop_margins(mono, mono_hover, n_freq=5), "n_freq"),
        (lambda: disk_margin(mono_tf["lqg"], omega_min=1e4), "omega_min"),
        (lambda: disk_margin(np.eye(1)), "L"),
        (lambda: channel_loop(mono_tf["lqg"], 1), "i"),
        (lambda: loop_margins(mono, mono_hover, noise=NoiseModel(sigma_actuator=10.0)), "sigma_actuator"),
    ]
    for call, name in cases:
        with pytest.raises(InputError, match=f"field '{name}' ") as exc:
            call()
        assert "\n" not in str(exc.value) and len(str(exc.value)) < 600


def test_loop_names(mono_m1):
    assert tuple(mono_m1.loops) == LOOPS


# ----------------------------------------------------------------------------- figure
def test_plot_loop_margins(tmp_path, mono_m1):
    from spinlin.report.plotting_margins import plot_loop_margins

    labels = {"LQR state feedback": "state_feedback", "LQR + Kalman": "lqg", "LQR + Kalman, Q_w": "lqg_process_noise"}
    out = plot_loop_margins({k: mono_m1[v][0] for k, v in labels.items()}, tmp_path / "m.png", title="monospinner")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 3000
    for bad in ({}, {"x": object()}, [1]):
        with pytest.raises(InputError, match="field 'loops' "):
            plot_loop_margins(bad, tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()
