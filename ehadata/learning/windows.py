"""Fixed-length windows of a dataset's runs, labelled for learning.

A *window* is ``W`` consecutive samples of a few channels (stored signals) of one run:
``X[window, channel, sample]``, float32. With the recording interval ``dt``:

* ``W = length_s / dt``, the stride ``H = stride_s / dt`` and the first start
  ``k_s = start_s / dt`` must be whole numbers of samples (refused otherwise);
* run ``r`` gives the windows ``j = 0, 1, ...`` covering samples ``k_j .. k_j + W - 1`` with
  ``k_j = k_s + j H``, as long as they fit in the record; ``window_start_s`` and
  ``window_end_s`` are the times of a window's first and last sample;
* **divergence**: a window is kept only if its last sample lies before the run's
  ``diverged_at_s`` and all its samples are finite, so windows that reach a divergence
  (after which the stored samples are NaN) are dropped, and counted.

Labels of a window, all taken **at its last sample** (so that a model scoring the newest
window at time ``t`` sees only samples up to ``t``):

``label`` (int16)
    index into ``classes`` (``"healthy"`` first, then the campaign's other classes, sorted),
    by the rule chosen with ``label=``:

    * ``"first-alarm"`` (default) -- the run's class from the run's *earliest* fault onset
      on, ``"healthy"`` before it: a window is faulty if its last sample is at or after the
      onset. This is the ground truth of the first-alarm evaluation
      (:mod:`ehadata.analysis.evaluation`, :meth:`ehadata.diagnosers.Runs.sample_class`):
      a window straddling the onset is faulty;
    * ``"active"`` -- the run's class where the stored truth flag ``fault_active`` is on
      (any fault component present and above 1 % of its steady size) at the window's last
      sample, ``"healthy"`` elsewhere: an incipient fault is healthy until it has grown, a
      fault that ends is healthy again (needs the ``truth`` group);
    * ``"class"`` -- the run's class for every window of the run, before the onset too
      (run-level classification).

``run_class`` (int16)
    the run's class, as an index into ``classes``, whatever the rule;
``time_since_onset_s`` (float64)
    ``window_end_s`` minus the run's earliest onset; NaN before the onset and in healthy runs;
``fault_active`` (int8), ``active_fraction`` (float32)
    the ``fault_active`` flag (any channel) at the last sample, and the fraction of the
    window's samples where it is on (-1 and NaN when the file does not store it);
``truth_*`` (float32)
    every stored ground-truth fault size (``truth_leakage_coefficient`` [m^3/(s*Pa^0.5)],
    ``truth_loss_of_effectiveness`` [1], ...) at the last sample, in its stored unit;
``run`` (int64), ``split`` (str)
    the source run index, which is the *group* of the window, and the run's split.

Splits: the split is the run's (``train``, ``validation`` or ``test``, drawn per run by the
campaign), so no run contributes windows to two splits, and grouped cross-validation on
``run`` (``sklearn.model_selection.GroupKFold(groups=run)``) never splits a run either.

Channels: by default every stored signal of the groups ``measurement``, ``command`` and
``reference`` (what a diagnoser may observe), in file order; ``signals=`` names them
instead, ``groups=`` picks other groups. A multi-channel signal gives one channel per
component, named ``signal[component]``. Names, units and groups are kept with the windows.

:func:`window_arrays` returns numpy arrays (``X, y, groups, split = window_arrays(...)``);
:func:`windows` the same as an ``xarray.Dataset``; :func:`ehadata.learning.export_windows`
streams them into a netCDF-4 file block by block.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ehadata.errors import ConfigError, NotApplicableError, bad_value

#: Window labelling rules (see the module docstring).
LABEL_RULES = ("first-alarm", "active", "class")
#: Signal groups whose signals are the default channels.
DEFAULT_GROUPS = ("measurement", "command", "reference")
HEALTHY = "healthy"
#: Truth flag used by the ``active`` rule.
ACTIVE_SIGNAL = "fault_active"


def _whole_samples(field_name: str, value_s: float, dt_s: float, minimum: int) -> int:
    n = value_s / dt_s
    k = int(round(n))
    if abs(n - k) > 1e-6 * max(1.0, abs(n)) or k < minimum:
        raise bad_value(field_name, f"a multiple of the recording interval {dt_s:g} s, at least "
                                    f"{minimum * dt_s:g} s", value_s)
    return k


@dataclass(frozen=True, kw_only=True)
class WindowSpec:
    """How runs are cut into windows and labelled.

    Parameters
    ----------
    length_s : float
        Window length [s], a multiple of the recording interval, at least 2 samples.
    stride_s : float
        Step between the starts of consecutive windows [s], at least 1 sample.
    start_s : float, default 0.0
        Start of the first window of each run [s] (e.g. 1.0 to skip the start-up transient).
    label : {"first-alarm", "active", "class"}, default "first-alarm"
        Labelling rule (module docstring).
    """

    length_s: float
    stride_s: float
    start_s: float = 0.0
    label: str = "first-alarm"

    def __post_init__(self) -> None:
        for name in ("length_s", "stride_s", "start_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise bad_value(name, "a finite float [s]", v)
        if self.length_s <= 0:
            raise bad_value("length_s", "a float > 0 [s]", self.length_s)
        if self.stride_s <= 0:
            raise bad_value("stride_s", "a float > 0 [s]", self.stride_s)
        if self.start_s < 0:
            raise bad_value("start_s", "a float >= 0 [s]", self.start_s)
        if self.label not in LABEL_RULES:
            raise bad_value("label", f"one of {', '.join(LABEL_RULES)}", self.label)

    def in_samples(self, dt_s: float) -> tuple[int, int, int]:
        """``(W, H, k_s)``: length, stride and first start in samples of ``dt_s``."""
        return (_whole_samples("length_s", self.length_s, dt_s, 2),
                _whole_samples("stride_s", self.stride_s, dt_s, 1),
                _whole_samples("start_s", self.start_s, dt_s, 0))


def window_starts(n_time: int, length: int, stride: int, first: int = 0) -> np.ndarray:
    """Start indices ``first + j * stride`` of the windows of ``length`` samples that fit in ``n_time``."""
    if n_time - first < length:
        return np.zeros(0, dtype=np.int64)
    return np.arange(first, n_time - length + 1, stride, dtype=np.int64)


def take_windows(x: np.ndarray, starts: np.ndarray, length: int) -> np.ndarray:
    """Windows of ``x`` (``(n_runs, n_time, n_channels)``): ``(n_runs, len(starts), n_channels, length)``.

    A copy (float32) of ``x[r, k : k + length, c]`` for every start ``k``.
    """
    view = np.lib.stride_tricks.sliding_window_view(x, length, axis=1)   # (n, T-W+1, C, W)
    return np.ascontiguousarray(view[:, starts], dtype=np.float32)


@dataclass(frozen=True, kw_only=True)
class Channel:
    """One channel of ``X``: a stored signal, or one component of a multi-channel signal."""

    name: str
    signal: str
    component: int | None
    unit: str
    group: str
    description: str


@dataclass(frozen=True, kw_only=True)
class WindowLayout:
    """What the axes and codes of a set of windows mean.

    Attributes
    ----------
    spec : WindowSpec
    channels : tuple of Channel
    classes : tuple of str
        ``classes[label]`` is a window's class name; ``"healthy"`` is ``classes[0]``.
    record_interval_s : float
        Sample spacing [s].
    truth : tuple of (str, str)
        Stored truth-size signals taken at the window's end, with their units.
    has_active : bool
        Whether the file stores ``fault_active`` (else ``fault_active = -1``).
    """

    spec: WindowSpec
    channels: tuple[Channel, ...]
    classes: tuple[str, ...]
    record_interval_s: float
    truth: tuple[tuple[str, str], ...]
    has_active: bool

    @property
    def length(self) -> int:
        """Samples per window ``W``."""
        return self.spec.in_samples(self.record_interval_s)[0]

    @property
    def sample_offset_s(self) -> np.ndarray:
        """Time of each sample from the window's first one [s], shape ``(W,)``."""
        return np.arange(self.length) * self.record_interval_s


@dataclass(frozen=True, kw_only=True, eq=False)
class WindowArrays:
    """Windows and their labels as numpy arrays (``n`` windows).

    Unpacks as ``X, y, groups, split = window_arrays(...)``.

    Attributes
    ----------
    X : ndarray of float32, shape (n, n_channels, W)
    y : ndarray of int16, shape (n,)
        ``label``: index into ``layout.classes`` by the labelling rule.
    groups : ndarray of int64, shape (n,)
        Source run index of each window.
    split : ndarray of str (object), shape (n,)
    run_class : ndarray of int16, shape (n,)
    fault_active : ndarray of int8, shape (n,)
    active_fraction : ndarray of float32, shape (n,)
    time_since_onset_s, window_start_s, window_end_s : ndarray of float64, shape (n,)
    truth : dict of str to ndarray of float32, shape (n,)
    layout : WindowLayout
    n_dropped : int
        Windows dropped because they reach a divergence.
    n_runs : int
        Runs the windows were cut from (those without a kept window included).
    """

    X: np.ndarray
    y: np.ndarray
    groups: np.ndarray
    split: np.ndarray
    run_class: np.ndarray
    fault_active: np.ndarray
    active_fraction: np.ndarray
    time_since_onset_s: np.ndarray
    window_start_s: np.ndarray
    window_end_s: np.ndarray
    truth: dict
    layout: WindowLayout
    n_dropped: int = 0
    n_runs: int = 0

    def __len__(self) -> int:
        return int(self.y.shape[0])

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter((self.X, self.y, self.groups, self.split))

    #: Per-window 1-D fields, in file order.
    FIELDS = ("y", "groups", "split", "run_class", "fault_active", "active_fraction", "time_since_onset_s",
              "window_start_s", "window_end_s")

    @classmethod
    def concatenate(cls, blocks: Sequence["WindowArrays"], layout: WindowLayout) -> "WindowArrays":
        """One set of windows from consecutive blocks of the same layout."""
        if not blocks:
            return empty_windows(layout)
        cat = {f: np.concatenate([getattr(b, f) for b in blocks]) for f in ("X",) + cls.FIELDS}
        truth = {n: np.concatenate([b.truth[n] for b in blocks]) for n, _ in layout.truth}
        return cls(**cat, truth=truth, layout=layout, n_dropped=sum(b.n_dropped for b in blocks),
                   n_runs=sum(b.n_runs for b in blocks))


def empty_windows(layout: WindowLayout) -> WindowArrays:
    """No window, with the shapes of ``layout``."""
    z = np.zeros(0)
    return WindowArrays(X=np.zeros((0, len(layout.channels), layout.length), np.float32),
                        y=z.astype(np.int16), groups=z.astype(np.int64), split=z.astype(object),
                        run_class=z.astype(np.int16), fault_active=z.astype(np.int8),
                        active_fraction=z.astype(np.float32), time_since_onset_s=z, window_start_s=z,
                        window_end_s=z, truth={n: z.astype(np.float32) for n, _ in layout.truth}, layout=layout)


def _channels(specs: dict, signals: Sequence[str] | None, groups: Sequence[str] | None) -> tuple[Channel, ...]:
    if signals is not None and groups is not None:
        raise ConfigError("give signals or groups, not both")
    if signals is not None:
        names = list(signals)
        unknown = [n for n in names if n not in specs]
        if unknown or not names:
            raise bad_value("signals", f"stored signal names ({', '.join(specs)})", ",".join(unknown or names))
    else:
        wanted = DEFAULT_GROUPS if groups is None else tuple(groups)
        present = sorted({s.group for s in specs.values()})
        bad = [g for g in wanted if g not in present]
        if bad or not wanted:
            raise bad_value("groups", f"signal groups stored in the file ({', '.join(present)})", ",".join(bad))
        names = [n for n, s in specs.items() if s.group in wanted]
    out = []
    for n in names:
        s = specs[n]
        parts = [(None, n)] if not s.channels else [(i, f"{n}[{c}]") for i, c in enumerate(s.channels)]
        out += [Channel(name=cn, signal=n, component=i, unit=s.unit, group=s.group, description=s.description)
                for i, cn in parts]
    return tuple(out)


@dataclass(frozen=True, kw_only=True, eq=False)
class WindowPlan:
    """The windows of selected runs of an open dataset, produced block by block.

    Build it with :func:`plan_windows`; :meth:`blocks` reads ``runs_per_block`` runs at a
    time, so memory stays bounded whatever the number of runs.

    Attributes
    ----------
    dataset : ehadata.dataset.Dataset
    layout : WindowLayout
    runs : ndarray of int64
        Selected run indices, increasing.
    starts : ndarray of int64
        Window start indices of every run.
    """

    dataset: object
    layout: WindowLayout
    runs: np.ndarray
    starts: np.ndarray
    _onset_s: np.ndarray = field(repr=False)
    _class_code: np.ndarray = field(repr=False)

    @property
    def n_windows_max(self) -> int:
        """Windows before dropping diverged ones: ``len(runs) * len(starts)``."""
        return int(self.runs.size * self.starts.size)

    def blocks(self, runs_per_block: int = 32) -> Iterator[WindowArrays]:
        """Windows of ``runs_per_block`` consecutive selected runs at a time, in run order."""
        if isinstance(runs_per_block, bool) or not isinstance(runs_per_block, int) or runs_per_block < 1:
            raise bad_value("runs_per_block", "an integer >= 1", runs_per_block)
        for b0 in range(0, self.runs.size, runs_per_block):
            yield self._block(self.runs[b0:b0 + runs_per_block])

    def _read(self, name: str, rows: np.ndarray) -> np.ndarray:
        contiguous = rows.size and rows[-1] - rows[0] == rows.size - 1
        return np.asarray(self.dataset[name][slice(int(rows[0]), int(rows[-1]) + 1) if contiguous else rows])

    def _block(self, rows: np.ndarray) -> WindowArrays:
        ds, lay = self.dataset, self.layout
        W = lay.length
        t = ds.time_s
        dt = lay.record_interval_s
        starts = self.starts
        ends = starts + W - 1
        cache: dict[str, np.ndarray] = {}
        cols = []
        for ch in lay.channels:
            if ch.signal not in cache:
                cache[ch.signal] = self._read(ch.signal, rows)
            x = cache[ch.signal]
            cols.append(x if ch.component is None else x[:, :, ch.component])
        X = take_windows(np.stack(cols, axis=2), starts, W)                      # (b, n_win, C, W)
        n, n_win = rows.size, starts.size
        onset = self._onset_s[rows]
        k_on = np.searchsorted(t, np.nan_to_num(onset, nan=np.inf) - 1e-9 * dt)  # first faulty sample
        after = ends[None, :] >= k_on[:, None]                                    # (b, n_win)
        t_end = np.broadcast_to(t[ends][None, :], (n, n_win))
        since = np.where(after, t_end - onset[:, None], np.nan)
        if lay.has_active:
            flag = (self._read(ACTIVE_SIGNAL, rows) != 0).any(axis=2)            # (b, T)
            csum = np.concatenate([np.zeros((n, 1)), np.cumsum(flag, axis=1)], axis=1)
            active = flag[:, ends].astype(np.int8)
            frac = ((csum[:, ends + 1] - csum[:, starts]) / W).astype(np.float32)
        else:
            active = np.full((n, n_win), -1, np.int8)
            frac = np.full((n, n_win), np.nan, np.float32)
        code = self._class_code[rows][:, None]
        rule = lay.spec.label
        if rule == "first-alarm":
            y = np.where(after, code, 0)
        elif rule == "active":
            y = np.where(active == 1, code, 0)
        else:
            y = np.broadcast_to(code, (n, n_win))
        diverged = np.nan_to_num(np.asarray(ds.labels["diverged_at_s"], dtype=np.float64)[rows], nan=np.inf)
        keep = (t_end < diverged[:, None]) & np.isfinite(X).all(axis=(2, 3))
        keep_flat = keep.ravel()
        split = np.asarray(ds.labels["split"])[rows].astype(object)

        def flat(a, dtype):
            return np.ascontiguousarray(np.broadcast_to(a, (n, n_win)).reshape(-1)[keep_flat], dtype=dtype)

        truth = {name: flat(self._read(name, rows)[:, ends], np.float32) for name, _ in lay.truth}
        return WindowArrays(
            X=X.reshape(n * n_win, len(lay.channels), W)[keep_flat], y=flat(y, np.int16),
            groups=flat(rows[:, None], np.int64), split=flat(split[:, None], object),
            run_class=flat(code, np.int16), fault_active=flat(active, np.int8), active_fraction=flat(frac, np.float32),
            time_since_onset_s=flat(since, np.float64), window_start_s=flat(t[starts][None, :], np.float64),
            window_end_s=flat(t_end, np.float64), truth=truth, layout=lay, n_dropped=int(keep.size - keep.sum()),
            n_runs=n)


def plan_windows(dataset, *, length_s: float, stride_s: float, start_s: float = 0.0, label: str = "first-alarm",
                 signals: Sequence[str] | None = None, groups: Sequence[str] | None = None,
                 splits: Sequence[str] | None = None) -> WindowPlan:
    """Plan the windows of an open dataset (see the module docstring for every rule).

    Parameters
    ----------
    dataset : ehadata.dataset.Dataset
        An open dataset (:func:`ehadata.open_dataset`).
    length_s, stride_s, start_s, label
        See :class:`WindowSpec`.
    signals : sequence of str, optional
        Stored signals to use as channels (exclusive with ``groups``).
    groups : sequence of str, optional
        Signal groups whose signals are the channels (default ``measurement, command,
        reference``).
    splits : sequence of str, optional
        Only runs of these splits (default all runs).

    Raises
    ------
    ConfigError
        A bad window, label rule, signal, group or split.
    NotApplicableError
        The ``active`` rule on a file without ``fault_active``; windows longer than the record.
    """
    spec = WindowSpec(length_s=length_s, stride_s=stride_s, start_s=start_s, label=label)
    dt = float(dataset.record_interval_s)
    W, H, k_s = spec.in_samples(dt)
    specs = dataset.specs
    channels = _channels(specs, signals, groups)
    has_active = ACTIVE_SIGNAL in specs
    if label == "active" and not has_active:
        raise NotApplicableError(f"label 'active' needs the truth signal {ACTIVE_SIGNAL!r}, which "
                                 f"{Path(str(getattr(dataset, 'path', 'the file'))).name} does not store")
    truth = tuple((n, s.unit) for n, s in specs.items() if s.group == "truth" and n.startswith("truth_")
                  and not s.channels)
    fault_class = np.asarray(dataset.labels["fault_class"]).astype(str)
    classes = (HEALTHY,) + tuple(sorted(set(fault_class.tolist()) - {HEALTHY}))
    code = np.array([classes.index(c) for c in fault_class], dtype=np.int16)
    split = np.asarray(dataset.labels["split"]).astype(str)
    if splits is None:
        runs = np.arange(dataset.n_runs, dtype=np.int64)
    else:
        wanted = list(splits)
        present = sorted(set(split.tolist()))
        bad = [s for s in wanted if s not in present]
        if bad or not wanted:
            raise bad_value("splits", f"splits present in the file ({', '.join(present)})", ",".join(bad))
        runs = np.flatnonzero(np.isin(split, wanted)).astype(np.int64)
    starts = window_starts(dataset.time_s.shape[0], W, H, k_s)
    if starts.size == 0:
        raise NotApplicableError(f"a {length_s:g} s window from {start_s:g} s does not fit in the "
                                 f"{dataset.time_s.shape[0] * dt:g} s record")
    fault_onsets = np.asarray(dataset.labels["fault_onset_s"], dtype=np.float64).reshape(dataset.n_runs, -1)
    with np.errstate(all="ignore"):
        onset = np.where(np.isfinite(fault_onsets).any(axis=1), np.nanmin(
            np.where(np.isfinite(fault_onsets), fault_onsets, np.inf), axis=1), np.nan)
    onset = np.where(fault_class == HEALTHY, np.nan, onset)
    layout = WindowLayout(spec=spec, channels=channels, classes=classes, record_interval_s=dt, truth=truth,
                          has_active=has_active)
    return WindowPlan(dataset=dataset, layout=layout, runs=runs, starts=starts, _onset_s=onset, _class_code=code)


def opened_dataset(dataset):
    """``(dataset, close)``: an open Dataset, opening a path."""
    if isinstance(dataset, (str, Path)):
        from ehadata import open_dataset

        return open_dataset(dataset), True
    return dataset, False


def window_arrays(dataset, *, runs_per_block: int = 32, **kwargs) -> WindowArrays:
    """All windows of a dataset in memory, as numpy arrays.

    Parameters
    ----------
    dataset : ehadata.dataset.Dataset or path
    **kwargs
        See :func:`plan_windows`.

    Returns
    -------
    WindowArrays
        ``X, y, groups, split = window_arrays(ds, length_s=0.2, stride_s=0.1)``.
    """
    ds, close = opened_dataset(dataset)
    try:
        plan = plan_windows(ds, **kwargs)
        return WindowArrays.concatenate(list(plan.blocks(runs_per_block)), plan.layout)
    finally:
        if close:
            ds.close()


def windows(dataset, **kwargs):
    """All windows of a dataset as an ``xarray.Dataset`` (the variables of the exported file).

    Parameters
    ----------
    dataset : ehadata.dataset.Dataset or path
    **kwargs
        See :func:`plan_windows`.

    Returns
    -------
    xarray.Dataset
        ``X`` ``(window, channel, sample)`` and the per-window labels of the module docstring;
        coordinates ``channel`` (names, with ``channel_units`` and ``channel_group``),
        ``sample`` (offset from the window's first sample [s]), ``class_name`` and, per
        window, ``run``, ``split``, ``window_start_s``, ``window_end_s``.
    """
    from ehadata.learning.netcdf import source_attrs, to_xarray

    ds, close = opened_dataset(dataset)
    try:
        return to_xarray(window_arrays(ds, **kwargs), source_attrs(ds, "ehadata.learning.windows"))
    finally:
        if close:
            ds.close()


__all__ = ["ACTIVE_SIGNAL", "Channel", "DEFAULT_GROUPS", "LABEL_RULES", "WindowArrays", "WindowLayout", "WindowPlan",
           "WindowSpec", "plan_windows", "take_windows", "window_arrays", "window_starts", "windows"]
