#!/usr/bin/env python
"""Zhang2019 Fig. 7: which loop did the paper fly?  Monte Carlo maps for four loops and four sizes.

Writes ``OUT/report.md``, ``OUT/data.json`` (deterministic), PNG figures and the sweep records
(``OUT/_work/sweeps/``, not tracked by git, resumable with ``--resume``)::

    python analyses/zhang2019_fig7.py --out reports/zhang2019_fig7            # minutes (make report)
    python analyses/zhang2019_fig7.py --out reports/zhang2019_fig7/full --full --loops kalman --sizes 0.1

Default (``make report``): grid through the chosen design (-0.32, -0.03) m at 10 cm, 10 vehicles per
cell (50 at the chosen design), loops measured / kalman / process_noise / multirate at ±1, 2, 5, 10 %.  ``--full``: the paper's
2 cm grid and 200 vehicles (about 35 min per loop and size on 2 cores; choose them with ``--loops``
and ``--sizes``).  Everything numeric comes from :mod:`spinlin.studies` (design_maps, design_loops,
design_margins, fig7_shape) run through the sweep runner; this script only collects and renders.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

import numpy as np

import spinlin
from spinlin.analysis.saturation import NoiseModel
from spinlin.model.design import load_design_geometry
from spinlin.report import ReportWriter, base_study_parser, fmt_num, run_study
from spinlin.studies import design_maps as dm
from spinlin.studies import design_loops
from spinlin.studies import design_margins as dmg
from spinlin.studies import fig7_shape
from spinlin.studies.stats import proportion

DEFAULT_OUT = "reports/zhang2019_fig7"
PROG = "zhang2019_fig7"
#: Printed on Ctrl-C: the sweeps are resumable.
INTERRUPTED = "interrupted; the sweep records written so far are kept: continue with --resume"
LOOPS = ("measured", "kalman", "process_noise", "multirate")
SIZES = (0.01, 0.02, 0.05, 0.10)
DEFAULTS = {"step": 0.10, "vehicles": 10, "level_vehicles": 50, "calibration_vehicles": 50}
FULL = {"step": 0.02, "vehicles": dm.N_VEHICLES, "level_vehicles": dm.N_VEHICLES, "calibration_vehicles": 50}
#: Smallest sizes (tests): two loops, one size, 0.2 s flights.
SMOKE = {"step": 0.20, "vehicles": 2, "level_vehicles": 2, "calibration_vehicles": 2, "duration": 0.2,
         "loops": ("kalman", "process_noise"), "sizes": (0.10,), "mismatch_rels": (-0.02, 0.02)}
LABELS = {"measured": "(a) LQR on measured states", "kalman": "(b) LQR + Kalman (47)-(49)",
          "process_noise": "(c) Kalman with Q_w", "multirate": "(d) multi-rate Kalman"}
#: The margin loop of each Monte Carlo loop (spinlin.analysis.margins); (a) has the state-feedback loop
#: transfer (noise does not enter L), (d) is periodic (no LTI margin).
MARGIN_LOOP = {"measured": "state_feedback", "kalman": "lqg", "process_noise": "lqg_process_noise"}
MISMATCH_RELS = (-0.10, -0.05, -0.02, -0.01, 0.01, 0.02, 0.05, 0.10)
MARGIN_LABELS = {"state_feedback": "(a) state feedback", "lqg": "(b) LQR + Kalman", "lqg_process_noise": "(c) with Q_w"}


def _floats(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None
    if not vals or any(not (0 < v < 1) for v in vals):
        raise argparse.ArgumentTypeError(f"{text!r}: sizes must lie in (0, 1) (fractions, e.g. 0.1 = ±10 %)")
    return vals


def _loops(text: str) -> tuple[str, ...]:
    vals = tuple(v.strip() for v in text.split(",") if v.strip())
    bad = [v for v in vals if v not in LOOPS]
    if not vals or bad:
        raise argparse.ArgumentTypeError(f"{text!r}: loops must be among {', '.join(LOOPS)}")
    return vals


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options."""
    p = base_study_parser(PROG, __doc__, DEFAULT_OUT)
    p.add_argument("--seed", type=int, default=2019, help="Monte Carlo seed (default 2019)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: all CPUs; 1 = serial)")
    p.add_argument("--dask-scheduler", default=None, help="dask.distributed scheduler address (instead of --workers)")
    p.add_argument("--resume", action="store_true", help="continue the sweeps stored in OUT/_work/sweeps")
    p.add_argument("--quiet", action="store_true", help="no progress bars or stage messages")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--full", action="store_true", help="the paper's 2 cm grid and 200 vehicles per cell")
    size.add_argument("--smoke", action="store_true", help="smallest sizes (tests): 3 x 3 grid, 2 vehicles, 0.2 s")
    p.add_argument("--step", type=float, default=None, help="grid spacing through the chosen design [m] (default 0.10)")
    p.add_argument("--vehicles", type=int, default=None, help="perturbed vehicles per cell (default 10)")
    p.add_argument("--level-vehicles", type=int, default=None,
                   help="vehicles per size at the chosen design (default 50)")
    p.add_argument("--calibration-vehicles", type=int, default=None,
                   help="vehicles per q of the Q_w calibration (default 50)")
    p.add_argument("--loops", type=_loops, default=None, help=f"comma-separated loops (default {','.join(LOOPS)})")
    p.add_argument("--sizes", type=_floats, default=None,
                   help="comma-separated perturbation half-widths (default 0.01,0.02,0.05,0.1)")
    p.add_argument("--process-noise", type=float, default=dm.DEFAULT_PROCESS_NOISE,
                   help=f"Q_w = q^2 I of loop (c), q per step in SI units (default {dm.DEFAULT_PROCESS_NOISE:g}: "
                        "the calibration of spinlin.studies.design_loops)")
    p.add_argument("--duration", type=float, default=None, help="simulated time per vehicle [s] (default 10)")
    a = p.parse_args(argv)
    base = dict(DEFAULTS, loops=LOOPS, sizes=SIZES, duration=dm.DURATION, mismatch_rels=MISMATCH_RELS)
    base.update(FULL if a.full else SMOKE if a.smoke else {})
    for k, v in base.items():
        if getattr(a, k, None) is None:
            setattr(a, k, v)
    if min(a.vehicles, a.level_vehicles, a.calibration_vehicles) < 1:
        p.error(f"--vehicles = {a.vehicles}, --level-vehicles = {a.level_vehicles}, --calibration-vehicles = "
                f"{a.calibration_vehicles}: must be >= 1")
    if not (np.isfinite(a.duration) and a.duration > 0):
        p.error(f"--duration = {a.duration}: must be > 0 s")
    if not (np.isfinite(a.step) and a.step > 0):
        p.error(f"--step = {a.step}: must be > 0 m")
    if a.workers is not None and a.workers < 1:
        p.error(f"--workers = {a.workers}: must be >= 1")
    if not (np.isfinite(a.process_noise) and a.process_noise > 0):
        p.error(f"--process-noise = {a.process_noise}: must be a finite sigma > 0")
    if a.seed < 0:
        p.error(f"--seed = {a.seed}: the seed must be an integer >= 0")
    return a


# --------------------------------------------------------------------------- compute
def _log(args, msg: str) -> None:
    if not args.quiet:
        print(msg, file=sys.stderr, flush=True)


def _loop_kw(loop: str, args) -> dict:
    return {"loop": loop, "process_noise": args.process_noise if loop == "process_noise" else None}


def compute(args, executor) -> dict:
    """Hover and Fig. 6 values on the grid, the Q_w calibration, the maps, the levels, the margins."""
    geo = load_design_geometry()
    cx, cy = geo.default_electronics
    sweeps = Path(args.out) / "_work" / "sweeps"
    if not args.resume and sweeps.exists():
        shutil.rmtree(sweeps)
    noise = NoiseModel()
    times: dict = {}
    run = dict(executor=executor, resume=args.resume, quiet=args.quiet)

    t0 = time.perf_counter()
    xs, ys = dm.grid_axes(args.step, anchor=(cx, cy))
    _log(args, f"hover and Fig. 6 on the {xs.size} x {ys.size} grid ...")
    hg = dm.hover_grid(xs, ys, out_dir=sweeps / "hover", **run)
    sg = dm.saturation_grid(hg, noise, dm.DT, out_dir=sweeps / "saturation", **run)
    on = hg.index_of(cx, cy)
    if on is None or not hg.exists[on]:
        raise RuntimeError(f"the chosen design ({cx}, {cy}) is not a hover point of the grid")
    omega = hg.guess(*on)
    times["hover + Fig. 6 values"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    _log(args, "calibration of Q_w at the chosen design ...")
    cal = dm.calibrate_process_noise(cx, cy, omega, noise=noise, duration=args.duration,
                                     n_vehicles=args.calibration_vehicles,
                                     out_dir=sweeps / "calibration", **run)
    times["Q_w calibration"] = time.perf_counter() - t0

    maps: dict = {}
    t0 = time.perf_counter()
    for loop in args.loops:
        for size in args.sizes:
            _log(args, f"Fig. 7 map: {loop}, ±{100 * size:g} %, {args.vehicles} vehicles ...")
            mc, _ = dm.montecarlo_grid(hg, seed=args.seed, n_vehicles=args.vehicles, perturbation=size,
                                       duration=args.duration, noise=noise, out_dir=sweeps / f"mc-{loop}-{size:g}",
                                       rows_per_chunk=max(1, -(-hg.ys.size // 2)),  # two simulations per map
                                       **_loop_kw(loop, args), **run)
            maps[(loop, size)] = mc
    times["Fig. 7 maps"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    levels = {}
    for loop in args.loops:
        _log(args, f"chosen design at every size: {loop} ...")
        levels[loop] = dm.montecarlo_levels(cx, cy, omega, (0.0,) + tuple(args.sizes), seed=args.seed,
                                            n_vehicles=args.level_vehicles, duration=args.duration, noise=noise,
                                            out_dir=sweeps / f"levels-{loop}", **_loop_kw(loop, args), **run)
    times["chosen-design levels"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    _log(args, "loop margins per design point ...")
    mg = dmg.margins_grid(hg, noise=noise, process_noise=args.process_noise, out_dir=sweeps / "margins", **run)
    from spinlin.analysis.hover import solve_hover
    from spinlin.analysis.margins import loop_margins
    from spinlin.model.catalogue import monospinner
    from spinlin.model.design import design_vehicle

    curves = {name: loop_margins(v, solve_hover(v, guess=g), dm.DT, noise, args.process_noise)
              for name, v, g in (("monospinner", monospinner(), None), ("chosen design", design_vehicle(cx, cy),
                                                                         np.asarray(omega, dtype=float)))}
    mism = dm.mismatch_table(cx, cy, args.mismatch_rels, loops=("lqg", "lqg_process_noise", "state"), noise=noise,
                             process_noise=args.process_noise, out_dir=sweeps / "mismatch", **run)
    times["margins + linear mismatch"] = time.perf_counter() - t0
    return {"geo": geo, "chosen": (cx, cy), "noise": noise, "hg": hg, "sg": sg, "cal": cal, "maps": maps,
            "curves": curves,
            "levels": levels, "margins": mg, "mismatch": mism, "times": times}


def shapes(res: dict, args) -> dict:
    """Shape metrics (:func:`spinlin.studies.fig7_shape.shape_metrics`) of every map."""
    hg, sg = res["hg"], res["sg"]
    on = hg.index_of(*res["chosen"])
    out = {}
    for (loop, size), mc in res["maps"].items():
        f = np.where(mc.status == "ok", mc.failures, np.nan)
        m = fig7_shape.shape_metrics(f, sg.log10_p, mc.n_vehicles, mc.xs, mc.ys, chosen_failures=f[on],
                                     feasible=hg.feasible)
        m["reproduces"] = fig7_shape.reproduces_shape(m)
        out[(loop, size)] = m
    return out


def correlations(res: dict, args) -> dict:
    """Spearman rank correlation of each loop's failures (largest size) with its disk margin."""
    size = max(args.sizes)
    fails = {MARGIN_LOOP[lp]: res["maps"][(lp, size)].failures for lp in args.loops if lp in MARGIN_LOOP}
    return dmg.failures_vs_margins(res["margins"], fails, "alpha")


# --------------------------------------------------------------------------- render
def _sec_intro(rw: ReportWriter, res: dict, args) -> None:
    hg = res["hg"]
    cx, cy = res["chosen"]
    mode = "full" if args.full else "smoke" if args.smoke else "default"
    rw.para(f"spinlin {spinlin.__version__}. Mode: **{mode}** — grid "
            f"{hg.xs.size} × {hg.ys.size} at {args.step * 1000:g} mm through the chosen design ({cx}, {cy}) m "
            f"(x ∈ [{hg.xs[0]:g}, {hg.xs[-1]:g}], y ∈ [{hg.ys[0]:g}, {hg.ys[-1]:g}] m), {args.vehicles} perturbed "
            f"vehicles per cell, {args.level_vehicles} per size at the chosen design (paper: 2 cm, 200 vehicles; "
            "`--full`). The design family, hover search, perturbation rule and Fig. 6 are those of "
            "[zhang2019_design_maps](../zhang2019_design_maps/report.md).")
    rw.para("Zhang2019 Sec. 5.2.2 flies, for each electronics position, 200 perturbed vehicles for 10 s with the "
            "nominal controller, from the nominal hover, with measurement noise (47) and actuator noise (50), and "
            "counts a failure when the vehicle ends more than 5 m from the reference. It does not say how the "
            "state reaches the LQR. Four loops, all with the same discrete LQR gain (Sec. 4 weights, ZOH at 1 kHz):")
    rw.bullets([
        "(a) **measured**: u = −K z on the noisy measured states, no filter; the velocity is measured exactly "
        "(σ_v = 0; the platform of (48) has no velocity sensor, so (a) is an idealisation, an upper bound for "
        "what an estimator can give).",
        "(b) **kalman**: the steady-state Kalman filter of (47)-(49), whose only process noise is the actuator "
        "noise entering through B — the filter trusts the nominal model.",
        f"(c) **process_noise**: that filter designed with a further white process noise Q_w = q² I on every "
        f"state (q = {args.process_noise:g} per step in the SI unit of each state), chosen by the calibration "
        "below.",
        "(d) **multirate**: the experiment's sensors (Sec. 7): pose (position, roll, pitch) from motion capture "
        "at 50 Hz, body rates (gyroscope) and motor force (ESC) at 1 kHz; the filter predicts every 1 ms step and "
        "corrects with the pose every 20th step (periodic steady-state Kalman gains).",
    ])
    rw.para(f"Failure: farther than {dm.FAIL_RADIUS:g} m from the reference at the end of {args.duration:g} s "
            f"(the paper's criterion), or diverged, or beyond {dm.EXIT_RADIUS:g} m at any time (a cut-off: such "
            "members are stopped, they would end beyond 5 m anyway unless they came back from 50 m). "
            f"Seed {args.seed}; grid point i draws its vehicles and noise from `point_rng(seed, i)`, the same "
            "draws for every loop and size (common random numbers; sizes scale the same uniform draws).")


def _sec_full(rw: ReportWriter, args) -> None:
    """Summary of the paper-size run stored in ``OUT/full`` (if present; not re-run by ``make report``)."""
    import json

    path = Path(args.out) / "full" / "data.json"
    if args.full or args.smoke or not path.is_file():
        return
    d = json.loads(path.read_text(encoding="utf-8"))
    st = d["settings"]
    rw.section("Paper-size map (stored run)")
    rows = []
    for key, m in sorted(d["shape"].items()):
        loop, size = key.split("/")
        rows.append([LABELS.get(loop, loop), f"±{100 * float(size):g} %", fmt_num(m["best_failures"], "g"),
                     fmt_num(m["median_failures"], "g"), f"{m['n_good']} / {m['n_simulated']}",
                     "yes" if m["flat"] else "no", "yes" if m["small"] else "no",
                     fmt_num(m["spearman_rho"], "+.2f"), fmt_num(m["chosen_failures"], "g"),
                     "**yes**" if key in d["reproduces"] else "no"])
    rw.para(f"`--full` run kept in [full/report.md](full/report.md) (produced once, not by `make report`): grid "
            f"{len(d['grid']['xs'])} × {len(d['grid']['ys'])} at {1000 * st['step']:g} mm, {st['vehicles']} "
            f"vehicles per cell, seed {st['seed']} (the paper's resolution and count).")
    rw.table(["loop", "size", f"best cell / {st['vehicles']}", "median", "good cells", "flat", "small", "ρ(Fig. 6)",
              f"chosen / {st['vehicles']}", "paper's shape"], rows)
    if (Path(args.out) / "full" / "fig7_loops.png").is_file():
        rw.figure("full/fig7_loops.png", "Paper-size failure map (stored run; hatched: no hover; red star: chosen design)")
    rw.data["full_run"] = {"settings": st, "shape": d["shape"], "reproduces": d["reproduces"]}


def _sec_calibration(rw: ReportWriter, res: dict, args) -> None:
    cal = res["cal"]
    rw.section("Q_w of loop (c): calibration")
    rw.para(f"Monte Carlo at the chosen design, ±{100 * cal.perturbation:g} %, {cal.n_vehicles} vehicles, seed "
            f"{cal.seed} (not the maps' seed {args.seed}: the choice is not fitted to the draws it is judged on), "
            f"Q_w = q² I for each q; rule: {design_loops.CHOICE_RULE}. The baseline (b) on the same draws fails "
            f"{cal.baseline['failures']} of {cal.n_vehicles}.")
    rows = [[f"{q:g}", "no filter" if f < 0 else int(f), d] for q, f, d in
            zip(cal.qs, cal.failures, cal.median_final_distance)]
    rw.table(["q per step", f"failures / {cal.n_vehicles}", "median final distance [m]"], rows,
             floatfmt=["s", "s", ".3g"])
    same = cal.chosen_q is not None and np.isclose(cal.chosen_q, args.process_noise)
    rw.para(f"The rule picks q = {fmt_num(cal.chosen_q, 'g')}; the maps use q = {args.process_noise:g}"
            + (" (the same)." if same else " (given by `--process-noise`, not the calibrated value)."))


def _sec_maps(rw: ReportWriter, res: dict, sh: dict, args) -> None:
    from spinlin.report.plotting_fig7 import plot_failure_panels

    hg = res["hg"]
    N = args.vehicles
    rw.section("Failure maps: four loops × four perturbation sizes")
    maps = {k: np.where(mc.status == "ok", mc.failures, np.nan) for k, mc in res["maps"].items()}
    good = {k: fig7_shape.good_region(v, N)[0] for k, v in maps.items()}
    p = plot_failure_panels(hg.xs, hg.ys, maps, ~hg.exists, args.loops, args.sizes, N,
                            rw.figure_path("fig7_loops.png"), chosen=res["chosen"], labels=LABELS, good=good,
                            title=f"Failures of {N} perturbed vehicles per cell in {args.duration:g} s")
    rw.figure(p, "Fig. 7 analogue for each loop (rows) and perturbation size (columns); hatched: no hover; "
                 "white outline: good region; red star: chosen design (−0.32, −0.03) m.")
    rw.para("Shape, not level, is compared with the paper (its geometry and perturbation range are unpublished): "
            "**good region** = cells whose count the Monte Carlo cannot tell from the best cell's (not above the "
            "upper end of the best cell's 95 % Wilson interval); **flat** = it holds ≥ "
            f"{100 * fig7_shape.MIN_GOOD_FRACTION:g} % of the simulated cells but not all; **small** = none of its "
            f"cells loses more than {100 * fig7_shape.SMALL_FRACTION:g} % of its vehicles (the paper: \"a similar "
            "small number of failure cases\"); **ρ(Fig. 6)** = Spearman rank correlation of the failure counts with "
            "Fig. 6's log10 P on the same cells (the paper: both maps have the same good region), over all hover "
            "cells and over the cells with f̄ ≤ f_max only (above f_max both maps fail for a trivial reason); "
            "**overlap** = fraction of the good region among as many lowest-log10 P cells; the chosen design must "
            "lie in the good region. A map *has the paper's shape* when it has a flat and small good region, "
            f"ρ > 0 with p < {fig7_shape.ALPHA:g} (all hover cells) and the chosen design inside.")
    rows = []
    for loop in args.loops:
        for size in args.sizes:
            m = sh[(loop, size)]
            rho = "—" if m["spearman_rho"] is None else f"{m['spearman_rho']:+.2f} (p {m['spearman_p']:.2g})"
            rf = ("—" if m["spearman_rho_feasible"] is None else
                  f"{m['spearman_rho_feasible']:+.2f} (p {m['spearman_p_feasible']:.2g})")
            rows.append([LABELS[loop], f"±{100 * size:g} %", fmt_num(m["median_failures"], "g"),
                         f"{m['n_good']} / {m['n_simulated']} (≤ {fmt_num(m['good_threshold'], 'g')})",
                         "yes" if m["flat"] else "no", "yes" if m["small"] else "no", rho, rf,
                         fmt_num(m["fig6_overlap"], ".2f"),
                         fmt_num(m["chosen_failures"], "g"),
                         {True: "yes", False: "no", None: "—"}[m["chosen_in_good"]],
                         "**yes**" if m["reproduces"] else "no"])
    rw.table(["loop", "size", f"median failures / {N}", "good cells (threshold)", "flat", "small", "ρ(Fig. 6)",
              "ρ(Fig. 6), f̄ ≤ f_max", "overlap",
              f"chosen / {N}", "chosen in good", "paper's shape"], rows)


def _verdict(sh: dict, args) -> tuple[list, str]:
    """Which loops and sizes have the paper's shape, and the sentence that says so."""
    hits = [(loop, size) for loop in args.loops for size in args.sizes if sh[(loop, size)]["reproduces"]]
    if not hits:
        return hits, ("No loop at any of these sizes has the paper's shape: the comparison does not identify "
                      "the paper's loop.")
    by_loop: dict = {}
    for loop, size in hits:
        by_loop.setdefault(loop, []).append(f"±{100 * size:g} %")
    text = "; ".join(f"{LABELS[lp]} at {', '.join(s)}" for lp, s in by_loop.items())
    return hits, f"Maps with the paper's shape: {text}."


def _sec_levels(rw: ReportWriter, res: dict, args) -> None:
    from spinlin.report.plotting_fig7 import plot_failure_levels

    rw.section("The chosen design at every size")
    table, series = [], {}
    for loop in args.loops:
        series[loop] = []
        for r in res["levels"][loop]:
            est = None
            if r["failures"] is not None:
                est = proportion([True] * int(r["failures"]) + [False] * (r["n_vehicles"] - int(r["failures"])))
            series[loop].append({"perturbation": r["perturbation"], "fraction": None if est is None else est.value,
                                 "low": None if est is None else est.low, "high": None if est is None else est.high})
            table.append([LABELS[loop], f"±{100 * r['perturbation']:g} %",
                          "—" if est is None else f"{r['failures']} / {r['n_vehicles']} [{est.low:.2f}, {est.high:.2f}]",
                          r["n_left"], r["n_far"], r["median_final_distance"]])
    rw.para(f"{args.level_vehicles} vehicles per size (same draws scaled by the size; other draws than the maps' "
            "cell at the chosen design). Failure fraction with its 95 % Wilson interval.")
    rw.table(["loop", "size", "failures [95 % interval of the fraction]", f"left {dm.EXIT_RADIUS:g} m",
              f"beyond {dm.FAIL_RADIUS:g} m at end", "median final distance [m]"], table,
             floatfmt=["s", "s", "s", "d", "d", ".3g"])
    p = plot_failure_levels(series, rw.figure_path("chosen_levels.png"), labels=LABELS,
                            title="Chosen design (−0.32, −0.03) m: failure fraction against perturbation size")
    rw.figure(p, "Failure fraction of the chosen design against the perturbation size, per loop (95 % Wilson).")
    res["level_series"] = series


def _sec_margins(rw: ReportWriter, res: dict, args) -> None:
    from spinlin.report.plotting_margins import plot_failures_vs_margin, plot_margin_maps

    mg = res["margins"]
    hg = res["hg"]
    on = hg.index_of(*res["chosen"])
    rw.section("Loop margins at the plant input")
    rw.para("Disk margin α (skew 0, the symmetric disk: gains in [(1−α/2)/(1+α/2), (1+α/2)/(1−α/2)] and the "
            "phase ±2 atan(α/2) tolerated at once), gain interval and phase margin of the loop broken at the "
            "thrust command, from L(e^{jωΔt}) of the discrete loop (`spinlin.analysis.margins`; python-control's "
            "MIMO `disk_margins` needs slycot, the single input here does not). Loop (a) has the state-feedback "
            "loop transfer (the noise does not enter L); loop (d) is periodic (20-step pose pattern), for which an "
            "LTI margin does not exist: not covered.")
    rows = []
    for name in mg.loops:
        a = mg.loop(name, "alpha")[on]
        rows.append([MARGIN_LABELS.get(name, name), a, f"[{mg.loop(name, 'gain_min')[on]:.3f}, {mg.loop(name, 'gain_max')[on]:.3f}]",
                     mg.loop(name, "phase_margin_deg")[on], mg.loop(name, "peak_sensitivity")[on]])
    rw.table(["loop", "disk margin α", "gain interval", "phase margin [°]", "max |S|"], rows,
             floatfmt=["s", ".3f", "s", ".1f", ".3f"], caption="At the chosen design")
    _margin_curves(rw, res)
    p = plot_margin_maps(mg, rw.figure_path("margins_maps.png"), chosen=res["chosen"], labels=MARGIN_LABELS,
                         title="Disk margin α at the plant input per design point")
    rw.figure(p, "Disk margin α per design point and loop (hatched: no hover).")
    corr = correlations(res, args)
    size = max(args.sizes)
    if corr:
        margins = {MARGIN_LABELS[k]: mg.loop(k, "alpha") for k in corr}
        fails = {MARGIN_LABELS[k]: res["maps"][(lp, size)].failures for lp, k in MARGIN_LOOP.items() if k in corr}
        p = plot_failures_vs_margin(margins, fails, {MARGIN_LABELS[k]: c for k, c in corr.items()}, rw.figure_path("failures_vs_margin.png"),
                                    n_vehicles=args.vehicles,
                                    title=f"Failures at ±{100 * size:g} % against the disk margin")
        rw.figure(p, "Each cell's failure count against its disk margin, per loop; Spearman's ρ in the legend.")
    res["correlations"] = corr
    sf, lqg = mg.loop("state_feedback", "alpha")[on], mg.loop("lqg", "alpha")[on]
    text = (f"At the chosen design the filter of (b) lowers α from {sf:.3f} (state feedback) to {lqg:.3f}"
            + (f"; with Q_w, (c) has {mg.loop('lqg_process_noise', 'alpha')[on]:.3f}" if "lqg_process_noise" in
               mg.loops else "") + ". ")
    parts = [f"{MARGIN_LABELS[k]}: ρ = {c.rho:+.2f} (p {c.pvalue:.2g}, {c.n} cells)" for k, c in corr.items() if np.isfinite(c.rho)]
    rw.para(text + ("Rank correlation of failures with α over the grid: " + "; ".join(parts) + " (a negative ρ: "
                    "cells with more margin fail less)." if parts else "No rank correlation could be computed."))


def _margin_curves(rw: ReportWriter, res: dict) -> None:
    """|S| and alpha(w) of the three LTI loops for the SPEC monospinner and the chosen design."""
    from spinlin.report.plotting_margins import plot_loop_margins

    rows = []
    for vname, r in res["curves"].items():
        for name, ms in r.loops.items():
            m = ms[0]
            rows.append([vname, MARGIN_LABELS.get(name, name), m.alpha, f"[{m.gain_margin[0]:.3f}, "
                         f"{m.gain_margin[1]:.3f}]", m.phase_margin_deg, m.peak_sensitivity, m.omega])
        p = plot_loop_margins({MARGIN_LABELS.get(k, k): v[0] for k, v in r.loops.items()},
                              rw.figure_path(f"margins_{vname.replace(' ', '_')}.png"),
                              title=f"{vname}: sensitivity and disk margin at the plant input (1 kHz)")
        rw.figure(p, f"{vname}: |S(e^(jωΔt))| and α(ω) of the loop broken at the thrust command; dot: the "
                     "minimum α.")
    rw.table(["vehicle", "loop", "disk margin α", "gain interval", "phase margin [°]", "max |S|", "ω at min α [rad/s]"],
             rows, floatfmt=["s", "s", ".3f", "s", ".1f", ".4f", ".3g"],
             caption="SPEC monospinner and the chosen design")
    res["curve_rows"] = rows


def _sec_mismatch(rw: ReportWriter, res: dict, args) -> None:
    mism = res["mismatch"]
    names = {"lqg": "(b)", "lqg_process_noise": "(c)", "state": "state feedback"}
    rw.section("Linear check: one parameter off")
    rw.para("Spectral radius of the nominal discrete loop closed around the ZOH model of a vehicle with one "
            "parameter scaled by 1 + δ (linearised about its own hover; > 1: the perturbed vehicle diverges): the "
            f"LQR + Kalman loop (b), the same with Q_w (c, q = {args.process_noise:g}), and the gain on the true "
            "state (state feedback, (a) without noise).")
    sentences = []
    for lp in ("lqg", "lqg_process_noise", "state"):
        bad = sorted({k for k, v in mism.get(lp, {}).items() for r, rho in zip(args.mismatch_rels, v)
                      if abs(r) <= 0.02 and rho > 1})
        worst = max((max(v) for v in mism.get(lp, {}).values()), default=float("nan"))
        sentences.append(f"{names[lp]}: errors of at most 2 % that destabilise it: {', '.join(bad) if bad else 'none'}; "
                         f"largest radius over the table {worst:.5f}")
    rw.para("; ".join(sentences) + ".")
    rows = [[f"{k} {names[lp]}"] + list(v) for lp in ("lqg", "lqg_process_noise", "state") for k, v in
            mism.get(lp, {}).items()]
    rw.table(["parameter"] + [f"δ = {100 * r:+g} %" for r in args.mismatch_rels], rows,
             floatfmt=["s"] + [".5f"] * len(args.mismatch_rels))


def _level(res: dict, loop: str, size: float):
    """(failures, n, Wilson estimate) of the chosen design's level run at ``size`` (None if not flown)."""
    for r in res["levels"].get(loop, []):
        if np.isclose(r["perturbation"], size) and r["failures"] is not None:
            k, n = int(r["failures"]), int(r["n_vehicles"])
            return k, n, proportion([True] * k + [False] * (n - k))
    return None


def _lv_text(res: dict, loop: str, size: float) -> str:
    lv = _level(res, loop, size)
    return "not flown" if lv is None else f"{lv[0]}/{lv[1]} [{lv[2].low:.2f}, {lv[2].high:.2f}]"


def _teach(res: dict, sh: dict, args) -> list:
    """One computed sentence per loop: what it shows about Fig. 7."""
    size, loops = max(args.sizes), args.loops
    ok = {lp: [s for s in args.sizes if sh[(lp, s)]["reproduces"]] for lp in loops}
    pct = lambda xs: ", ".join(f"±{100 * x:g} %" for x in xs) if xs else "no size"  # noqa: E731
    out = []
    if "kalman" in loops:
        m = sh[("kalman", size)]
        upto = [s for s in sorted(args.sizes) if all(t in ok["kalman"] for t in sorted(args.sizes) if t <= s)]
        out.append(f"**(b), the loop the paper describes ((47)-(49)), has the paper's shape at {pct(ok['kalman'])}**"
                   + (f"; continuously from the smallest size up to ±{100 * max(upto):g} %" if upto else "")
                   + f". At ±{100 * size:g} % its best cell loses {fmt_num(m['best_failures'], 'g')} of "
                   f"{args.vehicles} and the median cell {fmt_num(m['median_failures'], 'g')}; the chosen design "
                   f"loses {_lv_text(res, 'kalman', size)} (95 % interval of the fraction).")
    if "measured" in loops:
        out.append(f"(a) (same gain, measured states, exact velocity) has the shape at {pct(ok['measured'])}; the "
                   f"chosen design loses {_lv_text(res, 'measured', size)} at ±{100 * size:g} %: the LQR gain and "
                   "the perturbed plants are not what fails in (b) — the estimator is.")
    if "process_noise" in loops:
        mg = res["margins"]
        on = res["hg"].index_of(*res["chosen"])
        a_b = mg.loop("lqg", "alpha")[on] if "lqg" in mg.loops else float("nan")
        a_c = mg.loop("lqg_process_noise", "alpha")[on] if "lqg_process_noise" in mg.loops else float("nan")
        out.append(f"(c) (the filter of (b) with Q_w = ({args.process_noise:g})² I) has the shape at "
                   f"{pct(ok['process_noise'])}; the chosen design loses {_lv_text(res, 'process_noise', size)} at "
                   f"±{100 * size:g} % against {_lv_text(res, 'kalman', size)} for (b), with nearly the same disk "
                   f"margin at the plant input (α {a_c:.3f} vs {a_b:.3f}): the plant-input margin does not see what "
                   "decides Fig. 7; the filter's trust in the nominal model does (linear check below).")
    if "multirate" in loops:
        out.append(f"(d) (the experiment's 50 Hz pose, 1 kHz rates) has the shape at {pct(ok['multirate'])}; "
                   f"the chosen design loses {_lv_text(res, 'multirate', size)} at ±{100 * size:g} %: the slower pose "
                   "measurement does not change the picture of (b), the filter's model does.")
    return out


def _plainly(sh: dict, args) -> list:
    """The one-sentence answer to "which loop reproduces Fig. 7", from the shape verdicts."""
    def sizes(lp):
        return [s for s in sorted(args.sizes) if (lp, s) in sh and sh[(lp, s)]["reproduces"]]

    if "kalman" not in args.loops:
        return []
    b, top = sizes("kalman"), max(args.sizes)
    robust = [lp for lp in ("process_noise", "measured") if lp in args.loops and top in sizes(lp)]
    if top in b:
        return [f"**Plainly:** the loop the paper describes, (b), reproduces the shape of Fig. 7 up to the largest "
                f"size tried (±{100 * top:g} %)."]
    if not b:
        return ["**Plainly:** the loop the paper describes, (b), does not reproduce the shape of Fig. 7 at any size "
                "tried."]
    text = (f"**Plainly:** the loop the paper describes, (b), gives a Fig. 7 with the paper's shape only if the "
            f"perturbations were at most ±{100 * max(b):g} %; at ±{100 * top:g} % it has no good region")
    if robust:
        text += (" while " + " and ".join(LABELS[lp] for lp in robust) + " keep one: with perturbations of that "
                 "size the paper's map is what a filter that does not trust the nominal model gives")
    return [text + ". The figure alone cannot tell which of the two the paper flew."]


def _sec_findings(rw: ReportWriter, res: dict, sh: dict, args) -> list:
    hits, sentence = _verdict(sh, args)
    rw.section("Findings: which loop reproduces Fig. 7")
    items = [sentence] + _plainly(sh, args) + _teach(res, sh, args)
    items.append("What this cannot decide: the level of the paper's counts (its perturbation range and geometry "
                 "are unpublished; the sizes here bracket it), nor anything finer than the grid spacing; with "
                 f"{args.vehicles} vehicles per cell a count has a Wilson interval about ±"
                 f"{100 * (proportion([True] * (args.vehicles // 2) + [False] * (args.vehicles - args.vehicles // 2)).high - 0.5):.0f}"
                 " points wide at 50 %, so neighbouring cells are often indistinguishable; over the cells with "
                 "f̄ ≤ f_max alone the rank correlation with Fig. 6 is weak on this grid (table below), so the "
                 "agreement with Fig. 6 rests largely on the cells near the thrust limit.")
    rw.bullets(items)
    return hits


def _store(rw: ReportWriter, res: dict, sh: dict, hits: list, args) -> None:
    cal, mg, hg, sg = res["cal"], res["margins"], res["hg"], res["sg"]
    key = lambda lp, s: f"{lp}/{s:g}"  # noqa: E731
    rw.data.update({
        "spinlin_version": spinlin.__version__,
        "mode": "full" if args.full else "smoke" if args.smoke else "default",
        "settings": {"seed": args.seed, "step": args.step, "vehicles": args.vehicles,
                     "level_vehicles": args.level_vehicles, "calibration_vehicles": args.calibration_vehicles, "loops": list(args.loops), "sizes": list(args.sizes),
                     "process_noise": args.process_noise, "duration": args.duration, "fail_radius": dm.FAIL_RADIUS,
                     "exit_radius": dm.EXIT_RADIUS, "noise": res["noise"].as_dict(), "chosen": list(res["chosen"])},
        "grid": {"xs": hg.xs, "ys": hg.ys, "exists": hg.exists, "thrust_fraction": hg.thrust_fraction,
                 "fig6_log10_p": sg.log10_p},
        "calibration": {"qs": cal.qs, "failures": cal.failures, "median_final_distance": cal.median_final_distance,
                        "chosen_q": cal.chosen_q, "baseline": cal.baseline, "seed": cal.seed,
                        "n_vehicles": cal.n_vehicles, "perturbation": cal.perturbation,
                        "rule": design_loops.CHOICE_RULE},
        "maps": {key(lp, s): {"failures": mc.failures, "status": mc.status.tolist(), "n_left": mc.n_left,
                              "n_far": mc.n_far, "median_final_distance": mc.median_final_distance,
                              "vehicle_steps": mc.vehicle_steps} for (lp, s), mc in res["maps"].items()},
        "shape": {key(lp, s): m for (lp, s), m in sh.items()},
        "reproduces": [key(lp, s) for lp, s in hits],
        "levels": res["levels"],
        "margins": mg.as_dict(),
        "margin_failure_correlation": {k: c.as_dict() for k, c in res.get("correlations", {}).items()},
        "margins_vehicles": {v: {k: {"alpha": ms[0].alpha, "gain_margin": list(ms[0].gain_margin),
                                     "phase_margin_deg": ms[0].phase_margin_deg,
                                     "peak_sensitivity": ms[0].peak_sensitivity, "omega": ms[0].omega}
                                 for k, ms in r.loops.items()} for v, r in res["curves"].items()},
        "mismatch": {"rels": list(args.mismatch_rels), "spectral_radius": res["mismatch"]},
    })


def render(res: dict, args) -> ReportWriter:
    rw = ReportWriter(args.out, "Zhang2019 Fig. 7: which loop did the paper fly?")
    sh = shapes(res, args)
    _sec_intro(rw, res, args)
    hits = _sec_findings(rw, res, sh, args)
    _sec_calibration(rw, res, args)
    _sec_maps(rw, res, sh, args)
    _sec_levels(rw, res, args)
    _sec_margins(rw, res, args)
    _sec_mismatch(rw, res, args)
    _sec_full(rw, args)
    _store(rw, res, sh, hits, args)
    rw.write()
    return rw


def main(argv: list[str] | None = None) -> int:
    """Run the study; returns the exit status (0; 2 on bad input, 130 when interrupted)."""
    return run_study(PROG, argv, parse_args, work, interrupted=INTERRUPTED)


def work(args):
    """The sweeps on the executor of ``--workers`` / ``--dask-scheduler``, the report; ``(ReportWriter, time)``."""
    from spinlin.studies.sweep_executors import make_executor

    executor = make_executor(args.workers, args.dask_scheduler)
    try:
        t0 = time.perf_counter()
        res = compute(args, executor)
        rw = render(res, args)
        desc = executor.describe()
    finally:
        executor.close()
    _log(args, f"run times ({desc}): " + ", ".join(f"{k} {v:.1f} s" for k, v in res["times"].items()))
    return rw, f"in {time.perf_counter() - t0:.1f} s"


if __name__ == "__main__":
    sys.exit(main())
