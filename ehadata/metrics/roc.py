"""ROC curves per run and per sample, the delay/false-alarm trade-off, detection probability.

* :func:`roc_curve` / :func:`roc_auc`: the receiver operating characteristic of scores
  against binary labels, computed by sorting the scores once [1]_; identical to
  :func:`sklearn.metrics.roc_curve` and :func:`sklearn.metrics.roc_auc_score`.
* :func:`run_scores` / :func:`run_roc`: one score per run, the largest dwell-applied score
  in the run's scoring window (armed valid samples, from the onset on for faulty runs), so
  that the ROC is the trade-off between the per-run false alarm probability of healthy
  runs and the probability that a faulty run alarms after its onset.
* :func:`sample_roc`: every armed valid sample of the dwell-applied score, labelled by the
  per-sample ground truth, as in the Tennessee Eastman sample-wise rates [2]_.
* :func:`delay_far_tradeoff`: the detected, false-alarm and missed fractions, the false
  alarms per hour and the delays of the one event definition
  (:mod:`~ehadata.metrics.detection`) over a grid of thresholds.
* :func:`detection_probability`: detection probability against fault magnitude or
  development rate, binned, with Wilson intervals.

References
----------
.. [1] T. Fawcett, "An introduction to ROC analysis", *Pattern Recognition Letters* 27(8),
   861-874, 2006 (algorithm 1: one sort, cumulative counts, ties as one threshold).
.. [2] L. H. Chiang, E. L. Russell and R. D. Braatz, *Fault Detection and Diagnosis in
   Industrial Systems*, Springer, 2001.
.. [3] M. Bartys, R. Patton, M. Syfert, S. de las Heras and J. Quevedo, "Introduction to
   the DAMADICS actuator FDI benchmark study", *Control Engineering Practice* 14(6),
   577-596, 2006.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehadata.errors import NotApplicableError, bad_value
from ehadata.metrics._common import (
    binary_per_sample,
    index_to_time,
    nan_stat,
    per_run,
    per_sample,
    run_table,
    safe_ratio,
    time_grid,
)
from ehadata.metrics.decision import alarm_level
from ehadata.metrics.detection import (
    DETECTED,
    FALSE_ALARM,
    MISSED,
    SECONDS_PER_HOUR,
    exposure_samples,
    outcomes,
)
from ehadata.metrics.stats import ConfidenceInterval, wilson_interval


@dataclass(frozen=True, kw_only=True)
class RocCurve:
    """A receiver operating characteristic.

    Attributes
    ----------
    fpr, tpr : ndarray of float64, shape (n_points,)
        False and true positive rates, non-decreasing, from (0, 0) to (1, 1).
    thresholds : ndarray of float64, shape (n_points,)
        Decreasing; point ``j`` classifies ``score >= thresholds[j]`` as positive (the
        scikit-learn convention; the alarm rule ``score > theta`` reaches that point for
        any ``theta`` just below ``thresholds[j]``); ``thresholds[0] = inf``.
    auc : float
        Area under the curve by the trapezoidal rule.
    n_positive, n_negative : int
        Positive and negative items (runs or samples) used.
    n_excluded : int
        Runs left out by :func:`run_roc` or :func:`sample_roc` (never reached the onset,
        never armed); 0 for :func:`roc_curve`.
    """

    fpr: np.ndarray
    tpr: np.ndarray
    thresholds: np.ndarray
    auc: float
    n_positive: int
    n_negative: int
    n_excluded: int = 0


def roc_curve(y_true: np.ndarray, score: np.ndarray, *,
              drop_intermediate: bool = True) -> RocCurve:
    """ROC curve of scores against binary labels, with one sort.

    The scores are sorted once in decreasing order; with ``tp_j`` and ``fp_j`` the
    cumulative numbers of positives and negatives among the ``j + 1`` highest scores, the
    curve has one point per distinct score value (tied scores form one threshold, taken at
    the last index of the tie), ``fpr = fp / N``, ``tpr = tp / P``, preceded by (0, 0) at
    threshold ``inf``. With ``drop_intermediate`` the points collinear with their
    neighbours (zero second difference of both ``fp`` and ``tp``) are dropped, exactly as
    :func:`sklearn.metrics.roc_curve` does. O(n log n).

    Parameters
    ----------
    y_true : ndarray of 0/1 or bool, shape (n,)
    score : ndarray of float, shape (n,)
        No NaN; ``-inf`` and ``inf`` are allowed.
    drop_intermediate : bool, default True

    Returns
    -------
    RocCurve

    Raises
    ------
    NotApplicableError
        If only one class is present.
    """
    y = np.asarray(y_true)
    s = np.asarray(score, dtype=np.float64)
    if y.ndim != 1 or s.shape != y.shape:
        raise bad_value("score", f"a 1-D array shaped like y_true {y.shape}", f"shape {s.shape}")
    if y.dtype != np.bool_ and not np.all((y == 0) | (y == 1)):
        raise bad_value("y_true", "labels 0/1 or bool", "other values")
    if np.any(np.isnan(s)):
        raise bad_value("score", "free of NaN", f"{int(np.isnan(s).sum())} NaN")
    y = y.astype(bool)
    n_pos = int(y.sum())
    n_neg = int(y.size - n_pos)
    if n_pos == 0 or n_neg == 0:
        raise NotApplicableError(
            f"ROC needs positive and negative items; got {n_pos} positive and {n_neg} negative")
    order = np.argsort(-s, kind="stable")
    s_sorted = s[order]
    # Last index of every run of tied scores (inequality, not diff: diff(-inf, -inf) is NaN).
    ends = np.r_[np.flatnonzero(s_sorted[1:] != s_sorted[:-1]), s.size - 1]
    tps = np.cumsum(y[order], dtype=np.float64)[ends]
    fps = 1.0 + ends - tps
    thresholds = s_sorted[ends]
    if drop_intermediate and fps.shape[0] > 2:
        keep = np.r_[True, np.logical_or(np.diff(fps, 2), np.diff(tps, 2)), True]
        fps, tps, thresholds = fps[keep], tps[keep], thresholds[keep]
    fpr = np.r_[0.0, fps] / n_neg
    tpr = np.r_[0.0, tps] / n_pos
    auc = float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1])) / 2.0)
    return RocCurve(fpr=fpr, tpr=tpr, thresholds=np.r_[np.inf, thresholds], auc=auc,
                    n_positive=n_pos, n_negative=n_neg)


def roc_auc(y_true: np.ndarray, score: np.ndarray) -> float:
    """Area under the ROC curve of :func:`roc_curve` (equals ``roc_auc_score``)."""
    return roc_curve(y_true, score).auc


@dataclass(frozen=True, kw_only=True)
class RunScores:
    """One score per run.

    Attributes
    ----------
    score : ndarray of float64, shape (n_runs,)
        ``max { level[i, k] : k armed and valid, k >= onset index for faulty runs }``,
        ``level`` being the dwell-applied score of
        :func:`~ehadata.metrics.decision.alarm_level`; ``-inf`` if no complete finite dwell
        window ends in the scoring window.
    start_s : ndarray of float64, shape (n_runs,)
        Start of the scoring window: ``time_s[0] + arm_s`` for healthy runs and
        ``max(onset_s, time_s[0] + arm_s)`` for faulty runs [s].
    faulty : ndarray of bool, shape (n_runs,)
    excluded_reason : ndarray of str, shape (n_runs,)
        ``""``, ``"never_reached_onset"`` or ``"never_armed"`` (as in the detection report).
    """

    score: np.ndarray
    start_s: np.ndarray
    faulty: np.ndarray
    excluded_reason: np.ndarray

    @property
    def evaluated(self) -> np.ndarray:
        """Runs used by :func:`run_roc`."""
        return self.excluded_reason == ""


def _scoring(score, time_s, onset_s, *, dwell_s, arm_s, status, diverged_at_s):
    """Validated grid, run table and dwell-applied level (shared helper)."""
    grid = time_grid(time_s)
    s = per_sample("score", score, grid)
    table = run_table(grid, onset_s, s.shape[0], status=status, diverged_at_s=diverged_at_s,
                      arm_s=arm_s)
    level = alarm_level(s, dwell_s=dwell_s, time_s=grid.time_s)
    return grid, table, level


def run_scores(score: np.ndarray, time_s: np.ndarray, onset_s: np.ndarray, *,
               dwell_s: float = 0.0, arm_s: float = 0.0,
               status: np.ndarray | None = None,
               diverged_at_s: np.ndarray | None = None) -> RunScores:
    """Per-run scores: the peak dwell-applied score in each run's scoring window.

    A threshold ``theta`` raises an alarm (of :func:`~ehadata.metrics.decision.
    alarm_sequence` with the same ``dwell_s``) in the scoring window of run ``i`` if and
    only if ``score[i] > theta``. The window of a faulty run starts at its onset, so a
    false alarm before the onset is not held against it here (the detection report counts
    it); persistence and hysteresis play no part.

    Parameters
    ----------
    score : ndarray, shape (n_runs, n_time)
    time_s : ndarray, shape (n_time,)
    onset_s : ndarray, shape (n_runs,)
        NaN for healthy runs.
    dwell_s : float, default 0.0
        Dwell time [s] of the alarm logic the ROC stands for.
    arm_s : float, default 0.0
        Arming instant counted from ``time_s[0]`` [s].
    status, diverged_at_s
        As in :func:`~ehadata.metrics.detection.detection_report`.

    Returns
    -------
    RunScores
    """
    grid, table, level = _scoring(score, time_s, onset_s, dwell_s=dwell_s, arm_s=arm_s,
                                  status=status, diverged_at_s=diverged_at_s)
    k = np.arange(grid.n_time)[None, :]
    window = table.armed_mask(grid.n_time) & (k >= np.where(table.faulty, table.onset_idx, 0)[:, None])
    peak = np.max(np.where(window, level, -np.inf), axis=1)
    start = np.fmax(np.asarray(onset_s, dtype=np.float64), grid.time_s[0] + float(arm_s))
    return RunScores(score=peak, start_s=start, faulty=table.faulty,
                     excluded_reason=table.excluded_reason)


def run_roc(score: np.ndarray, time_s: np.ndarray, onset_s: np.ndarray, *,
            dwell_s: float = 0.0, arm_s: float = 0.0, status: np.ndarray | None = None,
            diverged_at_s: np.ndarray | None = None,
            drop_intermediate: bool = True) -> RocCurve:
    """Per-run ROC: faulty runs (positive) against healthy runs on :func:`run_scores`.

    ``fpr`` is the fraction of healthy runs with an alarm after arming (their false-alarm
    rate) and ``tpr`` the fraction of faulty runs with an alarm at or after the onset, as
    functions of the threshold. ``tpr`` is not the detected fraction of the detection
    report, which also requires no alarm before the onset: at any threshold
    ``detected <= tpr``, the difference being faulty runs with an earlier false alarm.
    Excluded runs are counted in ``n_excluded``.
    """
    rs = run_scores(score, time_s, onset_s, dwell_s=dwell_s, arm_s=arm_s, status=status,
                    diverged_at_s=diverged_at_s)
    ok = rs.evaluated
    curve = roc_curve(rs.faulty[ok], rs.score[ok], drop_intermediate=drop_intermediate)
    return _with_excluded(curve, int((~ok).sum()))


def _with_excluded(curve: RocCurve, n_excluded: int) -> RocCurve:
    return RocCurve(fpr=curve.fpr, tpr=curve.tpr, thresholds=curve.thresholds, auc=curve.auc,
                    n_positive=curve.n_positive, n_negative=curve.n_negative,
                    n_excluded=n_excluded)


def sample_roc(score: np.ndarray, time_s: np.ndarray, onset_s: np.ndarray, *,
               active: np.ndarray | None = None, dwell_s: float = 0.0, arm_s: float = 0.0,
               status: np.ndarray | None = None, diverged_at_s: np.ndarray | None = None,
               max_points: int | None = None, drop_intermediate: bool = True) -> RocCurve:
    """Per-sample ROC of the dwell-applied score: every armed valid sample of every evaluated run.

    A sample is positive when ``active == 1`` (or, without ``active``, when
    ``t >= onset``); its score is the dwell-applied level
    :func:`~ehadata.metrics.decision.alarm_level` (NaN scores rank as ``-inf``, since they
    never raise an alarm), the quantity the alarm logic compares with the threshold. So the
    point of threshold ``thresholds[j]`` is an operating point of the decision rule: the
    alarm of :func:`~ehadata.metrics.decision.alarm_sequence` with the same dwell,
    hysteresis 0 and no latch, at any ``theta`` just below ``thresholds[j]``, is on at
    exactly the samples counted there (the TEP sample-wise false alarm and detection
    rates [2]_).

    ``max_points`` bounds the number of samples: when there are more, every ``m``-th
    sample of the grid (the same for every run) is kept, ``m`` the smallest stride that
    fits, *after* the level was computed on the full grid.
    """
    grid, table, level = _scoring(score, time_s, onset_s, dwell_s=dwell_s, arm_s=arm_s,
                                  status=status, diverged_at_s=diverged_at_s)
    if active is None:
        positive = table.post_onset_mask(grid.n_time)
    else:
        positive = binary_per_sample("active", active, grid, level.shape[0])
    use = table.armed_mask(grid.n_time) & table.evaluated[:, None]
    if max_points is not None:
        if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 1:
            raise bad_value("max_points", "an int >= 1 or None", max_points)
        stride = max(1, int(np.ceil(use.sum() / max_points)))
        if stride > 1:
            use = use & (np.arange(grid.n_time) % stride == 0)[None, :]
    curve = roc_curve(positive[use], level[use], drop_intermediate=drop_intermediate)
    return _with_excluded(curve, int((~table.evaluated).sum()))


def first_alarm_indices(level: np.ndarray, table, thresholds: np.ndarray) -> np.ndarray:
    """First armed valid sample with ``level > theta``, per run and threshold (-1 if none).

    This is the first alarm ``tau`` of the alarm logic at ``theta`` (dwell applied in
    ``level``; hysteresis and latch act only after the first rising edge). The running
    maximum of each run's armed valid level is non-decreasing, so ``tau`` is one binary
    search per run and threshold.

    Returns
    -------
    ndarray of int64, shape (n_thresholds, n_runs)
    """
    n_time = level.shape[1]
    runmax = np.maximum.accumulate(np.where(table.armed_mask(n_time), level, -np.inf), axis=1)
    th = np.asarray(thresholds, dtype=np.float64)
    tau = np.empty((th.shape[0], level.shape[0]), dtype=np.int64)
    for i in range(level.shape[0]):
        tau[:, i] = np.searchsorted(runmax[i], th, side="right")
    return np.where(tau >= n_time, -1, tau)


@dataclass(frozen=True, kw_only=True)
class TradeoffCurve:
    """Detection outcomes of the alarm logic over a grid of thresholds.

    Attributes
    ----------
    thresholds : ndarray of float64, shape (n_thresholds,)
        In the order given.
    detected, false_alarm, missed : ndarray of float64, shape (n_thresholds,)
        Fractions of the evaluated faulty runs (adding up to 1), as in
        :class:`~ehadata.metrics.detection.DetectionReport`.
    healthy_false_alarm_rate, false_alarms_per_hour, delay_mean_s, delay_median_s, delay_p90_s : ndarray of float64, shape (n_thresholds,)
        The :class:`~ehadata.metrics.detection.DetectionReport` rates at every threshold.
    n_healthy, n_faulty, n_excluded : int
        Evaluated healthy and faulty runs; runs left out (as in the report).
    """

    thresholds: np.ndarray
    detected: np.ndarray
    false_alarm: np.ndarray
    missed: np.ndarray
    healthy_false_alarm_rate: np.ndarray
    false_alarms_per_hour: np.ndarray
    delay_mean_s: np.ndarray
    delay_median_s: np.ndarray
    delay_p90_s: np.ndarray
    n_healthy: int
    n_faulty: int
    n_excluded: int


def delay_far_tradeoff(score: np.ndarray, time_s: np.ndarray, onset_s: np.ndarray, *,
                       thresholds: np.ndarray, dwell_s: float = 0.0, arm_s: float = 0.0,
                       status: np.ndarray | None = None,
                       diverged_at_s: np.ndarray | None = None) -> TradeoffCurve:
    """Detected, false-alarm and missed fractions, delays and false alarms per threshold.

    Outcomes depend only on the first alarm ``tau`` (module
    :mod:`~ehadata.metrics.detection`), which depends only on the dwell-applied level and
    the threshold (:func:`first_alarm_indices`): every point equals
    ``detection_report(decide(score, theta))`` for any hysteresis and latch.

    Notes
    -----
    O(n_runs n_time) for the running maxima, then O(n_thresholds n_runs log n_time).

    Parameters
    ----------
    score : ndarray, shape (n_runs, n_time)
    time_s : ndarray, shape (n_time,)
    onset_s : ndarray, shape (n_runs,)
    thresholds : ndarray, shape (n_thresholds,)
        Finite thresholds, any order.
    dwell_s : float
        As in :func:`~ehadata.metrics.decision.alarm_sequence`.
    arm_s, status, diverged_at_s
        As in :func:`~ehadata.metrics.detection.detection_report`.

    Returns
    -------
    TradeoffCurve
    """
    grid, table, level = _scoring(score, time_s, onset_s, dwell_s=dwell_s, arm_s=arm_s,
                                  status=status, diverged_at_s=diverged_at_s)
    th = np.asarray(thresholds, dtype=np.float64)
    if th.ndim != 1 or th.shape[0] < 1 or not np.all(np.isfinite(th)):
        raise bad_value("thresholds", "a non-empty 1-D array of finite floats",
                        f"shape {th.shape}" if th.ndim != 1 else th.tolist())
    onset = np.asarray(onset_s, dtype=np.float64)
    ok = table.evaluated
    healthy, faulty = ok & ~table.faulty, ok & table.faulty
    names = ("detected", "false_alarm", "missed", "healthy_false_alarm_rate", "false_alarms_per_hour",
             "delay_mean_s", "delay_median_s", "delay_p90_s")
    out = {name: np.empty(th.shape[0]) for name in names}
    for g, tau in enumerate(first_alarm_indices(level, table, th)):
        outcome = outcomes(tau, table)
        hours = exposure_samples(tau, table, grid.n_time).sum() * grid.dt_s / SECONDS_PER_HOUR
        delay = np.where(outcome == DETECTED, np.maximum(index_to_time(grid, tau) - onset, 0.0), np.nan)
        n_f = faulty.sum()
        out["detected"][g] = safe_ratio((outcome[faulty] == DETECTED).sum(), n_f)
        out["false_alarm"][g] = safe_ratio((outcome[faulty] == FALSE_ALARM).sum(), n_f)
        out["missed"][g] = safe_ratio((outcome[faulty] == MISSED).sum(), n_f)
        out["healthy_false_alarm_rate"][g] = safe_ratio((outcome[healthy] == FALSE_ALARM).sum(), healthy.sum())
        out["false_alarms_per_hour"][g] = safe_ratio((outcome[ok] == FALSE_ALARM).sum(), hours)
        out["delay_mean_s"][g] = nan_stat(np.mean, delay)
        out["delay_median_s"][g] = nan_stat(np.median, delay)
        out["delay_p90_s"][g] = nan_stat(lambda v: np.percentile(v, 90.0), delay)
    return TradeoffCurve(thresholds=th, n_healthy=int(healthy.sum()), n_faulty=int(faulty.sum()),
                         n_excluded=int((~ok).sum()), **out)


@dataclass(frozen=True, kw_only=True)
class BinnedDetection:
    """Detection probability in bins of a run attribute (magnitude, development rate).

    Attributes
    ----------
    bin_edges : ndarray of float64, shape (n_bins + 1,)
        Bins ``[e_j, e_{j+1})``, the last one closed (as :func:`numpy.histogram`).
    n_runs, n_detected : ndarray of int64, shape (n_bins,)
        Runs in each bin and how many of them were detected.
    probability : ConfidenceInterval
        ``n_detected / n_runs`` with Wilson intervals per bin (NaN for empty bins).
    n_outside : int
        Runs whose value is NaN or outside the edges (counted, not binned).
    """

    bin_edges: np.ndarray
    n_runs: np.ndarray
    n_detected: np.ndarray
    probability: ConfidenceInterval
    n_outside: int


def detection_probability(detected: np.ndarray, values: np.ndarray, *,
                          bin_edges: np.ndarray, confidence: float = 0.95) -> BinnedDetection:
    """Detection probability against a run attribute, binned, with Wilson intervals.

    Pass the evaluated faulty runs only, e.g.
    ``m = report.evaluated & report.faulty; detection_probability(report.detected[m],
    magnitude[m], bin_edges=...)``.

    Parameters
    ----------
    detected : ndarray of bool, shape (n_runs,)
    values : ndarray of float, shape (n_runs,)
        Fault magnitude, or the development rate ``alpha_per_s`` [1/s], per run.
    bin_edges : ndarray, shape (n_bins + 1,)
        Strictly increasing finite edges.
    confidence : float, default 0.95

    Returns
    -------
    BinnedDetection
    """
    d = np.asarray(detected)
    if d.ndim != 1 or (d.dtype != np.bool_ and not np.all((d == 0) | (d == 1))):
        raise bad_value("detected", "a 1-D array of bool", f"shape {d.shape}, dtype {d.dtype}")
    v = per_run("values", values, d.shape[0])
    edges = np.asarray(bin_edges, dtype=np.float64)
    if edges.ndim != 1 or edges.shape[0] < 2 or not np.all(np.isfinite(edges)) \
            or not np.all(np.diff(edges) > 0):
        raise bad_value("bin_edges", "a strictly increasing 1-D array of >= 2 finite edges",
                        edges.tolist())
    inside = np.isfinite(v) & (v >= edges[0]) & (v <= edges[-1])
    n_runs, _ = np.histogram(v[inside], bins=edges)
    n_det, _ = np.histogram(v[inside & d.astype(bool)], bins=edges)
    return BinnedDetection(bin_edges=edges, n_runs=n_runs.astype(np.int64),
                           n_detected=n_det.astype(np.int64),
                           probability=wilson_interval(n_det.astype(np.int64),
                                                       n_runs.astype(np.int64),
                                                       confidence=confidence),
                           n_outside=int((~inside).sum()))
