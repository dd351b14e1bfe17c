"""LQR synthesis on the reduced (motor-augmented) model (Zhang2019 Sec. 4, (42)-(46)).

Continuous ``control.lqr`` and discrete ``control.dlqr`` (ZOH at 1 kHz by default);
both refuse a pair that is not stabilisable, naming the offending modes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .controllability import pbh
from ..errors import InputError, NotStabilizableError
from .hover import HoverSolution, solve_hover
from .linearize import LinearModel, discretize, linearize
from ..model.multicopter import Multicopter
from ..model.vehicle import Vehicle

__all__ = ["LQRDesign", "zhang_costs", "design_lqr", "lqr_for_vehicle", "design_model", "check_weights",
           "WEIGHT_TOL"]

#: Relative tolerance of the weight checks of :func:`check_weights` [-]: asymmetry
#: ``|W - W^T|_2 <= WEIGHT_TOL |W|_2``; ``Q >= 0`` means ``lambda_min(Q) >= -WEIGHT_TOL |Q|_2``,
#: ``R > 0`` means ``lambda_min(R) > WEIGHT_TOL |R|_2`` (the eigenvalues of a symmetric matrix are
#: computed to ``~n eps |W|_2``, far inside this margin).
WEIGHT_TOL = 1e-10


@dataclass(frozen=True, eq=False)
class LQRDesign:
    """An LQR gain ``u = -K x`` and its closed loop.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        Gain [input units / state units].
    S : ndarray, shape (n, n)
        Riccati solution.
    closed_loop_eigenvalues : ndarray
        Of ``A - B K`` [1/s] (continuous) or of ``A_d - B_d K`` [-] (discrete).
    Q, R : ndarray
        Weights.
    model : LinearModel
        The model designed on (discrete when ``model.dt`` is set).
    """

    K: np.ndarray
    S: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    model: LinearModel

    @property
    def dt(self) -> float | None:
        return self.model.dt

    @property
    def continuous_equivalent_eigenvalues(self) -> np.ndarray:
        """``log(z)/dt`` for a discrete design, else the eigenvalues themselves [1/s]."""
        if self.model.dt is None:
            return self.closed_loop_eigenvalues
        return np.log(self.closed_loop_eigenvalues.astype(complex)) / self.model.dt

    def as_dict(self) -> dict:
        """JSON-ready summary: ``K`` (list of rows), closed-loop eigenvalues as ``[re, im]`` pairs [1/s, or
        [-] for a discrete design], the state and input names, and ``dt`` [s] for a discrete design."""
        ev = self.closed_loop_eigenvalues
        d = {"K": self.K.tolist(), "closed_loop_eigenvalues": [[float(e.real), float(e.imag)] for e in ev],
             "states": list(self.model.states), "inputs": list(self.model.inputs)}
        if self.model.dt is not None:
            d["dt"] = self.model.dt
        return d


#: Weight put on the three rates of a multicopter when the default weights leave a closed-loop mode at the
#: stability boundary (Mueller2016's yaw-rate mode, SPEC-multicopter §4.5) [s^2/rad^2].
RATE_FIX_WEIGHT = 1e-6


def zhang_costs(model: LinearModel, position: float = 1.0, roll_pitch: float = 10.0,
                input_weight: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Weights of Zhang2019 Sec. 4: positions 1, roll and pitch 10, input 1, others 0.

    Returns
    -------
    Q : ndarray, shape (n, n)
    R : ndarray, shape (m, m)
    """
    q = np.zeros(model.n_states)
    for name in ("s_x", "s_y", "s_z"):
        q[model.index(name)] = position
    for name in ("phi", "theta"):
        q[model.index(name)] = roll_pitch
    return np.diag(q), input_weight * np.eye(model.B.shape[1])


def _weight(name: str, W, n: int, definite: bool) -> np.ndarray:
    """One LQR weight as a float (n, n) array, checked (see :func:`check_weights`)."""
    try:
        arr = np.array(W, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, W, f"must be a real ({n}, {n}) matrix") from None
    if arr.shape != (n, n):
        raise InputError(name, W, f"must have shape ({n}, {n}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(name, W, "must be finite")
    norm = float(np.linalg.norm(arr, 2))
    asym = float(np.linalg.norm(arr - arr.T, 2))
    if asym > WEIGHT_TOL * norm:
        raise InputError(name, W, f"must be symmetric: |{name} - {name}^T|_2 = {asym:.3g} > tolerance "
                         f"{WEIGHT_TOL:g} |{name}|_2 = {WEIGHT_TOL * norm:.3g}")
    lam = float(np.linalg.eigvalsh(0.5 * (arr + arr.T))[0]) if n else 0.0
    if definite and not lam > WEIGHT_TOL * norm:
        raise InputError(name, W, f"must be positive definite: min eigenvalue {lam:.6g} <= tolerance "
                         f"{WEIGHT_TOL:g} |{name}|_2 = {WEIGHT_TOL * norm:.3g}")
    if not definite and lam < -WEIGHT_TOL * norm:
        raise InputError(name, W, f"must be positive semidefinite: min eigenvalue {lam:.6g} < -tolerance "
                         f"{WEIGHT_TOL:g} |{name}|_2 = {-WEIGHT_TOL * norm:.3g}")
    return 0.5 * (arr + arr.T)  # exactly arr when arr is symmetric; python-control checks symmetry itself


def check_weights(model: LinearModel, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """Check the LQR weights of ``model``: ``Q`` (n, n) symmetric ``>= 0``, ``R`` (m, m) symmetric ``> 0``.

    Parameters
    ----------
    model : LinearModel
        Gives ``n`` (states) and ``m`` (inputs).
    Q, R : array_like
        State and input weights [1/state unit^2], [1/input unit^2].

    Returns
    -------
    Q, R : ndarray
        As float arrays, symmetrised (``(W + W^T) / 2``: unchanged for a symmetric weight).

    Raises
    ------
    InputError
        Naming ``Q`` or ``R``: not real, wrong shape, not finite, not symmetric, ``Q`` with a
        negative eigenvalue or ``R`` not positive definite; tolerances relative to the matrix's
        2-norm (:data:`WEIGHT_TOL`), the message gives the eigenvalue against the tolerance.
    """
    return (_weight("Q", Q, model.n_states, definite=False),
            _weight("R", R, model.B.shape[1], definite=True))


def design_lqr(model: LinearModel, Q: np.ndarray | None = None, R: np.ndarray | None = None) -> LQRDesign:
    """LQR for a continuous or discrete :class:`LinearModel` via python-control.

    Parameters
    ----------
    model : LinearModel
        Continuous (``dt is None``: ``control.lqr``) or discrete (``control.dlqr``).
    Q, R : ndarray, optional
        Weights; default :func:`zhang_costs` (for a multicopter with both omitted, plus :data:`RATE_FIX_WEIGHT` on
        the rates when the closed loop would otherwise not be asymptotically stable: ``_multicopter_default_design``).

    Raises
    ------
    NotStabilizableError
        If the pair has uncontrollable modes with Re >= 0 (|z| >= 1 when discrete).
    InputError
        For a ``model`` that is not a :class:`LinearModel` or weights that fail :func:`check_weights`
        (``Q`` symmetric positive semidefinite, ``R`` symmetric positive definite, finite, shapes
        (n, n) and (m, m)).
    """
    import control  # deferred: python-control imports matplotlib at import time
    if not isinstance(model, LinearModel):
        raise InputError("model", model, "must be a LinearModel (from linearize or discretize)")
    if Q is None and R is None and isinstance(model.vehicle, Multicopter):
        return _multicopter_default_design(model)
    if Q is None or R is None:
        Q0, R0 = zhang_costs(model)
        Q = Q0 if Q is None else Q
        R = R0 if R is None else R
    Q, R = check_weights(model, Q, R)
    if model.dt is None:
        rep = pbh(model.A, model.B)
        if not rep.stabilizable:
            raise NotStabilizableError(rep.offending, what=f"{model.vehicle.name} ({model.n_states}-state)")
        K, S, E = control.lqr(model.A, model.B, Q, R)
    else:
        rep = pbh(model.A, model.B, discrete=True)
        if not rep.stabilizable:
            raise NotStabilizableError(rep.offending, what=f"{model.vehicle.name} (discrete, dt={model.dt} s)")
        K, S, E = control.dlqr(model.A, model.B, Q, R)
    return LQRDesign(K=np.asarray(K), S=np.asarray(S), closed_loop_eigenvalues=np.asarray(E), Q=Q, R=R, model=model)


def _stable(model: LinearModel, eigenvalues: np.ndarray) -> bool:
    """Closed-loop eigenvalues inside the stability region: ``Re lambda < -1e-9 max(|A|_2, 1)`` (continuous) or
    ``|z| < 1 - 1e-9`` (discrete)."""
    tol = 1e-9 * max(float(np.linalg.norm(model.A, 2)), 1.0)
    if model.dt is None:
        return bool(np.max(np.real(eigenvalues)) < -tol)
    return bool(np.max(np.abs(eigenvalues)) < 1.0 - 1e-9)


def _multicopter_default_design(model: LinearModel) -> LQRDesign:
    """Zhang2019's weights on a multicopter's L-frame model, with the rate fix of Mueller2016's (27) if needed.

    A hover without spin (the quadrotor's conventional hover) leaves the yaw rate ``r`` a pure integrator that the
    weights do not see: the Riccati equation has then no stabilising solution (python-control raises) or leaves
    it at 0.  As :func:`~spinlin.analysis.multicopter_lqr.multicopter_lqr` does for (27), the design is redone
    with :data:`RATE_FIX_WEIGHT` on ``p, q, r`` (kept in ``Q`` of the result).
    """
    Q, R = zhang_costs(model)
    try:
        d = design_lqr(model, Q, R)
        if _stable(model, d.closed_loop_eigenvalues):
            return d
    except (np.linalg.LinAlgError, ValueError, ArithmeticError):
        pass  # redesigned below
    for name in ("p", "q", "r"):
        Q[model.index(name), model.index(name)] = RATE_FIX_WEIGHT
    d = design_lqr(model, Q, R)
    if not _stable(model, d.closed_loop_eigenvalues):
        raise InputError("Q", "Zhang2019 weights + rate fix", f"{model.vehicle.name}: the closed loop is not "
                         "asymptotically stable even with the rate weight")
    return d


def design_model(vehicle: Vehicle | Multicopter, hover: HoverSolution | None = None) -> LinearModel:
    """The model the LQR is designed on: reduced + motor state for a fixed-axis vehicle with
    ``tau_mot > 0`` (Zhang2019 (43)), otherwise the reduced 11-state model.

    A :class:`~spinlin.model.multicopter.Multicopter` gets its reduced L-frame model
    (:func:`~spinlin.analysis.multicopter_lframe.lframe_model`) with one thrust state per working propeller (the
    plant's rotor-speed lag) when ``tau_mot > 0``; ``hover`` is then a MulticopterHover (default: the min-power
    hover)."""
    hover = solve_hover(vehicle) if hover is None else hover
    if isinstance(vehicle, Multicopter):
        return linearize(vehicle, hover, reduced=True, motor=vehicle.tau_mot > 0)
    motor = vehicle.kind == "fixed-axis" and vehicle.tau_mot > 0
    return linearize(vehicle, hover, reduced=True, motor=motor)


def lqr_for_vehicle(vehicle: Vehicle | Multicopter, dt: float | None = None, hover: HoverSolution | None = None,
                    Q: np.ndarray | None = None, R: np.ndarray | None = None) -> LQRDesign:
    """Hover -> linearise (:func:`design_model`) -> [ZOH at ``dt``] -> LQR.

    Parameters
    ----------
    vehicle : Vehicle
    dt : float, optional
        Sample time [s] for a discrete design (Zhang2019 uses 1e-3 s, (46)).
    hover : HoverSolution, optional
    Q, R : ndarray, optional
    """
    model = design_model(vehicle, hover)
    if dt is not None:
        model = discretize(model, dt)
    return design_lqr(model, Q, R)
