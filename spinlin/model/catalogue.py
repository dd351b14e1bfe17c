"""Catalogue vehicles (SPEC §2.1) and the special-case factories of Zhang2019 Sec. 3.2.3.

``get_vehicle(name_or_path)`` resolves a catalogue name (single-rotor :data:`CATALOGUE` or the multicopters of
:data:`~spinlin.model.multicopter_catalogue.MULTICOPTER_CATALOGUE`) or a TOML file (``kind = "multicopter"`` files
load as :class:`~spinlin.model.multicopter.Multicopter`).
"""

from __future__ import annotations

import errno
import math
import os
import stat
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import UnknownVehicleError, VehicleValidationError, short_repr
from .multicopter import Multicopter, is_multicopter_toml, load_multicopter_toml
from .multicopter_catalogue import MULTICOPTER_CATALOGUE
from .vehicle import GRAVITY, Vehicle, load_toml

__all__ = [
    "monospinner",
    "bernardes2023",
    "three_body_to_com",
    "case1",
    "case2",
    "case3",
    "CATALOGUE",
    "get_vehicle",
]

_Z = "Zhang2019"
_ID = "identified (SPEC §2.1: fit to Zhang2019 (56), (59)-(61))"


def monospinner() -> Vehicle:
    """The Monospinner of Zhang2019 Sec. 6 with the identified parameters of SPEC §2.1."""
    return Vehicle(
        name="monospinner",
        kind="fixed-axis",
        mass=0.208,
        inertia=np.array([[103.0, 15.0, 13.0], [15.0, 307.0, 4.0], [13.0, 4.0, 400.0]]) * 1e-5,
        r_P=[0.184, -0.0343, 0.0],
        n_P=[0.0, 0.0, 1.0],
        I_Pd=1.5e-5,
        I_Pz=8.0e-6,
        k_f=6.0e-6,
        kappa=0.0161,
        K_d=[8.3e-5, 9.4e-5, 6.7e-5],
        drag_model="norm",
        tau_mot=1.0 / 13.33,
        f_min=0.0,
        f_max=2.12 / 0.75,
        handedness="left",
        thrust_speed="inertial",
        gyro="full",
        sources={
            "name": "Zhang2019",
            "kind": "Zhang2019 Sec. 2.1 (fixed propeller axis)",
            "mass": f"{_Z} Sec. 6",
            "inertia": f"{_Z} (55) (CAD model)",
            "r_P": _ID,
            "n_P": f"{_Z} Sec. 2.1: n_P^B = (0, 0, 1)",
            "I_Pd": _ID,
            "I_Pz": _ID,
            "k_f": _ID,
            "kappa": _ID,
            "K_d": _ID,
            "drag_model": f"{_Z} (7)",
            "tau_mot": f"{_Z} (56) row 12: -13.33 = -1/tau_mot",
            "f_min": "assumed (propeller cannot reverse)",
            "f_max": f"{_Z} Sec. 5.2.1: hover thrust 2.12 N is about 75 % of the maximum",
            "handedness": f"{_Z} (3): left-handed",
            "thrust_speed": f"{_Z} (5): speed relative to E",
            "gyro": "SPEC §2 (physically complete model)",
            "alpha_max": "not used (fixed-axis vehicle); default",
            "rotor_speed_band": "not used (fixed-axis vehicle); default",
            "body_origin_z": "single rigid body: B origin at the CoM",
        },
    )


def three_body_to_com(
    *,
    m_b: float,
    m_s: float,
    m_p: float,
    h_P: float,
    h_S: float,
    J_b,
    J_s,
    J_pd: float,
    J_pz: float,
) -> dict:
    """Convert Bernardes2023's three-body description to the CoM form of SPEC §2.1.

    Parameters
    ----------
    m_b, m_s, m_p : float
        Masses of main body, battery (at ``-h_S e_z``) and propeller (at ``+h_P e_z``) [kg].
    h_P, h_S : float
        Distances of propeller and battery from the main-body origin [m].
    J_b, J_s : array_like, shape (3,) or (3, 3)
        Inertias of main body and battery about their own centres [kg m^2].
    J_pd, J_pz : float
        Propeller transverse and axial inertia [kg m^2].

    Returns
    -------
    dict
        ``mass`` [kg], ``z_c`` (CoM on the body z-axis from the origin) [m],
        ``Delta_m`` [kg m], ``inertia`` (3x3, about the CoM, no propeller) [kg m^2],
        ``r_P`` [m], ``I_Pd``, ``I_Pz`` [kg m^2].

    Notes
    -----
    ``m = sum m``, ``Delta_m = m_s h_S - m_p h_P`` (Bernardes2023 (18)), ``z_c = -Delta_m/m``,
    ``I_B = J_b + J_s + (m_s h_S^2 + m_p h_P^2) D - m z_c^2 D`` with ``D = diag(1, 1, 0)``
    (Bernardes2023 (6)-(7) and the parallel-axis theorem), ``r_P = (h_P - z_c) e_z``.
    """
    J_b = np.asarray(J_b, dtype=float)
    J_s = np.asarray(J_s, dtype=float)
    J_b = np.diag(J_b) if J_b.ndim == 1 else J_b
    J_s = np.diag(J_s) if J_s.ndim == 1 else J_s
    m = m_b + m_s + m_p
    delta_m = m_s * h_S - m_p * h_P
    z_c = -delta_m / m
    D = np.diag([1.0, 1.0, 0.0])
    inertia = J_b + J_s + (m_s * h_S**2 + m_p * h_P**2) * D - m * z_c**2 * D
    return {
        "mass": m,
        "z_c": z_c,
        "Delta_m": delta_m,
        "inertia": inertia,
        "r_P": np.array([0.0, 0.0, h_P - z_c]),
        "I_Pd": J_pd,
        "I_Pz": J_pz,
    }


#: Bernardes2023 Table 1 (= BernardesThesis Table 9.1 and the reference code's default.yaml).
BERNARDES2023_TABLE1 = dict(
    m_b=0.210018, m_s=0.200685, m_p=0.006719, h_P=0.083, h_S=0.145,
    J_b=[0.0010026, 0.0010026, 0.0001831], J_s=[0.0001794, 0.0000387, 0.0001928],
    J_pd=0.5 * 1.05e-5, J_pz=1.061e-4,
)


def bernardes2023(drag_c: float = 15.0) -> Vehicle:
    """The swashplateless mono-rotor of Bernardes2023 in CoM form (SPEC §2.1).

    Parameters
    ----------
    drag_c : float
        Transverse drag factor ``c`` in ``K = K_z diag(c, c, 1)`` [-]; 15 as in the
        reference code, 0 is the paper's approximation (32).
    """
    tb = three_body_to_com(**BERNARDES2023_TABLE1)
    k_f, k_tau = 5.24e-6, 1.08e-8
    K_z = k_tau * (1.0 / 0.02 + 1.0) ** 2
    w = tb["mass"] * GRAVITY
    T1 = "Bernardes2023 Table 1"
    return Vehicle(
        name="bernardes2023",
        kind="swashplateless",
        mass=tb["mass"],
        inertia=tb["inertia"],
        r_P=tb["r_P"],
        n_P=[0.0, 0.0, 1.0],
        I_Pd=tb["I_Pd"],
        I_Pz=tb["I_Pz"],
        k_f=k_f,
        kappa=k_tau / k_f,
        K_d=[drag_c * K_z, drag_c * K_z, K_z],
        drag_model="norm",
        tau_mot=0.0,
        f_min=0.64 * w,
        f_max=1.44 * w,
        handedness="left",
        thrust_speed="relative",
        gyro="full",
        alpha_max=math.radians(30.0),
        rotor_speed_band=[0.8, 1.2],
        body_origin_z=-tb["z_c"],
        sources={
            "name": "Bernardes2023",
            "kind": "Bernardes2023 Sec. 3.2 (swashplateless rotor)",
            "mass": f"{T1}: m_b + m_s + m_p",
            "inertia": f"{T1} via three_body_to_com (Bernardes2023 (6)-(7), parallel axis)",
            "r_P": f"{T1}: (h_P - z_c) e_z",
            "n_P": "Bernardes2023 (19) at alpha = 0",
            "I_Pd": f"{T1}: J_py / 2 = J_pd",
            "I_Pz": f"{T1}: J_pz",
            "k_f": f"{T1}",
            "kappa": f"{T1}: k_tau / k_f (Bernardes2023 (25))",
            "K_d": "Bernardes2023 (33) with gamma'/omega_z = 1/0.02; c = 15 from the reference code",
            "drag_model": "Bernardes2023 (31)",
            "tau_mot": "Bernardes2023 (no motor lag modelled)",
            "f_min": "Bernardes2023 Table 2 / SPEC §2.1: k_f (0.8 Omega_h)^2",
            "f_max": "Bernardes2023 Table 2 / SPEC §2.1: k_f (1.2 Omega_h)^2",
            "handedness": "Bernardes2023 (32): body spins opposite to the rotor",
            "thrust_speed": "Bernardes2023 (24): speed relative to the body",
            "gyro": "SPEC §2 (physically complete model)",
            "alpha_max": "Bernardes2023 Table 2: 30 deg",
            "rotor_speed_band": "SPEC §2.1 / reference code: [0.8, 1.2] Omega_h",
            "body_origin_z": f"{T1}: -z_c = Delta_m / m",
        },
    )


def _positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise VehicleValidationError(name, value, "must be a finite number > 0")
    return float(value)


def _case_vehicle(name, inertia, r_P, K_d, drag_model, kappa, mass, sources) -> Vehicle:
    case = sources["inertia"]
    common = {
        "name": case,
        "kind": "Zhang2019 Sec. 3.2.3 (fixed propeller axis)",
        "n_P": "Zhang2019 Sec. 2.1: n_P^B = (0, 0, 1)",
        "I_Pd": "Zhang2019 Sec. 3.2.3: propeller inertia negligible (40)",
        "I_Pz": "Zhang2019 Sec. 3.2.3: propeller inertia negligible (40)",
        "k_f": "placeholder (unused: no propeller inertia, thrust is the input)",
        "tau_mot": "Zhang2019 Sec. 3.2.3: thrust is the input (no motor lag)",
        "f_min": "default (no limit)",
        "f_max": "default (no limit)",
        "handedness": "Zhang2019 (3): left-handed",
        "thrust_speed": "Zhang2019 Sec. 3.2.3: f_P independent of body rates",
        "gyro": "irrelevant (I_P = 0)",
        "alpha_max": "not used (fixed-axis vehicle); default",
        "rotor_speed_band": "not used (fixed-axis vehicle); default",
        "body_origin_z": "single rigid body: B origin at the CoM",
    }
    sources = {**common, **sources}
    return Vehicle(
        name=name, kind="fixed-axis", mass=mass, inertia=inertia, r_P=r_P, n_P=[0.0, 0.0, 1.0],
        I_Pd=0.0, I_Pz=0.0, k_f=1e-5, kappa=kappa, K_d=K_d, drag_model=drag_model,
        tau_mot=0.0, thrust_speed="relative", gyro="full", sources=sources,
    )


def case1(Theta_x: float, Theta_y: float, l: float, K: float, kappa: float, f_bar: float) -> Vehicle:
    """Zhang2019 case 1: planar body ``I = diag(Tx, Ty, Tx + Ty)``, ``r_P = (l, 0, 0)``, drag (41).

    Parameters
    ----------
    Theta_x, Theta_y : float
        Principal inertias [kg m^2].
    l : float
        Thrust offset along body x [m] (> 0).
    K : float
        Yaw drag constant of (41) [N m s^2].
    kappa : float
        Torque-to-thrust ratio [m].
    f_bar : float
        Hover thrust [N]; the mass follows from (11) with the corrected hover
        (SPEC §4 errata): ``m = f_bar / (g sqrt(1 + (l K / (Ty kappa))^2))``.

    Notes
    -----
    Negligible propeller (``I_P = 0``), thrust independent of body rates.
    """
    Tx, Ty, l, K, kappa, f_bar = (_positive(n, v) for n, v in
                                  [("Theta_x", Theta_x), ("Theta_y", Theta_y), ("l", l), ("K", K), ("kappa", kappa), ("f_bar", f_bar)])
    t = l * K / (Ty * kappa)  # p_bar / r_bar from the corrected (B.7)
    mass = f_bar / (GRAVITY * math.sqrt(1.0 + t * t))
    src = {k: "Zhang2019 Sec. 3.2.3 case 1" for k in ("inertia", "r_P", "K_d", "drag_model", "kappa", "mass")}
    return _case_vehicle("case1", np.diag([Tx, Ty, Tx + Ty]), [l, 0.0, 0.0], [0.0, 0.0, K], "axial", kappa, mass, src)


def case2(Phi: float, Theta: float, l: float, J: float, K: float, kappa: float, f_bar: float) -> Vehicle:
    """Zhang2019 case 2: ``I = diag(Phi, Theta, Theta)``, ``K_d = diag(J, K, K)``, ``r_P = (l, 0, 0)``.

    Parameters
    ----------
    Phi, Theta : float
        Principal inertias [kg m^2].
    l : float
        Thrust offset [m].
    J, K : float
        Drag coefficients of (7) [N m s^2].
    kappa : float
        Torque-to-thrust ratio [m].
    f_bar : float
        Hover thrust [N]; from (B.33)-(B.34) with ``p_bar = 0``:
        ``m = f_bar kappa / (g sqrt(l^2 + kappa^2))``.
    """
    Phi, Theta, l, J, K, kappa, f_bar = (_positive(n, v) for n, v in
                                         [("Phi", Phi), ("Theta", Theta), ("l", l), ("J", J), ("K", K), ("kappa", kappa), ("f_bar", f_bar)])
    mass = f_bar * kappa / (GRAVITY * math.hypot(l, kappa))
    src = {k: "Zhang2019 Sec. 3.2.3 case 2" for k in ("inertia", "r_P", "K_d", "drag_model", "kappa", "mass")}
    return _case_vehicle("case2", np.diag([Phi, Theta, Theta]), [l, 0.0, 0.0], [J, K, K], "norm", kappa, mass, src)


def case3(Theta_x: float, Theta_y: float, Theta_z: float, K_xx: float, K_yy: float, K_zz: float,
          kappa: float, f_bar: float) -> Vehicle:
    """Zhang2019 case 3: thrust through the CoM (``r_P = 0``), ``I = diag(Theta)``, drag (7).

    Parameters
    ----------
    Theta_x, Theta_y, Theta_z : float
        Principal inertias [kg m^2].
    K_xx, K_yy, K_zz : float
        Drag coefficients [N m s^2].
    kappa : float
        Torque-to-thrust ratio [m].
    f_bar : float
        Hover thrust [N] (= m g since the spin is along the thrust).
    """
    vals = [("Theta_x", Theta_x), ("Theta_y", Theta_y), ("Theta_z", Theta_z), ("K_xx", K_xx),
            ("K_yy", K_yy), ("K_zz", K_zz), ("kappa", kappa), ("f_bar", f_bar)]
    Tx, Ty, Tz, Kx, Ky, Kz, kappa, f_bar = (_positive(n, v) for n, v in vals)
    src = {k: "Zhang2019 Sec. 3.2.3 case 3" for k in ("inertia", "r_P", "K_d", "drag_model", "kappa", "mass")}
    return _case_vehicle("case3", np.diag([Tx, Ty, Tz]), [0.0, 0.0, 0.0], [Kx, Ky, Kz], "norm", kappa, f_bar / GRAVITY, src)


def _case1_default() -> Vehicle:
    # A flat monospinner-sized plate (numbers of the order of Zhang2019 (55)).
    return case1(Theta_x=1.0e-3, Theta_y=3.0e-3, l=0.15, K=7e-5, kappa=0.016, f_bar=2.1)


def _case2_default() -> Vehicle:
    return case2(Phi=1.0e-3, Theta=3.0e-3, l=0.15, J=8e-5, K=8e-5, kappa=0.016, f_bar=2.1)


def _case3_default() -> Vehicle:
    return case3(Theta_x=1.0e-3, Theta_y=3.0e-3, Theta_z=4.0e-3, K_xx=8e-5, K_yy=9e-5, K_zz=7e-5, kappa=0.016, f_bar=2.1)


#: Catalogue name -> factory (cases with representative default parameters).
CATALOGUE: dict[str, Callable[[], Vehicle]] = {
    "monospinner": monospinner,
    "bernardes2023": bernardes2023,
    "case1": _case1_default,
    "case2": _case2_default,
    "case3": _case3_default,
}


def get_vehicle(name_or_path: str | Path) -> Vehicle | Multicopter:
    """Return a catalogue vehicle by name, or load a vehicle TOML file.

    Multicopter names (``quadrotor``, ``quadrotor-fail4``, ..., ``bispinner``) and TOML files with
    ``kind = "multicopter"`` give a :class:`~spinlin.model.multicopter.Multicopter`.

    Raises
    ------
    UnknownVehicleError
        If the name is not in the catalogue and no such file exists (or the path is a broken
        symbolic link, a symbolic-link loop, or not a regular file).
    VehicleValidationError
        If the TOML file is invalid.
    OSError
        If the file exists but cannot be read (e.g. permission denied).
    """
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise UnknownVehicleError(f"vehicle {short_repr(name_or_path)} must be a catalogue name or a path (str)")
    key = os.fspath(name_or_path)
    if isinstance(key, bytes):
        key = os.fsdecode(key)
    if key in CATALOGUE:
        return CATALOGUE[key]()
    if key in MULTICOPTER_CATALOGUE:
        return MULTICOPTER_CATALOGUE[key]()
    p = Path(key)
    q = short_repr(key)
    if p.suffix == ".toml" or p.is_symlink() or p.exists():
        try:
            st = os.stat(p)  # follows symbolic links
        except FileNotFoundError:
            if p.is_symlink():
                raise UnknownVehicleError(f"vehicle path {q} is a broken symbolic link (its target "
                                          f"{short_repr(os.readlink(p))} does not exist)") from None
            raise UnknownVehicleError(f"vehicle file {q} does not exist") from None
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise UnknownVehicleError(f"vehicle path {q} cannot be resolved: it is a symbolic link loop "
                                          "(too many levels of symbolic links)") from None
            raise
        if not stat.S_ISREG(st.st_mode):
            raise UnknownVehicleError(f"vehicle path {q} is not a file")
        return load_multicopter_toml(p) if is_multicopter_toml(p) else load_toml(p)
    raise UnknownVehicleError(
        f"unknown vehicle {q}: not a catalogue name ({', '.join([*CATALOGUE, *MULTICOPTER_CATALOGUE])}) nor a TOML file"
    )
