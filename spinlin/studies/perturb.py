"""Random parameter perturbations for Monte Carlo studies (numeric core)."""

from __future__ import annotations

import numpy as np

__all__ = ["perturb_vehicles", "perturb_parameters", "PARAMETER_GROUPS"]


def perturb_vehicles(vehicle, n: int, rel: float, rng: np.random.Generator) -> list:
    """``n`` perturbed copies of ``vehicle`` (Zhang2019 Sec. 5.2.2: inertia, mass and drag perturbed).

    Draws ``u ~ U(-rel, rel)`` of shape (n, 10) from ``rng``: six inertia entries
    (xx, yy, zz, xy, xz, yz), mass, ``K_d`` (x, y, z); rows whose inertia is not positive definite
    are redrawn (inertia factors only).  Each factor is ``1 + u``; CoM, propeller and geometry
    are kept.  Zero entries (e.g. the off-diagonals of a principal-axis inertia) stay zero.

    Parameters
    ----------
    vehicle : Vehicle
    n : int
        Number of copies.
    rel : float
        Relative half-width of the uniform factors, ``0 <= rel < 1`` [-].
    rng : numpy.random.Generator
        Source of the draws (the caller seeds it).
    """
    if not (np.isfinite(rel) and 0 <= rel < 1):
        raise ValueError(f"perturbation = {rel!r} must be in [0, 1)")
    u = rng.uniform(-rel, rel, size=(n, 10))
    I0 = np.asarray(vehicle.inertia, dtype=float)
    iu = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]

    def inertia(row):
        I = I0.copy()
        for k, (a, b) in enumerate(iu):
            I[a, b] = I0[a, b] * (1 + row[k])
            I[b, a] = I[a, b]
        return I

    Is = []
    for k in range(n):
        I = inertia(u[k])
        for _ in range(1000):
            if np.linalg.eigvalsh(I)[0] > 0:
                break
            u[k, :6] = rng.uniform(-rel, rel, size=6)
            I = inertia(u[k])
        else:  # pragma: no cover - only for absurd perturbations
            raise ValueError(f"perturb_vehicles: no positive definite inertia after 1000 draws (rel = {rel})")
        Is.append(I)
    K0 = np.asarray(vehicle.K_d, dtype=float)
    return [vehicle.replace(mass=float(vehicle.mass * (1 + u[k, 6])), inertia=Is[k], K_d=K0 * (1 + u[k, 7:10]))
            for k in range(n)]


#: Parameter groups of :func:`perturb_parameters` and the Vehicle fields they scale.
PARAMETER_GROUPS = {
    "inertia": "inertia (all entries, one factor each; redrawn until positive definite)",
    "mass": "mass",
    "drag": "K_d (one factor per axis)",
    "k_f": "thrust coefficient k_f",
    "h_P": "propeller position r_P relative to the centre of mass (one factor; the propeller height h_P "
           "for bernardes2023)",
}


def perturb_parameters(vehicle, n: int, rel: float, rng: np.random.Generator, groups=tuple(PARAMETER_GROUPS)) -> list:
    """``n`` copies of ``vehicle`` with the parameters of ``groups`` scaled by factors ``1 + U(-rel, rel)``.

    Parameters
    ----------
    vehicle : Vehicle
    n : int
        Number of copies.
    rel : float
        Relative half-width ``0 <= rel < 1`` [-] (the benchmark uses 0.2).
    rng : numpy.random.Generator
        Source of the draws; the same number of draws is taken whatever ``groups`` is, so the
        factors of a group do not depend on which other groups are perturbed.
    groups : sequence of str
        Keys of :data:`PARAMETER_GROUPS`.

    Returns
    -------
    list of Vehicle
    """
    unknown = [g for g in groups if g not in PARAMETER_GROUPS]
    if unknown:
        raise ValueError(f"perturb_parameters: groups {unknown} unknown; must be among {sorted(PARAMETER_GROUPS)}")
    if not (np.isfinite(rel) and 0 <= rel < 1):
        raise ValueError(f"perturbation = {rel!r} must be in [0, 1)")
    base = perturb_vehicles(vehicle, n, rel, rng)  # always drawn: streams stay aligned across groups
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
