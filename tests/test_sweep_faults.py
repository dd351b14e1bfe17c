"""Fault injection on sweeps (issue #10, "nothing lost, nothing wrong, nothing hangs").

* a real ``python -m spinlin sweep`` is killed (``SIGKILL``) mid-run, then its vehicle TOML is
  edited, its manifest deleted and a record tampered: every resume is refused naming what
  changed (or the file and the rule) and leaves the directory as it was, and once the inputs are
  restored the resumed table is byte-identical to an uninterrupted run -- never a mixed table;
* records must prove they belong to the sweep (fingerprint) and be intact (checksum, schema,
  strict JSON, UTF-8); tables are verified by :func:`load_results`; old-format directories refused;
* the dask executor fails within its timeout, with one line, when something that is not a
  dask scheduler listens (plain TCP acceptor, HTTP server) or the address is malformed.
"""

from __future__ import annotations

import hashlib
import http.server
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from test_sweep import (  # tests/ is on sys.path under pytest
    draw_point,
    draw_points,
    sleepy_point,
)

from spinlin.errors import InputError
from spinlin.model.catalogue import monospinner
from spinlin.model.vehicle import dump_toml
from spinlin.studies.sweep import Sweep, run_sweep
from spinlin.studies.sweep_executors import DaskExecutor, SerialExecutor
from spinlin.studies.sweep_records import (
    SweepMismatchError,
    load_results,
    record_checksum,
)
from spinlin.studies.sweep_studies import saturation_point, vehicle_fingerprint

ROOT = Path(__file__).resolve().parents[1]


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}


def _spinlin(*argv, timeout=120):
    """Run ``python -m spinlin ARGV``; (exit status, stdout, stderr, seconds)."""
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "spinlin", *map(str, argv)], capture_output=True, text=True,
                       env=_env(), timeout=timeout, check=False)
    return p.returncode, p.stdout, p.stderr, time.monotonic() - t0


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("spinlin: error: "), err
    return lines[0]


def _snapshot(out: Path) -> dict:
    """Name -> bytes of every file under ``out`` but the lock."""
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file() and p.name != ".lock"}


# ---------------------------------------------------------------------------- SIGKILL + edits
def test_killed_sweep_edited_vehicle_deleted_manifest_tampered_record(tmp_path, capsys):
    from cli_helpers import run

    vfile = tmp_path / "v.toml"
    vfile.write_text(dump_toml(monospinner()))
    out = tmp_path / "out"
    argv = ["sweep", "--study", "montecarlo", "--vehicle", str(vfile), "--param", "analysis=hover", "--repeat", "100",
            "--seed", "7", "--workers", "1", "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "spinlin", *argv, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env())
    try:
        deadline = time.monotonic() + 60
        while not ((out / "points").is_dir() and len(list((out / "points").glob("0*.json"))) >= 10):
            assert proc.poll() is None, f"sweep ended before the kill: {proc.communicate()[1].decode()[-2000:]}"
            assert time.monotonic() < deadline, "sweep too slow to reach the kill point"
            time.sleep(0.002)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    n_before = len(list((out / "points").glob("0*.json")))
    assert 10 <= n_before < 100 and not (out / "results.json").exists()

    def resume():  # in-process (the same code as the subprocess; no interpreter start-up)
        return run(capsys, *argv, "--out", str(out), "--resume")

    # 1. the vehicle file is edited between the kill and --resume: refused, naming the change
    original = vfile.read_text()
    vfile.write_text(original.replace("mass = 0.208", "mass = 0.4"))
    before = _snapshot(out)
    code, stdout, err = resume()
    line = _one_error_line(err)
    assert code == 2 and stdout == ""
    assert "inputs.vehicle_sha256" in line and "the vehicle file was edited" in line
    assert _snapshot(out) == before
    # 2. ... and the manifest deleted too: the records prove they belong to another sweep
    (out / "manifest.json").unlink()
    before = _snapshot(out)
    code, _, err = resume()
    line = _one_error_line(err)
    assert code == 2 and f"{n_before} record(s)" in line and "written by another sweep" in line
    assert _snapshot(out) == before and not (out / "manifest.json").exists()
    # 3. the vehicle restored, one record tampered: refused, naming the file and the rule
    vfile.write_text(original)
    victim = out / "points" / "000003.json"
    rec = json.loads(victim.read_bytes())
    rec["result"]["mass"] = 0.4
    victim.write_text(json.dumps(rec, separators=(",", ":")) + "\n")
    before = _snapshot(out)
    code, _, err = resume()
    line = _one_error_line(err)
    assert code == 2 and "000003.json" in line and "checksum" in line and "delete it to recompute" in line
    assert _snapshot(out) == before
    # 4. the tampered record deleted: the resume recomputes it and the missing points
    victim.unlink()
    code, stdout, err = resume()
    assert code == 0, err
    assert f"{n_before - 1} resumed" in stdout
    res = load_results(out)
    assert res.n_points == 100 and res.n_failed == 0
    assert all(abs(m / 0.208 - 1) < 0.4 for m in res.column("mass"))  # never the 0.4 kg vehicle
    code, _, err = run(capsys, *argv, "--out", str(tmp_path / "clean"))
    assert code == 0, err
    assert (out / "results.json").read_bytes() == (tmp_path / "clean" / "results.json").read_bytes()


def test_vehicle_changed_during_the_run_fails_its_points(tmp_path):
    """A point carries the fingerprint of the vehicle the sweep was built with and checks it."""
    vfile = tmp_path / "v.toml"
    vfile.write_text(dump_toml(monospinner()))
    fp = vehicle_fingerprint(monospinner())
    assert saturation_point({"vehicle": str(vfile), "vehicle_sha256": fp}, None)["log10_p"] < -11
    vfile.write_text(dump_toml(monospinner().replace(mass=0.4)))
    with pytest.raises(InputError, match="'vehicle_sha256'.*changed since the sweep started"):
        saturation_point({"vehicle": str(vfile), "vehicle_sha256": fp}, None)
    # through the runner: the points evaluated after the edit are failed, not computed for 0.4 kg
    spec = Sweep("v", saturation_point, [{"vehicle": str(vfile), "vehicle_sha256": fp}] * 2, seed=0)
    res = run_sweep(spec, tmp_path / "s", executor=SerialExecutor(), quiet=True)
    assert [r["error"]["type"] for r in res.records] == ["InputError"] * 2


# ---------------------------------------------------------------------------- manifest deleted
def _finished(tmp_path, seed=1, n=4, **kw) -> tuple[Path, Sweep]:
    out = tmp_path / "s"
    spec = Sweep("draws", draw_point, draw_points(n), seed=seed, **kw)
    run_sweep(spec, out, executor=SerialExecutor(), quiet=True)
    return out, spec


@pytest.mark.parametrize("other", [{"seed": 2}, {"inputs": {"study": "other"}}, {"fn": "sleepy"}])
def test_manifest_deleted_records_of_another_sweep_refused(tmp_path, other):
    out, spec = _finished(tmp_path, inputs={"study": "draws"})
    (out / "manifest.json").unlink()
    (out / "results.json").unlink()
    (out / "points" / "000002.json").unlink()  # killed before the end
    kw = {"seed": 1, "inputs": {"study": "draws"}, **other}
    fn = kw.pop("fn", None)
    changed = Sweep("draws", sleepy_point if fn else draw_point, draw_points(4), **kw)
    before = _snapshot(out)
    with pytest.raises(ValueError, match=r"3 record\(s\) in .* were written by another sweep"):
        run_sweep(changed, out, executor=SerialExecutor(), resume=True, quiet=True)
    assert _snapshot(out) == before  # nothing written: no manifest, no record, no table
    # the original sweep proves its records and resumes them
    res = run_sweep(spec, out, executor=SerialExecutor(), resume=True, quiet=True)
    assert (res.n_resumed, res.n_computed) == (3, 1)


def test_manifest_deleted_table_names_the_change(tmp_path):
    out, _spec = _finished(tmp_path, inputs={"vehicle_sha256": "a" * 64})
    (out / "manifest.json").unlink()
    other = Sweep("draws", draw_point, draw_points(4), seed=1, inputs={"vehicle_sha256": "b" * 64})
    with pytest.raises(SweepMismatchError, match="results.json' does not match") as info:
        run_sweep(other, out, executor=SerialExecutor(), resume=True, quiet=True)
    assert info.value.fields == ["inputs.vehicle_sha256"]
    assert "'aaaaaaaaaaaa...' (stored) != 'bbbbbbbbbbbb...' (this sweep)" in str(info.value)


def test_resume_refuses_changed_inputs_and_edited_manifest(tmp_path):
    out, spec = _finished(tmp_path, inputs={"vehicle": "v.toml", "vehicle_sha256": "a" * 64, "repeat": 1})
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["inputs"] == {"vehicle": "v.toml", "vehicle_sha256": "a" * 64, "repeat": 1}
    assert manifest["sweep"] == spec.fingerprint and manifest["format"] == "spinlin-sweep/2"
    other = Sweep("draws", draw_point, draw_points(4), seed=1,
                  inputs={"vehicle": "v.toml", "vehicle_sha256": "b" * 64, "repeat": 2})
    with pytest.raises(SweepMismatchError) as info:
        run_sweep(other, out, executor=SerialExecutor(), resume=True, quiet=True)
    assert info.value.fields == ["inputs.repeat", "inputs.vehicle_sha256"]
    # a manifest edited by hand (fields consistent with the sweep, fingerprint not): refused
    manifest["sweep"] = "0" * 64
    (out / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(SweepMismatchError, match="sweep '000000000000...'"):
        run_sweep(spec, out, executor=SerialExecutor(), resume=True, quiet=True)


def test_leftovers_refused_without_resume(tmp_path):
    out, spec = _finished(tmp_path)
    (out / "manifest.json").unlink()
    with pytest.raises(FileExistsError, match="already holds a sweep"):
        run_sweep(spec, out, executor=SerialExecutor(), quiet=True)
    (out / "results.json").unlink()
    with pytest.raises(FileExistsError, match="already holds a sweep"):  # records alone
        run_sweep(spec, out, executor=SerialExecutor(), quiet=True)


def test_old_format_refused(tmp_path):
    out, spec = _finished(tmp_path)
    m = json.loads((out / "manifest.json").read_text())
    (out / "manifest.json").write_text(json.dumps({**m, "format": "spinlin-sweep/1"}))
    with pytest.raises(ValueError, match="older spinlin .spinlin-sweep/1.*use a new output directory"):
        run_sweep(spec, out, executor=SerialExecutor(), resume=True, quiet=True)


# ---------------------------------------------------------------------------- tampered records
def _rewrite(rec: dict, **changes) -> str:
    """The record with ``changes`` and a recomputed checksum (a consistent forgery)."""
    rec = {**rec, **changes}
    rec["sha256"] = record_checksum(rec)
    return json.dumps(rec, separators=(",", ":"))


TAMPER = {
    "number": (lambda rec, text: text.replace(repr(rec["result"]["f"]), "1.5"), "fails its checksum"),
    "ok-null-result": (lambda rec, text: _rewrite(rec, result=None), "status 'ok' but no result dict"),
    "nan-literal": (lambda rec, text: text.replace(repr(rec["result"]["f"]), "NaN"),
                    "not valid JSON .the non-standard JSON literal NaN"),
    "failed-null-error": (lambda rec, text: _rewrite(rec, status="failed", result=None),
                          "status 'failed' without an error"),
    "bad-status": (lambda rec, text: _rewrite(rec, status="done"), "status 'done'"),
    "extra-key": (lambda rec, text: _rewrite(rec, note="x"), "is not a spinlin-sweep/2 record"),
    "no-checksum": (lambda rec, text: json.dumps({k: v for k, v in rec.items() if k != "sha256"}),
                    "is not a spinlin-sweep/2 record"),
    "bad-encoding": (lambda rec, text: _rewrite(rec, result={**rec["result"], "nan": {"__float__": "abc"}}),
                     "holds a malformed encoded value"),
    "bool-index": (lambda rec, text: _rewrite(rec, index=True), "does not match point 1"),
    "not-utf8": (lambda rec, text: b"\xff\xfe" + text.encode(), "is not UTF-8 text"),
    "truncated": (lambda rec, text: text[: len(text) // 2], "is not valid JSON"),
}


@pytest.mark.parametrize("case", list(TAMPER))
def test_tampered_record_refused(tmp_path, case):
    out, spec = _finished(tmp_path)
    path = out / "points" / "000001.json"
    text = path.read_text().strip()
    bad = TAMPER[case][0](json.loads(text), text)
    path.write_bytes(bad if isinstance(bad, bytes) else bad.encode())
    before = _snapshot(out)
    with pytest.raises(ValueError) as info:
        run_sweep(spec, out, executor=SerialExecutor(), resume=True, quiet=True)
    msg = str(info.value)
    assert type(info.value) is ValueError and "\n" not in msg
    assert f"record '{path}'" in msg and "delete it to recompute" in msg
    assert __import__("re").search(TAMPER[case][1], msg), msg
    assert _snapshot(out) == before  # the table of the finished sweep is untouched


def test_records_carry_fingerprint_and_checksum(tmp_path):
    out, spec = _finished(tmp_path)
    for p in sorted((out / "points").glob("*.json")):
        rec = json.loads(p.read_text())
        assert rec["sweep"] == spec.fingerprint and rec["sha256"] == record_checksum(rec)
        body = json.dumps({k: v for k, v in rec.items() if k != "sha256"}, sort_keys=True, separators=(",", ":"))
        assert rec["sha256"] == hashlib.sha256(body.encode()).hexdigest()


@pytest.mark.parametrize("edit, needle", [
    (lambda t: t.replace('"n_failed":0', '"n_failed":1'), "n_failed"),
    (lambda t: t.replace('"status":"ok"', '"status":"failed"', 1), "record 0 fails its checksum"),
    (lambda t: t.replace('"u":', '"u":NaN,"v":', 1), "NaN"),
    (lambda t: t.replace('"format":"spinlin-sweep/2"', '"format":"spinlin-sweep/1"', 1), "older spinlin"),
])
def test_load_results_verifies_the_table(tmp_path, edit, needle):
    out, _ = _finished(tmp_path)
    load_results(out)  # intact: fine
    table = out / "results.json"
    table.write_text(edit(table.read_text()))
    with pytest.raises(ValueError, match=needle):
        load_results(out)


# ---------------------------------------------------------------------------- dask
@pytest.fixture()
def not_a_scheduler():
    """Addresses where something listens that is not a dask scheduler: a plain TCP acceptor
    (accepts, never answers) and an HTTP server."""
    acceptor = socket.socket()
    acceptor.bind(("127.0.0.1", 0))
    acceptor.listen(16)
    held = []

    def accept():
        while True:
            try:
                held.append(acceptor.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()

    class Quiet(http.server.BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True).start()
    try:
        yield {"acceptor": f"tcp://127.0.0.1:{acceptor.getsockname()[1]}",
               "http": f"tcp://127.0.0.1:{httpd.server_address[1]}"}
    finally:
        httpd.shutdown()
        httpd.server_close()
        acceptor.close()
        for c in held:
            c.close()


def _bounded(fn, seconds: float):
    """Run ``fn()`` in a daemon thread; its exception, or a failure if it does not end within ``seconds``."""
    box = {}

    def target():
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - returned to the test
            box["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"still running after {seconds} s (hangs)"
    return box.get("error")


@pytest.mark.parametrize("kind", ["acceptor", "http"])
def test_dask_not_a_scheduler_fails_within_timeout(not_a_scheduler, kind):
    exc = _bounded(lambda: DaskExecutor(not_a_scheduler[kind], timeout=1.0), 5.0)
    assert isinstance(exc, OSError), exc
    assert __import__("re").search("no dask scheduler answered .* within 1 s|cannot connect to the dask scheduler",
                                   str(exc)), exc


@pytest.mark.parametrize("kind", ["acceptor", "http"])
def test_cli_dask_not_a_scheduler_one_line(tmp_path, capsys, monkeypatch, not_a_scheduler, kind):
    from spinlin import cli
    from spinlin.studies import sweep_executors

    monkeypatch.setattr(sweep_executors, "DASK_CONNECT_TIMEOUT", 1.0)
    box = {}
    argv = ["sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1", "--out", str(tmp_path / "a"),
            "--dask-scheduler", not_a_scheduler[kind]]
    assert _bounded(lambda: box.setdefault("code", cli.main(argv)), 5.0) is None
    out, err = capsys.readouterr()
    line = _one_error_line(err)
    assert box["code"] == 2 and out == "" and line.startswith("spinlin: error: --dask-scheduler: ")
    assert not (tmp_path / "a").exists()


@pytest.mark.parametrize("address, needle", [
    ("foo", "missing port"), ("http://127.0.0.1:8786", "unknown address scheme 'http'"),
    ("tcp://127.0.0.1", "missing port"), (" ", "non-empty"),
])
def test_dask_malformed_address_fails_at_once(address, needle):
    t0 = time.monotonic()
    with pytest.raises(ValueError, match=needle):
        DaskExecutor(address, timeout=5.0)
    assert time.monotonic() - t0 < 2.0
    with pytest.raises(ValueError, match="timeout"):
        DaskExecutor("tcp://127.0.0.1:1", timeout=0)


def test_cli_dask_malformed_address_one_line_no_stall(tmp_path):
    """The process ends at once: no ``Client.__del__`` traceback, no 20 s stall at exit."""
    code, stdout, err, seconds = _spinlin("sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", 1,
                                          "--out", tmp_path / "a", "--dask-scheduler", "foo", timeout=60)
    line = _one_error_line(err)
    assert code == 2 and stdout == "" and line.startswith("spinlin: error: --dask-scheduler: ") and "malformed" in line
    assert seconds < 12.0
    assert not (tmp_path / "a").exists()


def test_cli_dask_http_address_one_line(tmp_path, capsys):
    from cli_helpers import run

    code, _stdout, err = run(capsys, "sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", "1",
                            "--out", str(tmp_path / "a"), "--dask-scheduler", "http://127.0.0.1:8786")
    line = _one_error_line(err)
    assert code == 2 and "--dask-scheduler" in line and "unknown address scheme 'http'" in line


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["acceptor", "http"])
def test_cli_dask_not_a_scheduler_default_timeout(tmp_path, not_a_scheduler, kind):
    """``spinlin sweep --dask-scheduler`` with the default timeout: one line within ~15 s."""
    code, _stdout, err, seconds = _spinlin("sweep", "--study", "saturation", "--vehicle", "monospinner", "--seed", 1,
                                          "--out", tmp_path / "a", "--dask-scheduler", not_a_scheduler[kind],
                                          timeout=60)
    line = _one_error_line(err)
    assert code == 2 and line.startswith("spinlin: error: --dask-scheduler: ")
    assert "no dask scheduler answered" in line or "cannot connect to the dask scheduler" in line
    assert seconds < 15.0
