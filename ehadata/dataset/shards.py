"""Shards: the runs of one task in a small HDF5 file, published atomically.

A generation writes ``OUT.h5.parts/shard-<first>-<last>.h5`` per task. A shard is built in
memory (HDF5 core driver) where the task ran and published by the worker itself when it runs on
the coordinator's machine, or sent back to the coordinator, which publishes it, when it does not
(a Dask worker needs no shared file system): write to a temporary name, flush, fsync,
``os.replace``, fsync the directory. A shard therefore exists completely or not at all, and a killed
generator never damages a published one.

A shard holds the ``run`` indices, the ``time`` grid, every stored signal (same dtype,
chunking and filters as the final file, so that merging copies compressed chunks as they
are; the chunks are encoded by :mod:`ehadata.dataset.chunks`), the label columns (strings as
netCDF-4 strings), and the attributes ``schema``,
``schema_version``, ``kind = "shard"``, ``campaign_sha256``, ``versions``, ``date_created``
(the UTC day it was simulated, see :func:`~ehadata.dataset.schema.creation_date`) and, last,
``metadata_sha256`` and ``complete = 1`` (:mod:`ehadata.dataset.integrity`).
"""

from __future__ import annotations

import os
from collections.abc import Collection, Sequence
from pathlib import Path

import numpy as np

from ehadata.campaign import RunPlan
from ehadata.dataset.chunks import write_signal
from ehadata.dataset.integrity import ROOT, metadata_problems, storage_problems, write_digest, written_digest
from ehadata.dataset.labels import run_labels
from ehadata.dataset.schema import (LABELS, RESERVED, SCHEMA, SCHEMA_VERSION, create_signal, create_strings,
                                    creation_date, filters, open_file, set_attribute, set_text, signal_dtype,
                                    spec_to_attr,
                                    text, versions)
from ehadata.errors import DatasetError
from ehadata.result import SimulationResult

SHARD_KIND = "shard"
TEMP_PREFIX = ".tmp-"


def shard_name(runs: Sequence[int]) -> str:
    """File name of the shard holding ``runs`` (named by its first and last run)."""
    return f"shard-{runs[0]:08d}-{runs[-1]:08d}.h5"


def build_shard(result: SimulationResult, plans: Sequence[RunPlan], *, fingerprint: str,
                dtype: str, groups: Collection[str]) -> bytes:
    """Encode a batch of simulated runs as a shard file image.

    Parameters
    ----------
    result : SimulationResult
        The simulation of ``plans``, in the same order.
    plans : sequence of RunPlan
        The runs.
    fingerprint : str
        The campaign fingerprint (:attr:`ehadata.campaign.Campaign.fingerprint`).
    dtype : str
        Storage type of float signals (``"float32"`` or ``"float64"``).
    groups : collection of str
        Signal groups to store.

    Returns
    -------
    bytes
        The HDF5 file image.

    Raises
    ------
    DatasetError
        A signal name clashes with a label or dimension name.
    """
    f = open_file(f"shard-{plans[0].index}", "w", driver="core", backing_store=False)
    try:
        root = {"schema": SCHEMA, "schema_version": np.int32(SCHEMA_VERSION), "kind": SHARD_KIND,
                "campaign_sha256": fingerprint, "versions": versions(), "date_created": creation_date()}
        for key, value in root.items():
            set_attribute(f, key, value)
        # the metadata digest, made from what is written here (equal to reading it back)
        objects = {ROOT: written_digest({k: _as_written(v) for k, v in root.items()})}
        for name, values in (("run", np.array([p.index for p in plans], dtype=np.int64)),
                             ("time", np.asarray(result.time_s, dtype=np.float64))):
            f.create_dataset(name, data=values)
            objects[name] = written_digest({}, dtype=values.dtype, shape=values.shape, values=values)
        for name, spec in result.specs.items():
            if spec.group not in groups:
                continue
            if name in RESERVED:
                raise DatasetError(f"signal {name!r} has the name of a label or dimension; "
                                   f"reserved: {', '.join(RESERVED)}")
            data = np.asarray(result.signals[name])
            stored = signal_dtype(data, dtype)
            dset = create_signal(f, spec, data.shape, stored)
            write_signal(dset, data)
            spec_text = spec_to_attr(spec)
            set_text(dset, "spec", spec_text)
            # the attributes of create_signal, and the spec
            attributes = {"units": spec.unit, "long_name": spec.description, "group": spec.group,
                          "spec": spec_text}
            objects[name] = written_digest({k: _as_written(v) for k, v in attributes.items()}, dtype=stored,
                                           shape=data.shape)
        labels = run_labels(plans, result)
        for column in LABELS:
            values = labels[column.name]
            if column.kind == "str":
                dset = create_strings(f, column.name, values)
            else:
                dset = f.create_dataset(column.name, data=values, chunks=values.shape, **filters())
            objects[column.name] = written_digest({}, dtype=dset.dtype, shape=values.shape, values=values)
        write_digest(f, objects)
        f.attrs["complete"] = np.int8(1)
        f.flush()
        return f.id.get_file_image()
    finally:
        f.close()


def _as_written(value):
    """An attribute value as :func:`~ehadata.dataset.schema.set_attribute` stores it (text as UTF-8 bytes)."""
    return value.encode("utf-8") if isinstance(value, str) else value


def publish_shard(directory: Path, name: str, image: bytes) -> Path:
    """Write a shard image atomically as ``directory/name``; return its path."""
    final = directory / name
    temp = directory / f"{TEMP_PREFIX}{name}"
    with open(temp, "wb") as fh:
        fh.write(image)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(temp, final)
    fsync_directory(directory)
    return final


def fsync_directory(directory: Path) -> None:
    """Make the directory entries (renames) of ``directory`` durable."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def check_shard(path: Path, *, fingerprint: str, runs: Sequence[int]) -> list[str]:
    """Problems of a published shard (empty if it is sound and holds ``runs`` of this campaign).

    Links and storage outside the file are refused before anything is read; then the metadata
    digest is verified and every dataset read in full, which verifies the Fletcher-32 checksums.
    """
    try:
        f = open_file(path, "r")
    except OSError as exc:
        return [f"{path.name}: not a readable HDF5 file ({exc})"]
    with f:
        try:
            return [f"{path.name}: {p}" for p in _shard_problems(f, fingerprint, runs)]
        except (OSError, KeyError, ValueError, RuntimeError, TypeError) as exc:
            return [f"{path.name}: damaged ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"]


def _shard_problems(f, fingerprint: str, runs: Sequence[int]) -> list[str]:
    foreign = storage_problems(f)
    if foreign:
        return foreign
    attrs = f.attrs
    if text(attrs.get("schema", "")) != SCHEMA or text(attrs.get("kind", "")) != SHARD_KIND:
        return [f"not an {SCHEMA} shard"]
    if attrs.get("schema_version") != SCHEMA_VERSION:
        return [f"of schema version {attrs.get('schema_version')!r}, not {SCHEMA_VERSION}"]
    if text(attrs.get("campaign_sha256", "")) != fingerprint:
        return ["belongs to another campaign (campaign_sha256 differs)"]
    if attrs.get("complete") != 1:
        return ["incomplete (no complete = 1 attribute)"]
    damage = metadata_problems(f)
    if damage:
        return damage
    if "run" not in f or list(f["run"][()]) != list(runs):
        return [f"holds other runs than {runs[0]}..{runs[-1]}"]
    for name in f:
        try:
            f[name][()]
        except OSError as exc:
            return [f"dataset {name!r} cannot be read ({exc})"]
    return []


__all__ = ["build_shard", "publish_shard", "check_shard", "shard_name"]
