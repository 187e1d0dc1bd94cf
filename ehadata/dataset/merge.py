"""Assemble the final dataset from published shards.

The file (``OUT.h5.tmp``, renamed by the generator once complete) is written in a fixed
order: root attributes, coordinate variables and dimensions, channel names, every signal (its
compressed chunks copied from the shards as they are, run by run, never decompressed), the
label columns; then it is flushed and fsynced, and only then are the root attributes
``metadata_sha256`` and ``complete = 1`` written (and the file fsynced again). The same shards
therefore always give the same bytes, whatever produced them and in which order.

``date_created`` is the earliest ``date_created`` of the shards (the UTC day the first of them
was simulated), or the day of ``$SOURCE_DATE_EPOCH`` when that is set.

A failed write (a full disk, an I/O error) drops every HDF5 object of the file while the file
is still open, then closes the file and re-raises: no h5py identifier outlives its file.

Memory: signals are streamed chunk by chunk; the label columns (about 2 kB a run, mostly the
scenario JSON) are gathered in memory and written once each.
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ehadata.dataset.integrity import write_digest
from ehadata.dataset.schema import (AUX_COORDINATES, FAULT_ATTRIBUTES, FAULT_DIM, FILE_ATTRIBUTES, LABELS,
                                    RUN_ATTRIBUTES, RUN_DIM, SOURCE_DATE_EPOCH, TIME_ATTRIBUTES, TIME_DIM,
                                    channel_dim, channel_names, create_label, create_signal, create_strings,
                                    creation_date, dataset_attributes, decode_strings, make_dimension,
                                    make_scale, open_file, set_attribute, set_text, spec_from_attr, text)
from ehadata.errors import DatasetError
from ehadata.result import SignalSpec


def temp_path(output: Path) -> Path:
    """Where the final file ``output`` is assembled before its rename."""
    return output.with_name(output.name + ".tmp")


def _header(paths: Sequence[Path]):
    """Signal specs and dtypes, time grid, versions, earliest date and fault slots of all shards."""
    specs: dict[str, tuple[SignalSpec, np.dtype, tuple]] | None = None
    time_s = versions = None
    dates = []
    n_slots = 1
    for path in paths:
        with open_file(path, "r") as f:
            here = {}
            for name, dset in f.items():  # each object opened once: an h5py lookup costs tens of us
                spec = dset.attrs.get("spec")
                if spec is not None:
                    here[name] = (spec_from_attr(spec), dset.dtype, dset.shape[2:])
            if specs is None:
                specs, time_s, versions = here, f["time"][()], text(f.attrs["versions"])
            if here != specs:
                raise DatasetError(f"{path.name} stores other signals than {paths[0].name}; "
                                   f"every run of a dataset must store the same signals")
            if not np.array_equal(f["time"][()], time_s):
                raise DatasetError(f"{path.name} has another time grid than {paths[0].name}")
            if text(f.attrs["versions"]) != versions:
                raise DatasetError(f"{path.name} was simulated with other library versions than "
                                   f"{paths[0].name}: {text(f.attrs['versions'])} vs {versions}")
            dates.append(text(f.attrs["date_created"]))
            n_slots = max(n_slots, f["fault_kind"].shape[1])
    return specs, time_s, versions, min(dates), n_slots


def merge_shards(paths: Sequence[Path], destination: Path, *, n_runs: int,
                 attributes: Mapping[str, object], on_shard: Callable[[int], None] | None = None) -> None:
    """Write a dataset file from the shards ``paths`` (in run order).

    Parameters
    ----------
    paths : sequence of Path
        Published shards that together hold runs ``0 .. n_runs - 1`` exactly once.
    destination : Path
        The file to write (replaced if it exists).
    n_runs : int
        Number of runs of the campaign.
    attributes : mapping
        The ehadata root attributes (:data:`~ehadata.dataset.schema.FILE_ATTRIBUTES` but the CF
        ones and ``versions``, which come from the shards).
    on_shard : callable, optional
        Called with the number of runs of each shard once it is merged (progress).

    Raises
    ------
    DatasetError
        Shards disagree on signals, time grid or versions, or the runs are not exactly
        ``0 .. n_runs - 1``.
    """
    if not paths:
        raise DatasetError("no shards to merge")
    specs, time_s, versions, shard_date, n_slots = _header(paths)
    date_created = creation_date() if SOURCE_DATE_EPOCH in os.environ else shard_date
    values = {**dict(attributes), **dataset_attributes(dict(attributes), versions, date_created),
              "versions": versions}
    destination.unlink(missing_ok=True)
    out = open_file(destination, "w")
    try:
        for key in FILE_ATTRIBUTES:
            set_attribute(out, key, values[key])
        _write_variables(out, paths, specs, time_s, n_runs, n_slots, on_shard)
        # everything on disk before the digest and the flag that says so
        out.flush()
        os.fsync(out.id.get_vfd_handle())
        write_digest(out)
        out.attrs["complete"] = np.int8(1)
    except BaseException as exc:
        # the traceback's frames hold h5py objects of the file: drop them while it is open
        traceback.clear_frames(exc.__traceback__)
        try:
            out.close()
        except Exception:  # the original error is the one to report
            pass
        del out
        raise
    out.close()
    with open(destination, "rb+") as fh:
        os.fsync(fh.fileno())


def _write_variables(out, paths, specs, time_s, n_runs: int, n_slots: int, on_shard) -> None:
    """Coordinates, dimensions, channel names, signals (copied from the shards), labels."""
    run = make_scale(out, RUN_DIM, np.arange(n_runs, dtype=np.int64), RUN_ATTRIBUTES)
    time = make_scale(out, TIME_DIM, time_s, TIME_ATTRIBUTES)
    fault = make_scale(out, FAULT_DIM, np.arange(n_slots, dtype=np.int32), FAULT_ATTRIBUTES)
    channel_dims = {}
    for name, (spec, _, _) in specs.items():
        if spec.channels:
            dim = make_dimension(out, channel_dim(name), len(spec.channels))
            names = create_strings(out, channel_names(name), np.array(spec.channels, dtype=object))
            set_text(names, "long_name", f"channels of {name}")
            names.dims[0].attach_scale(dim)
            channel_dims[name] = dim
    targets = {}
    for name, (spec, dtype, tail) in specs.items():
        coordinates = " ".join(AUX_COORDINATES + ((channel_names(name),) if tail else ()))
        dset = create_signal(out, spec, (n_runs, len(time_s)) + tail, dtype, coordinates=coordinates)
        dset.dims[0].attach_scale(run)
        dset.dims[1].attach_scale(time)
        if tail:
            dset.dims[2].attach_scale(channel_dims[name])
        targets[name] = dset
    labels = _copy_shards(paths, targets, n_runs, n_slots, on_shard)
    for c in LABELS:
        dset = create_label(out, c, labels[c.name])
        dset.dims[0].attach_scale(run)
        if c.per_fault:
            dset.dims[1].attach_scale(fault)


def _copy_shards(paths, targets, n_runs: int, n_slots: int, on_shard) -> dict[str, np.ndarray]:
    """Copy every shard's signal chunks into ``targets``; return the gathered label columns."""
    labels = {}
    for c in LABELS:
        shape = (n_runs, n_slots) if c.per_fault else (n_runs,)
        labels[c.name] = np.full(shape, c.fill, dtype=object if c.kind == "str" else np.dtype(c.kind))
    written = np.zeros(n_runs, dtype=np.int64)
    for path in paths:
        with open_file(path, "r") as f:
            runs = f["run"][()]
            if runs.min() < 0 or runs.max() >= n_runs:
                raise DatasetError(f"{path.name} holds runs outside 0..{n_runs - 1}")
            written[runs] += 1
            for name, dset in targets.items():
                src = f[name].id
                zeros = (0,) * (dset.ndim - 1)
                for k, r in enumerate(runs):
                    mask, chunk = src.read_direct_chunk((k,) + zeros)
                    dset.id.write_direct_chunk((int(r),) + zeros, chunk, mask)
            for c in LABELS:
                values = f[c.name][()]
                if c.kind == "str":
                    values = decode_strings(values)
                if c.per_fault:
                    labels[c.name][runs, : values.shape[1]] = values
                else:
                    labels[c.name][runs] = values
        if on_shard is not None:
            on_shard(len(runs))
    if not np.all(written == 1):
        bad = int(np.flatnonzero(written != 1)[0])
        raise DatasetError(f"run {bad} is in {int(written[bad])} shards; every run must be in exactly one")
    return labels
