"""Jacobian linearisation about the relaxed hover in the C/L frames (SPEC §1, §4).

The nonlinear model is rewritten in the coordinates of Zhang2019 (32):
``x = (s^C, v^C, phi, theta, psi, p, q, r)`` [+ ``f_P``], using (21), (23), (31)
and (2), and differentiated exactly by the complex-step method (all perturbation
directions evaluated in one vectorised call).  Inputs: ``delta f_P`` (fixed-axis,
or ``f_com - f_bar`` with the motor state, (42)-(43)) or the three components of
the thrust vector in C (swashplateless, SPEC §4).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import InputError
from ..model.dynamics import G_E, ModelParams, body_angular_acceleration
from .hover import HoverSolution, solve_hover
from ..model.rotations import rotmat_from_euler_xyz_passive
from ..model.state import CL
from ..model.multicopter import Multicopter
from ..model.vehicle import GRAVITY, Vehicle

__all__ = ["LinearModel", "linearize", "cl_vector_field", "cl_rates", "cl_kinematics", "discretize", "max_sample_time", "hover_residual",
           "FULL_STATES", "HOVER_RESIDUAL_TOL"]

#: Largest relative equilibrium residual :func:`linearize` accepts (see :func:`hover_residual`) [-].
#: A hover of :func:`~spinlin.analysis.hover.solve_hover` has ``|d omega/dt| <= 1e-10 omega_bar^2``;
#: a hover of another vehicle or a perturbed hover is off by far more.
HOVER_RESIDUAL_TOL = 1e-6

#: State names of the full 12-state system, Zhang2019 (32) (the :class:`~spinlin.model.state.CL` layout without ``f_P``).
FULL_STATES = CL.NAMES[:CL.MOTOR]
_UNITS = {"s": "m", "v": "m/s", "phi": "rad", "theta": "rad", "psi": "rad", "p": "rad/s",
          "q": "rad/s", "r": "rad/s", "f_P": "N"}


def _unit(name: str) -> str:
    return _UNITS.get(name, _UNITS.get(name.split("_")[0], "N"))


@dataclass(frozen=True, eq=False)
class LinearModel:
    """A linear model ``x' = A x + B u`` (or ``x[k+1] = A x[k] + B u[k]`` when ``dt`` is set).

    Attributes
    ----------
    A, B : ndarray
        System matrices (SI units of ``states`` / ``inputs``).
    states, inputs : tuple of str
        Names (order of Zhang2019 (32), (36), (58)).
    state_units, input_units : tuple of str
    dt : float or None
        Sample time [s] for a discrete model.
    hover : HoverSolution
        The equilibrium linearised about.
    vehicle : Vehicle
    """

    A: np.ndarray
    B: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    state_units: tuple[str, ...]
    input_units: tuple[str, ...]
    hover: HoverSolution
    vehicle: Vehicle
    dt: float | None = None
    motor: bool = False
    reduced: bool = False
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def index(self, name: str) -> int:
        """Position of state ``name``."""
        return self.states.index(name)

    def block(self, rows, cols=None) -> np.ndarray:
        """Sub-matrix of A by state names."""
        cols = rows if cols is None else cols
        return self.A[np.ix_([self.index(r) for r in rows], [self.index(c) for c in cols])]

    @property
    def A_S(self) -> np.ndarray:
        """``A_S^C``: body-rate block of (34) [1/s]."""
        return self.block(["p", "q", "r"])

    @property
    def B_S(self) -> np.ndarray:
        """``B_S^C``: body-rate rows of the thrust input (fixed-axis, without motor state)."""
        if self.motor:
            return self.A[np.ix_([self.index(n) for n in "pqr"], [self.index("f_P")])][:, 0]
        return self.B[[self.index(n) for n in "pqr"], 0]

    def as_dict(self) -> dict:
        """JSON-ready dict ``{"states", "inputs", "A", "B", ...}``."""
        d = {"states": list(self.states), "inputs": list(self.inputs), "A": self.A.tolist(), "B": self.B.tolist(),
             "state_units": list(self.state_units), "input_units": list(self.input_units)}
        if self.dt is not None:
            d["dt"] = self.dt
        return d


def cl_vector_field(params: ModelParams, hover, x: np.ndarray, u: np.ndarray, motor: bool = False) -> np.ndarray:
    """Nonlinear dynamics in the C/L coordinates of Zhang2019 (32) as deviations from hover.

    Parameters
    ----------
    params : ModelParams
        Vehicle parameters (may carry a batch shape that broadcasts with ``x``).
    hover : HoverSolution or HoverArrays
        Equilibrium; its arrays (``R_CB``, ``s_C``, ``v_C``, ``omega_bar``, ``thrust``,
        ``n_P_C``) may carry a batch shape that broadcasts with ``x[..., :]``.
    x : ndarray, shape (..., 12) or (..., 13) with ``motor``
        Deviation ``(delta s^C [m], delta v^C [m/s], delta phi, theta, psi [rad], delta p, q, r [rad/s]
        [, delta f_P [N]])``.
    u : ndarray, shape (..., 1) or (..., 3)
        ``delta f_P`` / ``f_com - f_bar`` [N] (fixed-axis) or ``delta F^C`` [N] (swashplateless).
    motor : bool
        Include the motor-force state (42).

    Returns
    -------
    ndarray
        ``dx/dt`` in the same coordinates (complex-safe; used for exact Jacobians).

    Notes
    -----
    Kinematics :func:`cl_kinematics` ((21), (23), (31)); (2) for ``w'``.
    """
    R_CB = np.asarray(hover.R_CB)
    fbar = np.asarray(hover.thrust, dtype=float)
    w_C, w_B, R_CL = cl_rates(hover, x)
    if params.kind == "fixed-axis":
        if motor:
            f = x[..., CL.MOTOR] + fbar
            f_com = u[..., 0] + fbar
        else:
            f = u[..., 0] + fbar
        a_B = np.broadcast_to(params.n_P, w_B.shape)
    else:
        if motor:
            raise ValueError("motor-augmented model is defined for fixed-axis vehicles only")
        F_C = u + fbar[..., None] * hover.n_P_C
        F_B = np.einsum("...ji,...j->...i", R_CB, F_C)
        f = np.sqrt(np.sum(F_B * F_B, axis=-1))
        a_B = F_B / f[..., None]
    wdot_B = body_angular_acceleration(params, w_B, f, a_B)
    F_C_act = np.einsum("...ij,...j->...i", R_CB, f[..., None] * a_B)
    d = cl_kinematics(hover, x, w_C, R_CL, F_C_act / params.mass[..., None], wdot_B)
    if motor:
        d = np.concatenate([d, ((f_com - f) / params.tau_mot)[..., None]], axis=-1)
    return d


def cl_rates(hover, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body rates and attitude of the C/L deviation ``x`` (shared by every vehicle kind).

    Parameters
    ----------
    hover : HoverSolution or HoverArrays
        Gives ``R_CB`` and ``omega_bar`` [rad/s] (``z_C`` turns at ``omega_bar`` about ``z_L`` at hover).
    x : ndarray, shape (..., >= 12)
        C/L deviation (:class:`~spinlin.model.state.CL` layout).

    Returns
    -------
    w_C, w_B : ndarray, shape (..., 3)
        Body rates in C and in B [rad/s].
    R_CL : ndarray, shape (..., 3, 3)
        ``R_x(phi) R_y(theta) R_z(psi)`` (passive).
    """
    R_CB = np.asarray(hover.R_CB)
    wbar = np.asarray(hover.omega_bar, dtype=float)
    w_C = x[..., CL.RATES] + wbar[..., None] * np.array([0.0, 0.0, 1.0])
    R_CL = rotmat_from_euler_xyz_passive(x[..., CL.PHI], x[..., CL.THETA], x[..., CL.PSI])
    w_B = np.einsum("...ji,...j->...i", R_CB, w_C)
    return w_C, w_B, R_CL


def cl_kinematics(hover, x: np.ndarray, w_C: np.ndarray, R_CL: np.ndarray, accel_C: np.ndarray,
                  wdot_B: np.ndarray) -> np.ndarray:
    """The 12 entries of ``dx/dt`` in C/L coordinates from the force and the body angular acceleration.

    Parameters
    ----------
    hover : HoverSolution or HoverArrays
        Gives ``R_CB``, ``s_C`` [m], ``v_C`` [m/s] and ``omega_bar`` [rad/s].
    x : ndarray, shape (..., >= 12)
        C/L deviation.
    w_C, R_CL : ndarray
        From :func:`cl_rates`.
    accel_C : ndarray, shape (..., 3)
        Specific propeller force ``F^C / m`` in C [m/s^2].
    wdot_B : ndarray, shape (..., 3)
        Body angular acceleration in B [rad/s^2].

    Returns
    -------
    ndarray, shape (..., 12)

    Notes
    -----
    (21) ``s' = v - w x s``; (23) ``v' = F^C/m + R^CL g^E - w x v`` (``R^LE g^E = g^E``);
    (31) Euler rates ``= W(phi, theta) (w - R^CL (0, 0, omega_bar))``; ``w^C' = R^CB w^B'``.
    """
    R_CB = np.asarray(hover.R_CB)
    wbar = np.asarray(hover.omega_bar, dtype=float)
    s = x[..., CL.POSITION] + hover.s_C
    v = x[..., CL.VELOCITY] + hover.v_C
    phi, th = x[..., CL.PHI], x[..., CL.THETA]
    wdot_C = np.einsum("...ij,...j->...i", R_CB, wdot_B)
    sdot = v - np.cross(w_C, s)
    g_C = np.einsum("...ij,j->...i", R_CL, G_E)
    vdot = accel_C + g_C - np.cross(w_C, v)
    w_CL = w_C - wbar[..., None] * R_CL[..., :, 2]
    sp, cp, tt, ct = np.sin(phi), np.cos(phi), np.tan(th), np.cos(th)
    phidot = w_CL[..., 0] + sp * tt * w_CL[..., 1] + cp * tt * w_CL[..., 2]
    thdot = cp * w_CL[..., 1] - sp * w_CL[..., 2]
    psidot = (sp * w_CL[..., 1] + cp * w_CL[..., 2]) / ct
    return np.concatenate([sdot, vdot, np.stack([phidot, thdot, psidot], axis=-1), wdot_C], axis=-1)


def hover_residual(vehicle: Vehicle, hover: HoverSolution) -> tuple[float, str]:
    """Relative equilibrium residual of ``hover`` as a hover of ``vehicle`` (0 for an exact equilibrium).

    The C/L vector field (:func:`cl_vector_field`) at zero deviation and zero input must vanish.
    Each block of ``dx/dt`` is made dimensionless by the vehicle's own scales at that hover
    (``omega_bar`` [rad/s], ``g`` [m/s^2]):

    ========================  ==========================
    ``|d s^C/dt|`` [m/s]      ``/ (g / omega_bar)``
    ``|d v^C/dt|`` [m/s^2]    ``/ g``
    Euler rates [rad/s]       ``/ omega_bar``
    ``|d omega/dt|`` [rad/s^2] ``/ omega_bar^2``
    ========================  ==========================

    and the stored rates must agree with the frame: ``|omega_B - omega_bar z_C^B| / omega_bar``.

    Parameters
    ----------
    vehicle : Vehicle
    hover : HoverSolution

    Returns
    -------
    residual : float
        Largest of the dimensionless residuals [-] (``inf`` for non-finite ones).
    worst : str
        Which one (e.g. ``'d omega/dt / omega_bar^2'``).
    """
    wbar = float(hover.omega_bar)
    R_CB = np.asarray(hover.R_CB, dtype=float)
    with np.errstate(all="ignore"):
        d = cl_vector_field(ModelParams.from_vehicle(vehicle), hover, np.zeros(12), np.zeros(vehicle.n_inputs))
        parts = {
            "d s/dt / (g / omega_bar)": np.linalg.norm(d[CL.POSITION]) * wbar / GRAVITY,
            "d v/dt / g": np.linalg.norm(d[CL.VELOCITY]) / GRAVITY,
            "Euler rates / omega_bar": np.linalg.norm(d[CL.PHI:CL.PSI + 1]) / wbar,
            "d omega/dt / omega_bar^2": np.linalg.norm(d[CL.RATES]) / wbar**2,
            "|omega_B - omega_bar z_C| / omega_bar": np.linalg.norm(np.asarray(hover.omega_B) - wbar * R_CB[2]) / wbar,
        }
    parts = {k: (float(v) if np.isfinite(v) else math.inf) for k, v in parts.items()}
    worst = max(parts, key=parts.get)
    return parts[worst], worst


def _check_hover(vehicle: Vehicle, hover: HoverSolution) -> None:
    """InputError unless ``hover`` is a well-formed equilibrium of ``vehicle`` (:func:`hover_residual`)."""
    label = f"HoverSolution of {hover.vehicle_name!r}" if hover.vehicle_name else "HoverSolution"
    wbar, f = hover.omega_bar, hover.thrust
    if not (np.isfinite(wbar) and wbar > 0 and np.isfinite(f) and f > 0):
        raise InputError("hover", label, f"needs a finite spin rate omega_bar > 0 and thrust > 0 (got {wbar!r} rad/s, {f!r} N)")
    R = np.asarray(hover.R_CB, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)) or np.linalg.norm(R @ R.T - np.eye(3)) > 1e-9:
        raise InputError("hover", label, "R_CB must be a 3x3 rotation matrix (|R R^T - I| <= 1e-9)")
    res, worst = hover_residual(vehicle, hover)
    if not res <= HOVER_RESIDUAL_TOL:
        raise InputError("hover", label, f"is not an equilibrium of vehicle {vehicle.name!r}: relative residual "
                         f"{worst} = {res:.3g} > tolerance {HOVER_RESIDUAL_TOL:g} (solve the hover of this vehicle "
                         "with solve_hover)")


def linearize(
    vehicle: Vehicle,
    hover: HoverSolution | None = None,
    *,
    reduced: bool = False,
    motor: bool = False,
    h: float = 1e-30,
    model: str = "lframe",
) -> LinearModel:
    """Exact Jacobian linearisation about the relaxed hover (Zhang2019 (33)-(34), (36), (43)).

    Parameters
    ----------
    vehicle : Vehicle or Multicopter
        A multicopter has both models (:func:`spinlin.analysis.multicopter_lframe.lframe_model` for ``"lframe"``:
        one thrust input per working propeller, one thrust-lag state each with ``motor``).
    hover : HoverSolution or MulticopterHover, optional
        Solved with :func:`spinlin.analysis.hover.solve_hover` when omitted.
    reduced : bool
        Remove the yaw state ``psi`` (Zhang2019 (36)): 11 states (12 with ``motor``).
    motor : bool
        Append the motor-force state and use ``u = f_com - f_bar`` (Zhang2019 (42)-(43), (58)).
        Requires a fixed-axis vehicle or a multicopter with ``tau_mot > 0``.
    h : float
        Complex-step size [-].
    model : {'lframe', 'attitude'}
        ``"lframe"``: the C/L-frame model of Zhang2019 (32) (any vehicle); ``"attitude"``: the
        reduced-attitude model (27) of a multicopter (Mueller2016; :func:`spinlin.analysis.multicopter_attitude.
        attitude_model`, 5 states, N - 1 thrust inputs).

    Returns
    -------
    LinearModel

    Raises
    ------
    ValueError
        For ``motor=True`` on a vehicle without motor lag or with a thrust vector input.
    InputError
        For a ``vehicle`` or ``hover`` of the wrong type, ``h`` not in ``(0, 1e-6]``, or a ``hover``
        that is not an equilibrium of ``vehicle`` (a hover of another vehicle, or perturbed): the
        relative residual of :func:`hover_residual` must be at most :data:`HOVER_RESIDUAL_TOL`.
    """
    if model not in ("lframe", "attitude"):
        raise InputError("model", model, "must be 'lframe' or 'attitude'")
    if isinstance(vehicle, Multicopter):
        if model == "attitude":
            if reduced or motor:
                raise InputError("reduced" if reduced else "motor", True, "the reduced-attitude model (27) has no "
                                 "reduced or motor variant (use model='lframe')")
            from .multicopter_attitude import attitude_model  # deferred: that module imports LinearModel from here
            return attitude_model(vehicle, hover, h=h)
        from .multicopter_lframe import lframe_model  # deferred, as above
        return lframe_model(vehicle, hover, reduced=reduced, motor=motor, h=h)
    if model != "lframe":
        raise InputError("model", model, "'attitude' (27) applies to multicopters (see as_multicopter)")
    if not isinstance(vehicle, Vehicle):
        raise InputError("vehicle", vehicle, "must be a spinlin.model.vehicle.Vehicle")
    if hover is not None and not isinstance(hover, HoverSolution):
        raise InputError("hover", hover, "must be a HoverSolution (from solve_hover) or None")
    for name, flag in (("reduced", reduced), ("motor", motor)):
        if not isinstance(flag, (bool, np.bool_)):
            raise InputError(name, flag, "must be True or False")
    if isinstance(h, (bool, np.bool_)) or not isinstance(h, numbers.Real) or not 0 < h <= 1e-6:
        raise InputError("h", h, "complex-step size must be a real number in (0, 1e-6]")
    if motor and vehicle.kind != "fixed-axis":
        raise ValueError(f"vehicle {vehicle.name!r}: motor-augmented model needs a fixed-axis vehicle (kind={vehicle.kind!r})")
    if motor and vehicle.tau_mot <= 0:
        raise ValueError(f"vehicle {vehicle.name!r}: motor-augmented model needs tau_mot > 0 (tau_mot={vehicle.tau_mot})")
    if hover is None:
        hover = solve_hover(vehicle)
    else:
        _check_hover(vehicle, hover)
    params = ModelParams.from_vehicle(vehicle)
    n = 13 if motor else 12
    m = vehicle.n_inputs
    E = np.eye(n + m) * (1j * h)
    x = E[:, :n]
    u = E[:, n:]
    d = cl_vector_field(params, hover, x, u, motor=motor)  # (n+m, n)
    J = d.imag.T / h
    A, B = J[:, :n], J[:, n:]
    names = FULL_STATES + (("f_P",) if motor else ())
    if reduced:
        keep = [i for i, nm in enumerate(names) if nm != "psi"]
        A = A[np.ix_(keep, keep)]
        B = B[keep]
        names = tuple(names[i] for i in keep)
    if vehicle.kind == "fixed-axis":
        inputs = ("f_com",) if motor else ("f_P",)
    else:
        inputs = ("F_x^C", "F_y^C", "F_z^C")
    return LinearModel(
        A=A, B=B, states=tuple(names), inputs=inputs, state_units=tuple(_unit(s) for s in names),
        input_units=("N",) * m, hover=hover, vehicle=vehicle, motor=motor, reduced=reduced,
    )


def max_sample_time(A: np.ndarray) -> float:
    """Longest sample time that resolves every mode of ``x' = A x``: ``pi / max|lambda(A)|`` [s].

    At ``dt = pi / |lambda|`` the mode ``lambda`` is sampled twice per period (Nyquist); the fastest
    mode is the spin ``omega_bar`` (the ``+-omega_bar i`` modes), the nutation, or ``1/tau_mot`` for
    the motor-augmented model.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Continuous state matrix [1/s].

    Returns
    -------
    float
        ``pi / max|lambda(A)|`` [s]; ``inf`` when ``A`` has only zero eigenvalues.
    """
    rho = float(np.max(np.abs(np.linalg.eigvals(A)))) if np.size(A) else 0.0
    return math.pi / rho if rho > 0 else math.inf


def discretize(model: LinearModel, dt: float) -> LinearModel:
    """Zero-order-hold discretisation (Zhang2019 (46)) with ``control.sample_system``.

    Parameters
    ----------
    model : LinearModel
        Continuous model.
    dt : float
        Sample time [s]: finite, > 0 and at most :func:`max_sample_time` ``= pi / max|lambda(A)|``
        (at least two samples per period of the fastest mode; Zhang2019 uses 1 ms against a
        fastest mode of ~26 rad/s, i.e. ``dt max|lambda| = 0.026``).

    Raises
    ------
    InputError
        Naming ``dt`` when it breaks that rule (or the discrete matrices are not finite), naming
        ``model`` when it is not a continuous :class:`LinearModel`.
    """
    import control  # deferred: python-control imports matplotlib at import time
    if not isinstance(model, LinearModel):
        raise InputError("model", model, "must be a LinearModel (from linearize)")
    if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, numbers.Real) or not (math.isfinite(dt) and dt > 0):
        raise InputError("dt", dt, "sample time must be a finite number > 0 s")
    if model.dt is not None:
        raise InputError("model", f"discrete LinearModel (dt = {model.dt} s)", "is already discrete")
    dt_max = max_sample_time(model.A)
    if dt > dt_max:
        rho = math.pi / dt_max
        raise InputError("dt", dt, f"sample time must be <= pi / max|lambda(A)| = {dt_max:.4g} s (two samples per "
                         f"period of the fastest mode, |lambda| = {rho:.4g} 1/s, of {model.vehicle.name}: Nyquist)")
    sysc = control.ss(model.A, model.B, np.eye(model.n_states), 0)
    sysd = control.sample_system(sysc, float(dt), method="zoh")
    Ad, Bd = np.asarray(sysd.A), np.asarray(sysd.B)
    if not (np.all(np.isfinite(Ad)) and np.all(np.isfinite(Bd))):
        raise InputError("dt", dt, "the ZOH discretisation gives non-finite A_d, B_d")
    return replace(model, A=Ad, B=Bd, dt=float(dt))
