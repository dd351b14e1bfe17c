"""Disk stability margins at the plant input of the discrete LQR loops (Zhang2019 (46)-(49)).

Three loops, all broken at the plant input ``u`` (the thrust command ``f_com`` / ``f_P`` of a
fixed-axis vehicle, the thrust vector ``F^C`` of a swashplateless one) of the ZOH design model:

``state_feedback``
    LQR on the full, exactly measured state: ``L(z) = K (zI - A_d)^-1 B_d``.
``lqg``
    LQR + the steady-state current-estimate Kalman filter (47)-(49) designed for ``noise``
    (process noise: the actuator noise through ``B_d`` only).  With ``y = C_d x`` the filter is
    ``x_hat[k] = M x_hat[k-1] + K_f y[k]``, ``M = (I - K_f C_d)(A_d - B_d K)`` (the commanded ``u``
    of the controller's own copy enters the predictor), ``u = -K x_hat``; so the compensator is
    ``u = -G(z) y`` with ``G = ss(M, M K_f, K, K K_f)`` (``z (zI - M)^-1 = I + M (zI - M)^-1``) and
    ``L(z) = G(z) C_d (zI - A_d)^-1 B_d``.  Its closed-loop poles are those of (53),
    ``spec(A_d - B_d K) u spec((I - K_f C_d) A_d)`` (separation).
``lqg_process_noise``
    The same with a filter designed for extra process noise ``Q_w`` on every state (given only
    when ``process_noise`` is): a filter that trusts the model less.  Loop transfer recovery
    (Doyle & Stein 1979: the margins tend to the state-feedback ones as ``q -> inf``) holds for the
    fictitious input noise ``Q_w = q^2 B_d B_d^T`` (checked for the monospinner and bernardes2023);
    noise on every state, ``Q_w = q^2 I``, recovers the monospinner's loop but not bernardes2023's
    ``F_z^C`` channel (margin 0.84 against 1.15), see ``tests/test_margins.py``.

Loops of the robustness study (issue #11 §2) and what covers them.  Loop (a), "LQR on noisy
measured states" (``u = -K (x + v)``), has the loop transfer of ``state_feedback``: the measurement
noise ``v`` enters the loop as an exogenous input and does not change ``L(z)`` (nor ``S``), so the
margins are those of the noise-free state feedback.  A loop whose filter runs at another rate than
the controller (a multi-rate filter with a period of several control steps) is periodically
time-varying: its loop "transfer function" is not an LTI ``L(z)`` and the disk margins of this
module do not apply to it; it is not covered here.

Margins.  The disk margin of ``control.disk_margins`` (python-control >= 0.10.1; for a single
loop without slycot ``alpha(w) = 1 / |S + (sigma - 1)/2|``) on a log grid of frequencies up to
the Nyquist frequency ``pi / dt``, the minimum refined by a bounded scalar search between the
neighbouring grid points.  ``L(e^{j w dt})`` is evaluated on the whole grid by one batched solve
(:func:`loop_response`, no python call per frequency) and ``alpha(w)`` from it; the margins equal
those of python-control's per-frequency evaluation and ``control.disk_margins`` to about 1e-13
relative (``tests/test_margins.py``).  The disk margin ``alpha`` with skew ``sigma`` is
``1 / max_w |S + (sigma - 1)/2|``, ``S = (1 + L)^-1``; it guarantees stability for every
simultaneous gain and phase change of the loop inside the disk through ``[gamma_min, gamma_max]``
(the gain margin interval reported).  ``skew = 0`` (python-control's default, the balanced disk)
is symmetric in ``log`` gain; ``skew = 1`` is the disk of ``|S|`` (``alpha = 1 / max|S|``), the one
of the classical LQR result: a continuous single-input LQR has ``|S(jw)| <= 1`` (Kalman's
inequality), i.e. gain margin ``[1/2, inf)`` and phase margin ``>= 60 deg`` (Safonov & Athans 1977).
The phase margin is that of the disk, ``arccos((1 + gamma_min gamma_max) / (gamma_min + gamma_max))``
(``arccos(gamma_min)`` when ``gamma_max = inf``; python-control 0.10.2 returns 90 deg there
whatever the skew, which is right only for ``gamma_min = 0``).

Multi-input vehicles (the swashplateless thrust vector, 3 inputs): the MIMO disk margin of
python-control needs slycot (``ab13md``), which spinlin does not require.  The margins are given
loop-at-a-time: for input channel ``i`` the loop is broken at channel ``i`` only, the other
channels closed, ``l_i = e_i^T L (I + P_o L)^-1 e_i`` with ``P_o = I - e_i e_i^T``.  Loop-at-a-time
margins can overstate the robustness against simultaneous perturbations of several channels.
"""

from __future__ import annotations

import contextlib
import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from ..errors import InputError
from ..model.noise import NoiseModel
from ..model.vehicle import Vehicle
from .estimation import kalman_gain, measured_states, process_covariance
from .hover import HoverSolution
from .lqr import design_lqr
from .saturation import checked_design_model

__all__ = ["LOOPS", "LoopMargins", "MarginsResult", "channel_loop", "disk_margin", "loop_margins", "loop_response", "loop_transfers"]

#: SPEC §5 noise, the default design noise of the filters.
DEFAULT_NOISE = NoiseModel()

#: Names of the loops of :func:`loop_transfers`, in order.
LOOPS = ("state_feedback", "lqg", "lqg_process_noise")


@dataclass(frozen=True, eq=False)
class LoopMargins:
    """Disk margin of one single-input loop.

    Attributes
    ----------
    loop : str
        One of :data:`LOOPS`.
    channel : str
        The input broken (``model.inputs`` name).
    skew : float
        Skew ``sigma`` of the disk [-].
    alpha : float
        Disk margin [-] (0 when the nominal closed loop is unstable).
    gain_margin : tuple of float
        ``(gamma_min, gamma_max)``: loop-gain factors [-] tolerated (with any phase inside the disk).
    phase_margin_deg : float
        Phase margin of the disk [deg].
    omega : float
        Frequency of the smallest margin [rad/s].
    peak_sensitivity : float
        ``max |S|`` over the grid and the refinement [-].
    omega_peak : float
        Its frequency [rad/s].
    stable : bool
        Nominal closed loop stable (spectral radius < 1).
    frequencies, alpha_curve, sensitivity : ndarray
        The grid [rad/s], ``alpha(w) = 1 / |S + (skew - 1)/2|`` (that of ``control.disk_margins``) [-]
        and ``|S(e^{jw dt})|`` [-].
    """

    loop: str
    channel: str
    skew: float
    alpha: float
    gain_margin: tuple[float, float]
    phase_margin_deg: float
    omega: float
    peak_sensitivity: float
    omega_peak: float
    stable: bool
    frequencies: np.ndarray = field(repr=False)
    alpha_curve: np.ndarray = field(repr=False)
    sensitivity: np.ndarray = field(repr=False)

    @property
    def gain_margin_db(self) -> tuple[float, float]:
        """``gain_margin`` in dB (``20 log10``)."""
        return tuple(20 * math.log10(g) if g > 0 else -math.inf for g in self.gain_margin)

    def as_dict(self) -> dict:
        """JSON-ready scalars (``None`` for an infinite upper gain margin)."""
        g_lo, g_hi = self.gain_margin
        return {"loop": self.loop, "channel": self.channel, "skew": self.skew, "alpha": self.alpha,
                "gain_margin": [g_lo, g_hi if math.isfinite(g_hi) else None],
                "phase_margin_deg": self.phase_margin_deg, "omega": self.omega,
                "peak_sensitivity": self.peak_sensitivity, "omega_peak": self.omega_peak, "stable": self.stable}


@dataclass(frozen=True, eq=False)
class MarginsResult:
    """Margins of the loops of :func:`loop_margins`.

    Attributes
    ----------
    vehicle_name : str
    dt : float
        Sample time [s].
    noise : NoiseModel
        Noise the Kalman filters were designed for.
    process_noise : ndarray (n, n) or None
        ``Q_w`` of the ``lqg_process_noise`` loop [state units^2 per step].
    loops : dict
        ``{name: (LoopMargins, ...)}``, one per input channel, for the names of :data:`LOOPS` computed.
    """

    vehicle_name: str
    dt: float
    noise: NoiseModel
    process_noise: np.ndarray | None = field(repr=False)
    loops: dict

    def __getitem__(self, name: str) -> tuple[LoopMargins, ...]:
        return self.loops[name]

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        return {"vehicle": self.vehicle_name, "dt": self.dt, "noise": self.noise.as_dict(),
                "process_noise": None if self.process_noise is None else self.process_noise.tolist(),
                "loops": {k: [m.as_dict() for m in v] for k, v in self.loops.items()}}


def _observer_compensator(A, B, C, K, K_f, dt):
    import control

    M = (np.eye(A.shape[0]) - K_f @ C) @ (A - B @ K)
    return control.ss(M, M @ K_f, K, K @ K_f, dt)


def loop_transfers(vehicle: Vehicle, hover: HoverSolution | None = None, dt: float = 1e-3,
                   noise: NoiseModel = DEFAULT_NOISE, process_noise=None, *, Q=None, R=None) -> dict:
    """Discrete loop transfers ``L(z)`` at the plant input (``m x m`` ``control.StateSpace``, ``dt`` set).

    Parameters
    ----------
    vehicle : Vehicle
    hover : HoverSolution, optional
        Solved here when None.
    dt : float
        Sample time [s] (ZOH, Zhang2019 (46)).
    noise : NoiseModel
        Noise the Kalman filter (49) is designed for (within
        :func:`~spinlin.analysis.saturation.noise_bounds`).
    process_noise : float, array_like (n,) or (n, n), optional
        ``Q_w`` of the third filter (:func:`~spinlin.analysis.estimation.process_covariance`: per-step
        sigmas in state units, or the covariance).  None: no third loop.
    Q, R : ndarray, optional
        LQR weights (default Zhang2019 Sec. 4).

    Returns
    -------
    dict
        ``{name: L}`` for the names of :data:`LOOPS` (the last only with ``process_noise``), and
        ``"model"``: the discrete design model, ``"K"``, ``"K_f"`` (and ``"K_f_process_noise"``).

    Raises
    ------
    InputError
        Naming ``vehicle``, ``noise``, ``hover``, ``dt``, a sigma, ``process_noise`` or ``Q`` / ``R``.
    """
    import control  # deferred: python-control imports matplotlib at import time

    hover, model_d = checked_design_model(vehicle, noise, dt, hover)
    Q_w = process_covariance(process_noise, model_d)
    K = design_lqr(model_d, Q, R).K
    A, B = model_d.A, model_d.B
    meas = measured_states(model_d)
    sig = np.array([noise.sigma_of(s) for s in meas])
    m = B.shape[1]
    out = {"model": model_d, "K": K,
           "state_feedback": control.ss(A, B, K, np.zeros((m, m)), dt)}
    plant_y = None
    for name, qw in (("lqg", None), ("lqg_process_noise", Q_w)):
        if name == "lqg_process_noise" and Q_w is None:
            continue
        K_f, C, _ = kalman_gain(model_d, sig, noise.sigma_actuator, meas, process_cov=qw)
        plant_y = control.ss(A, B, C, np.zeros((C.shape[0], m)), dt) if plant_y is None else plant_y
        out["K_f" if qw is None else "K_f_process_noise"] = K_f
        out[name] = control.series(plant_y, _observer_compensator(A, B, C, K, K_f, dt))
    return out


def channel_loop(L, i: int):
    """Single-input loop at input channel ``i`` with the other channels closed (loop-at-a-time).

    Parameters
    ----------
    L : control.StateSpace (m x m)
        Loop transfer at the plant input (negative feedback, ``S = (I + L)^-1``).
    i : int
        Channel index, ``0 <= i < m``.

    Returns
    -------
    control.StateSpace (1 x 1)
        ``e_i^T L (I + P_o L)^-1 e_i``, ``P_o = I - e_i e_i^T``; ``L`` itself when ``m = 1``.
    """
    import control

    m = L.ninputs
    if isinstance(i, (bool, np.bool_)) or not isinstance(i, numbers.Integral) or not 0 <= i < m:
        raise InputError("i", i, f"channel index must be an integer in [0, {m})")
    if m == 1:
        return L
    P_o = np.eye(m)
    P_o[i, i] = 0.0
    Lc = control.feedback(L, control.ss([], [], [], P_o, L.dt), sign=-1)
    return control.ss(Lc.A, Lc.B[:, [i]], Lc.C[[i], :], Lc.D[[i]][:, [i]], L.dt)


def loop_response(L, z) -> np.ndarray:
    """``L(z) = C (zI - A)^-1 B + D`` of a 1 x 1 ``control.StateSpace`` at the points ``z``, one batched solve.

    The arithmetic of python-control's own evaluation (``StateSpace.__call__`` / ``frequency_response``
    without slycot: ``solve(z I - A, B)`` frequency by frequency, in a python loop that also retries
    the slycot import at every call); here numpy's stacked ``solve`` does all frequencies in one call
    (hand-written because python-control has no vectorised evaluation without slycot).  Where
    ``z I - A`` is singular (``z`` a pole) the value is ``inf`` (python-control: ``inf + nan j``).

    Parameters
    ----------
    L : control.StateSpace (1 x 1)
    z : array_like of complex, 1-D
        Points of the complex plane (``e^{j w dt}`` for a discrete loop) [-].

    Returns
    -------
    ndarray of complex, shape ``z.shape``
    """
    z = np.atleast_1d(np.asarray(z, dtype=complex))
    A, B, C, D = (np.asarray(M, dtype=float) for M in (L.A, L.B, L.C, L.D))
    n = A.shape[0]
    if n == 0:
        return np.full(z.shape, complex(D[0, 0]))
    M = z[:, None, None] * np.eye(n) - A
    try:
        return (C @ np.linalg.solve(M, np.broadcast_to(B, (len(z), n, 1))))[:, 0, 0] + D[0, 0]
    except np.linalg.LinAlgError:  # some z is a pole: point by point, inf there
        out = np.full(z.shape, complex(np.inf))
        for k in range(len(z)):
            with contextlib.suppress(np.linalg.LinAlgError):
                out[k] = (C @ np.linalg.solve(M[k], B))[0, 0] + D[0, 0]
        return out


def _disk(alpha: float, skew: float) -> tuple[float, float, float]:
    """``(gamma_min, gamma_max, phase margin [deg])`` of the disk ``alpha`` with ``skew``."""
    a = 0.5 * alpha
    g_min = (1 - a * (1 - skew)) / (1 + a * (1 + skew))
    den = 1 - a * (1 + skew)
    g_max = (1 + a * (1 - skew)) / den if den > 0 else math.inf
    g_min = max(g_min, 0.0)
    c = g_min if math.isinf(g_max) else (1 + g_min * g_max) / (g_min + g_max)
    return float(g_min), float(g_max), math.degrees(math.acos(min(max(c, -1.0), 1.0)))


def disk_margin(L, *, loop: str = "", channel: str = "", skew: float = 0.0, n_freq: int = 1000,
                omega_min: float = 1e-3) -> LoopMargins:
    """Disk margin of a discrete single-input loop (that of ``control.disk_margins``, refined).

    Parameters
    ----------
    L : control.StateSpace (1 x 1)
        Discrete loop transfer (``L.dt`` > 0 [s]).
    loop, channel : str
        Labels stored in the result.
    skew : float
        Disk skew ``sigma`` in ``[-1, 1]`` [-] (0: balanced; 1: the ``|S|`` disk).
    n_freq : int
        Log-spaced grid points from ``omega_min`` to the Nyquist frequency ``pi / dt``, >= 10.
    omega_min : float
        Lowest frequency [rad/s], in ``(0, pi / dt)``.

    Returns
    -------
    LoopMargins
        ``alpha = 0`` (gain margin ``(1, 1)``, phase margin 0) when the nominal closed loop
        ``feedback(L, 1)`` is unstable.  The minimum is searched on the grid and refined between the
        neighbours of the grid's worst point only: a peak narrower than the grid spacing elsewhere
        (about 1 % of the frequency for ``n_freq = 1000``) can be missed.

    Raises
    ------
    InputError
        Naming ``L``, ``skew``, ``n_freq`` or ``omega_min``.
    """
    import control

    if not (isinstance(L, control.StateSpace) and L.ninputs == 1 and L.noutputs == 1 and L.dt not in (None, 0, True)):
        raise InputError("L", type(L).__name__, "must be a 1 x 1 discrete control.StateSpace with dt > 0")
    if isinstance(skew, (bool, np.bool_)) or not isinstance(skew, numbers.Real) or not -1.0 <= skew <= 1.0:
        raise InputError("skew", skew, "must be a number in [-1, 1]")
    if isinstance(n_freq, (bool, np.bool_)) or not isinstance(n_freq, numbers.Integral) or n_freq < 10:
        raise InputError("n_freq", n_freq, "must be an integer >= 10")
    w_nyq = math.pi / float(L.dt)
    if not (isinstance(omega_min, numbers.Real) and 0 < omega_min < w_nyq):
        raise InputError("omega_min", omega_min, f"must lie in (0, pi/dt = {w_nyq:.6g}) rad/s")
    w = np.minimum(np.logspace(math.log10(omega_min), math.log10(w_nyq), int(n_freq)), w_nyq)
    Sw = 1.0 / (1.0 + loop_response(L, np.exp(1j * w * float(L.dt))))
    # control.disk_margins(L, w, skew, returnall=True)[0] of a SISO loop without slycot, from the same L(z)
    alpha_w = 1.0 / np.abs(Sw + 0.5 * (float(skew) - 1.0))
    rho = max(abs(np.linalg.eigvals(control.feedback(L, 1).A)), default=0.0)
    stable = bool(rho < 1.0)

    def st(logw):  # S at w = 10**logw
        wk = min(10.0 ** logw, w_nyq)  # (10**log10(w) may round above pi/dt)
        return complex(1.0 / (1.0 + loop_response(L, np.array([np.exp(1j * wk * float(L.dt))]))[0]))

    def refine(vals, f):
        k = int(np.argmax(vals))
        lo, hi = math.log10(w[max(k - 1, 0)]), math.log10(w[min(k + 1, len(w) - 1)])
        r = scipy.optimize.minimize_scalar(lambda t: -f(t), bounds=(lo, hi), method="bounded",
                                           options={"xatol": 1e-10})
        return (-r.fun, min(10.0 ** r.x, w_nyq)) if -r.fun > vals[k] else (vals[k], w[k])

    st_peak, w_alpha = refine(1.0 / alpha_w, lambda t: abs(st(t) + 0.5 * (skew - 1)))
    s_peak, w_peak = refine(np.abs(Sw), lambda t: abs(st(t)))
    alpha = 1.0 / st_peak if stable else 0.0
    g_min, g_max, pm = _disk(alpha, float(skew))
    return LoopMargins(loop=loop, channel=channel, skew=float(skew), alpha=float(alpha), gain_margin=(g_min, g_max),
                       phase_margin_deg=pm, omega=float(w_alpha), peak_sensitivity=float(s_peak),
                       omega_peak=float(w_peak), stable=stable, frequencies=w, alpha_curve=alpha_w,
                       sensitivity=np.abs(Sw))


def loop_margins(vehicle: Vehicle, hover: HoverSolution | None = None, dt: float = 1e-3,
                 noise: NoiseModel = DEFAULT_NOISE, process_noise=None, *, skew: float = 0.0,
                 n_freq: int = 1000, Q=None, R=None) -> MarginsResult:
    """Disk margins at the plant input: LQR state feedback, LQR + Kalman, LQR + Kalman with ``Q_w``.

    Parameters
    ----------
    vehicle : Vehicle
    hover : HoverSolution, optional
    dt : float
        Sample time [s].
    noise : NoiseModel
        Noise the Kalman filters are designed for.
    process_noise : float, array_like (n,) or (n, n), optional
        ``Q_w`` of the third loop (per-step sigmas in state units, or the covariance); None: two loops.
    skew : float
        Disk skew in ``[-1, 1]`` [-] (:func:`disk_margin`).
    n_freq : int
        Grid points up to ``pi / dt``.
    Q, R : ndarray, optional
        LQR weights.

    Returns
    -------
    MarginsResult
        One :class:`LoopMargins` per loop and input channel (loop-at-a-time for several inputs,
        see the module docstring).

    Raises
    ------
    InputError
        From :func:`loop_transfers` and :func:`disk_margin`.
    """
    tf = loop_transfers(vehicle, hover, dt, noise, process_noise, Q=Q, R=R)
    inputs = tf["model"].inputs
    loops = {name: tuple(disk_margin(channel_loop(tf[name], i), loop=name, channel=inputs[i], skew=skew,
                                     n_freq=n_freq) for i in range(len(inputs)))
             for name in LOOPS if name in tf}
    return MarginsResult(vehicle_name=vehicle.name, dt=float(dt), noise=noise,
                         process_noise=process_covariance(process_noise, tf["model"]), loops=loops)
