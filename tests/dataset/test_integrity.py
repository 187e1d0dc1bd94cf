"""Damage that HDF5's chunk checksums do not see: attributes, heap strings, a flipped ``complete``,
files of the older schema, and variables that read other files' bytes."""

from __future__ import annotations

import io
import json
import shutil
import struct

import h5py
import numpy as np
import pytest

import ehadata
from ehadata.campaign import campaign_from_text, plan_runs
from ehadata.dataset import validate_dataset
from ehadata.dataset.integrity import DIGEST_ATTRIBUTE, metadata_digests
from ehadata.dataset.schema import signal_names
from ehadata.dataset.shards import check_shard, publish_shard
from ehadata.dataset.tasks import make_tasks, run_task
from ehadata.dataset.validate import VERSION_1
from ehadata.errors import DatasetError
from ehadata.simulation import simulate

from .conftest import N_RUNS, TINY
from .test_cli import run_cli

N_TIME = 150


def flip_byte(path, needle: bytes, at: int = 0) -> None:
    """Flip one bit of the byte ``at`` of the only occurrence of ``needle`` in the file."""
    data = bytearray(path.read_bytes())
    where = data.find(needle)
    assert where >= 0 and data.find(needle, where + 1) < 0, f"{needle!r} is not in the file exactly once"
    data[where + at] ^= 0x01
    path.write_bytes(bytes(data))


def damaged_copy(reference, tmp_path, name="damaged.h5"):
    path = tmp_path / name
    shutil.copy(reference, path)
    return path


def assert_refused_everywhere(path, words, capsys):
    """validate exits 1 and open_dataset / info refuse, each in one line with ``words``."""
    problems = validate_dataset(path)
    assert problems and all(w in problems[0] for w in words), problems
    code, _, err = run_cli(["validate", path], capsys)
    assert code == 1 and all(w in err for w in words), err
    with pytest.raises(DatasetError) as raised:
        ehadata.open_dataset(path)
    assert all(w in str(raised.value) for w in words), raised.value
    code, _, err = run_cli(["info", path], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and all(w in err for w in words), err


def test_a_flipped_byte_in_units_is_found_and_names_the_variable(reference, tmp_path, capsys):
    # a variable's attributes live in its object header, which HDF5 checksums itself
    path = damaged_copy(reference, tmp_path)
    with h5py.File(reference, "r") as f:
        units = {name: f[name].attrs["units"] for name in signal_names(f)}
    data = reference.read_bytes()
    name = next(n for n, u in units.items() if len(u) > 2 and data.count(u) == 1)
    flip_byte(path, units[name])
    assert_refused_everywhere(path, ["damaged", f"variable {name!r}", "checksum"], capsys)


def test_a_changed_units_attribute_is_found_by_the_digest(reference, tmp_path, capsys):
    # rewritten through HDF5 (so its own checksums agree): only the metadata digest can tell
    path = damaged_copy(reference, tmp_path)
    with h5py.File(path, "r+") as f:
        f["load_pressure_pa"].attrs.modify("units", np.bytes_(b"bar"))
    assert_refused_everywhere(path, ["damaged", "attributes of variable 'load_pressure_pa'",
                                     "metadata_sha256 does not match"], capsys)


def test_a_flipped_byte_in_a_heap_string_is_found(reference, tmp_path, capsys):
    path = damaged_copy(reference, tmp_path)
    with ehadata.open_dataset(reference) as ds:
        scenario = ds.labels["scenario"][4].encode()
    flip_byte(path, scenario, at=len(scenario) // 2)
    with h5py.File(path, "r") as f:
        assert f["scenario"][4] != scenario  # the string changed, and HDF5 has no checksum to tell
    assert_refused_everywhere(path, ["damaged", "values of variable 'scenario'"], capsys)


def test_damaged_fixed_size_attributes_are_damage_not_a_foreign_file(reference, tmp_path, capsys):
    duration = damaged_copy(reference, tmp_path, "duration.h5")
    flip_byte(duration, struct.pack("<d", 0.3))  # in the root's attribute heap, checksummed by HDF5
    assert_refused_everywhere(duration, ["damaged: the root attributes cannot be read", "checksum"], capsys)

    rewritten = damaged_copy(reference, tmp_path, "rewritten.h5")
    with h5py.File(rewritten, "r+") as f:
        f.attrs.modify("duration_s", np.float64(0.31))
    assert_refused_everywhere(rewritten, ["damaged: the root attributes differ"], capsys)

    schema = damaged_copy(reference, tmp_path, "schema.h5")
    with h5py.File(schema, "r+") as f:
        f.attrs.modify("schema", np.bytes_(b"ehadata-datasdt"))
    assert_refused_everywhere(schema, ["damaged", "schema attribute is 'ehadata-datasdt'"], capsys)

    complete = damaged_copy(reference, tmp_path, "complete.h5")
    with h5py.File(complete, "r+") as f:
        f.attrs.modify("complete", np.int8(3))
    assert_refused_everywhere(complete, ["damaged", "complete attribute is 3"], capsys)

    digest = damaged_copy(reference, tmp_path, "digest.h5")
    with h5py.File(digest, "r+") as f:
        stored = f.attrs["metadata_sha256"]
        at = stored.index(b'"sha256":"') + 12
        f.attrs.modify("metadata_sha256", np.bytes_(stored[:at] + bytes([stored[at] ^ 0x01]) + stored[at + 1:]))
    assert_refused_everywhere(digest, ["damaged", "metadata_sha256", "its own checksum"], capsys)


def test_a_foreign_file_is_still_named_so(tmp_path, capsys):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f.attrs["schema"] = "something-else"
        f["x"] = np.arange(3)
    assert validate_dataset(path) == ["not an ehadata-dataset file (its schema attribute is 'something-else')"]


def write_version_1(path) -> None:
    """A dataset as the schema-version-1 writer left it: its root attributes and one label
    column of fixed-length strings, which netCDF-C cannot read."""
    with h5py.File(path, "w", libver=("earliest", "v110"), track_order=True) as f:
        for key, value in {"schema": "ehadata-dataset", "schema_version": np.int32(1),
                           "campaign_name": "tiny", "campaign_toml": TINY,
                           "campaign_sha256": campaign_from_text(TINY).fingerprint,
                           "n_runs": np.int64(2)}.items():
            f.attrs[key] = value
        run = f.create_dataset("run", data=np.arange(2, dtype=np.int64))
        run.make_scale("run")
        labels = f.create_dataset("fault_class", data=np.array([b"healthy", b"leakage"],
                                                               dtype=h5py.string_dtype("utf-8", 7)))
        labels.attrs["_Encoding"] = "utf-8"
        labels.dims[0].attach_scale(run)
        f.attrs["complete"] = np.int8(1)


def test_a_version_1_file_is_refused_with_how_to_regenerate_it(tmp_path, capsys):
    path = tmp_path / "v1.h5"
    write_version_1(path)
    assert validate_dataset(path) == [VERSION_1]
    assert "ehadata generate CAMPAIGN -o NEW.h5" in VERSION_1 and "campaign_toml" in VERSION_1
    assert_refused_everywhere(path, ["schema version 1", "regenerate"], capsys)


def _replace_with(path, name, make):
    """Replace variable ``name`` of the file by what ``make(f, name, shape, dtype)`` creates."""
    with h5py.File(path, "r+") as f:
        shape, dtype = f[name].shape, f[name].dtype
        del f[name]
        make(f, name, shape, dtype)


def test_external_storage_virtual_sources_and_links_are_refused(reference, tmp_path, capsys):
    raw = tmp_path / "elsewhere.bin"
    raw.write_bytes(np.full((N_RUNS, N_TIME), 7.0, dtype=np.float32).tobytes())
    other = tmp_path / "elsewhere.h5"
    with h5py.File(other, "w") as f:
        f["data"] = np.full((N_RUNS, N_TIME), 7.0, dtype=np.float32)

    def external(f, name, shape, dtype):
        f.create_dataset(name, shape=shape, dtype=dtype, external=[(str(raw), 0, h5py.h5f.UNLIMITED)])

    def virtual(f, name, shape, dtype):
        layout = h5py.VirtualLayout(shape=shape, dtype=dtype)
        layout[...] = h5py.VirtualSource(str(other), "data", shape=shape)
        f.create_virtual_dataset(name, layout)

    def link(f, name, shape, dtype):
        f[name] = h5py.ExternalLink(str(other), "/data")

    for make, words in ((external, "uses HDF5 external storage"), (virtual, "is an HDF5 virtual dataset"),
                        (link, "is an HDF5 ExternalLink")):
        path = damaged_copy(reference, tmp_path, f"{make.__name__}.h5")
        _replace_with(path, "valve_voltage_v", make)
        assert_refused_everywhere(path, ["refused", "'valve_voltage_v'", words], capsys)


def test_check_shard_verifies_the_digest_and_refuses_external_storage(tmp_path):
    campaign = campaign_from_text(TINY)
    task = make_tasks(campaign, plan_runs(campaign), simulate=simulate)[1]
    name, _, image = run_task(task)
    sound = publish_shard(tmp_path, name, image)
    assert check_shard(sound, fingerprint=campaign.fingerprint, runs=task.runs) == []

    flipped = tmp_path / "flipped.h5"
    shutil.copy(sound, flipped)
    with h5py.File(flipped, "r+") as f:
        f["measured_position_m"].attrs.modify("units", np.bytes_(b"k"))
    problems = check_shard(flipped, fingerprint=campaign.fingerprint, runs=task.runs)
    assert problems == ["flipped.h5: damaged: the attributes of variable 'measured_position_m' differ from "
                        "those written (metadata_sha256 does not match)"]

    external = tmp_path / "external.h5"
    shutil.copy(sound, external)
    raw = tmp_path / "raw.bin"
    raw.write_bytes(bytes(1 << 16))
    _replace_with(external, "valve_voltage_v", lambda f, n, shape, dtype: f.create_dataset(
        n, shape=shape, dtype=dtype, external=[(str(raw), 0, h5py.h5f.UNLIMITED)]))
    problems = check_shard(external, fingerprint=campaign.fingerprint, runs=task.runs)
    assert len(problems) == 1 and "'valve_voltage_v' uses HDF5 external storage" in problems[0]


def test_a_shards_digest_made_from_what_was_written_equals_the_one_read_back(tmp_path):
    campaign = campaign_from_text(TINY)
    for task in make_tasks(campaign, plan_runs(campaign), simulate=simulate):  # every label kind and fault count
        _, _, image = run_task(task)
        with h5py.File(io.BytesIO(image), "r") as f:
            stored = json.loads(f.attrs[DIGEST_ATTRIBUTE])["objects"]
            assert list(stored.items()) == list(metadata_digests(f).items())
