"""Executors: run independent tasks in this process, a local process pool or a Dask cluster.

Every executor offers ``map_unordered(fn, items)``, yielding ``fn(item)`` for every item in
completion order, with at most a few tasks in flight per worker (so memory does not grow
with the number of items). Results travel back to the caller, so workers need no shared
file system.

* :class:`SerialExecutor` — in this process (``--workers 1``);
* :class:`ProcessExecutor` — a local pool of ``spawn``-ed processes (the default);
* :class:`DaskExecutor` — an existing ``dask.distributed`` scheduler (``--dask ADDRESS``),
  e.g. one started with ``dask scheduler`` or by dask-jobqueue on SLURM.

Local workers die with their coordinator, however it ends: on Linux each asks the kernel
for SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``), and everywhere a thread of
each worker watches the parent's process id between tasks. Workers ignore SIGINT from their
first instruction (they are started while the coordinator ignores it, a disposition they
inherit), so that Ctrl-C in a terminal, which signals the whole process group, reaches the
coordinator alone, which stops them: an executor left by an exception kills its workers
instead of waiting for their tasks.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from ehadata.errors import ConfigError, ResourceError

#: Tasks kept in flight per worker.
IN_FLIGHT_PER_WORKER = 2
#: Most local worker processes accepted.
MAX_WORKERS = 1024
#: Interval at which a worker checks that its parent is alive [s].
PARENT_POLL_S = 1.0
#: ``prctl`` option: the signal a process receives when its parent dies (linux/prctl.h).
_PR_SET_PDEATHSIG = 1


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != parent_pid:
            os._exit(1)


def die_with_parent(parent_pid: int) -> None:
    """Make this process (a child of ``parent_pid``) receive SIGKILL when its parent dies (Linux)."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before the kernel was told
        os._exit(1)


def _worker_init(parent_pid: int) -> None:
    """Set up a worker: ignore SIGINT, die with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent_pid)
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="watch-parent", daemon=True).start()


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT while processes are started, so that they start ignoring it too."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def available_cpus() -> int:
    """CPUs this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def check_workers(workers: Any) -> int:
    """``workers`` if it is an integer in [1, MAX_WORKERS]; ConfigError otherwise."""
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS:
        raise ConfigError(f"--workers must be an integer in [1, {MAX_WORKERS}]; got {workers!r}")
    return workers


class Executor(Protocol):
    """What the generator needs from an executor."""

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[Any]:
        """Yield ``fn(item)`` for every item, in completion order."""

    def close(self) -> None:
        """Release the workers; pending tasks are cancelled."""


class SerialExecutor:
    """Run every task in the calling process, in order."""

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[Any]:
        """Yield ``fn(item)`` for every item, in order."""
        for item in items:
            yield fn(item)

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ProcessExecutor:
    """A local pool of ``workers`` processes started with ``spawn``.

    Spawned workers are fresh interpreters, safe whatever threads the caller runs; each
    loads the compiled simulator from numba's cache (or compiles it) on its first task.

    Parameters
    ----------
    workers : int
        Number of worker processes, >= 1.
    """

    def __init__(self, workers: int) -> None:
        self.workers = check_workers(workers)
        with _sigint_ignored():  # the resource tracker may start here
            self._pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_worker_init, initargs=(os.getpid(),))

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[Any]:
        """Yield ``fn(item)`` for every item, in completion order."""
        todo = iter(items)
        pending = set()

        def refill() -> None:
            while len(pending) < IN_FLIGHT_PER_WORKER * self.workers:
                item = next(todo, _END)
                if item is _END:
                    return
                with _sigint_ignored():  # a submit may start a worker
                    pending.add(self._pool.submit(fn, item))

        refill()
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                pending.discard(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    raise ResourceError("a worker process died (killed from outside, or by the system "
                                        "for lack of memory); the finished tasks are kept: run again with "
                                        "--resume, with fewer --workers if memory is short") from None
                yield result
            refill()

    def close(self) -> None:
        """Shut the pool down, cancelling tasks not started."""
        self._pool.shutdown(wait=True, cancel_futures=True)

    def terminate(self) -> None:
        """Kill the workers at once (running tasks are lost) and shut the pool down."""
        # the pool keeps its processes in ``_processes`` (pid -> Process) until it shuts down
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        for process in processes:
            process.kill()
        for process in processes:
            process.join(timeout=10.0)
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:
            self.terminate()


class DaskExecutor:
    """Tasks on an existing ``dask.distributed`` cluster.

    Parameters
    ----------
    address : str
        Scheduler address, e.g. ``tcp://127.0.0.1:8786``.
    timeout_s : float
        How long to wait for the scheduler.

    Raises
    ------
    ConfigError
        dask.distributed is not installed, or no scheduler answers at ``address``.
    """

    def __init__(self, address: str, *, timeout_s: float = 30.0) -> None:
        try:
            from distributed import Client
        except ModuleNotFoundError:
            raise ConfigError("--dask needs dask.distributed, which is not installed: "
                              "pip install 'ehadata[dask]'") from None
        try:
            self._client = Client(address, timeout=timeout_s)
        except (OSError, TimeoutError, ValueError) as exc:
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ConfigError(f"--dask must be the address of a running Dask scheduler; "
                              f"got {address!r} ({message})") from None

    @property
    def workers(self) -> int:
        """Total number of worker threads of the cluster (at least 1)."""
        return max(1, sum(self._client.nthreads().values()))

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[Any]:
        """Yield ``fn(item)`` for every item, in completion order."""
        from distributed import as_completed

        todo = iter(items)
        first = [self._client.submit(fn, item, pure=False)
                 for item in _take(todo, IN_FLIGHT_PER_WORKER * self.workers)]
        if not first:
            return
        stream = as_completed(first)
        for future in stream:
            result = future.result()
            future.release()
            for item in _take(todo, 1):
                stream.add(self._client.submit(fn, item, pure=False))
            yield result

    def close(self) -> None:
        """Disconnect from the scheduler (the cluster keeps running)."""
        self._client.close()

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


_END = object()


def _take(iterator: Iterator, n: int) -> list:
    out = []
    for item in iterator:
        out.append(item)
        if len(out) == n:
            break
    return out


def make_executor(*, workers: int = 1, dask_address: str | None = None):
    """The executor for ``--workers N`` or ``--dask ADDRESS``."""
    if dask_address is not None:
        return DaskExecutor(dask_address)
    if check_workers(workers) == 1:
        return SerialExecutor()
    return ProcessExecutor(workers)
