"""Reading datasets: labels in memory, signals read lazily, runs back as SimulationResult.

The whole API, for analysers::

    with ehadata.open_dataset("datasets/quickstart.h5") as ds:
        ds.n_runs, ds.time_s, ds.record_interval_s      # runs, (T,) grid [s], interval [s]
        ds.labels["fault_class"]                        # per-run label arrays, see below
        ds.specs["position_m"].unit                     # stored signals: unit, group, channels
        test = ds.select(split="test", fault_class="leakage")   # run indices
        r = ds.signal("tde_residual_m_s3", test)        # ndarray (len(test), T): reads those runs
        r = ds["tde_residual_m_s3"][test, :500]         # the same, lazily sliced in time too
        batch = ds.result(test[:8])                     # a SimulationResult
        scenario = ds.scenario(int(test[0]))            # re-simulate one run exactly
        ds.campaign_toml                                # the campaign text

Per-run labels (``ds.labels``, arrays of shape ``(n_runs,)``; strings as ``str`` objects):
``fault_class``, ``split``, ``component`` (none, actuator, sensor, actuator+sensor),
``fault_kinds``, ``n_faults``, ``magnitude``, ``alpha_per_s``, ``end_s`` (of the first fault),
``onset_s`` (the earliest onset of the run's faults; all NaN when healthy or not applicable),
``seed``, ``status`` (0 ok, 1 diverged),
``diverged_at_s``, ``divergence_reason``, ``controller``, ``scenario`` (JSON); and per fault
``(n_runs, n_fault_slots)``: ``fault_kind``, ``fault_component``, ``fault_magnitude``,
``fault_alpha_per_s``, ``fault_onset_s``, ``fault_end_s``. ``datasets/README.md`` lists them
with units.

The file must be complete, of schema version 2 and undamaged: opening refuses a file whose
variables read another file's bytes and verifies the metadata digest (see
:func:`ehadata.dataset.validate.header_problems`); chunk checksums are verified by HDF5 as
signals are read. For labelled arrays with named dimensions and the labels as coordinates,
``xarray.open_dataset(path)`` (netcdf4 or h5netcdf engine) reads the same file.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ehadata.dataset.integrity import DIGEST_ATTRIBUTE
from ehadata.dataset.schema import (LABELS, SCALE_ATTRIBUTES, TIME_DIM, decode_strings, open_file, signal_names,
                                    spec_from_dataset, text)
from ehadata.dataset.validate import DAMAGE, header_problems
from ehadata.errors import DatasetError
from ehadata.result import SignalSpec, SimulationResult

if TYPE_CHECKING:  # pragma: no cover
    from ehadata.campaign import Campaign
    from ehadata.scenario import Scenario


class Signal:
    """One stored signal, read on indexing: ``signal[runs]`` or ``signal[runs, t0:t1]``.

    Attributes
    ----------
    spec : SignalSpec
        Name, unit, group, description and channels.
    shape : tuple of int
        ``(run, time)`` or ``(run, time, channel)``.
    dtype : numpy.dtype
        Storage type.
    """

    def __init__(self, dset, spec: SignalSpec) -> None:
        self._dset = dset
        self.spec = spec
        self.shape = dset.shape
        self.dtype = dset.dtype

    def __getitem__(self, key) -> np.ndarray:
        """Read a selection; an index array of runs may be unsorted or repeat runs."""
        if isinstance(key, tuple):
            runs, rest = key[0], key[1:]
        else:
            runs, rest = key, ()
        if isinstance(runs, (slice, int, np.integer)):
            return self._dset[(runs,) + rest]
        runs = np.asarray(runs)
        if runs.dtype == bool:
            runs = np.flatnonzero(runs)
        order = np.unique(runs)
        data = self._dset[(order,) + rest] if order.size else \
            np.empty((0,) + self._dset[(slice(0, 0),) + rest].shape[1:], self.dtype)
        return data[np.searchsorted(order, runs)]

    @property
    def stored_bytes(self) -> int:
        """Bytes the signal takes in the file (compressed)."""
        return int(self._dset.id.get_storage_size())

    def __repr__(self) -> str:
        return f"<Signal {self.spec.name} [{self.spec.unit}] {self.spec.group} {self.shape} {self.dtype}>"


class Dataset:
    """An open dataset file.

    Attributes
    ----------
    path : Path
        The file.
    attrs : dict
        Root attributes (campaign text, versions, record interval, ...).
    labels : dict of str to ndarray
        Every label column (strings as object arrays of ``str``), read at open.
    time_s : ndarray, shape (T,)
        Recording instants [s].
    specs : dict of str to SignalSpec
        The stored signals, in file order.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise DatasetError(f"{self.path} does not exist")
        try:
            self._file = open_file(self.path, "r")
        except OSError as exc:
            raise DatasetError(f"{self.path} is not a readable HDF5 file ({exc})") from None
        f = self._file
        try:
            problems = header_problems(f)
            if problems:
                more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
                raise DatasetError(f"{self.path}: {problems[0]}{more}; see: ehadata validate {self.path}")
            self.attrs = {k: (text(v) if isinstance(v, bytes) else v) for k, v in f.attrs.items()
                          if k not in SCALE_ATTRIBUTES and k != DIGEST_ATTRIBUTE}
            self.labels = {}
            for c in LABELS:
                values = f[c.name][()]
                self.labels[c.name] = decode_strings(values) if c.kind == "str" else values
            self.time_s = f[TIME_DIM][()]
            self.specs = {name: spec_from_dataset(f[name]) for name in signal_names(f)}
        except DAMAGE as exc:  # damaged metadata
            f.close()
            raise DatasetError(f"{self.path} cannot be read ({exc}); see: ehadata validate {self.path}") from None
        except BaseException:
            f.close()
            raise

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return int(self.labels["status"].shape[0])

    @property
    def record_interval_s(self) -> float:
        """Recording interval [s] (the spacing of :attr:`time_s`)."""
        return float(self.attrs["record_interval_s"])

    @property
    def campaign_toml(self) -> str:
        """The text of the campaign that produced the file."""
        return self.attrs["campaign_toml"]

    @property
    def campaign(self) -> "Campaign":
        """The campaign that produced the file, parsed."""
        from ehadata.campaign import campaign_from_text

        return campaign_from_text(self.campaign_toml, source=f"{self.path}:campaign_toml")

    def __getitem__(self, name: str) -> Signal:
        """The signal ``name`` (lazy)."""
        if name not in self.specs:
            raise KeyError(f"no signal {name!r}; stored: {', '.join(self.specs)}")
        return Signal(self._file[name], self.specs[name])

    def signal(self, name: str, runs: Sequence[int] | np.ndarray | None = None) -> np.ndarray:
        """Read signal ``name`` of ``runs`` (default all, in the order given).

        Returns
        -------
        ndarray, shape (len(runs), T) or (len(runs), T, C)
            In the storage type (the campaign's float type; int8 for flags).
        """
        signal = self[name]
        return signal[slice(None) if runs is None else np.asarray(runs, dtype=np.int64)]

    def select(self, **conditions) -> np.ndarray:
        """Indices of the runs whose labels equal the given values (a sequence means any of them).

        ``ds.select(split="test", fault_class=["healthy", "leakage"], status=0)``
        """
        keep = np.ones(self.n_runs, dtype=bool)
        for name, wanted in conditions.items():
            if name not in self.labels or self.labels[name].ndim != 1:
                raise KeyError(f"no per-run label {name!r}; labels: "
                               f"{', '.join(k for k, v in self.labels.items() if v.ndim == 1)}")
            values = wanted if isinstance(wanted, (list, tuple, set, np.ndarray)) else [wanted]
            keep &= np.isin(self.labels[name], list(values))
        return np.flatnonzero(keep)

    def result(self, runs: Sequence[int], groups: Sequence[str] | None = None) -> SimulationResult:
        """The runs ``runs`` as a :class:`SimulationResult` (signals of ``groups``, default all).

        Signals keep their storage type; ``scenarios`` are rebuilt from the stored JSON.
        """
        runs = np.asarray(runs, dtype=np.int64)
        names = [n for n, s in self.specs.items() if groups is None or s.group in groups]
        return SimulationResult(
            time_s=self.time_s,
            signals={n: self[n][runs] for n in names},
            specs={n: self.specs[n] for n in names},
            status=self.labels["status"][runs],
            diverged_at_s=self.labels["diverged_at_s"][runs],
            divergence_reason=tuple(str(r) for r in self.labels["divergence_reason"][runs]),
            scenarios=tuple(self.scenario(int(r)) for r in runs),
            seeds=self.labels["seed"][runs].astype(np.uint64),
        )

    def scenario(self, run: int) -> "Scenario":
        """The scenario of run ``run`` (its ``seed`` is the run's noise seed):
        ``simulate([ds.scenario(i)], record_interval_s=ds.record_interval_s)`` re-simulates it."""
        from ehadata.scenario import scenario_from_dict

        return scenario_from_dict(json.loads(self.labels["scenario"][run]), source=f"{self.path}: run {run}")

    def close(self) -> None:
        """Close the file."""
        self._file.close()

    def __enter__(self) -> Dataset:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"<Dataset {self.path.name}: {self.n_runs} runs, {len(self.time_s)} samples, "
                f"{len(self.specs)} signals>")


def open_dataset(path: str | Path) -> Dataset:
    """Open a complete dataset file for reading.

    Raises
    ------
    DatasetError
        The file is missing, not of this schema, or incomplete.
    """
    return Dataset(path)

