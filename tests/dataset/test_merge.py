"""The merge: compressed chunks copied as they are, the same bytes as a generation, the creation
date taken from the shards, and nothing of HDF5 left behind by a failed write."""

from __future__ import annotations

import errno
import gc

import h5py
import pytest

from ehadata.campaign import campaign_from_text, plan_runs
from ehadata.dataset import validate_dataset
from ehadata.dataset.generate import file_attributes
from ehadata.dataset.merge import merge_shards
from ehadata.dataset.schema import creation_date
from ehadata.dataset.shards import publish_shard
from ehadata.dataset.tasks import make_tasks, run_task
from ehadata.errors import ConfigError
from ehadata.simulation import simulate

from .conftest import N_RUNS, TINY

DAY = 86400


@pytest.fixture(scope="module")
def shards(tmp_path_factory):
    """The tiny campaign's shards, published as a generation does, with the campaign and plans."""
    directory = tmp_path_factory.mktemp("parts")
    campaign = campaign_from_text(TINY)
    plans = plan_runs(campaign)
    tasks = make_tasks(campaign, plans, simulate)
    paths = [publish_shard(directory, name, image) for name, _, image in map(run_task, tasks)]
    return campaign, plans, tasks, paths


def _merge(shards, destination, **kwargs):
    campaign, plans, _, paths = shards
    merge_shards(paths, destination, n_runs=len(plans), attributes=file_attributes(campaign, plans[0]), **kwargs)


def test_merge_copies_every_compressed_chunk_unchanged(shards, reference, tmp_path):
    out = tmp_path / "merged.h5"
    _merge(shards, out)
    assert out.read_bytes() == reference.read_bytes()  # what generate writes
    _, _, tasks, paths = shards
    compared = 0
    with h5py.File(out, "r") as merged:
        for task, path in zip(tasks, paths):
            with h5py.File(path, "r") as shard:
                signals = [name for name in shard if "spec" in shard[name].attrs]
                assert len(signals) > 10
                for name in signals:
                    zeros = (0,) * (shard[name].ndim - 1)
                    for k, run in enumerate(task.runs):
                        assert merged[name].id.read_direct_chunk((run,) + zeros) == \
                            shard[name].id.read_direct_chunk((k,) + zeros), (name, run)
                        compared += 1
    assert compared == N_RUNS * len(signals)


def _stale_h5py_objects() -> set[int]:
    """Python ids of h5py objects whose HDF5 identifier is no longer valid."""
    return {id(o) for o in gc.get_objects()
            if isinstance(o, (h5py.File, h5py.Group, h5py.Dataset)) and not o.id.valid}


def _open_files(path) -> list:
    """HDF5 file identifiers open on ``path`` (a file stays open while any of its objects is)."""
    return [fid for fid in h5py.h5f.get_obj_ids(h5py.h5f.OBJ_ALL, h5py.h5f.OBJ_FILE)
            if fid.name.decode() == str(path)]


def test_a_failed_merge_drops_every_hdf5_object_before_closing(shards, tmp_path):
    out = tmp_path / "failed.h5"
    calls = []

    def disk_full(n_runs):  # called between shards, with every output dataset open
        calls.append(n_runs)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")

    stale = _stale_h5py_objects()
    with pytest.raises(OSError, match="No space left") as raised:
        _merge(shards, out, on_shard=disk_full)
    # the traceback is still alive here, yet none of its frames holds an object of the file
    assert _stale_h5py_objects() <= stale
    assert _open_files(out) == []
    assert raised.value.errno == errno.ENOSPC
    assert validate_dataset(out)[0].startswith("incomplete")  # never a complete-looking file


def test_date_created_is_the_earliest_shard_day_unless_fixed(shards, tmp_path, monkeypatch):
    campaign, plans, tasks, _ = shards
    directory = tmp_path / "parts"
    directory.mkdir()
    paths = []
    for k, task in enumerate(tasks):  # shards simulated on 2026-01-03, 02, 03, 03
        day = 2 if k == 1 else 3
        monkeypatch.setenv("SOURCE_DATE_EPOCH", str(1767225600 + (day - 1) * DAY))
        name, _, image = run_task(task)
        paths.append(publish_shard(directory, name, image))
    monkeypatch.delenv("SOURCE_DATE_EPOCH")
    out = tmp_path / "dated.h5"
    merge_shards(paths, out, n_runs=len(plans), attributes=file_attributes(campaign, plans[0]))
    with h5py.File(out, "r") as f:
        assert f.attrs["date_created"] == b"2026-01-02"
        assert f.attrs["history"].startswith(b"2026-01-02 ehadata ")
    monkeypatch.setenv("SOURCE_DATE_EPOCH", str(1767225600 + 30 * DAY))
    merge_shards(paths, out, n_runs=len(plans), attributes=file_attributes(campaign, plans[0]))
    with h5py.File(out, "r") as f:
        assert f.attrs["date_created"] == b"2026-01-31"
    assert validate_dataset(out) == []


def test_creation_date_is_today_in_utc_or_source_date_epoch(monkeypatch):
    import time

    monkeypatch.delenv("SOURCE_DATE_EPOCH")
    before = time.strftime("%Y-%m-%d", time.gmtime())
    assert creation_date() in (before, time.strftime("%Y-%m-%d", time.gmtime()))
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    assert creation_date() == "1970-01-01"
    for bad in ("-1", "1.5e9", "soon", "1" * 12):
        monkeypatch.setenv("SOURCE_DATE_EPOCH", bad)
        with pytest.raises(ConfigError, match=f"SOURCE_DATE_EPOCH must be a whole number .*got '{bad}'"):
            creation_date()
