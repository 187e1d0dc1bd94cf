"""Generate a dataset from a campaign: plan, simulate in tasks, publish shards, merge.

The on-disk protocol, for an output ``OUT.h5``:

0. the lock ``OUT.h5.lock`` is taken (:mod:`~ehadata.dataset.lock`); it is held to the end;
1. every run is planned and validated before anything is written, and the job's disk,
   memory and planning time are estimated and checked (:mod:`~ehadata.budget`);
2. ``OUT.h5.parts/`` is created with ``campaign.toml`` (the campaign text);
3. each task's shard is published atomically in ``OUT.h5.parts/`` as it completes (by the local
   worker that simulated it, or by the coordinator for a Dask worker);
4. the free space is checked against the shards' size, and the shards are merged into
   ``OUT.h5.tmp``, whose attribute ``complete = 1`` is written last; it is then validated
   (:func:`~ehadata.dataset.validate.validate_dataset` with ``decode=False``: every check, the
   signals' chunks against their stored Fletcher-32 without decoding them);
5. ``OUT.h5.parts/`` is removed, then ``OUT.h5.tmp`` is renamed to ``OUT.h5``.

A killed generator leaves ``OUT.h5`` absent, and ``resume=True`` picks up from whatever
state it left: a finished ``OUT.h5.tmp`` is renamed, published shards are checked and kept,
the rest is simulated. A failed write (a full disk, a file size limit) removes what it was
writing and keeps every published shard, so that ``resume=True`` finishes once the cause is
gone. Shards and merge are deterministic, so the result is the same file, byte for byte, as
an uninterrupted generation with any number of workers or executor.

Memory does not grow with the number of runs but by 8 bytes a run for the task layout and
what the merge needs for the label columns: the coordinator validates every run and keeps
only its index; each task's runs are planned again where the task runs. A worker (a thread of
a Dask worker) reuses one set of record arrays for its tasks (:func:`ehadata.dataset.tasks.records`),
the size of its largest task's, and keeps it until it ends.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

import ehadata
from ehadata import budget
from ehadata.campaign import Campaign, Planner, RunPlan
from ehadata.dataset.lock import output_lock
from ehadata.dataset.merge import temp_path
from ehadata.dataset.merge_process import run_merge, write_failure
from ehadata.dataset.progress import Progress
from ehadata.dataset.schema import SCHEMA, SCHEMA_VERSION, creation_date, open_file
from ehadata.dataset.shards import TEMP_PREFIX, check_shard, fsync_directory, shard_name
from ehadata.dataset.tasks import Task, TaskLayout, batch_runs, publish, release_records, run_task
from ehadata.dataset.validate import DAMAGE, validate_dataset
from ehadata.errors import ConfigError, DatasetError, ResourceError
from ehadata.execution import DaskExecutor, available_cpus, check_workers, make_executor

#: Runs planned before the job is estimated (the first one, which warms caches, is not timed).
PROBE_RUNS = 33

MANIFEST = "campaign.toml"


@dataclass(frozen=True, kw_only=True)
class GenerationSummary:
    """What a generation did.

    Attributes
    ----------
    output : Path
        The dataset file.
    n_runs : int
        Runs in the dataset.
    simulated : int
        Runs simulated by this call (the others were resumed from shards).
    elapsed_s : float
        Wall time of the call.
    """

    output: Path
    n_runs: int
    simulated: int
    elapsed_s: float


def parts_path(output: Path) -> Path:
    """The shard directory of ``output``."""
    return output.with_name(output.name + ".parts")


def file_attributes(campaign: Campaign, first: RunPlan) -> dict:
    """Root attributes of the dataset, in :data:`~ehadata.dataset.schema.FILE_ATTRIBUTES` order.

    ``first`` is the plan of run 0 (every run has its controller and time grid).
    """
    controller, duration_s, sample_time_s = first.batch_key[:3]
    interval = campaign.record_interval_s if campaign.record_interval_s is not None else sample_time_s
    return {
        "schema": SCHEMA, "schema_version": np.int32(SCHEMA_VERSION),
        "campaign_name": campaign.name, "description": campaign.description,
        "campaign_sha256": campaign.fingerprint, "campaign_toml": campaign.text,
        "root_seed": np.int64(campaign.root_seed), "n_runs": np.int64(campaign.n_runs),
        "controller": controller, "duration_s": np.float64(duration_s),
        "record_interval_s": np.float64(interval), "signal_dtype": campaign.dtype,
        "groups": ",".join(campaign.groups),
    }


def _check_output(output: Path) -> None:
    """Refuse an output path that cannot be written (no side effects)."""
    if output.is_dir():
        raise ConfigError(f"-o must be a file path; got the directory {str(output)!r}")
    if not output.parent.is_dir():
        raise ConfigError(f"-o must be in an existing directory; {str(output.parent)!r} does not exist")


def _check_absent(output: Path) -> None:
    """Refuse to start over an earlier generation's files (without ``resume``)."""
    for existing in (output, parts_path(output), temp_path(output)):
        if existing.exists() or existing.is_symlink():
            raise ConfigError(f"-o {output}: {existing} already exists; pass --resume to finish "
                              f"or check it, or choose another output")


def _fingerprint(path: Path) -> str | None:
    """The campaign_sha256 of a file; None when it has none or cannot be read."""
    try:
        with open_file(path, "r") as f:
            value = f.attrs.get("campaign_sha256")
    except DAMAGE:
        return None
    return value.decode() if isinstance(value, bytes) else value


def _finished_earlier(output: Path, campaign: Campaign) -> bool:
    """Finish or accept an earlier generation that got past merging; whether there was one."""
    parts, temp = parts_path(output), temp_path(output)
    if output.exists():
        problems = validate_dataset(output)
        if problems or _fingerprint(output) != campaign.fingerprint:
            raise DatasetError(f"--resume: {output} exists but is not a complete dataset of this campaign "
                               f"({problems[0] if problems else 'its campaign_sha256 differs'})")
        shutil.rmtree(parts, ignore_errors=True)
        temp.unlink(missing_ok=True)
        return True
    if temp.exists() and not validate_dataset(temp) and _fingerprint(temp) == campaign.fingerprint:
        _publish_file(temp, output, parts)
        return True
    return False


def _published_bytes(output: Path) -> int:
    """Bytes of the shards an earlier generation published."""
    parts = parts_path(output)
    if not parts.is_dir() or parts.is_symlink():
        return 0
    return sum(p.stat().st_size for p in parts.glob("shard-*.h5"))


@dataclass(frozen=True, kw_only=True)
class _Layout:
    """The validated campaign as tasks: run indices per task (ordered by first run) and run 0's plan."""

    tasks: TaskLayout
    first: RunPlan


def _probe(planner: Planner, first: RunPlan, planning_s_per_run: float, *, output: Path, workers: int | None,
           remote: bool, force: bool, stream: TextIO) -> int:
    """Estimate the generation from its first runs; refuse it if it does not fit; return the workers.

    ``workers`` None stands for as many as fit. ``remote`` workers (Dask) are not held to
    this machine's memory; the coordinator's merge is.
    """
    from ehadata.scenario import scenario_from_dict

    campaign = planner.campaign
    size = budget.run_size(scenario_from_dict(first.scenario), record_interval_s=campaign.record_interval_s,
                           groups=campaign.groups, dtype=campaign.dtype,
                           scenario_json_bytes=len(json.dumps(first.scenario, separators=(",", ":"))))
    estimate = budget.estimate_generation(size, n_runs=len(planner), runs_per_task=campaign.runs_per_task,
                                          planning_s_per_run=planning_s_per_run,
                                          published_bytes=_published_bytes(output))
    memory = budget.machine_memory_bytes()
    n_tasks = -(-len(planner) // campaign.runs_per_task)
    if remote:
        workers = 0
    elif workers is None:  # as many as the CPUs, the tasks and the memory allow
        workers = max(1, min(available_cpus(), n_tasks, estimate.workers_that_fit(memory)))
    else:
        workers = min(workers, n_tasks)
    refusal = budget.generation_refusal(estimate, workers=workers, output=output,
                                        free_disk=budget.free_disk_bytes(output.parent), memory=memory)
    if refusal is not None:
        if not force:
            raise ResourceError(refusal)
        stream.write(f"warning: {refusal.replace(' or pass --force', '')} (--force given: going on)\n")
    return workers


def _plan(planner: Planner, *, output: Path, workers: int | None, remote: bool, force: bool,
          stream: TextIO) -> tuple[_Layout, int]:
    """Validate every run and batch them into tasks, estimating the job after its first runs."""
    first: list[RunPlan] = []
    probed: list[int] = []

    def keyed(progress: Progress) -> Iterator[tuple[tuple, int]]:
        t0 = None
        for plan in planner:
            if plan.index == 0:
                first.append(plan)
                t0 = time.perf_counter()
            if plan.index == min(PROBE_RUNS, len(planner)) - 1:
                per_run = (time.perf_counter() - t0) / max(1, plan.index) if plan.index else 0.0
                probed.append(_probe(planner, first[0], per_run, output=output, workers=workers,
                                     remote=remote, force=force, stream=stream))
            if plan.index % 64 == 63:
                progress.update(64)
            yield plan.batch_key, plan.index
        progress.update(len(planner) - progress.done)

    with Progress(len(planner), label="plan", stream=stream) as progress:
        tasks = batch_runs(keyed(progress), planner.campaign.runs_per_task)
    return _Layout(tasks=tasks, first=first[0]), probed[0]


def _check_parts(output: Path, campaign: Campaign) -> Path:
    """Refuse a shard directory that is not this campaign's (no side effects); return its path."""
    parts = parts_path(output)
    if parts.is_symlink():
        raise ConfigError(f"-o {output}: {parts} is a symbolic link; a generation writes its shards only "
                          f"into a directory of its own: remove the link")
    if parts.exists() and not parts.is_dir():
        raise ConfigError(f"-o {output}: {parts} exists and is not a directory; remove it")
    manifest = parts / MANIFEST
    if manifest.exists():
        first, _, body = manifest.read_text(encoding="utf-8", errors="replace").partition("\n")
        if body != campaign.text:
            raise ConfigError(f"--resume: {parts} belongs to another campaign (its {MANIFEST} differs "
                              f"from this one); delete it or choose another output")
        # the shards' writer version heads the manifest: another version may give other bits
        # (a resumed sweep must equal an uninterrupted one)
        if first + "\n" != _manifest_header():
            raise ConfigError(f"--resume: the shards in {parts} were written by {first.lstrip('# ')}, this is "
                              f"ehadata {ehadata.__version__} (the runs could differ in their last bits); "
                              f"delete {parts} or use that version")
    return parts


def _manifest_header() -> str:
    return f"# written by ehadata {ehadata.__version__}\n"


def _prepare_parts(parts: Path, campaign: Campaign) -> None:
    """Create the (checked) shard directory with its manifest; remove unpublished shards."""
    try:
        parts.mkdir(exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create {parts} ({exc.strerror})") from None
    if not (parts / MANIFEST).exists():
        publish(parts, MANIFEST, (_manifest_header() + campaign.text).encode("utf-8"))
    for stale in parts.glob(f"{TEMP_PREFIX}*"):
        stale.unlink()


def _todo(layout: _Layout, parts: Path, campaign: Campaign, resume: bool) -> tuple[np.ndarray, int]:
    """The tasks (indices into the layout) without a sound published shard, and the runs of the others."""
    todo, done = [], 0
    for k, runs in enumerate(layout.tasks):
        shard = parts / shard_name(runs)
        if resume and shard.exists():
            if not check_shard(shard, fingerprint=campaign.fingerprint, runs=runs):
                done += len(runs)
                continue
            shard.unlink()
        todo.append(k)
    return np.array(todo, dtype=np.int64), done


def _simulate(planner: Planner, layout: _Layout, todo: np.ndarray, done: int, parts: Path, *,
              simulate: Callable, stream: TextIO, executor) -> None:
    """Simulate and publish the ``todo`` tasks (``done`` runs have their shards already).

    Local workers publish their shards themselves; Dask workers' shards are published here.
    """
    publish_to = None if isinstance(executor, DaskExecutor) else parts
    tasks = (Task(campaign=planner.campaign, runs=layout.tasks[int(k)], simulate=simulate, publish_to=publish_to)
             for k in todo)
    with Progress(len(planner), label="simulate", done=done, stream=stream) as progress:
        for name, n_runs, image in executor.map_unordered(run_task, tasks):
            if image is not None:
                publish(parts, name, image)
            progress.update(n_runs)


def _merge(layout: _Layout, parts: Path, output: Path, campaign: Campaign, stream: TextIO) -> None:
    """Merge the shards into the temporary file and check it; leave the shards on any failure."""
    shards = [parts / shard_name(runs) for runs in layout.tasks]
    temp = temp_path(output)
    needed = sum(s.stat().st_size for s in shards) + budget.FILE_OVERHEAD_BYTES
    free = budget.free_disk_bytes(output.parent)
    if needed > free:
        raise ResourceError(f"no space for the merge: {temp} needs about {budget.size_text(needed)} (the "
                            f"shards' size), {budget.size_text(free)} are free in {output.parent}; free "
                            f"space, then run the same command with --resume (the shards are kept)")
    try:
        with Progress(campaign.n_runs, label="merge", stream=stream) as merging:
            run_merge(shards, temp, n_runs=campaign.n_runs, attributes=file_attributes(campaign, layout.first),
                      on_shard=merging.update, needed=needed)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    problems = validate_dataset(temp, decode=False)
    if problems:
        temp.unlink(missing_ok=True)
        raise DatasetError(f"the merged file {temp} does not validate ({problems[0]}); the shards are kept "
                           f"in {parts}")


def _publish_file(temp: Path, output: Path, parts: Path) -> None:
    """The last steps: remove the shards, rename the merged file into place, make it durable."""
    shutil.rmtree(parts, ignore_errors=True)
    try:
        temp.replace(output)
        fsync_directory(output.parent)
    except OSError as exc:
        raise write_failure(exc, output, None) from None


def generate(campaign: Campaign, output: str | Path, *, workers: int | None = 1, resume: bool = False,
             dask_address: str | None = None, simulate: Callable | None = None,
             stream: TextIO | None = None, force: bool = False) -> GenerationSummary:
    """Simulate every run of ``campaign`` and write the dataset ``output``.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    output : str or Path
        The dataset file to write.
    workers : int or None
        Local worker processes (1 = in this process), at most one a task; None: as many as
        the CPUs, the tasks and the memory allow. Ignored with ``dask_address``.
    resume : bool
        Finish an interrupted generation of the same campaign (or accept a finished one).
    dask_address : str, optional
        Run the tasks on the Dask scheduler at this address.
    simulate : callable, optional
        The simulator (default :func:`ehadata.simulation.simulate`).
    stream : file, optional
        Where progress and warnings go (default ``sys.stderr``).
    force : bool
        Go on when the estimated disk space, memory or planning time exceeds the machine's
        (:mod:`~ehadata.budget`); a warning is written instead.

    Raises
    ------
    ConfigError
        An invalid run (before anything is written), an output that exists without
        ``resume``, or an output that cannot be written.
    ResourceError
        Another process is writing ``output``; the job does not fit the machine (before
        anything is written); the disk filled up or a worker died on the way (what was
        published is kept for ``resume``).
    DatasetError
        ``resume`` on a file that is not this campaign's dataset; a write that failed.
    """
    t0 = time.monotonic()
    output = Path(output)
    stream = sys.stderr if stream is None else stream
    _check_output(output)
    creation_date()  # a bad $SOURCE_DATE_EPOCH is refused before anything runs
    if workers is not None and dask_address is None:
        check_workers(workers)
    if simulate is None:
        from ehadata.simulation import simulate
    with output_lock(output):
        if not resume:
            _check_absent(output)
        elif _finished_earlier(output, campaign):
            return GenerationSummary(output=output, n_runs=campaign.n_runs, simulated=0,
                                     elapsed_s=time.monotonic() - t0)
        parts = _check_parts(output, campaign)
        planner = Planner(campaign)
        layout, workers = _plan(planner, output=output, workers=workers, remote=dask_address is not None,
                                force=force, stream=stream)
        todo, done = _todo(layout, parts, campaign, resume)
        # connect first: a wrong --dask address must fail before anything is written
        with make_executor(workers=max(1, min(workers, len(todo))), dask_address=dask_address) as executor:
            _prepare_parts(parts, campaign)
            try:
                _simulate(planner, layout, todo, done, parts, simulate=simulate, stream=stream, executor=executor)
            finally:
                release_records()  # the record arrays of tasks run in this process (workers = 1)
        _merge(layout, parts, output, campaign, stream)
        _publish_file(temp_path(output), output, parts)
    return GenerationSummary(output=output, n_runs=campaign.n_runs, simulated=campaign.n_runs - done,
                             elapsed_s=time.monotonic() - t0)
