#!/usr/bin/env python
"""Zhang2019 Sec. 6-7 in simulation: measured hover (62)-(63), take-off of Fig. 8, hand launch of Fig. 9.

1. The hover measured in flight (62)-(63) beside the prediction (59)-(61) and spinlin's SPEC
   monospinner; sensitivities of the hover to the uncertain parameters and the smallest parameter
   changes that reproduce (62) (the fit of all parameters is the "as-flown" vehicle).
2. Fig. 8: take-off and a 1 m step in ``y`` of the as-flown vehicle under the nominal discrete
   LQR + Kalman (46)-(50), without and with integral action on the height; steady offsets
   against the closed form of the linear loop.
3. Fig. 9: the hand launch (30 % spin-rate, 20° roll and pitch) in the paper's variables.

Everything numeric comes from :mod:`spinlin.studies.experiments` and
:mod:`spinlin.studies.experiment_flights`; this script collects and renders::

    python analyses/zhang2019_experiments.py --out reports/zhang2019_experiments          # < 60 s
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

import spinlin
from spinlin.analysis.hover import solve_hover
from spinlin.data.published import ZHANG2019_EIG, ZHANG2019_HOVER, ZHANG2019_MEASURED_HOVER
from spinlin.model.attitude import spin_axis_tilt
from spinlin.model.catalogue import monospinner
from spinlin.model.noise import NoiseModel
from spinlin.report import ReportWriter, parse_study_args, run_study, study_parser
from spinlin.report.plotting import plot_time_panels
from spinlin.sim.simulation import ExitStatus
from spinlin.report.plotting_experiments import plot_fit_changes, plot_flight, plot_height_errors
from spinlin.studies import experiment_flights as fl
from spinlin.studies import experiments as ex

PROG = "zhang2019_experiments"
DEFAULT_OUT = "reports/zhang2019_experiments"
DEFAULT_SEED = 2019
#: Sizes: take-off scenario, hand-launch duration, corners flown, launch scales.
SIZES = {
    "smoke": {"takeoff": {"duration": 3.0, "t_step": 1.5, "window": 0.5}, "launch_duration": 1.0, "corners": False,
              "scales": [0.5, 1.0]},
    "quick": {"takeoff": {}, "launch_duration": 12.0, "corners": True, "scales": [round(0.1 * i, 1) for i in range(1, 11)]},
    "full": {"takeoff": {"duration": 30.0}, "launch_duration": 20.0, "corners": True,
             "scales": [round(0.05 * i, 2) for i in range(1, 21)]},
}
#: Parameter groups fitted to (62): name -> parameters (the first is the as-flown vehicle).
GROUPS = {
    "all (as-flown)": ex.FIT_PARAMETERS,
    "propeller r_P,x, r_P,y, κ": ("r_P_x", "r_P_y", "kappa"),
    "drag K_d": ("K_d_x", "K_d_y", "K_d_z"),
    "inertia I_B (6 entries)": ("I_xx", "I_yy", "I_zz", "I_xy", "I_xz", "I_yz"),
    "propeller + drag": ("r_P_x", "r_P_y", "kappa", "K_d_x", "K_d_y", "K_d_z"),
}
QUANT_LABELS = ("Δω_x [rad/s]", "Δω_y [rad/s]", "Δω_z [rad/s]", "Δf̄ [N]", "Δ|ω̄| [rad/s]", "Δtilt n_a [°]",
                "Δazimuth n_a [°]")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options (``--out``, ``--quick`` (default) / ``--full`` / ``--smoke``, ``--seed``)."""
    p = study_parser(PROG, __doc__, DEFAULT_OUT, DEFAULT_SEED, quick_help="default sizes for `make report` (< 60 s)",
                     full_help="longer runs, finer launch scales", seed_help="seed of the sensor/actuator noise")
    return parse_study_args(p, argv)


# --------------------------------------------------------------------------- 1. hover
def hover_part() -> dict:
    """Zhang2019 (59)-(63) against the model: summaries, sensitivities, fits."""
    v = monospinner()
    h = solve_hover(v)
    params = ex.hover_parameters(v)
    names = list(params)
    sens = ex.hover_sensitivities(v, names)
    spin = ex.hover_summary(h.omega_B, v, h.thrust)
    meas = ex.hover_summary(ex.MEASURED_OMEGA, v, ex.MEASURED_THRUST)
    pred = ex.hover_summary(ZHANG2019_HOVER["omega_B"], v, ZHANG2019_HOVER["thrust"])
    q = lambda s: np.array([*s.omega_B, s.thrust_from_rates, s.omega_bar, s.tilt_deg, s.azimuth_deg])  # noqa: E731
    mismatch = q(meas) - q(spin)
    # linearised minimum-norm change (from the sensitivities) of the fitted parameters: cross-check of the fit
    rows = [names.index(n) for n in ex.FIT_PARAMETERS]
    d_lin = np.linalg.pinv(sens[rows][:, :3].T) @ mismatch[:3]
    fits = {g: ex.fit_hover(v, p) for g, p in GROUPS.items()}
    as_flown = fits["all (as-flown)"].vehicle
    design, filt = _nominal_loop(v)
    offsets = {g: (fl.static_height_offset(design, filt.K_f, filt.C, f.vehicle, f.hover) if f.success else None)
               for g, f in fits.items()}
    nutation = {"spinlin": ex.nutation_pair(v, h)}
    nutation.update({g: ex.nutation_pair(f.vehicle, f.hover) for g, f in fits.items() if f.success})
    hf = fits["all (as-flown)"].hover
    return {"nutation": nutation, "vehicle": v, "hover": h, "params": params, "names": names, "sens": sens, "spinlin": spin,
            "measured": meas, "predicted": pred, "mismatch": mismatch, "d_lin": d_lin, "fits": fits,
            "as_flown": as_flown, "as_flown_summary": ex.hover_summary(hf.omega_B, as_flown, hf.thrust),
            "as_flown_hover": hf, "offsets": offsets}


def _nominal_loop(v):
    from spinlin.sim.controllers.factory import CONTROL_PERIOD, discrete_lqr_kalman, position_lqr_design

    design = position_lqr_design(v, dt=CONTROL_PERIOD)
    return design, discrete_lqr_kalman(design)


# --------------------------------------------------------------------------- 2. take-off
def takeoff_part(hv: dict, sizes: dict, seed: int) -> dict:
    """Fig. 8 flown by the as-flown vehicle under the nominal loops."""
    sc = fl.TakeoffScenario(**sizes["takeoff"])
    out = fl.fly_takeoff(hv["vehicle"], hv["as_flown"], sc, seed=seed)
    r = out["result"]
    plain = out["controllers"]["lqr"]
    terms = fl.static_height_offset_terms(out["design"], plain.K_f, plain.C, hv["as_flown"], out["plant_hover"])
    rows = {}
    for m, key in enumerate(out["members"]):
        rows[key] = {"label": fl.TAKEOFF_MEMBERS[key], "status": int(r.status[m]),
                     "offsets": {k: fl.height_offset(r, m, w, sc.z_ref) for k, w in sc.windows().items()},
                     "step": fl.step_metrics(r.t, r.position[m, :, 1], sc.t_step, 0.0, sc.step_y),
                     "saturated_fraction": float(r.saturation_frequency[m]),
                     "z_min": float(np.nanmin(r.position[m, :, 2])),
                     "last_position": _last_finite(r.position[m]).tolist(), "t_end": float(r.t_end[m])}
    integ = out["controllers"]["integral"]
    return {"scenario": sc, "out": out, "rows": rows, "terms": terms,
            "K_i": integ.K_i, "integral_eigs": integ.design.continuous_equivalent_eigenvalues}


def _last_finite(a: np.ndarray) -> np.ndarray:
    """Last row of ``a`` (T, k) without NaN (records after a member stopped are NaN)."""
    ok = np.flatnonzero(np.all(np.isfinite(a), axis=1))
    return a[ok[-1]] if ok.size else np.full(a.shape[1], np.nan)


# --------------------------------------------------------------------------- 3. hand launch
def launch_part(hv: dict, sizes: dict, seed: int) -> dict:
    """Fig. 9: the corners of the launch with every loop of ``LAUNCH_LOOPS``, and the launch scaled down."""
    sc = fl.HandLaunchScenario(duration=sizes["launch_duration"])
    corners = fl.fly_hand_launches(hv["vehicle"], hv["as_flown"], sc,
                                   launches=None if sizes["corners"] else [(sc.spin_factor, sc.roll_deg, sc.pitch_deg)],
                                   seed=seed)
    k, rd, pd = sc.spin_factor, sc.roll_deg, sc.pitch_deg
    scaled = [(1 + s * (k - 1), s * rd, s * pd) for s in sizes["scales"]]
    loops = ("lqr_kalman", "lqr_kalman_qw", "state_feedback")
    sc_runs = fl.fly_hand_launches(hv["vehicle"], hv["as_flown"], sc, launches=scaled, loops=loops, seed=seed + 1)
    largest = {}
    for loop in loops:
        ok = [rc["recovered"] for rc in sc_runs["recovery"][loop]]
        s_ok = [s for s, o in zip(sizes["scales"], ok) if o]
        first_fail = next((s for s, o in zip(sizes["scales"], ok) if not o), None)
        largest[loop] = {"recovered": ok, "largest_below_first_failure":
                         max([s for s in s_ok if first_fail is None or s < first_fail], default=None),
                         "first_failure": first_fail}
    _, filt = _nominal_loop(hv["vehicle"])
    i_phi, j_phi = filt.design.model.index("phi"), filt.meas_states.index("phi")
    kf = {"sigma_phi_deg": math.degrees(math.sqrt(filt.P[i_phi, i_phi])),
          "meas_phi_deg": math.degrees(NoiseModel().sigma_attitude), "gain_phi": float(filt.K_f[i_phi, j_phi])}
    return {"scenario": sc, "corners": corners, "scales": sizes["scales"], "scaled": sc_runs, "largest": largest,
            "filter": kf}


# --------------------------------------------------------------------------- rendering
def _outcome(rc: dict) -> str:
    """Table cell of one launch: recovered (settle time) or how it failed."""
    if rc["recovered"]:
        return f"yes, {rc['settle_time']:.2f} s"
    if rc["status"] != 0:
        return f"no: {ExitStatus(rc['status']).name.lower().replace('_', ' ')} at {rc['t_end']:.1f} s"
    return f"no: tilt {rc['final_tilt_deg']:.0f}° at the end"


def _num(x):
    """``x`` as a float, None (shown as —) when not finite (a run that stopped before the window)."""
    return float(x) if x is not None and math.isfinite(x) else None


def _fmt_delta(names, params, d, top: int = 4) -> str:
    order = np.argsort(-np.abs(d))[:top]
    return ", ".join(f"{params[names[i]].label} {d[i]:+.2f}" for i in order)


def _section_hover(rw: ReportWriter, hv: dict) -> None:
    rw.section("1. Measured hover (62)–(63) against the model")
    params, names = hv["params"], hv["names"]
    P, S, M, F = hv["predicted"], hv["spinlin"], hv["measured"], hv["as_flown_summary"]
    h, hf = hv["hover"], hv["as_flown_hover"]
    rw.para("Zhang2019 predict the hover (59)–(61) from their model and measure (62)–(63) in flight (Sec. 7.1). "
            "spinlin's monospinner is the SPEC §2.1 vehicle (its unpublished parameters identified from (56) and "
            "(59)–(61)). Tilt and azimuth give the direction of the spin axis n_a = ω̄/|ω̄| (9) in B: its angle from "
            "the thrust axis n_P = e_z and its direction in the body x–y plane. (62) names no frame; it is read as "
            "body rates, like (60). Printed precision of (62): ±0.05 rad/s.")
    res = ZHANG2019_MEASURED_HOVER["resolution"]["omega_B"]
    rows = []
    for i, lab in enumerate(("ω̄_x [rad/s]", "ω̄_y [rad/s]", "ω̄_z [rad/s]")):
        rows.append([lab, P.omega_B[i], S.omega_B[i], M.omega_B[i], F.omega_B[i], M.omega_B[i] - S.omega_B[i]])
    rows += [["|ω̄| [rad/s]", P.omega_bar, S.omega_bar, M.omega_bar, F.omega_bar, M.omega_bar - S.omega_bar],
             ["tilt of n_a from n_P [°]", P.tilt_deg, S.tilt_deg, M.tilt_deg, F.tilt_deg, M.tilt_deg - S.tilt_deg],
             ["azimuth of n_a in B [°]", P.azimuth_deg, S.azimuth_deg, M.azimuth_deg, F.azimuth_deg,
              M.azimuth_deg - S.azimuth_deg],
             ["f̄ [N] (printed / solved)", P.thrust, S.thrust, M.thrust, F.thrust, M.thrust - S.thrust],
             ["f̄ from (11), m = 0.208 kg [N]", P.thrust_from_rates, S.thrust_from_rates, M.thrust_from_rates,
              F.thrust_from_rates, M.thrust_from_rates - S.thrust_from_rates],
             ["s̄_x^C [mm]", 1e3 * ZHANG2019_HOVER["s_x_C"], 1e3 * h.s_C[0], None, 1e3 * hf.s_C[0], None],
             ["v̄_y^C [m/s]", ZHANG2019_HOVER["v_y_C"], h.v_C[1], None, hf.v_C[1], None]]
    rw.table(["quantity", "predicted (59)–(61)", "spinlin (SPEC §2.1)", "measured (62)–(63)", "as-flown fit",
              "measured − spinlin"], rows, floatfmt=".4g",
             caption="Hover: paper's prediction, spinlin, flight measurement and the as-flown vehicle")
    d = M.omega_B - S.omega_B
    rw.para(f"The measured rates differ from spinlin's by ({d[0]:+.3f}, {d[1]:+.3f}, {d[2]:+.3f}) rad/s, i.e. "
            f"{abs(d[0]) / res:.1f}, {abs(d[1]) / res:.1f} and {abs(d[2]) / res:.1f} times the printed precision; the "
            f"spin rate differs by {M.omega_bar - S.omega_bar:+.3f} rad/s ({100 * (M.omega_bar / S.omega_bar - 1):+.2f} %), "
            f"the tilt of n_a by {M.tilt_deg - S.tilt_deg:+.2f}° and its azimuth by {M.azimuth_deg - S.azimuth_deg:+.2f}°: "
            "mostly the spin axis turns in the body about n_P. By (11) the thrust follows from the rates and the mass: "
            f"{M.thrust_from_rates:.4f} N for the measured rates, within the printed (63) = {M.thrust:.2f} ± 0.005 N, so "
            "(63) adds no equation and the mass is kept at 0.208 kg.")
    rows = []
    for n, row in zip(names, hv["sens"]):
        p = params[n]
        rows.append([p.label, f"{p.nominal:.4g} {p.unit}", f"{p.scale:.3g}", p.why] + list(row))
    rows.append(["**needed: measured − spinlin**", "", "", ""] + list(hv["mismatch"]))
    rw.table(["parameter", "nominal", "scale", "why this scale"] + list(QUANT_LABELS), rows, floatfmt=".3g",
             caption="Sensitivity of the hover to +1 scale of each parameter (central differences of the solved "
                     "hover (11)–(12), ±1 % of a scale); the last row is the change (62) needs")
    sens, mis = hv["sens"], hv["mismatch"]
    iq = {k: ex.SENSITIVITY_QUANTITIES.index(k) for k in ("omega_bar", "tilt_deg", "azimuth_deg")}
    single = [(n, mis[iq["azimuth_deg"]] / row[iq["azimuth_deg"]], row) for n, row in zip(names, sens)
              if n in ex.FIT_PARAMETERS and abs(row[iq["azimuth_deg"]]) > 1e-9]
    single.sort(key=lambda t: abs(t[1]))
    rows = [[params[n].label, k, k * row[iq["omega_bar"]], k * row[iq["tilt_deg"]]] for n, k, row in single[:5]]
    rows.append(["**needed**", None, mis[iq["omega_bar"]], mis[iq["tilt_deg"]]])
    rw.table(["parameter alone", "change for the azimuth shift [scales]", "then Δ|ω̄| [rad/s]", "then Δtilt [°]"],
             rows, floatfmt=".3g", caption=f"One parameter at a time (linearised): the change that turns n_a by the "
             f"needed {mis[iq['azimuth_deg']]:+.2f}° and what it does to the spin rate and tilt (the five smallest)")
    side = [abs(k * row[iq["omega_bar"]] - mis[iq["omega_bar"]]) for _, k, row in single]
    worst = single[int(np.argmin(side))]
    rw.para(f"Turning n_a by the measured {mis[iq['azimuth_deg']]:+.2f}° with one of the {len(single)} fitted parameters "
            f"alone misses the measured spin-rate change ({mis[iq['omega_bar']]:+.3f} rad/s) by at least "
            f"{min(side):.2f} rad/s ({params[worst[0]].label}, which needs {worst[1]:+.1f} scales), "
            f"{min(side) / res:.0f} times the printed precision of "
            "(62): the measured hover needs a combination of parameter changes.")
    fits = hv["fits"]
    rows = []
    failed = {}
    for g, f in fits.items():
        if f.success:
            verdict = "yes" + ("" if f.within_bounds else " (outside ±3 scales)")
        elif f.rank < len(ex.MEASURED_OMEGA) or f.unconstrained_residual > 1e-9:
            verdict = f"no: these parameters move only {f.rank} of the 3 equations (12)"
            failed[g] = (f"they move only {f.rank} of the 3 equations"
                         + ("; the inertia exerts no torque along ω̄, ω̄·(ω̄ × I ω̄) = 0, so it cannot change the "
                            "balance of propeller torque and drag along the spin axis" if g.startswith("inertia") else ""))
        else:
            worst = int(np.argmax(np.abs(f.unconstrained_delta)))
            val = ex.parameter_values(hv["vehicle"], [f.names[worst]])[0] + \
                params[f.names[worst]].scale * f.unconstrained_delta[worst]
            verdict = (f"no: needs {params[f.names[worst]].label} = {val:.3g} "
                       f"({f.unconstrained_delta[worst]:+.1f} scales)" + (" < 0" if val < 0 else ""))
            failed[g] = f"the only solution needs {params[f.names[worst]].label} = {val:.3g}"
        nut = hv["nutation"].get(g) if f.success else None
        rows.append([g, len(f.names), verdict, f.distance if f.success else None,
                     float(np.max(np.abs(f.delta))) if f.success else None,
                     _fmt_delta(f.names, params, f.delta) if f.success else "—",
                     None if hv["offsets"][g] is None else 100 * hv["offsets"][g],
                     "—" if nut is None else f"{nut.real:.3f} ± {nut.imag:.3f}i"])
    rw.table(["parameters changed", "n", "reproduce (62) exactly?", "|δ| [scales]", "max |δ_i| [scales]",
              "largest changes [scales]", "predicted Fig. 8 offset [cm]", "nutation pair of A_c [1/s]"], rows,
             floatfmt=".3g",
             caption=f"Smallest change (least squares in scales, SLSQP; bounds ±{ex.FIT_BOUND:g} scales, K_d ≥ 0, "
                     "inertia positive definite with I_1 + I_2 ≥ I_3) that makes (62) an exact hover")
    f0 = fits["all (as-flown)"]
    ok = [g for g, f in fits.items() if f.success and f.within_bounds]
    lin_err = float(np.max(np.abs(hv["d_lin"] - f0.delta)))
    offs = [hv["offsets"][g] for g in ok]
    av = hv["as_flown"]
    rw.para(f"**As-flown vehicle.** Changing all {len(f0.names)} parameters, the smallest change that makes (62) an "
            f"exact hover is {f0.distance:.2f} scales long (largest single change {np.max(np.abs(f0.delta)):.2f} "
            f"scales: {_fmt_delta(f0.names, params, f0.delta)}); the same change from the linearised sensitivities "
            f"differs by at most {lin_err:.3f} scales. Its hover, solved from scratch, is "
            f"({', '.join(f'{w:.4f}' for w in hf.omega_B)}) rad/s, f̄ = {hf.thrust:.4f} N"
            + (" (also the branch solve_hover finds without a guess)" if f0.default_branch else "")
            + f". It is kept as the named vehicle `{av.name}` (r_P = ({av.r_P[0]:.4f}, {av.r_P[1]:.4f}) m, "
            f"κ = {av.kappa:.4f} m, K_d = ({', '.join(f'{k:.3g}' for k in av.K_d)}) N m s², I_B diagonal "
            f"({', '.join(f'{av.inertia[i, i] * 1e5:.1f}' for i in range(3))}) × 1e-5, products "
            f"({av.inertia[0, 1] * 1e5:.2f}, {av.inertia[0, 2] * 1e5:.2f}, {av.inertia[1, 2] * 1e5:.2f}) × 1e-5 kg m²) "
            "and flies as the plant in Sections 2–3.")
    spread = (max(offs) - min(offs)) if offs else 0.0
    nut = [hv["nutation"][g] for g in ok]
    n0 = hv["nutation"]["spinlin"]
    z56 = complex(ZHANG2019_EIG[3])
    rw.para(f"**What this can and cannot decide.** (62) gives three equations (12); {len(ok)} of the "
            f"{len(fits)} parameter groups reproduce it exactly within the bounds ({'; '.join(ok)}), so the "
            "measurement does not identify the parameters: the difference is explained by changes of "
            f"{min(fits[g].distance for g in ok):.1f} to {max(fits[g].distance for g in ok):.1f} scales (largest "
            f"single change {max(float(np.max(np.abs(fits[g].delta))) for g in ok):.1f} scales), but which parameters "
            "were off is not decided. "
            + ("It does rule some explanations out: " + "; ".join(f"{g} alone cannot give (62) ({why})"
                                                                    for g, why in failed.items()) + ". " if failed else "")
            + "The steady height offset of the Fig. 8 loop does not "
            f"separate the candidates either: they predict {100 * min(offs):.2f} cm to {100 * max(offs):.2f} cm "
            f"(spread {100 * spread:.1e} cm), because the static offset depends only on the plant's hover (rates, "
            "thrust, and with them the attitude and the hover circle), which (62) fixes. Their dynamics differ: the "
            "nutation pair of A_c (43) is " + ", ".join(f"{z.real:.3f} ± {z.imag:.3f}i" for z in nut)
            + f" 1/s (spinlin's vehicle {n0.real:.3f} ± {n0.imag:.3f}i; the paper prints {z56.real:.1f} ± "
            f"{z56.imag:.1f}i after (58), from its own model), so a nutation frequency and damping measured in flight would discriminate; the paper gives none.")
    p = plot_fit_changes(rw.figure_path("hover_fit.png"), [params[n].label for n in ex.FIT_PARAMETERS],
                         {g: np.array([f.delta[f.names.index(n)] if n in f.names else np.nan
                                       for n in ex.FIT_PARAMETERS]) for g, f in fits.items() if f.success},
                         bound=ex.FIT_BOUND, title="Parameter changes that make (62) an exact hover")
    rw.figure(p, "Changes (in scales) of the parameter sets that reproduce the measured hover (62) exactly")


def _section_takeoff(rw: ReportWriter, tk: dict, hv: dict) -> None:
    rw.section("2. Take-off with a 1 m step in y (Zhang2019 Fig. 8)")
    sc, out, rows = tk["scenario"], tk["out"], tk["rows"]
    t0 = sc.paper_t0
    rw.para("**Model.** The paper spins the vehicle up on a platform (a bearing about n_a) with the thrust ramped to "
            "the hover value and switches the full control on near the equilibrium. Here: the vehicle starts at the "
            "nominal hover attitude and body rates, f_P = f̄ (nominal), centre of mass at rest at "
            f"z = {sc.z_start:g} m; the controller is on from the start with the reference z_ref = {sc.z_ref:g} m, "
            f"which steps by {sc.step_y:g} m in y {sc.t_step:g} s later (as 15 s − 11 s in Fig. 8). The plant is the "
            "as-flown vehicle of Section 1; the controllers know only the nominal model. Times are shifted so that the "
            f"take-off is at {t0:g} s as in Fig. 8; the ground is not modelled (the lowest height reached by loops "
            f"(a) and (b) is {min(rows[k]['z_min'] for k in ('lqr', 'integral')):.3f} m). The run ends "
            f"{sc.duration:g} s after the take-off (no landing). Sensor and actuator noise of SPEC §5.")
    rw.para("**Controllers** (1 kHz, the discrete LQR of Zhang2019 (46) with the Sec. 4 weights and the steady-state "
            "Kalman filter (47)–(49) with the SPEC §5 sigmas): (a) the paper's loop, with the reference applied so that "
            "a step does not enter the filter as a jump (the prediction is re-expressed about the new reference) and "
            "the estimate started at the first measurement (the estimator runs before the switch-on); (b) the same "
            "with integral action on the height: the model (58) augmented by ξ̇ = z − z_ref (linearised: δs_z − s̄_x^C "
            f"δθ), ZOH at 1 kHz, dlqr with weight {sc.integral_weight:g} on ξ (gain K_i = {tk['K_i']:.3f} N/(m s)), "
            f"integrating while |z − z_ref| ≤ {sc.integral_band:g} m (no wind-up in the climb); (c) "
            "`DiscreteLQRKalman` itself with the reference fed through its measurement (the shifted position), the "
            "naive way to command a step.")
    w = sc.windows()
    table = []
    for key, r in rows.items():
        o = r["offsets"]
        st = r["step"]
        table.append([r["label"], "completed" if r["status"] == 0 else
                      f"{ExitStatus(r['status']).name.lower().replace('_', ' ')} {r['t_end']:.1f} s after take-off",
                      *(_num(x) for x in (100 * o["before step"]["mean"], 100 * o["before step"]["std"],
                                          100 * o["end"]["mean"], 100 * o["end"]["std"], st["rise_time"],
                                          100 * st["overshoot"], st["settling_time"], 100 * r["saturated_fraction"]))])
    table.append(["closed form of the linear loop (a)", "", None, None, 100 * tk["terms"]["offset"], None, None, None,
                  None, None])
    rw.table(["loop", "run", f"z − z_ref [cm], {w['before step'][0] + t0:g}–{w['before step'][1] + t0:g} s",
              "std [cm]", f"z − z_ref [cm], {w['end'][0] + t0:g}–{w['end'][1] + t0:g} s", "std [cm]",
              "y rise 10–90 % [s]", "y overshoot [%]", "y settling ±5 % [s]", "saturated periods [%]"], table,
             floatfmt=".3g", caption=f"Steady height offsets (mean over the windows) and the y step (seed {tk['seed']})")
    a, b = rows["lqr"], rows["integral"]
    e_a, e_b = a["offsets"]["end"], b["offsets"]["end"]
    terms = tk["terms"]
    big = sorted(((k, v) for k, v in terms.items() if k != "offset"), key=lambda kv: -abs(kv[1]))[:3]
    rw.para(f"**Offsets.** The paper's loop settles {100 * abs(e_a['mean']):.1f} cm "
            f"{'below' if e_a['mean'] < 0 else 'above'} the reference (last {w['end'][1] - w['end'][0]:g} s; the closed "
            f"form of the linear loop gives {100 * terms['offset']:.2f} cm, difference "
            f"{100 * abs(e_a['mean'] - terms['offset']):.2f} cm against a noise standard deviation of "
            f"{100 * e_a['std']:.1f} cm); with the height integral the offset is {100 * e_b['mean']:+.2f} cm "
            f"(± {100 * e_b['std']:.1f} cm): {'removed' if abs(e_b['mean']) < 0.2 * abs(e_a['mean']) else 'not removed'}. "
            "In the closed form the offset is the nominal controller's answer to the constant deviation it sees in the "
            "as-flown hover: largest parts " + ", ".join(f"{k} {100 * v:+.2f} cm" for k, v in big)
            + f" (the thrust itself differs by only {1e3 * (tk['out']['plant_hover'].thrust - hv['hover'].thrust):+.2f} mN). "
            "So a mismatch of the hover rates alone, without a thrust error, gives the kind of steady offset the "
            "caption of Fig. 8 describes (\"due to the discrepancy between the expected hover solution and the true "
            "hover solution\").")
    c = rows["lqr_ref_in_filter"]
    c_ok = c["status"] == 0 and abs(c["last_position"][1] - sc.step_y) < 0.2 and abs(c["last_position"][2] - sc.z_ref) < 0.2
    fate = ("also follows it" if c_ok else
            f"diverges after the step (it leaves the {fl.EXIT_RADIUS:g} m radius {c['t_end'] - sc.t_step:.1f} s after "
            "the step)" if c["status"] != 0 else
            f"does not follow it (last position ({', '.join(f'{p:.2f}' for p in c['last_position'])}) m)")
    rw.para(f"**The y step.** Loops (a) and (b) follow the 1 m step (rise {a['step']['rise_time']:.2f} s and "
            f"{b['step']['rise_time']:.2f} s, overshoot {100 * a['step']['overshoot']:.0f} % and "
            f"{100 * b['step']['overshoot']:.0f} %, within ±5 % after {a['step']['settling_time']:.1f} s and "
            f"{b['step']['settling_time']:.1f} s). Loop (c) {fate}, saturated in {100 * c['saturated_fraction']:.0f} % of its periods: fed through the "
            "measurement, the step reads to the filter as a 1 m jump of the vehicle, which the filter, whose only "
            "process noise is the actuator noise (49)–(51), turns into a velocity estimate. The paper does not say how "
            "its step was applied.")
    res, tt = out["result"], out["result"].t + t0
    ref = np.array([sc.reference()(t) for t in out["result"].t])
    vl = (t0, t0 + sc.t_step)
    hv_ = hv["hover"]
    for key, name in (("lqr", "fig8_lqr.png"), ("integral", "fig8_integral.png")):
        m = out["members"].index(key)
        p = plot_flight(rw.figure_path(name), tt, res.x[m], ref, vlines=vl, f_bar=hv_.thrust,
                        f_max=hv["vehicle"].f_max, xlabel="t  [s]  (take-off at 11 s as in Fig. 8)",
                        title=f"Take-off and y step, as-flown plant: {fl.TAKEOFF_MEMBERS[key]}")
        rw.figure(p, f"Fig. 8 in simulation, {fl.TAKEOFF_MEMBERS[key]}: position and reference, body rates, "
                     "(1,2,3) roll and pitch E → B, thrust")
    errs = {fl.TAKEOFF_MEMBERS[k]: res.position[out["members"].index(k), :, 2] - ref[:, 2] for k in ("lqr", "integral")}
    p = plot_height_errors(rw.figure_path("fig8_height.png"), tt, errs, predicted=terms["offset"],
                           windows=[(w0 + t0, w1 + t0) for w0, w1 in w.values()], vlines=vl, ylim=(-0.3, 0.3),
                           xlabel="t  [s]  (take-off at 11 s)", title="Height error: offset and its removal")
    rw.figure(p, "Height error z − z_ref of loops (a) and (b), the closed-form offset of (a) and the averaging windows "
                 "(shaded)")


def _section_launch(rw: ReportWriter, ln: dict, hv: dict) -> None:
    rw.section("3. Hand launch (Zhang2019 Fig. 9)")
    sc, cr = ln["scenario"], ln["corners"]
    rw.para("**Model.** The vehicle leaves the hand at (0, 0, "
            f"{sc.z0:g}) m with the as-flown plant's hover velocity, its attitude the plant's hover attitude turned by "
            f"δφ = {sc.roll_deg:+g}°, δθ = {sc.pitch_deg:+g}° (C/L angles (17)), its angular velocity {sc.spin_factor:g} × "
            "the plant's hover rates (−30 %) and f_P at the hover thrust; the nominal controller is switched on at the "
            f"throw, placed at {sc.paper_t0:g} s as in Fig. 9 (before it the vehicle is in the hand, not simulated); "
            "the reference is the launch point. The signs of the deviations are not given in the paper: the 7 other "
            "sign combinations are flown too. Recovered: the plant's hover axis stays within "
            f"{sc.tilt_tol:g}° of vertical from some time on and the vehicle ends within {sc.pos_tol:g} m of the "
            f"reference after {sc.duration:g} s. SPEC §5 noise, seed {ln['seed']}. The statistics of such launches "
            "(Monte Carlo, LMI certificate) are in [region_of_attraction](../region_of_attraction/report.md); this is "
            "the single representative trajectory in the paper's variables.")
    rows = []
    for j, (k, r, p) in enumerate(cr["launches"]):
        row = [f"{k:g} ω̄, φ {r:+g}°, θ {p:+g}°"]
        for loop in cr["loops"]:
            row.append(_outcome(cr["recovery"][loop][j]))
        rows.append(row)
    rw.table(["launch"] + [fl.LAUNCH_LOOPS[l] for l in cr["loops"]], rows,
             caption="Recovered? (time after the throw from which the hover axis stays within "
                     f"{sc.tilt_tol:g}° of vertical; 'left radius': farther than {fl.EXIT_RADIUS:g} m from the origin)")
    lg = ln["largest"]
    rows = [[fl.LAUNCH_LOOPS[l], ", ".join("✓" if o else "✗" for o in lg[l]["recovered"]),
             lg[l]["largest_below_first_failure"], lg[l]["first_failure"]] for l in lg]
    rw.table(["loop", "recovered at scales " + ", ".join(f"{s:g}" for s in ln["scales"]),
              "largest scale before the first failure", "first failing scale"], rows,
             caption=f"The launch ({sc.spin_factor:g} ω̄, {sc.roll_deg:+g}°, {sc.pitch_deg:+g}°) scaled: "
                     "spin factor 1 + s (k − 1), angles s × (roll, pitch)")
    n_sf = sum(rc["recovered"] for rc in cr["recovery"].get("state_feedback", []))
    n_kf = sum(rc["recovered"] for rc in cr["recovery"].get("lqr_kalman", []))
    n = len(cr["launches"])
    s_kf = lg["lqr_kalman"]["largest_below_first_failure"]
    n_qw = (sum(rc["recovered"] for rc in cr["recovery"]["lqr_kalman_qw"]) if "lqr_kalman_qw" in cr["recovery"]
            else None)
    s_qw = lg["lqr_kalman_qw"]["largest_below_first_failure"] if "lqr_kalman_qw" in lg else None
    kf = ln["filter"]
    rw.para(f"**Verdict.** The gain is the same in every loop; only the estimate differs. With the exact state "
            f"the thrown vehicle recovers in {n_sf} of {n} sign combinations (compare the region-of-attraction study); "
            f"with the paper's filter (46)–(50) in {n_kf} of {n}"
            + (f", and along the launch direction only up to {s_kf:g} of the launch" if s_kf else
               ", not even at the smallest scale flown")
            + f". The filter with the SPEC §5 sigmas has the actuator noise as its only process noise (49)–(51): its "
            f"a-priori standard deviation of δφ is {kf['sigma_phi_deg']:.2g}° against the measurement's "
            f"{kf['meas_phi_deg']:.2g}°, so one attitude measurement moves the estimate by {kf['gain_phi']:.1e} of its "
            "innovation: it trusts its linear model, which in a launch (30 % spin-rate error, 20° tilts) is far off. "
            "The paper's launch recovered. Either its estimator trusted the measurements more (its noise levels were "
            "measured and not published) or its launch was gentler than the caption's \"about 30 %\" and \"about "
            "20°\"; this study cannot tell which. The launch of Fig. 9 is reproduced with state feedback, not with "
            "the SPEC §5 filter."
            + (f" The filter of loop (c) of [zhang2019_fig7](../zhang2019_fig7/report.md) (the same with a process "
               f"noise Q_w on every state, calibrated there against parameter errors) recovers in {n_qw} of {n}"
               + (f" and along the launch direction up to {s_qw:g} of the launch" if s_qw else "")
               + (": as many as with the exact state — a filter that does not trust its model recovers the launch, as it "
                  "keeps Fig. 7's good region." if n_qw >= n_sf else
                  f", fewer than the {n_sf} with the exact state.") if n_qw is not None else ""))
    res = cr["result"]
    L = len(cr["launches"])
    for loop, name in (("state_feedback", "fig9_state_feedback.png"), ("lqr_kalman", "fig9_lqr_kalman.png")):
        m = cr["loops"].index(loop) * L
        x = res.x[m]
        ok = np.all(np.isfinite(x), axis=1)
        ref = np.tile(cr["reference"], (len(res.t), 1))
        p = plot_flight(rw.figure_path(name), res.t[ok] + sc.paper_t0, x[ok], ref[ok], vlines=(sc.paper_t0,),
                        f_bar=hv["hover"].thrust, f_max=hv["vehicle"].f_max,
                        xlabel="t  [s]  (thrown at 2 s as in Fig. 9)",
                        title=f"Hand launch, as-flown plant: {fl.LAUNCH_LOOPS[loop]}")
        rw.figure(p, f"Fig. 9 in simulation ({sc.spin_factor:g} ω̄, {sc.roll_deg:+g}°, {sc.pitch_deg:+g}°), "
                     f"{fl.LAUNCH_LOOPS[loop]}: position, body rates, (1,2,3) roll and pitch E → B, thrust")
    hp = cr["plant_hover"]
    panels = []
    for i, loop in enumerate(cr["loops"]):
        ser = {}
        for j, (k, r, p_) in enumerate(cr["launches"]):
            ser[f"{k:g}, {r:+g}°, {p_:+g}°"] = np.degrees(spin_axis_tilt(hp.n_a_B, res.quaternion[i * L + j]))
        panels.append({"series": ser, "ylabel": "tilt of n_a  [deg]", "title": fl.LAUNCH_LOOPS[loop], "ylim": (0, 90),
                       "legend": i == 0, "legend_ncol": 2})
    p = plot_time_panels(res.t + sc.paper_t0, panels, rw.figure_path("fig9_tilt.png"),
                         xlabel="t  [s]  (thrown at 2 s)", title="Tilt of the plant's hover axis after the throw")
    rw.figure(p, "Tilt of the as-flown hover axis n_a from vertical for every sign combination of the launch, per loop")


def render(hv: dict, tk: dict, ln: dict, args, sizes: dict, times: dict) -> ReportWriter:
    """Write the report (markdown, figures, data)."""
    rw = ReportWriter(args.out, "Zhang2019 experiments in simulation: measured hover, Fig. 8 take-off, Fig. 9 hand launch")
    mode = args.mode
    rw.para(f"Generated by `analyses/zhang2019_experiments.py --{mode}` (seed {args.seed}). Zhang2019 Sec. 6–7: "
            "(59)–(63), Figs. 8–9, with spinlin's nonlinear model (`spinlin.sim.simulation.simulate`, RK4 at 1 ms) and "
            "the controllers of `spinlin.sim.controllers` (the integral action: `spinlin.sim.controllers.integral`). "
            + ("Smoke-test sizes: the numbers are not meaningful." if mode == "smoke" else
               "Default sizes (what `make report` runs)." if mode == "quick" else "Full sizes (longer runs)."))
    _section_hover(rw, hv)
    _section_takeoff(rw, tk, hv)
    _section_launch(rw, ln, hv)
    rw.section("Notes")
    nm = NoiseModel()
    rw.bullets([
        "Noise (SPEC §5, the paper's measured values are unpublished): position σ = "
        f"{1e3 * nm.sigma_position:g} mm, roll/pitch σ = {math.degrees(nm.sigma_attitude):g}°, body rates σ = "
        f"{nm.sigma_rates:g} rad/s, motor force σ = {nm.sigma_motor:g} N, actuator σ = {nm.sigma_actuator:g} N "
        "(every 1 ms period); velocities are not measured (48). The filters use the same sigmas.",
        "Measurements at 1 kHz (the paper's motion capture sends at 50 Hz and the estimator runs at 1 kHz; the 50 Hz "
        "sampling is not modelled).",
        "Parameter scales (plausible errors) are choices of this study, stated in the sensitivity table; the fits "
        f"are bounded to ±{ex.FIT_BOUND:g} scales. r_P,z does not enter the hover for n_P = e_z (r_P × n_P has no z "
        "component) and is not fitted.",
        "Erratum carried from spinlin.data.published: (59) prints v̄_x^C = 0.11 m/s; by (25) v̄_x^C = 0 and the value is "
        "v̄_y^C.",
    ])
    rw.data.update({
        "meta": {"generator": "analyses/zhang2019_experiments.py", "spinlin_version": spinlin.__version__, "mode": mode,
                 "seed": args.seed, "sizes": sizes, "noise": nm.as_dict()},
        "hover": {"predicted": hv["predicted"].as_dict(), "spinlin": hv["spinlin"].as_dict(),
                  "measured": hv["measured"].as_dict(), "as_flown": hv["as_flown_summary"].as_dict(),
                  "mismatch": dict(zip(ex.SENSITIVITY_QUANTITIES, hv["mismatch"].tolist())),
                  "parameters": {n: {"nominal": p.nominal, "scale": p.scale, "unit": p.unit, "why": p.why}
                                 for n, p in hv["params"].items()},
                  "sensitivities_per_scale": {n: dict(zip(ex.SENSITIVITY_QUANTITIES, row.tolist()))
                                              for n, row in zip(hv["names"], hv["sens"])},
                  "linearised_min_norm_delta": dict(zip(ex.FIT_PARAMETERS, hv["d_lin"].tolist())),
                  "fits": {g: {**f.as_dict(), "predicted_fig8_offset": hv["offsets"][g]} for g, f in hv["fits"].items()},
                  "as_flown_vehicle": {"mass": hv["as_flown"].mass, "inertia": hv["as_flown"].inertia.tolist(),
                                       "r_P": hv["as_flown"].r_P.tolist(), "kappa": hv["as_flown"].kappa,
                                       "K_d": hv["as_flown"].K_d.tolist()}},
        "takeoff": {"scenario": {k: getattr(tk["scenario"], k) for k in tk["scenario"].__dataclass_fields__},
                    "closed_form_offset_terms": tk["terms"], "K_i": tk["K_i"],
                    "integral_closed_loop_eigenvalues": [[float(e.real), float(e.imag)] for e in tk["integral_eigs"]],
                    "loops": tk["rows"], "seed": tk["seed"]},
        "hand_launch": {"scenario": {k: getattr(ln["scenario"], k) for k in ln["scenario"].__dataclass_fields__},
                        "launches": [list(l) for l in ln["corners"]["launches"]],
                        "recovery": ln["corners"]["recovery"], "scales": ln["scales"], "scaled": ln["largest"],
                        "seed": ln["seed"], "seed_scaled": ln["seed"] + 1, "filter": ln["filter"]},
    })
    return rw


def main(argv: list[str] | None = None) -> int:
    """Run the analysis; returns the exit status (0; 2 on bad input, with one error line on stderr)."""
    return run_study(PROG, argv, parse_args, work)


def work(args):
    """Run the three parts, render and write the report; ``(ReportWriter, run times)``."""
    sizes = SIZES[args.mode]
    times = {}
    t0 = time.perf_counter()
    hv = hover_part()
    times["hover"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    tk = takeoff_part(hv, sizes, args.seed)
    tk["seed"] = args.seed
    times["take-off"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    ln = launch_part(hv, sizes, args.seed + 1)
    ln["seed"] = args.seed + 1
    times["hand launch"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    rw = render(hv, tk, ln, args, sizes, times)
    rw.write()
    times["report"] = time.perf_counter() - t1
    return rw, (f"{args.mode}: total {time.perf_counter() - t0:.1f} s; "
                + ", ".join(f"{k} {v:.1f} s" for k, v in times.items()))


if __name__ == "__main__":
    sys.exit(main())
