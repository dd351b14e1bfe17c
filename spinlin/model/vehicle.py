"""Vehicle model parameters (SPEC §2): one rigid body plus one propeller, about the CoM.

A :class:`Vehicle` is a frozen dataclass validated on construction.  Every field
has a unit (``FIELD_UNITS``); catalogue vehicles carry a source for each field
(``Vehicle.sources``).  Vehicles read from and write to TOML (:func:`load_toml`,
:func:`dump_toml`).

Notes
-----
The model is Zhang2019 (1)-(8) for a fixed-axis vehicle and Bernardes2023
(19)-(30) in centre-of-mass form for a swashplateless one.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import VehicleValidationError

__all__ = [
    "Vehicle",
    "FIELD_UNITS",
    "FIELD_DOCS",
    "GRAVITY",
    "TRIANGLE_RTOL",
    "inertia_triangle_excess",
    "load_toml",
    "dump_toml",
    "vehicle_from_dict",
    "vehicle_to_dict",
]

#: Standard gravity [m/s^2]; ``g^E = (0, 0, -GRAVITY)`` (SPEC §1).
GRAVITY = 9.81

#: Tolerance of the triangle inequality of principal moments, relative to the trace of the inertia:
#: a vehicle is rejected when ``I_max - I_min - I_mid > TRIANGLE_RTOL * trace`` (see
#: :func:`inertia_triangle_excess`).  A planar body sits exactly on the boundary (``I_zz = I_xx + I_yy``);
#: the eigenvalues of a computed planar inertia (the design family, a rotated catalogue inertia) miss it
#: by rounding, <= 1e-15 of the trace, so 1e-9 accepts every planar body with a 10^6 margin while any
#: measurable violation (a 1 % inconsistency in I_zz is 5e-3 of the trace) is refused.
TRIANGLE_RTOL = 1e-9

KINDS = ("fixed-axis", "swashplateless")
GYRO_MODES = ("full", "off", "reference-code", "wrong-sign")
THRUST_SPEEDS = ("inertial", "relative")
DRAG_MODELS = ("norm", "axial")
HANDEDNESS = ("left", "right")

#: Unit of every numeric field.
FIELD_UNITS: dict[str, str] = {
    "mass": "kg",
    "inertia": "kg m^2",
    "r_P": "m",
    "n_P": "-",
    "I_Pd": "kg m^2",
    "I_Pz": "kg m^2",
    "k_f": "N s^2",
    "kappa": "m",
    "K_d": "N m s^2",
    "tau_mot": "s",
    "f_min": "N",
    "f_max": "N",
    "alpha_max": "rad",
    "rotor_speed_band": "- (multiples of the hover rotor speed)",
    "body_origin_z": "m",
}

#: One-line meaning of every field.
FIELD_DOCS: dict[str, str] = {
    "name": "vehicle name",
    "kind": "'fixed-axis' (thrust along n_P) or 'swashplateless' (thrust vector r(alpha, beta))",
    "mass": "total mass m",
    "inertia": "body inertia I_B about the CoM in B, excluding the propeller (3x3, SPD, principal moments with "
               "I_max <= I_min + I_mid)",
    "r_P": "propeller position from the CoM, in B",
    "n_P": "thrust axis in B (unit); swashplateless: direction at alpha = 0",
    "I_Pd": "propeller transverse inertia",
    "I_Pz": "propeller axial inertia",
    "k_f": "thrust coefficient kappa_f, f_P = k_f * Omega^2",
    "kappa": "torque-to-thrust ratio, tau_P = kappa * f_P",
    "K_d": "diagonal of the drag matrix K_d^B, tau_d = -|w| K_d w (Zhang2019 (7))",
    "drag_model": "'norm' (Zhang2019 (7)) or 'axial' (Zhang2019 (41): tau_d = (0, 0, -K_zz r|r|))",
    "tau_mot": "motor time constant of the first-order thrust lag (42); 0 = instantaneous",
    "f_min": "minimum thrust",
    "f_max": "maximum thrust",
    "handedness": "'left': body receives +kappa F and the rotor turns -Omega about the thrust axis",
    "thrust_speed": "'inertial' (Zhang2019 (5)) or 'relative' (Bernardes2023 (24)) rotor speed in f_P = k_f Omega^2",
    "gyro": "rotor gyroscopic coupling: 'full', 'off' (no rotor axial momentum), 'reference-code' (SPEC §7 item 1) or 'wrong-sign' (rotor turning with the body)",
    "alpha_max": "swashplateless maximum inclination (Bernardes2023 Table 2)",
    "rotor_speed_band": "swashplateless rotor-speed band [lo, hi] as multiples of Omega_h",
    "body_origin_z": "z of the main-body origin F_B seen from the CoM (three-body vehicles), else 0",
}


def _as_array(field_name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """Convert ``value`` to a float array of ``shape`` or raise naming the field."""
    try:
        if np.iscomplexobj(np.asarray(value)):
            raise TypeError("complex")
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise VehicleValidationError(field_name, value, f"must be numeric with shape {shape}") from None
    if arr.shape != shape:
        raise VehicleValidationError(
            field_name, value, f"must have shape {shape}, got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise VehicleValidationError(field_name, value, "must be finite")
    arr.setflags(write=False)
    return arr


def inertia_triangle_excess(inertia: Any) -> float:
    """Violation of the triangle inequality of principal moments, relative to the trace [-].

    For principal moments ``I_1 <= I_2 <= I_3`` (eigenvalues of the symmetric ``inertia``) a rigid body
    has ``I_3 <= I_1 + I_2`` (and hence the two other cyclic inequalities): ``I_1 + I_2 - I_3 =
    2 sum m z^2 >= 0`` in principal axes.  Returns ``(I_3 - I_1 - I_2) / (I_1 + I_2 + I_3)``: ``<= 0`` for a
    body, ``0`` for a planar one, ``> 0`` for an inertia no body has.

    Parameters
    ----------
    inertia : array_like, shape (..., 3, 3)
        Symmetric positive definite inertia [kg m^2] (a stack is allowed).

    Returns
    -------
    float or numpy.ndarray
        The relative excess (shape ``...``).
    """
    lam = np.linalg.eigvalsh(np.asarray(inertia, dtype=float))
    out = (lam[..., 2] - lam[..., 0] - lam[..., 1]) / np.sum(lam, axis=-1)
    return float(out) if out.ndim == 0 else out


def _as_float(field_name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise VehicleValidationError(field_name, value, "must be a real number")
    x = float(value)
    if not math.isfinite(x):
        raise VehicleValidationError(field_name, value, "must be finite")
    return x


def _choice(field_name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise VehicleValidationError(field_name, value, f"must be one of {list(choices)}")
    return value


@dataclass(frozen=True, eq=False)
class Vehicle:
    """Physical parameters of a spinning single-rotor vehicle (SPEC §2).

    Parameters
    ----------
    name : str
        Vehicle name.
    kind : {'fixed-axis', 'swashplateless'}
        Thrust along the fixed axis ``n_P`` or along ``r(alpha, beta)``.
    mass : float
        Total mass m [kg].
    inertia : array_like, shape (3, 3)
        Body inertia ``I_B`` about the CoM in B without the propeller [kg m^2];
        symmetric positive definite, principal moments satisfying the triangle inequality
        ``I_max <= I_min + I_mid`` to :data:`TRIANGLE_RTOL` of the trace (planar bodies sit on the boundary).
    r_P : array_like, shape (3,)
        Propeller position from the CoM in B [m].
    n_P : array_like, shape (3,)
        Unit thrust axis in B [-] (direction at alpha = 0 for swashplateless).
    I_Pd, I_Pz : float
        Propeller transverse and axial inertia [kg m^2].
    k_f : float
        Thrust coefficient, ``f_P = k_f Omega^2`` [N s^2].
    kappa : float
        Torque-to-thrust ratio, ``tau_P = kappa f_P`` [m].
    K_d : array_like, shape (3,)
        Diagonal of the drag matrix [N m s^2].
    drag_model : {'norm', 'axial'}
        Zhang2019 (7) or (41).
    tau_mot : float
        Motor time constant [s]; 0 means the thrust follows the command at once.
    f_min, f_max : float
        Thrust limits [N].
    handedness : {'left', 'right'}
        Rotor spin sense; 'left' (Zhang2019 (3)): body torque ``+kappa F``.
    thrust_speed : {'inertial', 'relative'}
        Which rotor speed enters ``f_P = k_f Omega^2`` (SPEC §2).
    gyro : {'full', 'off', 'reference-code', 'wrong-sign'}
        Rotor gyroscopic coupling model (SPEC §2, §7; see :mod:`spinlin.model.dynamics`).
    alpha_max : float
        Maximum swashplateless inclination [rad] (ignored for fixed-axis).
    rotor_speed_band : array_like, shape (2,)
        Rotor-speed band as multiples of the hover speed [-] (swashplateless).
    body_origin_z : float
        z of the main-body frame origin from the CoM [m] (three-body vehicles).
    sources : Mapping[str, str]
        Source of each parameter (paper, table, equation or 'identified').

    Raises
    ------
    VehicleValidationError
        If any field violates its rule; the message names field, value and rule.
    """

    name: str
    kind: str
    mass: float
    inertia: np.ndarray
    r_P: np.ndarray
    n_P: np.ndarray
    I_Pd: float
    I_Pz: float
    k_f: float
    kappa: float
    K_d: np.ndarray
    drag_model: str = "norm"
    tau_mot: float = 0.0
    f_min: float = 0.0
    f_max: float = math.inf
    handedness: str = "left"
    thrust_speed: str = "inertial"
    gyro: str = "full"
    alpha_max: float = math.radians(30.0)
    rotor_speed_band: np.ndarray = field(default_factory=lambda: np.array([0.0, math.inf]))
    body_origin_z: float = 0.0
    sources: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        if not isinstance(self.name, str) or not self.name:
            raise VehicleValidationError("name", self.name, "must be a non-empty string")
        _choice("kind", self.kind, KINDS)
        _choice("drag_model", self.drag_model, DRAG_MODELS)
        _choice("handedness", self.handedness, HANDEDNESS)
        _choice("thrust_speed", self.thrust_speed, THRUST_SPEEDS)
        _choice("gyro", self.gyro, GYRO_MODES)
        for k in ("mass", "I_Pd", "I_Pz", "k_f", "kappa", "tau_mot", "f_min", "alpha_max", "body_origin_z"):
            set_(k, _as_float(k, getattr(self, k)))
        fmax = self.f_max
        if isinstance(fmax, (int, float)) and not isinstance(fmax, bool) and math.isinf(fmax) and fmax > 0:
            set_("f_max", math.inf)
        else:
            set_("f_max", _as_float("f_max", fmax))
        if self.mass <= 0:
            raise VehicleValidationError("mass", self.mass, "must be > 0")
        for k in ("I_Pd", "I_Pz", "kappa", "tau_mot", "f_min"):
            if getattr(self, k) < 0:
                raise VehicleValidationError(k, getattr(self, k), "must be >= 0")
        if self.k_f <= 0:
            raise VehicleValidationError("k_f", self.k_f, "must be > 0")
        if self.f_max <= self.f_min:
            raise VehicleValidationError("f_max", self.f_max, f"must be > f_min = {self.f_min}")
        if not 0 < self.alpha_max < math.pi / 2:
            raise VehicleValidationError("alpha_max", self.alpha_max, "must be in (0, pi/2) rad")
        inertia = _as_array("inertia", self.inertia, (3, 3))
        scale = np.max(np.abs(inertia))
        if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12 * max(scale, 1e-300)):
            raise VehicleValidationError("inertia", inertia.tolist(), "must be symmetric")
        eig = np.linalg.eigvalsh(inertia)
        if eig[0] <= 1e-12 * max(scale, 1e-300):
            raise VehicleValidationError(
                "inertia", inertia.tolist(), f"must be positive definite (smallest eigenvalue {eig[0]:.3g})"
            )
        excess = (eig[2] - eig[0] - eig[1]) / float(np.sum(eig))
        if excess > TRIANGLE_RTOL:
            raise VehicleValidationError(
                "inertia", inertia.tolist(),
                f"principal moments ({eig[0]:.4g}, {eig[1]:.4g}, {eig[2]:.4g}) violate the triangle inequality "
                f"I_max <= I_min + I_mid of a rigid body (excess {excess:.3g} of the trace; tolerance "
                f"{TRIANGLE_RTOL:g} of the trace)")
        set_("inertia", inertia)
        set_("r_P", _as_array("r_P", self.r_P, (3,)))
        n_P = _as_array("n_P", self.n_P, (3,))
        if abs(np.linalg.norm(n_P) - 1.0) > 1e-9:
            raise VehicleValidationError("n_P", n_P.tolist(), f"must be a unit vector (norm {np.linalg.norm(n_P):.6g})")
        set_("n_P", n_P)
        K_d = _as_array("K_d", self.K_d, (3,))
        if np.any(K_d < 0):
            raise VehicleValidationError("K_d", K_d.tolist(), "entries must be >= 0")
        set_("K_d", K_d)
        try:
            band = None if isinstance(self.rotor_speed_band, str) else np.array(self.rotor_speed_band, dtype=float)
        except (TypeError, ValueError):
            band = None
        if band is None or band.shape != (2,) or np.isnan(band).any() or not (0 <= band[0] < 1 < band[1]):
            raise VehicleValidationError(
                "rotor_speed_band", self.rotor_speed_band, "must be [lo, hi] with 0 <= lo < 1 < hi"
            )
        band.setflags(write=False)
        set_("rotor_speed_band", band)
        if not isinstance(self.sources, Mapping):
            raise VehicleValidationError("sources", self.sources, "must be a mapping field -> source")
        unknown = [k for k in self.sources if k not in FIELD_DOCS]
        if unknown:
            raise VehicleValidationError("sources", unknown, "names fields that do not exist")
        not_text = [k for k, v in self.sources.items() if not isinstance(v, str)]
        if not_text:
            raise VehicleValidationError(f"sources.{not_text[0]}", self.sources[not_text[0]],
                                         "must be a string (the source of the field)")
        set_("sources", dict(self.sources))

    # ------------------------------------------------------------------ helpers
    @property
    def weight(self) -> float:
        """Weight ``m g`` [N]."""
        return self.mass * GRAVITY

    @property
    def hover_rotor_speed(self) -> float:
        """Rotor speed whose thrust equals the weight, ``Omega_h = sqrt(m g / k_f)`` [rad/s] (Bernardes2023 (79))."""
        return math.sqrt(self.weight / self.k_f)

    @property
    def spin_sign(self) -> float:
        """+1 for a left-handed propeller (body torque ``+kappa F``), -1 for right-handed."""
        return 1.0 if self.handedness == "left" else -1.0

    @property
    def n_inputs(self) -> int:
        """Number of physical inputs: 1 (thrust) or 3 (thrust vector)."""
        return 1 if self.kind == "fixed-axis" else 3

    def replace(self, **changes: Any) -> "Vehicle":
        """Return a copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Vehicle):
            return NotImplemented
        return vehicle_to_dict(self) == vehicle_to_dict(other)

    def __hash__(self) -> int:  # pragma: no cover - rarely used
        return hash(self.name)


_ARRAY_FIELDS = {"inertia", "r_P", "n_P", "K_d", "rotor_speed_band"}
_FIELD_NAMES = [f.name for f in dataclasses.fields(Vehicle)]


def vehicle_to_dict(vehicle: Vehicle) -> dict[str, Any]:
    """Plain-Python dict of a vehicle (lists for arrays), the TOML layout."""
    out: dict[str, Any] = {}
    for k in _FIELD_NAMES:
        v = getattr(vehicle, k)
        if k in _ARRAY_FIELDS:
            v = np.asarray(v).tolist()
        elif k == "sources":
            v = dict(v)
        out[k] = v
    return out


def vehicle_from_dict(data: Mapping[str, Any]) -> Vehicle:
    """Build a vehicle from a mapping; unknown keys raise :class:`VehicleValidationError`."""
    if not isinstance(data, Mapping):
        raise VehicleValidationError("<vehicle>", data, "must be a table of fields")
    unknown = [k for k in data if k not in _FIELD_NAMES]
    if unknown:
        raise VehicleValidationError(unknown[0], data[unknown[0]], f"unknown key; allowed keys are {_FIELD_NAMES}")
    required = [f.name for f in dataclasses.fields(Vehicle)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    missing = [k for k in required if k not in data]
    if missing:
        raise VehicleValidationError(missing[0], None, "is required")
    kwargs = dict(data)
    if isinstance(kwargs.get("f_max"), str) and kwargs["f_max"] in ("inf", "+inf"):
        kwargs["f_max"] = math.inf
    band = kwargs.get("rotor_speed_band")
    if isinstance(band, list):
        kwargs["rotor_speed_band"] = [math.inf if b in ("inf", "+inf") else b for b in band]
    return Vehicle(**kwargs)


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(float(v))
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def dump_toml(vehicle: Vehicle, path: str | Path | None = None) -> str:
    """Write a vehicle as TOML (returns the text; writes it to ``path`` if given).

    Floats are written with ``repr`` so that :func:`load_toml` round-trips exactly.
    """
    d = vehicle_to_dict(vehicle)
    sources = d.pop("sources")
    lines = ["# spinlin vehicle; units: " + ", ".join(f"{k} [{u}]" for k, u in FIELD_UNITS.items())]
    for k, v in d.items():
        lines.append(f"{k} = {_toml_value(v)}")
    if sources:
        lines.append("")
        lines.append("[sources]")
        for k, v in sources.items():
            lines.append(f"{k} = {_toml_value(v)}")
    text = "\n".join(lines) + "\n"
    if path is not None:
        Path(path).write_text(text)
    return text


def load_toml(path: str | Path) -> Vehicle:
    """Read a vehicle from a TOML file written by :func:`dump_toml` (or by hand).

    Raises
    ------
    VehicleValidationError
        For TOML syntax errors, nesting too deep to parse, unknown keys, missing keys or invalid
        values (the message quotes at most 200 characters of a value).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise VehicleValidationError("<toml>", str(p), f"is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleValidationError("<toml>", str(p), f"is not valid TOML ({exc})") from None
    except RecursionError:  # tomllib parses nested arrays / inline tables recursively
        raise VehicleValidationError("<toml>", str(p), "is nested too deeply to parse (arrays or inline tables "
                                     "nested beyond Python's recursion limit; a vehicle needs at most 2 levels)") from None
    try:
        return vehicle_from_dict(data)
    except RecursionError:  # e.g. numpy converting a nested array just below the parser's limit
        raise VehicleValidationError("<toml>", str(p), "has values nested too deeply (a vehicle needs at most "
                                     "2 levels of arrays)") from None
