"""Nonlinear closed-loop simulation of multicopters with N parallel propellers and the failsafe switch of
Mueller2016 Sec. 5.4 (SPEC-multicopter §2, §4, §5.4; issue #13).

Plant (SPEC-multicopter §2), per batch member, state ``x = (d^E, v^E, q_B^E, omega^B, Omega)`` (3 + 3 + 4 + 3 + N):

* translation (1): ``m v' = z_B^E sum_i f_i + m g^E`` (E is z-up, ``g^E = (0, 0, -9.81)``; no translational drag);
* attitude (2) as the unit quaternion ``q' = q (0, omega) / 2`` (re-normalised after every step);
* rotation (3) with the propellers' inertial spin ``w_PiE = (Omega_i + r) z_B``:
  ``I_full omega' = sum_i (r_i x z_B) f_i + z_B sum_i tau_i - |omega| K_d omega - omega x (I_eff omega + h z_B)
  - z_B sum_i I_P,i Omega_i'``, ``h = sum_i I_P,i (Omega_i + r)``, ``I_eff = I_B + sum_i I_Pd,i diag(1, 1, 0)``,
  ``I_full = I_eff + sum_i I_P,i z_B z_B^T``;
* thrust and torque (4)-(5) at the air-relative speed ``w_i = Omega_i + r``: ``f_i = spin_i kappa_f w_i |w_i|``,
  ``tau_i = -kappa_tau w_i |w_i|``; drag (8);
* first-order motors ``Omega_i' = (Omega_cmd,i - Omega_i) / tau_mot`` (15 ms for the catalogue vehicles);
* a failed propeller (plant phase) gives no thrust, torque or inertia (§2.8).

Controller (SPEC-multicopter §4, the paper's cascade), evaluated continuously inside the right-hand side:

* outer position loop, second order (``omega_n = 1.5 rad/s``, ``zeta = 0.7``, Sec. 5.4):
  ``a_des = -omega_n^2 (d - d_ref) - 2 zeta omega_n v``; by (20), ``n_des^E = (a_des - g)/|a_des - g|`` and
  ``f_Sigma = m |a_des - g| / (z_B . n)``;
* inner LQR on (27) about the mode's hover (:func:`~spinlin.analysis.multicopter_lqr.multicopter_lqr`):
  ``xi = (eta1, eta2, alpha1, alpha2, alpha3 - n . omega_bar)`` with ``n_des^C = C^{CB} C^{BE} n_des^E`` (21)-(24);
  thrusts ``f = f_bar f_Sigma / sum f_bar + T u``, ``u = -K xi`` (25)-(26) (the hover thrusts scaled to the
  commanded total, so ``T u`` keeps it); clipped to ``[f_min, f_max]``; commanded body speed from (4) at the
  air-relative speed, ``Omega_cmd = spin sqrt(f / kappa_f) - r``.
* The pre-failure controller is the same LQR on (27) at the nominal ``omega_bar = 0`` hover (C = B), with the
  yaw-rate fix of :mod:`spinlin.analysis.multicopter_lqr`.

Integration: fixed-step RK4 (``dt``), vectorised over the batch; plant and controller phases switch at step
boundaries (switch times must be multiples of ``dt``).  :meth:`MulticopterSim.derivative` is the right-hand
side for a cross-check with :func:`scipy.integrate.solve_ivp`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..analysis.multicopter_attitude import control_frame, input_map
from ..analysis.multicopter_hover import MulticopterHover, solve_multicopter_hover
from ..analysis.multicopter_lqr import MulticopterLQR, multicopter_lqr
from ..errors import InputError
from ..model.multicopter import Multicopter
from ..model.rotations import quat_mul, quat_to_rotmat, rotmat_to_quat
from ..model.vehicle import GRAVITY

__all__ = ["HoverController", "hover_controller", "Flight", "MulticopterSim", "MulticopterRun", "hover_state",
           "failsafe_flight", "rate_components", "OMEGA_N", "ZETA"]

#: Outer position loop of Mueller2016 Sec. 5.4: natural frequency [rad/s] and damping ratio [-].
OMEGA_N = 1.5
ZETA = 0.7
_G = np.array([0.0, 0.0, -GRAVITY])
_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, eq=False)
class HoverController:
    """One mode of the cascade: the LQR on (27) about one hover of one (possibly failed) vehicle.

    Attributes
    ----------
    vehicle : Multicopter
        The vehicle the mode is designed for (its failed propellers get zero command).
    hover : MulticopterHover
    lqr : MulticopterLQR
    G : ndarray, shape (N, 5)
        ``T K`` padded with zero rows for failed propellers: ``delta f = -G xi`` [N per state unit].
    C_CB : ndarray, shape (3, 3)
        Control frame (21) [-].
    """

    vehicle: Multicopter
    hover: MulticopterHover
    lqr: MulticopterLQR
    G: np.ndarray
    C_CB: np.ndarray

    @property
    def alpha3(self) -> float:
        """``n . omega_bar`` [rad/s] (24)."""
        return float(self.hover.n @ self.hover.omega_B)

    @property
    def zn(self) -> float:
        """``z_B . n`` [-] of (20)."""
        return float(self.hover.n[2])


def hover_controller(mc: Multicopter, hover: MulticopterHover | None = None, rule: str = "min-power") -> HoverController:
    """The cascade's inner mode for ``mc`` about ``hover`` (default: the ``rule`` hover) with the paper's LQR.

    Parameters
    ----------
    mc : Multicopter
    hover : MulticopterHover, optional
    rule : str
        Hover selection rule when ``hover`` is None (SPEC-multicopter §3.4).

    Returns
    -------
    HoverController
    """
    if not isinstance(mc, Multicopter):
        raise InputError("vehicle", mc, "must be a spinlin.model.multicopter.Multicopter")
    if hover is None:
        hover = solve_multicopter_hover(mc, rule)
    lqr = multicopter_lqr(mc, hover)
    work = list(mc.working)
    G = np.zeros((mc.n_propellers, 5))
    G[work] = input_map(len(work)) @ lqr.design.K
    return HoverController(vehicle=mc, hover=hover, lqr=lqr, G=G, C_CB=control_frame(hover.n))


@dataclass(frozen=True, eq=False)
class Flight:
    """One batch member: plant phases, controller phases and the initial state.

    Attributes
    ----------
    plant : sequence of (float, Multicopter)
        ``(t_start [s], vehicle)``; the first starts at 0; the vehicles differ only in ``failed``.
    control : sequence of (float, HoverController or None)
        ``(t_start [s], mode)``; None = open loop with the constant commands ``omega_cmd``.
    x0 : ndarray, shape (13 + N,)
        Initial state ``(d [m], v [m/s], q [-], omega [rad/s], Omega [rad/s])``.
    omega_cmd : ndarray, shape (N,), optional
        Body-relative speed commands [rad/s] of the open-loop phases (default: ``x0``'s speeds).
    target : ndarray, shape (3,)
        Position reference ``d_ref`` [m].
    """

    plant: Sequence
    control: Sequence
    x0: np.ndarray
    omega_cmd: np.ndarray | None = None
    target: tuple = (0.0, 0.0, 0.0)


@dataclass(frozen=True, eq=False)
class MulticopterRun:
    """Recorded closed-loop flights.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Record times [s].
    x : ndarray, shape (B, K, 13 + N)
        States (units as :class:`Flight`); NaN after a member diverged.
    thrusts : ndarray, shape (B, K, N)
        Plant thrusts [N].
    diverged : ndarray, shape (B,)
        Non-finite state or ``|omega| > 1e3 rad/s``.
    dt : float
        Integration step [s].
    """

    t: np.ndarray
    x: np.ndarray
    thrusts: np.ndarray
    diverged: np.ndarray
    dt: float

    @property
    def position(self) -> np.ndarray:
        """``d^E`` [m], shape (B, K, 3)."""
        return self.x[..., 0:3]

    @property
    def rates(self) -> np.ndarray:
        """``omega^B`` [rad/s], shape (B, K, 3)."""
        return self.x[..., 10:13]

    @property
    def speeds(self) -> np.ndarray:
        """Body-relative signed speeds ``Omega`` [rad/s], shape (B, K, N)."""
        return self.x[..., 13:]


def _check_time(name: str, v, dt: float) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v) or v < 0:
        raise InputError(name, v, "must be a finite time >= 0 [s]")
    k = round(v / dt)
    if abs(k * dt - v) > 1e-9 * max(1.0, v):
        raise InputError(name, v, f"must be a multiple of dt = {dt} s (phases switch at step boundaries)")
    return float(v)


def _phases(name: str, seq, dt: float) -> tuple[list[float], list]:
    if not seq:
        raise InputError(name, seq, "needs at least one (t_start, item) phase")
    times = [_check_time(f"{name}[{k}].t", t, dt) for k, (t, _) in enumerate(seq)]
    if times[0] != 0.0 or any(b <= a for a, b in zip(times, times[1:])):
        raise InputError(name, times, "phase start times must begin at 0 and increase")
    return times, [item for _, item in seq]


class MulticopterSim:
    """Batch of :class:`Flight` s of vehicles with the same number of propellers (module docstring).

    Parameters
    ----------
    flights : sequence of Flight
    dt : float
        RK4 step [s] (> 0).
    omega_n, zeta : float
        Outer position loop [rad/s], [-].
    averaged : bool
        The outer loop acts on the revolution-averaged position and velocity, i.e. the state minus the current
        mode's hover circle ``rho(C^{EB})``, ``rho'(C^{EB})`` of :func:`hover_state` (default).  False: on the
        instantaneous ``d, v``; the circle's velocity (0.11 m/s for one failed propeller) then reads as an error,
        constant in the spinning body, and the vehicle settles at a neighbouring relative equilibrium.
    """

    def __init__(self, flights: Sequence[Flight], dt: float = 0.002, *, omega_n: float = OMEGA_N,
                 zeta: float = ZETA, averaged: bool = True) -> None:
        if isinstance(dt, bool) or not isinstance(dt, numbers.Real) or not (0 < dt <= 0.05):
            raise InputError("dt", dt, "must be a step in (0, 0.05] s")
        for nm, v in (("omega_n", omega_n), ("zeta", zeta)):
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (0 < v < np.inf):
                raise InputError(nm, v, "must be a finite number > 0")
        if not flights or not all(isinstance(f, Flight) for f in flights):
            raise InputError("flights", flights, "must be a non-empty sequence of Flight")
        if not isinstance(averaged, (bool, np.bool_)):
            raise InputError("averaged", averaged, "must be True or False")
        self.dt, self.omega_n, self.zeta, self.averaged = float(dt), float(omega_n), float(zeta), bool(averaged)
        self._build(flights)

    # ---------------------------------------------------------------------------------------- set-up
    def _build(self, flights: Sequence[Flight]) -> None:
        ptimes, ctimes, plants, ctrls = [], [], [], []
        for b, f in enumerate(flights):
            pt, pv = _phases(f"flights[{b}].plant", f.plant, self.dt)
            ct, cv = _phases(f"flights[{b}].control", f.control, self.dt)
            ptimes.append(pt), ctimes.append(ct), plants.append(pv), ctrls.append(cv)
        N = plants[0][0].n_propellers
        if any(v.n_propellers != N for pv in plants for v in pv):
            raise InputError("flights", N, "every vehicle of the batch must have the same number of propellers")
        B, P, C = len(flights), max(map(len, ptimes)), max(map(len, ctimes))
        pad = lambda ts, n: ts + [np.inf] * (n - len(ts))  # noqa: E731
        self.ptimes = np.array([pad(t, P) for t in ptimes])
        self.ctimes = np.array([pad(t, C) for t in ctimes])
        self.N, self.B = N, B
        base = [pv[0] for pv in plants]
        arr = lambda k: np.array([[float(getattr(p, k)) for p in v.propellers] for v in base])  # noqa: E731
        self.spin, self.kf, self.ktau, self.IP = arr("spin"), arr("kappa_f"), arr("kappa_tau"), arr("I_P")
        self.fmin, self.fmax = arr("f_min"), arr("f_max")
        IPd = arr("I_Pd")
        pos = np.array([[p.position for p in v.propellers] for v in base])
        self.arm = np.stack([pos[..., 1], -pos[..., 0], np.zeros(pos.shape[:2])], axis=-1)  # r_i x z_B
        self.mass = np.array([v.mass for v in base])
        self.Kd = np.array([v.K_d for v in base])
        self.tau = np.array([v.tau_mot for v in base])
        if np.any(self.tau <= 0):
            raise InputError("tau_mot", self.tau.tolist(), "must be > 0 for the motor model")
        self.alive = np.ones((B, P, N))
        self.I_eff = np.zeros((B, P, 3, 3))
        self.I_inv = np.zeros((B, P, 3, 3))
        dxy, dz = np.diag([1.0, 1.0, 0.0]), np.diag([0.0, 0.0, 1.0])
        for b, pv in enumerate(plants):
            for k in range(P):
                v = pv[min(k, len(pv) - 1)]
                self._same_body(base[b], v, b)
                al = np.array([0.0 if p.failed else 1.0 for p in v.propellers])
                self.alive[b, k] = al
                self.I_eff[b, k] = v.inertia + np.sum(al * IPd[b]) * dxy
                self.I_inv[b, k] = np.linalg.inv(self.I_eff[b, k] + np.sum(al * self.IP[b]) * dz)
        self._controllers(flights, ctrls, C)
        self.x0 = np.array([np.asarray(f.x0, dtype=float) for f in flights])
        if self.x0.shape != (B, 13 + N) or not np.all(np.isfinite(self.x0)):
            raise InputError("x0", self.x0.shape, f"must be finite with shape ({13 + N},) per flight")

    @staticmethod
    def _same_body(a: Multicopter, v: Multicopter, b: int) -> None:
        same = (a.mass == v.mass and np.array_equal(a.inertia, v.inertia) and np.array_equal(a.K_d, v.K_d)
                and all(np.array_equal(p.position, q.position) and p.spin == q.spin and p.kappa_f == q.kappa_f
                        and p.kappa_tau == q.kappa_tau and p.I_P == q.I_P and p.I_Pd == q.I_Pd
                        for p, q in zip(a.propellers, v.propellers)))
        if not same:
            raise InputError(f"flights[{b}].plant", v.name, "plant phases must differ only in failed propellers")

    def _controllers(self, flights, ctrls, C: int) -> None:
        B, N = self.B, self.N
        self.open_loop = np.zeros((B, C), dtype=bool)
        self.G, self.CCB = np.zeros((B, C, N, 5)), np.tile(np.eye(3), (B, C, 1, 1))
        self.fbar, self.cmask = np.zeros((B, C, N)), np.zeros((B, C, N))
        self.a3, self.zn, self.fsum = np.zeros((B, C)), np.ones((B, C)), np.ones((B, C))
        self.cmd = np.zeros((B, N))
        self.target = np.zeros((B, 3))
        for b, (f, cv) in enumerate(zip(flights, ctrls)):
            self.cmd[b] = f.x0[13:] if f.omega_cmd is None else np.asarray(f.omega_cmd, dtype=float)
            self.target[b] = np.asarray(f.target, dtype=float)
            for k in range(C):
                m = cv[min(k, len(cv) - 1)]
                if m is None:
                    self.open_loop[b, k] = True
                    continue
                if not isinstance(m, HoverController) or m.vehicle.n_propellers != N:
                    raise InputError(f"flights[{b}].control[{k}]", m, "must be a HoverController of the batch's N or None")
                self.G[b, k], self.CCB[b, k] = m.G, m.C_CB
                self.fbar[b, k] = m.hover.thrusts
                self.cmask[b, k] = [0.0 if p.failed else 1.0 for p in m.vehicle.propellers]
                self.a3[b, k], self.zn[b, k], self.fsum[b, k] = m.alpha3, m.zn, float(np.sum(m.hover.thrusts))

    # ---------------------------------------------------------------------------------------- dynamics
    def _phase_index(self, times: np.ndarray, t: float) -> np.ndarray:
        return np.sum(times <= t + 1e-12, axis=1) - 1

    def commands(self, t_phase: float, X: np.ndarray) -> np.ndarray:
        """Commanded body-relative speeds ``Omega_cmd`` [rad/s], shape (B, N), of the cascade at state ``X``.

        Parameters
        ----------
        t_phase : float
            Time that selects the controller phase [s].
        X : ndarray, shape (B, 13 + N)
        """
        b = np.arange(self.B)
        k = self._phase_index(self.ctimes, t_phase)
        d, v, q, w = X[:, 0:3], X[:, 3:6], X[:, 6:10], X[:, 10:13]
        R = quat_to_rotmat(q)
        if self.averaged:
            # the mode's hover circle (hover_state): remove rho(R), rho'(R) so the loop sees the revolution average
            a3 = self.a3[b, k]
            a_h = (self.fsum[b, k] / self.mass)[:, None] * R[:, :, 2] * np.array([1.0, 1.0, 0.0])
            inv = np.where(np.abs(a3) > 1e-12, 1.0 / np.where(np.abs(a3) > 1e-12, a3, 1.0), 0.0)[:, None]
            d = d + a_h * inv ** 2
            v = v + np.cross(_Z, a_h) * inv
        a_des = -self.omega_n ** 2 * (d - self.target) - 2 * self.zeta * self.omega_n * v
        F = a_des - _G
        Fn = np.linalg.norm(F, axis=-1)
        nB = np.einsum("bji,bj->bi", R, F / Fn[:, None])
        CCB = self.CCB[b, k]
        nC = np.einsum("bij,bj->bi", CCB, nB)
        wC = np.einsum("bij,bj->bi", CCB, w)
        xi = np.concatenate([nC[:, :2], wC[:, :2], (wC[:, 2] - self.a3[b, k])[:, None]], axis=-1)
        fsum = self.mass * Fn / self.zn[b, k]
        f = self.fbar[b, k] * (fsum / self.fsum[b, k])[:, None] - np.einsum("bij,bj->bi", self.G[b, k], xi)
        mask = self.cmask[b, k]
        f = np.where(mask > 0, np.clip(f, self.fmin, self.fmax), 0.0)
        cmd = mask * (self.spin * np.sqrt(f / self.kf) - w[:, 2:3])
        return np.where(self.open_loop[b, k][:, None], self.cmd, cmd)

    def plant_thrusts(self, t_phase: float, X: np.ndarray) -> np.ndarray:
        """Thrusts (4) ``f_i = spin_i kappa_f w_i |w_i|`` at the air-relative speed [N], shape (B, N)."""
        al = self.alive[np.arange(self.B), self._phase_index(self.ptimes, t_phase)]
        wa = X[:, 13:] + X[:, 12:13]
        return al * self.spin * self.kf * wa * np.abs(wa)

    def derivative(self, t_phase: float, X: np.ndarray) -> np.ndarray:
        """Closed-loop ``dx/dt`` (module docstring), shape (B, 13 + N).

        Parameters
        ----------
        t_phase : float
            Time that selects the plant and controller phases [s] (the dynamics are otherwise autonomous).
        X : ndarray, shape (B, 13 + N)
        """
        b = np.arange(self.B)
        kp = self._phase_index(self.ptimes, t_phase)
        al = self.alive[b, kp]
        v, q, w, Om = X[:, 3:6], X[:, 6:10], X[:, 10:13], X[:, 13:]
        Om_dot = (self.commands(t_phase, X) - Om) / self.tau[:, None]
        wa = Om + w[:, 2:3]
        s = wa * np.abs(wa)
        f = al * self.spin * self.kf * s
        tau_z = -np.sum(al * self.ktau * s, axis=-1)
        h = np.sum(al * self.IP * wa, axis=-1)
        L = np.einsum("bij,bj->bi", self.I_eff[b, kp], w)
        L[:, 2] += h
        M = np.einsum("bn,bni->bi", f, self.arm) - np.linalg.norm(w, axis=-1)[:, None] * \
            np.einsum("bij,bj->bi", self.Kd, w) - np.cross(w, L)
        M[:, 2] += tau_z - np.sum(al * self.IP * Om_dot, axis=-1)
        w_dot = np.einsum("bij,bj->bi", self.I_inv[b, kp], M)
        R = quat_to_rotmat(q)
        v_dot = R[:, :, 2] * (np.sum(f, axis=-1) / self.mass)[:, None] + _G
        q_dot = 0.5 * quat_mul(q, np.concatenate([np.zeros((self.B, 1)), w], axis=-1))
        return np.concatenate([v, v_dot, q_dot, w_dot, Om_dot], axis=-1)

    # ---------------------------------------------------------------------------------------- integration
    def run(self, t_end: float, record_every: int = 10) -> MulticopterRun:
        """Fixed-step RK4 from ``x0`` to ``t_end`` [s], recording every ``record_every`` steps.

        Returns
        -------
        MulticopterRun
        """
        t_end = _check_time("t_end", t_end, self.dt)
        if isinstance(record_every, bool) or not isinstance(record_every, numbers.Integral) or record_every < 1:
            raise InputError("record_every", record_every, "must be an integer >= 1")
        n = int(round(t_end / self.dt))
        X = self.x0.copy()
        dead = np.zeros(self.B, dtype=bool)
        ts, xs, fs = [0.0], [X.copy()], [self.plant_thrusts(0.0, X)]
        h = self.dt
        for i in range(n):
            tm = (i + 0.5) * h  # phase of this step (switches only at step boundaries)
            k1 = self.derivative(tm, X)
            k2 = self.derivative(tm, X + 0.5 * h * k1)
            k3 = self.derivative(tm, X + 0.5 * h * k2)
            k4 = self.derivative(tm, X + h * k3)
            X = X + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            X[:, 6:10] /= np.linalg.norm(X[:, 6:10], axis=-1, keepdims=True)
            bad = ~np.all(np.isfinite(X), axis=-1) | (np.linalg.norm(X[:, 10:13], axis=-1) > 1e3)
            if np.any(bad & ~dead):
                dead |= bad
                X[dead] = self.x0[dead]  # keep the batch finite; the records of dead members are NaN
            if (i + 1) % record_every == 0 or i + 1 == n:
                rec = X.copy()
                rec[dead] = np.nan
                ts.append((i + 1) * h), xs.append(rec), fs.append(self.plant_thrusts(tm, rec))
        return MulticopterRun(t=np.array(ts), x=np.stack(xs, axis=1), thrusts=np.stack(fs, axis=1),
                              diverged=dead, dt=h)


def hover_state(mc: Multicopter, hover: MulticopterHover, centre=(0.0, 0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
    """State of the relaxed hover (SPEC-multicopter §3.1) whose revolution-averaged position is ``centre`` [m].

    ``C^{EB}(0) = Rz(yaw) C^{CB}`` puts the primary axis ``n`` up (16); the body rate is ``omega_bar``, the speeds
    ``spin_i Omega_bar_i``.  The horizontal thrust ``a_h`` rotates at ``alpha3 = n . omega_bar`` about the vertical,
    so the periodic motion is ``rho = -a_h / alpha3^2``, ``rho' = -(e_z x a_h) / alpha3`` (radius (19)).

    Returns
    -------
    ndarray, shape (13 + N,)
    """
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ control_frame(hover.n)
    spins = np.array([p.spin for p in mc.propellers], dtype=float)
    Om = spins * np.asarray(hover.rotor_speeds, dtype=float)
    zE = R[:, 2]
    a_h = hover.total_thrust / mc.mass * np.array([zE[0], zE[1], 0.0])
    a3 = float(hover.n @ hover.omega_B)
    if abs(a3) > 1e-12:
        d, v = -a_h / a3 ** 2, -np.cross(_Z, a_h) / a3
    else:
        d, v = np.zeros(3), np.zeros(3)
    return np.concatenate([np.asarray(centre, dtype=float) + d, v, rotmat_to_quat(R), hover.omega_B, Om])


def rate_components(run: MulticopterRun, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body rate about the body-fixed axis ``n`` and its magnitude perpendicular to ``n`` [rad/s], (B, K) each."""
    n = np.asarray(n, dtype=float) / np.linalg.norm(n)
    w = run.rates
    along = w @ n
    perp = np.linalg.norm(w - along[..., None] * n, axis=-1)
    return along, perp


def failsafe_flight(failed: Sequence[int], *, t_fail: float = 1.0, delay: float = 0.05, vehicle: Multicopter | None = None,
                    nominal: HoverController | None = None, failed_mode: HoverController | None = None) -> Flight:
    """Mueller2016 Sec. 5.4 in simulation: hover on all propellers, ``failed`` stop at ``t_fail`` [s], the controller
    switches to the failed vehicle's min-power hover and LQR ``delay`` [s] later (the failsafe switch).

    Parameters
    ----------
    failed : sequence of int
        Propellers (1-based) that fail.
    vehicle : Multicopter, optional
        Intact vehicle (default: the catalogue quadrotor).
    nominal, failed_mode : HoverController, optional
        Pre-computed modes (default: :func:`hover_controller` of the intact / failed vehicle; the nominal one at
        the conventional ``omega_bar = 0`` hover).

    Returns
    -------
    Flight
        Starting in the nominal hover at the origin, target the origin.
    """
    if vehicle is None:
        from ..model.multicopter_catalogue import quadrotor
        vehicle = quadrotor()
    nominal = nominal or hover_controller(vehicle, rule="conventional")
    bad = vehicle.with_failed(failed)
    failed_mode = failed_mode or hover_controller(bad)
    x0 = hover_state(vehicle, nominal.hover)
    return Flight(plant=[(0.0, vehicle), (t_fail, bad)], control=[(0.0, nominal), (t_fail + delay, failed_mode)], x0=x0)
