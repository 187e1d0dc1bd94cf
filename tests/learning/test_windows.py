"""Windows checked against a hand computation on the tiny dataset (100 samples of 5 ms per run)."""

import numpy as np
import pytest

import ehadata
from ehadata.errors import ConfigError, NotApplicableError
from ehadata.learning import window_arrays

# 0.05 s windows (10 samples) every 0.025 s (5 samples): starts 0, 5, ..., 90 -> 19 per run
LENGTH, STRIDE, PER_RUN = 10, 5, 19


@pytest.fixture(scope="module")
def ds(tiny_file):
    with ehadata.open_dataset(tiny_file) as d:
        yield d


@pytest.fixture(scope="module")
def w(ds):
    return window_arrays(ds, length_s=0.05, stride_s=0.025)


def _leak_runs(ds):
    runs = [int(r) for r in ds.select(fault_class="leakage")]
    return sorted(runs, key=lambda r: float(ds.labels["fault_onset_s"][r][0]))


def test_shape_channels_and_windows_per_run(ds, w):
    assert ds.time_s.shape == (100,)
    names = [n for n, s in ds.specs.items() if s.group in ("measurement", "command", "reference")]
    assert [c.name for c in w.layout.channels] == names
    assert [c.unit for c in w.layout.channels] == [ds.specs[n].unit for n in names]
    assert w.X.shape == (6 * PER_RUN, len(names), LENGTH) and w.X.dtype == np.float32
    assert np.bincount(w.groups).tolist() == [PER_RUN] * 6
    assert w.layout.classes == ("healthy", "leakage", "sensor_position")
    X, y, groups, split = w
    assert X is w.X and y is w.y and groups is w.groups and split is w.split


@pytest.mark.parametrize("which", ["healthy", "late leak"])
def test_two_runs_by_hand(ds, w, which):
    t = ds.time_s
    run = int(ds.select(fault_class="healthy")[0]) if which == "healthy" else _leak_runs(ds)[1]
    onset = np.inf if which == "healthy" else float(ds.labels["fault_onset_s"][run][0])
    rows = np.flatnonzero(w.groups == run)
    names = [c.name for c in w.layout.channels]
    active = ds.signal("fault_active", [run])[0].any(axis=1)
    leak = ds.signal("truth_leakage_coefficient", [run])[0]
    for j, row in enumerate(rows):
        k = STRIDE * j
        end = k + LENGTH - 1
        for c, name in enumerate(names):
            np.testing.assert_array_equal(w.X[row, c], ds.signal(name, [run])[0, k:end + 1].astype(np.float32))
        assert (w.window_start_s[row], w.window_end_s[row]) == (t[k], t[end])
        faulty = t[end] >= onset - 1e-12
        assert w.layout.classes[w.y[row]] == ("leakage" if faulty else "healthy")
        assert w.layout.classes[w.run_class[row]] == ds.labels["fault_class"][run]
        if faulty:
            assert w.time_since_onset_s[row] == pytest.approx(t[end] - onset, abs=1e-12)
        else:
            assert np.isnan(w.time_since_onset_s[row])
        assert w.truth["truth_leakage_coefficient"][row] == leak[end]
        assert w.fault_active[row] == int(active[end])
        assert w.active_fraction[row] == pytest.approx(active[k:end + 1].mean())
        assert w.split[row] == ds.labels["split"][run]
    if which == "late leak":
        # onset 0.2325 s lies between samples 46 and 47; window j ends at sample 5 j + 9
        assert onset == pytest.approx(0.2325)
        assert np.flatnonzero(w.y[rows] == 1)[0] == 8
        assert w.time_since_onset_s[rows[8]] == pytest.approx(0.245 - 0.2325)


def test_onset_on_a_sample_counts_as_faulty(ds, w):
    run = _leak_runs(ds)[0]
    rows = np.flatnonzero(w.groups == run)
    assert float(ds.labels["fault_onset_s"][run][0]) == pytest.approx(0.2)
    assert np.flatnonzero(w.y[rows] == 1)[0] == 7          # ends at sample 44 >= 40
    assert w.time_since_onset_s[rows[7]] == pytest.approx(0.02)


def test_label_rules(ds):
    run = _leak_runs(ds)[0]                                 # leak 0.2 .. 0.4 s
    act = window_arrays(ds, length_s=0.05, stride_s=0.025, label="active")
    cls = window_arrays(ds, length_s=0.05, stride_s=0.025, label="class")
    rows = np.flatnonzero(act.groups == run)
    np.testing.assert_array_equal(act.y[rows], np.where(act.fault_active[rows] == 1, 1, 0))
    assert act.y[rows][act.window_end_s[rows] > 0.41].tolist() == [0] * int((act.window_end_s[rows] > 0.41).sum())
    assert act.y[rows].max() == 1
    np.testing.assert_array_equal(cls.y, cls.run_class)


def test_no_run_in_two_splits(ds, w):
    for run in np.unique(w.groups):
        assert set(w.split[w.groups == run].tolist()) == {ds.labels["split"][run]}
    assert set(w.split.tolist()) == {"train", "test"}
    train = window_arrays(ds, length_s=0.05, stride_s=0.025, splits=["train"])
    assert set(train.split.tolist()) == {"train"}
    assert not set(train.groups.tolist()) & set(w.groups[w.split == "test"].tolist())


def test_start_and_signals(ds):
    w = window_arrays(ds, length_s=0.1, stride_s=0.1, start_s=0.2, signals=["valve_voltage_v", "fault_active"])
    assert [c.name for c in w.layout.channels][:2] == ["valve_voltage_v", "fault_active[leakage]"]
    assert len(w.layout.channels) == 1 + len(ds.specs["fault_active"].channels)
    assert np.unique(np.round(w.window_start_s, 9)).tolist() == [0.2, 0.3, 0.4]
    np.testing.assert_array_equal(w.X[0, 0], ds.signal("valve_voltage_v", [0])[0, 40:60])


class _Diverged:
    """The tiny dataset with run ``run`` diverged at ``at_s`` (NaN from there on)."""

    def __init__(self, ds, run, at_s):
        self._ds, self._run, self._k = ds, run, int(np.searchsorted(ds.time_s, at_s))
        self.labels = dict(ds.labels)
        self.labels["diverged_at_s"] = np.where(np.arange(ds.n_runs) == run, at_s, np.nan)
        for name in ("specs", "time_s", "record_interval_s", "n_runs", "path", "attrs"):
            setattr(self, name, getattr(ds, name))

    def __getitem__(self, name):
        outer = self

        class Sig:
            def __getitem__(self, rows):
                x = np.array(outer._ds[name][rows])
                if x.dtype.kind == "f":
                    x[np.arange(outer.n_runs)[rows] == outer._run, outer._k:] = np.nan
                return x
        return Sig()


def test_windows_reaching_a_divergence_are_dropped(ds):
    w = window_arrays(_Diverged(ds, 1, 0.3), length_s=0.05, stride_s=0.025)
    rows = np.flatnonzero(w.groups == 1)
    # windows end at samples 9, 14, ...; the divergence is sample 60: ends 9..59 kept (11)
    assert rows.size == 11 and w.window_end_s[rows].max() < 0.3
    assert w.n_dropped == PER_RUN - 11
    assert np.bincount(w.groups).tolist() == [PER_RUN, 11] + [PER_RUN] * 4


@pytest.mark.parametrize("kwargs, match", [
    ({"length_s": 0.0123, "stride_s": 0.025}, "length_s must be a multiple of the recording interval 0.005"),
    ({"length_s": 0.05, "stride_s": 0.0}, "stride_s must be a float > 0"),
    ({"length_s": 0.05, "stride_s": 0.025, "label": "onset"}, "label must be one of first-alarm, active, class"),
    ({"length_s": 0.05, "stride_s": 0.025, "signals": ["nope"]}, "signals must be stored signal names"),
    ({"length_s": 0.05, "stride_s": 0.025, "groups": ["nope"]}, "groups must be signal groups stored"),
    ({"length_s": 0.05, "stride_s": 0.025, "splits": ["validation"]}, "splits must be splits present"),
])
def test_bad_input_is_refused(ds, kwargs, match):
    with pytest.raises(ConfigError, match=match):
        window_arrays(ds, **kwargs)


def test_window_longer_than_the_record(ds):
    with pytest.raises(NotApplicableError, match="does not fit"):
        window_arrays(ds, length_s=0.6, stride_s=0.1)
