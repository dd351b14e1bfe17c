"""Multicopters with N parallel propellers (SPEC-multicopter §2; Mueller & D'Andrea 2016 (1)-(8)).

A :class:`Multicopter` is a frozen dataclass validated on construction: one rigid body and a tuple of
:class:`Propeller` whose axes are all ``z_B``.  Every field has a unit (``MC_FIELD_UNITS``); catalogue
vehicles carry a source per field (``Multicopter.sources``).  Multicopters read from and write to TOML
(:func:`load_multicopter_toml`, :func:`dump_multicopter_toml`, the layout of issue #13).

Conventions (SPEC-multicopter §2.4-§2.6)
----------------------------------------
* ``spin`` is the intended sense of rotation of the propeller about ``z_B``; the signed thrust
  coefficient of the paper is ``kappa_fi = spin * kappa_f`` (``kappa_f`` is stored as a magnitude).
* The speed controller sets the body-relative speed ``Omega_i``; thrust and reaction torque use the
  air-relative speed ``w_i = Omega_i + z_B . omega``: ``f_i = kappa_fi w_i |w_i|``,
  ``tau_i = -kappa_tau w_i |w_i|`` (so ``tau_i = -spin kappa_tau/kappa_f f_i`` about ``z_B``).
* The propeller's inertia is ``diag(I_Pd, I_Pd, I_P)`` in B about its own centre (``I_Pd`` optional, 0 by
  default); ``inertia`` is the body without these (but with the propellers' masses).

The single-rotor :class:`~spinlin.model.vehicle.Vehicle` with ``thrust_speed = "inertial"`` (Zhang2019 (5):
``f_P = k_f (omega_PE . n_P)^2``) is the same physics: with the air at rest in E the propeller's speed relative
to the air *is* ``omega_PE . n_P = Omega + n_P . omega``.  :func:`as_multicopter` converts it.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .._io import atomic_write_text
from ..errors import InputError, VehicleValidationError
from .vehicle import GRAVITY, TRIANGLE_RTOL, Vehicle, _as_array, _as_float

__all__ = [
    "Propeller",
    "Multicopter",
    "MC_FIELD_UNITS",
    "MC_FIELD_DOCS",
    "PROPELLER_FIELD_UNITS",
    "multicopter_from_dict",
    "multicopter_to_dict",
    "load_multicopter_toml",
    "dump_multicopter_toml",
    "as_multicopter",
    "is_multicopter_toml",
]

#: Unit of every numeric vehicle-level field.
MC_FIELD_UNITS: dict[str, str] = {"mass": "kg", "inertia": "kg m^2", "K_d": "N m s^2", "tau_mot": "s"}
#: Unit of every numeric propeller field.
PROPELLER_FIELD_UNITS: dict[str, str] = {
    "position": "m", "spin": "-", "kappa_f": "N s^2", "kappa_tau": "N m s^2", "I_P": "kg m^2",
    "I_Pd": "kg m^2", "f_min": "N", "f_max": "N",
}
#: One-line meaning of every field (vehicle level, then propeller level).
MC_FIELD_DOCS: dict[str, str] = {
    "name": "vehicle name",
    "kind": "'multicopter' (N propellers, all axes along z_B)",
    "mass": "total mass m including the propellers",
    "inertia": "body inertia I_B about the CoM in B without the propellers' spin inertia (3x3, SPD, triangle "
               "inequality)",
    "K_d": "rotational drag matrix in B, tau_d = -|w| K_d w (IJRR (8)); 3-vector = diagonal",
    "tau_mot": "first-order motor time constant (not used by the hover); 0 = instantaneous",
    "propellers": "the propellers, in the paper's numbering (1, 2, ...)",
    "position": "thrust point of the propeller relative to the CoM, in B",
    "spin": "intended sense of rotation about z_B (+1 or -1); thrust is positive in it (kappa_fi = spin kappa_f)",
    "kappa_f": "thrust coefficient magnitude, f = kappa_f w^2 (w air-relative speed)",
    "kappa_tau": "reaction-torque coefficient, |tau| = kappa_tau w^2",
    "I_P": "spin inertia of propeller + rotor about z_B",
    "I_Pd": "transverse inertia of the spinning part (optional, 0)",
    "f_min": "minimum thrust of the hardware",
    "f_max": "maximum thrust of the hardware",
    "failed": "failed propeller: no thrust, torque or inertia (optional, false)",
}
_PROP_FIELDS = ("position", "spin", "kappa_f", "kappa_tau", "I_P", "I_Pd", "f_min", "f_max", "failed")


@dataclass(frozen=True, eq=False)
class Propeller:
    """One propeller of a :class:`Multicopter` (axis ``z_B``; SPEC-multicopter §2.4-§2.5).

    Parameters
    ----------
    position : array_like, shape (3,)
        Thrust point relative to the CoM, in B [m].
    spin : {+1, -1}
        Intended sense of rotation about ``z_B`` [-]; positive thrust needs ``sgn(w) = spin``.
    kappa_f : float
        Thrust-coefficient magnitude [N s^2] (> 0); ``f = spin kappa_f w |w|``.
    kappa_tau : float
        Reaction-torque coefficient [N m s^2] (>= 0); ``tau = -kappa_tau w |w|`` about ``z_B``.
    I_P : float
        Spin inertia [kg m^2] (>= 0).
    f_min, f_max : float
        Thrust range of the hardware [N], ``0 <= f_min < f_max`` (``f_max = inf``: no upper limit).
    I_Pd : float
        Transverse inertia of the spinning part [kg m^2] (>= 0, default 0).
    failed : bool
        A failed propeller gives no thrust, torque or inertia.
    """

    position: np.ndarray
    spin: int
    kappa_f: float
    kappa_tau: float
    I_P: float
    f_min: float
    f_max: float
    I_Pd: float = 0.0
    failed: bool = False

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        set_("position", _as_array("position", self.position, (3,)))
        if isinstance(self.spin, bool) or self.spin not in (1, -1):
            raise VehicleValidationError("spin", self.spin, "must be +1 or -1 (intended sense about z_B)")
        set_("spin", int(self.spin))
        for k in ("kappa_f", "kappa_tau", "I_P", "I_Pd", "f_min"):
            set_(k, _as_float(k, getattr(self, k)))
        fmax = self.f_max
        unlimited = isinstance(fmax, (int, float)) and not isinstance(fmax, bool) and fmax == math.inf
        set_("f_max", math.inf if unlimited else _as_float("f_max", fmax))
        if self.kappa_f <= 0:
            raise VehicleValidationError("kappa_f", self.kappa_f, "must be > 0 (magnitude; the sign is spin)")
        for k in ("kappa_tau", "I_P", "I_Pd", "f_min"):
            if getattr(self, k) < 0:
                raise VehicleValidationError(k, getattr(self, k), "must be >= 0")
        if self.f_max <= self.f_min:
            raise VehicleValidationError("f_max", self.f_max, f"must be > f_min = {self.f_min}")
        if not isinstance(self.failed, (bool, np.bool_)):
            raise VehicleValidationError("failed", self.failed, "must be true or false")
        set_("failed", bool(self.failed))

    def __eq__(self, other: object) -> bool:
        """Every field equal (position exactly)."""
        if not isinstance(other, Propeller):
            return NotImplemented
        keys = ("spin", "kappa_f", "kappa_tau", "I_P", "I_Pd", "f_min", "f_max", "failed")
        return bool(np.array_equal(self.position, other.position)
                    and all(getattr(self, k) == getattr(other, k) for k in keys))

    def __hash__(self) -> int:  # pragma: no cover - rarely used
        return hash((self.spin, self.kappa_f))

    @property
    def kappa(self) -> float:
        """Torque-to-thrust ratio ``kappa_tau / kappa_f`` [m]."""
        return self.kappa_tau / self.kappa_f


def _check_inertia(value: Any) -> np.ndarray:
    """The body inertia checks of :class:`~spinlin.model.vehicle.Vehicle` (symmetric, SPD, triangle)."""
    inertia = _as_array("inertia", value, (3, 3))
    scale = max(float(np.max(np.abs(inertia))), 1e-300)
    if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12 * scale):
        raise VehicleValidationError("inertia", inertia.tolist(), "must be symmetric")
    eig = np.linalg.eigvalsh(inertia)
    if eig[0] <= 1e-12 * scale:
        raise VehicleValidationError("inertia", inertia.tolist(),
                                     f"must be positive definite (smallest eigenvalue {eig[0]:.3g})")
    excess = (eig[2] - eig[0] - eig[1]) / float(np.sum(eig))
    if excess > TRIANGLE_RTOL:
        raise VehicleValidationError("inertia", inertia.tolist(),
                                     f"principal moments violate the triangle inequality I_max <= I_min + I_mid "
                                     f"(excess {excess:.3g} of the trace)")
    return inertia


def _check_drag(value: Any) -> np.ndarray:
    """``K_d`` as a 3x3 matrix [N m s^2]: a 3-vector (>= 0) is its diagonal; a matrix must be PSD."""
    arr = np.asarray(value, dtype=object)
    if arr.shape == (3,):
        d = _as_array("K_d", value, (3,))
        if np.any(d < 0):
            raise VehicleValidationError("K_d", d.tolist(), "entries must be >= 0")
        K = np.diag(d)
    else:
        K = np.array(_as_array("K_d", value, (3, 3)))
        sym = 0.5 * (K + K.T)
        if np.linalg.eigvalsh(sym)[0] < -1e-12 * max(float(np.max(np.abs(K))), 1e-300):
            raise VehicleValidationError("K_d", K.tolist(), "must be positive semi-definite (drag dissipates)")
    K.setflags(write=False)
    return K


@dataclass(frozen=True, eq=False)
class Multicopter:
    """A rigid body with N parallel propellers (SPEC-multicopter §2).

    Parameters
    ----------
    name : str
        Vehicle name.
    mass : float
        Total mass m [kg] (> 0).
    inertia : array_like, shape (3, 3)
        ``I_B`` about the CoM in B without the propellers' spin inertia [kg m^2].
    K_d : array_like, shape (3,) or (3, 3)
        Rotational drag matrix in B [N m s^2] (3-vector: diagonal); stored as 3x3.
    propellers : sequence of Propeller (or mappings of its fields)
        At least one, at least one not failed.
    tau_mot : float
        Motor time constant [s] (>= 0; later simulations).
    kind : str
        Always ``"multicopter"``.
    sources : Mapping[str, str]
        Source of each field (vehicle or propeller field names).

    Raises
    ------
    VehicleValidationError
        If a field violates its rule; propeller errors name ``propellers[i].field`` (0-based ``i``).
    """

    name: str
    mass: float
    inertia: np.ndarray
    K_d: np.ndarray
    propellers: tuple
    tau_mot: float = 0.0
    kind: str = "multicopter"
    sources: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        if not isinstance(self.name, str) or not self.name:
            raise VehicleValidationError("name", self.name, "must be a non-empty string")
        if self.kind != "multicopter":
            raise VehicleValidationError("kind", self.kind, "must be 'multicopter'")
        for k in ("mass", "tau_mot"):
            set_(k, _as_float(k, getattr(self, k)))
        if self.mass <= 0:
            raise VehicleValidationError("mass", self.mass, "must be > 0")
        if self.tau_mot < 0:
            raise VehicleValidationError("tau_mot", self.tau_mot, "must be >= 0")
        set_("inertia", _check_inertia(self.inertia))
        set_("K_d", _check_drag(self.K_d))
        props = self.propellers
        if isinstance(props, (str, bytes, Mapping)) or not hasattr(props, "__len__") or len(props) == 0:
            raise VehicleValidationError("propellers", props, "must be a non-empty list of propellers")
        set_("propellers", tuple(_propeller(i, p) for i, p in enumerate(props)))
        if all(p.failed for p in self.propellers):
            raise VehicleValidationError("propellers", [p.failed for p in self.propellers],
                                         "at least one propeller must work (failed = false)")
        if not isinstance(self.sources, Mapping):
            raise VehicleValidationError("sources", self.sources, "must be a mapping field -> source")
        unknown = [k for k in self.sources if k not in MC_FIELD_DOCS]
        if unknown:
            raise VehicleValidationError("sources", unknown, "names fields that do not exist")
        bad = [k for k, v in self.sources.items() if not isinstance(v, str)]
        if bad:
            raise VehicleValidationError(f"sources.{bad[0]}", self.sources[bad[0]], "must be a string")
        set_("sources", dict(self.sources))

    # ------------------------------------------------------------------ helpers
    @property
    def weight(self) -> float:
        """Weight ``m ||g||`` [N] (``||g|| = 9.81``, SPEC-multicopter §9)."""
        return self.mass * GRAVITY

    @property
    def n_propellers(self) -> int:
        """Number of propellers N, failed ones included."""
        return len(self.propellers)

    @property
    def working(self) -> tuple[int, ...]:
        """0-based indices of the propellers that have not failed."""
        return tuple(i for i, p in enumerate(self.propellers) if not p.failed)

    def working_arrays(self) -> dict[str, np.ndarray]:
        """Arrays over the working propellers: ``position`` (n, 3) [m], ``spin`` (n,) [-], ``kappa_f``,
        ``kappa_tau``, ``I_P``, ``I_Pd``, ``f_min``, ``f_max`` (n,) in their units."""
        ps = [self.propellers[i] for i in self.working]
        out = {"position": np.array([p.position for p in ps])}
        for k in ("spin", "kappa_f", "kappa_tau", "I_P", "I_Pd", "f_min", "f_max"):
            out[k] = np.array([float(getattr(p, k)) for p in ps])
        return out

    def replace(self, **changes: Any) -> "Multicopter":
        """A copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_failed(self, failed: Any, name: str | None = None) -> "Multicopter":
        """A copy with the propellers numbered ``failed`` (1-based, as in the paper) failed and the others working."""
        idx = {int(i) for i in failed}
        bad = [i for i in idx if not 1 <= i <= self.n_propellers]
        if bad:
            raise InputError("failed", sorted(idx), f"propeller numbers must lie in 1..{self.n_propellers}")
        props = [dataclasses.replace(p, failed=(k + 1) in idx) for k, p in enumerate(self.propellers)]
        return self.replace(propellers=tuple(props), name=name or self.name)

    def __eq__(self, other: object) -> bool:
        """Every field equal (arrays exactly), propeller by propeller."""
        if not isinstance(other, Multicopter):
            return NotImplemented
        same = (self.name, self.kind, self.mass, self.tau_mot, dict(self.sources), len(self.propellers)) == \
            (other.name, other.kind, other.mass, other.tau_mot, dict(other.sources), len(other.propellers))
        return bool(same and np.array_equal(self.inertia, other.inertia) and np.array_equal(self.K_d, other.K_d)
                    and all(p == q for p, q in zip(self.propellers, other.propellers)))

    def __hash__(self) -> int:  # pragma: no cover - rarely used
        return hash(self.name)


def _propeller(i: int, p: Any) -> Propeller:
    """A :class:`Propeller` from ``p`` (a Propeller or a mapping); errors name ``propellers[i].field``."""
    if isinstance(p, Propeller):
        return p
    if not isinstance(p, Mapping):
        raise VehicleValidationError(f"propellers[{i}]", p, "must be a table of propeller fields")
    unknown = [k for k in p if k not in _PROP_FIELDS]
    if unknown:
        raise VehicleValidationError(f"propellers[{i}].{unknown[0]}", p[unknown[0]],
                                     f"unknown key; allowed keys are {list(_PROP_FIELDS)}")
    required = ("position", "spin", "kappa_f", "kappa_tau", "I_P", "f_min", "f_max")
    missing = [k for k in required if k not in p]
    if missing:
        raise VehicleValidationError(f"propellers[{i}].{missing[0]}", None, "is required")
    try:
        return Propeller(**p)
    except VehicleValidationError as exc:
        raise VehicleValidationError(f"propellers[{i}].{exc.field}", exc.value, exc.rule) from None


_MC_KEYS = ("name", "kind", "mass", "inertia", "K_d", "tau_mot", "propellers", "sources")


def multicopter_to_dict(mc: Multicopter) -> dict[str, Any]:
    """Plain-Python dict of a multicopter (lists for arrays; ``K_d`` a 3-vector when diagonal), the TOML layout."""
    K = np.asarray(mc.K_d)
    props = []
    for p in mc.propellers:
        d = {"position": p.position.tolist(), "spin": p.spin, "kappa_f": p.kappa_f, "kappa_tau": p.kappa_tau,
             "I_P": p.I_P}
        if p.I_Pd != 0.0:
            d["I_Pd"] = p.I_Pd
        d.update(f_min=p.f_min, f_max=p.f_max)
        if p.failed:
            d["failed"] = True
        props.append(d)
    return {"name": mc.name, "kind": mc.kind, "mass": mc.mass, "inertia": mc.inertia.tolist(),
            "K_d": np.diag(K).tolist() if np.count_nonzero(K - np.diag(np.diag(K))) == 0 else K.tolist(),
            "tau_mot": mc.tau_mot, "propellers": props, "sources": dict(mc.sources)}


def multicopter_from_dict(data: Mapping[str, Any]) -> Multicopter:
    """Build a multicopter from a mapping (the TOML layout); unknown keys raise :class:`VehicleValidationError`."""
    if not isinstance(data, Mapping):
        raise VehicleValidationError("<vehicle>", data, "must be a table of fields")
    unknown = [k for k in data if k not in _MC_KEYS]
    if unknown:
        raise VehicleValidationError(unknown[0], data[unknown[0]], f"unknown key; allowed keys are {list(_MC_KEYS)}")
    missing = [k for k in ("name", "kind", "mass", "inertia", "K_d", "propellers") if k not in data]
    if missing:
        raise VehicleValidationError(missing[0], None, "is required")
    return Multicopter(**dict(data))


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def dump_multicopter_toml(mc: Multicopter, path: str | Path | None = None) -> str:
    """Write a multicopter as TOML in the layout of issue #13 (returns the text; writes ``path`` atomically).

    Floats are written with ``repr`` so that :func:`load_multicopter_toml` round-trips exactly.
    """
    d = multicopter_to_dict(mc)
    units = {**MC_FIELD_UNITS, **PROPELLER_FIELD_UNITS}
    lines = ["# spinlin multicopter; units: " + ", ".join(f"{k} [{u}]" for k, u in units.items()),
             "# every propeller axis is z_B; spin = intended sense about z_B; thrust/torque at the air-relative speed"]
    for k in ("name", "kind", "mass", "inertia", "K_d", "tau_mot"):
        lines.append(f"{k} = {_toml_value(d[k])}")
    if d["sources"]:
        lines += ["", "[sources]"] + [f"{k} = {_toml_value(v)}" for k, v in d["sources"].items()]
    for p in d["propellers"]:
        lines += ["", "[[propellers]]"] + [f"{k} = {_toml_value(v)}" for k, v in p.items()]
    text = "\n".join(lines) + "\n"
    if path is not None:
        atomic_write_text(path, text)
    return text


def _read_toml(path: str | Path) -> dict:
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise VehicleValidationError("<toml>", str(p), f"is not UTF-8 text ({exc.reason})") from None
    except tomllib.TOMLDecodeError as exc:
        raise VehicleValidationError("<toml>", str(p), f"is not valid TOML ({exc})") from None
    except RecursionError:
        raise VehicleValidationError("<toml>", str(p), "is nested too deeply to parse") from None


def is_multicopter_toml(path: str | Path) -> bool:
    """True when the TOML file at ``path`` declares ``kind = "multicopter"`` (unreadable files: False)."""
    try:
        return _read_toml(path).get("kind") == "multicopter"
    except (VehicleValidationError, OSError):
        return False


def load_multicopter_toml(path: str | Path) -> Multicopter:
    """Read a multicopter TOML file (issue #13 layout, or written by :func:`dump_multicopter_toml`).

    Raises
    ------
    VehicleValidationError
        For TOML syntax errors, unknown or missing keys and invalid values (one line naming the field).
    """
    data = _read_toml(path)
    try:
        return multicopter_from_dict(data)
    except RecursionError:
        raise VehicleValidationError("<toml>", str(path), "has values nested too deeply") from None


def as_multicopter(vehicle: Vehicle, name: str | None = None) -> Multicopter:
    """The single-rotor ``vehicle`` as a one-propeller multicopter (one model for both; issue #13).

    Parameters
    ----------
    vehicle : Vehicle
        A fixed-axis vehicle with ``n_P = z_B``, ``thrust_speed = "inertial"``, ``gyro = "full"`` and the
        ``"norm"`` drag model (e.g. :func:`~spinlin.model.catalogue.monospinner`).
    name : str, optional
        Name of the result (default ``vehicle.name + "-mc"``).

    Returns
    -------
    Multicopter
        One propeller at ``r_P`` with ``kappa_f = k_f``, ``kappa_tau = kappa k_f`` [N m s^2], ``I_P = I_Pz``,
        ``I_Pd = I_Pd``, the thrust limits, and ``spin = -1`` for a left-handed propeller (+1 right-handed).

    Notes
    -----
    Left-handed (Zhang2019 (3)): body torque ``+kappa f_P`` about ``n_P`` and rotor turning at
    ``-sqrt(f_P/k_f)`` about ``n_P`` in E.  In the multicopter model (SPEC-multicopter §2.4) ``spin = -1``
    gives ``w = -sqrt(f/kappa_f)`` and ``tau = -kappa_tau w|w| = +kappa f``.  Zhang2019's "inertial" thrust
    speed ``omega_PE . n_P`` is the multicopter's air-relative ``w = Omega + z_B . omega`` (air at rest in
    E), so the two models coincide; the Bernardes2023 "relative" speed (thrust from the body-relative
    speed) does not and is refused, as are thrust axes other than ``z_B`` and the drag/gyro variants.

    Raises
    ------
    InputError
        For a vehicle outside that class (the message names the field).
    """
    if not isinstance(vehicle, Vehicle):
        raise InputError("vehicle", vehicle, "must be a spinlin.model.vehicle.Vehicle")
    checks = [("kind", vehicle.kind, "fixed-axis"), ("thrust_speed", vehicle.thrust_speed, "inertial"),
              ("gyro", vehicle.gyro, "full"), ("drag_model", vehicle.drag_model, "norm")]
    for fname, val, want in checks:
        if val != want:
            raise InputError(fname, val, f"must be {want!r} to be a multicopter (SPEC-multicopter §2.4)")
    if np.max(np.abs(vehicle.n_P - np.array([0.0, 0.0, 1.0]))) > 1e-12:
        raise InputError("n_P", vehicle.n_P.tolist(), "must be z_B = (0, 0, 1) (multicopter axes are z_B)")
    prop = Propeller(position=vehicle.r_P, spin=-1 if vehicle.handedness == "left" else 1, kappa_f=vehicle.k_f,
                     kappa_tau=vehicle.kappa * vehicle.k_f, I_P=vehicle.I_Pz, I_Pd=vehicle.I_Pd,
                     f_min=vehicle.f_min, f_max=vehicle.f_max)
    src = {k: f"{vehicle.name} via as_multicopter" for k in ("mass", "inertia", "K_d", "tau_mot", "propellers")}
    return Multicopter(name=name or f"{vehicle.name}-mc", mass=vehicle.mass, inertia=vehicle.inertia,
                       K_d=vehicle.K_d, propellers=(prop,), tau_mot=vehicle.tau_mot, sources=src)
