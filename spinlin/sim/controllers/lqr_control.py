"""LQR controllers on the C/L-frame deviation (Zhang2019 Sec. 4, (44)-(50)).

The measured E-frame state is mapped to the deviation of SPEC §1 without the
L-frame phase: ``phi, theta`` from gravity seen in C (``e_z^E`` in C is
``(-sin th, sin phi cos th, cos phi cos th)``), positions/velocities rotated into C
(``R^CE`` is known from the quaternion), body rates in C, and the motor force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ...analysis.hover import HoverSolution
from ...analysis.linearize import LinearModel
from ...analysis.estimation import kalman_gain, measured_states, process_covariance
from ...analysis.lqr import LQRDesign
from ...model.rotations import quat_to_rotmat
from ...model.state import MOTOR, POSITION, QUATERNION, RATES, VELOCITY
from .base import Controller, thrust_vector_to_actuator

__all__ = ["measured_deviation", "grouped_deviation", "LQRController", "DiscreteLQRKalman", "GroupedDiscreteLQR",
           "GroupedDiscreteLQRKalman", "attitude_only_model", "kalman_gain", "GroupedLQR"]

#: Order of the measured deviation (Zhang2019 (58): the 12-state system without yaw, plus f_P).
_ALL = ("s_x", "s_y", "s_z", "v_x", "v_y", "v_z", "phi", "theta", "p", "q", "r", "f_P")
# Offsets as plain ints for the compiled row loop (numba folds them into the scalar loads):
# the E-frame state (spinlin.model.state) ...
_S, _V, _Q, _W = POSITION.start, VELOCITY.start, QUATERNION.start, RATES.start
# ... and the deviation it is mapped to.
_DS, _DV, _DPHI, _DTHETA, _DW, _DF = (_ALL.index(n) for n in ("s_x", "v_x", "phi", "theta", "p", "f_P"))


def _deviation_numpy(R_CB, s_C_bar, v_C_bar, omega_bar, f_bar, y, s_ref):
    R_EB = quat_to_rotmat(y[..., QUATERNION])
    R_CE = np.einsum("ij,...kj->...ik", R_CB, R_EB)  # R^CB (R^EB)^T
    ds = y[..., POSITION] - s_ref
    s_C = np.einsum("...ij,...j->...i", R_CE, ds) - s_C_bar
    v_C = np.einsum("...ij,...j->...i", R_CE, y[..., VELOCITY]) - v_C_bar
    ez = R_CE[..., :, 2]  # e_z^E in C
    theta = -np.arcsin(np.clip(ez[..., 0], -1.0, 1.0))
    phi = np.arctan2(ez[..., 1], ez[..., 2])
    w_C = np.einsum("ij,...j->...i", R_CB, y[..., RATES])
    w_C[..., 2] -= omega_bar
    df = y[..., MOTOR] - f_bar
    return np.concatenate([s_C, v_C, phi[..., None], theta[..., None], w_C, df[..., None]], axis=-1)


def _deviation_rows(R_CBs, s_C_bars, v_C_bars, omega_bars, f_bars, per, y, s_ref, out):  # pragma: no cover  # pragma: no mutate block
    # Same formulas as _deviation_numpy, one member per row (compiled with numba when available).
    # (Not mutated: mutmut's trampoline cannot be compiled by numba; _deviation_numpy is the tested twin.)
    # Hover arrays have a leading group axis G; member n uses group n // per.
    for n in range(y.shape[0]):
        gi = n // per
        R_CB = R_CBs[gi]
        s_C_bar = s_C_bars[gi]
        v_C_bar = v_C_bars[gi]
        omega_bar = omega_bars[gi]
        f_bar = f_bars[gi]
        qw, qx, qy, qz = y[n, _Q], y[n, _Q + 1], y[n, _Q + 2], y[n, _Q + 3]
        sc = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
        E00 = 1 - sc * (qy * qy + qz * qz); E01 = sc * (qx * qy - qw * qz); E02 = sc * (qx * qz + qw * qy)
        E10 = sc * (qx * qy + qw * qz); E11 = 1 - sc * (qx * qx + qz * qz); E12 = sc * (qy * qz - qw * qx)
        E20 = sc * (qx * qz - qw * qy); E21 = sc * (qy * qz + qw * qx); E22 = 1 - sc * (qx * qx + qy * qy)
        d0 = y[n, _S] - s_ref[0]; d1 = y[n, _S + 1] - s_ref[1]; d2 = y[n, _S + 2] - s_ref[2]
        # R^BE = (R^EB)^T: b = R^BE a has b_j = sum_k E_kj a_k
        sb0 = E00 * d0 + E10 * d1 + E20 * d2
        sb1 = E01 * d0 + E11 * d1 + E21 * d2
        sb2 = E02 * d0 + E12 * d1 + E22 * d2
        vb0 = E00 * y[n, _V] + E10 * y[n, _V + 1] + E20 * y[n, _V + 2]
        vb1 = E01 * y[n, _V] + E11 * y[n, _V + 1] + E21 * y[n, _V + 2]
        vb2 = E02 * y[n, _V] + E12 * y[n, _V + 1] + E22 * y[n, _V + 2]
        zb0, zb1, zb2 = E20, E21, E22  # e_z^E in B
        for i in range(3):
            out[n, _DS + i] = R_CB[i, 0] * sb0 + R_CB[i, 1] * sb1 + R_CB[i, 2] * sb2 - s_C_bar[i]
            out[n, _DV + i] = R_CB[i, 0] * vb0 + R_CB[i, 1] * vb1 + R_CB[i, 2] * vb2 - v_C_bar[i]
            out[n, _DW + i] = R_CB[i, 0] * y[n, _W] + R_CB[i, 1] * y[n, _W + 1] + R_CB[i, 2] * y[n, _W + 2]
        ez0 = R_CB[0, 0] * zb0 + R_CB[0, 1] * zb1 + R_CB[0, 2] * zb2
        ez1 = R_CB[1, 0] * zb0 + R_CB[1, 1] * zb1 + R_CB[1, 2] * zb2
        ez2 = R_CB[2, 0] * zb0 + R_CB[2, 1] * zb1 + R_CB[2, 2] * zb2
        out[n, _DPHI] = np.arctan2(ez1, ez2)
        out[n, _DTHETA] = -np.arcsin(min(1.0, max(-1.0, ez0)))
        out[n, _DW + 2] -= omega_bar
        out[n, _DF] = y[n, MOTOR] - f_bar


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
    if _HAVE_NUMBA and y.ndim == 2 and s_ref.shape == (3,):
        return grouped_deviation(hover.R_CB[None], np.asarray(hover.s_C, float)[None],
                                 np.asarray(hover.v_C, float)[None], np.array([hover.omega_bar], float),
                                 np.array([hover.thrust], float), y.shape[0], y, s_ref)
    return _deviation_numpy(np.asarray(hover.R_CB), np.asarray(hover.s_C, float), np.asarray(hover.v_C, float),
                            float(hover.omega_bar), float(hover.thrust), y, s_ref)


def grouped_deviation(R_CB, s_C, v_C, omega_bar, thrust, per: int, y: np.ndarray, s_ref: np.ndarray) -> np.ndarray:
    """:func:`measured_deviation` for ``G`` hovers, each used by a block of ``per`` consecutive rows of ``y``.

    Parameters
    ----------
    R_CB : ndarray (G, 3, 3); s_C, v_C : ndarray (G, 3) [m], [m/s]; omega_bar, thrust : ndarray (G,)
    per : int
        Rows per group (``y.shape[0] = G per``).
    y : ndarray (N, 14)
    s_ref : ndarray (3,) [m]
    """
    y = np.ascontiguousarray(y, dtype=float)
    out = np.empty((y.shape[0], len(_ALL)))
    args = (np.ascontiguousarray(R_CB, dtype=float), np.ascontiguousarray(s_C, dtype=float),
            np.ascontiguousarray(v_C, dtype=float), np.ascontiguousarray(omega_bar, dtype=float),
            np.ascontiguousarray(thrust, dtype=float))
    if _HAVE_NUMBA:
        _deviation_rows(*args, int(per), y, np.asarray(s_ref, dtype=float), out)
        return out
    for gi in range(args[0].shape[0]):  # pragma: no cover - numpy fallback
        sl = slice(gi * per, (gi + 1) * per)
        out[sl] = _deviation_numpy(args[0][gi], args[1][gi], args[2][gi], args[3][gi], args[4][gi], y[sl], s_ref)
    return out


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
class LQRController(Controller):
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


class GroupedDiscreteLQR(Controller):
    """Base of the grouped discrete LQR loops: ``G`` designs, ``per`` vehicles each, flown at once.

    Design ``g`` drives the rows ``g per ... (g + 1) per - 1`` of the batch (a design sweep:
    Zhang2019 Sec. 5.2.2 flies 200 perturbed vehicles with each position's nominal
    controller), so that every design point advances in one simulation.  Holds the designs'
    ``A``, ``B``, ``K`` (stacked ``(G, ...)``), the hovers, the measured deviation of each group
    (:func:`grouped_deviation`) and the map of the input ``u`` to the actuator command (45); the
    subclasses say how ``u`` is computed.

    Parameters
    ----------
    designs : sequence of LQRDesign
        Discrete designs with the same states, inputs and sample time.
    per : int or None
        Vehicles per design; None (one design only) accepts any batch size.
    s_ref : array_like (3,), optional
        Reference position in E [m].
    """

    #: Name used in the error messages.
    _name = "GroupedDiscreteLQR"

    def __init__(self, designs, per: int | None, s_ref=None):
        designs = list(designs)
        if not designs:
            raise ValueError(f"{self._name}: need at least one design")
        m0 = designs[0].model
        if m0.dt is None:
            raise ValueError(f"{self._name.removeprefix('Grouped')} needs a discrete design (model.dt set)")
        for d in designs:
            if d.model.dt != m0.dt or d.model.states != m0.states or d.model.vehicle.kind != m0.vehicle.kind:
                raise ValueError(f"{self._name}: designs differ in dt, states or vehicle kind")
        if per is None and len(designs) != 1:
            raise ValueError(f"{self._name}: per=None needs exactly one design")
        if per is not None and not (isinstance(per, (int, np.integer)) and per >= 1):
            raise ValueError(f"{self._name}: per = {per!r} must be an integer >= 1")
        self.designs = designs
        self.per = per
        self.s_ref = np.zeros(3) if s_ref is None else np.asarray(s_ref, dtype=float)
        self.period = m0.dt
        self.kind = m0.vehicle.kind
        self._idx = _select(m0)
        self.A = np.array([d.model.A for d in designs])
        self.B = np.array([d.model.B for d in designs])
        self.K = np.array([d.K for d in designs])
        hs = [d.model.hover for d in designs]
        self._hover = tuple(np.array([getattr(h, k) for h in hs], dtype=float)
                            for k in ("R_CB", "s_C", "v_C", "omega_bar", "thrust", "n_P_C"))
        self._k_f = m0.vehicle.k_f

    def _groups(self, n: int) -> tuple[int, int]:
        G = len(self.designs)
        per = n if self.per is None else self.per
        if G * per != n:
            raise ValueError(f"{self._name}: batch of {n} vehicles, expected {G} x {per}")
        return G, per

    def _deviation(self, y: np.ndarray, per: int) -> np.ndarray:
        """Design-state deviation (N, n) of the measurement ``y`` (N, 14), each group about its own hover."""
        R_CB, s_C, v_C, wbar, fbar, _ = self._hover
        return grouped_deviation(R_CB, s_C, v_C, wbar, fbar, per, y, self.s_ref)[:, self._idx]

    def _command(self, u: np.ndarray) -> np.ndarray:
        """Actuator command of the inputs ``u`` (G, per, m) about each group's hover (45)."""
        R_CB, fbar, nPC = self._hover[0], self._hover[4], self._hover[5]
        if self.kind == "fixed-axis":
            return (fbar[:, None, None] + u).reshape(-1, 1)  # (45)
        F_C = fbar[:, None, None] * nPC[:, None, :] + u
        F_B = np.einsum("gji,gnj->gni", R_CB, F_C)
        return thrust_vector_to_actuator(F_B.reshape(-1, 3), self._k_f)


class GroupedDiscreteLQRKalman(GroupedDiscreteLQR):
    """``G`` discrete LQR + steady-state Kalman designs (Zhang2019 (46)-(50)) flown at once.

    Design ``g`` drives the rows ``g per ... (g + 1) per - 1`` of the batch (see
    :class:`GroupedDiscreteLQR`).

    Parameters
    ----------
    designs : sequence of LQRDesign
        Discrete designs with the same states, inputs and sample time.
    per : int or None
        Vehicles per design; None (one design only) accepts any batch size.
    meas_sigma : dict
        Measurement noise standard deviations by state name (units of the state);
        the measured states are all except the velocities (48).
    act_sigma : float
        Actuator noise standard deviation [N] (50), the filter's process noise.
    s_ref : array_like (3,), optional
        Reference position in E [m].
    process_noise : float, array_like (n,) or (n, n), optional
        Further process noise ``Q_w`` of the filter on every state
        (:func:`~spinlin.analysis.estimation.process_covariance`: per-step sigmas in state units, or
        the covariance); None: the actuator noise only, (51).
    gains : sequence of (K_f, C, P), optional
        :func:`~spinlin.analysis.estimation.kalman_gain` of each design with these noises, when the
        caller has them already (not recomputed; not checked).
    """

    _name = "GroupedDiscreteLQRKalman"

    def __init__(self, designs, per: int | None, meas_sigma: dict, act_sigma: float, s_ref=None, *,
                 process_noise=None, gains=None):
        super().__init__(designs, per, s_ref)
        m0 = self.designs[0].model
        self.meas_sigma = dict(meas_sigma)
        self.act_sigma = float(act_sigma)
        self.meas_states = measured_states(m0)
        missing = [s for s in self.meas_states if s not in self.meas_sigma]
        if missing:
            raise ValueError(f"DiscreteLQRKalman: meas_sigma lacks {missing}")
        self.process_noise = process_covariance(process_noise, m0)
        if gains is None:
            sig = np.array([self.meas_sigma[s] for s in self.meas_states], dtype=float)
            gains = [kalman_gain(d.model, sig, self.act_sigma, self.meas_states, process_cov=self.process_noise)
                     for d in self.designs]
        elif len(gains) != len(self.designs):
            raise ValueError(f"{self._name}: {len(gains)} gains for {len(self.designs)} designs")
        self.K_fs = np.array([g[0] for g in gains])  # (G, n, p)
        self.C = gains[0][1]
        self.Ps = np.array([g[2] for g in gains])
        self._meas_idx = [m0.index(s) for s in self.meas_states]

    def initial_state(self, n: int):
        self._groups(n)
        return {"xhat": np.zeros((n, self.A.shape[1])), "u": np.zeros((n, self.B.shape[2]))}

    def command(self, t: float, y: np.ndarray, state):
        G, per = self._groups(y.shape[0])
        dev = self._deviation(y, per)
        z = dev[:, self._meas_idx].reshape(G, per, -1)
        n, m = self.A.shape[1], self.B.shape[2]
        xh0 = np.asarray(state["xhat"]).reshape(G, per, n)
        u0 = np.asarray(state["u"]).reshape(G, per, m)
        pred = xh0 @ np.swapaxes(self.A, 1, 2) + u0 @ np.swapaxes(self.B, 1, 2)
        xhat = pred + (z - pred @ self.C.T) @ np.swapaxes(self.K_fs, 1, 2)  # (49)
        u = -xhat @ np.swapaxes(self.K, 1, 2)  # (50) without w_act (added by the actuator model)
        return self._command(u), {"xhat": xhat.reshape(-1, n), "u": u.reshape(-1, m)}


class DiscreteLQRKalman(GroupedDiscreteLQRKalman):
    """Discrete LQR with a steady-state Kalman filter (Zhang2019 (46)-(50)) for any batch size.

    Parameters
    ----------
    design : LQRDesign
        Discrete design (``design.model.dt`` is the control period).
    meas_sigma : dict
        Measurement noise standard deviations by state name (units of the state);
        the measured states are all except the velocities (48).
    act_sigma : float
        Actuator noise standard deviation [N] (50).
    s_ref : array_like (3,), optional
        Reference position in E [m].
    """

    def __init__(self, design: LQRDesign, meas_sigma: dict, act_sigma: float, s_ref=None):
        super().__init__([design], None, meas_sigma, act_sigma, s_ref)
        self.design = design
        self.hover = design.model.hover
        self.K_f, self.P = self.K_fs[0], self.Ps[0]


class GroupedLQR(Controller):
    """``G`` static LQR gains (Zhang2019 (44)-(45)) on one hover, flown at once.

    Group ``g`` drives rows ``g per ... (g + 1) per - 1``.  Gains designed on a sub-model (e.g. the
    attitude-only model) are embedded with zero columns in the deviation of the largest model, so
    attitude-only and position-holding designs share one evaluation per control period.

    Parameters
    ----------
    designs : sequence of LQRDesign
        Continuous or discrete designs of the same vehicle and hover, with the same inputs.
    per : int
        Members per design.
    period : float
        Control period [s].
    s_ref : array_like (3,), optional
        Reference position in E [m].
    """

    def __init__(self, designs, per: int, period: float = 1e-3, s_ref=None):
        designs = list(designs)
        if not designs:
            raise ValueError("GroupedLQR: need at least one design")
        if not (isinstance(per, (int, np.integer)) and per >= 1):
            raise ValueError(f"GroupedLQR: per = {per!r} must be an integer >= 1")
        if not period > 0:
            raise ValueError(f"GroupedLQR: period = {period!r} must be > 0 s")
        m0 = max((d.model for d in designs), key=lambda m: m.n_states)
        h0 = m0.hover
        for d in designs:
            h = d.model.hover
            same = (np.allclose(h.R_CB, h0.R_CB) and math.isclose(h.thrust, h0.thrust)
                    and math.isclose(h.omega_bar, h0.omega_bar))
            if d.model.inputs != m0.inputs or not same:
                raise ValueError("GroupedLQR: designs differ in inputs or hover")
            if not set(d.model.states) <= set(m0.states):
                raise ValueError(f"GroupedLQR: states {d.model.states} not within {m0.states}")
        self.model, self.hover, self.per, self.period = m0, m0.hover, int(per), float(period)
        self.kind = m0.vehicle.kind
        self.s_ref = np.zeros(3) if s_ref is None else np.asarray(s_ref, dtype=float)
        self._idx = _select(m0)
        K = np.zeros((len(designs), len(m0.inputs), m0.n_states))
        for g, d in enumerate(designs):
            K[g][:, [m0.index(s) for s in d.model.states]] = d.K
        self.K = np.repeat(K, per, axis=0)  # (N, m, n)

    def initial_state(self, n: int):
        if n != self.K.shape[0]:
            raise ValueError(f"GroupedLQR: built for {self.K.shape[0]} members, got {n}")
        return None

    def command(self, t: float, y: np.ndarray, state):
        x = measured_deviation(self.hover, y, self.s_ref)[..., self._idx]
        u = -np.einsum("nij,nj->ni", self.K, x)
        return _to_command(self.model, self.hover, u), state
