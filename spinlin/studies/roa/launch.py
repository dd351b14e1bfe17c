"""Helpers of the hand-launch study (Zhang2019 Sec. 7.2): launch states and the saturated linear loop.

:func:`hand_launch_deviation` builds the model deviations of tilted, spinning launches;
:func:`simulate_saturated_linear` is a fixed-step RK4 of ``x' = A x + B sat(-K x)`` for a batch
(settling times and Wilson intervals come from :func:`spinlin.studies.benchmark.settling_time`
and :func:`spinlin.studies.stats.proportion`).
"""

from __future__ import annotations

import numpy as np

from ...analysis.linearize import LinearModel
from .inputs import ROAInputError

__all__ = ["hand_launch_deviation", "simulate_saturated_linear", "launch_study", "LAUNCH_LOOPS", "MC_LOOPS"]


def hand_launch_deviation(model: LinearModel, roll: np.ndarray, pitch: np.ndarray, spin_factor: np.ndarray,
                          velocity: np.ndarray | None = None) -> np.ndarray:
    """Model deviations of hand launches: tilted by ``(roll, pitch)``, spinning at
    ``spin_factor * omega_bar`` about the hover axis, optionally with a velocity (Zhang2019 Sec. 7.2).

    Parameters
    ----------
    model : LinearModel
        The LQR model (states named as Zhang2019 (32)/(58)).
    roll, pitch : array_like, shape (N,)
        ``delta phi``, ``delta theta`` [rad].
    spin_factor : array_like, shape (N,)
        Angular velocity ``= spin_factor * omega_bar_B`` [-], i.e. ``delta r = (spin_factor - 1) omega_bar``.
    velocity : array_like, shape (N, 3), optional
        Velocity deviation ``delta v^C`` [m/s] (at ``t = 0`` C is horizontal: x, y are horizontal).

    Returns
    -------
    ndarray, shape (N, n)
        SI units; other states zero (motor at hover thrust, at the hover position).
    """
    roll, pitch, k = np.broadcast_arrays(np.atleast_1d(np.asarray(roll, float)), np.atleast_1d(np.asarray(pitch, float)),
                                         np.atleast_1d(np.asarray(spin_factor, float)))
    x = np.zeros((roll.shape[0], model.n_states))
    x[:, model.index("phi")] = roll
    x[:, model.index("theta")] = pitch
    x[:, model.index("r")] = (k - 1.0) * model.hover.omega_bar
    if velocity is not None:
        v = np.broadcast_to(np.asarray(velocity, float), (roll.shape[0], 3))
        for i, name in enumerate(("v_x", "v_y", "v_z")):
            x[:, model.index(name)] = v[:, i]
    return x


def simulate_saturated_linear(A: np.ndarray, B: np.ndarray, K: np.ndarray, u_max: np.ndarray, x0: np.ndarray,
                              duration: float, dt: float = 1e-3, record_every: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Fixed-step RK4 of ``x' = A x + B sat(-K x)`` for a batch of initial states (numpy).

    Parameters
    ----------
    A, B, K : ndarray
        As :func:`lmi_roa` (SI units).
    u_max : ndarray, shape (m,)
        [N].
    x0 : ndarray, shape (N, n)
        Initial deviations.
    duration, dt : float
        [s].
    record_every : int
        Record every this many steps.

    Returns
    -------
    t : ndarray, shape (T,)
        [s].
    X : ndarray, shape (N, T, n)
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    K = np.asarray(K, float).reshape(B.shape[1], A.shape[0])
    u_max = np.atleast_1d(np.asarray(u_max, float))
    x = np.array(x0, dtype=float, ndmin=2)
    if x.shape[1] != A.shape[0]:
        raise ROAInputError("x0", x.shape, f"must have shape (N, {A.shape[0]})")
    if not (duration > 0 and dt > 0):
        raise ROAInputError("duration", (duration, dt), "duration and dt must be > 0 s")

    def f(xx):
        u = np.clip(-xx @ K.T, -u_max, u_max)
        return xx @ A.T + u @ B.T

    n_steps = int(round(duration / dt))
    rec = [x.copy()]
    for k in range(1, n_steps + 1):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if k % record_every == 0:
            rec.append(x.copy())
    t = np.arange(len(rec)) * record_every * dt
    return t, np.stack(rec, axis=1)


#: Loops of the hand launch (keys of :data:`spinlin.studies.experiment_flights.LAUNCH_LOOPS`): state feedback,
#: the filter of loop (c) of the Fig. 7 study (Q_w = DEFAULT_PROCESS_NOISE^2 I) and the paper's filter (46)-(50).
LAUNCH_LOOPS = ("state_feedback", "lqr_kalman_qw", "lqr_kalman")
#: Loops of the launch Monte Carlo.
MC_LOOPS = ("state_feedback", "lqr_kalman_qw")


def _corner_diagnostics(res, member: int, vehicle, z0: float, t_launch: float) -> dict:
    """Saturation and height loss of one launch run (fixed-axis vehicle)."""
    z = res.position[member, :, 2]
    fin = np.isfinite(z)
    cmd = res.cmd[member, fin, 0]
    n_ctrl = max(1, int(round(min(res.t_end[member], t_launch) / 1e-3)))
    return {"saturated_fraction": float(min(1.0, res.saturation_count[member] / n_ctrl)),
            "at_f_max_fraction": float(np.mean(cmd >= vehicle.f_max)),
            "at_f_min_fraction": float(np.mean(cmd <= vehicle.f_min)),
            "height_lost": float(z0 - np.min(z[fin])), "mean_thrust": float(np.mean(res.motor_force[member, fin]))}


def launch_study(design, E, level: float, *, duration: float, n_mc: int, seed: int,
                 loops: tuple = LAUNCH_LOOPS, mc_loops: tuple = MC_LOOPS, spin: float = 0.30,
                 tilt_deg: float = 20.0) -> dict:
    """Hand launch of Zhang2019 Sec. 7.2 with state feedback and with the filter loops (numbers for the report).

    Flies the 8 corners ``(1 +- spin, +-tilt, +-tilt)`` with every loop of ``loops`` and a Monte Carlo
    (set A: roll, pitch ``= +-tilt`` with random signs, ``k ~ U[1 - spin, 1 + spin]``; set B: roll, pitch
    ``~ U[-tilt, tilt]``) with ``mc_loops``, all through
    :func:`spinlin.studies.experiment_flights.fly_hand_launches` (discrete LQR at 1 kHz, SPEC §5 noise,
    nominal plant, no exit radius within 10 km), and the corners' distance from the certified set.

    Parameters
    ----------
    design : LQRDesign
        The continuous design of the certificate (its model gives the deviation of the corners).
    E : EllipsoidROA
        Certified ellipsoid, set ``{V <= level}``.
    level : float
        ``c*`` [-].
    duration : float
        [s].
    n_mc : int
        Launches per Monte Carlo set.
    seed : int
        Seed of the draws and of the noise (SeedSequence children).
    loops, mc_loops : tuple of str
    spin, tilt_deg : float
        Launch magnitudes [-], [deg].

    Returns
    -------
    dict
        ``corners`` (list of (k, roll, pitch)), ``loops``, ``recovery`` (loop -> list of dicts:
        :func:`~spinlin.studies.experiment_flights.recovery` plus saturation fraction, fractions of the
        recorded commands at ``f_max`` / ``f_min``, height lost [m], mean thrust [N]), ``t``,
        ``tilt_deg`` (loop -> (8, T)), ``n_Pz0`` (vertical component of the thrust axis at the throw),
        ``V_over_c`` (corners' ``V / c*``), ``mc`` (set -> draws and per loop ``ok``, ``successes``,
        ``wilson95``), ``vehicle`` numbers (``m g``, ``f_max``, ``f_bar``).
    """
    from ...model.attitude import spin_axis_tilt
    from ...model.rotations import quat_to_rotmat
    from ...model.vehicle import GRAVITY
    from .. import experiment_flights as fl
    from ..stats import proportion

    model = design.model
    v = model.vehicle
    ss = np.random.SeedSequence(seed)
    s_draw, s_noise, s_mc = ss.spawn(3)
    sc = fl.HandLaunchScenario(duration=duration, spin_factor=1 - spin, roll_deg=tilt_deg, pitch_deg=tilt_deg)
    corners = [(1 + a * spin, b * tilt_deg, c * tilt_deg) for a in (1, -1) for b in (1, -1) for c in (1, -1)]
    noise_seed = int(s_noise.generate_state(1)[0])
    run = fl.fly_hand_launches(v, v, sc, launches=corners, loops=loops, seed=noise_seed, exit_radius=1e4)
    res, L = run["result"], len(corners)
    rec = {}
    for i, loop in enumerate(loops):
        rec[loop] = [{**run["recovery"][loop][j], **_corner_diagnostics(res, i * L + j, v, sc.z0, duration)}
                     for j in range(L)]
    hp = run["plant_hover"]
    tilt = {loop: np.degrees(spin_axis_tilt(hp.n_a_B, res.quaternion[i * L:(i + 1) * L])) for i, loop in enumerate(loops)}
    q0 = res.quaternion[:L, 0]
    n_Pz0 = np.einsum("nij,j->ni", quat_to_rotmat(q0), np.asarray(v.n_P, float))[:, 2]
    xc = hand_launch_deviation(model, np.radians([c[1] for c in corners]), np.radians([c[2] for c in corners]),
                               [c[0] for c in corners])
    rng = np.random.default_rng(s_draw)
    draws = {"A": (rng.uniform(1 - spin, 1 + spin, n_mc), tilt_deg * rng.choice([-1.0, 1.0], n_mc),
                   tilt_deg * rng.choice([-1.0, 1.0], n_mc)),
             "B": (rng.uniform(1 - spin, 1 + spin, n_mc), rng.uniform(-tilt_deg, tilt_deg, n_mc),
                   rng.uniform(-tilt_deg, tilt_deg, n_mc))}
    launches = [tuple(map(float, t)) for s in ("A", "B") for t in zip(*draws[s])]
    mc_run = fl.fly_hand_launches(v, v, sc, launches=launches, loops=mc_loops, seed=int(s_mc.generate_state(1)[0]),
                                  exit_radius=1e4)
    mc = {}
    for si, s in enumerate(("A", "B")):
        k, r, p = draws[s]
        mc[s] = {"spin_factor": k, "roll_deg": r, "pitch_deg": p, "loops": {}}
        for li, loop in enumerate(mc_loops):
            ok = np.array([mc_run["recovery"][loop][si * n_mc + j]["recovered"] for j in range(n_mc)])
            est = proportion(ok)
            mc[s]["loops"][loop] = {"ok": ok, "successes": int(ok.sum()), "n": n_mc, "fraction": est.value,
                                    "wilson95": [est.low, est.high],
                                    "fraction_k_ge_1": float(np.mean(ok[k >= 1])) if np.any(k >= 1) else None,
                                    "fraction_k_lt_1": float(np.mean(ok[k < 1])) if np.any(k < 1) else None}
    return {"corners": corners, "loops": tuple(loops), "mc_loops": tuple(mc_loops), "recovery": rec, "t": res.t,
            "tilt_deg": tilt, "n_Pz0": n_Pz0, "V_over_c": E.value(xc) / level, "mc": mc, "scenario": sc,
            "vehicle": {"mg": float(v.mass * GRAVITY), "f_max": float(v.f_max), "f_min": float(v.f_min),
                        "f_bar": float(model.hover.thrust), "n_P_C": np.asarray(model.hover.n_P_C, float).tolist()}}
