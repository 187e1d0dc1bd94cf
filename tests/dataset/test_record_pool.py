"""A worker's record arrays reused from task to task: the same bits as fresh arrays, flat memory."""

from __future__ import annotations

import numpy as np

from ehadata.campaign import plan_runs
from ehadata.result import STATUS_DIVERGED
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate
from ehadata.simulation.records import RecordPool
from ehadata.simulation.steps import Limits

from .conftest import make_campaign


def _batches():
    """The tiny campaign's runs as three batches: the first 5, all 12 in reverse order (faulty runs
    first), then the 3 healthy ones, whose ground truth is never written (it is zero)."""
    campaign = make_campaign()
    plans = plan_runs(campaign)
    scenarios = [scenario_from_dict(p.scenario) for p in plans]
    seeds = [p.noise_seed for p in plans]
    assert all(not sc.faults for sc in scenarios[:3]) and all(sc.faults for sc in scenarios[-3:])
    return campaign, [(scenarios[:5], seeds[:5]), (scenarios[::-1], seeds[::-1]), (scenarios[:3], seeds[:3])]


def _snapshot(result):
    return {name: np.array(values, copy=True) for name, values in result.signals.items()}, result.status.copy()


def test_pooled_records_equal_fresh_ones_and_reuse_one_buffer_per_kind():
    campaign, batches = _batches()
    pool = RecordPool()
    # the first and last batches diverge (their later records are NaN); the last reuses rows of
    # the second, where every record was written and faulty runs wrote their ground truth
    limits = [Limits(position_m=1e-4), Limits(), Limits(position_m=2e-4)]
    held, statuses = [], []
    for (scenarios, seeds), limit in zip(batches, limits):
        kwargs = dict(seeds=seeds, record_interval_s=campaign.record_interval_s, limits=limit)
        pooled = _snapshot(simulate(scenarios, pool=pool, **kwargs))
        fresh = _snapshot(simulate(scenarios, **kwargs))
        assert list(pooled[0]) == list(fresh[0])
        for name in fresh[0]:
            assert pooled[0][name].tobytes() == fresh[0][name].tobytes(), name  # bit for bit, NaNs included
        np.testing.assert_array_equal(pooled[1], fresh[1])
        statuses.append(pooled[1])
        held.append({kind: buf for kind, buf in pool._buffers.items()})
    assert np.all(statuses[0] == STATUS_DIVERGED) and np.all(statuses[2] == STATUS_DIVERGED)
    assert not np.any(statuses[1] == STATUS_DIVERGED)
    # the 12-run batch replaced the 5-run buffers; the 3-run batch took the first rows of those
    assert all(held[2][kind] is held[1][kind] for kind in held[1])
    assert all(buf.shape[0] == 12 for buf in held[2].values())
    pool.clear()
    assert not pool._buffers


def test_memory_of_a_pool_is_flat_in_the_number_of_batches():
    campaign, batches = _batches()
    scenarios, seeds = batches[1]  # all 12 runs
    pool = RecordPool()
    sizes = []
    for _ in range(4):
        simulate(scenarios, seeds=seeds, record_interval_s=campaign.record_interval_s, pool=pool)
        sizes.append((len(pool._buffers), sum(b.nbytes for b in pool._buffers.values()),
                      {k: id(b) for k, b in pool._buffers.items()}))
    assert sizes[0][0] == 7 and all(s == sizes[0] for s in sizes)
