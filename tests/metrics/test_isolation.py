"""Confusion matrix against scikit-learn, isolation time by hand."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.metrics import accuracy_score, confusion_matrix, precision_score, recall_score

from ehadata.errors import ConfigError
from ehadata.metrics import confusion_report, isolation_report

FAST = settings(max_examples=60, deadline=None)
CLASSES = ["healthy", "leakage", "loe", "sensor_position", "friction"]


@pytest.mark.filterwarnings("ignore:A single label was found")
@FAST
@given(data=st.lists(st.tuples(st.sampled_from(CLASSES), st.sampled_from(CLASSES)),
                     min_size=1, max_size=40))
def test_confusion_equals_sklearn(data):
    y_true = np.array([a for a, _ in data])
    y_pred = np.array([b for _, b in data])
    r = confusion_report(y_true, y_pred)
    assert list(r.labels) == sorted(set(y_true) | set(y_pred))
    np.testing.assert_array_equal(r.matrix, confusion_matrix(y_true, y_pred, labels=r.labels))
    assert r.accuracy == pytest.approx(accuracy_score(y_true, y_pred))
    labels = list(r.labels)
    np.testing.assert_allclose(
        r.recall, recall_score(y_true, y_pred, labels=labels, average=None,
                               zero_division=np.nan))
    np.testing.assert_allclose(
        r.precision, precision_score(y_true, y_pred, labels=labels, average=None,
                                     zero_division=np.nan))


def test_given_label_order_is_kept_and_must_cover_every_class():
    y_true = np.array(["loe", "healthy", "loe", "leakage"])
    y_pred = np.array(["loe", "loe", "healthy", "leakage"])
    order = ("leakage", "loe", "healthy", "friction")
    r = confusion_report(y_true, y_pred, labels=order)
    assert r.labels == order
    np.testing.assert_array_equal(r.matrix, confusion_matrix(y_true, y_pred, labels=order))
    np.testing.assert_array_equal(r.support, [1, 2, 1, 0])
    assert np.isnan(r.recall[3]) and np.isnan(r.precision[3])
    assert r.to_dict()["matrix"][1] == [0, 1, 1, 0]
    with pytest.raises(ConfigError, match=r"labels must contain every class.*\['loe'\]"):
        confusion_report(y_true, y_pred, labels=("leakage", "healthy"))
    with pytest.raises(ConfigError, match="^labels must be distinct"):
        confusion_report(y_true, y_pred, labels=("loe", "loe", "healthy", "leakage"))


T = 2.0 + 0.25 * np.arange(8)  # 2.0 ... 3.75 s


def test_isolation_time_by_hand():
    iso = np.array([
        ["", "", "", "loe", "leakage", "leakage", "leakage", "leakage"],    # flicker, then right
        ["", "", "", "leakage", "leakage", "loe", "loe", "loe"],            # right, then wrong
        ["", "", "", "", "", "", "", ""],                                   # healthy
        ["", "leakage", "leakage", "leakage", "", "", "", ""],              # diverges at 3.0
    ])
    onset = np.array([2.5, 2.5, np.nan, 2.6])
    truth = np.array(["leakage", "leakage", "healthy", "leakage"])
    status = np.array([0, 0, 0, 1])
    div = np.array([np.nan, np.nan, np.nan, 3.0])
    r = isolation_report(iso, T, onset, truth, status=status, diverged_at_s=div)
    # the diverged run is evaluated on its valid samples (before 3.0 s)
    np.testing.assert_array_equal(r.isolation_s, [3.0, np.nan, np.nan, 2.75])
    np.testing.assert_allclose(r.isolation_delay_s, [0.5, np.nan, np.nan, 0.15])
    assert r.excluded_reason.tolist() == ["", "", "healthy", ""]
    assert (r.n_faulty, r.n_diverged, r.n_never_reached_onset) == (3, 1, 0)
    assert r.isolation_rate == pytest.approx(2 / 3) and r.mean_isolation_delay_s == pytest.approx(0.325)
    r = isolation_report(iso, T, onset, truth, persist_s=0.5, status=status, diverged_at_s=div)
    np.testing.assert_array_equal(r.isolation_s, [3.0, 2.75, np.nan, 2.75])
    assert r.isolation_rate == 1.0 and r.n_faulty == 3
    assert r.median_isolation_delay_s == pytest.approx(0.25)
    r = isolation_report(iso, T, onset, truth, status=status, diverged_at_s=np.array([np.nan, np.nan, np.nan, 2.2]))
    assert r.excluded_reason[3] == "never_reached_onset"


def test_isolation_rejects_a_mis_shaped_class_array():
    with pytest.raises(ConfigError, match=r"^isolated_class must be an array of str shaped"):
        isolation_report(np.array(["loe"] * 8), T, [2.5], ["loe"])
