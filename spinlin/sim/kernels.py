"""Compiled plant kernels for the simulator (numba; numpy fallback).

:func:`advance` integrates N members over ``n_sub`` fixed plant steps with a
constant (zero-order-held) input, exactly the model of
:func:`spinlin.model.dynamics.state_derivative` (same equations written out per member
so that numba can fuse them; the numpy implementation stays the reference and the
tests check the two against each other).  Hand-written because no library
integrates a batch of these rigid bodies without Python overhead per step.
"""

from __future__ import annotations

import os
import types

import numpy as np

from ..model.dynamics import G_E, ModelParams
from ..model.state import MOTOR, N_STATES, POSITION, QUATERNION, RATES, VELOCITY

# The simulator alternates short parallel kernel calls with numpy work on the main thread;
# OpenMP workers that spin-wait after each call (the default ACTIVE policy) steal the second
# core from it (measured: 0.6e6 vs 3.5e6 vehicle-steps/s at N = 2000).  A user's own setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

try:  # pragma: no cover - exercised when numba is installed
    import numba

    _njit = numba.njit(cache=True, fastmath=False)
    _njit_inline = numba.njit(cache=True, fastmath=False, inline="always")
    _njit_par = numba.njit(cache=True, fastmath=False, parallel=True)
    _prange = numba.prange
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def _njit(f):
        return f

    _njit_inline = _njit
    _njit_par = _njit
    _prange = range

__all__ = ["HAVE_NUMBA", "KernelParams", "advance"]

# Offsets of the state blocks (spinlin.model.state) as plain ints: numba freezes module globals
# into the compiled code, so the scalar loads below index by name at no cost.
_S, _V, _Q, _W, _F, _NX = POSITION.start, VELOCITY.start, QUATERNION.start, RATES.start, MOTOR, N_STATES

GYRO_CODES = {"full": 0, "off": 1, "reference-code": 2, "wrong-sign": 3}
INTEGRATORS = {"rk4": 0, "euler": 1, "euler-body": 2}


class KernelParams:
    """Per-member parameter arrays (contiguous, float64) for :func:`advance`."""

    def __init__(self, params: ModelParams, n: int):
        def b(a, shape):
            return np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float), shape))

        self.n = n
        self.swash = params.kind == "swashplateless"
        self.gyro = GYRO_CODES[params.gyro]
        self.inertial = params.thrust_speed == "inertial"
        self.axial_drag = params.drag_model == "axial"
        self.mass = b(params.mass, (n,))
        self.inertia = b(params.inertia, (n, 3, 3))
        self.r_P = b(params.r_P, (n, 3))
        self.n_P = b(params.n_P, (n, 3))
        self.I_Pd = b(params.I_Pd, (n,))
        self.I_Pz = b(params.I_Pz, (n,))
        self.k_f = b(params.k_f, (n,))
        self.kappa = b(params.kappa, (n,))
        self.K_d = b(params.K_d, (n, 3))
        self.tau_mot = b(params.tau_mot, (n,))
        self.spin = b(params.spin_sign, (n,))
        self.scratch = np.empty((n, 6, N_STATES))


@_njit
def _member_setup(u, i, inertia, n_P, I_Pd, I_Pz, swash, gyro):
    """Per-member quantities constant while the input is held: thrust command, direction, inertia and its inverse."""
    if swash:
        fc = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
        if fc > 0:
            ax, ay, az = u[0] / fc, u[1] / fc, u[2] / fc
        else:
            ax, ay, az = n_P[i, 0], n_P[i, 1], n_P[i, 2]
    else:
        fc = u[0]
        ax, ay, az = n_P[i, 0], n_P[i, 1], n_P[i, 2]
    ipz = 0.0 if gyro == 1 else I_Pz[i]
    ipd = I_Pd[i]
    Ixx = inertia[i, 0, 0] + ipd * (1.0 - ax * ax) + ipz * ax * ax
    Iyy = inertia[i, 1, 1] + ipd * (1.0 - ay * ay) + ipz * ay * ay
    Izz = inertia[i, 2, 2] + ipd * (1.0 - az * az) + ipz * az * az
    Ixy = inertia[i, 0, 1] + (ipz - ipd) * ax * ay
    Ixz = inertia[i, 0, 2] + (ipz - ipd) * ax * az
    Iyz = inertia[i, 1, 2] + (ipz - ipd) * ay * az
    # cofactor inverse of the symmetric 3x3 inertia (I_B symmetric by validation)
    c00 = Iyy * Izz - Iyz * Iyz
    c01 = Ixz * Iyz - Ixy * Izz
    c02 = Ixy * Iyz - Ixz * Iyy
    c11 = Ixx * Izz - Ixz * Ixz
    c12 = Ixz * Ixy - Ixx * Iyz
    c22 = Ixx * Iyy - Ixy * Ixy
    det = Ixx * c00 + Ixy * c01 + Ixz * c02
    return (fc, ax, ay, az, Ixx, Iyy, Izz, Ixy, Ixz, Iyz,
            c00 / det, c01 / det, c02 / det, c11 / det, c12 / det, c22 / det)


@_njit_inline
def _deriv_one(x, cst, tau, force, i, mass, r_P, I_Pz, k_f, kappa, K_d, tau_mot, spin,
               gyro, inertial, axial_drag, mirror, gx, gy, gz, out):
    fc, ax, ay, az, Ixx, Iyy, Izz, Ixy, Ixz, Iyz, j00, j01, j02, j11, j12, j22 = cst
    if tau_mot[i] > 0:
        f = x[_F]
        out[_F] = (fc - f) / tau_mot[i]
    else:
        f = fc
        out[_F] = 0.0
    qw, qx, qy, qz = x[_Q], x[_Q + 1], x[_Q + 2], x[_Q + 3]
    n2 = qw * qw + qx * qx + qy * qy + qz * qz
    s = 2.0 / n2
    R00 = 1 - s * (qy * qy + qz * qz); R01 = s * (qx * qy - qw * qz); R02 = s * (qx * qz + qw * qy)
    R10 = s * (qx * qy + qw * qz); R11 = 1 - s * (qx * qx + qz * qz); R12 = s * (qy * qz - qw * qx)
    R20 = s * (qx * qz - qw * qy); R21 = s * (qy * qz + qw * qx); R22 = 1 - s * (qx * qx + qy * qy)
    Fx, Fy, Fz = f * ax, f * ay, f * az
    m = mass[i]
    if mirror:
        # SPEC §7 item 2: g^B = R g^E, then rotated to E by R
        gbx = R00 * gx + R01 * gy + R02 * gz
        gby = R10 * gx + R11 * gy + R12 * gz
        gbz = R20 * gx + R21 * gy + R22 * gz
        bx, by, bz = Fx / m + gbx, Fy / m + gby, Fz / m + gbz
        out[_V] = R00 * bx + R01 * by + R02 * bz
        out[_V + 1] = R10 * bx + R11 * by + R12 * bz
        out[_V + 2] = R20 * bx + R21 * by + R22 * bz
    else:
        out[_V] = (R00 * Fx + R01 * Fy + R02 * Fz) / m + gx
        out[_V + 1] = (R10 * Fx + R11 * Fy + R12 * Fz) / m + gy
        out[_V + 2] = (R20 * Fx + R21 * Fy + R22 * Fz) / m + gz
    out[_V] += force[0] / m
    out[_V + 1] += force[1] / m
    out[_V + 2] += force[2] / m
    out[_S], out[_S + 1], out[_S + 2] = x[_V], x[_V + 1], x[_V + 2]
    wx, wy, wz = x[_W], x[_W + 1], x[_W + 2]
    out[_Q] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    out[_Q + 1] = 0.5 * (qw * wx + qy * wz - qz * wy)
    out[_Q + 2] = 0.5 * (qw * wy - qx * wz + qz * wx)
    out[_Q + 3] = 0.5 * (qw * wz + qx * wy - qy * wx)
    hx = Ixx * wx + Ixy * wy + Ixz * wz
    hy = Ixy * wx + Iyy * wy + Iyz * wz
    hz = Ixz * wx + Iyz * wy + Izz * wz
    if gyro == 0 or gyro == 3:
        rotor = spin[i] * np.sqrt(f / k_f[i])
        if gyro == 3:
            rotor = -rotor
        if inertial:
            extra = -rotor - (wx * ax + wy * ay + wz * az)
        else:
            extra = -rotor
        hx += I_Pz[i] * extra * ax
        hy += I_Pz[i] * extra * ay
        hz += I_Pz[i] * extra * az
    elif gyro == 2:
        hx += I_Pz[i] * ax
        hy += I_Pz[i] * ay
        hz += I_Pz[i] * az
    if axial_drag:
        tdx, tdy = 0.0, 0.0
        tdz = -K_d[i, 2] * wz * abs(wz)
    else:
        wn = np.sqrt(wx * wx + wy * wy + wz * wz)
        tdx, tdy, tdz = -wn * K_d[i, 0] * wx, -wn * K_d[i, 1] * wy, -wn * K_d[i, 2] * wz
    rx, ry, rz = r_P[i, 0], r_P[i, 1], r_P[i, 2]
    k = spin[i] * kappa[i]
    tx = ry * Fz - rz * Fy + k * Fx + tdx - (wy * hz - wz * hy) + tau[0]
    ty = rz * Fx - rx * Fz + k * Fy + tdy - (wz * hx - wx * hz) + tau[1]
    tz = rx * Fy - ry * Fx + k * Fz + tdz - (wx * hy - wy * hx) + tau[2]
    out[_W] = j00 * tx + j01 * ty + j02 * tz
    out[_W + 1] = j01 * tx + j11 * ty + j12 * tz
    out[_W + 2] = j02 * tx + j12 * ty + j22 * tz


def _advance_impl(x, u, tau, force, active, n_sub, dt, integ, scratch, mass, inertia, r_P, n_P, I_Pd, I_Pz, k_f, kappa,
                  K_d, tau_mot, spin, swash, gyro, inertial, axial_drag, mirror, gx, gy, gz, tau_per_step,
                  exit_radius2, max_rate2, status, steps_done):
    N = x.shape[0]
    for i in _prange(N):  # noqa: B007 (numba prange)
        if not active[i]:
            continue
        k1 = scratch[i, 0]; k2 = scratch[i, 1]; k3 = scratch[i, 2]; k4 = scratch[i, 3]; tmp = scratch[i, 4]
        prev = scratch[i, 5]
        xi = x[i]
        steps_done[i] = n_sub
        cst = _member_setup(u[i], i, inertia, n_P, I_Pd, I_Pz, swash, gyro)
        for j in range(n_sub):
            for c in range(_NX):
                prev[c] = xi[c]
            ti = tau[j, i] if tau_per_step else tau[0, i]
            fi = force[j, i] if tau_per_step else force[0, i]
            if integ == 0:
                _deriv_one(xi, cst, ti, fi, i, mass, r_P, I_Pz, k_f, kappa, K_d, tau_mot, spin,
                           gyro, inertial, axial_drag, mirror, gx, gy, gz, k1)
                for c in range(_NX):
                    tmp[c] = xi[c] + 0.5 * dt * k1[c]
                _deriv_one(tmp, cst, ti, fi, i, mass, r_P, I_Pz, k_f, kappa, K_d, tau_mot, spin,
                           gyro, inertial, axial_drag, mirror, gx, gy, gz, k2)
                for c in range(_NX):
                    tmp[c] = xi[c] + 0.5 * dt * k2[c]
                _deriv_one(tmp, cst, ti, fi, i, mass, r_P, I_Pz, k_f, kappa, K_d, tau_mot, spin,
                           gyro, inertial, axial_drag, mirror, gx, gy, gz, k3)
                for c in range(_NX):
                    tmp[c] = xi[c] + dt * k3[c]
                _deriv_one(tmp, cst, ti, fi, i, mass, r_P, I_Pz, k_f, kappa, K_d, tau_mot, spin,
                           gyro, inertial, axial_drag, mirror, gx, gy, gz, k4)
                for c in range(_NX):
                    xi[c] = xi[c] + dt / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c])
            else:
                _deriv_one(xi, cst, ti, fi, i, mass, r_P, I_Pz, k_f, kappa, K_d, tau_mot, spin,
                           gyro, inertial, axial_drag, mirror, gx, gy, gz, k1)
                if integ == 1:
                    for c in range(_NX):
                        xi[c] = xi[c] + dt * k1[c]
                else:
                    # Bernardes2023 (86)-(87): explicit Euler on the body-frame velocity
                    qw, qx, qy, qz = xi[_Q], xi[_Q + 1], xi[_Q + 2], xi[_Q + 3]
                    s = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
                    R = np.empty((3, 3))
                    R[0, 0] = 1 - s * (qy * qy + qz * qz); R[0, 1] = s * (qx * qy - qw * qz); R[0, 2] = s * (qx * qz + qw * qy)
                    R[1, 0] = s * (qx * qy + qw * qz); R[1, 1] = 1 - s * (qx * qx + qz * qz); R[1, 2] = s * (qy * qz - qw * qx)
                    R[2, 0] = s * (qx * qz - qw * qy); R[2, 1] = s * (qy * qz + qw * qx); R[2, 2] = 1 - s * (qx * qx + qy * qy)
                    vB = np.empty(3); aB = np.empty(3)
                    for r in range(3):
                        vB[r] = R[0, r] * xi[_V] + R[1, r] * xi[_V + 1] + R[2, r] * xi[_V + 2]
                        aB[r] = R[0, r] * k1[_V] + R[1, r] * k1[_V + 1] + R[2, r] * k1[_V + 2]
                    wx, wy, wz = xi[_W], xi[_W + 1], xi[_W + 2]
                    vn0 = vB[0] + dt * (aB[0] - (wy * vB[2] - wz * vB[1]))
                    vn1 = vB[1] + dt * (aB[1] - (wz * vB[0] - wx * vB[2]))
                    vn2 = vB[2] + dt * (aB[2] - (wx * vB[1] - wy * vB[0]))
                    for r in range(3):
                        xi[_S + r] = xi[_S + r] + dt * (R[r, 0] * vB[0] + R[r, 1] * vB[1] + R[r, 2] * vB[2])
                    for c in range(_Q, _NX):  # quaternion, rates, motor: plain Euler
                        xi[c] = xi[c] + dt * k1[c]
                    qn = np.sqrt(xi[_Q] ** 2 + xi[_Q + 1] ** 2 + xi[_Q + 2] ** 2 + xi[_Q + 3] ** 2)
                    for c in range(_Q, _Q + 4):
                        xi[c] /= qn
                    qw, qx, qy, qz = xi[_Q], xi[_Q + 1], xi[_Q + 2], xi[_Q + 3]
                    R[0, 0] = 1 - 2 * (qy * qy + qz * qz); R[0, 1] = 2 * (qx * qy - qw * qz); R[0, 2] = 2 * (qx * qz + qw * qy)
                    R[1, 0] = 2 * (qx * qy + qw * qz); R[1, 1] = 1 - 2 * (qx * qx + qz * qz); R[1, 2] = 2 * (qy * qz - qw * qx)
                    R[2, 0] = 2 * (qx * qz - qw * qy); R[2, 1] = 2 * (qy * qz + qw * qx); R[2, 2] = 1 - 2 * (qx * qx + qy * qy)
                    for r in range(3):
                        xi[_V + r] = R[r, 0] * vn0 + R[r, 1] * vn1 + R[r, 2] * vn2
            qn = np.sqrt(xi[_Q] ** 2 + xi[_Q + 1] ** 2 + xi[_Q + 2] ** 2 + xi[_Q + 3] ** 2)
            for c in range(_Q, _Q + 4):
                xi[c] /= qn
            code = 0
            for c in range(_NX):
                if not np.isfinite(xi[c]):
                    code = 1
            if code == 0 and xi[_S] * xi[_S] + xi[_S + 1] * xi[_S + 1] + xi[_S + 2] * xi[_S + 2] > exit_radius2:
                code = 2
            if code == 0 and xi[_W] * xi[_W] + xi[_W + 1] * xi[_W + 1] + xi[_W + 2] * xi[_W + 2] > max_rate2:
                code = 3
            if code != 0:
                # the member stops; its last valid state (before this step) is kept
                for c in range(_NX):
                    xi[c] = prev[c]
                status[i] = code
                steps_done[i] = j + 1
                break


def _renamed(func, name):
    """Copy of ``func`` under another name: numba's on-disk cache is keyed by the qualified
    name, so compiling one function twice (serial and parallel) would let the parallel
    dispatcher load the serial machine code from the cache."""
    f = types.FunctionType(func.__code__, func.__globals__, name, func.__defaults__, func.__closure__)
    f.__qualname__ = name
    return f


_advance_serial = _njit(_renamed(_advance_impl, "_advance_serial_impl"))
_advance_parallel = _njit_par(_renamed(_advance_impl, "_advance_parallel_impl"))
#: Batch size from which the two-thread variant is used (thread start-up costs ~10 us per call).
PARALLEL_MIN_BATCH = 256


def advance(kp: KernelParams, x: np.ndarray, u: np.ndarray, tau: np.ndarray | None, force: np.ndarray | None,
            active: np.ndarray, n_sub: int, dt: float, integrator: str = "rk4", gravity_mirror: bool = False,
            g_E: np.ndarray = G_E, exit_radius: float = np.inf, max_rate: float = np.inf):
    """Advance the active members of ``x`` (N, 14) in place by ``n_sub`` plant steps of ``dt`` [s].

    Parameters
    ----------
    kp : KernelParams
    x : ndarray (N, 14)
        States (modified in place).
    u : ndarray (N, 1) or (N, 3)
        Held input (thrust command or thrust vector in B) [N].
    tau, force : ndarray (n_sub, N, 3) or None
        Disturbance torque in B [N m] and force in E [N] for each plant step.
    active : ndarray (N,) of bool
        Members to advance.
    n_sub : int
    dt : float
    integrator : {'rk4', 'euler', 'euler-body'}
    gravity_mirror : bool
    exit_radius, max_rate : float
        A member whose position norm [m] or rate norm [rad/s] exceeds these, or whose
        state becomes non-finite, stops; its state before the offending step is kept.

    Returns
    -------
    status : ndarray (N,) of int
        0 running, 1 non-finite, 2 left radius, 3 over-spin (:class:`spinlin.sim.simulation.ExitStatus`).
    steps_done : ndarray (N,) of int
        Plant steps taken including the offending one.
    """
    N = x.shape[0]
    per_step = tau is not None or force is not None
    if tau is None:
        tau = np.zeros((n_sub if per_step else 1, N, 3))
    if force is None:
        force = np.zeros((n_sub if per_step else 1, N, 3))
    uu = np.ascontiguousarray(u, dtype=float)
    status = np.zeros(N, dtype=np.int64)
    steps = np.zeros(N, dtype=np.int64)
    kern = _advance_parallel if N >= PARALLEL_MIN_BATCH else _advance_serial
    kern(x, uu, np.ascontiguousarray(tau), np.ascontiguousarray(force), active, int(n_sub), float(dt),
         INTEGRATORS[integrator], kp.scratch, kp.mass, kp.inertia, kp.r_P, kp.n_P, kp.I_Pd, kp.I_Pz, kp.k_f, kp.kappa,
         kp.K_d, kp.tau_mot, kp.spin, kp.swash, kp.gyro, kp.inertial, kp.axial_drag, bool(gravity_mirror),
         float(g_E[0]), float(g_E[1]), float(g_E[2]), per_step, float(exit_radius) ** 2, float(max_rate) ** 2,
         status, steps)
    return status, steps
