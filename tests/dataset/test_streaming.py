"""Planning streams: validating and batching a campaign keeps 8 bytes a run, not its plans."""

from __future__ import annotations

import gc
import tracemalloc

import numpy as np

from ehadata.campaign import Planner, campaign_from_text, plan_runs
from ehadata.dataset.tasks import batch_runs, make_tasks

from .conftest import make_campaign
from .test_bad_input import total_runs


def _kept_bytes(fn) -> int:
    """Memory held by ``fn()``'s result and whatever it left behind (garbage collected)."""
    gc.collect()
    tracemalloc.start()
    try:
        result = fn()
        gc.collect()
        kept = tracemalloc.get_traced_memory()[0]
        del result
        return kept
    finally:
        tracemalloc.stop()


def _stream(campaign):
    return batch_runs(((p.batch_key, p.index) for p in Planner(campaign)), campaign.runs_per_task)


def test_validating_a_campaign_does_not_keep_its_plans():
    small, large = campaign_from_text(total_runs(50)), campaign_from_text(total_runs(300))
    _stream(small), _stream(large)  # caches and imports
    growth = _kept_bytes(lambda: _stream(large)) - _kept_bytes(lambda: _stream(small))
    plans = _kept_bytes(lambda: plan_runs(large)) - _kept_bytes(lambda: plan_runs(small))
    assert growth < 100 * 250, growth  # under 100 bytes a run more (8 kept)
    assert plans > 4 * 100 * 250, plans  # keeping the plans costs about a kilobyte a run


def test_the_layout_is_the_tasks_of_the_plans():
    campaign = make_campaign(runs_per_task="5")
    layout = _stream(campaign)
    assert layout.runs.dtype == np.int64 and layout.runs.nbytes == 8 * campaign.n_runs
    tasks = make_tasks(campaign, plan_runs(campaign), simulate=None)
    assert list(layout) == [t.runs for t in tasks]
    assert tasks[0].plans == tuple(Planner(campaign).plan(i) for i in tasks[0].runs)


def test_batches_of_interleaved_keys_are_ordered_by_their_first_run():
    keyed = [("a", 0), ("b", 1), ("a", 2), ("a", 3), ("b", 4), ("c", 5), ("a", 6)]
    layout = batch_runs(iter(keyed), 2)
    assert list(layout) == [(0, 2), (1, 4), (3, 6), (5,)]
    assert list(batch_runs(iter([]), 4)) == []
