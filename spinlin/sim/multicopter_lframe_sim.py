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
from ..model.attitude import spin_axis_tilt
from ..model.state import CL
from .multicopter_sim import Flight, MulticopterSim

__all__ = ["LFrameLQRSim", "LFrameLQGSim", "lframe_initial_state", "cl_deviation", "at_thrust_limit"]


def cl_deviation(hover: MulticopterLFrameHover, X: np.ndarray) -> np.ndarray:
    """The 12 C/L deviations (Zhang2019 (32) order) of plant states ``X`` (..., 13 + N) from ``hover``.

    ``psi`` is the yaw relative to the L-frame at ``t = 0``; the other entries do not depend on the L-frame's phase.
    """
    X = np.asarray(X, dtype=float)
    xe = np.concatenate([X[..., :13], np.zeros(X.shape[:-1] + (1,))], axis=-1)
    return to_cl(hover, xe, 0.0)[..., :12]


def at_thrust_limit(mc: Multicopter, thrusts: np.ndarray, tol: float = 1e-3) -> np.ndarray:
    """Whether any working propeller's thrust is within ``tol`` [N] of its ``f_min`` or ``f_max``.

    Parameters
    ----------
    mc : Multicopter
    thrusts : ndarray, shape (..., N)
        Thrusts of all propellers [N] (e.g. ``MulticopterRun.thrusts``).
    tol : float
        [N].

    Returns
    -------
    ndarray of bool, shape (...)
    """
    a = mc.working_arrays()
    f = np.asarray(thrusts)[..., list(mc.working)]
    return np.any((f <= a["f_min"] + tol) | (f >= a["f_max"] - tol), axis=-1)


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
        return np.concatenate([cl_deviation(self.hv, X), f - self.hv.thrusts], axis=-1)[:, self.keep]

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
        return spin_axis_tilt(self.hv.n_a_B, X[..., 6:10])


class LFrameLQGSim(LFrameLQRSim):
    """The sampled-data loop of Zhang2019 (46)-(50) on the nonlinear multicopter plant: discrete LQR + Kalman filter.

    Every ``dt`` (the sample time of the design, one RK4 step): the measured states of the reduced motor-augmented
    L-frame deviation (all but the velocities, (47)-(48)) with Gaussian noise, the filter (49) fed the commanded
    input, ``f_com = f_bar - K x_hat``, the actuator noise ``w_act`` added (50), then clipped to the thrust limits and
    held for the step (commanded as body speeds from the current ``r``, as :class:`LFrameLQRSim`).  A step counts as
    saturated when any ``f_com + w_act`` lies outside its ``[f_min, f_max]`` (the event (54) predicts).

    Parameters
    ----------
    mc : Multicopter
    x0 : ndarray, shape (B, 13 + N)
    result : SaturationResult
        From :func:`~spinlin.analysis.saturation.saturation_analysis` of ``mc`` (gives ``K``, ``K_f``, ``C_d``,
        ``A_d``, ``B_d``, the noise and ``dt``).
    hover : MulticopterHover, optional
        The hover ``result`` was computed at (default: the min-power hover).
    seed : int
        Seed of the noise draws.
    noisy : bool
        Draw the sensor and actuator noise of ``result.noise`` (default); False: exact measurements and commands
        (the filter is still the one designed for that noise).
    """

    def __init__(self, mc: Multicopter, x0: np.ndarray, result, hover: MulticopterHover | None = None,
                 seed: int = 0, noisy: bool = True) -> None:
        from ..analysis.estimation import measured_states
        from ..analysis.lqr import design_model

        model = design_model(mc, lframe_hover(mc, hover))
        if result.matrices["A_d"].shape != (model.n_states, model.n_states):
            raise InputError("result", result.vehicle_name, f"is not a saturation analysis of {mc.name}")
        # the parent only checks the model and keeps K; the discrete gain K_d of `result` is applied in run()
        # (commands() is overridden), so this carrier holds no Riccati solution of its own
        cont = LQRDesign(K=result.K, S=np.zeros_like(model.A), closed_loop_eigenvalues=np.zeros(0), Q=model.A * 0,
                         R=np.eye(model.B.shape[1]), model=model)
        super().__init__(mc, x0, hover=hover, design=cont, dt=float(result.dt))
        self.res = result
        meas = measured_states(model)
        self.sig = np.array([result.noise.sigma_of(s) for s in meas]) * (1.0 if noisy else 0.0)
        self.sig_act = float(result.noise.sigma_actuator) if noisy else 0.0
        self.rng = np.random.default_rng(seed)
        self.held = np.tile(self.hv.thrusts, (self.B, 1))

    def commands(self, t_phase: float, X: np.ndarray) -> np.ndarray:
        """Body-speed commands [rad/s] of the held thrusts ``self.held`` at the current yaw rate."""
        cmd = np.zeros_like(X[:, 13:])
        cmd[:, self.work] = self.spin[:, self.work] * np.sqrt(self.held / self.kf[:, self.work]) - X[:, 12:13]
        return cmd

    def run(self, t_end: float, record_every: int = 10):
        """Sampled-data flight of ``t_end`` [s].

        Returns
        -------
        run : MulticopterRun
        saturated : dict
            Per-member fractions of the periods [-] in which a noisy command ``f_com + w_act`` left its limits:
            ``"any"`` (B,), ``"f_min"`` and ``"f_max"`` (B, n_working) per working propeller; and
            ``"mean_offset"`` (B, n_working): the mean of ``f_com + w_act - f_bar`` [N].
        """
        from .multicopter_sim import MulticopterRun, _check_time

        t_end = _check_time("t_end", t_end, self.dt)
        M, r = self.res.matrices, self.res
        A, B, C, K, Kf = M["A_d"], M["B_d"], M["C_d"], r.K, r.K_f
        lo, hi = self.fmin[:, self.work], self.fmax[:, self.work]
        n = int(round(t_end / self.dt))
        X = self.x0.copy()
        xh = np.zeros((self.B, A.shape[0]))
        sat = np.zeros(self.B)
        u = np.zeros((self.B, len(self.work)))
        sat_lo, sat_hi = np.zeros((self.B, len(self.work))), np.zeros((self.B, len(self.work)))
        offset = np.zeros((self.B, len(self.work)))
        h = self.dt
        ts, xs, fs = [0.0], [X.copy()], [self.plant_thrusts(0.0, X)]
        for i in range(n):
            z = self.state_deviation(X) @ C.T + self.rng.standard_normal((self.B, C.shape[0])) * self.sig
            if i > 0:  # (49): predict with the commanded input of the last period, correct with z
                pred = xh @ A.T + u @ B.T
                xh = pred + (z - pred @ C.T) @ Kf.T
            else:
                xh = z @ np.linalg.pinv(C).T  # first estimate: the measurement (velocities 0)
            u = -xh @ K.T
            f = self.hv.thrusts + u + self.sig_act * self.rng.standard_normal(u.shape)
            sat += np.any((f < lo) | (f > hi), axis=-1)
            sat_lo += f < lo
            sat_hi += f > hi
            offset += f - self.hv.thrusts
            self.held = np.clip(f, lo, hi)
            k1 = self.derivative(0.0, X)
            k2 = self.derivative(0.0, X + 0.5 * h * k1)
            k3 = self.derivative(0.0, X + 0.5 * h * k2)
            k4 = self.derivative(0.0, X + h * k3)
            X = X + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            X[:, 6:10] /= np.linalg.norm(X[:, 6:10], axis=-1, keepdims=True)
            if (i + 1) % record_every == 0 or i + 1 == n:
                ts.append((i + 1) * h), xs.append(X.copy()), fs.append(self.plant_thrusts(0.0, X))
        run = MulticopterRun(t=np.array(ts), x=np.stack(xs, axis=1), thrusts=np.stack(fs, axis=1),
                             diverged=~np.all(np.isfinite(X), axis=-1), dt=h)
        return run, {"any": sat / n, "f_min": sat_lo / n, "f_max": sat_hi / n, "mean_offset": offset / n}
