"""Metrics and threshold selection for offline diagnoser evaluation.

Pure functions on arrays: scores ``(n_runs, n_time)`` on a shared uniform grid
``time_s``, per-run labels ``onset_s`` (NaN = healthy), ``fault_class``, ``status`` and
``diverged_at_s``. Every metric is defined in its docstring and in ``analysis/README.md``.

* :mod:`~ehadata.metrics.decision`: scores to alarms (threshold, dwell, hysteresis);
* :mod:`~ehadata.metrics.detection`: the outcome of every run from its first alarm
  (detected, false alarm, missed, clean), detection delay, false alarms per hour;
* :mod:`~ehadata.metrics.estimation`: fault-size estimation error against the truth;
* :mod:`~ehadata.metrics.isolation`: confusion matrix, isolation time;
* :mod:`~ehadata.metrics.roc`: ROC/AUC per run and per sample, delay/false-alarm trade-off,
  detection probability against magnitude;
* :mod:`~ehadata.metrics.thresholds`: threshold selection rules;
* :mod:`~ehadata.metrics.stats`: Wilson and bootstrap intervals, diagnoser ranking.
"""

from ehadata.metrics.decision import alarm_level, alarm_sequence, dwell_max_score, dwell_samples
from ehadata.metrics.detection import OUTCOMES, DetectionReport, detection_report
from ehadata.metrics.estimation import SizeEstimationReport, size_estimation_report
from ehadata.metrics.isolation import (
    ConfusionReport,
    IsolationReport,
    confusion_report,
    isolation_report,
)
from ehadata.metrics.roc import (
    BinnedDetection,
    RocCurve,
    RunScores,
    TradeoffCurve,
    delay_far_tradeoff,
    detection_probability,
    first_alarm_indices,
    roc_auc,
    roc_curve,
    run_roc,
    run_scores,
    sample_roc,
)
from ehadata.metrics.stats import (
    ConfidenceInterval,
    RankedDiagnoser,
    bootstrap_ci,
    rank_diagnosers,
    wilson_interval,
)
from ehadata.metrics.thresholds import (
    DEFAULT_TARGET_FAR,
    SCORE_KINDS,
    FalseAlarmQuantile,
    Fixed,
    KSigma,
    ThesisMargin,
    ThresholdRule,
    check_certifiable,
    check_rule_applies,
    check_score_kind,
    default_target_far,
    evaluate_threshold,
    smallest_certifiable_far,
)

__all__ = [
    "BinnedDetection",
    "ConfidenceInterval",
    "ConfusionReport",
    "DEFAULT_TARGET_FAR",
    "DetectionReport",
    "FalseAlarmQuantile",
    "Fixed",
    "IsolationReport",
    "KSigma",
    "OUTCOMES",
    "RankedDiagnoser",
    "RocCurve",
    "RunScores",
    "SCORE_KINDS",
    "SizeEstimationReport",
    "ThesisMargin",
    "ThresholdRule",
    "TradeoffCurve",
    "alarm_level",
    "alarm_sequence",
    "bootstrap_ci",
    "check_certifiable",
    "check_rule_applies",
    "check_score_kind",
    "confusion_report",
    "default_target_far",
    "delay_far_tradeoff",
    "detection_probability",
    "detection_report",
    "dwell_max_score",
    "dwell_samples",
    "evaluate_threshold",
    "first_alarm_indices",
    "isolation_report",
    "rank_diagnosers",
    "roc_auc",
    "roc_curve",
    "run_roc",
    "run_scores",
    "sample_roc",
    "size_estimation_report",
    "smallest_certifiable_far",
    "wilson_interval",
]
