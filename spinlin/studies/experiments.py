"""Zhang2019 Sec. 7: the measured hover (62)-(63) against the model, and an "as-flown" vehicle.

The monospinner of SPEC §2.1 hovers at ``omega_bar_B = (6.616, -2.029, 24.713)`` rad/s, close to
the paper's prediction (60); in flight Zhang2019 measured ``(6.9, -1.2, 24.8)`` rad/s (62).  This
module explains the difference with the uncertain parameters of the model:

* :func:`hover_parameters`: the parameters, each with a stated scale (a plausible error) and a
  reason for it; :func:`with_parameters` builds a vehicle with some of them changed;
* :func:`hover_sensitivities`: central differences of the solved hover (Zhang2019 (11)-(12))
  per scale of each parameter (rates, thrust, spin rate and the direction of ``n_a`` (9) in B);
* :func:`fit_hover`: the smallest change, in scales (least squares), of a set of parameters
  that makes the measured rates an exact hover of the model, with optional bounds; the fit of
  all parameters is the "as-flown" vehicle (:func:`as_flown_vehicle`).

Three equations (12) cannot fix more than three parameters: every fit is one of many parameter
sets that reproduce (62) (the report says which sets do).  The thrust (63) adds no equation:
by (11) ``f_bar = m g |omega| / (n_P . omega)`` it follows from the rates and the mass (2.1203 N
with the nominal mass and the rates (62), within the printed 2.12 ± 0.005 N); the mass is
therefore kept at its nominal value in the fits.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.optimize import minimize

from ..analysis.hover import HoverSolution, solve_hover
from ..data.published import ZHANG2019_MEASURED_HOVER
from ..errors import InputError
from ..model.dynamics import ModelParams, _inertia_and_momentum, body_angular_acceleration
from ..model.vehicle import GRAVITY, Vehicle

__all__ = ["HoverParameter", "hover_parameters", "FIT_PARAMETERS", "parameter_values", "with_parameters",
           "HoverSummary", "hover_summary", "hover_sensitivities", "HoverFit", "fit_hover", "as_flown_vehicle",
           "MEASURED_OMEGA", "MEASURED_THRUST", "FIT_BOUND", "nutation_pair", "SENSITIVITY_QUANTITIES"]

#: Zhang2019 (62) [rad/s] and (63) [N].
MEASURED_OMEGA = np.array(ZHANG2019_MEASURED_HOVER["omega_B"], dtype=float)
MEASURED_THRUST = float(ZHANG2019_MEASURED_HOVER["thrust"])
#: Default bound of the fits: every parameter within +-3 of its scales.
FIT_BOUND = 3.0
#: Parameters fitted by default (the mass is fixed by (63), ``r_P,z`` does not enter (12) for ``n_P = e_z``).
FIT_PARAMETERS = ("r_P_x", "r_P_y", "kappa", "K_d_x", "K_d_y", "K_d_z",
                  "I_xx", "I_yy", "I_zz", "I_xy", "I_xz", "I_yz")
_ENTRIES = {"I_xx": (0, 0), "I_yy": (1, 1), "I_zz": (2, 2), "I_xy": (0, 1), "I_xz": (0, 2), "I_yz": (1, 2)}
#: Product-of-inertia scale [kg m^2]: a 10 g part 1 cm off at 15 cm from the CoM (CAD-model error).
_PRODUCT_SCALE = 0.010 * 0.15 * 0.01


@dataclass(frozen=True)
class HoverParameter:
    """An uncertain model parameter.

    Attributes
    ----------
    name : str
        Key (``r_P_x``, ``kappa``, ``K_d_z``, ``I_xy``, ``I_1`` (principal moment), ``mass``, ...).
    label : str
        Name in reports.
    unit : str
    nominal : float
        Value of the vehicle the scales were built for (SI).
    scale : float
        Plausible error (SI, > 0): changes are counted in these units.
    why : str
        Reason for the scale.
    """

    name: str
    label: str
    unit: str
    nominal: float
    scale: float
    why: str


def hover_parameters(vehicle: Vehicle) -> dict[str, HoverParameter]:
    """The uncertain parameters of a fixed-axis vehicle with their scales (by name, in report order).

    Scales: ``r_P`` 5 mm per component (identified, SPEC §2.1); ``kappa`` 10 %; ``K_d`` 30 % per
    entry (borrowed from a quadrocopter, Zhang2019 Sec. 5.1); ``I_B`` diagonal 10 % and products
    1.5e-5 kg m^2 (CAD model (55): a 10 g part 1 cm off at 15 cm); principal moments ``I_1 <= I_2 <= I_3``
    10 % (axes kept); mass 4 g (2 %).

    Parameters
    ----------
    vehicle : Vehicle

    Returns
    -------
    dict
        name -> :class:`HoverParameter`.
    """
    I = vehicle.inertia
    lam = np.linalg.eigvalsh(I)
    out = [
        HoverParameter("r_P_x", "r_P,x", "m", float(vehicle.r_P[0]), 0.005, "propeller position: identified (SPEC §2.1)"),
        HoverParameter("r_P_y", "r_P,y", "m", float(vehicle.r_P[1]), 0.005, "propeller position: identified (SPEC §2.1)"),
        HoverParameter("kappa", "κ", "m", vehicle.kappa, 0.1 * vehicle.kappa, "torque/thrust ratio: identified, 10 %"),
    ]
    out += [HoverParameter(f"K_d_{a}", f"K_d,{a}{a}", "N m s²", float(vehicle.K_d[i]), 0.3 * float(vehicle.K_d[i]),
                           "drag: quadrocopter values (Zhang2019 Sec. 5.1), 30 %") for i, a in enumerate("xyz")]
    for k, (i, j) in _ENTRIES.items():
        diag = i == j
        out.append(HoverParameter(k, f"I_B,{k[2:]}", "kg m²", float(I[i, j]),
                                  0.1 * float(I[i, j]) if diag else _PRODUCT_SCALE,
                                  "CAD inertia (55): 10 %" if diag else "CAD inertia (55): 10 g part 1 cm off at 15 cm"))
    out += [HoverParameter(f"I_{k + 1}", f"I_{k + 1} (principal)", "kg m²", float(lam[k]), 0.1 * float(lam[k]),
                           "principal moment of (55), axes kept: 10 %") for k in range(3)]
    out.append(HoverParameter("mass", "m", "kg", vehicle.mass, 0.004, "weighed (Zhang2019 Sec. 6): 4 g (2 %)"))
    return {p.name: p for p in out}


def _check_names(names: Sequence[str], known) -> list[str]:
    names = list(names)
    bad = [n for n in names if n not in known]
    if bad or len(set(names)) != len(names):
        raise InputError("names", names, f"must be distinct parameter names of {sorted(known)}")
    return names


def parameter_values(vehicle: Vehicle, names: Sequence[str]) -> np.ndarray:
    """Current values of the parameters ``names`` of ``vehicle`` (SI units, :func:`hover_parameters`)."""
    params = hover_parameters(vehicle)
    return np.array([params[n].nominal for n in _check_names(names, params)])


def _apply(fields: dict, names: Sequence[str], values) -> dict:
    """``fields`` (mass, inertia, r_P, kappa, K_d) with the named parameters set (values may be complex)."""
    out = dict(fields)
    I = np.array(out["inertia"], dtype=np.result_type(out["inertia"], *values))
    r_P = np.array(out["r_P"], dtype=I.dtype)
    K_d = np.array(out["K_d"], dtype=I.dtype)
    principal = {}
    for n, v in zip(names, values):
        if n in _ENTRIES:
            i, j = _ENTRIES[n]
            I[i, j] = I[j, i] = v
        elif n.startswith("r_P_"):
            r_P["xyz".index(n[-1])] = v
        elif n.startswith("K_d_"):
            K_d["xyz".index(n[-1])] = v
        elif n in ("I_1", "I_2", "I_3"):
            principal[int(n[-1]) - 1] = v
        else:
            out[n] = v
    if principal:
        lam, V = np.linalg.eigh(np.real(I))
        for k, v in principal.items():
            lam = lam.astype(np.result_type(lam, v))
            lam[k] = v
        I = (V * lam) @ V.T
    out.update(inertia=I, r_P=r_P, K_d=K_d)
    return out


def _fields(vehicle: Vehicle) -> dict:
    return {"mass": vehicle.mass, "inertia": vehicle.inertia, "r_P": vehicle.r_P, "kappa": vehicle.kappa,
            "K_d": vehicle.K_d}


def with_parameters(vehicle: Vehicle, names: Sequence[str], values, *, name: str | None = None,
                    source: str = "") -> Vehicle:
    """Copy of ``vehicle`` with the parameters ``names`` set to ``values`` (SI), validated.

    Parameters
    ----------
    vehicle : Vehicle
    names : sequence of str
        Keys of :func:`hover_parameters` (``I_1..I_3`` change the principal moments, axes kept).
    values : array_like
        New values [SI].
    name : str, optional
        Name of the new vehicle (default: unchanged).
    source : str
        Recorded in ``sources`` of every changed field.

    Raises
    ------
    VehicleValidationError
        When the result is not a physical vehicle (e.g. inertia violating the triangle inequality).
    """
    names = _check_names(names, hover_parameters(vehicle))
    values = np.asarray(values, dtype=float)
    if values.shape != (len(names),):
        raise InputError("values", values.tolist(), f"must be {len(names)} numbers (one per name)")
    f = _apply(_fields(vehicle), names, values)
    changed = {k for k in ("mass", "inertia", "r_P", "kappa", "K_d")
               if not np.array_equal(np.asarray(f[k]), np.asarray(getattr(vehicle, k)))}
    sources = dict(vehicle.sources)
    if source:
        sources.update({k: source for k in changed})
    return vehicle.replace(name=name or vehicle.name, mass=float(f["mass"]), inertia=f["inertia"], r_P=f["r_P"],
                           kappa=float(f["kappa"]), K_d=f["K_d"], sources=sources)


@dataclass(frozen=True)
class HoverSummary:
    """A hover in the quantities compared with Zhang2019 (59)-(63).

    Attributes
    ----------
    omega_B : ndarray (3,)
        Body rates [rad/s].
    thrust : float
        [N] (for the measured hover: (63) as printed).
    omega_bar : float
        ``|omega_B|`` [rad/s].
    tilt_deg : float
        Angle between ``n_a = omega/|omega|`` (9) and the thrust axis ``n_P`` [deg].
    azimuth_deg : float
        Direction of ``n_a`` in the body ``x-y`` plane, ``atan2(n_a,y, n_a,x)`` [deg].
    thrust_from_rates : float
        (11) ``m g |omega| / (n_P . omega)`` with the vehicle's mass [N].
    """

    omega_B: np.ndarray
    thrust: float
    omega_bar: float
    tilt_deg: float
    azimuth_deg: float
    thrust_from_rates: float

    def as_dict(self) -> dict:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else float(v)) for k, v in dataclasses.asdict(self).items()}


def hover_summary(omega_B, vehicle: Vehicle, thrust: float | None = None) -> HoverSummary:
    """:class:`HoverSummary` of body rates ``omega_B`` [rad/s] for ``vehicle`` (thrust [N] default (11))."""
    w = np.asarray(omega_B, dtype=float)
    wn = float(np.linalg.norm(w))
    n_a = w / wn
    f11 = vehicle.mass * GRAVITY * wn / float(vehicle.n_P @ w)
    return HoverSummary(omega_B=w, thrust=f11 if thrust is None else float(thrust), omega_bar=wn,
                        tilt_deg=math.degrees(math.acos(min(1.0, float(n_a @ vehicle.n_P)))),
                        azimuth_deg=math.degrees(math.atan2(n_a[1], n_a[0])), thrust_from_rates=f11)


#: Quantities of :func:`hover_sensitivities` (units rad/s, rad/s, rad/s, N, rad/s, deg, deg).
SENSITIVITY_QUANTITIES = ("omega_x", "omega_y", "omega_z", "thrust", "omega_bar", "tilt_deg", "azimuth_deg")


def _quantities(h: HoverSolution, vehicle: Vehicle) -> np.ndarray:
    s = hover_summary(h.omega_B, vehicle, h.thrust)
    return np.array([*s.omega_B, s.thrust, s.omega_bar, s.tilt_deg, s.azimuth_deg])


def hover_sensitivities(vehicle: Vehicle, names: Sequence[str], rel_step: float = 0.01) -> np.ndarray:
    """Change of the hover per scale of each parameter, by central differences of :func:`solve_hover`.

    Parameters
    ----------
    vehicle : Vehicle
    names : sequence of str
        Keys of :func:`hover_parameters`.
    rel_step : float
        Half-step in scales (the hover is smooth in the parameters; the Newton solve converges to
        ``1e-10`` rad/s^2, so a step of 1 % of a scale keeps the difference error far below the
        printed digits).

    Returns
    -------
    ndarray (len(names), 7)
        Rows per parameter, columns :data:`SENSITIVITY_QUANTITIES` (per +1 scale).
    """
    params = hover_parameters(vehicle)
    names = _check_names(names, params)
    guess = solve_hover(vehicle).omega_B
    rows = []
    for n in names:
        p = params[n]
        q = []
        for sgn in (1.0, -1.0):
            v = with_parameters(vehicle, [n], [p.nominal + sgn * rel_step * p.scale])
            q.append(_quantities(solve_hover(v, guess=guess), v))
        rows.append((q[0] - q[1]) / (2 * rel_step))
    return np.array(rows)


@dataclass(frozen=True, eq=False)
class HoverFit:
    """Result of :func:`fit_hover`.

    Attributes
    ----------
    names : tuple of str
    delta : ndarray
        Change of each parameter in its scales [-].
    values : ndarray
        Fitted values [SI].
    distance : float
        ``|delta|_2`` [scales].
    success : bool
        The measured rates are a hover of the fitted model (relative residual of (12) below
        ``1e-9``) and the fitted vehicle is physical.
    within_bounds : bool
        ``|delta_i| <= bound`` (:data:`FIT_BOUND` when no bound was imposed) for every parameter.
    vehicle : Vehicle or None
        The fitted vehicle (None if it is not physical).
    hover : HoverSolution or None
        Its hover solved from the measured rates.
    default_branch : bool
        :func:`solve_hover` without a guess finds that same hover.
    residual : float
        Largest torque of (12) at the target rates, ``|(I_B + I_P) d omega/dt| / (|I_B|_2 |omega|^2)`` [-].
    bound : float or None
        The bound imposed [scales].
    message : str
        Optimiser message.
    unconstrained_delta : ndarray
        Minimum-norm change [scales] without bounds or physical constraints: what the parameters
        alone would need (it may be unphysical, e.g. a negative drag coefficient); the least-squares
        change when no change is exact.
    unconstrained_residual : float
        Residual (as ``residual``) of ``unconstrained_delta``: above ``1e-9``, no change of these
        parameters balances (12) at the target rates.
    rank : int
        Rank of the Jacobian of (12) in these parameters (``< 3``: they cannot move all three
        equations; e.g. the inertia alone gives no torque along ``omega``, since
        ``omega . (omega x I omega) = 0``).
    """

    names: tuple
    delta: np.ndarray
    values: np.ndarray
    distance: float
    success: bool
    within_bounds: bool
    vehicle: Vehicle | None
    hover: HoverSolution | None
    default_branch: bool
    residual: float
    bound: float | None
    message: str
    unconstrained_delta: np.ndarray | None = None
    unconstrained_residual: float = math.nan
    rank: int = 3

    def as_dict(self) -> dict:
        return {"names": list(self.names), "delta_scales": self.delta.tolist(), "values": self.values.tolist(),
                "distance_scales": self.distance, "success": self.success, "within_bounds": self.within_bounds,
                "default_branch": self.default_branch, "residual": self.residual, "bound_scales": self.bound,
                "hover_omega_B": None if self.hover is None else self.hover.omega_B.tolist(),
                "hover_thrust": None if self.hover is None else float(self.hover.thrust), "message": self.message,
                "unconstrained_delta_scales": None if self.unconstrained_delta is None else self.unconstrained_delta.tolist(),
                "unconstrained_residual": self.unconstrained_residual, "rank": self.rank}


def _physical(I: np.ndarray) -> np.ndarray:
    """Smallest principal moment and triangle excess ``I_1 + I_2 - I_3`` [kg m^2] (both must be >= 0)."""
    lam = np.linalg.eigvalsh(I)
    return np.array([lam[0], lam[0] + lam[1] - lam[2]])


def _min_norm_solution(resid, n: int, iterations: int = 30) -> tuple[np.ndarray, float, int]:
    """Minimum-norm (least-squares if there is none) zero of ``resid`` (3 equations, ``n`` unknowns), unconstrained.

    Iterates ``d <- pinv(J) (J d - r(d))`` (the minimum-norm solution of the residual linearised at
    ``d``; exact in one step for an affine residual, which the torque balance (12) is in every fitted
    parameter) with the complex-step Jacobian ``J`` (the dynamics are complex-safe).  scipy has no
    minimum-norm solver for equations, hence this loop.

    Returns
    -------
    d : ndarray (n,)
    residual : float
        ``max |r(d)|``.
    rank : int
        Rank of ``J`` at ``d = 0`` (``< 3``: the parameters cannot move every equation).
    """
    d = np.zeros(n)
    rank = -1
    for _ in range(iterations):
        J = np.array([resid(d + 1e-30j * e).imag / 1e-30 for e in np.eye(n)]).T
        if rank < 0:
            rank = int(np.linalg.matrix_rank(J, tol=1e-9 * max(float(np.linalg.norm(J, 2)), 1e-300)))
        d_new = np.linalg.pinv(J, rcond=1e-9) @ (J @ d - resid(d).real)
        done = np.max(np.abs(d_new - d)) < 1e-13 * max(1.0, float(np.max(np.abs(d_new))))
        d = d_new
        if done:
            break
    return d, float(np.max(np.abs(resid(d).real))), rank


def fit_hover(vehicle: Vehicle, names: Sequence[str] = FIT_PARAMETERS, omega=MEASURED_OMEGA, *,
              bound: float | None = FIT_BOUND) -> HoverFit:
    """Smallest change of the parameters ``names`` (in scales) that makes ``omega`` a hover of the model.

    Minimises ``sum(delta_i^2)`` (``delta_i`` = change of parameter ``i`` in its scale,
    :func:`hover_parameters`) subject to (12) at ``omega`` with the thrust (11) (three equations:
    the torque ``(I_B + I_P) d omega/dt`` of :func:`~spinlin.model.dynamics.body_angular_acceleration`
    vanishes; divided by ``|I_B|_2 |omega|^2``), ``K_d >= 0``, a positive definite inertia obeying the triangle
    inequality and, with ``bound``, ``|delta_i| <= bound`` (scipy SLSQP, started from the
    minimum-norm solution of the residual linearised at ``delta = 0``).

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle (fixed-axis).
    names : sequence of str
        Parameters to change (keys of :func:`hover_parameters`, not the principal moments).
    omega : array_like (3,)
        Target hover rates [rad/s] (default Zhang2019 (62)).
    bound : float or None
        Bound on every ``|delta_i|`` [scales]; None: only the physical constraints.

    Returns
    -------
    HoverFit
    """
    params = hover_parameters(vehicle)
    names = _check_names(names, {k: v for k, v in params.items() if k not in ("I_1", "I_2", "I_3")})
    w = np.asarray(omega, dtype=float)
    if w.shape != (3,) or not np.all(np.isfinite(w)) or not float(vehicle.n_P @ w) > 0:
        raise InputError("omega", w.tolist(), "must be 3 finite body rates with n_P . omega > 0 [rad/s]")
    p0 = np.array([params[n].nominal for n in names])
    s = np.array([params[n].scale for n in names])
    base = ModelParams.from_vehicle(vehicle)
    fields0 = _fields(vehicle)
    f = vehicle.mass * GRAVITY * np.linalg.norm(w) / float(vehicle.n_P @ w)  # (11); mass not fitted
    torque_scale = float(np.linalg.norm(vehicle.inertia, 2)) * float(w @ w)  # gyroscopic torque scale [N m]

    def resid(d):
        fl = _apply(fields0, names, p0 + s * d)
        pr = dataclasses.replace(base, inertia=fl["inertia"], r_P=fl["r_P"], kappa=np.asarray(fl["kappa"]),
                                 K_d=fl["K_d"], mass=np.asarray(fl["mass"]))
        wc = w.astype(fl["inertia"].dtype)
        # Torque balance I_tot d omega/dt of (2): d omega/dt alone would also vanish for an inertia -> infinity.
        I_tot, _ = _inertia_and_momentum(pr, wc, np.asarray(f), vehicle.n_P)
        return I_tot @ body_angular_acceleration(pr, wc, np.asarray(f), vehicle.n_P) / torque_scale

    d_free, free_residual, rank = _min_norm_solution(resid, len(names))
    lo = np.where([n.startswith("K_d_") for n in names], -p0 / s, -np.inf)
    bounds = [(max(l, -bound) if bound is not None else l, bound) for l in lo]
    limit = FIT_BOUND if bound is None else bound
    common = dict(names=tuple(names), unconstrained_delta=d_free, unconstrained_residual=free_residual, rank=rank,
                  bound=bound)
    phys = lambda d: _physical(_apply(fields0, names, p0 + s * d)["inertia"]) / 1e-5  # noqa: E731 (>= 0)
    outside = lambda d: bool(np.any(d < np.array([b[0] for b in bounds]) - 1e-12)  # noqa: E731
                             or (bound is not None and np.any(d > bound + 1e-12)) or np.any(phys(d) < 0))
    if free_residual > 1e-9 or (rank == len(names) and outside(d_free)):
        # no exact solution at all, or the only one (square, full rank: unique) breaks a bound or is unphysical
        why = (f"no change of these parameters balances (12): Jacobian rank {rank}, least-squares residual "
               f"{free_residual:.3g}" if free_residual > 1e-9 else
               "the unique solution breaks a bound or is unphysical")
        return HoverFit(delta=d_free, values=p0 + s * d_free, distance=float(np.linalg.norm(d_free)), success=False,
                        within_bounds=bool(np.all(np.abs(d_free) <= limit + 1e-9)), vehicle=None, hover=None,
                        default_branch=False, residual=free_residual, message=why, **common)
    d0 = np.clip(d_free, [b[0] for b in bounds], [np.inf if b[1] is None else b[1] for b in bounds])
    cons = [{"type": "eq", "fun": lambda d: resid(d).real}, {"type": "ineq", "fun": phys}]
    res = minimize(lambda d: d @ d, d0, jac=lambda d: 2 * d, method="SLSQP", bounds=bounds, constraints=cons,
                   options={"ftol": 1e-14, "maxiter": 200})
    d = np.asarray(res.x, dtype=float)
    r = float(np.max(np.abs(resid(d).real)))
    values = p0 + s * d
    fitted = hover = None
    default_branch = False
    try:
        fitted = with_parameters(vehicle, names, values, name=f"{vehicle.name}-as-flown",
                                 source="fitted to the measured hover Zhang2019 (62) (spinlin.studies.experiments)")
        hover = solve_hover(fitted, guess=w, check_limits=False)
        default_branch = bool(np.allclose(solve_hover(fitted, check_limits=False).omega_B, hover.omega_B, atol=1e-6))
    except ValueError:
        fitted = hover = None
    ok = bool(fitted is not None and r < 1e-9 and np.allclose(hover.omega_B, w, atol=1e-6))
    return HoverFit(delta=d, values=values, distance=float(np.linalg.norm(d)), success=ok,
                    within_bounds=bool(np.all(np.abs(d) <= limit + 1e-9)), vehicle=fitted, hover=hover,
                    default_branch=default_branch, residual=r, message=str(res.message), **common)


def nutation_pair(vehicle: Vehicle, hover: HoverSolution | None = None) -> complex:
    """The damped oscillatory mode of ``A_c`` (43) with the largest frequency (Zhang2019 Sec. 6: ``-0.9 +- 20.0i``).

    Among the eigenvalues of the motor-augmented reduced model (:func:`~spinlin.analysis.lqr.design_model`)
    with ``Re < -1e-9 |lambda|`` (the rotating-frame pairs ``+-omega_bar i`` and the zeros are excluded),
    the one with the largest positive imaginary part [1/s].
    """
    from ..analysis.lqr import design_model

    ev = np.linalg.eigvals(design_model(vehicle, hover).A)
    cand = [e for e in ev if e.real < -1e-9 * abs(e) and e.imag > 0]
    if not cand:
        raise InputError("vehicle", vehicle.name, "has no damped oscillatory mode in A_c", what="nutation_pair")
    return complex(max(cand, key=lambda e: e.imag))


def as_flown_vehicle(vehicle: Vehicle, bound: float | None = FIT_BOUND) -> Vehicle:
    """The "as-flown" monospinner: :func:`fit_hover` of every parameter of :data:`FIT_PARAMETERS` onto (62).

    Raises
    ------
    NoHoverSolution
        When the fit fails (not expected for the SPEC monospinner: the change is about one scale).
    """
    fit = fit_hover(vehicle, FIT_PARAMETERS, bound=bound)
    if not fit.success:
        from ..errors import NoHoverSolution

        raise NoHoverSolution(f"{vehicle.name}: no parameter change within {bound} scales reproduces (62) "
                              f"({fit.message}; residual {fit.residual:.3g})")
    return fit.vehicle
