"""LQR controllers on the C/L-frame deviation (Zhang2019 Sec. 4, (44)-(50)).

The measured E-frame state is mapped to the deviation of SPEC §1 without the
L-frame phase: ``phi, theta`` from gravity seen in C (``e_z^E`` in C is
``(-sin th, sin phi cos th, cos phi cos th)``), positions/velocities rotated into C
(``R^CE`` is known from the quaternion), body rates in C, and the motor force.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..hover import HoverSolution
from ..linearize import LinearModel
from ..estimation import kalman_gain, measured_states
from ..lqr import LQRDesign
from ..rotations import quat_to_rotmat
from .base import thrust_vector_to_actuator

__all__ = ["measured_deviation", "LQRController", "DiscreteLQRKalman", "attitude_only_model", "kalman_gain"]

_ALL = ("s_x", "s_y", "s_z", "v_x", "v_y", "v_z", "phi", "theta", "p", "q", "r", "f_P")


def _deviation_numpy(R_CB, s_C_bar, v_C_bar, omega_bar, f_bar, y, s_ref):
    R_EB = quat_to_rotmat(y[..., 6:10])
    R_CE = np.einsum("ij,...kj->...ik", R_CB, R_EB)  # R^CB (R^EB)^T
    ds = y[..., 0:3] - s_ref
    s_C = np.einsum("...ij,...j->...i", R_CE, ds) - s_C_bar
    v_C = np.einsum("...ij,...j->...i", R_CE, y[..., 3:6]) - v_C_bar
    ez = R_CE[..., :, 2]  # e_z^E in C
    theta = -np.arcsin(np.clip(ez[..., 0], -1.0, 1.0))
    phi = np.arctan2(ez[..., 1], ez[..., 2])
    w_C = np.einsum("ij,...j->...i", R_CB, y[..., 10:13])
    w_C[..., 2] -= omega_bar
    df = y[..., 13] - f_bar
    return np.concatenate([s_C, v_C, phi[..., None], theta[..., None], w_C, df[..., None]], axis=-1)


def _deviation_rows(R_CB, s_C_bar, v_C_bar, omega_bar, f_bar, y, s_ref, out):  # pragma: no cover - compiled
    # Same formulas as _deviation_numpy, one member per row (compiled with numba when available).
    for n in range(y.shape[0]):
        qw, qx, qy, qz = y[n, 6], y[n, 7], y[n, 8], y[n, 9]
        sc = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
        E00 = 1 - sc * (qy * qy + qz * qz); E01 = sc * (qx * qy - qw * qz); E02 = sc * (qx * qz + qw * qy)
        E10 = sc * (qx * qy + qw * qz); E11 = 1 - sc * (qx * qx + qz * qz); E12 = sc * (qy * qz - qw * qx)
        E20 = sc * (qx * qz - qw * qy); E21 = sc * (qy * qz + qw * qx); E22 = 1 - sc * (qx * qx + qy * qy)
        d0 = y[n, 0] - s_ref[0]; d1 = y[n, 1] - s_ref[1]; d2 = y[n, 2] - s_ref[2]
        # R^BE = (R^EB)^T: b = R^BE a has b_j = sum_k E_kj a_k
        sb0 = E00 * d0 + E10 * d1 + E20 * d2
        sb1 = E01 * d0 + E11 * d1 + E21 * d2
        sb2 = E02 * d0 + E12 * d1 + E22 * d2
        vb0 = E00 * y[n, 3] + E10 * y[n, 4] + E20 * y[n, 5]
        vb1 = E01 * y[n, 3] + E11 * y[n, 4] + E21 * y[n, 5]
        vb2 = E02 * y[n, 3] + E12 * y[n, 4] + E22 * y[n, 5]
        zb0, zb1, zb2 = E20, E21, E22  # e_z^E in B
        for i in range(3):
            out[n, i] = R_CB[i, 0] * sb0 + R_CB[i, 1] * sb1 + R_CB[i, 2] * sb2 - s_C_bar[i]
            out[n, 3 + i] = R_CB[i, 0] * vb0 + R_CB[i, 1] * vb1 + R_CB[i, 2] * vb2 - v_C_bar[i]
            out[n, 8 + i] = R_CB[i, 0] * y[n, 10] + R_CB[i, 1] * y[n, 11] + R_CB[i, 2] * y[n, 12]
        ez0 = R_CB[0, 0] * zb0 + R_CB[0, 1] * zb1 + R_CB[0, 2] * zb2
        ez1 = R_CB[1, 0] * zb0 + R_CB[1, 1] * zb1 + R_CB[1, 2] * zb2
        ez2 = R_CB[2, 0] * zb0 + R_CB[2, 1] * zb1 + R_CB[2, 2] * zb2
        out[n, 6] = np.arctan2(ez1, ez2)
        out[n, 7] = -np.arcsin(min(1.0, max(-1.0, ez0)))
        out[n, 10] -= omega_bar
        out[n, 11] = y[n, 13] - f_bar


try:  # compiled row loop; numpy fallback otherwise
    import numba

    _deviation_rows = numba.njit(cache=True)(_deviation_rows)
    _HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    _HAVE_NUMBA = False


def measured_deviation(hover: HoverSolution, y: np.ndarray, s_ref: np.ndarray | None = None) -> np.ndarray:
    """C-frame deviation ``(ds^C, dv^C, dphi, dtheta, dp, dq, dr, df_P)`` (12) from a measured E-frame state.

    Parameters
    ----------
    hover : HoverSolution
        Equilibrium of the (nominal) vehicle.
    y : ndarray, shape (..., 14)
        Measured ``(s^E, v^E, q_B^E, omega^B, f_P)``.
    s_ref : ndarray, shape (3,), optional
        Reference position (centre of the hover circle) in E [m]; default 0.

    Returns
    -------
    ndarray, shape (..., 12)
        In the state order of Zhang2019 (58) (yaw omitted).
    """
    y = np.asarray(y, dtype=float)
    s_ref = np.zeros(3) if s_ref is None else np.asarray(s_ref, dtype=float)
    args = (np.ascontiguousarray(hover.R_CB), np.asarray(hover.s_C, float), np.asarray(hover.v_C, float),
            float(hover.omega_bar), float(hover.thrust))
    if _HAVE_NUMBA and y.ndim == 2 and s_ref.shape == (3,):
        out = np.empty((y.shape[0], 12))
        _deviation_rows(*args, np.ascontiguousarray(y), s_ref, out)
        return out
    return _deviation_numpy(*args, y, s_ref)


def _select(model: LinearModel) -> np.ndarray:
    return np.array([_ALL.index(s) for s in model.states])


def attitude_only_model(model: LinearModel, states=("phi", "theta", "p", "q", "r")) -> LinearModel:
    """Sub-model on the attitude states (used for the bernardes2023 attitude-only LQR)."""
    idx = [model.index(s) for s in states]
    return replace(model, A=model.A[np.ix_(idx, idx)], B=model.B[idx], states=tuple(states),
                   state_units=tuple(model.state_units[i] for i in idx),
                   notes=model.notes + ("attitude-only sub-model",))


def _to_command(design_model: LinearModel, hover: HoverSolution, u: np.ndarray) -> np.ndarray:
    v = design_model.vehicle
    if v.kind == "fixed-axis":
        return hover.thrust + u  # (n, 1): f_com, (45)
    F_C = hover.thrust * hover.n_P_C + u
    F_B = np.einsum("ji,...j->...i", hover.R_CB, F_C)
    return thrust_vector_to_actuator(F_B, v.k_f)


@dataclass
class LQRController:
    """Static state feedback ``u = -K x`` at the control rate (Zhang2019 (44)-(45)).

    Parameters
    ----------
    design : LQRDesign
        Continuous (or discrete) gain on a (sub-)model of the reduced system.
    period : float
        Control period [s] (default 1e-3, 1 kHz).
    s_ref : ndarray, shape (3,)
        Reference position in E [m].
    """

    design: LQRDesign
    period: float = 1e-3
    s_ref: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        if not self.period > 0:
            raise ValueError(f"LQRController: period = {self.period!r} must be > 0 s")
        self._idx = _select(self.design.model)
        self.kind = self.design.model.vehicle.kind
        self.hover = self.design.model.hover

    def initial_state(self, n: int):
        return None

    def deviation(self, y: np.ndarray) -> np.ndarray:
        """Design-state deviation from a measurement (n, 14)."""
        return measured_deviation(self.hover, y, self.s_ref)[..., self._idx]

    def command(self, t: float, y: np.ndarray, state):
        x = self.deviation(y)
        u = -x @ self.design.K.T
        return _to_command(self.design.model, self.hover, u), state


@dataclass
class DiscreteLQRKalman:
    """Discrete LQR with a steady-state Kalman filter (Zhang2019 (46)-(50)).

    Parameters
    ----------
    design : LQRDesign
        Discrete design (``design.model.dt`` is the control period).
    meas_sigma : dict
        Measurement noise standard deviations by state name (units of the state);
        the measured states are all except the velocities (48).
    act_sigma : float
        Actuator noise standard deviation [N] (50).
    s_ref : ndarray, shape (3,)
        Reference position in E [m].
    """

    design: LQRDesign
    meas_sigma: dict
    act_sigma: float
    s_ref: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        model = self.design.model
        if model.dt is None:
            raise ValueError("DiscreteLQRKalman needs a discrete design (model.dt set)")
        self.period = model.dt
        self.kind = model.vehicle.kind
        self.hover = model.hover
        self._idx = _select(model)
        self.meas_states = measured_states(model)
        missing = [s for s in self.meas_states if s not in self.meas_sigma]
        if missing:
            raise ValueError(f"DiscreteLQRKalman: meas_sigma lacks {missing}")
        sig = np.array([self.meas_sigma[s] for s in self.meas_states], dtype=float)
        self.K_f, self.C, self.P = kalman_gain(model, sig, self.act_sigma, self.meas_states)
        self._meas_idx = [model.index(s) for s in self.meas_states]

    def initial_state(self, n: int):
        m = self.design.model
        return {"xhat": np.zeros((n, m.n_states)), "u": np.zeros((n, m.B.shape[1]))}

    def command(self, t: float, y: np.ndarray, state):
        m = self.design.model
        z = measured_deviation(self.hover, y, self.s_ref)[..., self._idx][..., self._meas_idx]
        pred = state["xhat"] @ m.A.T + state["u"] @ m.B.T
        xhat = pred + (z - pred @ self.C.T) @ self.K_f.T  # (49)
        u = -xhat @ self.design.K.T  # (50) without the actuator noise (added by the actuator model)
        return _to_command(m, self.hover, u), {"xhat": xhat, "u": u}
