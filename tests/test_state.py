"""Layout of the E-frame state and of the C/L deviation (SPEC §1-§2, spinlin.model.state).

The names are checked against the literal layout of SPEC §2 (``x = (s^E, v^E, q_B^E, omega^B, f_P)``)
and Zhang2019 (32) (``delta s^C, delta v^C, phi, theta, psi, p, q, r`` + ``delta f_P``), and against the
functions that build such vectors (hover_state, to_cl / from_cl, the linear model's state names).
"""

from __future__ import annotations

import numpy as np

from spinlin.analysis.frames import from_cl, hover_state, to_cl
from spinlin.analysis.linearize import FULL_STATES, linearize
from spinlin.model import state
from spinlin.model.state import CL


def test_e_frame_layout_is_spec_order():
    """SPEC §2: 14 entries, s (0:3), v (3:6), q (6:10, scalar first), omega^B (10:13), f_P (13)."""
    assert state.N_STATES == 14 == len(state.NAMES) == len(state.UNITS)
    assert (state.POSITION, state.VELOCITY, state.QUATERNION, state.RATES, state.MOTOR) == (
        slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13), 13)
    assert state.NAMES[state.QUATERNION] == ("q_w", "q_x", "q_y", "q_z")
    assert set(state.UNITS[state.RATES]) == {"rad/s"} and state.UNITS[state.MOTOR] == "N"


def test_accessors_are_views_with_any_batch_shape():
    x = np.arange(2 * 5 * 14, dtype=float).reshape(2, 5, 14)
    for f, sl, k in ((state.position, state.POSITION, 3), (state.velocity, state.VELOCITY, 3),
                     (state.quaternion, state.QUATERNION, 4), (state.rates, state.RATES, 3)):
        a = f(x)
        assert a.shape == (2, 5, k) and np.shares_memory(a, x)
        np.testing.assert_array_equal(a, x[..., sl])
    assert state.motor_force(x).shape == (2, 5)
    state.position(x)[..., 0] = -1.0  # writes through
    assert np.all(x[..., 0] == -1.0)


def test_hover_state_blocks(mono_hover):
    """hover_state fills the blocks by name: unit quaternion, omega_B, f_P = thrust."""
    x = hover_state(mono_hover, 0.3)
    assert np.isclose(np.linalg.norm(state.quaternion(x)), 1.0)
    np.testing.assert_allclose(state.rates(x), mono_hover.omega_B, rtol=0, atol=1e-15)
    assert state.motor_force(x) == mono_hover.thrust


def test_cl_layout(mono, mono_hover, rng):
    """Zhang2019 (32) + delta f_P: 13 entries whose first 12 are the linear model's full states; to_cl / from_cl
    round-trip a deviation set through the CL names (1e-12)."""
    assert CL.N_STATES == 13 == len(CL.NAMES) == len(CL.UNITS)
    assert CL.NAMES[:12] == FULL_STATES == linearize(mono, mono_hover, reduced=False).states
    assert CL.NAMES[CL.PHI] == "phi" and CL.NAMES[CL.THETA] == "theta" and CL.NAMES[CL.PSI] == "psi"
    assert CL.NAMES[CL.RATES] == ("p", "q", "r") and CL.NAMES[CL.MOTOR] == "f_P"
    assert CL.NAMES[CL.ANGLES] == ("phi", "theta", "psi")
    dev = np.zeros(CL.N_STATES)
    dev[CL.POSITION] = rng.uniform(-0.1, 0.1, 3)
    dev[CL.VELOCITY] = rng.uniform(-0.1, 0.1, 3)
    dev[CL.ANGLES] = np.radians([5.0, -3.0, 10.0])
    dev[CL.RATES] = rng.uniform(-0.5, 0.5, 3)
    dev[CL.MOTOR] = 0.05
    x = from_cl(mono_hover, dev, 0.7)
    np.testing.assert_allclose(to_cl(mono_hover, x, 0.7), dev, rtol=0, atol=1e-12)
    assert state.motor_force(x) == mono_hover.thrust + 0.05
