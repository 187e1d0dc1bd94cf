"""Every registered diagnoser follows scikit-learn's estimator protocol; parameters from text."""

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.utils import estimator_html_repr

from ehadata.diagnosers import DIAGNOSERS, make_diagnoser
from ehadata.diagnosers.params import parse_assignments, parse_param
from ehadata.errors import ConfigError
from ehadata.metrics import KSigma


@pytest.mark.parametrize("name", list(DIAGNOSERS))
def test_get_params_set_params_clone_and_html_repr(name):
    cls = DIAGNOSERS[name]
    d = cls()
    shallow = d.get_params(deep=False)
    deep = d.get_params(deep=True)
    assert set(shallow) == set(cls.param_signature()) and set(shallow) <= set(deep)
    assert d.get_params() == deep
    for k, p in cls.param_signature().items():          # stored unchanged: the defaults themselves
        assert shallow[k] is p.default or shallow[k] == p.default, k
    d.set_params(dwell_s=0.05, latch=False, threshold=KSigma(k=4.0))
    c = clone(d)
    assert type(c) is cls and c is not d
    for k, v in d.get_params(deep=False).items():
        assert c.get_params(deep=False)[k] == v, k
    assert c.dwell_s == 0.05 and c.latch is False and c.threshold == KSigma(k=4.0)
    assert c.threshold is not d.threshold                 # clone copies non-estimator parameters
    html = estimator_html_repr(c)
    assert cls.__name__ in html and "<div" in html
    with pytest.raises(ConfigError, match=rf"colour is not a parameter of diagnoser '{name}'; allowed: .*dwell_s"):
        c.set_params(colour="red")


def test_clone_of_a_fitted_diagnoser_is_unfitted(small_file):
    from ehadata.analysis import open_runs

    ds, runs = open_runs(small_file)
    try:
        d = make_diagnoser("fdtde-stored", dwell_s=0.03).fit(runs.select(split="train", ok=True))
        assert hasattr(d, "threshold_")
        c = clone(d)
        assert not hasattr(c, "threshold_") and c.dwell_s == 0.03
        np.testing.assert_array_equal(c.fit(runs.select(split="train", ok=True)).threshold_, d.threshold_)
    finally:
        ds.close()


def test_nested_parameters_follow_sklearn():
    class Inner:
        def __init__(self, k=1.0):
            self.k = k

        def get_params(self, deep=True):
            return {"k": self.k}

        def set_params(self, **p):
            self.k = p.get("k", self.k)
            return self

    d = make_diagnoser("pca", threshold=Inner(2.0))
    assert d.get_params()["threshold__k"] == 2.0 and "threshold__k" not in d.get_params(deep=False)
    d.set_params(threshold__k=3.0)
    assert d.threshold.k == 3.0
    with pytest.raises(ConfigError, match="pca.variance has no parameters to set"):
        d.set_params(variance__x=1)


@pytest.mark.parametrize("name, param, text, value", [
    ("pca", "dwell_s", "0.05", 0.05),
    ("pca", "dwell_s", "1", 1.0),
    ("pca", "latch", "false", False),
    ("pca", "latch", "Yes", True),
    ("pca", "random_state", "3", 3),
    ("pca", "target_far", "none", None),
    ("pca", "target_far", "0.2", 0.2),
    ("pca", "far_per", "sample", "sample"),
    ("pca", "threshold", "0.5", 0.5),
    ("random-forest", "max_depth", "None", None),
    ("random-forest", "max_depth", "8", 8),
    ("stored", "signal", "tde_residual_m_s3", "tde_residual_m_s3"),
    ("stored", "scale", "0.004,0.03,1.5e5", (0.004, 0.03, 1.5e5)),
    ("ekf", "measurements", "position,velocity", ("position", "velocity")),
    ("ekf", "disturbance_noise", "1e3,20", (1e3, 20.0)),
    ("nuio-replay", "thresholds_si", "0.004,0.03,1.5e5", (0.004, 0.03, 1.5e5)),
    ("nuio-replay", "design", "decoupled", "decoupled"),
    ("nuio-replay", "substeps", "2", 2),
    ("nuio-replay", "max_step_s", "5e-4", 5e-4),
    ("ndo-replay", "bias_window_s", "0.5,1.0", (0.5, 1.0)),
])
def test_parse_param_types_the_text_by_the_default(name, param, text, value):
    got = parse_param(DIAGNOSERS[name], param, text)
    assert got == value and type(got) is type(value)


@pytest.mark.parametrize("name, param, text, match", [
    ("pca", "colour", "red", r"^--param colour: not a parameter of diagnoser 'pca'; allowed: variance, window_s"),
    ("pca", "random_state", "1.5", r"^--param random_state: pca.random_state must be an int; got '1.5'"),
    ("pca", "latch", "maybe", r"must be a bool \(true/false\); got 'maybe'"),
    ("pca", "dwell_s", "nan", "must not be NaN"),
    ("nuio-replay", "plant", "x", "cannot be given as text"),
    ("ekf", "disturbance_noise", "1,a", "must be"),
])
def test_parse_param_refuses_with_the_reason(name, param, text, match):
    with pytest.raises(ConfigError, match=match):
        parse_param(DIAGNOSERS[name], param, text)


def test_parse_assignments():
    assert parse_assignments(DIAGNOSERS["stored"], ["signal=x", "absolute=false"]) == {"signal": "x", "absolute": False}
    with pytest.raises(ConfigError, match="must be NAME=VALUE"):
        parse_assignments(DIAGNOSERS["stored"], ["signal"])
