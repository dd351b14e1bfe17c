"""Benchmark: time per hover of :func:`spinlin.analysis.multicopter_hover.solve_multicopter_hover` (issue #13).

1. Single: every catalogue multicopter and every named rule (median CPU time of ``--repeats`` solves; a rule
   without a hover for a vehicle, e.g. ``symmetric`` with two adjacent propellers failed, is timed until it gives up).
2. Batched, min-power: ``--batch`` eccentric-CoM quadrotors (Mueller2016 Sec. 6 factory, ``rho`` drawn uniformly in
   [0, 1.2] m from ``--seed``) solved in a loop and in a process pool of ``--workers`` workers
   (``concurrent.futures``; wall time, since the work runs in other processes).
3. Batched, symmetric: ``--batch`` quadspinners with +-1 % uniform draws of mass, inertia diagonal, K_d, kappa_f and
   kappa_tau, solved in a loop and by a vectorised Newton over the batch (below), checked to agree with the loop to
   1e-10 (relative, speeds and rates).

Prints the ratios measured in this run (the machine is shared: compare within one run only).  No timing is asserted
anywhere in the tests.

    python analyses/bench_multicopter_hover.py [--repeats 5] [--batch 64] [--workers 2] [--seed 13]
"""

from __future__ import annotations

import dataclasses
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from spinlin.analysis.multicopter_hover import RULES, solve_multicopter_hover
from spinlin.errors import NoHoverSolution
from spinlin.model.multicopter_catalogue import MULTICOPTER_CATALOGUE, eccentric_quadrotor, quadspinner
from spinlin.model.vehicle import GRAVITY
from spinlin.report.tables import OneLineParser
from spinlin.report.text import text_table


def parse_args(argv=None):
    """Options (``--repeats``, ``--batch``, ``--workers``, ``--seed``); bad input: one line on stderr, exit 2."""
    p = OneLineParser(prog="bench_multicopter_hover", description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5, help="solves per vehicle and rule (median)")
    p.add_argument("--batch", type=int, default=64, help="vehicles per batch")
    p.add_argument("--workers", type=int, default=2, help="processes of the pool")
    p.add_argument("--seed", type=int, default=13, help="seed of the batch draws (numpy SeedSequence)")
    a = p.parse_args(argv)
    for k in ("repeats", "batch", "workers"):
        if getattr(a, k) < 1:
            p.error(f"--{k} must be >= 1")
    if a.seed < 0:
        p.error("--seed must be >= 0")
    return a


def _cpu(fn, *args):
    t0 = time.process_time()
    out = fn(*args)
    return time.process_time() - t0, out


def single_table(repeats: int) -> list[list]:
    """Rows (vehicle, rule, median CPU per solve [ms], outcome)."""
    rows = []
    solve_multicopter_hover(MULTICOPTER_CATALOGUE["quadrotor"]())  # warm-up (first-call imports and caches)
    for name, factory in MULTICOPTER_CATALOGUE.items():
        v = factory()
        for rule in RULES:
            ts, outcome = [], "hover"
            for _ in range(repeats):
                t0 = time.process_time()
                try:
                    solve_multicopter_hover(v, rule)
                except NoHoverSolution:
                    outcome = "no hover"
                ts.append(time.process_time() - t0)
            rows.append([name, rule, 1e3 * statistics.median(ts), outcome])
    return rows


def _solve_eccentric(rho: float) -> tuple[np.ndarray, np.ndarray]:
    h = solve_multicopter_hover(eccentric_quadrotor(float(rho)))
    return h.rotor_speeds, h.omega_B


def batch_pool(rhos: np.ndarray, workers: int) -> dict:
    """Loop vs process pool over the eccentric batch (min-power); wall and CPU times [s]."""
    w0, c0 = time.perf_counter(), time.process_time()
    loop = [_solve_eccentric(r) for r in rhos]
    w1, c1 = time.perf_counter(), time.process_time()
    with ProcessPoolExecutor(max_workers=workers) as ex:
        pooled = list(ex.map(_solve_eccentric, rhos, chunksize=max(1, len(rhos) // (4 * workers))))
    w2 = time.perf_counter()
    same = all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(loop, pooled))
    return {"loop_wall": w1 - w0, "loop_cpu": c1 - c0, "pool_wall": w2 - w1, "identical": same}


def perturbed_spinners(k: int, seed: int) -> list:
    """``k`` quadspinners with +-1 % uniform draws (mass, inertia diagonal, K_d, kappa_f, kappa_tau)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    base = quadspinner()
    out = []
    for _ in range(k):
        d = rng.uniform(-0.01, 0.01, 9)
        props = tuple(dataclasses.replace(p, kappa_f=p.kappa_f * (1 + d[7]), kappa_tau=p.kappa_tau * (1 + d[8]))
                      for p in base.propellers)
        out.append(base.replace(mass=base.mass * (1 + d[0]), inertia=np.diag(np.diag(base.inertia) * (1 + d[1:4])),
                                K_d=np.diag(base.K_d) * (1 + d[4:7]), propellers=props))
    return out


def _stack(vs: list) -> dict:
    """Batch arrays of the working propellers: (K, N) and (K, N, 3), (K, 3, 3)."""
    g = lambda k: np.array([[float(getattr(p, k)) for p in v.propellers if not p.failed] for v in vs])  # noqa: E731
    pos = np.array([[p.position for p in v.propellers if not p.failed] for v in vs])
    return {"spin": g("spin"), "kf": g("kappa_f"), "kt": g("kappa_tau"), "IP": g("I_P"), "mg": np.array([v.weight for v in vs]),
            "arm": np.stack([pos[..., 1], -pos[..., 0], np.zeros(pos.shape[:2])], axis=-1),
            "I": np.array([v.inertia for v in vs]), "K": np.array([np.asarray(v.K_d) for v in vs])}


def _residual(P: dict, y: np.ndarray) -> np.ndarray:
    """(15) and (17) for equal speeds ``x`` and rates ``w``, ``y = (x, p, q, r)`` of shape (K, 4) (complex-safe):
    the same equations as ``multicopter_hover._Problem.equations``, written with a batch axis on the parameters."""
    x, w = y[:, :1], y[:, 1:]
    s = x + P["spin"] * w[:, 2:3]
    f = P["kf"] * s * np.sqrt(s * s)
    wn = np.sqrt(np.sum(w * w, axis=-1))
    c0 = (np.sum(f, axis=-1) * np.sqrt(w[:, 2] ** 2) / wn - P["mg"]) / P["mg"]
    L = np.einsum("kij,kj->ki", P["I"], w)
    L[:, 2] = L[:, 2] + np.sum(P["IP"] * P["spin"] * s, axis=-1)
    M = np.einsum("kn,kni->ki", f, P["arm"]) - wn[:, None] * np.einsum("kij,kj->ki", P["K"], w) - np.cross(w, L)
    M[:, 2] = M[:, 2] + np.sum(-P["spin"] * (P["kt"] / P["kf"]) * f, axis=-1)
    return np.concatenate([c0[:, None], M / (P["mg"][:, None] * 0.17)], axis=-1)


def vectorised_symmetric(vs: list, tol: float = 1e-14, maxiter: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """Newton over the batch for the ``symmetric`` rule (square: 4 unknowns, 4 equations per member).

    Hand-written because scipy's root finders take one system at a time; the Jacobian is a complex-step one
    (4 batched residual calls), the steps ``numpy.linalg.solve`` of the stacked 4x4 systems.  Start: the
    drag-balance spin about z_B with equal shares (the solver's first start).

    Returns
    -------
    (rotor_speeds (K, N) [rad/s] in the intended sense, omega_B (K, 3) [rad/s])
    """
    P = _stack(vs)
    kz, kap = P["K"][:, 2, 2], np.mean(P["kt"] / P["kf"], axis=-1)
    y = np.zeros((len(vs), 4))
    y[:, 0] = np.sqrt(P["mg"] / np.sum(P["kf"], axis=-1))
    y[:, 3] = np.sqrt(kap * P["mg"] / kz)
    scale = y[:, [0, 0, 3, 3]].copy()  # unknowns scaled like the solver's (x/X, omega/W)
    y = y / scale
    h = 1e-30
    for _ in range(maxiter):
        c = _residual(P, y * scale)
        if np.max(np.abs(c)) < tol:
            break
        J = np.stack([(_residual(P, (y + 1j * h * e) * scale).imag / h) for e in np.eye(4)], axis=-1)
        y = y - np.linalg.solve(J, c[..., None])[..., 0]
    y = y * scale
    return np.repeat(y[:, :1], P["spin"].shape[1], axis=1), y[:, 1:]


def main(argv=None) -> int:
    """Run the benchmark and print its tables; returns the exit status."""
    try:
        a = parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 2
    rows = single_table(a.repeats)
    print(f"1. single hover, median CPU of {a.repeats} solves (default n_starts = 8, seed 0), g = {GRAVITY}:")
    print(text_table(["vehicle", "rule", "CPU per hover [ms]", "outcome"], rows, floatfmt=".4g"))
    ss = np.random.SeedSequence(a.seed).spawn(2)
    rhos = np.random.default_rng(ss[0]).uniform(0.0, 1.2, a.batch)
    b = batch_pool(rhos, a.workers)
    print(f"\n2. batch of {a.batch} eccentric quadrotors (rho ~ U[0, 1.2] m), min-power:")
    print(text_table(["method", "wall [s]", "per hover [ms]", "speed-up vs loop"],
                     [["loop", b["loop_wall"], 1e3 * b["loop_wall"] / a.batch, 1.0],
                      [f"process pool, {a.workers} workers", b["pool_wall"], 1e3 * b["pool_wall"] / a.batch,
                       b["loop_wall"] / b["pool_wall"]]], floatfmt=".4g"))
    print(f"   loop CPU {b['loop_cpu']:.3g} s; pool results identical to the loop: {b['identical']}")
    vs = perturbed_spinners(a.batch, int(ss[1].generate_state(1)[0]))
    t_loop, hs = _cpu(lambda: [solve_multicopter_hover(v, "symmetric") for v in vs])
    t_vec, (sp, w) = _cpu(vectorised_symmetric, vs)
    reps = max(1, a.repeats)
    t_vec = min([t_vec] + [_cpu(vectorised_symmetric, vs)[0] for _ in range(reps - 1)])
    ref_sp = np.array([h.rotor_speeds for h in hs])
    ref_w = np.array([h.omega_B for h in hs])
    err = max(float(np.max(np.abs(sp - ref_sp) / np.abs(ref_sp))),
              float(np.max(np.linalg.norm(w - ref_w, axis=-1) / np.linalg.norm(ref_w, axis=-1))))
    print(f"\n3. batch of {a.batch} quadspinners (+-1 % parameter draws), symmetric rule:")
    print(text_table(["method", "CPU [s]", "per hover [ms]", "speed-up vs loop"],
                     [["loop (solve_multicopter_hover)", t_loop, 1e3 * t_loop / a.batch, 1.0],
                      [f"vectorised Newton (best of {reps})", t_vec, 1e3 * t_vec / a.batch, t_loop / t_vec]],
                     floatfmt=".4g"))
    print(f"   largest relative difference to the loop (speeds, |omega|): {err:.2g} "
          f"({'agrees' if err <= 1e-10 else 'DOES NOT agree'} to 1e-10)")
    return 0 if err <= 1e-10 else 1


if __name__ == "__main__":
    sys.exit(main())
