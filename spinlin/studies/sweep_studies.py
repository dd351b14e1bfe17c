"""The built-in studies of ``spinlin sweep --study``: point functions for :mod:`spinlin.studies.sweep`.

:func:`saturation_point` is the Zhang2019 Sec. 5.2.1 saturation probability of a catalogue vehicle
with parameter overrides; :func:`montecarlo_point` the same (or a hover solve) for a vehicle whose
mass and inertia are perturbed with the point's generator.  :data:`STUDIES` maps the CLI's study
names to them and :data:`STUDY_PARAMS` lists the parameters each accepts.

A point may carry ``vehicle_sha256``, the :func:`vehicle_fingerprint` of the vehicle when the sweep
was built (``spinlin sweep`` adds it for a TOML file): the point function then refuses (fails the
point) a vehicle whose parameters differ, so a file edited while the sweep runs can never give
results for another vehicle.
"""

from __future__ import annotations

import hashlib
import math
from typing import Any, Mapping, Sequence

import numpy as np

from .sweep import PointFunction

__all__ = ["saturation_point", "montecarlo_point", "vehicle_fingerprint", "SATURATION_PARAMS", "STUDIES",
           "STUDY_PARAMS"]


# ---------------------------------------------------------------------------- point functions
_NOISE_FIELDS = ("sigma_position", "sigma_attitude", "sigma_rates", "sigma_motor", "sigma_actuator")
_VEHICLE_SCALARS = ("mass", "I_Pd", "I_Pz", "k_f", "kappa", "tau_mot", "f_min", "f_max", "alpha_max",
                    "body_origin_z")
_VEHICLE_CHOICES = ("gyro", "thrust_speed")
_COMPONENTS = {
    "r_P_x": ("r_P", (0,)), "r_P_y": ("r_P", (1,)), "r_P_z": ("r_P", (2,)),
    "K_d_x": ("K_d", (0,)), "K_d_y": ("K_d", (1,)), "K_d_z": ("K_d", (2,)),
    "inertia_xx": ("inertia", (0, 0)), "inertia_yy": ("inertia", (1, 1)), "inertia_zz": ("inertia", (2, 2)),
    "inertia_xy": ("inertia", (0, 1)), "inertia_xz": ("inertia", (0, 2)), "inertia_yz": ("inertia", (1, 2)),
}
#: Parameters a saturation point may set (besides the required ``vehicle``): noise sigmas of
#: :class:`spinlin.analysis.saturation.NoiseModel` (SI units, attitude in rad), ``dt`` [s], scalar vehicle
#: fields, ``gyro`` / ``thrust_speed``, and vector / matrix components (``r_P_x``, ``inertia_xy``, ...).
SATURATION_PARAMS = ("dt",) + _NOISE_FIELDS + _VEHICLE_SCALARS + _VEHICLE_CHOICES + tuple(_COMPONENTS)


def vehicle_fingerprint(vehicle) -> str:
    """SHA-256 of a vehicle's parameters: of its canonical TOML (:func:`spinlin.model.vehicle.dump_toml`).

    Equal for equal parameters whatever the file's layout or comments; any parameter change
    (also of the name or the sources) changes it.  For catalogue vehicles it changes when the
    catalogue does (e.g. between spinlin versions).
    """
    from ..model.vehicle import dump_toml

    return hashlib.sha256(dump_toml(vehicle).encode("utf-8")).hexdigest()


def _point_setup(point: Mapping[str, Any], extra: Sequence[str] = ()):
    """Vehicle, NoiseModel and dt of a point dict (unknown keys -> ValueError)."""
    from ..analysis.saturation import NoiseModel
    from ..errors import InputError
    from ..model.catalogue import get_vehicle

    if "vehicle" not in point:
        raise ValueError("point has no 'vehicle' (catalogue name or TOML path)")
    unknown = sorted(set(point) - {"vehicle", "vehicle_sha256"} - set(SATURATION_PARAMS) - set(extra))
    if unknown:
        raise ValueError(f"unknown point parameter(s) {', '.join(unknown)}; "
                         f"allowed: {', '.join(SATURATION_PARAMS + tuple(extra))}")
    vehicle = get_vehicle(point["vehicle"])
    if "vehicle_sha256" in point and vehicle_fingerprint(vehicle) != point["vehicle_sha256"]:
        raise InputError("vehicle_sha256", point["vehicle_sha256"],
                         f"the vehicle {point['vehicle']!r} changed since the sweep started (its parameters now hash "
                         f"to {vehicle_fingerprint(vehicle)[:12]}...); restore it and resume with --retry-failed, "
                         "or start a new sweep", what="point")
    changes: dict[str, Any] = {k: point[k] for k in _VEHICLE_SCALARS + _VEHICLE_CHOICES if k in point}
    arrays: dict[str, np.ndarray] = {}
    for key, (fname, idx) in _COMPONENTS.items():
        if key in point:
            a = arrays.setdefault(fname, np.array(getattr(vehicle, fname), dtype=float))
            a[idx] = point[key]
            if fname == "inertia":
                a[idx[::-1]] = point[key]
    changes.update(arrays)
    if changes:
        vehicle = vehicle.replace(**changes)
    noise = NoiseModel(**{k: point[k] for k in _NOISE_FIELDS if k in point})
    dt = point.get("dt", 1e-3)  # documented default: Zhang2019 (46), 1 kHz
    return vehicle, noise, dt


def _saturation_summary(res) -> dict:
    out = {"log10_p": res.log10_p, "sigma_u": res.sigma_u.tolist(), "sigma_u_max": float(np.max(res.sigma_u)),
           "thrust": res.thrust, "spectral_radius": res.closed_loop_spectral_radius}
    for k, v in res.log_p_parts.items():
        out[f"log10_p_{k}"] = float(v) * float(np.log10(np.e))
    return out


def saturation_point(point: dict, rng: np.random.Generator) -> dict:
    """Point function: saturation probability (Zhang2019 Sec. 5.2.1) of one design.

    Parameters
    ----------
    point : dict
        ``vehicle`` (catalogue name or TOML path), optionally ``vehicle_sha256`` (its
        :func:`vehicle_fingerprint`, checked), and optional overrides named in
        :data:`SATURATION_PARAMS`, e.g. ``{"vehicle": "monospinner", "sigma_actuator": 0.2,
        "mass": 0.21}`` (SI units; ``dt`` defaults to 1e-3 s, the noise to SPEC §5).
    rng : numpy.random.Generator
        Unused (the analysis is deterministic).

    Returns
    -------
    dict
        ``log10_p`` (per-step probability of saturating any limit), ``log10_p_<limit>``,
        ``sigma_u`` [N] (per input), ``sigma_u_max`` [N], ``thrust`` (mean, [N]),
        ``spectral_radius`` of the extended closed loop.

    Raises
    ------
    ValueError
        Unknown parameter, invalid vehicle, a vehicle whose fingerprint is not
        ``vehicle_sha256`` (:class:`~spinlin.errors.InputError`), no hover, not stabilisable
        (recorded as a failed point by the sweep runner).
    """
    from ..analysis.saturation import saturation_analysis

    vehicle, noise, dt = _point_setup(point)
    return _saturation_summary(saturation_analysis(vehicle, noise, dt))


_MC_KEYS = ("rel_sigma_mass", "rel_sigma_inertia", "sigma_tilt", "analysis")


def montecarlo_point(point: dict, rng: np.random.Generator) -> dict:
    """Point function: one Monte Carlo draw of a perturbed vehicle.

    The mass is scaled by ``1 + rel_sigma_mass * N(0, 1)``, the principal moments of
    inertia by ``1 + rel_sigma_inertia * N(0, 1)`` each, and the principal axes rotated by a
    random rotation vector with components ``sigma_tilt * N(0, 1)`` [rad], all drawn from
    ``rng`` (the point's own generator, in this order).  Moments that are not a rigid body's
    (not positive, or violating the triangle inequality ``I_max <= I_min + I_mid`` by more than the
    nominal vehicle does) are redrawn (:func:`spinlin.studies.perturb.draw_moments`), so the
    moments are Gaussian conditioned on being a body's.  Then ``analysis`` runs on the perturbed vehicle.

    Parameters
    ----------
    point : dict
        As :func:`saturation_point` (the overrides are applied before the perturbation),
        plus ``rel_sigma_mass`` [-] (default 0.05), ``rel_sigma_inertia`` [-] (default 0.05),
        ``sigma_tilt`` [rad] (default 0.02) and ``analysis``: ``'saturation'`` (default) or
        ``'hover'`` (relaxed hover only, cheaper).
    rng : numpy.random.Generator

    Returns
    -------
    dict
        The draws (``mass`` [kg], ``inertia`` [kg m^2] 3x3) and the analysis outputs:
        those of :func:`saturation_point`, or ``omega_bar`` [rad/s] and ``thrust`` [N] for
        ``'hover'``.
    """
    from ..analysis.hover import solve_hover
    from ..analysis.saturation import saturation_analysis
    from .perturb import draw_moments

    mc = {k: point[k] for k in _MC_KEYS if k in point}
    base = {k: v for k, v in point.items() if k not in _MC_KEYS}
    vehicle, noise, dt = _point_setup(base)
    s_m = float(mc.get("rel_sigma_mass", 0.05))
    s_i = float(mc.get("rel_sigma_inertia", 0.05))
    s_t = float(mc.get("sigma_tilt", 0.02))
    analysis = mc.get("analysis", "saturation")
    if analysis not in ("saturation", "hover"):
        raise ValueError(f"analysis = {analysis!r} must be 'saturation' or 'hover'")
    for k, s in (("rel_sigma_mass", s_m), ("rel_sigma_inertia", s_i), ("sigma_tilt", s_t)):
        if not (math.isfinite(s) and s >= 0):
            raise ValueError(f"{k} = {s!r} must be a finite number >= 0")
    mass = vehicle.mass * (1.0 + s_m * rng.standard_normal())
    lam0, V = np.linalg.eigh(vehicle.inertia)
    lam = draw_moments(lam0, lambda: 1.0 + s_i * rng.standard_normal(3), what="rel_sigma_inertia")
    rv = s_t * rng.standard_normal(3)
    th = float(np.linalg.norm(rv))
    Kx = np.array([[0.0, -rv[2], rv[1]], [rv[2], 0.0, -rv[0]], [-rv[1], rv[0], 0.0]])
    R = np.eye(3) + (np.sin(th) / th * Kx + (1 - np.cos(th)) / th**2 * Kx @ Kx if th > 0 else 0.0)
    W = R @ V
    inertia = W @ np.diag(lam) @ W.T
    inertia = 0.5 * (inertia + inertia.T)
    vehicle = vehicle.replace(mass=mass, inertia=inertia)
    out: dict[str, Any] = {"mass": mass, "inertia": inertia.tolist()}
    if analysis == "hover":
        h = solve_hover(vehicle)
        out.update(omega_bar=h.omega_bar, thrust=h.thrust)
    else:
        out.update(_saturation_summary(saturation_analysis(vehicle, noise, dt)))
    return out


#: Studies of ``spinlin sweep --study``: name -> point function.
STUDIES: dict[str, PointFunction] = {"saturation": saturation_point, "montecarlo": montecarlo_point}
#: Parameters each study accepts besides ``vehicle``.
STUDY_PARAMS: dict[str, tuple[str, ...]] = {"saturation": SATURATION_PARAMS,
                                            "montecarlo": SATURATION_PARAMS + _MC_KEYS}
