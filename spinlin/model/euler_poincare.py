"""Bernardes2023 Euler–Poincaré model of the three-body mono-rotor, about the main-body origin.

This is a second, *independent* implementation of the rotational and translational
dynamics, written directly from Bernardes2023 (1)-(47) in the paper's own variables:
the twist ``eta = (omega, v)`` of the main-body frame F_B (origin at the main body's
centre of mass, battery at ``-h_S e_z``, propeller hub at ``+h_P e_z``), the 6x6
matrices ``D``, ``C = -ad_eta^T D`` and the wrench ``F_ext^B``.  It shares no code with
:mod:`spinlin.model.dynamics` (which works about the CoM, SPEC §2) and exists to
cross-check it (``tests/test_euler_poincare.py``).

Equations implemented
---------------------
- inertia (5)-(7): ``J = J_b + J_s + R_P J_p^P R_P^T + J_m``, ``J_m = (m_s h_S^2 + m_p h_P^2)(-e_z^2)``;
  the propeller inertia enters ``J`` *turned with the rotor disc* (``R_P = R_z(beta) R_y(alpha)``, (12)),
  and ``J_p^P = diag(J_pd, J_pd, J_pz)`` (4) is averaged over the rotor angle ``gamma`` (3);
- mass matrix (38)-(39) and ``Delta_m`` (41); ``D`` (44)-(45);
- ``ad_eta`` (37);
- wrench (18), (29)-(31), (34) / (45);
- equations of motion (44) solved for the accelerations as (46);
- reconstruction (47): ``s' = R v``, ``R' = R hat(omega)``.

Assumptions (as the paper): ``omega_{P/B} ~ 0`` (16), i.e. ``alpha, beta`` frozen
(``dJ/dt = 0``), and a constant rotor speed ``gamma_dot`` (no motor acceleration term,
which is SPEC §2's ``I_P w'_PE ~ I_P w'``).

Sign conventions (SPEC §1-§2)
-----------------------------
``g^E = (0, 0, -g)``, ``g^B = R^T g^E`` ((18)).  The body receives the propeller torque
``+k f_p r`` (26), so the rotor turns the *opposite* way about ``r``: ``gamma_dot < 0``
when the body spins about ``+z`` (Bernardes2023 (32): the body spins "opposed to the rotor
velocity").  :func:`rotor_speed` returns that signed ``gamma_dot = -sqrt(f_p / k_f)``
((24), rotor speed relative to the body).

Gyro switch
-----------
``"full"``: the term ``gamma_dot J_pz omega x r`` of (44); ``"off"``: that term dropped
(the rotor's axial inertia still sits in ``J``, i.e. a rotor locked to the body; set
``J_pz = 0`` in :class:`ThreeBodyParams` to give the rotor no axial inertia at all, which
is what ``gyro="off"`` means in :mod:`spinlin.model.dynamics`); ``"reference-code"``: the
public simulator's ``J_pz omega x r`` (rotor speed missing, SPEC §7 item 1).

ERRATA (Bernardes2023)
----------------------
(34) and (45) print the gravity entries as ``+Delta_m e_z x g^B`` (torque) and
``-m g^B`` (force), the opposite of (18) (``-Delta_m e_z x g^B`` and ``+m g^B``).  With
(18)'s own convention ``g^B = R^T g^E``, ``g^E = -g e_z`` only (18) is physical: a body at
rest with no thrust must fall with ``-g`` (the printed signs make it rise with ``+g``); the
printed form corresponds to ``g^E = +g e_z``.  :func:`external_wrench` uses (18) and keeps
the printed signs behind ``as_printed=True`` for the test that records the erratum.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .vehicle import GRAVITY

__all__ = [
    "GYRO_MODES",
    "G_E",
    "ThreeBodyParams",
    "hat",
    "rotor_rotation",
    "thrust_direction",
    "propeller_inertia_B",
    "inertia_J",
    "mass_matrix",
    "delta_matrix",
    "D_matrix",
    "ad",
    "C_matrix",
    "B_tau",
    "gravity_B",
    "external_wrench",
    "rotor_speed",
    "gyro_term",
    "momentum",
    "kinetic_energy",
    "accelerations",
    "reconstruction",
    "com_offset_B",
    "com_velocity_B",
    "origin_velocity_B",
    "com_acceleration_E",
]

#: Rotor gyroscopic coupling options of :func:`gyro_term`.
GYRO_MODES = ("full", "off", "reference-code")

_E_Z = np.array([0.0, 0.0, 1.0])
#: Gravity in E [m/s^2], z up (SPEC §1; Bernardes2023 (18)).
G_E = np.array([0.0, 0.0, -GRAVITY])


def _mat3(name: str, value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape == (3,):
        a = np.diag(a)
    if a.shape != (3, 3) or not np.all(np.isfinite(a)):
        raise ValueError(f"ThreeBodyParams: {name} = {value!r} must be a finite 3-vector (diagonal) or 3x3 matrix")
    a = a.copy()
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ThreeBodyParams:
    """Three-body parameters of Bernardes2023 Sec. 2 (Table 1) plus the rotor model.

    Parameters
    ----------
    m_b, m_s, m_p : float
        Masses of the main body, the power supply (battery) and the propeller [kg].
    h_P, h_S : float
        Distance of the propeller hub (``+h_P e_z``) and of the battery's centre of mass
        (``-h_S e_z``) from the main-body origin F_B [m].
    J_b, J_s : array_like, shape (3,) or (3, 3)
        Inertia of main body and battery about their own centres of mass, in B
        (``J_s^B = J_s^S``, (1)) [kg m^2].
    J_pd, J_pz : float
        Rotor-averaged propeller inertia ``J_p^P = diag(J_pd, J_pd, J_pz)`` (4) [kg m^2].
    k_f : float
        Thrust coefficient, ``f_p = k_f |Omega_{P/B}|^2`` (24) [N s^2].
    k_tau : float
        Torque coefficient, ``tau_p = k_tau |Omega_{P/B}|^2`` (24) [N m s^2].
    K : array_like, shape (3,) or (3, 3)
        Aerodynamic drag matrix of (31) [N m s^2].

    Notes
    -----
    Build the paper's vehicle with :meth:`bernardes2023`.
    """

    m_b: float
    m_s: float
    m_p: float
    h_P: float
    h_S: float
    J_b: np.ndarray
    J_s: np.ndarray
    J_pd: float
    J_pz: float
    k_f: float
    k_tau: float
    K: np.ndarray

    def __post_init__(self) -> None:
        for name in ("m_b", "m_s", "m_p", "h_P", "h_S", "J_pd", "J_pz", "k_f", "k_tau"):
            val = getattr(self, name)
            is_real = isinstance(val, (int, float, np.floating, np.integer)) and not isinstance(val, bool)
            if not is_real or not math.isfinite(val):
                raise ValueError(f"ThreeBodyParams: {name} = {val!r} must be a finite real number")
            strict = name in ("m_b", "k_f")
            if val < 0 or (strict and val == 0):
                raise ValueError(f"ThreeBodyParams: {name} = {val!r} must be {'> 0' if strict else '>= 0'}")
            object.__setattr__(self, name, float(val))
        for name in ("J_b", "J_s", "K"):
            object.__setattr__(self, name, _mat3(name, getattr(self, name)))

    @classmethod
    def bernardes2023(cls, drag_c: float = 15.0) -> "ThreeBodyParams":
        """Bernardes2023 Table 1 with ``K = K_z diag(c, c, 1)`` (SPEC §2.1).

        Parameters
        ----------
        drag_c : float
            Transverse drag factor ``c`` [-] (15: reference code; 0: the paper's (32)).

        Notes
        -----
        ``K_z = k_tau (1 + gamma_dot/omega_z)^2`` (33) with ``gamma_dot/omega_z = 1/0.02``.
        The masses, lengths and inertias are :data:`spinlin.model.catalogue.BERNARDES2023_TABLE1`.
        """
        from .catalogue import BERNARDES2023_TABLE1 as T

        k_f, k_tau = 5.24e-6, 1.08e-8
        K_z = k_tau * (1.0 / 0.02 + 1.0) ** 2
        return cls(
            m_b=T["m_b"], m_s=T["m_s"], m_p=T["m_p"], h_P=T["h_P"], h_S=T["h_S"],
            J_b=T["J_b"], J_s=T["J_s"], J_pd=T["J_pd"], J_pz=T["J_pz"],
            k_f=k_f, k_tau=k_tau, K=np.diag([drag_c * K_z, drag_c * K_z, K_z]),
        )

    def replace(self, **changes) -> "ThreeBodyParams":
        """Copy with ``changes`` applied (e.g. ``J_pz=0.0`` for a rotor without axial inertia)."""
        return dataclasses.replace(self, **changes)

    @property
    def mass(self) -> float:
        """Total mass ``m = m_b + m_s + m_p`` [kg] (Sec. 2.1)."""
        return self.m_b + self.m_s + self.m_p

    @property
    def Delta_m(self) -> float:
        """First mass moment ``Delta_m = m_s h_S - m_p h_P`` [kg m] ((18), (39))."""
        return self.m_s * self.h_S - self.m_p * self.h_P

    @property
    def z_c(self) -> float:
        """z of the total centre of mass from the origin F_B, ``-Delta_m / m`` [m]."""
        return -self.Delta_m / self.mass

    @property
    def k(self) -> float:
        """Torque-to-thrust ratio ``k = k_tau / k_f`` (25) [m]."""
        return self.k_tau / self.k_f


def hat(a: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix of ``a`` so that ``hat(a) @ b = a x b`` (Bernardes2023 (8))."""
    a = np.asarray(a, dtype=float)
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rotor_rotation(alpha: float, beta: float) -> np.ndarray:
    """``R_P^B = R_z(beta) R_y(alpha)`` (active rotations), Bernardes2023 (12).

    Parameters
    ----------
    alpha : float
        Rotor-disc inclination [rad].
    beta : float
        Inclination direction [rad].
    """
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    return np.array([[ca * cb, -sb, sa * cb], [ca * sb, cb, sa * sb], [-sa, 0.0, ca]])


def thrust_direction(alpha: float, beta: float) -> np.ndarray:
    """Thrust direction ``r = R_P^B e_z = (s_a c_b, s_a s_b, c_a)`` in B [-], Bernardes2023 (19)."""
    return rotor_rotation(alpha, beta) @ _E_Z


def propeller_inertia_B(p: ThreeBodyParams, alpha: float, beta: float) -> np.ndarray:
    """Propeller inertia in B, ``J_p^B = R_P^B J_p^P (R_P^B)^T`` [kg m^2], Bernardes2023 (4)-(5)."""
    R_P = rotor_rotation(alpha, beta)
    return R_P @ np.diag([p.J_pd, p.J_pd, p.J_pz]) @ R_P.T


def inertia_J(p: ThreeBodyParams, alpha: float, beta: float) -> np.ndarray:
    """Full inertia about the origin F_B in B, ``J = J_b + J_s + J_p^B + J_m`` [kg m^2].

    Notes
    -----
    Bernardes2023 (6)-(7): ``J_m = (m_s h_S^2 + m_p h_P^2)(-hat(e_z)^2)``, with
    ``-hat(e_z)^2 = diag(1, 1, 0)``; ``J_p^B`` from :func:`propeller_inertia_B` (5), so the
    propeller's inertia is turned with the rotor disc.
    """
    ez = hat(_E_Z)
    J_m = (p.m_s * p.h_S**2 + p.m_p * p.h_P**2) * (-(ez @ ez))
    return p.J_b + p.J_s + propeller_inertia_B(p, alpha, beta) + J_m


def mass_matrix(p: ThreeBodyParams, alpha: float, beta: float) -> np.ndarray:
    """9x9 kinetic-energy matrix ``M`` of ``T = 1/2 (eta, Omega)^T M (eta, Omega)``, Bernardes2023 (38)-(39).

    Rows/columns: ``omega`` [rad/s], ``v`` [m/s], ``Omega = Omega_{P/B}^P`` [rad/s].
    """
    J = inertia_J(p, alpha, beta)
    RJ = rotor_rotation(alpha, beta) @ np.diag([p.J_pd, p.J_pd, p.J_pz])
    dz = p.Delta_m * hat(_E_Z)
    M = np.zeros((9, 9))
    M[0:3, 0:3] = J
    M[0:3, 3:6] = -dz
    M[0:3, 6:9] = RJ
    M[3:6, 0:3] = dz
    M[3:6, 3:6] = p.mass * np.eye(3)
    M[6:9, 0:3] = RJ.T
    M[6:9, 6:9] = np.diag([p.J_pd, p.J_pd, p.J_pz])
    return M


def delta_matrix(p: ThreeBodyParams) -> np.ndarray:
    """6x6 ``Delta_m [[0, -hat(e_z)], [hat(e_z), 0]]`` [kg m], Bernardes2023 (41)."""
    ez = hat(_E_Z)
    out = np.zeros((6, 6))
    out[0:3, 3:6] = -ez
    out[3:6, 0:3] = ez
    return p.Delta_m * out


def D_matrix(p: ThreeBodyParams, alpha: float, beta: float) -> np.ndarray:
    """6x6 generalised inertia ``D = blkdiag(J, m I) + Delta_m`` (Bernardes2023 (44)-(45)).

    ``D`` is the (eta, eta) block of ``M`` (39); units kg m^2 / kg m / kg.
    """
    D = np.zeros((6, 6))
    D[0:3, 0:3] = inertia_J(p, alpha, beta)
    D[3:6, 3:6] = p.mass * np.eye(3)
    return D + delta_matrix(p)


def ad(eta: np.ndarray) -> np.ndarray:
    """``ad_eta = [[hat(omega), 0], [hat(v), hat(omega)]]`` of ``eta = (omega, v)``, Bernardes2023 (37)."""
    eta = np.asarray(eta, dtype=float)
    out = np.zeros((6, 6))
    out[0:3, 0:3] = hat(eta[0:3])
    out[3:6, 0:3] = hat(eta[3:6])
    out[3:6, 3:6] = hat(eta[0:3])
    return out


def C_matrix(p: ThreeBodyParams, eta: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """Coriolis/centripetal matrix ``C = -ad_eta^T D`` [kg m^2/s ...], Bernardes2023 (45)."""
    return -ad(eta).T @ D_matrix(p, alpha, beta)


def B_tau(p: ThreeBodyParams) -> np.ndarray:
    """``B_tau = k I + h_P hat(e_z)`` [m], Bernardes2023 (29) (torque per unit thrust about F_B)."""
    return p.k * np.eye(3) + p.h_P * hat(_E_Z)


def gravity_B(R_EB: np.ndarray, g_E: np.ndarray = G_E) -> np.ndarray:
    """Gravity in body axes ``g^B = R^T g^E`` [m/s^2], Bernardes2023 (18) (``R = R_B^E``)."""
    return np.asarray(R_EB, dtype=float).T @ np.asarray(g_E, dtype=float)


def external_wrench(
    p: ThreeBodyParams,
    omega: np.ndarray,
    f: float,
    r: np.ndarray,
    g_B: np.ndarray,
    *,
    as_printed: bool = False,
) -> np.ndarray:
    """External wrench ``F_ext^B = (torque about F_B [N m], force [N])``, Bernardes2023 (17)-(34).

    Parameters
    ----------
    p : ThreeBodyParams
    omega : ndarray, shape (3,)
        Body rates ``omega_b^B`` [rad/s].
    f : float
        Thrust magnitude ``f_p`` [N].
    r : ndarray, shape (3,)
        Unit thrust direction in B (19) [-].
    g_B : ndarray, shape (3,)
        Gravity in B, :func:`gravity_B` [m/s^2].
    as_printed : bool
        Use the gravity signs as printed in (34)/(45) (``+Delta_m e_z x g^B``, ``-m g^B``);
        see the module ERRATA. Default: (18).

    Returns
    -------
    ndarray, shape (6,)

    Notes
    -----
    Torque ``f_p B_tau r - Delta_m e_z x g^B - |omega| K omega`` ((18), (29)-(31)),
    force ``f_p r + m g^B`` ((18), (30)).
    """
    omega = np.asarray(omega, dtype=float)
    r = np.asarray(r, dtype=float)
    g_B = np.asarray(g_B, dtype=float)
    sgn = -1.0 if as_printed else 1.0
    tau = f * (B_tau(p) @ r) - sgn * p.Delta_m * np.cross(_E_Z, g_B) - np.linalg.norm(omega) * (p.K @ omega)
    force = f * r + sgn * p.mass * g_B
    return np.concatenate([tau, force])


def rotor_speed(p: ThreeBodyParams, f: float) -> float:
    """Signed rotor speed about ``r`` relative to the body, ``gamma_dot = -sqrt(f_p / k_f)`` [rad/s].

    Notes
    -----
    Magnitude from (24) (speed relative to the body, with (22)-(23)); sign from (32) and
    SPEC §2: the body receives ``+k f_p r`` (26) and turns opposite to the rotor.
    """
    if f < 0:
        raise ValueError(f"rotor_speed: thrust f = {f!r} N must be >= 0")
    return -math.sqrt(f / p.k_f)


def gyro_term(p: ThreeBodyParams, omega: np.ndarray, r: np.ndarray, gamma_dot: float, gyro: str = "full") -> np.ndarray:
    """Rotor gyroscopic term on the left of (44), as a 6-vector ``(torque [N m], 0)``.

    Parameters
    ----------
    gyro : {'full', 'off', 'reference-code'}
        ``'full'``: ``gamma_dot J_pz omega x r`` (Bernardes2023 (43)-(44));
        ``'off'``: zero; ``'reference-code'``: ``J_pz omega x r`` (SPEC §7 item 1).
    """
    if gyro not in GYRO_MODES:
        raise ValueError(f"gyro = {gyro!r} must be one of {list(GYRO_MODES)}")
    out = np.zeros(6)
    if gyro == "full":
        out[0:3] = gamma_dot * p.J_pz * np.cross(omega, r)
    elif gyro == "reference-code":
        out[0:3] = p.J_pz * np.cross(omega, r)
    return out


def momentum(p: ThreeBodyParams, eta: np.ndarray, alpha: float, beta: float, gamma_dot: float) -> np.ndarray:
    """Generalised momentum ``dT/d eta = D eta + (R_P J_p^P Omega, 0)``, Bernardes2023 (40).

    With ``Omega = gamma_dot e_z`` (16), ``R_P J_p^P Omega = gamma_dot J_pz r``.
    Returns (angular momentum about F_B in B [kg m^2/s], linear momentum in B [kg m/s]).
    """
    eta = np.asarray(eta, dtype=float)
    out = D_matrix(p, alpha, beta) @ eta
    out[0:3] += rotor_rotation(alpha, beta) @ np.diag([p.J_pd, p.J_pd, p.J_pz]) @ (gamma_dot * _E_Z)
    return out


def kinetic_energy(p: ThreeBodyParams, eta: np.ndarray, alpha: float, beta: float, gamma_dot: float) -> float:
    """Kinetic energy ``T = 1/2 (eta, Omega)^T M (eta, Omega)`` [J], Bernardes2023 (38)."""
    z = np.concatenate([np.asarray(eta, dtype=float), gamma_dot * _E_Z])
    return 0.5 * float(z @ mass_matrix(p, alpha, beta) @ z)


def accelerations(
    p: ThreeBodyParams,
    omega: np.ndarray,
    v: np.ndarray,
    R_EB: np.ndarray,
    f: float,
    alpha: float,
    beta: float,
    gamma_dot: float,
    gyro: str = "full",
    g_E: np.ndarray = G_E,
    *,
    as_printed: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Body accelerations ``(omega_dot, v_dot)`` from Bernardes2023 (46).

    Parameters
    ----------
    p : ThreeBodyParams
    omega : ndarray, shape (3,)
        Body rates ``omega_b^B`` [rad/s].
    v : ndarray, shape (3,)
        Velocity of the origin F_B (main-body centre of mass) in B, ``v_b^B`` [m/s].
    R_EB : ndarray, shape (3, 3)
        Attitude ``R = R_B^E`` [-].
    f : float
        Thrust magnitude ``f_p`` [N].
    alpha, beta : float
        Rotor-disc inclination and direction [rad] ((12), (19)).
    gamma_dot : float
        Signed rotor speed relative to the body [rad/s] (:func:`rotor_speed`).
    gyro : {'full', 'off', 'reference-code'}
        Rotor gyroscopic term, :func:`gyro_term`.
    g_E : ndarray, shape (3,)
        Gravity in E [m/s^2].
    as_printed : bool
        Gravity signs of (45) as printed (ERRATA); default (18).

    Returns
    -------
    omega_dot : ndarray, shape (3,)
        ``d omega_b^B / dt`` [rad/s^2].
    v_dot : ndarray, shape (3,)
        ``d v_b^B / dt`` (time derivative of the body-frame components) [m/s^2].

    Notes
    -----
    ``eta_dot = D^{-1} (F_ext^B + ad_eta^T D eta - (gamma_dot J_pz omega x r, 0))`` (46),
    i.e. (44) ``D eta_dot + C eta + (gyro, 0) = F_ext^B`` with ``C = -ad_eta^T D`` (45).
    """
    omega = np.asarray(omega, dtype=float)
    v = np.asarray(v, dtype=float)
    eta = np.concatenate([omega, v])
    r = thrust_direction(alpha, beta)
    D = D_matrix(p, alpha, beta)
    F = external_wrench(p, omega, f, r, gravity_B(R_EB, g_E), as_printed=as_printed)
    rhs = F - C_matrix(p, eta, alpha, beta) @ eta - gyro_term(p, omega, r, gamma_dot, gyro)
    eta_dot = np.linalg.solve(D, rhs)
    return eta_dot[0:3], eta_dot[3:6]


def reconstruction(R_EB: np.ndarray, omega: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reconstruction equations (47): ``s_dot = R v`` [m/s] and ``R_dot = R hat(omega)`` [1/s]."""
    R_EB = np.asarray(R_EB, dtype=float)
    return R_EB @ np.asarray(v, dtype=float), R_EB @ hat(omega)


# ---------------------------------------------------------------- CoM conversions
def com_offset_B(p: ThreeBodyParams) -> np.ndarray:
    """Position of the total centre of mass from F_B in B, ``z_c e_z`` [m] (``z_c = -Delta_m/m``)."""
    return p.z_c * _E_Z


def com_velocity_B(p: ThreeBodyParams, omega: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Velocity of the total CoM in B, ``v + omega x (z_c e_z)`` [m/s]."""
    return np.asarray(v, dtype=float) + np.cross(omega, com_offset_B(p))


def origin_velocity_B(p: ThreeBodyParams, omega: np.ndarray, v_com_B: np.ndarray) -> np.ndarray:
    """Inverse of :func:`com_velocity_B`: velocity of F_B in B, ``v_c - omega x (z_c e_z)`` [m/s]."""
    return np.asarray(v_com_B, dtype=float) - np.cross(omega, com_offset_B(p))


def com_acceleration_E(
    p: ThreeBodyParams,
    R_EB: np.ndarray,
    omega: np.ndarray,
    v: np.ndarray,
    omega_dot: np.ndarray,
    v_dot: np.ndarray,
) -> np.ndarray:
    """Inertial acceleration of the total CoM in E [m/s^2] from the origin's twist and its rate.

    Notes
    -----
    ``a_O^E = R (v_dot + omega x v)`` (derivative of (47)'s ``R v``) and
    ``a_c^E = a_O^E + R (omega_dot x c + omega x (omega x c))`` with ``c = z_c e_z``.
    """
    R_EB = np.asarray(R_EB, dtype=float)
    omega = np.asarray(omega, dtype=float)
    c = com_offset_B(p)
    a_B = np.asarray(v_dot) + np.cross(omega, v) + np.cross(omega_dot, c) + np.cross(omega, np.cross(omega, c))
    return R_EB @ a_B
