"""The file as the tools of the field read it: netCDF4-python, xarray's two engines, netCDF-C's
``ncdump``, HDF5's ``h5dump``, each compared with h5py's view; and CF as cf_xarray and the CF
checker's rules judge it."""

from __future__ import annotations

import re
import shutil
import subprocess

import h5py
import numpy as np
import pytest

from ehadata.dataset.schema import AUX_COORDINATES, DIM_WITHOUT_VARIABLE, SCALE_ATTRIBUTES, signal_names

from .conftest import N_RUNS

#: Attributes the netCDF libraries keep for themselves or turn into structure.
NOT_NETCDF_ATTRIBUTES = SCALE_ATTRIBUTES + ("_Netcdf4Dimid", "_Netcdf4Coordinates", "_NCProperties")


def _value(v):
    """An attribute value in a comparable form (text as str, numbers as lists)."""
    if isinstance(v, bytes):
        return v.decode("utf-8")
    if isinstance(v, str):
        return v
    return np.asarray(v).tolist()


def h5py_view(path):
    """Every netCDF variable as h5py reads it: name -> (dimension names, values, attributes)."""
    out = {}
    with h5py.File(path, "r") as f:
        for name in f:
            d = f[name]
            if d.attrs.get("NAME", b"").startswith(DIM_WITHOUT_VARIABLE.encode()):
                continue  # a dimension, not a variable
            values = d.asstr()[()] if h5py.check_string_dtype(d.dtype) else d[()]
            dims = (name,) if d.is_scale else tuple(dim[0].name.lstrip("/") for dim in d.dims)
            attrs = {k: _value(d.attrs[k]) for k in d.attrs if k not in NOT_NETCDF_ATTRIBUTES}
            out[name] = (dims, np.asarray(values), attrs)
    return out


def assert_values_equal(got, want, name):
    got = np.asarray(got)
    assert got.shape == want.shape, name
    if want.dtype.kind == "O":
        assert [str(x) for x in got.ravel()] == [str(x) for x in want.ravel()], name
    else:
        assert got.dtype == want.dtype, name
        assert got.tobytes() == want.tobytes(), name  # bit for bit, NaNs included


def test_netcdf4_python_reads_every_variable_as_h5py_does(reference):
    netCDF4 = pytest.importorskip("netCDF4")
    view = h5py_view(reference)
    with netCDF4.Dataset(reference, "r") as nc:
        nc.set_auto_maskandscale(False)
        assert nc.data_model == "NETCDF4"
        assert nc.dimensions["run"].size == N_RUNS and nc.dimensions["fault_active_channel"].size == 6
        assert set(nc.variables) == set(view)
        for name, (dims, values, attrs) in view.items():
            var = nc.variables[name]
            assert var.dimensions == dims, name
            assert_values_equal(var[...], values, name)
            assert {k: _value(var.getncattr(k)) for k in var.ncattrs()} == attrs, name
        with h5py.File(reference, "r") as f:
            root = {k: _value(f.attrs[k]) for k in f.attrs}
        assert {k: _value(nc.getncattr(k)) for k in nc.ncattrs()} == root
        assert nc.variables["fault_class"].dtype is str  # netCDF-4 string, not char


@pytest.mark.parametrize("engine", ["netcdf4", "h5netcdf"])
def test_xarray_engines_read_every_variable_as_h5py_does(reference, engine):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("netCDF4" if engine == "netcdf4" else "h5netcdf")
    view = h5py_view(reference)
    with xr.open_dataset(reference, engine=engine) as ds:
        assert set(ds.variables) == set(view)
        for name, (dims, values, attrs) in view.items():
            var = ds[name].variable
            assert var.dims == dims, name
            assert_values_equal(var.values, values, name)
            coordinates = attrs.pop("coordinates", None)  # xarray moves it into the encoding
            assert {k: _value(v) for k, v in var.attrs.items()} == attrs, name
            assert ds[name].encoding.get("coordinates") == coordinates, name
        assert ds["time"].dtype == np.float64  # seconds, not decoded into datetimes
        signal = ds["measured_position_m"]
        assert signal.dims == ("run", "time") and set(AUX_COORDINATES) <= set(signal.coords)
        assert list(signal["fault_class"].values[:4]) == ["healthy"] * 3 + ["leakage"]
        channels = ds["fault_active"].assign_coords(channel=ds["fault_active_channel_name"]).swap_dims(
            fault_active_channel="channel")
        np.testing.assert_array_equal(channels.sel(channel="leakage").values, ds["fault_active"].values[..., 0])


def _run(argv):
    return subprocess.run(argv, capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(shutil.which("ncdump") is None, reason="ncdump (Debian netcdf-bin) not installed")
def test_ncdump_reads_header_and_every_variable(reference):
    header = _run(["ncdump", "-h", str(reference)])
    assert header.returncode == 0, header.stderr
    for line in ("run = 12 ;", "fault_active_channel = 6 ;", "string fault_class(run) ;",
                 "string fault_kind(run, fault) ;", "float measured_position_m(run, time) ;",
                 "byte fault_active(run, time, fault_active_channel) ;",
                 'time:units = "s" ;', 'time:axis = "T" ;', ':Conventions = "CF-1.10 ACDD-1.3" ;',
                 ':date_created = "2026-01-01" ;'):
        assert line in header.stdout, line
    assert "string :" not in header.stdout  # text attributes are char, not string
    everything = _run(["ncdump", str(reference)])
    assert everything.returncode == 0 and not everything.stderr, everything.stderr
    assert '"sensor_pressure"' in everything.stdout and '"leakage_and_velocity"' in everything.stdout


@pytest.mark.skipif(shutil.which("h5dump") is None, reason="h5dump (Debian hdf5-tools) not installed")
def test_h5dump_reads_header_and_strings(reference):
    header = _run(["h5dump", "-H", str(reference)])
    assert header.returncode == 0, header.stderr
    assert 'DATASET "measured_position_m"' in header.stdout and "H5T_IEEE_F32LE" in header.stdout
    block = header.stdout[header.stdout.index('DATASET "fault_class"'):]
    assert re.search(r"STRSIZE H5T_VARIABLE;\s+STRPAD H5T_STR_NULLTERM;\s+CSET H5T_CSET_UTF8;", block)
    data = _run(["h5dump", "-d", "/fault_active", "-d", "/scenario", "-d", "/fault_class", str(reference)])
    assert data.returncode == 0 and "h5dump error" not in data.stderr, data.stderr
    assert '"healthy"' in data.stdout


def test_cf_conventions_as_cf_xarray_and_the_cf_checker_judge(reference):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("cf_xarray")
    with xr.open_dataset(reference, engine="h5netcdf", decode_coords=False) as ds:
        # cf_xarray: one T axis, the time coordinate, every label an auxiliary coordinate of every signal
        assert ds.cf.axes == {"T": ["time"]} and ds.cf.coordinates == {"time": ["time"]}
        assert ds.cf.standard_names == {"time": ["time"]} and ds.cf["T"].name == "time"
        with h5py.File(reference, "r") as f:
            signals = signal_names(f)
        assert "fault_active" in signals and len(signals) > 10
        for name in signals:
            coordinates = ds.cf.get_associated_variable_names(name)["coordinates"]
            tail = ["fault_active_channel_name"] if name == "fault_active" else []
            assert coordinates == list(AUX_COORDINATES) + tail, name
            for coord in coordinates:  # CF 5: an auxiliary coordinate's dimensions are the variable's
                assert set(ds[coord].dims) <= set(ds[name].dims), (name, coord)
                if ds[coord].dtype.kind in "OU":  # CF 6.1: a string label has one dimension
                    assert ds[coord].ndim == 1, coord
        # CF 1.3 / 5: coordinate variables are numeric and strictly monotonic; no string variable
        # is named like its dimension
        for name in ds.dims:
            if name in ds.variables:
                values = ds[name].values
                assert values.dtype.kind in "if" and np.all(np.diff(values) > 0), name
        for name, var in ds.variables.items():
            if var.dtype.kind in "OU":
                assert var.dims != (name,), name
        # the CF checker's time rules: axis T is consistent with a unit of time, s is the canonical
        # unit of the standard name time, and calendar only goes with a reference time
        time = ds["time"].attrs
        assert time["axis"] == "T" and time["standard_name"] == "time" and time["units"] == "s"
        assert "calendar" not in time
        # CF 2.6.1 and ACDD-1.3's highly recommended and recommended attributes
        assert "CF-1.10" in ds.attrs["Conventions"].split() and "ACDD-1.3" in ds.attrs["Conventions"].split()
        for key in ("title", "summary", "source", "references", "license", "history", "date_created"):
            assert isinstance(ds.attrs[key], str) and ds.attrs[key].strip(), key
        assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", ds.attrs["date_created"])
