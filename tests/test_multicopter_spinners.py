"""Spinners in closed loop (issue #13 "Done when": the spinners and the open-loop-unstable bispinner go through
hover -> (27) -> PBH -> LQR -> simulation; spinlin.studies.multicopter_spinners)."""

import math

import numpy as np
import pytest
from multicopter_helpers import catalogue_hover

from spinlin.analysis.multicopter_attitude import attitude_model
from spinlin.errors import InputError
from spinlin.model.multicopter_catalogue import QUAD_PROPELLER
from spinlin.model.vehicle import GRAVITY
from spinlin.sim.multicopter_sim import Flight, MulticopterSim, hover_controller, hover_state
from spinlin.studies.multicopter_spinners import open_loop_growth, primary_axis_tilt, spinner_flights, tilted_state


def test_bispinner_open_loop_growth_is_the_unstable_eigenvalue_of_27():
    # SPEC-multicopter §7 / issue #13: the bispinner is open-loop unstable.  The nonlinear plant (sim) and (27)
    # (complex-step Jacobians of model.multicopter_dynamics) are separate code: the fitted growth rate of
    # |omega - omega_bar| from a 1e-4 rad/s roll kick must be (27)'s positive real eigenvalue to 0.5 %.
    v, h = catalogue_hover("bispinner")
    lam = np.linalg.eigvals(attitude_model(v, h).A)
    top = float(np.max(lam.real))
    assert top > 10.0  # 33.8 1/s; the next largest real part is -1.26 (alpha3)
    x0 = tilted_state(hover_state(v, h), 1.0, 0.0, 1e-4)
    run = MulticopterSim([Flight(plant=[(0.0, v)], control=[(0.0, None)], x0=x0)], dt=0.005).run(0.3, record_every=1)
    g = open_loop_growth(run.t, np.linalg.norm(run.rates[0] - h.omega_B, axis=-1))
    assert g["points"] >= 10
    assert g["rate"] == pytest.approx(top, rel=5e-3)
    # the other spinners: no eigenvalue of (27) in the right half plane (largest real part 0: the eta pair at +-j a3)
    for name in ("quadspinner", "trispinner"):
        vv, hh = catalogue_hover(name)
        ev = np.linalg.eigvals(attitude_model(vv, hh).A)
        assert np.max(ev.real) <= 1e-9 * np.max(np.abs(ev))


def test_bispinner_closed_loop_smoke():
    # issue #13: the LQR on (27) stabilises the open-loop-unstable bispinner; 10 deg tilt, no offset, 1 s: the tilt is
    # below 1 deg, p and q within 0.06 rad/s and r within 0.15 rad/s of omega_bar (the tilt modes decay at >= 11 1/s,
    # alpha3 at 1.26 1/s: 0.07 rad/s are left of r); open loop the same start leaves the hover (tilt > 30 deg)
    v, h = catalogue_hover("bispinner")
    mode = hover_controller(v, h)
    x0 = tilted_state(hover_state(v, h), 10.0, 0.0, 1e-4)
    fl = [Flight(plant=[(0.0, v)], control=[(0.0, mode)], x0=x0), Flight(plant=[(0.0, v)], control=[(0.0, None)], x0=x0)]
    run = MulticopterSim(fl, dt=0.005).run(1.0, record_every=20)
    tilt = primary_axis_tilt(run.x[:, :, 6:10], h.n)
    assert tilt[0, 0] == pytest.approx(10.0, abs=1e-9)
    assert tilt[0, -1] < 1.0
    dev = run.rates[0, -1] - h.omega_B
    assert np.linalg.norm(dev[:2]) < 0.06 and abs(dev[2]) < 0.15
    assert run.diverged[1] or np.nanmax(tilt[1]) > 30.0


def test_tilted_state_rotates_about_horizontal_axis():
    # the tilt is a rotation about x_E: n^E = (0, -sin a, cos a) for n = z_B and the hover attitude C = B, yaw 0
    v, h = catalogue_hover("quadspinner")
    x = tilted_state(hover_state(v, h), 20.0, 0.5, 0.1)
    assert primary_axis_tilt(x[6:10], h.n) == pytest.approx(20.0, abs=1e-12)
    assert x[0] == pytest.approx(0.5) and x[10] == pytest.approx(h.omega_B[0] + 0.1)
    with pytest.raises(InputError):
        tilted_state(x, math.nan)


@pytest.mark.slow
def test_spinner_flights_default_size():
    # issue #13: from a 0.5 m offset and tilts 10-30 deg over 6 s.  Settled spin against the closed form of the
    # symmetric spinner hover ((15), (17) z-row: N kappa_tau w^2 = K_zz r^2, N kappa_f w^2 = m g ->
    # r = sqrt(kappa_tau m g / (kappa_f K_zz))), independent of the hover solver, to 1e-4 relative.
    sp = spinner_flights((10.0, 20.0), T=6.0)
    for name in ("quadspinner", "trispinner", "bispinner"):
        v, _ = catalogue_hover(name)
        r = math.sqrt(QUAD_PROPELLER["kappa_tau"] * v.mass * GRAVITY / (QUAD_PROPELLER["kappa_f"] * v.K_d[2, 2]))
        fl = sp["vehicles"][name]["flights"]
        assert fl[0]["recovered"], name
        assert fl[0]["final_spin"][0] == pytest.approx(r, rel=1e-4) and fl[0]["final_spin"][1] == pytest.approx(r, rel=1e-4)
        assert fl[0]["final_error"] < 0.01
    # regression of the report's finding (issue #13 report): the quad- and trispinner also recover from 20 deg, the
    # bispinner (one input) does not; it saturates its thrusts for most of the flight
    assert sp["vehicles"]["quadspinner"]["flights"][1]["recovered"]
    assert sp["vehicles"]["trispinner"]["flights"][1]["recovered"]
    lost = sp["vehicles"]["bispinner"]["flights"][1]
    assert not lost["recovered"] and lost["time_at_thrust_limit"] > 3.0
