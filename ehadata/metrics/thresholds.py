"""Threshold selection rules, calibrated on healthy runs, and their held-out evaluation.

Every rule is a small frozen dataclass with one method,
``select(calibration_scores, time_s) -> float``, that looks only at healthy calibration
runs (scores shaped ``(n_runs, n_time)`` on the grid ``time_s``):

* :class:`Fixed`: a given value;
* :class:`ThesisMargin`: ``margin * max |score|`` over the healthy runs after the initial
  transient (the rule of the thesis);
* :class:`FalseAlarmQuantile`: the smallest threshold whose false alarm rate on the
  calibration runs is at most a target, per run or per sample, with the dwell applied;
* :class:`KSigma`: ``mean + k * std`` of the healthy samples (the Shewhart / 3-sigma rule
  [1]_).

Score kinds (:data:`SCORE_KINDS`): every diagnoser declares what its score is. The thesis
margin and k-sigma assume an unbounded residual (a margin above the healthy maximum, a
multiple of the healthy spread, must remain a reachable score); :func:`check_rule_applies`
refuses them for bounded scores (a probability in [0, 1], an isolation-forest score in
(0, 1]), for which ``1.5 x max`` can lie above every possible score.

Every rule says in words what it did (:meth:`describe`), for reports.

:func:`evaluate_threshold` reports the rates the chosen threshold gives on held-out runs.

References
----------
.. [1] D. C. Montgomery, *Introduction to Statistical Quality Control*, 7th ed., Wiley,
   2012 (ch. 6, Shewhart limits).
.. [2] L. H. Chiang, E. L. Russell and R. D. Braatz, *Fault Detection and Diagnosis in
   Industrial Systems*, Springer, 2001 (thresholds at a chosen false alarm level).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ehadata.errors import NotApplicableError, bad_value
from ehadata.metrics._common import check_real, per_sample, time_grid
from ehadata.metrics.decision import alarm_level, alarm_sequence
from ehadata.metrics.detection import DetectionReport, detection_report

PER_CHOICES = ("run", "sample")

#: Score kinds a diagnoser may declare, with their range; True where the range is unbounded.
SCORE_KINDS = {
    "residual": ("unbounded, >= 0 (0 = nothing abnormal)", True),
    "signed-residual": ("unbounded, either sign", True),
    "probability": ("a probability in [0, 1]", False),
    "anomaly-score": ("an isolation-forest anomaly score in (0, 1]", False),
}


def check_score_kind(who: str, kind: str) -> None:
    """Raise :class:`~ehadata.errors.ConfigError` unless ``kind`` is a key of :data:`SCORE_KINDS`."""
    if kind not in SCORE_KINDS:
        raise bad_value(f"{who}.score_kind", f"one of {', '.join(SCORE_KINDS)}", kind)


def check_rule_applies(rule, score_kind: str, who: str) -> None:
    """Refuse a rule that assumes an unbounded residual on a bounded score.

    Raises
    ------
    NotApplicableError
        ``rule`` has ``assumes_unbounded_score`` and ``score_kind`` is bounded.
    """
    check_score_kind(who, score_kind)
    if getattr(rule, "assumes_unbounded_score", False) and not SCORE_KINDS[score_kind][1]:
        raise NotApplicableError(
            f"{type(rule).__name__} assumes an unbounded residual; the score of {who} is "
            f"{SCORE_KINDS[score_kind][0]}: use a false-alarm quantile or a fixed threshold")


class ThresholdRule(Protocol):
    """What every threshold rule provides (``describe`` and ``assumes_unbounded_score`` are
    optional: without them the rule is described by its ``repr`` and applies to any score)."""

    def select(self, calibration_scores: np.ndarray, time_s: np.ndarray) -> float:
        """The threshold chosen from healthy calibration runs."""

    def describe(self) -> str:
        """The rule in words."""


def _calibration_window(calibration_scores: np.ndarray, time_s: np.ndarray, skip_s: float,
                        rule: str) -> tuple[np.ndarray, np.ndarray]:
    """Validated scores and the mask of samples with ``t >= time_s[0] + skip_s``.

    Raises NotApplicableError if the calibration scores hold NaN (a diverged healthy run
    must be removed by the caller, not silently ignored) or the window is empty.
    """
    grid = time_grid(time_s)
    s = per_sample("calibration_scores", calibration_scores, grid)
    n_nan = int(np.isnan(s).any(axis=1).sum())
    if n_nan:
        raise NotApplicableError(
            f"{rule}: calibration_scores has NaN in {n_nan} of {s.shape[0]} runs; "
            "calibrate on healthy runs that did not diverge")
    first = int(grid.index_at_or_after(grid.time_s[0] + skip_s))
    if first >= grid.n_time:
        raise NotApplicableError(
            f"{rule}: skip_s = {skip_s} s leaves no calibration sample "
            f"(record {grid.time_s[-1] - grid.time_s[0]:.6g} s long)")
    window = np.zeros(grid.n_time, dtype=bool)
    window[first:] = True
    return s, window


#: The false-alarm target of the default rule, when the calibration set can certify it.
DEFAULT_TARGET_FAR = 0.01


def smallest_certifiable_far(n_calibration: int) -> float:
    """``1 / (n + 1)``: the lowest false-alarm rate ``n`` exchangeable calibration units certify.

    With the ``(floor(F n) + 1)``-th largest of ``n`` calibration peaks as threshold, a new
    unit from the same distribution exceeds it with probability ``(floor(F n) + 1) / (n + 1)``
    (:class:`FalseAlarmQuantile`), which is at least ``1 / (n + 1)`` whatever ``F``.
    """
    return 1.0 / (int(n_calibration) + 1)


def check_certifiable(target_far: float, n_calibration: int, per: str) -> None:
    """Refuse a target false-alarm rate below ``1 / (n + 1)`` (:func:`smallest_certifiable_far`).

    ``n`` counts calibration runs (``per="run"``) or calibration samples (``per="sample"``).

    Raises
    ------
    NotApplicableError
        The one message for a target the calibration set cannot certify.
    """
    floor = smallest_certifiable_far(n_calibration)
    if target_far < floor:
        units = "healthy calibration runs" if per == "run" else "healthy calibration samples"
        raise NotApplicableError(
            f"a target false-alarm rate of {target_far:g} per {per} (--far) is impossible with "
            f"{n_calibration} {units}: the lowest they can certify is 1/(n+1) = {floor:.3g}")


def default_target_far(n_calibration: int) -> float:
    """The default target: :data:`DEFAULT_TARGET_FAR`, or ``1 / (n + 1)`` when that is larger."""
    return max(DEFAULT_TARGET_FAR, smallest_certifiable_far(n_calibration))


@dataclass(frozen=True, kw_only=True)
class Fixed:
    """A threshold fixed in advance.

    Attributes
    ----------
    value : float
        The threshold (finite).
    """

    value: float
    assumes_unbounded_score = False

    def __post_init__(self) -> None:
        check_real("Fixed.value", self.value, "a finite float")

    def describe(self) -> str:
        """The rule in words."""
        return f"fixed threshold {self.value:g}"

    def select(self, calibration_scores: np.ndarray, time_s: np.ndarray) -> float:
        """Return ``value``; the calibration data are not used."""
        return float(self.value)


@dataclass(frozen=True, kw_only=True)
class ThesisMargin:
    """The thesis rule: ``threshold = margin * max |score|`` over healthy runs.

    The maximum is over every calibration run and every sample with
    ``t >= time_s[0] + skip_s`` (the initial transient is skipped).

    Attributes
    ----------
    margin : float, default 1.5
        Safety factor > 0.
    skip_s : float, default 1.0
        Initial transient left out [s], >= 0.
    """

    margin: float = 1.5
    skip_s: float = 1.0
    assumes_unbounded_score = True

    def __post_init__(self) -> None:
        check_real("ThesisMargin.margin", self.margin, "a finite float > 0", low=0.0,
                   low_open=True)
        check_real("ThesisMargin.skip_s", self.skip_s, "a finite float >= 0 [s]", low=0.0)

    def describe(self) -> str:
        """The rule in words."""
        return f"thesis margin {self.margin:g} x max |score| of the healthy calibration runs"

    def select(self, calibration_scores: np.ndarray, time_s: np.ndarray) -> float:
        """``margin * max |score|`` over the calibration window."""
        s, window = _calibration_window(calibration_scores, time_s, self.skip_s,
                                        "ThesisMargin")
        return float(self.margin * np.max(np.abs(s[:, window])))


@dataclass(frozen=True, kw_only=True)
class FalseAlarmQuantile:
    """The smallest threshold with a calibration false alarm rate <= ``target_far``.

    ``per="run"``: with ``m_i`` the peak dwell-applied score of healthy run ``i`` after
    ``skip_s`` (:func:`~ehadata.metrics.decision.dwell_max_score`), a threshold ``theta``
    gives a false alarm in run ``i`` iff ``m_i > theta``. With ``n`` runs and
    ``j = floor(target_far * n)``, the rule returns the ``(j + 1)``-th largest ``m_i``:
    at most ``j`` runs exceed it, and every smaller threshold lets at least ``j + 1``
    exceed it. For a new run from the same distribution the false alarm probability is
    then ``(j + 1) / (n + 1)`` on average (order statistics of exchangeable runs).

    ``per="sample"``: the same order statistic over the dwell-applied levels of all
    samples after ``skip_s``: the fraction of calibration samples at which the alarm of
    :func:`~ehadata.metrics.decision.alarm_sequence` (hysteresis 0) is triggered is at most
    ``target_far``. Hysteresis can only keep an alarm on longer, so the per-sample bound
    holds for hysteresis 0; the per-run bound holds for any hysteresis.

    Attributes
    ----------
    target_far : float, default 0.01
        Target false alarm rate in (0, 1).
    per : {"run", "sample"}, default "run"
    dwell_s : float, default 0.0
        Dwell time of the alarm logic [s], >= 0.
    skip_s : float, default 0.0
        Initial transient left out [s], >= 0.
    """

    target_far: float = 0.01
    per: str = "run"
    dwell_s: float = 0.0
    skip_s: float = 0.0
    assumes_unbounded_score = False

    def describe(self) -> str:
        """The rule in words."""
        what = "healthy runs with an alarm" if self.per == "run" else "healthy samples with the alarm on"
        return (f"false-alarm quantile: the smallest threshold with at most {self.target_far:.3g} of the "
                f"calibration {what} (dwell {self.dwell_s:g} s)")

    def __post_init__(self) -> None:
        check_real("FalseAlarmQuantile.target_far", self.target_far, "a float in (0, 1)",
                   low=0.0, high=1.0, low_open=True, high_open=True)
        if self.per not in PER_CHOICES:
            raise bad_value("FalseAlarmQuantile.per", "one of 'run', 'sample'", self.per)
        check_real("FalseAlarmQuantile.dwell_s", self.dwell_s, "a finite float >= 0 [s]",
                   low=0.0)
        check_real("FalseAlarmQuantile.skip_s", self.skip_s, "a finite float >= 0 [s]",
                   low=0.0)

    def select(self, calibration_scores: np.ndarray, time_s: np.ndarray) -> float:
        """The ``(floor(target_far * n) + 1)``-th largest run peak or sample level."""
        s, window = _calibration_window(calibration_scores, time_s, self.skip_s,
                                        "FalseAlarmQuantile")
        level = alarm_level(s, dwell_s=self.dwell_s, time_s=time_s)[:, window]
        values = level.max(axis=1) if self.per == "run" else level.ravel()
        j = math.floor(self.target_far * values.size)
        theta = float(np.partition(values, values.size - 1 - j)[values.size - 1 - j])
        if not math.isfinite(theta):
            raise NotApplicableError(
                f"FalseAlarmQuantile: the selected level is {theta}; dwell_s = "
                f"{self.dwell_s} s is longer than the calibration window allows")
        return theta


@dataclass(frozen=True, kw_only=True)
class KSigma:
    """``threshold = mean + k * std`` of all healthy calibration samples after ``skip_s``.

    ``std`` is the sample standard deviation (``ddof=1``) pooled over runs and samples.

    Attributes
    ----------
    k : float, default 3.0
        Number of standard deviations, > 0.
    skip_s : float, default 0.0
        Initial transient left out [s], >= 0.
    """

    k: float = 3.0
    skip_s: float = 0.0
    assumes_unbounded_score = True

    def __post_init__(self) -> None:
        check_real("KSigma.k", self.k, "a finite float > 0", low=0.0, low_open=True)
        check_real("KSigma.skip_s", self.skip_s, "a finite float >= 0 [s]", low=0.0)

    def describe(self) -> str:
        """The rule in words."""
        return f"k-sigma: mean + {self.k:g} std of the healthy calibration samples"

    def select(self, calibration_scores: np.ndarray, time_s: np.ndarray) -> float:
        """``mean + k * std`` of the calibration samples."""
        s, window = _calibration_window(calibration_scores, time_s, self.skip_s, "KSigma")
        x = s[:, window]
        if x.size < 2:
            raise NotApplicableError(f"KSigma: needs at least 2 calibration samples; got {x.size}")
        return float(np.mean(x) + self.k * np.std(x, ddof=1))


def evaluate_threshold(score: np.ndarray, time_s: np.ndarray, onset_s: np.ndarray,
                       threshold: float, *, dwell_s: float = 0.0, hysteresis: float = 0.0,
                       latch: bool = False, arm_s: float = 0.0,
                       persist_s: float | None = None, status: np.ndarray | None = None,
                       diverged_at_s: np.ndarray | None = None,
                       active: np.ndarray | None = None,
                       true_size: np.ndarray | None = None,
                       size_fraction: float = 0.5) -> DetectionReport:
    """The detection report of a threshold on held-out runs.

    ``detection_report(alarm_sequence(score, threshold, ...), ...)`` (latched if
    ``latch``): run the chosen threshold, e.g.
    ``FalseAlarmQuantile(...).select(calibration, time_s)``, on runs not used for the
    calibration to check the false alarm rate it promised.

    Parameters
    ----------
    score : ndarray, shape (n_runs, n_time)
    time_s : ndarray, shape (n_time,)
    onset_s : ndarray, shape (n_runs,)
        NaN for healthy runs.
    threshold : float
    dwell_s, hysteresis
        As in :func:`~ehadata.metrics.decision.alarm_sequence`.
    latch : bool, default False
        Once on, the alarm stays on.
    arm_s, persist_s, status, diverged_at_s, active, true_size, size_fraction
        As in :func:`~ehadata.metrics.detection.detection_report`.

    Returns
    -------
    DetectionReport
    """
    alarm = alarm_sequence(score, threshold, dwell_s=dwell_s, time_s=time_s,
                           hysteresis=hysteresis)
    if latch:
        alarm = np.maximum.accumulate(alarm, axis=1)
    return detection_report(alarm, time_s, onset_s, status=status,
                            diverged_at_s=diverged_at_s, arm_s=arm_s, persist_s=persist_s,
                            active=active, true_size=true_size, size_fraction=size_fraction)
