"""The dataset file format (schema version 1): names, types, dimensions, filters.

One HDF5 file per campaign, readable as netCDF-4 (``xarray.open_dataset(path,
engine="h5netcdf")``) and by HDF5 1.10 tools. Everything is a variable of the root group:

* dimension scales ``run`` (int64 run index), ``time`` (float64, s), ``fault`` (int32 slot of
  a run's fault list) and ``<signal>_channel`` (channel names) for multi-channel signals;
* signals ``(run, time)`` or ``(run, time, <signal>_channel)`` in the campaign's float type
  (int8 for flags), chunked one run per chunk;
* per-run label columns ``(run,)`` and per-fault label columns ``(run, fault)``.

Every dataset is chunked, gzip-compressed with the shuffle filter and carries a Fletcher-32
checksum; strings are fixed-length, NUL-padded UTF-8 with ``_Encoding = "utf-8"``; there
are no booleans; every numeric variable has a ``units`` attribute. Files are written with
``libver = ("earliest", "v110")`` and attribute creation order tracked, so that the same
operations always produce the same bytes. :file:`datasets/README.md` documents the format
for users; this module is its single source in code.
"""

from __future__ import annotations

import json
import platform
from dataclasses import asdict, dataclass

import h5py
import numpy as np

from ehadata.result import SignalSpec

SCHEMA = "ehadata-dataset"
SCHEMA_VERSION = 2
#: Lowest and highest HDF5 file-format versions used: HDF5 1.10 tools read the files.
LIBVER = ("earliest", "v110")
#: gzip level: level 1 is twice as fast as the default 4 and compresses within a few percent.
GZIP_LEVEL = 1
#: Value of ``status`` for a run that has not been written (the dataset's fill value).
STATUS_MISSING = -1
STATUS_MEANINGS = "ok diverged"
#: Target size of a label chunk [bytes] (HDF5 chunks must stay below 4 GiB).
LABEL_CHUNK_BYTES = 1 << 20

RUN_DIM, TIME_DIM, FAULT_DIM = "run", "time", "fault"

#: Root attributes of a dataset, in writing order (``complete`` is always written last).
FILE_ATTRIBUTES = (
    "schema", "schema_version", "campaign_name", "description", "campaign_sha256",
    "campaign_toml", "root_seed", "n_runs", "controller", "duration_s", "record_interval_s",
    "signal_dtype", "groups", "versions",
)


@dataclass(frozen=True, kw_only=True)
class LabelColumn:
    """One label column.

    Attributes
    ----------
    name : str
        Variable name.
    kind : str
        ``"str"`` (fixed-length UTF-8) or a numpy dtype name (``"float64"``, ``"int64"``, ...).
    units : str
        ``units`` attribute; empty for strings.
    description : str
        ``long_name`` attribute.
    per_fault : bool
        Shaped ``(run, fault)`` rather than ``(run,)``.
    """

    name: str
    kind: str
    units: str
    description: str
    per_fault: bool = False

    @property
    def fill(self):
        """Fill value of the column (for unwritten runs and empty fault slots)."""
        if self.kind == "str":
            return b""
        if self.name == "status":
            return STATUS_MISSING
        return np.nan if self.kind.startswith("float") else 0


_MAG = "SI unit of the fault kind: m^3/(s*Pa^0.5), 1, V, m, m/s or Pa"

#: The label columns, in file order.
LABELS = (
    LabelColumn(name="fault_class", kind="str", units="", description="campaign class of the run"),
    LabelColumn(name="split", kind="str", units="", description="train, validation or test"),
    LabelColumn(name="component", kind="str", units="",
                description="faulty components: none, actuator, sensor or actuator+sensor"),
    LabelColumn(name="fault_kinds", kind="str", units="",
                description="kinds of the run's faults joined by '+', empty when healthy"),
    LabelColumn(name="n_faults", kind="int32", units="1", description="number of faults of the run"),
    LabelColumn(name="magnitude", kind="float64", units=_MAG,
                description="steady magnitude of the earliest fault, the one at onset_s (ct0, "
                            "1 - nu_final, bias_v or steady sensor bias); NaN when healthy"),
    LabelColumn(name="alpha_per_s", kind="float64", units="1/s",
                description="evolution rate alpha (3.9) of the earliest fault when it is a leakage; "
                            "NaN otherwise"),
    LabelColumn(name="onset_s", kind="float64", units="s",
                description="earliest onset of the run's faults; NaN when healthy"),
    LabelColumn(name="end_s", kind="float64", units="s",
                description="end of the earliest fault; NaN when it persists or when healthy"),
    LabelColumn(name="seed", kind="int64", units="1",
                description="noise seed given to the simulator (the scenario's seed)"),
    LabelColumn(name="status", kind="int8", units="1",
                description="0 ok, 1 diverged (samples after diverged_at_s are NaN), -1 not written"),
    LabelColumn(name="diverged_at_s", kind="float64", units="s",
                description="time of divergence; NaN when the run did not diverge"),
    LabelColumn(name="divergence_reason", kind="str", units="",
                description="nan, pressure or position; empty when the run did not diverge"),
    LabelColumn(name="controller", kind="str", units="", description="controller of the run"),
    LabelColumn(name="scenario", kind="str", units="",
                description="the run's scenario as JSON (ehadata.scenario format)"),
    LabelColumn(name="fault_kind", kind="str", units="", per_fault=True,
                description="kind of each fault; empty for unused slots"),
    LabelColumn(name="fault_component", kind="str", units="", per_fault=True,
                description="actuator or sensor; empty for unused slots"),
    LabelColumn(name="fault_magnitude", kind="float64", units=_MAG, per_fault=True,
                description="steady magnitude of each fault"),
    LabelColumn(name="fault_alpha_per_s", kind="float64", units="1/s", per_fault=True,
                description="alpha of each leakage fault; NaN for other kinds"),
    LabelColumn(name="fault_onset_s", kind="float64", units="s", per_fault=True,
                description="onset of each fault"),
    LabelColumn(name="fault_end_s", kind="float64", units="s", per_fault=True,
                description="end of each fault; NaN when it persists"),
)
LABEL_NAMES = tuple(c.name for c in LABELS)
#: Names that are not signals.
RESERVED = (RUN_DIM, TIME_DIM, FAULT_DIM) + LABEL_NAMES


def channel_dim(signal: str) -> str:
    """Name of the channel dimension of a multi-channel signal."""
    return f"{signal}_channel"


def string_dtype(length: int) -> np.dtype:
    """Fixed-length UTF-8 string type of ``length`` bytes (at least 1)."""
    return h5py.string_dtype("utf-8", length=max(1, int(length)))


def encode_strings(values) -> np.ndarray:
    """UTF-8 encode ``values`` into a fixed-length array just long enough for all of them."""
    encoded = [str(v).encode("utf-8") for v in values]
    return np.array(encoded, dtype=string_dtype(max((len(e) for e in encoded), default=1)))


def decode_strings(array: np.ndarray) -> np.ndarray:
    """Fixed-length UTF-8 bytes to an array of ``str`` (object dtype keeps any length)."""
    return np.array([b.decode("utf-8") for b in np.asarray(array).ravel()],
                    dtype=object).reshape(np.shape(array))


def filters() -> dict:
    """Chunk filters of every dataset: gzip with shuffle, and Fletcher-32 checksums."""
    return {"compression": "gzip", "compression_opts": GZIP_LEVEL, "shuffle": True,
            "fletcher32": True}


def open_file(target, mode: str, **kwargs) -> h5py.File:
    """Open an HDF5 file with the schema's format bounds and tracked creation order."""
    if mode == "r":
        return h5py.File(target, "r", **kwargs)
    return h5py.File(target, mode, libver=LIBVER, track_order=True, **kwargs)


def signal_dtype(array: np.ndarray, float_dtype: str) -> np.dtype:
    """Storage type of a signal: the campaign's float type, int8 for integer and flag signals."""
    return np.dtype(float_dtype) if np.issubdtype(array.dtype, np.floating) else np.dtype(np.int8)


def create_signal(f: h5py.File, spec: SignalSpec, shape: tuple[int, ...], dtype: np.dtype) -> h5py.Dataset:
    """Create the dataset of one signal, one run per chunk, with its attributes."""
    fill = np.nan if np.issubdtype(dtype, np.floating) else 0
    dset = f.create_dataset(spec.name, shape=shape, dtype=dtype, chunks=(1,) + shape[1:],
                            fillvalue=fill, track_order=True, **filters())
    dset.attrs["units"] = spec.unit
    dset.attrs["long_name"] = spec.description
    dset.attrs["group"] = spec.group
    return dset


def spec_to_attr(spec: SignalSpec) -> str:
    """A signal spec as JSON (stored in shards)."""
    return json.dumps({**asdict(spec), "channels": list(spec.channels)})


def spec_from_attr(text: str) -> SignalSpec:
    """Inverse of :func:`spec_to_attr`."""
    d = json.loads(text)
    return SignalSpec(**{**d, "channels": tuple(d["channels"])})


def spec_from_dataset(dset: h5py.Dataset) -> SignalSpec:
    """The spec of a signal of a finished dataset, from its attributes and channel scale."""
    channels = ()
    if dset.ndim == 3:
        channels = tuple(str(c) for c in decode_strings(dset.dims[2][0][()]))
    return SignalSpec(name=dset.name.lstrip("/"), unit=_text(dset.attrs["units"]),
                      group=_text(dset.attrs["group"]), description=_text(dset.attrs["long_name"]),
                      channels=channels)


def _text(value) -> str:
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


def create_label(f: h5py.File, column: LabelColumn, n_runs: int, n_faults: int,
                 str_length: int = 1) -> h5py.Dataset:
    """Create one label column (filled with its fill value)."""
    shape = (n_runs, n_faults) if column.per_fault else (n_runs,)
    dtype = string_dtype(str_length) if column.kind == "str" else np.dtype(column.kind)
    row_bytes = dtype.itemsize * (n_faults if column.per_fault else 1)
    chunks = (min(n_runs, max(1, LABEL_CHUNK_BYTES // row_bytes)),) + shape[1:]
    dset = f.create_dataset(column.name, shape=shape, dtype=dtype, chunks=chunks,
                            fillvalue=column.fill, track_order=True, **filters())
    if column.kind == "str":
        dset.attrs["_Encoding"] = "utf-8"
    else:
        dset.attrs["units"] = column.units
    dset.attrs["long_name"] = column.description
    if column.name == "status":
        dset.attrs["flag_values"] = np.array([0, 1], dtype=np.int8)
        dset.attrs["flag_meanings"] = STATUS_MEANINGS
    return dset


def make_scale(f: h5py.File, name: str, values: np.ndarray, *, units: str = "",
               long_name: str = "") -> h5py.Dataset:
    """Create a dimension-scale (coordinate) variable."""
    dset = f.create_dataset(name, data=values, chunks=values.shape, track_order=True, **filters())
    if values.dtype.kind == "S":
        dset.attrs["_Encoding"] = "utf-8"
    else:
        dset.attrs["units"] = units
    dset.attrs["long_name"] = long_name
    dset.make_scale(name)
    return dset


def versions() -> str:
    """Versions of Python, the package and the libraries that shape the data, as JSON."""
    import numba
    import scipy

    import ehadata

    return json.dumps({
        "ehadata": ehadata.__version__, "python": platform.python_version(),
        "numpy": np.__version__, "scipy": scipy.__version__, "numba": numba.__version__,
        "h5py": h5py.__version__, "hdf5": h5py.version.hdf5_version,
    })
