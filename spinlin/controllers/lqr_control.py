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


def measured_deviation(hover: HoverSolution, y: np.ndarray, s_ref: np.ndarray | None = None) -> np.ndarray:
    """C-frame deviation ``(ds^C, dv^C, dphi, dtheta, dp, dq, dr, df_P)`` (12) from a measured E-frame state.

    Parameters
    ----------
    hover : HoverSolution
        Equilibrium of the (nominal) vehicle.
    y : ndarray, shape (..., 14)
        Measured ``(s^E, v^E, q_B^E, omega^B, f_P)``.
    s_ref : ndarray, shape (3,) or (..., 3), optional
        Reference position (centre of the hover circle) in E [m]; default 0.

    Returns
    -------
    ndarray, shape (..., 12)
        In the state order of Zhang2019 (58) (yaw omitted).
    """
    y = np.asarray(y, dtype=float)
    R_EB = quat_to_rotmat(y[..., 6:10])
    R_CE = np.einsum("ij,...kj->...ik", hover.R_CB, R_EB)  # R^CB (R^EB)^T
    ds = y[..., 0:3] if s_ref is None else y[..., 0:3] - s_ref
    s_C = np.einsum("...ij,...j->...i", R_CE, ds) - hover.s_C
    v_C = np.einsum("...ij,...j->...i", R_CE, y[..., 3:6]) - hover.v_C
    ez = R_CE[..., :, 2]  # e_z^E in C
    theta = -np.arcsin(np.clip(ez[..., 0], -1.0, 1.0))
    phi = np.arctan2(ez[..., 1], ez[..., 2])
    w_C = np.einsum("ij,...j->...i", hover.R_CB, y[..., 10:13])
    w_C[..., 2] -= hover.omega_bar
    df = y[..., 13] - hover.thrust
    return np.concatenate([s_C, v_C, phi[..., None], theta[..., None], w_C, df[..., None]], axis=-1)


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
