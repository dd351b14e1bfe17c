"""The hover -> linearise -> PBH -> LQR pipeline vectorised over a batch of vehicles.

For N vehicles that share ``kind``, ``gyro``, ``thrust_speed`` and ``drag_model`` (e.g.
1000 perturbed monospinners of a Monte Carlo or design study) every stage runs as a few
numpy calls on arrays with a leading batch axis instead of a Python loop over vehicles:

1. :func:`~spinlin.analysis.batch.hover.solve_hover_batch` -- relaxed hover, Zhang2019 (11)-(12):
   one batched damped Newton iteration (the fast path of :func:`spinlin.analysis.hover.solve_hover`).
2. :func:`~spinlin.analysis.batch.hover.linearize_batch` -- ``A (N, n, n)``, ``B (N, n, m)`` of
   Zhang2019 (33)-(34) [(36), (43)] from one complex-step call of
   :func:`spinlin.analysis.linearize.cl_vector_field`.
3. :func:`~spinlin.analysis.batch.controllability.pbh_batch` -- PBH test of Zhang2019 Sec. 3.2.1
   with batched balancing, eigenvalues and SVDs.
4. :func:`~spinlin.analysis.batch.lqr.lqr_batch` -- continuous LQR (Zhang2019 Sec. 4) from a
   hand-written batched CARE solver (structure-preserving doubling; Hamiltonian eigenvectors +
   Newton-Kleinman as fallback).  No library batches CARE solves.

:func:`design_batch` chains them like :func:`spinlin.analysis.lqr.lqr_for_vehicle`.  Members
that fail at some stage (no hover, not stabilisable, no stabilising Riccati solution)
are flagged by boolean masks and carry NaN in every float output -- never zeros and
never an exception for the whole batch.  A member whose hover needs a thrust outside
``[f_min, f_max]`` (which :func:`spinlin.analysis.hover.solve_hover` refuses) is flagged by
``BatchDesign.feasible``: its hover and model are kept, its gain is NaN (``check_limits=False``
designs it anyway).  Input validation errors are ``ValueError``.

The stages live in :mod:`.hover`, :mod:`.controllability` and :mod:`.lqr`; their public names are
also available here, the pipeline's public API.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ...errors import InputError
from ...model.dynamics import ModelParams
from ...model.vehicle import Vehicle
from .controllability import PBHBatch, balance_batch, pbh_batch
from .hover import HoverArrays, linearize_batch, solve_hover_batch, state_names
from .lqr import LQRBatch, lqr_batch, zhang_costs_batch

__all__ = [
    "HoverArrays",
    "solve_hover_batch",
    "linearize_batch",
    "state_names",
    "zhang_costs_batch",
    "PBHBatch",
    "pbh_batch",
    "balance_batch",
    "LQRBatch",
    "lqr_batch",
    "BatchDesign",
    "design_batch",
]


@dataclass(frozen=True, eq=False)
class BatchDesign:
    """Result of :func:`design_batch` (hover -> design model -> PBH -> LQR) for N vehicles.

    Attributes
    ----------
    hovers : HoverArrays
    A, B : ndarray, shapes (N, n, n), (N, n, m)
        Design model (reduced, motor-augmented for fixed-axis vehicles with motor lag).
    states : tuple of str
    pbh : PBHBatch
    lqr : LQRBatch
        Only for stabilisable members (others: ``ok`` False, NaN).
    Q, R : ndarray
        Weights used.
    feasible : ndarray of bool, shape (N,)
        Members with a hover whose thrust lies in ``[f_min, f_max]`` (all members with a hover when
        designed with ``check_limits=False``).
    """

    hovers: HoverArrays
    A: np.ndarray
    B: np.ndarray
    states: tuple[str, ...]
    pbh: PBHBatch
    lqr: LQRBatch
    Q: np.ndarray
    R: np.ndarray
    feasible: np.ndarray | None = None

    @property
    def ok(self) -> np.ndarray:
        """Members with a (feasible) hover, stabilisable design model and LQR gain."""
        ok = self.hovers.ok & self.pbh.stabilizable & self.lqr.ok
        return ok if self.feasible is None else ok & self.feasible

    @property
    def K(self) -> np.ndarray:
        return self.lqr.K


def design_batch(vehicles: Sequence[Vehicle], Q: np.ndarray | None = None, R: np.ndarray | None = None,
                 guess: np.ndarray | None = None, *, check_limits: bool = True) -> BatchDesign:
    """Vectorised :func:`spinlin.analysis.lqr.lqr_for_vehicle` (continuous) for N vehicles.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        Sharing kind, gyro, thrust_speed, drag_model and whether ``tau_mot > 0``.
    Q, R : ndarray, optional
        Weights; default :func:`zhang_costs_batch` (Zhang2019 Sec. 4).
    guess : array_like, optional
        Starting body rates for :func:`solve_hover_batch` [rad/s].
    check_limits : bool
        Flag members whose hover thrust lies outside ``[f_min, f_max]`` (``feasible`` False, no gain),
        as :func:`spinlin.analysis.hover.solve_hover` refuses them; ``False`` designs them too.

    Returns
    -------
    BatchDesign
    """
    vehicles = list(vehicles)
    params = ModelParams.from_vehicles(vehicles)
    motor_flags = {v.kind == "fixed-axis" and v.tau_mot > 0 for v in vehicles}
    if len(motor_flags) > 1:
        raise ValueError("design_batch: some vehicles have tau_mot > 0 and some not; the design model "
                         "(motor-augmented or not) must be shared across the batch")
    motor = motor_flags.pop()
    if not isinstance(check_limits, (bool, np.bool_)):
        raise InputError("check_limits", check_limits, "design_batch: must be True or False")
    hovers = solve_hover_batch(vehicles, guess, params=params)
    A, B = linearize_batch(params, hovers, reduced=True, motor=motor)
    states = state_names(reduced=True, motor=motor)
    Q0, R0 = zhang_costs_batch(states, B.shape[2])
    Q = Q0 if Q is None else Q
    R = R0 if R is None else R
    rep = pbh_batch(A, B)
    feasible = hovers.ok.copy()
    if check_limits:
        f_min = np.array([v.f_min for v in vehicles])
        f_max = np.array([v.f_max for v in vehicles])
        with np.errstate(invalid="ignore"):
            feasible &= (hovers.thrust >= f_min) & (hovers.thrust <= f_max)
    # as design_lqr: refuse non-stabilisable pairs; as solve_hover: infeasible hovers
    Al = np.where((rep.stabilizable & (feasible | ~hovers.ok))[:, None, None], A, np.nan)
    res = lqr_batch(Al, B, Q, R)
    return BatchDesign(hovers=hovers, A=A, B=B, states=states, pbh=rep, lqr=res, Q=np.asarray(Q), R=np.asarray(R),
                       feasible=feasible)
