"""Validation and bookkeeping shared by the metrics modules (private).

The metrics work on one data model (see ``analysis/README.md``, section "One event definition"):

* ``time_s`` shaped ``(n_time,)``: a uniform, strictly increasing grid shared by all runs,
  not necessarily starting at 0;
* per-sample arrays shaped ``(n_runs, n_time)`` (scores, alarms, ground truth);
* per-run labels shaped ``(n_runs,)``: ``onset_s`` (NaN for healthy runs), ``status``
  (0 ok, 1 diverged) and ``diverged_at_s`` (NaN if ok).

Instants are compared with the grid with a tolerance of :data:`TIME_TOL` sample steps, so
that an onset written as ``0.3`` falls on the sample ``time_s[k]`` that prints as ``0.3``
whatever rounding produced the grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ehadata.errors import ConfigError, bad_value

#: Tolerance, in sample steps, used when locating an instant on the time grid.
TIME_TOL = 1e-9

#: Outcome of a faulty run without any valid sample at or after its onset (it diverged before
#: the onset, or the onset lies after the record); excluded from every rate.
EXCLUDED_NEVER_REACHED_ONSET = "never_reached_onset"
#: Outcome of a run without any valid sample at or after the arming instant; excluded.
EXCLUDED_NEVER_ARMED = "never_armed"


def check_real(name: str, value: object, allowed: str, *, low: float | None = None,
               high: float | None = None, low_open: bool = False,
               high_open: bool = False) -> float:
    """Return ``value`` as a float after checking that it is a finite real in a range.

    Raises
    ------
    ConfigError
        If ``value`` is not a finite real number (bools are refused) or lies outside
        ``[low, high]`` (``(low, ...`` / ``..., high)`` when ``low_open`` / ``high_open``).
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer,
                                                                       np.floating)):
        raise bad_value(name, allowed, value)
    v = float(value)
    if not math.isfinite(v):
        raise bad_value(name, allowed, value)
    if low is not None and (v < low or (low_open and v == low)):
        raise bad_value(name, allowed, value)
    if high is not None and (v > high or (high_open and v == high)):
        raise bad_value(name, allowed, value)
    return v


def check_duration(name: str, value: object) -> float:
    """Return a duration in seconds after checking it is a finite float >= 0."""
    return check_real(name, value, "a finite float >= 0 [s]", low=0.0)


@dataclass(frozen=True)
class TimeGrid:
    """A validated uniform time grid.

    Attributes
    ----------
    time_s : ndarray of float64, shape (n_time,)
        The sample instants [s].
    dt_s : float
        The sample step [s], ``(time_s[-1] - time_s[0]) / (n_time - 1)``.
    """

    time_s: np.ndarray
    dt_s: float

    @property
    def n_time(self) -> int:
        """Number of samples ``n_time``."""
        return int(self.time_s.shape[0])

    def n_samples(self, duration_s: float) -> int:
        """``ceil(duration_s / dt_s)``: the number of samples that cover ``duration_s``."""
        return max(0, math.ceil(duration_s / self.dt_s - TIME_TOL))

    def index_at_or_after(self, t_s: np.ndarray | float) -> np.ndarray:
        """Index of the first sample with ``time_s[k] >= t_s`` (``n_time`` if none).

        NaN instants map to ``n_time`` (never reached).
        """
        t = np.asarray(t_s, dtype=np.float64)
        idx = np.searchsorted(self.time_s, t - TIME_TOL * self.dt_s, side="left")
        return np.where(np.isnan(t), self.n_time, idx).astype(np.int64)


def time_grid(time_s: object) -> TimeGrid:
    """Validate ``time_s`` as a uniform, strictly increasing grid of at least 2 samples."""
    t = np.asarray(time_s, dtype=np.float64)
    if t.ndim != 1 or t.shape[0] < 2:
        raise bad_value("time_s", "a 1-D array of at least 2 instants", f"shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise bad_value("time_s", "finite instants", "an array with NaN or inf")
    dt = float((t[-1] - t[0]) / (t.shape[0] - 1))
    steps = np.diff(t)
    if dt <= 0 or not np.all(np.abs(steps - dt) <= 1e-6 * dt):
        raise bad_value(
            "time_s", "a uniform strictly increasing grid (steps equal within 1e-6 dt)",
            f"steps in [{steps.min():.6g}, {steps.max():.6g}] s",
        )
    return TimeGrid(time_s=t, dt_s=dt)


def per_sample(name: str, x: object, grid: TimeGrid, dtype=np.float64,
               n_runs: int | None = None) -> np.ndarray:
    """Return ``x`` as an array shaped ``(n_runs, n_time)`` of ``dtype``.

    ``n_runs=None`` accepts any number of runs >= 1.
    """
    a = np.asarray(x, dtype=dtype)
    rows = "n_runs >= 1" if n_runs is None else str(n_runs)
    if (a.ndim != 2 or a.shape[1] != grid.n_time or a.shape[0] < 1
            or (n_runs is not None and a.shape[0] != n_runs)):
        raise bad_value(name, f"an array shaped ({rows}, {grid.n_time})", f"shape {a.shape}")
    return a


def per_run(name: str, x: object, n_runs: int, dtype=np.float64) -> np.ndarray:
    """Return ``x`` as an array shaped ``(n_runs,)`` of ``dtype``."""
    a = np.asarray(x, dtype=dtype)
    if a.shape != (n_runs,):
        raise bad_value(name, f"an array shaped ({n_runs},)", f"shape {a.shape}")
    return a


def binary_per_sample(name: str, x: object, grid: TimeGrid,
                      n_runs: int | None = None) -> np.ndarray:
    """Return a 0/1 (or bool) array shaped ``(n_runs, n_time)`` as bool."""
    a = per_sample(name, x, grid, dtype=None, n_runs=n_runs)
    if a.dtype != np.bool_ and not np.all((a == 0) | (a == 1)):
        raise bad_value(name, "an array of 0 and 1", "other values")
    return a.astype(bool)


def persist_samples(grid: TimeGrid, persist_s: float | None) -> int | None:
    """``max(1, ceil(persist_s / dt))``, or None for "until the end of the valid record"."""
    if persist_s is None:
        return None
    return max(1, grid.n_samples(check_duration("persist_s", persist_s)))


@dataclass(frozen=True)
class RunTable:
    """Per-run bookkeeping derived from the labels: onset, arming, valid span, exclusion.

    Attributes
    ----------
    onset_idx : ndarray of int64, shape (n_runs,)
        First sample at or after the onset; ``n_time`` for healthy runs.
    arm_idx : int
        First sample at or after the arming instant ``time_s[0] + arm_s``.
    n_valid : ndarray of int64, shape (n_runs,)
        Number of valid samples: samples ``k < n_valid`` satisfy ``time_s[k] < diverged_at_s``
        (all samples for runs that did not diverge).
    faulty : ndarray of bool, shape (n_runs,)
        Finite onset.
    diverged : ndarray of bool, shape (n_runs,)
        ``status == 1``.
    excluded_reason : ndarray of str, shape (n_runs,)
        ``""`` for a run that is evaluated, else :data:`EXCLUDED_NEVER_REACHED_ONSET` (a
        faulty run with ``onset_idx >= n_valid``) or :data:`EXCLUDED_NEVER_ARMED` (another
        run with ``arm_idx >= n_valid``). A run that diverged is evaluated on its valid
        samples.
    """

    onset_idx: np.ndarray
    arm_idx: int
    n_valid: np.ndarray
    faulty: np.ndarray
    diverged: np.ndarray
    excluded_reason: np.ndarray

    @property
    def evaluated(self) -> np.ndarray:
        """Runs used in the summary rates (``excluded_reason == ""``)."""
        return self.excluded_reason == ""

    def subset(self, rows: np.ndarray) -> "RunTable":
        """The table of the runs ``rows`` (an index array)."""
        return RunTable(onset_idx=self.onset_idx[rows], arm_idx=self.arm_idx,
                        n_valid=self.n_valid[rows], faulty=self.faulty[rows],
                        diverged=self.diverged[rows], excluded_reason=self.excluded_reason[rows])

    def valid_mask(self, n_time: int) -> np.ndarray:
        """Valid samples, shape ``(n_runs, n_time)``."""
        return np.arange(n_time)[None, :] < self.n_valid[:, None]

    def armed_mask(self, n_time: int) -> np.ndarray:
        """Valid samples at or after the arming instant, shape ``(n_runs, n_time)``."""
        k = np.arange(n_time)[None, :]
        return (k >= self.arm_idx) & (k < self.n_valid[:, None])

    def post_onset_mask(self, n_time: int) -> np.ndarray:
        """Armed valid samples at or after the onset, shape ``(n_runs, n_time)``."""
        k = np.arange(n_time)[None, :]
        return (k >= self.onset_idx[:, None]) & self.armed_mask(n_time)

    def pre_onset_mask(self, n_time: int) -> np.ndarray:
        """Armed valid samples before the onset (all armed valid samples of healthy runs)."""
        k = np.arange(n_time)[None, :]
        return (k < self.onset_idx[:, None]) & self.armed_mask(n_time)


def run_table(grid: TimeGrid, onset_s: object, n_runs: int, *, status: object | None,
              diverged_at_s: object | None, arm_s: float = 0.0) -> RunTable:
    """Validate the per-run labels and derive the :class:`RunTable`.

    ``status`` and ``diverged_at_s`` are given together or not at all (then every run is
    ok); ``arm_s`` is counted from ``time_s[0]``.
    """
    onset = per_run("onset_s", onset_s, n_runs)
    if np.any(np.isinf(onset)):
        raise bad_value("onset_s", "finite instants [s] or NaN for healthy runs", "inf")
    arm = check_duration("arm_s", arm_s)
    if (status is None) != (diverged_at_s is None):
        raise ConfigError("status and diverged_at_s must be given together or not at all; "
                          f"got status={'None' if status is None else 'an array'}, "
                          f"diverged_at_s={'None' if diverged_at_s is None else 'an array'}")
    if status is None:
        diverged = np.zeros(n_runs, dtype=bool)
        div_at = np.full(n_runs, np.nan)
    else:
        st = per_run("status", status, n_runs, dtype=np.int64)
        if not np.all((st == 0) | (st == 1)):
            raise bad_value("status", "0 (ok) or 1 (diverged) per run", sorted(set(st.tolist())))
        diverged = st == 1
        div_at = per_run("diverged_at_s", diverged_at_s, n_runs)
        bad = diverged != np.isfinite(div_at)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise bad_value(f"diverged_at_s[{i}]",
                            "finite where status == 1 and NaN where status == 0",
                            float(div_at[i]))
    n_valid = np.where(diverged, grid.index_at_or_after(div_at), grid.n_time).astype(np.int64)
    faulty = np.isfinite(onset)
    onset_idx = grid.index_at_or_after(onset)
    arm_idx = int(grid.index_at_or_after(grid.time_s[0] + arm))
    reason = np.full(n_runs, "", dtype="<U20")
    reason[arm_idx >= n_valid] = EXCLUDED_NEVER_ARMED
    reason[faulty & (onset_idx >= n_valid)] = EXCLUDED_NEVER_REACHED_ONSET
    return RunTable(onset_idx=onset_idx, arm_idx=arm_idx, n_valid=n_valid, faulty=faulty,
                    diverged=diverged, excluded_reason=reason)


def first_persistent(mask: np.ndarray, start_idx: np.ndarray, n_valid: np.ndarray,
                     n_persist: int | None) -> np.ndarray:
    """First sample of each run at which ``mask`` holds persistently; -1 if none.

    Sample ``k`` qualifies when ``k >= start_idx``, ``k < n_valid`` and ``mask`` stays true
    on ``k, ..., k + n_persist - 1`` or on ``k, ..., n_valid - 1`` (to the end of the valid
    record). ``n_persist=None`` demands the latter. O(n_time) per run.

    Parameters
    ----------
    mask : ndarray of bool, shape (n_runs, n_time)
    start_idx, n_valid : ndarray of int, shape (n_runs,)
    n_persist : int >= 1 or None
    """
    n_time = mask.shape[1]
    k = np.arange(n_time)[None, :]
    m = mask & (k < n_valid[:, None])
    # next_off[i, k] = first j >= k with m[i, j] false (n_time if none).
    next_off = np.minimum.accumulate(np.where(m, n_time, k)[:, ::-1], axis=1)[:, ::-1]
    to_end = next_off >= n_valid[:, None]
    long_enough = to_end if n_persist is None else (to_end | (next_off - k >= n_persist))
    ok = m & (k >= start_idx[:, None]) & long_enough
    return np.where(ok.any(axis=1), np.argmax(ok, axis=1), -1)


def index_to_time(grid: TimeGrid, idx: np.ndarray) -> np.ndarray:
    """``time_s[idx]`` with NaN where ``idx == -1``."""
    return np.where(idx >= 0, grid.time_s[np.maximum(idx, 0)], np.nan)


def safe_ratio(num: float, den: float) -> float:
    """``num / den``, NaN when ``den == 0``."""
    return float(num) / float(den) if den > 0 else float("nan")


def nan_stat(fn, values: np.ndarray) -> float:
    """``fn`` of the finite entries of ``values``; NaN when there are none."""
    v = values[np.isfinite(values)]
    return float(fn(v)) if v.size else float("nan")
