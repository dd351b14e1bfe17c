"""Behaviours no other test pinned down (issue #14), each checked against a formula written here.

* ``Vehicle.thrust_speed`` in the propeller gyro term (SPEC §2; Zhang2019 (3)-(5) against
  Bernardes2023 (24)); its effect on the hover rotor speed is in ``tests/test_hover.py``.
* ``SensorModel.spin_drift``: the measured attitude carries the spin-angle error ``psi_0 + drift t``
  about the body z axis (BernardesThesis (9.21)-(9.22), Sim. 4).
* The size of a ``Disturbances`` torque impulse: a body torque ``tau`` held for ``d`` seconds changes
  the angular momentum by ``tau d`` (Euler's law, Zhang2019 (2)).

Quaternion and rotation helpers are written out here (scalar-first Hamilton convention) rather than
taken from :mod:`spinlin.model.rotations`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinlin.model.catalogue import bernardes2023, monospinner
from spinlin.model.dynamics import ModelParams, body_angular_acceleration
from spinlin.sim.simulation import Disturbances, SensorModel, SimOptions, simulate


def _qmul(p, q):
    """Hamilton product p (x) q, scalar first, broadcasting over leading axes."""
    pw, px, py, pz = np.moveaxis(np.asarray(p, float), -1, 0)
    qw, qx, qy, qz = np.moveaxis(np.asarray(q, float), -1, 0)
    return np.stack([pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw], axis=-1)


def _qaxis(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.r_[math.cos(angle / 2), math.sin(angle / 2) * a]


def _rotmat(q):
    """R^EB of unit quaternions q (..., 4) -> (..., 3, 3)."""
    w, x, y, z = np.moveaxis(np.asarray(q, float), -1, 0)
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


class ConstantCommand:
    """Controller holding one command (fixed-axis ``f_com`` or swashplate ``alpha, beta, Omega``)."""

    def __init__(self, kind, cmd, period=1e-3):
        self.kind, self.period, self.cmd = kind, period, np.asarray(cmd, float)

    def initial_state(self, n):
        return None

    def command(self, t, y, state):
        return np.tile(self.cmd, (y.shape[0], 1)), state


# ----------------------------------------------------------------------------- thrust_speed: gyro term
@pytest.mark.parametrize("name", ["monospinner", "bernardes2023"])
def test_thrust_speed_changes_the_propeller_gyro_term(name):
    """SPEC §2 / dynamics docstring: the propeller's axial rate is w_PE . a = -s sqrt(f/k_f) ("inertial",
    Zhang2019 (3)-(5)) or w . a - s sqrt(f/k_f) ("relative", Bernardes2023 (24)), so the rotor momentum
    differs by I_Pz (w . a) a and, from (I_B + I_P) w' = ... - w x h,

        w'_relative - w'_inertial = -(I_B + I_P)^-1 (w x I_Pz (w . a) a),   I_P = I_Pd (1 - a a^T) + I_Pz a a^T.

    Checked at 20 seeded states (rates up to 30 rad/s, thrust 0.2-2 m g, thrust axis tilted up to 0.4 rad
    for the swashplateless vehicle) to 1e-9 relative to the difference's size (observed ~1e-15)."""
    v0 = {"monospinner": monospinner, "bernardes2023": bernardes2023}[name]()
    rng = np.random.default_rng(2014)
    n = 20
    w = rng.uniform(-30, 30, (n, 3))
    f = v0.weight * rng.uniform(0.2, 2.0, n)
    if v0.kind == "swashplateless":
        tilt, az = rng.uniform(0, 0.4, n), rng.uniform(-math.pi, math.pi, n)
        a = np.stack([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)], axis=-1)
    else:
        a = np.tile(v0.n_P, (n, 1))
    wd = {}
    for mode in ("inertial", "relative"):
        p = ModelParams.from_vehicle(v0.replace(thrust_speed=mode, gyro="full"))
        wd[mode] = body_angular_acceleration(p, w, f, a)
    for i in range(n):
        aa = np.outer(a[i], a[i])
        I_tot = v0.inertia + v0.I_Pd * (np.eye(3) - aa) + v0.I_Pz * aa
        expected = -np.linalg.solve(I_tot, np.cross(w[i], v0.I_Pz * (w[i] @ a[i]) * a[i]))
        got = wd["relative"][i] - wd["inertial"][i]
        assert np.linalg.norm(got - expected) <= 1e-9 * np.linalg.norm(expected), (i, got, expected)
    # the difference is not negligible (else the check would be empty): > 1 rad/s^2 for some state
    assert np.max(np.linalg.norm(wd["relative"] - wd["inertial"], axis=1)) > 1.0


# ----------------------------------------------------------------------------- SensorModel.spin_drift
def test_spin_drift_grows_the_measured_spin_error_linearly():
    """BernardesThesis (9.21)-(9.22), Sim. 4: the measured attitude is q' = q (x) q_psi with
    q_psi = (cos psi/2, 0, 0, sin psi/2) and psi = psi_0 + drift t.  From the recorded true and measured
    quaternions (record_measured=True, every control period): R^T R' is a rotation about the body z axis
    by psi(t), i.e. R' e_z = R e_z (the tilt is not affected) and atan2((R^T R')_10, (R^T R')_00) =
    psi_0 + drift t, to 1e-9 rad over 1.5 s (bernardes2023 tumbling under a constant tilted thrust, so
    that body z and E z differ and a spin error about e_z^E would show)."""
    v = bernardes2023()
    om = v.hover_rotor_speed
    x0 = np.zeros(14)
    x0[6:10] = _qaxis([1.0, 0.4, 0.0], 0.6)
    x0[10:13] = [2.0, -1.0, 17.0]
    x0[13] = v.weight
    ctrl = ConstantCommand("swashplateless", [0.2, 0.5, om])
    for psi0, drift in ((0.0, math.radians(25.0)), (0.3, -0.8)):
        res = simulate(v, ctrl, x0, 1.5, sensor=SensorModel(spin_error=psi0, spin_drift=drift),
                       options=SimOptions(record_measured=True))
        R, Rm = _rotmat(res.x[0, :, 6:10]), _rotmat(res.y[0, :, 6:10])
        M = np.swapaxes(R, -1, -2) @ Rm
        psi = np.arctan2(M[:, 1, 0], M[:, 0, 0])
        expected = psi0 + drift * res.t
        err = np.angle(np.exp(1j * (psi - expected)))  # wrapped difference
        assert np.abs(err).max() <= 1e-9, np.abs(err).max()
        np.testing.assert_allclose(Rm[:, :, 2], R[:, :, 2], rtol=0, atol=1e-12)  # body z axis unchanged
        assert abs(drift * res.t[-1]) > 0.5  # the drift grew the error by more than 0.5 rad
        # the true trajectory tumbles (body z moves in E), so a rotation about e_z^E would not pass
        assert np.ptp(np.degrees(np.arccos(np.clip(R[:, 2, 2], -1, 1)))) > 5.0
        # positions, velocities, rates and motor force are measured exactly (no noise)
        np.testing.assert_array_equal(res.y[0][:, [0, 1, 2, 3, 4, 5, 10, 11, 12, 13]],
                                      res.x[0][:, [0, 1, 2, 3, 4, 5, 10, 11, 12, 13]])


# ----------------------------------------------------------------------------- Disturbances impulse size
def _torque_free_vehicle():
    """Monospinner with no torque at all but the disturbance: rotor gyro off (a rigid body), no drag,
    zero thrust (so no r_P x F and no kappa F).  Its inertia is I_B + I_Pd (1 - n_P n_P^T) (gyro 'off'
    drops I_Pz, dynamics._inertia_and_momentum)."""
    v = monospinner().replace(gyro="off", K_d=[0.0, 0.0, 0.0])
    aa = np.outer(v.n_P, v.n_P)
    return v, v.inertia + v.I_Pd * (np.eye(3) - aa)


@pytest.mark.parametrize("backend", ["auto", "numpy"])
@pytest.mark.parametrize("steps, period, record", [(1, 1e-3, 1), (3, 1e-3, 1), (1, 1e-2, 10)])
def test_impulse_changes_angular_momentum_by_torque_times_duration(backend, steps, period, record):
    """Euler's law (Zhang2019 (2) with tau_ext): a body torque tau_B held over d = steps x dt changes the
    angular momentum by the angular impulse tau d.  A torque-free rigid body at rest, tilted by 0.8 rad
    (so body and E components differ), receives tau_B = (0.05, -0.03, 0.02) N m at t0 = 0.105 s for 1 or
    3 plant steps of 1 ms (also inside a 10-step chunk of a 10 ms controller); then, in E,
    L_E = R(q) I w must equal R(q0) tau_B d before and after (torque-free: L_E is conserved).

    Tolerance 1e-4 relative: the body rotates during the pulse by at most |dw| d / 2 <= 2e-5 rad
    (|dw| = |I^-1 tau| d <= 0.04 rad/s for 3 ms), which tilts the applied torque by that angle; RK4 on the
    torque-free motion at 0.05 rad/s is exact to far below that.  Before t0 the momentum is zero."""
    v, I_tot = _torque_free_vehicle()
    dt, t0 = 1e-3, 0.105
    tau = np.array([0.05, -0.03, 0.02])
    x0 = np.zeros(14)
    q0 = _qaxis([0.6, -0.3, 0.7], 0.8)
    x0[6:10] = q0
    dist = Disturbances(impulses=((t0, tau, steps * dt),))
    res = simulate(v, ConstantCommand("fixed-axis", [0.0], period=period), x0, 0.3, rng=0, disturbances=dist,
                   options=SimOptions(dt=dt, record_every=record), backend=backend)
    L_E = np.einsum("tij,jk,tk->ti", _rotmat(res.x[0, :, 6:10]), I_tot, res.x[0, :, 10:13])
    J = _rotmat(q0) @ tau * (steps * dt)  # angular impulse in E [N m s]
    before = res.t < t0 - 1e-9
    after = res.t > t0 + steps * dt + 1e-9
    assert before.sum() >= 10 and after.sum() >= 10
    assert np.abs(L_E[before]).max() <= 1e-15
    np.testing.assert_allclose(L_E[after], np.tile(J, (after.sum(), 1)), rtol=0, atol=1e-4 * np.linalg.norm(J))
    # in body axes right after the pulse: I w = tau d (same 1e-4 bound)
    k = np.flatnonzero(after)[0]
    R_k = _rotmat(res.x[0, k, 6:10])
    np.testing.assert_allclose(I_tot @ res.x[0, k, 10:13], R_k.T @ J, rtol=0, atol=1e-4 * np.linalg.norm(J))
    # the vehicle does turn: a 0.04 rad/s x 0.2 s scale rotation, far above the tolerance above
    assert np.linalg.norm(res.x[0, -1, 10:13]) > 1e-3
