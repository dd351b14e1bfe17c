"""Random parameter perturbations for Monte Carlo studies (numeric core).

Every perturbed vehicle is a rigid body (issue #11): its inertia is symmetric positive definite
and its principal moments satisfy the triangle inequality ``I_max <= I_min + I_mid``
(:func:`spinlin.model.vehicle.inertia_triangle_excess`).  Two rules, both seeded by the caller's
``numpy.random.Generator``; ``U(-rel, rel)`` is a uniform draw, each factor ``1 + U(-rel, rel)``:

``"components"`` (the design family of Zhang2019 Sec. 5.1, :class:`~spinlin.model.design.DesignPoint`)
    The components are perturbed and the vehicle is rebuilt from them: the masses of motor, battery and
    electronics and the rod density each by a factor; each component's position in the plane by a
    factor on its distance from the frame centre and a rotation by ``U(-rel, rel)`` rad about the
    centre (a displacement of at most about ``rel`` times the distance, radially and tangentially);
    then mass, CoM, inertia about the CoM and ``r_P`` (motor minus CoM) follow from
    :func:`~spinlin.model.design.design_vehicle`.  The components stay in the plane, so the body stays
    planar (``I_zz = I_xx + I_yy``, on the boundary of the triangle inequality) and positive definite.
    The drag ``K_d`` (aerodynamic, not a mass property) gets one factor per axis.  13 uniforms per vehicle.

``"principal"`` (any :class:`~spinlin.model.vehicle.Vehicle`, e.g. a catalogue vehicle)
    The principal moments each by a factor, the principal axes by a random rotation whose rotation
    vector is uniform in the ball of radius ``tilt`` [rad] (default ``tilt = 0.2 rel``: 0.02 rad = 1.15 deg
    at ``rel = 0.1``), the mass and each ``K_d`` entry by a factor; CoM, propeller and geometry are kept.
    A draw of the moments that violates the triangle inequality (by more than the nominal vehicle
    does: rounding for a planar one) is redrawn, so the moments are uniform *conditioned on* being
    a body's (for a planar nominal vehicle about half the draws are redrawn, and the accepted ones
    are never flatter than a plate).  The factors are positive (``rel < 1``), so positive definiteness
    is automatic.

The rule before issue #11 scaled the six inertia entries each by its own factor; on the planar design
family 50 % of the +-10 % draws violate the triangle inequality (no body has them), of the
monospinner's 40 %, of bernardes2023's 25 %.  It is kept as :func:`entrywise_inertias` (arrays, not vehicles) only to
measure that.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import InputError

__all__ = [
    "COMPONENT_PARAMS",
    "MAX_REDRAWS",
    "PARAMETER_GROUPS",
    "RULES",
    "TILT_PER_REL",
    "design_draws",
    "draw_moments",
    "entrywise_inertias",
    "perturb_component",
    "perturb_design",
    "perturb_inertia",
    "perturb_parameters",
    "perturb_vehicles",
    "random_rotations",
]

#: Perturbation rules of :func:`perturb_vehicles`.
RULES = ("components", "principal")
#: Default half-width of the principal-axis rotation of the ``"principal"`` rule per unit ``rel`` [rad].
TILT_PER_REL = 0.2
#: Redraws of one vehicle's principal moments before giving up (only for absurd perturbations).
MAX_REDRAWS = 1000


def _check_rel(rel) -> float:
    if isinstance(rel, bool) or not isinstance(rel, (int, float, np.floating, np.integer)) \
            or not (math.isfinite(rel) and 0 <= rel < 1):
        raise InputError("perturbation", rel, "must be a number in [0, 1)")
    return float(rel)


def _check_n(n) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InputError("n", n, "must be an integer >= 0")
    return int(n)


def _tilt(tilt, rel: float) -> float:
    if tilt is None:
        return TILT_PER_REL * rel
    if isinstance(tilt, bool) or not isinstance(tilt, (int, float, np.floating, np.integer)) \
            or not (math.isfinite(tilt) and 0 <= tilt <= math.pi):
        raise InputError("tilt", tilt, "must be a number in [0, pi] rad")
    return float(tilt)


def random_rotations(n: int, tilt: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` rotation matrices whose rotation vectors are uniform in the ball of radius ``tilt`` [rad].

    Draws 4 numbers per rotation from ``rng`` whatever ``tilt`` is (3 normals for the axis, 1 uniform
    ``u`` for the angle ``tilt u^(1/3)``), so ``tilt = 0`` gives identity matrices exactly and leaves
    the stream where a nonzero tilt leaves it.

    Returns
    -------
    numpy.ndarray, shape (n, 3, 3)
    """
    n = _check_n(n)
    axis = rng.standard_normal((n, 3))
    angle = tilt * np.cbrt(rng.uniform(0.0, 1.0, n))
    out = np.tile(np.eye(3), (n, 1, 1))
    for k in range(n):
        nrm = float(np.linalg.norm(axis[k]))
        th = float(angle[k])
        if th == 0.0 or nrm == 0.0:
            continue
        a = axis[k] / nrm
        K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        out[k] = np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * (K @ K)
    return out


def _accepts(lam_nominal: np.ndarray):
    """Acceptance test of perturbed moments: no worse a triangle violation than the nominal (rounding)."""
    s = np.sort(lam_nominal)
    allowed = max(float(s[2] - s[0] - s[1]), 0.0)

    def ok(lam: np.ndarray) -> bool:
        t = np.sort(lam)
        return bool(t[0] > 0 and t[2] - t[0] - t[1] <= allowed)

    return ok


def draw_moments(lam: np.ndarray, factors, what: str = "perturbation") -> np.ndarray:
    """Principal moments ``lam * factors()``, redrawn until they are a rigid body's.

    ``factors`` is a callable returning 3 factors (it draws from the caller's generator); a draw is
    accepted when the moments are positive and violate the triangle inequality by no more than
    ``lam`` does (0 for a body off the boundary, rounding for a planar one).

    Raises
    ------
    InputError
        No acceptable draw in :data:`MAX_REDRAWS` tries (names ``what``).
    """
    ok = _accepts(lam)
    for _ in range(MAX_REDRAWS):
        out = lam * np.asarray(factors(), dtype=float)
        if ok(out):
            return out
    raise InputError(what, None, f"gave no principal moments of a rigid body (positive, triangle inequality) "
                                 f"in {MAX_REDRAWS} draws; the perturbation is too large")


def perturb_inertia(inertia, n: int, rel: float, rng: np.random.Generator, *, tilt: float | None = None) -> np.ndarray:
    """``n`` inertias by the ``"principal"`` rule (module docstring): moments x ``1 + U(-rel, rel)``, redrawn
    until they satisfy the triangle inequality, then principal axes rotated by :func:`random_rotations`.

    Parameters
    ----------
    inertia : array_like, shape (3, 3)
        Nominal inertia [kg m^2] (a valid vehicle's).
    n : int
        Number of draws.
    rel : float
        Half-width of the moment factors, ``0 <= rel < 1`` [-].
    rng : numpy.random.Generator
        Source of the draws: first the moments (3 uniforms per try, vehicle by vehicle), then the rotations.
    tilt : float, optional
        Radius of the rotation-vector ball [rad]; default ``TILT_PER_REL * rel``.

    Returns
    -------
    numpy.ndarray, shape (n, 3, 3)
        ``R (I0 + V diag(lam' - lam) V^T) R^T``, symmetric to rounding, exactly ``I0`` when
        ``rel = tilt = 0``; principal moments ``lam'`` with ``(1 - rel) lam_i <= lam'_(i) <= (1 + rel) lam_i``
        (sorted), principal axes rotated by at most ``tilt``.
    """
    rel, n = _check_rel(rel), _check_n(n)
    tilt = _tilt(tilt, rel)
    I0 = np.asarray(inertia, dtype=float)
    lam, V = np.linalg.eigh(I0)
    moments = [draw_moments(lam, lambda: 1.0 + rng.uniform(-rel, rel, 3)) for _ in range(n)]
    Rs = random_rotations(n, tilt, rng)
    out = np.empty((n, 3, 3))
    for k in range(n):
        J = I0 + (V * (moments[k] - lam)) @ V.T
        J = Rs[k] @ J @ Rs[k].T
        out[k] = 0.5 * (J + J.T)
    return out


def entrywise_inertias(inertia, n: int, rel: float, rng: np.random.Generator) -> np.ndarray:
    """The rule before issue #11, for measurement only: the six entries (xx, yy, zz, xy, xz, yz) of ``inertia``
    each scaled by ``1 + U(-rel, rel)``, rows redrawn only until positive definite.

    Many results violate the triangle inequality (no body has them; :class:`~spinlin.model.vehicle.Vehicle`
    refuses them): about half at ``rel = 0.1`` for the planar design family.  Returns arrays of shape
    ``(n, 3, 3)``, not vehicles.
    """
    rel, n = _check_rel(rel), _check_n(n)
    I0 = np.asarray(inertia, dtype=float)
    iu = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
    out = np.empty((n, 3, 3))
    for k in range(n):
        for _ in range(MAX_REDRAWS):
            u = rng.uniform(-rel, rel, 6)
            J = I0.copy()
            for j, (a, b) in enumerate(iu):
                J[a, b] = J[b, a] = I0[a, b] * (1 + u[j])
            if np.linalg.eigvalsh(J)[0] > 0:
                break
        out[k] = J
    return out


#: Single-component perturbations of the design family (:func:`perturb_component`): name -> meaning.
COMPONENT_PARAMS = {
    "m_motor": "motor + propeller point mass [kg]",
    "m_battery": "battery point mass [kg]",
    "m_electronics": "electronics point mass [kg]",
    "rod_density": "density of the thin rods joining the components to the centre [kg/m]",
    "r_motor": "distance of the motor from the frame centre [m] (direction kept)",
    "r_battery": "distance of the battery from the frame centre [m] (direction kept)",
    "r_electronics": "distance of the electronics from the frame centre [m] (direction kept)",
}


def _moved(p, radial: float, angle: float) -> tuple[float, float]:
    """Point ``p`` of the plane scaled by ``1 + radial`` and turned by ``angle`` [rad] about the centre."""
    c, s = math.cos(angle), math.sin(angle)
    x, y = float(p[0]), float(p[1])
    return ((1.0 + radial) * (c * x - s * y), (1.0 + radial) * (s * x + c * y))


def _point_from_draws(point, u: np.ndarray):
    """``point`` with the 10 component draws ``u`` applied (order of :func:`design_draws`)."""
    from ..model.design import DesignPoint

    g = point.resolved_geometry()
    g2 = dataclasses.replace(
        g, m_motor=g.m_motor * (1.0 + u[0]), m_battery=g.m_battery * (1.0 + u[1]),
        m_electronics=g.m_electronics * (1.0 + u[2]), rod_density=g.rod_density * (1.0 + u[3]),
        p_motor=_moved(g.p_motor, u[4], u[5]), p_battery=_moved(g.p_battery, u[6], u[7]))
    return DesignPoint(*_moved((point.x_e, point.y_e), u[8], u[9]), geometry=g2)


def design_draws(point, n: int, rel: float, rng: np.random.Generator):
    """The component draws of the ``"components"`` rule: ``n`` perturbed design points and drag factors.

    Parameters
    ----------
    point : DesignPoint
        Nominal design (electronics position and geometry).
    n : int
        Number of draws.
    rel : float
        Half-width ``0 <= rel < 1`` [-] of every factor and of the position angles [rad].
    rng : numpy.random.Generator
        Source of the draws: ``U(-rel, rel)`` of shape ``(n, 13)``, columns ``m_motor, m_battery,
        m_electronics, rod_density``, motor (distance, angle), battery (distance, angle), electronics
        (distance, angle), ``K_d`` (x, y, z).  A position ``p`` becomes ``(1 + u_r) R_z(u_a) p``.

    Returns
    -------
    points : list of DesignPoint
        Perturbed components (each with its own geometry); with ``rel = 0`` equal to ``point``'s.
    drag_factors : numpy.ndarray, shape (n, 3)
        ``1 + u`` of ``K_d``.
    """
    rel, n = _check_rel(rel), _check_n(n)
    u = rng.uniform(-rel, rel, size=(n, 13))
    return [_point_from_draws(point, u[k]) for k in range(n)], 1.0 + u[:, 10:13]


def perturb_design(point, n: int, rel: float, rng: np.random.Generator) -> list:
    """``n`` perturbed members of the design family by the ``"components"`` rule (module docstring).

    Each vehicle is :func:`~spinlin.model.design.design_vehicle` of a point of :func:`design_draws`
    (mass, CoM, inertia, ``r_P`` rebuilt) with ``K_d`` scaled.  The total mass is the components' plus
    the rods' (density x length, both perturbed), so it stays within a factor ``(1 +- rel)^2`` of the
    nominal; its spread is that of a mass-weighted mean of the factors (standard deviation ~3 % at
    ``rel = 0.1`` for the chosen design, against 5.8 % = ``rel / sqrt(3)`` for each factor).

    Parameters
    ----------
    point : DesignPoint
    n : int
    rel : float
        ``0 <= rel < 1`` [-].
    rng : numpy.random.Generator
        As :func:`design_draws`.

    Returns
    -------
    list of Vehicle
        Named as the nominal vehicle; with ``rel = 0`` each equals ``point.vehicle()`` exactly.
    """
    from ..model.design import design_vehicle

    nominal = point.vehicle()
    points, kd = design_draws(point, n, rel, rng)
    K0 = np.asarray(nominal.K_d, dtype=float)
    return [design_vehicle(p.x_e, p.y_e, p.geometry).replace(name=nominal.name, K_d=K0 * kd[k])
            for k, p in enumerate(points)]


def perturb_component(point, param: str, rel: float):
    """The design vehicle of ``point`` with one component parameter scaled by ``1 + rel``.

    Parameters
    ----------
    point : DesignPoint
    param : str
        A key of :data:`COMPONENT_PARAMS`.
    rel : float
        Relative change ``> -1`` [-] (e.g. -0.1 for -10 %).

    Returns
    -------
    Vehicle
        Rebuilt from the components (mass, CoM, inertia, ``r_P``), named as the nominal vehicle.
    """
    if param not in COMPONENT_PARAMS:
        raise InputError("param", param, f"must be one of {', '.join(COMPONENT_PARAMS)}")
    if isinstance(rel, bool) or not isinstance(rel, (int, float, np.floating, np.integer)) \
            or not (math.isfinite(rel) and rel > -1):
        raise InputError("rel", rel, "must be a finite number > -1")
    cols = {"m_motor": 0, "m_battery": 1, "m_electronics": 2, "rod_density": 3, "r_motor": 4, "r_battery": 6,
            "r_electronics": 8}
    from ..model.design import design_vehicle

    u = np.zeros(10)
    u[cols[param]] = rel
    p = _point_from_draws(point, u)
    return design_vehicle(p.x_e, p.y_e, p.geometry).replace(name=point.vehicle().name)


def perturb_vehicles(vehicle, n: int, rel: float, rng: np.random.Generator, *, rule: str | None = None,
                     tilt: float | None = None) -> list:
    """``n`` perturbed copies of ``vehicle`` (Zhang2019 Sec. 5.2.2: inertia, mass and drag perturbed), each a rigid body.

    Parameters
    ----------
    vehicle : Vehicle or DesignPoint
        A vehicle (``"principal"`` rule) or a member of the design family given by its components
        (:class:`~spinlin.model.design.DesignPoint`, ``"components"`` rule by default).
    n : int
        Number of copies.
    rel : float
        Relative half-width of the uniform factors, ``0 <= rel < 1`` [-].
    rng : numpy.random.Generator
        Source of the draws (the caller seeds it).
    rule : {'components', 'principal'}, optional
        Default ``'components'`` for a DesignPoint, ``'principal'`` for a Vehicle (a DesignPoint may use
        ``'principal'`` on its vehicle; a Vehicle cannot use ``'components'``).  See the module docstring.
    tilt : float, optional
        ``'principal'`` only: radius of the principal-axis rotation [rad], default ``TILT_PER_REL * rel``
        (0 keeps the principal axes, e.g. an axisymmetric vehicle's upright spin).

    Returns
    -------
    list of Vehicle

    Notes
    -----
    ``'principal'`` draws from ``rng``: ``U(-rel, rel)`` of shape ``(n, 4)`` (mass, ``K_d`` x, y, z),
    then :func:`perturb_inertia`.
    """
    from ..model.design import DesignPoint

    rel, n = _check_rel(rel), _check_n(n)
    is_design = isinstance(vehicle, DesignPoint)
    rule = ("components" if is_design else "principal") if rule is None else rule
    if rule not in RULES:
        raise InputError("rule", rule, f"must be one of {', '.join(RULES)}")
    if rule == "components":
        if not is_design:
            raise InputError("rule", rule, "needs a DesignPoint (a vehicle given by its components), not a Vehicle")
        if tilt is not None:
            raise InputError("tilt", tilt, "applies to the 'principal' rule only")
        return perturb_design(vehicle, n, rel, rng)
    v = vehicle.vehicle() if is_design else vehicle
    u = rng.uniform(-rel, rel, size=(n, 4))
    Is = perturb_inertia(v.inertia, n, rel, rng, tilt=tilt)
    K0 = np.asarray(v.K_d, dtype=float)
    return [v.replace(mass=float(v.mass * (1 + u[k, 0])), inertia=Is[k], K_d=K0 * (1 + u[k, 1:4])) for k in range(n)]


#: Parameter groups of :func:`perturb_parameters` and the Vehicle fields they scale.
PARAMETER_GROUPS = {
    "inertia": "inertia (principal moments one factor each, redrawn until a rigid body's; principal axes "
               "rotated by at most 0.2 rel rad)",
    "mass": "mass",
    "drag": "K_d (one factor per axis)",
    "k_f": "thrust coefficient k_f",
    "h_P": "propeller position r_P relative to the centre of mass (one factor; the propeller height h_P "
           "for bernardes2023)",
}


def perturb_parameters(vehicle, n: int, rel: float, rng: np.random.Generator, groups=tuple(PARAMETER_GROUPS), *,
                       tilt: float | None = None) -> list:
    """``n`` copies of ``vehicle`` with the parameters of ``groups`` scaled by factors ``1 + U(-rel, rel)``.

    Parameters
    ----------
    vehicle : Vehicle
    n : int
        Number of copies.
    rel : float
        Relative half-width ``0 <= rel < 1`` [-] (the benchmark uses 0.2).
    rng : numpy.random.Generator
        Source of the draws; the same draws are taken whatever ``groups`` is (first those of
        :func:`perturb_vehicles` with the ``'principal'`` rule, then ``(n, 2)`` uniforms for ``k_f``,
        ``h_P``), so the factors of a group do not depend on which other groups are perturbed.
    groups : sequence of str
        Keys of :data:`PARAMETER_GROUPS`; the ``'inertia'`` group is the ``'principal'`` rule
        (:func:`perturb_inertia`), always a rigid body's inertia.
    tilt : float, optional
        Principal-axis rotation radius [rad] of the ``'inertia'`` group (default ``TILT_PER_REL * rel``).

    Returns
    -------
    list of Vehicle
    """
    unknown = [g for g in groups if g not in PARAMETER_GROUPS]
    if unknown:
        raise InputError("groups", unknown, f"unknown; must be among {sorted(PARAMETER_GROUPS)}")
    rel = _check_rel(rel)
    base = perturb_vehicles(vehicle, n, rel, rng, rule="principal", tilt=tilt)  # always drawn: streams stay aligned
    extra = rng.uniform(-rel, rel, size=(n, 2))
    out = []
    for k in range(n):
        kw = {}
        b = base[k]
        if "inertia" in groups:
            kw["inertia"] = b.inertia
        if "mass" in groups:
            kw["mass"] = b.mass
        if "drag" in groups:
            kw["K_d"] = b.K_d
        if "k_f" in groups:
            kw["k_f"] = float(vehicle.k_f * (1 + extra[k, 0]))
        if "h_P" in groups:
            kw["r_P"] = np.asarray(vehicle.r_P, dtype=float) * (1 + extra[k, 1])
        out.append(vehicle.replace(**kw))
    return out
