"""Measured statistics of the simulator's noise models (spinlin.model.noise; SPEC §5, Zhang2019 (47)-(50)).

The per-step maps :meth:`SensorModel.measure` and :meth:`ActuatorModel.apply` are what
:func:`spinlin.sim.simulation.simulate` calls each control period; here their output is drawn for
``N_SAMPLES`` members at once and the sample standard deviation of every channel is compared with
the configured sigma.

Tolerance: for ``n`` independent N(0, s^2) draws the sample standard deviation has relative
standard error ``1 / sqrt(2 (n - 1))`` (chi-square with n - 1 degrees of freedom); with
``n = 2e5`` that is 1.6e-3 and the bound ``REL_TOL = 5 SE = 7.9e-3`` (per axis; 16 axes checked, so
the chance of a false failure is ~1e-5).  The sample mean is checked within ``5 s / sqrt(n)``.
Each channel has its own sigma, so a channel reading another channel's sigma fails as well.
"""

from __future__ import annotations

import numpy as np
import pytest

from spinlin.model.noise import ActuatorLimits, ActuatorModel, Disturbances, NoiseModel, SensorModel
from spinlin.model.state import MOTOR, POSITION, QUATERNION, RATES, VELOCITY

N_SAMPLES = 200_000
SE_REL = 1.0 / np.sqrt(2.0 * (N_SAMPLES - 1))  # relative SE of a sample std (chi-square, n - 1 dof)
REL_TOL = 5.0 * SE_REL  # 7.9e-3

# one distinct sigma per channel (a channel drawing with another channel's sigma is off by >= 2x)
SIGMAS = dict(sigma_position=1e-3, sigma_velocity=3e-3, sigma_attitude=0.01, sigma_rates=0.02, sigma_motor=0.05)


def _hamilton(p, q):
    """Hamilton product of scalar-first quaternions (written here, not spinlin's quat_mul)."""
    pw, pv = p[..., :1], p[..., 1:]
    qw, qv = q[..., :1], q[..., 1:]
    return np.concatenate([pw * qw - np.sum(pv * qv, axis=-1, keepdims=True),
                           pw * qv + qw * pv + np.cross(pv, qv)], axis=-1)


def _rotation_vector(q):
    """Rotation vector ``theta * axis`` [rad] of unit quaternions (w, x, y, z), w >= 0 branch."""
    q = q * np.where(q[:, :1] < 0, -1.0, 1.0)
    s = np.linalg.norm(q[:, 1:], axis=1)
    ang = 2.0 * np.arctan2(s, q[:, 0])
    return q[:, 1:] * (ang / np.where(s > 0, s, 1.0))[:, None]


def _true_states(n, rng):
    """Random true 14-states: positions, velocities, attitudes (uniform), rates, motor force."""
    x = np.empty((n, 14))
    x[:, POSITION] = rng.uniform(-1, 1, (n, 3))
    x[:, VELOCITY] = rng.uniform(-1, 1, (n, 3))
    q = rng.standard_normal((n, 4))
    x[:, QUATERNION] = q / np.linalg.norm(q, axis=1, keepdims=True)
    x[:, RATES] = rng.uniform(-30, 30, (n, 3))
    x[:, MOTOR] = rng.uniform(1, 3, n)
    return x


def _assert_std(err, sigma, what):
    """Each column of ``err`` (n, k) has mean 0 (5 SE) and standard deviation ``sigma`` (5 SE)."""
    err = np.atleast_2d(err.T).T
    n = err.shape[0]
    std = err.std(axis=0, ddof=1)
    mean = err.mean(axis=0)
    assert np.all(np.abs(std / sigma - 1.0) <= REL_TOL), (what, std / sigma, REL_TOL)
    assert np.all(np.abs(mean) <= 5.0 * sigma / np.sqrt(n)), (what, mean, sigma)


def _channel_errors(x, y):
    """Measurement minus truth per channel; attitude as the rotation vector of q_true^-1 (x) q_meas."""
    q_t, q_m = x[:, QUATERNION], y[:, QUATERNION]
    conj = q_t * np.array([1.0, -1.0, -1.0, -1.0])
    return dict(position=y[:, POSITION] - x[:, POSITION], velocity=y[:, VELOCITY] - x[:, VELOCITY],
                attitude=_rotation_vector(_hamilton(conj, q_m)), rates=y[:, RATES] - x[:, RATES],
                motor=y[:, MOTOR] - x[:, MOTOR])


def test_sensor_model_channel_standard_deviations():
    """SensorModel.measure: white Gaussian noise with the configured sigma on each of the 13 noisy axes.

    Attitude: ``q_meas = q (x) dq``, ``dq = (1, sigma n / 2) / |.|`` with ``n ~ N(0, I)``, whose
    rotation vector is ``2 atan(|sigma n/2|) n / |n| = sigma n (1 - O(sigma^2))``: per body axis the
    standard deviation is sigma to a relative 3e-5 at sigma = 0.01 rad (<< REL_TOL).  The measured
    quaternion stays a unit quaternion (1e-12)."""
    rng = np.random.default_rng(20260514)
    x = _true_states(N_SAMPLES, rng)
    y = SensorModel(**SIGMAS).measure(x, 0.0, np.random.default_rng(7))
    assert y.shape == x.shape
    err = _channel_errors(x, y)
    for ch in ("position", "velocity", "attitude", "rates", "motor"):
        _assert_std(err[ch], SIGMAS[f"sigma_{ch}"], ch)
    np.testing.assert_allclose(np.linalg.norm(y[:, QUATERNION], axis=1), 1.0, rtol=0, atol=1e-12)
    # the axes of a channel are independent: sample correlations within 5 / sqrt(n) = 0.011
    for ch in ("position", "attitude", "rates"):
        c = np.corrcoef(err[ch].T)
        assert np.abs(c - np.eye(3)).max() <= 5.0 / np.sqrt(N_SAMPLES), (ch, c)


@pytest.mark.parametrize("channel", ["position", "velocity", "attitude", "rates", "motor"])
def test_sensor_model_noise_only_on_its_channel(channel):
    """A SensorModel with one noisy channel leaves every other state entry exactly as it was."""
    rng = np.random.default_rng(3)
    x = _true_states(1000, rng)
    y = SensorModel(**{f"sigma_{channel}": 0.01}).measure(x, 0.0, rng)
    cols = dict(position=POSITION, velocity=VELOCITY, attitude=QUATERNION, rates=RATES, motor=slice(MOTOR, MOTOR + 1))
    mask = np.ones(14, dtype=bool)
    mask[cols[channel]] = False
    np.testing.assert_array_equal(y[:, mask], x[:, mask])
    assert np.abs(y[:, ~mask] - x[:, ~mask]).max() > 1e-4


def test_noise_model_sensor_and_actuator_use_its_sigmas(mono):
    """NoiseModel.sensor() / .actuator() (SPEC §5): measured sigmas equal the NoiseModel's own, the
    velocity is not measured (Zhang2019 (48): exactly unchanged), the actuator noise is sigma_actuator."""
    nm = NoiseModel(sigma_position=2e-3, sigma_attitude=0.015, sigma_rates=0.04, sigma_motor=0.03, sigma_actuator=0.25)
    rng = np.random.default_rng(11)
    x = _true_states(N_SAMPLES, rng)
    y = nm.sensor().measure(x, 0.0, rng)
    err = _channel_errors(x, y)
    np.testing.assert_array_equal(err["velocity"], 0.0)
    for ch, s in (("position", nm.sigma_position), ("attitude", nm.sigma_attitude), ("rates", nm.sigma_rates),
                  ("motor", nm.sigma_motor)):
        _assert_std(err[ch], s, ch)
    limits = ActuatorLimits.of([mono], mono.k_f)
    cmd = np.full((N_SAMPLES, 1), 2.0)
    u, applied, sat, _ = nm.actuator(saturate=False).apply(cmd, limits, np.zeros((N_SAMPLES, 2)), rng)
    _assert_std(applied - cmd, nm.sigma_actuator, "actuator")
    assert not sat.any()


def test_actuator_model_noise_fixed_axis(mono):
    """Zhang2019 (50): f = f_com + w_act, w_act ~ N(0, sigma^2), drawn by ActuatorModel.apply; the plant input
    u equals the applied thrust.  With the limits on, a command at f_max is clipped to f_max, with the
    observed clipped fraction 1/2 (binomial, 5 SE = 5.6e-3)."""
    sigma = 0.3
    limits = ActuatorLimits.of([mono], mono.k_f)
    rng = np.random.default_rng(5)
    cmd = rng.uniform(1.5, 2.5, (N_SAMPLES, 1))
    u, applied, sat, _ = ActuatorModel(sigma=sigma, saturate=False).apply(cmd, limits, np.zeros((N_SAMPLES, 2)), rng)
    _assert_std(applied - cmd, sigma, "thrust")
    np.testing.assert_array_equal(u, applied)
    top = np.full((N_SAMPLES, 1), mono.f_max)
    _, applied, sat, _ = ActuatorModel(sigma=sigma).apply(top, limits, np.zeros((N_SAMPLES, 2)), rng)
    assert applied.max() <= mono.f_max
    assert abs(sat.mean() - 0.5) <= 5 * 0.5 / np.sqrt(N_SAMPLES), sat.mean()
    np.testing.assert_array_equal(sat, applied[:, 0] == mono.f_max)  # clipped exactly to the limit


def test_actuator_model_noise_swashplateless(bern):
    """Swashplateless (SPEC §5): w_act ~ N(0, sigma^2 I) added to the commanded thrust vector in B,
    u = F_com + w_act without limits and delay.  F_com = k_f Omega^2 (s_a c_b, s_a s_b, c_a) from the
    command (Bernardes2023 (19), (24)), written here."""
    sigma = 0.4
    limits = ActuatorLimits.of([bern], bern.k_f)
    rng = np.random.default_rng(9)
    n = N_SAMPLES
    cmd = np.column_stack([rng.uniform(0, 0.3, n), rng.uniform(-np.pi, np.pi, n),
                           rng.uniform(0.95, 1.05, n) * bern.hover_rotor_speed])
    a, b, w = cmd.T
    F_com = (bern.k_f * w**2)[:, None] * np.column_stack([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)])
    u, applied, sat, direction = ActuatorModel(sigma=sigma, saturate=False).apply(cmd, limits, np.zeros((n, 2)), rng)
    _assert_std(u - F_com, sigma, "thrust vector")
    assert not sat.any()
    np.testing.assert_array_equal(direction, applied[:, :2])


# ---------------------------------------------------------------------------- field checks (issue #10)
_BAD_FIELDS = [
    (SensorModel, {"spin_error": np.nan}, "SensorModel field 'spin_error' = nan: must be finite"),
    (SensorModel, {"spin_drift": np.inf}, "SensorModel field 'spin_drift' = inf: must be finite"),
    (SensorModel, {"spin_error": "0.1"}, "SensorModel field 'spin_error' = '0.1': must be a real number"),
    (SensorModel, {"sigma_rates": -0.1}, "SensorModel field 'sigma_rates' = -0.1: must be >= 0"),
    (SensorModel, {"sigma_position": np.nan}, "SensorModel field 'sigma_position' = nan: must be finite"),
    (SensorModel, {"sigma_attitude": None}, "SensorModel field 'sigma_attitude' = None: must be a real number"),
    (ActuatorModel, {"sigma": -1.0}, "ActuatorModel field 'sigma' = -1.0: must be >= 0 N"),
    (ActuatorModel, {"sigma": np.nan}, "ActuatorModel field 'sigma' = nan: must be finite"),
    (ActuatorModel, {"saturate": "yes"}, "ActuatorModel field 'saturate' = 'yes': must be True or False"),
    (ActuatorModel, {"direction_delay": 2}, "ActuatorModel field 'direction_delay' = 2: must be the integer 0 or 1"),
    (ActuatorModel, {"direction_delay": np.array([0, 1])}, "ActuatorModel field 'direction_delay'"),
    (NoiseModel, {"sigma_actuator": 0.0}, "NoiseModel field 'sigma_actuator' = 0.0: must be > 0"),
    (NoiseModel, {"sigma_rates": "x"}, "NoiseModel field 'sigma_rates' = 'x': must be a real number"),
    (Disturbances, {"torque_max": -0.1}, "Disturbances field 'torque_max' = -0.1: must be >= 0 N m"),
    (Disturbances, {"torque_sigma": np.nan}, "Disturbances field 'torque_sigma' = nan: must be finite"),
    (Disturbances, {"force_sigma": np.inf}, "Disturbances field 'force_sigma' = inf: must be finite"),
    (Disturbances, {"impulses": 5}, "Disturbances field 'impulses' = 5: must be a tuple"),
    (Disturbances, {"impulses": ((1.0, [0, 0, 1]),)}, "Disturbances field 'impulses[0]'"),
    (Disturbances, {"impulses": ((np.nan, [0, 0, 1], 0.1),)}, "'impulses[0] t' = nan: must be finite"),
    (Disturbances, {"impulses": ((1.0, [0, 0, 1], 0.0),)}, "'impulses[0] duration' = 0.0: must be > 0 s"),
    (Disturbances, {"impulses": ((1.0, [0, 1], 0.1),)}, "'impulses[0] torque' = 'array of shape (2,)'"),
    (Disturbances, {"impulses": ((1.0, np.zeros((2, 2, 3)), 0.1),)}, "'impulses[0] torque'"),
    (Disturbances, {"impulses": ((1.0, [0, np.inf, 1], 0.1),)}, "must be finite N m"),
    (Disturbances, {"impulses": ((1.0, ["a", 0, 1], 0.1),)}, "must be an array of numbers"),
]


@pytest.mark.parametrize("cls,kw,needle", _BAD_FIELDS, ids=[f"{c.__name__}-{next(iter(k))}-{i}"
                                                            for i, (c, k, _) in enumerate(_BAD_FIELDS)])
def test_model_fields_are_checked(cls, kw, needle):
    """Every field of the noise, sensor, actuator and disturbance models: a wrong type, a non-finite value, a
    negative sigma or size, an impulse of the wrong shape -> InputError (a ValueError) naming class and field."""
    from spinlin.errors import InputError

    with pytest.raises(InputError) as info:
        cls(**kw)
    assert needle in str(info.value) and "\n" not in str(info.value), str(info.value)
    assert info.value.field.startswith(next(iter(kw)))


def test_good_models_still_build():
    """Valid values (ints, numpy scalars, negative spin errors, a list of impulses) are accepted unchanged."""
    s = SensorModel(sigma_position=np.float64(1e-3), spin_error=-0.2, spin_drift=np.radians(25))
    assert s.spin_error == -0.2 and s.noisy
    assert ActuatorModel(sigma=0, direction_delay=np.int64(1)).direction_delay == 1
    d = Disturbances(torque_max=1, impulses=[(-0.1, np.zeros((4, 3)), 0.2)])
    assert isinstance(d.impulses, tuple) and d.active
    assert d.pulses(4)[0][1].shape == (4, 3)
    from spinlin.errors import InputError

    with pytest.raises(InputError, match=r"'impulses\[0\]'.*\(3,\) or \(5, 3\) N m for 5 members"):
        d.pulses(5)
