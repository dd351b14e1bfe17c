"""Tests of the sweep runner (:mod:`spinlin.studies.sweep`).

* bit-identical tables for the serial, process-pool (2 workers, two chunk sizes) and dask
  (``LocalCluster`` on loopback, 2 worker processes) executors;
* per-point seeds depend only on (sweep seed, index): not on the executor, the worker
  count, the evaluation order or on which other points are evaluated;
* crash safety: a sweep killed with ``SIGKILL`` at a random (seeded) moment leaves only
  complete record files (checked continuously while it runs), and the resumed table is
  byte-identical to an uninterrupted run; the orphaned workers exit;
* manifest mismatch on resume -> ``ValueError`` naming the field; failed points recorded;
  lossless float encoding (nan, inf, -0.0, subnormals); progress bar and ``quiet``.

The point functions used by worker processes are top-level functions of this module
(imported by reference in the workers).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from spinlin.studies import sweep as sw
from spinlin.studies import sweep_studies
from spinlin.studies.sweep import Sweep, grid_points, run_sweep
from spinlin.studies.sweep_executors import DaskExecutor, ProcessExecutor, SerialExecutor
from spinlin.studies.sweep_records import decode, encode, load_results, point_rng, point_seed
from spinlin.studies.sweep_studies import montecarlo_point, saturation_point

TESTS_DIR = Path(__file__).resolve().parent


# ---------------------------------------------------------------------------- point functions
def draw_point(point: dict, rng: np.random.Generator) -> dict:
    """Cheap point: a few draws from the point's generator plus a function of the params."""
    if point.get("fail"):
        raise ZeroDivisionError(f"point {point['i']} fails on purpose")
    return {"u": rng.random(), "z": rng.standard_normal(3), "k": int(rng.integers(1 << 62)),
            "f": math.exp(point["i"] / 7.0) / 3.0, "nan": math.nan, "inf": -math.inf, "c": complex(1.5, -0.25)}


def sleepy_point(point: dict, rng: np.random.Generator) -> dict:
    """~20 ms per point (for the SIGKILL test)."""
    time.sleep(0.02)
    return {"u": rng.random(), "z": rng.standard_normal(2).tolist(), "q": point["i"] / 3.0}


def bad_return_point(point: dict, rng: np.random.Generator):
    if point["i"] == 0:
        return [1.0]  # not a dict
    if point["i"] == 1:
        return {"x": object()}  # not serialisable
    return {"x": 1.0}


def draw_points(n: int, fail=()) -> list[dict]:
    return [{"i": i, "fail": i in fail} for i in range(n)]


def table_bytes(out: Path) -> bytes:
    return (out / "results.json").read_bytes()


@pytest.fixture(scope="module")
def dask_cluster():
    """Two dask worker processes on loopback (a failure to start is a test failure)."""
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=2, processes=True, host="127.0.0.1", dashboard_address=None)
    try:
        yield cluster
    finally:
        cluster.close()


@pytest.fixture(scope="module")
def pool():
    with ProcessExecutor(2) as ex:
        yield ex


# ---------------------------------------------------------------------------- encoding
def test_encode_roundtrip_is_lossless():
    values = [0.1, 1 / 3, -0.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 1e22, 2.0**53 + 1,
              math.pi * 1e-300, np.float64(0.7), np.float32(0.1), math.nan, math.inf, -math.inf]
    obj = {"v": values, "arr": np.array([[1.0, np.nan], [np.inf, -2.5]]), "c": 1 + 2j, "n": np.int64(-3),
           "b": np.bool_(True), "t": (1, "a"), "none": None}
    text = json.dumps(encode(obj), allow_nan=False)
    back = decode(json.loads(text))
    for a, b in zip(values, back["v"]):
        a = float(a)
        assert (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b))
        assert type(b) is float
    np.testing.assert_array_equal(np.array(back["arr"]), obj["arr"])
    assert back["c"] == 1 + 2j and back["n"] == -3 and back["b"] is True and back["t"] == [1, "a"]
    assert back["none"] is None


@pytest.mark.parametrize("bad", [{1: 2.0}, {"__float__": "nan"}, {"x": object()}, {"x": {1, 2}}])
def test_encode_rejects(bad):
    with pytest.raises(TypeError):
        encode(bad)


# ---------------------------------------------------------------------------- seeds
def test_point_seed_is_spawn_child():
    children = np.random.SeedSequence(123).spawn(5)
    for i, child in enumerate(children):
        assert point_seed(123, i).generate_state(4).tolist() == child.generate_state(4).tolist()
    draws = [point_rng(123, i).random() for i in range(50)]
    assert len(set(draws)) == 50
    assert point_rng(124, 0).random() != draws[0]
    with pytest.raises(ValueError, match="seed"):
        point_rng(-1, 0)


def test_seeds_independent_of_order_and_subset(tmp_path):
    pts = draw_points(12)
    res = run_sweep(Sweep("draws", draw_point, pts, seed=99), tmp_path / "a", executor=SerialExecutor(), quiet=True)
    # each point evaluated alone, in reverse order, from (seed, index) only
    for i in reversed(range(12)):
        alone = decode(encode(draw_point(dict(pts[i]), point_rng(99, i))))
        assert res.records[i]["result"]["u"] == alone["u"]
        assert res.records[i]["result"]["z"] == alone["z"]
    # a partial run (every third point deleted, then resumed) gives the same table
    for i in range(0, 12, 3):
        (tmp_path / "a" / "points" / f"{i:06d}.json").unlink()
    before = table_bytes(tmp_path / "a")
    (tmp_path / "a" / "results.json").unlink()
    res2 = run_sweep(Sweep("draws", draw_point, pts, seed=99), tmp_path / "a", executor=SerialExecutor(),
                     resume=True, quiet=True)
    assert (res2.n_computed, res2.n_resumed) == (4, 8)
    assert table_bytes(tmp_path / "a") == before
    # same parameters at different indices draw different numbers
    assert len({r["result"]["u"] for r in res.records}) == 12


# ---------------------------------------------------------------------------- executors
def test_executors_bit_identical(tmp_path, pool, dask_cluster):
    pts = draw_points(10, fail=(3,))
    mc = [{"vehicle": "monospinner"}] * 3 + [{"vehicle": "bernardes2023", "analysis": "hover"}] * 2 \
        + [{"vehicle": "monospinner", "mass": -1.0}]  # invalid vehicle: failed point
    outs = {}
    for fn, points, tag in ((draw_point, pts, "draw"), (montecarlo_point, mc, "mc")):
        spec = Sweep(tag, fn, points, seed=2026)
        runs = {"serial": SerialExecutor(), "proc2": pool, "dask": DaskExecutor(dask_cluster.scheduler_address)}
        for name, ex in runs.items():
            run_sweep(spec, tmp_path / f"{tag}-{name}", executor=ex, quiet=True)
        pool.chunksize = 3
        try:
            run_sweep(spec, tmp_path / f"{tag}-proc2-chunk3", executor=pool, quiet=True)
        finally:
            pool.chunksize = None
        with DaskExecutor(dask_cluster.scheduler_address, chunksize=4) as dex:
            run_sweep(spec, tmp_path / f"{tag}-dask-chunk4", executor=dex, quiet=True)
        runs["dask"].close()
        ref = table_bytes(tmp_path / f"{tag}-serial")
        for name in ("proc2", "dask", "proc2-chunk3", "dask-chunk4"):
            assert table_bytes(tmp_path / f"{tag}-{name}") == ref, f"{tag}: {name} differs from serial"
        outs[tag] = load_results(tmp_path / f"{tag}-serial")
    draw = outs["draw"]
    assert draw.n_failed == 1 and draw.failed[0]["index"] == 3
    assert draw.failed[0]["error"]["type"] == "ZeroDivisionError"
    assert "fails on purpose" in draw.failed[0]["error"]["message"]
    assert math.isnan(draw.records[0]["result"]["nan"]) and draw.records[0]["result"]["inf"] == -math.inf
    assert draw.records[0]["result"]["c"] == complex(1.5, -0.25)
    mcr = outs["mc"]
    assert [r["status"] for r in mcr.records] == ["ok"] * 5 + ["failed"]
    assert "mass" in mcr.records[5]["error"]["message"]
    masses = mcr.column("mass")
    assert len(set(masses[:5])) == 5 and np.all(np.abs(masses[:3] / 0.208 - 1) < 0.3)
    assert np.all(mcr.column("log10_p")[:3] < -5)


def test_dask_executor_unreachable():
    with pytest.raises(OSError):
        DaskExecutor("tcp://127.0.0.1:9", timeout=0.5)


# ---------------------------------------------------------------------------- crash safety
_CHILD = textwrap.dedent("""
    import importlib, sys
    sys.path.insert(0, {tests!r})
    from spinlin.studies.sweep import Sweep, run_sweep
    from spinlin.studies.sweep_executors import ProcessExecutor
    mod = importlib.import_module({module!r})
    if __name__ == "__main__":
        spec = Sweep("sleepy", mod.sleepy_point, mod.draw_points({n}), seed={seed})
        with ProcessExecutor(2, chunksize=1) as ex:
            run_sweep(spec, {out!r}, executor=ex, quiet=True)
""")


def _children(pid: int) -> list[int]:
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()[:200]
    except OSError:
        return "?"


def test_sigkill_then_resume_is_identical(tmp_path):
    rng = np.random.default_rng(20261212)
    n, seed = 60, 5
    out = tmp_path / "killed"
    script = tmp_path / "child.py"
    script.write_text(_CHILD.format(tests=str(TESTS_DIR), module=sleepy_point.__module__, n=n, seed=seed,
                                    out=str(out)))
    kill_after = int(rng.integers(5, 30))  # records that must exist before the kill
    extra_delay = float(rng.uniform(0.0, 0.03))  # [s] so the kill lands anywhere in a write cycle
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    workers: set[int] = set()
    seen_ok = 0
    try:
        deadline = time.monotonic() + 60
        while True:
            assert proc.poll() is None, f"sweep ended before the kill: {proc.communicate()[1].decode()[-2000:]}"
            assert time.monotonic() < deadline, "sweep too slow to reach the kill point"
            workers.update(_children(proc.pid))
            pts_dir = out / "points"
            names = sorted(p.name for p in pts_dir.glob("[0-9]*.json")) if pts_dir.is_dir() else []
            for name in names:  # every visible record is complete at every moment
                json.loads((pts_dir / name).read_text())
                seen_ok += 1
            if len(names) >= kill_after:
                break
            time.sleep(0.002)
        time.sleep(extra_delay)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert seen_ok > 0
    records = sorted((out / "points").glob("[0-9]*.json"))
    assert kill_after <= len(records) < n
    for p in records:  # no partial or corrupt record
        rec = json.loads(p.read_text())
        assert rec["status"] == "ok" and p.name == f"{rec['index']:06d}.json"
    assert not (out / "results.json").exists()
    # the orphaned pool workers notice and exit
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = [w for w in workers if _alive(w)]
    assert not left, f"orphaned workers still running: {[_cmdline(w) for w in left]}"

    spec = Sweep("sleepy", sleepy_point, draw_points(n), seed=seed)
    resumed = run_sweep(spec, out, executor=SerialExecutor(), resume=True, quiet=True)
    assert resumed.n_resumed == len(records) and resumed.n_computed == n - len(records)
    assert not list((out / "points").glob(".tmp-*")), "stale temporary files left"
    clean = run_sweep(spec, tmp_path / "clean", executor=SerialExecutor(), quiet=True)
    assert table_bytes(out) == table_bytes(tmp_path / "clean")
    assert [r["result"] for r in resumed.records] == [r["result"] for r in clean.records]


# ---------------------------------------------------------------------------- storage
def test_manifest_mismatch_and_existing_dir(tmp_path):
    out = tmp_path / "s"
    spec = Sweep("draws", draw_point, draw_points(4), seed=1)
    run_sweep(spec, out, executor=SerialExecutor(), quiet=True)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["n_points"] == 4 and manifest["seed"] == 1 and manifest["function"].endswith(":draw_point")
    assert manifest["spinlin_version"] and len(manifest["points_sha256"]) == 64
    with pytest.raises(FileExistsError):
        run_sweep(spec, out, executor=SerialExecutor(), quiet=True)
    cases = [
        (Sweep("draws", draw_point, draw_points(4), seed=2), "seed"),
        (Sweep("draws", draw_point, draw_points(5), seed=1), "points_sha256"),
        (Sweep("other", draw_point, draw_points(4), seed=1), "name"),
        (Sweep("draws", sleepy_point, draw_points(4), seed=1), "function"),
    ]
    for other, field in cases:
        with pytest.raises(ValueError, match=field):
            run_sweep(other, out, executor=SerialExecutor(), resume=True, quiet=True)
    # the matching sweep resumes: nothing to compute, identical table
    before = table_bytes(out)
    res = run_sweep(spec, out, executor=SerialExecutor(), resume=True, quiet=True)
    assert (res.n_computed, res.n_resumed) == (0, 4) and table_bytes(out) == before


def test_corrupt_or_foreign_record_rejected(tmp_path):
    out = tmp_path / "s"
    spec = Sweep("draws", draw_point, draw_points(3), seed=1)
    run_sweep(spec, out, executor=SerialExecutor(), quiet=True)
    p = out / "points" / "000001.json"
    good = p.read_text()
    p.write_text(good[: len(good) // 2])
    with pytest.raises(ValueError, match="000001.json"):
        run_sweep(spec, out, executor=SerialExecutor(), resume=True, quiet=True)
    p.write_text(good.replace('"i":1', '"i":7'))
    with pytest.raises(ValueError, match="000001.json' fails its checksum"):
        run_sweep(spec, out, executor=SerialExecutor(), resume=True, quiet=True)
    p.write_text((out / "points" / "000002.json").read_text())  # a valid record, of another point
    with pytest.raises(ValueError, match="000001.json' does not match point 1"):
        run_sweep(spec, out, executor=SerialExecutor(), resume=True, quiet=True)
    p.write_text(good)
    (out / "points" / ".tmp-000002.json.abc").write_text('{"trunc')  # left by a crash
    run_sweep(spec, out, executor=SerialExecutor(), resume=True, quiet=True)
    assert not list((out / "points").glob(".tmp-*"))


def test_lock_prevents_concurrent_runs(tmp_path):
    out = tmp_path / "s"
    out.mkdir()
    spec = Sweep("draws", draw_point, draw_points(2), seed=1)
    with sw._lock(out):
        with pytest.raises(OSError, match="in use"):
            run_sweep(spec, out, executor=SerialExecutor(), quiet=True)


def test_failed_points_recorded_and_retry(tmp_path):
    out = tmp_path / "s"
    spec = Sweep("bad", bad_return_point, [{"i": i} for i in range(3)], seed=0)
    res = run_sweep(spec, out, executor=SerialExecutor(), quiet=True)
    assert [r["status"] for r in res.records] == ["failed", "failed", "ok"]
    assert res.records[0]["error"]["type"] == "TypeError" and "expected a dict" in res.records[0]["error"]["message"]
    assert "not JSON-serialisable" in res.records[1]["error"]["message"]
    assert "Traceback" in res.records[1]["error"]["traceback"]
    table = json.loads((out / "results.json").read_text())
    assert table["n_failed"] == 2 and table["n_points"] == 3
    again = run_sweep(spec, out, executor=SerialExecutor(), resume=True, retry_failed=True, quiet=True)
    assert (again.n_computed, again.n_resumed) == (2, 1)
    assert res.column("x").tolist()[2] == 1.0 and math.isnan(res.column("x")[0])


def test_sweep_validation(tmp_path):
    with pytest.raises(ValueError, match="seed"):
        Sweep("s", draw_point, [], seed=-3)
    with pytest.raises(ValueError, match="seed"):
        Sweep("s", draw_point, [], seed=1.5)
    with pytest.raises(ValueError, match="point 1"):
        Sweep("s", draw_point, [{"i": 0}, [1, 2]])
    with pytest.raises(ValueError, match="point 0"):
        Sweep("s", draw_point, [{"i": object()}])
    with pytest.raises(ValueError, match="name"):
        Sweep("", draw_point, [])
    with pytest.raises(ValueError, match="cannot be sent"):
        run_sweep(Sweep("s", lambda p, r: {}, [{"i": 0}]), tmp_path / "x", executor=ProcessExecutor(1), quiet=True)
    with pytest.raises(ValueError, match="workers"):
        ProcessExecutor(0)
    # empty sweep: a valid empty table, no worker started
    res = run_sweep(Sweep("empty", draw_point, []), tmp_path / "e", quiet=True)
    assert res.records == [] and json.loads(table_bytes(tmp_path / "e"))["n_points"] == 0


def test_progress_bar_and_quiet(tmp_path, capsys):
    spec = Sweep("bar-demo", draw_point, draw_points(5), seed=3)
    run_sweep(spec, tmp_path / "a", executor=SerialExecutor(), quiet=True)
    assert capsys.readouterr().err == ""
    run_sweep(spec, tmp_path / "b", executor=SerialExecutor())
    err = capsys.readouterr().err
    assert "bar-demo" in err and "5/5" in err and "pt/s" in err and "<" in err  # rate and ETA


def test_grid_points():
    pts = grid_points({"vehicle": "monospinner"}, mass=np.linspace(0.2, 0.3, 3), sigma_actuator=[0.1, 0.2])
    assert len(pts) == 6 and pts[1] == {"vehicle": "monospinner", "mass": 0.2, "sigma_actuator": 0.2}
    assert type(pts[2]["mass"]) is float and pts[-1]["mass"] == 0.3


def test_grid_points_and_check_memory_refuse_huge_grids():
    axis = range(10_000)
    t0 = time.monotonic()
    with pytest.raises(ValueError, match=r"the grid has 100,000,000 points: about .* GB in memory .* more than the "
                                         r"limit of .* \(0.5 x the physical memory\)"):
        grid_points({"vehicle": "monospinner"}, a=axis, b=axis)
    assert time.monotonic() - t0 < 2.0  # refused before anything is built
    with pytest.raises(ValueError, match="1,000,000,000 points: about 5 TB"):
        sw.check_memory(10**9, 5000)
    assert sw.check_memory(10, 5000) == 50000


def test_empty_out_dir_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = Sweep("draws", draw_point, draw_points(1), seed=1)
    for out in ("", " "):  # (Path("") is Path("."), an explicit choice)
        with pytest.raises(ValueError, match="out_dir = .* must name a directory"):
            run_sweep(spec, out, executor=SerialExecutor(), quiet=True)
    assert list(tmp_path.iterdir()) == []


def test_sweep_inputs_and_strict_decoding(tmp_path):
    with pytest.raises(ValueError, match="sweep inputs"):
        Sweep("s", draw_point, [], inputs=[1, 2])
    with pytest.raises(ValueError, match="sweep inputs"):
        Sweep("s", draw_point, [], inputs={"x": object()})
    a = Sweep("s", draw_point, draw_points(2), seed=1, inputs={"vehicle_sha256": "a"})
    assert a.fingerprint == Sweep("renamed", draw_point, draw_points(2), seed=1,
                                  inputs={"vehicle_sha256": "a"}).fingerprint  # the name is a label
    for other in (Sweep("s", draw_point, draw_points(2), seed=1, inputs={"vehicle_sha256": "b"}),
                  Sweep("s", draw_point, draw_points(2), seed=2, inputs={"vehicle_sha256": "a"}),
                  Sweep("s", draw_point, draw_points(3), seed=1, inputs={"vehicle_sha256": "a"})):
        assert other.fingerprint != a.fingerprint
    for bad in ({"__float__": "abc"}, {"__complex__": [1.0]}, {"__complex__": [True, 1]}, {"__float__": "nan", "x": 1}):
        with pytest.raises(ValueError, match="malformed encoded value"):
            decode({"v": [bad]})
    res = run_sweep(Sweep("s", draw_point, draw_points(2), seed=1), tmp_path / "c", executor=SerialExecutor(),
                    quiet=True)
    with pytest.raises(ValueError, match="column 'z': result of record 0 is"):
        res.column("z")  # a list, not a real number


# ---------------------------------------------------------------------------- point functions
def test_saturation_point_spec5():
    """SPEC §5: log10 P ~ -12 per step with the default noise; -3.7 and sigma_u 0.201 N with actuator 0.2 N."""
    rng = np.random.default_rng(0)
    r = saturation_point({"vehicle": "monospinner"}, rng)
    assert abs(r["log10_p"] - (-12.0)) < 0.1
    assert r["log10_p_f_max"] == r["log10_p"] or abs(r["log10_p_f_max"] - r["log10_p"]) < 1e-9
    r2 = saturation_point({"vehicle": "monospinner", "sigma_actuator": 0.2}, rng)
    assert abs(r2["sigma_u"][0] - 0.201) < 1e-3 and abs(r2["log10_p"] - (-3.7)) < 0.1
    heavier = saturation_point({"vehicle": "monospinner", "mass": 0.21}, rng)
    assert heavier["thrust"] > r["thrust"]
    with pytest.raises(ValueError, match="unknown point parameter"):
        saturation_point({"vehicle": "monospinner", "sigma_acuator": 0.2}, rng)
    with pytest.raises(ValueError, match="vehicle"):
        saturation_point({"mass": 0.2}, rng)


def test_point_overrides_components():
    v, noise, dt = sweep_studies._point_setup({"vehicle": "monospinner", "inertia_xy": 2e-4, "r_P_y": -0.03, "dt": 2e-3,
                                    "sigma_rates": 0.05})
    assert v.inertia[0, 1] == v.inertia[1, 0] == 2e-4 and v.r_P[1] == -0.03
    assert dt == 2e-3 and noise.sigma_rates == 0.05 and noise.sigma_actuator == 0.1


def test_montecarlo_point_uses_rng():
    p = {"vehicle": "monospinner", "analysis": "hover", "rel_sigma_mass": 0.1}
    a = montecarlo_point(p, point_rng(1, 0))
    b = montecarlo_point(p, point_rng(1, 0))
    c = montecarlo_point(p, point_rng(1, 1))
    assert a == b and a["mass"] != c["mass"]
    zero = montecarlo_point({"vehicle": "monospinner", "analysis": "hover", "rel_sigma_mass": 0.0,
                             "rel_sigma_inertia": 0.0, "sigma_tilt": 0.0}, point_rng(1, 0))
    assert zero["mass"] == 0.208
    with pytest.raises(ValueError, match="analysis"):
        montecarlo_point({"vehicle": "monospinner", "analysis": "nope"}, point_rng(1, 0))



def test_import_spinlin_pins_one_blas_thread():
    # the guard of the slow test below, cheap: `import spinlin` before numpy sets one BLAS thread, and
    # leaves a user's own setting alone
    code = "import os, spinlin, numpy; print(os.environ.get('OPENBLAS_NUM_THREADS'))"
    blas = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    free = {k: v for k, v in os.environ.items() if k not in blas}
    for env, want in ((free, "1"), ({**free, "OPENBLAS_NUM_THREADS": "2"}, "2")):
        out = subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=60, capture_output=True,
                             text=True).stdout.strip()
        assert out == want


@pytest.mark.slow
def test_table_bytes_do_not_depend_on_blas_threads(tmp_path):
    # issue #10 (nothing mixed): a sweep writes the same bytes whatever the machine's default BLAS thread
    # count.  OpenBLAS rounds log10 P differently with 1 and 2 threads, and dask workers run with one
    # thread, so spinlin pins one thread when it is imported before numpy (spinlin/__init__.py).  Fresh
    # processes: no thread variable set (OpenBLAS would use every core) against OPENBLAS_NUM_THREADS=1.
    code = ("import sys, spinlin; from spinlin.studies.sweep import Sweep, run_sweep, SerialExecutor;"
            "from spinlin.studies.sweep_studies import saturation_point;"
            "pts = [{'vehicle': 'monospinner', 'sigma_actuator': s} for s in (0.1, 0.2)];"
            "run_sweep(Sweep('sat', saturation_point, pts, seed=3), sys.argv[1], executor=SerialExecutor(),"
            " quiet=True)")
    blas = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    free = {k: v for k, v in os.environ.items() if k not in blas}
    for tag, env in (("default", free), ("one", {**free, "OPENBLAS_NUM_THREADS": "1"})):
        subprocess.run([sys.executable, "-c", code, str(tmp_path / tag)], env=env, check=True, timeout=120)
    assert table_bytes(tmp_path / "default") == table_bytes(tmp_path / "one")
