"""Sweeps: one runner for every grid and Monte Carlo study (seeded, resumable, executor-agnostic).

A :class:`Sweep` is a point function ``fn(point, rng) -> dict``, a list of points (dicts
of JSON-serialisable parameters), a name and a sweep seed.  :func:`run_sweep` evaluates
every point on an executor and stores one record per point in an output directory::

    OUT/manifest.json      sweep name, seed, point count and SHA-256 of the point list,
                           point function (module:qualname), spinlin version
    OUT/points/000123.json one record per point: index, point, status ('ok' / 'failed'),
                           result (the dict returned by fn) or error (type, message, traceback)
    OUT/results.json       the table: manifest + every record in index order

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
whose rename is lost in a power cut is simply recomputed on resume.)  ``resume=True``
checks the manifest against the sweep (``ValueError`` naming every mismatch), removes
stale temporary files, validates the existing records and evaluates only the missing
points.  An advisory lock (``OUT/.lock``, POSIX) stops two runs writing the same directory.

Failures.  A point function that raises is recorded as a failed point with the error
(the sweep continues).  Executor failures (a worker process killed, the dask scheduler
lost) propagate: the records written so far stay valid and ``resume=True`` continues.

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
                            _dumps, _existing_records, _lock, _read_json, _record_name, _table_text, decode, encode,
                            point_rng)

__all__ = ["Sweep", "grid_points", "run_sweep"]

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

    Raises
    ------
    ValueError
        On an empty name, a negative or non-integer seed, or a point that is not a dict of
        serialisable values (the message names the point index).
    """

    name: str
    fn: PointFunction
    points: Sequence[Mapping[str, Any]]
    seed: int = 0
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
        """The manifest stored in (and checked against) ``OUT/manifest.json``."""
        return {"format": FORMAT, "name": self.name, "seed": self.seed, "n_points": len(self.points),
                "points_sha256": self.points_sha256, "function": self.function_name,
                "spinlin_version": __version__}

    def run(self, out_dir: str | os.PathLike, **kwargs) -> "SweepResult":
        """Shorthand for :func:`run_sweep` ``(self, out_dir, **kwargs)``."""
        return run_sweep(self, out_dir, **kwargs)


def grid_points(base: Mapping[str, Any] | None = None, **axes: Sequence[Any]) -> list[dict]:
    """Cartesian grid of points: ``base`` updated with every combination of ``axes``.

    The last axis varies fastest (``itertools.product`` order).  Values are converted
    to plain Python numbers.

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
    return [{**base, **dict(zip(names, combo))} for combo in itertools.product(*values)]


# ---------------------------------------------------------------------------- evaluation
def _evaluate(fn: PointFunction, seed: int, item: tuple[int, dict, Any]) -> tuple[int, str, str]:
    """Evaluate one point in a worker; return ``(index, status, record JSON text)``.

    Exceptions of ``fn`` (and a result that is not a dict of serialisable values) give a
    failed record.
    """
    index, point, point_enc = item
    rec: dict[str, Any] = {"index": index, "point": point_enc}
    try:
        result = fn(dict(point), point_rng(seed, index))
        if not isinstance(result, Mapping):
            raise TypeError(f"point function returned {type(result).__name__}, expected a dict")
        rec.update(status="ok", result=encode(dict(result), "result"), error=None)
    except Exception as exc:  # noqa: BLE001 - recorded, the sweep continues
        rec.update(status="failed", result=None,
                   error={"type": type(exc).__name__, "message": str(exc),
                          "traceback": traceback.format_exc(limit=-8)})
    return index, rec["status"], _dumps(rec)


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
        Output directory (created).
    executor : Executor, optional
        Default: :class:`~spinlin.studies.sweep_executors.ProcessExecutor` with one process per CPU
        (at most one per missing point), closed on return.  A given executor is not closed.
    resume : bool
        Continue a sweep already started in ``out_dir``: the manifest must match; points
        with a record are not re-evaluated.  Without a manifest the sweep starts afresh.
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
        ``out_dir`` holds a sweep and ``resume`` is false.
    ValueError
        Manifest mismatch on resume (every differing field named), or a corrupt record.
    OSError
        The directory is locked by another run, or cannot be written.
    """
    if not isinstance(sweep, Sweep):
        raise ValueError(f"sweep = {sweep!r} must be a spinlin.studies.sweep.Sweep")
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
    records = [decode(json.loads(t)) for t in texts]
    return SweepResult(out, table, expected, records, n_computed=len(todo), n_resumed=n_resumed,
                       seconds=time.perf_counter() - t0)


def _start_or_resume(out: Path, points_dir: Path, sweep: Sweep, expected: dict, resume: bool) -> dict:
    """Write the manifest of a new sweep, or check it on ``resume``; the validated records on disk."""
    mpath = out / MANIFEST
    if mpath.exists():
        if not resume:
            raise FileExistsError(f"{str(out)!r} already holds a sweep; resume it or use a new directory")
        _check_manifest(_read_json(mpath, "manifest"), expected, mpath)
    else:
        _atomic_write(mpath, json.dumps(expected, indent=1) + "\n", sync_dir=True)
    points_dir.mkdir(exist_ok=True)
    return _existing_records(points_dir, sweep)


def _evaluate_missing(sweep: Sweep, todo: list, executor, points_dir: Path, done: dict, n_failed: int,
                      n_resumed: int, quiet: bool) -> int:
    """Evaluate the points ``todo`` on ``executor``, write each record as it arrives and add it to
    ``done`` (in place), with a progress bar; returns the number of failed points."""
    from tqdm.auto import tqdm

    with tqdm(total=len(sweep.points), initial=n_resumed, desc=sweep.name, unit="pt",
              disable=quiet, dynamic_ncols=True, file=sys.stderr, smoothing=0.1) as bar:
        if todo:
            task = functools.partial(_evaluate, sweep.fn, sweep.seed)
            items = [(i, sweep.points[i], sweep._encoded[i]) for i in todo]
            for index, status, text in executor.map_unordered(task, items):
                _atomic_write(points_dir / _record_name(index), text + "\n")
                done[index] = (text, status)
                if status != "ok":
                    n_failed += 1
                    bar.set_postfix(failed=n_failed, refresh=False)
                bar.update(1)
    return n_failed
