"""Detected fraction against magnitude and alpha: bins, fractions and intervals on hand-made runs."""

import math

import numpy as np
import pytest

from ehadata.analysis.benchmark_curves import binned_fractions, detection_curves, equal_count_bins

Z95 = 1.959963984540054


def wilson(k, n, z=Z95):
    """The Wilson score interval written out (Wilson 1927)."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


def test_bins_have_equal_counts_keep_ties_and_skip_nan():
    assert equal_count_bins(np.arange(12.0)).tolist() == [0] * 6 + [1] * 6
    assert equal_count_bins(np.arange(30.0)[::-1]).tolist() == [5 - i // 5 for i in range(30)]
    assert equal_count_bins(np.arange(4.0)).tolist() == [0, 0, 0, 0]          # too few for two bins
    x = np.array([3.0, np.nan, 1.0, 2.0, 2.0, 2.0, 2.0, 5.0, 6.0, 7.0, 8.0, np.inf])
    b = equal_count_bins(x)
    assert b[1] == -1 and b[-1] == -1
    assert len(set(b[x == 2.0])) == 1                                         # ties share a bin
    assert b.tolist() == [1, -1, 0, 0, 0, 0, 0, 1, 1, 1, 1, -1]
    # a short last bin joins the one before: 6 ties, then 4 values < 5 runs
    assert equal_count_bins(np.array([1.0] * 6 + [2.0, 3.0, 4.0, 5.0])).tolist() == [0] * 10
    assert equal_count_bins(np.full(3, np.nan)).tolist() == [-1, -1, -1]


def test_fractions_and_wilson_intervals_of_known_outcomes():
    bins = np.array([0] * 5 + [1] * 5 + [-1])
    outcome = ["detected"] * 5 + ["detected", "detected", "false_alarm", "missed", "never_armed", "detected"]
    f = binned_fractions(bins, outcome)
    assert f["n"] == [5, 4] and f["n_detected"] == [5, 2]
    assert f["fraction"] == [1.0, 0.5]
    assert f["ci_low"][0] == pytest.approx(5 / (5 + Z95 ** 2), rel=1e-12) and f["ci_high"][0] == pytest.approx(1.0)
    lo, hi = wilson(2, 4)
    assert f["ci_low"][1] == pytest.approx(lo, rel=1e-12) and f["ci_high"][1] == pytest.approx(hi, rel=1e-12)
    empty = binned_fractions(np.array([0, 0]), ["never_armed", "never_reached_onset"])
    assert empty["n"] == [0] and math.isnan(empty["fraction"][0])


def test_curves_per_class_in_its_unit_with_alpha_where_swept():
    ct0 = [1e-10, 3e-10, 1e-9, 3e-9, 1e-8, 2e-8, 3e-8, 4e-8, 5e-8, 6e-8]
    alpha = [0.1, 1.0, 10.0, 100.0, 1000.0, None, 0.2, 2.0, 20.0, 200.0]      # None: a step (inf)
    runs = {"fault_class": ["leakage"] * 10 + ["valve_bias"] * 3 + ["pair"] * 2 + ["loe_fixed"] * 2,
            "fault_kinds": ["leakage"] * 10 + ["valve_bias"] * 3 + ["leakage+sensor_position"] * 2 + ["loe"] * 2,
            "magnitude": ct0 + [-0.5, 0.2, 1.0] + [1e-8, 2e-8] + [0.4, 0.4],
            "alpha_per_s": alpha + [None] * 7}
    det = ["detected" if i >= 5 else "missed" for i in range(10)] + ["detected", "missed", "detected"] + \
        ["detected"] * 4
    curves, skipped = detection_curves(runs, {"a": det, "b": ["missed"] * 17})
    by = {(c["fault_class"], c["variable"]): c for c in curves}
    assert set(by) == {("leakage", "magnitude"), ("leakage", "alpha_per_s"), ("valve_bias", "magnitude")}
    leak = by[("leakage", "magnitude")]
    assert leak["unit"] == "m^3/(s Pa^0.5)" and leak["log_x"] and leak["n_runs"] == [5, 5]
    assert leak["x_low"] == [1e-10, 2e-8] and leak["x_high"] == [1e-8, 6e-8]
    assert leak["diagnosers"]["a"]["fraction"] == [0.0, 1.0] and leak["diagnosers"]["b"]["fraction"] == [0.0, 0.0]
    a = by[("leakage", "alpha_per_s")]
    assert a["unit"] == "1/s" and a["log_x"] and sum(a["n_runs"]) == 9       # the step has no finite alpha
    vb = by[("valve_bias", "magnitude")]
    assert vb["unit"] == "V" and not vb["log_x"] and vb["x_median"] == [0.5]  # |zeta_u|, one bin of 3
    assert vb["diagnosers"]["a"]["n_detected"] == [2]
    assert any(s.startswith("pair: runs with several faults") for s in skipped)
    assert any(s.startswith("loe_fixed: a single magnitude") for s in skipped)


def test_the_figure_draws_the_fractions_with_units_styles_and_counts():
    from ehadata.analysis.plots import plot_detection_curve

    ct0 = [1e-10, 3e-10, 1e-9, 3e-9, 1e-8, 2e-8, 3e-8, 4e-8, 5e-8, 6e-8]
    runs = {"fault_class": ["leakage"] * 10, "fault_kinds": ["leakage"] * 10, "magnitude": ct0,
            "alpha_per_s": [None] * 10}
    curves, _ = detection_curves(runs, {"a": ["missed"] * 5 + ["detected"] * 5, "b": ["detected"] * 10})
    fig = plot_detection_curve(curves[0], title="leakage")
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and "m^3/(s Pa^0.5)" in ax.get_xlabel() and "[1]" in ax.get_ylabel()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["a", "b"]
    lines = [c.lines[0] for c in ax.containers]                             # the errorbar data lines
    np.testing.assert_array_equal(lines[0].get_ydata(), [0.0, 1.0])
    np.testing.assert_array_equal(lines[1].get_ydata(), [1.0, 1.0])
    assert lines[0].get_linestyle() != lines[1].get_linestyle()
    assert [t.get_text() for t in ax.texts] == ["n=5", "n=5"]
    assert fig.canvas.manager is None                                          # not a pyplot figure
