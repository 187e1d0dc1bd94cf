"""The incipient-fault delay from evaluate(): detection time minus the time the true size reaches a fraction."""

import numpy as np
import pytest

from ehadata.analysis.evaluation import evaluate, open_runs


@pytest.mark.parametrize("fraction", [0.5, 0.9])
def test_fraction_delay_matches_the_stored_truth(small_file, fraction):
    ds, runs = open_runs(small_file)
    try:
        ev = evaluate(runs, "fdtde-stored", size_fraction=fraction)
        h, r = ev.heldout, ev.report
        leak = np.flatnonzero((h.labels["fault_class"] == "leakage") & r.detected & r.evaluated)
        assert leak.size >= 2
        truth = np.abs(h.signal("truth_leakage_coefficient"))
        for i in leak:
            k_f = int(np.argmax(truth[i] >= fraction * truth[i].max()))
            assert r.fraction_delay_s[i] == pytest.approx(r.first_alarm_s[i] - h.time_s[k_f], abs=1e-12)
        assert ev.summary()["size_fraction"] == fraction
    finally:
        ds.close()


def test_higher_fraction_gives_shorter_delay(small_file):
    ds, runs = open_runs(small_file)
    try:
        a = evaluate(runs, "fdtde-stored", size_fraction=0.2).report.fraction_delay_s
        b = evaluate(runs, "fdtde-stored", size_fraction=0.95).report.fraction_delay_s
        ok = np.isfinite(a) & np.isfinite(b)
        assert ok.sum() >= 2 and np.all(b[ok] <= a[ok]) and np.any(b[ok] < a[ok])
    finally:
        ds.close()
