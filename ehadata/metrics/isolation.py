"""Fault isolation: confusion matrix, per-class recall and precision, isolation time.

Class labels are strings (``"healthy"``, ``"leakage"``, ``"loe"``, ``"sensor_position"``,
...). The confusion matrix follows the scikit-learn convention: row = true class, column =
predicted class, in a fixed label order (given, or the sorted union of the labels seen).

References
----------
.. [1] M. Bartys, R. Patton, M. Syfert, S. de las Heras and J. Quevedo, "Introduction to
   the DAMADICS actuator FDI benchmark study", *Control Engineering Practice* 14(6),
   577-596, 2006 (isolation time ``t_it``).
.. [2] T. Kurtoglu, S. Narasimhan, S. Poll, D. Garcia, L. Kuhn, J. de Kleer, A. van Gemund
   and A. Feldman, "First International Diagnosis Competition - DXC'09", *Proc. DX-09*,
   383-396, 2009 (classification rate, time to isolate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehadata.errors import ConfigError, bad_value
from ehadata.metrics._common import (
    EXCLUDED_NEVER_REACHED_ONSET,
    first_persistent,
    index_to_time,
    nan_stat,
    per_run,
    persist_samples,
    run_table,
    safe_ratio,
    time_grid,
)

#: ``excluded_reason`` of a healthy run in an :class:`IsolationReport` (nothing to isolate).
EXCLUDED_HEALTHY = "healthy"


@dataclass(frozen=True, kw_only=True)
class ConfusionReport:
    """Run-level isolation result.

    Attributes
    ----------
    labels : tuple of str, length n_classes
        The label order of rows and columns.
    matrix : ndarray of int64, shape (n_classes, n_classes)
        ``matrix[i, j]`` = number of runs of true class ``labels[i]`` predicted as
        ``labels[j]``.
    accuracy : float
        Isolation accuracy ``trace(matrix) / n_runs`` (DXC classification rate).
    recall : ndarray of float64, shape (n_classes,)
        ``matrix[i, i] / sum_j matrix[i, j]``; NaN for a class absent from the truth.
    precision : ndarray of float64, shape (n_classes,)
        ``matrix[j, j] / sum_i matrix[i, j]``; NaN for a class never predicted.
    support : ndarray of int64, shape (n_classes,)
        Number of runs of each true class.
    """

    labels: tuple[str, ...]
    matrix: np.ndarray
    accuracy: float
    recall: np.ndarray
    precision: np.ndarray
    support: np.ndarray

    def to_dict(self) -> dict:
        """Plain-Python copy (lists for arrays)."""
        return {"labels": list(self.labels), "matrix": self.matrix.tolist(),
                "accuracy": self.accuracy, "recall": self.recall.tolist(),
                "precision": self.precision.tolist(), "support": self.support.tolist()}


def _labels_1d(name: str, x: object) -> np.ndarray:
    a = np.asarray(x)
    if a.ndim != 1 or a.shape[0] < 1:
        raise bad_value(name, "a non-empty 1-D array of class labels (str)", f"shape {a.shape}")
    return a.astype(str)


def confusion_report(true_class: np.ndarray, predicted_class: np.ndarray, *,
                     labels: tuple[str, ...] | list[str] | None = None) -> ConfusionReport:
    """Confusion matrix, accuracy, per-class recall and precision of run-level classes.

    Parameters
    ----------
    true_class, predicted_class : ndarray of str, shape (n_runs,)
        True and isolated class of every run.
    labels : sequence of str, optional
        Row/column order; must contain every label that occurs. Default: the sorted union
        of the labels in ``true_class`` and ``predicted_class``.

    Returns
    -------
    ConfusionReport
    """
    y_true = _labels_1d("true_class", true_class)
    y_pred = _labels_1d("predicted_class", predicted_class)
    if y_pred.shape != y_true.shape:
        raise bad_value("predicted_class", f"an array shaped {y_true.shape}",
                        f"shape {y_pred.shape}")
    seen = sorted(set(y_true.tolist()) | set(y_pred.tolist()))
    if labels is None:
        order = tuple(seen)
    else:
        order = tuple(str(c) for c in labels)
        if len(set(order)) != len(order):
            raise bad_value("labels", "distinct class labels", list(order))
        missing = [c for c in seen if c not in order]
        if missing:
            raise ConfigError(f"labels must contain every class that occurs; "
                              f"missing {missing}, got {list(order)}")
    lookup = {c: i for i, c in enumerate(order)}
    rows = np.array([lookup[c] for c in y_true.tolist()], dtype=np.int64)
    cols = np.array([lookup[c] for c in y_pred.tolist()], dtype=np.int64)
    n = len(order)
    matrix = np.bincount(rows * n + cols, minlength=n * n).reshape(n, n).astype(np.int64)
    diag = np.diag(matrix).astype(np.float64)
    support = matrix.sum(axis=1)
    predicted = matrix.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        recall = np.where(support > 0, diag / support, np.nan)
        precision = np.where(predicted > 0, diag / predicted, np.nan)
    return ConfusionReport(labels=order, matrix=matrix,
                           accuracy=float(diag.sum() / y_true.shape[0]),
                           recall=recall, precision=precision, support=support)


@dataclass(frozen=True, kw_only=True)
class IsolationReport:
    """Isolation time of every faulty run.

    Attributes
    ----------
    isolation_s : ndarray of float64, shape (n_runs,)
        Isolation instant ``t_i`` [s]: the first valid sample ``t_k >= t_on`` at which the
        isolated class equals the true class and keeps equal to it for
        ``ceil(persist_s / dt)`` samples (counting ``t_k``) or until the last valid sample;
        with ``persist_s = None`` until the last valid sample. NaN if never.
    isolation_delay_s : ndarray of float64, shape (n_runs,)
        ``max(t_i - t_on, 0)`` [s], the DAMADICS isolation time ``t_it``; NaN if never.
    isolated : ndarray of bool, shape (n_runs,)
        ``t_i`` exists.
    excluded_reason : ndarray of str, shape (n_runs,)
        ``""`` (evaluated), ``"healthy"``, ``"never_reached_onset"`` or ``"never_armed"``
        (as in the detection report: a run that diverged is evaluated on its valid samples).
    persist_s : float or None
        The persistence used.
    n_faulty : int
        Evaluated faulty runs.
    n_diverged, n_never_reached_onset : int
        Runs that diverged (evaluated on their valid samples); faulty runs without a valid
        sample at or after their onset.
    isolation_rate : float
        Fraction of the evaluated faulty runs that were isolated.
    mean_isolation_delay_s, median_isolation_delay_s : float
        Over the isolated runs [s]; NaN if none.
    """

    isolation_s: np.ndarray
    isolation_delay_s: np.ndarray
    isolated: np.ndarray
    excluded_reason: np.ndarray
    persist_s: float | None
    n_faulty: int
    n_diverged: int
    n_never_reached_onset: int
    isolation_rate: float
    mean_isolation_delay_s: float
    median_isolation_delay_s: float


def isolation_report(isolated_class: np.ndarray, time_s: np.ndarray, onset_s: np.ndarray,
                     true_class: np.ndarray, *, status: np.ndarray | None = None,
                     diverged_at_s: np.ndarray | None = None,
                     persist_s: float | None = None, arm_s: float = 0.0) -> IsolationReport:
    """Isolation time: when the isolated class becomes, and stays, the true class.

    Parameters
    ----------
    isolated_class : ndarray of str, shape (n_runs, n_time)
        The class a diagnoser isolates at every sample (e.g. ``""`` or ``"healthy"`` before
        it decides).
    time_s : ndarray, shape (n_time,)
        Uniform time grid [s].
    onset_s : ndarray, shape (n_runs,)
        Fault onset [s]; NaN for healthy runs (which get ``excluded_reason = "healthy"``).
    true_class : ndarray of str, shape (n_runs,)
        True fault class of every run.
    status, diverged_at_s : ndarray, shape (n_runs,), optional
        As in :func:`~ehadata.metrics.detection.detection_report`.
    persist_s : float or None, default None
        Persistence [s]; None: until the last valid sample.
    arm_s : float, default 0.0
        Arming instant counted from ``time_s[0]`` [s]: runs whose valid record ends before
        it are excluded.

    Returns
    -------
    IsolationReport
    """
    grid = time_grid(time_s)
    iso = np.asarray(isolated_class).astype(str)
    if iso.ndim != 2 or iso.shape[1] != grid.n_time or iso.shape[0] < 1:
        raise bad_value("isolated_class", f"an array of str shaped (n_runs >= 1, {grid.n_time})",
                        f"shape {iso.shape}")
    n_runs = iso.shape[0]
    truth = per_run("true_class", np.asarray(true_class).astype(str), n_runs, dtype=str)
    table = run_table(grid, onset_s, n_runs, status=status, diverged_at_s=diverged_at_s,
                      arm_s=arm_s)
    n_persist = persist_samples(grid, persist_s)
    idx = first_persistent(iso == truth[:, None], table.onset_idx, table.n_valid, n_persist)
    onset = np.asarray(onset_s, dtype=np.float64)
    t_iso = index_to_time(grid, idx)
    delay = np.where(idx >= 0, np.maximum(t_iso - onset, 0.0), np.nan)
    reason = table.excluded_reason.copy()
    reason[~table.faulty] = EXCLUDED_HEALTHY
    evaluated = reason == ""
    return IsolationReport(
        isolation_s=t_iso,
        isolation_delay_s=delay,
        isolated=idx >= 0,
        excluded_reason=reason,
        persist_s=None if persist_s is None else float(persist_s),
        n_faulty=int(evaluated.sum()),
        n_diverged=int(table.diverged.sum()),
        n_never_reached_onset=int((reason == EXCLUDED_NEVER_REACHED_ONSET).sum()),
        isolation_rate=safe_ratio((idx[evaluated] >= 0).sum(), evaluated.sum()),
        mean_isolation_delay_s=nan_stat(np.mean, delay[evaluated]),
        median_isolation_delay_s=nan_stat(np.median, delay[evaluated]),
    )
