"""The family of relaxed hovers along a propeller-speed ratio (Mueller2016 Fig. 5; SPEC-multicopter §3.2, §3.4).

:func:`hover_family` fixes ``x_a / x_b`` (printed speeds, propellers numbered from 1) at each value of a grid,
picks the remaining freedoms by the least power (:func:`~spinlin.analysis.multicopter_hover.solve_multicopter_hover`
with a :class:`~spinlin.analysis.multicopter_hover.SpeedRatio`), and records power and feasibility along it;
each point continues from its neighbour.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import InputError, NoHoverSolution
from ..model.multicopter import Multicopter
from .multicopter_hover import MulticopterHover, SpeedRatio, solve_multicopter_hover

__all__ = ["HoverFamily", "hover_family"]


@dataclass(frozen=True, eq=False)
class HoverFamily:
    """Relaxed hovers along a speed ratio ``x_num / x_den``.

    Attributes
    ----------
    num, den : int
        Propeller numbers (from 1) of the ratio.
    values : ndarray, shape (K,)
        The ratios [-].
    exists : ndarray of bool, shape (K,)
        A hover with every propeller in its intended sense was found.
    power : ndarray, shape (K,)
        Total mechanical power (7) [W] (nan where none exists).
    feasible : ndarray of bool, shape (K,)
        Thrusts within ``[f_min, f_max]`` (False where none exists).
    rotor_speeds, thrusts : ndarray, shape (K, N)
        Printed speeds [rad/s] and thrusts [N] (nan where none exists).
    omega_B : ndarray, shape (K, 3)
        Body rates [rad/s] (nan where none exists).
    hover_radius : ndarray, shape (K,)
        Radius (19) [m].
    hovers : tuple
        The :class:`~spinlin.analysis.multicopter_hover.MulticopterHover` of each point (None where none exists).
    """

    num: int
    den: int
    values: np.ndarray
    exists: np.ndarray
    power: np.ndarray
    feasible: np.ndarray
    rotor_speeds: np.ndarray
    thrusts: np.ndarray
    omega_B: np.ndarray
    hover_radius: np.ndarray
    hovers: tuple

    def as_dict(self) -> dict:
        """JSON-ready dict (nan -> None)."""
        def clean(a):
            return [None if (isinstance(v, float) and not np.isfinite(v)) else v for v in np.asarray(a).tolist()] \
                if np.ndim(a) == 1 else [clean(r) for r in a]
        return {"num": self.num, "den": self.den, "values": self.values.tolist(), "exists": self.exists.tolist(),
                "power": clean(self.power), "feasible": self.feasible.tolist(),
                "rotor_speeds": clean(self.rotor_speeds), "thrusts": clean(self.thrusts),
                "omega_B": clean(self.omega_B), "hover_radius": clean(self.hover_radius)}


def hover_family(mc: Multicopter, values: Sequence[float] | None = None, *, ratio: tuple[int, int] | None = None,
                 n_starts: int = 6, seed: int = 0) -> HoverFamily:
    """Trace the relaxed-hover family of ``mc`` along a propeller-speed ratio (Mueller2016 Fig. 5).

    Parameters
    ----------
    mc : Multicopter
        Needs at least two working propellers.
    values : sequence of float, optional
        Ratios ``x_num / x_den`` [-] (>= 0); default 21 points from 0.5 to 1.5.
    ratio : (int, int), optional
        ``(num, den)`` propeller numbers from 1; default the second and first working propellers (for the
        two-opposing failure, ``Omega_3 / Omega_1``: the abscissa of Fig. 5).
    n_starts : int
        Seeded starts per point besides the continuation from the previous point (>= 1).
    seed : int
        Seed of the starts.

    Returns
    -------
    HoverFamily

    Notes
    -----
    With one freedom (two working propellers) each point is the unique hover of that ratio; with more, the
    other freedoms are chosen by the least power (SPEC-multicopter §3.4).
    """
    if not isinstance(mc, Multicopter):
        raise InputError("vehicle", mc, "must be a spinlin.model.multicopter.Multicopter")
    if len(mc.working) < 2:
        raise InputError("vehicle", mc.name, "needs at least two working propellers for a family (N - 1 >= 1)")
    if ratio is None:
        ratio = (mc.working[1] + 1, mc.working[0] + 1)
    if (not isinstance(ratio, (tuple, list)) or len(ratio) != 2
            or not all(isinstance(k, numbers.Integral) and not isinstance(k, bool) for k in ratio)):
        raise InputError("ratio", ratio, "must be two propeller numbers (num, den), counted from 1")
    vals = np.linspace(0.5, 1.5, 21) if values is None else np.asarray(values, dtype=float).ravel()
    if vals.size == 0 or not np.all(np.isfinite(vals)) or np.any(vals < 0):
        raise InputError("values", values, "must be a non-empty list of finite ratios >= 0")
    K, N = vals.size, mc.n_propellers
    hovers: list[MulticopterHover | None] = []
    prev: Any = None
    for v in vals:
        try:
            h = solve_multicopter_hover(mc, SpeedRatio(int(ratio[0]), int(ratio[1]), float(v)), n_starts=n_starts,
                                        seed=seed, guess=prev)
        except NoHoverSolution:
            h = None
        hovers.append(h)
        prev = h if h is not None else prev
    nan = np.full
    out = dict(power=nan(K, np.nan), rotor_speeds=nan((K, N), np.nan), thrusts=nan((K, N), np.nan),
               omega_B=nan((K, 3), np.nan), hover_radius=nan(K, np.nan))
    for k, h in enumerate(hovers):
        if h is not None:
            out["power"][k], out["rotor_speeds"][k], out["thrusts"][k] = h.power, h.rotor_speeds, h.thrusts
            out["omega_B"][k], out["hover_radius"][k] = h.omega_B, h.hover_radius
    exists = np.array([h is not None for h in hovers])
    feasible = np.array([h is not None and h.feasible for h in hovers])
    return HoverFamily(num=int(ratio[0]), den=int(ratio[1]), values=vals, exists=exists, feasible=feasible,
                       hovers=tuple(hovers), **out)
