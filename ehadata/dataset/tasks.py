"""Tasks: batches of runs simulated in one call and stored as one shard.

Runs are batched in run order among runs the simulator can take together (same
:attr:`~ehadata.campaign.RunPlan.batch_key`), ``runs_per_task`` at a time. The batching
depends on the campaign alone, never on the number of workers, so the shards (and hence
the final file) are the same however the tasks are executed.

A task carries the campaign and its run indices, not the runs' plans: the worker plans its
own runs (:class:`~ehadata.campaign.Planner`, the same plans wherever it runs). So the
coordinator keeps 8 bytes a run, whatever the number of runs, and the planning of a sweep is
shared by its workers; the coordinator only validates every run first (and batches them,
streaming, with :func:`batch_runs`).

A local worker (a task with :attr:`Task.publish_to`) publishes its shard itself
(:func:`publish`: write, fsync, rename, as the coordinator would), so that the shard's image
(about 0.6 MB a run) is not pickled and sent back; a Dask worker, which may not share the
coordinator's file system, returns the image for the coordinator to publish. A worker process
runs BLAS in one thread (:func:`run_task`): a task's linear algebra is on small matrices, where
further threads only spin, and the workers already fill the cores.

:func:`run_task` is what a worker executes: it must stay importable and picklable.
"""

from __future__ import annotations

import multiprocessing
import threading
from array import array
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ehadata.campaign import Campaign, Planner, RunPlan
from ehadata.dataset.merge_process import write_failure
from ehadata.dataset.shards import TEMP_PREFIX, build_shard, publish_shard, shard_name
from ehadata.simulation.records import RecordPool


@dataclass(frozen=True, kw_only=True)
class Task:
    """One batch of runs of a campaign, and the simulator.

    Attributes
    ----------
    campaign : Campaign
        The campaign (its recording interval, groups, dtype and fingerprint go into the shard).
    runs : tuple of int
        Run indices, increasing.
    simulate : callable
        The simulator, ``simulate(scenarios, *, seeds, record_interval_s, groups, pool)``
        (:func:`ehadata.simulation.simulate`; ``pool`` is the thread's
        :class:`~ehadata.simulation.records.RecordPool`, :func:`records`).
    publish_to : Path or None
        The shard directory, where the task publishes its shard itself (a worker on the
        coordinator's machine); None: :func:`run_task` returns the shard's image instead.
    """

    campaign: Campaign
    runs: tuple[int, ...]
    simulate: Callable
    publish_to: Path | None = None

    @property
    def shard(self) -> str:
        """File name of the task's shard."""
        return shard_name(self.runs)

    @property
    def plans(self) -> tuple[RunPlan, ...]:
        """The plans of the runs (planned on each access)."""
        planner = _planner(self.campaign)
        return tuple(planner.plan(i) for i in self.runs)


#: The planner of the last campaign a process planned (a worker serves one campaign).
_PLANNER: list[Planner] = []
#: The record arrays of a thread's tasks, reused from task to task (each result is encoded as a
#: shard before the thread simulates its next task; a Dask worker runs tasks in several threads
#: at once, each with its own pool); see :func:`records` and :func:`release_records`.
_RECORDS = threading.local()


def records() -> RecordPool:
    """The calling thread's record pool for its tasks."""
    pool = getattr(_RECORDS, "pool", None)
    if pool is None:
        pool = _RECORDS.pool = RecordPool()
    return pool


def _planner(campaign: Campaign) -> Planner:
    """A planner of ``campaign``, reused across the tasks of one campaign (it caches the splits)."""
    if not _PLANNER or _PLANNER[0].campaign.fingerprint != campaign.fingerprint:
        _PLANNER[:] = [Planner(campaign)]
    return _PLANNER[0]


class TaskLayout:
    """The run indices of every task, ordered by first run, in 8 bytes a run.

    Built by :func:`batch_runs`. ``layout[k]`` is the tuple of run indices of task ``k``.

    Attributes
    ----------
    runs : ndarray of int64, shape (n_runs,)
        The run indices, task after task.
    starts : ndarray of int64, shape (n_tasks + 1,)
        Task ``k`` is ``runs[starts[k]:starts[k + 1]]``.
    """

    def __init__(self, runs: np.ndarray, starts: np.ndarray) -> None:
        self.runs = runs
        self.starts = starts

    def __len__(self) -> int:
        return len(self.starts) - 1

    def __getitem__(self, k: int) -> tuple[int, ...]:
        return tuple(self.runs[self.starts[k]:self.starts[k + 1]].tolist())

    def __iter__(self) -> Iterator[tuple[int, ...]]:
        return (self[k] for k in range(len(self)))


def batch_runs(keyed: Iterable[tuple[tuple, int]], runs_per_task: int) -> TaskLayout:
    """Group runs into tasks from their ``(batch_key, index)`` pairs, streamed in run order.

    A task takes runs of one key in run order, ``runs_per_task`` at a time. Memory holds
    one open task per key and 8 bytes a run (16 while the tasks are sorted) for the others,
    whatever the number of runs.
    """
    flat, starts = array("q"), array("q")
    open_batches: dict[tuple, list[int]] = {}

    def close(batch: list[int]) -> None:
        starts.append(len(flat))
        flat.extend(batch)

    for key, index in keyed:
        batch = open_batches.setdefault(key, [])
        batch.append(index)
        if len(batch) == runs_per_task:
            close(open_batches.pop(key))
    for batch in open_batches.values():
        close(batch)
    runs = np.frombuffer(flat, dtype=np.int64) if flat else np.zeros(0, dtype=np.int64)
    begin = np.frombuffer(starts, dtype=np.int64) if starts else np.zeros(0, dtype=np.int64)
    lengths = np.diff(np.append(begin, len(runs)))
    order = np.argsort(runs[begin], kind="stable")
    lengths = lengths[order]
    sorted_starts = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
    # position p of sorted task j comes from begin[order[j]] + (p - sorted_starts[j])
    gather = np.arange(len(runs)) + np.repeat(begin[order] - sorted_starts[:-1], lengths)
    return TaskLayout(runs[gather], sorted_starts)


def make_tasks(campaign: Campaign, plans: Sequence[RunPlan], simulate: Callable) -> tuple[Task, ...]:
    """Batch ``plans`` into tasks of at most ``campaign.runs_per_task`` compatible runs.

    Tasks are ordered by their first run (see :func:`batch_runs`).
    """
    layout = batch_runs(((p.batch_key, p.index) for p in plans), campaign.runs_per_task)
    return tuple(Task(campaign=campaign, runs=runs, simulate=simulate) for runs in layout)


def publish(parts: Path, name: str, image: bytes) -> None:
    """Publish a shard (or another file of the shard directory) atomically as ``parts/name``.

    Raises
    ------
    ResourceError
        The disk is full or the file exceeds a size limit (nothing is left under ``name``
        or its temporary name).
    DatasetError
        Another failed write (likewise).
    """
    try:
        publish_shard(parts, name, image)
    except OSError as exc:
        failure = write_failure(exc, parts / name, len(image))
    else:
        return
    (parts / f"{TEMP_PREFIX}{name}").unlink(missing_ok=True)
    raise failure


def run_task(task: Task) -> tuple[str, int, bytes | None]:
    """Plan and simulate a task and encode it as a shard; return ``(shard name, runs, file image)``.

    With :attr:`Task.publish_to` the shard is published there (:func:`publish`) and the image
    returned is None. In a worker process (not the coordinator), BLAS runs in one thread.
    """
    if multiprocessing.parent_process() is not None:
        _one_blas_thread()
    planner = _planner(task.campaign)
    scenarios, plans = zip(*(planner.planned(i) for i in task.runs))
    campaign = task.campaign
    result = task.simulate(list(scenarios), seeds=[p.noise_seed for p in plans],
                           record_interval_s=campaign.record_interval_s, groups=campaign.groups, pool=records())
    image = build_shard(result, plans, fingerprint=campaign.fingerprint, dtype=campaign.dtype,
                        groups=campaign.groups)
    if task.publish_to is None:
        return task.shard, len(task.runs), image
    publish(task.publish_to, task.shard, image)
    return task.shard, len(task.runs), None


#: The BLAS thread limit of a worker process, once set (kept for the process's life).
_BLAS_LIMIT: list = []


def _one_blas_thread() -> None:
    """Limit the BLAS libraries loaded in this process to one thread, once."""
    if not _BLAS_LIMIT:
        from threadpoolctl import threadpool_limits

        _BLAS_LIMIT.append(threadpool_limits(limits=1, user_api="blas"))


def release_records() -> None:
    """Release the calling thread's task record arrays (:func:`records`), e.g. once a generation
    that ran its tasks in this thread is done."""
    records().clear()
