"""The public reference simulator's MNV law with all its parameters (SPEC §7 item 4, generalised).

:class:`MNVController` with ``reference_code=True`` fixes the gains of ``default.yaml``
(``order = 1``, ``P = (1, 1, 1)``, ``Kp = 0.5``, ``Kd = Ki = 0``, ``window = 0``, tilt limits
``[0, 30] deg``).  :class:`ReferenceMNV` is the same law (``Monospinner.control`` and
``Monospinner.motor_model`` of ``Simulator/monospinner.py``, ``evbernardes/monospinner_simulator``
commit ``c8cc03ed``) with every parameter the simulator's YAML files set, so that any of them
(:mod:`spinlin.model.reference_yaml`) can be flown; with its defaults it is
``MNVController(vehicle, reference_code=True)``.  Per control step, on the measured state:

* ``D1 = m . m_bar`` (0 when ``|D1| < 1e-5``, as coded), ``w_r = diag(P) m g R^T (m x m_bar) S / D1^n``
  with ``S = sign(D1)^(n - 1)``, i.e. BernardesThesis (8.30) with ``kappa = n - 1``, plus the code's
  ``w_spin = (m . omega / m . e_z) e_z`` (its z-only part drops out of ``f_c`` below; ``m . e_z = 0``
  (upside down, below 1e-5) makes the command NaN, as in the code);
* ``dw = w_r - omega``, ``tau_c = Kp dw + Kd (dw - dw_prev)/T + Ki sum(dw T)`` (``dw_prev = 0`` and
  the sum 0 before the first step, so ``Kd`` kicks at the first step as in the code);
* ``f_c = tau_c x e_z / h_P``; with ``window > 1`` the mean of ``f_c`` and the previous
  ``window - 1`` *filtered* commands (the code overwrites its array with the means; the command
  before the first step is 0);
* ``f = f_c + m g e_z``, rotor speed ``clip(sqrt(|f|/k_f), lo Omega_h, hi Omega_h)``,
  ``alpha = acos(f_z/|f|)``, ``beta = atan2(f_y, f_x)`` (NaN -> 0); ``alpha < alpha_min -> 0``,
  ``alpha > alpha_max -> alpha_max``.

The plant applies the direction one command late (``ActuatorModel(direction_delay=1)``); see
:func:`spinlin.sim.reference_run.build_reference_run`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ...errors import InputError
from ...model.attitude import middle_normal_vector
from ...model.noise import check_real
from ...model.rotations import quat_to_rotmat
from ...model.state import QUATERNION, RATES
from ...model.vehicle import GRAVITY, Vehicle
from .base import Controller

__all__ = ["ReferenceMNV", "SampleSchedule"]

_EZ = np.array([0.0, 0.0, 1.0])
_EPS = 1e-5  # the simulator's eps (helpers.py)


@dataclass(frozen=True, eq=False)
class SampleSchedule:
    """Goal ``m_bar`` by sample index: goal ``j`` from sample ``starts[j]`` on (the simulator's ``nmiddledot``).

    Parameters
    ----------
    m_bar : ndarray (G, 3)
        Goal middle normal vectors (unit).
    starts : ndarray (G,) of int
        First sample of each goal (increasing, ``starts[0] = 0``).
    dt : float
        Sample spacing [s]: time ``t`` is sample ``round(t / dt)``.
    """

    m_bar: np.ndarray
    starts: np.ndarray
    dt: float

    def __post_init__(self):
        mb = np.array(self.m_bar, dtype=float)
        st = np.array(self.starts, dtype=int)
        if mb.ndim != 2 or mb.shape[1] != 3 or st.shape != (mb.shape[0],) or mb.shape[0] < 1:
            raise InputError("m_bar", f"arrays of shapes {mb.shape}, {st.shape}", "need (G, 3) goals and G starts",
                             what="SampleSchedule")
        if st[0] != 0 or np.any(np.diff(st) < 0):
            raise InputError("starts", st.tolist(), "must start at 0 and not decrease", what="SampleSchedule")
        check_real("SampleSchedule", "dt", self.dt, low=0.0, strict=True, unit="s")
        object.__setattr__(self, "m_bar", mb)
        object.__setattr__(self, "starts", st)

    def index(self, t: float) -> int:
        """Goal number at time ``t`` [s]."""
        return int(np.searchsorted(self.starts, int(round(t / self.dt)), side="right") - 1)

    def __call__(self, t: float) -> np.ndarray:
        """Goal ``m_bar`` at time ``t`` [s], shape (3,)."""
        return self.m_bar[self.index(t)]


@dataclass
class ReferenceMNV(Controller):
    """The reference simulator's MNV controller (module docstring).

    Parameters
    ----------
    vehicle : Vehicle
        Swashplateless vehicle: ``mass`` (``P`` is scaled by ``m g``, the thrust offset is ``m g``),
        ``k_f``, ``rotor_speed_band`` times ``hover_rotor_speed``.
    order : int
        ``n >= 1`` of ``(m . m_bar)^n`` (thesis ``kappa = n - 1``).
    P : sequence of 3 floats
        Attitude gains, multiplied by ``m g`` [1/s per N].
    K_p, K_d, K_i : float
        Rate-PID gains [N m s], [N m s^2], [N m].
    window : int
        Moving-average length of the force command (``<= 1``: none).
    alpha_lim : (float, float)
        ``(alpha_min, alpha_max)`` [rad].
    h_P : float
        Propeller height in ``f_c = tau_c x e_z / h_P`` [m].
    m_bar : ndarray (3,) or callable t -> (3,)
        Goal (e.g. a :class:`SampleSchedule`); not re-normalised.
    period : float
        Control period = the simulator's step [s].
    """

    vehicle: Vehicle
    order: int = 1
    P: tuple = (1.0, 1.0, 1.0)
    K_p: float = 0.5
    K_d: float = 0.0
    K_i: float = 0.0
    window: int = 0
    alpha_lim: tuple = (0.0, math.radians(30.0))
    h_P: float = 0.083
    m_bar: np.ndarray | Callable[[float], np.ndarray] = field(default_factory=lambda: _EZ.copy())
    period: float = 1e-4

    def __post_init__(self):
        v = self.vehicle
        what = "ReferenceMNV"
        if v.kind != "swashplateless":
            raise InputError("vehicle", v.name, f"must be swashplateless, got kind={v.kind!r}", what=what)
        for name, low in (("order", 1), ("window", 0)):
            val = getattr(self, name)
            if isinstance(val, (bool, np.bool_)) or not isinstance(val, (int, np.integer)) or val < low:
                raise InputError(name, val, f"must be an integer >= {low}", what=what)
        for name in ("K_p", "K_d", "K_i"):
            check_real(what, name, getattr(self, name))
        check_real(what, "h_P", self.h_P, low=0.0, strict=True, unit="m")
        check_real(what, "period", self.period, low=0.0, strict=True, unit="s")
        P = np.array(self.P, dtype=float)
        lim = np.array(self.alpha_lim, dtype=float)
        if P.shape != (3,) or not np.all(np.isfinite(P)):
            raise InputError("P", self.P, "must be 3 finite numbers", what=what)
        if lim.shape != (2,) or not (0.0 <= lim[0] <= lim[1] <= np.pi):
            raise InputError("alpha_lim", self.alpha_lim, "must be (min, max) with 0 <= min <= max <= pi rad",
                             what=what)
        self.kind = "swashplateless"
        self.kappa = self.order - 1  # BernardesThesis (8.30)
        self.Omega_h = v.hover_rotor_speed
        self._Pmat = np.diag(P) * v.mass * GRAVITY  # the code: np.diag(P) * mT * g
        self._lim = lim
        self._band = (v.rotor_speed_band[0] * self.Omega_h, v.rotor_speed_band[1] * self.Omega_h)

    def goal(self, t: float) -> np.ndarray:
        """Goal ``m_bar`` at time ``t`` [s]."""
        return np.asarray(self.m_bar(t) if callable(self.m_bar) else self.m_bar, dtype=float)

    def initial_state(self, n: int):
        return {"prev_dw": np.zeros((n, 3)), "int_dw": np.zeros((n, 3)), "saturated": np.zeros(n, dtype=bool),
                "history": np.zeros((n, max(self.window - 1, 0), 3)), "count": 1}

    def saturation_flags(self, state) -> np.ndarray:
        """Members whose last command hit the tilt limits or the rotor band (clamped by the law itself)."""
        return state["saturated"]

    def desired_rates(self, q: np.ndarray, w: np.ndarray, m_bar: np.ndarray) -> np.ndarray:
        """``w_spin + S diag(P) m g R^T (m x m_bar) / D1^n`` of the code [rad/s], shape (n, 3)."""
        m = middle_normal_vector(q)
        d1 = np.sum(m * m_bar, axis=-1)
        d2 = m[:, 2]
        d1 = np.where(np.abs(d1) > _EPS, d1, 0.0)
        d2 = np.where(np.abs(d2) > _EPS, d2, 0.0)
        n = self.order
        S = np.sign(d1) ** (n - 1)
        R = quat_to_rotmat(q)
        ctrl = np.einsum("nji,nj->ni", R, np.cross(m, m_bar) / (d1 ** n)[:, None])  # R^T (m x m_bar)/D1^n
        w_spin = (np.sum(m * w, axis=-1) / d2)[:, None] * _EZ  # the code's frame-mixed m . omega; z only
        return w_spin + S[:, None] * (ctrl @ self._Pmat.T)

    def command(self, t: float, y: np.ndarray, state):
        q, w = y[..., QUATERNION], y[..., RATES]
        v = self.vehicle
        dw = self.desired_rates(q, w, self.goal(t)) - w
        der = (dw - state["prev_dw"]) / self.period
        integ = state["int_dw"] + dw * self.period
        tau = self.K_p * dw + self.K_d * der + self.K_i * integ
        f_c = np.cross(tau, _EZ) / self.h_P
        hist, count = state["history"], state["count"]
        if self.window > 1:
            k = min(count, self.window - 1)  # filtered commands kept, the first being the zero before step 1
            f_c = (hist[:, hist.shape[1] - k:].sum(axis=1) + f_c) / (k + 1)
            hist = np.concatenate([hist[:, 1:], f_c[:, None]], axis=1)
        f = f_c + v.mass * GRAVITY * _EZ
        fn = np.linalg.norm(f, axis=-1)
        rotor_raw = np.sqrt(fn / v.k_f)
        rotor = np.minimum(np.maximum(rotor_raw, self._band[0]), self._band[1])
        u = f / fn[:, None]  # as coded: ftot / norm(ftot), then acos and atan2 of its components
        alpha_raw = np.nan_to_num(np.arccos(u[:, 2]), nan=0.0)
        beta = np.nan_to_num(np.arctan2(u[:, 1], u[:, 0]), nan=0.0)
        alpha = np.where(alpha_raw < self._lim[0], 0.0, np.where(alpha_raw > self._lim[1], self._lim[1], alpha_raw))
        sat = (rotor != rotor_raw) | (alpha != alpha_raw)
        new = {"prev_dw": dw, "int_dw": integ, "saturated": sat, "history": hist, "count": count + 1}
        return np.stack([alpha, beta, rotor], axis=-1), new
