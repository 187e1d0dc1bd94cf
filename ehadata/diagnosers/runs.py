"""The runs a diagnoser sees: a time grid, per-run labels and signals read on demand.

:class:`Runs` is the thin adapter between the data sources and the diagnosers:

* :meth:`Runs.from_dataset` wraps runs of an open dataset file
  (:func:`ehadata.open_dataset`); a signal is read from the file the first time a
  diagnoser asks for it, for the selected runs only, and kept for the next diagnoser;
* :meth:`Runs.from_result` wraps a :class:`~ehadata.result.SimulationResult` (tests,
  notebooks), deriving the labels from the scenarios with the generator's own function
  (:func:`ehadata.dataset.labels.fault_labels`).

Labels used by the analyser (per run, shape ``(n_runs,)``):

``fault_class`` (str)
    the campaign class (``"healthy"`` for runs without faults);
``fault_kinds`` (str)
    the kinds of the run's faults joined by ``+`` (``""`` for healthy runs);
``onset_s`` (float)
    the earliest onset of the run's faults [s], NaN for healthy runs;
``split`` (str)
    ``train``, ``validation`` or ``test``;
``status`` (int), ``diverged_at_s`` (float)
    0 ok / 1 diverged, and the divergence instant (NaN when ok);
``magnitude`` (float), ``alpha_per_s`` (float)
    steady size of the earliest fault and its development rate (NaN when not applicable).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ehadata.dataset.labels import fault_labels
from ehadata.errors import NotApplicableError, bad_value

#: The class name of runs (and samples) without a fault.
HEALTHY = "healthy"
#: Labels every :class:`Runs` carries.
LABEL_KEYS = ("fault_class", "fault_kinds", "onset_s", "split", "status", "diverged_at_s", "magnitude",
              "alpha_per_s")
#: Attributes of the source file kept as provenance (:attr:`Runs.attrs`).
PROVENANCE_ATTRS = ("campaign_name", "campaign_sha256", "root_seed", "controller", "record_interval_s",
                    "duration_s", "versions")


@dataclass(frozen=True, eq=False)
class Runs:
    """A selection of runs on one uniform time grid.

    Attributes
    ----------
    time_s : ndarray of float64, shape (n_time,)
        Recording instants [s].
    labels : dict of str to ndarray
        The :data:`LABEL_KEYS` columns, each shaped ``(n_runs,)``.
    names : tuple of str
        Signals that can be read with :meth:`signal`.
    index : ndarray of int64, shape (n_runs,)
        Run numbers in the source (dataset row or result row).
    scenario_fn : callable
        ``scenario_fn(i)`` returns the :class:`~ehadata.scenario.Scenario` of the i-th run
        of this selection (nominal plant, controller gains, sample time).
    attrs : dict
        Provenance of the source (:data:`PROVENANCE_ATTRS` of a dataset file and its
        ``path``; empty for a simulation result).
    """

    time_s: np.ndarray
    labels: dict
    names: tuple
    index: np.ndarray
    scenario_fn: Callable = field(repr=False)
    _read: Callable = field(repr=False)
    _cache: dict = field(default_factory=dict, repr=False)
    attrs: dict = field(default_factory=dict, repr=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dataset(cls, dataset, runs: Sequence[int] | np.ndarray | None = None) -> "Runs":
        """Runs ``runs`` (default all) of an open :class:`~ehadata.dataset.Dataset`.

        Adapter note: the loader exposes signals as ``dataset[name][runs]``; this class adds
        the per-selection cache and the label subset the diagnosers need.
        """
        idx = np.arange(dataset.n_runs) if runs is None else np.asarray(runs, dtype=np.int64)
        labels = {k: np.asarray(dataset.labels[k])[idx] for k in LABEL_KEYS}
        for k in ("fault_class", "fault_kinds", "split"):
            labels[k] = labels[k].astype(str)

        def read(name, rows):
            return np.asarray(dataset[name][idx[rows]])

        attrs = {k: _plain(dataset.attrs[k]) for k in PROVENANCE_ATTRS if k in dataset.attrs}
        attrs["path"] = str(getattr(dataset, "path", ""))
        return cls(time_s=np.asarray(dataset.time_s, dtype=np.float64), labels=labels,
                   names=tuple(dataset.specs), index=idx,
                   scenario_fn=lambda i: dataset.scenario(int(idx[i])), _read=read, attrs=attrs)

    @classmethod
    def from_result(cls, result, *, fault_class: Sequence[str] | None = None,
                    split: Sequence[str] | None = None) -> "Runs":
        """All runs of a :class:`~ehadata.result.SimulationResult`.

        ``fault_class`` defaults to the ``+``-joined fault kinds of each scenario
        (``"healthy"`` without faults); ``split`` to ``"train"`` for every run.
        """
        n = result.n_runs
        scen = result.scenarios
        if len(scen) != n:
            raise bad_value("result.scenarios", f"one scenario per run ({n})", len(scen))
        fl = [fault_labels(s.faults) for s in scen]
        classes = np.array([x["fault_kinds"] or HEALTHY for x in fl]
                           if fault_class is None else list(fault_class), dtype=str)
        labels = {
            "fault_class": classes,
            "fault_kinds": np.array([x["fault_kinds"] for x in fl], dtype=str),
            "onset_s": np.array([x["onset_s"] for x in fl], dtype=np.float64),
            "split": np.array(["train"] * n if split is None else list(split), dtype=str),
            "status": np.asarray(result.status, dtype=np.int64),
            "diverged_at_s": np.asarray(result.diverged_at_s, dtype=np.float64),
            "magnitude": np.array([x["magnitude"] for x in fl], dtype=np.float64),
            "alpha_per_s": np.array([x["alpha_per_s"] for x in fl], dtype=np.float64),
        }
        for k in ("fault_class", "split"):
            if labels[k].shape != (n,):
                raise bad_value(k, f"one entry per run ({n})", labels[k].shape)
        signals = result.signals

        def read(name, rows):
            return np.asarray(signals[name])[rows]

        return cls(time_s=np.asarray(result.time_s, dtype=np.float64), labels=labels,
                   names=tuple(signals), index=np.arange(n),
                   scenario_fn=lambda i: scen[i], _read=read)

    # ------------------------------------------------------------------ access
    def __len__(self) -> int:
        return int(self.index.shape[0])

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return len(self)

    @property
    def dt_s(self) -> float:
        """Recording interval [s]."""
        t = self.time_s
        return float((t[-1] - t[0]) / (t.shape[0] - 1))

    def signal(self, name: str) -> np.ndarray:
        """Signal ``name`` of every run, as float64 ``(n_runs, n_time[, n_channels])``."""
        if name not in self.names:
            raise NotApplicableError(f"signal {name!r} is not stored; stored: {', '.join(self.names)}")
        if name not in self._cache:
            self._cache[name] = self._read(name, np.arange(len(self)))
        return self._cache[name]

    def scenario(self, i: int):
        """The scenario of the i-th run of the selection."""
        return self.scenario_fn(int(i))

    @property
    def onset_s(self) -> np.ndarray:
        """Per-run onset [s] (NaN for healthy runs)."""
        return self.labels["onset_s"]

    @property
    def healthy(self) -> np.ndarray:
        """Boolean mask of runs without a fault."""
        return ~np.isfinite(self.labels["onset_s"])

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of runs that did not diverge."""
        return self.labels["status"] == 0

    def subset(self, rows) -> "Runs":
        """The runs ``rows`` (an index array or a boolean mask) of this selection."""
        rows = np.asarray(rows)
        if rows.dtype == bool:
            rows = np.flatnonzero(rows)
        rows = rows.astype(np.int64)
        parent_cache = self._cache
        parent_read = self._read
        parent_scen = self.scenario_fn

        def read(name, sub):
            if name in parent_cache:
                return parent_cache[name][rows[sub]]
            return parent_read(name, rows[sub])

        return Runs(time_s=self.time_s, labels={k: v[rows] for k, v in self.labels.items()},
                    names=self.names, index=self.index[rows],
                    scenario_fn=lambda i: parent_scen(int(rows[i])), _read=read, attrs=self.attrs)

    def select(self, *, split: str | Sequence[str] | None = None, healthy: bool | None = None,
               ok: bool | None = None) -> "Runs":
        """Runs of the given split(s), health and status."""
        keep = np.ones(len(self), dtype=bool)
        if split is not None:
            wanted = [split] if isinstance(split, str) else list(split)
            keep &= np.isin(self.labels["split"], wanted)
        if healthy is not None:
            keep &= self.healthy == healthy
        if ok is not None:
            keep &= self.ok == ok
        return self.subset(keep)

    def sample_class(self) -> np.ndarray:
        """Ground-truth class per sample, ``(n_runs, n_time)`` of str.

        A sample is of the run's ``fault_class`` from the onset on, and ``"healthy"``
        before it (and everywhere in healthy runs).
        """
        k = np.arange(self.time_s.shape[0])[None, :]
        onset_idx = np.searchsorted(self.time_s, np.nan_to_num(self.onset_s, nan=np.inf)
                                    - 1e-9 * self.dt_s)
        after = k >= onset_idx[:, None]
        cls = self.labels["fault_class"].astype(object)[:, None]
        return np.where(after, cls, HEALTHY).astype(str)

    def fault_kinds(self) -> list[tuple[str, ...]]:
        """The kinds of every run's faults, in the scenario's order (empty for healthy runs)."""
        return [tuple(k for k in str(v).split("+") if k) for v in self.labels["fault_kinds"]]

    def require(self, names: Sequence[str], who: str) -> None:
        """Raise :class:`NotApplicableError` naming the missing signals."""
        missing = [n for n in names if n not in self.names]
        if missing:
            raise NotApplicableError(
                f"diagnoser {who!r} needs signal(s) {', '.join(missing)}, which the data do not "
                f"store; stored: {', '.join(self.names)}")


def _plain(value):
    """A file attribute as plain Python (bytes decoded, numpy scalars unwrapped)."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value
