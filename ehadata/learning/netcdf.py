"""Exported windows as netCDF-4: the variables, the in-memory xarray form, the streaming writer.

The file (written with netCDF4-python, so that netCDF-C, MATLAB's ``ncread``, xarray's
``netcdf4`` and ``h5netcdf`` engines and h5py all read it) has the dimensions
``window`` (unlimited), ``channel``, ``sample`` and ``class``, and the variables

=====================  ==========================  =========  ======================================
variable               dimensions                  type       meaning
=====================  ==========================  =========  ======================================
``X``                  (window, channel, sample)   float32    the windows, in each channel's unit
``channel``            (channel,)                  string     channel names (coordinate)
``channel_units``      (channel,)                  string     unit of each channel
``channel_group``      (channel,)                  string     signal group of each channel
``sample``             (sample,)                   float64    time from the window's first sample [s]
``class_name``         (class,)                    string     ``class_name[label]`` is the class
``label``              (window,)                   int16      class index by the labelling rule
``run_class``          (window,)                   int16      class index of the window's run
``run``                (window,)                   int64      source run index (the group)
``split``              (window,)                   string     the run's split
``window_start_s``     (window,)                   float64    time of the first sample [s]
``window_end_s``       (window,)                   float64    time of the last sample [s]
``time_since_onset_s`` (window,)                   float64    end minus earliest onset [s]; NaN before
``fault_active``       (window,)                   int8       truth flag at the end (-1: not stored)
``active_fraction``    (window,)                   float32    fraction of samples with a fault on
``truth_*``            (window,)                   float32    stored true fault sizes at the end
=====================  ==========================  =========  ======================================

Strings are netCDF character arrays with ``_Encoding = "utf-8"`` (CF-1.x); ``label`` and
``run_class`` carry ``flag_values``/``flag_meanings``; ``X`` lists ``run split
window_start_s window_end_s`` as auxiliary coordinates. Root attributes name the source
file, its campaign and checksum, the window length, stride and labelling rule, and how
many windows were dropped at divergences. :mod:`ehadata.learning.windows` defines every label.

:func:`export_windows` writes the file run block by run block (memory stays bounded by a
block, whatever the number of runs) into ``OUT.tmp`` and renames it to ``OUT`` once
complete, so an interrupted export never leaves a file that looks finished.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ehadata.errors import ConfigError
from ehadata.learning.windows import WindowArrays, WindowLayout, WindowPlan, opened_dataset, plan_windows

#: Per-window variables: name -> (WindowArrays field, netCDF type, units, long_name).
PER_WINDOW = {
    "label": ("y", "i2", "1", "class of the window by the labelling rule (index into class_name)"),
    "run_class": ("run_class", "i2", "1", "class of the window's run (index into class_name)"),
    "run": ("groups", "i8", "1", "run index in the source dataset (the group of the window)"),
    "split": ("split", "S1", "", "split of the window's run"),
    "window_start_s": ("window_start_s", "f8", "s", "time of the window's first sample"),
    "window_end_s": ("window_end_s", "f8", "s", "time of the window's last sample"),
    "time_since_onset_s": ("time_since_onset_s", "f8", "s",
                           "window end minus the run's earliest fault onset; NaN before it and when healthy"),
    "fault_active": ("fault_active", "i1", "1",
                     "1 if a fault is active at the window's last sample (truth flag fault_active), "
                     "-1 when the source does not store it"),
    "active_fraction": ("active_fraction", "f4", "1", "fraction of the window's samples with a fault active"),
}
#: Auxiliary coordinates of ``X``.
AUX_COORDS = ("run", "split", "window_start_s", "window_end_s")
#: Target size of one chunk of ``X`` [bytes].
CHUNK_BYTES = 1 << 16


def _flag_attrs(layout: WindowLayout) -> dict:
    return {"flag_values": np.arange(len(layout.classes), dtype=np.int16),
            "flag_meanings": " ".join(layout.classes)}


def _label_rule_text(layout: WindowLayout) -> str:
    return {"first-alarm": "class from the run's earliest fault onset on (last sample at or after it)",
            "active": "class where the truth flag fault_active is on at the last sample",
            "class": "the run's class for every window"}[layout.spec.label]


def global_attrs(layout: WindowLayout, source: dict) -> dict:
    """Root attributes of an export (``source``: file name, campaign name, sha256, root seed)."""
    import ehadata

    spec = layout.spec
    return {
        "Conventions": "CF-1.8",
        "title": f"Labelled windows of the ehadata campaign {source.get('campaign_name', '')}".strip(),
        "source": f"ehadata {ehadata.__version__}",
        "history": source.get("history", "ehadata.learning.export_windows"),
        "source_file": source.get("source_file", ""),
        "campaign_name": source.get("campaign_name", ""),
        "campaign_sha256": source.get("campaign_sha256", ""),
        "record_interval_s": layout.record_interval_s,
        "window_length_s": spec.length_s, "window_stride_s": spec.stride_s, "window_first_start_s": spec.start_s,
        "label_rule": spec.label, "label_rule_meaning": _label_rule_text(layout),
        "divergence_rule": "windows whose last sample is at or after the run's divergence, or with a "
                           "non-finite sample, are dropped",
    }


def source_attrs(ds, history: str | None) -> dict:
    a = getattr(ds, "attrs", {})
    return {"source_file": Path(str(getattr(ds, "path", ""))).name, "campaign_name": str(a.get("campaign_name", "")),
            "campaign_sha256": str(a.get("campaign_sha256", "")),
            "history": history or "ehadata.learning.export_windows"}


def to_xarray(w: WindowArrays, source: dict | None = None):
    """The windows as an ``xarray.Dataset`` with the variables and attributes of the file."""
    import xarray as xr

    lay = w.layout
    data = {"X": (("window", "channel", "sample"), w.X,
                  {"long_name": "window samples, in the unit of each channel (channel_units)"})}
    for name, (attr, _, units, long_name) in PER_WINDOW.items():
        values = getattr(w, attr)
        attrs = {"long_name": long_name} if not units else {"units": units, "long_name": long_name}
        if name in ("label", "run_class"):
            attrs.update(_flag_attrs(lay))
        data[name] = (("window",), values, attrs)
    for name, unit in lay.truth:
        data[name] = (("window",), w.truth[name], {"units": unit, "long_name": f"{name} at the window's last sample"})
    coords = {
        "channel": ("channel", np.array([c.name for c in lay.channels], dtype=object)),
        "channel_units": ("channel", np.array([c.unit for c in lay.channels], dtype=object)),
        "channel_group": ("channel", np.array([c.group for c in lay.channels], dtype=object)),
        "sample": ("sample", lay.sample_offset_s, {"units": "s", "long_name": "time from the window's first sample"}),
        "class_name": ("class", np.array(lay.classes, dtype=object)),
    }
    attrs = {**global_attrs(lay, source or {}), "n_dropped_windows": w.n_dropped, "n_runs": w.n_runs}
    out = xr.Dataset(data, coords=coords, attrs=attrs)
    return out.set_coords(list(AUX_COORDS))


@dataclass(frozen=True, kw_only=True)
class ExportSummary:
    """What :func:`export_windows` wrote.

    Attributes
    ----------
    output : Path
    n_runs : int
        Runs read.
    n_windows : int
        Windows written.
    n_dropped : int
        Windows dropped at divergences.
    shape : tuple of int
        Shape of ``X``.
    elapsed_s : float
    """

    output: Path
    n_runs: int
    n_windows: int
    n_dropped: int
    shape: tuple
    elapsed_s: float


def _strlen(values) -> int:
    return max(1, max((len(str(v).encode("utf-8")) for v in values), default=1))


def _char_var(nc, name: str, dim: str, values, length: int | None = None):
    length = length or _strlen(values)
    strlen = f"{name}_strlen"
    nc.createDimension(strlen, length)
    var = nc.createVariable(name, "S1", (dim, strlen))
    var._Encoding = "utf-8"
    if values is not None:
        var[:] = np.array([str(v) for v in values], dtype=str)
    return var


class _Writer:
    """Creates the variables of an export and appends blocks of windows."""

    def __init__(self, nc, plan: WindowPlan, attrs: dict, compress: bool) -> None:
        lay = plan.layout
        C, W = len(lay.channels), lay.length
        self.nc = nc
        nc.setncatts(attrs)
        nc.createDimension("window", None)
        nc.createDimension("channel", C)
        nc.createDimension("sample", W)
        nc.createDimension("class", len(lay.classes))
        z = {"zlib": True, "complevel": 1, "shuffle": True} if compress else {}
        _char_var(nc, "channel", "channel", [c.name for c in lay.channels])
        _char_var(nc, "channel_units", "channel", [c.unit for c in lay.channels])
        _char_var(nc, "channel_group", "channel", [c.group for c in lay.channels])
        s = nc.createVariable("sample", "f8", ("sample",))
        s.setncatts({"units": "s", "long_name": "time from the window's first sample"})
        s[:] = lay.sample_offset_s
        _char_var(nc, "class_name", "class", lay.classes)
        cw = max(1, CHUNK_BYTES // (4 * C * W))
        x = nc.createVariable("X", "f4", ("window", "channel", "sample"), chunksizes=(cw, C, W), **z)
        x.setncatts({"long_name": "window samples, in the unit of each channel (channel_units)",
                     "coordinates": " ".join(AUX_COORDS)})
        self.vars = {"X": ("X", x)}
        splits = np.asarray(plan.dataset.labels["split"]).astype(str)
        for name, (attr, kind, units, long_name) in PER_WINDOW.items():
            if kind == "S1":
                v = _char_var(nc, name, "window", None, length=_strlen(set(splits.tolist())))
                v.setncatts({"long_name": long_name})
            else:
                v = nc.createVariable(name, kind, ("window",), chunksizes=(4096,), **z)
                v.setncatts({"units": units, "long_name": long_name})
            if name in ("label", "run_class"):
                v.setncatts(_flag_attrs(lay))
            self.vars[name] = (attr, v)
        for name, unit in lay.truth:
            v = nc.createVariable(name, "f4", ("window",), chunksizes=(4096,), **z)
            v.setncatts({"units": unit, "long_name": f"{name} at the window's last sample"})
            self.vars[name] = (name, v)
        self.n = 0

    def append(self, block: WindowArrays) -> None:
        n0, n1 = self.n, self.n + len(block)
        if n1 == n0:
            return
        for name, (attr, var) in self.vars.items():
            values = block.truth[attr] if name.startswith("truth_") else getattr(block, attr)
            if name == "split":
                values = np.array(values.tolist(), dtype=str)
            var[n0:n1] = values
        self.n = n1


def export_windows(dataset, output, *, overwrite: bool = False, runs_per_block: int = 32, compress: bool = True,
                   stream=None, history: str | None = None, **kwargs) -> ExportSummary:
    """Write the windows of a dataset into a netCDF-4 file, block by block.

    Parameters
    ----------
    dataset : ehadata.dataset.Dataset or path
    output : path
        The ``.nc`` file to write (refused if it exists, unless ``overwrite``).
    overwrite : bool, default False
    runs_per_block : int, default 32
        Runs read and written at a time (bounds the memory used).
    compress : bool, default True
        zlib level 1 with shuffle on the numeric variables.
    stream : file, optional
        Progress report (``sys.stderr`` by default; ``False`` for none).
    history : str, optional
        Text of the ``history`` attribute (the command line).
    **kwargs
        See :func:`ehadata.learning.plan_windows`.

    Returns
    -------
    ExportSummary
    """
    try:
        import netCDF4
    except ImportError:  # pragma: no cover - the xarray extra installs it
        raise ConfigError("exporting windows needs netCDF4: pip install 'ehadata[xarray]'") from None
    from ehadata.dataset.progress import Progress

    output = Path(output)
    if output.exists() and not overwrite:
        raise ConfigError(f"-o {output}: the file already exists; remove it or pass --overwrite")
    t0 = time.monotonic()
    ds, close = opened_dataset(dataset)
    temp = output.with_name(output.name + ".tmp")
    try:
        plan = plan_windows(ds, **kwargs)
        progress = None if stream is False else Progress(int(plan.runs.size), label="windows",
                                                         stream=stream or sys.stderr)
        n_dropped = 0
        temp.unlink(missing_ok=True)
        try:
            with netCDF4.Dataset(temp, "w", format="NETCDF4") as nc:
                writer = _Writer(nc, plan, global_attrs(plan.layout, source_attrs(ds, history)), compress)
                for block in plan.blocks(runs_per_block):
                    writer.append(block)
                    n_dropped += block.n_dropped
                    if progress is not None:
                        progress.update(min(runs_per_block, int(plan.runs.size) - progress.done))
                nc.n_dropped_windows = n_dropped
                nc.n_runs = int(plan.runs.size)
                n_windows = writer.n
            os.replace(temp, output)
        except BaseException:
            temp.unlink(missing_ok=True)
            raise
        finally:
            if progress is not None:
                progress.close()
    finally:
        if close:
            ds.close()
    lay = plan.layout
    return ExportSummary(output=output, n_runs=int(plan.runs.size), n_windows=n_windows, n_dropped=n_dropped,
                         shape=(n_windows, len(lay.channels), lay.length), elapsed_s=time.monotonic() - t0)


__all__ = ["AUX_COORDS", "ExportSummary", "PER_WINDOW", "export_windows", "global_attrs", "to_xarray"]
