"""The L-frame LQR of the existing pipeline flown on the nonlinear multicopter plant (issue #13).

The plant is :class:`~spinlin.sim.multicopter_sim.MulticopterSim`'s (SPEC-multicopter §2: thrust and torque at the
air-relative speed, propeller momentum, drag (8), first-order motors on the rotor *speed*).  The controller is the
state feedback of :func:`~spinlin.analysis.lqr.lqr_for_vehicle` on the reduced motor-augmented L-frame model
(:func:`~spinlin.analysis.multicopter_lframe.lframe_model`; Zhang2019's weights), evaluated continuously inside the
right-hand side on the exact state:

* ``x = to_cl(hover, x)`` without ``psi`` (:func:`spinlin.analysis.frames.to_cl`; ``phi``, ``theta``, the position
  and velocity in C and the rates do not depend on the L-frame's phase, so the loop is autonomous), with the motor
  states ``delta f_k`` = plant thrust (4) minus the hover thrust;
* ``f_com = f_bar - K x`` clipped to ``[f_min,k, f_max,k]``, commanded as the body speed
  ``Omega_cmd = spin sqrt(f_com / kappa_f) - r`` (as the cascade does).

This is the single-rotor pipeline's position-holding LQR (Zhang2019 Sec. 4) applied to an N-propeller vehicle,
not the paper's cascade on (27): both fly the same plant.
"""

from __future__ import annotations

import numpy as np

from ..analysis.frames import from_cl, to_cl
from ..analysis.lqr import LQRDesign, lqr_for_vehicle
from ..analysis.multicopter_hover import MulticopterHover
from ..analysis.multicopter_lframe import MulticopterLFrameHover, lframe_hover
from ..errors import InputError
from ..model.multicopter import Multicopter
from ..model.rotations import quat_to_rotmat
from ..model.state import CL
from .multicopter_sim import Flight, MulticopterSim

__all__ = ["LFrameLQRSim", "lframe_initial_state"]


def lframe_initial_state(mc: Multicopter, hover: MulticopterLFrameHover, x_cl: np.ndarray) -> np.ndarray:
    """Plant state ``(d, v, q, omega, Omega)`` (13 + N) of the C/L deviation ``x_cl`` at ``t = 0``.

    Parameters
    ----------
    mc : Multicopter
    hover : MulticopterLFrameHover
    x_cl : array_like, shape (12,)
        ``(delta s^C [m], delta v^C [m/s], delta phi, theta, psi [rad], delta p, q, r [rad/s])``; the thrusts start
        at the hover's.

    Returns
    -------
    ndarray, shape (13 + N,)
        Speeds ``Omega_k = spin_k sqrt(f_bar_k / kappa_f,k) - r`` of the working propellers, 0 for failed ones.
    """
    x_cl = np.asarray(x_cl, dtype=float)
    if x_cl.shape != (12,) or not np.all(np.isfinite(x_cl)):
        raise InputError("x_cl", x_cl.tolist(), "must be 12 finite C/L deviations (Zhang2019 (32) order)")
    xe = from_cl(hover, x_cl)
    a = mc.working_arrays()
    Om = np.zeros(mc.n_propellers)
    Om[list(mc.working)] = a["spin"] * np.sqrt(hover.thrusts / a["kappa_f"]) - xe[12]
    return np.concatenate([xe[:13], Om])


class LFrameLQRSim(MulticopterSim):
    """A batch of flights of one multicopter under its L-frame LQR (module docstring).

    Parameters
    ----------
    mc : Multicopter
        Needs ``tau_mot > 0`` (motor-augmented design).
    x0 : ndarray, shape (B, 13 + N)
        Initial plant states (e.g. :func:`lframe_initial_state`).
    hover : MulticopterHover, optional
        Default: the min-power hover.
    design : LQRDesign, optional
        Continuous design on the reduced motor-augmented L-frame model (default :func:`lqr_for_vehicle`).
    dt : float
        RK4 step [s].
    """

    def __init__(self, mc: Multicopter, x0: np.ndarray, hover: MulticopterHover | None = None,
                 design: LQRDesign | None = None, dt: float = 0.002) -> None:
        if not isinstance(mc, Multicopter):
            raise InputError("vehicle", mc, "must be a spinlin.model.multicopter.Multicopter")
        if not mc.tau_mot > 0:
            raise InputError("tau_mot", mc.tau_mot, "must be > 0 s (motor-augmented L-frame design)")
        self.hv = lframe_hover(mc, hover)
        self.design = lqr_for_vehicle(mc, hover=self.hv.source) if design is None else design
        m = self.design.model
        if m.dt is not None or not (m.motor and m.reduced) or m.vehicle is not mc:
            raise InputError("design", m.states, f"must be a continuous design on the reduced motor-augmented "
                             f"L-frame model of {mc.name}")
        x0 = np.atleast_2d(np.asarray(x0, dtype=float))
        super().__init__([Flight(plant=[(0.0, mc)], control=[(0.0, None)], x0=row) for row in x0], dt=dt,
                         averaged=False)
        self.work = list(mc.working)
        self.keep = [i for i in range(12 + len(self.work)) if i != CL.PSI]

    def state_deviation(self, X: np.ndarray) -> np.ndarray:
        """Reduced C/L deviation of the design model (11 + n_working entries) at plant states ``X`` (B, 13 + N)."""
        wa = X[:, 13:] + X[:, 12:13]
        f = (self.spin * self.kf * wa * np.abs(wa))[:, self.work]
        xe = np.concatenate([X[:, :13], np.zeros((X.shape[0], 1))], axis=-1)
        xcl = to_cl(self.hv, xe, 0.0)[:, :12]
        return np.concatenate([xcl, f - self.hv.thrusts], axis=-1)[:, self.keep]

    def commands(self, t_phase: float, X: np.ndarray) -> np.ndarray:
        """Commanded body speeds ``Omega_cmd`` [rad/s] (B, N) of the L-frame LQR (module docstring)."""
        f = self.hv.thrusts - self.state_deviation(X) @ self.design.K.T
        a_lo, a_hi = self.fmin[:, self.work], self.fmax[:, self.work]
        f = np.clip(f, a_lo, a_hi)
        cmd = np.zeros_like(X[:, 13:])
        cmd[:, self.work] = self.spin[:, self.work] * np.sqrt(f / self.kf[:, self.work]) - X[:, 12:13]
        return cmd

    def tilt(self, X: np.ndarray) -> np.ndarray:
        """Angle between the primary axis ``n`` and the vertical [rad], shape (B,) (or (B, K) for records)."""
        R = quat_to_rotmat(X[..., 6:10])
        nz = np.einsum("...j,j->...", R[..., 2, :], self.hv.n_a_B)
        return np.arccos(np.clip(nz, -1.0, 1.0))
