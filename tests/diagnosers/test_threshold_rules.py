"""The threshold a diagnoser sets says what it did: the default target, refusals, score kinds."""

import numpy as np
import pytest

from ehadata.diagnosers import DIAGNOSERS, make_diagnoser
from ehadata.errors import NotApplicableError
from ehadata.metrics import SCORE_KINDS, KSigma, ThesisMargin, alarm_level
from tests.diagnosers.data import healthy_variety, simulate_runs


@pytest.fixture(scope="module")
def six_healthy():
    return simulate_runs(healthy_variety(6, 500, duration_s=1.6))


def test_default_rule_uses_the_smallest_certifiable_target(six_healthy):
    d = make_diagnoser("fdtde-stored").fit(six_healthy)
    assert d.target_far is None and d.target_far_ == 1 / 7 and d.smallest_certifiable_far_ == 1 / 7
    assert d.threshold_rule_ == ("default: false-alarm quantile per run at the smallest certifiable target "
                                 "1/(n+1) = 0.143 (the default 0.01 needs at least 99), 6 calibration runs, "
                                 "dwell 0.02 s = the largest calibration peak")
    t = six_healthy.time_s
    level = alarm_level(d.calibration_scores_, dwell_s=d.dwell_s, time_s=t)[:, t >= 1.0 - 1e-12]
    assert d.threshold_ == level.max()
    assert d.calibration_far_ == 0.0


def test_an_explicit_target_the_runs_cannot_certify_is_refused(six_healthy):
    with pytest.raises(NotApplicableError, match=r"^a target false-alarm rate of 0.01 per run \(--far\) is "
                                                 r"impossible with 6 healthy calibration runs"):
        make_diagnoser("fdtde-stored", target_far=0.01).fit(six_healthy)
    d = make_diagnoser("fdtde-stored", target_far=0.5).fit(six_healthy)
    assert d.target_far_ == 0.5 and d.threshold_rule_.startswith("false-alarm quantile per run at the target 0.5,")
    assert "largest" not in d.threshold_rule_          # floor(0.5 * 6) = 3: the 4th largest peak


def test_other_rules_are_named_in_words(six_healthy):
    d = make_diagnoser("fdtde-stored", threshold=2.5).fit(six_healthy)
    assert d.threshold_rule_ == "fixed threshold 2.5" and d.threshold_ == 2.5 and np.isnan(d.target_far_)
    d = make_diagnoser("fdtde-stored", threshold=ThesisMargin(margin=1.5, skip_s=0.0)).fit(six_healthy)
    assert d.threshold_rule_ == ("thesis margin 1.5 x max |score| of the healthy calibration runs "
                                 "(6 calibration runs)")


def test_every_diagnoser_declares_a_known_score_kind():
    for name, cls in DIAGNOSERS.items():
        kind = cls().score_kind
        assert kind in SCORE_KINDS, name
    assert DIAGNOSERS["random-forest"]().score_kind == "probability"
    assert DIAGNOSERS["iforest"]().score_kind == "anomaly-score"
    assert make_diagnoser("stored", signal="x", absolute=False).score_kind == "signed-residual"


def test_residual_rules_are_refused_on_a_probability(small_file):
    from ehadata.analysis import open_runs

    ds, runs = open_runs(small_file)
    try:
        train = runs.select(split="train", ok=True)
        for rule in (ThesisMargin(), KSigma()):
            with pytest.raises(NotApplicableError, match=r"assumes an unbounded residual; the score of "
                                                         r"'random-forest' is a probability in \[0, 1\]"):
                make_diagnoser("random-forest", n_estimators=5, threshold=rule).fit(train)
    finally:
        ds.close()


def test_nan_scores_on_healthy_runs_name_the_diagnoser_not_a_divergence(six_healthy):
    class Failing(DIAGNOSERS["fdtde-stored"]):
        name = "failing"

        def _score_channels(self, runs):
            s = super()._score_channels(runs)
            s[3, runs.time_s >= 1.2 - 1e-9] = np.nan
            return s

    with pytest.raises(NotApplicableError, match=r"^diagnoser 'failing': its score is NaN on 1 of 6 healthy "
                                                 r"calibration runs that did not diverge \(run 3 from t = 1\.2 s\)"):
        Failing().fit(six_healthy)
