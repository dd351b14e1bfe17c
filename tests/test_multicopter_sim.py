"""Nonlinear failsafe simulation of Mueller2016 Sec. 5.4 (spinlin.sim.multicopter_sim; issue #13).

Expected values come from SPEC-multicopter (§5.2, §8.5, §10), not from the code under test.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from spinlin.errors import InputError
from spinlin.model.multicopter_catalogue import quadrotor
from spinlin.sim.multicopter_sim import (Flight, MulticopterSim, failsafe_flight, hover_controller, hover_state,
                                         rate_components)

#: SPEC-multicopter §8.5 / §10: single failure ||omega_bar|| = 19.86 rad/s (the simulated 19.9 of Sec. 5.4);
#: rate in the propeller plane |(p, q)| = 4.28 (§10; the experiment's 4.1, §5.2); hover radius 5.5 mm (§8.5).
SPIN_FAIL4, PQ_FAIL4, RADIUS_FAIL4 = 19.86, 4.28, 5.5e-3
#: SPEC-multicopter §10: two opposing failed, omega_bar = (0, 0, 24.52) rad/s.
SPIN_FAIL24 = 24.52


@pytest.fixture(scope="module")
def modes():
    """Nominal (conventional omega_bar = 0) and failed-vehicle cascade modes, computed once (~2 s)."""
    return {"nominal": hover_controller(quadrotor(), rule="conventional"),
            "fail4": hover_controller(quadrotor(failed=(4,))),
            "fail24": hover_controller(quadrotor(failed=(2, 4)))}


def _open_loop(modes, keys, dt=0.002):
    flights = [Flight(plant=[(0.0, modes[k].vehicle)], control=[(0.0, None)],
                      x0=hover_state(modes[k].vehicle, modes[k].hover)) for k in keys]
    return MulticopterSim(flights, dt=dt)


def test_hover_is_relative_equilibrium_of_plant(modes):
    # brief #13 item 4, SPEC-multicopter §3.1: rates and body speeds constant, revolution-averaged position
    # stationary, circle radius (19) = 5.5 mm for the single failure (§8.5)
    keys = ("nominal", "fail4", "fail24")
    run = _open_loop(modes, keys).run(1.0, record_every=1)
    assert not run.diverged.any()
    for b, k in enumerate(keys):
        assert np.max(np.abs(run.rates[b] - run.rates[b, :1])) < 1e-9, k
        assert np.max(np.abs(run.speeds[b] - run.speeds[b, :1])) < 1e-9, k
        a3 = abs(modes[k].alpha3)
        if a3 > 0:
            rev = int(round(2 * np.pi / a3 / run.dt))
            first, last = run.position[b, :rev].mean(axis=0), run.position[b, -rev:].mean(axis=0)
            # the average over one step-quantised revolution is exact up to O(dt / T) of the radius
            assert np.linalg.norm(last - first) < 1e-9 + 2e-2 * 6e-3, k
        else:
            assert np.max(np.abs(run.position[b])) < 1e-9, k
    radius = np.linalg.norm(run.position[1, :, :2], axis=-1)
    assert radius == pytest.approx(RADIUS_FAIL4, abs=0.1e-3)            # §8.5: 5.5 mm
    assert np.ptp(radius) < 1e-8                                        # RK4 error on the circle (~1e-9)
    assert np.max(np.abs(run.position[:, :, 2])) < 1e-9                 # (16): vertical thrust = weight


def test_closed_loop_hover_is_equilibrium(modes):
    # the cascade's revolution-averaged outer loop sees xi = 0 at the hover (SPEC-multicopter (20)-(24))
    m = modes["fail4"]
    x0 = hover_state(m.vehicle, m.hover)
    run = MulticopterSim([Flight(plant=[(0.0, m.vehicle)], control=[(0.0, m)], x0=x0)], dt=0.002).run(0.4)
    # exact at t = 0 (derivative ~1e-14); the RK4 stages leave the circle by O(dt^2) and the stiff loop (gain / 15 ms)
    # turns that into a drift of 5.4e-8 rad/s at dt = 2 ms that falls as dt^4 (9.0e-7, 5.4e-8, 3.3e-9 at 4, 2, 1 ms)
    assert np.max(np.abs(run.rates[0] - m.hover.omega_B)) < 1e-7


def test_rk4_matches_solve_ivp(modes):
    # cross-check of the fixed-step integration (brief #13 item 1) on a perturbed closed-loop transient
    m = modes["fail4"]
    x0 = hover_state(m.vehicle, m.hover)
    x0[10:13] += (0.5, -0.3, -1.0)
    x0[3:6] += (0.2, 0.0, -0.1)
    sim = MulticopterSim([Flight(plant=[(0.0, m.vehicle)], control=[(0.0, m)], x0=x0)], dt=0.001)
    run = sim.run(0.3, record_every=300)
    ref = solve_ivp(lambda t, x: sim.derivative(0.0, x[None])[0], (0.0, 0.3), x0, method="DOP853",
                    rtol=1e-11, atol=1e-11)
    xr, xs = run.x[0, -1], ref.y[:, -1]
    xs = xs.copy()
    xs[6:10] /= np.linalg.norm(xs[6:10])
    assert np.max(np.abs(xr[10:13] - xs[10:13])) < 1e-6          # rad/s
    assert np.max(np.abs(xr[13:] - xs[13:])) < 1e-5              # rad/s on ~600 rad/s
    assert np.max(np.abs(xr[:3] - xs[:3])) < 1e-8                # m


def _settled(run, b, mode, t_from):
    i = run.t >= t_from - 1e-12
    along, _ = rate_components(run, mode.hover.n)
    pq = np.linalg.norm(run.rates[b, i, :2], axis=-1)
    return along[b, i], pq, np.linalg.norm(run.position[b, i], axis=-1)


def test_failsafe_recovers_default_size(modes):
    # Mueller2016 Sec. 5.4 in simulation (brief #13 item 3), coarse smoke size: dt = 5 ms (RK4; the 2 ms run of
    # the slow test agrees to 3 digits), detection delay 50 ms, 8 s
    fl = [failsafe_flight((4,), nominal=modes["nominal"], failed_mode=modes["fail4"], delay=0.05),
          failsafe_flight((2, 4), nominal=modes["nominal"], failed_mode=modes["fail24"], delay=0.05)]
    run = MulticopterSim(fl, dt=0.005).run(8.0, record_every=2)
    assert not run.diverged.any()
    # position error bounded during the transient (largest about 2.0 m for one failure, 0.1 m for two)
    assert np.max(np.linalg.norm(run.position[0], axis=-1)) < 3.0
    assert np.max(np.linalg.norm(run.position[1], axis=-1)) < 0.3
    along, pq, err = _settled(run, 0, modes["fail4"], 7.0)
    assert np.all(np.abs(along - SPIN_FAIL4) < 0.02 * SPIN_FAIL4)      # §8.5: 19.86 rad/s about n, 2 %
    assert np.all(np.abs(pq - PQ_FAIL4) < 0.3)                         # §5.2 / §10: 4.1-4.3 rad/s
    assert np.all(err < 0.1)
    along, pq, err = _settled(run, 1, modes["fail24"], 7.0)
    assert np.all(np.abs(along - SPIN_FAIL24) < 0.01 * SPIN_FAIL24)    # §10: 24.52 rad/s
    assert np.all(pq < 1e-6)                                           # §5.3 (59): p = q = 0
    assert np.all(err < 0.02)


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.0, 0.05])
def test_failsafe_recovers_10s(modes, delay):
    # brief #13 item 3 at the brief's size: 10 s, dt = 2 ms, detection delay 0 and 50 ms
    fl = [failsafe_flight((4,), nominal=modes["nominal"], failed_mode=modes["fail4"], delay=delay),
          failsafe_flight((2, 4), nominal=modes["nominal"], failed_mode=modes["fail24"], delay=delay)]
    run = MulticopterSim(fl, dt=0.002).run(10.0, record_every=5)
    assert not run.diverged.any()
    along, pq, err = _settled(run, 0, modes["fail4"], 9.0)
    assert np.all(np.abs(along - SPIN_FAIL4) < 0.005 * SPIN_FAIL4)     # §8.5: 19.86 rad/s
    assert np.all(np.abs(pq - PQ_FAIL4) < 0.05)                        # §10: 4.28 rad/s
    assert np.all(err < 0.02)
    along, pq, err = _settled(run, 1, modes["fail24"], 9.0)
    assert np.all(np.abs(along - SPIN_FAIL24) < 0.002 * SPIN_FAIL24)
    assert np.all(err < 1e-3)


def test_bad_input_one_line(modes):
    m = modes["fail4"]
    x0 = hover_state(m.vehicle, m.hover)
    with pytest.raises(InputError, match="multiple of dt"):
        MulticopterSim([Flight(plant=[(0.0, m.vehicle)], control=[(0.0, m), (0.0011, m)], x0=x0)], dt=0.002)
    with pytest.raises(InputError, match="dt"):
        MulticopterSim([Flight(plant=[(0.0, m.vehicle)], control=[(0.0, m)], x0=x0)], dt=0.0)
    with pytest.raises(InputError, match="differ only in failed"):
        MulticopterSim([Flight(plant=[(0.0, m.vehicle), (0.2, m.vehicle.replace(mass=0.6))],
                               control=[(0.0, m)], x0=x0)])
