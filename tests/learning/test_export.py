"""The exported netCDF-4 file, the CLI and the map-style dataset over it."""

import multiprocessing
import pickle

import numpy as np
import pytest

import ehadata
from ehadata.cli import main
from ehadata.learning import WindowDataset, WindowPlan, export_windows, window_arrays, windows

xr = pytest.importorskip("xarray")
pytest.importorskip("netCDF4")

KW = {"length_s": 0.05, "stride_s": 0.025}


@pytest.fixture(scope="module")
def exported(tiny_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "w.nc"
    assert main(["windows", str(tiny_file), "-o", str(out), "--length-s", "0.05", "--stride-s", "0.025"]) == 0
    return out


def test_file_opens_with_the_netcdf4_engine_and_equals_the_arrays(tiny_file, exported):
    w = window_arrays(tiny_file, **KW)
    with xr.open_dataset(exported, engine="netcdf4") as f:
        assert f["X"].dims == ("window", "channel", "sample") and f["X"].dtype == np.float32
        np.testing.assert_array_equal(f["X"].values, w.X)
        np.testing.assert_array_equal(f["label"].values, w.y)
        np.testing.assert_array_equal(f["run"].values, w.groups)
        assert f["split"].values.tolist() == w.split.tolist()
        np.testing.assert_array_equal(f["time_since_onset_s"].values, w.time_since_onset_s)
        np.testing.assert_array_equal(f["truth_leakage_coefficient"].values, w.truth["truth_leakage_coefficient"])
        assert f["channel"].values.tolist() == [c.name for c in w.layout.channels]
        assert f["channel_units"].values.tolist() == [c.unit for c in w.layout.channels]
        assert f["class_name"].values.tolist() == list(w.layout.classes)
        assert f["label"].attrs["flag_meanings"] == "healthy leakage sensor_position"
        assert f["time_since_onset_s"].attrs["units"] == "s"
        assert {"run", "split", "window_start_s", "window_end_s"} <= set(f["X"].coords)
        assert f.attrs["label_rule"] == "first-alarm" and f.attrs["window_length_s"] == 0.05
        assert f.attrs["history"].endswith("--length-s 0.05 --stride-s 0.025 --start-s 0.0 --label first-alarm")
        mem = windows(tiny_file, **KW)
        for name in mem.variables:
            assert mem[name].values.tolist() == f[name].values.tolist() or (
                np.issubdtype(mem[name].dtype, np.floating)
                and np.array_equal(mem[name].values, f[name].values, equal_nan=True)), name
    with xr.open_dataset(exported, engine="h5netcdf") as g:
        np.testing.assert_array_equal(g["X"].values, w.X)


def test_existing_output_and_bad_values_exit_2(tiny_file, exported, tmp_path, capsys):
    assert main(["windows", str(tiny_file), "-o", str(exported), "--length-s", "0.05", "--stride-s", "0.025"]) == 2
    assert "already exists" in capsys.readouterr().err
    out = tmp_path / "bad.nc"
    assert main(["windows", str(tiny_file), "-o", str(out), "--length-s", "0.0123", "--stride-s", "0.025"]) == 2
    err = capsys.readouterr().err
    assert "length_s must be a multiple of the recording interval 0.005 s" in err and "0.0123" in err
    assert not out.exists() and not (tmp_path / "bad.nc.tmp").exists()


def test_interrupted_export_leaves_no_file(tiny_file, tmp_path, monkeypatch):
    real = WindowPlan.blocks

    def failing(self, runs_per_block=32):
        it = real(self, runs_per_block)
        yield next(it)
        raise KeyboardInterrupt

    monkeypatch.setattr(WindowPlan, "blocks", failing)
    out = tmp_path / "w.nc"
    with pytest.raises(KeyboardInterrupt):
        export_windows(tiny_file, out, runs_per_block=2, stream=False, **KW)
    assert list(tmp_path.iterdir()) == []


def test_blocks_do_not_change_the_file(tiny_file, exported, tmp_path):
    out = tmp_path / "w1.nc"
    s = export_windows(tiny_file, out, runs_per_block=1, stream=False, **KW)
    assert s.n_windows == 6 * 19 and s.shape[1:] == (5, 10)
    with xr.open_dataset(out, engine="netcdf4") as a, xr.open_dataset(exported, engine="netcdf4") as b:
        xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())


def _item(args):
    ds, i = args
    x, y, g = ds[i]
    return x.sum(dtype=np.float64), int(y), int(g)


def test_map_dataset(tiny_file, exported):
    w = window_arrays(tiny_file, **KW)
    train = WindowDataset(exported, split="train", return_group=True)
    rows = np.flatnonzero(w.split == "train")
    assert len(train) == rows.size
    for i in (0, 7, -1):
        x, y, g = train[i]
        np.testing.assert_array_equal(x, w.X[rows[i]])
        assert (y, g) == (w.y[rows[i]], w.groups[rows[i]])
    assert train.classes == w.layout.classes
    with pytest.raises(IndexError):
        train[len(train)]
    clone = pickle.loads(pickle.dumps(train))          # no file handle in the pickle
    np.testing.assert_array_equal(clone[3][0], train[3][0])
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(2) as pool:                           # each worker opens its own handle
        got = pool.map(_item, [(train, i) for i in range(len(train))])
    assert got == [(float(w.X[r].sum(dtype=np.float64)), int(w.y[r]), int(w.groups[r])) for r in rows]
    size = WindowDataset(exported, target="truth_leakage_coefficient")
    assert size[5][1] == w.truth["truth_leakage_coefficient"][5]
    with pytest.raises(ValueError, match="target must be one of label"):
        WindowDataset(exported, target="nope")
    train.close()


def test_quickstart_like_defaults_on_real_data(tiny_file, tmp_path):
    with ehadata.open_dataset(tiny_file) as ds:
        s = export_windows(ds, tmp_path / "a.nc", length_s=0.2, stride_s=0.1, stream=False)
    assert s.shape == (6 * 4, 5, 40)
