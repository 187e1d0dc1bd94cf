"""Threshold rules: validation, hand cases, and the held-out 1 % false alarm check."""

import numpy as np
import pytest
from scipy.signal import lfilter

from ehadata.errors import ConfigError, NotApplicableError
from ehadata.metrics import (
    FalseAlarmQuantile,
    Fixed,
    KSigma,
    ThesisMargin,
    alarm_sequence,
    dwell_max_score,
    evaluate_threshold,
)

T = 0.01 * np.arange(150)   # 1.5 s at 100 Hz


def healthy_scores(n_runs, seed):
    """|AR(1)| residuals: correlated in time like an observer residual, seeded."""
    rng = np.random.default_rng(seed)
    e = rng.normal(size=(n_runs, T.size))
    return np.abs(lfilter([np.sqrt(1 - 0.8 ** 2)], [1.0, -0.8], e, axis=1))


@pytest.mark.parametrize("make, match", [
    (lambda: FalseAlarmQuantile(target_far=1.5), r"^FalseAlarmQuantile\.target_far must be "
                                                 r"a float in \(0, 1\); got 1\.5$"),
    (lambda: FalseAlarmQuantile(target_far=0.0), r"^FalseAlarmQuantile\.target_far must be"),
    (lambda: FalseAlarmQuantile(per="hour"), r"^FalseAlarmQuantile\.per must be one of"),
    (lambda: FalseAlarmQuantile(dwell_s=-1.0), r"^FalseAlarmQuantile\.dwell_s must be"),
    (lambda: ThesisMargin(margin=0.0), r"^ThesisMargin\.margin must be a finite float > 0"),
    (lambda: ThesisMargin(skip_s=-0.5), r"^ThesisMargin\.skip_s must be"),
    (lambda: KSigma(k=-3.0), r"^KSigma\.k must be a finite float > 0; got -3\.0$"),
    (lambda: KSigma(k=True), r"^KSigma\.k must be"),
    (lambda: Fixed(value=np.nan), r"^Fixed\.value must be a finite float"),
])
def test_parameters_are_validated_with_one_line_errors(make, match):
    with pytest.raises(ConfigError, match=match):
        make()


def test_rules_are_frozen_keyword_only_dataclasses():
    rule = ThesisMargin()
    assert (rule.margin, rule.skip_s) == (1.5, 1.0)
    with pytest.raises(AttributeError):
        rule.margin = 2.0
    with pytest.raises(TypeError):
        ThesisMargin(2.0)


def test_fixed_thesis_and_ksigma_by_hand():
    s = np.zeros((2, 150))
    s[0, 20] = -9.0     # inside the skipped first second
    s[0, 120] = -2.0    # |score| counts
    s[1, 130] = 1.0
    assert Fixed(value=0.7).select(s, T) == 0.7
    assert ThesisMargin().select(s, T) == pytest.approx(3.0)
    assert ThesisMargin(margin=2.0, skip_s=0.0).select(s, T) == pytest.approx(18.0)
    x = s.ravel()
    assert KSigma(k=2.0).select(s, T) == pytest.approx(x.mean() + 2.0 * x.std(ddof=1))


def test_calibration_refuses_nan_and_empty_windows():
    s = healthy_scores(3, 0)
    s[1, 100:] = np.nan
    with pytest.raises(NotApplicableError, match="NaN in 1 of 3 runs"):
        KSigma().select(s, T)
    with pytest.raises(NotApplicableError, match="skip_s = 2.0 s leaves no calibration sample"):
        ThesisMargin(skip_s=2.0).select(healthy_scores(3, 0), T)


@pytest.mark.parametrize("dwell_s", [0.0, 0.05])
def test_far_quantile_per_run_is_the_smallest_threshold_meeting_the_target(dwell_s):
    cal = healthy_scores(400, 1)
    rule = FalseAlarmQuantile(target_far=0.05, dwell_s=dwell_s, skip_s=0.2)
    theta = rule.select(cal, T)
    m = dwell_max_score(cal, dwell_s=dwell_s, time_s=T, start_s=0.2)
    assert np.mean(m > theta) <= 0.05
    assert np.mean(m > np.nextafter(theta, -np.inf)) > 0.05   # no smaller threshold works
    assert np.sum(m > theta) == 20


def test_far_quantile_per_sample_bounds_the_alarmed_sample_fraction():
    cal = healthy_scores(50, 2)
    theta = FalseAlarmQuantile(target_far=0.02, per="sample", dwell_s=0.03).select(cal, T)
    frac = alarm_sequence(cal, theta, dwell_s=0.03, time_s=T).mean()
    assert frac <= 0.02
    assert alarm_sequence(cal, np.nextafter(theta, -np.inf), dwell_s=0.03,
                          time_s=T).mean() > 0.02


def test_far_quantile_holds_on_held_out_runs():
    """1 % per-run false alarms chosen on 2,000 runs gives ~1 % on 2,000 other runs.

    Tolerance: the held-out rate has two binomial-size sources of spread, the calibration
    order statistic (its exceedance probability has sd ~ sqrt(p(1-p)/n)) and the held-out
    count (sd sqrt(p(1-p)/n)); with p = 0.01 and n = 2000 the combined sd is
    sqrt(2 p (1-p) / n) = 0.0031 and we accept 3 sd: |rate - 0.01| <= 0.0094.
    """
    rule = FalseAlarmQuantile(target_far=0.01, per="run", dwell_s=0.05)
    theta = rule.select(healthy_scores(2000, 11), T)
    held_out = healthy_scores(2000, 12)
    report = evaluate_threshold(held_out, T, np.full(2000, np.nan), theta, dwell_s=0.05)
    tol = 3 * np.sqrt(2 * 0.01 * 0.99 / 2000)
    assert abs(report.healthy_false_alarm_rate - 0.01) <= tol
    assert report.n_healthy == 2000 and report.n_excluded == 0


def test_evaluate_threshold_is_alarm_sequence_then_detection_report():
    s = healthy_scores(4, 3)
    s[2:, 80:] += 5.0
    onset = np.array([np.nan, np.nan, 0.8, 0.8])
    r = evaluate_threshold(s, T, onset, 4.0, dwell_s=0.02)
    np.testing.assert_allclose(r.detection_delay_s[2:], [0.01, 0.01])
    assert r.missed_fraction == 0.0


def test_residual_rules_refuse_bounded_scores():
    from ehadata.metrics import check_rule_applies

    for rule in (ThesisMargin(), KSigma()):
        check_rule_applies(rule, "residual", "'fdtde-stored'")
        check_rule_applies(rule, "signed-residual", "'ndo-replay'")
        with pytest.raises(NotApplicableError, match=r"assumes an unbounded residual; the score of "
                                                     r"'random-forest' is a probability in \[0, 1\]"):
            check_rule_applies(rule, "probability", "'random-forest'")
        with pytest.raises(NotApplicableError, match="isolation-forest anomaly score"):
            check_rule_applies(rule, "anomaly-score", "'iforest'")
    check_rule_applies(FalseAlarmQuantile(), "probability", "'random-forest'")
    with pytest.raises(ConfigError, match="score_kind must be one of residual"):
        check_rule_applies(Fixed(value=1.0), "odds", "'x'")


def test_certifiable_targets_and_the_default_target():
    from ehadata.metrics import alarm_level, check_certifiable, default_target_far, smallest_certifiable_far

    assert smallest_certifiable_far(6) == 1 / 7
    check_certifiable(1 / 7, 6, "run")
    with pytest.raises(NotApplicableError, match=r"^a target false-alarm rate of 0.01 per run \(--far\) is "
                                                 r"impossible with 6 healthy calibration runs: the lowest "
                                                 r"they can certify is 1/\(n\+1\) = 0.143$"):
        check_certifiable(0.01, 6, "run")
    assert default_target_far(6) == 1 / 7 and default_target_far(99) == 0.01 and default_target_far(500) == 0.01
    # the default target at n = 6 selects the largest calibration peak
    s = healthy_scores(6, 5)
    peaks = alarm_level(s, dwell_s=0.02, time_s=T).max(axis=1)
    assert FalseAlarmQuantile(target_far=default_target_far(6), dwell_s=0.02).select(s, T) == peaks.max()


def test_rules_say_what_they_do():
    assert Fixed(value=2.5).describe() == "fixed threshold 2.5"
    assert ThesisMargin(margin=1.5).describe() == "thesis margin 1.5 x max |score| of the healthy calibration runs"
    assert "at most 0.05 of the calibration healthy runs" in FalseAlarmQuantile(target_far=0.05).describe()
    assert KSigma(k=3).describe() == "k-sigma: mean + 3 std of the healthy calibration samples"
