"""The stored in-loop diagnosers of chapters 5 and 6: equal to their replays, and they detect.

The files (``tests/diagnosers/data.py``) are 2.5 s campaigns recorded at the controller rate in
float64: 6 healthy runs and 3 faulty ones per chapter. Fits use healthy runs 0-3 only, so that
healthy runs 4 and 5 are held out.
"""

import numpy as np
import pytest

from ehadata.analysis import open_runs
from ehadata.diagnosers import (DIAGNOSERS, LoeStored, NdoReplay, NdoStored, NuioReplay, NuioStored,
                                make_diagnoser)
from ehadata.diagnosers.observers import MULTIPLE, NUIO_CLASSES
from ehadata.errors import NotApplicableError
from ehadata.metrics import ThesisMargin
from ehadata.observers.nuio import NO_ISO
from tests.diagnosers.data import chapter_file

LOE, VALVE_BIAS, LEAKAGE = 6, 7, 8                 # ch5 runs
POSITION, PRESSURE, VELOCITY = 6, 7, 8             # ch6 runs
ONSET5, ONSET6 = 1.6, 1.5


@pytest.fixture(scope="module")
def ch5():
    ds, runs = open_runs(chapter_file(5))
    yield runs
    ds.close()


@pytest.fixture(scope="module")
def ch6():
    ds, runs = open_runs(chapter_file(6))
    yield runs
    ds.close()


def _fit(d, runs):
    """Fit on healthy runs 0-3 with the thesis rule, 1.5 x the healthy maximum [DEF-18]."""
    d.set_params(threshold=ThesisMargin(margin=1.5, skip_s=0.0))
    return d.fit(runs.subset([0, 1, 2, 3]))


def _first_alarm_s(alarm, runs, i):
    assert alarm[i].any(), f"run {i} never alarms"
    return runs.time_s[np.argmax(alarm[i])]


def test_registered_with_a_residual_score():
    for name, cls in (("ndo-stored", NdoStored), ("loe-stored", LoeStored), ("nuio-stored", NuioStored)):
        assert DIAGNOSERS[name] is cls
        assert cls.score_kind == "residual"
    assert NuioStored.isolating and not NdoStored.isolating and not LoeStored.isolating


def test_not_applicable_to_another_chapter(ch5, ch6):
    with pytest.raises(NotApplicableError, match="nuio_fault_estimate_position_m"):
        make_diagnoser("nuio-stored").fit(ch5)
    for name in ("ndo-stored", "loe-stored"):
        with pytest.raises(NotApplicableError, match="ndo_bias_residual_m_s3|loe_residual"):
            make_diagnoser(name).fit(ch6)


# ------------------------------------------------------------------ stored = replayed
def test_nuio_replay_reproduces_the_stored_bank_bit_for_bit(ch6):
    replay, stored = NuioReplay(), NuioStored()
    np.testing.assert_array_equal(replay.fault_estimates(ch6), stored.fault_estimates(ch6))
    np.testing.assert_array_equal(replay.outputs(ch6)[:, :, NO_ISO], ch6.signal("nuio_isolated_class"))
    np.testing.assert_array_equal(replay.score_channels(ch6), stored.score_channels(ch6))
    assert np.isfinite(stored.score(ch6)[:, ch6.time_s >= 1.0]).all()


def test_ndo_replay_reproduces_the_stored_residuals(ch5):
    e = NdoReplay(ndo_error_feedback="stored").estimates(ch5)
    np.testing.assert_array_equal(e[:, :, 0], ch5.signal("ndo_matched_estimate_m_s3"))
    np.testing.assert_array_equal(1.0 - e[:, :, 2], ch5.signal("loe_residual"))
    stored = ch5.signal("ndo_bias_residual_m_s3")
    np.testing.assert_array_equal(e[:, :, 1], stored)   # the reference mean summed in the loop's order
    assert np.max(np.abs(stored)) > 0


def test_loe_stored_with_the_in_loop_decision_settings_gives_the_logged_alarm(ch5):
    ctrl = ch5.scenario(0).controller
    d = LoeStored(threshold=ctrl.loe_threshold, dwell_s=ctrl.loe_dwell_s, arm_s=ctrl.loe_arm_s).fit(ch5)
    logged = ch5.signal("loe_alarm")
    np.testing.assert_array_equal(d.decide(ch5), logged.astype(np.int8))
    assert logged[LOE, -1] == 1 and logged[:6].max() == 0


# ------------------------------------------------------------------ detection
def test_ndo_stored_detects_the_valve_bias_and_the_leak(ch5):
    d = _fit(NdoStored(), ch5)
    alarm = d.decide(ch5)
    assert alarm[:6].max() == 0                                   # runs 4, 5 held out
    for i in (VALVE_BIAS, LEAKAGE):
        assert ONSET5 <= _first_alarm_s(alarm, ch5, i) < ONSET5 + 0.2


def test_loe_stored_detects_the_loss_and_estimates_it(ch5):
    d = _fit(LoeStored(), ch5)
    alarm = d.decide(ch5)
    assert alarm[:6].max() == 0
    assert ONSET5 <= _first_alarm_s(alarm, ch5, LOE) < ONSET5 + 0.5
    est = d.estimate_size(ch5)["truth_loss_of_effectiveness"]
    assert abs(est[LOE, -1] - 0.6) < 0.1                          # 1 - nu_final
    s = d.score(ch5)[:, ch5.time_s >= d.arm_s]
    assert np.all(s >= 0.0) and s[:6].max() < d.threshold_       # max(1 - nu_hat, 0)


def test_nuio_stored_detects_and_isolates_the_position_bias(ch6):
    d = _fit(NuioStored(), ch6)
    alarm = d.decide(ch6)
    assert alarm[:6].max() == 0
    for i in (POSITION, PRESSURE, VELOCITY):
        assert ONSET6 <= _first_alarm_s(alarm, ch6, i) < ONSET6 + 0.3
    cls = d.predict_class(ch6)
    assert set(cls[:6].ravel()) == {"healthy"}
    assert cls[POSITION, -1] == "sensor_position" and cls[PRESSURE, -1] == "sensor_pressure"
    assert set(np.unique(cls)) <= {"healthy", *NUIO_CLASSES, MULTIPLE}
    assert d.isolation_vocabulary() == NuioReplay().isolation_vocabulary()
    np.testing.assert_array_equal(d.true_class(ch6), NuioReplay().true_class(ch6))
    assert d.true_class(ch6)[POSITION] == "sensor_position"
    est = d.estimate_size(ch6)["truth_position_sensor_fault_m"]
    truth = ch6.signal("truth_position_sensor_fault_m")
    assert abs(est[POSITION, -1] - truth[POSITION, -1]) < 0.05 * truth[POSITION, -1]
    # isolation is scored in the replay's vocabulary, so the evaluation can rate it
    assert d.isolation_vocabulary() == ("healthy", *NUIO_CLASSES, MULTIPLE)
    true = d.true_class(ch6)
    assert true[POSITION] == "sensor_position" and true[PRESSURE] == "sensor_pressure"
    assert set(true[:6]) == {"healthy"}


def test_nuio_stored_thresholds_default_to_the_in_loop_ones(ch6):
    mu = NuioStored().thresholds(ch6)
    assert mu.shape == (len(ch6), 3)
    np.testing.assert_array_equal(mu[0], ch6.scenario(0).controller.bank().thresholds_si)
    np.testing.assert_array_equal(NuioStored(thresholds_si=(1e-3, 1e-2, 1e5)).thresholds(ch6)[3], [1e-3, 1e-2, 1e5])
    with pytest.raises(Exception, match="nuio-stored.thresholds_si"):
        NuioStored(thresholds_si=(1e-3, -1.0, 1e5)).thresholds(ch6)
