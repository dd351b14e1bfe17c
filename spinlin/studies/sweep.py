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
``default_rng(SeedSequence(seed, spawn_key=(i,)))`` (:func:`point_rng`; the same stream as
``SeedSequence(seed).spawn(n)[i]``), so a point's result depends only on the sweep seed, its
index and its parameters -- never on the executor, the number of workers, the order in
which points are evaluated, nor on whether the sweep was interrupted and resumed.  Records
are JSON with floats written by ``repr`` (shortest string that round-trips exactly) and
non-finite floats / complex numbers encoded explicitly (:func:`encode` / :func:`decode`),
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
completion order: :class:`SerialExecutor`, :class:`ProcessExecutor` (local worker
processes, ``concurrent.futures`` with the ``spawn`` start method by default) and
:class:`DaskExecutor` (a ``dask.distributed`` scheduler address or client).  Small points
are sent in chunks.  Point functions must be importable top-level functions (they are
pickled by reference); for the process executors their module must be importable by the
workers.

The built-in studies of ``spinlin sweep --study`` (saturation probability and Monte Carlo
point functions) live in :mod:`spinlin.studies.sweep_studies`; this module is the generic runner
and imports nothing of spinlin but the version string, so worker processes load it quickly.

The core needs numpy (and tqdm for progress bars); dask is imported only by
:class:`DaskExecutor`.
"""

from __future__ import annotations

import abc
import contextlib
import functools
import hashlib
import json
import math
import os
import pickle
import re
import sys
import tempfile
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

import numpy as np

from .._version import __version__

__all__ = [
    "Sweep",
    "SweepResult",
    "run_sweep",
    "load_results",
    "point_seed",
    "point_rng",
    "grid_points",
    "encode",
    "decode",
    "Executor",
    "SerialExecutor",
    "ProcessExecutor",
    "DaskExecutor",
    "make_executor",
    "FORMAT",
]

#: Format tag of manifests and tables.
FORMAT = "spinlin-sweep/1"
MANIFEST = "manifest.json"
TABLE = "results.json"
POINTS_DIR = "points"
_TMP_PREFIX = ".tmp-"
_RECORD_RE = re.compile(r"^(\d+)\.json$")

PointFunction = Callable[[dict, np.random.Generator], Mapping[str, Any]]


# ---------------------------------------------------------------------------- encoding
_RESERVED = ("__float__", "__complex__")


def encode(obj: Any, where: str = "value") -> Any:
    """Convert ``obj`` to plain JSON types, losslessly.

    Finite floats stay floats (``json`` writes them with ``repr``, which round-trips
    exactly); ``nan``, ``inf`` and ``-inf`` become ``{"__float__": "nan"}`` etc.; complex
    numbers ``{"__complex__": [re, im]}``; numpy scalars and arrays Python numbers and
    (nested) lists; tuples lists.

    Parameters
    ----------
    obj : object
        ``None``, bool, int, float, complex, str, numpy scalars / arrays, and lists,
        tuples and dicts (with ``str`` keys) of these.
    where : str
        Name used in the error message.

    Raises
    ------
    TypeError
        For any other type, a non-``str`` key or a reserved key (``__float__``, ``__complex__``).
    """
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        if math.isfinite(x):
            return x
        return {"__float__": "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")}
    if isinstance(obj, (complex, np.complexfloating)):
        z = complex(obj)
        return {"__complex__": [encode(z.real), encode(z.imag)]}
    if isinstance(obj, np.ndarray):
        return encode(obj.tolist(), where)
    if isinstance(obj, (list, tuple)):
        return [encode(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, Mapping):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f"{where}: key {k!r} is not a str")
            if k in _RESERVED:
                raise TypeError(f"{where}: key {k!r} is reserved for the encoding")
            out[k] = encode(v, f"{where}[{k!r}]")
        return out
    raise TypeError(f"{where}: {type(obj).__name__} is not JSON-serialisable")


def _decode_hook(d: dict) -> Any:
    if len(d) == 1:
        if "__float__" in d:
            return float(d["__float__"])
        if "__complex__" in d:
            re_, im = d["__complex__"]
            return complex(re_, im)
    return d


def decode(obj: Any) -> Any:
    """Inverse of :func:`encode` on parsed JSON (``nan``/``inf``/complex restored)."""
    if isinstance(obj, dict):
        return _decode_hook({k: decode(v) for k, v in obj.items()})
    if isinstance(obj, list):
        return [decode(v) for v in obj]
    return obj


def _dumps(obj: Any) -> str:
    """Compact canonical JSON text of already-encoded data (no NaN literals)."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=False, ensure_ascii=True)


def _loads(text: str) -> Any:
    return json.loads(text, object_hook=_decode_hook)


# ---------------------------------------------------------------------------- seeds
def _check_seed(seed: Any) -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"sweep seed = {seed!r} must be an integer >= 0")
    return int(seed)


def point_seed(seed: int, index: int) -> np.random.SeedSequence:
    """Seed sequence of point ``index`` of a sweep with seed ``seed``.

    ``SeedSequence(seed, spawn_key=(index,))``, identical to ``SeedSequence(seed).spawn(n)[index]``:
    statistically independent streams for different indices.
    """
    return np.random.SeedSequence(_check_seed(seed), spawn_key=(int(index),))


def point_rng(seed: int, index: int) -> np.random.Generator:
    """Generator of point ``index``: ``default_rng(point_seed(seed, index))``."""
    return np.random.default_rng(point_seed(seed, index))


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


def _apply_chunk(fn: Callable, chunk: list) -> list:
    return [fn(item) for item in chunk]


def _auto_chunksize(n_items: int, workers: int) -> int:
    """About 8 chunks per worker, at most 32 items per chunk."""
    return max(1, min(32, n_items // (8 * max(workers, 1))))


def _chunks(items: list, size: int) -> list[list]:
    return [items[i:i + size] for i in range(0, len(items), size)]


# ---------------------------------------------------------------------------- executors
class Executor(abc.ABC):
    """Runs a function over items; results come back in completion order.

    Usable as a context manager (``close`` on exit).
    """

    #: Number of parallel workers (for chunking).
    workers: int = 1

    @abc.abstractmethod
    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        """Yield ``fn(item)`` for every item, in any order."""

    def close(self) -> None:
        """Release the workers (idempotent)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def describe(self) -> str:
        return type(self).__name__


class SerialExecutor(Executor):
    """Evaluate in the calling process, in order (debugging, tiny sweeps)."""

    workers = 1

    def map_unordered(self, fn, items):
        for item in items:
            yield fn(item)

    def describe(self) -> str:
        return "serial"


def _check_workers(workers: Any, what: str = "workers") -> int:
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"{what} = {workers!r} must be an integer >= 1")
    return int(workers)


def _check_chunksize(chunksize: Any) -> int | None:
    if chunksize is not None:
        _check_workers(chunksize, "chunksize")
    return chunksize


def default_workers() -> int:
    """CPUs available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class _WindowedMixin:
    """Submit chunks with a bounded number in flight, yield results as chunks complete."""

    chunksize: int | None
    workers: int

    def _chunk_list(self, items) -> list[list]:
        items = list(items)
        size = self.chunksize or _auto_chunksize(len(items), self.workers)
        return _chunks(items, size)

    def _window(self) -> int:
        return 4 * self.workers


def _orphan_watchdog(sentinel) -> None:
    from multiprocessing.connection import wait as mp_wait

    mp_wait([sentinel])  # returns when the parent's end of the pipe closes, i.e. the driver died
    os._exit(1)


def _worker_init() -> None:
    """Worker-process initializer: exit as soon as the driver process dies.

    ``concurrent.futures`` workers block forever on their task queue if the driver is
    killed without a shutdown (e.g. ``SIGKILL``).  A daemon thread waits on the parent
    sentinel of :func:`multiprocessing.parent_process` (EOF of the pipe from the driver,
    also if the driver died before this worker finished starting) and exits.
    """
    import multiprocessing
    import threading

    parent = multiprocessing.parent_process()
    if parent is None or parent.sentinel is None:  # pragma: no cover - not a multiprocessing child
        return
    threading.Thread(target=_orphan_watchdog, args=(parent.sentinel,), daemon=True,
                     name="spinlin-orphan-watchdog").start()


class ProcessExecutor(_WindowedMixin, Executor):
    """Local worker processes (``concurrent.futures.ProcessPoolExecutor``).

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: the CPUs available).
    chunksize : int, optional
        Points per task (default: about 8 tasks per worker, at most 32 points).
    context : {'spawn', 'forkserver'}
        Start method (never ``fork``: the driver may hold threads, e.g. tqdm's).

    Notes
    -----
    The pool is created on first use and reused until :meth:`close`.  Workers exit by
    themselves if the driver process dies (e.g. ``SIGKILL``).  With ``spawn`` the
    main module is re-imported by each worker: scripts need the
    ``if __name__ == "__main__":`` guard.
    """

    def __init__(self, workers: int | None = None, chunksize: int | None = None, context: str = "spawn"):
        self.workers = default_workers() if workers is None else _check_workers(workers)
        self.chunksize = _check_chunksize(chunksize)
        if context not in ("spawn", "forkserver"):
            raise ValueError(f"context = {context!r} must be 'spawn' or 'forkserver'")
        self.context = context
        self._pool: ProcessPoolExecutor | None = None

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            import multiprocessing

            self._pool = ProcessPoolExecutor(max_workers=self.workers,
                                             mp_context=multiprocessing.get_context(self.context),
                                             initializer=_worker_init)
        return self._pool

    def map_unordered(self, fn, items):
        chunks = iter(self._chunk_list(items))
        pool = self._get_pool()
        pending = set()

        def submit_next() -> None:
            chunk = next(chunks, None)
            if chunk is not None:
                pending.add(pool.submit(_apply_chunk, fn, chunk))

        for _ in range(self._window()):
            submit_next()
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    pending.discard(fut)
                    results = fut.result()
                    submit_next()
                    yield from results
        finally:
            for fut in pending:
                fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def describe(self) -> str:
        return f"{self.workers} local worker process(es)"


class DaskExecutor(_WindowedMixin, Executor):
    """A ``dask.distributed`` cluster.

    Parameters
    ----------
    address : str or distributed.Client
        Scheduler address (e.g. ``'tcp://127.0.0.1:8786'``) or an existing client (not
        closed by :meth:`close`).
    chunksize : int, optional
        Points per task (default as :class:`ProcessExecutor`, from the cluster's thread count).
    timeout : float
        Seconds to wait for the scheduler [s].

    Raises
    ------
    OSError
        If the scheduler cannot be reached within ``timeout``.

    Notes
    -----
    The point function is pickled by reference, so its module must be importable on the
    workers (true for spinlin's built-in point functions).
    """

    def __init__(self, address, chunksize: int | None = None, timeout: float = 10.0):
        from distributed import Client

        self.chunksize = _check_chunksize(chunksize)
        if isinstance(address, Client):
            self._client, self._own = address, False
        else:
            if not isinstance(address, str) or not address:
                raise ValueError(f"dask scheduler address = {address!r} must be a non-empty string")
            try:
                self._client = Client(address, timeout=timeout, set_as_default=False)
            except OSError:
                raise
            except Exception as exc:  # e.g. ValueError of a malformed address: keep the type family
                raise OSError(f"cannot connect to the dask scheduler at {address!r}: {exc}") from exc
            self._own = True
        self.address = self._client.scheduler.address

    @property
    def workers(self) -> int:  # type: ignore[override]
        return max(1, sum(self._client.nthreads().values()))

    @property
    def client(self):
        return self._client

    def map_unordered(self, fn, items):
        from distributed import as_completed

        chunks = iter(self._chunk_list(items))
        client = self._client
        futures = []
        for _ in range(self._window()):
            chunk = next(chunks, None)
            if chunk is None:
                break
            futures.append(client.submit(_apply_chunk, fn, chunk, pure=False))
        queue = as_completed(futures, loop=client.loop)
        live = set(futures)
        try:
            for fut in queue:
                live.discard(fut)
                results = fut.result()
                fut.release()
                chunk = next(chunks, None)
                if chunk is not None:
                    new = client.submit(_apply_chunk, fn, chunk, pure=False)
                    live.add(new)
                    queue.add(new)
                yield from results
        finally:
            if live:
                client.cancel(list(live))

    def close(self) -> None:
        if self._own and self._client is not None:
            self._client.close()
            self._client = None

    def describe(self) -> str:
        return f"dask cluster at {self.address}"


def make_executor(workers: int | None = None, dask_scheduler: str | None = None) -> Executor:
    """Executor from the command-line options (``--workers``, ``--dask-scheduler``).

    ``dask_scheduler`` -> :class:`DaskExecutor`; ``workers == 1`` -> :class:`SerialExecutor`;
    otherwise :class:`ProcessExecutor` ``(workers)``.
    """
    if dask_scheduler is not None:
        if workers is not None:
            raise ValueError("--workers and --dask-scheduler are exclusive (the cluster has its own workers)")
        return DaskExecutor(dask_scheduler)
    if workers is not None and _check_workers(workers, "--workers") == 1:
        return SerialExecutor()
    return ProcessExecutor(workers)


# ---------------------------------------------------------------------------- storage
def _fsync_dir(path: Path) -> None:
    if os.name != "posix":  # pragma: no cover
        return
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some filesystems refuse
        pass
    finally:
        os.close(fd)


def _atomic_write(path: Path, text: str, sync_dir: bool = False) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same dir, fsync, ``os.replace``)."""
    fd, tmp = tempfile.mkstemp(prefix=_TMP_PREFIX + path.name + ".", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    if sync_dir:
        _fsync_dir(path.parent)


def _record_name(index: int) -> str:
    return f"{index:06d}.json"


@contextlib.contextmanager
def _lock(out: Path):
    """Advisory exclusive lock on ``out/.lock`` (POSIX; released by the OS if the process dies)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    with open(out / ".lock", "a") as fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OSError(f"sweep directory {str(out)!r} is in use by another run") from None
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _read_json(path: Path, what: str) -> Any:
    try:
        return _loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} {str(path)!r} is not valid JSON ({exc}); delete it to recompute") from None


def _check_manifest(found: Any, expected: dict, path: Path) -> None:
    if not isinstance(found, dict):
        raise ValueError(f"{str(path)!r} is not a sweep manifest")
    diffs = [f"{k} {found.get(k)!r} (stored) != {v!r} (this sweep)"
             for k, v in expected.items() if found.get(k) != v]
    if diffs:
        raise ValueError(f"cannot resume: {str(path)!r} does not match this sweep: " + "; ".join(diffs)
                         + " -- use a new output directory or the original sweep")


def _existing_records(points_dir: Path, sweep: Sweep) -> dict[int, tuple[str, str]]:
    """Validated ``(record text, status)`` already on disk, by index; stale temporary files removed."""
    found: dict[int, tuple[str, str]] = {}
    n = len(sweep.points)
    for entry in os.scandir(points_dir):
        if entry.name.startswith(_TMP_PREFIX):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
            continue
        m = _RECORD_RE.match(entry.name)
        if not m:
            continue
        index = int(m.group(1))
        path = Path(entry.path)
        if index >= n or entry.name != _record_name(index):
            raise ValueError(f"record {str(path)!r} does not belong to this sweep of {n} points")
        text = path.read_text(encoding="utf-8").strip()
        try:
            rec = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"record {str(path)!r} is not valid JSON ({exc}); delete it to recompute") from None
        if (not isinstance(rec, dict) or rec.get("index") != index
                or _dumps(rec.get("point")) != _dumps(sweep._encoded[index])
                or rec.get("status") not in ("ok", "failed")):
            raise ValueError(f"record {str(path)!r} does not match point {index} of this sweep")
        found[index] = (text, rec["status"])
    return found


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class SweepResult:
    """Outcome of :func:`run_sweep` (or :func:`load_results`).

    Attributes
    ----------
    out_dir : Path
    table_path : Path
        ``OUT/results.json``.
    manifest : dict
    records : list of dict
        In index order: ``index``, ``point``, ``status`` (``'ok'`` / ``'failed'``),
        ``result`` (dict or ``None``), ``error`` (``None`` or dict with ``type``, ``message``,
        ``traceback``); decoded (``nan``/``inf`` as floats).
    n_computed, n_resumed : int
        Points evaluated by this call / found on disk.
    seconds : float
        Wall time of this call [s].
    """

    out_dir: Path
    table_path: Path
    manifest: dict
    records: list
    n_computed: int = 0
    n_resumed: int = 0
    seconds: float = 0.0

    @property
    def n_points(self) -> int:
        return len(self.records)

    @property
    def failed(self) -> list[dict]:
        """Records of the failed points."""
        return [r for r in self.records if r["status"] != "ok"]

    @property
    def n_failed(self) -> int:
        return len(self.failed)

    def column(self, key: str, source: str = "result") -> np.ndarray:
        """Float array of ``record[source][key]`` over the points (NaN where failed or missing).

        Parameters
        ----------
        key : str
            Result (or point parameter) name.
        source : {'result', 'point'}
        """
        if source not in ("result", "point"):
            raise ValueError(f"source = {source!r} must be 'result' or 'point'")
        out = np.full(len(self.records), np.nan)
        for i, r in enumerate(self.records):
            d = r.get(source) or {}
            if key in d and d[key] is not None:
                out[i] = float(d[key])
        return out


def load_results(out_dir: str | os.PathLike) -> SweepResult:
    """Read ``OUT/results.json`` of a finished sweep.

    Raises
    ------
    OSError
        If the table does not exist (the sweep did not finish: resume it).
    ValueError
        If it is not a sweep table.
    """
    out = Path(out_dir)
    obj = _read_json(out / TABLE, "table")
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        raise ValueError(f"{str(out / TABLE)!r} is not a {FORMAT} table")
    return SweepResult(out, out / TABLE, obj["manifest"], obj["records"])


def _table_text(manifest: dict, texts: list[str], n_failed: int) -> str:
    head = _dumps({"format": FORMAT, "manifest": manifest, "n_points": len(texts), "n_failed": n_failed})
    return head[:-1] + ',"records":[\n' + ",\n".join(texts) + "\n]}\n"


# ---------------------------------------------------------------------------- runner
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
        Default: :class:`ProcessExecutor` with one process per CPU (at most one per
        missing point), closed on return.  A given executor is not closed.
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
    from tqdm.auto import tqdm

    if not isinstance(sweep, Sweep):
        raise ValueError(f"sweep = {sweep!r} must be a spinlin.studies.sweep.Sweep")
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    points_dir = out / POINTS_DIR
    expected = sweep.manifest()
    with _lock(out):
        mpath = out / MANIFEST
        if mpath.exists():
            if not resume:
                raise FileExistsError(f"{str(out)!r} already holds a sweep; resume it or use a new directory")
            _check_manifest(_read_json(mpath, "manifest"), expected, mpath)
        else:
            _atomic_write(mpath, json.dumps(expected, indent=1) + "\n", sync_dir=True)
        points_dir.mkdir(exist_ok=True)
        done = _existing_records(points_dir, sweep)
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
        finally:
            if own:
                executor.close()
        texts = [done[i][0] for i in range(len(sweep.points))]
        table = out / TABLE
        _atomic_write(table, _table_text(expected, texts, n_failed), sync_dir=True)
    records = [decode(json.loads(t)) for t in texts]
    return SweepResult(out, table, expected, records, n_computed=len(todo), n_resumed=n_resumed,
                       seconds=time.perf_counter() - t0)
