"""PBH controllability / stabilisability with margins (SPEC §4; Zhang2019 Sec. 3.2).

Decisions are made on a balanced copy of the pair: ``A_b = D^-1 A D`` with ``D`` balancing the system
matrix ``[[A, B], [0, 0]]`` (LAPACK ``gebal`` through :func:`scipy.linalg.matrix_balance`, as MATLAB's
``ssbal``; balancing ``A`` alone misjudged pairs with input-only chains, see ``_balance``), ``B_b = D^-1 B`` with each
input column scaled to ``|A_b|``.  A diagonal rescaling of the states (m -> mm,
rad -> deg) changes ``D`` but not the balanced pair, so verdicts do not depend on
units.  For each eigenvalue (clusters of numerically repeated eigenvalues are
merged) the PBH matrix ``[lambda I - A_b, B_b]`` is tested with
``sigma_min / |[A_b B_b]|_2 <= tol``.

The reduced tests ``U_0`` (37), ``U_i`` (38), ``U_s(lambda)`` (39) are built from the
blocks of the reduced 11-state model.  Hand-written parts: the PBH loop and the
reduced tests (no library provides them); ranks use numpy's SVD and the
controllability matrix comes from ``control.ctrb``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize

from ..errors import InputError
from .linearize import LinearModel

__all__ = ["Mode", "ControllabilityReport", "pbh", "reduced_tests", "distance_to_uncontrollability", "analyze"]


@dataclass(frozen=True)
class Mode:
    """One eigenvalue of A with its PBH test.

    Attributes
    ----------
    eigenvalue : complex
        [1/s] (mean of a numerically repeated cluster).
    multiplicity : int
        Algebraic multiplicity (cluster size).
    sigma_min : float
        ``sigma_min([lambda I - A, B]) / |[A B]|`` on the balanced pair [-].
    controllable : bool
        ``sigma_min > tol``.
    stable : bool
        ``Re(lambda) < -stab_tol |A|``.
    """

    eigenvalue: complex
    multiplicity: int
    sigma_min: float
    controllable: bool
    stable: bool

    def as_dict(self) -> dict:
        return {"eigenvalue": [float(self.eigenvalue.real), float(self.eigenvalue.imag)],
                "multiplicity": self.multiplicity, "sigma_min": float(self.sigma_min),
                "controllable": bool(self.controllable), "stable": bool(self.stable)}


@dataclass(frozen=True)
class ControllabilityReport:
    """PBH verdicts of a pair (A, B).

    Attributes
    ----------
    modes : tuple of Mode
    controllable, stabilizable : bool
    margin : float
        Smallest relative ``sigma_min`` over the unstable-or-marginal modes [-]
        (``inf`` if there are none); compare with ``tol``.
    margin_decades : float
        ``log10(margin / tol)``: decades to the decision threshold (negative: below it).
    tol : float
        Relative rank tolerance used.
    offending : tuple of complex
        Uncontrollable modes with ``Re >= 0`` (why the pair is not stabilisable).
    uncontrollable : tuple of complex
        All uncontrollable modes.
    ctrb_rank : int
        Numerical rank of the controllability matrix of the balanced, time-scaled pair
        (a cross-check; ill-conditioned for widely spread eigenvalues).
    ctrb_singular_values : ndarray
        Its singular values, relative to the largest.
    """

    modes: tuple[Mode, ...]
    controllable: bool
    stabilizable: bool
    margin: float
    margin_decades: float
    tol: float
    offending: tuple[complex, ...]
    uncontrollable: tuple[complex, ...]
    ctrb_rank: int
    ctrb_singular_values: np.ndarray = field(repr=False)
    n_states: int = 0

    def as_dict(self) -> dict:
        """JSON-ready dict with ``controllable``, ``stabilizable``, ``margin``, ``modes``."""
        return {
            "controllable": bool(self.controllable),
            "stabilizable": bool(self.stabilizable),
            "margin": float(self.margin) if np.isfinite(self.margin) else None,
            "margin_decades": float(self.margin_decades) if np.isfinite(self.margin_decades) else None,
            "tol": self.tol,
            "ctrb_rank": int(self.ctrb_rank),
            "n_states": int(self.n_states),
            "offending_modes": [[float(l.real), float(l.imag)] for l in self.offending],
            "modes": [m.as_dict() for m in self.modes],
        }


def _balance(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``A_b = D^-1 A D``, ``B_b = D^-1 B`` (each input column then scaled to ``|A_b|_2``).

    ``D`` balances the system matrix ``[[A, B], [0, 0]]`` (as MATLAB's ``ssbal`` does), not ``A`` alone: for an
    ``A`` with a chain that only the inputs reach (a multicopter's vertical double integrator ``s_z <- v_z`` when
    its yaw rate decouples), balancing ``A`` alone scales the chain apart and reports ``sigma_min ~ 1e-10`` for a
    pair whose controllability matrix has full rank (issue #13: bispinner, trispinner, quadspinner, quadrotor with
    props 2, 4 failed).
    """
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    _, (scale_all, _) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    scale = scale_all[:n]
    Ab = A * (scale[None, :] / scale[:, None])
    Bb = B / scale[:, None]
    nA = np.linalg.norm(Ab, 2)
    nb = np.linalg.norm(Bb, axis=0)
    if nA > 0:
        Bb = Bb * np.where(nb > 0, nA / np.where(nb > 0, nb, 1.0), 1.0)
    return Ab, Bb


def _cluster(eigs: np.ndarray, tol: float) -> list[tuple[complex, int]]:
    """Group eigenvalues closer than ``tol``; return (mean, count) pairs."""
    left = list(eigs)
    out = []
    while left:
        l0 = left.pop(0)
        grp = [l0]
        rest = []
        for l in left:
            (grp if abs(l - l0) <= tol else rest).append(l)
        left = rest
        out.append((complex(np.mean(grp)), len(grp)))
    return out


def _sigma_min(lam: complex, A: np.ndarray, B: np.ndarray) -> float:
    n = A.shape[0]
    M = np.hstack([lam * np.eye(n) - A, B.astype(complex)])
    return float(np.linalg.svd(M, compute_uv=False)[-1])


def _pair(A, B, what: str = "pbh") -> tuple[np.ndarray, np.ndarray]:
    """``A`` (n, n) and ``B`` (n, m) as finite float arrays, ``n, m >= 1`` (a 1-D ``B`` is one column)."""
    arrs = []
    for name, M in (("A", A), ("B", B)):
        try:
            arrs.append(np.array(M, dtype=float))
        except (TypeError, ValueError):
            raise InputError(name, M, f"{what}: must be a real matrix") from None
    A_, B_ = arrs
    if A_.ndim != 2 or A_.shape[0] != A_.shape[1] or A_.shape[0] == 0:
        raise InputError("A", f"array of shape {A_.shape}", f"{what}: must be a non-empty square (n, n) matrix")
    if B_.ndim == 1:
        B_ = B_[:, None]
    n = A_.shape[0]
    if B_.ndim != 2 or B_.shape[0] != n or B_.shape[1] == 0:
        raise InputError("B", f"array of shape {B_.shape}", f"{what}: must have shape (n, m) = ({n}, m) with m >= 1 "
                         f"(A has {n} rows)")
    for name, M in (("A", A_), ("B", B_)):
        if not np.all(np.isfinite(M)):
            raise InputError(name, f"array of shape {M.shape} with non-finite entries", f"{what}: must be finite")
    return A_, B_


def _tolerance(name: str, value, *, positive: bool, below_one: bool = False) -> float:
    """A relative tolerance: real, finite, ``> 0`` (``positive``) or ``>= 0``, and ``< 1`` when asked."""
    ok = (not isinstance(value, (bool, np.bool_)) and isinstance(value, numbers.Real) and math.isfinite(value)
          and (value > 0 if positive else value >= 0) and (not below_one or value < 1))
    if not ok:
        rule = "a finite number " + ("> 0" if positive else ">= 0") + (" and < 1" if below_one else "") + " [-]"
        raise InputError(name, value, f"relative tolerance must be {rule}")
    return float(value)


def pbh(A: np.ndarray, B: np.ndarray, *, tol: float = 1e-9, stab_tol: float = 1e-9,
        cluster_tol: float = 1e-4, discrete: bool = False) -> ControllabilityReport:
    """PBH test of every eigenvalue of ``A`` (Zhang2019 Sec. 3.2.1, Corollary 12.6.19 of its [33]).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        State matrix [1/s] (any consistent units).
    B : ndarray, shape (n, m)
        Input matrix.
    tol : float
        Relative tolerance on ``sigma_min([lambda I - A, B]) / |[A B]|_2`` [-].
    stab_tol : float
        A mode is stable if ``Re(lambda) < -stab_tol |A|_2`` [-].
    cluster_tol : float
        Eigenvalues closer than ``cluster_tol |A|_2`` are one repeated eigenvalue [-]
        (a defective k-fold eigenvalue splits by ~eps^(1/k) |A|, 6e-6 for k = 3).
    discrete : bool
        Discrete-time pair: a mode is stable if ``|lambda| < 1 - stab_tol``.

    Returns
    -------
    ControllabilityReport

    Raises
    ------
    InputError
        Naming ``A`` / ``B`` (not real, empty, not square, shapes that do not match, non-finite) or
        a tolerance (``tol`` not in (0, 1), ``stab_tol``, ``cluster_tol`` not finite and >= 0).
    """
    import control  # deferred: python-control imports matplotlib at import time
    A, B = _pair(A, B)
    tol = _tolerance("tol", tol, positive=True, below_one=True)
    stab_tol = _tolerance("stab_tol", stab_tol, positive=False, below_one=discrete)
    cluster_tol = _tolerance("cluster_tol", cluster_tol, positive=False)
    if not isinstance(discrete, (bool, np.bool_)):
        raise InputError("discrete", discrete, "must be True or False")
    Ab, Bb = _balance(A, B)
    nA = np.linalg.norm(Ab, 2)
    nAB = np.linalg.norm(np.hstack([Ab, Bb]), 2)
    eigs = np.linalg.eigvals(Ab)
    modes = []
    for lam, mult in _cluster(eigs, cluster_tol * max(nA, 1e-300)):
        if abs(lam.imag) <= cluster_tol * nA:
            lam = complex(lam.real, 0.0)
        s = _sigma_min(lam, Ab, Bb) / nAB
        stable = abs(lam) < 1 - stab_tol if discrete else lam.real < -stab_tol * nA
        modes.append(Mode(lam, mult, float(s), bool(s > tol), bool(stable)))
    modes.sort(key=lambda m: (m.eigenvalue.real, m.eigenvalue.imag))
    unc = tuple(m.eigenvalue for m in modes if not m.controllable)
    off = tuple(m.eigenvalue for m in modes if not m.controllable and not m.stable)
    marg = [m.sigma_min for m in modes if not m.stable]
    margin = min(marg) if marg else np.inf
    # controllability-matrix cross-check on the time-scaled balanced pair
    C = np.asarray(control.ctrb(Ab / nA, Bb / nA)) if nA > 0 else np.asarray(Bb)
    sv = np.linalg.svd(C, compute_uv=False)
    sv_rel = sv / sv[0] if sv[0] > 0 else sv
    rank = int(np.sum(sv_rel > max(C.shape) * np.finfo(float).eps))
    return ControllabilityReport(
        modes=tuple(modes), controllable=not unc, stabilizable=not off, margin=float(margin),
        margin_decades=float(np.log10(margin / tol)) if np.isfinite(margin) and margin > 0 else (-np.inf if margin == 0 else np.inf),
        tol=tol, offending=off, uncontrollable=unc, ctrb_rank=rank, ctrb_singular_values=sv_rel,
        n_states=A.shape[0],
    )


def distance_to_uncontrollability(A: np.ndarray, B: np.ndarray) -> tuple[float, complex]:
    """Distance to uncontrollability ``min_lambda sigma_min([lambda I - A, B])`` (Eising), balanced pair.

    Minimised over the complex plane with Nelder-Mead from every eigenvalue of A
    (a local search; the value is an upper bound on the true distance).

    Returns
    -------
    distance : float
        Relative to ``|[A_b B_b]|_2`` [-].
    lam : complex
        Minimiser [1/s].
    """
    Ab, Bb = _balance(*_pair(A, B, "distance_to_uncontrollability"))
    nAB = np.linalg.norm(np.hstack([Ab, Bb]), 2)
    best = (np.inf, 0j)
    for lam0 in np.linalg.eigvals(Ab):
        res = scipy.optimize.minimize(lambda z: _sigma_min(complex(z[0], z[1]), Ab, Bb), [lam0.real, lam0.imag],
                                      method="Nelder-Mead", options={"xatol": 1e-8 * nAB, "fatol": 1e-14 * nAB})
        if res.fun < best[0]:
            best = (float(res.fun), complex(res.x[0], res.x[1]))
    return best[0] / nAB, best[1]


@dataclass(frozen=True)
class ReducedTests:
    """The reduced tests of Zhang2019 (37)-(39) for a single-input fixed-axis vehicle.

    ``*_sigma`` are ``sigma_min / |U|_2`` (relative) of each matrix.
    """

    U0: np.ndarray
    Ui: np.ndarray
    det_U0: float
    det_Ui: complex
    U0_sigma: float
    Ui_sigma: float
    Us: tuple[tuple[complex, float], ...]  # (lambda of A_S, relative sigma_min of U_s(lambda))

    def as_dict(self) -> dict:
        return {"det_U0": self.det_U0, "det_Ui": [self.det_Ui.real, self.det_Ui.imag],
                "U0_sigma": self.U0_sigma, "Ui_sigma": self.Ui_sigma,
                "Us": [{"eigenvalue": [l.real, l.imag], "sigma_min": s} for l, s in self.Us]}


def reduced_tests(model: LinearModel) -> ReducedTests:
    """U_0 (37), U_i (38) and U_s(lambda) (39) from a linear model with input ``delta f_P``.

    Parameters
    ----------
    model : LinearModel
        Fixed-axis model without motor state (12- or 11-state).
    """
    if not isinstance(model, LinearModel):
        raise InputError("model", model, "must be a LinearModel (from linearize)")
    if model.motor or model.B.shape[1] != 1 or model.dt is not None:
        raise InputError("model", f"LinearModel of {model.vehicle.name!r} ({model.n_states} states, "
                         f"{model.B.shape[1]} input(s), motor={model.motor}, dt={model.dt})",
                         "reduced_tests: needs a continuous single-input model without motor state")
    A_S, B_S = model.A_S, model.B_S
    h = model.hover
    m = model.vehicle.mass
    wb = h.omega_bar
    U0 = np.zeros((4, 4))
    U0[:3, 0] = [h.v_C[1], 0.0, 0.0]
    U0[:3, 1:] = -A_S.T
    U0[3, 0] = h.n_P_C[2] / m
    U0[3, 1:] = B_S
    Ui = np.zeros((4, 4), dtype=complex)
    Ui[:3, 0] = [1.0, -1j, 0.0]
    Ui[:3, 1:] = 1j * wb * np.eye(3) - A_S.T
    Ui[3, 1:] = B_S

    def rel_sigma(M):
        s = np.linalg.svd(M, compute_uv=False)
        return float(s[-1] / s[0])

    Us = []
    for lam in np.linalg.eigvals(A_S):
        M = np.hstack([lam * np.eye(3) - A_S, B_S[:, None]])
        Us.append((complex(lam), rel_sigma(M)))
    return ReducedTests(U0=U0, Ui=Ui, det_U0=float(np.linalg.det(U0)), det_Ui=complex(np.linalg.det(Ui)),
                        U0_sigma=rel_sigma(U0), Ui_sigma=rel_sigma(Ui), Us=tuple(Us))


def analyze(model: LinearModel, **kw) -> ControllabilityReport:
    """PBH test (:func:`pbh`) of a :class:`~spinlin.analysis.linearize.LinearModel`.

    Parameters
    ----------
    model : LinearModel
        Continuous model, or discrete when ``model.dt`` is set (then the stability region
        is the unit disc: ``discrete=True`` is passed unless given).
    **kw
        Passed to :func:`pbh` (``tol``, ``stab_tol``, ``cluster_tol``, ``discrete``).

    Returns
    -------
    ControllabilityReport
        The same report as ``pbh(model.A, model.B, discrete=model.dt is not None, **kw)``.
    """
    if not isinstance(model, LinearModel):
        raise InputError("model", model, "must be a LinearModel (from linearize or discretize)")
    kw.setdefault("discrete", model.dt is not None)
    return pbh(model.A, model.B, **kw)
