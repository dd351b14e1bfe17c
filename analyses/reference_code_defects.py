#!/usr/bin/env python
"""The three defects of the public Bernardes2023 reference simulator (SPEC §7), shown with spinlin.

0. Cross-validation: the reference-code options reproduce ``shared/reference/bernardes_code_tilt45.csv``.
1. Rotor gyro term coded as ``J_pz (w x r)`` (rotor speed missing): tilt(t) of the 45° case with the gyro
   term full / reference-code / off / wrong-sign, and the linearised nutation pairs of the reduced model.
2. Gravity in body axes computed as ``R g^E`` instead of ``R^T g^E``: horizontal position with and
   without the mirror (attitude identical).
3. Explicit Euler on the body-frame velocity: ``|v_B|`` grows by ``|1 + i w dt|`` per step; angular
   momentum and energy drift of each integrator for a torque-free spinning body.

Writes ``OUT/report.md``, ``OUT/data.json`` and PNG figures::

    python analyses/reference_code_defects.py --out reports/reference_code_defects [--quick|--full|--smoke]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

import spinlin
from spinlin.model.attitude import tilt_angle
from spinlin.model.catalogue import bernardes2023
from spinlin.studies.benchmark import nutation_pair
from spinlin.sim.controllers import MNVController
from spinlin.model.dynamics import ModelParams, angular_momentum_E, kinetic_energy
from spinlin.analysis.hover import solve_hover
from spinlin.analysis.linearize import linearize
from spinlin.report.plotting import plot_eigenvalues, plot_time_panels
from spinlin.data.reference import load_reference_csv
from spinlin.report import ReportWriter, add_size_modes, base_study_parser, fmt_complex, run_study, size_mode
from spinlin.model.rotations import quat_from_axis_angle, quat_to_rotmat
from spinlin.sim.simulation import ActuatorModel, ExitStatus, SimOptions, simulate
from spinlin.model.state import POSITION, QUATERNION, RATES, VELOCITY
from spinlin.model.vehicle import GRAVITY

PROG = "reference_code_defects"
DEFAULT_OUT = "reports/reference_code_defects"

#: Run lengths per mode ("quick" for ``make report``, "full" adds the exact reference numerics to
#: the gyro comparison, "smoke" is the test-suite size).
SIZES = {
    "smoke": {"csv_duration": 0.3, "gyro_duration": 1.0, "gyro_exact": False, "mirror_duration": 1.0,
              "euler_duration": 0.5, "torque_free_duration": 1.0},
    "quick": {"csv_duration": 4.0, "gyro_duration": 6.0, "gyro_exact": False, "mirror_duration": 4.0,
              "euler_duration": 5.0, "torque_free_duration": 5.0},
    "full": {"csv_duration": 4.0, "gyro_duration": 6.0, "gyro_exact": True, "mirror_duration": 4.0,
             "euler_duration": 20.0, "torque_free_duration": 20.0},
}
GYROS = ("full", "reference-code", "off", "wrong-sign")
GYRO_TEXT = {"full": "full (physical: rotor opposite to the body spin)", "reference-code": "reference code (γ̇ missing)",
             "off": "off (no rotor axial momentum)", "wrong-sign": "wrong sign (rotor with the body spin)"}
#: SPEC §7: reduced C-frame nutation pairs of bernardes2023.
SPEC_NUTATION = {"full": complex(-2.13, 42.24), "off": complex(-2.13, 15.43), "wrong-sign": complex(-2.13, 12.44)}
SPEC_TILT = {"t_below_2deg_full": 1.51, "tilt_6s_wrong_sign": 67.0}


# --------------------------------------------------------------------------- configurations
def reference_initial_state(v) -> np.ndarray:
    """SPEC §7 item 5: 45° about y, omega_0 = (0, 0, 0.3 0.02 Omega_h), at rest."""
    omega_h = v.hover_rotor_speed
    return np.concatenate([np.zeros(6), quat_from_axis_angle([0, 1, 0], math.radians(45.0)),
                           [0.0, 0.0, 0.3 * 0.02 * omega_h], [v.mass * GRAVITY]])


def run_reference(v, duration, *, exact=True, mirror=True, integrator=None, dt=None, x0=None, record_every=None):
    """Closed loop of the reference code (MNV as coded) on vehicle ``v``.

    ``exact``: SPEC §7 items 2-4 (Euler on v_B at 0.1 ms, controller every step, direction one step late,
    mirror as given); otherwise RK4 at 1 ms with the controller at 1 kHz (``integrator``/``dt`` override).
    """
    if exact:
        dt = dt or 1e-4
        ctrl = MNVController(v, reference_code=True, period=dt)
        act = ActuatorModel(direction_delay=1)
        opt = SimOptions(dt=dt, integrator=integrator or "euler-body", gravity_mirror=mirror,
                         record_every=record_every or max(1, int(round(1e-3 / dt))))
    else:
        dt = dt or 1e-3
        ctrl = MNVController(v, reference_code=True, period=max(dt, 1e-3))
        act = ActuatorModel()
        opt = SimOptions(dt=dt, integrator=integrator or "rk4", gravity_mirror=mirror,
                         record_every=record_every or max(1, int(round(1e-3 / dt))))
    x0 = reference_initial_state(v) if x0 is None else x0
    t0 = time.perf_counter()
    res = simulate(v, ctrl, x0, duration, actuator=act, options=opt)
    return res, time.perf_counter() - t0


class ConstantCommand:
    """Controller holding ``alpha = beta = 0`` and a fixed rotor speed [rad/s] (0: no thrust, a torque-free body)."""

    kind = "swashplateless"

    def __init__(self, period, rotor_speed=0.0):
        self.period = period
        self.rotor_speed = float(rotor_speed)

    def initial_state(self, n):
        return None

    def command(self, t, y, state):
        cmd = np.zeros((y.shape[0], 3))
        cmd[:, 2] = self.rotor_speed
        return cmd, state


# --------------------------------------------------------------------------- 0. CSV
def part_csv(sizes) -> dict:
    v = bernardes2023().replace(gyro="reference-code")
    res, rt = run_reference(v, sizes["csv_duration"])
    ref = load_reference_csv()  # shipped as package data (spinlin/data/bernardes_code_tilt45.csv)
    out = {"runtime": rt, "duration": sizes["csv_duration"], "available": True,
           "t": res.t, "m": res.m()[0], "w": res.x[0, :, RATES], "applied": res.applied[0], "s": res.x[0, :, POSITION]}
    n = min(len(res.t), len(ref))
    ref = ref[:n]
    m = res.m()[0][:n]
    w = res.x[0, :n, RATES]
    app = res.applied[0, :n]
    dbeta = np.angle(np.exp(1j * (app[1:, 1] - ref[1:, 8])))
    # the CSV's rotor-speed column is the command of the previous plant step (logged one step late,
    # like the direction it applies one step late); compare with a short run recorded every step
    n_r = min(n - 1, 100 if sizes["csv_duration"] < 1 else 300)
    fine, _ = run_reference(v, n_r * 1e-3, record_every=1)
    k = np.arange(1, n_r + 1)
    out.update({
        "n": n, "ref": ref,
        "max_err_m": float(np.abs(m - ref[:, 1:4]).max()),
        "max_err_w": float(np.abs(w - ref[:, 4:7]).max()),
        "max_err_alpha": float(np.abs(app[:, 0] - ref[:, 7]).max()),
        "max_err_beta": float(np.abs(dbeta).max()),
        "max_err_rotor_same_step": float(np.abs(app[1:, 2] - ref[1:, 9]).max()),
        "max_err_rotor_previous_step": float(np.abs(fine.cmd[0, 10 * k - 1, 2] - ref[k, 9]).max()),
        "rotor_check_samples": int(n_r),
        "max_abs_w": float(np.abs(ref[:, 4:7]).max()),
        "err_m_t": np.max(np.abs(m - ref[:, 1:4]), axis=1),
    })
    return out


# --------------------------------------------------------------------------- 1. gyro term
def part_gyro(sizes) -> dict:
    out = {"runs": {}, "eig": {}, "runtime": {}}
    dur = sizes["gyro_duration"]
    for g in GYROS:
        v = bernardes2023().replace(gyro=g)
        h = solve_hover(v)
        A_S = linearize(v, h, reduced=True).A_S
        ev = np.linalg.eigvals(A_S)
        out["eig"][g] = sorted(ev.tolist(), key=lambda z: (-abs(z.imag), z.imag))
        for exact in ((False, True) if sizes["gyro_exact"] else (False,)):
            res, rt = run_reference(v, dur, exact=exact, mirror=exact)
            key = f"{g}/{'exact' if exact else 'rk4'}"
            out["runtime"][key] = rt
            tilt = np.degrees(res.tilt()[0])
            below = np.where(tilt < 2.0)[0]
            out["runs"][key] = {"t": res.t, "tilt": tilt, "w": res.x[0, :, RATES],
                                "t_below_2deg": float(res.t[below[0]]) if below.size else float("nan"),
                                "tilt_end": float(tilt[-1]), "tilt_max": float(tilt.max()),
                                "status": ExitStatus(int(res.status[0])).name.lower()}
    v = bernardes2023()
    h = solve_hover(v)
    omega_h = v.hover_rotor_speed
    Iz = float((v.inertia + np.diag([v.I_Pd, v.I_Pd, v.I_Pz]))[2, 2])
    out["momentum"] = {"rotor_J_pz_Omega_h": v.I_Pz * omega_h, "reference_code_J_pz": v.I_Pz,
                       "body_Iz_omega_bar": Iz * h.omega_bar, "omega_bar": h.omega_bar, "Omega_h": omega_h}
    return out


# --------------------------------------------------------------------------- 2. gravity mirror
def part_mirror(sizes, c0) -> dict:
    """RK4 closed loop with and without the mirror; the reference-code run (mirror + Euler) is the CSV run of part 0."""
    v = bernardes2023().replace(gyro="reference-code")
    out = {"runs": {}, "runtime": {}}
    dur = sizes["mirror_duration"]
    for key, mirror in (("rk4/true", False), ("rk4/mirror", True)):
        res, rt = run_reference(v, dur, exact=False, mirror=mirror)
        out["runtime"][key] = rt
        out["runs"][key] = {"t": res.t, "s": res.x[0, :, POSITION], "q": res.x[0, :, QUATERNION], "w": res.x[0, :, RATES]}
    a, b = out["runs"]["rk4/true"], out["runs"]["rk4/mirror"]
    out["rk4_attitude_diff"] = float(max(np.abs(a["q"] - b["q"]).max(), np.abs(a["w"] - b["w"]).max()))
    out["rk4_horizontal_diff_end"] = float(np.linalg.norm(a["s"][-1, :2] - b["s"][-1, :2]))
    n = min(len(c0["t"]), len(a["t"]))
    out["runs"]["reference"] = {"t": c0["t"][:n], "s": c0["s"][:n]}
    # the mirrored gravity at the start: R (R g) vs g in E
    q0 = reference_initial_state(v)[QUATERNION]
    R = quat_to_rotmat(q0)
    g = np.array([0.0, 0.0, -GRAVITY])
    out["gravity_E_true"] = g
    out["gravity_E_mirrored_t0"] = R @ (R @ g)
    return out


# --------------------------------------------------------------------------- 3. Euler growth and drift
def part_euler(sizes) -> dict:
    v = bernardes2023().replace(gyro="reference-code")
    h = solve_hover(v)
    wbar = h.omega_bar
    out = {"hover": {}, "torque_free": {}, "runtime": {}, "omega_bar": wbar}
    dur = sizes["euler_duration"]
    x0 = np.concatenate([[0, 0, 0, 1.0, 0, 0], [1.0, 0, 0, 0], [0, 0, wbar], [v.mass * GRAVITY]])  # 1 m/s along x
    omega_h = v.hover_rotor_speed
    cases = (("rk4 1 ms", "rk4", 1e-3), ("euler-body 0.1 ms", "euler-body", 1e-4),
             ("euler-body 1 ms", "euler-body", 1e-3), ("euler (E-frame v) 1 ms", "euler", 1e-3))
    for label, integ, dt in cases:
        t0 = time.perf_counter()
        res = simulate(v, ConstantCommand(dt, omega_h), x0, dur,
                       options=SimOptions(dt=dt, integrator=integ, record_every=max(1, int(round(1e-2 / dt)))))
        out["runtime"][f"hover/{label}"] = time.perf_counter() - t0
        vel = res.x[0, :, VELOCITY]
        out["hover"][label] = {"t": res.t, "speed_h": np.hypot(vel[:, 0], vel[:, 1]), "s": res.x[0, :, POSITION],
                               "dt": dt, "integrator": integ,
                               "growth_per_step": math.hypot(1.0, wbar * dt) if integ == "euler-body" else 1.0}
    # torque-free body: no thrust, no drag
    vt = bernardes2023().replace(gyro="full", K_d=[0.0, 0.0, 0.0])
    p = ModelParams.from_vehicle(vt)
    w0 = np.array([1.5, -1.0, wbar])
    xt = np.concatenate([np.zeros(6), [1.0, 0, 0, 0], w0, [0.0]])
    dur_t = sizes["torque_free_duration"]
    for label, integ, dt in (("rk4 1 ms", "rk4", 1e-3), ("rk4 0.1 ms", "rk4", 1e-4), ("euler 1 ms", "euler", 1e-3),
                             ("euler-body 1 ms", "euler-body", 1e-3), ("euler-body 0.1 ms", "euler-body", 1e-4)):
        t0 = time.perf_counter()
        res = simulate(vt, ConstantCommand(dt), xt, dur_t, actuator=ActuatorModel(saturate=False),
                       options=SimOptions(dt=dt, integrator=integ, record_every=max(1, int(round(1e-2 / dt)))))
        out["runtime"][f"torque_free/{label}"] = time.perf_counter() - t0
        x = res.x[0]
        u = np.zeros((x.shape[0], 3))
        L = angular_momentum_E(p, x, u)
        xr = x.copy()
        xr[:, VELOCITY] = 0.0  # rotational energy only (gravity accelerates the free fall)
        E = kinetic_energy(p, xr, u)
        out["torque_free"][label] = {"t": res.t, "dL": np.linalg.norm(L - L[0], axis=1) / np.linalg.norm(L[0]),
                                     "dE": np.abs(E - E[0]) / E[0], "dt": dt, "integrator": integ}
    out["torque_free_w0"] = w0
    return out


# --------------------------------------------------------------------------- report
# Each ``_section_*`` writes one report section into ``rw`` and its numbers into ``rw.data``.
def _section_csv(rw: ReportWriter, c0: dict) -> None:
    data = rw.data
    rw.section("0. Cross-validation with the reference CSV")
    if c0["available"]:
        rw.table(["quantity", "max |spinlin − CSV|", "unit"],
                 [["m (E)", c0["max_err_m"], "-"], ["ω (B)", c0["max_err_w"], "rad/s"],
                  ["α", c0["max_err_alpha"], "rad"], ["β (wrapped)", c0["max_err_beta"], "rad"],
                  ["rotor speed, same step", c0["max_err_rotor_same_step"], "rad/s"],
                  ["rotor speed vs the previous step's command", c0["max_err_rotor_previous_step"], "rad/s"]],
                 floatfmt=["s", ".2e", "s"],
                 caption=f"First {c0['duration']:g} s ({c0['n']} samples at 1 ms) of `bernardes_code_tilt45.csv` "
                         "(`spinlin.data.reference.load_reference_csv()`) against "
                         "`simulate(bernardes2023().replace(gyro='reference-code'), MNVController(v, reference_code=True, "
                         "period=1e-4), …, ActuatorModel(direction_delay=1), SimOptions(dt=1e-4, integrator='euler-body', "
                         "gravity_mirror=True))`")
        rw.para(f"The CSV prints 9 significant digits, so 5e-10 in m and 5e-8 rad/s in ω (|ω| up to {c0['max_abs_w']:.2f} "
                "rad/s) are its rounding: the match is exact to print precision. The CSV's rotor-speed column is the "
                "command of the *previous* plant step (checked on the first "
                f"{c0['rotor_check_samples']} samples against a run recorded every step; agreement to the printed digits). "
                "spinlin applies the current rotor speed, and ω still matches to print precision, so the code's "
                "dynamics use the current rotor speed too: only its log of the rotor speed lags one step.")
        p = plot_time_panels(c0["t"][:c0["n"]], [
            {"series": {"m_x CSV": c0["ref"][:, 1], "m_y CSV": c0["ref"][:, 2], "m_z CSV": c0["ref"][:, 3],
                        "m_x spinlin": c0["m"][:c0["n"], 0], "m_y spinlin": c0["m"][:c0["n"], 1],
                        "m_z spinlin": c0["m"][:c0["n"], 2]},
             "ylabel": "m  [-]", "title": "middle normal vector: CSV (thick) and spinlin (dashed)",
             "styles": {**{f"m_{a} CSV": {"lw": 3.0, "alpha": 0.45, "color": c} for a, c in
                           zip("xyz", ("tab:blue", "tab:orange", "tab:green"))},
                        **{f"m_{a} spinlin": {"lw": 1.0, "ls": "--", "color": c} for a, c in
                           zip("xyz", ("tab:blue", "tab:orange", "tab:green"))}}, "legend_ncol": 2},
            {"series": {"max_i |m_i − m_i,CSV|": np.maximum(c0["err_m_t"], 1e-17)}, "ylabel": "error  [-]",
             "logy": True, "title": "difference", "hlines": [(5e-10, "CSV print precision (9 digits)")],
             "legend_loc": "lower left"}], rw.figure_path("csv_crosscheck.png"), panel_size=(8.5, 2.8))
        rw.figure(p, "Reference CSV and spinlin's reference-code configuration")
        data["csv"] = {k: c0[k] for k in ("duration", "n", "max_err_m", "max_err_w", "max_err_alpha", "max_err_beta",
                                          "max_err_rotor_same_step", "max_err_rotor_previous_step", "max_abs_w")}
    else:
        rw.para("`shared/reference/bernardes_code_tilt45.csv` not found: cross-validation skipped.")
        data["csv"] = None


def _gyro_table(rw: ReportWriter, g1: dict, sizes: dict) -> dict:
    """Table of the closed loop and the nutation pair per gyro mode; returns max |tilt - tilt_full| per mode [deg]."""
    rows = []
    tilt_full = g1["runs"]["full/rk4"]["tilt"]
    dtilt = {g: float(np.max(np.abs(g1["runs"][f"{g}/rk4"]["tilt"] - tilt_full))) for g in GYROS}
    for g in GYROS:
        r = g1["runs"][f"{g}/rk4"]
        pair = nutation_pair(g1["eig"][g])
        spec = SPEC_NUTATION.get(g)
        row = [GYRO_TEXT[g], fmt_complex(pair, ".4g"), fmt_complex(spec, ".4g") if spec is not None else "—",
               "—" if not math.isfinite(r["t_below_2deg"]) else f"{r['t_below_2deg']:.3f}", r["tilt_end"], r["tilt_max"],
               dtilt[g]]
        if sizes["gyro_exact"]:
            re_ = g1["runs"][f"{g}/exact"]
            row += ["—" if not math.isfinite(re_["t_below_2deg"]) else f"{re_['t_below_2deg']:.3f}", re_["tilt_end"]]
        rows.append(row)
    hdr = ["gyro term", "nutation pair of reduced A_S [1/s]", "SPEC §7", "tilt < 2° at [s]",
           f"tilt at {sizes['gyro_duration']:g} s [deg]", "max tilt [deg]", "max |tilt − tilt_full| [deg]"]
    if sizes["gyro_exact"]:
        hdr += ["exact ref. numerics: tilt < 2° at [s]", f"tilt at {sizes['gyro_duration']:g} s [deg]"]
    rw.table(hdr, rows, floatfmt=["s", "s", "s", "s", ".2f", ".2f", ".3f"] + (["s", ".2f"] if sizes["gyro_exact"] else []),
             caption="Closed loop (MNV as coded) and linearisation (spinlin.analysis.linearize, reduced 11-state C-frame model) "
                     "per gyro mode")
    return dtilt


def _gyro_figures(rw: ReportWriter, g1: dict) -> None:
    t = g1["runs"]["full/rk4"]["t"]
    p1 = plot_time_panels(t, [
        {"series": {GYRO_TEXT[g]: g1["runs"][f"{g}/rk4"]["tilt"] for g in GYROS}, "ylabel": "tilt  [deg]",
         "title": "tilt of the body axis, 45° start, MNV as coded (RK4 1 ms)", "hlines": [(2.0, "2°")],
         "styles": {GYRO_TEXT["full"]: {"lw": 2.4, "color": "k"}, GYRO_TEXT["reference-code"]: {"ls": "--"}}},
        {"series": {GYRO_TEXT[g]: g1["runs"][f"{g}/rk4"]["tilt"] for g in GYROS}, "ylabel": "tilt  [deg]", "logy": True,
         "title": "same, log scale", "legend": False,
         "styles": {GYRO_TEXT["full"]: {"lw": 2.4, "color": "k"}, GYRO_TEXT["reference-code"]: {"ls": "--"}}}],
        rw.figure_path("defect1_gyro_tilt.png"), panel_size=(8.5, 3.0))
    rw.figure(p1, "Defect 1: tilt(t) for the four gyro modes")
    p1b = plot_eigenvalues({GYRO_TEXT[g]: g1["eig"][g] for g in GYROS}, rw.figure_path("defect1_nutation_eig.png"),
                           title="Eigenvalues of the reduced A_S (C-frame, bernardes2023) per gyro mode")
    pairs = {g: nutation_pair(g1["eig"][g]) for g in GYROS}
    rw.figure(p1b, "Defect 1: the nutation pair is " + ", ".join(
        f"{fmt_complex(pairs[g], '.4g')} ({g})" for g in GYROS) + " (the third eigenvalue of A_S is real)")


def _section_gyro(rw: ReportWriter, g1: dict, sizes: dict) -> None:
    data = rw.data
    rw.section("1. Rotor gyro term: γ̇ J_pz ω × r coded as J_pz ω × r")
    mom = g1["momentum"]
    rw.para("Bernardes2023 (44) has the rotor term γ̇ J_pz ω × r on the left; the code drops γ̇, i.e. it gives the rotor "
            f"an axial angular momentum of J_pz·1 rad/s = {mom['reference_code_J_pz']:.3g} N m s instead of "
            f"J_pz Ω_h = {mom['rotor_J_pz_Omega_h']:.4f} N m s — {mom['rotor_J_pz_Omega_h'] / mom['body_Iz_omega_bar']:.1f}× "
            f"the body's own spin momentum I_z ω̄ = {mom['body_Iz_omega_bar']:.4f} N m s. With the physical sign (rotor "
            "turning against the body, SPEC §2) this stiffens the nutation; with the wrong sign the rotor momentum "
            "adds to the body's and the nutation slows. Same closed loop and 45° start for each gyro mode "
            "(RK4 at 1 ms, controller at 1 kHz" + ("; and the exact reference numerics" if sizes["gyro_exact"] else "")
            + ").")
    dtilt = _gyro_table(rw, g1, sizes)
    rw.para(f"SPEC §7 (independent check): physical sign below 2° after ≈ {SPEC_TILT['t_below_2deg_full']} s as without "
            f"gyro; wrong sign grows to ≈ {SPEC_TILT['tilt_6s_wrong_sign']:g}° in 6 s "
            + ("(columns on the right: the exact reference numerics). " if sizes["gyro_exact"] else
               "(here with RK4 at 1 ms; `--full` adds the exact reference numerics). ")
            + "The tilt histories of full, reference-code and off differ "
            f"by at most {max(dtilt['reference-code'], dtilt['off']):.2f}°, so the missing γ̇ hardly shows in this 45° "
            "test, whereas the nutation frequency almost triples and, in `reports/bernardes2023_simulations`, the "
            "complete plant's m curves on large manoeuvres and needs a larger α after each goal change.")
    _gyro_figures(rw, g1)
    data["gyro"] = {"eig_A_S": {g: g1["eig"][g] for g in GYROS}, "nutation_pair": {g: nutation_pair(g1["eig"][g]) for g in GYROS},
                    "spec_nutation_pair": SPEC_NUTATION, "momentum": mom,
                    "runs": {k: {kk: r[kk] for kk in ("t_below_2deg", "tilt_end", "tilt_max", "status")}
                             for k, r in g1["runs"].items()}}


def _section_mirror(rw: ReportWriter, m2: dict) -> None:
    data = rw.data
    rw.section("2. Gravity mirror: R g^E instead of R^T g^E")
    gm = m2["gravity_E_mirrored_t0"]
    rw.para("The code forms gravity in body axes as R g^E (R = R^EB), i.e. it applies R R g^E in E. For a tilt θ about a "
            "horizontal axis, R² is a rotation by 2θ: at the 45° start the applied 'gravity' is "
            f"({gm[0]:.2f}, {gm[1]:.2f}, {gm[2]:.2f}) m/s² instead of (0, 0, −9.81) — horizontal. Attitude does not "
            "depend on position or velocity, so it is unchanged; translation is not.")
    rows = [["RK4 1 ms, 1 kHz", m2["rk4_attitude_diff"], m2["rk4_horizontal_diff_end"]]]
    rw.table(["integrator", "max |Δq|, |Δω| with vs without mirror",
              f"|Δ horizontal position| at {m2['runs']['rk4/true']['t'][-1]:g} s [m]"],
             rows, floatfmt=["s", ".1e", ".3f"], caption="Defect 2: same closed loop with and without the mirror")
    tt = m2["runs"]["rk4/true"]["t"]
    ser_x = {}
    for k, lab in (("rk4/true", "true g"), ("rk4/mirror", "mirrored g"), ("reference", "reference code")):
        r = m2["runs"][k]
        for i, w in ((0, "x"), (1, "y")):
            ser_x[f"{lab}: {w}"] = (r["t"], r["s"][:, i])
    sty = {"true g: x": {"color": "tab:blue"}, "true g: y": {"color": "tab:blue", "ls": "--"},
           "mirrored g: x": {"color": "tab:red"}, "mirrored g: y": {"color": "tab:red", "ls": "--"},
           "reference code: x": {"color": "k", "lw": 0.8}, "reference code: y": {"color": "k", "ls": "--", "lw": 0.8}}
    att = {"true g": np.degrees(tilt_angle(m2["runs"]["rk4/true"]["q"])),
           "mirrored g": np.degrees(tilt_angle(m2["runs"]["rk4/mirror"]["q"]))}
    p2 = plot_time_panels(tt, [
        {"series": ser_x, "ylabel": "position  [m]", "title": "horizontal position (solid x, dashed y); reference code = "
                                                              "mirror + Euler on v_B", "styles": sty, "legend_ncol": 3},
        {"series": att, "ylabel": "tilt  [deg]", "title": "tilt: identical with and without the mirror",
         "styles": {"mirrored g": {"ls": "--", "lw": 2}}}],
        rw.figure_path("defect2_gravity_mirror.png"), panel_size=(8.5, 3.0))
    rw.figure(p2, "Defect 2: horizontal position with and without the gravity mirror (RK4), and the reference code")
    data["gravity_mirror"] = {k: m2[k] for k in ("rk4_attitude_diff", "rk4_horizontal_diff_end", "gravity_E_true",
                                                  "gravity_E_mirrored_t0")}
    data["gravity_mirror"]["reference_code_position_end"] = m2["runs"]["reference"]["s"][-1]
    data["gravity_mirror"]["rk4_true_position_end"] = m2["runs"]["rk4/true"]["s"][-1]
    data["gravity_mirror"]["rk4_mirror_position_end"] = m2["runs"]["rk4/mirror"]["s"][-1]


def _section_euler(rw: ReportWriter, e3: dict, sizes: dict) -> None:
    rw.section("3. Explicit Euler on the body-frame velocity")
    wbar = e3["omega_bar"]
    rw.para("Bernardes2023 (86)–(87) integrate v_B with explicit Euler: v_B⁺ = v_B + Δt (F/m + g_B − ω × v_B). For the "
            f"horizontal part of v_B in upright spin at ω̄ = {wbar:.3f} rad/s this is multiplication by 1 + iω̄Δt (complex "
            "notation in the body xy-plane), whose modulus √(1 + (ω̄Δt)²) exceeds 1: the speed grows by that factor every "
            "step, ≈ exp(ω̄²Δt t/2), although nothing pushes the vehicle. Test: upright hover at ω̄, thrust = m g along "
            f"e_z held constant (α = 0, γ̇ = Ω_h), horizontal velocity 1 m/s, no mirror, {sizes['euler_duration']:g} s.")
    rows = []
    for lab, r in e3["hover"].items():
        pred = r["growth_per_step"] ** (r["t"][-1] / r["dt"])
        rows.append([lab, f"{r['growth_per_step']:.10f}", pred, r["speed_h"][-1], r["s"][-1, 0]])
    rw.table(["integrator", "|1 + iω̄Δt| per step", f"predicted |v| at {sizes['euler_duration']:g} s [m/s]",
              "simulated |v_h| [m/s]", "x [m]"], rows, floatfmt=["s", "s", ".4f", ".4f", ".3f"],
             caption="Horizontal speed growth in hover (exact: constant 1 m/s)")


def _euler_figure(rw: ReportWriter, e3: dict) -> None:
    p3 = plot_time_panels(None, [
        {"series": {lab: (r["t"], r["speed_h"]) for lab, r in e3["hover"].items()} |
         {f"predicted {lab}": (r["t"], r["growth_per_step"] ** (r["t"] / r["dt"])) for lab, r in e3["hover"].items()
          if r["integrator"] == "euler-body"},
         "ylabel": "|v_h|  [m/s]", "title": "horizontal speed in hover (start 1 m/s)",
         "styles": {f"predicted {lab}": {"color": "k", "ls": ":", "lw": 1.2} for lab in e3["hover"]}},
        {"series": {lab: (r["t"], np.maximum(r["dL"], 1e-17)) for lab, r in e3["torque_free"].items()},
         "ylabel": "|L(t) − L(0)|/|L(0)|  [-]", "logy": True, "title": "torque-free body: angular momentum in E"},
        {"series": {lab: (r["t"], np.maximum(r["dE"], 1e-17)) for lab, r in e3["torque_free"].items()},
         "ylabel": "|E(t) − E(0)|/E(0)  [-]", "logy": True, "title": "torque-free body: rotational kinetic energy"}],
        rw.figure_path("defect3_euler.png"), panel_size=(8.5, 2.9))
    rw.figure(p3, "Defect 3: Euler growth of |v_B| in hover, and momentum/energy drift of each integrator for a "
                  "torque-free spinning body")


def _euler_conservation(rw: ReportWriter, e3: dict, sizes: dict) -> None:
    data, wbar = rw.data, e3["omega_bar"]
    w0 = e3["torque_free_w0"]
    rows = [[lab, r["dt"], float(r["dL"][-1]), float(r["dE"][-1])] for lab, r in e3["torque_free"].items()]
    rw.table(["integrator", "Δt [s]", f"|ΔL|/|L| at {sizes['torque_free_duration']:g} s", "|ΔE|/E"], rows,
             floatfmt=["s", "g", ".2e", ".2e"],
             caption=f"Torque-free body (no thrust, no drag, rotor at rest; ω₀ = ({w0[0]:g}, {w0[1]:g}, {w0[2]:.3f}) rad/s "
                     "about the asymmetric CoM inertia): drift of the conserved quantities")
    tf = e3["torque_free"]
    rw.para(f"spinlin's default (RK4, normalised quaternion) keeps |L| to {tf['rk4 1 ms']['dL'][-1]:.1e} and E to "
            f"{tf['rk4 1 ms']['dE'][-1]:.1e} at 1 ms ({tf['rk4 0.1 ms']['dL'][-1]:.1e} / {tf['rk4 0.1 ms']['dE'][-1]:.1e} at "
            f"0.1 ms); explicit Euler on the rotation (both velocity forms integrate ω the same way) gains "
            f"{100 * tf['euler-body 1 ms']['dE'][-1]:.0f} % energy in {sizes['torque_free_duration']:g} s at 1 ms and "
            f"{100 * tf['euler-body 0.1 ms']['dE'][-1]:.1f} % at 0.1 ms. The translational defect appears only with "
            "`integrator='euler-body'`: `'euler'` (velocity in E) keeps |v_h| = 1 m/s exactly in the hover test.")
    data["euler"] = {"omega_bar": wbar,
                     "hover": {lab: {"dt": r["dt"], "integrator": r["integrator"], "growth_per_step": r["growth_per_step"],
                                     "speed_end": float(r["speed_h"][-1]), "x_end": float(r["s"][-1, 0])}
                               for lab, r in e3["hover"].items()},
                     "torque_free": {lab: {"dt": r["dt"], "integrator": r["integrator"], "dL_end": float(r["dL"][-1]),
                                           "dE_end": float(r["dE"][-1])} for lab, r in e3["torque_free"].items()},
                     "torque_free_w0": w0}


def render(c0, g1, m2, e3, out: Path, mode: str, sizes: dict) -> ReportWriter:
    rw = ReportWriter(out, "Defects of the Bernardes2023 reference simulator (SPEC §7)")
    rw.para(f"Generated by `analyses/reference_code_defects.py --{mode}`. The public Python simulator of Bernardes2023 "
            "departs from the paper's equations in three places (SPEC §7). spinlin reproduces each behind an explicit "
            "option — `gyro='reference-code'`, `SimOptions(gravity_mirror=True)`, `SimOptions(integrator='euler-body')` "
            "(plus `MNVController(reference_code=True)` and `ActuatorModel(direction_delay=1)`) — never as a default. "
            "Vehicle `bernardes2023` (SPEC §2.1); closed loop = the MNV controller as coded (SPEC §7 item 4); initial "
            "state of the reference CSV: 45° about y, ω₀ = (0, 0, 0.3·0.02·Ω_h) = (0, 0, 5.304) rad/s, at rest." +
            (" Smoke-test sizes: the numbers are not meaningful." if mode == "smoke" else ""))
    data = rw.data
    data["meta"] = {"generator": "analyses/reference_code_defects.py", "spinlin_version": spinlin.__version__,
                    "mode": mode, "sizes": sizes}
    _section_csv(rw, c0)
    _section_gyro(rw, g1, sizes)
    _section_mirror(rw, m2)
    _section_euler(rw, e3, sizes)
    _euler_figure(rw, e3)
    _euler_conservation(rw, e3, sizes)
    return rw


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options (``--out``, ``--quick`` (default) / ``--full`` / ``--smoke``)."""
    p = base_study_parser(PROG, __doc__, DEFAULT_OUT)
    add_size_modes(p, full_help="also the gyro comparison with the exact reference numerics; longer drift runs")
    args = p.parse_args(argv)
    args.mode = size_mode(args)
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the analysis; returns the exit status (0; 2 on bad input, with one error line on stderr)."""
    return run_study(PROG, argv, parse_args, work)


def work(args):
    """Run the four parts, render and write the report; ``(ReportWriter, run times)``."""
    sizes = SIZES[args.mode]
    t0 = time.perf_counter()
    c0 = part_csv(sizes)
    g1 = part_gyro(sizes)
    m2 = part_mirror(sizes, c0)
    e3 = part_euler(sizes)
    t_sim = time.perf_counter() - t0
    rw = render(c0, g1, m2, e3, Path(args.out), args.mode, sizes)
    rw.write()
    return rw, (f"{args.mode}: simulations {t_sim:.1f} s, total {time.perf_counter() - t0:.1f} s; csv "
                f"{c0['runtime']:.1f} s, gyro {sum(g1['runtime'].values()):.1f} s, mirror "
                f"{sum(m2['runtime'].values()):.1f} s, euler {sum(e3['runtime'].values()):.1f} s")


if __name__ == "__main__":
    sys.exit(main())
