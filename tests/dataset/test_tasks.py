"""A task run where its shard is published: by the worker itself, or as an image for the coordinator."""

from __future__ import annotations

import dataclasses

import pytest
from threadpoolctl import threadpool_info

from ehadata.campaign import campaign_from_text, plan_runs
from ehadata.dataset.tasks import make_tasks, run_task
from ehadata.errors import DatasetError
from ehadata.execution import ProcessExecutor
from ehadata.simulation import simulate
from .conftest import TINY


@pytest.fixture(scope="module")
def task():
    campaign = campaign_from_text(TINY)
    return make_tasks(campaign, plan_runs(campaign), simulate=simulate)[1]


def test_a_task_publishing_its_shard_writes_the_image_it_would_return(task, tmp_path):
    name, n_runs, image = run_task(task)
    published = run_task(dataclasses.replace(task, publish_to=tmp_path))
    assert published == (name, n_runs, None)
    assert (tmp_path / name).read_bytes() == image
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no temporary file left


def test_a_failed_publish_is_one_error_naming_the_shard_and_leaves_nothing(task, tmp_path):
    (tmp_path / task.shard).mkdir()  # the rename onto a directory fails
    with pytest.raises(DatasetError, match=f"cannot write {tmp_path / task.shard}: "):
        run_task(dataclasses.replace(task, publish_to=tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == [task.shard]
    assert not any((tmp_path / task.shard).iterdir())


def blas_threads_after(task) -> list[int]:
    """Run ``task``, then report the thread counts of the BLAS libraries of this process."""
    run_task(task)
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_blas_runs_in_one_thread_in_a_worker_process_only(task, tmp_path):
    before = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    assert blas_threads_after(task) == before  # the coordinator's own threads are left alone
    with ProcessExecutor(1) as pool:
        [threads] = pool.map_unordered(blas_threads_after, [dataclasses.replace(task, publish_to=tmp_path)])
    assert threads and set(threads) == {1}
