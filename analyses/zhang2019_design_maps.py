#!/usr/bin/env python
"""Zhang2019 Sec. 5.2 design maps: hover existence and saturation probability (Fig. 6).

Writes ``OUT/report.md``, ``OUT/data.json`` (deterministic), PNG maps and the sweep records
(``OUT/_work/sweeps/``, not tracked by git, resumable with ``--resume``)::

    python analyses/zhang2019_design_maps.py --out reports/zhang2019_design_maps            # minutes
    python analyses/zhang2019_design_maps.py --out reports/zhang2019_design_maps --full     # paper resolution

Defaults (``make report``): Fig. 6 at 1 cm.  ``--full``: the paper's resolution, 1 mm.  The Fig. 7
Monte Carlo (four loops, four perturbation sizes, margins) is ``analyses/zhang2019_fig7.py``.
Everything numeric comes from :mod:`spinlin.studies.design_maps` (through :mod:`spinlin.studies.sweep`); this
script only collects and renders.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

import numpy as np

import spinlin
from spinlin.studies import design_maps as dm
from spinlin.model.design import design_mass_properties, design_vehicle, load_design_geometry
from spinlin.report import ReportWriter, base_study_parser, fmt_num, run_study
from spinlin.analysis.saturation import NoiseModel

PROG = "zhang2019_design_maps"
#: Printed on Ctrl-C: the sweeps are resumable.
INTERRUPTED = "interrupted; the sweep records written so far are kept: continue with --resume"
DEFAULT_OUT = "reports/zhang2019_design_maps"
DEFAULTS = {"fig6_step": 0.01}
FULL = {"fig6_step": 0.001}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options."""
    p = base_study_parser(PROG, __doc__, DEFAULT_OUT)
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: all CPUs; 1 = serial)")
    p.add_argument("--dask-scheduler", default=None, help="dask.distributed scheduler address (instead of --workers)")
    p.add_argument("--resume", action="store_true", help="continue the sweeps stored in OUT/_work/sweeps")
    p.add_argument("--quiet", action="store_true", help="no progress bars or stage messages")
    p.add_argument("--full", action="store_true", help="paper resolution: Fig. 6 at 1 mm")
    p.add_argument("--fig6-step", type=float, default=None, help="Fig. 6 / hover grid spacing [m] (default 0.01)")
    p.add_argument("--x-range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="grid extent in x [m] (default from the geometry file)")
    p.add_argument("--y-range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="grid extent in y [m] (default from the geometry file)")
    a = p.parse_args(argv)
    base = FULL if a.full else DEFAULTS
    for k, v in base.items():
        if getattr(a, k) is None:
            setattr(a, k, v)
    return a


# --------------------------------------------------------------------------- compute
def _log(args, msg: str) -> None:
    if not args.quiet:
        print(msg, file=sys.stderr, flush=True)


def compute(args, executor) -> dict:
    """Run the hover and Fig. 6 maps and the chosen-design evaluation; returns plain data + timings."""
    geo = load_design_geometry()
    out = Path(args.out)
    sweeps = out / "_work" / "sweeps"
    if not args.resume and sweeps.exists():
        shutil.rmtree(sweeps)
    noise = NoiseModel()
    times = {}

    xs, ys = dm.grid_axes(args.fig6_step, args.x_range, args.y_range)
    _log(args, f"hover grid {len(xs)} x {len(ys)} ...")
    t0 = time.perf_counter()
    hg = dm.hover_grid(xs, ys, executor=executor, out_dir=sweeps / "hover", resume=args.resume, quiet=args.quiet)
    times["hover grid"] = time.perf_counter() - t0

    _log(args, "Fig. 6 saturation map ...")
    t0 = time.perf_counter()
    sg = dm.saturation_grid(hg, noise, dm.DT, executor=executor, out_dir=sweeps / "saturation",
                            resume=args.resume, quiet=args.quiet)
    times["Fig. 6 saturation map"] = time.perf_counter() - t0

    # chosen design (Zhang2019 Sec. 5.2.3), evaluated by the same functions as the maps
    cx, cy = geo.default_electronics
    on = hg.index_of(cx, cy)
    from spinlin.analysis.hover import solve_hover

    guess = hg.guess(*on) if on is not None and hg.exists[on] else solve_hover(design_vehicle(cx, cy)).omega_B.tolist()
    chosen_sat = dm.saturation_at(cx, cy, guess, noise, dm.DT)
    h_chosen = solve_hover(design_vehicle(cx, cy), guess=np.asarray(guess))

    return {"geo": geo, "hg": hg, "sg": sg, "chosen": (cx, cy), "chosen_on_grid": on, "chosen_hover": h_chosen,
            "chosen_sat": chosen_sat, "noise": noise, "times": times}



# --------------------------------------------------------------------------- figures
def _edges(a: np.ndarray) -> np.ndarray:
    d = np.diff(a)
    step = d[0] if d.size else 0.01
    return np.concatenate([[a[0] - step / 2], a[:-1] + d / 2, [a[-1] + step / 2]])


def _map(path, xs, ys, Z, none_mask, *, cmap, vmin, vmax, label, title, geo, chosen, contour=None,
         fail_mask=None, outline=None):
    """Colour map over the electronics position, hatched where there is no hover, chosen design marked.

    ``contour = (xs, ys, C, level, label)`` draws a dashed level line (e.g. f_bar = f_max from the
    hover grid); ``outline = (xs, ys, exists)`` the boundary of the fine-grid hover region;
    ``fail_mask`` cells (hover exists, no value) are grey.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    from spinlin.report.plotting import save_figure

    fig = Figure(figsize=(6.4, 6.4))
    ax = fig.add_subplot()
    xe, ye = _edges(xs), _edges(ys)
    ax.add_patch(Rectangle((xe[0], ye[0]), xe[-1] - xe[0], ye[-1] - ye[0], facecolor="white", edgecolor="0.45",
                           hatch="///", linewidth=0.0, zorder=0))
    Zm = np.ma.masked_where(~np.isfinite(Z) | none_mask, Z)
    pc = ax.pcolormesh(xe, ye, Zm, cmap=cmap, vmin=vmin, vmax=vmax, zorder=1)
    cb = fig.colorbar(pc, ax=ax, shrink=0.8, pad=0.02)
    cb.set_label(label)
    handles = [Patch(facecolor="white", edgecolor="0.45", hatch="///", label="no hover solution")]
    if fail_mask is not None and fail_mask.any():
        ax.pcolormesh(xe, ye, np.ma.masked_where(~fail_mask, np.ones_like(Z)), cmap=ListedColormap(["0.55"]),
                      zorder=1.5)
        handles.append(Patch(facecolor="0.55", label="hover, analysis failed"))
    if outline is not None:
        ox, oy, E = outline
        ax.contour(ox, oy, E.astype(float), levels=[0.5], colors="0.25", linewidths=0.8, zorder=2)
        handles.append(Line2D([], [], color="0.25", lw=0.8, label="hover-region boundary (fine grid)"))
    if contour is not None:
        cx_, cy_, C, level, clabel = contour
        if np.nanmin(C) < level < np.nanmax(C):
            ax.contour(cx_, cy_, C, levels=[level], colors="k", linewidths=1.0, linestyles="--", zorder=2)
            handles.append(Line2D([], [], color="k", ls="--", label=clabel))
    ax.plot([0], [0], "k+", ms=10, zorder=3)
    bx, by = geo.p_battery
    ax.plot([bx], [by], "s", color="tab:blue", mec="k", ms=8, zorder=3)
    ax.annotate("battery", (bx, by), xytext=(6, 4), textcoords="offset points", fontsize=8)
    ax.annotate("frame centre", (0, 0), xytext=(-8, -12), textcoords="offset points", ha="right", fontsize=8)
    ax.text(0.99, 0.99, f"motor at ({geo.p_motor[0]:.2f}, {geo.p_motor[1]:.2f}) m, off the map (+x)",
            transform=ax.transAxes, ha="right", va="top", fontsize=7, color="0.1", zorder=5,
            bbox=dict(boxstyle="round,pad=0.2", facecolor="white", edgecolor="none", alpha=0.85))
    ax.plot([chosen[0]], [chosen[1]], "*", color="red", mec="k", ms=15, zorder=4)
    ax.annotate(f"chosen ({chosen[0]:.2f}, {chosen[1]:.2f})", chosen, xytext=(9, -13), textcoords="offset points",
                fontsize=9, color="darkred", fontweight="bold", zorder=4)
    ax.legend(handles=handles, loc="lower left", fontsize=7.5, framealpha=0.9)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("electronics position x [m]")
    ax.set_ylabel("electronics position y [m]")
    ax.set_title(title, fontsize=10)
    return save_figure(fig, Path(path), dpi=130)  # atomic: temporary file, then os.replace


# --------------------------------------------------------------------------- render
def _vec(x, fmt=".4g") -> str:
    return "(" + ", ".join(fmt_num(float(v), fmt) for v in np.ravel(x)) + ")"


def _geometry_rows(geo):
    rows = []
    for name, m, p in (("motor + propeller", geo.m_motor, geo.p_motor), ("battery", geo.m_battery, geo.p_battery),
                       ("electronics (design variable)", geo.m_electronics, geo.default_electronics)):
        L = float(np.hypot(*p))
        rows.append([name, m, f"({p[0]:.4f}, {p[1]:.4f})", L, geo.rod_density * L])
    return rows


def _best(xs, ys, Z, mask, k=5, reverse=False):
    idx = np.argwhere(mask & np.isfinite(Z))
    vals = Z[mask & np.isfinite(Z)]
    order = np.argsort(-vals if reverse else vals, kind="stable")[:k]
    return [(float(xs[idx[o][1]]), float(ys[idx[o][0]]), float(vals[o])) for o in order]


# Each ``_section_*`` writes one report section into ``rw``; ``_store_data`` fills ``rw.data``.
def _section_geometry(rw: ReportWriter, res: dict) -> None:
    geo, hg = res["geo"], res["hg"]
    cx, cy = res["chosen"]
    rw.section("Geometry (spinlin/data/design_geometry.toml)")
    rw.para("Zhang2019 Sec. 5.1 gives the component masses, the rod density, the Y shape (~30 cm across) and "
            "that battery and motor sit at two vertices of an equilateral triangle; the exact geometry is not "
            f"published. spinlin's choice: circumradius {geo.circumradius} m, motor at 0°, battery at 120°, "
            f"point masses joined to the frame centre by thin rods of {geo.rod_density} kg/m; design frame D "
            "with origin at the frame centre, x towards the motor, z along the thrust axis. Drag, propeller, "
            "motor and thrust limit as the monospinner (SPEC §2.1): f_max = "
            f"{fmt_num(hg.f_max, '.4g')} N. Grid extent x ∈ [{hg.xs[0]:g}, {hg.xs[-1]:g}] m, "
            f"y ∈ [{hg.ys[0]:g}, {hg.ys[-1]:g}] m.")
    rw.table(["component", "mass [kg]", "position (x, y) [m]", "rod length [m]", "rod mass [kg]"],
             _geometry_rows(geo), floatfmt=["s", ".4g", "s", ".4f", ".4f"])
    m, com, I = design_mass_properties(cx, cy)
    v = design_vehicle(cx, cy)
    rw.para(f"At the chosen electronics position ({cx}, {cy}) m (Zhang2019 Sec. 5.2.3): mass "
            f"{fmt_num(float(m), '.5g')} kg, CoM {_vec(com, '.5g')} m, propeller position r_P "
            f"{_vec(v.r_P, '.5g')} m. The body is planar, so I_zz = I_xx + I_yy "
            f"({fmt_num(I[2, 2], '.6g')} = {fmt_num(I[0, 0] + I[1, 1], '.6g')}).")
    rw.matrix(I * 1e5, ["x", "y", "z"], ["x", "y", "z"], floatfmt=".3f",
              caption="Inertia about the CoM at the chosen design [1e-5 kg m²] (published vehicle (55): "
                      "[[103, 15, 13], [15, 307, 4], [13, 4, 400]])")


def _section_hover(rw: ReportWriter, res: dict) -> None:
    geo, hg = res["geo"], res["hg"]
    cx, cy = res["chosen"]
    s = hg.summary()
    rw.section("Hover existence (SPEC §3; hatched region of Figs. 6-7)")
    rw.para("Each grid point is solved on its own (`solve_hover_batch`: spin about n_P at three rate scales, then "
            "the library's multi-start search), then by continuation from neighbours: a point without a solution, "
            "or with a higher thrust than a neighbour, is retried from that neighbour's rates, until nothing "
            "changes (each point gets the lowest-thrust hover reachable from its neighbours). Points without a "
            "solution are recorded as such (NaN), never as zeros. A hover may exist with f̄ > f_max: then the "
            "vehicle cannot fly it (log10 P ≈ 0 in Fig. 6, all vehicles fail in Fig. 7).")
    rw.table(["quantity", "value"], [
        ["grid points", s["n_points"]],
        ["hover exists", f"{s['n_exists']} ({100 * s['existence_fraction']:.2f} %)"],
        ["hover with f̄ ≤ f_max", f"{s['n_feasible']} ({100 * s['feasible_fraction']:.2f} %)"],
        ["missed by the independent solves", s["n_direct_failures"]],
        ["solution from continuation (filled or moved to a lower-thrust branch)", s["n_continued"]],
        ["continuation passes", s["continuation_passes"]],
        ["isolated failures left (no solution, all 4 neighbours solved)", s["n_isolated_failures"]],
        ["f̄ range over the grid [N]", f"{np.nanmin(hg.thrust):.4g} … {np.nanmax(hg.thrust):.4g}"],
    ], floatfmt=["s", "s"])
    p = _map(rw.figure_path("hover_existence.png"), hg.xs, hg.ys, hg.thrust_fraction, ~hg.exists,
             cmap="viridis", vmin=float(np.nanmin(hg.thrust_fraction)), vmax=2.0,
             label="hover thrust f̄ / f_max (clipped at 2)", title="Relaxed-hover existence and hover thrust",
             geo=geo, chosen=(cx, cy), contour=(hg.xs, hg.ys, hg.thrust_fraction, 1.0, "f̄ = f_max"))
    rw.figure(p, "Hover existence over the electronics position: colour f̄/f_max, hatched where no hover "
                 "solution exists (found), dashed f̄ = f_max; red star: chosen design (−0.32, −0.03) m.")


def _section_fig6(rw: ReportWriter, res: dict, args) -> None:
    geo, hg, sg, cs, noise = res["geo"], res["hg"], res["sg"], res["chosen_sat"], res["noise"]
    cx, cy = res["chosen"]
    feas = hg.feasible & sg.ok
    lp = sg.log10_p
    rw.section("Fig. 6: probability of input saturation per time step (Zhang2019 Sec. 5.2.1)")
    rw.para("Discrete LQR (Zhang2019 Sec. 4 costs) and steady-state Kalman filter on the motor-augmented reduced "
            "model, ZOH at 1 kHz (46)-(49), extended closed loop (51)-(53), discrete Lyapunov equation (54a), input "
            "variance (54b); P = probability that the true thrust leaves [f_min, f_max] in one step, computed as a "
            "log-probability (`log_ndtr`, no underflow) by `spinlin.analysis.batch.saturation.saturation_batch`. Noise "
            f"(SPEC §5 defaults; the paper's measured variances are unpublished): position σ = "
            f"{noise.sigma_position * 1e3:g} mm, roll/pitch σ = {np.degrees(noise.sigma_attitude):g}°, body rates "
            f"σ = {noise.sigma_rates:g} rad/s, motor force σ = {noise.sigma_motor:g} N, actuator σ = "
            f"{noise.sigma_actuator:g} N.")
    fin = lp[np.isfinite(lp)]
    on = res["chosen_on_grid"]
    rw.table(["quantity", "value"], [
        ["points evaluated (hover exists)", int(np.count_nonzero(hg.exists))],
        ["pipeline succeeded", int(np.count_nonzero(sg.ok))],
        ["log10 P range", f"{fin.min():.4g} … {fin.max():.4g}" if fin.size else "—"],
        ["median log10 P where f̄ ≤ f_max", f"{np.median(lp[feas]):.4g}" if feas.any() else "—"],
        ["points with log10 P < −9", int(np.count_nonzero(np.nan_to_num(lp, nan=0.0) < -9))],
        ["chosen design: log10 P", f"{cs['log10_p']:.6g}"],
        ["chosen design: σ_u (54b) [N], f̄ [N], f̄/f_max",
         f"{cs['sigma_u']:.5g}, {cs['thrust']:.5g}, {cs['thrust'] / hg.f_max:.4f}"],
        ["chosen design on the grid", "yes" if on is not None else "no (evaluated separately)"],
        ["chosen design rank (lowest log10 P first)",
         f"{int(np.count_nonzero(fin < cs['log10_p'])) + 1} of {fin.size}" if fin.size else "—"],
    ], floatfmt=["s", "s"])
    vmin = float(np.floor(np.nanpercentile(fin, 0.5))) if fin.size else -30.0
    p = _map(rw.figure_path("fig6_saturation.png"), hg.xs, hg.ys, lp, ~hg.exists, cmap="jet", vmin=vmin, vmax=0.0,
             label="log10 P(input saturation) per time step", geo=geo, chosen=(cx, cy),
             title=f"Fig. 6: saturation probability per 1 ms step (grid {args.fig6_step * 1000:g} mm)",
             contour=(hg.xs, hg.ys, hg.thrust_fraction, 1.0, "f̄ = f_max"), fail_mask=hg.exists & ~sg.ok)
    rw.figure(p, "Fig. 6 analogue: log10 of the per-step probability of input saturation (log colour scale), "
                 "hatched where no hover solution exists; dashed f̄ = f_max (right of it log10 P ≈ 0).")
    rw.table(["x [m]", "y [m]", "log10 P"], [[x, y, z] for x, y, z in _best(hg.xs, hg.ys, lp, feas)],
             floatfmt=[".3f", ".3f", ".4g"], caption="Lowest saturation probabilities on the grid")


def _section_notes(rw: ReportWriter, res: dict, args) -> None:
    hg, sg, cs = res["hg"], res["sg"], res["chosen_sat"]
    feas, lp = hg.feasible & sg.ok, sg.log10_p
    rw.section("Notes")
    best6 = _best(hg.xs, hg.ys, lp, feas, k=1)
    rw.bullets([
        "The geometry is spinlin's (the paper's is unpublished), so the maps are analogues of Figs. 6-7, not "
        "reproductions: in this geometry the no-hover region is a band from the upper left to the right edge, "
        "passing next to the battery, not the paper's upper-right corner; the orientation of the paper's axes "
        "is unknown.",
        "Near the f̄ = f_max contour the saturation probability rises steeply to ≈ 1 (as the paper notes at its "
        "no-solution boundary, where the hover thrust increases rapidly).",
        "At the chosen position the hover thrust is "
        f"{100 * cs['thrust'] / hg.f_max:.1f} % of f_max (paper's vehicle ≈ 75 %), so with the SPEC §5 noise the "
        "per-step saturation probability is tiny.",
        (f"The chosen position is not the optimum of Fig. 6: lowest log10 P {best6[0][2]:.4g} at "
         f"({best6[0][0]:.3f}, {best6[0][1]:.3f}) m vs {cs['log10_p']:.4g}." if best6 else "No optimum: the map "
         "is empty."),
        "Fig. 7 (Monte Carlo failure counts; four loops, four perturbation sizes, loop margins, its shape "
        "compared with this Fig. 6) is [zhang2019_fig7](../zhang2019_fig7/report.md); what σ_u and log10 P are made "
        "of, and a validation of (54) against the nonlinear loop, are in "
        "[zhang2019_saturation](../zhang2019_saturation/report.md).",
    ])


def _store_data(rw: ReportWriter, res: dict, args) -> None:
    """Every number of the report into ``rw.data`` (deterministic: no run times)."""
    geo, hg, sg, h, cs = (res[k] for k in ("geo", "hg", "sg", "chosen_hover", "chosen_sat"))
    cx, cy = res["chosen"]
    m, com, I = design_mass_properties(cx, cy)
    v = design_vehicle(cx, cy)
    s = hg.summary()
    noise = res["noise"]
    rw.data.update({
        "spinlin_version": spinlin.__version__,
        "mode": "full" if args.full else "default",
        "geometry": {"circumradius": geo.circumradius, "rod_density": geo.rod_density,
                     "motor": {"mass": geo.m_motor, "position": list(geo.p_motor)},
                     "battery": {"mass": geo.m_battery, "position": list(geo.p_battery)},
                     "electronics": {"mass": geo.m_electronics, "chosen_position": [cx, cy]},
                     "grid_x": list(geo.grid_x), "grid_y": list(geo.grid_y), "f_max": hg.f_max,
                     "source": "spinlin/data/design_geometry.toml"},
        "chosen_design": {"position": [cx, cy], "mass": float(m), "com": com, "inertia": I, "r_P": v.r_P,
                          "omega_B": h.omega_B, "thrust": h.thrust, "thrust_fraction": h.thrust / hg.f_max,
                          "log10_p": cs["log10_p"], "sigma_u": cs["sigma_u"]},
        "noise": noise.as_dict(),
        "hover": dict(s, xs=hg.xs, ys=hg.ys, thrust=hg.thrust, source=hg.source,
                      source_codes={"0": "none", "1": "direct", "2": "continuation"}),
        "fig6": {"step": args.fig6_step, "dt": dm.DT, "log10_p": sg.log10_p, "sigma_u": sg.sigma_u},
    })


def render(res: dict, args) -> ReportWriter:
    hg = res["hg"]
    rw = ReportWriter(args.out, "Zhang2019 Sec. 5.2: design maps over the electronics position (hover, Fig. 6)")
    mode = "full (paper resolution)" if args.full else "default (reduced resolution, `make report`)"
    rw.para(f"spinlin {spinlin.__version__}. Mode: **{mode}** — grid {hg.shape[1]} × {hg.shape[0]} points at "
            f"{args.fig6_step * 1000:g} mm (paper: 1 mm; `--full`). All numbers come from "
            "`spinlin.studies.design_maps` run through the sweep runner `spinlin.studies.sweep`; data in "
            "`data.json`, sweep records in `_work/sweeps/` (not tracked). Fig. 7 is "
            "[zhang2019_fig7](../zhang2019_fig7/report.md).")
    _section_geometry(rw, res)
    _section_hover(rw, res)
    _section_fig6(rw, res, args)
    _section_notes(rw, res, args)
    _store_data(rw, res, args)
    rw.write()
    return rw


def main(argv: list[str] | None = None) -> int:
    """Run the analysis; returns the exit status (0; 2 on bad input, with one error line on stderr; 130 when
    interrupted)."""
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
