"""Certified ROA of the nonlinear loop: LMI with a state box + sampled level certificate, and its validation.

:func:`certify_design` solves the LMI of :mod:`.lmi` with the state box of :func:`~.inputs.state_box`
and a decay margin ``eps`` (:func:`~.lmi.decay_margin`) for each candidate bound on the transverse rates,
checks each ellipsoid along the nonlinear loop (:func:`~.certificate.certify_level`, margin ``gamma``),
and keeps the candidate whose certified set is largest (geometric mean of its tilt, spin-rate error
and speed over their box bounds).  :func:`validate` flies seeded random starts inside the certified
set with the full nonlinear simulation (1 kHz LQR, real limits): issue #12 §3 requires that all recover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ...analysis.lqr import LQRDesign
from .certificate import ClosedLoopField, LevelCertificate, certify_level, sample_inside, set_sizes
from .empirical import ConvergenceCriterion, converges, state_to_deviation
from .inputs import (DEFAULT_SPEED, DEFAULT_SPIN_FRACTION, DEFAULT_TILT_DEG, InputBox, ROAInputError, input_box,
                     default_scales, state_box)
from .lmi import DECAY_FRACTION, EllipsoidROA, decay_margin, design_roa

__all__ = ["CertifiedROA", "certify_design", "validate", "RATE_CANDIDATES", "GAMMA_FRACTION"]

#: Candidate bounds on the transverse rates ``|dp|, |dq|`` [fraction of omega_bar] (None: no bound).
RATE_CANDIDATES = (None, 0.3, 0.15, 0.05)
#: Margin of the nonlinear certificate: ``gamma = GAMMA_FRACTION * eps`` (issue #12 §3: e.g. eps / 2).
GAMMA_FRACTION = 0.5
#: The shell search requires ``dV/dt <= -SEARCH_FACTOR gamma V`` (stricter than the claim: margin for the gaps).
SEARCH_FACTOR = 2.0
#: Verification: shrink ``c*`` by this factor while an independent sample violates the claim.
SHRINK = 0.9


@dataclass(frozen=True, eq=False)
class CertifiedROA:
    """The certified set ``{x^T P x <= c*}`` of the nonlinear loop and how it was chosen.

    Attributes
    ----------
    ellipsoid : EllipsoidROA
        LMI ellipsoid (state box, decay ``eps``) of the chosen candidate.
    certificate : LevelCertificate
        Its sampled nonlinear certificate (``c_star``).
    sizes : dict
        :func:`~.certificate.set_sizes` of ``{V <= c*}`` (tilt [deg], spin-rate error [.omega_bar], speed [m/s]).
    lmi_sizes : dict
        The same for the LMI ellipsoid ``{V <= 1}`` (linear loop only).
    eps, gamma : float
        LMI decay margin and certificate margin [1/s].
    candidates : list of dict
        Per candidate: ``rate_fraction``, ``c_star``, ``sizes``, ``score``, ``chosen``.
    verification : dict
        The independent check of the chosen candidate: ``n`` samples per round (half uniform in volume in
        ``{V <= c}``, half on ``V = c``), ``rounds`` (level and violations per round), ``c_search`` (the level
        of the shell search) and the final ``c_star``.
    bounds : dict
        ``tilt_deg``, ``spin_fraction``, ``speed`` of the state box.
    """

    ellipsoid: EllipsoidROA
    certificate: LevelCertificate
    sizes: dict
    lmi_sizes: dict
    eps: float
    gamma: float
    candidates: list = field(default_factory=list)
    bounds: dict = field(default_factory=dict)
    verification: dict = field(default_factory=dict)

    @property
    def c_star(self) -> float:
        """Certified level [-] (after the verification)."""
        return float(self.verification.get("c_star", self.certificate.c_star))

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {"lmi": self.ellipsoid.as_dict(), "certificate": self.certificate.as_dict(), "sizes": self.sizes,
                "lmi_sizes": self.lmi_sizes, "eps": self.eps, "gamma": self.gamma, "candidates": self.candidates,
                "bounds": self.bounds, "verification": self.verification, "c_star": self.c_star}


def _score(sizes: dict, bounds: dict) -> float:
    """Geometric mean of the certified tilt, spin-rate error and speed over their box bounds [-]."""
    r = (sizes["tilt_deg"] / bounds["tilt_deg"], sizes["spin_fraction"] / bounds["spin_fraction"],
         sizes["speed"] / bounds["speed"])
    return float(math.prod(r) ** (1.0 / 3.0))


def certify_design(design: LQRDesign, rng: np.random.Generator, *, box: InputBox | None = None,
                   scales: np.ndarray | None = None, tilt_deg: float = DEFAULT_TILT_DEG,
                   spin_fraction: float = DEFAULT_SPIN_FRACTION, speed: float = DEFAULT_SPEED,
                   rate_candidates: Sequence[float | None] = RATE_CANDIDATES, decay_fraction: float = DECAY_FRACTION,
                   gamma_fraction: float = GAMMA_FRACTION, n_shells: int = 30, n_per_shell: int = 1000,
                   refine: int = 4, n_verify: int = 20000) -> CertifiedROA:
    """LMI with state box and decay margin, certified along the nonlinear loop; the best candidate.

    Parameters
    ----------
    design : LQRDesign
        Continuous LQR.
    rng : numpy.random.Generator
        Source of the certificate's samples (one child stream per candidate).
    box : InputBox, optional
        Default :func:`~.inputs.input_box`.
    scales : ndarray, optional
        Default :func:`~.inputs.default_scales`.
    tilt_deg, spin_fraction, speed : float
        State-box bounds (:func:`~.inputs.state_box`) [deg], [.omega_bar], [m/s].
    rate_candidates : sequence of float or None
        Candidate bounds on ``|dp|, |dq|`` [.omega_bar].
    decay_fraction : float
        ``eps = decay_fraction * min |Re lambda(A - B K)|`` [-].
    gamma_fraction : float
        ``gamma = gamma_fraction * eps`` [-], > 0.
    n_shells, n_per_shell, refine : int
        As :func:`~.certificate.certify_level` (run with the stricter ``SEARCH_FACTOR * gamma``).
    n_verify : int
        Independent samples per verification round of the chosen candidate (claim ``dV/dt <= -gamma V``);
        while any violates, ``c* <- SHRINK c*`` (at most 40 rounds, then 0).

    Returns
    -------
    CertifiedROA
    """
    if not (np.isfinite(gamma_fraction) and gamma_fraction > 0):
        raise ROAInputError("gamma_fraction", gamma_fraction, "must be finite and > 0")
    if len(rate_candidates) == 0:
        raise ROAInputError("rate_candidates", rate_candidates, "need at least one candidate")
    model = design.model
    v = model.vehicle
    box = input_box(v, model.hover, model.inputs) if box is None else box
    scales = default_scales(model.states, model.hover.omega_bar, box.u_max) if scales is None else scales
    band = (model.hover.thrust - v.f_min, v.f_max - model.hover.thrust) if "f_P" in model.states else None
    eps = decay_margin(model.A, model.B, design.K, decay_fraction)
    gamma = gamma_fraction * eps
    fld = ClosedLoopField(design)
    bounds = {"tilt_deg": float(tilt_deg), "spin_fraction": float(spin_fraction), "speed": float(speed)}
    best, cands = None, []
    for rf, child in zip(rate_candidates, rng.spawn(len(rate_candidates))):
        sb = state_box(model.states, model.hover.omega_bar, tilt_deg=tilt_deg, spin_fraction=spin_fraction,
                       speed=speed, rate_fraction=rf, motor_band=band)
        E = design_roa(design, box=box, scales=scales, eps=eps, state_box=sb)
        cert = certify_level(E, fld, child, gamma=SEARCH_FACTOR * gamma, n_shells=n_shells, n_per_shell=n_per_shell,
                             refine=refine)
        sizes = set_sizes(E, cert.c_star, model.states, model.hover.omega_bar)
        sc = _score(sizes, bounds)
        cands.append({"rate_fraction": rf, "c_star": cert.c_star, "sizes": sizes, "score": sc,
                      "certified_decay": E.checks["certified_decay"]})
        if best is None or sc > best[0]:
            best = (sc, E, cert, sizes, len(cands) - 1)
    _, E, cert, sizes, ib = best
    for i, c in enumerate(cands):
        c["chosen"] = i == ib
    ver = _verify(E, fld, cert.c_star, gamma, n_verify, np.random.default_rng(rng.spawn(1)[0]))
    sizes = set_sizes(E, ver["c_star"], model.states, model.hover.omega_bar)
    return CertifiedROA(ellipsoid=E, certificate=cert, sizes=sizes,
                        lmi_sizes=set_sizes(E, 1.0, model.states, model.hover.omega_bar), eps=eps, gamma=gamma,
                        candidates=cands, bounds=bounds, verification=ver)


def _verify(E: EllipsoidROA, fld: ClosedLoopField, c: float, gamma: float, n: int, rng: np.random.Generator) -> dict:
    """Independent samples at level ``c`` (half inside, half on the shell); shrink ``c`` while any violates the claim."""
    from .certificate import deviation_rate, sample_shell, vdot_ratio

    rounds, c0 = [], c
    for _ in range(40):
        if not c > 0 or n < 1:
            break
        x = np.concatenate([sample_inside(E, c, n - n // 2, rng), sample_shell(E, c, n // 2, rng)])
        r = vdot_ratio(E, x, deviation_rate(fld, x))
        bad = int(np.sum(~(r <= -gamma)))
        rounds.append({"level": float(c), "n_violating": bad, "worst_ratio": float(np.nanmax(r))})
        if bad == 0:
            break
        c *= SHRINK
    else:
        c = 0.0
    return {"n": int(n), "rounds": rounds, "c_search": float(c0), "c_star": float(c), "shrink": SHRINK,
            "search_factor": SEARCH_FACTOR}


def validate(design: LQRDesign, E: EllipsoidROA, level: float, rng: np.random.Generator, *, n_inside: int,
             n_boundary: int, criterion: ConvergenceCriterion = ConvergenceCriterion(),
             boundary_shell: tuple[float, float] = (0.9, 1.0)) -> dict:
    """Fly seeded random starts inside ``{V <= level}`` with the nonlinear simulation (issue #12 §3).

    ``n_inside`` starts uniform in volume in the set and ``n_boundary`` in the shell
    ``V / level`` in ``boundary_shell`` (:func:`~.certificate.sample_inside`), one batch of
    :func:`~.empirical.converges` (RK4 1 ms, LQR at 1 kHz with zero-order hold, real actuator limits).

    Parameters
    ----------
    design : LQRDesign
    E : EllipsoidROA
    level : float
        ``c*`` [-], > 0.
    rng : numpy.random.Generator
    n_inside, n_boundary : int
    criterion : ConvergenceCriterion
    boundary_shell : (float, float)

    Returns
    -------
    dict
        ``x0`` (N, n), ``group`` ('inside' / 'boundary'), ``ok`` (N,) bool, ``V0`` (N,) ``V(x0)/level``,
        ``max_V_ratio`` (N,) ``max_t V(x(t)) / V(x0)`` over the recorded states, ``n``, ``successes``.
    """
    from ..stats import proportion

    if not level > 0:
        raise ROAInputError("level", level, "must be > 0 (nothing certified)")
    x0 = np.concatenate([sample_inside(E, level, n_inside, rng),
                         sample_inside(E, level, n_boundary, rng, shell=boundary_shell)])
    group = ["inside"] * n_inside + ["boundary"] * n_boundary
    ok, (res, xcl) = converges(design, x0, E.scales, criterion, return_result=True)
    V = E.value(np.nan_to_num(state_to_deviation(design.model, xcl), nan=np.inf))
    V0 = E.value(x0)
    with np.errstate(invalid="ignore"):
        ratio = np.max(np.where(np.isfinite(V), V, np.inf), axis=1) / V0
    est = proportion(ok)
    return {"x0": x0, "group": group, "ok": ok, "V0": V0 / level, "max_V_ratio": ratio, "n": int(ok.size),
            "successes": int(ok.sum()), "fraction": est.value, "wilson95": [est.low, est.high]}
