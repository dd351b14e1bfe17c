"""Perturbation scoring of the LQR-vs-MNV benchmark (issue #12 §1): a perturbed vehicle is scored against its
own hover, not the nominal axis."""

from __future__ import annotations

import math

import numpy as np

from spinlin.analysis.hover import solve_hover
from spinlin.model.rotations import quat_from_axis_angle, quat_mul
from spinlin.sim.simulation import ExitStatus, SimResult
from spinlin.studies import benchmark as B
from spinlin.studies import scenario_perturbation as SP
from spinlin.studies.perturb import perturb_parameters


def _hover_run(vehicle, hover, nominal_hover, T=3.0, dt=0.01, phase=0.4):
    """The exact relaxed hover of ``vehicle`` as a recorded BatchRun: omega^B = omega_bar^B constant and
    R^EB(t) = Rz(|omega_bar| t) R0 with R0 n_a^B = e_z (then dR/dt = R [omega_bar^B x]: exact kinematics)."""
    t = np.arange(int(round(T / dt)) + 1) * dt
    n = np.asarray(hover.n_a_B, float)
    ax = np.cross(n, [0.0, 0.0, 1.0])
    q0 = quat_from_axis_angle(ax / np.linalg.norm(ax), math.acos(np.clip(n[2], -1, 1)))
    q0 = quat_mul(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), phase), q0)
    x = np.zeros((1, t.size, 14))
    for j, tt in enumerate(t):
        x[0, j, 6:10] = quat_mul(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), hover.omega_bar * tt), q0)
    x[0, :, 10:13] = hover.omega_B
    x[0, :, 13] = hover.thrust
    res = SimResult(t=t, x=x, y=None, cmd=np.zeros((1, t.size, 1)), applied=np.zeros((1, t.size, 1)),
                    status=np.array([ExitStatus.COMPLETED]), t_end=np.array([T]), saturation_count=np.zeros(1, int),
                    n_control_steps=t.size - 1, kind=vehicle.kind)
    return B.BatchRun(res=res, plant=B.PLANTS["monospinner"], hover=nominal_hover, controller=np.array(["c"]),
                      case=np.array([0]), effort=np.zeros(1), t_limit=np.zeros(1))


def test_vehicle_hovering_about_its_moved_axis_succeeds_by_the_new_rule_and_fails_by_the_old():
    """issue #12 §1: a ±20 % inertia monospinner (seeded) in its own exact relaxed hover, whose hover axis n_a is
    3-20 deg from the nominal one: the spin-axis rule and the own-hover-axis rule score it recovered (tilt 0
    to 1e-9 deg), the nominal-axis score (the old rule) a failure (its tilt = the axis offset, > 2 deg)."""
    mono = B.nominal_vehicle("monospinner")
    h_nom = solve_hover(mono)
    cands = perturb_parameters(mono, 12, 0.2, np.random.default_rng(7), ("inertia",))
    axes, has = SP.own_hovers(cands)
    offset = np.degrees(np.arccos(np.clip(axes @ h_nom.n_a_B, -1, 1)))
    k = int(np.flatnonzero(has & (offset > 3.0) & (offset < 20.0))[0])
    v = cands[k]
    run = _hover_run(v, solve_hover(v), h_nom)
    spin = np.degrees(SP.spin_axis_tilt(run.res.quaternion, run.res.rates))
    np.testing.assert_allclose(spin, 0.0, atol=1e-6)  # omega^E is vertical throughout
    sc = SP.perturbation_scores(run, axes[k][None])
    assert sc["success"].tolist() == [True] and sc["settle"][0] == 0.0
    assert sc["success_own"].tolist() == [True]
    assert sc["success_nominal"].tolist() == [False]
    np.testing.assert_allclose(sc["final_nominal_tilt"], offset[k], atol=1e-6)  # the nominal axis cones at the offset


def test_own_hovers_marks_vehicles_without_a_relaxed_hover():
    """A vehicle whose hover needs more thrust than f_max has no (feasible) relaxed hover: nan axis, mask False
    (counted apart, not as a controller failure)."""
    mono = B.nominal_vehicle("monospinner")
    heavy = mono.replace(mass=mono.mass * 10.0)
    axes, has = SP.own_hovers([mono, heavy])
    assert has.tolist() == [True, False] and np.isnan(axes[1]).all()
    np.testing.assert_allclose(axes[0], solve_hover(mono).n_a_B, atol=1e-12)
