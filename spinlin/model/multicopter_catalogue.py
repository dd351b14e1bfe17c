"""Catalogue multicopters of Mueller & D'Andrea 2016 (SPEC-multicopter §5.1, §6, §7).

``MULTICOPTER_CATALOGUE`` maps the catalogue names to factories; :func:`spinlin.model.catalogue.get_vehicle`
resolves them next to the single-rotor catalogue.  :func:`eccentric_quadrotor` is the §6 family.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError
from .multicopter import Multicopter, Propeller

__all__ = ["quadrotor", "quadspinner", "trispinner", "bispinner", "eccentric_quadrotor", "MULTICOPTER_CATALOGUE",
           "ARM_LENGTH", "QUAD_PROPELLER"]

_M = "Mueller2016"
#: CoM-to-propeller distance l [m], Mueller2016 Sec. 5.1.
ARM_LENGTH = 0.17
#: The propeller of every Mueller2016 vehicle (Sec. 5.1): |kappa_f| [N s^2], kappa_tau [N m s^2], I_P [kg m^2],
#: thrust range [N].
QUAD_PROPELLER = dict(kappa_f=6.41e-6, kappa_tau=1.1e-7, I_P=1.5e-5, f_min=0.2, f_max=3.8)

_PROP_SOURCES = {
    "kappa_f": f"{_M} Sec. 5.1: |kappa_f| = 6.41e-6",
    "kappa_tau": f"{_M} Sec. 5.1: kappa_tau = 1.1e-7",
    "I_P": f"{_M} (29): I_P = diag(0, 0, 1.5e-5)",
    "f_min": f"{_M} Sec. 5.1: static-bench range 0.2-3.8 N",
    "f_max": f"{_M} Sec. 5.1: static-bench range 0.2-3.8 N",
    "tau_mot": f"{_M} Sec. 5.4: first-order motors, 15 ms",
}


def _props(positions: Sequence[Sequence[float]], spins: Sequence[int], failed: Sequence[int] = ()) -> tuple:
    return tuple(Propeller(position=pos, spin=s, failed=(i + 1) in set(failed), **QUAD_PROPELLER)
                 for i, (pos, s) in enumerate(zip(positions, spins)))


def _quad_positions(l: float = ARM_LENGTH) -> list[list[float]]:
    # SPEC-multicopter §1: propeller 1 in front (+x), 2 at +y, 3 at the rear, 4 on the right (-y)
    return [[l, 0.0, 0.0], [0.0, l, 0.0], [-l, 0.0, 0.0], [0.0, -l, 0.0]]


def quadrotor(failed: Sequence[int] = (), name: str | None = None) -> Multicopter:
    """The quadrocopter of Mueller2016 Sec. 5.1 with the propellers numbered ``failed`` (1-based) failed.

    Parameters
    ----------
    failed : sequence of int
        Failed propellers, numbered 1-4 as in the paper (e.g. ``(2, 4)``: two opposing).
    name : str, optional
        Defaults to ``"quadrotor"`` or ``"quadrotor-fail24"``.

    Notes
    -----
    Handedness (53)-(54): ``kappa_fi = (-1)^i kappa_f`` -- propellers 1 and 3 spin about ``-z_B`` (spin -1),
    2 and 4 about ``+z_B``; ``kappa_tau`` equal.
    """
    failed = tuple(sorted(int(i) for i in failed))
    if any(not 1 <= i <= 4 for i in failed) or len(set(failed)) != len(failed) or len(failed) > 3:
        raise InputError("failed", failed, "must be distinct propeller numbers in 1..4, at most three")
    nm = name or ("quadrotor" + ("-fail" + "".join(map(str, failed)) if failed else ""))
    src = {"name": f"{_M} Sec. 5", "kind": f"{_M} Sec. 2 (parallel propellers)",
           "mass": f"{_M} Sec. 5.1: 0.50 kg", "inertia": f"{_M} (28)", "K_d": f"{_M} (30)",
           "propellers": "SPEC-multicopter §1 layout (1 front, 2 left, 3 rear, 4 right), l = 0.17 m (Sec. 5.1)",
           "position": f"{_M} Sec. 5.1: l = 0.17 m", "spin": f"{_M} (53)-(54): kappa_fi = (-1)^i kappa_f",
           "failed": f"{_M} Sec. 5.2: failure case" if failed else "no failure",
           **_PROP_SOURCES}
    return Multicopter(name=nm, mass=0.50, inertia=np.diag([2.7e-3, 2.7e-3, 5.2e-3]), K_d=[0.7e-4, 0.7e-4, 1.4e-4],
                       propellers=_props(_quad_positions(), [-1, 1, -1, 1], failed), tau_mot=0.015, sources=src)


def quadspinner() -> Multicopter:
    """The quadspinner of Mueller2016 Sec. 7: the quadrocopter with all propellers of one handedness (spin -1)."""
    q = quadrotor()
    src = {**q.sources, "name": f"{_M} Sec. 7.1", "spin": f"{_M} Sec. 7: all kappa_fi = -kappa_f"}
    return Multicopter(name="quadspinner", mass=q.mass, inertia=q.inertia, K_d=q.K_d,
                       propellers=_props(_quad_positions(), [-1] * 4), tau_mot=q.tau_mot, sources=src)


def trispinner() -> Multicopter:
    """The trispinner of Mueller2016 Sec. 7: m = 0.44 kg, arms 0.17 m at 0, 120, 240 deg, (73)-(74)."""
    l = ARM_LENGTH
    pos = [[l * math.cos(a), l * math.sin(a), 0.0] for a in np.radians([0.0, 120.0, 240.0])]
    src = {"name": f"{_M} Sec. 7.2", "kind": f"{_M} Sec. 2", "mass": f"{_M} Sec. 7.2: 0.44 kg",
           "inertia": f"{_M} (73)", "K_d": f"{_M} (74)", "propellers": f"{_M} Sec. 7.2: three arms at 120 deg",
           "position": f"{_M} Sec. 7.2: arms 0.17 m", "spin": f"{_M} Sec. 7: all kappa_fi = -kappa_f",
           **_PROP_SOURCES}
    return Multicopter(name="trispinner", mass=0.44, inertia=np.diag([2.4e-3, 2.3e-3, 4.4e-3]),
                       K_d=[0.55e-4, 0.55e-4, 1.1e-4], propellers=_props(pos, [-1] * 3), tau_mot=0.015, sources=src)


def bispinner() -> Multicopter:
    """The bispinner of Mueller2016 Sec. 7: m = 0.38 kg, propellers at ``(+-0.17, 0, 0)``, (78)-(79)."""
    l = ARM_LENGTH
    src = {"name": f"{_M} Sec. 7.3", "kind": f"{_M} Sec. 2", "mass": f"{_M} Sec. 7.3: 0.38 kg",
           "inertia": f"{_M} (78)", "K_d": f"{_M} (79)",
           "propellers": "SPEC-multicopter §9: two opposite quadrocopter arms on x_B",
           "position": "SPEC-multicopter §9: arm 0.17 m assumed (not restated)",
           "spin": f"{_M} Sec. 7: all kappa_fi = -kappa_f", **_PROP_SOURCES}
    inertia = np.array([[270.0, 65.0, 0.0], [65.0, 3300.0, 0.0], [0.0, 0.0, 3400.0]]) * 1e-6
    return Multicopter(name="bispinner", mass=0.38, inertia=inertia, K_d=[0.0, 3.6e-5, 7.2e-5],
                       propellers=_props([[l, 0.0, 0.0], [-l, 0.0, 0.0]], [-1, -1]), tau_mot=0.015, sources=src)


def eccentric_quadrotor(rho: float, point_mass: float = 0.1) -> Multicopter:
    """The quadrocopter of Sec. 5.1 with a point mass at distance ``rho`` towards propeller 1 (Mueller2016 Sec. 6).

    Parameters
    ----------
    rho : float
        Distance of the point mass from the propellers' geometric centre along ``+x_B`` [m] (>= 0).
    point_mass : float
        The added mass [kg] (0.1 in the paper).

    Returns
    -------
    Multicopter
        Mass ``0.5 + point_mass``; CoM at ``c = point_mass rho / m`` on ``+x_B`` (``rho/6``); propeller positions
        relative to the new CoM; ``I = I_B + [0.5 c^2 + point_mass (rho - c)^2] diag(0, 1, 1)`` (parallel-axis
        theorem; ``I_B + (rho^2/12) diag(0, 1, 1)`` for the paper's numbers); ``K_d`` unchanged.
    """
    if isinstance(rho, bool) or not isinstance(rho, (int, float)) or not (math.isfinite(rho) and rho >= 0):
        raise InputError("rho", rho, "must be a finite distance >= 0 m")
    if isinstance(point_mass, bool) or not isinstance(point_mass, (int, float)) or not point_mass > 0:
        raise InputError("point_mass", point_mass, "must be a mass > 0 kg")
    q = quadrotor()
    m = q.mass + point_mass
    c = point_mass * rho / m
    inertia = q.inertia + (q.mass * c * c + point_mass * (rho - c) ** 2) * np.diag([0.0, 1.0, 1.0])
    props = tuple(Propeller(position=p.position - np.array([c, 0.0, 0.0]), spin=p.spin, **QUAD_PROPELLER)
                  for p in q.propellers)
    src = {**q.sources, "name": f"{_M} Sec. 6", "mass": f"{_M} Sec. 6: 0.5 kg + point mass",
           "inertia": f"{_M} Sec. 6: (28) + point mass, parallel-axis theorem",
           "position": f"{_M} Sec. 6: Sec. 5.1 layout relative to the shifted CoM"}
    return Multicopter(name=f"quadrotor-eccentric-{rho:g}", mass=m, inertia=inertia, K_d=q.K_d, propellers=props,
                       tau_mot=q.tau_mot, sources=src)


#: Catalogue name -> factory of the multicopters (SPEC-multicopter §5, §7).
MULTICOPTER_CATALOGUE: dict[str, Callable[[], Multicopter]] = {
    "quadrotor": quadrotor,
    "quadrotor-fail4": lambda: quadrotor((4,)),
    "quadrotor-fail24": lambda: quadrotor((2, 4)),
    "quadrotor-fail34": lambda: quadrotor((3, 4)),
    "quadrotor-fail234": lambda: quadrotor((2, 3, 4)),
    "quadspinner": quadspinner,
    "trispinner": trispinner,
    "bispinner": bispinner,
}
