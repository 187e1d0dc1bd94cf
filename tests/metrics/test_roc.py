"""ROC/AUC equal to scikit-learn; per-run and per-sample scores; trade-off; magnitude bins."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn import metrics as skm

from ehadata.errors import ConfigError, NotApplicableError
from ehadata.metrics import (
    delay_far_tradeoff,
    detection_probability,
    evaluate_threshold,
    roc_auc,
    roc_curve,
    run_roc,
    run_scores,
    sample_roc,
    wilson_interval,
)

FAST = settings(max_examples=80, deadline=None)

labelled_scores = st.integers(2, 60).flatmap(lambda n: st.tuples(
    st.lists(st.integers(0, 1), min_size=n, max_size=n),
    st.one_of(st.lists(st.integers(-3, 3).map(float), min_size=n, max_size=n),  # many ties
              st.lists(st.floats(-1e6, 1e6), min_size=n, max_size=n))))


@FAST
@given(data=labelled_scores, drop=st.booleans())
def test_roc_curve_equals_sklearn(data, drop):
    y, s = np.array(data[0]), np.array(data[1])
    if y.min() == y.max():
        with pytest.raises(NotApplicableError, match="1 positive|0 positive|negative"):
            roc_curve(y, s)
        return
    c = roc_curve(y, s, drop_intermediate=drop)
    fpr, tpr, thr = skm.roc_curve(y, s, drop_intermediate=drop)
    np.testing.assert_allclose(c.fpr, fpr, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.tpr, tpr, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(c.thresholds, thr)
    assert c.auc == pytest.approx(skm.roc_auc_score(y, s), abs=1e-12)
    assert roc_auc(y, s) == pytest.approx(c.auc, abs=1e-12)
    assert (c.n_positive, c.n_negative) == (int(y.sum()), int((1 - y).sum()))


def test_roc_on_random_data_with_ties_equals_sklearn():
    rng = np.random.default_rng(7)
    y = rng.integers(0, 2, 5000)
    s = np.round(rng.normal(size=5000) + y, 1)  # heavy ties
    c = roc_curve(y, s)
    fpr, tpr, _ = skm.roc_curve(y, s)
    np.testing.assert_allclose(c.fpr, fpr, atol=1e-12)
    np.testing.assert_allclose(c.tpr, tpr, atol=1e-12)
    assert c.auc == pytest.approx(skm.roc_auc_score(y, s), abs=1e-12)


def test_degenerate_cases():
    assert roc_auc([0, 1], [0.0, 1.0]) == 1.0
    assert roc_auc([0, 1], [1.0, 0.0]) == 0.0
    assert roc_auc([0, 1, 0, 1], [2.0, 2.0, 2.0, 2.0]) == 0.5
    with pytest.raises(NotApplicableError, match="got 3 positive and 0 negative"):
        roc_curve([1, 1, 1], [0.1, 0.2, 0.3])
    with pytest.raises(ConfigError, match="^score must be free of NaN"):
        roc_curve([0, 1], [np.nan, 1.0])
    with pytest.raises(ConfigError, match="^y_true must be labels 0/1"):
        roc_curve([0, 2], [0.0, 1.0])
    # -inf ties (runs that can never alarm) form one threshold.
    c = roc_curve([0, 0, 1, 1], [-np.inf, -np.inf, -np.inf, 1.0], drop_intermediate=False)
    np.testing.assert_array_equal(c.thresholds, [np.inf, 1.0, -np.inf])
    assert c.auc == 0.75


T = 0.5 + 0.1 * np.arange(20)   # 0.5 ... 2.4 s


def test_run_scores_use_the_window_after_onset_or_arming():
    s = np.zeros((4, 20))
    s[0, 1] = 9.0          # healthy: transient at 0.6 s, before arming at arm_s = 0.2
    s[0, 10] = 2.0
    s[1, 3] = 9.0          # faulty, onset 1.0 s: the 9 before onset does not count
    s[1, 12:14] = 3.0
    s[2, :] = np.nan       # diverged
    s[3, 15] = 4.0         # single-sample peak: killed by a 2-sample dwell
    onset = np.array([np.nan, 1.0, 1.0, 1.0])
    status = np.array([0, 0, 1, 0])
    div = np.array([np.nan, np.nan, 0.5, np.nan])
    rs = run_scores(s, T, onset, arm_s=0.2, status=status, diverged_at_s=div)
    np.testing.assert_array_equal(rs.score[[0, 1, 3]], [2.0, 3.0, 4.0])
    np.testing.assert_allclose(rs.start_s, [0.7, 1.0, 1.0, 1.0])
    assert rs.excluded_reason.tolist() == ["", "", "never_reached_onset", ""]
    rs = run_scores(s, T, onset, dwell_s=0.2, arm_s=0.2, status=status, diverged_at_s=div)
    np.testing.assert_array_equal(rs.score[[0, 1, 3]], [0.0, 3.0, 0.0])
    rs = run_scores(s, T, onset, arm_s=5.0, status=status, diverged_at_s=div)
    assert rs.excluded_reason.tolist() == ["never_armed", "never_armed", "never_reached_onset", "never_armed"]


def synthetic(n_runs=60, seed=3):
    rng = np.random.default_rng(seed)
    s = np.abs(rng.normal(size=(n_runs, 20)))
    onset = np.where(np.arange(n_runs) % 2 == 0, np.nan, 1.3)
    grow = np.clip(T - 1.3, 0, None) * rng.uniform(0, 4, size=(n_runs, 1))
    return s + np.where(np.isnan(onset)[:, None], 0.0, grow), onset


def test_run_roc_equals_sklearn_on_run_scores():
    s, onset = synthetic()
    rs = run_scores(s, T, onset, dwell_s=0.2)
    c = run_roc(s, T, onset, dwell_s=0.2)
    assert c.auc == pytest.approx(skm.roc_auc_score(rs.faulty, rs.score), abs=1e-12)
    assert c.n_excluded == 0 and c.n_positive == 30


def test_sample_roc_labels_samples_by_the_active_flag():
    s, onset = synthetic()
    rng = np.random.default_rng(0)
    active = ((T >= 1.3)[None, :] & ~np.isnan(onset)[:, None]
              & (rng.uniform(size=s.shape) < 0.7)).astype(np.int8)
    c = sample_roc(s, T, onset, active=active)
    assert c.auc == pytest.approx(skm.roc_auc_score(active.ravel(), s.ravel()), abs=1e-12)
    assert c.n_positive == active.sum()


def test_sample_roc_points_are_the_tep_rates_of_the_alarm():
    s, onset = synthetic()
    c = sample_roc(s, T, onset, dwell_s=0.2, arm_s=0.3, drop_intermediate=False)
    j = len(c.thresholds) // 2
    theta = np.nextafter(c.thresholds[j], -np.inf)  # alarm rule is score > theta
    r = evaluate_threshold(s, T, onset, theta, dwell_s=0.2, arm_s=0.3)
    assert r.sample_false_alarm_rate == pytest.approx(c.fpr[j])
    assert r.sample_detection_rate == pytest.approx(c.tpr[j])


def test_sample_roc_ranks_the_dwell_applied_score_and_equals_sklearn():
    s, onset = synthetic()
    n = 3                                            # dwell 0.2 s at dt = 0.1 s: 2 samples -> ceil = 2
    c = sample_roc(s, T, onset, dwell_s=0.25)        # 3 samples
    level = np.full_like(s, -np.inf)
    for k in range(n - 1, s.shape[1]):
        level[:, k] = s[:, k - n + 1:k + 1].min(axis=1)
    level[np.isinf(level)] = level[np.isfinite(level)].min() - 1.0   # same ranks; sklearn refuses inf
    positive = (T[None, :] >= 1.3 - 1e-9) & ~np.isnan(onset)[:, None]
    assert c.auc == pytest.approx(skm.roc_auc_score(positive.ravel(), level.ravel()), abs=1e-12)
    assert c.auc != pytest.approx(skm.roc_auc_score(positive.ravel(), s.ravel()), abs=1e-6)
    thin = sample_roc(s, T, onset, dwell_s=0.25, max_points=600)
    every2 = np.arange(s.shape[1]) % 2 == 0
    assert thin.n_positive + thin.n_negative == s[:, every2].size
    assert thin.auc == pytest.approx(skm.roc_auc_score(positive[:, every2].ravel(), level[:, every2].ravel()),
                                     abs=1e-12)


@pytest.mark.parametrize("kwargs", [dict(), dict(dwell_s=0.2, hysteresis=0.5, latch=True),
                                    dict(arm_s=0.3, persist_s=0.0)])
def test_tradeoff_equals_threshold_by_threshold_reports(kwargs):
    s, onset = synthetic()
    s[5, 15:] = np.nan
    status = np.zeros(60, dtype=np.int8)
    status[5] = 1
    div = np.where(status == 1, T[15], np.nan)
    thresholds = np.array([4.0, 0.5, 1.5, 2.5, 3.0, 10.0])
    curve = delay_far_tradeoff(s, T, onset, thresholds=thresholds, status=status, diverged_at_s=div,
                               **{k: v for k, v in kwargs.items() if k in ("dwell_s", "arm_s")})
    for g, theta in enumerate(thresholds):
        r = evaluate_threshold(s, T, onset, theta, status=status, diverged_at_s=div, **kwargs)
        for name, attr in (("detected", "detected_fraction"), ("false_alarm", "false_alarm_fraction"),
                           ("missed", "missed_fraction"), ("healthy_false_alarm_rate",) * 2,
                           ("false_alarms_per_hour",) * 2, ("delay_mean_s",) * 2, ("delay_median_s",) * 2,
                           ("delay_p90_s",) * 2):
            np.testing.assert_allclose(getattr(curve, name)[g], getattr(r, attr), rtol=1e-12, err_msg=name)
    assert (curve.n_healthy, curve.n_faulty, curve.n_excluded) == (30, 30, 0)
    assert curve.missed[-1] == 1.0
    np.testing.assert_allclose(curve.detected + curve.false_alarm + curve.missed, 1.0)


def test_detection_probability_bins_and_wilson_intervals():
    detected = np.array([1, 0, 1, 1, 0, 1, 1, 1], dtype=bool)
    magnitude = np.array([0.1, 0.2, 0.4, 0.6, 0.7, 1.0, np.nan, 5.0])
    b = detection_probability(detected, magnitude, bin_edges=[0.0, 0.5, 1.0])
    np.testing.assert_array_equal(b.n_runs, [3, 3])
    np.testing.assert_array_equal(b.n_detected, [2, 2])
    assert b.n_outside == 2
    w = wilson_interval(2, 3)
    np.testing.assert_allclose(b.probability.lower, [w.lower, w.lower])
    np.testing.assert_allclose(b.probability.estimate, [2 / 3, 2 / 3])
    with pytest.raises(ConfigError, match="^bin_edges must be a strictly increasing"):
        detection_probability(detected, magnitude, bin_edges=[1.0, 0.5])
