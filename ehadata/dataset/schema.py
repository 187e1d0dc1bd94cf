"""The dataset file format (schema version 2): names, types, dimensions, filters, attributes.

One HDF5 file per campaign that is also a netCDF-4 file: netCDF-C (``ncdump``, MATLAB's
``ncread``), netCDF4-python, xarray (``netcdf4`` and ``h5netcdf`` engines), h5py and HDF5 1.10
tools read it. Everything is a variable of the root group:

* coordinate variables ``run`` (int64 run index), ``time`` (float64, seconds since the start of
  the run) and ``fault`` (int32 slot of a run's fault list); the channel dimension
  ``<signal>_channel`` of a multi-channel signal has no coordinate variable (CF coordinates are
  numeric) and its names are the string variable ``<signal>_channel_name``;
* signals ``(run, time)`` or ``(run, time, <signal>_channel)`` in the campaign's float type
  (int8 for flags), chunked one run per chunk, gzip + shuffle + Fletcher-32;
* label columns ``(run,)`` and ``(run, fault)``: numeric ones chunked and filtered like the
  signals, string ones netCDF-4 ``string`` variables (HDF5 variable-length UTF-8, contiguous:
  HDF5 refuses Fletcher-32 on variable-length data, whose bytes live in the global heap);
* the per-run labels but ``scenario`` are CF auxiliary coordinates of every signal (its
  ``coordinates`` attribute).

Text attributes are fixed-length UTF-8 strings, which netCDF-C reads as ``char`` attributes
(the type CF recommends for its standard attributes); the root carries the CF-1.10 and ACDD-1.3
attributes (:func:`dataset_attributes`). There are no booleans; every numeric variable has
``units`` but the two magnitude labels, whose unit depends on the fault kind (``comment`` says
which). Files are written with ``libver = ("earliest", "v110")`` and creation order tracked, so
that the same operations always produce the same bytes. :mod:`ehadata.dataset.integrity`
checksums the metadata. :file:`datasets/README.md` documents the format for users; this module
is its single source in code.
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import asdict, dataclass

import h5py
import numpy as np

from ehadata.errors import ConfigError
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
#: The HDF5 dimension-scale name netCDF-C gives a dimension that has no coordinate variable
#: (followed by the dimension's length in 10 characters).
DIM_WITHOUT_VARIABLE = "This is a netCDF dimension but not a netCDF variable."

CONVENTIONS = "CF-1.10 ACDD-1.3"
REFERENCES = ("Phan Van Du, Development of Fault Diagnosis and Fault-Tolerant Tracking Control for an "
              "Electrohydraulic Actuator with Sensor and Actuator Fault, PhD thesis, School of Mechanical "
              "and Automotive Engineering, University of Ulsan, Korea, 2023 (supervisor Kyoung Kwan Ahn)")
LICENSE = "CC0-1.0"
#: Environment variable that fixes ``date_created`` (the reproducible-builds convention).
SOURCE_DATE_EPOCH = "SOURCE_DATE_EPOCH"

#: CF and ACDD root attributes, computed by :func:`dataset_attributes`.
CF_ATTRIBUTES = ("Conventions", "title", "summary", "source", "references", "license",
                 "date_created", "history")
#: Root attributes of a dataset, in writing order (``metadata_sha256`` and ``complete`` follow).
FILE_ATTRIBUTES = CF_ATTRIBUTES + (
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
        ``"str"`` (netCDF-4 string) or a numpy dtype name (``"float64"``, ``"int64"``, ...).
    units : str
        ``units`` attribute; empty for strings and for values whose unit depends on the row.
    description : str
        ``long_name`` attribute.
    comment : str
        ``comment`` attribute (the unit of each row, when ``units`` is empty).
    per_fault : bool
        Shaped ``(run, fault)`` rather than ``(run,)``.
    """

    name: str
    kind: str
    units: str
    description: str
    comment: str = ""
    per_fault: bool = False

    @property
    def fill(self):
        """Fill value of the column (for unwritten runs and empty fault slots)."""
        if self.kind == "str":
            return ""
        if self.name == "status":
            return STATUS_MISSING
        return np.nan if self.kind.startswith("float") else 0


_MAG = "in the SI unit of the fault kind: m^3/(s*Pa^0.5) leakage, 1 loe, V valve_bias, m, m/s or Pa sensor"

#: The label columns, in file order.
LABELS = (
    LabelColumn(name="fault_class", kind="str", units="", description="campaign class of the run"),
    LabelColumn(name="split", kind="str", units="", description="train, validation or test"),
    LabelColumn(name="component", kind="str", units="",
                description="faulty components: none, actuator, sensor or actuator+sensor"),
    LabelColumn(name="fault_kinds", kind="str", units="",
                description="kinds of the run's faults joined by '+', empty when healthy"),
    LabelColumn(name="n_faults", kind="int32", units="1", description="number of faults of the run"),
    LabelColumn(name="magnitude", kind="float64", units="", comment=_MAG,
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
    LabelColumn(name="fault_magnitude", kind="float64", units="", comment=_MAG, per_fault=True,
                description="steady magnitude of each fault"),
    LabelColumn(name="fault_alpha_per_s", kind="float64", units="1/s", per_fault=True,
                description="alpha of each leakage fault; NaN for other kinds"),
    LabelColumn(name="fault_onset_s", kind="float64", units="s", per_fault=True,
                description="onset of each fault"),
    LabelColumn(name="fault_end_s", kind="float64", units="s", per_fault=True,
                description="end of each fault; NaN when it persists"),
)
LABEL_NAMES = tuple(c.name for c in LABELS)
#: Per-run labels listed as CF auxiliary coordinates of every signal (the scenario JSON is the
#: run's recipe, not a coordinate).
AUX_COORDINATES = tuple(c.name for c in LABELS if not c.per_fault and c.name != "scenario")
#: Names that are not signals.
RESERVED = (RUN_DIM, TIME_DIM, FAULT_DIM) + LABEL_NAMES
#: HDF5 dimension-scale bookkeeping attributes (written by the dimension-scale API).
SCALE_ATTRIBUTES = ("CLASS", "NAME", "DIMENSION_LIST", "REFERENCE_LIST")


def channel_dim(signal: str) -> str:
    """Name of the channel dimension of a multi-channel signal."""
    return f"{signal}_channel"


def channel_names(signal: str) -> str:
    """Name of the string variable holding the channel names of a multi-channel signal."""
    return f"{signal}_channel_name"


def signal_names(f: h5py.File) -> list[str]:
    """The signals of an open dataset or shard, in file order."""
    channel_vars = {channel_names(n) for n in f}
    return [n for n in f if n not in RESERVED and n not in channel_vars and not f[n].is_scale]


def text(value) -> str:
    """An attribute or string element as ``str`` (h5py gives ``bytes`` for fixed-length strings)."""
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


def set_text(obj, name: str, value: str) -> None:
    """Write a text attribute as a fixed-length UTF-8 string (netCDF ``char``)."""
    encoded = value.encode("utf-8")
    obj.attrs.create(name, data=np.array(encoded, dtype=h5py.string_dtype("utf-8", max(1, len(encoded)))))


def set_attribute(obj, name: str, value) -> None:
    """Write an attribute: text as :func:`set_text`, anything else as h5py stores it."""
    if isinstance(value, str):
        set_text(obj, name, value)
    else:
        obj.attrs[name] = value


#: netCDF-4 ``string``: HDF5 variable-length UTF-8.
STRING = h5py.string_dtype("utf-8")


def decode_strings(array: np.ndarray) -> np.ndarray:
    """Stored strings (``bytes`` or ``str``) to an object array of ``str`` of the same shape."""
    return np.array([text(b) for b in np.asarray(array).ravel()],
                    dtype=object).reshape(np.shape(array))


def filters() -> dict:
    """Chunk filters of every numeric dataset: gzip with shuffle, and Fletcher-32 checksums."""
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


def create_signal(f: h5py.File, spec: SignalSpec, shape: tuple[int, ...], dtype: np.dtype, *,
                  coordinates: str = "") -> h5py.Dataset:
    """Create the dataset of one signal, one run per chunk, with its attributes."""
    fill = np.nan if np.issubdtype(dtype, np.floating) else 0
    dset = f.create_dataset(spec.name, shape=shape, dtype=dtype, chunks=(1,) + shape[1:],
                            fillvalue=fill, track_order=True, **filters())
    set_text(dset, "units", spec.unit)
    set_text(dset, "long_name", spec.description)
    set_text(dset, "group", spec.group)
    if coordinates:
        set_text(dset, "coordinates", coordinates)
    return dset


def spec_to_attr(spec: SignalSpec) -> str:
    """A signal spec as JSON (stored in shards)."""
    return json.dumps({**asdict(spec), "channels": list(spec.channels)})


def spec_from_attr(value) -> SignalSpec:
    """Inverse of :func:`spec_to_attr`."""
    d = json.loads(text(value))
    return SignalSpec(**{**d, "channels": tuple(d["channels"])})


def spec_from_dataset(dset: h5py.Dataset) -> SignalSpec:
    """The spec of a signal of a finished dataset, from its attributes and channel names."""
    name = dset.name.lstrip("/")
    channels = ()
    if dset.ndim == 3:
        channels = tuple(decode_strings(dset.file[channel_names(name)][()]))
    return SignalSpec(name=name, unit=text(dset.attrs["units"]), group=text(dset.attrs["group"]),
                      description=text(dset.attrs["long_name"]), channels=channels)


def create_strings(f: h5py.File, name: str, values: np.ndarray) -> h5py.Dataset:
    """A netCDF-4 string variable (contiguous: filters do not apply to variable-length data)."""
    return f.create_dataset(name, data=np.asarray(values, dtype=object), dtype=STRING, track_order=True)


def create_label(f: h5py.File, column: LabelColumn, values: np.ndarray) -> h5py.Dataset:
    """Write one label column of shape ``(run,)`` or ``(run, fault)`` with its attributes."""
    if column.kind == "str":
        dset = create_strings(f, column.name, values)
    else:
        values = np.asarray(values, dtype=column.kind)
        row_bytes = values.dtype.itemsize * (values.shape[1] if column.per_fault else 1)
        chunks = (min(values.shape[0], max(1, LABEL_CHUNK_BYTES // row_bytes)),) + values.shape[1:]
        dset = f.create_dataset(column.name, data=values, chunks=chunks, fillvalue=column.fill,
                                track_order=True, **filters())
        if column.units:
            set_text(dset, "units", column.units)
    set_text(dset, "long_name", column.description)
    if column.comment:
        set_text(dset, "comment", column.comment)
    if column.name == "status":
        dset.attrs["flag_values"] = np.array([0, 1], dtype=np.int8)
        set_text(dset, "flag_meanings", STATUS_MEANINGS)
    return dset


def make_scale(f: h5py.File, name: str, values: np.ndarray, attributes: dict[str, str]) -> h5py.Dataset:
    """Create a numeric coordinate variable (an HDF5 dimension scale) with text attributes."""
    dset = f.create_dataset(name, data=values, chunks=values.shape, track_order=True, **filters())
    for key, value in attributes.items():
        set_text(dset, key, value)
    dset.make_scale(name)
    return dset


def make_dimension(f: h5py.File, name: str, length: int) -> h5py.Dataset:
    """A dimension without coordinate variable, as netCDF-C writes one (no data stored)."""
    dset = f.create_dataset(name, shape=(length,), dtype=np.float32, track_order=True)
    dset.make_scale(f"{DIM_WITHOUT_VARIABLE}{length:10d}")
    return dset


#: Attributes of the coordinate variables.
RUN_ATTRIBUTES = {"units": "1", "long_name": "run index in the campaign"}
TIME_ATTRIBUTES = {"units": "s", "standard_name": "time", "axis": "T",
                   "long_name": "time since the start of the run"}
FAULT_ATTRIBUTES = {"units": "1", "long_name": "position in the run's fault list"}


def creation_date() -> str:
    """Today's UTC date, ``YYYY-MM-DD``, or that of ``$SOURCE_DATE_EPOCH`` when it is set.

    Raises
    ------
    ConfigError
        ``SOURCE_DATE_EPOCH`` is not a non-negative integer number of seconds.
    """
    epoch = os.environ.get(SOURCE_DATE_EPOCH)
    if epoch is None:
        return time.strftime("%Y-%m-%d", time.gmtime())
    if not epoch.isdigit() or len(epoch) > 11:
        raise ConfigError(f"{SOURCE_DATE_EPOCH} must be a whole number of seconds since 1970-01-01 "
                          f"(0 .. 99999999999); got {epoch!r}")
    return time.strftime("%Y-%m-%d", time.gmtime(int(epoch)))


def dataset_attributes(attributes: dict, versions_json: str, date_created: str) -> dict:
    """The CF and ACDD root attributes (:data:`CF_ATTRIBUTES`) of a dataset.

    Parameters
    ----------
    attributes : dict
        The ehadata root attributes (``campaign_name``, ``n_runs``, ``controller``, ...).
    versions_json : str
        The ``versions`` attribute of the shards (who simulated the runs).
    date_created : str
        ``YYYY-MM-DD``.
    """
    version = json.loads(versions_json)["ehadata"]
    name, controller = text(attributes["campaign_name"]), text(attributes["controller"])
    n_runs, duration_s = int(attributes["n_runs"]), float(attributes["duration_s"])
    interval_s = float(attributes["record_interval_s"])
    summary = (f"{n_runs} closed-loop simulations of a valve-controlled electro-hydraulic actuator under "
               f"the {controller} controller, {duration_s:g} s each recorded every {interval_s:g} s, with "
               f"labelled actuator faults (internal leakage, loss of effectiveness, valve bias) and sensor "
               f"bias faults for fault-diagnosis benchmarks: signals (run, time), per-run and per-fault "
               f"labels, train/validation/test splits.")
    description = text(attributes.get("description", ""))
    return {
        "Conventions": CONVENTIONS,
        "title": f"ehadata fault-diagnosis dataset {name}",
        "summary": f"{summary} {description}" if description else summary,
        "source": f"ehadata {version}: simulated valve-controlled electro-hydraulic actuator, "
                  f"controller {controller}",
        "references": REFERENCES,
        "license": LICENSE,
        "date_created": date_created,
        "history": f"{date_created} ehadata {version} generate: campaign {name} "
                   f"(campaign_sha256 {text(attributes['campaign_sha256'])})",
    }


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
