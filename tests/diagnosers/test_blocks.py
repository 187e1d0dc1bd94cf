"""Scoring and class prediction in blocks of runs give the numbers of one pass over every run.

Filters, replays and the forest are bit-identical; PCA's projection is a matrix product, which
BLAS sums in another order for another shape, so its scores may differ in the last bit, but no
decision changes.
"""

import json

import numpy as np
import pytest

import ehadata.diagnosers.base as base
from ehadata.analysis import evaluate, open_runs
from ehadata.diagnosers import make_diagnoser
from tests.diagnosers.data import campaign_file


@pytest.fixture(scope="module")
def runs():
    ds, runs = open_runs(campaign_file())
    yield runs
    ds.close()


@pytest.mark.parametrize("name", ["fdtde-replay", "pca", "random-forest", "nuio-replay", "ndo-replay"])
def test_blocked_evaluation_equals_one_pass(runs, name, monkeypatch):
    def outcome():
        ev = evaluate(runs, make_diagnoser(name))
        s = ev.summary()
        decisions = {k: s[k] for k in ("outcome_counts", "n_detected", "n_false_alarm", "n_missed",
                                       "isolation_accuracy", "confusion") if k in s}
        return ev.scores, ev.report.outcome, ev.isolated_class, json.dumps(decisions, sort_keys=True, default=str)

    monkeypatch.setattr(base, "SCORE_BLOCK_RUNS", 10_000)
    one = outcome()
    monkeypatch.setattr(base, "SCORE_BLOCK_RUNS", 5)            # 18 held-out runs: blocks of 5, 5, 5, 3
    blocked = outcome()
    exact = name != "pca"
    if exact:
        np.testing.assert_array_equal(blocked[0], one[0])
    else:
        np.testing.assert_allclose(blocked[0], one[0], rtol=1e-12, atol=0)
    np.testing.assert_array_equal(blocked[1], one[1])
    np.testing.assert_array_equal(blocked[2], one[2])
    assert blocked[3] == one[3]
