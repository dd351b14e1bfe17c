"""Parameter files of the public Bernardes2023 reference simulator (SPEC §7), read as spinlin inputs.

Bernardes2023 points to its authors' Python simulator, ``evbernardes/monospinner_simulator`` on
GitHub.  Its runs are configured by flat YAML files, ``parameters/default.yaml``,
``parameters/sim1.yaml`` and ``parameters/sim2.yaml`` (commit
``094f814435830ef9f60ad31a9ba78af7eea6bd16``), read with ``yaml.SafeLoader`` by ``main.py`` and
consumed by ``Monospinner.set_parameters`` in ``Simulator/monospinner.py`` (commit
``c8cc03ed84edc08e1eed007554601477e5707e7a``, the version cited throughout this module).  The
keys below are exactly those files' keys (:data:`KEYS`); their meaning is what that code does
with them, which is not always what the file's comments say:

* three bodies (``mb, ms, mp``, ``hs, hp``, ``Jb*, Js*, Jp*``) -> CoM vehicle by
  :func:`spinlin.model.catalogue.three_body_to_com` (Bernardes2023 (6)-(7), (18); SPEC §2.1),
  ``J_pd = (Jpx + Jpy)/2``, ``kappa = ktau/kf`` (Bernardes2023 (25));
* drag ``K = K_z diag(c, c, 1)``, ``K_z = ktau (1/angvelz_ratio + 1)^2`` (Bernardes2023 (33)),
  ``c = angvelxy_coef``; ``angvelz_ratio = 0`` gives ``K_z = 1e6`` as coded;
* step ``DT`` and run length ``tmax``: ``N = len(arange(0, tmax + DT, DT))`` samples; when
  ``N < Nmin`` (or ``N > Nmax``) the code uses ``N = Nmin`` samples of ``DT = tmax/Nmin``
  (resp. ``Nmax``), i.e. a run of ``(N - 1) DT`` s (:attr:`ReferenceYaml.n_samples`,
  :attr:`ReferenceYaml.dt`);
* initial attitude ``init_orientation_zyz_deg = (a, b, c)``: ``q0 = q_z(a) q_y(b) q_z(c)``
  (``quaternionic.array.from_euler_angles``); initial body rate ``(0, 0, 0.3 angvelz_ratio Omega_h)``:
  the code hard-codes the 0.3 and **never reads** ``spin_percentage`` (``init_spin_percentage = 0.3``);
  ``init_position`` is the position of the main-body origin (the joint), at rest;
* goals ``alpha_deg``, ``beta_deg`` (numbers or equal-length lists): ``n_d = (sin a cos b,
  sin a sin b, cos a)``, i.e. ``alpha`` is the tilt from ``z_E`` and ``beta`` its azimuth (the
  file's comments call them "precession" and "nutation"); ``m_bar = (n_d + e_z)/|n_d + e_z|``;
  goal ``j`` holds for the ``j``-th of ``len(alpha_deg)`` equal parts of the samples
  (``numpy.array_split``);
* controller: ``order`` ``n`` (thesis ``kappa = n - 1``), ``P`` (times ``m g``), ``Kp, Kd, Ki``,
  ``window`` (moving average of the force command when > 1), ``alpha_lim_deg = [min, max]``
  (below ``min`` the tilt is set to 0, above ``max`` to ``max``), ``rotvel_diff_lim`` (rotor band
  in multiples of ``Omega_h = sqrt(m g/kf)``);
* noise (unseeded ``numpy.random`` in the code): ``noise_random = [torque, force]`` uniform
  per step, ``noise_impulses = [torque, force]`` and ``number_impulses`` one-step impulses,
  ``noise_measures = [rate, quaternion]`` measurement noise, ``drift_*`` a spin-angle
  measurement drift (:mod:`spinlin.model.reference_noise`).

Keys the code does not read (``spin_percentage``, ``rotvel_ratio``, ``drag_linear``, ``Jring*``)
are optional, type-checked and ignored as in the code; ``drift_flip`` and
``progress_warning_percentage`` are read but change nothing simulated.
:meth:`ReferenceYaml.notes` lists every such key whose value would suggest otherwise.

A file with an unknown key, a missing key that the code reads, or a value of the wrong type
raises :class:`spinlin.errors.InputError` naming the key (``reference YAML field 'Kp' = 'abc':
must be a real number``); PyYAML (YAML 1.1) reads ``1e-4`` without a decimal point as a string,
which the message points out.  spinlin's plant has ``g = 9.81`` m/s^2 (SPEC §1), so ``g`` must be
9.81.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import InputError, VehicleValidationError
from .catalogue import three_body_to_com
from .rotations import quat_mul, quat_to_rotmat
from .vehicle import GRAVITY, Vehicle

__all__ = ["KEYS", "SOURCE_REPO", "ReferenceYaml", "load_reference_yaml", "reference_default_path",
           "goal_m_bar", "INITIAL_SPIN_FRACTION"]

#: Where the simulator and its parameter files are published (the files' keys are mirrored here).
SOURCE_REPO = ("github.com/evbernardes/monospinner_simulator: parameters/{default,sim1,sim2}.yaml "
               "(commit 094f8144), Simulator/monospinner.py (commit c8cc03ed)")
#: ``init_spin_percentage``, hard-coded in ``Monospinner.set_parameters`` (``spin_percentage`` is not read).
INITIAL_SPIN_FRACTION = 0.3
_WHAT = "reference YAML"
_EPS = 1e-5  # the simulator's ``eps`` (helpers.py), used by get_middle_vector


def _key(kind: str, doc: str, *, unit: str = "", low: float | None = None, strict: bool = False, n: int = 0,
         read: bool = True, default: Any = dataclasses.MISSING):
    """A field of :class:`ReferenceYaml`: its YAML type rule, unit and meaning (``read``: the code reads it)."""
    meta = {"kind": kind, "doc": doc, "unit": unit, "low": low, "strict": strict, "n": n, "read": read}
    if default is dataclasses.MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True, kw_only=True)
class ReferenceYaml:
    """One parameter file of the reference simulator, validated (fields named as the YAML keys).

    Build it with :func:`load_reference_yaml` (a file) or :meth:`from_mapping` (a parsed dict).
    Lists are stored as tuples; ``alpha_deg`` / ``beta_deg`` always as tuples.  The meaning of every
    key is in :data:`KEYS` (and in the module docstring).

    Raises
    ------
    InputError
        A value of the wrong type or outside its rule (message names the key).
    """

    mb: float = _key("real", "main-body mass m_b (Bernardes2023 Table 1)", unit="kg", low=0.0, strict=True)
    mp: float = _key("real", "propeller mass m_p at +hp e_z", unit="kg", low=0.0)
    ms: float = _key("real", "battery mass m_s at -hs e_z", unit="kg", low=0.0)
    hp: float = _key("real", "propeller distance from the main-body origin h_P", unit="m", low=0.0, strict=True)
    hs: float = _key("real", "battery distance from the main-body origin h_S", unit="m", low=0.0)
    g: float = _key("real", "gravity; spinlin's plant has g = 9.81 (SPEC §1)", unit="m/s^2", low=0.0, strict=True)
    DT: float = _key("real", "integration step (explicit Euler; the controller runs every step)", unit="s",
                     low=0.0, strict=True)
    Nmin: int | None = _key("count", "fewest samples (null: no bound); below it DT = tmax/Nmin", low=1)
    Nmax: int | None = _key("count", "most samples (null: no bound); above it DT = tmax/Nmax", low=1)
    tmax: float = _key("real", "run length: samples arange(0, tmax + DT, DT)", unit="s", low=0.0, strict=True)
    progress_warning_percentage: float = _key("real", "progress print interval (nothing simulated)", unit="%",
                                              low=0.0, strict=True)
    Jbx: float = _key("real", "main-body inertia J_b, x", unit="kg m^2", low=0.0)
    Jby: float = _key("real", "main-body inertia J_b, y", unit="kg m^2", low=0.0)
    Jbz: float = _key("real", "main-body inertia J_b, z", unit="kg m^2", low=0.0)
    Jpx: float = _key("real", "propeller inertia, x (J_pd = (Jpx + Jpy)/2)", unit="kg m^2", low=0.0)
    Jpy: float = _key("real", "propeller inertia, y (J_pd = (Jpx + Jpy)/2)", unit="kg m^2", low=0.0)
    Jpz: float = _key("real", "propeller axial inertia J_pz", unit="kg m^2", low=0.0)
    Jsx: float = _key("real", "battery inertia J_s, x", unit="kg m^2", low=0.0)
    Jsy: float = _key("real", "battery inertia J_s, y", unit="kg m^2", low=0.0)
    Jsz: float = _key("real", "battery inertia J_s, z", unit="kg m^2", low=0.0)
    angvelxy_coef: float = _key("real", "transverse drag factor c of K = K_z diag(c, c, 1)", low=0.0)
    angvelz_ratio: float = _key("real", "terminal spin / hover rotor speed: K_z = ktau (1/ratio + 1)^2 "
                                "(0: K_z = 1e6); also sets the initial spin", low=0.0)
    kf: float = _key("real", "thrust coefficient k_f", unit="N s^2", low=0.0, strict=True)
    ktau: float = _key("real", "rotor torque coefficient k_tau", unit="N m s^2", low=0.0)
    order: int = _key("count", "MNV order n of w_r = P R^T (m x m_bar)/(m . m_bar)^n (thesis kappa = n - 1)",
                      low=1)
    P: tuple = _key("list", "attitude gains, multiplied by m g (diag(P) m g)", n=3)
    Kp: float = _key("real", "rate gain of tau_c = Kp dw + Kd d(dw)/dt + Ki int dw", unit="N m s")
    Kd: float = _key("real", "rate-derivative gain", unit="N m s^2")
    Ki: float = _key("real", "rate-integral gain", unit="N m")
    window: int = _key("count", "moving-average length of the force command (<= 1: none)", low=0)
    rotvel_diff_lim: tuple = _key("list", "rotor-speed band [lo, hi] in multiples of Omega_h", n=2, low=0.0)
    alpha_lim_deg: tuple = _key("list", "swashplate tilt [min, max]: below min -> 0, above max -> max", unit="deg",
                                n=2, low=0.0)
    init_orientation_zyz_deg: tuple = _key("list", "initial attitude q0 = q_z(a) q_y(b) q_z(c)", unit="deg", n=3)
    init_position: tuple = _key("list", "initial position of the main-body origin in E", unit="m", n=3)
    alpha_deg: tuple = _key("goal", "goal tilts from z_E, one per equal part of the run", unit="deg")
    beta_deg: tuple = _key("goal", "goal azimuths, one per equal part of the run", unit="deg")
    drift_angle_init_deg: float = _key("real", "initial spin-angle measurement error psi_0", unit="deg")
    drift_flip: bool = _key("bool", "read but unused by the code")
    drift_rate_rads: float = _key("real", "spin-angle measurement error rate", unit="rad/s")
    noise_impulses: tuple = _key("list", "impulse sizes [torque N m (x, y), force N (x, y, z)], uniform in +-size, "
                                 "one step each", n=2, low=0.0)
    noise_measures: tuple = _key("list", "measurement noise [rate rad/s uniform in +-size per axis, quaternion: "
                                 "size times a random unit quaternion added]", n=2, low=0.0)
    noise_random: tuple = _key("list", "per-step noise [torque N m (x, y), force N (x, y, z)], uniform in +-size",
                               n=2, low=0.0)
    number_impulses: int = _key("count", "impulses at samples linspace(0, N - 1, number).astype(int) (the one at "
                                "sample 0 is never applied)", low=0)
    # keys the code never reads: optional, type-checked, ignored
    Jringx: float | None = _key("real", "not read by the code", unit="kg m^2", read=False, default=None)
    Jringy: float | None = _key("real", "not read by the code", unit="kg m^2", read=False, default=None)
    Jringz: float | None = _key("real", "not read by the code", unit="kg m^2", read=False, default=None)
    drag_linear: float | None = _key("real", "not read by the code", read=False, default=None)
    rotvel_ratio: float | None = _key("real", "not read by the code", read=False, default=None)
    spin_percentage: float | None = _key("real", "not read by the code (it hard-codes 0.3)", read=False, default=None)
    #: Where the values came from (file path or a label); not a YAML key.
    source: str = field(default="", metadata={"kind": "internal"})

    def __post_init__(self):
        for f in _yaml_fields():
            object.__setattr__(self, f.name, _checked(f, getattr(self, f.name)))
        if self.g != GRAVITY:
            raise InputError("g", self.g, f"must be {GRAVITY} m/s^2: spinlin's plant has g = {GRAVITY} (SPEC §1)",
                             what=_WHAT)
        if len(self.alpha_deg) != len(self.beta_deg):
            raise InputError("beta_deg", list(self.beta_deg), f"must have as many entries as alpha_deg "
                             f"({len(self.alpha_deg)}) (the simulator raises 'alphad and betad must have the same "
                             "length')", what=_WHAT)
        lo, hi = self.rotvel_diff_lim
        if not lo <= hi:
            raise InputError("rotvel_diff_lim", list(self.rotvel_diff_lim), "must be [lo, hi] with lo <= hi",
                             what=_WHAT)
        if not self.alpha_lim_deg[0] <= self.alpha_lim_deg[1]:
            raise InputError("alpha_lim_deg", list(self.alpha_lim_deg), "must be [min, max] with min <= max",
                             what=_WHAT)
        if self.n_samples < 2:
            raise InputError("tmax", self.tmax, f"gives {self.n_samples} sample(s) with DT = {self.DT:g} s "
                             "(Nmin/Nmax included): the run needs at least one step", what=_WHAT)
        m = _middle(self.initial_quaternion)
        if not np.all(np.isfinite(m)):
            raise InputError("init_orientation_zyz_deg", list(self.init_orientation_zyz_deg),
                             "starts upside down (|n + e_z| < 1e-5): the simulator substitutes m = (0, 1, 0) there, "
                             "which spinlin does not reproduce", what=_WHAT)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "") -> "ReferenceYaml":
        """Validate a parsed parameter file.

        Parameters
        ----------
        data : mapping
            Key -> value as ``yaml.safe_load`` returns them.
        source : str
            Label kept in :attr:`source` (file path).

        Raises
        ------
        InputError
            Not a mapping; an unknown key (with the closest known key, if any); a missing key the
            simulator reads; any value rule (see :class:`ReferenceYaml`).
        """
        if not isinstance(data, Mapping):
            raise InputError("file", source or type(data).__name__,
                             f"must hold a YAML mapping of keys to values, not a {type(data).__name__}", what=_WHAT)
        names = {f.name: f for f in _yaml_fields()}
        for key in data:
            if key not in names:
                close = difflib.get_close_matches(str(key), list(names), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise InputError(str(key), data[key], f"unknown key{hint} (the keys are those of parameters/default.yaml "
                                 "of github.com/evbernardes/monospinner_simulator: spinlin.model.reference_yaml.KEYS)",
                                 what=_WHAT)
        for name, f in names.items():
            if f.metadata["read"] and name not in data:
                raise InputError(name, "missing", f"is required: the simulator reads parameters[{name!r}] "
                                 f"({f.metadata['doc']})", what=_WHAT)
        return cls(**{str(k): v for k, v in data.items()}, source=str(source))

    # ------------------------------------------------------------------ run length
    @property
    def n_samples(self) -> int:
        """Samples ``N`` of the run (the code's ``self.N``, with the ``Nmin``/``Nmax`` rule) [-]."""
        n = len(np.arange(0, self.tmax + self.DT, self.DT))
        if self.Nmin is not None and n < self.Nmin:
            return self.Nmin
        if self.Nmax is not None and n > self.Nmax:
            return self.Nmax
        return n

    @property
    def dt(self) -> float:
        """Step the code integrates with [s]: ``DT``, or ``tmax/Nmin`` (``tmax/Nmax``) when that rule applies."""
        n = len(np.arange(0, self.tmax + self.DT, self.DT))
        if self.Nmin is not None and n < self.Nmin:
            return self.tmax / self.Nmin
        if self.Nmax is not None and n > self.Nmax:
            return self.tmax / self.Nmax
        return float(self.DT)

    @property
    def duration(self) -> float:
        """Simulated time ``(N - 1) dt`` [s] (the code's last sample)."""
        return (self.n_samples - 1) * self.dt

    # ------------------------------------------------------------------ vehicle
    @property
    def mass(self) -> float:
        """``m = mb + ms + mp`` [kg] (as the code sums it)."""
        return self.mb + self.ms + self.mp

    @property
    def hover_rotor_speed(self) -> float:
        """``gamma_d = Omega_h = sqrt(m g / kf)`` [rad/s] (the code's nominal rotor speed)."""
        return math.sqrt(self.mass * self.g / self.kf)

    @property
    def drag_Kz(self) -> float:
        """``K_z = ktau (1/angvelz_ratio + 1)^2`` [N m s^2] (Bernardes2023 (33)); 1e6 when the ratio is 0, as coded."""
        return 1e6 if self.angvelz_ratio == 0 else self.ktau * (1.0 / self.angvelz_ratio + 1.0) ** 2

    def vehicle(self, name: str | None = None) -> Vehicle:
        """The CoM vehicle of this file (SPEC §2.1 three bodies -> CoM, gyro ``"reference-code"``).

        Parameters
        ----------
        name : str, optional
            Vehicle name (default ``"reference-yaml:<file stem>"``).

        Returns
        -------
        Vehicle
            Swashplateless, ``thrust_speed="relative"``, ``gyro="reference-code"`` (SPEC §7 item 1),
            drag :attr:`drag_Kz` ``diag(c, c, 1)``, ``alpha_max = alpha_lim_deg[1]``, rotor band
            ``rotvel_diff_lim``, thrust limits ``kf (band Omega_h)^2``, main-body origin at
            ``body_origin_z = Delta_m / m`` above the CoM.

        Raises
        ------
        InputError
            A vehicle rule (SPD inertia, ``0 < alpha_max < 90 deg``, ``lo < 1 < hi``), naming the keys.
        """
        if not 0 < self.alpha_lim_deg[1] < 90:
            raise InputError("alpha_lim_deg", list(self.alpha_lim_deg), "max must be in (0, 90) deg: it is the "
                             "vehicle's alpha_max (spinlin's swashplate model)", what=_WHAT)
        if not self.rotvel_diff_lim[0] < 1 < self.rotvel_diff_lim[1]:
            raise InputError("rotvel_diff_lim", list(self.rotvel_diff_lim), "must be [lo, hi] with lo < 1 < hi: it is "
                             "the vehicle's rotor_speed_band about Omega_h", what=_WHAT)
        tb = three_body_to_com(m_b=self.mb, m_s=self.ms, m_p=self.mp, h_P=self.hp, h_S=self.hs,
                               J_b=[self.Jbx, self.Jby, self.Jbz], J_s=[self.Jsx, self.Jsy, self.Jsz],
                               J_pd=(self.Jpx + self.Jpy) / 2, J_pz=self.Jpz)
        lo, hi = self.rotvel_diff_lim
        weight = tb["mass"] * GRAVITY
        c = self.angvelxy_coef
        label = f"reference YAML {Path(self.source).name or '(mapping)'}"
        src = {"mass": f"{label}: mb + ms + mp", "inertia": f"{label}: Jb*, Js*, mb, ms, mp, hs, hp via "
               "three_body_to_com", "r_P": f"{label}: (hp - z_c) e_z", "I_Pd": f"{label}: (Jpx + Jpy)/2",
               "I_Pz": f"{label}: Jpz", "k_f": f"{label}: kf", "kappa": f"{label}: ktau/kf",
               "K_d": f"{label}: ktau (1/angvelz_ratio + 1)^2 diag(angvelxy_coef, angvelxy_coef, 1)",
               "alpha_max": f"{label}: alpha_lim_deg[1]", "rotor_speed_band": f"{label}: rotvel_diff_lim",
               "f_min": f"{label}: kf (rotvel_diff_lim[0] Omega_h)^2", "f_max": f"{label}: kf (rotvel_diff_lim[1] "
               "Omega_h)^2", "gyro": "SPEC §7 item 1 (the reference code's rotor term)",
               "body_origin_z": f"{label}: Delta_m / m"}
        keys = {"inertia": "Jbx, Jby, Jbz, Jsx, Jsy, Jsz, mb, ms, mp, hs, hp", "alpha_max": "alpha_lim_deg",
                "rotor_speed_band": "rotvel_diff_lim", "f_max": "rotvel_diff_lim", "f_min": "rotvel_diff_lim",
                "K_d": "ktau, angvelz_ratio, angvelxy_coef", "kappa": "ktau, kf", "mass": "mb, ms, mp",
                "I_Pd": "Jpx, Jpy", "I_Pz": "Jpz", "r_P": "hp, hs, mb, ms, mp"}
        try:
            return Vehicle(name=name or f"reference-yaml:{Path(self.source).stem or 'mapping'}",
                           kind="swashplateless", mass=tb["mass"], inertia=tb["inertia"], r_P=tb["r_P"],
                           n_P=[0.0, 0.0, 1.0], I_Pd=tb["I_Pd"], I_Pz=tb["I_Pz"], k_f=self.kf,
                           kappa=self.ktau / self.kf, K_d=[c * self.drag_Kz, c * self.drag_Kz, self.drag_Kz],
                           drag_model="norm", tau_mot=0.0, f_min=lo * lo * weight, f_max=hi * hi * weight,
                           handedness="left", thrust_speed="relative", gyro="reference-code",
                           alpha_max=math.radians(self.alpha_lim_deg[1]), rotor_speed_band=[lo, hi],
                           body_origin_z=-tb["z_c"], sources=src)
        except VehicleValidationError as exc:
            raise InputError(keys.get(exc.field, exc.field), exc.value, f"gives vehicle field {exc.field!r}, which "
                             f"{exc.rule}", what=_WHAT) from None

    # ------------------------------------------------------------------ initial state and goals
    @property
    def initial_quaternion(self) -> np.ndarray:
        """``q0 = q_z(a) q_y(b) q_z(c)`` of ``init_orientation_zyz_deg`` (``q_B^E``, scalar first), shape (4,)."""
        a, b, c = np.radians(self.init_orientation_zyz_deg)
        qz = lambda t: np.array([math.cos(t / 2), 0.0, 0.0, math.sin(t / 2)])  # noqa: E731
        qy = np.array([math.cos(b / 2), 0.0, math.sin(b / 2), 0.0])
        return quat_mul(quat_mul(qz(a), qy), qz(c))

    def initial_state(self, vehicle: Vehicle) -> np.ndarray:
        """Initial 14-state ``(s^E, v^E, q, omega^B, f_P)`` of the run on ``vehicle`` (:meth:`vehicle`).

        The CoM starts at ``init_position + R(q0) (0, 0, -body_origin_z)`` (``init_position`` is the
        main-body origin), at rest, with ``omega^B = (0, 0, 0.3 angvelz_ratio Omega_h)``
        (:data:`INITIAL_SPIN_FRACTION`, hard-coded by the simulator) and ``f_P = m g``.
        """
        q0 = self.initial_quaternion
        s0 = np.asarray(self.init_position, dtype=float) - quat_to_rotmat(q0) @ [0.0, 0.0, vehicle.body_origin_z]
        w0 = [0.0, 0.0, INITIAL_SPIN_FRACTION * self.angvelz_ratio * self.hover_rotor_speed]
        return np.concatenate([s0, np.zeros(3), q0, w0, [vehicle.mass * GRAVITY]])

    def goal_directions(self) -> np.ndarray:
        """Goal thrust axes ``n_d = (sin a cos b, sin a sin b, cos a)``, shape (n_goals, 3)."""
        a = np.radians(np.array(self.alpha_deg, dtype=float))
        b = np.radians(np.array(self.beta_deg, dtype=float))
        return np.array([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)]).T

    def goal_starts(self) -> np.ndarray:
        """First sample of each goal: ``numpy.array_split(range(N), n_goals)``, shape (n_goals,)."""
        sizes = [len(p) for p in np.array_split(np.arange(self.n_samples), len(self.alpha_deg))]
        return np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)

    def impulse_samples(self) -> np.ndarray:
        """Samples of the ``number_impulses`` impulses, ``linspace(0, N - 1, n).astype(int)`` (may repeat)."""
        return np.linspace(0, self.n_samples - 1, self.number_impulses).astype(int)

    @property
    def noisy(self) -> bool:
        """Whether the file asks for any random noise (``noise_random``, impulses, ``noise_measures``)."""
        imp = self.number_impulses > 0 and any(v > 0 for v in self.noise_impulses)
        return imp or any(v > 0 for v in self.noise_random) or any(v > 0 for v in self.noise_measures)

    def notes(self) -> list[str]:
        """Keys whose value the simulator does not use as the file suggests (one sentence each)."""
        out = []
        if self.spin_percentage is not None and self.spin_percentage != INITIAL_SPIN_FRACTION:
            out.append(f"spin_percentage = {self.spin_percentage:g} is not read: the simulator starts at "
                       f"{INITIAL_SPIN_FRACTION:g} angvelz_ratio Omega_h (hard-coded)")
        for k in ("drag_linear", "rotvel_ratio"):
            v = getattr(self, k)
            if v is not None and v != (0 if k == "drag_linear" else 1):
                out.append(f"{k} = {v:g} is not read by the simulator")
        if self.number_impulses > 0 and any(v > 0 for v in self.noise_impulses):
            out.append(f"of number_impulses = {self.number_impulses} the one at sample 0 is never applied "
                       "(the loop starts at step 1)")
        if self.Nmin is not None and len(np.arange(0, self.tmax + self.DT, self.DT)) < self.Nmin:
            out.append(f"Nmin = {self.Nmin} applies: {self.n_samples} samples of dt = tmax/Nmin = {self.dt:g} s "
                       f"(the run ends at {self.duration:g} s)")
        elif self.Nmax is not None and len(np.arange(0, self.tmax + self.DT, self.DT)) > self.Nmax:
            out.append(f"Nmax = {self.Nmax} applies: {self.n_samples} samples of dt = tmax/Nmax = {self.dt:g} s")
        return out


#: Key -> (unit, meaning, read by the simulator) of the parameter files (the fields of :class:`ReferenceYaml`).
KEYS: dict[str, tuple[str, str, bool]] = {}


def _yaml_fields():
    return [f for f in dataclasses.fields(ReferenceYaml) if f.metadata.get("kind") != "internal"]


KEYS.update({f.name: (f.metadata["unit"], f.metadata["doc"], f.metadata["read"]) for f in _yaml_fields()})


def _number(name: str, value: Any, low, strict: bool, unit: str, where: str = "") -> float:
    """``value`` as a finite real number within ``low`` (InputError naming ``name`` otherwise)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        hint = ""
        if isinstance(value, str):
            try:
                float(value)
                hint = (" (PyYAML reads a number such as 1e-4 without a decimal point as a string: write 1.0e-4)")
            except ValueError:
                pass
        raise InputError(name, value, f"{where}must be a real number{hint}", what=_WHAT)
    if not math.isfinite(value):
        raise InputError(name, value, f"{where}must be finite", what=_WHAT)
    if low is not None and (value <= low if strict else value < low):
        raise InputError(name, value, f"{where}must be {'>' if strict else '>='} {low:g}{' ' + unit if unit else ''}",
                         what=_WHAT)
    return value


def _checked(f: dataclasses.Field, value: Any):
    """The YAML value of field ``f`` converted (lists -> tuples) after its rule (InputError naming the key)."""
    md, name = f.metadata, f.name
    kind, low, strict, unit = md["kind"], md["low"], md["strict"], md["unit"]
    if value is None and (not md["read"] or name in ("Nmin", "Nmax")):
        return None
    if kind == "real":
        return float(_number(name, value, low, strict, unit))
    if kind == "bool":
        if not isinstance(value, bool):
            raise InputError(name, value, "must be true or false", what=_WHAT)
        return value
    if kind == "count":
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            rule = f"must be an integer >= {low}" + (" or null" if name in ("Nmin", "Nmax") else "")
            if name == "order" and isinstance(value, int) and not isinstance(value, bool):
                rule += " (order 0 would be thesis kappa = -1, outside BernardesThesis (8.20))"
            raise InputError(name, value, rule, what=_WHAT)
        return value
    if kind == "goal":
        items = value if isinstance(value, (list, tuple)) else [value]
        if not items:
            raise InputError(name, value, "must be a number or a non-empty list of numbers", what=_WHAT)
        return tuple(float(_number(name, v, None, False, unit, where=f"entry {i}: ")) for i, v in enumerate(items))
    n = md["n"]  # kind == "list"
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise InputError(name, value, f"must be a list of {n} numbers{' [' + unit + ']' if unit else ''}", what=_WHAT)
    return tuple(float(_number(name, v, low, strict, unit, where=f"entry {i}: ")) for i, v in enumerate(value))


def _middle(q: np.ndarray) -> np.ndarray:
    """``(n + e_z)/|n + e_z|`` of ``q`` with the simulator's ``eps`` (NaN below it)."""
    n = quat_to_rotmat(q)[:, 2] + [0.0, 0.0, 1.0]
    norm = np.linalg.norm(n)
    return n / norm if norm > _EPS else np.full(3, np.nan)


def goal_m_bar(directions: np.ndarray) -> np.ndarray:
    """Goal middle normal vectors ``m_bar = (n_d + e_z)/|n_d + e_z|`` (Bernardes2023 (54)) of ``n_d`` (..., 3)."""
    s = np.asarray(directions, dtype=float) + [0.0, 0.0, 1.0]
    return s / np.linalg.norm(s, axis=-1, keepdims=True)


def reference_default_path():
    """Path of ``spinlin/data/reference_default.yaml``: ``default.yaml`` with ``DT = 1e-4`` s and ``tmax = 4`` s.

    That is the configuration of ``bernardes_code_tilt45.csv`` (``shared/reference/README.md``).
    """
    from importlib import resources

    return resources.files("spinlin").joinpath("data/reference_default.yaml")


def load_reference_yaml(path) -> ReferenceYaml:
    """Read and validate a parameter file of the reference simulator.

    Parameters
    ----------
    path : path-like
        YAML file (``yaml.safe_load``, as the simulator's ``yaml.SafeLoader``).

    Returns
    -------
    ReferenceYaml

    Raises
    ------
    OSError
        The file cannot be read (the message names it).
    InputError
        Not valid YAML (with the line), not a mapping, or any key rule of :class:`ReferenceYaml`.
    """
    import yaml

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise OSError(f"reference YAML {str(p)!r}: cannot read it ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise InputError("file", str(p), "is not UTF-8 text", what=_WHAT) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise InputError("file", str(p), f"is not valid YAML: {problem}{where}", what=_WHAT) from None
    return ReferenceYaml.from_mapping(data, source=str(p))
