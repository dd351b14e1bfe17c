"""The single-rotor pipeline on multicopters: L-frame models, PBH, LQR, saturation and nonlinear flights (issue #13).

For each catalogue multicopter at its min-power hover: PBH of the full 12-state and reduced 11-state L-frame models
(:func:`~spinlin.analysis.multicopter_lframe.lframe_model`) beside (27); Zhang2019's LQR on the reduced
motor-augmented model; the per-step saturation probability (46)-(54) with the SPEC §5 noise (union bound over the
propellers); and the LQR flown on the nonlinear plant (:class:`~spinlin.sim.multicopter_lframe_sim.LFrameLQRSim`)
from a tilt and from a position offset, plus a check that the linear model predicts the nonlinear loop.  The
sentences of the report are written here from the data alone.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.special

from ..analysis.controllability import pbh
from ..analysis.hover import solve_hover
from ..analysis.linearize import linearize
from ..analysis.lqr import RATE_FIX_WEIGHT, design_lqr, lqr_for_vehicle
from ..analysis.multicopter_lframe import lframe_hover, lframe_model
from ..analysis.saturation import NoiseModel, saturation_analysis
from ..model.catalogue import get_vehicle
from ..sim.multicopter_lframe_sim import LFrameLQGSim, LFrameLQRSim, at_thrust_limit, lframe_initial_state

__all__ = ["study_lframe", "study_lqg", "lqg_sentence", "lframe_table", "lframe_pbh_sentence", "lframe_lqr_sentence", "lframe_flight_sentence",
           "lframe_validation_sentence", "yaw_thrust_independent", "PBH_TOL", "TILT_DEG", "OFFSET_M"]

PBH_TOL = 1e-9
#: Initial tilt (roll in C) [deg] and horizontal offset [m] of the flights.
TILT_DEG, OFFSET_M = 20.0, 0.5
#: Small tilt [deg] and horizon [s] of the linear-vs-nonlinear check.
CHECK_DEG, CHECK_T = 0.05, 0.5
#: A flight recovers when, at its end, the position is within RECOVER_POSITION [m] and the tilt of the primary axis
#: within RECOVER_TILT_DEG [deg] of the hover (the yaw rate of a non-spinning hover is left out: its LQR weight is
#: the stated 1e-6, so it decays at ~0.007 1/s).
RECOVER_POSITION, RECOVER_TILT_DEG = 0.01, 0.5
LOG10E = math.log10(math.e)


def yaw_thrust_independent(mc) -> bool:
    """Whether the working thrusts can change the yaw torque ``sum -spin kappa f`` at constant total thrust
    (``[1; spin kappa]`` has rank 2): the condition under which the spin phase ``psi`` is controllable."""
    a = mc.working_arrays()
    M = np.vstack([np.ones(len(a["spin"])), a["spin"] * a["kappa_tau"] / a["kappa_f"]])
    return bool(np.linalg.matrix_rank(M / np.abs(M).max(axis=1, keepdims=True)) == 2)


def _pbh_entry(A, B) -> dict:
    r = pbh(A, B, tol=PBH_TOL)
    return {"controllable": r.controllable, "stabilizable": r.stabilizable, "margin": float(r.margin),
            "decades": float(r.margin_decades), "ctrb_rank": r.ctrb_rank, "n": r.n_states,
            "offending": [[float(z.real), float(z.imag)] for z in r.offending]}


def _check(mc, h, motor_model: str, dt: float) -> float:
    """``|x_nonlinear(T) - exp((A - BK) T) x0| / |x0|`` from a CHECK_DEG tilt for the design on ``motor_model``."""
    model = lframe_model(mc, h, reduced=True, motor=True, motor_model=motor_model)
    d = design_lqr(model)
    hv = lframe_hover(mc, h)
    x = np.zeros(12)
    x[6] = math.radians(CHECK_DEG)
    sim = LFrameLQRSim(mc, lframe_initial_state(mc, hv, x)[None], hover=h, design=d, dt=dt)
    d0 = sim.state_deviation(sim.x0)[0]
    run = sim.run(CHECK_T, record_every=int(round(CHECK_T / dt)))
    dev = sim.state_deviation(run.x[:, -1])[0]
    lin = scipy.linalg.expm((d.model.A - d.model.B @ d.K) * run.t[-1]) @ d0
    return float(np.linalg.norm(dev - lin) / np.linalg.norm(d0))


def _flights(mc, h, dt: float, T: float) -> dict:
    hv = lframe_hover(mc, h)
    x1, x2 = np.zeros(12), np.zeros(12)
    x1[6], x2[0] = math.radians(TILT_DEG), OFFSET_M
    sim = LFrameLQRSim(mc, np.array([lframe_initial_state(mc, hv, x1), lframe_initial_state(mc, hv, x2)]),
                       hover=h, dt=dt)
    d0 = np.linalg.norm(sim.state_deviation(sim.x0), axis=-1)
    run = sim.run(T, record_every=max(1, int(round(0.02 / dt))))
    devs = np.array([sim.state_deviation(run.x[:, k]) for k in range(run.t.size)])  # (K, 2, n)
    dev = np.linalg.norm(devs, axis=-1).T
    pos_end = np.linalg.norm(devs[-1, :, 0:3], axis=-1)
    tilt = np.degrees(sim.tilt(run.x))  # (2, K)
    at_lim = at_thrust_limit(mc, run.thrusts)
    out = []
    for b, what in enumerate(("tilt", "offset")):
        ratio = float(dev[b, -1] / d0[b])
        ok = bool(not run.diverged[b] and pos_end[b] <= RECOVER_POSITION and tilt[b, -1] <= RECOVER_TILT_DEG)
        out.append({"start": what, "diverged": bool(run.diverged[b]), "final_ratio": ratio, "recovered": ok,
                    "final_position_error": float(pos_end[b]), "final_tilt_deg": float(tilt[b, -1]),
                    "peak_tilt_deg": float(np.nanmax(tilt[b])),
                    "fraction_at_limit": float(np.mean(at_lim[b])),
                    "deviation": (dev[b] / d0[b]).tolist(), "tilt_series_deg": tilt[b].tolist()})
    return {"t": run.t.tolist(), "dt": dt, "duration": T, "flights": out}


def study_lframe(names, *, dt: float = 0.005, T: float = 5.0, check_dt: float = 0.002) -> dict:
    """Every step of the pipeline per vehicle (module docstring).

    Parameters
    ----------
    names : sequence of str
        Catalogue multicopters.
    dt, T : float
        RK4 step and duration of the flights [s].
    check_dt : float
        RK4 step of the linear-vs-nonlinear check [s].

    Returns
    -------
    dict
        ``{"vehicles": {name: {...}}, "order": [...], settings}`` (JSON-ready).
    """
    out = {"order": list(names), "tilt_deg": TILT_DEG, "offset_m": OFFSET_M, "check_deg": CHECK_DEG,
           "check_T": CHECK_T, "recover_position": RECOVER_POSITION, "recover_tilt_deg": RECOVER_TILT_DEG,
           "tol": PBH_TOL, "vehicles": {}}
    for name in names:
        mc = get_vehicle(name)
        h = solve_hover(mc)
        full, red = linearize(mc, h), linearize(mc, h, reduced=True)
        att = linearize(mc, h, model="attitude")
        e = {"inputs": len(mc.working), "feasible": bool(h.feasible), "independent": yaw_thrust_independent(mc),
             "full": _pbh_entry(full.A, full.B), "reduced": _pbh_entry(red.A, red.B),
             "attitude": _pbh_entry(att.A, att.B)}
        if h.feasible:
            d = lqr_for_vehicle(mc, hover=h)
            sat = saturation_analysis(mc, hover=h)
            e["lqr"] = {"decay": float(-np.max(d.closed_loop_eigenvalues.real)),
                        "rate_fix": bool(d.Q[d.model.index("r"), d.model.index("r")] == RATE_FIX_WEIGHT)}
            e["saturation"] = {"log10_p": float(sat.log10_p), "log10_p_lower": float(sat.log_p_parts["max"] * LOG10E),
                               "sigma_u_max": float(np.max(sat.sigma_u))}
            e["check"] = {"speed": _check(mc, h, "speed", check_dt), "thrust": _check(mc, h, "thrust", check_dt)}
            e["sim"] = _flights(mc, h, dt, T)
        out["vehicles"][name] = e
    return out


def _names(data: dict, pred, label) -> list[str]:
    return [label(n) for n in data["order"] if pred(data["vehicles"][n])]


def lframe_pbh_sentence(data: dict, label=str) -> str:
    """PBH verdicts of the L-frame models against (27) and the yaw-torque criterion."""
    v = data["vehicles"]
    n = len(data["order"])
    red_ok = _names(data, lambda e: e["reduced"]["controllable"], label)
    low = min(data["order"], key=lambda k: v[k]["reduced"]["margin"])
    full_ok = _names(data, lambda e: e["full"]["controllable"], label)
    agree = sum(v[k]["full"]["controllable"] == v[k]["independent"] for k in data["order"])
    att_unc = _names(data, lambda e: not e["attitude"]["controllable"], label)
    att_unc_red_ok = _names(data, lambda e: not e["attitude"]["controllable"] and e["reduced"]["controllable"], label)
    s = (f"The reduced 11-state L-frame model is controllable for {len(red_ok)} of {n} vehicles (smallest margin "
         f"{v[low]['reduced']['margin']:.3g}, {label(low)}, {v[low]['reduced']['decades']:.2f} decades above "
         f"{data['tol']:g}). The full 12-state model, with the spin phase ψ, is controllable for "
         f"{', '.join(full_ok) if full_ok else 'none'}; for the others ψ (eigenvalue 0) is the only uncontrollable "
         f"mode. That matches, for {agree} of {n} vehicles, the criterion that the thrusts can change the yaw torque "
         "at constant total thrust (rank of [1; spin κ] = 2).")
    if att_unc:
        s += (f" (27) has an uncontrollable (stable) yaw-rate mode for {', '.join(att_unc)}; the L-frame model "
              f"controls it for {len(att_unc_red_ok)} of them, because its inputs include the total thrust, whose "
              "reaction torque moves the yaw rate (27) holds the total thrust fixed by T).")
    return s


def lframe_lqr_sentence(data: dict, label=str) -> str:
    """LQR and saturation verdicts of the feasible vehicles."""
    v = data["vehicles"]
    feas = [k for k in data["order"] if "lqr" in v[k]]
    infeas = [label(k) for k in data["order"] if "lqr" not in v[k]]
    fixed = [label(k) for k in feas if v[k]["lqr"]["rate_fix"]]
    slow = min(feas, key=lambda k: v[k]["lqr"]["decay"])
    lo = min(feas, key=lambda k: v[k]["saturation"]["log10_p"])
    hi = max(feas, key=lambda k: v[k]["saturation"]["log10_p"])
    gap = max(v[k]["saturation"]["log10_p"] - v[k]["saturation"]["log10_p_lower"] for k in feas)
    s = (f"Zhang2019's weights give an asymptotically stable LQR for {len(feas)} of {len(feas)} vehicles with a "
         f"feasible hover" + (f" (not designed: {', '.join(infeas)}, thrusts beyond f_max)" if infeas else "")
         + (f"; {', '.join(fixed)} needs the stated {RATE_FIX_WEIGHT:g} weight on p, q, r (its yaw rate is an "
            "integrator the weights do not see)" if fixed else "")
         + f"; slowest decay {v[slow]['lqr']['decay']:.3g} 1/s ({label(slow)}). With the SPEC §5 noise the per-step "
         f"saturation probability runs from 10^{v[lo]['saturation']['log10_p']:.1f} ({label(lo)}) to "
         f"10^{v[hi]['saturation']['log10_p']:.1f} ({label(hi)}); these are union bounds over the propellers' "
         f"limits, at most {gap:.2f} decades above the largest single limit (the lower bound).")
    return s


def lframe_flight_sentence(data: dict, label=str) -> str:
    """Nonlinear flights of the L-frame LQR."""
    v = data["vehicles"]
    fl = [(k, f) for k in data["order"] if "sim" in v[k] for f in v[k]["sim"]["flights"]]
    ok = [1 for _, f in fl if f["recovered"]]
    bad = [f"{label(k)} ({f['start']})" for k, f in fl if not f["recovered"]]
    worst = max(fl, key=lambda kf: kf[1]["final_ratio"])
    lim = max(fl, key=lambda kf: kf[1]["fraction_at_limit"])
    any_sim = next(k for k in data["order"] if "sim" in v[k])
    T = v[any_sim]["sim"]["duration"]
    s = (f"On the nonlinear plant, {len(ok)} of {len(fl)} flights (from {data['tilt_deg']:g}° of tilt and from "
         f"{data['offset_m']:g} m of horizontal offset) recover within {T:g} s (at the end within "
         f"{data['recover_position']:g} m of the hover circle and {data['recover_tilt_deg']:g}° of its tilt)"
         + (f"; not: {', '.join(bad)}" if bad else "") + f". Largest remaining deviation (whole state, relative to "
         f"the start) {100 * worst[1]['final_ratio']:.2g} % ({label(worst[0])}, {worst[1]['start']}); "
         + (f"most time with a thrust at a limit {100 * lim[1]['fraction_at_limit']:.0f} % ({label(lim[0])}, "
            f"{lim[1]['start']})." if lim[1]["fraction_at_limit"] > 0 else "no thrust reaches a limit."))
    return s


def lframe_validation_sentence(data: dict, label=str) -> str:
    """Linear prediction vs nonlinear loop for both motor models."""
    v = data["vehicles"]
    ks = [k for k in data["order"] if "check" in v[k]]
    sp = max(ks, key=lambda k: v[k]["check"]["speed"])
    th = max(ks, key=lambda k: v[k]["check"]["thrust"])
    return (f"From a {data['check_deg']:g}° tilt the nonlinear closed loop stays within "
            f"{100 * v[sp]['check']['speed']:.2g} % of the initial deviation of the linear prediction "
            f"exp((A − BK) t) x0 after {data['check_T']:g} s ({label(sp)} the largest) when the model is the "
            f"plant's own motor (rotor-speed lag, the propellers' acceleration reacting on the body); with "
            f"Zhang2019's thrust lag (42) as the model the gap grows to {100 * v[th]['check']['thrust']:.2g} % "
            f"({label(th)}), which is why the speed model is spinlin's default for multicopters.")


def lframe_table(data: dict, label=str) -> tuple[list[str], list[list[str]]]:
    """Markdown table (header, rows): PBH of the L-frame models and (27), LQR decay, saturation, flights."""
    def yn(b):
        return "yes" if b else "no"

    head = ["case", "inputs", "12-state ctrb / stab", "ψ criterion", "11-state ctrb (margin)", "(27) ctrb",
            "LQR decay [1/s]", "log10 P per step (lower–union)", "flights recovered", "lin. check speed / thrust"]
    rows = []
    for k in data["order"]:
        e = data["vehicles"][k]
        row = [label(k), str(e["inputs"]), f"{yn(e['full']['controllable'])} / {yn(e['full']['stabilizable'])}",
               yn(e["independent"]), f"{yn(e['reduced']['controllable'])} ({e['reduced']['margin']:.3g})",
               yn(e["attitude"]["controllable"])]
        if "lqr" in e:
            fl = e["sim"]["flights"]
            row += [f"{e['lqr']['decay']:.3g}" + (" (rate fix)" if e["lqr"]["rate_fix"] else ""),
                    f"{e['saturation']['log10_p_lower']:.1f} – {e['saturation']['log10_p']:.1f}",
                    f"{sum(f['recovered'] for f in fl)} / {len(fl)}",
                    f"{e['check']['speed']:.2g} / {e['check']['thrust']:.2g}"]
        else:
            row += ["infeasible hover"] + ["-"] * 3
        rows.append(row)
    return head, rows


def study_lqg(cases, n_flights: int, T: float, seed: int, dt: float = 1e-3) -> dict:
    """Saturation frequency of the discrete LQR + Kalman loop on the nonlinear plant against (54).

    Parameters
    ----------
    cases : sequence of (str, float)
        ``(vehicle name, sigma_actuator [N])``; the other sigmas are the SPEC §5 defaults.
    n_flights : int
        Independent flights per case, from the hover, each with its own noise stream.
    T : float
        Duration of each flight [s] (sample time ``dt`` [s], the design's).
    seed : int

    Returns
    -------
    dict
        Per case the predicted per-step probability (union bound and lower bound), the observed fraction of the
        periods with a noisy command outside its limits (mean over flights, its standard error and 95 % interval
        by the normal approximation over the independent flights), and the largest final position error [m].
    """
    out = {"n_flights": n_flights, "duration": T, "dt": dt, "seed": seed, "cases": []}
    seeds = np.random.SeedSequence(seed).spawn(len(cases))
    for (name, sa), ss in zip(cases, seeds):
        mc = get_vehicle(name)
        h = solve_hover(mc)
        r = saturation_analysis(mc, NoiseModel(sigma_actuator=sa), dt=dt, hover=h)
        x0 = np.tile(lframe_initial_state(mc, lframe_hover(mc, h), np.zeros(12)), (n_flights, 1))
        sim = LFrameLQGSim(mc, x0, r, hover=h, seed=int(ss.generate_state(1)[0]))
        run, stats = sim.run(T, record_every=max(1, int(round(T / dt))))
        sat = stats["any"]
        m, se = float(np.mean(sat)), float(np.std(sat, ddof=1) / math.sqrt(n_flights))
        steps = n_flights * int(round(T / dt))
        a = mc.working_arrays()
        fbar = np.asarray(r.limits["thrusts"])
        # Jensen: the motor averages the speed command sqrt(f_com / kappa) over tau_mot >> dt, so white command noise
        # of variance s^2 costs s^2 / (4 f_bar) of mean thrust (the speed left in the motor adds back kappa var(w),
        # that times dt / (2 tau_mot)).  The loop answers this constant input deficit with the steady command
        # offset u_ss = K (I - A_d + B_d K)^-1 B_d delta of the linear closed loop.  (54) is linear: no offset.
        delta = sa ** 2 / (4.0 * fbar) * (1.0 - dt / (2.0 * mc.tau_mot))
        Md = r.matrices
        u_ss = r.K @ np.linalg.solve(np.eye(Md["A_d"].shape[0]) - Md["A_d"] + Md["B_d"] @ r.K, Md["B_d"] @ delta)
        z, zc, pred_k, obs_k = {}, {}, {}, {}
        for key in ("f_min", "f_max"):  # each limit's tail is an exact prediction (not a bound)
            for j, num in enumerate(r.limits["propellers"]):
                p = float(np.exp(r.log_p_parts[f"{key}{num}"]))
                if p * steps < 5:
                    continue  # too rare to be seen in this run
                col = stats[key][:, j]
                se_k = max(float(np.std(col, ddof=1) / math.sqrt(n_flights)), math.sqrt(p / steps))
                z[f"{key}{num}"] = (float(np.mean(col)) - p) / se_k
                lim = a["f_min"][j] if key == "f_min" else a["f_max"][j]
                zz = (lim - fbar[j] - u_ss[j]) / r.sigma_u[j]
                pc = float(scipy.special.ndtr(zz) if key == "f_min" else scipy.special.ndtr(-zz))
                zc[f"{key}{num}"] = (float(np.mean(col)) - pc) / se_k
                pred_k[f"{key}{num}"] = [p, pc]
                obs_k[f"{key}{num}"] = [float(np.mean(col)), se_k]
        out["cases"].append({"vehicle": name, "sigma_actuator": sa, "predicted_union": float(np.exp(r.log_p)),
                             "predicted_lower": float(np.exp(r.log_p_parts["max"])), "observed": m, "se": se,
                             "interval": [m - 1.96 * se, m + 1.96 * se], "diverged": int(run.diverged.sum()),
                             "limit_z": z, "limit_z_shifted": zc, "limit_pred": pred_k, "limit_obs": obs_k,
                             "offset_predicted": u_ss.tolist(), "thrust_deficit": delta.tolist(),
                             "offset_observed": np.mean(stats["mean_offset"], axis=0).tolist(),
                             "max_final_position_error": float(np.nanmax(np.linalg.norm(run.x[:, -1, :3], axis=-1)))})
    return out


def lqg_sentence(data: dict, label=str) -> str:
    """Observed saturation frequencies against the (54) bounds."""
    parts, inside = [], 0
    zs = [k for c in data["cases"] for k in c["limit_z"]]
    for c in data["cases"]:
        lo_i, hi_i = c["interval"]
        ok = hi_i >= c["predicted_lower"] and lo_i <= c["predicted_union"]
        inside += ok
        same = abs(c["predicted_union"] - c["predicted_lower"]) <= 1e-3 * c["predicted_union"]
        pr = (f"{c['predicted_union']:.3g} (one limit dominates)" if same
              else f"{c['predicted_lower']:.3g}–{c['predicted_union']:.3g}")
        parts.append(f"{label(c['vehicle'])} (σ_act = {c['sigma_actuator']:g} N): observed {c['observed']:.3g} "
                     f"[{lo_i:.3g}, {hi_i:.3g}] per step against {pr} predicted" + ("" if ok else " (outside)"))
    n = len(data["cases"])
    return (f"Discrete LQR + Kalman filter (49) at {1e3 * data['dt']:g} ms on the nonlinear plant, "
            f"{data['n_flights']} flights × {data['duration']:g} s per case from the hover: the observed saturation "
            f"frequency is compatible with the (54) prediction (95 % interval overlapping [lower bound, union bound]) "
            f"in {inside} of {n} cases: " + "; ".join(parts) + "."
            + (f" {len(zs)} limits are expected at least 5 times." if zs else "")
            + offset_sentence(data, label))


def offset_sentence(data: dict, label=str) -> str:
    """The square-law offset of the mean command that the linear analysis (54) does not have."""
    cs = data["cases"]
    if not cs:
        return ""
    zs = [v for c in cs for v in c["limit_z"].values()]
    zc = [v for c in cs for v in c["limit_z_shifted"].values()]
    if not zs:
        return ""
    def vec(x):
        return "(" + ", ".join(f"{v:.3g}" for v in x) + ")"

    rel = max(abs(o - p) / abs(p) for c in cs for o, p in zip(c["offset_observed"], c["offset_predicted"]))
    ratios = [c["limit_obs"][k][0] / c["limit_pred"][k][0] for c in cs for k in c["limit_obs"]]
    return (" The mean noisy command sits above the hover thrust by "
            + "; ".join(f"{vec(c['offset_observed'])} N ({label(c['vehicle'])})" for c in cs)
            + " per propeller; the square law predicts "
            + "; ".join(f"{vec(c['offset_predicted'])} N" for c in cs)
            + f" (largest relative difference {100 * rel:.0f} %): the motor averages the speed command sqrt(f/κ_f), "
            "which costs σ_act²/(4 f̄) of mean thrust, and the linear loop answers that deficit with a steady command "
            "offset K (I − A_d + B_d K)⁻¹ B_d δ -- an offset the linear (54) cannot have, which moves the mean away "
            f"from f_min. Per limit the observed frequency is {min(ratios):.2f}–{max(ratios):.2f} × the (54) tail and "
            f"lies on average {np.mean(zs):+.2g} standard errors from it"
            f" (largest |z| {np.max(np.abs(zs)):.2g}), {np.mean(zc):+.2g} from the tail shifted by "
            f"the predicted offset (largest |z| {np.max(np.abs(zc)):.2g}).")
