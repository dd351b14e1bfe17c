"""The L-frame models of Zhang2019 (32), (36), (43) for a multicopter with N parallel propellers (issue #13).

The C/L coordinates are the single-rotor ones (:mod:`spinlin.analysis.linearize`, SPEC §1): the L-frame turns about
``z_E`` at the hover's spin rate, ``z_C`` is the primary axis ``n`` (20) and, at hover, C coincides with L.  Every
propeller axis is ``z_B``, so the force is ``(sum_i f_i) z_B`` and the translational equations are those of a
single rotor with the total thrust along ``n_P = z_B``; the rotation is :func:`~spinlin.model.multicopter_dynamics.
angular_acceleration` (thrusts held: the air-relative speed of each propeller is fixed by its thrust, SPEC-multicopter
§2.4).  State ``x = (delta s^C, delta v^C, delta phi, theta, psi, delta p, q, r [, delta f_P1 ... delta f_Pn])``,
input the thrust of each working propeller ``delta f_k`` (or, with the motor states, the commanded thrusts
``f_com,k - f_bar_k``: by default through the simulated plant's rotor-speed lag with the propellers' reaction torque,
``motor_model="thrust"`` through Zhang2019's thrust lag (42)).  With these, the existing pipeline --
:func:`~spinlin.analysis.controllability.analyze` (PBH), :func:`~spinlin.analysis.lqr.design_lqr`,
:func:`~spinlin.analysis.linearize.discretize`, :func:`~spinlin.analysis.estimation.kalman_gain` and
:func:`~spinlin.analysis.saturation.saturation_analysis` -- applies unchanged.

For the monospinner expressed as a one-propeller multicopter (:func:`~spinlin.model.multicopter.as_multicopter`) with
``axial_inertia=True`` (Zhang2019's ``I_P w'_PE ~ I_P w'``) and ``motor_model="thrust"`` these models equal those of
:func:`~spinlin.analysis.linearize.linearize` (tests: to 1e-9).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..model.multicopter import Multicopter
from ..model.multicopter_dynamics import angular_acceleration
from .hover import HoverSolution, c_frame
from .linearize import FULL_STATES, LinearModel, _unit, cl_kinematics, cl_rates
from .multicopter_hover import MulticopterHover, checked_hover

__all__ = ["MulticopterLFrameHover", "lframe_hover", "multicopter_cl_vector_field", "lframe_model", "MOTOR_MODELS"]

_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, eq=False)
class MulticopterLFrameHover(HoverSolution):
    """A multicopter hover in the C/L form of :class:`~spinlin.analysis.hover.HoverSolution`.

    ``thrust`` is the total thrust ``sum f_i`` [N] along ``n_P = z_B``; ``omega_bar = n . omega_bar`` [rad/s] the
    spin rate about the primary axis (signed: negative when the vehicle spins clockwise about ``n``; 0 for the
    conventional hover, whose L-frame is E); ``rotor_speed`` is NaN (one per propeller in ``source``);
    ``thrust_fraction`` the largest ``f_i / f_max,i``.

    Attributes
    ----------
    thrusts : ndarray, shape (n_working,)
        Hover thrusts ``f_bar_k`` of the working propellers [N], in index order.
    source : MulticopterHover
        The hover this was built from.
    """

    thrusts: np.ndarray = field(default_factory=lambda: np.zeros(0))
    source: MulticopterHover | None = None


def lframe_hover(mc: Multicopter, hover: MulticopterHover | MulticopterLFrameHover | None = None) -> MulticopterLFrameHover:
    """The C-frame, circle and thrusts of a multicopter hover (Zhang2019 (25)-(27) with the total thrust).

    Parameters
    ----------
    mc : Multicopter
    hover : MulticopterHover or MulticopterLFrameHover, optional
        Default: the min-power hover of :func:`~spinlin.analysis.multicopter_hover.solve_multicopter_hover`.

    Returns
    -------
    MulticopterLFrameHover
        ``R_CB`` of :func:`~spinlin.analysis.hover.c_frame` with ``z_C = n`` and ``n_P = z_B`` (``R_CB = I`` for a
        hover with ``omega_bar || z_B``), ``s_C = (-f n_P,x^C / (omega_bar^2 m), 0, 0)`` [m], ``v_C = omega_bar z_C x
        s_C`` [m/s] (``|s_C|`` is the hover radius (19)).

    Raises
    ------
    InputError
        For a ``vehicle`` or ``hover`` of the wrong type, or a hover that does not satisfy (15), (17) of ``mc``.
    """
    if isinstance(hover, MulticopterLFrameHover):
        hover = hover.source
    hover = checked_hover(mc, hover)
    w = np.asarray(hover.omega_B, dtype=float)
    n = np.asarray(hover.n, dtype=float)
    wbar = float(n @ w)
    R_CB, degenerate = c_frame(n, _Z)
    n_P_C = R_CB @ _Z
    n_P_C[1] = 0.0 if abs(n_P_C[1]) < 1e-14 else n_P_C[1]
    f = float(hover.total_thrust)
    if wbar != 0.0:
        s_C = np.array([-f * n_P_C[0] / (wbar ** 2 * mc.mass), 0.0, 0.0])  # Zhang2019 (26)
        v_C = np.array([0.0, -f * n_P_C[0] / (wbar * mc.mass), 0.0])  # (25)
    else:
        s_C, v_C = np.zeros(3), np.zeros(3)
    work = list(mc.working)
    a = mc.working_arrays()
    f_k = np.asarray(hover.thrusts, dtype=float)[work]
    return MulticopterLFrameHover(
        omega_B=w.copy(), thrust=f, omega_bar=wbar, rotor_speed=math.nan, n_a_B=n.copy(), R_CB=R_CB, n_P_C=n_P_C,
        s_C=s_C, v_C=v_C, residual=float(hover.residual), thrust_fraction=float(np.max(f_k / a["f_max"])),
        degenerate_c_frame=degenerate, vehicle_name=mc.name, thrusts=f_k, source=hover)


#: Motor models of the motor-augmented L-frame model (:func:`lframe_model`).
MOTOR_MODELS = ("speed", "thrust")


def multicopter_cl_vector_field(mc: Multicopter, hover: MulticopterLFrameHover, x: np.ndarray, u: np.ndarray, *,
                                motor: bool = False, axial_inertia: bool = False,
                                motor_model: str = "speed") -> np.ndarray:
    """Nonlinear multicopter dynamics in the C/L coordinates of Zhang2019 (32) as deviations from hover.

    Parameters
    ----------
    mc : Multicopter
    hover : MulticopterLFrameHover
        From :func:`lframe_hover`.
    x : ndarray, shape (..., 12) or (..., 12 + n_working) with ``motor``
        Deviation (module docstring): [m], [m/s], [rad], [rad/s] [, N].
    u : ndarray, shape (..., n_working)
        ``delta f_k`` [N] (``f_com,k - f_bar_k`` with ``motor``).
    motor : bool
        Append one thrust state ``f_k`` per working propeller, driven by ``f_com,k`` as ``motor_model`` says.
    axial_inertia : bool
        See :func:`~spinlin.model.multicopter_dynamics.angular_acceleration` (without ``motor`` or with
        ``motor_model="thrust"``; the speed model has its own inertia).
    motor_model : {'speed', 'thrust'}
        ``"speed"``: the plant of :mod:`spinlin.sim.multicopter_sim` -- the body speed lags,
        ``Omega_k' = (Omega_cmd,k - Omega_k) / tau_mot`` with ``Omega_cmd,k = w_com,k - r``, so the air-relative speed
        ``w_k = spin_k sqrt(f_k / kappa_f)`` obeys ``w_k' = (w_com,k - w_k) / tau_mot + r'``, ``f_k' = 2 kappa_f w_k w_k'``,
        and the propellers' acceleration reacts on the body: ``I_full omega' = M - z_B sum_k I_P,k Omega_k'``
        (``I_full`` with the axial propeller inertia).  ``"thrust"``: Zhang2019 (42), ``f_k' = (f_com,k - f_k) /
        tau_mot``, the rotation as without ``motor`` (propeller acceleration neglected, as Zhang2019 does).

    Returns
    -------
    ndarray
        ``dx/dt`` (complex-safe, for exact Jacobians).
    """
    fbar = np.asarray(hover.thrusts, dtype=float)
    nw = fbar.size
    w_C, w_B, R_CL = cl_rates(hover, x)
    if motor:
        f = x[..., 12:12 + nw] + fbar
        f_com = u + fbar
    else:
        f = u + fbar
    if motor_model not in MOTOR_MODELS:
        raise InputError("motor_model", motor_model, f"must be one of {MOTOR_MODELS}")
    speed = motor and motor_model == "speed"
    wdot_B = angular_acceleration(mc, w_B, f, axial_inertia=bool(axial_inertia or speed))
    if speed:
        a = mc.working_arrays()
        w, w_com = a["spin"] * np.sqrt(f / a["kappa_f"]), a["spin"] * np.sqrt(f_com / a["kappa_f"])
        I_full = mc.inertia + np.diag([np.sum(a["I_Pd"])] * 2 + [np.sum(a["I_P"])])
        lag = (w_com - w) / mc.tau_mot  # Omega_k' (the body speed's lag)
        wdot_B = wdot_B - np.linalg.solve(I_full, _Z) * np.sum(a["I_P"] * lag, axis=-1)[..., None]
        f_dot = 2.0 * a["kappa_f"] * w * (lag + wdot_B[..., 2:3])
    F_tot = np.sum(f, axis=-1)
    accel_C = np.einsum("ij,...j->...i", np.asarray(hover.R_CB), _Z * (F_tot / mc.mass)[..., None])
    d = cl_kinematics(hover, x, w_C, R_CL, accel_C, wdot_B)
    if motor:
        d = np.concatenate([d, f_dot if speed else (f_com - f) / mc.tau_mot], axis=-1)
    return d


def lframe_model(mc: Multicopter, hover: MulticopterHover | MulticopterLFrameHover | None = None, *,
                 reduced: bool = False, motor: bool = False, h: float = 1e-30,
                 axial_inertia: bool = False, motor_model: str = "speed") -> LinearModel:
    """Exact (complex-step) Jacobian linearisation of a multicopter about its hover in the C/L frame.

    Parameters
    ----------
    mc : Multicopter
    hover : MulticopterHover or MulticopterLFrameHover, optional
        Default: the min-power hover.
    reduced : bool
        Remove ``psi`` (Zhang2019 (36)): 11 states (+ n_working with ``motor``).
    motor : bool
        Thrust state per working propeller (``tau_mot > 0`` required); inputs ``f_com,k - f_bar_k``.
    motor_model : {'speed', 'thrust'}
        With ``motor``: ``"speed"`` (default) linearises the plant of :mod:`spinlin.sim.multicopter_sim` exactly
        (rotor-speed lag, propeller acceleration reacting on the body); ``"thrust"`` is Zhang2019 (42) (see
        :func:`multicopter_cl_vector_field`).  The monospinner's :func:`~spinlin.analysis.linearize.linearize`
        equals ``motor_model="thrust", axial_inertia=True``.
    h : float
        Complex-step size [-], in ``(0, 1e-6]``.
    axial_inertia : bool
        See :func:`~spinlin.model.multicopter_dynamics.angular_acceleration` (default False, as the model (27)).

    Returns
    -------
    LinearModel
        ``states`` :data:`~spinlin.analysis.linearize.FULL_STATES` (without ``psi`` when reduced) + ``f_P<k>``,
        ``inputs`` ``f_<k>`` or ``f_com<k>`` with the 1-based propeller numbers ``k`` of the working propellers;
        ``hover`` the :class:`MulticopterLFrameHover`, ``vehicle`` ``mc``.

    Raises
    ------
    InputError
        For bad arguments (the message names them), ``motor`` with ``tau_mot = 0``.
    """
    if not isinstance(mc, Multicopter):
        raise InputError("vehicle", mc, "must be a spinlin.model.multicopter.Multicopter")
    for name, flag in (("reduced", reduced), ("motor", motor), ("axial_inertia", axial_inertia)):
        if not isinstance(flag, (bool, np.bool_)):
            raise InputError(name, flag, "must be True or False")
    if isinstance(h, (bool, np.bool_)) or not isinstance(h, numbers.Real) or not 0 < h <= 1e-6:
        raise InputError("h", h, "complex-step size must be a real number in (0, 1e-6]")
    if motor_model not in MOTOR_MODELS:
        raise InputError("motor_model", motor_model, f"must be one of {MOTOR_MODELS}")
    if motor and not mc.tau_mot > 0:
        raise InputError("motor", True, f"the motor-augmented model needs tau_mot > 0 s ({mc.name}: {mc.tau_mot})")
    hv = lframe_hover(mc, hover)
    nw = hv.thrusts.size
    n = 12 + (nw if motor else 0)
    E = np.eye(n + nw) * (1j * h)
    d = multicopter_cl_vector_field(mc, hv, E[:, :n], E[:, n:], motor=bool(motor), axial_inertia=bool(axial_inertia),
                                    motor_model=motor_model)
    J = d.imag.T / h
    A, B = J[:, :n], J[:, n:]
    nums = [k + 1 for k in mc.working]
    names = FULL_STATES + (tuple(f"f_P{k}" for k in nums) if motor else ())
    if reduced:
        keep = [i for i, nm in enumerate(names) if nm != "psi"]
        A, B = A[np.ix_(keep, keep)], B[keep]
        names = tuple(names[i] for i in keep)
    inputs = tuple((f"f_com{k}" if motor else f"f_{k}") for k in nums)
    note = (f"multicopter L-frame model, {nw} of {mc.n_propellers} propellers working; "
            f"axial_inertia={bool(axial_inertia)}" + (f", motor_model={motor_model!r}" if motor else ""))
    return LinearModel(A=A, B=B, states=tuple(names), inputs=inputs, state_units=tuple(_unit(s) for s in names),
                       input_units=("N",) * nw, hover=hv, vehicle=mc, motor=bool(motor), reduced=bool(reduced),
                       notes=(note,))
