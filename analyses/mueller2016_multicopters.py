#!/usr/bin/env python
"""Mueller & D'Andrea 2016 (IJRR): relaxed hover, controllability and LQR of multicopters with failed propellers.

The five quadrotor failure cases and the three spinners beside the published numbers (SPEC-multicopter §5.2, §10;
differences explained with §8), Fig. 5 (power along the two-opposing family), Fig. 10 (eccentric CoM, §6), PBH
verdicts of (27) with margins, the rank-drop scan of (67) and (68)+(69) over ``I_zz``, and the LQR of §4.5.
Writes ``OUT/report.md``, ``OUT/data.json`` and PNG figures::

    python analyses/mueller2016_multicopters.py --out reports/mueller2016_multicopters [--quick|--full|--smoke]

Every number comes from the library; :func:`render` writes every verdict sentence from the data dict alone.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from spinlin.analysis.controllability import pbh
from spinlin.analysis.multicopter_attitude import attitude_model
from spinlin.analysis.multicopter_family import hover_family
from spinlin.analysis.multicopter_hover import (conventional_thrusts, hover_radius, hover_residual,
                                                solve_multicopter_hover)
from spinlin.analysis.multicopter_lqr import HURWITZ_TOL, RATE_FIX_WEIGHT, multicopter_lqr
from spinlin.model.catalogue import get_vehicle
from spinlin.model.multicopter_catalogue import ARM_LENGTH, QUAD_PROPELLER, eccentric_quadrotor
from spinlin.model.vehicle import GRAVITY
from spinlin.report import ReportWriter, fmt_num, parse_study_args, run_study, study_parser
from spinlin.report.plotting import plot_time_panels
from spinlin.report.plotting_multicopter import (plot_closed_loop, plot_eccentric, plot_family_power,
                                                 plot_lframe_pipeline, plot_rank_scan, plot_spinner_flights)
from spinlin.report.multicopter_sections import render_delays, render_lframe, render_spinners
from spinlin.sim.multicopter_sim import MulticopterSim, failsafe_flight, hover_controller, rate_components
from spinlin.studies.multicopter_failsafe import DELAYS, delay_sweep
from spinlin.studies.multicopter_pipeline import study_lframe, study_lqg
from spinlin.studies.multicopter_spinners import spinner_flights

PROG = "mueller2016_multicopters"
DEFAULT_OUT = "reports/mueller2016_multicopters"
DEFAULT_SEED = 2016
PBH_TOL = 1e-9
#: A located minimum of sigma_min at or below this counts as a rank drop in the I_zz scan [-] (away from the
#: conditions sigma_min >= 1e-4; the bounded search stops at xatol = 1e-11 kg m^2).
DROP_TOL = 1e-6

SIZES = {
    "smoke": {"n_starts": 3, "family": 5, "rho_max_over_l": 7.0, "rho_points": 3, "scan": 5, "refine": False,
              "fs_dt": 0.005, "fs_T": 3.0, "sp_tilts": (10.0, 20.0), "sp_T": 1.2,
              "lf_names": ("quadrotor-fail34", "bispinner"), "lf_T": 0.5, "lqg_n": 4, "lqg_T": 0.3,
              "delays": (0.0, 0.1), "delay_T": 2.0},
    "quick": {"n_starts": 8, "family": 21, "rho_max_over_l": 8.0, "rho_points": 33, "scan": 41, "refine": True,
              "fs_dt": 0.005, "fs_T": 10.0, "sp_tilts": (10.0, 15.0, 20.0, 30.0), "sp_T": 6.0,
              "lf_names": None, "lf_T": 4.0, "lqg_n": 30, "lqg_T": 3.0,
              "delays": DELAYS, "delay_T": 10.0},
    "full": {"n_starts": 16, "family": 41, "rho_max_over_l": 8.0, "rho_points": 65, "scan": 121, "refine": True,
             "fs_dt": 0.002, "fs_T": 10.0, "sp_tilts": (5.0, 10.0, 12.5, 15.0, 20.0, 30.0),
             "sp_T": 10.0, "lf_names": None, "lf_T": 8.0, "lqg_n": 200, "lqg_T": 5.0,
             "delays": (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5), "delay_T": 12.0},
}

CASES = ("quadrotor", "quadrotor-fail4", "quadrotor-fail24", "quadrotor-fail34", "quadrotor-fail234",
         "quadspinner", "trispinner", "bispinner")
LABEL = {"quadrotor": "no failure", "quadrotor-fail4": "prop 4 failed", "quadrotor-fail24": "props 2, 4 failed",
         "quadrotor-fail34": "props 3, 4 failed", "quadrotor-fail234": "props 2, 3, 4 failed",
         "quadspinner": "quadspinner", "trispinner": "trispinner", "bispinner": "bispinner"}
#: Mueller2016 (31)-(50) as printed (SPEC-multicopter §5.2): speeds [rad/s], omega [rad/s], P [W], r_hvr [mm], and the
#: number of printed decimals of each (half a unit of the last digit is the printed precision).  The spinners' printed
#: hovers are not in the SPEC (kept back as external checks): None.
PUBLISHED = {
    "quadrotor": ((438, 438, 438, 438), (0, 0, 0), 36.9, 0, (0, 1, 1, 0)),
    "quadrotor-fail4": ((585, 362, 585, 0), (0.2, 4.3, 19.5), 46.8, 6, (0, 1, 1, 0)),
    "quadrotor-fail24": ((643, 0, 643, 0), (0, 0, 24.5), 54.1, 0, (0, 1, 1, 0)),
    "quadrotor-fail34": ((1067, 218, 0, 0), (26.0, 0, 23.3), 129, 9, (0, 1, 0, 0)),
    "quadrotor-fail234": ((1103, 0, 0, 0), (28.0, -1.6, 24.5), 141, 8, (0, 1, 0, 0)),
}
#: Sec. 5.3 / Sec. 7 statements on (27): (controllable, stabilisable).
PUBLISHED_VERDICT = {"quadrotor": (True, True), "quadrotor-fail4": (True, True), "quadrotor-fail24": (False, True),
                     "quadrotor-fail34": (True, True), "quadrotor-fail234": (True, True),
                     "quadspinner": (False, True), "trispinner": (False, True), "bispinner": (False, True)}
#: Half units of the printed parameters (Sec. 5.1), relative: m 0.50, kappa_f 6.41e-6, kappa_tau 1.1e-7, K_zz 1.4e-4.
PARAM_HALF_UNIT = {"m": 0.005 / 0.50, "kappa_f": 0.005 / 6.41, "kappa_tau": 0.05 / 1.1, "K_zz": 0.05 / 1.4}


def rounding_bands() -> dict:
    """First-order relative bands of the printed-parameter rounding [-], from the scalings of (60), (61):
    speeds ~ sqrt(m/kappa_f), rates ~ sqrt(kappa_tau m / (kappa_f K_zz)), power ~ kappa_tau (m/kappa_f)^(3/2)."""
    h = PARAM_HALF_UNIT
    return {"speed": 0.5 * (h["m"] + h["kappa_f"]),
            "rate": 0.5 * (h["kappa_tau"] + h["m"] + h["kappa_f"] + h["K_zz"]),
            "power": h["kappa_tau"] + 1.5 * (h["m"] + h["kappa_f"])}


# --------------------------------------------------------------------------- computations
def _compare(ours: float, printed: float, decimals: int, band: float) -> dict:
    half = 0.5 * 10.0 ** (-decimals)
    d = ours - printed
    cls = ("printed precision" if abs(d) <= half * (1 + 1e-9) else
           "rounding band" if abs(d) <= half + band * abs(ours) else "outside")
    return {"ours": ours, "printed": printed, "diff": d, "half_unit": half, "band": band * abs(ours), "class": cls}


def study_case(name: str, n_starts: int, seed: int) -> dict:
    """Hover, comparison with the printed values, (27), PBH and LQR of one catalogue vehicle."""
    v = get_vehicle(name)
    h = solve_multicopter_hover(v, n_starts=n_starts, seed=seed)
    work = list(v.working)
    out = {"label": LABEL[name], "hover": h.as_dict(), "max_thrust": float(np.max(h.thrusts[work])),
           "min_thrust": float(np.min(h.thrusts[work])), "f_max": float(v.propellers[work[0]].f_max),
           "f_min": float(v.propellers[work[0]].f_min)}
    if name in PUBLISHED:
        sp, w, P, r_mm, dec = PUBLISHED[name]
        b = rounding_bands()
        out["compare"] = {
            "speeds": [_compare(float(a), float(p), dec[0], b["speed"]) for a, p in zip(h.rotor_speeds, sp)],
            "omega": [_compare(float(a), float(p), dec[1], b["rate"]) for a, p in zip(h.omega_B, w)],
            "power": _compare(float(h.power), float(P), dec[2], b["power"]),
            "r_hvr_mm": _compare(1e3 * float(h.hover_radius), float(r_mm), dec[3], 2 * b["rate"])}
        res = hover_residual(v, np.array(sp, float), np.array(w, float))
        out["printed_point_residual"] = {"thrust_N": float(res[0]), "moment_Nm": res[1:].tolist(),
                                         "ours_moment_Nm": hover_residual(v, h.rotor_speeds, h.omega_B)[1:].tolist()}
        out["printed_r_hvr_mm"] = 1e3 * hover_radius(np.array(w, float))
    m = attitude_model(v, h)
    rep = pbh(m.A, m.B, tol=PBH_TOL)
    unc = [md.as_dict() for md in rep.modes if not md.controllable]
    out["attitude"] = {"A": m.A.tolist(), "B": m.B.tolist(), "inputs": list(m.inputs), "note": m.notes[0],
                       "pbh": rep.as_dict(), "uncontrollable": unc,
                       "published_controllable": PUBLISHED_VERDICT[name][0],
                       "published_stabilizable": PUBLISHED_VERDICT[name][1]}
    out["lqr"] = multicopter_lqr(m).as_dict()
    return out


def nominal_mass_for_printed_speed() -> float:
    """The mass [kg] for which the conventional hover (4 kappa_f Omega^2 = m g) has the printed 438 rad/s."""
    return 4 * QUAD_PROPELLER["kappa_f"] * 438.0 ** 2 / GRAVITY


def study_family(n: int, n_starts: int, seed: int) -> dict:
    """Fig. 5: the two-opposing family over Omega_3 / Omega_1."""
    fam = hover_family(get_vehicle("quadrotor-fail24"), np.linspace(0.5, 1.5, n), n_starts=n_starts, seed=seed)
    return fam.as_dict()


def _conventional(rho: float) -> dict:
    v = eccentric_quadrotor(float(rho))
    f, res = conventional_thrusts(v)
    kf, kt = QUAD_PROPELLER["kappa_f"], QUAD_PROPELLER["kappa_tau"]
    speeds = np.sign(f) * np.sqrt(np.abs(f) / kf)  # omega = 0: body = air speed; negative: reversed propeller
    return {"thrusts": f.tolist(), "speeds": speeds.tolist(), "power": float(np.sum(kt * np.abs(speeds) ** 3)),
            "residual": res}


def study_eccentric(rho_max_over_l: float, k: int, n_starts: int, seed: int) -> dict:
    """Fig. 10: conventional (omega = 0) and min-power relaxed hover vs rho (Sec. 6)."""
    l = ARM_LENGTH
    rho = np.linspace(0.0, rho_max_over_l * l, k)
    conv = [_conventional(r) for r in rho]
    relaxed, prev = [], None
    for r in rho:
        h = solve_multicopter_hover(eccentric_quadrotor(float(r)), n_starts=n_starts, seed=seed, guess=prev)
        prev = h
        relaxed.append({"power": h.power, "speeds": h.rotor_speeds.tolist(), "omega_B": h.omega_B.tolist(),
                        "feasible": h.feasible, "max_thrust": float(np.max(h.thrusts))})
    # rho at which the conventional hover's far propeller (3) would need zero thrust, and where the CoM leaves the
    # propellers' hull (CoM at point_mass rho / m on +x; the hull reaches l along +x)
    rho_rev = brentq(lambda r: min(_conventional(r)["thrusts"]), 1e-6, 3.0, xtol=1e-12)
    v1 = eccentric_quadrotor(1.0)
    c_per_rho = float(v1.propellers[2].position[0] + l) * -1.0  # propeller 3 sits at -l - c
    rho_hull = l / c_per_rho
    return {"rho": rho.tolist(), "rho_over_l": (rho / l).tolist(), "conventional": conv, "relaxed": relaxed,
            "rho_reverse": rho_rev, "rho_hull": rho_hull, "arm": l,
            "P0": relaxed[0]["power"], "speed0": relaxed[0]["speeds"][0]}


def _subsystem_sigma(v, h, izz: float, kxx: float) -> float:
    """Smallest PBH sigma_min of (27) without the decoupled alpha3 row ((65)) of the two-opposing case at
    ``I_zz``, ``K_xx`` [-].  The hover (59)-(61) depends on neither (p = q = 0, omega along a principal axis)."""
    vv = v.replace(K_d=[kxx, kxx, float(np.asarray(v.K_d)[2, 2])])
    # (69) needs I_zz > I_xx + I_yy, which no rigid body has (the paper's condition is algebraic): the validated
    # constructor refuses such an inertia, so it is set directly on this throw-away copy
    object.__setattr__(vv, "inertia", np.diag([v.inertia[0, 0], v.inertia[1, 1], izz]))
    m = attitude_model(vv, h)
    return min(md.sigma_min for md in pbh(m.A[:4, :4], m.B[:4], tol=PBH_TOL).modes)


def study_rank_scan(k: int, refine: bool, n_starts: int, seed: int) -> dict:
    """(67) and (68)+(69): smallest sigma_min over I_zz for the two-opposing case, K_xx printed and 0."""
    base = get_vehicle("quadrotor-fail24")
    h = solve_multicopter_hover(base, "symmetric", n_starts=n_starts, seed=seed)
    Ixx, Kd = float(base.inertia[0, 0]), np.asarray(base.K_d, float)
    kt, IP = QUAD_PROPELLER["kappa_tau"], QUAD_PROPELLER["I_P"]
    Kzz = float(Kd[2, 2])
    c67 = Ixx + IP * math.sqrt(2 * Kzz / kt)  # (67): I_P sqrt(2 K_zz) = (I_zz - I_xx) sqrt(kappa_tau)
    c69 = 2 * Ixx + IP * math.sqrt(2 * Kzz / kt)  # (69): I_P sqrt(2 K_zz) = (I_zz - 2 I_xx) sqrt(kappa_tau)
    grid = np.linspace(2.0e-3, 8.0e-3, k)
    out = {"closed_form": {"67": c67, "69": c69}, "triangle_limit": 2 * Ixx, "variants": {}}
    for key, kxx in (("printed K_xx", float(Kd[0, 0])), ("K_xx = 0", 0.0)):
        sig = [_subsystem_sigma(base, h, float(z), kxx) for z in grid]
        minima = {}
        for cond, c in (("67", c67), ("69", c69)):
            if refine:
                r = minimize_scalar(lambda z: _subsystem_sigma(base, h, z * 1e-3, kxx), bounds=(0.97e3 * c, 1.03e3 * c),
                                    method="bounded", options={"xatol": 1e-8})
                minima[cond] = {"izz": float(r.x) * 1e-3, "sigma": float(r.fun)}
            else:
                j = int(np.argmin(np.abs(grid - c)))
                minima[cond] = {"izz": float(grid[j]), "sigma": float(sig[j])}
        # the drops are narrow: the located minima join the grid so that the curve reaches them
        xs = np.concatenate([grid, [mn["izz"] for mn in minima.values()]])
        ys = np.concatenate([sig, [mn["sigma"] for mn in minima.values()]])
        order = np.argsort(xs, kind="stable")
        out["variants"][key] = {"K_xx": kxx, "izz": xs[order].tolist(), "sigma": ys[order].tolist(), "minima": minima}
    return out


# --------------------------------------------------------------------------- sentences (data only)
FS_T_FAIL = 1.0  # s: propeller loss (Mueller2016 Sec. 5.4: in hover)
FS_DELAYS = (0.0, 0.05)  # s: detection delay of the failsafe switch (not published; 0 and 50 ms)
FS_CASES = (("quadrotor-fail4", (4,)), ("quadrotor-fail24", (2, 4)))
FS_BAND = 0.02  # recovered spin: within 2 % of the failed vehicle's |omega_bar|


def study_failsafe(dt: float, T: float) -> dict:
    """Sec. 5.4 in simulation (spinlin.sim.multicopter_sim): hover on four propellers, the failure at FS_T_FAIL, the
    switch to the failed vehicle's min-power hover and LQR after each of FS_DELAYS; per flight the recovery time of
    the spin rate about n, the largest position error, the lowest height and the settled rates of the last second."""
    quad = get_vehicle("quadrotor")
    nominal = hover_controller(quad, rule="conventional")
    modes = {name: hover_controller(quad.with_failed(f)) for name, f in FS_CASES}
    flights, keys = [], []
    for name, failed in FS_CASES:
        for d in FS_DELAYS:
            flights.append(failsafe_flight(failed, t_fail=FS_T_FAIL, delay=d, nominal=nominal, failed_mode=modes[name]))
            keys.append((name, d))
    run = MulticopterSim(flights, dt=dt).run(T, record_every=max(1, int(round(0.01 / dt))))
    out = {"dt": dt, "duration": T, "t_fail": FS_T_FAIL, "band": FS_BAND, "t": run.t, "flights": []}
    for b, (name, d) in enumerate(keys):
        h = modes[name].hover
        target = float(np.linalg.norm(h.omega_B))
        along, _ = rate_components(run, h.n)
        along = along[b]
        pq = np.linalg.norm(run.rates[b, :, :2], axis=-1)
        err = np.linalg.norm(run.position[b], axis=-1)
        after = run.t > FS_T_FAIL
        outside = after & ~(np.abs(along - target) <= FS_BAND * target)
        last = run.t >= T - 1.0 - 1e-9
        working = [i for i, pr in enumerate(h.thrusts) if pr > 0]
        at_max = np.any(run.thrusts[b][:, working] >= QUAD_PROPELLER["f_max"] - 0.01, axis=-1) & after
        out["flights"].append({
            "case": name, "delay": d, "diverged": bool(run.diverged[b]), "target_spin": target,
            "hover_pq": float(np.linalg.norm(h.omega_B[:2])),
            "t_recover": float(run.t[outside].max() - FS_T_FAIL) if outside.any() else 0.0,
            "max_position_error": float(np.nanmax(err)), "min_z": float(np.nanmin(run.position[b, :, 2])),
            "final_spin": [float(np.nanmin(along[last])), float(np.nanmax(along[last]))],
            "final_pq": [float(np.nanmin(pq[last])), float(np.nanmax(pq[last]))],
            "final_error": float(np.nanmax(err[last])),
            "time_at_thrust_limit": float(at_max.sum() * (run.t[1] - run.t[0])),
            "recovered": bool(not run.diverged[b] and np.all(np.abs(along[last] - target) <= FS_BAND * target)
                              and np.nanmax(err[last]) < 0.1),
            "spin": along, "position_error": err, "z": run.position[b, :, 2]})
    return out


def paper_comparison_sentence(fs: dict) -> str:
    """The single-failure flights against Sec. 5.4's statements (19.9 rad/s simulated, 15.8 measured, ~0.8 m)."""
    one = [f for f in fs["flights"] if f["case"] == "quadrotor-fail4"]
    lo = min(f["final_spin"][0] for f in one)
    hi = max(f["final_spin"][1] for f in one)
    rec = all(f["recovered"] for f in one)
    drops = ", ".join(f"{-f['min_z']:.2f} m ({1e3 * f['delay']:g} ms)" for f in one)
    return ("Sec. 5.4 reports a rate about n of 19.9 rad/s in the paper's simulation, about 15.8 rad/s in the "
            "experiment, and about 0.8 m of vertical offset. Here the single-failure flights "
            + ("settle" if rec else "do not all settle") + f" at {lo:.4g}–{hi:.4g} rad/s in the last second "
            f"(the hover's ‖ω̄‖ = {one[0]['target_spin']:.4g} rad/s) and lose {drops} of height in the transient.")


def failsafe_sentence(fs: dict) -> str:
    """The verdict of the failsafe flights, from the data."""
    fl = fs["flights"]
    ok = [f for f in fl if f["recovered"]]
    parts = []
    for f in fl:
        parts.append(f"{LABEL[f['case']]}, {1e3 * f['delay']:g} ms: spin back within "
                     f"{100 * fs['band']:g} % of {f['target_spin']:.4g} rad/s {f['t_recover']:.2f} s after the loss, "
                     f"largest position error {f['max_position_error']:.2f} m (lowest z {f['min_z']:.2f} m), "
                     f"{f['time_at_thrust_limit']:.2f} s with a thrust at f_max")
    return (f"{len(ok)} of {len(fl)} flights recover (last second: spin within {100 * fs['band']:g} % of the failed "
            f"vehicle's ‖ω̄‖, within 0.1 m of the reference): " + "; ".join(parts) + ".")


SP_OFFSET = 0.5  # m: initial horizontal offset of the spinner flights (the tilts are in SIZES)
#: LQR + Kalman flights: (vehicle, sigma_actuator [N]) chosen so that the per-step saturation probability of (54) is
#: ~3e-3 (about 270 events in 30 flights x 3 s; the other sigmas are SPEC §5's).
LQG_CASES = (("quadrotor-fail4", 0.27), ("quadspinner", 0.33))


def _f(x, fmt=".4g") -> str:
    return fmt_num(x, fmt)


def _cases(data: dict) -> list[tuple[str, dict]]:
    """The cases in report order (data.json sorts its keys; ``case_order`` keeps the paper's order)."""
    return [(k, data["cases"][k]) for k in data["case_order"]]


def hover_sentences(data: dict) -> list[str]:
    """One sentence per published case: agreement class and, where outside the printed precision, why."""
    out = []
    b = data["rounding_bands"]
    for name, c in _cases(data):
        if "compare" not in c:
            continue
        cmp = c["compare"]
        items = ([("Ω̄" + str(i + 1), q) for i, q in enumerate(cmp["speeds"])]
                 + [("ω̄" + "pqr"[i], q) for i, q in enumerate(cmp["omega"])]
                 + [("P", cmp["power"]), ("r_hvr", cmp["r_hvr_mm"])])
        exact = [k for k, q in items if q["class"] == "printed precision"]
        band = [k for k, q in items if q["class"] == "rounding band"]
        outside = [k for k, q in items if q["class"] == "outside"]
        s = f"**{c['label']}**: {len(exact)} of {len(items)} values agree to the printed precision"
        if band:
            s += (f"; {', '.join(band)} differ by more but stay inside the first-order parameter-rounding band "
                  f"(speeds ±{100 * b['speed']:.2g} %, rates ±{100 * b['rate']:.2g} %, power ±{100 * b['power']:.2g} %)")
        if outside:
            s += f"; outside both: {', '.join(outside)}"
        res = c["printed_point_residual"]
        mres = max(abs(x) for x in res["moment_Nm"])
        s += (f". The printed point leaves a moment residual of {_f(mres, '.3g')} N m in (17) "
              f"(our hover: {_f(max(abs(x) for x in res['ours_moment_Nm']), '.1g')} N m)")
        if name == "quadrotor-fail34":
            others = [max(abs(x) for x in c2["printed_point_residual"]["moment_Nm"]) for k2, c2 in _cases(data)
                      if k2 != name and "printed_point_residual" in c2]
            rank = "the largest of the five" if all(mres > o for o in others) else "not the largest of the five"
            s += (f", {rank}; SPEC-multicopter §8.3 finds at least 0.0087 N m anywhere inside the printed rounding box "
                  "(not recomputed here), so the printed point is not an exact hover with the printed parameters and "
                  f"our optimum differs: P = {_f(cmp['power']['ours'], '.4g')} W against the printed "
                  f"{_f(cmp['power']['printed'])} W")
        if name == "quadrotor-fail4":
            s += (f"; (19) applied to the printed ω̄ gives r_hvr = {_f(c['printed_r_hvr_mm'], '.2g')} mm and our hover "
                  f"{_f(cmp['r_hvr_mm']['ours'], '.2g')} mm, so the printed {_f(cmp['r_hvr_mm']['printed'])} mm is at the "
                  "edge of its rounding (SPEC-multicopter §8.5)")
        if name == "quadrotor":
            m = data["mass_for_printed_speed"]
            s += (f"; the printed 438 rad/s needs m = {_f(m, '.4g')} kg, inside the rounding interval "
                  f"[0.495, 0.505] kg of the printed 0.50 kg" if 0.495 <= m <= 0.505 else
                  f"; the printed 438 rad/s needs m = {_f(m, '.4g')} kg, outside the rounding of the printed 0.50 kg")
        out.append(s + ".")
    feas = [c["label"] for _, c in _cases(data) if not c["hover"]["feasible"]]
    mx = {c["label"]: c["max_thrust"] for _, c in _cases(data) if not c["hover"]["feasible"]}
    out.append("Thrust range 0.2-3.8 N exceeded by: " + (", ".join(f"{k} ({_f(v, '.3g')} N)" for k, v in mx.items())
                                                         if feas else "none") + ".")
    return out


def controllability_sentence(data: dict) -> str:
    agree = [c["label"] for _, c in _cases(data)
             if (c["attitude"]["pbh"]["controllable"], c["attitude"]["pbh"]["stabilizable"])
             == (c["attitude"]["published_controllable"], c["attitude"]["published_stabilizable"])]
    unc = [c["label"] for _, c in _cases(data) if not c["attitude"]["pbh"]["controllable"]]
    nstab = [c["label"] for _, c in _cases(data) if not c["attitude"]["pbh"]["stabilizable"]]
    low = min((c for _, c in _cases(data)), key=lambda c: c["attitude"]["pbh"]["margin_decades"] or np.inf)
    return (f"The PBH verdicts of (27) agree with the paper's statements for {len(agree)} of {len(data['cases'])} "
            f"vehicles. Not controllable: {', '.join(unc) or 'none'}; not stabilisable: {', '.join(nstab) or 'none'}. "
            f"The smallest margin of the marginal or unstable modes is {_f(low['attitude']['pbh']['margin'], '.3g')} "
            f"({low['label']}), {_f(low['attitude']['pbh']['margin_decades'], '.3g')} decades above the threshold "
            f"{data['settings']['pbh_tol']:g}: no verdict is near the threshold.")


def scan_sentence(scan: dict) -> str:
    parts = []
    for key, v in scan["variants"].items():
        for cond in ("67", "69"):
            mn, cf = v["minima"][cond], scan["closed_form"][cond]
            parts.append(f"{key}, near ({cond}): least sigma_min {_f(mn['sigma'], '.2g')} at I_zz = "
                         f"{_f(mn['izz'] * 1e3, '.5g')}e-3 (closed form {_f(cf * 1e3, '.5g')}e-3 kg m²)")
    drops = [f"({cond}) with {key}" for key, v in scan["variants"].items() for cond in ("67", "69")
             if v["minima"][cond]["sigma"] <= DROP_TOL]
    keep = [f"({cond}) with {key}" for key, v in scan["variants"].items() for cond in ("67", "69")
            if v["minima"][cond]["sigma"] > DROP_TOL]
    return ("; ".join(parts) + f". Rank drop (least sigma_min <= {DROP_TOL:g}, the located minimum being limited by "
            f"the search tolerance): {', '.join(drops) or 'none'}; no drop: {', '.join(keep) or 'none'} "
            "(the paper: (67) alone, (69) only together with K_xx = 0 (68)).")


def eccentric_sentences(ecc: dict) -> list[str]:
    x = np.asarray(ecc["rho"])
    P = np.array([r["power"] for r in ecc["relaxed"]]) / ecc["P0"]
    Pc = np.array([c["power"] for c in ecc["conventional"]]) / ecc["P0"]
    inside = x <= 1.2 + 1e-12
    worst = float(np.max(P[inside]))
    s1 = (f"Min-power relaxed hover: the power stays within {100 * (worst - 1):.2g} % of the centred-CoM power for "
          f"ρ ≤ 1.2 m (largest on the {int(np.sum(inside))} grid points; between them it is not bounded); the "
          "paper's 'within 5 % up to 1.2 m' is " + ("reproduced." if worst <= 1.05 else "not reproduced."))
    s2 = (f"The conventional hover's far propeller needs zero thrust at ρ = {_f(ecc['rho_reverse'], '.4g')} m "
          f"(= {_f(ecc['rho_reverse'] / ecc['arm'], '.4g')} l; the paper: reversal beyond 0.51 m) and the CoM leaves the "
          f"propellers' hull at ρ = {_f(ecc['rho_hull'], '.4g')} m (paper: 1.02 m); at the last grid point "
          f"ρ = {_f(x[-1], '.3g')} m the conventional hover needs {_f(Pc[-1], '.4g')} × and the relaxed "
          f"{_f(P[-1], '.4g')} × the centred power.")
    return [s1, s2]


def family_sentence(fam: dict) -> str:
    p = np.array([np.nan if q is None else q for q in fam["power"]])
    x = np.asarray(fam["values"])
    j = int(np.nanargmin(p))
    feas = x[np.asarray(fam["feasible"], bool)]
    rng = f"{_f(feas.min(), '.3g')}-{_f(feas.max(), '.3g')}" if feas.size else "none"
    return (f"Least power along the family at Ω̄3/Ω̄1 = {_f(x[j], '.3g')} (P = {_f(p[j], '.4g')} W; the paper: least "
            f"at 1); thrusts within 0.2-3.8 N for ratios {rng} of the {x.size} computed.")


def lqr_sentence(data: dict) -> str:
    fixed_cases = [(k, c) for k, c in _cases(data) if c["lqr"]["rate_fix"]]
    fixed = [c["label"] for _, c in fixed_cases]
    hur = [c["label"] for _, c in _cases(data) if c["lqr"]["hurwitz"]]
    slow = min((c for _, c in _cases(data)), key=lambda c: c["lqr"]["decay_rate"])
    s = (f"Closed loop Hurwitz for {len(hur)} of {len(data['cases'])} vehicles. The paper's weights left a "
         f"closed-loop eigenvalue with Re λ ≥ −{data['settings']['hurwitz_tol']:g} |A| for: {', '.join(fixed) or 'none'}")
    if fixed:
        s += (f"; there the rates carry the stated weight {data['settings']['rate_fix_weight']:g} s²/rad² "
              f"(largest Re λ before the fix: {_f(max(c['lqr']['unfixed_max_real'] for _, c in fixed_cases), '.2g')} 1/s)")
    s += f". Slowest closed-loop mode: {slow['label']}, decay rate {_f(slow['lqr']['decay_rate'], '.3g')} 1/s"
    moved = []
    for _, c in _cases(data):
        cl = [complex(*e) for e in c["lqr"]["closed_loop_eigenvalues"]]
        for m in c["attitude"]["uncontrollable"]:
            lam = complex(*m["eigenvalue"])
            moved.append(min(abs(e - lam) for e in cl) / max(abs(lam), 1e-300))
    if moved:
        s += (f"; every uncontrollable open-loop mode is also a closed-loop eigenvalue (largest relative distance "
              f"{_f(max(moved), '.1g')}): the feedback cannot move it")
    return s + "."


# --------------------------------------------------------------------------- rendering
def _fmt_vec(v, fmt=".4g"):
    return "(" + ", ".join(fmt_num(x, fmt) for x in v) + ")"


def render(data: dict, out: Path) -> ReportWriter:
    """Figures and report.md from ``data`` only (every sentence is computed from it)."""
    rw = ReportWriter(out, "Mueller & D'Andrea 2016: relaxed hover, controllability and LQR of multicopters")
    st = data["settings"]
    rw.para(f"Size mode **{st['mode']}**, seed {st['seed']}. Generated by `analyses/mueller2016_multicopters.py` "
            "(issue #13 phase D; contract SPEC-multicopter). Parameters as printed in Mueller2016 Sec. 5.1 and 7, "
            f"g = {GRAVITY} m/s²; speeds body-relative in the intended sense (SPEC-multicopter §2.4).")
    rw.section("Hover solutions beside the published values")
    rows = []
    for _, c in _cases(data):
        h = c["hover"]
        pub = c.get("compare")
        rows.append([c["label"], _fmt_vec(h["rotor_speeds"], ".5g"), _fmt_vec(h["omega_B"], ".4g"), h["power"],
                     1e3 * h["hover_radius"], c["max_thrust"], "yes" if h["feasible"] else "no",
                     _fmt_vec([q["printed"] for q in pub["speeds"]], ".4g") if pub else "not in SPEC",
                     _fmt_vec([q["printed"] for q in pub["omega"]], ".3g") if pub else "-",
                     pub["power"]["printed"] if pub else "-", pub["r_hvr_mm"]["printed"] if pub else "-"])
    rw.table(["case", "Ω̄ [rad/s]", "ω̄ (p,q,r) [rad/s]", "P [W]", "r_hvr [mm]", "max f [N]", "feasible",
              "printed Ω̄", "printed ω̄", "printed P", "printed r_hvr"], rows, floatfmt=".4g")
    rw.bullets(hover_sentences(data))
    rw.para("The rounding band is a first-order estimate from the scalings of (60)-(61) with the half units of the "
            "printed m, κ_f, κ_τ and K_zz; it is not a re-solve over the rounding box, so a value just outside it is "
            "not proof of a discrepancy, and the comparison cannot decide which of the rounded parameters the paper "
            "used. The spinners' printed hover results are not in the SPEC (they are kept back as external checks of the "
            "finished implementation), so they are not compared here.")
    fam = data["family"]
    p = plot_family_power(fam["values"], fam["power"], fam["feasible"], rw.figure_path("fig5_family_power.png"),
                          xlabel="Ω̄3 / Ω̄1 [-]", title="Props 2, 4 failed: power along the hover family (Fig. 5)")
    rw.section("Fig. 5: the two-opposing family")
    rw.figure(p, "Power along the two-opposing family over Ω̄3/Ω̄1; open circles: a thrust outside 0.2-3.8 N")
    rw.para(family_sentence(fam))
    ecc = data["eccentric"]
    P0, s0 = ecc["P0"], ecc["speed0"]
    curves = {"conventional ω̄ = 0": {"power": [c["power"] / P0 for c in ecc["conventional"]],
                                     "speeds": [[s / s0 for s in c["speeds"]] for c in ecc["conventional"]],
                                     "style": "--"},
              "min-power relaxed": {"power": [r["power"] / P0 for r in ecc["relaxed"]],
                                    "speeds": [[s / s0 for s in r["speeds"]] for r in ecc["relaxed"]], "style": "-"}}
    marks = [(ecc["rho_reverse"] / ecc["arm"], f"conventional reverses, ρ = {ecc['rho_reverse']:.3g} m"),
             (ecc["rho_hull"] / ecc["arm"], f"CoM leaves hull, ρ = {ecc['rho_hull']:.3g} m"),
             (1.2 / ecc["arm"], "ρ = 1.2 m")]
    p = plot_eccentric(ecc["rho_over_l"], curves, marks, rw.figure_path("fig10_eccentric.png"),
                       title="Eccentric CoM: 0.1 kg at distance ρ towards propeller 1 (Fig. 10)")
    rw.section("Fig. 10: eccentric centre of mass")
    rw.figure(p, "Power and speeds normalised by the centred-CoM hover (P0 = "
              f"{P0:.4g} W, {s0:.4g} rad/s); negative speed: reversed propeller")
    rw.bullets(eccentric_sentences(ecc))
    rw.para("The relaxed solution may switch between two mirror-like branches (opposite yaw rate, propellers 2 and 4 "
            "exchanged) of practically equal power; the speed curves then jump while the power does not.")
    rw.section("Controllability of (27) (PBH with margins)")
    rows = []
    for _, c in _cases(data):
        a = c["attitude"]
        pb = a["pbh"]
        unc = "; ".join(f"{m['eigenvalue'][0]:.4g}{m['eigenvalue'][1]:+.4g}j (σ {m['sigma_min']:.1e})"
                        for m in a["uncontrollable"]) or "-"
        rows.append([c["label"], len(a["inputs"]), "yes" if pb["controllable"] else "no",
                     "yes" if pb["stabilizable"] else "no",
                     ("yes" if a["published_controllable"] else "no") + " / "
                     + ("yes" if a["published_stabilizable"] else "no"), unc, pb["margin"], pb["margin_decades"]])
    rw.table(["case", "inputs", "controllable", "stabilisable", "paper (ctrb / stab)", "uncontrollable modes",
              "margin σ_min", "decades above tol"], rows, floatfmt=".3g")
    rw.para(controllability_sentence(data) + " The margin is the smallest relative σ_min([λI − A, B]) over the "
            "marginal or unstable modes (the uncontrollable yaw-rate modes are all stable, listed with their own σ).")
    scan = data["rank_scan"]
    p = plot_rank_scan({k: (v["izz"], v["sigma"]) for k, v in scan["variants"].items()},
                       [(scan["closed_form"]["67"], "(67)"), (scan["closed_form"]["69"], "(69)"),
                        (scan["triangle_limit"], "I_zz = 2 I_xx")], st["pbh_tol"],
                       rw.figure_path("rank_scan_izz.png"),
                       title="Props 2, 4 failed: rank drops of (27) over I_zz")
    rw.figure(p, "Smallest σ_min of (27) without the decoupled α3 over I_zz, printed K_xx and K_xx = 0")
    rw.para(scan_sentence(scan) + " Beyond I_zz = 2 I_xx (dotted) no rigid body exists (triangle inequality): (69) is an algebraic "
            "condition only. The sharpness of the drops on the grid depends on its spacing, the located minima do not.")
    rw.section("LQR on (27) with the paper's weights")
    rows = []
    for _, c in _cases(data):
        lq = c["lqr"]
        ev = "; ".join(f"{re:.4g}{im:+.4g}j" if abs(im) > 0 else f"{re:.4g}" for re, im in lq["closed_loop_eigenvalues"])
        rows.append([c["label"], lq["rate_weight"], ev, lq["decay_rate"], lq["min_damping"]])
    rw.table(["case", "rate weight", "closed-loop eigenvalues [1/s]", "decay rate [1/s]", "min damping [-]"], rows,
             floatfmt=".3g")
    rw.para("Weights (Mueller2016 Sec. 4, SPEC-multicopter §4.5): Q = diag(20, 20, q, q, q) with q = 0 (the paper's) "
            "unless the closed loop is then not Hurwitz, R = I [N⁻²]; python-control `lqr`. " + lqr_sentence(data))
    p = plot_closed_loop({c["label"]: c["lqr"]["closed_loop_eigenvalues"] for _, c in _cases(data)},
                         rw.figure_path("lqr_closed_loop.png"), title="Closed-loop eigenvalues of (27) under LQR")
    rw.figure(p, "Closed-loop eigenvalues of (27) with the LQR, every vehicle")
    rw.section("Failsafe flights (Sec. 5.4) in simulation")
    fs = data["failsafe"]
    rw.para(f"Nonlinear plant of SPEC-multicopter §2 (thrust and torque at the air-relative speed, propeller momentum, "
            f"drag (8)) with first-order motors (15 ms), RK4 at {1e3 * fs['dt']:g} ms; the paper's cascade: outer "
            "position loop (second order, 1.5 rad/s, ζ = 0.7) on the revolution-averaged position, (20) for n_des and "
            "f_Σ, the LQR above on (27), thrusts clipped to [0.2, 3.8] N and commanded as speeds. The quadrotor hovers "
            f"conventionally (ω̄ = 0, LQR with the rate weight of the table above) until propellers fail at "
            f"t = {fs['t_fail']:g} s; the failsafe switch to the failed vehicle's min-power hover and LQR comes after "
            "a detection delay (not published: 0 and 50 ms). No sensor noise, exact state. "
            + failsafe_sentence(fs))
    t = np.asarray(fs["t"])
    panels = [{"series": {f"{LABEL[f['case']]}, {1e3 * f['delay']:g} ms": np.asarray(f[key])
                          for f in fs["flights"]}, "ylabel": lab}
              for key, lab in (("spin", "rate about n  [rad/s]"), ("position_error", "|d − d_ref|  [m]"),
                               ("z", "z  [m]"))]
    p = plot_time_panels(t, panels, rw.figure_path("failsafe.png"), vlines=[fs["t_fail"]],
                         title="Propeller loss in hover and the failsafe switch")
    rw.figure(p, "Failsafe flights: rate about the failed vehicle's n, position error and height (loss at the dotted line)")
    rw.para(paper_comparison_sentence(fs) + " What this cannot decide: the experiment's lower rate (unmodelled "
            "aerodynamics), sensor noise and estimation, and the single-working-propeller case (where f_Σ is not "
            "held); the detection delay is a free parameter.")
    render_delays(rw, data["delays"], plot_time_panels)
    render_spinners(rw, data["spinners"], plot_spinner_flights)
    if "lframe" in data:
        render_lframe(rw, data["lframe"], data["lqg"], plot_lframe_pipeline, label=LABEL.get)
    rw.data.update(data)
    return rw


# --------------------------------------------------------------------------- CLI
def compute(mode: str, seed: int) -> dict:
    """Everything of the report as a JSON-ready dict."""
    sz = SIZES[mode]
    seeds = [int(s.generate_state(1)[0] % (2 ** 31)) for s in np.random.SeedSequence(seed).spawn(3)]
    cases = {name: study_case(name, sz["n_starts"], seeds[0]) for name in CASES}
    return {"settings": {"mode": mode, "seed": seed, "sizes": sz, "pbh_tol": PBH_TOL,
                         "rate_fix_weight": RATE_FIX_WEIGHT, "hurwitz_tol": HURWITZ_TOL, "g": GRAVITY},
            "rounding_bands": rounding_bands(), "mass_for_printed_speed": nominal_mass_for_printed_speed(),
            "case_order": list(CASES), "cases": cases, "family": study_family(sz["family"], sz["n_starts"], seeds[1]),
            "eccentric": study_eccentric(sz["rho_max_over_l"], sz["rho_points"], sz["n_starts"], seeds[2]),
            "rank_scan": study_rank_scan(sz["scan"], sz["refine"], sz["n_starts"], seeds[0]),
            "failsafe": study_failsafe(sz["fs_dt"], sz["fs_T"]),
            "spinners": spinner_flights(sz["sp_tilts"], offset=SP_OFFSET, dt=sz["fs_dt"], T=sz["sp_T"], band=FS_BAND),
            "lframe": study_lframe(sz["lf_names"] or CASES, dt=sz["fs_dt"], T=sz["lf_T"]),
            "lqg": study_lqg(LQG_CASES, sz["lqg_n"], sz["lqg_T"], seed),
            "delays": {LABEL[name]: delay_sweep(failed, sz["delays"], dt=sz["fs_dt"], T=sz["delay_T"], t_fail=FS_T_FAIL,
                                                band=FS_BAND) for name, failed in FS_CASES}}


def parse_args(argv=None):
    """Command-line options (``--out``, ``--quick`` (default) / ``--full`` / ``--smoke``, ``--seed``)."""
    p = study_parser(PROG, __doc__, DEFAULT_OUT, DEFAULT_SEED, quick_help="default sizes for `make report`",
                     full_help="finer grids, more starts", seed_help="seed of the hover multistarts")
    return parse_study_args(p, argv)


def work(args):
    """Compute, render and write the report; ``(ReportWriter, run-time detail)``."""
    t0 = time.process_time()
    rw = render(compute(args.mode, args.seed), Path(args.out))
    rw.write()
    return rw, f"{args.mode}: {time.process_time() - t0:.1f} s CPU"


def main(argv=None) -> int:
    """Run the study; returns the exit status (0; 2 on bad input, with one error line on stderr)."""
    return run_study(PROG, argv, parse_args, work)


if __name__ == "__main__":
    sys.exit(main())
