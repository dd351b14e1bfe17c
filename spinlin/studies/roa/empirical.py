"""Empirical region of attraction: largest converging radii of the nonlinear saturated loop.

Along unit directions ``d`` of the scaled deviation space, :func:`empirical_radii` finds the largest
radius ``r`` such that the *nonlinear* closed loop (:func:`spinlin.sim.simulation.simulate`, real
actuator limits, :class:`spinlin.sim.controllers.LQRController`) started at hover ``+ S r d``
converges (:func:`converges`, :class:`ConvergenceCriterion`): a geometric grid of radii in one
batch, then batched bisection rounds.  Plus the maps between the model's deviations and the
simulator's states (:func:`deviation_to_state`, :func:`state_to_deviation`, :func:`cl_tilt`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...analysis.frames import from_cl
from ...analysis.linearize import LinearModel
from ...analysis.lqr import LQRDesign
from ...model.state import CL
from ...model.vehicle import Vehicle
from .inputs import ROAInputError, default_caps, input_box

__all__ = ["deviation_to_state", "state_to_deviation", "cl_tilt", "ConvergenceCriterion", "converges",
           "random_directions", "direction_caps", "EmpiricalROA", "empirical_radii"]


def deviation_to_state(model: LinearModel, x_dev: np.ndarray) -> np.ndarray:
    """E-frame 14-state at ``t = 0`` of hover + a deviation in the model's states.

    Maps the model's state names into the 13-vector of :func:`spinlin.analysis.frames.from_cl`
    (``s, v, phi, theta, psi, p, q, r, df``); states the model lacks are 0 (yaw ``psi``;
    ``df`` when there is no ``f_P`` state).

    Parameters
    ----------
    model : LinearModel
    x_dev : ndarray, shape (..., n)
        Deviation in SI units.

    Returns
    -------
    ndarray, shape (..., 14)
    """
    x_dev = np.asarray(x_dev, dtype=float)
    if x_dev.shape[-1] != model.n_states:
        raise ROAInputError("x_dev", x_dev.shape, f"last axis must have length {model.n_states} ({model.states})")
    x13 = np.zeros(x_dev.shape[:-1] + (CL.N_STATES,))
    for i, name in enumerate(model.states):
        x13[..., CL.NAMES.index(name)] = x_dev[..., i]
    return from_cl(model.hover, x13)


def state_to_deviation(model: LinearModel, x_cl13: np.ndarray) -> np.ndarray:
    """The model's states picked from a C/L deviation (inverse of the mapping of :func:`deviation_to_state`).

    Parameters
    ----------
    model : LinearModel
    x_cl13 : ndarray, shape (..., 13)
        :meth:`spinlin.sim.simulation.SimResult.to_cl` output ``(s, v, phi, theta, psi, p, q, r, df)``
        [m, m/s, rad, rad/s, N].

    Returns
    -------
    ndarray, shape (..., n)
        In the model's state order (yaw dropped).
    """
    idx = [CL.NAMES.index(name) for name in model.states]
    return np.asarray(x_cl13)[..., idx]


def cl_tilt(x_cl13: np.ndarray) -> np.ndarray:
    """Tilt of the spin axis ``z_C`` from ``z_E`` (SPEC §1: ``e_z^E`` in C has z component ``cos phi cos theta``).

    Parameters
    ----------
    x_cl13 : ndarray, shape (..., 13)
        C/L deviation (:class:`spinlin.model.state.CL`; uses ``delta phi, delta theta`` [rad]).

    Returns
    -------
    ndarray, shape (...)
        ``arccos(cos phi cos theta)`` [rad].
    """
    x = np.asarray(x_cl13)
    return np.arccos(np.clip(np.cos(x[..., CL.PHI]) * np.cos(x[..., CL.THETA]), -1.0, 1.0))


@dataclass(frozen=True)
class ConvergenceCriterion:
    """When a nonlinear run counts as converged to hover.

    Parameters
    ----------
    duration : float
        Simulated time [s].
    tol : float
        Final deviation (model states, divided by the scales) must have Euclidean norm below this [-].
    tilt_deg : float
        Final tilt of the spin axis (:func:`cl_tilt`) below this [deg].
    exit_radius : float
        Runs farther than this from the origin stop early (:class:`~spinlin.sim.simulation.SimOptions`) [m].
    max_rate_factor : float
        Runs with ``|omega| > max_rate_factor * omega_bar`` stop early [-].
    record_every : int
        Plant steps between records (1 ms each).
    """

    duration: float = 10.0
    tol: float = 0.05
    tilt_deg: float = 2.0
    exit_radius: float = 50.0
    max_rate_factor: float = 10.0
    record_every: int = 50

    def __post_init__(self):
        for k in ("duration", "tol", "tilt_deg", "exit_radius", "max_rate_factor"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v > 0):
                raise ROAInputError(k, v, "must be finite and > 0")
        if not (isinstance(self.record_every, (int, np.integer)) and self.record_every >= 1):
            raise ROAInputError("record_every", self.record_every, "must be an integer >= 1")

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {k: getattr(self, k) for k in ("duration", "tol", "tilt_deg", "exit_radius", "max_rate_factor",
                                              "record_every")}


def converges(design: LQRDesign, x_dev: np.ndarray, scales: np.ndarray, criterion: ConvergenceCriterion = ConvergenceCriterion(),
              *, vehicle: Vehicle | None = None, return_result: bool = False):
    """Simulate the nonlinear LQR closed loop from hover + ``x_dev`` (one batch) and test convergence.

    Plant :func:`spinlin.sim.simulation.simulate` (RK4, 1 ms, the vehicle's real actuator limits),
    controller :class:`spinlin.sim.controllers.LQRController` (1 kHz, ideal sensors).  A member
    converged when it completed (no exit, finite), and at the end its scaled model deviation has
    norm ``< criterion.tol`` and its tilt ``< criterion.tilt_deg``.

    Parameters
    ----------
    design : LQRDesign
    x_dev : ndarray, shape (N, n)
        Initial deviations in the model's states (SI units).
    scales : ndarray, shape (n,)
        State scales for the final-deviation test.
    criterion : ConvergenceCriterion
    vehicle : Vehicle, optional
        Plant (default the design's vehicle).
    return_result : bool
        Also return the :class:`~spinlin.sim.simulation.SimResult` and its (N, T, 13) C/L deviation.

    Returns
    -------
    ok : ndarray of bool, shape (N,)
    (result, x_cl) : only with ``return_result``
    """
    from ...sim.controllers import LQRController
    from ...sim.simulation import ExitStatus, SimOptions, simulate

    model = design.model
    x_dev = np.array(x_dev, dtype=float, ndmin=2)
    x0 = deviation_to_state(model, x_dev)
    opts = SimOptions(exit_radius=criterion.exit_radius, max_rate=criterion.max_rate_factor * model.hover.omega_bar,
                      record_every=int(criterion.record_every), record_measured=False)
    res = simulate(vehicle if vehicle is not None else model.vehicle, LQRController(design), x0, criterion.duration,
                   options=opts)
    x_cl = res.to_cl(model.hover)
    final = x_cl[:, -1]
    dev = state_to_deviation(model, final) / np.asarray(scales, float)
    with np.errstate(invalid="ignore"):
        ok = ((res.status == ExitStatus.COMPLETED) & np.all(np.isfinite(final), axis=1)
              & (np.linalg.norm(dev, axis=1) < criterion.tol) & (np.degrees(cl_tilt(final)) < criterion.tilt_deg))
    if return_result:
        return ok, (res, x_cl)
    return ok


def random_directions(n_dir: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Unit vectors uniform on the sphere (normalised Gaussians).

    Parameters
    ----------
    n_dir, n : int
        Number of directions and dimension.
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n_dir, n)
        Unit rows [-] (scaled coordinates when used with :func:`empirical_radii`).
    """
    d = rng.standard_normal((n_dir, n))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def direction_caps(directions_z: np.ndarray, scales: np.ndarray, caps: np.ndarray) -> np.ndarray:
    """Largest scaled radius along each direction that keeps every state within ``caps``.

    Parameters
    ----------
    directions_z : ndarray, shape (n_dir, n)
        Directions in scaled coordinates.
    scales, caps : ndarray, shape (n,)
        State scales and caps (state units).

    Returns
    -------
    ndarray, shape (n_dir,)
        ``min_i caps_i / |scales_i d_i|`` [-] (``inf`` for a zero direction).
    """
    x = np.abs(np.asarray(directions_z, float) * np.asarray(scales, float)[None, :])
    with np.errstate(divide="ignore"):
        r = np.where(x > 0, np.asarray(caps, float)[None, :] / x, np.inf)
    return np.min(r, axis=1)


@dataclass(frozen=True, eq=False)
class EmpiricalROA:
    """Empirical ROA radii along directions of the scaled deviation space.

    Attributes
    ----------
    directions : ndarray, shape (n_dir, n)
        Unit directions in scaled coordinates ``z = x / scales``.
    scales : ndarray, shape (n,)
        State scales (state units).
    radius : ndarray, shape (n_dir,)
        Largest scaled radius found with every smaller tried radius converging [-]
        (0 when the smallest tried radius failed).
    upper : ndarray, shape (n_dir,)
        Smallest failing radius tried above ``radius`` [-] (``inf`` when none failed).
    cap : ndarray, shape (n_dir,)
        Physical cap of the search (:func:`direction_caps`) [-].
    censored : ndarray of bool, shape (n_dir,)
        True when every radius up to the cap converged (``radius`` is a lower bound).
    grid : ndarray, shape (n_dir, n_grid)
        Radii of the grid round [-].
    grid_ok : ndarray of bool, shape (n_dir, n_grid)
    n_simulated : int
        Nonlinear runs in total.
    criterion : ConvergenceCriterion
    """

    directions: np.ndarray
    scales: np.ndarray
    radius: np.ndarray
    upper: np.ndarray
    cap: np.ndarray
    censored: np.ndarray
    grid: np.ndarray
    grid_ok: np.ndarray
    n_simulated: int
    criterion: ConvergenceCriterion

    def points(self) -> np.ndarray:
        """Empirical boundary points.

        Returns
        -------
        ndarray, shape (n_dir, n)
            ``scales * radius * d`` in SI units.
        """
        return self.directions * self.radius[:, None] * self.scales[None, :]

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {"directions": self.directions.tolist(), "radius": self.radius.tolist(),
                "upper": [float(u) if np.isfinite(u) else None for u in self.upper], "cap": self.cap.tolist(),
                "censored": self.censored.tolist(), "n_simulated": self.n_simulated,
                "criterion": self.criterion.as_dict()}


def empirical_radii(design: LQRDesign, directions_z: np.ndarray, scales: np.ndarray, *, r_start: np.ndarray,
                    caps: np.ndarray | None = None, n_grid: int = 8, refine: int = 3,
                    criterion: ConvergenceCriterion = ConvergenceCriterion(),
                    vehicle: Vehicle | None = None) -> EmpiricalROA:
    """Largest converging radius along each direction (nonlinear closed loop).

    Round 0: a geometric grid of ``n_grid`` radii from ``r_start`` to the cap per direction, all
    directions and radii in ONE :func:`converges` batch; ``radius`` = the largest grid radius with
    all smaller ones converging, ``upper`` = the next one.  Then ``refine`` batched bisection
    rounds (geometric mean of the bracket; one batch per round over all directions).  When the
    first grid radius fails the bracket is ``(0, r_start)`` and the rounds halve it.

    Parameters
    ----------
    design : LQRDesign
    directions_z : ndarray, shape (n_dir, n)
        Unit directions in scaled coordinates.
    scales : ndarray, shape (n,)
        State scales (state units).
    r_start : ndarray, shape (n_dir,) or float
        Smallest radius of the grid [-] (e.g. half the LMI radius).
    caps : ndarray, shape (n,), optional
        Physical caps per state (default :func:`default_caps`).
    n_grid, refine : int
        Grid size (>= 2) and bisection rounds (>= 0).
    criterion : ConvergenceCriterion
    vehicle : Vehicle, optional
        Plant (default the design's vehicle).

    Returns
    -------
    EmpiricalROA
    """
    model = design.model
    D = np.array(directions_z, dtype=float, ndmin=2)
    n_dir, n = D.shape
    if n != model.n_states:
        raise ROAInputError("directions_z", D.shape, f"must have shape (n_dir, {model.n_states})")
    norms = np.linalg.norm(D, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-9):
        raise ROAInputError("directions_z", norms.tolist(), "rows must be unit vectors")
    if n_grid < 2 or refine < 0:
        raise ROAInputError("n_grid", (n_grid, refine), "need n_grid >= 2 and refine >= 0")
    scales = np.asarray(scales, float)
    if caps is None:
        box = input_box(model.vehicle, model.hover, model.inputs)
        caps = default_caps(model.states, model.hover.omega_bar, box.u_max)
    cap = direction_caps(D, scales, caps)
    r0 = np.broadcast_to(np.asarray(r_start, float), (n_dir,)).copy()
    if np.any(~np.isfinite(r0)) or np.any(r0 <= 0):
        raise ROAInputError("r_start", r0.tolist(), "must be finite and > 0")
    r0 = np.minimum(r0, cap / 4.0)
    grid = np.exp(np.linspace(np.log(r0), np.log(cap), n_grid, axis=1))  # (n_dir, n_grid)
    pts = (D[:, None, :] * grid[:, :, None] * scales[None, None, :]).reshape(-1, n)
    ok = converges(design, pts, scales, criterion, vehicle=vehicle).reshape(n_dir, n_grid)
    n_sim = n_dir * n_grid
    first_fail = np.where(ok.all(axis=1), n_grid, np.argmin(ok, axis=1))
    lo = np.where(first_fail > 0, grid[np.arange(n_dir), np.maximum(first_fail - 1, 0)], 0.0)
    hi = np.where(first_fail < n_grid, grid[np.arange(n_dir), np.minimum(first_fail, n_grid - 1)], np.inf)
    for _ in range(refine):
        todo = np.isfinite(hi)
        if not todo.any():
            break
        mid = np.where(lo > 0, np.sqrt(lo * np.where(np.isfinite(hi), hi, 1.0)), 0.5 * hi)
        idx = np.flatnonzero(todo)
        pts = D[idx] * mid[idx, None] * scales[None, :]
        ok_mid = converges(design, pts, scales, criterion, vehicle=vehicle)
        n_sim += idx.size
        lo[idx] = np.where(ok_mid, mid[idx], lo[idx])
        hi[idx] = np.where(ok_mid, hi[idx], mid[idx])
    return EmpiricalROA(directions=D, scales=scales, radius=lo, upper=hi, cap=cap, censored=~np.isfinite(hi),
                        grid=grid, grid_ok=ok, n_simulated=n_sim, criterion=criterion)
