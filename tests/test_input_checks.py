"""Physically meaningless input is refused by the library (issue #10), with a ValueError subclass
naming the argument, the value and the rule -- never IndexError / AttributeError / TypeError, never a
result built on it.

Infeasible hovers (thrust outside ``[f_min, f_max]``), a hover that is not an equilibrium of the
vehicle, sample times that do not resolve the fastest mode, noise sigmas outside their physical
range, indefinite LQR weights, TOML files nested too deeply or with huge arrays, malformed API
arguments, symbolic-link loops.  The command-line side of the same cases is in ``test_cli.py``.
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import pytest

from spinlin.analysis import saturation as sat
from spinlin.analysis.batch import pipeline as batch
from spinlin.analysis.controllability import (
    analyze,
    distance_to_uncontrollability,
    pbh,
    reduced_tests,
)
from spinlin.analysis.estimation import kalman_gain, measured_states
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.linearize import (
    HOVER_RESIDUAL_TOL,
    discretize,
    hover_residual,
    linearize,
    max_sample_time,
)
from spinlin.analysis.lqr import (
    WEIGHT_TOL,
    design_lqr,
    design_model,
    lqr_for_vehicle,
    zhang_costs,
)
from spinlin.analysis.saturation import NoiseModel, noise_bounds, saturation_analysis
from spinlin.errors import (
    InfeasibleHover,
    InputError,
    NoHoverSolution,
    UnknownVehicleError,
    VehicleValidationError,
    short_repr,
)
from spinlin.model.catalogue import CATALOGUE, bernardes2023, get_vehicle, monospinner
from spinlin.model.vehicle import (
    dump_toml,
    load_toml,
    vehicle_from_dict,
    vehicle_to_dict,
)


def _input_error(exc_info, field, *needles):
    """An InputError (ValueError) naming ``field`` whose one-line message contains every needle."""
    err = exc_info.value
    assert isinstance(err, InputError) and isinstance(err, ValueError)
    assert err.field == field
    msg = str(err)
    assert "\n" not in msg and f"{field!r}" in msg, msg
    for n in needles:
        assert n in msg, msg
    return msg


# ---------------------------------------------------------------------------- infeasible hover
@pytest.mark.parametrize("changes,needles", [
    ({"f_max": 1.0}, ["f_bar = 2.11897 N > f_max = 1 N", "211.9 % of f_max"]),  # hover needs 2.12 N
    ({"mass": 16.0}, ["f_bar = 162.998 N > f_max = 2.82667 N"]),
    ({"f_min": 2.5, "f_max": 5.0}, ["f_bar = 2.11897 N < f_min = 2.5 N"]),
])
def test_infeasible_hover_refused(mono, changes, needles):
    v = mono.replace(**changes)
    for call in (lambda: solve_hover(v), lambda: lqr_for_vehicle(v), lambda: lqr_for_vehicle(v, dt=1e-3),
                 lambda: saturation_analysis(v), lambda: linearize(v)):
        with pytest.raises(InfeasibleHover) as ei:
            call()
        assert isinstance(ei.value, NoHoverSolution) and isinstance(ei.value, ValueError)
        msg = str(ei.value)
        assert msg.startswith("no feasible relaxed hover: monospinner: ")
        for n in needles:
            assert n in msg, msg
    # the hover itself exists: check_limits=False returns it (the design maps mark such points themselves)
    h = solve_hover(v, check_limits=False)
    assert ei.value.thrust == h.thrust and ei.value.f_max == v.f_max
    assert not (v.f_min <= h.thrust <= v.f_max)


def test_feasible_hover_at_the_limits(mono, mono_hover):
    # f_bar = f_max (and = f_min) is feasible: the check is f_min <= f_bar <= f_max
    f = mono_hover.thrust
    assert solve_hover(mono.replace(f_max=f)).thrust == f
    assert solve_hover(mono.replace(f_min=f, f_max=2 * f)).thrust == f
    with pytest.raises(InfeasibleHover):
        solve_hover(mono.replace(f_max=f * (1 - 1e-12)))


def test_all_solutions_lists_infeasible_branches_unless_none_is_feasible(mono, mono_hover):
    # SPEC §3: every physical solution is listed (the high-thrust branch exceeds f_max) ...
    sols = solve_hover(mono, all_solutions=True)
    assert len(sols) >= 2 and sols[0].thrust <= mono.f_max < sols[-1].thrust
    # ... but a vehicle none of whose hovers is flyable is refused
    with pytest.raises(InfeasibleHover, match="f_max = 1 N"):
        solve_hover(mono.replace(f_max=1.0), all_solutions=True)
    assert len(solve_hover(mono.replace(f_max=1.0), all_solutions=True, check_limits=False)) == len(sols)


def test_given_infeasible_hover_is_used_as_given(mono):
    # the design maps pass hovers with f_bar > f_max on purpose (Fig. 6: log10 P ~ 0): not refused again
    v = mono.replace(f_max=1.5)
    h = solve_hover(v, check_limits=False)
    r = saturation_analysis(v, hover=h)
    assert r.log10_p > -1e-3  # saturated nearly every step


def test_design_batch_flags_infeasible_members(mono):
    vs = [mono, mono.replace(f_max=1.0)]
    d = batch.design_batch(vs)
    assert d.feasible.tolist() == [True, False] and d.ok.tolist() == [True, False]
    assert np.all(np.isfinite(d.K[0])) and np.all(np.isnan(d.K[1]))
    assert np.isfinite(d.hovers.thrust[1])  # the hover is kept, only not designed on
    d2 = batch.design_batch(vs, check_limits=False)
    assert d2.ok.tolist() == [True, True]
    np.testing.assert_allclose(d2.K[1], d.K[0], rtol=1e-12, atol=0)  # f_max does not enter the LQR
    np.testing.assert_array_equal(d.K[0], d2.K[0])


# ---------------------------------------------------------------------------- linearize at a non-equilibrium
def test_hover_residual_of_solved_hovers_is_rounding():
    for name, factory in CATALOGUE.items():
        v = factory()
        res, _ = hover_residual(v, solve_hover(v))
        assert res <= 1e-12, (name, res)


@pytest.mark.parametrize("change,worst", [
    (lambda h: {"omega_B": h.omega_B * 1.001}, "|omega_B - omega_bar z_C| / omega_bar"),
    (lambda h: {"thrust": h.thrust * 1.001}, "d v/dt / g"),
    (lambda h: {"omega_bar": h.omega_bar * 1.001, "omega_B": h.omega_B * 1.001}, "d omega/dt / omega_bar^2"),
])
def test_linearize_refuses_perturbed_hover(mono, mono_hover, change, worst):
    bad = dataclasses.replace(mono_hover, **change(mono_hover))
    res, which = hover_residual(mono, bad)
    assert which == worst and 1e-4 < res < 1e-2
    with pytest.raises(InputError) as ei:
        linearize(mono, bad)
    _input_error(ei, "hover", "not an equilibrium of vehicle 'monospinner'", f"{worst} = {res:.3g}",
                 f"> tolerance {HOVER_RESIDUAL_TOL:g}")
    with pytest.raises(InputError):
        lqr_for_vehicle(mono, hover=bad)
    with pytest.raises(InputError):
        saturation_analysis(mono, hover=bad)


def test_linearize_refuses_hover_of_another_vehicle(mono, mono_hover, bern, bern_hover):
    for v, h in ((mono, bern_hover), (bern, mono_hover), (mono.replace(mass=mono.mass * 1.01), mono_hover)):
        with pytest.raises(InputError) as ei:
            linearize(v, h)
        _input_error(ei, "hover", f"HoverSolution of {h.vehicle_name!r}", "relative residual")
    assert linearize(mono, mono_hover).A.shape == (12, 12)  # its own hover passes


def test_linearize_argument_types(mono, mono_hover):
    with pytest.raises(InputError) as ei:
        linearize(mono, "hover")
    _input_error(ei, "hover", "must be a HoverSolution")
    with pytest.raises(InputError) as ei:
        linearize("monospinner")
    _input_error(ei, "vehicle", "must be a spinlin.model.vehicle.Vehicle")
    for h in (0.0, -1e-30, 1e-3, float("nan"), "1e-30"):
        with pytest.raises(InputError) as ei:
            linearize(mono, mono_hover, h=h)
        _input_error(ei, "h", "(0, 1e-6]")
    with pytest.raises(InputError) as ei:
        linearize(mono, dataclasses.replace(mono_hover, R_CB=2 * mono_hover.R_CB))
    _input_error(ei, "hover", "rotation matrix")


# ---------------------------------------------------------------------------- sample time
def test_discretize_refuses_sample_time_beyond_nyquist(mono, mono_hover):
    model = linearize(mono, mono_hover)
    dt_max = max_sample_time(model.A)
    rho = max(abs(np.linalg.eigvals(model.A)))
    assert dt_max == pytest.approx(math.pi / rho) and rho == pytest.approx(mono_hover.omega_bar, rel=1e-9)
    assert discretize(model, 0.99 * dt_max).dt == 0.99 * dt_max
    for dt in (1.01 * dt_max, 1.0, 1e300):
        with pytest.raises(InputError) as ei:
            discretize(model, dt)
        _input_error(ei, "dt", f"<= pi / max|lambda(A)| = {dt_max:.4g} s", f"|lambda| = {rho:.4g} 1/s")
    for dt in (0.0, -1e-3, float("nan"), float("inf"), "1e-3", None, True):
        with pytest.raises(InputError) as ei:
            discretize(model, dt)
        _input_error(ei, "dt", "finite number > 0 s")
    with pytest.raises(InputError) as ei:
        discretize(discretize(model, 1e-3), 1e-3)
    _input_error(ei, "model", "already discrete")
    with pytest.raises(InputError) as ei:
        discretize(model.A, 1e-3)
    _input_error(ei, "model", "LinearModel")


def test_dt_checked_in_the_pipeline(mono):
    with pytest.raises(InputError) as ei:
        lqr_for_vehicle(mono, dt=1e300)
    _input_error(ei, "dt", "Nyquist")
    with pytest.raises(InputError) as ei:
        saturation_analysis(mono, dt=1e300)
    _input_error(ei, "dt", "Nyquist")
    with pytest.raises(InputError) as ei:
        saturation_analysis(mono, dt="1e-3")
    _input_error(ei, "dt")


# ---------------------------------------------------------------------------- noise sigmas
@pytest.mark.parametrize("field,value", [
    ("sigma_actuator", 1000.0), ("sigma_actuator", 1e-300), ("sigma_position", 1e8), ("sigma_position", 1e-300),
    ("sigma_position", 1e-7), ("sigma_attitude", 2.0), ("sigma_rates", 1e5), ("sigma_motor", 1e-12),
])
def test_saturation_refuses_sigmas_out_of_range(mono, mono_hover, field, value):
    lo, hi, _ = noise_bounds(mono, mono_hover)[field]
    assert not lo <= value <= hi
    with pytest.raises(InputError) as ei:
        saturation_analysis(mono, NoiseModel(**{field: value}), hover=mono_hover)
    _input_error(ei, field, f"[{lo:.4g}, {hi:.4g}]", "at most", "at least")


@pytest.mark.parametrize("maker", [monospinner, bernardes2023])
def test_saturation_accepts_sigmas_at_the_bounds(maker):
    # the bounds are inside the numerically solvable range (control.dlqe fails ~1e-9 of the scale down)
    v = maker()
    h = solve_hover(v)
    for field, (lo, hi, _) in noise_bounds(v, h).items():
        if field == "sigma_motor" and v.kind != "fixed-axis":
            continue
        for value in (lo, hi):
            r = saturation_analysis(v, NoiseModel(**{field: value}), hover=h)
            assert np.isfinite(r.log_p) and np.all(np.isfinite(r.P_ext)), (field, value)


def test_saturation_bounds_follow_the_hover(mono, mono_hover):
    b = noise_bounds(mono, mono_hover)
    assert b["sigma_actuator"][:2] == pytest.approx((1e-6 * mono_hover.thrust, mono_hover.thrust))
    assert b["sigma_rates"][:2] == pytest.approx((1e-6 * mono_hover.omega_bar, mono_hover.omega_bar))
    assert b["sigma_attitude"][:2] == (1e-6, 1.0) and b["sigma_position"][:2] == (1e-6, 1e3)
    d = NoiseModel()
    assert all(lo < getattr(d, k) < hi for k, (lo, hi, _) in b.items())  # the SPEC §5 defaults are inside


def test_saturation_numerical_failure_names_the_noise(mono, mono_hover, monkeypatch):
    def failing(*a, **k):
        raise np.linalg.LinAlgError("Failed to find a finite solution.")

    monkeypatch.setattr(sat, "kalman_gain", failing)
    with pytest.raises(InputError) as ei:
        saturation_analysis(mono, hover=mono_hover)
    _input_error(ei, "noise", "sigma_actuator", "Kalman filter (49) has no finite numerical solution")
    assert isinstance(ei.value.__cause__, np.linalg.LinAlgError)


def test_saturation_argument_types(mono, mono_hover):
    with pytest.raises(InputError) as ei:
        saturation_analysis(mono, {"sigma_actuator": 0.1})
    _input_error(ei, "noise", "NoiseModel")
    with pytest.raises(InputError) as ei:
        saturation_analysis("monospinner")
    _input_error(ei, "vehicle")


def test_kalman_gain_arguments(mono, mono_hover):
    md = discretize(design_model(mono, mono_hover), 1e-3)
    meas = measured_states(md)
    sig = np.full(len(meas), 0.01)
    for args, field in [((design_model(mono, mono_hover), sig, 0.1, meas), "model_d"),
                        ((md, sig[:-1], 0.1, meas), "meas_sigma"), ((md, -sig, 0.1, meas), "meas_sigma"),
                        ((md, np.r_[sig[:-1], np.nan], 0.1, meas), "meas_sigma"),
                        ((md, np.r_[sig[:-1], np.inf], 0.1, meas), "meas_sigma"),
                        ((md, sig, 0.0, meas), "act_sigma"), ((md, sig, np.nan, meas), "act_sigma"),
                        ((md, sig, 0.1, ("s_x", "nope")), "meas_states")]:
        with pytest.raises(InputError) as ei:
            kalman_gain(*args)
        _input_error(ei, field)


# ---------------------------------------------------------------------------- LQR weights
@pytest.fixture(scope="module")
def design_model_mono():
    v = monospinner()
    return design_model(v, solve_hover(v))


@pytest.mark.parametrize("which,make,needles", [
    ("Q", lambda Q, R: (Q - 2 * np.eye(len(Q)) * (np.arange(len(Q)) == 0), R),  # Q[0, 0] = 1 - 2
     ["must be positive semidefinite: min eigenvalue -1 < -tolerance 1e-10 |Q|_2 = -1e-09"]),
    ("R", lambda Q, R: (Q, -R), ["must be positive definite: min eigenvalue -1 <= tolerance 1e-10 |R|_2 = 1e-10"]),
    ("R", lambda Q, R: (Q, 0 * R), ["must be positive definite: min eigenvalue", "<= tolerance"]),
    ("Q", lambda Q, R: (Q + np.triu(np.ones_like(Q), 1), R), ["must be symmetric"]),
    ("Q", lambda Q, R: (Q[:-1, :-1], R), ["must have shape (12, 12), got (11, 11)"]),
    ("R", lambda Q, R: (Q, np.eye(2)), ["must have shape (1, 1), got (2, 2)"]),
    ("Q", lambda Q, R: (np.where(Q > 0, np.nan, Q), R), ["must be finite"]),
    ("R", lambda Q, R: (Q, "one"), ["must be a real (1, 1) matrix"]),
])
def test_design_lqr_refuses_bad_weights(design_model_mono, which, make, needles):
    Q, R = make(*zhang_costs(design_model_mono))
    with pytest.raises(InputError) as ei:
        design_lqr(design_model_mono, Q, R)
    _input_error(ei, which, *needles)
    md = discretize(design_model_mono, 1e-3)
    with pytest.raises(InputError):
        design_lqr(md, *make(*zhang_costs(md)))


def test_design_lqr_tolerances_relative_to_the_norm(design_model_mono):
    Q, R = zhang_costs(design_model_mono)
    iv = design_model_mono.index("v_x")  # a state with weight 0
    K = design_lqr(design_model_mono, Q, R).K
    for scale in (1e-6, 1.0, 1e6):  # the tolerances scale with |Q|_2: the verdicts do not depend on units
        Qs, nQ = scale * Q, scale * np.linalg.norm(Q, 2)
        # rounding-level defects (0.1 of the tolerance) pass and leave the gain unchanged ...
        Q2 = Qs.copy()
        Q2[0, iv] += 0.1 * WEIGHT_TOL * nQ  # asymmetry
        Q2[iv, iv] = -0.1 * WEIGHT_TOL * nQ  # negative eigenvalue
        np.testing.assert_allclose(design_lqr(design_model_mono, Q2, scale * R).K, K, rtol=1e-6, atol=1e-9)
        # ... ten times the tolerance is refused, the message giving the eigenvalue against the tolerance
        Q3 = Qs.copy()
        Q3[iv, iv] = -10 * WEIGHT_TOL * nQ
        with pytest.raises(InputError) as ei:
            design_lqr(design_model_mono, Q3, scale * R)
        _input_error(ei, "Q", f"min eigenvalue {-10 * WEIGHT_TOL * nQ:.6g} < -tolerance")
        Q4 = Qs.copy()
        Q4[0, iv] += 10 * WEIGHT_TOL * nQ
        with pytest.raises(InputError, match="must be symmetric"):
            design_lqr(design_model_mono, Q4, scale * R)
    with pytest.raises(InputError) as ei:
        design_lqr("model")
    _input_error(ei, "model", "LinearModel")


# ---------------------------------------------------------------------------- TOML files
def test_deeply_nested_toml_refused(tmp_path):
    p = tmp_path / "deep.toml"
    p.write_text("K_d = " + "[" * 2000 + "]" * 2000 + "\n")  # 8 KB, 2000 levels
    assert p.stat().st_size < 9000
    with pytest.raises(VehicleValidationError) as ei:
        load_toml(p)
    _input_error(ei, "<toml>", "nested too deeply")
    with pytest.raises(VehicleValidationError, match="nested too deeply"):
        get_vehicle(str(p))


def test_huge_toml_array_gives_a_short_message(tmp_path):
    # the 2-million-element array (a 10 MB message before); parsing 10 MB of TOML takes ~20 s,
    # so the file case uses 100 000 elements and the 2 million go through the same vehicle_from_dict
    good = dump_toml(monospinner())
    p = tmp_path / "huge.toml"
    p.write_text(good.replace("K_d = [8.3e-05, 9.4e-05, 6.7e-05]", "K_d = [" + "1.0, " * 100_000 + "1.0]"))
    with pytest.raises(VehicleValidationError) as ei:
        load_toml(p)
    msg = _input_error(ei, "K_d", "must have shape (3,), got (100001,)", "[1.0, 1.0, ")
    assert len(msg) < 400
    d = vehicle_to_dict(monospinner())
    d["inertia"] = [[1.0] * 2_000_000] * 3
    with pytest.raises(VehicleValidationError) as ei:
        vehicle_from_dict(d)
    assert len(_input_error(ei, "inertia", "got (3, 2000000)")) < 400


def test_sources_must_be_text(mono):
    with pytest.raises(VehicleValidationError) as ei:
        mono.replace(sources={"mass": 0.208})
    _input_error(ei, "sources.mass", "must be a string")


def test_short_repr_is_bounded_and_one_line():
    deep: list = []
    x = deep
    for _ in range(2000):
        x.append([])
        x = x[0]
    assert short_repr(deep) == "[[[[[...]]]]]"
    assert len(short_repr([1.0] * 2_000_000)) < 200 and len(short_repr("x" * 10_000)) <= 200
    assert short_repr(np.eye(3)).count("\n") == 0
    assert short_repr([[1e-3, 2.0], [3.0, 4.0]]) == repr([[1e-3, 2.0], [3.0, 4.0]])  # small values: repr
    assert len(str(InputError("k" * 10_000, 1.0, "r"))) < 300


# ---------------------------------------------------------------------------- API argument checks
@pytest.mark.parametrize("kw,field,needle", [
    ({"guess": [1.0, 2.0]}, "guess", "shape (3,)"),
    ({"guess": [np.nan, 0.0, 30.0]}, "guess", "finite and non-zero"),
    ({"guess": [0.0, 0.0, 0.0]}, "guess", "finite and non-zero"),
    ({"guess": "fast"}, "guess", "3 body rates"),
    ({"tol": 0.0}, "tol", "finite number > 0"),
    ({"tol": float("nan")}, "tol", "finite number > 0"),
    ({"tol": "1e-10"}, "tol", "finite number > 0"),
    ({"n_starts": 0}, "n_starts", "integer >= 1"),
    ({"n_starts": 2.5}, "n_starts", "integer >= 1"),
    ({"n_starts": True}, "n_starts", "integer >= 1"),
    ({"check_limits": "yes"}, "check_limits", "True or False"),
])
def test_solve_hover_arguments(mono, kw, field, needle):
    with pytest.raises(InputError) as ei:
        solve_hover(mono, **kw)
    _input_error(ei, field, needle)


def test_solve_hover_vehicle_type():
    for bad in ("x", None, 3.0):
        with pytest.raises(InputError) as ei:
            solve_hover(bad)
        _input_error(ei, "vehicle", "Vehicle")
    assert solve_hover(monospinner(), n_starts=1, all_solutions=True)  # n_starts = 1 is valid


@pytest.mark.parametrize("A,B,field,needle", [
    (np.zeros((0, 0)), np.zeros((0, 1)), "A", "non-empty square"),
    (np.zeros((2, 3)), np.zeros((2, 1)), "A", "non-empty square"),
    ([1.0, 2.0], [1.0, 2.0], "A", "non-empty square"),
    (np.eye(2), np.zeros((2, 0)), "B", "m >= 1"),
    (np.eye(2), np.zeros((3, 1)), "B", "(2, m)"),
    (np.diag([1.0, np.nan]), np.ones(2), "A", "must be finite"),
    (np.eye(2), np.array([1.0, np.inf]), "B", "must be finite"),
    ("A", np.ones(2), "A", "real matrix"),
])
def test_pbh_refuses_malformed_pairs(A, B, field, needle):
    with pytest.raises(InputError) as ei:
        pbh(A, B)
    _input_error(ei, field, needle)
    if np.ndim(A) == 2 and np.size(A) and np.shape(A)[0] == np.shape(A)[1]:
        with pytest.raises(InputError):
            distance_to_uncontrollability(A, B)


@pytest.mark.parametrize("kw,field", [
    ({"tol": 0.0}, "tol"), ({"tol": -1e-9}, "tol"), ({"tol": 1.0}, "tol"), ({"tol": float("nan")}, "tol"),
    ({"tol": "1e-9"}, "tol"), ({"stab_tol": -1.0}, "stab_tol"), ({"cluster_tol": float("inf")}, "cluster_tol"),
    ({"stab_tol": 1.0, "discrete": True}, "stab_tol"), ({"discrete": "no"}, "discrete"),
])
def test_pbh_tolerances(kw, field):
    A, B = np.array([[0.0, 1.0], [-1.0, 0.0]]), np.array([0.0, 1.0])
    with pytest.raises(InputError) as ei:
        pbh(A, B, **kw)
    _input_error(ei, field)
    assert pbh(A, B).controllable  # the defaults pass


def test_model_arguments_of_analyze_and_reduced_tests(mono, mono_hover):
    for f in (analyze, reduced_tests):
        with pytest.raises(InputError) as ei:
            f((np.eye(2), np.ones(2)))
        _input_error(ei, "model", "LinearModel")
    with pytest.raises(InputError) as ei:
        reduced_tests(linearize(mono, mono_hover, reduced=True, motor=True))
    _input_error(ei, "model", "single-input model without motor state")


# ---------------------------------------------------------------------------- vehicle paths
@pytest.mark.skipif(not hasattr(os, "symlink"), reason="needs symbolic links")
def test_symlink_loop_and_broken_link(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    os.symlink(b, a)
    os.symlink(a, b)
    with pytest.raises(UnknownVehicleError) as ei:
        get_vehicle(str(a))
    assert "symbolic link loop" in str(ei.value) and "does not exist" not in str(ei.value)
    loop = tmp_path / "loop"  # no .toml suffix: still recognised as a path
    os.symlink(loop, loop)
    with pytest.raises(UnknownVehicleError, match="symbolic link loop"):
        get_vehicle(str(loop))
    broken = tmp_path / "broken.toml"
    os.symlink(tmp_path / "gone.toml", broken)
    with pytest.raises(UnknownVehicleError, match="broken symbolic link .*gone.toml"):
        get_vehicle(str(broken))
    with pytest.raises(UnknownVehicleError, match="is not a file"):
        get_vehicle(str(tmp_path) + "/")
    with pytest.raises(UnknownVehicleError, match="catalogue name or a path"):
        get_vehicle(3)
