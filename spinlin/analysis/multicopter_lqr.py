"""LQR on the reduced-attitude model (27) of a multicopter with the weights of Mueller2016 (SPEC-multicopter §4.5).

Weights: 20 on the normal-direction errors ``eta1, eta2``, 0 on the three rates ``alpha1..3``, identity on the
thrust inputs [N^-2]; the same for every vehicle.  With zero rate weights a mode of (27) that the cost does not
see and that is marginally stable in open loop (the nominal quadrotor's yaw-rate integrator, eigenvalue 0) is
left where it is by the Riccati solution: the closed loop is then not Hurwitz.  :func:`multicopter_lqr` detects
it (a closed-loop eigenvalue with ``Re lambda >= -HURWITZ_TOL |A|_2``) and redesigns with a stated tiny weight
:data:`RATE_FIX_WEIGHT` on the three rates, reporting that it did.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..model.multicopter import Multicopter
from .linearize import LinearModel
from .lqr import RATE_FIX_WEIGHT, LQRDesign, design_lqr
from .multicopter_attitude import ATTITUDE_STATES, attitude_model
from .multicopter_hover import MulticopterHover

__all__ = ["ETA_WEIGHT", "RATE_FIX_WEIGHT", "HURWITZ_TOL", "MulticopterLQR", "mueller_costs", "multicopter_lqr"]

#: Weight on eta1, eta2 of Mueller2016 Sec. 4 (SPEC-multicopter §4.5) [-].
ETA_WEIGHT = 20.0
#: A closed-loop eigenvalue with ``Re lambda >= -HURWITZ_TOL |A|_2`` counts as not stabilised [-].
HURWITZ_TOL = 1e-9


def mueller_costs(model: LinearModel, eta: float = ETA_WEIGHT, rate: float = 0.0,
                  input_weight: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Weights of Mueller2016 Sec. 4 on (27): ``Q = diag(eta, eta, rate, rate, rate)``, ``R = input_weight I``.

    Parameters
    ----------
    model : LinearModel
        A reduced-attitude model (states ``ATTITUDE_STATES``).
    eta : float
        Weight on ``eta1, eta2`` [-] (20 in the paper).
    rate : float
        Weight on ``alpha1..3`` [s^2/rad^2] (0 in the paper).
    input_weight : float
        Weight on each thrust input [N^-2] (1 in the paper).

    Returns
    -------
    Q : ndarray, shape (5, 5)
    R : ndarray, shape (m, m)
    """
    if not isinstance(model, LinearModel) or tuple(model.states) != ATTITUDE_STATES:
        raise InputError("model", getattr(model, "states", model), f"must be a reduced-attitude model {ATTITUDE_STATES}")
    for name, v in (("eta", eta), ("rate", rate), ("input_weight", input_weight)):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not np.isfinite(v) or v < 0:
            raise InputError(name, v, "must be a finite weight >= 0")
    if not input_weight > 0:
        raise InputError("input_weight", input_weight, "must be > 0 (R positive definite)")
    return np.diag([eta, eta, rate, rate, rate]).astype(float), float(input_weight) * np.eye(model.B.shape[1])


@dataclass(frozen=True, eq=False)
class MulticopterLQR:
    """LQR on (27) with the Mueller2016 weights and the yaw-mode fix.

    Attributes
    ----------
    design : LQRDesign
        Gain ``u = -K xi`` [N per state unit], Riccati solution, closed-loop eigenvalues [1/s], weights, model.
    rate_weight : float
        Weight actually used on the rates [s^2/rad^2]: 0 (the paper's) or :data:`RATE_FIX_WEIGHT`.
    rate_fix : bool
        The zero-rate-weight design left a closed-loop eigenvalue with ``Re >= -HURWITZ_TOL |A|_2``.
    unfixed_max_real : float
        Largest real part of the closed-loop eigenvalues of the zero-rate-weight design [1/s].
    open_loop_eigenvalues : ndarray
        Of ``A`` [1/s].
    """

    design: LQRDesign
    rate_weight: float
    rate_fix: bool
    unfixed_max_real: float
    open_loop_eigenvalues: np.ndarray

    @property
    def closed_loop_eigenvalues(self) -> np.ndarray:
        """Of ``A - B K``, sorted by real part [1/s]."""
        ev = np.asarray(self.design.closed_loop_eigenvalues, dtype=complex)
        return ev[np.lexsort((ev.imag, ev.real))]

    @property
    def decay_rate(self) -> float:
        """``-max Re lambda`` of the closed loop [1/s] (stability margin; > 0 when Hurwitz)."""
        return float(-np.max(self.closed_loop_eigenvalues.real))

    @property
    def min_damping(self) -> float:
        """Smallest damping ratio ``-Re lambda / |lambda|`` of the closed-loop eigenvalues [-]."""
        ev = self.closed_loop_eigenvalues
        return float(np.min(-ev.real / np.maximum(np.abs(ev), 1e-300)))

    @property
    def hurwitz(self) -> bool:
        """Every closed-loop eigenvalue has ``Re lambda < -HURWITZ_TOL |A|_2``."""
        return self.decay_rate > HURWITZ_TOL * _scale(self.design.model.A)

    def as_dict(self) -> dict:
        """JSON-ready summary (eigenvalues as ``[re, im]`` pairs [1/s])."""
        pair = lambda ev: [[float(e.real), float(e.imag)] for e in ev]  # noqa: E731
        return {"K": self.design.K.tolist(), "Q_diag": np.diag(self.design.Q).tolist(),
                "R_diag": np.diag(self.design.R).tolist(), "rate_weight": self.rate_weight,
                "rate_fix": bool(self.rate_fix), "unfixed_max_real": self.unfixed_max_real,
                "closed_loop_eigenvalues": pair(self.closed_loop_eigenvalues),
                "open_loop_eigenvalues": pair(_sorted(self.open_loop_eigenvalues)),
                "decay_rate": self.decay_rate, "min_damping": self.min_damping, "hurwitz": self.hurwitz,
                "hurwitz_tol": HURWITZ_TOL, "inputs": list(self.design.model.inputs)}


def _scale(A: np.ndarray) -> float:
    return max(float(np.linalg.norm(A, 2)), 1e-300)


def _sorted(ev) -> np.ndarray:
    ev = np.asarray(ev, dtype=complex)
    return ev[np.lexsort((ev.imag, ev.real))]


def multicopter_lqr(mc: Multicopter | LinearModel, hover: MulticopterHover | None = None, *, eta: float = ETA_WEIGHT,
                    fix_weight: float = RATE_FIX_WEIGHT, fix: bool = True) -> MulticopterLQR:
    """LQR on (27) with the Mueller2016 weights (SPEC-multicopter §4.5), fixing a non-Hurwitz yaw-rate mode.

    Parameters
    ----------
    mc : Multicopter or LinearModel
        The vehicle (linearised with :func:`~spinlin.analysis.multicopter_attitude.attitude_model` about
        ``hover``), or its reduced-attitude model itself.
    hover : MulticopterHover, optional
        Default: the min-power hover.
    eta : float
        Weight on ``eta1, eta2`` [-].
    fix_weight : float
        Rate weight of the redesign when the zero-rate-weight closed loop is not Hurwitz [s^2/rad^2] (> 0).
    fix : bool
        Apply the fix (False: return the paper's design even if it is not Hurwitz; for comparison).

    Returns
    -------
    MulticopterLQR

    Raises
    ------
    NotStabilizableError
        If (27) has an uncontrollable mode with ``Re >= 0`` (not stabilisable: no weight helps).
    InputError
        For bad arguments, or if the redesign with ``fix_weight`` is still not Hurwitz.

    Notes
    -----
    The Riccati solution (python-control ``lqr``) stabilises only the modes the cost detects; with zero rate
    weights an integrator that is not coupled into ``eta`` stays at 0.  A rate weight ``q`` moves it to
    ``O(-sqrt(q))`` (slow: about -5e-3 1/s for the nominal quadrotor at 1e-6), leaving the other modes
    practically where they were.
    """
    model = mc if isinstance(mc, LinearModel) else attitude_model(mc, hover)
    if isinstance(fix_weight, bool) or not isinstance(fix_weight, numbers.Real) or not (0 < fix_weight < np.inf):
        raise InputError("fix_weight", fix_weight, "must be a finite weight > 0")
    if not isinstance(fix, (bool, np.bool_)):
        raise InputError("fix", fix, "must be True or False")
    Q, R = mueller_costs(model, eta=eta)
    d = design_lqr(model, Q, R)
    tol = HURWITZ_TOL * _scale(model.A)
    worst = float(np.max(np.real(d.closed_loop_eigenvalues)))
    rate_w, fixed = 0.0, False
    if fix and worst >= -tol:
        Q, R = mueller_costs(model, eta=eta, rate=float(fix_weight))
        d = design_lqr(model, Q, R)
        rate_w, fixed = float(fix_weight), True
        if float(np.max(np.real(d.closed_loop_eigenvalues))) >= -tol:
            raise InputError("fix_weight", fix_weight, "the rate weight did not make the closed loop Hurwitz")
    return MulticopterLQR(design=d, rate_weight=rate_w, rate_fix=fixed, unfixed_max_real=worst,
                          open_loop_eigenvalues=np.linalg.eigvals(model.A))

