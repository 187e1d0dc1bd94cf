"""Wilson and bootstrap intervals, diagnoser ranking: values, seeding, errors."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ehadata.errors import ConfigError, NotApplicableError
from ehadata.metrics import bootstrap_ci, rank_diagnosers, wilson_interval

FAST = settings(max_examples=60, deadline=None)


def test_wilson_reference_values():
    # Wilson (1927) score interval, 95 %: 3 of 10 -> [0.1078, 0.6032]; 0 of 20 -> [0, 0.1611].
    w = wilson_interval(3, 10)
    assert w.lower == pytest.approx(0.10779, abs=1e-5)
    assert w.upper == pytest.approx(0.60322, abs=1e-5)
    w = wilson_interval(0, 20)
    assert w.lower == 0.0 and w.upper == pytest.approx(0.16113, abs=1e-5)
    w = wilson_interval(np.array([0, 5]), np.array([0, 5]), confidence=0.9)
    assert np.isnan(w.estimate[0]) and np.isnan(w.lower[0])
    assert w.upper[1] == 1.0 and w.estimate[1] == 1.0 and w.method == "wilson"


@FAST
@given(n=st.integers(1, 500), data=st.data(), c=st.floats(0.5, 0.999))
def test_wilson_contains_the_estimate_and_lies_in_unit_interval(n, data, c):
    k = data.draw(st.integers(0, n))
    w = wilson_interval(k, n, confidence=c)
    assert 0.0 <= w.lower <= w.estimate <= w.upper <= 1.0


def test_wilson_refuses_bad_counts():
    with pytest.raises(ConfigError, match=r"^successes must be counts in \[0, trials\]"):
        wilson_interval(4, 3)
    with pytest.raises(ConfigError, match=r"^confidence must be a float in \(0, 1\)"):
        wilson_interval(1, 3, confidence=1.0)


def test_bootstrap_is_seeded_and_matches_a_manual_percentile_bootstrap():
    values = np.random.default_rng(5).normal(1.0, 2.0, size=80)
    a = bootstrap_ci(values, rng=42, n_resamples=500)
    b = bootstrap_ci(values, rng=np.random.default_rng(42), n_resamples=500)
    assert a == b
    idx = np.random.default_rng(42).integers(0, 80, size=(500, 80))
    lo, hi = np.quantile(values[idx].mean(axis=1), [0.025, 0.975])
    assert (a.lower, a.upper) == (pytest.approx(lo), pytest.approx(hi))
    assert a.estimate == pytest.approx(values.mean()) and a.lower < a.estimate < a.upper
    med = bootstrap_ci(values, rng=1, statistic=np.median, n_resamples=200)
    assert med.estimate == pytest.approx(np.median(values))


def test_bootstrap_refuses_nan_replicates_and_bad_arguments():
    with pytest.raises(NotApplicableError, match="NaN for"):
        bootstrap_ci(np.array([1.0, np.nan, 2.0]), rng=0, n_resamples=50)
    with pytest.raises(ConfigError, match="^n_resamples must be an int >= 1"):
        bootstrap_ci(np.ones(5), rng=0, n_resamples=0)
    with pytest.raises(ConfigError, match="^values must be a 1-D array of at least 2"):
        bootstrap_ci(np.ones(1), rng=0)


def test_rank_diagnosers_orders_by_estimate_with_paired_intervals():
    rng = np.random.default_rng(9)
    base = rng.normal(size=200)              # run difficulty shared by all diagnosers
    values = {"tde": base + 0.1 * rng.normal(size=200),
              "nuio": base + 0.5 + 0.1 * rng.normal(size=200),
              "ndo": base + 0.45 + 0.1 * rng.normal(size=200)}
    ranking = rank_diagnosers(values, higher_is_better=True, rng=3, n_resamples=400)
    assert [r.name for r in ranking] == ["nuio", "ndo", "tde"]
    assert [r.rank for r in ranking] == [1, 2, 3]
    assert sum(r.p_best for r in ranking) == pytest.approx(1.0)
    assert ranking[0].p_best > 0.9 and ranking[2].p_best == 0.0
    lower_better = rank_diagnosers(values, higher_is_better=False, rng=3, n_resamples=400)
    assert [r.name for r in lower_better] == ["tde", "ndo", "nuio"]
    with pytest.raises(ConfigError, match=r"^values\['ndo'\] must be an array shaped \(200,\)"):
        rank_diagnosers({"tde": values["tde"], "ndo": values["ndo"][:10]},
                        higher_is_better=True, rng=0)


def test_equal_estimates_share_a_rank_and_p_best_decides_the_order():
    same = np.array([1, 1, 0, 1, 0, 1, 1, 0, 1, 1], dtype=float)
    other = np.array([1, 0, 1, 1, 1, 0, 1, 1, 0, 1], dtype=float)   # same mean 0.7, other runs
    worse = np.array([0, 0, 0, 1, 0, 0, 1, 0, 0, 0], dtype=float)
    values = {"c": worse, "a": same, "b": same.copy(), "d": other}
    ranking = rank_diagnosers(values, higher_is_better=True, rng=1, n_resamples=500)
    assert {r.name: r.rank for r in ranking} == {"a": 1, "b": 1, "d": 1, "c": 4}
    tied = [r for r in ranking if r.rank == 1]
    assert [r.p_best for r in tied] == sorted((r.p_best for r in tied), reverse=True)
    by_name = {r.name: r for r in ranking}
    assert by_name["a"].p_best == by_name["b"].p_best         # identical runs share P(best) exactly
    assert ranking[-1].name == "c"
    assert sum(r.p_best for r in ranking) == pytest.approx(1.0)
