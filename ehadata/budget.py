"""What a generation or a simulation will need, estimated before it starts, and the machine's limits.

The estimates are upper bounds where they can be:

* **a run's stored bytes**: recorded samples x the stored signals' channels x their item
  size, uncompressed (gzip makes the file smaller; sensor noise keeps it from shrinking much);
* **disk**: at the end of the merge the shards and the merged file both exist, so a
  generation needs twice the file (less the shards already published, when resuming);
* **a worker's memory**: the interpreter with numpy, numba and the compiled simulator
  (:data:`PROCESS_BYTES`), one task's record arrays (the simulator records every signal of
  every group in float64, int8 for flags) and twice the task's stored bytes (the shard image
  and the copy that travels back to the coordinator);
* **the merge's memory**: the label columns, gathered in memory (mostly the scenario JSON, a
  few hundred bytes to a few kB a run), twice (each is converted as it is written);
* **planning time**: the coordinator validates every run before anything is written; the
  time is measured on the first runs and extrapolated to all of them. (The workers plan their
  tasks' runs again, a small part of simulating them.)
* **one simulated run** (``ehadata simulate``): its record arrays, the summary's arrays and,
  with ``--csv``, the table built for the file (about 40 bytes a cell in memory, 25 on disk).

The limits are the free space of the output's directory, the machine's memory (physical, or
the cgroup limit when lower) and :data:`PLANNING_LIMIT_S`. :func:`generation_refusal` and
:func:`simulation_refusal` state the first limit an estimate exceeds, as one line with the
estimate and the limit.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

#: Memory of a process running the simulator, before its record arrays [bytes].
PROCESS_BYTES = 300 * 2**20
#: Longest accepted planning (validation of every run) of a campaign [s], unless forced.
PLANNING_LIMIT_S = 900.0
#: Length assumed for a short string label (class, split, component, kinds) [bytes].
SHORT_LABEL_BYTES = 32
#: Fixed part of a file (attributes, dimension scales, B-trees) [bytes].
FILE_OVERHEAD_BYTES = 2**20
#: Float64 arrays a sample that ``ehadata simulate`` computes for its summary (tracking error).
SUMMARY_ARRAYS = 3
#: Bytes of one CSV cell (a float's repr and a comma) and of one cell while the CSV is built
#: (float64 table, then a Python float and its list slot).
CSV_CELL_BYTES = 25
CSV_BUILD_BYTES = 8 + 24 + 8


def size_text(n_bytes: float) -> str:
    """``n_bytes`` in binary units, e.g. ``"1.5 GiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n_bytes) < 1024 or unit == "PiB":
            return f"{n_bytes:.0f} {unit}" if unit == "B" else f"{n_bytes:.1f} {unit}"
        n_bytes /= 1024
    raise AssertionError("unreachable")


def machine_memory_bytes() -> int:
    """Physical memory, or the control group's memory limit when it is lower [bytes]."""
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(path).read_text().strip()
        except OSError:
            continue
        if text.isdigit():
            total = min(total, int(text))
    return total


def free_disk_bytes(directory: Path) -> int:
    """Space available to this user in ``directory`` [bytes]."""
    return shutil.disk_usage(directory).free


@dataclass(frozen=True, kw_only=True)
class RunSize:
    """The size of one run, from its scenario alone.

    Attributes
    ----------
    n_samples : int
        Recorded samples.
    n_columns : int
        Recorded channels of every group (the CSV columns but ``time_s``).
    recorded_bytes : int
        The simulator's record arrays of the run.
    stored_bytes : int
        The run's stored signals, uncompressed.
    label_bytes : int
        The run's label columns in the merge.
    """

    n_samples: int
    n_columns: int
    recorded_bytes: int
    stored_bytes: int
    label_bytes: int


def _channels(controller) -> list[tuple[str, int, bool]]:
    """``(group, channels, is_flag)`` of every signal the simulator records for ``controller``."""
    from ehadata.faults import TRUTH_CHANNELS
    from ehadata.simulation import BASE_SPECS

    signals = [(s.group, max(1, len(s.channels)), False) for s in BASE_SPECS]
    signals += [("truth", 1, False)] * len(TRUTH_CHANNELS)   # a magnitude per fault component
    signals.append(("truth", len(TRUTH_CHANNELS), True))      # fault_active
    signals += [(s.group, max(1, len(s.channels)), False) for s in controller.signals]
    return signals


def run_size(scenario, *, record_interval_s: float | None, groups, dtype: str = "float64",
             scenario_json_bytes: int = 0) -> RunSize:
    """The :class:`RunSize` of ``scenario`` recorded every ``record_interval_s`` (None: every sample).

    ``groups`` are the stored signal groups, ``dtype`` their float type and
    ``scenario_json_bytes`` the length of the run's scenario label.
    """
    import numpy as np

    from ehadata.dataset.schema import LABELS
    every = 1 if record_interval_s is None else max(1, int(round(record_interval_s / scenario.sample_time_s)))
    n = -(-scenario.n_samples // every)
    item = np.dtype(dtype).itemsize
    signals = _channels(scenario.controller)
    recorded = sum(c * (1 if flag else 8) for _, c, flag in signals)
    stored = sum(c * (1 if flag else item) for g, c, flag in signals if g in groups)
    slots = max(1, len(scenario.faults))
    labels = 0
    for column in LABELS:
        if column.kind == "str":
            width = scenario_json_bytes if column.name == "scenario" else SHORT_LABEL_BYTES
        else:
            width = np.dtype(column.kind).itemsize
        labels += width * (slots if column.per_fault else 1)
    return RunSize(n_samples=n, n_columns=sum(c for _, c, _ in signals), recorded_bytes=n * recorded,
                   stored_bytes=n * stored, label_bytes=labels)


@dataclass(frozen=True, kw_only=True)
class GenerationEstimate:
    """What a generation will need.

    Attributes
    ----------
    n_runs : int
        Runs of the campaign.
    file_bytes : int
        The dataset file, uncompressed.
    disk_bytes : int
        Disk space still to be taken (shards to publish and the merged file).
    worker_bytes : int
        Peak memory of one worker.
    merge_bytes : int
        Peak memory of the merge.
    planning_s : float
        Time to validate every run before the simulation starts.
    """

    n_runs: int
    file_bytes: int
    disk_bytes: int
    worker_bytes: int
    merge_bytes: int
    planning_s: float

    def memory_bytes(self, workers: int) -> int:
        """Peak memory with ``workers`` worker processes (1: in the coordinator)."""
        simulating = self.worker_bytes * workers + (PROCESS_BYTES if workers > 1 else 0)
        return max(simulating, self.merge_bytes)

    def workers_that_fit(self, memory_bytes: int) -> int:
        """The most workers whose simulation fits in ``memory_bytes`` (0 if not even one)."""
        if self.worker_bytes > memory_bytes:
            return 0
        if 2 * self.worker_bytes + PROCESS_BYTES > memory_bytes:
            return 1
        return int((memory_bytes - PROCESS_BYTES) // self.worker_bytes)


def estimate_generation(size: RunSize, *, n_runs: int, runs_per_task: int, planning_s_per_run: float,
                        published_bytes: int = 0) -> GenerationEstimate:
    """The :class:`GenerationEstimate` of ``n_runs`` runs of ``size`` in tasks of ``runs_per_task``.

    ``published_bytes`` are the shards already on disk (a resumed generation).
    """
    task = min(runs_per_task, n_runs)
    labels = n_runs * size.label_bytes
    file_bytes = n_runs * size.stored_bytes + labels + FILE_OVERHEAD_BYTES
    return GenerationEstimate(
        n_runs=n_runs, file_bytes=file_bytes, disk_bytes=max(0, 2 * file_bytes - published_bytes),
        worker_bytes=PROCESS_BYTES + task * (size.recorded_bytes + 2 * size.stored_bytes),
        merge_bytes=PROCESS_BYTES + 2 * labels, planning_s=n_runs * planning_s_per_run)


def generation_refusal(estimate: GenerationEstimate, *, workers: int, output: Path,
                       free_disk: int, memory: int, planning_limit_s: float = PLANNING_LIMIT_S) -> str | None:
    """The first limit the generation exceeds, as one line; None when it fits.

    ``workers`` 0 stands for remote workers: their memory is not this machine's.
    """
    n = estimate.n_runs
    if estimate.planning_s > planning_limit_s:
        return (f"campaign.runs = {n}: planning every run takes about {estimate.planning_s:.0f} s, more than "
                f"the limit of {planning_limit_s:.0f} s; split the campaign or pass --force")
    if estimate.merge_bytes > memory:
        return (f"campaign.runs = {n}: the merge gathers the label columns of every run in memory, about "
                f"{size_text(estimate.merge_bytes)}, more than this machine's {size_text(memory)}; "
                f"split the campaign or pass --force")
    if workers and estimate.worker_bytes > memory:
        return (f"campaign.runs_per_task: one task needs about {size_text(estimate.worker_bytes)} of memory, "
                f"more than this machine's {size_text(memory)}; lower campaign.runs_per_task, "
                f"record less (campaign.record_interval_s, campaign.groups) or pass --force")
    if workers and estimate.memory_bytes(workers) > memory:
        return (f"--workers {workers}: {workers} workers need about {size_text(estimate.memory_bytes(workers))} "
                f"of memory, more than this machine's {size_text(memory)}; use at most "
                f"--workers {max(1, estimate.workers_that_fit(memory))} or pass --force")
    if estimate.disk_bytes > free_disk:
        return (f"-o {output}: the generation needs about {size_text(estimate.disk_bytes)} of disk (the "
                f"shards and the merged file, {size_text(estimate.file_bytes)} uncompressed), "
                f"{size_text(free_disk)} are free in {output.parent}; free space, record less or pass --force")
    return None


def simulation_refusal(size: RunSize, *, csv: Path | None, free_disk: int | None, memory: int) -> str | None:
    """The first limit ``ehadata simulate`` of one run of ``size`` exceeds, as one line; None when it fits."""
    cells = size.n_samples * (size.n_columns + 1)
    needed = (PROCESS_BYTES + size.recorded_bytes + SUMMARY_ARRAYS * 8 * size.n_samples
              + (cells * CSV_BUILD_BYTES if csv is not None else 0))
    if needed > memory:
        return (f"the run records {size.n_samples} samples and needs about {size_text(needed)} of memory"
                f"{' with --csv' if csv is not None else ''}, more than this machine's {size_text(memory)}; "
                f"record less (--record-interval), shorten duration_s or pass --force")
    if csv is not None and free_disk is not None and cells * CSV_CELL_BYTES > free_disk:
        return (f"--csv {csv}: the CSV takes about {size_text(cells * CSV_CELL_BYTES)}, {size_text(free_disk)} "
                f"are free in {csv.parent}; record less (--record-interval) or pass --force")
    return None
