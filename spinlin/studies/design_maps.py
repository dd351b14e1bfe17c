"""Design maps of Zhang2019 Sec. 5.2 (Figs. 6-7) over the electronics position of the design family.

Three maps over a grid of electronics positions ``(x_e, y_e)`` of :func:`spinlin.model.design.design_vehicle`
(geometry in ``spinlin/data/design_geometry.toml``):

1. :func:`hover_grid` -- existence of the relaxed hover (SPEC §3; the hatched region of Figs. 6-7).
   Every grid point is first solved on its own (:func:`spinlin.analysis.batch.pipeline.solve_hover_batch`: spin about
   ``n_P`` at three rate scales, then the library's multi-start search), then by *continuation from
   neighbours* (:func:`continue_hover`): a point without a solution, or with a markedly higher
   thrust than a neighbour, is retried from that neighbour's solution (8-neighbourhood), repeatedly,
   until nothing changes.  This removes the scattered failures of the independent solves inside
   regions that have solutions, and the points where the multi-start landed on another, higher-thrust
   branch (each point keeps the lowest-thrust hover reachable from its neighbours, the choice
   :func:`spinlin.analysis.hover.solve_hover` also makes).  Points still without a solution are recorded as
   such (NaN rates / thrust, ``source == 0``), never as zeros.  A hover may exist with
   ``f_bar > f_max``: it is kept (Fig. 6 then gives log10 P ~ 0, Fig. 7 all vehicles failing).
2. :func:`saturation_grid` -- Fig. 6: the per-step probability of input saturation of the discrete
   LQR + steady-state Kalman loop, Zhang2019 (46)-(54), as ``log10 P`` (log scale: the probability
   is often ~1e-12 and below, SPEC §5), by :func:`spinlin.analysis.batch.saturation.saturation_batch`
   (vectorised :func:`spinlin.analysis.saturation.saturation_analysis`) on the hover of map 1; members the
   batch flags as failed are recomputed with ``saturation_analysis`` itself.
3. :func:`montecarlo_grid` -- Fig. 7: for each position the nominal hover, the nominal discrete LQR
   (Zhang2019 Sec. 4 costs, ZOH at 1 kHz) and Kalman filter, ``n_vehicles`` perturbed vehicles
   (Zhang2019 Sec. 5.2.2; default 200), 10 s nonlinear simulation (RK4, 1 ms) from the nominal
   hover with measurement noise (47) and actuator noise (50); a vehicle fails when it ends farther
   than ``fail_radius`` (5 m) from the reference position or diverges (non-finite state, or beyond
   ``exit_radius`` = 50 m at any time, where the simulation stops the member).  The count of failures
   is the map value.  Option ``loop`` (:mod:`spinlin.studies.design_loops`) flies instead the LQR on
   the measured states (``"measured"``), the filter with a process noise on every state
   (``"process_noise"``) or the experiment's multi-rate filter (``"multirate"``); the default
   ``"kalman"`` is the loop above.

Robustness diagnostics (why Fig. 7 counts are high with 10 % errors): :func:`montecarlo_levels`
(one point at several perturbation sizes) and :func:`mismatch_spectral_radius` /
:func:`mismatch_table` (the nominal LQR + Kalman loop closed around a linearised plant with one
parameter off).

Perturbation (the paper says only "within a certain percentage range" of the inertia, mass and drag):
the *components* are perturbed and each vehicle rebuilt from them (the ``"components"`` rule of
:mod:`spinlin.studies.perturb`, issue #11): the masses of motor, battery and electronics and the rod
density each multiplied by its own factor ``1 + u``, ``u ~ U(-p, p)``; each component's distance from the
frame centre by such a factor and its direction turned by ``U(-p, p)`` rad; mass, CoM, inertia and the
propeller position ``r_P`` follow, so every perturbed vehicle is a (planar) rigid body.  The three drag
coefficients ``K_d,xx, K_d,yy, K_d,zz`` get one factor each.  Default ``p = 10 %``
(:data:`DEFAULT_PERTURBATION`).  The propeller / motor parameters are not perturbed.  (Scaling the six
inertia entries independently, the rule before issue #11, gives an inertia no body has in about half
the draws on this planar family.)

Sweeps and seeds.  Every grid study runs through :mod:`spinlin.studies.sweep` (one sweep point = one
chunk of grid points, usually one grid row), so executors (serial / process / dask), resume and
progress bars are the sweep runner's.  The chunks are evaluated in batches (one
``solve_hover_batch`` / ``saturation_batch`` call per chunk; one :func:`spinlin.sim.simulation.simulate`
call per Monte Carlo chunk with :class:`spinlin.sim.controllers.GroupedDiscreteLQRKalman` (or the
loop's grouped controller, :func:`spinlin.sim.controllers.factory.grouped_loop`) flying one
design per grid point).  Monte Carlo grid point ``i`` draws its perturbations and all its noise
from ``spinlin.studies.sweep_records.point_rng(seed, i)`` -- the generator a one-point-per-grid-point sweep would
give it -- and in a grouped simulation from its own block stream (:class:`spinlin.sim.simulation.BlockRNG`),
so its failure count does not depend on the chunking, the executor or the number of workers.

Layout.  The hover-existence machinery (:func:`grid_axes`, :class:`HoverGrid`, :func:`continue_hover`) is
in :mod:`spinlin.studies.design_hover`, the mismatch diagnostic in :mod:`spinlin.studies.design_mismatch`
and the defaults in :mod:`spinlin.studies.design_defaults`; this module runs the sweeps and holds their
point functions (sweep manifests name them by module:qualname) and the Monte Carlo, and exports the
public names of all four.

Units: positions [m], rates [rad/s], thrust [N], times [s].
"""

from __future__ import annotations

import contextlib
import functools
import json
import tempfile
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..model.design import DesignPoint, design_vehicle
from .design_defaults import (CALIBRATION_SEED, DEFAULT_PERTURBATION, DEFAULT_PROCESS_NOISE, DT, DURATION, EXIT_RADIUS,
                              FAIL_RADIUS, N_VEHICLES)
from .design_loops import (LOOP_DEFAULT, ProcessNoiseCalibration, calibrate_process_noise, choose_process_noise,
                           loop_options)
from .design_hover import (SOURCE_CONTINUATION, SOURCE_DIRECT, SOURCE_NONE, HoverGrid, _hover_fields, continue_hover,
                           grid_axes)
from .design_mismatch import _MISMATCH_PARAMS, mismatch_spectral_radius, perturb_design_one, perturb_one
from .perturb import perturb_vehicles
from ..analysis.saturation import NoiseModel

__all__ = [
    "DEFAULT_PERTURBATION",
    "N_VEHICLES",
    "DURATION",
    "FAIL_RADIUS",
    "EXIT_RADIUS",
    "DT",
    "DEFAULT_PROCESS_NOISE",
    "CALIBRATION_SEED",
    "LOOP_DEFAULT",
    "loop_options",
    "ProcessNoiseCalibration",
    "choose_process_noise",
    "calibrate_process_noise",
    "SOURCE_NONE",
    "SOURCE_DIRECT",
    "SOURCE_CONTINUATION",
    "grid_axes",
    "HoverGrid",
    "hover_chunk_point",
    "continue_hover",
    "hover_grid",
    "SaturationGrid",
    "saturation_chunk_point",
    "saturation_grid",
    "saturation_at",
    "perturb_vehicles",
    "montecarlo_chunk_point",
    "montecarlo_chunk",
    "MonteCarloGrid",
    "montecarlo_grid",
    "mismatch_spectral_radius",
    "montecarlo_levels",
    "perturb_one",
    "perturb_design_one",
    "mismatch_point",
    "mismatch_table",
]


# --------------------------------------------------------------------------- sweeps
def _run_sweep(name, fn, points, seed, out_dir, executor, resume, quiet):
    """Run a sweep (temporary directory when ``out_dir`` is None); raise if a chunk failed."""
    from .sweep import Sweep, run_sweep
    from .sweep_executors import SerialExecutor

    sweep = Sweep(name, fn, points, seed=seed)
    ctx = (tempfile.TemporaryDirectory(prefix="spinlin-design-maps-") if out_dir is None
           else contextlib.nullcontext(out_dir))
    with ctx as d:
        res = run_sweep(sweep, d, executor=executor if executor is not None else SerialExecutor(),
                        resume=resume, quiet=quiet)
    bad = res.failed
    if bad:
        e = bad[0]["error"]
        raise RuntimeError(f"sweep {name!r}: {len(bad)} chunk(s) failed; first (chunk {bad[0]['index']}): "
                           f"{e['type']}: {e['message']}\n{e['traceback']}")
    return res


def _rows_as_chunks(xs, ys, mask=None, extra=None):
    """One chunk per grid row: ``{"x": [...], "y": [...], "ij": [[i, j], ...], ...}`` (rows with points)."""
    chunks = []
    for i, y in enumerate(ys):
        js = [j for j in range(len(xs)) if mask is None or mask[i, j]]
        if not js:
            continue
        c = {"x": [float(xs[j]) for j in js], "y": [float(y)] * len(js), "ij": [[i, j] for j in js]}
        if extra is not None:
            c.update(extra(i, js))
        chunks.append(c)
    return chunks


# --------------------------------------------------------------------------- hover existence
def hover_chunk_point(point: dict, rng: np.random.Generator | None = None) -> dict:
    """Sweep point function: independent relaxed-hover solves of a chunk of design points.

    Parameters
    ----------
    point : dict
        ``x``, ``y``: lists of electronics positions [m]; ``ij``: their grid indices (echoed).
    rng : numpy.random.Generator
        Unused (deterministic).

    Returns
    -------
    dict
        ``omega_B`` (list of 3-lists [rad/s], NaN where no solution), ``thrust`` [N] (NaN where none).
    """
    from ..analysis.batch.hover import solve_hover_batch

    vs = [design_vehicle(x, y) for x, y in zip(point["x"], point["y"])]
    h = solve_hover_batch(vs, search=True)
    return {"ij": point.get("ij"), "omega_B": h.omega_B.tolist(), "thrust": h.thrust.tolist()}


def hover_grid(xs: Sequence[float], ys: Sequence[float], *, executor=None, out_dir=None, resume: bool = False,
               quiet: bool = True, max_passes: int | None = None) -> HoverGrid:
    """Hover-existence map with continuation from neighbours (see the module docstring).

    Parameters
    ----------
    xs, ys : sequence of float
        Grid axes [m].
    executor : spinlin.studies.sweep_executors.Executor, optional
        For the independent solves (default serial).
    out_dir : path, optional
        Sweep directory of the independent solves (default: a temporary directory).
    resume, quiet : bool
        As :func:`spinlin.studies.sweep.run_sweep`.
    max_passes : int, optional
        Continuation passes (default: until nothing changes).
    """
    xs = np.asarray(xs, dtype=float)
    ys = np.asarray(ys, dtype=float)
    ny, nx = len(ys), len(xs)
    chunks = _rows_as_chunks(xs, ys)
    res = _run_sweep("design-hover", hover_chunk_point, chunks, 0, out_dir, executor, resume, quiet)
    w = np.full((ny, nx, 3), np.nan)
    for rec in res.records:
        for (i, j), om in zip(rec["point"]["ij"], rec["result"]["omega_B"]):
            w[i, j] = om
    direct = np.all(np.isfinite(w), axis=-1)
    w, continued, passes = continue_hover(xs, ys, w, max_passes)
    f, frac, f_max = _hover_fields(xs, ys, w)
    source = np.where(continued, SOURCE_CONTINUATION, np.where(direct, SOURCE_DIRECT, SOURCE_NONE)).astype(int)
    w[source == SOURCE_NONE] = np.nan
    return HoverGrid(xs=xs, ys=ys, omega_B=w, thrust=f, thrust_fraction=frac, source=source, f_max=f_max,
                     passes=passes, direct_ok=direct)


# --------------------------------------------------------------------------- Fig. 6: saturation
_NOISE_KEYS = ("sigma_position", "sigma_attitude", "sigma_rates", "sigma_motor", "sigma_actuator")


def _noise_from(point: dict) -> NoiseModel:
    return NoiseModel(**{k: float(point[k]) for k in _NOISE_KEYS if k in point})


def saturation_chunk_point(point: dict, rng: np.random.Generator | None = None) -> dict:
    """Sweep point function: Fig. 6 saturation probability of a chunk of design points.

    The chunk is evaluated by :func:`spinlin.analysis.batch.saturation.saturation_batch`; members the batch
    flags as failed (e.g. its dual DARE for the Kalman filter not converging at extreme hovers,
    f_bar >> f_max) are recomputed one by one with :func:`spinlin.analysis.saturation.saturation_analysis`
    (``method`` says which was used; 'failed' when both fail).

    Parameters
    ----------
    point : dict
        ``x``, ``y`` [m], ``omega`` (hover rates of each point [rad/s], the continuation grid's, used
        as the hover guess so the same branch is analysed), optional ``dt`` [s] and noise sigmas
        (:class:`spinlin.analysis.saturation.NoiseModel` fields), ``ij`` (echoed).

    Returns
    -------
    dict
        ``log10_p`` (per-step probability of leaving ``[f_min, f_max]``), ``log10_p_f_max``,
        ``sigma_u`` [N], ``thrust`` [N], ``ok``, ``method``; NaN where the pipeline failed.
    """
    from ..analysis.batch.saturation import saturation_batch
    from ..analysis.hover import solve_hover
    from ..analysis.saturation import saturation_analysis

    noise = _noise_from(point)
    dt = float(point.get("dt", DT))
    vs = [design_vehicle(x, y) for x, y in zip(point["x"], point["y"])]
    guess = np.asarray(point["omega"], dtype=float)
    s = saturation_batch(vs, noise, dt, guess=guess)
    ok = s.ok.copy()
    nan = lambda a: np.where(ok, a, np.nan)  # noqa: E731
    lp, lpf, su, th = nan(s.log10_p), nan(s.log_p_parts["f_max"] * np.log10(np.e)), nan(s.sigma_u[:, 0]), nan(s.thrust)
    method = ["batch" if o else "failed" for o in ok]
    for k in np.flatnonzero(~ok):
        try:
            h = solve_hover(vs[k], guess=guess[k], check_limits=False)
            r = saturation_analysis(vs[k], noise, dt, hover=h)
        except Exception:  # noqa: BLE001 - recorded as failed (NaN)
            continue
        lp[k], lpf[k] = r.log10_p, r.log_p_parts["f_max"] * np.log10(np.e)
        su[k], th[k] = float(r.sigma_u[0]), r.thrust
        ok[k] = True
        method[k] = "direct"
    return {"ij": point.get("ij"), "ok": ok.tolist(), "method": method, "log10_p": lp.tolist(),
            "log10_p_f_max": lpf.tolist(), "sigma_u": su.tolist(), "thrust": th.tolist()}


@dataclass(frozen=True, eq=False)
class SaturationGrid:
    """Fig. 6 map (arrays ``[iy, ix]``; NaN where there is no hover or the pipeline failed).

    Attributes
    ----------
    log10_p : ndarray
        ``log10`` of the per-step probability of input saturation.
    sigma_u : ndarray
        Standard deviation of the true input ``u_true`` (54b) [N].
    thrust : ndarray
        Hover thrust [N].
    ok : ndarray of bool
        Pipeline (hover, LQR, Kalman, Lyapunov) succeeded.
    method : ndarray of str
        'batch' (:func:`~spinlin.analysis.batch.saturation.saturation_batch`), 'direct' (per-point
        :func:`~spinlin.analysis.saturation.saturation_analysis` after a batch failure), 'failed', or '' (no hover).
    """

    xs: np.ndarray
    ys: np.ndarray
    log10_p: np.ndarray
    sigma_u: np.ndarray
    thrust: np.ndarray
    ok: np.ndarray
    noise: NoiseModel
    dt: float
    method: np.ndarray | None = None


def saturation_grid(hgrid: HoverGrid, noise: NoiseModel = NoiseModel(), dt: float = DT, *, executor=None,
                    out_dir=None, resume: bool = False, quiet: bool = True) -> SaturationGrid:
    """Fig. 6: saturation probability at every grid point with a hover (one chunk per row)."""
    ex = hgrid.exists
    nd = noise.as_dict()
    chunks = _rows_as_chunks(hgrid.xs, hgrid.ys, ex, extra=lambda i, js: {
        "omega": [hgrid.guess(i, j) for j in js], "dt": float(dt), **nd})
    res = _run_sweep("design-saturation", saturation_chunk_point, chunks, 0, out_dir, executor, resume, quiet)
    shape = hgrid.shape
    lp, su, th = np.full(shape, np.nan), np.full(shape, np.nan), np.full(shape, np.nan)
    ok = np.zeros(shape, dtype=bool)
    method = np.full(shape, "", dtype=object)
    for rec in res.records:
        r = rec["result"]
        for k, (i, j) in enumerate(rec["point"]["ij"]):
            lp[i, j], su[i, j], th[i, j], ok[i, j] = r["log10_p"][k], r["sigma_u"][k], r["thrust"][k], r["ok"][k]
            method[i, j] = r["method"][k]
    return SaturationGrid(xs=hgrid.xs, ys=hgrid.ys, log10_p=lp, sigma_u=su, thrust=th, ok=ok, noise=noise, dt=dt,
                          method=method)


def saturation_at(x: float, y: float, omega_guess=None, noise: NoiseModel = NoiseModel(), dt: float = DT) -> dict:
    """Fig. 6 value at one design point (same function as the map; hover from ``omega_guess`` or solved)."""
    from ..analysis.hover import solve_hover

    if omega_guess is None:
        omega_guess = solve_hover(design_vehicle(x, y), check_limits=False).omega_B.tolist()
    r = saturation_chunk_point({"x": [float(x)], "y": [float(y)], "omega": [list(map(float, omega_guess))],
                                "dt": float(dt), **noise.as_dict()})
    return {k: v[0] for k, v in r.items() if k != "ij"}


# --------------------------------------------------------------------------- Fig. 7: Monte Carlo
def _mc_design(x: float, y: float, omega, noise: NoiseModel, dt: float, loop: dict):
    """Nominal hover, discrete LQR design and ``loop`` filter of one Monte Carlo point, or its status.

    Returns ``(status, hover, design, filter)`` (status None when the point can fly).  A point
    without a filter ('no_filter': e.g. the DARE solver failing, the periodic recursion not
    converging) cannot sink its chunk; an invalid ``process_noise`` (shape, values) raises.
    Results are memoised per process (:func:`_mc_design_cached`): the maps of one loop at several
    perturbation sizes fly the same nominal designs, and the multi-rate filter's periodic gains take
    about 0.7 s per point.
    """
    key = (float(x), float(y), None if omega is None else tuple(float(w) for w in np.ravel(omega)),
           tuple(sorted(noise.as_dict().items())), float(dt), json.dumps(loop, sort_keys=True))
    return _mc_design_cached(key, noise, key[5])


@functools.lru_cache(maxsize=256)
def _mc_design_cached(key: tuple, noise: NoiseModel, loop_json: str):
    return _mc_design_uncached(key[0], key[1], key[2], noise, key[4], json.loads(loop_json))


def _mc_design_uncached(x: float, y: float, omega, noise: NoiseModel, dt: float, loop: dict):
    """:func:`_mc_design` without the memo."""
    from ..analysis.estimation import process_covariance
    from ..analysis.hover import solve_hover
    from ..errors import NoHoverSolution, SpinlinError
    from ..sim.controllers.factory import loop_filter, position_lqr_design

    v = design_vehicle(float(x), float(y))
    try:
        h = solve_hover(v, guess=np.asarray(omega, dtype=float), check_limits=False)
        d = position_lqr_design(v, h, dt=dt)
    except NoHoverSolution:
        return "no_hover", None, None, None
    except SpinlinError:
        return "not_stabilizable", None, None, None
    process_covariance(loop.get("process_noise"), d.model)  # InputError naming 'process_noise'
    try:  # the grouped controller takes this filter (computed once)
        filt = loop_filter(loop["loop"], d, noise, process_noise=loop.get("process_noise"),
                           **({"pose_every": loop["pose_every"]} if "pose_every" in loop else {}))
    except Exception:  # noqa: BLE001 - recorded as 'no_filter'
        return "no_filter", None, None, None
    return None, h, d, filt


def montecarlo_chunk(xs: Sequence[float], ys: Sequence[float], indices: Sequence[int], omegas: Sequence, seed: int,
                     *, n_vehicles: int = N_VEHICLES, perturbation: float = DEFAULT_PERTURBATION,
                     duration: float = DURATION, fail_radius: float = FAIL_RADIUS, exit_radius: float = EXIT_RADIUS,
                     noise: NoiseModel = NoiseModel(), dt: float = DT, loop: str = LOOP_DEFAULT, process_noise=None,
                     pose_every: int | None = None) -> dict:
    """Fig. 7 Monte Carlo of a chunk of design points in one grouped simulation.

    Parameters
    ----------
    xs, ys : sequence of float
        Electronics positions [m] of the chunk's points.
    indices : sequence of int
        Their global grid indices: point ``k`` draws from ``spinlin.studies.sweep.point_rng(seed, indices[k])``.
    omegas : sequence of 3-lists or None
        Nominal hover rates (guess for :func:`spinlin.analysis.hover.solve_hover`); None = no hover.
    seed : int
        Monte Carlo seed.
    n_vehicles, perturbation, duration, fail_radius, exit_radius, noise, dt
        See the module docstring (defaults 200, 10 %, 10 s, 5 m, 50 m, SPEC §5 noise, 1 ms).
    loop : str
        The loop flown (:mod:`spinlin.studies.design_loops`): ``"measured"`` (LQR on the measured states;
        the simulated sensor measures the velocity exactly, an idealisation), ``"kalman"`` (default,
        Zhang2019 (46)-(50)), ``"process_noise"`` or ``"multirate"``.
    process_noise : float, array_like (n,) or (n, n), optional
        ``Q_w`` of the ``"process_noise"`` / ``"multirate"`` filter (per-step sigma(s) in the SI unit
        of each state, or covariance; :func:`~spinlin.studies.design_loops.loop_options`).
    pose_every : int, optional
        Control steps per pose measurement of ``"multirate"`` (default 20).

    Returns
    -------
    dict
        Per point (lists): ``status`` ('ok', 'no_hover', 'not_stabilizable', 'no_filter'), ``failures``
        (None unless 'ok'), ``n_diverged`` (NaN / Inf state), ``n_left`` (beyond ``exit_radius``),
        ``n_far`` (completed but ``> fail_radius`` at the end), ``median_final_distance`` [m]
        (completed members); and ``n_vehicles``, ``vehicle_steps`` (simulated member-steps).

    Raises
    ------
    InputError
        Naming ``loop``, ``process_noise`` or ``pose_every`` (checked before any simulation).
    """
    from ..analysis.frames import hover_state
    from ..model.state import POSITION
    from ..sim.controllers.factory import grouped_loop
    from ..sim.simulation import ExitStatus, SimOptions, simulate
    from .sweep import point_rng

    lo = loop_options(loop, process_noise, pose_every)
    K = len(xs)
    if not (len(ys) == len(indices) == len(omegas) == K):
        raise ValueError("montecarlo_chunk: xs, ys, indices and omegas must have the same length")
    n = int(n_vehicles)
    if n < 1:
        raise ValueError(f"n_vehicles = {n_vehicles!r} must be >= 1")
    status = ["no_hover"] * K
    failures: list = [None] * K
    n_div: list = [None] * K
    n_left: list = [None] * K
    n_far: list = [None] * K
    med: list = [None] * K
    designs, filters, plants, x0s, gens, active = [], [], [], [], [], []
    for k in range(K):
        if omegas[k] is None:
            continue
        st, h, d, filt = _mc_design(xs[k], ys[k], omegas[k], noise, dt, lo)
        if st is not None:
            status[k] = st
            continue
        rng = point_rng(seed, int(indices[k]))
        plants.extend(perturb_vehicles(DesignPoint(float(xs[k]), float(ys[k])), n, perturbation, rng))
        designs.append(d)
        filters.append(filt)
        x0s.append(np.tile(hover_state(h, 0.0), (n, 1)))  # nominal hover (Zhang2019 Sec. 5.2.2)
        gens.append(rng)
        active.append(k)
    steps = 0
    if active:
        ctrl = grouped_loop(lo["loop"], designs, n, noise, process_noise=lo.get("process_noise"),
                            filters=None if lo["loop"] == "measured" else filters,
                            **({"pose_every": lo["pose_every"]} if "pose_every" in lo else {}))
        n_steps = int(round(duration / dt))
        opts = SimOptions(dt=dt, record_every=n_steps, record_measured=False, exit_radius=exit_radius)
        r = simulate(plants, ctrl, np.vstack(x0s), duration, rng=gens, sensor=noise.sensor(),
                     actuator=noise.actuator(), options=opts)
        st = np.asarray(r.status).reshape(len(active), n)
        dist = np.linalg.norm(r.x[:, -1, POSITION] - ctrl.s_ref, axis=1).reshape(len(active), n)
        steps = int(np.sum(np.round(r.t_end / dt)))
        for g, k in enumerate(active):
            done = st[g] == ExitStatus.COMPLETED
            far = done & (dist[g] > fail_radius)
            status[k] = "ok"
            failures[k] = int(np.count_nonzero(~done | far))
            n_div[k] = int(np.count_nonzero(st[g] == ExitStatus.DIVERGED))
            n_left[k] = int(np.count_nonzero((st[g] == ExitStatus.LEFT_RADIUS) | (st[g] == ExitStatus.OVER_SPIN)))
            n_far[k] = int(np.count_nonzero(far))
            med[k] = float(np.median(dist[g][done])) if done.any() else None
    return {"status": status, "failures": failures, "n_diverged": n_div, "n_left": n_left, "n_far": n_far,
            "median_final_distance": med, "n_vehicles": n, "vehicle_steps": steps}


_MC_OPTIONS = ("n_vehicles", "perturbation", "duration", "fail_radius", "exit_radius", "dt", "loop", "process_noise",
               "pose_every")


def montecarlo_chunk_point(point: dict, rng: np.random.Generator | None = None) -> dict:
    """Sweep point function of :func:`montecarlo_chunk`.

    Parameters
    ----------
    point : dict
        ``x``, ``y``, ``index`` (global grid indices), ``omega`` (hover rates or None), ``seed``,
        optional ``n_vehicles``, ``perturbation``, ``duration``, ``fail_radius``, ``exit_radius``,
        ``dt``, ``loop``, ``process_noise``, ``pose_every`` and noise sigmas; ``ij`` (echoed).
    rng : numpy.random.Generator
        Unused: the grid points draw from ``point_rng(point['seed'], index)``, independent of the chunking.
    """
    opts = {k: point[k] for k in _MC_OPTIONS if k in point}
    out = montecarlo_chunk(point["x"], point["y"], point["index"], point["omega"], int(point["seed"]),
                           noise=_noise_from(point), **opts)
    out["ij"] = point.get("ij")
    return out


@dataclass(frozen=True, eq=False)
class MonteCarloGrid:
    """Fig. 7 map (arrays ``[iy, ix]``).

    Attributes
    ----------
    failures : ndarray (float)
        Failures out of ``n_vehicles``; NaN where there is no hover / no controller.
    status : ndarray of str
        'ok', 'no_hover' or 'not_stabilizable'.
    n_diverged, n_left, n_far : ndarray (float, NaN where not simulated)
    median_final_distance : ndarray [m]
    vehicle_steps : int
        Simulated member-steps (for throughput figures).
    """

    xs: np.ndarray
    ys: np.ndarray
    failures: np.ndarray
    status: np.ndarray
    n_diverged: np.ndarray
    n_left: np.ndarray
    n_far: np.ndarray
    median_final_distance: np.ndarray
    n_vehicles: int
    perturbation: float
    seed: int
    vehicle_steps: int = 0
    options: dict = field(default_factory=dict)


def _mc_point_extra(point: dict, noise: NoiseModel, seed: int, n_vehicles, perturbation, duration, fail_radius,
                    exit_radius, dt, loop: dict) -> dict:
    """``point`` with the Monte Carlo options (``loop``: :func:`~spinlin.studies.design_loops.loop_options`)."""
    point.update({"seed": int(seed), "n_vehicles": int(n_vehicles), "perturbation": float(perturbation),
                  "duration": float(duration), "fail_radius": float(fail_radius), "exit_radius": float(exit_radius),
                  "dt": float(dt), **noise.as_dict(), **loop})
    return point


def montecarlo_grid(hgrid: HoverGrid, *, seed: int = 0, n_vehicles: int = N_VEHICLES,
                    perturbation: float = DEFAULT_PERTURBATION, duration: float = DURATION,
                    fail_radius: float = FAIL_RADIUS, exit_radius: float = EXIT_RADIUS,
                    noise: NoiseModel = NoiseModel(), dt: float = DT, executor=None, out_dir=None,
                    resume: bool = False, quiet: bool = True, extra_points: Sequence[tuple[float, float, Any]] = (),
                    chunk: int | None = None, loop: str = LOOP_DEFAULT, process_noise=None,
                    pose_every: int | None = None, rows_per_chunk: int = 1):
    """Fig. 7 over ``hgrid`` (one grouped simulation per grid row, or per ``chunk`` points of a row).

    Grid point ``(iy, ix)`` has the global index ``iy * nx + ix``; ``extra_points`` (``(x, y, omega)``,
    e.g. the chosen design) get the indices ``nx * ny``, ``nx * ny + 1``, ...  ``loop``,
    ``process_noise``, ``pose_every``: the loop flown (:func:`montecarlo_chunk`), part of every sweep
    point (so the sweep fingerprint and resume tell the loops apart).  ``rows_per_chunk`` (default 1)
    joins that many grid rows into one simulation (the counts do not depend on it: every point draws
    from its own stream); ``chunk`` then splits the joined rows.

    Returns
    -------
    MonteCarloGrid, list of dict
        The map and one result dict per extra point (``failures``, ``status``, ...).
    """
    xs, ys = hgrid.xs, hgrid.ys
    ny, nx = hgrid.shape
    lo = loop_options(loop, process_noise, pose_every)
    extra = (noise, seed, n_vehicles, perturbation, duration, fail_radius, exit_radius, dt, lo)
    chunks = []
    rows = _rows_as_chunks(xs, ys, hgrid.exists)
    if rows_per_chunk > 1:  # fewer, larger simulations (the per-step cost of a small batch dominates)
        rows = [{"ij": [p for r in rows[a:a + rows_per_chunk] for p in r["ij"]]}
                for a in range(0, len(rows), rows_per_chunk)]
    for c in rows:
        ij = c["ij"]
        size = chunk or len(ij)
        for a in range(0, len(ij), size):
            sub = ij[a:a + size]
            p = {"x": [float(xs[j]) for i, j in sub], "y": [float(ys[i]) for i, j in sub], "ij": sub,
                 "index": [int(i * nx + j) for i, j in sub], "omega": [hgrid.guess(i, j) for i, j in sub]}
            chunks.append(_mc_point_extra(p, *extra))
    for e, (x, y, om) in enumerate(extra_points):
        p = {"x": [float(x)], "y": [float(y)], "ij": [[-1, e]], "index": [nx * ny + e],
             "omega": [None if om is None else [float(v) for v in om]]}
        chunks.append(_mc_point_extra(p, *extra))
    res = _run_sweep("design-montecarlo", montecarlo_chunk_point, chunks, seed, out_dir, executor, resume, quiet)
    shape = (ny, nx)
    fail, ndiv, nleft, nfar, med = (np.full(shape, np.nan) for _ in range(5))
    status = np.full(shape, "no_hover", dtype=object)
    extras: list[dict] = [{} for _ in extra_points]
    steps = 0
    for rec in res.records:
        r = rec["result"]
        steps += int(r["vehicle_steps"])
        for k, (i, j) in enumerate(rec["point"]["ij"]):
            vals = {key: r[key][k] for key in ("status", "failures", "n_diverged", "n_left", "n_far",
                                                "median_final_distance")}
            if i < 0:
                extras[j] = dict(vals, n_vehicles=r["n_vehicles"])
                continue
            status[i, j] = vals["status"]
            for arr, key in ((fail, "failures"), (ndiv, "n_diverged"), (nleft, "n_left"), (nfar, "n_far"),
                             (med, "median_final_distance")):
                arr[i, j] = np.nan if vals[key] is None else vals[key]
    opts = {"n_vehicles": int(n_vehicles), "perturbation": float(perturbation), "duration": float(duration),
            "fail_radius": float(fail_radius), "exit_radius": float(exit_radius), "dt": float(dt),
            "noise": noise.as_dict(), "seed": int(seed), **lo}
    mc = MonteCarloGrid(xs=xs, ys=ys, failures=fail, status=status, n_diverged=ndiv, n_left=nleft, n_far=nfar,
                        median_final_distance=med, n_vehicles=int(n_vehicles), perturbation=float(perturbation),
                        seed=int(seed), vehicle_steps=steps, options=opts)
    return mc, extras


# --------------------------------------------------------------------------- robustness diagnostics
def montecarlo_levels(x: float, y: float, omega, levels: Sequence[float], *, seed: int = 0,
                      n_vehicles: int = N_VEHICLES, duration: float = DURATION, fail_radius: float = FAIL_RADIUS,
                      exit_radius: float = EXIT_RADIUS, noise: NoiseModel = NoiseModel(), dt: float = DT,
                      executor=None, out_dir=None, resume: bool = False, quiet: bool = True,
                      loop: str = LOOP_DEFAULT, process_noise=None, pose_every: int | None = None) -> list[dict]:
    """Monte Carlo of one design point at several perturbation levels (one sweep point per level).

    Every level uses the grid index 0, i.e. the same uniform draws scaled by the level (common random
    numbers) and the same noise stream, so the levels differ only by the perturbation size (and, with
    the same ``seed``, the loops ``loop`` only by the loop).  ``loop``, ``process_noise``,
    ``pose_every``: as :func:`montecarlo_chunk`.
    """
    lo = loop_options(loop, process_noise, pose_every)
    pts = []
    for lev in levels:
        p = {"x": [float(x)], "y": [float(y)], "ij": [[0, 0]], "index": [0],
             "omega": [None if omega is None else [float(v) for v in omega]]}
        pts.append(_mc_point_extra(p, noise, seed, n_vehicles, lev, duration, fail_radius, exit_radius, dt, lo))
    res = _run_sweep("design-montecarlo-levels", montecarlo_chunk_point, pts, seed, out_dir, executor, resume, quiet)
    out = []
    for lev, rec in zip(levels, res.records):
        r = rec["result"]
        out.append({"perturbation": float(lev), **{k: r[k][0] for k in ("status", "failures", "n_diverged", "n_left",
                                                                         "n_far", "median_final_distance")},
                    "n_vehicles": r["n_vehicles"]})
    return out


def mismatch_point(point: dict, rng: np.random.Generator | None = None) -> dict:
    """Sweep point function: :func:`mismatch_spectral_radius` of the design at ``(x, y)`` with ``param``
    scaled by ``1 + rel`` (keys ``x``, ``y``, ``param``, ``rel``, optional ``loop``, ``dt`` and noise sigmas)."""
    v = design_vehicle(float(point["x"]), float(point["y"]))
    vp = perturb_design_one(float(point["x"]), float(point["y"]), point["param"], float(point["rel"]))
    rho = mismatch_spectral_radius(v, vp, _noise_from(point), float(point.get("dt", DT)),
                                   loop=point.get("loop", "lqg"), process_noise=point.get("process_noise"))
    return {"spectral_radius": rho, "growth_rate": float(np.log(rho) / float(point.get("dt", DT)))}


def mismatch_table(x: float, y: float, rels: Sequence[float], params: Sequence[str] = _MISMATCH_PARAMS, *,
                   loops: Sequence[str] = ("lqg", "state"), noise: NoiseModel = NoiseModel(), dt: float = DT,
                   executor=None, out_dir=None, resume: bool = False, quiet: bool = True,
                   process_noise: float | None = None) -> dict:
    """:func:`mismatch_point` for every ``loop`` x ``param`` x ``rel`` (one sweep);
    ``{loop: {param: [spectral radius per rel]}}``.  ``process_noise`` (a per-step sigma [SI units])
    is the ``Q_w`` of loop ``'lqg_process_noise'`` (default ``DEFAULT_PROCESS_NOISE``)."""
    pn = {} if process_noise is None else {"process_noise": float(process_noise)}
    pts = [{"x": float(x), "y": float(y), "param": p, "rel": float(r), "loop": lp, "dt": float(dt), **noise.as_dict(),
            **(pn if lp == "lqg_process_noise" else {})}
           for lp in loops for p in params for r in rels]
    res = _run_sweep("design-mismatch", mismatch_point, pts, 0, out_dir, executor, resume, quiet)
    out: dict = {lp: {p: [] for p in params} for lp in loops}
    for rec in res.records:
        out[rec["point"]["loop"]][rec["point"]["param"]].append(rec["result"]["spectral_radius"])
    return out
