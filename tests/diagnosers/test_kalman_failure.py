"""A filter that fails on one run (a singular innovation covariance) ends that run's record only."""

import numpy as np

from ehadata.diagnosers import Ekf
from ehadata.diagnosers.kalman import _PlantEKF
from tests.diagnosers.data import healthy_variety, simulate_runs


def test_a_singular_innovation_covariance_ends_that_run_only(monkeypatch):
    runs = simulate_runs(healthy_variety(2, 900, duration_s=2.0), record_interval_s=1e-3)
    d = Ekf(n_matching=1).fit(runs)
    reference = d.score(runs)
    update, calls = _PlantEKF.update, []

    def failing(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 1500:                       # run 0, step 1500 (t = 1.5 s)
            raise np.linalg.LinAlgError("Singular matrix")
        return update(self, *args, **kwargs)

    monkeypatch.setattr(_PlantEKF, "update", failing)
    s = d.score(runs)
    t = runs.time_s
    np.testing.assert_array_equal(s[1], reference[1])
    np.testing.assert_array_equal(s[0, t < 1.499], reference[0, t < 1.499])
    assert np.all(np.isnan(s[0, t >= 1.5]))
