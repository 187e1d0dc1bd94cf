"""Learned baselines (scikit-learn) on windowed features of the stored signals.

Features (:func:`window_features`): for every window of ``window_s`` ending at a hop
instant (every ``hop_s``), the mean and standard deviation of the tracking error
``r - y`` (or ``y`` without a stored reference), the measured velocity, the measured load
pressure and the valve command, and the least-squares line of the command on the
velocity (slope, intercept) and of the pressure on the velocity: 12 features. A score
computed at a hop instant is held until the next one (causal).

* :class:`PcaT2Spe`: PCA on standardised healthy features; Hotelling's ``T^2`` on the
  retained components and the squared prediction error ``SPE`` (Q statistic) on the rest,
  each divided by its 99th percentile on the training windows; the score is the larger
  [1]_, [2]_;
* :class:`IsolationForestDetector`: ``-score_samples`` of an isolation forest [3]_;
* :class:`RandomForestIsolator`: a random forest classifying every window as healthy or
  one of the training classes; detection score ``1 - P(healthy)``, isolated class the most
  probable faulty class once the alarm is on [4]_.

Disjoint runs: the windows of one run are never split between learning and evaluation.
``fit`` learns the model on a part of the training runs and calibrates the threshold on
the *other* healthy training runs (``calibration_fraction``, chosen per run with
``random_state``), and the evaluation (:mod:`ehadata.analysis.evaluation`) scores runs of
other splits. :func:`grouped_folds` gives run-grouped cross-validation folds
(``sklearn.model_selection.GroupKFold``) for studies on one split.

References
----------
.. [1] J. E. Jackson and G. S. Mudholkar, "Control procedures for residuals associated with
   principal component analysis", *Technometrics* 21(3), 341-349, 1979.
.. [2] L. H. Chiang, E. L. Russell and R. D. Braatz, *Fault Detection and Diagnosis in
   Industrial Systems*, Springer, 2001, ch. 4 (PCA T^2 and Q on the TEP).
.. [3] F. T. Liu, K. M. Ting and Z.-H. Zhou, "Isolation forest", *Proc. IEEE ICDM*,
   413-422, 2008.
.. [4] L. Breiman, "Random forests", *Machine Learning* 45(1), 5-32, 2001.
"""

from __future__ import annotations

import numpy as np
from sklearn.decomposition import PCA
from sklearn.ensemble import IsolationForest, RandomForestClassifier
from sklearn.model_selection import GroupKFold
from sklearn.preprocessing import StandardScaler

from ehadata.diagnosers.base import Diagnoser, hold
from ehadata.diagnosers.runs import HEALTHY, Runs
from ehadata.errors import NotApplicableError, bad_value

SIGNALS = ("measured_position_m", "measured_velocity_m_s", "measured_load_pressure_pa", "valve_voltage_v")
SCALES = (1e3, 1e3, 1e-5, 1.0)     # mm, mm/s, bar, V
FEATURE_NAMES = ("mean_e", "std_e", "mean_v", "std_v", "mean_p", "std_p", "mean_u", "std_u",
                 "slope_u_v", "icpt_u_v", "slope_p_v", "icpt_p_v")


def window_features(runs: Runs, window_s: float, hop_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Windowed features ``(n_runs, n_hops, 12)`` and the hop sample indices.

    The window ending at sample ``k`` covers samples ``k - W + 1 .. k`` with
    ``W = round(window_s / dt)``; hops are every ``round(hop_s / dt)`` samples from
    ``W - 1`` on. Windows containing a NaN (after a divergence) give NaN features.
    """
    dt = runs.dt_s
    W = max(2, int(round(window_s / dt)))
    hop = max(1, int(round(hop_s / dt)))
    n_t = runs.time_s.shape[0]
    if W > n_t:
        raise NotApplicableError(f"window_s = {window_s} s is longer than the {n_t * dt:.6g} s record")
    at = np.arange(W - 1, n_t, hop)
    y = runs.signal(SIGNALS[0]) * SCALES[0]
    e = (runs.signal("reference_position_m") * SCALES[0] - y) if "reference_position_m" in runs.names else y
    v = runs.signal(SIGNALS[1]) * SCALES[1]
    p = runs.signal(SIGNALS[2]) * SCALES[2]
    u = runs.signal(SIGNALS[3]) * SCALES[3]

    def wsum(x):
        c = np.cumsum(np.concatenate([np.zeros((x.shape[0], 1)), x], axis=1), axis=1)
        return (c[:, at + 1] - c[:, at + 1 - W]) / W

    feats = []
    for x in (e, v, p, u):
        m = wsum(x)
        feats += [m, np.sqrt(np.maximum(wsum(x * x) - m * m, 0.0))]
    mv, mvv = feats[2], wsum(v * v)
    var_v = np.maximum(mvv - mv * mv, 1e-12)
    for x, mx in ((u, feats[6]), (p, feats[4])):
        slope = (wsum(x * v) - mx * mv) / var_v
        feats += [slope, mx - slope * mv]
    return np.stack(feats, axis=2), at


def grouped_folds(runs: Runs, n_splits: int = 3):
    """Run-grouped folds: ``(train_runs, test_runs)`` pairs of :class:`Runs`, no run in both."""
    groups = runs.index
    gkf = GroupKFold(n_splits=n_splits)
    for tr, te in gkf.split(np.zeros(len(runs)), groups=groups):
        yield runs.subset(tr), runs.subset(te)


class _Windowed(Diagnoser):
    """Common parameters of the learned baselines.

    Parameters
    ----------
    window_s : float, default 0.2
        Feature window [s].
    hop_s : float, default 0.02
        Hop between windows [s].
    calibration_fraction : float, default 0.5
        Fraction of the healthy training runs kept out of the model to calibrate the
        threshold on (per run).
    max_train_windows : int, default 20000
        Windows subsampled (seeded) for learning.
    random_state : int, default 0
        Seed of the run split, the subsampling and the estimator.
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.

    Attributes
    ----------
    fitted_runs_ : ndarray of int
        Source indices of the runs the model was learned from.
    calibration_runs_ : ndarray of int
        Source indices of the healthy runs the threshold was calibrated on.
    """

    learned = True

    def __init__(self, *, window_s: float = 0.2, hop_s: float = 0.02, calibration_fraction: float = 0.5,
                 max_train_windows: int = 20000, random_state: int = 0, **common) -> None:
        super().__init__(**common)
        self.window_s = window_s
        self.hop_s = hop_s
        self.calibration_fraction = calibration_fraction
        self.max_train_windows = max_train_windows
        self.random_state = random_state

    @property
    def requires(self) -> tuple[str, ...]:
        return SIGNALS

    def _split_for_calibration(self, runs: Runs):
        f = self.calibration_fraction
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0.0 < f < 1.0:
            raise bad_value(f"{self.name}.calibration_fraction", "a float in (0, 1)", f)
        healthy = np.flatnonzero(runs.healthy)
        if healthy.size < 2:
            raise NotApplicableError(f"diagnoser {self.name!r} needs at least 2 healthy training runs "
                                     f"(one to learn from, one to calibrate on); got {healthy.size}")
        rng = np.random.default_rng(self.random_state)
        perm = rng.permutation(healthy)
        n_cal = min(healthy.size - 1, max(1, int(round(f * healthy.size))))
        cal = np.sort(perm[:n_cal])
        model = np.setdiff1d(np.arange(len(runs)), cal)
        self.fitted_runs_ = runs.index[model]
        self.calibration_runs_ = runs.index[cal]
        return runs.subset(model), runs.subset(cal)

    def _features(self, runs: Runs):
        return window_features(runs, self.window_s, self.hop_s)

    def _training_matrix(self, runs: Runs, rows_mask=None):
        X, at = self._features(runs)
        labels = runs.sample_class()[:, at]
        X = X.reshape(-1, X.shape[2])
        labels = labels.reshape(-1)
        ok = np.all(np.isfinite(X), axis=1)
        skip = np.repeat((runs.time_s[at] >= runs.time_s[0] + self.arm_s)[None, :], len(runs), 0).reshape(-1)
        keep = ok & skip
        X, labels = X[keep], labels[keep]
        if X.shape[0] > self.max_train_windows:
            rng = np.random.default_rng(self.random_state)
            pick = np.sort(rng.choice(X.shape[0], self.max_train_windows, replace=False))
            X, labels = X[pick], labels[pick]
        return X, labels

    def _apply(self, runs: Runs, fn, n_out: int) -> np.ndarray:
        X, at = self._features(runs)
        flat = X.reshape(-1, X.shape[2])
        ok = np.all(np.isfinite(flat), axis=1)
        out = np.full((flat.shape[0], n_out), np.nan)
        if ok.any():
            out[ok] = fn(flat[ok]).reshape(int(ok.sum()), n_out)
        out = out.reshape(X.shape[0], X.shape[1], n_out)
        held = hold(out, at, runs.time_s.shape[0], fill=-np.inf)
        return held


class PcaT2Spe(_Windowed):
    """PCA Hotelling T^2 and SPE on windowed features.

    Parameters
    ----------
    variance : float, default 0.95
        Fraction of the standardised variance the retained components explain.
    **kwargs
        See :class:`_Windowed`.
    """

    name = "pca"
    summary = "PCA on windowed features: max(T^2/T^2_99, SPE/SPE_99)"

    def __init__(self, *, variance: float = 0.95, **kwargs) -> None:
        super().__init__(**kwargs)
        self.variance = variance

    @property
    def channels(self) -> tuple[str, ...]:
        return ("t2", "spe")

    def _fit(self, runs: Runs) -> None:
        X, _ = self._training_matrix(runs.subset(runs.healthy))
        if X.shape[0] < 10:
            raise NotApplicableError(f"diagnoser {self.name!r}: too few healthy training windows ({X.shape[0]})")
        self.scaler_ = StandardScaler().fit(X)
        Z = self.scaler_.transform(X)
        self.pca_ = PCA(n_components=float(self.variance), svd_solver="full",
                        random_state=self.random_state).fit(Z)
        t2, spe = self._stats(Z)
        self.limits_ = np.array([np.quantile(t2, 0.99), np.quantile(spe, 0.99)])

    def _stats(self, Z):
        T = self.pca_.transform(Z)
        t2 = np.sum(T ** 2 / self.pca_.explained_variance_, axis=1)
        spe = np.sum((Z - self.pca_.inverse_transform(T)) ** 2, axis=1)
        return t2, spe

    def _score_channels(self, runs: Runs) -> np.ndarray:
        self._check_fitted("pca_")

        def fn(X):
            t2, spe = self._stats(self.scaler_.transform(X))
            return np.stack([t2, spe], axis=1) / self.limits_

        return self._apply(runs, fn, 2)


class IsolationForestDetector(_Windowed):
    """Isolation forest on windowed features; score ``-score_samples`` (higher = more anomalous).

    Parameters
    ----------
    n_estimators : int, default 100
    **kwargs
        See :class:`_Windowed`.
    """

    name = "iforest"
    summary = "isolation forest on windowed features"
    score_kind = "anomaly-score"

    def __init__(self, *, n_estimators: int = 100, **kwargs) -> None:
        super().__init__(**kwargs)
        self.n_estimators = n_estimators

    @property
    def channels(self) -> tuple[str, ...]:
        return ("anomaly",)

    def _fit(self, runs: Runs) -> None:
        X, _ = self._training_matrix(runs.subset(runs.healthy))
        self.scaler_ = StandardScaler().fit(X)
        self.forest_ = IsolationForest(n_estimators=int(self.n_estimators), random_state=self.random_state,
                                       n_jobs=1).fit(self.scaler_.transform(X))

    def _score_channels(self, runs: Runs) -> np.ndarray:
        self._check_fitted("forest_")
        return self._apply(runs, lambda X: -self.forest_.score_samples(self.scaler_.transform(X)), 1)


class RandomForestIsolator(_Windowed):
    """Random-forest classifier of windows: detection ``1 - P(healthy)`` and the fault class.

    Parameters
    ----------
    n_estimators : int, default 100
    max_depth : int or None, default 12
    **kwargs
        See :class:`_Windowed`.

    Attributes
    ----------
    classes_ : ndarray of str
        Classes seen in training (``"healthy"`` first).
    """

    name = "random-forest"
    summary = "random forest on windowed features (detection 1 - P(healthy), isolation)"
    isolating = True
    score_kind = "probability"

    def __init__(self, *, n_estimators: int = 100, max_depth: int | None = 12, **kwargs) -> None:
        super().__init__(**kwargs)
        self.n_estimators = n_estimators
        self.max_depth = max_depth

    @property
    def channels(self) -> tuple[str, ...]:
        if hasattr(self, "classes_"):
            return tuple(f"p_{c}" for c in self.classes_)
        return ("p_faulty",)

    def _fit(self, runs: Runs) -> None:
        X, labels = self._training_matrix(runs)
        classes = sorted(set(labels.tolist()) - {HEALTHY})
        if not classes or HEALTHY not in set(labels.tolist()):
            raise NotApplicableError(f"diagnoser {self.name!r} needs healthy and faulty training runs")
        self.classes_ = np.array([HEALTHY] + classes)
        self.forest_ = RandomForestClassifier(
            n_estimators=int(self.n_estimators), max_depth=self.max_depth, class_weight="balanced",
            random_state=self.random_state, n_jobs=1).fit(X, labels)
        order = [list(self.forest_.classes_).index(c) for c in self.classes_]
        self._order = np.array(order)

    def _score_channels(self, runs: Runs) -> np.ndarray:
        self._check_fitted("forest_")
        return self._apply(runs, lambda X: self.forest_.predict_proba(X)[:, self._order], len(self.classes_))

    def _combine(self, channel_scores: np.ndarray) -> np.ndarray:
        p = channel_scores[:, :, 0]
        return np.where(np.isneginf(p), -np.inf, 1.0 - p)

    def isolation_vocabulary(self) -> tuple[str, ...]:
        """``classes_``: ``"healthy"`` and the fault classes seen in training."""
        self._check_fitted("classes_")
        return tuple(str(c) for c in self.classes_)

    def true_class(self, runs: Runs) -> np.ndarray:
        """The campaign ``fault_class`` of every run (a class absent from training is outside the vocabulary)."""
        return np.asarray(runs.labels["fault_class"]).astype(str)

    def predict_class(self, runs: Runs) -> np.ndarray:
        """``"healthy"`` until the alarm, then the most probable faulty class."""
        self._check_fitted("forest_", "threshold_")
        ch = self.score_channels(runs)
        alarm = self.decide(self._arm(self._combine(ch), runs), runs.time_s).astype(bool)
        faulty = np.nan_to_num(ch[:, :, 1:], nan=-1.0, neginf=-1.0)
        best = self.classes_[1:][np.argmax(faulty, axis=2)]
        return np.where(alarm, best, HEALTHY)
