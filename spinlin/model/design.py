"""The ``design`` vehicle family of Zhang2019 Sec. 5.1 (SPEC §2.1).

Point masses (battery 0.06 kg, electronics 0.045 kg, motor 0.04 kg) joined to the frame
centre by thin rods of 0.06 kg/m; battery and motor at two vertices of an equilateral
triangle (circumradius 0.15 m, i.e. ~30 cm across); the electronics position is the
design variable.  The geometry is spinlin's choice (the paper does not give it) and is
kept in ``spinlin/data/design_geometry.toml``.  Drag, propeller and motor are those of
the monospinner.  The body frame B has its origin at the CoM, z along the thrust axis
and axes parallel to the design frame D (x towards the motor, so the motor arm is
along x_B as in Zhang2019 Sec. 2.1).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import numpy as np

from .catalogue import monospinner
from .vehicle import Vehicle

__all__ = ["DesignGeometry", "DesignPoint", "load_design_geometry", "design_vehicle", "design_mass_properties"]


@dataclass(frozen=True)
class DesignGeometry:
    """Geometry of the design study (units: kg, m)."""

    rod_density: float
    circumradius: float
    m_motor: float
    m_battery: float
    m_electronics: float
    p_motor: tuple[float, float]
    p_battery: tuple[float, float]
    default_electronics: tuple[float, float]
    grid_x: tuple[float, float]
    grid_y: tuple[float, float]


@lru_cache(maxsize=1)
def load_design_geometry() -> DesignGeometry:
    """Read ``spinlin/data/design_geometry.toml``."""
    d = tomllib.loads(resources.files("spinlin").joinpath("data/design_geometry.toml").read_text())
    R = float(d["circumradius"])

    def vertex(angle_deg):
        a = np.radians(angle_deg)
        return (R * float(np.cos(a)), R * float(np.sin(a)))

    return DesignGeometry(
        rod_density=float(d["rod_density"]), circumradius=R,
        m_motor=float(d["motor"]["mass"]), m_battery=float(d["battery"]["mass"]),
        m_electronics=float(d["electronics"]["mass"]),
        p_motor=vertex(d["motor"]["angle_deg"]), p_battery=vertex(d["battery"]["angle_deg"]),
        default_electronics=tuple(float(v) for v in d["electronics"]["default_position"]),
        grid_x=tuple(d["grid"]["x"]), grid_y=tuple(d["grid"]["y"]),
    )


def design_mass_properties(x_e, y_e, geometry: DesignGeometry | None = None):
    """Mass [kg], CoM in D [m] and inertia about the CoM [kg m^2] for electronics at ``(x_e, y_e)``.

    Broadcasts over arrays ``x_e``, ``y_e`` (leading shape ``S``): returns ``mass (S)``,
    ``com (S, 3)``, ``inertia (S, 3, 3)``.  Point masses plus thin rods from the centre
    (rod from O to P: mass ``lambda |P|``, inertia about O ``(m/3)(|P|^2 I - P P^T)``).
    """
    g = geometry or load_design_geometry()
    x_e, y_e = np.broadcast_arrays(np.asarray(x_e, dtype=float), np.asarray(y_e, dtype=float))
    S = x_e.shape
    P_e = np.stack([x_e, y_e, np.zeros(S)], axis=-1)
    P_m = np.broadcast_to(np.array([*g.p_motor, 0.0]), S + (3,))
    P_b = np.broadcast_to(np.array([*g.p_battery, 0.0]), S + (3,))
    pts = [(g.m_motor, P_m), (g.m_battery, P_b), (g.m_electronics, P_e)]
    eye = np.eye(3)

    def about_O_point(m, P):
        r2 = np.sum(P * P, axis=-1)[..., None, None]
        return m * (r2 * eye - P[..., :, None] * P[..., None, :])

    mass = np.zeros(S)
    first = np.zeros(S + (3,))
    I_O = np.zeros(S + (3, 3))
    for m, P in pts:
        mass = mass + m
        first = first + m * P
        I_O = I_O + about_O_point(m, P)
        L = np.linalg.norm(P, axis=-1)
        m_rod = g.rod_density * L
        mass = mass + m_rod
        first = first + m_rod[..., None] * 0.5 * P
        I_O = I_O + about_O_point(m_rod[..., None, None] / 3.0, P)
    com = first / mass[..., None]
    I_c = I_O - about_O_point(mass[..., None, None], com)  # parallel-axis theorem
    return mass, com, I_c


def design_vehicle(x_e: float, y_e: float, geometry: DesignGeometry | None = None) -> Vehicle:
    """The design vehicle with electronics at ``(x_e, y_e)`` [m] in the design frame D.

    Mass, CoM, inertia and the propeller position ``r_P`` (motor vertex minus CoM) are rebuilt from the
    components of ``geometry`` (default: :func:`load_design_geometry`); all components lie in the
    plane z = 0, so the body is planar (``I_zz = I_xx + I_yy``).
    """
    g = geometry or load_design_geometry()
    mass, com, inertia = design_mass_properties(x_e, y_e, g)
    base = monospinner()
    r_P = np.array([*g.p_motor, 0.0]) - com
    src = dict(base.sources)
    src.update({
        "name": "Zhang2019 Sec. 5.1 design family",
        "mass": "Zhang2019 Sec. 5.1 component masses + rods (spinlin/data/design_geometry.toml)",
        "inertia": "point masses + thin rods about the CoM (spinlin/data/design_geometry.toml)",
        "r_P": "motor vertex minus CoM (spinlin/data/design_geometry.toml)",
    })
    return base.replace(name=f"design({x_e:+.4f},{y_e:+.4f})", mass=float(mass), inertia=inertia, r_P=r_P,
                        sources=src)


@dataclass(frozen=True)
class DesignPoint:
    """A member of the design family by its components: electronics at ``(x_e, y_e)`` [m] in D.

    Passed to :func:`spinlin.studies.perturb.perturb_vehicles` instead of the :class:`Vehicle` it builds,
    it selects the component perturbation rule (masses, positions and rod density perturbed, mass,
    CoM and inertia rebuilt).  ``geometry`` None means :func:`load_design_geometry`.
    """

    x_e: float
    y_e: float
    geometry: DesignGeometry | None = None

    def resolved_geometry(self) -> DesignGeometry:
        """``geometry`` or the default :func:`load_design_geometry`."""
        return self.geometry or load_design_geometry()

    def vehicle(self) -> Vehicle:
        """The nominal vehicle, :func:`design_vehicle` ``(x_e, y_e, geometry)``."""
        return design_vehicle(float(self.x_e), float(self.y_e), self.geometry)
