"""EKF / UKF: a singular or non-finite innovation covariance ends that run's score, never the diagnoser."""

import numpy as np
import pytest

from ehadata.diagnosers import Ekf, Ukf
from ehadata.diagnosers.kalman import end_at_invalid_covariance
from tests.diagnosers.data import healthy_variety, simulate_runs


def _innovations(n_runs=3, n_steps=8, m=3, seed=5):
    rng = np.random.default_rng(seed)
    nu = rng.normal(size=(n_runs, n_steps, m))
    A = rng.normal(size=(n_runs, n_steps, m, m))
    S = A @ np.swapaxes(A, 2, 3) + 0.5 * np.eye(m)
    return nu, S, S * 0.5


def test_invalid_covariance_ends_only_its_run_from_that_step():
    nu, S, hph = _innovations()
    ref = Ekf._nis(nu, S)
    S[0, 3] = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])   # exactly singular
    S[1, 5, 2, 2] = np.inf                                                      # non-finite
    nu[2, 6:] = np.nan                                                          # the filter stopped there
    with pytest.raises(np.linalg.LinAlgError):
        Ekf._nis(nu, S)
    first = end_at_invalid_covariance(nu, S, hph)
    assert first.tolist() == [3, 5, 8]
    nis = Ekf._nis(nu, S)
    assert np.isnan(nis[0, 3:]).all() and np.isnan(nis[1, 5:]).all() and np.isnan(nis[2, 6:]).all()
    np.testing.assert_array_equal(nis[0, :3], ref[0, :3])
    np.testing.assert_array_equal(nis[1, :5], ref[1, :5])
    np.testing.assert_array_equal(nis[2, :6], ref[2, :6])
    assert np.isnan(S[0, 3:]).all() and np.isnan(hph[1, 5:]).all() and np.isfinite(hph[2]).all()


@pytest.fixture(scope="module")
def runs():
    return simulate_runs(healthy_variety(3, 300, duration_s=0.6), record_interval_s=1e-3)


class _Breaking:
    """Makes the innovation covariance of run 1 singular from its 200th update on."""

    def _make_filter(self, c, dt, nsub, H):
        f = super()._make_filter(c, dt, nsub, H)
        f.n_updates = 0
        return f

    def _update(self, f, z, H):
        ok = super()._update(f, z, H)
        f.n_updates += 1
        if self.breaking_run and f.n_updates >= 200:
            f.S = np.ones_like(f.S)                   # rank 1: exactly singular
        return ok

    def _filter(self, runs, R):
        # break only the middle run of three
        outs = []
        for r in range(len(runs)):
            self.breaking_run = r == 1
            outs.append(super()._filter(runs.subset([r]), R))
        self.breaking_run = False
        return tuple(np.concatenate([o[k] for o in outs]) for k in range(3)) + (outs[0][3],)


class BreakingEkf(_Breaking, Ekf):
    breaking_run = False


class BreakingUkf(_Breaking, Ukf):
    breaking_run = False


@pytest.mark.parametrize("cls, broken", [(Ekf, BreakingEkf), (Ukf, BreakingUkf)])
def test_a_run_with_a_singular_covariance_has_a_nan_tail_and_the_others_are_untouched(runs, cls, broken):
    good = cls(n_matching=1, max_fit_runs=3, window_s=0.01, arm_s=0.1)
    good.fit(runs)
    bad = broken(n_matching=1, max_fit_runs=3, window_s=0.01, arm_s=0.1)
    bad.R_, bad.nis_scale_ = good.R_, good.nis_scale_
    bad.threshold_ = good.threshold_
    s_good, s_bad = good.score(runs), bad.score(runs)
    np.testing.assert_array_equal(s_bad[[0, 2]], s_good[[0, 2]])
    k = 200                                            # sample of the first singular step (1 ms steps)
    np.testing.assert_array_equal(s_bad[1, :k], s_good[1, :k])
    assert np.isnan(s_bad[1, k:]).all() and np.isfinite(s_good[1, 100:]).all()


def test_a_ukf_whose_prediction_fails_ends_the_run(runs, monkeypatch):
    d = Ukf(n_matching=1, max_fit_runs=3, arm_s=0.1)
    d.fit(runs)
    from ehadata.diagnosers import kalman

    calls = {"n": 0}
    real = kalman._MerwePoints.sigma_points

    def failing(self, x, P):
        calls["n"] += 1
        if calls["n"] > 600:                          # two calls per prediction: fails at step 301
            raise np.linalg.LinAlgError("Matrix is not positive definite")
        return real(self, x, P)

    monkeypatch.setattr(kalman._MerwePoints, "sigma_points", failing)
    s = d.score(runs.subset([0]))
    assert np.isfinite(s[0, 100:300]).all() and np.isnan(s[0, 301:]).all()


def test_an_ill_conditioned_covariance_ends_the_run_but_badly_scaled_units_do_not():
    """A covariance whose correlation matrix is singular to double precision ends the run; a
    well-correlated covariance in wildly different units (1e-10 against 1e10) does not."""
    nu, S, hph = _innovations(n_runs=3, n_steps=6)
    ref = Ekf._nis(nu, S)
    r = np.nextafter(1.0, 0.0)                                                  # correlation 1 - 1.1e-16
    S[0, 2] = np.array([[1.0, r, 0.0], [r, 1.0, 0.0], [0.0, 0.0, 1.0]])         # condition 1.8e16
    S[1] = np.diag([1e-10, 1.0, 1e10])                                          # fine, only units
    S[2, 4, 0, 0] = -1.0                                                        # negative variance
    assert np.isfinite(np.linalg.det(S[0, 2])) and np.linalg.det(S[0, 2]) != 0.0
    first = end_at_invalid_covariance(nu, S, hph)
    assert first.tolist() == [2, 6, 4]
    np.testing.assert_array_equal(Ekf._nis(nu, S)[0, :2], ref[0, :2])
    assert np.isfinite(Ekf._nis(nu, S)[1]).all()
