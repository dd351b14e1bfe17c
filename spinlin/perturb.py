"""Random parameter perturbations for Monte Carlo studies (numeric core)."""

from __future__ import annotations

import numpy as np

__all__ = ["perturb_vehicles"]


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
