"""MiniRocket baseline: learned on training runs only, causal, seeded, isolating by class."""

import dataclasses
import sys

import numpy as np
import pytest

from ehadata.analysis import evaluate, open_runs
from ehadata.diagnosers import HEALTHY, MiniRocketIsolator
from ehadata.errors import NotApplicableError

pytest.importorskip("sktime")

#: Short windows and few features: seconds, not minutes.
SMALL = {"window_s": 0.1, "decimation": 2, "hop_s": 0.05, "n_features": 168, "max_train_windows": 600}


@pytest.fixture(scope="module")
def runs(small_file):
    ds, r = open_runs(small_file)
    yield r
    ds.close()


@pytest.fixture(scope="module")
def ev(runs):
    return evaluate(runs, MiniRocketIsolator(**SMALL))


def test_learned_on_training_runs_and_better_than_chance(runs, ev):
    d = ev.diagnoser
    train = set(runs.select(split="train").index.tolist())
    assert set(d.fitted_runs_.tolist()) <= train and set(d.calibration_runs_.tolist()) <= train
    assert not set(d.fitted_runs_.tolist()) & set(d.calibration_runs_.tolist())
    assert not set(ev.heldout.index.tolist()) & train
    assert d.transform_.num_kernels_ == 168
    assert ev.roc is not None and ev.roc.auc > 0.7


def test_scores_are_probabilities_and_classes_are_the_campaigns(runs, ev):
    d = ev.diagnoser
    assert MiniRocketIsolator.score_kind == "probability"
    finite = ev.scores[np.isfinite(ev.scores)]
    assert finite.size and finite.min() >= 0.0 and finite.max() <= 1.0
    assert d.classes_[0] == HEALTHY
    assert set(d.classes_.tolist()) <= set(runs.labels["fault_class"].tolist())
    ch = d.score_channels(ev.heldout)
    p = ch[np.isfinite(ch).all(axis=2)]
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)
    assert set(ev.isolated_class.tolist()) <= set(d.classes_.tolist())
    assert ev.confusion is not None and ev.confusion.matrix.sum() == ev.report.evaluated.sum()


def test_seeded_and_deterministic(runs, ev):
    train = runs.select(split="train")
    np.random.seed(3)
    state = np.random.get_state()[1].copy()
    again = MiniRocketIsolator(**SMALL).fit(train)
    np.testing.assert_array_equal(np.random.get_state()[1], state)     # numpy's global generator untouched
    np.testing.assert_array_equal(again.score(ev.heldout), ev.scores)
    other = MiniRocketIsolator(**SMALL, random_state=1).fit(train)
    assert not np.array_equal(other.score(ev.heldout), ev.scores)


def test_causal_held_score(ev):
    """Changing the samples after instant k changes no score at or before k."""
    d, h = ev.diagnoser, ev.heldout.subset([0, 1])
    k = int(np.searchsorted(h.time_s, 2.5))

    def read(name, rows):
        x = np.array(h.signal(name)[rows], dtype=np.float64)
        x[:, k + 1:] *= 1.5
        return x

    changed = dataclasses.replace(h, _read=read, _cache={})
    a, b = d.score(h), d.score(changed)
    np.testing.assert_array_equal(a[:, :k + 1], b[:, :k + 1])
    assert not np.array_equal(a[:, k + 1:], b[:, k + 1:])


def test_without_sktime_it_says_how_to_install(runs, monkeypatch):
    monkeypatch.setitem(sys.modules, "sktime.transformations.rocket", None)
    with pytest.raises(NotApplicableError, match=r"pip install 'ehadata\[minirocket\]'"):
        MiniRocketIsolator(**SMALL).fit(runs.select(split="train"))


def test_bad_window_is_refused(runs):
    with pytest.raises(ValueError, match="window_s must be at least 36 recording intervals"):
        MiniRocketIsolator(window_s=0.03).fit(runs.select(split="train"))



def test_pickles_without_the_scored_runs_and_names_its_vocabulary(ev):
    import pickle

    d = ev.diagnoser
    d.score(ev.heldout)                                    # memoises the last runs scored
    clone = pickle.loads(pickle.dumps(d))
    np.testing.assert_array_equal(clone.score(ev.heldout), ev.scores)
    assert d.isolation_vocabulary() == tuple(d.classes_.tolist())
    assert d.true_class(ev.heldout).tolist() == ev.heldout.labels["fault_class"].tolist()
