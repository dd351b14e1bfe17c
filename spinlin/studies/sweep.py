"""Sweeps: one runner for every grid and Monte Carlo study (seeded, resumable, executor-agnostic).

A :class:`Sweep` is a point function ``fn(point, rng) -> dict``, a list of points (dicts
of JSON-serialisable parameters), a name, a sweep seed and optional ``inputs`` (provenance of
the points: for ``spinlin sweep`` the study, the vehicle and a hash of its parameters, the grid
and the repeat count).  :func:`run_sweep` evaluates every point on an executor and stores one
record per point in an output directory (format ``spinlin-sweep/2``, see
:mod:`spinlin.studies.sweep_records`)::

    OUT/manifest.json      sweep name, seed, point count and SHA-256 of the point list,
                           point function (module:qualname), spinlin version, inputs, and
                           the sweep fingerprint 'sweep' (SHA-256 of all of these but the name)
    OUT/points/000123.json one record per point: index, point, status ('ok' / 'failed'),
                           result (the dict returned by fn) or error (type, message, traceback),
                           'sweep' (the fingerprint) and 'sha256' (checksum of the record)
    OUT/results.json       the table: manifest + every record in index order (strict JSON)

Reproducibility.  Point ``i`` gets its own generator
``default_rng(SeedSequence(seed, spawn_key=(i,)))`` (:func:`~spinlin.studies.sweep_records.point_rng`; the same stream as
``SeedSequence(seed).spawn(n)[i]``), so a point's result depends only on the sweep seed, its
index and its parameters -- never on the executor, the number of workers, the order in
which points are evaluated, nor on whether the sweep was interrupted and resumed.  Records
are JSON with floats written by ``repr`` (shortest string that round-trips exactly) and
non-finite floats / complex numbers encoded explicitly (:func:`~spinlin.studies.sweep_records.encode` /
:func:`~spinlin.studies.sweep_records.decode`),
and the table is assembled from the record files byte for byte, so ``results.json`` is
bit-identical for serial, process-pool and dask runs and for interrupted + resumed runs.

Crash safety.  Only the driver process writes files.  Every file is written to a
temporary name in the same directory, flushed and ``fsync``-ed, then moved into place
with ``os.replace`` (atomic on POSIX and Windows), so a reader -- or a sweep resumed after
``SIGKILL`` or a power cut -- sees either no record or a complete one, never a partial
file.  (The directory itself is fsync-ed only for the manifest and the table: a record
whose rename is lost in a power cut is simply recomputed on resume.)  An advisory lock
(``OUT/.lock``, POSIX) stops two runs writing the same directory.

Resume never mixes sweeps.  ``resume=True`` refuses a manifest that differs from the sweep
(:class:`~spinlin.studies.sweep_records.SweepMismatchError` naming every differing field, ``inputs``
key by key); without a manifest, a table left in the directory is checked the same way.  Then
every record on disk must prove it belongs to this sweep: a record with another fingerprint
(the manifest was deleted and the sweep changed) is refused with the count of such records --
never silently reused, nor silently overwritten; a record that is not strict UTF-8 JSON, breaks
the record schema or fails its checksum is refused naming the file and the rule ("delete it to
recompute").  Only then is the manifest (re)written and are the missing points evaluated.
Without ``resume``, a directory holding a manifest, a table or records is refused.

Failures.  A point function that raises is recorded as a failed point with the error
(the sweep continues).  Executor failures (a worker process killed, the dask scheduler
lost) propagate: the records written so far stay valid and ``resume=True`` continues.

Memory.  The driver holds every point and record.  :func:`grid_points` refuses (before building
anything) a grid whose point dicts alone would exceed :data:`MEMORY_FRACTION` of the physical
memory, and :func:`check_memory` lets a caller refuse a sweep from its estimated size per point.

Executors share one interface, ``map_unordered(fn, items) -> iterator of fn(item)`` in
completion order (:mod:`spinlin.studies.sweep_executors`): ``SerialExecutor``, ``ProcessExecutor``
(local worker processes, ``concurrent.futures`` with the ``spawn`` start method by default) and
``DaskExecutor`` (a ``dask.distributed`` scheduler address or client).  Small points
are sent in chunks.  Point functions must be importable top-level functions (they are
pickled by reference); for the process executors their module must be importable by the
workers.

The built-in studies of ``spinlin sweep --study`` (saturation probability and Monte Carlo
point functions) live in :mod:`spinlin.studies.sweep_studies`; this module is the generic runner
(the sweep specification and :func:`run_sweep`), the records, seeds and storage are in
:mod:`spinlin.studies.sweep_records` and the executors in :mod:`spinlin.studies.sweep_executors`.
The three import nothing of spinlin but the version string, so worker processes load them quickly.

The core needs numpy (and tqdm for progress bars); dask is imported only by ``DaskExecutor``.
"""
from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import pickle
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .._version import __version__
from .sweep_executors import Executor, ProcessExecutor, SerialExecutor, default_workers
from .sweep_records import (FORMAT, MANIFEST, POINTS_DIR, TABLE, SweepResult, _atomic_write, _check_manifest, _check_seed,
                            _existing_records, _has_records, _lock, _read_json, _record_name, _record_text, _short,
                            _strict_loads, _table_manifest, _table_text, decode, encode, fingerprint, point_rng)

__all__ = ["Sweep", "grid_points", "run_sweep", "check_memory", "MEMORY_FRACTION"]

PointFunction = Callable[[dict, np.random.Generator], Mapping[str, Any]]


# ---------------------------------------------------------------------------- sweep spec
def _function_name(fn: Callable) -> str:
    mod = getattr(fn, "__module__", None)
    qual = getattr(fn, "__qualname__", None)
    if not mod or not qual:
        raise ValueError(f"point function {fn!r} must be a named function")
    return f"{mod}:{qual}"


@dataclass(frozen=True)
class Sweep:
    """Specification of a sweep.

    Parameters
    ----------
    name : str
        Sweep name (progress-bar label, stored in the manifest).
    fn : callable
        Point function ``fn(point: dict, rng: numpy.random.Generator) -> dict``; a
        top-level function of an importable module so that it pickles by reference.
    points : sequence of dict
        Parameters of each point (``str`` keys, JSON-serialisable values, see :func:`encode`).
    seed : int
        Sweep seed (>= 0); point ``i`` uses :func:`point_rng` ``(seed, i)``.
    inputs : mapping, optional
        Provenance of the points (``str`` keys, JSON-serialisable values), stored in the
        manifest and part of the fingerprint, e.g. ``{"study": "saturation", "vehicle":
        "/abs/v.toml", "vehicle_sha256": "...", "grid": [...], "repeat": 1}``: a resume with
        different inputs is refused naming each changed key.

    Raises
    ------
    ValueError
        On an empty name, a negative or non-integer seed, a point that is not a dict of
        serialisable values (the message names the point index), or inputs that are not a
        dict of serialisable values.
    """

    name: str
    fn: PointFunction
    points: Sequence[Mapping[str, Any]]
    seed: int = 0
    inputs: Mapping[str, Any] | None = None
    _encoded: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"sweep name = {self.name!r} must be a non-empty string")
        if not callable(self.fn):
            raise ValueError(f"point function {self.fn!r} is not callable")
        object.__setattr__(self, "seed", _check_seed(self.seed))
        pts = list(self.points)
        enc = []
        for i, p in enumerate(pts):
            if not isinstance(p, Mapping):
                raise ValueError(f"point {i} = {p!r} must be a dict of parameters")
            try:
                enc.append(encode(dict(p), f"point {i}"))
            except TypeError as exc:
                raise ValueError(str(exc)) from None
        object.__setattr__(self, "points", tuple(dict(p) for p in pts))
        object.__setattr__(self, "_encoded", tuple(enc))
        inputs = {} if self.inputs is None else self.inputs
        if not isinstance(inputs, Mapping):
            raise ValueError(f"sweep inputs = {_short(inputs)} must be a dict of provenance values")
        try:
            object.__setattr__(self, "inputs", encode(dict(inputs), "sweep inputs"))
        except TypeError as exc:
            raise ValueError(str(exc)) from None

    @property
    def function_name(self) -> str:
        """``module:qualname`` of the point function."""
        return _function_name(self.fn)

    @property
    def points_sha256(self) -> str:
        """SHA-256 of the canonical JSON of the (encoded) point list."""
        text = json.dumps(list(self._encoded), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()

    def manifest(self) -> dict:
        """The manifest stored in (and checked against) ``OUT/manifest.json``, with its fingerprint ``sweep``."""
        m = {"format": FORMAT, "name": self.name, "seed": self.seed, "n_points": len(self.points),
             "points_sha256": self.points_sha256, "function": self.function_name,
             "spinlin_version": __version__, "inputs": dict(self.inputs)}
        m["sweep"] = fingerprint(m)
        return m

    @property
    def fingerprint(self) -> str:
        """SHA-256 fingerprint of the sweep (every manifest field but the name), carried by each record."""
        return self.manifest()["sweep"]

    def run(self, out_dir: str | os.PathLike, **kwargs) -> "SweepResult":
        """Shorthand for :func:`run_sweep` ``(self, out_dir, **kwargs)``."""
        return run_sweep(self, out_dir, **kwargs)


#: Largest share of the physical memory a sweep may plan to hold in the driver process.
MEMORY_FRACTION = 0.5
_FALLBACK_MEMORY = 8 << 30  # [bytes] when the physical memory is unknown


def _memory_limit() -> tuple[int, str]:
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        total = 0
    if total <= 0:  # pragma: no cover
        return _FALLBACK_MEMORY, _fmt_bytes(_FALLBACK_MEMORY)
    limit = int(total * MEMORY_FRACTION)
    return limit, f"{_fmt_bytes(limit)} ({MEMORY_FRACTION:g} x the physical memory)"


def _fmt_bytes(n: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def check_memory(n_points: int, bytes_per_point: float, what: str = "the sweep") -> int:
    """Refuse a sweep whose points and records would not fit in memory, before building it.

    Parameters
    ----------
    n_points : int
        Number of points (product of the grid axis lengths times the repeat count).
    bytes_per_point : float
        Driver memory per point [bytes]: the point dicts (as given and encoded), the record
        text and the decoded record of the result (see ``spinlin sweep``'s estimate).
    what : str
        Name of the sweep in the message.

    Returns
    -------
    int
        The estimate [bytes].

    Raises
    ------
    ValueError
        If ``n_points * bytes_per_point`` exceeds :data:`MEMORY_FRACTION` of the physical memory
        (the message gives the estimate and the limit).
    """
    estimate = int(n_points) * float(bytes_per_point)
    limit, words = _memory_limit()
    if estimate > limit:
        raise ValueError(f"{what} has {n_points:,} points: about {_fmt_bytes(estimate)} in memory "
                         f"({_fmt_bytes(bytes_per_point)} per point), more than the limit of {words}; "
                         "split it into smaller sweeps")
    return int(estimate)


def grid_points(base: Mapping[str, Any] | None = None, **axes: Sequence[Any]) -> list[dict]:
    """Cartesian grid of points: ``base`` updated with every combination of ``axes``.

    The last axis varies fastest (``itertools.product`` order).  Values are converted
    to plain Python numbers.

    Raises
    ------
    ValueError
        If the point dicts would exceed the memory limit of :func:`check_memory` (checked
        from the axis lengths before any point is built).

    Examples
    --------
    >>> grid_points({"vehicle": "monospinner"}, mass=[0.2, 0.3], sigma_actuator=[0.1])
    [{'vehicle': 'monospinner', 'mass': 0.2, 'sigma_actuator': 0.1}, {'vehicle': 'monospinner', 'mass': 0.3, 'sigma_actuator': 0.1}]
    """
    import itertools

    base = dict(base or {})
    names = list(axes)
    values = [[v.item() if isinstance(v, np.generic) else v for v in np.asarray(axes[k], dtype=object).ravel()]
              for k in names]
    n = math.prod(len(v) for v in values)
    if n:  # a dict per point plus its list slot [bytes]
        check_memory(n, sys.getsizeof({**base, **{k: 0.0 for k in names}}) + 8, "the grid")
    return [{**base, **dict(zip(names, combo))} for combo in itertools.product(*values)]


# ---------------------------------------------------------------------------- evaluation
def _evaluate(fn: PointFunction, seed: int, sweep_fp: str, item: tuple[int, dict, Any]) -> tuple[int, str, str]:
    """Evaluate one point in a worker; return ``(index, status, record JSON text)``.

    Exceptions of ``fn`` (and a result that is not a dict of serialisable values) give a
    failed record.  The record carries the sweep fingerprint ``sweep_fp`` and its checksum.
    """
    index, point, point_enc = item
    try:
        result = fn(dict(point), point_rng(seed, index))
        if not isinstance(result, Mapping):
            raise TypeError(f"point function returned {type(result).__name__}, expected a dict")
        status, result, error = "ok", encode(dict(result), "result"), None
    except Exception as exc:  # noqa: BLE001 - recorded, the sweep continues
        status, result = "failed", None
        error = {"type": type(exc).__name__, "message": str(exc), "traceback": traceback.format_exc(limit=-8)}
    return index, status, _record_text(index, point_enc, status, result, error, sweep_fp)


def run_sweep(
    sweep: Sweep,
    out_dir: str | os.PathLike,
    *,
    executor: Executor | None = None,
    resume: bool = False,
    retry_failed: bool = False,
    quiet: bool = False,
) -> SweepResult:
    """Evaluate every point of ``sweep`` and write the records and the table under ``out_dir``.

    Parameters
    ----------
    sweep : Sweep
    out_dir : path
        Output directory (created; not empty: ``""`` would be the current directory).
    executor : Executor, optional
        Default: :class:`~spinlin.studies.sweep_executors.ProcessExecutor` with one process per CPU
        (at most one per missing point), closed on return.  A given executor is not closed.
    resume : bool
        Continue a sweep already started in ``out_dir``: the manifest must match and every
        record on disk must belong to this sweep (see the module docstring); points with a
        record are not re-evaluated.  Without a manifest the sweep starts afresh (keeping the
        records that prove they belong to it).
    retry_failed : bool
        With ``resume``: evaluate failed points again.
    quiet : bool
        No progress bar (otherwise tqdm on stderr with rate and ETA).

    Returns
    -------
    SweepResult

    Raises
    ------
    FileExistsError
        ``out_dir`` holds a sweep (manifest, table or records) and ``resume`` is false.
    ValueError
        An empty ``out_dir``; a manifest (or table) mismatch on resume
        (:class:`~spinlin.studies.sweep_records.SweepMismatchError`, every differing field named);
        records of another sweep (counted); a corrupt, malformed or tampered record (named).
    OSError
        The directory is locked by another run, or cannot be written.
    """
    if not isinstance(sweep, Sweep):
        raise ValueError(f"sweep = {sweep!r} must be a spinlin.studies.sweep.Sweep")
    if isinstance(out_dir, (str, os.PathLike)) and not os.fspath(out_dir).strip():
        raise ValueError(f"out_dir = {_short(out_dir)} must name a directory (an empty path would write the sweep "
                         "into the current directory)")
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    points_dir = out / POINTS_DIR
    expected = sweep.manifest()
    with _lock(out):
        done = _start_or_resume(out, points_dir, sweep, expected, resume)
        if retry_failed:
            done = {i: ts for i, ts in done.items() if ts[1] == "ok"}
        todo = [i for i in range(len(sweep.points)) if i not in done]
        n_resumed = len(done)

        own = executor is None and bool(todo)
        if own:
            executor = ProcessExecutor(min(default_workers(), len(todo)))
        elif todo and not isinstance(executor, Executor):
            raise ValueError(f"executor = {executor!r} must be a spinlin.studies.sweep.Executor")
        if todo and not isinstance(executor, SerialExecutor):
            try:
                pickle.dumps(sweep.fn)
            except Exception as exc:
                raise ValueError(f"point function {sweep.function_name} cannot be sent to worker processes "
                                 f"({exc}); use a top-level function of an importable module") from None
        n_failed = sum(1 for _, status in done.values() if status != "ok")
        try:
            n_failed = _evaluate_missing(sweep, todo, executor, points_dir, done, n_failed, n_resumed, quiet)
        finally:
            if own:
                executor.close()
        texts = [done[i][0] for i in range(len(sweep.points))]
        table = out / TABLE
        _atomic_write(table, _table_text(expected, texts, n_failed), sync_dir=True)
    records = [decode(_strict_loads(t)) for t in texts]
    return SweepResult(out, table, expected, records, n_computed=len(todo), n_resumed=n_resumed,
                       seconds=time.perf_counter() - t0)


def _start_or_resume(out: Path, points_dir: Path, sweep: Sweep, expected: dict, resume: bool) -> dict:
    """Check what ``out`` holds against the sweep, then write its manifest; the validated records on disk.

    The records are checked before the manifest is written, so a refused resume changes nothing.
    """
    mpath, table = out / MANIFEST, out / TABLE
    has_manifest = mpath.exists()
    if not resume and (has_manifest or table.exists() or _has_records(points_dir)):
        raise FileExistsError(f"{str(out)!r} already holds a sweep; resume it or use a new directory")
    if has_manifest:
        _check_manifest(_read_json(mpath, "manifest"), expected, mpath)
    elif table.exists():  # manifest deleted: the table still says which sweep it is
        _check_manifest(_table_manifest(table), expected, table)
    done = _existing_records(points_dir, sweep, expected["sweep"]) if points_dir.is_dir() else {}
    if not has_manifest:
        _atomic_write(mpath, json.dumps(expected, indent=1, allow_nan=False) + "\n", sync_dir=True)
    points_dir.mkdir(exist_ok=True)
    return done


def _evaluate_missing(sweep: Sweep, todo: list, executor, points_dir: Path, done: dict, n_failed: int,
                      n_resumed: int, quiet: bool) -> int:
    """Evaluate the points ``todo`` on ``executor``, write each record as it arrives and add it to
    ``done`` (in place), with a progress bar; returns the number of failed points."""
    from tqdm.auto import tqdm

    with tqdm(total=len(sweep.points), initial=n_resumed, desc=sweep.name, unit="pt",
              disable=quiet, dynamic_ncols=True, file=sys.stderr, smoothing=0.1) as bar:
        if todo:
            task = functools.partial(_evaluate, sweep.fn, sweep.seed, sweep.fingerprint)
            items = [(i, sweep.points[i], sweep._encoded[i]) for i in todo]
            for index, status, text in executor.map_unordered(task, items):
                _atomic_write(points_dir / _record_name(index), text + "\n")
                done[index] = (text, status)
                if status != "ok":
                    n_failed += 1
                    bar.set_postfix(failed=n_failed, refresh=False)
                bar.update(1)
    return n_failed
