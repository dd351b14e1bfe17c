"""Inputs of the ROA tools: the error type, the symmetric input box and the state scales / caps.

:func:`input_box` derives a conservative symmetric box ``|u_i| <= u_max_i`` around the hover
input inside the vehicle's admissible set (the saturation the LMI certificate and the RK4 of the
saturated linear loop assume); :func:`default_scales` scales the states for the LMI and for the
random directions; :func:`default_caps` bounds the empirical search to physically meaningful
initial deviations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ...analysis.hover import HoverSolution
from ...errors import InputError
from ...model.vehicle import Vehicle

__all__ = ["ROAInputError", "InputBox", "input_box", "default_scales", "default_caps", "StateBox", "state_box",
           "DEFAULT_TILT_DEG", "DEFAULT_SPIN_FRACTION", "DEFAULT_SPEED"]


# --------------------------------------------------------------------------- errors
class ROAInputError(InputError):
    """Bad input to the ROA tools, or an infeasible LMI (:class:`spinlin.errors.InputError`).

    ``field`` names the offending argument (e.g. ``"u_max"``, ``"K"``, or ``"lmi"`` with the
    solver status as the value); values longer than 200 characters are shortened in the message.
    """

    what = "ROA input"
    max_value_chars = 200


# --------------------------------------------------------------------------- input box
@dataclass(frozen=True, eq=False)
class InputBox:
    """A symmetric box ``|u_i| <= u_max_i`` around the hover input, inside the admissible set.

    Attributes
    ----------
    u_max : ndarray, shape (m,)
        Half-widths [N] (``f_com - f_bar`` or the thrust-vector deviation ``F^C - f_bar n_P^C``).
    inputs : tuple of str
        Input names of the LQR model.
    rule : str
        How the box was derived (for reports).
    limits : dict
        The actuator limits it was derived from (SI units).
    """

    u_max: np.ndarray
    inputs: tuple
    rule: str
    limits: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {"u_max": self.u_max.tolist(), "inputs": list(self.inputs), "rule": self.rule,
                "limits": dict(self.limits)}


def _swash_box(f_bar: float, f_lo: float, f_hi: float, alpha_max: float) -> tuple[float, float, dict]:
    """Max-volume box ``|u_x|, |u_y| <= a``, ``|u_z| <= c`` around ``f_bar e_z`` inside the set
    ``{F : f_lo <= |F| <= f_hi, angle(F, e_z) <= alpha_max}``.

    For a box point ``F = (u_x, u_y, f_bar + u_z)``: tilt ``<= sqrt(2) a / (f_bar - c)`` (largest
    horizontal part over the smallest vertical one), ``|F| >= f_bar - c`` and ``|F| <= sqrt(2 a^2 +
    (f_bar + c)^2)`` (the corners), so the box is inside iff ``c <= f_bar - f_lo``,
    ``sqrt(2) a <= tan(alpha_max) (f_bar - c)`` and ``2 a^2 + (f_bar + c)^2 <= f_hi^2``.  The
    volume ``a(c)^2 c`` is maximised over ``c`` (bounded scalar search, scipy).
    """
    from scipy.optimize import minimize_scalar

    c_max = min(f_bar - f_lo, f_hi - f_bar)
    if not c_max > 0:
        raise ROAInputError("thrust", f_bar, f"hover thrust must lie strictly inside the limits [{f_lo}, {f_hi}] N")

    def a_of(c):
        a_tilt = math.tan(alpha_max) * (f_bar - c) / math.sqrt(2.0)
        a_mag = math.sqrt(max(f_hi**2 - (f_bar + c) ** 2, 0.0) / 2.0)
        return min(a_tilt, a_mag)

    res = minimize_scalar(lambda c: -(a_of(c) ** 2) * c, bounds=(0.0, c_max), method="bounded",
                          options={"xatol": 1e-12 * f_bar})
    c = float(res.x)
    a = a_of(c)
    return a, c, {"c_max": c_max}


def input_box(vehicle: Vehicle, hover: HoverSolution, inputs: Sequence[str] | None = None) -> InputBox:
    """Conservative symmetric input box of the LQR model (inside the true admissible set).

    - fixed-axis (input ``f_com - f_bar``, Zhang2019 (43)): the actuator clips the command to
      ``[f_min, f_max]``, so ``u_max = min(f_bar - f_min, f_max - f_bar)`` [N].
    - swashplateless (inputs ``F^C - f_bar n_P^C``, SPEC §4): thrust tilt from the body z axis
      ``<= alpha_max`` and rotor speed in ``rotor_speed_band * Omega_h`` with
      ``Omega_h = sqrt(m g / k_f)`` (as :func:`spinlin.sim.simulation.simulate` applies them), i.e.
      ``|F|`` in ``k_f (band Omega_h)^2``; the box ``|F_x|, |F_y| <= a``, ``|F_z| <= c`` of maximum
      volume inside that set (see ``_swash_box``).  Requires the hover thrust along the C z axis
      and the C z axis along the body z axis (upright hover, as bernardes2023).

    Parameters
    ----------
    vehicle : Vehicle
    hover : HoverSolution
        The hover the LQR model is linearised about.
    inputs : sequence of str, optional
        Input names (default ``("f_com",)`` or ``("F_x^C", "F_y^C", "F_z^C")``).

    Returns
    -------
    InputBox

    Raises
    ------
    ROAInputError
        Hover thrust outside the limits, or a swashplateless hover that is not upright.
    """
    f_bar = float(hover.thrust)
    if vehicle.kind == "fixed-axis":
        lo, hi = float(vehicle.f_min), float(vehicle.f_max)
        u = min(f_bar - lo, hi - f_bar)
        if not u > 0:
            raise ROAInputError("thrust", f_bar, f"hover thrust must lie strictly inside [f_min, f_max] = [{lo}, {hi}] N")
        return InputBox(np.array([u]), tuple(inputs or ("f_com",)),
                        "u_max = min(f_bar - f_min, f_max - f_bar) (command clipped to [f_min, f_max])",
                        {"f_bar": f_bar, "f_min": lo, "f_max": hi})
    z_B_C = np.asarray(hover.R_CB, float)[:, 2]
    n_P_C = np.asarray(hover.n_P_C, float)
    e_z = np.array([0.0, 0.0, 1.0])
    if np.linalg.norm(n_P_C - e_z) > 1e-9 or np.linalg.norm(z_B_C - e_z) > 1e-9:
        raise ROAInputError("hover.n_P_C", n_P_C.tolist(),
                            "box derivation needs an upright hover (n_P^C = body z in C = e_z)")
    omega_h = vehicle.hover_rotor_speed
    band = np.asarray(vehicle.rotor_speed_band, float)
    f_lo = vehicle.k_f * (band[0] * omega_h) ** 2
    f_hi = vehicle.k_f * (band[1] * omega_h) ** 2 if np.isfinite(band[1]) else math.inf
    a, c, extra = _swash_box(f_bar, f_lo, f_hi, float(vehicle.alpha_max))
    return InputBox(np.array([a, a, c]), tuple(inputs or ("F_x^C", "F_y^C", "F_z^C")),
                    "max-volume box |F_x|,|F_y| <= a, |F_z| <= c about f_bar e_z inside "
                    "{tilt <= alpha_max, k_f (band Omega_h)^2 bounds on |F|}",
                    {"f_bar": f_bar, "f_lo": f_lo, "f_hi": f_hi, "alpha_max": float(vehicle.alpha_max),
                     "rotor_speed_band": band.tolist(), "Omega_h": omega_h, **extra})


# --------------------------------------------------------------------------- scaling
def default_scales(states: Sequence[str], omega_bar: float, u_max: np.ndarray | None = None) -> np.ndarray:
    """Scale of each state for the LMI and for the random directions.

    Positions 1 m, velocities 1 m/s, angles 1 rad, body rates ``omega_bar`` [rad/s] (so a
    scaled rate of 0.3 is a 30 % spin-rate error), motor force ``u_max[0]`` [N] (else 1 N).

    Parameters
    ----------
    states : sequence of str
        Model state names (:attr:`LinearModel.states`).
    omega_bar : float
        Hover spin rate [rad/s].
    u_max : ndarray, optional
        Input box half-widths [N].

    Returns
    -------
    ndarray, shape (n,)
        In the units of each state.
    """
    out = []
    for s in states:
        if s.startswith("s_") or s.startswith("v_") or s in ("phi", "theta", "psi"):
            out.append(1.0)
        elif s in ("p", "q", "r"):
            out.append(float(omega_bar))
        elif s == "f_P":
            out.append(float(u_max[0]) if u_max is not None else 1.0)
        else:
            raise ROAInputError("states", s, "unknown state name (expected Zhang2019 (32) names or f_P)")
    return np.array(out)


def default_caps(states: Sequence[str], omega_bar: float, u_max: np.ndarray | None = None) -> np.ndarray:
    """Largest physically meaningful initial deviation per state (the search stops there).

    Positions 10 m, velocities 10 m/s, roll/pitch 90 deg (on its side), transverse rates
    ``p, q`` 2 ``omega_bar``, spin-rate error ``r`` 0.9 ``omega_bar`` (the spin never reverses),
    motor force ``u_max[0]`` (the motor state stays inside its limits).

    Parameters
    ----------
    states : sequence of str
    omega_bar : float
        [rad/s].
    u_max : ndarray, optional
        [N].

    Returns
    -------
    ndarray, shape (n,)
        In the units of each state.
    """
    out = []
    for s in states:
        if s.startswith("s_"):
            out.append(10.0)
        elif s.startswith("v_"):
            out.append(10.0)
        elif s in ("phi", "theta", "psi"):
            out.append(math.radians(90.0))
        elif s in ("p", "q"):
            out.append(2.0 * float(omega_bar))
        elif s == "r":
            out.append(0.9 * float(omega_bar))
        elif s == "f_P":
            out.append(float(u_max[0]) if u_max is not None else 1.0)
        else:
            raise ROAInputError("states", s, "unknown state name")
    return np.array(out)




# --------------------------------------------------------------------------- state box (issue #12 §3)
#: Default bounds of :func:`state_box` (recorded in the report's data.json).
DEFAULT_TILT_DEG = 35.0
DEFAULT_SPIN_FRACTION = 0.4
DEFAULT_SPEED = 2.0


@dataclass(frozen=True, eq=False)
class StateBox:
    """Linear state constraints ``|c_k^T x| <= b_k`` that the LMI ellipsoid must satisfy.

    ``E(P) = {x^T P x <= 1}`` lies inside the slab ``|c^T x| <= b`` iff ``c^T Q c <= b^2``
    (``Q = P^{-1}``: ``max_{x in E} c^T x = sqrt(c^T Q c)``), an LMI (linear) in ``Q``.

    Attributes
    ----------
    C : ndarray, shape (k, n)
        Rows ``c_k`` [1/state unit] (here unit vectors picking one state).
    bounds : ndarray, shape (k,)
        ``b_k`` in the unit of ``c_k^T x`` (rad, m/s, rad/s, N).
    names : tuple of str
        One label per row (e.g. ``"phi"``).
    rule : str
        How the bounds were chosen (for reports).
    """

    C: np.ndarray
    bounds: np.ndarray
    names: tuple
    rule: str = ""

    def __post_init__(self):
        C = np.atleast_2d(np.asarray(self.C, dtype=float))
        b = np.atleast_1d(np.asarray(self.bounds, dtype=float))
        if C.shape[0] != b.shape[0] or len(self.names) != b.shape[0]:
            raise ROAInputError("state_box", (C.shape, b.shape, len(self.names)),
                                "C (k, n), bounds (k,) and names (k) must agree in k")
        if not (np.all(np.isfinite(C)) and np.all(np.isfinite(b)) and np.all(b > 0)):
            raise ROAInputError("state_box.bounds", b.tolist(), "must be finite and > 0 (C finite)")
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "bounds", b)

    def reach(self, Q: np.ndarray) -> np.ndarray:
        """``sqrt(c_k^T Q c_k) / b_k``: the extent of ``{x^T Q^{-1} x <= 1}`` along each row over its bound [-]."""
        return np.sqrt(np.einsum("ki,ij,kj->k", self.C, Q, self.C)) / self.bounds

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {"C": self.C.tolist(), "bounds": self.bounds.tolist(), "names": list(self.names), "rule": self.rule}


def state_box(states: Sequence[str], omega_bar: float, *, tilt_deg: float = DEFAULT_TILT_DEG,
              spin_fraction: float = DEFAULT_SPIN_FRACTION, speed: float = DEFAULT_SPEED,
              rate_fraction: float | None = None, motor_band: tuple[float, float] | None = None,
              motor_bound: float | None = None) -> StateBox:
    """State box of the LMI (issue #12 §3): tilt, spin-rate error, speed and the motor's thrust band.

    ``|delta phi|, |delta theta| <= tilt_deg``; ``|delta r| <= spin_fraction omega_bar``; ``|delta v_x|,
    |delta v_y|, |delta v_z| <= speed``; optionally ``|delta p|, |delta q| <= rate_fraction omega_bar``; with a
    motor state ``f_P`` (Zhang2019 (43)):
    ``|delta f_P| <= min(f_bar - f_min, f_max - f_bar)`` (``motor_band = (f_bar - f_min, f_max - f_bar)``,
    the motor force cannot leave its band; a symmetric bound inside it), or ``motor_bound`` when given.

    Parameters
    ----------
    states : sequence of str
        Model state names (:attr:`LinearModel.states`).
    omega_bar : float
        Hover spin rate [rad/s].
    tilt_deg : float
        Bound on roll and pitch [deg], in (0, 90): beyond 90 deg the angles of (17) lose their meaning.
    spin_fraction : float
        Bound on the spin-rate error [fraction of omega_bar], in (0, 1): at 1 the spin stops.
    speed : float
        Bound on each velocity component [m/s], > 0.
    rate_fraction : float, optional
        Bound on the transverse rates ``|delta p|, |delta q|`` [fraction of omega_bar], > 0 (default: none).
    motor_band : (float, float), optional
        ``(f_bar - f_min, f_max - f_bar)`` [N] (required when ``f_P`` is a state).
    motor_bound : float, optional
        Bound on ``delta f_P`` [N], in ``(0, min(motor_band)]`` (default ``min(motor_band)``).

    Returns
    -------
    StateBox

    Raises
    ------
    ROAInputError
        A bound outside its range (e.g. ``tilt_deg >= 90``, ``spin_fraction >= 1``, ``motor_bound`` beyond the
        band), or a motor state without ``motor_band``.
    """
    if not (np.isfinite(tilt_deg) and 0 < tilt_deg < 90):
        raise ROAInputError("tilt_deg", tilt_deg, "must be in (0, 90) deg (the angles (17) are meaningless beyond)")
    if not (np.isfinite(spin_fraction) and 0 < spin_fraction < 1):
        raise ROAInputError("spin_fraction", spin_fraction, "must be in (0, 1) (at 1 the spin stops)")
    if not (np.isfinite(speed) and speed > 0):
        raise ROAInputError("speed", speed, "must be finite and > 0 m/s")
    if rate_fraction is not None and not (np.isfinite(rate_fraction) and rate_fraction > 0):
        raise ROAInputError("rate_fraction", rate_fraction, "must be None or finite and > 0")
    states = tuple(states)
    rows, bounds, names = [], [], []

    def add(name, b):
        if name in states:
            c = np.zeros(len(states))
            c[states.index(name)] = 1.0
            rows.append(c)
            bounds.append(float(b))
            names.append(name)

    add("phi", math.radians(tilt_deg))
    add("theta", math.radians(tilt_deg))
    add("r", spin_fraction * float(omega_bar))
    for v in ("v_x", "v_y", "v_z"):
        add(v, speed)
    rule = (f"|dphi|, |dtheta| <= {tilt_deg:g} deg, |dr| <= {spin_fraction:g} omega_bar, "
            f"|dv_x|, |dv_y|, |dv_z| <= {speed:g} m/s")
    if rate_fraction is not None:
        add("p", rate_fraction * float(omega_bar))
        add("q", rate_fraction * float(omega_bar))
        rule += f", |dp|, |dq| <= {rate_fraction:g} omega_bar"
    if "f_P" in states:
        if motor_band is None:
            raise ROAInputError("motor_band", None, "required for a model with the motor state f_P")
        band = min(float(motor_band[0]), float(motor_band[1]))
        if not band > 0:
            raise ROAInputError("motor_band", motor_band, "hover thrust must lie strictly inside the band")
        mb = band if motor_bound is None else float(motor_bound)
        if not (np.isfinite(mb) and 0 < mb <= band * (1 + 1e-12)):
            raise ROAInputError("motor_bound", motor_bound, f"must be in (0, {band:.6g}] N (inside the thrust band)")
        add("f_P", mb)
        rule += f", |df_P| <= {mb:.4g} N (thrust band [f_min, f_max] - f_bar)"
    return StateBox(np.array(rows), np.array(bounds), tuple(names), rule)
