"""The common suite: every diagnoser goes through the same checks."""

import numpy as np
import pytest

from ehadata.analysis import open_runs
from ehadata.diagnosers import DIAGNOSERS, NotFittedError, StoredResidual, make_diagnoser
from ehadata.errors import ConfigError, NotApplicableError
from tests.diagnosers.data import chapter_file

FAST = {"ekf": {"interval_s": 4e-3, "n_matching": 1, "max_fit_runs": 2},
        "ukf": {"interval_s": 4e-3, "n_matching": 1, "max_fit_runs": 2},
        "stored": {"signal": "tde_residual_m_s3"},
        "minirocket": {"window_s": 0.1, "decimation": 2, "n_features": 168, "max_train_windows": 600}}


#: Diagnosers of in-loop signals that the chapter-4 file does not store, and the chapter of their data.
CHAPTER = {"ndo-stored": 5, "loe-stored": 5, "nuio-stored": 6}


def _contract_runs(path):
    """6 healthy runs, then 3 faulty ones, of a file."""
    ds, r = open_runs(path)
    return ds, r.subset(np.r_[np.flatnonzero(r.healthy & r.ok)[:6], np.flatnonzero(~r.healthy & r.ok)[:3]])


@pytest.fixture(scope="module")
def runs(small_file):
    ds, r = _contract_runs(small_file)
    yield r
    ds.close()


@pytest.fixture(scope="module")
def chapter_runs():
    opened = {c: _contract_runs(chapter_file(c)) for c in (5, 6)}
    yield {c: r for c, (_, r) in opened.items()}
    for ds, _ in opened.values():
        ds.close()


@pytest.mark.parametrize("name", list(DIAGNOSERS))
def test_contract(request, runs, name):
    if name == "minirocket":
        pytest.importorskip("sktime")                             # the minirocket extra
    if name in CHAPTER:
        runs = request.getfixturevalue("chapter_runs")[CHAPTER[name]]
    d = make_diagnoser(name, **FAST.get(name, {}))
    assert d.get_params()["dwell_s"] == 0.02
    train = runs.subset(np.r_[0, 1, 2, 3, 6])
    test = runs.subset(np.r_[4, 5, 7, 8])
    if d.learned:
        with pytest.raises(NotFittedError):
            d.score(test)
    before = {n: runs.signal(n).copy() for n in d.requires}
    d.fit(train)
    assert np.isfinite(d.threshold_)
    s1 = d.score(test)
    s2 = d.score(test)
    np.testing.assert_array_equal(s1, s2)                        # deterministic
    for n in d.requires:                                          # no input mutation
        np.testing.assert_array_equal(runs.signal(n), before[n])
    assert s1.shape == (len(test), test.time_s.size)
    ch = d.score_channels(test)
    assert ch.shape == (len(test), test.time_s.size, len(d.channels))
    assert np.all(np.isneginf(s1[:, test.time_s < d.arm_s]))    # armed after the transient
    one = d.score(test.subset([2]))                               # batch equals one by one
    np.testing.assert_allclose(one[0], s1[2], rtol=1e-10, atol=0)
    alarm = d.decide(s1, test.time_s)
    assert alarm.dtype == np.int8 and set(np.unique(alarm)) <= {0, 1}
    if d.isolating:
        cls = d.predict_class(test)
        assert cls.shape == s1.shape
    else:
        with pytest.raises(NotApplicableError):
            d.predict_class(test)


def test_not_applicable_names_the_missing_signal(runs):
    d = StoredResidual(signal="ndo_bias_residual")
    with pytest.raises(NotApplicableError, match="ndo_bias_residual"):
        d.fit(runs)


def test_unknown_name_lists_the_registry():
    with pytest.raises(ConfigError, match="fdtde-stored, fdtde-replay"):
        make_diagnoser("nope")


def test_unknown_parameter_is_refused():
    with pytest.raises(ConfigError, match="not a parameter"):
        make_diagnoser("pca").set_params(colour="red")


def test_bad_target_far_is_refused(runs):
    with pytest.raises(ConfigError, match="target_far"):
        make_diagnoser("fdtde-stored", target_far=1.5).fit(runs)
