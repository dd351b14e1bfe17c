"""Tests of the nonlinear model spinlin.model.dynamics (SPEC §2; Zhang2019 (1)-(7), Bernardes2023 (44)-(50))."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from spinlin.model.catalogue import bernardes2023, monospinner
from spinlin.model.dynamics import ModelParams, angular_momentum_E, kinetic_energy, state_derivative
from spinlin.model.state import MOTOR, POSITION, QUATERNION, RATES, VELOCITY
from spinlin.analysis.frames import hover_state, to_cl
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.linearize import linearize

ZERO_G = np.zeros(3)


def _random_states(rng, n, f_range):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.concatenate([rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), q,
                           rng.uniform(-10, 10, (n, 3)) + [0, 0, 20], rng.uniform(*f_range, (n, 1))], axis=1)


def _random_inputs(rng, veh, n):
    if veh.kind == "fixed-axis":
        return rng.uniform(0.5, 1.5, (n, 1)) * veh.weight
    d = rng.normal(size=(n, 3)) * [0.3, 0.3, 0.0] + [0.0, 0.0, 1.0]
    return d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(0.7, 1.3, (n, 1)) * veh.weight


def _rk4(params, x, u, dt, n_steps, g_E, observe=None):
    """Classical fixed-step RK4 on the batched 14-state model (written here, not the product's integrator)."""
    f = lambda y: state_derivative(params, y, u, g_E=g_E)  # noqa: E731
    obs = []
    for k in range(n_steps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if observe is not None:
            obs.append(observe(x, (k + 1) * dt))
    return x, obs


def _dop853(params, x0, u, t_end, g_E):
    """scipy DOP853 (rtol = atol = 1e-12) on a batch of states, flattened for solve_ivp."""
    shape = x0.shape
    rhs = lambda t, y: state_derivative(params, y.reshape(shape), u, g_E=g_E).ravel()  # noqa: E731
    sol = solve_ivp(rhs, (0.0, t_end), x0.ravel(), method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success, sol.message
    return sol.y[:, -1].reshape(shape)


# ----------------------------------------------------------------------------- (a) batch == single
@pytest.mark.parametrize("factory", [monospinner, bernardes2023])
def test_batch_equals_single(factory):
    # Same code path for one state and a leading batch axis (SPEC §2 / dynamics module docstring).
    rng = np.random.default_rng(1)
    veh = factory()
    P = ModelParams.from_vehicle(veh)
    X = _random_states(rng, 16, (0.5 * veh.weight, 1.5 * veh.weight))
    U = _random_inputs(rng, veh, 16)
    batch = state_derivative(P, X, U)
    assert batch.shape == (16, 14)
    single = np.array([state_derivative(P, X[i], U[i]) for i in range(16)])
    scale = np.max(np.abs(single), axis=1, keepdims=True)
    assert np.max(np.abs(batch - single) / scale) <= 1e-15  # tolerance: rounding only
    # 2-D batch shape (4, 4) as well
    batch2 = state_derivative(P, X.reshape(4, 4, 14), U.reshape(4, 4, -1)).reshape(16, 14)
    assert np.max(np.abs(batch2 - single) / scale) <= 1e-15


@pytest.mark.parametrize("factory", [monospinner, bernardes2023])
def test_batch_of_different_vehicles(factory):
    # ModelParams.from_vehicles: a batch of *different* (perturbed) vehicles evaluated at once equals
    # each vehicle evaluated alone (Zhang2019 (1)-(2) per member).
    rng = np.random.default_rng(2)
    base = factory()
    vehicles = []
    lam0, V0 = np.linalg.eigh(base.inertia)
    for _ in range(8):
        A = rng.normal(size=(3, 3)) * 0.05
        Q, _ = np.linalg.qr(np.eye(3) + A)  # turned principal axes
        lam = np.sort(lam0 * (1 + rng.uniform(-0.1, 0.1, 3)))
        lam[2] = min(lam[2], lam[0] + lam[1])  # keep the triangle inequality of a rigid body's moments
        inertia = Q @ V0 @ np.diag(lam) @ V0.T @ Q.T
        inertia = 0.5 * (inertia + inertia.T)
        vehicles.append(base.replace(
            mass=base.mass * rng.uniform(0.8, 1.2), inertia=inertia,
            r_P=base.r_P + rng.normal(size=3) * 0.01, K_d=base.K_d * rng.uniform(0.5, 2.0, 3),
            kappa=base.kappa * rng.uniform(0.8, 1.2), I_Pz=base.I_Pz * rng.uniform(0.5, 2.0)))
    Pb = ModelParams.from_vehicles(vehicles)
    assert Pb.mass.shape == (8,) and Pb.inertia.shape == (8, 3, 3)
    X = _random_states(rng, 8, (0.5 * base.weight, 1.5 * base.weight))
    U = _random_inputs(rng, base, 8)
    batch = state_derivative(Pb, X, U)
    single = np.array([state_derivative(ModelParams.from_vehicle(v), X[i], U[i]) for i, v in enumerate(vehicles)])
    scale = np.max(np.abs(single), axis=1, keepdims=True)
    assert np.max(np.abs(batch - single) / scale) <= 1e-15  # tolerance: rounding only
    # the members really differ (the comparison is not vacuous)
    same_x = np.array([state_derivative(ModelParams.from_vehicle(v), X[0], U[0]) for v in vehicles])
    assert np.ptp(same_x[:, RATES], axis=0).max() > 1e-3 * np.abs(same_x[:, RATES]).max()


def test_from_vehicles_rejects_mixed_options():
    # SPEC §2 (one gyro option per batch) / ModelParams.from_vehicles: string options must be shared
    # across a batch; the ValueError names the field.
    with pytest.raises(ValueError, match="gyro"):
        ModelParams.from_vehicles([monospinner(), monospinner().replace(gyro="off")])


# ----------------------------------------------------------------------------- (b) conservation
# Torque-free, force-free motion (f = 0, K_d = 0, g = 0): Zhang2019 (2) reduces to
# d/dt (R h) = 0 with h = I_B w + I_P w_PE, and the kinetic energy is constant.
#
# Why not "inertial" with the full gyro: with thrust_speed "inertial" (Zhang2019 (3)-(5)) the rotor's
# *inertial* axial rate w_PE . a = -sqrt(f/k_f) is held fixed (here 0), so the rotor turns relative
# to the body at -w . a, which changes as the body tumbles.  The model writes I_P w'_PE ~ I_P w'
# (SPEC §2: the motor acceleration term is neglected), i.e. it uses I_Pz (w' . a) on the left where
# the true d/dt of I_Pz (w_PE . a) is 0: an unmodelled motor torque I_Pz (w' . a) acts and h is not
# conserved (relative drift ~1e-5 over 10 s for the monospinner, far above integration error).
# With "relative" (Bernardes2023 (24)) the rotor rate relative to the body is constant for constant
# f, h = I_tot w + const * a, d h/dt|_B = I_tot w' exactly: conserved.  With gyro "off" the rotor has
# no axial momentum at all: a rigid body, conserved.
T_END = 10.0


def _tumbling(n_extra=2):
    # tumbling and spinning: a rate not along any principal axis (|w| ~ 10 rad/s)
    w0 = np.array([[4.0, -3.0, 8.0], [-2.0, 5.0, 7.0], [6.0, 1.0, -3.0]])[: 1 + n_extra]
    q0 = np.array([[1.0, 0.0, 0.0, 0.0], [0.9, 0.1, -0.3, 0.2], [0.5, 0.5, 0.5, 0.5]])[: 1 + n_extra]
    q0 = q0 / np.linalg.norm(q0, axis=1, keepdims=True)
    n = w0.shape[0]
    return np.concatenate([np.zeros((n, 3)), np.tile([0.1, -0.2, 0.3], (n, 1)), q0, w0, np.zeros((n, 1))], axis=1)


def _drifts(P, x0, u, x1, rotational_only):
    L0, L1 = angular_momentum_E(P, x0, u), angular_momentum_E(P, x1, u)
    if rotational_only:  # kinetic energy of rotation only (translation is accelerated by the thrust)
        ke = lambda x: kinetic_energy(P, np.concatenate([x[:, POSITION], 0 * x[:, VELOCITY], x[:, QUATERNION.start:]], axis=1), u)  # noqa: E731
    else:
        ke = lambda x: kinetic_energy(P, x, u)  # noqa: E731
    dL = np.linalg.norm(L1 - L0, axis=-1) / np.linalg.norm(L0, axis=-1)
    dE = np.abs(ke(x1) - ke(x0)) / ke(x0)
    return dL, dE


def test_conservation_gyro_off_inertial():
    # monospinner (thrust_speed "inertial") with the rotor gyro off: a rigid body.
    veh = monospinner().replace(K_d=[0.0, 0.0, 0.0], gyro="off", tau_mot=0.0)
    P = ModelParams.from_vehicle(veh)
    x0 = _tumbling()
    u = np.zeros((x0.shape[0], 1))
    x1 = _dop853(P, x0, u, T_END, ZERO_G)
    dL, dE = _drifts(P, x0, u, x1, rotational_only=False)
    assert np.all(dL <= 1e-8), dL  # tolerance 1e-8 relative over 10 s (DOP853, rtol 1e-12)
    assert np.all(dE <= 1e-8), dE
    # the body did tumble: body rates changed substantially (non-trivial test)
    assert np.min(np.linalg.norm(x1[:, RATES] - x0[:, RATES], axis=-1)) > 0.5


def test_conservation_relative_full_gyro_zero_thrust():
    # thrust_speed "relative", gyro "full", bernardes2023 mass properties, f = 0, K_d = 0.  The
    # thrust-axis variant kind="fixed-axis" keeps the rotor axis fixed in B (a swashplateless u = 0
    # has no direction of its own; dynamics takes n_P, see test_swashplateless_zero_thrust_is_finite).
    veh = bernardes2023().replace(K_d=[0.0, 0.0, 0.0], kind="fixed-axis")
    assert veh.thrust_speed == "relative" and veh.gyro == "full"
    P = ModelParams.from_vehicle(veh)
    x0 = _tumbling()
    u = np.zeros((x0.shape[0], 1))
    x1 = _dop853(P, x0, u, T_END, ZERO_G)
    dL, dE = _drifts(P, x0, u, x1, rotational_only=False)
    assert np.all(dL <= 1e-8), dL  # tolerance 1e-8 relative over 10 s (DOP853, rtol 1e-12)
    assert np.all(dE <= 1e-8), dE
    assert np.min(np.linalg.norm(x1[:, RATES] - x0[:, RATES], axis=-1)) > 0.5  # it tumbled


def test_conservation_gyrostat_spinning_rotor():
    # A gyrostat: the rotor spins (f = 0.15 m g, 342 rad/s, "relative", gyro "full") but exerts no
    # torque (r_P = 0, kappa = 0, K_d = 0, g = 0), thrust vector tilted in B (swashplateless input).
    # R (I_tot w + I_Pz gamma_dot a) and 1/2 w.I_tot w are constant (Bernardes2023 (44) with zero
    # external torque; Zhang2019 (2)).  The fast nutation needs a finer step: RK4, dt = 1 ms, 2 s.
    veh = bernardes2023().replace(K_d=[0.0, 0.0, 0.0], r_P=[0.0, 0.0, 0.0], kappa=0.0)
    P = ModelParams.from_vehicle(veh)
    x0 = _tumbling()
    f_gs = 0.15 * veh.weight
    a = np.array([0.2, -0.1, 1.0]) / np.linalg.norm([0.2, -0.1, 1.0])
    u = np.tile(f_gs * a, (x0.shape[0], 1))
    x0[:, MOTOR] = f_gs
    x1, _ = _rk4(P, x0, u, 1e-3, 2000, ZERO_G)
    dL, dE = _drifts(P, x0, u, x1, rotational_only=True)
    assert np.all(dL <= 1e-8), dL  # tolerance 1e-8 relative over 2 s
    assert np.all(dE <= 1e-8), dE
    assert np.min(np.linalg.norm(x1[:, RATES] - x0[:, RATES], axis=-1)) > 0.5  # it tumbled
    # the rotor momentum is a sizeable part of h (else the gyro would not be tested)
    rotor_h = veh.I_Pz * np.sqrt(f_gs / veh.k_f)
    assert rotor_h > 0.5 * np.max(np.linalg.norm(angular_momentum_E(P, x0, u), axis=-1))


def test_inertial_full_gyro_is_not_conservative():
    # Documents the I_P w'_PE ~ I_P w' approximation (SPEC §2, comment above): "inertial" + "full"
    # with f = 0 drifts (~2e-4 relative in 1 s) far more than the same RK4 integration of the same
    # body with the gyro off (control run, ~1e-9): the drift is the model's, not the integrator's.
    veh = monospinner().replace(K_d=[0.0, 0.0, 0.0], tau_mot=0.0)
    assert veh.thrust_speed == "inertial" and veh.gyro == "full"
    x0 = _tumbling(0)
    u = np.zeros((1, 1))
    drift = {}
    for gyro in ("full", "off"):
        P = ModelParams.from_vehicle(veh.replace(gyro=gyro))
        x1, _ = _rk4(P, x0, u, 2e-3, 500, ZERO_G)  # RK4, 1 s
        L0, L1 = angular_momentum_E(P, x0, u), angular_momentum_E(P, x1, u)
        drift[gyro] = float(np.linalg.norm(L1 - L0) / np.linalg.norm(L0))
    assert drift["full"] > 1e-5, drift
    assert drift["off"] < 1e-8, drift
    assert drift["full"] > 1e3 * drift["off"], drift


def test_swashplateless_zero_thrust_is_finite():
    # SPEC §2: with f_P = 0 there is no thrust and no torque; the derivative must be finite.
    veh = bernardes2023().replace(K_d=[0.0, 0.0, 0.0])
    P = ModelParams.from_vehicle(veh)
    x0 = _tumbling(0)[0]
    with np.errstate(all="ignore"):
        xd = state_derivative(P, x0, np.zeros(3), g_E=ZERO_G)
    assert np.all(np.isfinite(xd))


# ----------------------------------------------------------------------------- (c) rotor spin sense
@pytest.mark.parametrize("gyro, imag", [("full", 42.24), ("off", 15.43), ("wrong-sign", 12.44)])
def test_nutation_pair_rotor_spin_sense(gyro, imag):
    # SPEC §7 (last paragraph): reduced C-frame nutation pair of bernardes2023 is -2.13 +- 42.24i
    # with the physical rotor sense (rotor opposite to the body's spin), -2.13 +- 15.43i without
    # gyro, -2.13 +- 12.44i with the wrong sign.  Tolerance 0.01.
    veh = bernardes2023().replace(gyro=gyro)
    h = solve_hover(veh)
    ev = np.linalg.eigvals(linearize(veh, h, reduced=True).A_S)
    pair = ev[np.argmax(ev.imag)]
    assert abs(pair.real - (-2.13)) <= 0.01
    assert abs(pair.imag - imag) <= 0.01
    assert np.sum(np.abs(ev.imag) > 1.0) == 2  # exactly one complex pair in A_S


# ----------------------------------------------------------------------------- (d) quaternion norm
@pytest.mark.parametrize("factory", [monospinner, bernardes2023])
def test_quaternion_derivative_tangent(factory):
    # Bernardes2023 (50) / q' = q (x) (0, w)/2: q . q' = 0 (unit norm kept to first order) and
    # |q'| = |w|/2 for a unit q.  Tolerance 1e-15 (relative to |w|).
    rng = np.random.default_rng(4)
    veh = factory()
    X = _random_states(rng, 50, (0.5 * veh.weight, 1.5 * veh.weight))
    U = _random_inputs(rng, veh, 50)
    xd = state_derivative(ModelParams.from_vehicle(veh), X, U)
    q, qd, w = X[:, QUATERNION], xd[:, QUATERNION], X[:, RATES]
    wn = np.linalg.norm(w, axis=1)
    assert np.max(np.abs(np.sum(q * qd, axis=1)) / wn) <= 1e-15
    assert np.max(np.abs(np.linalg.norm(qd, axis=1) - 0.5 * wn) / wn) <= 1e-15
    # first order: |q + h q'|^2 - 1 = h^2 |q'|^2 (no O(h) term)
    h = 1e-4
    dev = np.sum((q + h * qd) ** 2, axis=1) - 1.0
    np.testing.assert_allclose(dev, h**2 * np.sum(qd**2, axis=1), rtol=1e-6, atol=1e-15)


# ----------------------------------------------------------------------------- (e) rotating equilibrium
def test_hover_state_is_rotating_equilibrium(mono, mono_hover):
    # Zhang2019 (24)-(27): at relaxed hover the C/L deviation (32) is identically zero; integrate the
    # E-frame model (RK4, dt = 0.5 ms, 1 s) from hover_state and check to_cl stays 0 (<= 1e-9).
    P = ModelParams.from_vehicle(mono)
    x0 = hover_state(mono_hover, 0.0)
    u = np.array([mono_hover.thrust])
    _, obs = _rk4(P, x0, u, 5e-4, 2000, np.array([0.0, 0.0, -9.81]),
                  observe=lambda x, t: to_cl(mono_hover, x, t))
    dev = np.abs(np.array(obs))
    assert dev.max() <= 1e-9, dev.max(axis=0)
    # and the E-frame state itself moves (the equilibrium is only stationary in the rotating frame)
    assert np.linalg.norm(hover_state(mono_hover, 0.1)[QUATERNION] - x0[QUATERNION]) > 0.1
