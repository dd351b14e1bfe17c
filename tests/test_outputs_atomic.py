"""Outputs are atomic (issue #10): nothing spinlin writes is left half-written.

:mod:`spinlin._io` stages every file in a temporary file beside its destination and renames it
only when it was written completely; a failure leaves a file already there byte-identical and no
temporary file or newly made folder behind.  The writers routed through it: ``write_json``,
``ReportWriter.write`` (report.md and data.json together), every figure
(``spinlin.report.plotting.save_figure``) and ``spinlin simulate --out/--figure`` (both or neither).
Write failures are real where that is practical (a parent that is a file, a file-size limit
``RLIMIT_FSIZE`` in a subprocess) and monkeypatched otherwise (disk full in the middle of a write).
"""

from __future__ import annotations

import errno
import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cli_helpers import run  # noqa: E402 (tests/ is on sys.path under pytest)
from spinlin._io import TMP_SUFFIX, AtomicFiles, atomic_open, atomic_write_text
from spinlin.report import ReportWriter, write_json

ROOT = Path(__file__).resolve().parents[1]
SIM = ["simulate", "bernardes2023", "--controller", "mnv", "--duration", "0.02"]


def _listing(d: Path) -> dict:
    """Every file below ``d`` with its bytes (folders as None)."""
    return {str(p.relative_to(d)): (p.read_bytes() if p.is_file() else None) for p in sorted(d.rglob("*"))}


def _disk_full(*_a, **_k):
    raise OSError(errno.ENOSPC, "No space left on device")


# ---------------------------------------------------------------------------- spinlin._io
def test_atomic_open_replaces_only_on_success(tmp_path):
    p = tmp_path / "a.txt"
    atomic_write_text(p, "old\n")
    with pytest.raises(OSError, match="No space"):
        with atomic_open(p, "w") as fh:
            fh.write("half of the new")
            _disk_full()
    assert p.read_text() == "old\n"
    assert _listing(tmp_path) == {"a.txt": b"old\n"}  # no temporary file left
    with atomic_open(p, "w") as fh:
        fh.write("new\n")
    assert _listing(tmp_path) == {"a.txt": b"new\n"}


def test_atomic_files_all_or_nothing_and_made_folders_removed(tmp_path):
    (tmp_path / "keep.bin").write_bytes(b"good")
    before = _listing(tmp_path)
    with pytest.raises(RuntimeError):
        with AtomicFiles() as out:
            out.open(tmp_path / "keep.bin").write(b"replaced")
            out.open(tmp_path / "new" / "deep" / "x.bin").write(b"x")
            assert (tmp_path / "new" / "deep").is_dir()  # staged beside its destination
            raise RuntimeError("a later step failed")
    assert _listing(tmp_path) == before  # keep.bin unchanged, no new/ folder, no temporary file
    with AtomicFiles() as out:
        out.open(tmp_path / "keep.bin").write(b"replaced")
        out.open(tmp_path / "new" / "x.txt", "w").write("x")
    assert _listing(tmp_path) == {"keep.bin": b"replaced", "new": None, "new/x.txt": b"x"}


def test_atomic_files_refuses_a_parent_that_is_a_file(tmp_path):
    (tmp_path / "blocker").write_text("x")
    with pytest.raises(OSError):
        with AtomicFiles() as out:
            out.open(tmp_path / "blocker" / "sub" / "r.npz")
    assert _listing(tmp_path) == {"blocker": b"x"}


def test_atomic_files_modes(tmp_path):
    """A new file gets 0o666 minus the umask (as open() would), a replaced file keeps its mode."""
    old = os.umask(0o022)
    try:
        p = atomic_write_text(tmp_path / "new.txt", "x")
        assert stat.S_IMODE(p.stat().st_mode) == 0o644
        q = tmp_path / "script.sh"
        q.write_text("old")
        q.chmod(0o751)
        atomic_write_text(q, "new")
        assert stat.S_IMODE(q.stat().st_mode) == 0o751 and q.read_text() == "new"
    finally:
        os.umask(old)


def test_fsync_failure_discards(tmp_path, monkeypatch):
    p = tmp_path / "d.json"
    p.write_text("{}\n")
    monkeypatch.setattr(os, "fsync", _disk_full)
    with pytest.raises(OSError, match="No space"):
        atomic_write_text(p, '{"a": 1}\n')
    assert _listing(tmp_path) == {"d.json": b"{}\n"}


# ---------------------------------------------------------------------------- report writers
def test_write_json_failure_keeps_the_old_file(tmp_path, monkeypatch):
    p = tmp_path / "data.json"
    write_json(p, {"a": 1.5})
    good = p.read_bytes()
    monkeypatch.setattr(os, "fsync", _disk_full)
    with pytest.raises(OSError):
        write_json(p, {"a": 2.5})
    assert p.read_bytes() == good and _listing(tmp_path) == {"data.json": good}


def test_report_writer_writes_both_or_neither(tmp_path, monkeypatch):
    rw = ReportWriter(tmp_path, "Demo")
    rw.para("first")
    rw.data["a"] = 1
    rw.write()
    before = _listing(tmp_path)
    rw.para("second")
    rw.data["a"] = 2

    def bad_json(data):
        raise TypeError("bad data")

    monkeypatch.setattr("spinlin.report.tables.dumps_json", bad_json)  # data.json cannot be built ...
    with pytest.raises(TypeError, match="bad data"):
        rw.write()
    assert _listing(tmp_path) == before  # ... so report.md is not written either
    monkeypatch.undo()
    real_fsync, calls = os.fsync, []

    def fsync_fails_second(fd):  # report.md staged fine, the disk fills on data.json
        calls.append(fd)
        if len(calls) == 2:
            _disk_full()
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync_fails_second)
    with pytest.raises(OSError, match="No space"):
        rw.write()
    assert len(calls) == 2 and _listing(tmp_path) == before
    monkeypatch.undo()
    md, js = rw.write()
    assert "second" in md.read_text() and js.read_text() == '{\n "a": 2\n}\n'


def test_save_figure_failure_keeps_the_old_png(tmp_path, mplcleanup):
    from matplotlib.figure import Figure

    from spinlin.report.plotting import save_figure

    fig = Figure(figsize=(2, 2))
    fig.add_subplot().plot([0, 1], [0, 1])
    p = save_figure(fig, tmp_path / "f.png")
    good = p.read_bytes()
    assert good[:8] == b"\x89PNG\r\n\x1a\n"

    class Broken(Figure):
        def savefig(self, fname, **kw):
            fname.write(b"\x89PNG truncated")  # part of the image, then the disk is full
            _disk_full()

    broken = Broken(figsize=(2, 2))
    with pytest.raises(OSError, match="No space"):
        save_figure(broken, p)
    assert _listing(tmp_path) == {"f.png": good}
    # the format follows the suffix although matplotlib only sees a file handle
    pdf = save_figure(fig, tmp_path / "f.pdf")
    assert pdf.read_bytes()[:5] == b"%PDF-"


def test_save_figure_bytes_as_a_direct_savefig(tmp_path, mplcleanup):
    """The atomic route writes the same PNG as matplotlib's own savefig to the path (reports unchanged)."""
    from matplotlib.figure import Figure

    from spinlin.report.plotting import save_figure

    fig = Figure(figsize=(3, 2))
    fig.add_subplot().plot([0, 1, 2], [1, 0, 1])
    fig.savefig(tmp_path / "direct.png", dpi=130, bbox_inches="tight", metadata={"Software": None})
    save_figure(fig, tmp_path / "atomic.png", dpi=130)
    assert (tmp_path / "atomic.png").read_bytes() == (tmp_path / "direct.png").read_bytes()


def test_figure_dpi_from_the_environment(tmp_path, monkeypatch, mplcleanup):
    """SPINLIN_FIGURE_DPI sets the default resolution (the suite draws at 40 dpi); bad values are one error."""
    from matplotlib.figure import Figure

    from spinlin.errors import InputError
    from spinlin.report.plotting import save_figure

    fig = Figure(figsize=(3, 2))
    fig.add_subplot().plot([0, 1, 2], [1, 0, 1])
    sizes = {}
    for dpi in ("40", "130"):
        monkeypatch.setenv("SPINLIN_FIGURE_DPI", dpi)
        sizes[dpi] = len(save_figure(fig, tmp_path / f"f{dpi}.png").read_bytes())
    assert sizes["40"] < sizes["130"] / 3  # ~(130/40)^2 fewer pixels
    monkeypatch.delenv("SPINLIN_FIGURE_DPI")
    direct = save_figure(fig, tmp_path / "default.png").read_bytes()
    assert direct == save_figure(fig, tmp_path / "d130.png", dpi=130).read_bytes()  # default 130
    for bad in ("0", "x", "5000"):
        monkeypatch.setenv("SPINLIN_FIGURE_DPI", bad)
        with pytest.raises(InputError, match="SPINLIN_FIGURE_DPI"):
            save_figure(fig, tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()


# ---------------------------------------------------------------------------- spinlin simulate
def test_out_writes_exactly_the_given_name(capsys, tmp_path):
    p = tmp_path / "UP.NPZ"
    code, out, err = run(capsys, *SIM, "--out", str(p), "--json")
    assert code == 0, err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["UP.NPZ"]  # not UP.NPZ.npz
    assert json.loads(out)["out"] == str(p.resolve())
    with np.load(p) as z:
        assert "x" in z.files


def _assert_one_error(code, out, err, needle):
    assert code == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("spinlin: error: ") and needle in lines[0], err
    assert "Traceback" not in err


def test_bad_figure_path_leaves_out_untouched(capsys, tmp_path, monkeypatch):
    """``--out ok.npz --figure bad/x.png`` with ``bad`` a file: exit 2 before the run, ok.npz byte-identical,
    nothing new."""
    ok = tmp_path / "ok.npz"
    assert run(capsys, *SIM, "--out", str(ok))[0] == 0
    (tmp_path / "bad").write_text("a file, not a folder")
    before = _listing(tmp_path)

    def no_run(*a, **k):
        raise AssertionError("simulated although an output cannot be written")

    monkeypatch.setattr("spinlin.sim.simulation.simulate", no_run)
    code, out, err = run(capsys, *SIM, "--initial", "tilt_deg=30", "--out", str(ok),
                         "--figure", str(tmp_path / "bad" / "x.png"))
    _assert_one_error(code, out, err, "--figure")
    assert _listing(tmp_path) == before
    code, out, err = run(capsys, *SIM, "--out", str(tmp_path / "new" / "r.npz"),
                         "--figure", str(tmp_path / "bad" / "x.png"))
    _assert_one_error(code, out, err, "--figure")
    assert _listing(tmp_path) == before  # the folder new/ made for --out is removed again


@pytest.mark.parametrize("stage", ["out", "figure", "commit"])
def test_failing_write_changes_nothing(capsys, tmp_path, monkeypatch, mplcleanup, stage):
    """The disk fills while writing the arrays, the figure, or at the final fsync: exit 2 with one line
    naming the option, and the good files from an earlier run stay byte-identical."""
    ok, fig = tmp_path / "ok.npz", tmp_path / "f.png"
    assert run(capsys, *SIM, "--out", str(ok), "--figure", str(fig))[0] == 0
    before = _listing(tmp_path)
    if stage == "out":
        real = np.savez

        def savez(fh, **arrays):
            real(fh, **arrays)  # the whole archive went into the temporary file ...
            _disk_full()  # ... then the write is reported failed

        monkeypatch.setattr(np, "savez", savez)
    elif stage == "figure":
        monkeypatch.setattr("spinlin.report.plotting.plot_simulation", _disk_full)
    else:
        monkeypatch.setattr(os, "fsync", _disk_full)
    code, out, err = run(capsys, *SIM, "--initial", "tilt_deg=30", "--out", str(ok), "--figure", str(fig))
    _assert_one_error(code, out, err, "--figure" if stage == "figure" else "--out")
    assert "No space" in err
    assert _listing(tmp_path) == before


def test_file_size_limit_keeps_the_old_npz(capsys, tmp_path):
    """A real failing write: ``RLIMIT_FSIZE`` of 200 kB in a subprocess, a 0.7 MB ``--out`` (2 s of records).
    Exit 2 with one line naming --out, the earlier small file byte-identical, no temporary file."""
    resource = pytest.importorskip("resource")

    ok = tmp_path / "ok.npz"
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "spinlin", "simulate", "bernardes2023", "--controller", "mnv", "--out", str(ok)]
    assert run(capsys, *cmd[3:], "--duration", "0.05")[0] == 0  # the earlier good file (in-process)
    before = _listing(tmp_path)
    assert len(before["ok.npz"]) < 200_000

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    p = subprocess.run(cmd + ["--duration", "2"], env=env, capture_output=True, text=True, preexec_fn=limit)
    assert p.returncode == 2 and p.stdout == "", p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("spinlin: error: --out") and "File too large" in lines[0], p.stderr
    assert _listing(tmp_path) == before
    assert not any(n.endswith(TMP_SUFFIX) for n in os.listdir(tmp_path))
