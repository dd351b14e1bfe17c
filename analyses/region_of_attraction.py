#!/usr/bin/env python
"""Region of attraction of the saturated LQR loop, certified for the NONLINEAR loop (issue #12 §3), and the hand launch.

For the monospinner (Zhang2019, motor-augmented 12-state LQR), bernardes2023 (11-state LQR) and bernardes2023
with the reference code's rotor-gyro term: the LMI ellipsoid of the saturated linear loop (Hu & Lin (2001)
Thm 7.1.2) with a state box and a decay margin, a sampled level certificate ``dV/dt <= -gamma V`` along the
nonlinear saturated loop (:mod:`spinlin.studies.roa.certificate`), its validation by seeded nonlinear simulations,
the old linear-only ellipsoid beside it, nonlinear radii along directions, and the hand launch of Zhang2019
Sec. 7.2 with state feedback and with the filter loops.  Writes ``OUT/report.md``, ``OUT/data.json`` and figures::

    python analyses/region_of_attraction.py --out reports/region_of_attraction [--quick|--full|--smoke] [--seed N]

Every number comes from the library (:mod:`spinlin.studies.roa`); this script picks sizes and renders.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from spinlin.analysis.lqr import lqr_for_vehicle
from spinlin.model.catalogue import bernardes2023, monospinner
from spinlin.report import ReportWriter, parse_study_args, run_study, study_parser
from spinlin.report.plotting_roa import plot_certificate, plot_hand_launch, plot_radius_ratios, plot_roa_planes
from spinlin.studies import roa
from spinlin.studies.experiment_flights import LAUNCH_LOOPS as LOOP_LABELS
from spinlin.studies.roa import certificate as cert
from spinlin.studies.roa import launch as rl
from spinlin.studies.roa import nonlinear as nl

PROG = "region_of_attraction"
DEFAULT_OUT = "reports/region_of_attraction"
DEFAULT_SEED = 72  # Zhang2019 Sec. 7.2

#: Sizes per mode ("quick" is what ``make report`` runs; "smoke" the test-suite size, numbers not meaningful).
SIZES = {
    "smoke": {"variants": ("monospinner", "bernardes2023"), "n_shells": 5, "n_per_shell": 60, "refine": 1,
              "n_inside": 5, "n_boundary_valid": 3, "n_random": 2, "n_plane": 4, "n_old_boundary": 3, "n_grid": 3,
              "emp_refine": 0, "duration": 5.0, "n_mc": 3, "launch_duration": 3.0, "n_verify": 300},
    "quick": {"variants": ("monospinner", "bernardes2023", "bernardes2023_refgyro"), "n_shells": 30,
              "n_per_shell": 1000, "refine": 4, "n_inside": 150, "n_boundary_valid": 50, "n_random": 12,
              "n_plane": 8, "n_old_boundary": 16, "n_grid": 6, "emp_refine": 2, "duration": 10.0, "n_mc": 100,
              "launch_duration": 10.0, "n_verify": 20000},
    "full": {"variants": ("monospinner", "bernardes2023", "bernardes2023_refgyro"), "n_shells": 60,
             "n_per_shell": 4000, "refine": 6, "n_inside": 800, "n_boundary_valid": 400, "n_random": 48,
             "n_plane": 24, "n_old_boundary": 64, "n_grid": 8, "emp_refine": 4, "duration": 15.0, "n_mc": 400,
             "launch_duration": 12.0, "n_verify": 100000},
}

VARIANTS = {
    "monospinner": ("monospinner (Zhang2019), 12-state LQR", lambda: monospinner()),
    "bernardes2023": ("bernardes2023, 11-state LQR", lambda: bernardes2023()),
    "bernardes2023_refgyro": ("bernardes2023, gyro 'reference-code', own LQR",
                              lambda: bernardes2023().replace(gyro="reference-code")),
}
EPS_OLD = 1e-3  # decay margin of the old linear-only ellipsoid [1/s]
TILT_SETTLE_DEG = 2.0


# --------------------------------------------------------------------------- per vehicle
def _unit(n: int, i: int) -> np.ndarray:
    e = np.zeros(n)
    e[i] = 1.0
    return e


def _planes(model):
    """Display planes: scaled unit vectors (u1, u2) and the physical vectors per display unit."""
    n, ix = model.n_states, model.index
    diag = (_unit(n, ix("phi")) + _unit(n, ix("theta"))) / math.sqrt(2.0)
    return {"phi_theta": {"u": (_unit(n, ix("phi")), _unit(n, ix("theta"))),
                          "U": np.stack([_unit(n, ix("phi")) * math.pi / 180, _unit(n, ix("theta")) * math.pi / 180], 1),
                          "xlabel": "roll δφ  [deg]", "ylabel": "pitch δθ  [deg]"},
            "tilt_spin": {"u": (diag, _unit(n, ix("r"))),
                          "U": np.stack([diag * math.pi / 180, _unit(n, ix("r")) * model.hover.omega_bar], 1),
                          "xlabel": "tilt along δφ = δθ  [deg]", "ylabel": "spin-rate error δr / ω̄  [-]"}}


def _violation_terms(E, fld, x, model) -> dict | None:
    """Which states carry the nonlinear excess of (dV/dt)/V over the saturated linear loop at a violating sample."""
    if x is None:
        return None
    xn = cert.deviation_rate(fld, x[None])[0]
    xl = cert.deviation_rate(fld, x[None], dynamics="linear", box_u_max=E.u_max)[0]
    contrib = 2.0 * (E.P @ x) * (xn - xl) / float(E.value(x))
    order = np.argsort(-contrib)
    return {"x": x, "V": float(E.value(x)), "ratio_nonlinear": float(cert.vdot_ratio(E, x[None], xn[None])[0]),
            "ratio_linear": float(cert.vdot_ratio(E, x[None], xl[None])[0]),
            "top_states": [model.states[i] for i in order[:3]], "top_terms": [float(contrib[i]) for i in order[:3]]}


def study_vehicle(key: str, sizes: dict, rng: np.random.Generator) -> dict:
    """Old LMI, certified set, its validation and the nonlinear radii for one vehicle variant."""
    label, make = VARIANTS[key]
    v = make()
    design = lqr_for_vehicle(v)
    model = design.model
    n = model.n_states
    r_cert, r_old, r_val, r_dir, r_b = rng.spawn(5)
    box = roa.input_box(v, model.hover, model.inputs)
    scales = roa.default_scales(model.states, model.hover.omega_bar, box.u_max)
    caps = roa.default_caps(model.states, model.hover.omega_bar, box.u_max)
    old = roa.design_roa(design, box=box, scales=scales, eps=EPS_OLD)
    cr = nl.certify_design(design, r_cert, box=box, scales=scales, n_shells=sizes["n_shells"],
                           n_per_shell=sizes["n_per_shell"], refine=sizes["refine"], n_verify=sizes["n_verify"])
    E, c_star = cr.ellipsoid, cr.c_star
    fld = cert.ClosedLoopField(design)
    lin = cert.certify_level(E, fld, np.random.default_rng(r_cert.spawn(1)[0]), gamma=cr.gamma, refine=0,
                             n_shells=sizes["n_shells"], n_per_shell=sizes["n_per_shell"], dynamics="linear")
    old_cert = cert.certify_level(old, fld, r_old, gamma=nl.GAMMA_FRACTION * EPS_OLD, n_shells=sizes["n_shells"],
                                  n_per_shell=sizes["n_per_shell"], refine=sizes["refine"])
    crit = roa.ConvergenceCriterion(duration=sizes["duration"])
    val = nl.validate(design, E, c_star, r_val, n_inside=sizes["n_inside"], n_boundary=sizes["n_boundary_valid"],
                      criterion=crit) if c_star > 0 else None
    # nonlinear radii along directions: random, the directions of points of the OLD ellipsoid's boundary
    # (its long axes), the display planes, +-v_x, +-v_y
    xb = old.boundary_points(sizes["n_old_boundary"], r_b)
    zb = xb / scales[None, :]
    planes = _planes(model)
    groups = {"random": roa.random_directions(sizes["n_random"], n, r_dir),
              "old_boundary": zb / np.linalg.norm(zb, axis=1, keepdims=True)}
    for pk, pl in planes.items():
        a = 2 * np.pi * np.arange(sizes["n_plane"]) / sizes["n_plane"]
        groups[pk] = np.cos(a)[:, None] * pl["u"][0][None, :] + np.sin(a)[:, None] * pl["u"][1][None, :]
    groups["velocity"] = np.stack([s * _unit(n, model.index(c)) for c in ("v_x", "v_y") for s in (1, -1)])
    D = np.concatenate(list(groups.values()))
    glab = np.concatenate([[g] * len(d) for g, d in groups.items()])
    rad_old = old.radius_along(D * scales[None, :])
    rad_cert = math.sqrt(c_star) * E.radius_along(D * scales[None, :])
    emp = roa.empirical_radii(design, D, scales, r_start=np.maximum(rad_cert, 1e-3), caps=caps, n_grid=sizes["n_grid"],
                              refine=sizes["emp_refine"], criterion=crit)
    # nonlinear runs from the old ellipsoid's boundary (pulled in to the caps where outside)
    tb = np.minimum(1.0, roa.direction_caps(zb, scales, caps))
    ok_b = roa.converges(design, xb * tb[:, None], scales, crit)
    plane_data = {}
    for pk, pl in planes.items():
        m_ = glab == pk
        pts = emp.points()[m_]
        plane_data[pk] = {"points": np.linalg.lstsq(pl["U"], pts.T, rcond=None)[0].T, "censored": emp.censored[m_],
                          "cap": np.linalg.lstsq(pl["U"], (D[m_] * emp.cap[m_, None] * scales[None, :]).T, rcond=None)[0].T,
                          "ellipses": [(old.slice_form(pl["U"]), f"old LMI (ε = {EPS_OLD:g} 1/s, no state box)", ":"),
                                       (E.slice_form(pl["U"]), "LMI with state box and decay ε", "--"),
                                       (E.slice_form(pl["U"]) / max(c_star, 1e-300),
                                        "certified for the nonlinear loop: V ≤ c*", "-")]}
    unc = ~emp.censored
    return {"key": key, "label": label, "vehicle": v, "design": design, "model": model, "box": box, "scales": scales,
            "caps": caps, "old": old, "cr": cr, "lin": lin, "old_cert": old_cert, "val": val, "criterion": crit,
            "old_sizes": cert.set_sizes(old, 1.0, model.states, model.hover.omega_bar),
            "violation": _violation_terms(E, fld, cr.certificate.worst_point, model),
            "old_violation": _violation_terms(old, fld, old_cert.worst_point, model),
            "emp": emp, "groups": glab, "rad_old": rad_old, "rad_cert": rad_cert, "plane_data": plane_data,
            "planes": planes, "ratio_cert_min": float(np.min((emp.radius / rad_cert)[unc])) if unc.any() else None,
            "n_uncensored": int(unc.sum()),
            "old_inside_fail": int(np.sum((emp.radius < rad_old) & unc)),
            "old_boundary_runs": {"n": int(xb.shape[0]), "n_converged": int(ok_b.sum()), "n_on_boundary": int(np.sum(tb >= 1)),
                                  "n_converged_on_boundary": int(np.sum(ok_b & (tb >= 1)))}}


# --------------------------------------------------------------------------- sentences computed from the numbers
def _fmt_sizes(s: dict) -> str:
    return f"{s['tilt_deg']:.3g}° tilt, {s['spin_fraction']:.3g} ω̄ spin-rate error, {s['speed']:.3g} m/s horizontal speed"


def finding(r: dict) -> str:
    """One generated sentence per vehicle."""
    cr, val, oc = r["cr"], r["val"], r["old_cert"]
    out = (f"**{r['label']}**: certified for the nonlinear loop (V ≤ c* = {cr.c_star:.3g} of the LMI ellipsoid with "
           f"state box): {_fmt_sizes(cr.sizes)} (each alone; the LMI ellipsoid itself, for the linear loop only: "
           f"{_fmt_sizes(cr.lmi_sizes)}; the old linear-only ellipsoid: {_fmt_sizes(r['old_sizes'])}).")
    if val is not None:
        out += (f" Simulated starts inside the certificate recovering: {val['successes']}/{val['n']} "
                f"(Wilson 95 % [{100 * val['wilson95'][0]:.1f}, {100 * val['wilson95'][1]:.1f}] %).")
    out += (f" Inside the old ellipsoid the sampled dV/dt ≤ −γV fails from level {oc.c_violation:.3g}"
            if oc.c_violation is not None else " The old ellipsoid passes the sampled check")
    if r["old_inside_fail"]:
        out += (f"; the nonlinear loop fails *inside* it along {r['old_inside_fail']} of {r['n_uncensored']} "
                "uncensored directions")
    return out + "."


def launch_explanation(hl: dict) -> str:
    """Why the failing launch corners fail (state feedback), from the corner numbers."""
    rec = hl["recovery"]["state_feedback"]
    fail = [j for j, r in enumerate(rec) if not r["recovered"]]
    good = [j for j, r in enumerate(rec) if r["recovered"]]
    veh = hl["vehicle"]
    if not fail:
        return "With state feedback every corner recovers."
    c = hl["corners"]
    lab = ", ".join(f"({c[j][0]:g} ω̄, φ {c[j][1]:+g}°, θ {c[j][2]:+g}°)" for j in fail)
    npz = hl["n_Pz0"]
    need = veh["mg"] / npz
    fmax = [rec[j]["at_f_max_fraction"] for j in fail]
    dz = [rec[j]["height_lost"] for j in fail]
    tilt = [rec[j]["final_tilt_deg"] for j in fail]
    out = (f"With state feedback {len(fail)} of {len(rec)} corners fail: {lab}. In them the thrust command sits at "
           f"f_max = {veh['f_max']:.3g} N in {100 * min(fmax):.0f}–{100 * max(fmax):.0f} % of the recorded control "
           f"periods (recovering corners: {100 * min(rec[j]['at_f_max_fraction'] for j in good):.0f}–"
           f"{100 * max(rec[j]['at_f_max_fraction'] for j in good):.0f} %), the hover axis ends {min(tilt):.0f}–"
           f"{max(tilt):.0f}° from vertical and the vehicle loses {min(dz):.1f}–{max(dz):.1f} m in "
           f"{hl['scenario'].duration:g} s. ")
    th_neg = [j for j in range(len(c)) if c[j][2] < 0]
    th_pos = [j for j in range(len(c)) if c[j][2] > 0]
    if all(c[j][2] < 0 for j in fail):
        out += (f"Every failing corner has θ < 0: pitch turns the thrust axis n_P (tilted {np.degrees(np.arccos(veh['n_P_C'][2])):.0f}° "
                f"from the spin axis towards −x_C) away from vertical, so at the throw its vertical component is "
                f"{np.min(npz[th_neg]):.3f} (θ > 0: {np.max(npz[th_pos]):.3f}) and holding height needs m g / n_P,z = "
                f"{np.max(need[th_neg]):.3g} N, {100 * np.max(need[th_neg]) / veh['f_max']:.0f} % of f_max, leaving "
                f"{veh['f_max'] - np.max(need[th_neg]):.2f} N of headroom against {veh['f_max'] - veh['f_bar']:.2f} N at "
                "hover for the once-per-revolution thrust modulation that tilts the spin axis back. ")
    if all(c[j][0] > 1 for j in fail):
        k = max(c[j][0] for j in fail)
        slow_same = [j for j in good if c[j][0] < 1 and c[j][2] < 0]
        out += (f"And every failing corner spins fast (k = {k:g}): the angular momentum is {k:g}× the hover value, "
                "so the same tilt correction needs that much more torque impulse from the clipped modulation"
                + (f"; the {len(slow_same)} corners with k < 1 and the same pitch recover" if slow_same else "")
                + ". The loop settles into a tilted, thrust-saturated spin instead of hover.")
    for loop in hl["loops"]:
        if loop == "state_feedback":
            continue
        rr = hl["recovery"][loop]
        bad = [r for r in rr if not r["recovered"]]
        if bad:
            sat = [r["saturated_fraction"] for r in bad]
            out += (f" {LOOP_LABELS[loop]}: {len(bad)} of {len(rr)} corners fail, with the thrust at a limit in "
                    f"{100 * min(sat):.0f}–{100 * max(sat):.0f} % of their control periods and "
                    f"{min(r['height_lost'] for r in bad):.1f}–{max(r['height_lost'] for r in bad):.1f} m lost.")
    return out


def launch_verdict(hl: dict) -> str:
    """Summary of the hand launch per loop (corners and Monte Carlo)."""
    parts = []
    for loop in hl["loops"]:
        nrec = sum(r["recovered"] for r in hl["recovery"][loop])
        s = f"{LOOP_LABELS[loop]}: {nrec} of {len(hl['corners'])} corners recover"
        if loop in hl["mc_loops"]:
            a = hl["mc"]["A"]["loops"][loop]
            b = hl["mc"]["B"]["loops"][loop]
            s += (f", set A {a['successes']}/{a['n']} ({100 * a['fraction']:.1f} %, Wilson [{100 * a['wilson95'][0]:.1f}, "
                  f"{100 * a['wilson95'][1]:.1f}] %), set B {b['successes']}/{b['n']} ({100 * b['fraction']:.1f} %, "
                  f"[{100 * b['wilson95'][0]:.1f}, {100 * b['wilson95'][1]:.1f}] %)")
        parts.append(s)
    vc = hl["V_over_c"]
    return ("; ".join(parts) + f". The corners lie {math.sqrt(vc.min()):.1f}–{math.sqrt(vc.max()):.1f}× outside the "
            "certified set (√(V/c*)): the certificate does not cover the paper's launch; the launches that recover do so "
            "outside what a quadratic V can certify.")


# --------------------------------------------------------------------------- rendering
def _section_summary(rw: ReportWriter, results: dict, hl: dict | None) -> None:
    rw.section("Summary")
    rows = []
    for r in results.values():
        cr, val = r["cr"], r["val"]
        rows.append([r["label"], r["old_sizes"]["tilt_deg"], cr.lmi_sizes["tilt_deg"], cr.sizes["tilt_deg"],
                     cr.sizes["spin_fraction"], cr.sizes["speed"], cr.c_star,
                     "—" if val is None else f"{val['successes']}/{val['n']}",
                     "—" if val is None else f"[{100 * val['wilson95'][0]:.1f}, {100 * val['wilson95'][1]:.1f}]"])
    rw.table(["vehicle", "old LMI tilt [deg]", "LMI + box tilt [deg]", "certified tilt [deg]",
              "certified spin error [·ω̄]", "certified horiz. speed [m/s]", "c*", "validation recovered",
              "Wilson 95 % [%]"], rows, floatfmt=".3g",
             caption="Certified ROA of the nonlinear loop (each size alone, other states zero)")
    rw.bullets([finding(r) for r in results.values()])
    if hl is not None:
        rw.para("**Hand launch (Zhang2019 Sec. 7.2).** " + launch_verdict(hl) + " " + launch_explanation(hl))


def _section_method(rw: ReportWriter, results: dict, sizes: dict) -> None:
    r0 = next(iter(results.values()))
    cr = r0["cr"]
    b = cr.bounds
    rw.section("Method")
    rw.bullets([
        "**LMI** (Hu & Lin (2001) Thm 7.1.2, symmetric input box, objective 'shape': largest scaled ball; scaling "
        "positions 1 m, velocities 1 m/s, angles 1 rad, rates ω̄, motor force u_max) with a **state box** "
        f"c_kᵀQc_k ≤ b_k²: |δφ|, |δθ| ≤ {b['tilt_deg']:g}°, |δr| ≤ {b['spin_fraction']:g} ω̄, |δv_x|, |δv_y|, |δv_z| ≤ "
        f"{b['speed']:g} m/s, the monospinner's motor state |δf_P| ≤ min(f̄ − f_min, f_max − f̄) (the band; bernardes2023 "
        "has no motor state and its rotor band is inside the input box), and candidate bounds on |δp|, |δq| "
        f"({', '.join('none' if c is None else f'{c:g} ω̄' for c in nl.RATE_CANDIDATES)}); the candidate with the largest "
        "certified set (geometric mean of tilt, spin error and speed over their bounds) is kept. **Decay** "
        f"ε = {roa.DECAY_FRACTION:g} × min|Re λ(A − BK)| (V decays like e^(−2εt) in the linear loop).",
        "**Nonlinear certificate.** V = xᵀPx on the model deviation (Zhang2019 (32)/(58), δψ = 0). dV/dt = 2xᵀP ẋ "
        "along the *continuous-time* nonlinear loop: the vehicle model (`spinlin.model.dynamics.state_derivative`), "
        "its real actuator limits (`ActuatorModel`, fixed-axis: command clipped to [f_min, f_max]; swashplateless: α ≤ "
        "α_max and the rotor band) and the LQR of the simulations evaluated on the state (no zero-order hold); ẋ is a "
        f"central difference of the controller's deviation map along the flow, step {cert.FD_STEP:g} s. Dropping ψ is "
        "valid: a rotation of the whole state about z_E maps solutions to solutions and leaves the deviation unchanged, "
        "so the reduced dynamics are autonomous. Samples: "
        f"{sizes['n_shells']} shells V = c_k = (k/{sizes['n_shells']})², {sizes['n_per_shell']} seeded points each "
        f"(x = √c L⁻ᵀe, P = LLᵀ), then {sizes['refine']} bisection rounds; required dV/dt ≤ −γV with γ = "
        f"{nl.GAMMA_FRACTION:g} ε, searched with the stricter {nl.SEARCH_FACTOR:g}γ (margin for the gaps between samples) "
        f"and a local hill-climb from the {cert.N_CLIMB} worst samples of each clean shell; c* is the largest level with "
        "no violating sample below it, then verified on independent samples (half uniform in volume, half on the "
        f"shell) and shrunk by ×{nl.SHRINK:g} while any violates dV/dt ≤ −γV. **A sampled check is evidence, not a "
        "proof** (no Lipschitz bound between samples; thin slivers where the margin fails can remain — a test "
        "allows ≤ 0.1 % of a fresh sample there but requires dV/dt < 0 on all of it; the 1 kHz hold is not in it — "
        "the validation flies it).",
        f"**Validation.** {sizes['n_inside']} seeded starts uniform in volume in {{V ≤ c*}} and "
        f"{sizes['n_boundary_valid']} in the shell 0.9 c* ≤ V ≤ c*, flown with `spinlin.sim.simulation.simulate` (RK4 1 ms, "
        f"LQR at 1 kHz, real limits) for {r0['criterion'].duration:g} s; recovered: completed, final scaled deviation "
        f"< {r0['criterion'].tol:g} and tilt < {r0['criterion'].tilt_deg:g}°. Wilson 95 % intervals.",
        f"**Old ellipsoid** for comparison: the same LMI without state box, ε = {EPS_OLD:g} 1/s (the previous report); "
        "its sampled nonlinear check uses γ = "
        f"{nl.GAMMA_FRACTION:g} × {EPS_OLD:g} 1/s. **Nonlinear radii** along seeded random directions, directions of "
        f"{sizes['n_old_boundary']} points of the old ellipsoid's boundary (its long axes), {sizes['n_plane']} per display "
        "plane and ±v_x, ±v_y: geometric grid from the certified radius to the physical cap, bisection (assumes a "
        "star-shaped ROA along each ray).",
        "**Hand launch** (Zhang2019 Sec. 7.2): `spinlin.studies.experiment_flights.fly_hand_launches` (nominal plant, "
        "discrete LQR at 1 kHz, SPEC §5 noise, throw at 1.5 m, recovered: hover axis within 2° of vertical from some "
        "time on and within 0.5 m of the launch point at the end), loops: " + "; ".join(LOOP_LABELS[k] for k in rl.LAUNCH_LOOPS)
        + ". Set A: φ, θ = ±20° random signs, k ~ U[0.7, 1.3]; set B: φ, θ ~ U[−20°, 20°].",
    ])


def _section_vehicle(rw: ReportWriter, r: dict) -> None:
    cr, lin, oc = r["cr"], r["lin"], r["old_cert"]
    rw.section(r["label"])
    rw.para(f"Input box: {', '.join(f'{nm} {u:.4g} N' for nm, u in zip(r['box'].inputs, r['box'].u_max))}. "
            f"ε = {cr.eps:.4g} 1/s (LMI certified decay {cr.ellipsoid.checks['certified_decay']:.4g} 1/s), γ = "
            f"{cr.gamma:.4g} 1/s. State-box reach max_k √(c_kᵀQc_k)/b_k = {cr.ellipsoid.checks.get('max_state_box', float('nan')):.4f}.")
    rows = [["none" if c["rate_fraction"] is None else f"{c['rate_fraction']:g}", c["c_star"], c["sizes"]["tilt_deg"],
             c["sizes"]["spin_fraction"], c["sizes"]["speed"], c["score"], "yes" if c["chosen"] else ""]
            for c in cr.candidates]
    rw.table(["|δp|, |δq| bound [·ω̄]", "c*", "tilt [deg]", "spin error [·ω̄]", "speed [m/s]", "score", "chosen"], rows,
             floatfmt=".3g", caption="Candidates: certified level and sizes of {V ≤ c*}")
    names = (("tilt_deg", "tilt, min over the (δφ, δθ) slice [deg]"), ("spin_fraction", "spin-rate error δr [·ω̄]"),
             ("speed", "horizontal speed, min over the (v_x, v_y) slice [m/s]"),
             ("tilt_projection_deg", "max tilt over the set (projection) [deg]"),
             ("spin_projection_fraction", "max |δr| over the set [·ω̄]"), ("speed_projection", "max horizontal speed over the set [m/s]"))
    rw.table(["quantity", "old LMI (no box)", "LMI + state box", "certified V ≤ c*"],
             [[lab, r["old_sizes"][k], cr.lmi_sizes[k], cr.sizes[k]] for k, lab in names], floatfmt=".3g",
             caption="Sizes of the sets")
    ver = cr.verification
    vr = ver["rounds"]
    txt = (f"Sampled check on {cr.certificate.n_samples} shell points (plus a local search from the worst "
           f"{cert.N_CLIMB} of each clean shell, requiring dV/dt ≤ −{nl.SEARCH_FACTOR:g}γV): the search level is "
           f"{ver['c_search']:.3g}; the independent verification ({ver['n']} new samples per round, half inside, half "
           f"on the shell, claim dV/dt ≤ −γV) needed {len(vr)} round(s)"
           + (f" ({sum(r_['n_violating'] for r_ in vr)} violating samples before the last, shrink ×{ver['shrink']:g})"
              if len(vr) > 1 else "") + f", c* = {cr.c_star:.3g}. The saturated **linear** loop passes up to c = "
           f"{lin.c_star:.3g}; the **nonlinear** loop first violates the search condition dV/dt ≤ −{nl.SEARCH_FACTOR:g}γV at "
           + ("no level up to 1" if cr.certificate.c_violation is None else f"V = {cr.certificate.c_violation:.3g}"))
    vi = r["violation"]
    if vi is not None:
        txt += (f" (there (dV/dt)/V = {vi['ratio_nonlinear']:.3g} 1/s against {vi['ratio_linear']:.3g} 1/s for the "
                f"linear loop; the excess comes mostly through the states {', '.join(vi['top_states'])})")
    txt += (". Old ellipsoid: the nonlinear loop violates the check from V = "
            + ("— (none)" if oc.c_violation is None else f"{oc.c_violation:.3g}")
            + f" of its {oc.n_samples} samples' levels")
    ov = r["old_violation"]
    if ov is not None:
        txt += f" (states {', '.join(ov['top_states'])})"
    ob = r["old_boundary_runs"]
    txt += (f"; simulations from {ob['n']} points of its boundary (pulled in to the caps where outside): "
            f"{ob['n_converged']} converged ({ob['n_converged_on_boundary']} of the {ob['n_on_boundary']} on the boundary itself).")
    rw.para(txt)
    val = r["val"]
    if val is not None:
        g = np.array(val["group"])
        rw.para(f"Validation: {val['successes']}/{val['n']} recovered (inside: {int(val['ok'][g == 'inside'].sum())}/"
                f"{int((g == 'inside').sum())}, near the boundary: {int(val['ok'][g == 'boundary'].sum())}/"
                f"{int((g == 'boundary').sum())}); Wilson 95 % [{100 * val['wilson95'][0]:.1f}, {100 * val['wilson95'][1]:.1f}] %. "
                f"Largest V(x(t))/V(x(0)) along the recorded trajectories: {np.max(val['max_V_ratio']):.6f} "
                "(≤ 1: the sampled level set is invariant also for the 1 kHz loop).")
    if r["ratio_cert_min"] is not None:
        rw.para(f"Nonlinear radius / certified radius along {r['n_uncensored']} uncensored directions: min "
                f"{r['ratio_cert_min']:.3g} (≥ 1: every direction converges beyond the certificate).")


def _section_figures(rw: ReportWriter, results: dict) -> None:
    keys = list(results)
    rw.section("Figures")
    p = plot_certificate([{"title": results[k]["label"], "levels": results[k]["cr"].certificate.levels,
                           "worst": results[k]["cr"].certificate.worst, "median": results[k]["cr"].certificate.median,
                           "levels_linear": results[k]["lin"].levels, "worst_linear": results[k]["lin"].worst,
                           "gamma": results[k]["cr"].gamma, "c_star": results[k]["cr"].c_star} for k in keys],
                         rw.figure_path("roa_certificate.png"), title="Sampled (dV/dt)/V on the shells V = c_k")
    rw.figure(p, "Largest and median (dV/dt)/V over the samples of each shell V = c_k of the LMI ellipsoid with state "
                 "box (nonlinear loop; dashed: saturated linear loop), the required −γ and the certified level c*")
    for pk, cap in (("phi_theta", "(δφ, δθ) plane"), ("tilt_spin", "(tilt along δφ = δθ, spin-rate error) plane")):
        panels = [{"title": results[k]["label"], **results[k]["plane_data"][pk]} for k in keys]
        p = plot_roa_planes(panels, rw.figure_path(f"roa_{pk}.png"), xlabel=results[keys[0]]["planes"][pk]["xlabel"],
                            ylabel=results[keys[0]]["planes"][pk]["ylabel"], title=f"ROA in the {cap}")
        rw.figure(p, f"Slices in the {cap}: the old linear-only ellipsoid, the LMI ellipsoid with state box, the set "
                     "certified for the nonlinear loop, and the largest converging radius of the nonlinear loop along "
                     "directions in the plane (triangles: converged up to the physical cap)")
    groups = {}
    for k in keys:
        r = results[k]
        for g in ("random", "old_boundary"):
            m_ = r["groups"] == g
            groups[f"{k}: {g}, / old LMI"] = {"ratio": r["emp"].radius[m_] / r["rad_old"][m_], "censored": r["emp"].censored[m_]}
    p = plot_radius_ratios(groups, rw.figure_path("roa_ratio.png"), title="Nonlinear radius / old LMI radius")
    rw.figure(p, "Nonlinear radius over the old ellipsoid's radius per direction: below 1 the nonlinear loop fails inside "
                 "the old (linear-only) certificate")


def _section_hand_launch(rw: ReportWriter, hl: dict) -> None:
    rw.section("Hand launch of the monospinner (Zhang2019 Sec. 7.2, Fig. 9)")
    rows = []
    for j, c in enumerate(hl["corners"]):
        row = [f"{c[0]:g} ω̄, φ {c[1]:+g}°, θ {c[2]:+g}°", math.sqrt(hl["V_over_c"][j]), hl["n_Pz0"][j]]
        for loop in hl["loops"]:
            rr = hl["recovery"][loop][j]
            row.append(("yes" if rr["recovered"] else "no") + f" ({100 * rr['at_f_max_fraction']:.0f} %, "
                       f"{rr['height_lost']:.1f} m, {rr['final_tilt_deg']:.0f}°)")
        rows.append(row)
    rw.table(["corner", "√(V/c*)", "n_P,z at the throw"] + [LOOP_LABELS[k] for k in hl["loops"]], rows, floatfmt=".3g",
             caption="Launch corners: recovered (share of recorded commands at f_max, height lost, final tilt of n_a)")
    rows = []
    for s, d in hl["mc"].items():
        for loop, x in d["loops"].items():
            rows.append([s, LOOP_LABELS[loop], f"{x['successes']}/{x['n']}", 100 * x["fraction"],
                         f"[{100 * x['wilson95'][0]:.1f}, {100 * x['wilson95'][1]:.1f}]", x["fraction_k_lt_1"], x["fraction_k_ge_1"]])
    rw.table(["set", "loop", "recovered", "%", "Wilson 95 % [%]", "fraction k < 1", "fraction k ≥ 1"], rows,
             floatfmt=".3g", caption="Monte Carlo of launches (A: ±20° random signs; B: uniform in ±20°; k ~ U[0.7, 1.3])")
    labels = [f"{c[0]:g}, {c[1]:+g}°, {c[2]:+g}°" for c in hl["corners"]]
    p = plot_hand_launch([{**{k: hl["mc"]["A"][k] for k in ("spin_factor", "roll_deg", "pitch_deg")},
                           "ok": hl["mc"]["A"]["loops"][loop]["ok"], "label": f"set A, {LOOP_LABELS[loop]}"}
                          for loop in hl["mc_loops"]],
                         [{"t": hl["t"], "tilt_deg": hl["tilt_deg"][loop], "labels": labels,
                           "ok": [r["recovered"] for r in hl["recovery"][loop]], "label": LOOP_LABELS[loop]}
                          for loop in hl["mc_loops"]],
                         rw.figure_path("hand_launch.png"), tilt_threshold=TILT_SETTLE_DEG,
                         title="Monospinner hand launch (Zhang2019 Sec. 7.2)")
    rw.figure(p, "Set A outcomes per loop and the tilt of the corner launches (dashed: not recovered)")
    rw.para("**Verdict.** " + launch_verdict(hl))
    rw.para("**The failing corners.** " + launch_explanation(hl))


def _store_data(rw: ReportWriter, results: dict, hl: dict | None, mode: str, sizes: dict, seed: int) -> None:
    data = {"settings": {"mode": mode, "seed": seed, "sizes": {k: (list(v) if isinstance(v, tuple) else v)
                                                                for k, v in sizes.items()},
                         "eps_old": EPS_OLD, "decay_fraction": roa.DECAY_FRACTION, "gamma_fraction": nl.GAMMA_FRACTION,
                         "rate_candidates": list(nl.RATE_CANDIDATES), "fd_step": cert.FD_STEP,
                         "criterion": next(iter(results.values()))["criterion"].as_dict()}, "vehicles": {}}
    for k, r in results.items():
        val = r["val"]
        data["vehicles"][k] = {
            "label": r["label"], "states": list(r["model"].states), "input_box": r["box"],
            "certified": r["cr"].as_dict(), "linear_check": r["lin"].as_dict(), "old_lmi": r["old"].as_dict(),
            "old_sizes": r["old_sizes"], "old_certificate": r["old_cert"].as_dict(), "violation": r["violation"],
            "old_violation": r["old_violation"],
            "validation": None if val is None else {k2: val[k2] for k2 in ("x0", "group", "ok", "V0", "max_V_ratio", "n",
                                                                           "successes", "fraction", "wilson95")},
            "empirical": {"group": r["groups"].tolist(), **r["emp"].as_dict(), "radius_old_lmi": r["rad_old"],
                          "radius_certified": r["rad_cert"]},
            "ratio_certified_min": r["ratio_cert_min"], "old_inside_fail": r["old_inside_fail"],
            "old_boundary_runs": r["old_boundary_runs"]}
    if hl is not None:
        data["hand_launch"] = {"corners": hl["corners"], "loops": list(hl["loops"]), "recovery": hl["recovery"],
                               "n_Pz0": hl["n_Pz0"], "V_over_c": hl["V_over_c"], "vehicle": hl["vehicle"],
                               "monte_carlo": hl["mc"], "verdict": launch_verdict(hl),
                               "explanation": launch_explanation(hl)}
    rw.data.update(data)


def render(results: dict, hl: dict | None, out: Path, mode: str, sizes: dict, seed: int) -> ReportWriter:
    """Write figures and assemble report.md / data.json."""
    rw = ReportWriter(out, "Region of attraction of the saturated LQR loop, certified for the nonlinear loop")
    rw.para(f"Size mode **{mode}**, seed {seed}. Generated by `analyses/region_of_attraction.py` from "
            "`spinlin.studies.roa` (issue #12 §3).")
    _section_summary(rw, results, hl)
    _section_method(rw, results, sizes)
    for r in results.values():
        _section_vehicle(rw, r)
    _section_figures(rw, results)
    if hl is not None:
        _section_hand_launch(rw, hl)
    _store_data(rw, results, hl, mode, sizes, seed)
    return rw


# --------------------------------------------------------------------------- CLI
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options (``--out``, ``--quick`` (default) / ``--full`` / ``--smoke``, ``--seed``)."""
    p = study_parser(PROG, __doc__, DEFAULT_OUT, DEFAULT_SEED, quick_help="default sizes for `make report`",
                     full_help="larger samples (>= 1e5 certificate samples)", seed_help="seed of every random draw")
    return parse_study_args(p, argv)


def main(argv: list[str] | None = None) -> int:
    """Run the study; returns the exit status (0; 2 on bad input, with one error line on stderr)."""
    return run_study(PROG, argv, parse_args, work)


def work(args):
    """Compute, render and write the report; ``(ReportWriter, run-time detail)``."""
    sizes = SIZES[args.mode]
    t0 = time.perf_counter()
    streams = np.random.SeedSequence(args.seed).spawn(len(sizes["variants"]) + 1)
    results = {k: study_vehicle(k, sizes, np.random.default_rng(s)) for k, s in zip(sizes["variants"], streams)}
    hl = None
    if "monospinner" in results:
        r = results["monospinner"]
        hl = rl.launch_study(r["design"], r["cr"].ellipsoid, r["cr"].c_star, duration=sizes["launch_duration"],
                             n_mc=sizes["n_mc"], seed=int(streams[-1].generate_state(1)[0]))
    t_sim = time.perf_counter() - t0
    rw = render(results, hl, Path(args.out), args.mode, sizes, args.seed)
    rw.write()
    return rw, f"{args.mode}: computation {t_sim:.1f} s, total {time.perf_counter() - t0:.1f} s"


if __name__ == "__main__":
    sys.exit(main())
