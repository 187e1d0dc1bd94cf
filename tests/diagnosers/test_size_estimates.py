"""Fault-size estimates of the diagnosers against the stored truth (FDTDE C_t, NUIO f_s, RLS 1 - nu)."""

import numpy as np
import pytest

from ehadata.analysis.evaluation import evaluate, open_runs, size_estimation
from ehadata.diagnosers import DIAGNOSERS, make_diagnoser
from ehadata.diagnosers.fdtde import leakage_coefficient_estimate
from ehadata.errors import NotApplicableError
from ehadata.metrics import detection_report
from tests.diagnosers.data import campaign_file, scenario, simulate_runs


def test_leakage_coefficient_hand_computed():
    # gain 2, alarm from k = 4, dwell 1, reference [1, 3) -> mean (1 + 3) / 2 = 2
    residual = np.array([[50.0, 1.0, 3.0, 99.0, -398.0, 402.0, 7.0, -198.0]])
    pressure = np.array([[1e4, 1e4, 1e4, 1e4, 1e4, -1e4, 1e3, 4e4]])
    alarm = np.array([[0, 0, 0, 0, 1, 1, 1, 1]])
    c = leakage_coefficient_estimate(residual, pressure, alarm, np.array([2.0]), reference_start_idx=1,
                                     dwell_samples=1)
    # -(r - 2) / (2 sqrt|P| sgn P): 400/200, -400/(-200), NaN (|P| < 0.05 bar), 200/400
    np.testing.assert_allclose(c[0], [np.nan] * 4 + [2.0, 2.0, np.nan, 0.5])


def test_no_alarm_no_estimate():
    c = leakage_coefficient_estimate(np.ones((1, 5)), np.full((1, 5), 1e5), np.zeros((1, 5)), np.array([1.0]),
                                     reference_start_idx=0, dwell_samples=0)
    assert np.isnan(c).all()


@pytest.fixture(scope="module")
def small_runs():
    ds, runs = open_runs(campaign_file())
    yield runs
    ds.close()


@pytest.mark.parametrize("name", ["fdtde-replay", "fdtde-stored"])
def test_fdtde_backs_out_the_leakage_coefficient(small_runs, name):
    ev = evaluate(small_runs, name)
    se = ev.size_estimation["truth_leakage_coefficient"]
    leak = ev.heldout.labels["fault_class"] == "leakage"
    assert set(se.reason[~leak]) <= {"no_true_size"}
    # assessed: the detected leakage runs (a run with a false alarm before its onset is not detected)
    assert se.n_assessed == int((ev.report.detected & leak).sum()) >= 2
    assert set(se.reason[leak & ~ev.report.detected]) <= {"not_detected"}
    err = np.sort(np.abs(se.final_relative_error[se.assessed]))
    # small or slowly developing leakages are recovered within 5 %; large abrupt ones near the
    # loop's stability limit are not (the closed-loop residual is then dominated by other terms)
    assert err[0] < 0.05
    s = ev.summary()["size_estimation"]["truth_leakage_coefficient"]
    assert s["n_assessed"] == se.n_assessed and s["median_abs_final_relative_error"] == pytest.approx(np.median(err))


def test_nuio_decoupled_estimates_the_position_sensor_fault(small_runs):
    ev = evaluate(small_runs, make_diagnoser("nuio-replay", design="decoupled"))
    se = ev.size_estimation["truth_position_sensor_fault_m"]
    assert se.n_assessed >= 2 and se.median_abs_final_relative_error < 0.1
    assert ev.size_estimation["truth_velocity_sensor_fault_m_s"].n_assessed == 0   # no such fault stored


def test_rls_loss_of_effectiveness_estimate():
    loe = {"kind": "loe", "nu_final": 0.5, "onset_s": 1.5}
    runs = simulate_runs([scenario(1), scenario(2), scenario(3, faults=[loe])])
    d = make_diagnoser("ndo-replay", threshold=0.0).fit(runs)
    # the estimate is assessed from the detection on: alarms from the onset only (a zero threshold
    # would alarm at once, a false alarm that is never a detection)
    alarm = d.decide(runs) * (runs.time_s >= 1.5)[None, :]
    rep = detection_report(alarm, runs.time_s, runs.onset_s, arm_s=d.arm_s)
    assert rep.outcome[2] == "detected"
    se = size_estimation(d, runs, rep)["truth_loss_of_effectiveness"]
    assert se.reason.tolist() == ["no_true_size", "no_true_size", ""]
    assert se.final_true[2] == pytest.approx(0.5, abs=1e-6)
    assert abs(se.final_relative_error[2]) < 0.3


def test_size_quantities_are_truth_signals_and_others_refuse(small_runs):
    from ehadata.simulation import TRUTH_SPECS

    truth = {s.name for s in TRUTH_SPECS}
    for name, cls in DIAGNOSERS.items():
        assert set(cls.size_quantities) <= truth, name
    with pytest.raises(NotApplicableError, match="does not estimate a fault size"):
        make_diagnoser("pca").estimate_size(small_runs)
