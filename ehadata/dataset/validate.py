"""Check a dataset file: storage, schema, completeness, metadata digest, labels, statuses, checksums.

:func:`validate_dataset` returns the list of problems found (empty when the file is sound).
:func:`header_problems` is its first part, which :func:`ehadata.open_dataset` runs too: a file
that reads another file's bytes is refused before anything is read, then the schema, its
version, ``complete = 1`` and the metadata digest (:mod:`ehadata.dataset.integrity`) are
checked. A file of schema version 1 (fixed-length strings, ``onset_s`` of the first fault) is
not read: the message says how to regenerate it. Then every chunk of every variable is read,
so that HDF5 verifies each Fletcher-32 checksum, and the runs are compared with the campaign
stored in the file: the run count of every class and split, and every run's seed. A path that
does not exist yet but whose generation was interrupted (``OUT.h5.parts`` or ``OUT.h5.tmp``
beside it) is reported as incomplete.
"""

from __future__ import annotations

import hashlib
from collections import Counter
from pathlib import Path

import numpy as np

from ehadata.campaign import SPLIT_NAMES, campaign_from_text, noise_seed
from ehadata.dataset.chunks import fletcher32
from ehadata.dataset.integrity import DIGEST_ATTRIBUTE, metadata_problems, storage_problems
from ehadata.dataset.schema import (CONVENTIONS, FAULT_DIM, FILE_ATTRIBUTES, LABELS, RUN_DIM, SCHEMA,
                                    SCHEMA_VERSION, STATUS_MISSING, TIME_DIM, channel_dim, channel_names,
                                    decode_strings, open_file, signal_names, text)
from ehadata.errors import ConfigError, DatasetError
from ehadata.result import SIGNAL_GROUPS

#: Stop listing problems after this many.
MAX_PROBLEMS = 20
#: What h5py raises when a file's metadata is damaged.
DAMAGE = (OSError, KeyError, ValueError, RuntimeError, TypeError)
#: Root attributes that only ehadata writes: a file with some of them but a wrong ``schema`` is damaged.
MARKERS = ("schema", "schema_version", "campaign_sha256", "campaign_toml", DIGEST_ATTRIBUTE)
VERSION_1 = ("schema version 1, an earlier ehadata format (fixed-length strings, which netCDF-C cannot "
             "read; onset_s of the first fault) that this ehadata does not read: regenerate it from its "
             "campaign (the root attribute campaign_toml) with: ehadata generate CAMPAIGN -o NEW.h5")


def _dims(dset) -> list[str]:
    names = []
    for dim in dset.dims:
        scales = list(dim.values())
        names.append(scales[0].name.lstrip("/") if scales else "")
    return names


def _interrupted(path: Path) -> list[str]:
    leftovers = [p for p in (path.with_name(path.name + ".parts"), path.with_name(path.name + ".tmp"))
                 if p.exists()]
    if not leftovers:
        raise DatasetError(f"{path} does not exist")
    return [f"incomplete: {path} was not finished ({', '.join(p.name for p in leftovers)} left by an "
            f"interrupted generation); finish it with: ehadata generate CAMPAIGN -o {path} --resume"]


def _check_attributes(f, problems: list[str]) -> None:
    attrs = f.attrs
    for key in FILE_ATTRIBUTES:
        if key not in attrs:
            problems.append(f"root attribute {key!r} is missing")
    if "Conventions" in attrs and text(attrs["Conventions"]) != CONVENTIONS:
        problems.append(f"Conventions must be {CONVENTIONS!r}; got {text(attrs['Conventions'])!r}")
    if "campaign_toml" in attrs and "campaign_sha256" in attrs:
        digest = hashlib.sha256(text(attrs["campaign_toml"]).encode("utf-8")).hexdigest()
        if digest != text(attrs["campaign_sha256"]):
            problems.append("campaign_sha256 does not match campaign_toml")


def _check_campaign(f, n: int, labels: dict, problems: list[str]) -> None:
    """Class and split counts and seeds against the campaign stored in the file."""
    try:
        campaign = campaign_from_text(text(f.attrs["campaign_toml"]), source="campaign_toml")
    except ConfigError as exc:
        problems.append(f"campaign_toml is not a valid campaign: {exc}")
        return
    if campaign.n_runs != n:
        problems.append(f"the campaign has {campaign.n_runs} runs; the file has {n}")
        return
    expected = {c.name: c.runs for c in campaign.classes}
    found = Counter(labels["fault_class"])
    for name in sorted(set(expected) | set(found)):
        if expected.get(name, 0) != found.get(name, 0):
            problems.append(f"class {name!r} has {found.get(name, 0)} runs; the campaign has "
                            f"{expected.get(name, 0)}")
    odd = sorted(set(labels["split"]) - set(SPLIT_NAMES))
    if odd:
        problems.append(f"split values must be {', '.join(SPLIT_NAMES)}; found {', '.join(odd)}")
    seeds = labels["seed"]
    for i in range(n):
        if int(seeds[i]) != noise_seed(campaign.root_seed, i):
            problems.append(f"run {i}: seed {int(seeds[i])} is not the campaign's seed of that run")
            break


def _check_signals(f, n: int, n_time: int, problems: list[str]) -> None:
    for name in signal_names(f):
        dset = f[name]
        where = f"signal {name}"
        if dset.ndim not in (2, 3) or dset.shape[:2] != (n, n_time):
            problems.append(f"{where}: shape {dset.shape} is not (run = {n}, time = {n_time}[, channel])")
            continue
        wanted = [RUN_DIM, TIME_DIM] + ([channel_dim(name)] if dset.ndim == 3 else [])
        if _dims(dset) != wanted:
            problems.append(f"{where}: dimensions {_dims(dset)} are not {wanted}")
        if dset.ndim == 3 and (channel_names(name) not in f or f[channel_names(name)].shape != dset.shape[2:]):
            problems.append(f"{where}: no {channel_names(name)} variable naming its {dset.shape[2]} channels")
        if "units" not in dset.attrs:
            problems.append(f"{where}: no units attribute")
        if text(dset.attrs.get("group", "")) not in SIGNAL_GROUPS:
            problems.append(f"{where}: group attribute must be one of {', '.join(SIGNAL_GROUPS)}")
        if dset.chunks != (1,) + dset.shape[1:]:
            problems.append(f"{where}: chunks {dset.chunks} are not one run each")
        elif dset.id.get_num_chunks() != n:
            problems.append(f"{where}: {dset.id.get_num_chunks()} of {n} runs are stored")


def _read_everything(f, problems: list[str], decode: bool) -> None:
    """Read every chunk of every variable; HDF5 raises on a wrong Fletcher-32 checksum. Unless ``decode``,
    the signals' chunks are not decoded but their checksums verified on the stored bytes
    (:func:`_stored_checksum_problem`)."""
    signals = set() if decode else set(signal_names(f))
    for name in f:
        dset = f[name]
        if name in signals and dset.fletcher32 and dset.chunks == (1,) + dset.shape[1:]:
            problem = _stored_checksum_problem(dset)
            if problem:
                problems.append(f"{name}: {problem}")
        else:
            rows = dset.chunks[0] if dset.chunks else dset.shape[0]
            for start in range(0, dset.shape[0], rows):
                try:
                    dset[start:start + rows]
                except OSError as exc:
                    problems.append(f"{name}: rows {start}..{start + rows - 1} cannot be read "
                                    f"(checksum or damage: {str(exc).splitlines()[0]})")
                    break
        if len(problems) >= MAX_PROBLEMS:
            return


def _stored_checksum_problem(dset) -> str | None:
    """Why a one-run-per-chunk dataset's stored chunks do not match their Fletcher-32 (None if all do).

    Each chunk is read as stored (``read_direct_chunk``: no inflation, no unshuffling) and the
    checksum of its body compared with its last four bytes, as HDF5's filter does on reading
    (summed by numpy: a check loads no compiled code).
    """
    zeros = (0,) * (dset.ndim - 1)
    for run in range(dset.shape[0]):
        try:
            _, chunk = dset.id.read_direct_chunk((run,) + zeros)
        except (OSError, ValueError) as exc:
            return f"the chunk of run {run} cannot be read ({str(exc).splitlines()[0]})"
        body = memoryview(chunk)[:-4]
        if len(chunk) < 4 or fletcher32(body, compiled=False) != int.from_bytes(chunk[-4:], "little"):
            return f"the chunk of run {run} does not match its Fletcher-32 checksum"
    return None


def validate_dataset(path: str | Path, *, decode: bool = True) -> list[str]:
    """The problems of the dataset at ``path``; an empty list means it is complete and sound.

    Parameters
    ----------
    path : str or Path
        The file.
    decode : bool
        Read every chunk through HDF5's filters (inflating and unshuffling it, which verifies
        its Fletcher-32). If False, the signals' chunks are only checked against their stored
        Fletcher-32 (what HDF5 verifies on reading, for a sixth of the CPU time); the generator
        checks its freshly merged file so, whose chunks are the shards' unchanged.

    Raises
    ------
    DatasetError
        ``path`` does not exist and no interrupted generation is there either.
    """
    path = Path(path)
    if not path.exists():
        return _interrupted(path)
    try:
        f = open_file(path, "r")
    except OSError as exc:
        return [f"not a readable HDF5 file ({str(exc).splitlines()[0]})"]
    try:
        with f:
            return _validate_file(f, decode)[:MAX_PROBLEMS]
    except DAMAGE as exc:  # h5py raises these on damaged metadata (a file cut by a kill)
        return [f"damaged: the file cannot be read ({_first_line(exc)}); it may be a killed generation's"]


def _first_line(exc: BaseException) -> str:
    return str(exc).strip("'\"").splitlines()[0] if str(exc) else type(exc).__name__


def _plain(value):
    return value.item() if isinstance(value, np.generic) else value


def _read_attribute(f, key: str):
    try:
        return f.attrs[key]
    except DAMAGE as exc:
        raise DatasetError(f"damaged: the root attribute {key!r} cannot be read ({_first_line(exc)})") from None


def header_problems(f) -> list[str]:
    """Why an open file is not a finished, undamaged dataset of this schema version (empty if it is).

    Checked in this order, the first failing check being the only problem returned: storage
    outside the file, schema, schema version, ``complete = 1``, metadata digest (which may
    name several damaged variables).
    """
    foreign = storage_problems(f)
    if foreign:
        return foreign
    try:
        names = set(f.attrs.keys())
    except DAMAGE as exc:  # HDF5's checksum of the attribute storage failed
        return [f"damaged: the root attributes cannot be read ({_first_line(exc)})"]
    try:
        schema = text(_read_attribute(f, "schema")) if "schema" in names else None
        if schema != SCHEMA:
            if len(names & set(MARKERS)) >= 2:
                return [f"damaged: the schema attribute is {schema!r}, not {SCHEMA!r}, in a file with "
                        f"{SCHEMA}'s attributes"]
            return [f"not an {SCHEMA} file (its schema attribute is {schema!r})"]
        version = _read_attribute(f, "schema_version") if "schema_version" in names else None
        if version == 1:
            return [VERSION_1]
        if version != SCHEMA_VERSION:
            return [f"schema_version must be {SCHEMA_VERSION}; got {_plain(version)!r} (a newer ehadata "
                    f"wrote the file, or it is damaged)"]
        if "complete" not in names:
            return ["incomplete: the file has no complete = 1 attribute (it was not finished)"]
        complete = _read_attribute(f, "complete")
        if complete != 1:
            return [f"damaged: the complete attribute is {_plain(complete)!r}; a finished file has complete = 1"]
    except DatasetError as exc:
        return [str(exc)]
    return metadata_problems(f)


def _validate_file(f, decode: bool) -> list[str]:
    """The problems of an open file (the body of :func:`validate_dataset`)."""
    problems = header_problems(f)
    if problems:
        return problems
    _check_attributes(f, problems)
    for dim in (RUN_DIM, TIME_DIM, FAULT_DIM):
        if dim not in f or not f[dim].is_scale:
            problems.append(f"dimension {dim!r} is missing")
    if problems:
        return problems
    n, n_time = f[RUN_DIM].shape[0], f[TIME_DIM].shape[0]
    if not np.array_equal(f[RUN_DIM][()], np.arange(n)):
        problems.append(f"run must be 0..{n - 1}")
    if f.attrs["n_runs"] != n:
        problems.append(f"n_runs is {f.attrs['n_runs']} but the run dimension has {n} entries")
    labels = {}
    for c in LABELS:
        if c.name not in f:
            problems.append(f"label {c.name!r} is missing")
            continue
        dset = f[c.name]
        wanted = [RUN_DIM, FAULT_DIM] if c.per_fault else [RUN_DIM]
        if _dims(dset) != wanted:
            problems.append(f"label {c.name}: dimensions {_dims(dset)} are not {wanted}")
        values = dset[()]
        labels[c.name] = decode_strings(values) if c.kind == "str" else values
    if "status" in labels:
        status = labels["status"]
        missing = np.flatnonzero(status == STATUS_MISSING)
        if missing.size:
            problems.append(f"incomplete: {missing.size} of {n} runs were not written "
                            f"(first: run {int(missing[0])})")
        odd = np.flatnonzero((status != 0) & (status != 1) & (status != STATUS_MISSING))
        if odd.size:
            problems.append(f"status must be 0 (ok) or 1 (diverged); run {int(odd[0])} has "
                            f"{int(status[odd[0]])}")
    if len(labels) == len(LABELS):
        _check_campaign(f, n, labels, problems)
    _check_signals(f, n, n_time, problems)
    _read_everything(f, problems, decode)
    return problems
