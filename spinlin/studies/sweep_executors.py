"""Executors of :mod:`spinlin.studies.sweep`: run a function over items, results in completion order.

One interface, ``map_unordered(fn, items) -> iterator of fn(item)``: :class:`SerialExecutor` (in the
calling process), :class:`ProcessExecutor` (local worker processes, ``concurrent.futures`` with the
``spawn`` start method by default; workers exit when the driver dies) and :class:`DaskExecutor`
(a ``dask.distributed`` scheduler address or client; dask is imported only there; the connection,
handshake included, is bounded by one timeout).  Small items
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

__all__ = ["Executor", "SerialExecutor", "ProcessExecutor", "DaskExecutor", "make_executor", "default_workers",
           "DASK_CONNECT_TIMEOUT"]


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


#: Seconds [s] a :class:`DaskExecutor` waits for the scheduler, handshake and identity included.
DASK_CONNECT_TIMEOUT = 8.0


async def _scheduler_identity(address: str, timeout: float) -> Any:
    """Connect to ``address``, complete the dask handshake and ask for its identity."""
    from distributed.comm import connect
    from distributed.core import send_recv

    comm = await connect(address, timeout=timeout)
    try:
        return await send_recv(comm, op="identity")
    finally:
        await comm.close()


def _probe_scheduler(address: str, timeout: float) -> None:
    """Check within ``timeout`` seconds in total that a dask scheduler answers at ``address``.

    ``distributed.Client`` bounds the TCP connection by its timeout but not the handshake
    that follows (dask/distributed#7698), so a port where something else listens (a plain
    TCP server, an HTTP server) hangs it forever, and a malformed address leaves a client
    whose ``__del__`` stalls 20 s.  This probe runs the connection, the handshake and an
    ``identity`` request under one deadline, on its own event loop in a daemon thread (so
    it works inside a running loop and can never keep the process alive).

    Raises
    ------
    ValueError
        The address is malformed (unknown scheme, no port).
    OSError
        Nothing answers, something that is not a dask scheduler answers, or no answer in time.
    """
    import asyncio
    import threading

    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import get_backend

    try:
        scheme, loc = parse_address(address)
        get_backend(scheme)
        if scheme in ("tcp", "tls"):
            parse_host_port(loc)
    except ValueError as exc:
        raise ValueError(f"dask scheduler address {address!r} is malformed ({exc}); expected e.g. "
                         "tcp://127.0.0.1:8786") from None
    box: dict[str, Any] = {}

    def probe() -> None:
        try:
            box["identity"] = asyncio.run(asyncio.wait_for(_scheduler_identity(address, timeout), timeout))
        except BaseException as exc:  # noqa: BLE001 - reported by the caller
            box["error"] = exc

    thread = threading.Thread(target=probe, daemon=True, name="spinlin-dask-probe")
    thread.start()
    thread.join(timeout + 2.0)
    exc = box.get("error")
    if thread.is_alive() or isinstance(exc, asyncio.TimeoutError):
        raise OSError(f"no dask scheduler answered at {address!r} within {timeout:g} s (something accepts "
                      "connections there but does not complete the dask handshake)")
    if exc is not None:
        detail = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise OSError(f"cannot connect to the dask scheduler at {address!r}: {detail}")
    identity = box.get("identity")
    kind = identity.get("type") if isinstance(identity, dict) else None
    if kind != "Scheduler":
        raise OSError(f"{address!r} answers as a dask {kind or 'peer'}, not a scheduler: give the scheduler's "
                      "address")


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
        Seconds to wait for the scheduler [s]: the connection, the dask handshake and an
        identity request are bounded together (:data:`DASK_CONNECT_TIMEOUT` by default).

    Raises
    ------
    ValueError
        If the address is malformed, ``timeout`` is not a finite number > 0, or dask.distributed
        is not installed.
    OSError
        If no dask scheduler answers at the address within ``timeout`` (also when something
        else listens there).

    Notes
    -----
    The point function is pickled by reference, so its module must be importable on the
    workers (true for spinlin's built-in point functions).
    """

    def __init__(self, address, chunksize: int | None = None, timeout: float | None = None):
        try:
            from distributed import Client
        except ImportError:
            raise ValueError("the dask executor needs dask.distributed: pip install distributed") from None

        self.chunksize = _check_chunksize(chunksize)
        timeout = DASK_CONNECT_TIMEOUT if timeout is None else timeout
        if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not 0 < timeout < float("inf"):
            raise ValueError(f"dask connect timeout = {timeout!r} must be a finite number > 0 s")
        self._client, self._own = None, False
        if isinstance(address, Client):
            self._client, self._own = address, False
        else:
            if not isinstance(address, str) or not address.strip():
                raise ValueError(f"dask scheduler address = {address!r} must be a non-empty string")
            _probe_scheduler(address, float(timeout))
            try:
                self._client = Client(address, timeout=timeout, set_as_default=False)
            except (OSError, ValueError):
                raise
            except Exception as exc:  # e.g. a version mismatch (ImportError): keep the type family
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

    Raises
    ------
    ValueError
        Both options, a bad worker count, or a malformed scheduler address (message names the option).
    OSError
        No dask scheduler answers at the address within :data:`DASK_CONNECT_TIMEOUT`.
    """
    if dask_scheduler is not None:
        if workers is not None:
            raise ValueError("--workers and --dask-scheduler are exclusive (the cluster has its own workers)")
        try:
            return DaskExecutor(dask_scheduler)
        except (ValueError, OSError) as exc:
            raise type(exc)(f"--dask-scheduler: {exc}") from None
    if workers is not None and _check_workers(workers, "--workers") == 1:
        return SerialExecutor()
    return ProcessExecutor(workers)

