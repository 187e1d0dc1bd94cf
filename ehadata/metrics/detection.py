"""Per-run detection outcomes and the rates built on them: one event definition.

Given binary alarms (from :func:`ehadata.metrics.decision.alarm_sequence`, dwell, hysteresis
and latch applied) and the per-run labels, :func:`detection_report` decides every run by its
**first alarm** ``tau``: the first rising edge of the alarm at or after the arming instant,
on the valid record (before a divergence). This is the stopping time of sequential change
detection [1]_: what happens after it does not change the outcome. A faulty run with onset
``t_on`` is

* ``false_alarm`` if ``tau < t_on``,
* ``detected`` if ``t_on <= tau``, with detection delay ``tau - t_on``,
* ``missed`` if the alarm never comes on;

a healthy run is ``false_alarm`` or ``clean``. A run that diverged is decided on its valid
samples (so a run that diverged after its first alarm keeps its outcome); a faulty run
whose valid record ends before its onset is ``never_reached_onset`` and a run whose valid
record ends before the arming instant ``never_armed``, both excluded from every rate. The
three fractions of the evaluated faulty runs add up to one; delay statistics are over the
detected runs only (Lorden's delay is conditional on no false alarm [1]_).

False alarms per hour [1]_: exposure = armed time before ``min(tau, t_on, end of the valid
record)``, summed over the evaluated runs; the rate is the number of runs decided
``false_alarm`` divided by that exposure (the censored estimate of the false-alarm
intensity: every run stops being exposed at its first alarm or at its onset).

Extra quantities of other benchmark traditions, named as such:

* DAMADICS [2]_: the *persistent* detection time (the first valid sample at or after the
  onset from which the alarm stays on), and the false and true detection fractions of the
  samples;
* DXC [3]_: per-scenario false positive rate and detection accuracy;
* Tennessee Eastman [4]_: sample-wise detection rate and false alarm rate.

Every definition is written out in the docstring of :class:`DetectionReport` and in
``analysis/README.md`` (section "One event definition").

References
----------
.. [1] M. Basseville and I. V. Nikiforov, *Detection of Abrupt Changes: Theory and
   Application*, Prentice Hall, 1993 (stopping times, mean time between false alarms,
   Lorden's worst-case mean delay).
.. [2] M. Bartys, R. Patton, M. Syfert, S. de las Heras and J. Quevedo, "Introduction to
   the DAMADICS actuator FDI benchmark study", *Control Engineering Practice* 14(6),
   577-596, 2006.
.. [3] T. Kurtoglu, S. Narasimhan, S. Poll, D. Garcia, L. Kuhn, J. de Kleer, A. van Gemund
   and A. Feldman, "First International Diagnosis Competition - DXC'09", *Proc. 20th
   International Workshop on Principles of Diagnosis (DX-09)*, 383-396, 2009.
.. [4] L. H. Chiang, E. L. Russell and R. D. Braatz, *Fault Detection and Diagnosis in
   Industrial Systems*, Springer, 2001 (ch. 8, detection and false alarm rates).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ehadata.metrics._common import (
    EXCLUDED_NEVER_ARMED,
    EXCLUDED_NEVER_REACHED_ONSET,
    RunTable,
    TimeGrid,
    binary_per_sample,
    check_real,
    first_persistent,
    index_to_time,
    nan_stat,
    per_sample,
    persist_samples,
    run_table,
    safe_ratio,
    time_grid,
)

SECONDS_PER_HOUR = 3600.0
DETECTED = "detected"
FALSE_ALARM = "false_alarm"
MISSED = "missed"
CLEAN = "clean"
#: Every outcome, in the order reports list them.
OUTCOMES = (DETECTED, FALSE_ALARM, MISSED, CLEAN, EXCLUDED_NEVER_REACHED_ONSET, EXCLUDED_NEVER_ARMED)


@dataclass(frozen=True, kw_only=True)
class DetectionReport:
    """Detection outcome of every run and the summary rates over the evaluated runs.

    Notation: run ``i`` has onset ``t_on`` (NaN if healthy), armed valid samples ``t_k``
    (``t_k >= time_s[0] + arm_s`` and before its divergence), sample step ``dt``; ``a_k`` is
    its alarm and ``tau`` its first alarm (module docstring). *Evaluated* runs are those
    whose outcome is not an exclusion; every summary rate is over evaluated runs only, and a
    rate whose denominator is 0 is NaN.

    Attributes
    ----------
    outcome : ndarray of str, shape (n_runs,)
        One of :data:`OUTCOMES`: ``detected``, ``false_alarm``, ``missed`` (faulty runs),
        ``false_alarm``, ``clean`` (healthy runs), ``never_reached_onset`` or
        ``never_armed`` (excluded).
    first_alarm_s : ndarray of float64, shape (n_runs,)
        ``tau`` [s]: the first armed valid sample with ``a_k = 1``; NaN if none.
    detection_delay_s : ndarray of float64, shape (n_runs,)
        ``max(tau - t_on, 0)`` [s] of detected runs (the clip only absorbs the grid
        tolerance); NaN for every other run.
    detected, false_alarm : ndarray of bool, shape (n_runs,)
        ``outcome == "detected"``, ``outcome == "false_alarm"``.
    exposure_s : ndarray of float64, shape (n_runs,)
        ``dt`` times the number of armed valid samples before ``tau`` and before ``t_on``
        [s]; 0 for excluded runs.
    persistent_detection_s : ndarray of float64, shape (n_runs,)
        DAMADICS persistent detection time [s]: the first armed valid sample
        ``t_k >= t_on`` at which the alarm is on and stays on for ``ceil(persist_s / dt)``
        samples (counting ``t_k``) or until the last valid sample; with ``persist_s = None``
        until the last valid sample. NaN if never, for healthy and for excluded runs. It
        ignores earlier false alarms: it is not the outcome.
    persistent_detection_delay_s : ndarray of float64, shape (n_runs,)
        ``max(persistent_detection_s - t_on, 0)`` [s].
    fraction_delay_s : ndarray of float64, shape (n_runs,)
        ``tau - t_f`` [s] of detected runs, where ``t_f`` is the first valid sample
        ``>= t_on`` at which ``|true_size| >= size_fraction * s_f`` and
        ``s_f = max |true_size|`` over the valid samples (the final size of a monotone
        incipient fault). Signed: negative when the fault was detected before it reached
        that fraction. NaN without ``true_size``, if not detected or if ``s_f`` is 0.
    false_detection_fraction : ndarray of float64, shape (n_runs,)
        DAMADICS false detection rate ``r_fd``: fraction of the armed valid samples before
        ``t_on`` with the alarm on; NaN if there are none.
    true_detection_fraction : ndarray of float64, shape (n_runs,)
        DAMADICS true detection rate ``r_td``: fraction of the armed valid samples at or
        after ``t_on`` with the alarm on; NaN for healthy runs.
    faulty : ndarray of bool, shape (n_runs,)
        Finite onset.
    arm_s : float
        Arming instant, counted from ``time_s[0]`` [s].
    persist_s : float or None
        The persistence used for ``persistent_detection_s``.
    size_fraction : float
        The fraction used for ``fraction_delay_s``.
    n_runs, n_healthy, n_faulty : int
        All runs; evaluated healthy runs; evaluated faulty runs.
    n_detected, n_false_alarm, n_missed : int
        Evaluated faulty runs of each outcome (``n_detected + n_false_alarm + n_missed =
        n_faulty``).
    n_healthy_false_alarm : int
        Evaluated healthy runs decided ``false_alarm``.
    n_diverged : int
        Runs with ``status == 1`` (evaluated or not; not an outcome).
    n_never_reached_onset, n_never_armed, n_excluded : int
        Excluded runs by reason, and all of them.
    detected_fraction, false_alarm_fraction, missed_fraction : float
        ``n_detected``, ``n_false_alarm``, ``n_missed`` over ``n_faulty``; they add up to 1.
    healthy_false_alarm_rate : float
        ``n_healthy_false_alarm / n_healthy``.
    false_alarms_per_hour : float
        Evaluated runs decided ``false_alarm`` (healthy and faulty) divided by
        ``exposure_h`` [1/h].
    exposure_h : float
        Sum of ``exposure_s`` over the evaluated runs [h].
    false_positive_rate : float
        DXC false positive rate: fraction of evaluated runs (healthy and faulty) decided
        ``false_alarm``.
    detection_accuracy : float
        DXC detection accuracy: fraction of evaluated runs decided right (``clean`` or
        ``detected``).
    delay_mean_s, delay_median_s, delay_p90_s : float
        Mean, median and 90th percentile (linear interpolation between order statistics) of
        ``detection_delay_s`` over the detected runs [s]; NaN if none.
    mean_persistent_detection_delay_s : float
        Mean finite ``persistent_detection_delay_s`` over evaluated faulty runs [s].
    mean_fraction_delay_s : float
        Mean finite ``fraction_delay_s`` [s].
    mean_false_detection_fraction : float
        Mean ``r_fd`` over evaluated runs where it is defined.
    mean_true_detection_fraction : float
        Mean ``r_td`` over evaluated faulty runs.
    sample_detection_rate : float
        TEP detection rate: alarmed positive samples / positive samples, pooled over the
        armed valid samples of the evaluated runs; positive = ``active == 1`` when
        ``active`` is given, else ``t_k >= t_on``. The TEP missed detection rate is
        ``1 - sample_detection_rate``.
    sample_false_alarm_rate : float
        TEP false alarm rate: alarmed negative samples / negative samples, pooled likewise.
    """

    outcome: np.ndarray
    first_alarm_s: np.ndarray
    detection_delay_s: np.ndarray
    detected: np.ndarray
    false_alarm: np.ndarray
    exposure_s: np.ndarray
    persistent_detection_s: np.ndarray
    persistent_detection_delay_s: np.ndarray
    fraction_delay_s: np.ndarray
    false_detection_fraction: np.ndarray
    true_detection_fraction: np.ndarray
    faulty: np.ndarray
    arm_s: float
    persist_s: float | None
    size_fraction: float
    n_runs: int
    n_healthy: int
    n_faulty: int
    n_detected: int
    n_false_alarm: int
    n_missed: int
    n_healthy_false_alarm: int
    n_diverged: int
    n_never_reached_onset: int
    n_never_armed: int
    n_excluded: int
    detected_fraction: float
    false_alarm_fraction: float
    missed_fraction: float
    healthy_false_alarm_rate: float
    false_alarms_per_hour: float
    exposure_h: float
    false_positive_rate: float
    detection_accuracy: float
    delay_mean_s: float
    delay_median_s: float
    delay_p90_s: float
    mean_persistent_detection_delay_s: float
    mean_fraction_delay_s: float
    mean_false_detection_fraction: float
    mean_true_detection_fraction: float
    sample_detection_rate: float
    sample_false_alarm_rate: float

    @property
    def evaluated(self) -> np.ndarray:
        """Runs used in the summary rates, shape ``(n_runs,)``."""
        return np.isin(self.outcome, (DETECTED, FALSE_ALARM, MISSED, CLEAN))

    @property
    def excluded_reason(self) -> np.ndarray:
        """``""`` for evaluated runs, else the outcome (the reason of the exclusion)."""
        return np.where(self.evaluated, "", self.outcome)

    @property
    def detected_at_s(self) -> np.ndarray:
        """``tau`` of detected runs, NaN for every other run, shape ``(n_runs,)`` [s]."""
        return np.where(self.detected, self.first_alarm_s, np.nan)

    def outcome_counts(self) -> dict[str, int]:
        """Runs of every outcome of :data:`OUTCOMES`; they add up to ``n_runs``."""
        return {o: int(np.sum(self.outcome == o)) for o in OUTCOMES}

    def to_dict(self) -> dict:
        """Every attribute as plain Python (lists for arrays), e.g. for JSON."""
        return {f.name: (v.tolist() if isinstance(v, np.ndarray) else v)
                for f in fields(self) for v in (getattr(self, f.name),)}


@dataclass(frozen=True)
class _Events:
    """Alarm-dependent per-run quantities (private); the inputs of :func:`_summarise`."""

    first_alarm_idx: np.ndarray
    persistent_idx: np.ndarray
    pre_alarm_n: np.ndarray
    post_alarm_n: np.ndarray
    pos_alarm_n: np.ndarray
    neg_alarm_n: np.ndarray


@dataclass(frozen=True)
class _Totals:
    """Alarm-independent per-run sample counts (private)."""

    pre_n: np.ndarray
    post_n: np.ndarray
    pos_n: np.ndarray
    neg_n: np.ndarray


def _positive_mask(table: RunTable, n_time: int, active: np.ndarray | None) -> np.ndarray:
    """Sample-wise ground truth restricted to armed valid samples."""
    if active is None:
        return table.post_onset_mask(n_time)
    return active & table.armed_mask(n_time)


def _totals(table: RunTable, n_time: int, positive: np.ndarray) -> _Totals:
    armed = table.armed_mask(n_time)
    return _Totals(
        pre_n=table.pre_onset_mask(n_time).sum(axis=1),
        post_n=table.post_onset_mask(n_time).sum(axis=1),
        pos_n=positive.sum(axis=1),
        neg_n=(armed & ~positive).sum(axis=1),
    )


def _events(alarm: np.ndarray, table: RunTable, positive: np.ndarray,
            n_persist: int | None) -> _Events:
    """Per-run events of boolean alarms ``alarm`` (n_runs, n_time); O(n_time) per run.

    The alarm is taken as off before the arming sample, so that the first armed sample
    with the alarm on is its first rising edge ``tau``.
    """
    n_time = alarm.shape[1]
    armed = table.armed_mask(n_time)
    a = alarm & armed
    start = np.maximum(table.onset_idx, table.arm_idx)
    return _Events(
        first_alarm_idx=np.where(a.any(axis=1), np.argmax(a, axis=1), -1),
        persistent_idx=first_persistent(a, start, table.n_valid, n_persist),
        pre_alarm_n=(a & table.pre_onset_mask(n_time)).sum(axis=1),
        post_alarm_n=(a & table.post_onset_mask(n_time)).sum(axis=1),
        pos_alarm_n=(a & positive).sum(axis=1),
        neg_alarm_n=(a & ~positive).sum(axis=1),
    )


def outcomes(first_alarm_idx: np.ndarray, table: RunTable) -> np.ndarray:
    """Outcome of every run from its first-alarm sample ``tau`` (-1 if none).

    Parameters
    ----------
    first_alarm_idx : ndarray of int, shape (n_runs,)
        Index of ``tau``, an armed valid sample, or -1.
    table : RunTable

    Returns
    -------
    ndarray of str, shape (n_runs,)
        One of :data:`OUTCOMES`.
    """
    tau = np.asarray(first_alarm_idx)
    alarmed = tau >= 0
    out = np.where(table.faulty, np.where(alarmed, np.where(tau < table.onset_idx, FALSE_ALARM, DETECTED),
                                          MISSED),
                   np.where(alarmed, FALSE_ALARM, CLEAN)).astype("<U20")
    excluded = table.excluded_reason != ""
    out[excluded] = table.excluded_reason[excluded]
    return out


def exposure_samples(first_alarm_idx: np.ndarray, table: RunTable, n_time: int) -> np.ndarray:
    """Armed valid samples before ``tau`` and before the onset, per run (0 if excluded)."""
    tau = np.where(np.asarray(first_alarm_idx) >= 0, first_alarm_idx, n_time)
    end = np.minimum(np.minimum(tau, table.onset_idx), table.n_valid)
    return np.where(table.evaluated, np.maximum(end - table.arm_idx, 0), 0).astype(np.int64)


def _fraction_index(true_size: np.ndarray, table: RunTable, fraction: float) -> np.ndarray:
    """First valid sample at or after the onset where ``|size| >= fraction * max |size|``."""
    n_time = true_size.shape[1]
    k = np.arange(n_time)[None, :]
    post = (k >= table.onset_idx[:, None]) & table.valid_mask(n_time)
    size = np.where(table.valid_mask(n_time) & ~np.isnan(true_size), np.abs(true_size), 0.0)
    final = size.max(axis=1)
    reached = post & (size >= fraction * final[:, None]) & (final[:, None] > 0)
    return np.where(reached.any(axis=1), np.argmax(reached, axis=1), -1)


def _summarise(ev: _Events, tot: _Totals, table: RunTable, grid: TimeGrid, onset: np.ndarray,
               *, arm_s: float, persist_s: float | None, size_fraction: float,
               fraction_idx: np.ndarray | None) -> DetectionReport:
    """Build the report from the events and the sample counts (O(n_runs))."""
    outcome = outcomes(ev.first_alarm_idx, table)
    ev_ok = table.evaluated
    healthy = ev_ok & ~table.faulty
    faulty = ev_ok & table.faulty
    detected = outcome == DETECTED
    false_alarm = outcome == FALSE_ALARM
    tau_s = index_to_time(grid, ev.first_alarm_idx)
    delay = np.where(detected, np.maximum(tau_s - onset, 0.0), np.nan)
    persistent_s = np.where(ev_ok & table.faulty, index_to_time(grid, ev.persistent_idx), np.nan)
    if fraction_idx is None:
        fraction_delay = np.full(onset.shape, np.nan)
    else:
        fraction_delay = np.where(detected, tau_s - index_to_time(grid, fraction_idx), np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        r_fd = np.where(tot.pre_n > 0, ev.pre_alarm_n / tot.pre_n, np.nan)
        r_td = np.where(tot.post_n > 0, ev.post_alarm_n / tot.post_n, np.nan)
    r_td = np.where(table.faulty, r_td, np.nan)
    exposure = exposure_samples(ev.first_alarm_idx, table, grid.n_time) * grid.dt_s
    exposure_h = float(exposure.sum()) / SECONDS_PER_HOUR
    n_f = int(faulty.sum())
    counts = {o: int(np.sum(faulty & (outcome == o))) for o in (DETECTED, FALSE_ALARM, MISSED)}
    return DetectionReport(
        outcome=outcome,
        first_alarm_s=tau_s,
        detection_delay_s=delay,
        detected=detected,
        false_alarm=false_alarm,
        exposure_s=exposure,
        persistent_detection_s=persistent_s,
        persistent_detection_delay_s=np.maximum(persistent_s - onset, 0.0),
        fraction_delay_s=fraction_delay,
        false_detection_fraction=r_fd,
        true_detection_fraction=r_td,
        faulty=table.faulty,
        arm_s=arm_s,
        persist_s=persist_s,
        size_fraction=size_fraction,
        n_runs=int(onset.shape[0]),
        n_healthy=int(healthy.sum()),
        n_faulty=n_f,
        n_detected=counts[DETECTED],
        n_false_alarm=counts[FALSE_ALARM],
        n_missed=counts[MISSED],
        n_healthy_false_alarm=int((healthy & false_alarm).sum()),
        n_diverged=int(table.diverged.sum()),
        n_never_reached_onset=int((outcome == EXCLUDED_NEVER_REACHED_ONSET).sum()),
        n_never_armed=int((outcome == EXCLUDED_NEVER_ARMED).sum()),
        n_excluded=int((~ev_ok).sum()),
        detected_fraction=safe_ratio(counts[DETECTED], n_f),
        false_alarm_fraction=safe_ratio(counts[FALSE_ALARM], n_f),
        missed_fraction=safe_ratio(counts[MISSED], n_f),
        healthy_false_alarm_rate=safe_ratio((healthy & false_alarm).sum(), healthy.sum()),
        false_alarms_per_hour=safe_ratio((ev_ok & false_alarm).sum(), exposure_h),
        exposure_h=exposure_h,
        false_positive_rate=safe_ratio((ev_ok & false_alarm).sum(), ev_ok.sum()),
        detection_accuracy=safe_ratio(np.isin(outcome, (DETECTED, CLEAN)).sum(), ev_ok.sum()),
        delay_mean_s=nan_stat(np.mean, delay),
        delay_median_s=nan_stat(np.median, delay),
        delay_p90_s=nan_stat(lambda v: np.percentile(v, 90.0), delay),
        mean_persistent_detection_delay_s=nan_stat(np.mean, np.maximum(persistent_s - onset, 0.0)),
        mean_fraction_delay_s=nan_stat(np.mean, fraction_delay),
        mean_false_detection_fraction=nan_stat(np.mean, r_fd[ev_ok]),
        mean_true_detection_fraction=nan_stat(np.mean, r_td[faulty]),
        sample_detection_rate=safe_ratio(ev.pos_alarm_n[ev_ok].sum(), tot.pos_n[ev_ok].sum()),
        sample_false_alarm_rate=safe_ratio(ev.neg_alarm_n[ev_ok].sum(),
                                           tot.neg_n[ev_ok].sum()),
    )


def detection_report(alarm: np.ndarray, time_s: np.ndarray, onset_s: np.ndarray, *,
                     status: np.ndarray | None = None,
                     diverged_at_s: np.ndarray | None = None,
                     arm_s: float = 0.0,
                     persist_s: float | None = None,
                     active: np.ndarray | None = None,
                     true_size: np.ndarray | None = None,
                     size_fraction: float = 0.5) -> DetectionReport:
    """Outcome of every run (first alarm against onset) and the detection rates.

    Parameters
    ----------
    alarm : ndarray of 0/1 or bool, shape (n_runs, n_time)
        Alarms with the whole decision logic applied (dwell, hysteresis, latch), e.g.
        :meth:`ehadata.diagnosers.Diagnoser.decide`.
    time_s : ndarray, shape (n_time,)
        Uniform time grid [s] (need not start at 0).
    onset_s : ndarray, shape (n_runs,)
        Fault onset [s] (the earliest onset of the run's faults); NaN for healthy runs.
    status, diverged_at_s : ndarray, shape (n_runs,), optional
        Run status (0 ok, 1 diverged) and divergence time [s] (NaN if ok), given together;
        samples at or after ``diverged_at_s`` are not valid. Default: every run ok.
    arm_s : float, default 0.0
        Arming instant counted from ``time_s[0]`` [s]: the alarm is taken as off before it
        and exposure starts there (the diagnoser's ``arm_s``).
    persist_s : float or None, default None
        Persistence of the DAMADICS persistent detection [s]; None: until the last valid
        sample of the run.
    active : ndarray of 0/1, shape (n_runs, n_time), optional
        Per-sample ground truth for the TEP sample-wise rates (default: ``t >= onset``).
    true_size : ndarray, shape (n_runs, n_time), optional
        Per-sample true fault size for ``fraction_delay_s``.
    size_fraction : float, default 0.5
        Fraction in (0, 1] of the final size that starts ``fraction_delay_s``.

    Returns
    -------
    DetectionReport
        Per-run outcomes and summary rates; see its docstring for every definition.
    """
    grid = time_grid(time_s)
    a = binary_per_sample("alarm", alarm, grid)
    n_runs = a.shape[0]
    table = run_table(grid, onset_s, n_runs, status=status, diverged_at_s=diverged_at_s,
                      arm_s=arm_s)
    n_persist = persist_samples(grid, persist_s)
    frac = check_real("size_fraction", size_fraction, "a float in (0, 1]", low=0.0,
                      high=1.0, low_open=True)
    act = None if active is None else binary_per_sample("active", active, grid, n_runs)
    positive = _positive_mask(table, grid.n_time, act)
    fraction_idx = None
    if true_size is not None:
        size = per_sample("true_size", true_size, grid, n_runs=n_runs)
        fraction_idx = _fraction_index(size, table, frac)
    return _summarise(_events(a, table, positive, n_persist),
                      _totals(table, grid.n_time, positive), table, grid,
                      np.asarray(onset_s, dtype=np.float64), arm_s=float(arm_s),
                      persist_s=None if persist_s is None else float(persist_s),
                      size_fraction=frac, fraction_idx=fraction_idx)
