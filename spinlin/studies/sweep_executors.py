"""Executors of :mod:`spinlin.studies.sweep`: run a function over items, results in completion order.

One interface, ``map_unordered(fn, items) -> iterator of fn(item)``: :class:`SerialExecutor` (in the
calling process), :class:`ProcessExecutor` (local worker processes, ``concurrent.futures`` with the
``spawn`` start method by default; workers exit when the driver dies) and :class:`DaskExecutor`
(a ``dask.distributed`` scheduler address or client; dask is imported only there).  Small items
are sent in chunks, with a bounded number of chunks in flight.  :func:`make_executor` builds one
from the command-line options.

Imports nothing of spinlin, so worker processes load it quickly.
"""

from __future__ import annotations

import abc
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterable, Iterator

import numpy as np

__all__ = ["Executor", "SerialExecutor", "ProcessExecutor", "DaskExecutor", "make_executor", "default_workers"]


def _apply_chunk(fn: Callable, chunk: list) -> list:
    return [fn(item) for item in chunk]


def _auto_chunksize(n_items: int, workers: int) -> int:
    """About 8 chunks per worker, at most 32 items per chunk."""
    return max(1, min(32, n_items // (8 * max(workers, 1))))


def _chunks(items: list, size: int) -> list[list]:
    return [items[i:i + size] for i in range(0, len(items), size)]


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

