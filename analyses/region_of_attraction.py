#!/usr/bin/env python
"""Region of attraction of the saturated LQR closed loop: LMI certificate vs nonlinear simulations, and the hand launch.

For the monospinner (Zhang2019, motor-augmented 12-state LQR), bernardes2023 (position-holding
11-state LQR) and bernardes2023 with the reference code's rotor-gyro term (LQR on its own
linearisation): an invariant ellipsoid of the linearised loop with a symmetric input box
(Hu & Lin (2001) Thm 7.1.2, :func:`spinlin.studies.roa.lmi_roa`), the largest converging radius of the
nonlinear loop along seeded random and named directions (:func:`spinlin.studies.roa.empirical_radii`),
and the hand-launch claim of Zhang2019 Sec. 7.2 (30 % angular-velocity and 20° roll/pitch
deviations) in numbers.  Writes ``OUT/report.md``, ``OUT/data.json`` and figures::

    python analyses/region_of_attraction.py --out reports/region_of_attraction [--quick|--full|--smoke] [--seed N]

Every number comes from the library (:mod:`spinlin.studies.roa`, :mod:`spinlin.sim.simulation`); this script
picks the directions and sizes and renders.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from pathlib import Path

import numpy as np

from spinlin.studies.benchmark import settling_time
from spinlin.model.catalogue import bernardes2023, monospinner
from spinlin.analysis.lqr import lqr_for_vehicle
from spinlin.report.plotting_roa import plot_hand_launch, plot_radius_ratios, plot_roa_planes
from spinlin.report import ReportWriter, add_size_modes, size_mode, OneLineParser
from spinlin.studies.stats import proportion
from spinlin.studies import roa

PROG = "region_of_attraction"
DEFAULT_OUT = "reports/region_of_attraction"
DEFAULT_SEED = 72  # Zhang2019 Sec. 7.2

#: Sizes per mode. "quick" is what ``make report`` runs (<= ~60 s on 2 cores), "full" the larger
#: study, "smoke" the test-suite size (numbers not meaningful).
SIZES = {
    "smoke": {"variants": ("monospinner", "bernardes2023"), "n_random": 4, "n_plane": 4, "n_grid": 4, "refine": 1,
              "duration": 6.0, "n_boundary": 6, "linear_duration": 4.0, "n_mc": 8, "launch_refine": 1,
              "objectives": ("shape",)},
    "quick": {"variants": ("monospinner", "bernardes2023", "bernardes2023_refgyro"), "n_random": 24, "n_plane": 12,
              "n_grid": 8, "refine": 3, "duration": 10.0, "n_boundary": 32, "linear_duration": 10.0, "n_mc": 200,
              "launch_refine": 4, "objectives": ("shape", "logdet")},
    "full": {"variants": ("monospinner", "bernardes2023", "bernardes2023_refgyro"), "n_random": 96, "n_plane": 24,
             "n_grid": 10, "refine": 4, "duration": 15.0, "n_boundary": 128, "linear_duration": 15.0, "n_mc": 1000,
             "launch_refine": 5, "objectives": ("shape", "logdet")},
}

VARIANTS = {
    "monospinner": ("monospinner (Zhang2019), 12-state LQR", lambda: monospinner()),
    "bernardes2023": ("bernardes2023, 11-state LQR", lambda: bernardes2023()),
    "bernardes2023_refgyro": ("bernardes2023, gyro 'reference-code', own LQR",
                              lambda: bernardes2023().replace(gyro="reference-code")),
}

#: Zhang2019 Sec. 7.2 / Fig. 9: "about 30 % deviation of the equilibrium angular velocity and about
#: 20° deviation in roll and pitch" at the hand launch.
LAUNCH_SPIN = 0.30
LAUNCH_TILT_DEG = 20.0
LAUNCH_SPEED_MAX = 1.0  # m/s, set C of the Monte Carlo (assumption: not in the paper)
EPS = 1e-3  # LMI decay margin [1/s]
TILT_SETTLE_DEG = 2.0


# --------------------------------------------------------------------------- helpers
def _unit(n: int, i: int) -> np.ndarray:
    e = np.zeros(n)
    e[i] = 1.0
    return e


def _plane_dirs(u1: np.ndarray, u2: np.ndarray, n: int) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n
    return np.cos(a)[:, None] * u1[None, :] + np.sin(a)[:, None] * u2[None, :]


def _planes(model, scales):
    """The two display planes: scaled unit vectors (u1, u2) and the physical vectors per display unit."""
    n = model.n_states
    i_phi, i_th, i_r = model.index("phi"), model.index("theta"), model.index("r")
    wbar = model.hover.omega_bar
    diag = (_unit(n, i_phi) + _unit(n, i_th)) / math.sqrt(2.0)
    return {
        "phi_theta": {"u": (_unit(n, i_phi), _unit(n, i_th)),
                      "U": np.stack([_unit(n, i_phi) * math.pi / 180, _unit(n, i_th) * math.pi / 180], axis=1),
                      "xlabel": "roll δφ  [deg]", "ylabel": "pitch δθ  [deg]"},
        "tilt_spin": {"u": (diag, _unit(n, i_r)),  # scales: angles 1 rad, r omega_bar -> already unit in z
                      "U": np.stack([diag * math.pi / 180, _unit(n, i_r) * wbar], axis=1),
                      "xlabel": "tilt along δφ = δθ  [deg]", "ylabel": "spin-rate error δr / ω̄  [-]"},
    }


def _plane_coords(U: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.linalg.lstsq(U, np.asarray(x, float).T, rcond=None)[0].T


def _named_lmi(E: roa.EllipsoidROA, model, planes) -> dict:
    n = model.n_states
    wbar = model.hover.omega_bar
    idx = model.index
    tilt_form = E.slice_form(planes["phi_theta"]["U"])  # 1/deg^2
    vU = np.stack([_unit(n, idx("v_x")), _unit(n, idx("v_y"))], axis=1)
    Q = np.linalg.inv(E.P)  # projections: max of |c^T x| over E is sqrt(c^T Q c)
    ia = [idx("phi"), idx("theta")]
    iv = [idx("v_x"), idx("v_y")]
    proj = {
        "roll_projection_deg": math.degrees(math.sqrt(Q[idx("phi"), idx("phi")])),
        "tilt_projection_deg": math.degrees(math.sqrt(np.linalg.eigvalsh(Q[np.ix_(ia, ia)])[-1])),
        "spin_projection_fraction": math.sqrt(Q[idx("r"), idx("r")]) / wbar,
        "v_horizontal_projection": math.sqrt(np.linalg.eigvalsh(Q[np.ix_(iv, iv)])[-1]),
    }
    return proj | {
        "roll_deg": math.degrees(float(E.radius_along(_unit(n, idx("phi"))))),
        "pitch_deg": math.degrees(float(E.radius_along(_unit(n, idx("theta"))))),
        "tilt_min_deg": float(1.0 / math.sqrt(np.linalg.eigvalsh(tilt_form)[-1])),
        "spin_fraction": float(E.radius_along(_unit(n, idx("r")))) / wbar,
        "v_x": float(E.radius_along(_unit(n, idx("v_x")))),
        "v_y": float(E.radius_along(_unit(n, idx("v_y")))),
        "v_horizontal_min": float(1.0 / math.sqrt(np.linalg.eigvalsh(E.slice_form(vU))[-1])),
        "alpha": E.alpha,
        "volume_radius": E.volume_radius,
    }


def _stats(ratio: np.ndarray, censored: np.ndarray) -> dict:
    r = ratio[~censored]
    lb = ratio[censored]
    return {
        "n": int(ratio.size), "n_censored": int(censored.sum()),
        "min": float(r.min()) if r.size else None, "median": float(np.median(r)) if r.size else None,
        "max": float(r.max()) if r.size else None,
        "censored_lower_bound_min": float(lb.min()) if lb.size else None,
        "fraction_ge_1": float(np.mean(ratio >= 1.0)),  # censored entries: lower bounds (>= 1 counts)
        "n_below_1_uncensored": int(np.sum(r < 1.0)),
    }


# --------------------------------------------------------------------------- per vehicle
def study_vehicle(key: str, sizes: dict, rng: np.random.Generator) -> dict:
    """LMI ellipsoids, empirical radii and the boundary checks for one vehicle variant."""
    label, make = VARIANTS[key]
    v = make()
    design = lqr_for_vehicle(v)
    model = design.model
    n = model.n_states
    box = roa.input_box(v, model.hover, model.inputs)
    scales = roa.default_scales(model.states, model.hover.omega_bar, box.u_max)
    caps = roa.default_caps(model.states, model.hover.omega_bar, box.u_max)
    ells = {obj: roa.design_roa(design, box=box, scales=scales, objective=obj, eps=EPS) for obj in sizes["objectives"]}
    E = ells["shape"]
    planes = _planes(model, scales)

    # directions (unit in scaled coordinates): seeded random, along random points of the LMI boundary
    # (x = L^-T e: these favour the long axes of E), the two display planes, +-v_x, +-v_y
    xb = E.boundary_points(sizes["n_boundary"], rng)
    zb = xb / scales[None, :]
    groups = {"random": roa.random_directions(sizes["n_random"], n, rng),
              "lmi_boundary": zb / np.linalg.norm(zb, axis=1, keepdims=True)}
    for pk, pl in planes.items():
        groups[pk] = _plane_dirs(*pl["u"], sizes["n_plane"])
    groups["velocity"] = np.stack([_unit(n, model.index("v_x")), -_unit(n, model.index("v_x")),
                                   _unit(n, model.index("v_y")), -_unit(n, model.index("v_y"))])
    D = np.concatenate(list(groups.values()))
    glabels = np.concatenate([[g] * len(d) for g, d in groups.items()])
    r_lmi = E.radius_along(D * scales[None, :])
    crit = roa.ConvergenceCriterion(duration=sizes["duration"])
    emp = roa.empirical_radii(design, D, scales, r_start=0.5 * r_lmi, caps=caps, n_grid=sizes["n_grid"],
                              refine=sizes["refine"], criterion=crit)
    ratio = emp.radius / r_lmi
    sel = {g: glabels == g for g in groups}

    # named empirical radii (physical units): plane points at 0, 90, 180, 270 deg
    q = sizes["n_plane"] // 4
    pt = emp.points()

    def _emp(i, conv):
        return {"value": float(conv(pt[i])), "censored": bool(emp.censored[i]), "cap": float(conv(D[i] * emp.cap[i] * scales))}

    off = {g: int(np.flatnonzero(sel[g])[0]) for g in groups}
    ip, it_, ir = model.index("phi"), model.index("theta"), model.index("r")
    wbar = model.hover.omega_bar
    named_emp = {
        "roll+_deg": _emp(off["phi_theta"], lambda x: math.degrees(x[ip])),
        "pitch+_deg": _emp(off["phi_theta"] + q, lambda x: math.degrees(x[it_])),
        "roll-_deg": _emp(off["phi_theta"] + 2 * q, lambda x: -math.degrees(x[ip])),
        "pitch-_deg": _emp(off["phi_theta"] + 3 * q, lambda x: -math.degrees(x[it_])),
        "tilt_diag+_deg": _emp(off["tilt_spin"], lambda x: math.degrees(math.hypot(x[ip], x[it_]))),
        "spin+_fraction": _emp(off["tilt_spin"] + q, lambda x: x[ir] / wbar),
        "tilt_diag-_deg": _emp(off["tilt_spin"] + 2 * q, lambda x: math.degrees(math.hypot(x[ip], x[it_]))),
        "spin-_fraction": _emp(off["tilt_spin"] + 3 * q, lambda x: -x[ir] / wbar),
        "v_x+": _emp(off["velocity"], lambda x: x[model.index("v_x")]),
        "v_x-": _emp(off["velocity"] + 1, lambda x: -x[model.index("v_x")]),
        "v_y+": _emp(off["velocity"] + 2, lambda x: x[model.index("v_y")]),
        "v_y-": _emp(off["velocity"] + 3, lambda x: -x[model.index("v_y")]),
    }

    # saturated LINEAR loop from points on the boundary of E (Hu & Lin (2001) Thm 7.1.2: V decreases)
    t_lin, X_lin = roa.simulate_saturated_linear(model.A, model.B, design.K, box.u_max, xb, sizes["linear_duration"])
    V = E.value(X_lin)
    linear = {"n": int(xb.shape[0]), "duration": sizes["linear_duration"],
              "max_V_over_V0": float(np.max(V / V[:, :1])),
              "max_increase_step": float(np.max(np.diff(V, axis=1))),
              "max_final_V": float(np.max(V[:, -1])),
              "max_final_norm_scaled": float(np.max(np.linalg.norm(X_lin[:, -1] / scales, axis=1)))}
    # NONLINEAR loop from the same boundary points, pulled in along their ray to the physical caps where
    # they lie outside (t = min(1, cap factor): the points stay in E)
    tb = np.minimum(1.0, roa.direction_caps(zb, scales, caps))
    ok_b = roa.converges(design, xb * tb[:, None], scales, crit)
    on = tb >= 1.0
    nonlinear_boundary = {"n_total": int(xb.shape[0]), "n_on_boundary": int(on.sum()), "n_converged": int(ok_b.sum()),
                          "n_converged_on_boundary": int(ok_b[on].sum())}

    # plane figure data (display units)
    plane_data = {}
    for pk, pl in planes.items():
        m_ = sel[pk]
        plane_data[pk] = {
            "points": _plane_coords(pl["U"], pt[m_]), "censored": emp.censored[m_],
            "cap": _plane_coords(pl["U"], D[m_] * emp.cap[m_, None] * scales[None, :]),
            "ellipses": {obj: e.slice_form(pl["U"]) for obj, e in ells.items()},
        }

    hover_A_max_re = float(np.max(np.linalg.eigvals(model.A).real))
    return {
        "key": key, "label": label, "vehicle": v, "design": design, "model": model, "box": box, "scales": scales,
        "caps": caps, "ells": ells, "planes": planes, "plane_data": plane_data, "directions": D, "groups": glabels,
        "r_lmi": r_lmi, "emp": emp, "ratio": ratio, "named_lmi": {o: _named_lmi(e, model, planes) for o, e in ells.items()},
        "named_emp": named_emp, "linear": linear, "nonlinear_boundary": nonlinear_boundary,
        "stats": {g: _stats(ratio[sel[g]], emp.censored[sel[g]]) for g in groups} | {"all": _stats(ratio, emp.censored)},
        "open_loop_max_re": hover_A_max_re, "criterion": crit,
    }


# --------------------------------------------------------------------------- hand launch (Zhang2019 Sec. 7.2)
def hand_launch(res_mono: dict, sizes: dict, rng: np.random.Generator) -> dict:
    """Zhang2019 Sec. 7.2 hand launch: LMI values, corner runs, largest scale, Monte Carlo."""
    design, model, E, scales = res_mono["design"], res_mono["model"], res_mono["ells"]["shape"], res_mono["scales"]
    crit = res_mono["criterion"]
    tilt = math.radians(LAUNCH_TILT_DEG)
    signs = np.array(list(itertools.product((1, -1), repeat=3)))  # (spin, roll, pitch)
    xc = roa.hand_launch_deviation(model, signs[:, 1] * tilt, signs[:, 2] * tilt, 1 + LAUNCH_SPIN * signs[:, 0])
    labels = [f"{1 + LAUNCH_SPIN * s:.1f}ω̄, φ {r * LAUNCH_TILT_DEG:+.0f}°, θ {p * LAUNCH_TILT_DEG:+.0f}°" for s, r, p in signs]
    vals = {obj: e.value(xc) for obj, e in res_mono["ells"].items()}
    crit1 = roa.ConvergenceCriterion(duration=crit.duration, tol=crit.tol, tilt_deg=crit.tilt_deg,
                                     exit_radius=crit.exit_radius, max_rate_factor=crit.max_rate_factor, record_every=1)
    ok_c, (res_c, xcl_c) = roa.converges(design, xc, scales, crit1, return_result=True)
    tilt_c = np.degrees(roa.cl_tilt(xcl_c))
    ts_c = settling_time(res_c.t, tilt_c, TILT_SETTLE_DEG)
    # largest scale s of each corner that still recovers (same radius search, along the corner directions)
    zc = xc / scales[None, :]
    nz = np.linalg.norm(zc, axis=1)
    lmi_scale = 1.0 / np.sqrt(vals["shape"])
    emp = roa.empirical_radii(design, zc / nz[:, None], scales, r_start=0.5 * lmi_scale * nz, caps=res_mono["caps"],
                              n_grid=sizes["n_grid"], refine=sizes["launch_refine"], criterion=crit)
    scale = emp.radius / nz
    # Monte Carlo: A = the paper's magnitudes with random signs; B = uniform in the box; C = B + throw velocity
    N = sizes["n_mc"]
    kA = rng.uniform(1 - LAUNCH_SPIN, 1 + LAUNCH_SPIN, N)
    rA = tilt * rng.choice([-1.0, 1.0], N)
    pA = tilt * rng.choice([-1.0, 1.0], N)
    kB = rng.uniform(1 - LAUNCH_SPIN, 1 + LAUNCH_SPIN, N)
    rB = rng.uniform(-tilt, tilt, N)
    pB = rng.uniform(-tilt, tilt, N)
    kC = rng.uniform(1 - LAUNCH_SPIN, 1 + LAUNCH_SPIN, N)
    rC = rng.uniform(-tilt, tilt, N)
    pC = rng.uniform(-tilt, tilt, N)
    sp = rng.uniform(0.0, LAUNCH_SPEED_MAX, N)
    az = rng.uniform(0.0, 2 * np.pi, N)
    vC = np.stack([sp * np.cos(az), sp * np.sin(az), np.zeros(N)], axis=1)
    x_mc = np.concatenate([roa.hand_launch_deviation(model, rA, pA, kA), roa.hand_launch_deviation(model, rB, pB, kB),
                           roa.hand_launch_deviation(model, rC, pC, kC, vC)])
    crit10 = roa.ConvergenceCriterion(duration=crit.duration, tol=crit.tol, tilt_deg=crit.tilt_deg,
                                      exit_radius=crit.exit_radius, max_rate_factor=crit.max_rate_factor, record_every=10)
    ok_mc, (res_mc, xcl_mc) = roa.converges(design, x_mc, scales, crit10, return_result=True)
    ts_mc = settling_time(res_mc.t, np.degrees(roa.cl_tilt(xcl_mc)), TILT_SETTLE_DEG)
    inside_mc = E.contains(x_mc)
    sets = {}
    for j, (name, desc, k_) in enumerate((
            ("A", f"φ, θ = ±{LAUNCH_TILT_DEG:g}° (random signs), ω = k ω̄_B, k ~ U[{1 - LAUNCH_SPIN:g}, {1 + LAUNCH_SPIN:g}], at rest", kA),
            ("B", f"φ, θ ~ U[−{LAUNCH_TILT_DEG:g}°, {LAUNCH_TILT_DEG:g}°], k ~ U[{1 - LAUNCH_SPIN:g}, {1 + LAUNCH_SPIN:g}], at rest", kB),
            ("C", f"as B plus a horizontal velocity, |v| ~ U[0, {LAUNCH_SPEED_MAX:g}] m/s, uniform direction", kC))):
        s_ = slice(j * N, (j + 1) * N)
        ok = ok_mc[s_]
        k_succ = int(ok.sum())
        est = proportion(ok)
        lo, hi = est.low, est.high
        ts = ts_mc[s_][ok]
        under, over = k_ < 1.0, k_ >= 1.0
        sets[name] = {"description": desc, "n": N, "successes": k_succ, "fraction": k_succ / N, "wilson95": [lo, hi],
                      "settle_median": float(np.median(ts)) if ts.size else None,
                      "settle_p90": float(np.percentile(ts, 90)) if ts.size else None,
                      "settle_max": float(np.max(ts)) if ts.size else None,
                      "fraction_under_spin": float(np.mean(ok[under])) if under.any() else None,
                      "fraction_over_spin": float(np.mean(ok[over])) if over.any() else None,
                      "n_inside_lmi": int(inside_mc[s_].sum())}
    return {
        "signs": signs, "labels": labels, "x": xc, "values": vals, "lmi_scale": lmi_scale, "ok": ok_c, "settle": ts_c,
        "t": res_c.t, "tilt_deg": tilt_c, "scale": scale, "scale_censored": emp.censored, "scale_cap": emp.cap / nz,
        "sets": sets, "mc": {"A": {"roll_deg": np.degrees(rA), "pitch_deg": np.degrees(pA), "spin_factor": kA, "ok": ok_mc[:N]},
                             "B": {"roll_deg": np.degrees(rB), "pitch_deg": np.degrees(pB), "spin_factor": kB,
                                   "ok": ok_mc[N:2 * N]}},
    }


def verdict(h: dict) -> str:
    """Plain verdict on Zhang2019's "large region of attraction" from the hand-launch numbers."""
    A = h["sets"]["A"]
    worst = float(np.min(h["scale"]))
    fac = np.sqrt(h["values"]["shape"])
    lo = A["wilson95"][0]
    if lo >= 0.95 and worst >= 1.0:
        head = "Supported"
    elif A["fraction"] >= 0.5:
        head = "Partly supported"
    else:
        head = "Not supported"
    return (f"{head}. The paper's launch states (30 % spin-rate, 20° roll and 20° pitch) lie {fac.min():.2f}–"
            f"{fac.max():.2f}× outside the LMI ellipsoid (x^T P x = {h['values']['shape'].min():.2f}–"
            f"{h['values']['shape'].max():.2f}), so the certificate does not cover them. In the nonlinear loop "
            f"{int(h['ok'].sum())} of 8 launch corners recover; with random signs and k ~ U[0.7, 1.3] "
            f"{A['successes']}/{A['n']} launches recover ({100 * A['fraction']:.1f} %, 95 % Wilson "
            f"[{100 * A['wilson95'][0]:.1f}, {100 * A['wilson95'][1]:.1f}] %). The largest recovering scale of "
            f"(30 %, 20°, 20°) is {worst:.2f} in the worst corner and {np.median(h['scale']):.2f} in the median "
            f"one; per corner the nonlinear ROA reaches {np.min(h['scale'] / h['lmi_scale']):.1f}–"
            f"{np.max(h['scale'] / h['lmi_scale']):.1f}× the LMI certificate along the launch direction.")


def findings(r: dict) -> str:
    """One generated sentence per vehicle: how the nonlinear radii compare with the LMI certificate."""
    st, sb = r["stats"]["random"], r["stats"]["lmi_boundary"]
    nb = r["nonlinear_boundary"]
    L = r["named_lmi"]["shape"]
    parts = [f"**{r['label']}**: LMI radius {L['tilt_min_deg']:.3g}° of tilt, {L['spin_fraction']:.3g} ω̄ of spin-rate "
             f"error, {L['v_horizontal_min']:.3g} m/s of horizontal velocity (each alone)."]
    if st["min"] is not None:
        parts.append(f"Along {st['n'] - st['n_censored']} uncensored uniform random directions the nonlinear radius is "
                     f"{st['min']:.2f}–{st['max']:.2f}× the LMI radius (median {st['median']:.2f})"
                     + (f"; {st['n_censored']} more converged up to the physical cap." if st["n_censored"] else "."))
    else:
        parts.append(f"Along all {st['n']} uniform random directions the nonlinear loop converged up to the physical "
                     f"cap (censored: ratios ≥ cap/LMI radius ≥ {st['censored_lower_bound_min']:.2f}; where this is "
                     "< 1 the cap lies inside the certificate).")
    if sb["min"] is not None and sb["n_below_1_uncensored"]:
        parts.append(f"Along the long axes of E (directions of ∂E samples) the nonlinear loop fails *inside* E in "
                     f"{sb['n_below_1_uncensored']} of {sb['n'] - sb['n_censored']} uncensored directions (ratio "
                     f"{sb['min']:.2f}–{sb['max']:.2f})"
                     + (f"; from ∂E itself {nb['n_converged_on_boundary']} of {nb['n_on_boundary']} points inside the "
                        "caps converged" if nb["n_on_boundary"] else "")
                     + ": the certificate of the linearised loop is not an inner estimate of the nonlinear ROA there.")
    else:
        parts.append(f"From {nb['n_total']} points of E (∂E samples pulled in to the caps) {nb['n_converged']} converged "
                     "in the nonlinear loop.")
    return " ".join(parts)


# --------------------------------------------------------------------------- rendering
def _fmt_emp(e: dict, fmt: str = ".3g") -> str:
    return ("≥ " if e["censored"] else "") + format(e["value"], fmt)


# Each ``_section_*`` writes one report section into ``rw``; ``_store_data`` fills ``rw.data``.
def _section_summary(rw: ReportWriter, results: dict, hl: dict | None) -> None:
    keys = list(results)
    rw.section("Summary")
    rows = []
    for k in keys:
        r = results[k]
        L = r["named_lmi"]["shape"]
        st = r["stats"]["random"]
        sb = r["stats"]["lmi_boundary"]
        ne = r["named_emp"]
        rows.append([r["label"], L["tilt_min_deg"], L["roll_deg"], L["spin_fraction"], L["v_horizontal_min"],
                     f"{_fmt_emp(ne['roll+_deg'])} / {_fmt_emp(ne['roll-_deg'])}",
                     f"{_fmt_emp(ne['spin+_fraction'])} / {_fmt_emp(ne['spin-_fraction'])}",
                     f"{_fmt_emp(ne['v_x+'])} / {_fmt_emp(ne['v_x-'])}",
                     "—" if st["min"] is None else f"{st['min']:.2f} / {st['median']:.2f} / {st['max']:.2f}",
                     f"{st['n_censored']}/{st['n']}",
                     "—" if sb["min"] is None else f"{sb['min']:.2f} / {sb['median']:.2f} / {sb['max']:.2f}",
                     f"{sb['n_censored']}/{sb['n']}"])
    rw.table(["vehicle", "LMI tilt (min over φ,θ) [deg]", "LMI roll [deg]", "LMI spin error [·ω̄]",
              "LMI horiz. velocity (min) [m/s]", "nonlinear roll +/− [deg]", "nonlinear spin error +/− [·ω̄]",
              "nonlinear v_x +/− [m/s]", "ratio nonlinear/LMI min/median/max (random dirs, uncensored)",
              "censored", "ratio along ∂E samples (uncensored)", "censored"], rows, floatfmt=".3g",
             caption="LMI radii (objective 'shape') and nonlinear radii along named directions; '≥' = converged up to the physical cap")
    rw.bullets([findings(results[k]) for k in keys])
    if hl is not None:
        rw.para("**Hand launch (Zhang2019 Sec. 7.2).** " + verdict(hl))


def _section_method(rw: ReportWriter, results: dict, sizes: dict) -> None:
    keys = list(results)
    rw.section("Method")
    crit = results[keys[0]]["criterion"]
    c0, m0 = results[keys[0]]["caps"], results[keys[0]]["model"]
    w0 = m0.hover.omega_bar
    rw.bullets([
        "**Plant and controller.** Continuous LQR of `spinlin.analysis.lqr.lqr_for_vehicle` (Zhang2019 Sec. 4 weights) on the "
        "reduced model (monospinner with the motor state, (43)/(58); bernardes2023 11 states, thrust-vector input in C). "
        "Nonlinear runs: `spinlin.sim.simulation.simulate`, RK4 at 1 ms, `LQRController` at 1 kHz, ideal sensors, the "
        "vehicle's real actuator limits (fixed-axis: command clipped to [f_min, f_max]; swashplateless: α ≤ α_max and "
        "rotor speed in the band × Ω_h; the values are listed in each vehicle's section).",
        "**LMI certificate** (Hu & Lin (2001) Thm 7.1.2; Tarbouriech et al. (2011) generalized sector condition): "
        "with Q = P⁻¹, Y = H Q, for all 2^m diagonal 0/1 matrices D_i: sym(A Q + B(−D_i K Q − (I − D_i) Y)) ⪯ −2ε Q "
        f"(ε = {EPS:g} 1/s: V = xᵀPx decays at least like e^(−2εt)), and [[u_max,j², y_j], [y_jᵀ, Q]] ⪰ 0 (E(P) inside "
        "the linear region |h_j x| ≤ u_max,j of the auxiliary feedback). Solved with cvxpy/CLARABEL in scaled "
        "coordinates; after the solve (Q, Y) is rescaled so that the linear-region condition holds exactly and the "
        "vertex inequalities are re-checked (`checks` in data.json).",
        "**Scaling** z = x / scales: positions 1 m, velocities 1 m/s, angles 1 rad, body rates ω̄ (so 0.3 = 30 % "
        "spin-rate error), motor force u_max. All 'scaled radii' below are Euclidean norms of z.",
        "**Objective** 'shape' (default, used for the ratios): maximise β = α² subject to Q_z ⪰ β I, i.e. the "
        "largest ball of radius α in z inside E (Hu & Lin Sec. 7.1.2 with a ball as shape reference set). "
        "'logdet' (quick/full only): maximise log det Q_z (volume). Both are reported: α, the volume-equivalent "
        "radius det(S P S)^(−1/2n), and radii along named directions, radius_along(d) = 1/√(dᵀPd).",
        "**Input box** (symmetric, inside the admissible set): monospinner u_max = min(f̄ − f_min, f_max − f̄); "
        "bernardes2023: the box |F_x|,|F_y| ≤ a, |F_z| ≤ c about f̄ e_z of maximum volume a²c inside {tilt ≤ α_max, "
        "k_f(b_lo Ω_h)² ≤ |F| ≤ k_f(b_hi Ω_h)²} (tilt ≤ √2 a/(f̄ − c), |F| ∈ [f̄ − c, √(2a² + (f̄ + c)²)]).",
        f"**Empirical ROA.** Seeded random unit directions d in z ({sizes['n_random']} per vehicle, uniform on the "
        f"sphere), the directions of {sizes['n_boundary']} random points of ∂E (x = L⁻ᵀe with P = LLᵀ, e uniform: "
        f"these favour the long axes of E, where a certificate of the linearisation is most likely to fail), "
        f"{sizes['n_plane']} directions in each display plane and ±v_x, ±v_y. Per direction a geometric grid of "
        f"{sizes['n_grid']} radii from ½ × the LMI radius to the physical cap, all in ONE batch; the radius is the "
        f"largest grid radius with all smaller ones converging, then {sizes['refine']} batched bisection rounds "
        "(geometric midpoint). This assumes the ROA is star-shaped along each ray.",
        f"**Convergence** after {crit.duration:g} s: the run completed (no NaN, not farther than {crit.exit_radius:g} m, "
        f"|ω| ≤ {crit.max_rate_factor:g} ω̄), final scaled deviation ‖z‖ < {crit.tol:g} and spin-axis tilt "
        f"arccos(cos φ cos θ) < {crit.tilt_deg:g}°. Slow recoveries (> the run length) count as failures (conservative).",
        "**Physical caps** of the search (initial states stay meaningful, `spinlin.studies.roa.default_caps`): "
        f"|s| ≤ {c0[m0.index('s_x')]:g} m, |v| ≤ {c0[m0.index('v_x')]:g} m/s, |φ|, |θ| ≤ "
        f"{math.degrees(c0[m0.index('phi')]):g}°, |p|, |q| ≤ {c0[m0.index('p')] / w0:g} ω̄, |δr| ≤ "
        f"{c0[m0.index('r')] / w0:g} ω̄ (no spin reversal), |δf_P| ≤ u_max. A direction where every radius up to the "
        "cap converged is *censored*: its nonlinear radius (and ratio) is only a lower bound.",
        "**Initial states** from the deviation: `spinlin.analysis.frames.from_cl` at t = 0 with δψ = 0 (the models have no yaw "
        "state) and δf_P = 0 when the model has no motor state.",
        "**Assumptions.** The LMI certificate is for the *linearised* plant with the symmetric box saturation only; "
        "it is not a proof for the nonlinear plant (whose actuator set is larger than the box but saturates "
        "differently) — the simulations are the check. No sensor noise, no disturbance, no Kalman filter.",
    ])


def _vehicle_lmi_table(rw: ReportWriter, r: dict) -> None:
    """Radii and checks of each LMI ellipsoid of one vehicle."""
    hdr = ["quantity"] + [f"LMI '{o}'" for o in r["ells"]]
    ells = r["ells"]
    rows = []
    for name, kk, fmt in (("α (largest scaled ball) [-]", "alpha", ".3g"),
                          ("volume-equivalent radius [-]", "volume_radius", ".3g"),
                          ("roll δφ [deg]", "roll_deg", ".3g"), ("pitch δθ [deg]", "pitch_deg", ".3g"),
                          ("tilt, min over the (φ, θ) plane [deg]", "tilt_min_deg", ".3g"),
                          ("spin-rate error δr [·ω̄]", "spin_fraction", ".3g"),
                          ("v_x [m/s]", "v_x", ".3g"), ("v_y [m/s]", "v_y", ".3g"),
                          ("horizontal velocity, min [m/s]", "v_horizontal_min", ".3g"),
                          ("max |δφ| over E (projection) [deg]", "roll_projection_deg", ".3g"),
                          ("max tilt over E (projection, φ-θ plane) [deg]", "tilt_projection_deg", ".3g"),
                          ("max |δr| over E (projection) [·ω̄]", "spin_projection_fraction", ".3g"),
                          ("max horizontal speed over E (projection) [m/s]", "v_horizontal_projection", ".3g")):
        rows.append([name] + [r["named_lmi"][o][kk] for o in ells])
    rows.append(["solver status"] + [ells[o].status for o in ells])
    rows.append(["certified decay rate [1/s]"] + [ells[o].checks["certified_decay"] for o in ells])
    rows.append(["max_j h_j Q h_jᵀ / u_max,j²"] + [ells[o].checks["max_linear_region"] for o in ells])
    rw.table(hdr, rows, floatfmt=".4g", caption="LMI ellipsoid")


def _vehicle_named_table(rw: ReportWriter, r: dict) -> None:
    """Nonlinear radii along the named directions of one vehicle."""
    ne = r["named_emp"]
    rw.table(["direction", "+", "−", "cap"],
             [["roll δφ [deg]", _fmt_emp(ne["roll+_deg"]), _fmt_emp(ne["roll-_deg"]), ne["roll+_deg"]["cap"]],
              ["pitch δθ [deg]", _fmt_emp(ne["pitch+_deg"]), _fmt_emp(ne["pitch-_deg"]), ne["pitch+_deg"]["cap"]],
              ["tilt along δφ = δθ [deg]", _fmt_emp(ne["tilt_diag+_deg"]), _fmt_emp(ne["tilt_diag-_deg"]),
               ne["tilt_diag+_deg"]["cap"]],
              ["spin-rate error [·ω̄]", _fmt_emp(ne["spin+_fraction"]), _fmt_emp(ne["spin-_fraction"]),
               ne["spin+_fraction"]["cap"]],
              ["v_x [m/s]", _fmt_emp(ne["v_x+"]), _fmt_emp(ne["v_x-"]), ne["v_x+"]["cap"]],
              ["v_y [m/s]", _fmt_emp(ne["v_y+"]), _fmt_emp(ne["v_y-"]), ne["v_y+"]["cap"]]],
             floatfmt=".3g", align=["l", "r", "r", "r"],
             caption="Nonlinear closed loop: largest converging deviation along named directions (± sign)")


def _section_vehicle(rw: ReportWriter, r: dict) -> None:
    model = r["model"]
    rw.section(r["label"])
    box = r["box"]
    v_ = r["vehicle"]
    lim = (f"thrust command clipped to [{v_.f_min:.4g}, {v_.f_max:.4g}] N" if v_.kind == "fixed-axis" else
           f"α ≤ {math.degrees(v_.alpha_max):.4g}°, rotor speed in [{v_.rotor_speed_band[0]:g}, "
           f"{v_.rotor_speed_band[1]:g}] Ω_h (Ω_h = {box.limits['Omega_h']:.5g} rad/s), i.e. |F| in "
           f"[{box.limits['f_lo']:.4g}, {box.limits['f_hi']:.4g}] N")
    rw.para(f"Actuator limits: {lim}. "
            f"Input box: u_max = {', '.join(f'{n} {u:.4g} N' for n, u in zip(box.inputs, box.u_max))} "
            f"({box.rule}). Hover f̄ = {model.hover.thrust:.4g} N, ω̄ = {model.hover.omega_bar:.4g} rad/s. "
            f"Largest real part of the open-loop eigenvalues of A: {r['open_loop_max_re']:.3g} 1/s.")
    _vehicle_lmi_table(rw, r)
    _vehicle_named_table(rw, r)
    srows = []
    for g, st in r["stats"].items():
        srows.append([g, st["n"], st["n_censored"], st["min"], st["median"], st["max"], st["censored_lower_bound_min"],
                      st["n_below_1_uncensored"]])
    rw.table(["directions", "n", "censored", "ratio min", "median", "max", "min lower bound (censored)",
              "uncensored with ratio < 1"], srows, floatfmt=".3g",
             caption="Ratio nonlinear radius / LMI radius per direction (LMI 'shape')")
    lin, nb = r["linear"], r["nonlinear_boundary"]
    rw.para(f"Saturated **linear** loop from {lin['n']} random points on ∂E (x = L⁻ᵀe, P = LLᵀ, e uniform on the "
            f"sphere; fixed-step RK4, 1 ms, {lin['duration']:g} s): max V(t)/V(0) = {lin['max_V_over_V0']:.6f}, "
            f"largest one-step change of V {lin['max_increase_step']:.2e} (negative: V decreases), max final V = "
            f"{lin['max_final_V']:.2e}. **Nonlinear** loop from the same points (pulled in along their ray to "
            f"the physical caps where outside, so every start is inside E): {nb['n_converged']} of {nb['n_total']} "
            f"converged; of the {nb['n_on_boundary']} points on ∂E itself, {nb['n_converged_on_boundary']} converged.")


def _plane_panel(r: dict, pk: str, hl: dict | None) -> dict:
    """One vehicle's panel of the ROA figure in display plane ``pk`` (hand-launch corners marked on the monospinner)."""
    k = r["key"]
    pd_ = r["plane_data"][pk]
    styles = {"shape": "-", "logdet": "--"}
    pan = {"title": r["label"],
           "ellipses": [(M, f"LMI ellipsoid slice ('{o}')", styles.get(o, "-")) for o, M in pd_["ellipses"].items()],
           "points": pd_["points"], "censored": pd_["censored"], "cap": pd_["cap"]}
    if hl is not None and k == "monospinner":
        if pk == "phi_theta":
            xy = np.array([[a, b] for a in (-LAUNCH_TILT_DEG, LAUNCH_TILT_DEG) for b in (-LAUNCH_TILT_DEG, LAUNCH_TILT_DEG)])
        else:
            d = LAUNCH_TILT_DEG * math.sqrt(2.0)
            xy = np.array([[a, b] for a in (-d, d) for b in (-LAUNCH_SPIN, LAUNCH_SPIN)])
        pan["marks"] = [(xy, "hand launch of Zhang2019 Sec. 7.2", "*")]
    return pan


def _section_figures(rw: ReportWriter, results: dict, hl: dict | None) -> None:
    keys = list(results)
    rw.section("Figures")
    for pk, cap_txt in (("phi_theta", "(δφ, δθ) plane"), ("tilt_spin", "(tilt along δφ = δθ, spin-rate error) plane")):
        panels = [_plane_panel(results[k], pk, hl) for k in keys]
        p = plot_roa_planes(panels, rw.figure_path(f"roa_{pk}.png"), xlabel=results[keys[0]]["planes"][pk]["xlabel"],
                            ylabel=results[keys[0]]["planes"][pk]["ylabel"],
                            title=f"Region of attraction in the {cap_txt}: LMI slice vs nonlinear boundary")
        rw.figure(p, f"ROA in the {cap_txt}: slices of the LMI ellipsoid (other states zero) and the largest converging "
                     "radius of the nonlinear loop along directions in the plane (open triangles: converged up to the "
                     "physical cap, dotted)")
    ratio_groups = {}
    for k in keys:
        r = results[k]
        for g, glab in (("random", "random directions"), ("lmi_boundary", "directions of ∂E samples")):
            m_ = r["groups"] == g
            ratio_groups[f"{r['key']}: {glab}"] = {"ratio": r["ratio"][m_], "censored": r["emp"].censored[m_]}
    p = plot_radius_ratios(ratio_groups, rw.figure_path("roa_ratio.png"),
                           title="Nonlinear / LMI radius per direction")
    rw.figure(p, "Ratio of the nonlinear radius to the LMI radius per direction (sorted), for seeded random unit "
                 "directions in the scaled space and for the directions of random points of ∂E (which favour the long "
                 "axes of E); open triangles are lower bounds (censored at the physical cap)")


def _section_hand_launch(rw: ReportWriter, hl: dict) -> None:
    rw.section("Hand launch of the monospinner (Zhang2019 Sec. 7.2, Fig. 9)")
    rw.para("Zhang2019 report that the monospinner, thrown like a frisbee with about 30 % deviation of the "
            "equilibrium angular velocity and about 20° in roll and pitch, recovers, and call the region of "
            "attraction large. Launch state here: δφ, δθ as given, angular velocity k ω̄_B (δr = (k − 1) ω̄, "
            "δp = δq = 0), at the hover position and velocity, motor at f̄ (other states zero).")
    rows = []
    for i, lab in enumerate(hl["labels"]):
        rows.append([lab, hl["values"]["shape"][i], math.sqrt(hl["values"]["shape"][i])]
                    + ([hl["values"]["logdet"][i]] if "logdet" in hl["values"] else [])
                    + [bool(hl["ok"][i]), hl["settle"][i] if np.isfinite(hl["settle"][i]) else None,
                       ("≥ " if hl["scale_censored"][i] else "") + f"{hl['scale'][i]:.3g}", hl["lmi_scale"][i]])
    rw.table(["launch corner", "xᵀPx ('shape')", "factor outside E"]
             + (["xᵀPx ('logdet')"] if "logdet" in hl["values"] else [])
             + ["recovers", f"tilt < {TILT_SETTLE_DEG:g}° from [s]", "largest recovering scale s", "LMI scale 1/√(xᵀPx)"],
             rows, floatfmt=".3g", caption="Launch corners (±30 % ω̄, ±20° roll, ±20° pitch)")
    rows = []
    for name, s in hl["sets"].items():
        rows.append([name, s["description"], f"{s['successes']}/{s['n']}", 100 * s["fraction"],
                     f"[{100 * s['wilson95'][0]:.1f}, {100 * s['wilson95'][1]:.1f}]",
                     s["fraction_under_spin"], s["fraction_over_spin"], s["settle_median"], s["settle_p90"],
                     s["n_inside_lmi"]])
    rw.table(["set", "launch distribution", "recovered", "%", "95 % Wilson [%]", "fraction k < 1", "fraction k ≥ 1",
              "median settle [s]", "p90 settle [s]", "inside LMI E"], rows, floatfmt=".3g",
             caption="Monte Carlo of hand launches (settle: tilt of the spin axis stays below 2°; successes only)")
    p = plot_hand_launch([{**hl["mc"]["A"], "label": "set A: φ, θ = ±20° (random signs), k ~ U[0.7, 1.3]"},
                          {**hl["mc"]["B"], "label": "set B: φ, θ ~ U[−20°, 20°], k ~ U[0.7, 1.3]"}],
                         {"t": hl["t"], "tilt_deg": hl["tilt_deg"], "labels": hl["labels"], "ok": hl["ok"],
                          "scale": hl["scale"], "scale_censored": hl["scale_censored"], "lmi_scale": hl["lmi_scale"],
                          "tilt_threshold": TILT_SETTLE_DEG},
                         rw.figure_path("hand_launch.png"), title="Monospinner hand launch (Zhang2019 Sec. 7.2)")
    rw.figure(p, "Hand launches: Monte Carlo outcomes (sets A and B), tilt of the corner launches, and the largest scale of "
                 "(30 %, 20°, 20°) that still recovers per corner vs the LMI certificate")
    rw.para("**Verdict.** " + verdict(hl))


def _section_notes(rw: ReportWriter, results: dict) -> None:
    keys = list(results)
    notes = []
    for k in keys:
        r = results[k]
        if r["vehicle"].kind == "swashplateless":
            L = r["named_lmi"]["shape"]
            notes.append(
                f"{r['label']}: the input box is large ({100 * r['box'].u_max[0] / r['model'].hover.thrust:.0f} % of f̄ "
                f"sideways, {100 * r['box'].u_max[2] / r['model'].hover.thrust:.0f} % axially) and the LMI ellipsoid "
                f"reaches {L['tilt_min_deg']:.0f}° of tilt (other states zero), beyond the 90° cap where the "
                "linearisation means nothing; along most directions the nonlinear search then stops at the physical "
                "cap (censored), and a ratio < 1 there says only that the cap lies inside the certificate.")
    d = LAUNCH_TILT_DEG
    rw.section("Notes")
    rw.bullets(notes + [
        "Radii along a direction (other states zero) and extents of the projection (max over all of E) differ a lot: "
        "E is long and thin, and along its long axes large tilts combine with position, velocity and motor-force "
        "deviations that the linear model tolerates. That is where the nonlinear loop fails inside E (monospinner: "
        "the ∂E-sample directions). The LMI certifies the *linearised* loop only.",
        "The ratios compare a certificate for the linearised plant with the nonlinear plant: a ratio < 1 on an "
        "uncensored direction would mean the nonlinear loop fails inside the certified ellipsoid (reported in the "
        "'uncensored with ratio < 1' column).",
        "Radii are Euclidean in the scaled coordinates; along a named direction they are converted to physical units. "
        f"The 'tilt along δφ = δθ' coordinate is √(δφ² + δθ²) ({math.hypot(d, d):.1f} for the {d:g}°/{d:g}° launch); "
        f"the physical tilt of the spin axis is arccos(cos δφ cos δθ) "
        f"({math.degrees(math.acos(math.cos(math.radians(d)) ** 2)):.1f}° there).",
    ])


def _store_data(rw: ReportWriter, results: dict, hl: dict | None, mode: str, sizes: dict, seed: int) -> None:
    keys = list(results)
    data = {"settings": {"mode": mode, "seed": seed, "sizes": {k: (list(v) if isinstance(v, tuple) else v)
                                                                for k, v in sizes.items()},
                         "eps": EPS, "criterion": results[keys[0]]["criterion"].as_dict(),
                         "tilt_settle_deg": TILT_SETTLE_DEG},
            "vehicles": {}}
    for k in keys:
        r = results[k]
        data["vehicles"][k] = {
            "label": r["label"], "states": list(r["model"].states), "scales": r["scales"], "caps": r["caps"],
            "input_box": r["box"], "lmi": {o: e.as_dict() for o, e in r["ells"].items()},
            "named_lmi": r["named_lmi"], "named_empirical": r["named_emp"],
            "directions": {"group": r["groups"].tolist(), "z": r["directions"], "lmi_radius": r["r_lmi"],
                           "empirical_radius": r["emp"].radius,
                           "empirical_upper": [float(u) if np.isfinite(u) else None for u in r["emp"].upper],
                           "cap": r["emp"].cap, "censored": r["emp"].censored, "ratio": r["ratio"]},
            "ratio_stats": r["stats"], "linear_boundary_check": r["linear"],
            "nonlinear_boundary_check": r["nonlinear_boundary"], "n_simulated": r["emp"].n_simulated,
            "open_loop_max_re": r["open_loop_max_re"],
        }
    if hl is not None:
        data["hand_launch"] = {
            "corners": {"labels": hl["labels"], "signs_spin_roll_pitch": hl["signs"], "x": hl["x"],
                        "xPx": hl["values"], "lmi_scale": hl["lmi_scale"], "recovers": hl["ok"],
                        "settle_tilt_2deg": hl["settle"], "largest_scale": hl["scale"],
                        "largest_scale_censored": hl["scale_censored"], "scale_cap": hl["scale_cap"]},
            "monte_carlo": hl["sets"], "verdict": verdict(hl),
        }
    rw.data.update(data)


def render(results: dict, hl: dict | None, out: Path, mode: str, sizes: dict, seed: int) -> ReportWriter:
    """Write figures and assemble report.md / data.json."""
    rw = ReportWriter(out, "Region of attraction of the saturated LQR closed loop")
    keys = list(results)
    rw.para(f"Size mode **{mode}**, seed {seed}. Vehicles: " + "; ".join(results[k]["label"] for k in keys) + ". "
            "Generated by `analyses/region_of_attraction.py` from `spinlin.studies.roa`.")

    _section_summary(rw, results, hl)
    _section_method(rw, results, sizes)
    for k in keys:
        _section_vehicle(rw, results[k])
    _section_figures(rw, results, hl)
    if hl is not None:
        _section_hand_launch(rw, hl)
    _section_notes(rw, results)
    _store_data(rw, results, hl, mode, sizes, seed)
    return rw


# --------------------------------------------------------------------------- CLI
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options (``--out``, ``--quick`` (default) / ``--full`` / ``--smoke``, ``--seed``)."""
    p = OneLineParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--out", default=DEFAULT_OUT, type=Path,
                   help=f"output directory for report.md, data.json and figures (default {DEFAULT_OUT})")
    add_size_modes(p, quick_help="default sizes for `make report` (<= ~60 s on 2 cores)", full_help="larger study")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help=f"seed of the random directions, boundary points and Monte Carlo (default {DEFAULT_SEED})")
    args = p.parse_args(argv)
    args.mode = size_mode(args)
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    if args.out.exists() and not args.out.is_dir():
        p.error(f"--out {args.out} exists and is not a directory")
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the study; returns the exit status (0; 2 on bad input, with one error line on stderr)."""
    try:
        args = parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 2
    sizes = SIZES[args.mode]
    t0 = time.perf_counter()
    try:
        ss = np.random.SeedSequence(args.seed)
        streams = ss.spawn(len(sizes["variants"]) + 1)
        results = {k: study_vehicle(k, sizes, np.random.default_rng(s)) for k, s in zip(sizes["variants"], streams)}
        hl = hand_launch(results["monospinner"], sizes, np.random.default_rng(streams[-1])) if "monospinner" in results else None
        t_sim = time.perf_counter() - t0
        rw = render(results, hl, Path(args.out), args.mode, sizes, args.seed)
        rw.write()
    except (ValueError, OSError) as exc:  # SpinlinError subclasses ValueError
        print(f"{PROG}: error: {' '.join(str(exc).split()) or type(exc).__name__}", file=sys.stderr)
        return 2
    print(f"wrote {rw.out_dir / 'report.md'}, {rw.out_dir / 'data.json'} and {len(rw.figures)} figures "
          f"({args.mode}: computation {t_sim:.1f} s, total {time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
