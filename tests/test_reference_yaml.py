"""Parameter files of the public Bernardes2023 reference simulator (issue #12 §5, SPEC §7).

* the shipped ``spinlin/data/reference_default.yaml`` (``default.yaml`` with DT = 1e-4 s, tmax = 4 s)
  reproduces ``bernardes_code_tilt45.csv`` (shared/reference/README.md) through
  :func:`spinlin.sim.reference_run.run_reference` and ``spinlin simulate --reference-yaml``;
* the file -> vehicle, initial state, goal schedule, step-count and impulse rules of the simulator's
  ``Simulator/monospinner.py`` (evbernardes/monospinner_simulator, commit c8cc03ed), checked against
  numbers worked out by hand or against independent code (the catalogue, ``MNVController``);
* the seeded noise has the simulator's distributions (uniform bounds, random unit quaternion);
* bad files raise ``InputError`` naming the key; the CLI prints one line and exits 2.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import yaml

from cli_helpers import run  # noqa: E402 (tests/ is on sys.path under pytest)
from spinlin.data.reference import load_reference_csv
from spinlin.errors import InputError
from spinlin.model.attitude import goal_mnv, middle_normal_vector
from spinlin.model.catalogue import bernardes2023
from spinlin.model.reference_noise import ReferenceDisturbances, ReferenceSensor
from spinlin.model.reference_yaml import ReferenceYaml, load_reference_yaml, reference_default_path
from spinlin.model.rotations import quat_from_axis_angle, quat_to_rotmat
from spinlin.sim.controllers import MNVController
from spinlin.sim.controllers.mnv_reference import ReferenceMNV, SampleSchedule
from spinlin.sim.reference_run import build_reference_run, run_reference

G = 9.81


@pytest.fixture(scope="module")
def default_dict():
    with open(reference_default_path()) as fh:
        return yaml.safe_load(fh)


def variant(base: dict, **changes) -> ReferenceYaml:
    d = copy.deepcopy(base)
    d.update(changes)
    return ReferenceYaml.from_mapping(d, source="variant.yaml")


def compare_with_csv(res, ref):
    """max |d| of m, omega, alpha, beta, rotor speed against the CSV rows the run covers."""
    sel = slice(None, None, 10)  # 1 ms rows of the CSV, 1e-4 s records
    n = len(res.t[sel])
    assert np.abs(res.t[sel] - ref[:n, 0]).max() < 1e-12
    app = res.applied[0]
    return (np.abs(res.m()[0][sel] - ref[:n, 1:4]).max(), np.abs(res.rates[0, sel] - ref[:n, 4:7]).max(),
            np.abs(app[sel, 0] - ref[:n, 7]).max(), np.abs(np.angle(np.exp(1j * (app[sel, 1] - ref[:n, 8])))).max(),
            np.abs(app[9::10, 2][:n - 1] - ref[1:n, 9]).max())


# ------------------------------------------------------------------------------- cross-validation
@pytest.mark.parametrize("T", [0.3, pytest.param(4.0, marks=pytest.mark.slow)])
def test_shipped_default_reproduces_reference_csv(T):
    """SPEC §7 / shared/reference/README.md: default.yaml at DT = 1e-4 s, 4 s, no noise gives the CSV.
    The CSV has 9 significant digits (rounding 5e-10 in m, 5e-8 rad/s in omega).  Observed over 0-4 s:
    |dm| = 5.0e-10, |dw| = 5.0e-8 rad/s, alpha 4.2e-10, beta 1.2e-8, rotor speed 3.7e-6 rad/s (CSV
    rounding 5e-6; row k holds the command of plant step 10k - 1); the same over the fast test's 0.3 s.
    Asserted with the bounds of tests/test_simulation.py::test_reference_code_reproduces_csv."""
    cfg = load_reference_yaml(reference_default_path())
    assert (cfg.n_samples, cfg.dt, cfg.duration) == (40001, 1e-4, 4.0)  # arange(0, 4 + 1e-4, 1e-4)
    res, run_ = run_reference(cfg, stop_after=T)
    assert int(res.status[0]) == 0 and res.t[-1] == pytest.approx(T, abs=1e-12)
    dm, dw, da, db, dr = compare_with_csv(res, load_reference_csv())
    assert dm <= 2e-9, dm
    assert dw <= 2e-7, dw
    assert da <= 1e-8 and db <= 1e-7 and dr <= 2e-5, (da, db, dr)


def test_default_vehicle_and_initial_state(default_dict):
    """The file's three bodies -> the catalogue bernardes2023 (built from Bernardes2023 Table 1 constants, SPEC §2.1)
    with the reference-code gyro; SPEC §7 item 5 initial state: q0 = 45 deg about y, omega0 = (0, 0, 0.3 0.02
    Omega_h) = (0, 0, 5.30405) rad/s, at rest; the CoM Delta_m/m = 0.068374 m below the joint along body z."""
    cfg = ReferenceYaml.from_mapping(default_dict)
    v, b = cfg.vehicle(), bernardes2023().replace(gyro="reference-code")
    for f in ("mass", "inertia", "r_P", "n_P", "I_Pd", "I_Pz", "k_f", "kappa", "K_d", "alpha_max",
              "rotor_speed_band", "body_origin_z", "f_min", "f_max"):
        np.testing.assert_allclose(getattr(v, f), getattr(b, f), rtol=1e-14, atol=0, err_msg=f)
    assert (v.kind, v.gyro, v.thrust_speed, v.drag_model) == ("swashplateless", "reference-code", "relative", "norm")
    x0 = cfg.initial_state(v)
    np.testing.assert_allclose(x0[6:10], quat_from_axis_angle([0.0, 1.0, 0.0], math.radians(45.0)), atol=1e-15)
    Oh = math.sqrt(0.417422 * G / 5.24e-6)  # m = 0.210018 + 0.200685 + 0.006719
    np.testing.assert_allclose(x0[10:13], [0.0, 0.0, 0.3 * 0.02 * Oh], rtol=1e-12)
    assert x0[12] == pytest.approx(5.30405206, abs=1e-8)
    lever = (0.200685 * 0.145 - 0.006719 * 0.083) / 0.417422  # Bernardes2023 (18): Delta_m / m
    np.testing.assert_allclose(x0[0:3], -quat_to_rotmat(x0[6:10]) @ [0, 0, lever], atol=1e-15)
    assert np.all(x0[3:6] == 0.0) and x0[13] == pytest.approx(0.417422 * G)


# ------------------------------------------------------------------------------- controller
def test_reference_mnv_defaults_are_the_coded_law(bern, rng):
    """ReferenceMNV with the file's default gains = MNVController(reference_code=True) (SPEC §7 item 4);
    order n = thesis kappa n - 1 (BernardesThesis (8.30)) for every sign of m . m_bar.  Independent code:
    MNVController; observed differences <= 4e-13 (relative)."""
    n = 64
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w = rng.normal(0.0, 3.0, (n, 3))
    y = np.zeros((n, 14))
    y[:, 6:10], y[:, 10:13] = q, w
    a, c = ReferenceMNV(bern), MNVController(bern, reference_code=True, period=1e-4)
    ua, _ = a.command(0.0, y, a.initial_state(n))
    uc, _ = c.command(0.0, y, c.initial_state(n))
    np.testing.assert_allclose(ua, uc, rtol=1e-12, atol=1e-12)
    goal = goal_mnv(rng.uniform(-np.pi, np.pi), math.radians(170.0))
    m = middle_normal_vector(q)
    assert np.any(m @ goal < -0.1) and np.any(m @ goal > 0.1)  # both signs of D1
    for order in (1, 2, 3):
        wr = ReferenceMNV(bern, order=order).desired_rates(q, w, goal)
        th = MNVController(bern, kappa=order - 1, P=bern.mass * G).desired_rates(q, goal)
        np.testing.assert_allclose(wr[:, :2], th[:, :2], rtol=1e-12, atol=1e-12)  # z: the code's w_spin


def test_reference_mnv_pid_and_window_as_coded(bern, rng):
    """Monospinner.control: dw_der = (dw - dw_prev)/DT with dw_prev = 0 before the first step (Kd kick),
    dw_int = sum dw DT, tau = Kp dw + Kd der + Ki int, f_c = tau x e_z / hp; window w > 1 averages f_c with
    the w - 1 previous *filtered* commands (the first being 0).  Worked by hand from the rate errors."""
    n, dt = 3, 1e-3
    y = np.zeros((n, 14))
    y[:, 6] = 1.0  # upright: m = m_bar = e_z, so w_r = w_spin e_z and dw = (-p, -q, 0) in x, y
    c = ReferenceMNV(bern, K_p=0.3, K_d=0.02, K_i=5.0, window=3, period=dt, h_P=0.1)
    st = c.initial_state(n)
    f_hist, dws = [np.zeros((n, 3))], []
    for k in range(4):
        w = rng.normal(0.0, 1.0, (n, 3))
        y[:, 10:13] = w
        _, st = c.command(k * dt, y, st)
        dw = np.column_stack([-w[:, 0], -w[:, 1], np.zeros(n)])
        dws.append(dw)
        der = (dw - (dws[-2] if k else 0.0)) / dt
        tau = 0.3 * dw + 0.02 * der + 5.0 * dt * sum(dws)
        f_raw = np.column_stack([tau[:, 1], -tau[:, 0], np.zeros(n)]) / 0.1  # tau x e_z / h_P
        f = (sum(f_hist[-2:]) + f_raw) / (len(f_hist[-2:]) + 1)  # mean of <= 3 entries
        f_hist.append(f)
        np.testing.assert_allclose(st["history"][:, -1], f, rtol=1e-12, atol=1e-12)
    assert st["history"].shape == (n, 2, 3)


def test_reference_mnv_tilt_limits(bern):
    """Monospinner.motor_model: alpha = acos(f_z/|f|) of f = f_c + m g e_z; below alpha_lim[0] it is set to 0 (not
    to the minimum), above alpha_lim[1] to the maximum; rotor speed sqrt(|f|/k_f) = Omega_h / sqrt(cos alpha_raw)
    clipped to [0.8, 1.2] Omega_h.  Upright, m = m_bar: f_c = K_p (-q, p, 0)/h_P, so a body rate p sets
    tan(alpha_raw) = K_p |p| / (h_P m g)."""
    mg, Kp, h = bern.mass * G, 0.5, 0.1
    raw = np.radians([2.0, 20.0, 40.0, 60.0])
    y = np.zeros((4, 14))
    y[:, 6] = 1.0
    y[:, 10] = np.tan(raw) * h * mg / Kp  # p [rad/s]
    c = ReferenceMNV(bern, K_p=Kp, h_P=h, alpha_lim=(math.radians(5.0), math.radians(30.0)))
    u, st = c.command(0.0, y, c.initial_state(4))
    np.testing.assert_allclose(u[:, 0], np.radians([0.0, 20.0, 30.0, 30.0]), atol=1e-12)
    np.testing.assert_allclose(u[:, 1], np.pi / 2, atol=1e-12)  # f_c along +y for p > 0
    Oh = math.sqrt(mg / bern.k_f)
    np.testing.assert_allclose(u[:, 2], Oh * np.minimum(1 / np.sqrt(np.cos(raw)), 1.2), rtol=1e-12)
    assert st["saturated"].tolist() == [True, False, True, True]


def test_goal_schedule_of_sim1_lists(default_dict):
    """sim1.yaml's 11 goals over N = 7501 samples (DT 2 ms, 15 s): numpy.array_split gives 10 parts of 682 and
    one of 681 (7501 = 11 x 681 + 10), so goal j starts at sample 682 j; n_d(alpha, beta) with alpha the tilt is
    Bernardes2023 (93)-(94)'s goal_mnv(theta_1 = beta, theta_2 = alpha)."""
    alpha = [0, 45, 45, 45, 45, 45, 45, 45, 45, 0, 0]
    beta = [0, 90, 90, 180, 180, 270, 270, 0, 0, 0, 0]
    cfg = variant(default_dict, DT=0.002, tmax=15, alpha_deg=alpha, beta_deg=beta)
    assert cfg.n_samples == 7501
    np.testing.assert_array_equal(cfg.goal_starts(), 682 * np.arange(11))
    run_ = build_reference_run(cfg, noise=False)
    sched = run_.controller.m_bar
    np.testing.assert_allclose(sched.m_bar, goal_mnv(np.radians(beta), np.radians(alpha)), atol=1e-15)
    assert [sched.index(k * 0.002) for k in (0, 681, 682, 1363, 1364, 6820, 7500)] == [0, 0, 1, 1, 2, 10, 10]
    assert isinstance(sched, SampleSchedule)


def test_scheduled_goals_are_tracked(default_dict):
    """Short sim1-like run (DT 2 ms, tmax 4 s, 4 goals of 1 s, tilt limit 10 deg as sim1): before each switch
    m is near that goal (observed |m - m_bar_j| = 0, 0.052, 0.067, 0.046) and far from the previous one
    (observed 0.34, 0.48, 0.35; |m_bar_1 - m_bar_0| = 2 sin(11.25 deg) = 0.39); status completed."""
    cfg = variant(default_dict, DT=0.002, tmax=4, alpha_deg=[0, 45, 45, 0], beta_deg=[0, 90, 180, 0],
                  init_orientation_zyz_deg=[0, 0, 0], alpha_lim_deg=[0, 10])
    res, run_ = run_reference(cfg)
    assert int(res.status[0]) == 0
    sched, m = run_.controller.m_bar, res.m()[0]
    ends = list(sched.starts[1:] - 1) + [len(res.t) - 1]
    errs = [np.linalg.norm(m[e] - sched.m_bar[j]) for j, e in enumerate(ends)]
    prev = [np.linalg.norm(m[e] - sched.m_bar[j - 1]) for j, e in enumerate(ends) if j]
    assert errs[0] < 1e-12 and max(errs) < 0.1, errs
    assert all(e < 0.3 * p for e, p in zip(errs[1:], prev)), (errs, prev)
    assert np.linalg.norm(sched.m_bar[1] - sched.m_bar[0]) == pytest.approx(2 * math.sin(math.radians(11.25)))


# ------------------------------------------------------------------------------- run length and noise
def test_nmin_rule_and_impulse_timing(default_dict):
    """Monospinner.set_parameters: tmax 0.5 s at DT 2 ms is 251 samples < Nmin = 400, so N = 400 samples of
    dt = 0.5/400 = 1.25e-3 s (the run ends at 0.49875 s).  Impulses at linspace(0, 399, 3).astype(int) = 0, 199,
    399; the step into sample k uses entry k, so plant steps 198 and 398 carry them and the one at 0 is lost.
    A one-step torque tau changes the body rate by exactly dt J^-1 tau (explicit Euler, J = I_B +
    diag(I_Pd, I_Pd, I_Pz) at alpha = 0, Bernardes2023 (44)); a force f at the joint adds the torque
    (Delta_m/m) e_z x f about the CoM."""
    base = dict(DT=0.002, tmax=0.5, Nmin=400, init_orientation_zyz_deg=[0, 0, 0], number_impulses=3)
    cfg = variant(default_dict, noise_impulses=[0.05, 0.0], **base)
    assert (cfg.n_samples, cfg.dt, cfg.duration) == (400, 1.25e-3, pytest.approx(0.49875, abs=1e-15))
    assert any("Nmin = 400 applies" in s for s in cfg.notes())
    clean, _ = run_reference(cfg, noise=False)
    noisy, run_ = run_reference(cfg, seed=7)
    assert run_.disturbances.impulse_steps == (198, 398)
    tq = run_.disturbances.impulse_torques
    assert np.all(np.abs(tq[:, :2]) <= 0.05) and np.all(tq[:, 2] == 0.0) and np.all(tq != 0.0, axis=0)[:2].all()
    dw = noisy.rates[0] - clean.rates[0]
    assert np.all(dw[:199] == 0.0)
    v = run_.vehicle
    J = v.inertia + np.diag([v.I_Pd, v.I_Pd, v.I_Pz])
    np.testing.assert_allclose(dw[199], 1.25e-3 * np.linalg.solve(J, tq[0]), rtol=1e-9, atol=1e-15)
    cfg_f = variant(default_dict, noise_impulses=[0.0, 0.5], **base)
    noisy_f, run_f = run_reference(cfg_f, seed=7)
    f = run_f.disturbances.impulse_forces[0]
    lever = v.body_origin_z
    np.testing.assert_allclose(noisy_f.rates[0, 199] - clean.rates[0, 199],
                               1.25e-3 * np.linalg.solve(J, lever * np.cross([0, 0, 1.0], f)), rtol=1e-9, atol=1e-15)
    R = quat_to_rotmat(clean.quaternion[0, 199])  # Euler on v^B (Bernardes2023 (86)): dv^B = dt f/m, then in E
    np.testing.assert_allclose(noisy_f.velocity[0, 199] - clean.velocity[0, 199], 1.25e-3 * R @ f / v.mass,
                               rtol=1e-9, atol=1e-15)


def test_noise_is_seeded_and_switchable(default_dict):
    """Same seed -> identical records; another seed or --no-noise -> different ones (noise_random on)."""
    cfg = variant(default_dict, DT=0.002, tmax=0.2, Nmin=None, noise_random=[0.005, 0.005],
                  noise_measures=[0.01, 0.001])
    a, _ = run_reference(cfg, seed=3)
    b, _ = run_reference(cfg, seed=3)
    c, _ = run_reference(cfg, seed=4)
    d, run_d = run_reference(cfg, seed=3, noise=False)
    np.testing.assert_array_equal(a.x, b.x)
    assert np.abs(a.x - c.x).max() > 1e-6 and np.abs(a.x - d.x).max() > 1e-6
    assert not run_d.sensor.noisy and not run_d.disturbances.active


def test_noise_distributions(rng):
    """The simulator's draws: rates + a (2U - 1) per axis (uniform, variance a^2/3); q + b u normalised with u a
    random unit quaternion, so the measured attitude is within asin(b) of the true one and reaches it (a Gaussian
    or a per-component box of size b would exceed it); per-step torque a (2U - 1) on x, y only; a body force f at
    the joint adds lever e_z x f = lever (-f_y, f_x, 0) about the CoM, and R(q) f in E."""
    n = 20000
    x = np.zeros((n, 14))
    x[:, 6] = 1.0
    y = ReferenceSensor(rate_bound=0.2, quaternion_noise=0.1).measure(x, 0.0, rng)
    e = y[:, 10:13]
    assert np.abs(e).max() <= 0.2 and np.abs(e).max() > 0.199
    np.testing.assert_allclose(e.var(axis=0), 0.2**2 / 3, rtol=0.05)  # uniform: a^2/3 (5 % ~ 6 sigma at n = 2e4)
    ang = np.arccos(np.clip(y[:, 6], -1, 1))  # angle between q = 1 and the measured unit quaternion
    assert np.allclose(np.linalg.norm(y[:, 6:10], axis=1), 1.0, atol=1e-15)
    assert ang.max() <= math.asin(0.1) + 1e-12 and ang.max() > 0.98 * math.asin(0.1)
    d = ReferenceDisturbances(torque_bound=0.09)
    tau, force = d.sample(0, 1, n, 1e-3, rng, [])
    assert np.all(tau[..., 2] == 0.0) and np.abs(tau).max() <= 0.09 and np.all(force == 0.0)
    np.testing.assert_allclose(tau[0, :, :2].var(axis=0), 0.09**2 / 3, rtol=0.05)
    d = ReferenceDisturbances(force_bound=0.5, lever=0.07)
    tau, force = d.sample(0, 1, 4, 1e-3, rng, [])
    np.testing.assert_allclose(tau[0], 0.07 * np.cross([0, 0, 1.0], force[0]), atol=1e-16)
    q = quat_from_axis_angle([1.0, 2.0, 3.0], 0.7)
    xs = np.zeros((4, 14))
    xs[:, 6:10] = q
    np.testing.assert_allclose(d.inertial_forces(force, xs)[0], force[0] @ quat_to_rotmat(q).T, atol=1e-15)
    with pytest.raises(InputError, match="one plant step per backend call"):
        d.inertial_forces(np.zeros((2, 4, 3)), xs)


# ------------------------------------------------------------------------------- validation
@pytest.mark.parametrize("changes,needle", [
    ({"Kpp": 0.5}, "'Kpp' = 0.5: unknown key; did you mean 'Kp'?"),
    ({"Kp": "abc"}, "'Kp' = 'abc': must be a real number"),
    ({"DT": "1e-4"}, "write 1.0e-4"),
    ({"Kp": True}, "'Kp' = True: must be a real number"),
    ({"P": [1.0, 1.0]}, "'P' = [1.0, 1.0]: must be a list of 3 numbers"),
    ({"alpha_deg": [0, 45], "beta_deg": [0]}, "'beta_deg' = [0.0]: must have as many entries as alpha_deg (2)"),
    ({"g": 9.8}, "'g' = 9.8: must be 9.81"),
    ({"order": 0}, "'order' = 0: must be an integer >= 1"),
    ({"order": 1.5}, "'order' = 1.5: must be an integer >= 1"),
    ({"mb": -0.2}, "'mb' = -0.2: must be > 0 kg"),
    ({"Nmax": "many"}, "'Nmax' = 'many': must be an integer >= 1 or null"),
    ({"drift_flip": 1}, "'drift_flip' = 1: must be true or false"),
    ({"noise_random": [0.1, -0.1]}, "'noise_random' = -0.1: entry 1: must be >= 0"),
    ({"alpha_deg": []}, "'alpha_deg' = []: must be a number or a non-empty list"),
    ({"Kp": float("nan")}, "'Kp' = nan: must be finite"),
    ({"init_orientation_zyz_deg": [0, 180, 0]}, "starts upside down"),
    ({"Nmin": None, "Nmax": 1}, "gives 1 sample(s) with DT = 0.0001 s (Nmin/Nmax included)"),
])
def test_bad_values_name_the_key(default_dict, changes, needle):
    with pytest.raises(InputError) as exc:
        variant(default_dict, **changes)
    assert str(exc.value).startswith("reference YAML field ") and needle in str(exc.value), str(exc.value)


def test_missing_key_and_not_a_mapping(default_dict, tmp_path):
    d = dict(default_dict)
    del d["order"]
    with pytest.raises(InputError, match=r"'order' = 'missing': is required: the simulator reads parameters\['order'\]"):
        ReferenceYaml.from_mapping(d)
    d = dict(default_dict)
    del d["spin_percentage"], d["Jringx"]  # keys the simulator never reads are optional
    assert ReferenceYaml.from_mapping(d).spin_percentage is None
    p = tmp_path / "list.yaml"
    p.write_text("- 1\n- 2\n")
    with pytest.raises(InputError, match="must hold a YAML mapping"):
        load_reference_yaml(p)
    p.write_text("a: [1,\n")
    with pytest.raises(InputError, match="is not valid YAML: .* at line 2"):
        load_reference_yaml(p)
    with pytest.raises(InputError, match="alpha_lim_deg.*max must be in \\(0, 90\\) deg"):
        variant(default_dict, alpha_lim_deg=[0, 95]).vehicle()
    with pytest.raises(InputError, match="rotvel_diff_lim.*lo < 1 < hi"):
        variant(default_dict, rotvel_diff_lim=[1.0, 1.0]).vehicle()


def test_spin_percentage_is_not_read(default_dict):
    """Monospinner.set_parameters hard-codes init_spin_percentage = 0.3 (sim2.yaml's spin_percentage: 0.0 is
    ignored): omega0_z = 0.3 angvelz_ratio Omega_h = 5.30405 rad/s either way, and a note says so."""
    cfg = variant(default_dict, spin_percentage=0.0)
    assert cfg.initial_state(cfg.vehicle())[12] == pytest.approx(5.30405206, abs=1e-8)
    assert any("spin_percentage = 0 is not read" in s for s in cfg.notes())


# ------------------------------------------------------------------------------- command line
def test_cli_reference_yaml_reproduces_csv(capsys, tmp_path):
    """``spinlin simulate --reference-yaml`` on the shipped file: the CSV over 0.1 s (--duration shortens)."""
    npz = tmp_path / "r.npz"
    code, out, err = run(capsys, "simulate", "--reference-yaml", str(reference_default_path()), "--duration", "0.1",
                         "--out", str(npz), "--json")
    assert code == 0 and err == "", err
    d = json.loads(out)
    assert (d["dt"], d["integrator"], d["gyro"], d["kappa"], d["order"], d["noise"], d["n_goals"], d["status"]) == \
        (1e-4, "euler-body", "reference-code", 0, 1, False, 1, "completed")
    assert (d["duration"], d["file_duration"], d["n_records"]) == (0.1, 4.0, 1001)
    ref = load_reference_csv()
    with np.load(npz) as z:
        t, x = z["t"], z["x"][0]
    np.testing.assert_allclose(t[::10], ref[:101, 0], atol=1e-12)
    assert np.abs(middle_normal_vector(x[::10, 6:10]) - ref[:101, 1:4]).max() < 2e-9
    code, out, err = run(capsys, "simulate", "--reference-yaml", str(reference_default_path()), "--duration", "0.01")
    assert code == 0 and "reference simulator file" in out and "no noise" in out


def test_cli_default_runs_the_whole_file(capsys, tmp_path, default_dict):
    """Without --duration the run is the file's (N - 1) DT (here tmax = 0.02 s, Nmin null: 201 samples);
    --seed seeds the file's noise; the same seed gives the same JSON."""
    f = tmp_path / "short.yaml"
    f.write_text(yaml.safe_dump({**default_dict, "tmax": 0.02, "Nmin": None, "noise_random": [0.01, 0.01]}))
    code, out, err = run(capsys, "simulate", "--reference-yaml", str(f), "--seed", "5", "--json")
    assert code == 0 and err == "", err
    d = json.loads(out)
    assert (d["duration"], d["file_duration"], d["n_records"], d["noise"], d["seed"]) == (0.02, 0.02, 201, True, 5)
    assert json.loads(run(capsys, "simulate", "--reference-yaml", str(f), "--seed", "5", "--json")[1]) == d
    code, out, _ = run(capsys, "simulate", "--reference-yaml", str(f), "--seed", "5")
    assert code == 0 and "noise on (seed 5)" in out


@pytest.mark.parametrize("argv,needle", [
    (["bernardes2023", "--reference-yaml", "F"], "VEHICLE cannot be combined with --reference-yaml"),
    (["--reference-yaml", "F", "--controller", "mnv"], "--controller cannot be combined"),
    (["--reference-yaml", "F", "--noise"], "--noise cannot be combined"),
    (["--reference-yaml", "F", "--dt", "0.001"], "--dt cannot be combined"),
    (["--reference-yaml", "F", "--duration", "5"], "--duration = 5.0: must be between one step (0.0001 s)"),
    (["--reference-yaml", "nosuch.yaml"], "cannot read it"),
    (["--reference-yaml", "BAD"], "'Kpp' = 0.5: unknown key"),
    (["bernardes2023", "--controller", "mnv", "--no-noise"], "--no-noise applies to --reference-yaml only"),
    ([], "simulate needs VEHICLE"),
])
def test_cli_bad_input_exit_2(capsys, tmp_path, default_dict, argv, needle):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**default_dict, "Kpp": 0.5}))
    good = str(reference_default_path())
    argv = [good if a == "F" else str(bad) if a == "BAD" else str(tmp_path / a) if a == "nosuch.yaml" else a
            for a in argv]
    code, out, err = run(capsys, "simulate", *argv)
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1 and lines[0].startswith("spinlin: error: "), err
    assert needle in lines[0] and "Traceback" not in err, lines[0]


def test_help_mentions_reference_yaml(capsys):
    code, out, _ = run(capsys, "simulate", "--help")
    assert code == 0 and "--reference-yaml" in out and "--no-noise" in out
