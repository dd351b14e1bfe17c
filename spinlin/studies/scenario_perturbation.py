"""Benchmark scenario 5: parameter perturbations, each vehicle scored against its own hover (issue #12 §1).

A perturbed vehicle hovers, if at all, about its *own* axis: its relaxed hover (Zhang2019 (9)-(12)) has
the averaged thrust (spin) axis ``n_a = omega_bar/|omega_bar|`` of its own inertia, not the nominal one,
so the tilt of the nominal axis is the wrong score (a vehicle hovering well about its moved axis would
count as a failure).  The primary score is therefore a convergence criterion that needs no model of the
perturbed vehicle: the *spin-axis tilt*, the angle between the angular velocity ``omega`` (in E) and the
vertical.  In any steady hover ``omega`` is constant and vertical (the averaged thrust must balance
gravity), so the spin-axis tilt is then the tilt of the vehicle's own hover axis; at the nominal relaxed
hover it equals the nominal-axis tilt.  A run succeeds when it runs to the end and its spin-axis tilt
stays below 2 deg from a settling time <= 90 % of the run on.  Kept beside it: the tilt of the vehicle's
own relaxed-hover axis ``n_a`` (solved per vehicle; vehicles without a relaxed hover are counted apart,
not as controller failures) and the old nominal-axis score.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from . import stats
from .benchmark import ControllerSpec, Plant, completed, run_batch, settling_time, tilted_states
from ..analysis.hover import solve_hover
from ..errors import NoHoverSolution
from ..model.rotations import quat_to_rotmat
from .perturb import PARAMETER_GROUPS, perturb_parameters
from .scenario_common import SETTLE_DEG, child, est, recovery_metrics, scenario_doc, specs_for

__all__ = ["scenario_perturbation", "spin_axis_tilt", "own_axis_tilt", "own_hovers", "perturbation_scores"]


def spin_axis_tilt(q: np.ndarray, w_B: np.ndarray) -> np.ndarray:
    """Angle between the angular velocity in E, ``R^EB(q) omega^B``, and ``e_z^E`` [rad], shape (...).

    Parameters
    ----------
    q : ndarray (..., 4)
        Attitude ``q_B^E``.
    w_B : ndarray (..., 3)
        Body rates [rad/s].
    """
    w_E = np.einsum("...ij,...j->...i", quat_to_rotmat(q), w_B)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.arccos(np.clip(w_E[..., 2] / np.linalg.norm(w_E, axis=-1), -1.0, 1.0))


def own_axis_tilt(q: np.ndarray, n_a_B: np.ndarray) -> np.ndarray:
    """Angle between each member's own hover axis ``n_a^B`` (turned into E) and ``e_z^E`` [rad], (N, T).

    Parameters
    ----------
    q : ndarray (N, T, 4)
    n_a_B : ndarray (N, 3)
        Per member unit axis in B (nan rows: no relaxed hover -> nan).
    """
    z = np.einsum("ntij,nj->nti", quat_to_rotmat(q), n_a_B)
    return np.arccos(np.clip(z[..., 2], -1.0, 1.0))


def own_hovers(vehicles) -> tuple[np.ndarray, np.ndarray]:
    """Own relaxed-hover axis ``n_a^B`` of every vehicle (nan row where none exists) and a has-hover mask."""
    axes = np.full((len(vehicles), 3), np.nan)
    for k, v in enumerate(vehicles):
        try:
            axes[k] = solve_hover(v).n_a_B
        except NoHoverSolution:  # includes InfeasibleHover: no hover the vehicle can fly
            pass
    return axes, np.isfinite(axes[:, 0])


def perturbation_scores(run, n_a_B: np.ndarray, tol_deg: float = SETTLE_DEG) -> dict:
    """Per-member scores of a perturbation batch (module docstring).

    Parameters
    ----------
    run : BatchRun
    n_a_B : ndarray (N, 3)
        Each member's own relaxed-hover axis in B (nan: none).
    tol_deg : float
        Settling tolerance [deg].

    Returns
    -------
    dict of ndarray (N,)
        ``success`` and ``settle`` [s] (spin-axis rule), ``success_own`` (own relaxed-hover axis),
        ``success_nominal`` and ``settle_nominal`` (nominal axis, the old score), ``final_nominal_tilt``
        [deg], ``drift`` (max horizontal distance from the start) [m], ``final_distance`` (horizontal
        distance from the start at the end; nan for a run that stopped early) [m].
    """
    t, res = run.res.t, run.res
    done = completed(res)
    T = t[-1]
    spin = np.degrees(spin_axis_tilt(res.quaternion, res.rates))
    st = settling_time(t, spin, tol_deg)
    own = np.degrees(own_axis_tilt(res.quaternion, n_a_B))
    st_own = settling_time(t, own, tol_deg)
    nom = recovery_metrics(run, tol_deg)
    return {"success": done & np.isfinite(st) & (st <= 0.9 * T), "settle": st,
            "success_own": done & np.isfinite(st_own) & (st_own <= 0.9 * T),
            "success_nominal": nom["success"], "settle_nominal": nom["settle"],
            "final_nominal_tilt": nom["final_tilt"], "drift": nom["drift"],
            "final_distance": np.hypot(*(res.position[:, -1, :2] - res.position[:, 0, :2]).T)}


@scenario_doc("\n    rel : float\n        Relative half-width of the uniform perturbation factors [-] (0.2 = ±20 %).")
def scenario_perturbation(size: dict, seed: int, plants: Sequence[Plant], specs: Sequence[ControllerSpec],
                          rel: float = 0.2) -> dict:
    """Recovery from 30 deg with inertia, mass, drag, k_f, h_P perturbed by U(±20 %) (issue #5, 5), scored by
    the spin-axis rule (module docstring), the own relaxed-hover axis and the nominal axis (issue #12 §1).

    Each group alone and all together; the controllers keep the nominal model.
    """
    from .scenarios import plants_of  # the size's plant selection (scenarios imports this module)

    n, T = size["perturb_n"], size["perturb_T"]
    groups = list(PARAMETER_GROUPS) + ["all"]
    out = {"config": {"relative": rel, "groups": [[k, v] for k, v in PARAMETER_GROUPS.items()]
                      + [["all", "all of the above"]], "draws": n, "duration": T, "initial_tilt_deg": 30.0,
                      "settle_deg": SETTLE_DEG, "rule": "spin axis"}, "rows": [], "raw": {}}
    for plant in plants_of(size, "perturbation", plants):
        v = plant.vehicle()
        h = plant.hover()
        ss = specs_for(plant, specs)
        vs, x0s = [], []
        for g in groups:  # one stream per group: a group's draws do not depend on the others
            rng = child(seed, f"perturb-{g}", plant.key)
            vs += perturb_parameters(v, n, rel, rng, tuple(PARAMETER_GROUPS) if g == "all" else (g,))
            x0s.append(tilted_states(h, np.full(n, math.radians(30.0)), rng.uniform(-math.pi, math.pi, n), np.ones(n),
                                     rng.uniform(0, 2 * math.pi, n)))
        axes, has = own_hovers(vs)
        offset = np.degrees(np.arccos(np.clip(axes @ np.asarray(h.n_a_B, float), -1.0, 1.0)))
        run = run_batch(plant, ss, np.concatenate(x0s), T, vehicles=vs)  # all groups in one batch
        sc = perturbation_scores(run, np.tile(axes, (len(ss), 1)))
        near = completed(run.res) & (sc["final_distance"] < 1.0)
        for s in ss:
            idx = run.select(s.key)
            for j, g in enumerate(groups):
                sl = slice(j * n, (j + 1) * n)
                i, ok = idx[sl], has[sl]
                out["rows"].append({
                    "plant": plant.key, "controller": s.key, "group": g,
                    "success": est(stats.proportion(sc["success"][i][ok])),
                    "settle": est(stats.median(sc["settle"][i][ok])),
                    "success_own": est(stats.proportion(sc["success_own"][i][ok])),
                    "success_nominal": est(stats.proportion(sc["success_nominal"][i])),
                    "settle_nominal": est(stats.median(sc["settle_nominal"][i])),
                    "no_hover": int((~ok).sum()), "axis_offset_deg": est(stats.median(offset[sl][ok])),
                    # the count: runs that end within 1 m of the start and above 2 deg of the nominal axis
                    "within_1m": int(near[i].sum()),
                    "within_1m_nominal_above": int((near[i] & ~(sc["final_nominal_tilt"][i] <= SETTLE_DEG)).sum()),
                    "within_1m_nominal_above_spin_success": int((near[i] & ~(sc["final_nominal_tilt"][i] <= SETTLE_DEG)
                                                                 & sc["success"][i]).sum())})
            out["raw"][f"{plant.key}/{s.key}"] = {k: sc[k][idx] for k in ("success", "success_own", "success_nominal",
                                                                          "final_nominal_tilt")}
        out["raw"][f"{plant.key}/axis_offset_deg"] = offset
    return out
