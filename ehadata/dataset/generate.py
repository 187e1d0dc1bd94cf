"""Generate a dataset from a campaign: plan, simulate in tasks, publish shards, merge.

The on-disk protocol, for an output ``OUT.h5``:

1. every run is planned and validated before anything is written;
2. ``OUT.h5.parts/`` is created with ``campaign.toml`` (the campaign text);
3. each task's shard is published atomically in ``OUT.h5.parts/`` as it completes;
4. the shards are merged into ``OUT.h5.tmp``, whose attribute ``complete = 1`` is written last;
5. ``OUT.h5.parts/`` is removed, then ``OUT.h5.tmp`` is renamed to ``OUT.h5``.

A killed generator leaves ``OUT.h5`` absent, and ``resume=True`` picks up from whatever
state it left: a finished ``OUT.h5.tmp`` is renamed, published shards are checked and kept,
the rest is simulated. Shards and merge are deterministic, so the result is the same file,
byte for byte, as an uninterrupted generation with any number of workers or executor.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

import ehadata
from ehadata.campaign import Campaign, RunPlan, plan_runs
from ehadata.dataset.merge import merge_shards, temp_path
from ehadata.dataset.progress import Progress
from ehadata.dataset.schema import SCHEMA, SCHEMA_VERSION, creation_date, open_file
from ehadata.dataset.shards import TEMP_PREFIX, check_shard, fsync_directory, publish_shard
from ehadata.dataset.tasks import make_tasks, run_task
from ehadata.dataset.validate import DAMAGE, validate_dataset
from ehadata.errors import ConfigError, DatasetError
from ehadata.execution import make_executor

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


def file_attributes(campaign: Campaign, plans: tuple[RunPlan, ...]) -> dict:
    """Root attributes of the dataset, in :data:`~ehadata.dataset.schema.FILE_ATTRIBUTES` order."""
    controller, duration_s, sample_time_s = plans[0].batch_key[:3]
    interval = campaign.record_interval_s if campaign.record_interval_s is not None else sample_time_s
    return {
        "schema": SCHEMA, "schema_version": np.int32(SCHEMA_VERSION),
        "campaign_name": campaign.name, "description": campaign.description,
        "campaign_sha256": campaign.fingerprint, "campaign_toml": campaign.text,
        "root_seed": np.int64(campaign.root_seed), "n_runs": np.int64(len(plans)),
        "controller": controller, "duration_s": np.float64(duration_s),
        "record_interval_s": np.float64(interval), "signal_dtype": campaign.dtype,
        "groups": ",".join(campaign.groups),
    }


def _check_output(output: Path, resume: bool) -> None:
    """Refuse an output path that cannot be, or must not be, written (no side effects)."""
    if output.is_dir():
        raise ConfigError(f"-o must be a file path; got the directory {str(output)!r}")
    if not output.parent.is_dir():
        raise ConfigError(f"-o must be in an existing directory; {str(output.parent)!r} does not exist")
    if not resume:
        for existing in (output, parts_path(output), temp_path(output)):
            if existing.exists():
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
        shutil.rmtree(parts, ignore_errors=True)
        temp.replace(output)
        fsync_directory(output.parent)
        return True
    return False


def _prepare_parts(output: Path, campaign: Campaign) -> Path:
    """Create (or check, when resuming) the shard directory; return it."""
    parts = parts_path(output)
    try:
        parts.mkdir(exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"-o {output}: cannot create {parts} ({exc.strerror})") from None
    manifest = parts / MANIFEST
    # the shards' writer version heads the manifest: another version may give other bits
    # (a resumed sweep must equal an uninterrupted one)
    header = f"# written by ehadata {ehadata.__version__}\n"
    if manifest.exists():
        text = manifest.read_text(encoding="utf-8")
        first, _, body = text.partition("\n")
        if body != campaign.text:
            raise ConfigError(f"--resume: {parts} belongs to another campaign (its {MANIFEST} differs "
                              f"from this one); delete it or choose another output")
        if first + "\n" != header:
            raise ConfigError(f"--resume: the shards in {parts} were written by {first.lstrip('# ')}, this is "
                              f"ehadata {ehadata.__version__} (the runs could differ in their last bits); "
                              f"delete {parts} or use that version")
    else:
        publish_shard(parts, MANIFEST, (header + campaign.text).encode("utf-8"))
    for stale in parts.glob(f"{TEMP_PREFIX}*"):
        stale.unlink()
    return parts


def generate(campaign: Campaign, output: str | Path, *, workers: int = 1, resume: bool = False,
             dask_address: str | None = None, simulate: Callable | None = None,
             stream: TextIO | None = None) -> GenerationSummary:
    """Simulate every run of ``campaign`` and write the dataset ``output``.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    output : str or Path
        The dataset file to write.
    workers : int
        Local worker processes (1 = in this process); ignored with ``dask_address``.
    resume : bool
        Finish an interrupted generation of the same campaign (or accept a finished one).
    dask_address : str, optional
        Run the tasks on the Dask scheduler at this address.
    simulate : callable, optional
        The simulator (default :func:`ehadata.simulation.simulate`).
    stream : file, optional
        Where progress goes (default ``sys.stderr``).

    Raises
    ------
    ConfigError
        An invalid run (before anything is written), an output that exists without
        ``resume``, or an output that cannot be written.
    DatasetError
        ``resume`` on a file that is not this campaign's dataset.
    """
    t0 = time.monotonic()
    output = Path(output)
    _check_output(output, resume)
    creation_date()  # a bad $SOURCE_DATE_EPOCH is refused before anything runs
    if simulate is None:
        from ehadata.simulation import simulate
    plans = plan_runs(campaign)
    tasks = make_tasks(campaign, plans, simulate)
    if resume and _finished_earlier(output, campaign):
        return GenerationSummary(output=output, n_runs=len(plans), simulated=0,
                                 elapsed_s=time.monotonic() - t0)
    # connect first: a wrong --dask address must fail before anything is written
    with make_executor(workers=workers, dask_address=dask_address) as executor:
        parts = _prepare_parts(output, campaign)
        todo, done = [], 0
        for task in tasks:
            shard = parts / task.shard
            if resume and shard.exists():
                if not check_shard(shard, fingerprint=campaign.fingerprint, runs=task.runs):
                    done += len(task.runs)
                    continue
                shard.unlink()
            todo.append(task)
        sizes = {t.shard: len(t.runs) for t in todo}
        progress = Progress(len(plans), label="simulate", done=done, stream=stream)
        for name, image in executor.map_unordered(run_task, todo):
            publish_shard(parts, name, image)
            progress.update(sizes[name])
        progress.close()
    merging = Progress(len(plans), label="merge", stream=stream)
    temp = temp_path(output)
    merge_shards([parts / t.shard for t in tasks], temp, n_runs=len(plans),
                 attributes=file_attributes(campaign, plans), on_shard=merging.update)
    merging.close()
    shutil.rmtree(parts)
    temp.replace(output)
    fsync_directory(output.parent)
    return GenerationSummary(output=output, n_runs=len(plans), simulated=len(plans) - done,
                             elapsed_s=time.monotonic() - t0)
