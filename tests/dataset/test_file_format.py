"""The file as h5py sees it (layout, types, filters, attributes), the loader, and ``info``."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

import ehadata
from ehadata.campaign import campaign_from_text, plan_runs
from ehadata.dataset import dataset_info
from ehadata.dataset.schema import AUX_COORDINATES, CONVENTIONS, LABELS, REFERENCES, SCHEMA, SCHEMA_VERSION
from ehadata.faults import TRUTH_CHANNELS
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate

from .conftest import N_RUNS, TINY, make_campaign, quiet_generate

N_TIME = 150  # 0.3 s recorded every 2 ms


def _all_datasets(f):
    out = []
    f.visititems(lambda name, obj: out.append(obj) if isinstance(obj, h5py.Dataset) else None)
    return out


def _is_text_attribute(attr_id) -> bool:
    return attr_id.get_type().get_class() == h5py.h5t.STRING


def test_h5py_layout(reference):
    with h5py.File(reference, "r") as f:
        assert f.attrs["schema"] == SCHEMA.encode() and f.attrs["schema_version"] == SCHEMA_VERSION == 2
        assert f.attrs["complete"] == 1 and f.attrs["n_runs"] == N_RUNS
        assert f.attrs["campaign_toml"].decode() == TINY
        assert set(json.loads(f.attrs["versions"])) >= {"ehadata", "numpy", "numba", "h5py", "hdf5"}
        assert f.attrs["record_interval_s"] == 2e-3
        assert f.id.get_create_plist().get_version()[0] == 0  # superblock 0: "earliest" lower bound
        for dset in _all_datasets(f):
            name = dset.name
            assert dset.dtype.kind != "b", name  # no booleans
            if h5py.check_string_dtype(dset.dtype):  # netCDF-4 string: variable-length UTF-8
                info = h5py.check_string_dtype(dset.dtype)
                assert info.encoding == "utf-8" and info.length is None, name
                assert dset.chunks is None and dset.compression is None, name  # no filter applies
            elif not dset.attrs.get("NAME", b"").startswith(b"This is a netCDF dimension"):
                assert dset.compression == "gzip" and dset.shuffle and dset.fletcher32, name
                assert "units" in dset.attrs or "comment" in dset.attrs, name
            for key in dset.attrs:  # text attributes are fixed-length (netCDF char)
                attr = dset.attrs.get_id(key)
                assert not (_is_text_attribute(attr) and attr.get_type().is_variable_str()), (name, key)
        for key in f.attrs:
            attr = f.attrs.get_id(key)
            assert not (_is_text_attribute(attr) and attr.get_type().is_variable_str()), key
        pos = f["measured_position_m"]
        assert pos.shape == (N_RUNS, N_TIME) and pos.dtype == np.float32 and pos.chunks == (1, N_TIME)
        assert pos.attrs["units"] == b"m" and pos.attrs["group"] == b"measurement"
        assert pos.attrs["coordinates"].decode().split() == list(AUX_COORDINATES)
        assert [d.label or d[0].name for d in pos.dims] == ["/run", "/time"]
        active = f["fault_active"]
        assert active.shape == (N_RUNS, N_TIME, 6) and active.dtype == np.int8
        assert active.dims[2][0].name == "/fault_active_channel"
        assert active.attrs["coordinates"].decode().split()[-1] == "fault_active_channel_name"
        assert list(f["fault_active_channel_name"].asstr()[()]) == list(TRUTH_CHANNELS)
        np.testing.assert_allclose(f["time"][()], np.arange(N_TIME) * 2e-3, rtol=0, atol=1e-12)
        assert {k: f["time"].attrs[k].decode() for k in ("units", "standard_name", "axis")} == \
            {"units": "s", "standard_name": "time", "axis": "T"}
        assert f["fault_onset_s"].shape == (N_RUNS, 2)  # two fault slots (leakage + sensor)
        assert "units" not in f["magnitude"].attrs and b"leakage" in f["magnitude"].attrs["comment"]
        # groups: measurement and command always, reference, state, truth, diagnoser by default
        groups = {f[name].attrs["group"].decode() for name in f if "group" in f[name].attrs}
        assert groups == {"measurement", "command", "reference", "state", "truth", "diagnoser"}


def test_cf_and_acdd_root_attributes(reference):
    with h5py.File(reference, "r") as f:
        a = {k: f.attrs[k].decode() for k in ("Conventions", "title", "summary", "source", "references",
                                              "license", "date_created", "history")}
    assert a["Conventions"] == CONVENTIONS == "CF-1.10 ACDD-1.3"
    assert a["title"] == "ehadata fault-diagnosis dataset tiny"
    assert a["summary"].startswith("12 closed-loop simulations") and a["summary"].endswith("dataset tests")
    assert a["source"] == (f"ehadata {ehadata.__version__}: simulated valve-controlled electro-hydraulic "
                           f"actuator, controller ch4-proposed")
    assert a["references"] == REFERENCES and "University of Ulsan" in REFERENCES and "2023" in REFERENCES
    assert a["license"] == "CC0-1.0"
    assert a["date_created"] == "2026-01-01"  # SOURCE_DATE_EPOCH of the tests
    assert a["history"].startswith("2026-01-01 ehadata ") and campaign_from_text(TINY).fingerprint in a["history"]


def test_loader_labels_signals_and_rerun(reference):
    plans = plan_runs(campaign_from_text(TINY))
    with ehadata.open_dataset(reference) as ds:
        assert ds.n_runs == N_RUNS and ds.record_interval_s == 2e-3 and ds.campaign_toml == TINY
        assert ds.time_s.shape == (N_TIME,)
        assert set(c.name for c in LABELS) == set(ds.labels)
        assert list(ds.labels["fault_class"]) == [p.fault_class for p in plans]
        assert list(ds.labels["split"]) == [p.split for p in plans]
        assert list(ds.labels["seed"]) == [p.noise_seed for p in plans]
        assert list(ds.labels["component"]) == ["none"] * 3 + ["actuator"] * 4 + ["sensor"] * 3 \
            + ["actuator+sensor"] * 2
        assert np.isnan(ds.labels["onset_s"][:3]).all() and np.isfinite(ds.labels["onset_s"][3:]).all()
        assert list(ds.labels["alpha_per_s"][3:7]) == [1.0, 1000.0, 1.0, 1000.0]
        assert ds.labels["end_s"][10] == 0.25 and np.isnan(ds.labels["end_s"][3])
        assert list(ds.labels["status"]) == [0] * N_RUNS
        assert ds.specs["load_pressure_pa"].unit == "Pa"
        runs = [7, 2, 7]
        picked = ds.signal("measured_position_m", runs)
        everything = ds.signal("measured_position_m")
        np.testing.assert_array_equal(picked, everything[runs])
        np.testing.assert_array_equal(ds["measured_position_m"][runs, :10], everything[runs, :10])
        assert ds.select(fault_class="leakage", split="train").tolist() == \
            [p.index for p in plans if p.fault_class == "leakage" and p.split == "train"]
        # a stored run re-simulates to the stored signals (float32 of the float64 result)
        again = simulate([ds.scenario(5)], record_interval_s=ds.record_interval_s,
                         groups=["measurement"])
        np.testing.assert_array_equal(again["measured_position_m"][0].astype(np.float32), everything[5])
        batch = ds.result([5, 6])
        assert batch.signals["fault_active"].shape == (2, N_TIME, 6)
        with pytest.raises(KeyError, match="no signal 'nope'; stored: position_m"):
            ds.signal("nope")


def test_float64_controller_rate_and_internal_group(tmp_path):
    campaign = make_campaign(dtype='"float64"', record_interval_s='"controller"',
                             groups='["internal"]')
    out = tmp_path / "f64.h5"
    quiet_generate(campaign, out)
    with ehadata.open_dataset(out) as ds:
        sample_time_s = scenario_from_dict({"duration_s": 0.3, "controller": "ch4-proposed"}).sample_time_s
        assert ds.record_interval_s == sample_time_s and ds.time_s.shape == (1500,)
        groups = {s.group for s in ds.specs.values()}
        assert groups == {"measurement", "command", "internal"}
        assert ds.signal("measured_position_m").dtype == np.float64
        # float64 storage is the simulator's output, bit for bit
        ref = simulate([ds.scenario(0)], groups=["measurement"])
        np.testing.assert_array_equal(ref["measured_position_m"], ds.signal("measured_position_m", [0]))


def test_info_reports_classes_splits_and_signals(reference):
    info = dataset_info(reference)
    assert info.n_runs == N_RUNS and info.n_samples == N_TIME
    assert info.classes == ("healthy", "leakage", "sensor_position", "leakage_and_velocity")
    assert sum(info.counts.values()) == N_RUNS and info.status == {"ok": N_RUNS, "diverged": 0}
    text = info.format()
    assert "leakage_and_velocity" in text and "measured_position_m" in text and "root seed 99" in text
    assert "schema version 2, CF-1.10 ACDD-1.3, created 2026-01-01" in text
