"""Estimates before work: a run's sizes against a real file, and the limits they are held to."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import pytest

from ehadata import budget
from ehadata.campaign import Planner, campaign_from_text
from ehadata.scenario import scenario_from_dict

from .conftest import N_RUNS, TINY

GiB = 2**30


def _tiny_size():
    campaign = campaign_from_text(TINY)
    plan = Planner(campaign).plan(0)
    return campaign, budget.run_size(scenario_from_dict(plan.scenario), record_interval_s=campaign.record_interval_s,
                                     groups=campaign.groups, dtype=campaign.dtype,
                                     scenario_json_bytes=len(json.dumps(plan.scenario, separators=(",", ":"))))


def test_a_runs_stored_bytes_are_the_files_uncompressed_signals(reference):
    campaign, size = _tiny_size()
    with h5py.File(reference, "r") as f:
        signals = [f[name] for name in f if "group" in f[name].attrs]
        raw = sum(d.size * d.dtype.itemsize for d in signals)
        assert size.n_samples == f["time"].shape[0] == 150
    assert size.stored_bytes * N_RUNS == raw
    # the simulator records every group in float64: more than the stored float32 subset
    assert size.recorded_bytes > 2 * size.stored_bytes
    estimate = budget.estimate_generation(size, n_runs=N_RUNS, runs_per_task=campaign.runs_per_task,
                                          planning_s_per_run=1e-3)
    assert estimate.file_bytes >= Path(reference).stat().st_size  # an upper bound
    assert estimate.disk_bytes == 2 * estimate.file_bytes  # shards and merged file, at the end of the merge
    published = 500_000
    resumed = budget.estimate_generation(size, n_runs=N_RUNS, runs_per_task=3, planning_s_per_run=1e-3,
                                         published_bytes=published)
    assert resumed.disk_bytes == estimate.disk_bytes - published


def test_a_megahertz_run_of_100_s_needs_more_than_its_record_arrays():
    sc = scenario_from_dict({"duration_s": 100.0, "controller": "ch4-proposed", "sample_time_s": 1e-6})
    size = budget.run_size(sc, record_interval_s=None, groups=())
    assert size.n_samples == 100_000_000
    assert size.recorded_bytes >= 100_000_000 * 8 * 8  # at least 8 float64 signals a sample
    refusal = budget.simulation_refusal(size, csv=None, free_disk=None, memory=8 * GiB)
    assert refusal.startswith("the run records 100000000 samples and needs about ") and "8.0 GiB" in refusal
    assert budget.simulation_refusal(size, csv=None, free_disk=None, memory=2**50) is None
    csv = budget.simulation_refusal(size, csv=Path("/data/run.csv"), free_disk=10 * GiB, memory=2**50)
    assert csv.startswith("--csv /data/run.csv: the CSV takes about ") and "10.0 GiB are free in /data" in csv
    # every fourth sample: a quarter of the samples
    assert budget.run_size(sc, record_interval_s=4e-6, groups=()).n_samples == 25_000_000


def _estimate(**kw):
    base = dict(n_runs=100, file_bytes=GiB, disk_bytes=2 * GiB, worker_bytes=GiB, merge_bytes=GiB // 2,
                planning_s=1.0)
    return budget.GenerationEstimate(**{**base, **kw})


@pytest.mark.parametrize("kw, workers, memory, start", [
    ({"planning_s": 5000.0}, 1, 64 * GiB, "campaign.runs = 100: planning every run takes about 5000 s, more than "
                                          "the limit of 900 s"),
    ({"merge_bytes": 40 * GiB}, 1, 32 * GiB, "campaign.runs = 100: the merge gathers the label columns of every "
                                             "run in memory, about 40.0 GiB, more than this machine's 32.0 GiB"),
    ({"worker_bytes": 40 * GiB}, 1, 32 * GiB, "campaign.runs_per_task: one task needs about 40.0 GiB"),
    ({}, 8, 4 * GiB, "--workers 8: 8 workers need about 8.3 GiB of memory, more than this machine's 4.0 GiB; "
                     "use at most --workers 3"),
    ({"disk_bytes": 3 * GiB}, 1, 64 * GiB, "-o /data/out.h5: the generation needs about 3.0 GiB of disk"),
])
def test_the_first_exceeded_limit_is_stated_with_the_estimate(kw, workers, memory, start):
    refusal = budget.generation_refusal(_estimate(**kw), workers=workers, output=Path("/data/out.h5"),
                                        free_disk=2 * GiB, memory=memory)
    assert refusal.startswith(start), refusal
    assert refusal.endswith("or pass --force")


def test_remote_workers_are_not_held_to_this_machines_memory():
    assert budget.generation_refusal(_estimate(worker_bytes=40 * GiB), workers=0, output=Path("/data/out.h5"),
                                     free_disk=4 * GiB, memory=8 * GiB) is None


def test_workers_that_fit():
    est = _estimate()
    assert est.workers_that_fit(GiB // 2) == 0
    assert est.workers_that_fit(GiB) == 1
    assert est.workers_that_fit(2 * GiB) == 1  # two workers need a coordinator beside them
    assert est.workers_that_fit(4 * GiB) == 3
    assert est.memory_bytes(3) == 3 * GiB + budget.PROCESS_BYTES <= 4 * GiB


def test_machine_limits_are_plausible(tmp_path):
    assert 2**28 < budget.machine_memory_bytes() < 2**50
    assert budget.free_disk_bytes(tmp_path) > 0
    assert budget.size_text(1536) == "1.5 KiB" and budget.size_text(12) == "12 B"
