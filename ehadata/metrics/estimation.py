"""Fault-size estimation error: a diagnoser's size estimate against the stored ground truth.

Some diagnosers estimate the size of the fault they detect (the NUIO bank's sensor-fault
estimates ``f_hat_si``, the RLS loss of effectiveness ``1 - nu_hat``, the leakage
coefficient backed out of the FDTDE residual, docs/model.md §5.1). :func:`size_estimation_report`
compares such an estimate with the stored truth (``truth_*`` signals) over the part of each
run where the diagnoser has declared the fault: from the detection on, as a DXC-style
fault-size (parameter) estimation error [1]_.

Definitions (run ``i``; ``x_k`` the estimate, ``s_k`` the true size at the valid samples
``t_k`` before a divergence; ``t_d`` the detection time, the first alarm of a run the
:class:`~ehadata.metrics.DetectionReport` decided ``detected``
(``DetectionReport.detected_at_s``); ``t_last`` the last valid sample):

* the *estimation window* ``W`` is the valid samples with ``t_k >= t_d`` at which both
  ``x_k`` and ``s_k`` are finite (a diagnoser marks the samples where it does not estimate
  with NaN, e.g. the leakage estimate where ``|P_L| < 0.05 bar``);
* ``rms_error = sqrt(mean_W (x_k - s_k)^2)``, in the unit of the truth signal;
* ``s_f = s`` at ``t_last`` (the final true size) and
  ``normalised_rms_error = rms_error / |s_f|``;
* the *final window* ``F`` is the samples of ``W`` with ``t_k > t_last - final_window_s``;
  ``final_estimate = median_F x_k``, ``final_true = median_F s_k`` and
  ``final_relative_error = (final_estimate - final_true) / |final_true|`` (signed; the
  median makes the final value robust to single-sample spikes of a noisy estimate).

A run is *assessed* (``reason == ""``) if it is evaluated by the detection report, was
detected, has ``s_f != 0`` and non-empty ``W`` and ``F``; otherwise ``reason`` is the
detection report's exclusion, ``"no_true_size"`` (healthy runs and runs whose fault is of
another quantity), ``"not_detected"`` or ``"no_estimate"`` (checked in this order). Summary statistics are over
assessed runs; NaN when there are none.

References
----------
.. [1] T. Kurtoglu et al., "First International Diagnosis Competition - DXC'09", *Proc.
   DX-09*, 383-396, 2009 (fault-size / parameter estimation error of the diagnostic
   output).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ehadata.errors import bad_value
from ehadata.metrics._common import check_duration, nan_stat, per_run, per_sample, time_grid

NOT_DETECTED = "not_detected"
NO_TRUE_SIZE = "no_true_size"
NO_ESTIMATE = "no_estimate"


@dataclass(frozen=True, kw_only=True)
class SizeEstimationReport:
    """Per-run size-estimation errors and their summary (definitions: module docstring).

    Attributes
    ----------
    quantity : str
        The truth signal compared with (e.g. ``"truth_leakage_coefficient"``).
    rms_error, normalised_rms_error : ndarray of float64, shape (n_runs,)
        NaN where the run is not assessed.
    final_estimate, final_true, final_relative_error : ndarray of float64, shape (n_runs,)
    n_samples : ndarray of int64, shape (n_runs,)
        Samples in the estimation window ``W``.
    reason : ndarray of str, shape (n_runs,)
        ``""`` for assessed runs, else why not.
    final_window_s : float
    n_assessed : int
    median_rms_error, median_normalised_rms_error : float
    median_abs_final_relative_error, mean_abs_final_relative_error : float
        Of ``|final_relative_error|`` over assessed runs.
    """

    quantity: str
    rms_error: np.ndarray
    normalised_rms_error: np.ndarray
    final_estimate: np.ndarray
    final_true: np.ndarray
    final_relative_error: np.ndarray
    n_samples: np.ndarray
    reason: np.ndarray
    final_window_s: float
    n_assessed: int
    median_rms_error: float
    median_normalised_rms_error: float
    median_abs_final_relative_error: float
    mean_abs_final_relative_error: float

    @property
    def assessed(self) -> np.ndarray:
        """Runs in the summary, shape ``(n_runs,)``."""
        return self.reason == ""

    def to_dict(self) -> dict:
        """Every attribute as plain Python (lists for arrays)."""
        return {f.name: (v.tolist() if isinstance(v, np.ndarray) else v)
                for f in fields(self) for v in (getattr(self, f.name),)}


def size_estimation_report(estimate, true_size, time_s, detection_s, *, quantity: str = "size",
                           status=None, diverged_at_s=None, excluded_reason=None,
                           final_window_s: float = 0.5) -> SizeEstimationReport:
    """Compare a size estimate with the true size from the detection on.

    Parameters
    ----------
    estimate, true_size : array_like, shape (n_runs, n_time)
        The estimate (NaN where the diagnoser gives none) and the truth, same unit.
    time_s : array_like, shape (n_time,)
        Uniform grid.
    detection_s : array_like, shape (n_runs,)
        Detection time per run [s] (NaN if not detected), e.g.
        ``DetectionReport.detected_at_s``.
    quantity : str, default "size"
        Label of the compared quantity.
    status, diverged_at_s : array_like, shape (n_runs,), optional
        As in :func:`~ehadata.metrics.detection_report`; samples from the divergence on
        are not valid.
    excluded_reason : array_like of str, shape (n_runs,), optional
        ``DetectionReport.excluded_reason``: runs with a non-empty reason are not assessed
        and keep that reason.
    final_window_s : float, default 0.5
        Length of the final window [s], >= 0 (with 0 the window is the sample at
        ``t_last`` alone, if it is in ``W``).

    Returns
    -------
    SizeEstimationReport
    """
    grid = time_grid(time_s)
    x = per_sample("estimate", estimate, grid)
    n_runs = x.shape[0]
    s = per_sample("true_size", true_size, grid, n_runs=n_runs)
    t_d = per_run("detection_s", detection_s, n_runs)
    fw = check_duration("final_window_s", final_window_s)
    n_time = grid.n_time
    if status is None:
        n_valid = np.full(n_runs, n_time, dtype=np.int64)
    else:
        st = per_run("status", status, n_runs, dtype=np.int64)
        div = per_run("diverged_at_s", diverged_at_s, n_runs)
        n_valid = np.where(st == 1, grid.index_at_or_after(np.where(st == 1, div, np.nan)), n_time)
    reason = np.full(n_runs, "", dtype="<U20")
    if excluded_reason is not None:
        ex = np.asarray(excluded_reason, dtype=str)
        if ex.shape != (n_runs,):
            raise bad_value("excluded_reason", f"an array shaped ({n_runs},)", f"shape {ex.shape}")
        reason[:] = ex
    k = np.arange(n_time)
    t = grid.time_s
    out = {name: np.full(n_runs, np.nan) for name in
           ("rms_error", "normalised_rms_error", "final_estimate", "final_true", "final_relative_error")}
    n_samples = np.zeros(n_runs, dtype=np.int64)
    for i in range(n_runs):
        nv = int(n_valid[i])
        if reason[i]:
            continue
        s_f = float(s[i, nv - 1]) if nv > 0 else float("nan")
        if not np.isfinite(s_f) or s_f == 0.0:
            reason[i] = NO_TRUE_SIZE
            continue
        if not np.isfinite(t_d[i]):
            reason[i] = NOT_DETECTED
            continue
        t_last = t[nv - 1]
        w = (k < nv) & (t >= t_d[i] - 1e-9 * grid.dt_s) & np.isfinite(x[i]) & np.isfinite(s[i])
        f = w & (t > t_last - fw - 1e-9 * grid.dt_s)
        n_samples[i] = int(w.sum())
        if not f.any():
            reason[i] = NO_ESTIMATE
            continue
        e = x[i, w] - s[i, w]
        rms = float(np.sqrt(np.mean(e * e)))
        fe, ft = float(np.median(x[i, f])), float(np.median(s[i, f]))
        out["rms_error"][i] = rms
        out["normalised_rms_error"][i] = rms / abs(s_f)
        out["final_estimate"][i] = fe
        out["final_true"][i] = ft
        out["final_relative_error"][i] = (fe - ft) / abs(ft) if ft != 0.0 else np.nan
    ok = reason == ""
    afe = np.abs(out["final_relative_error"][ok])
    return SizeEstimationReport(
        quantity=str(quantity), **out, n_samples=n_samples, reason=reason, final_window_s=fw,
        n_assessed=int(ok.sum()),
        median_rms_error=nan_stat(np.median, out["rms_error"][ok]),
        median_normalised_rms_error=nan_stat(np.median, out["normalised_rms_error"][ok]),
        median_abs_final_relative_error=nan_stat(np.median, afe),
        mean_abs_final_relative_error=nan_stat(np.mean, afe))


__all__ = ["NOT_DETECTED", "NO_ESTIMATE", "NO_TRUE_SIZE", "SizeEstimationReport", "size_estimation_report"]
