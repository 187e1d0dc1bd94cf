"""MiniRocket baseline: random-convolution features of raw signal windows and a linear classifier.

MiniRocket [1]_ turns a multichannel window into the proportions of positive values (PPV)
of its convolutions with 84 fixed length-9 kernels at several dilations, against biases
drawn from quantiles of the convolutions of training windows: ``n_features`` numbers in
[0, 1] per window. A linear classifier on those features is the standard strong baseline
of time-series classification; here it is a multinomial logistic regression on the
standardised features, which gives class probabilities (ridge regression, the other
classifier of [1]_, does not).

:class:`MiniRocketIsolator`, registry name ``minirocket``:

* **windows** -- the tracking error ``r - y`` [mm] (``y`` without a stored reference), the
  measured velocity [mm/s] and load pressure [bar] and the valve command [V] over
  ``window_s``, averaged over blocks of ``decimation`` samples (an anti-alias filter that
  makes the transform ``decimation`` times cheaper), each channel standardised with the mean
  and standard deviation of the training windows;
* **fit** -- like the other learned baselines (:mod:`ehadata.diagnosers.learned`), the
  healthy training runs are split per run (``calibration_fraction``, seeded) into runs to
  learn from and runs to calibrate the threshold on; the model learns from
  ``max_train_windows`` windows ending at samples drawn at random (seeded) from ``arm_s`` on
  in the healthy *and* faulty learning runs (random ends cover every phase of the
  reference), each labelled with the class of its last sample
  (:meth:`~ehadata.diagnosers.Runs.sample_class`: the run's class from its onset on),
  classes weighted inversely to their frequency;
* **score** -- the windows ending every ``hop_s`` are classified, and the probabilities are
  held until the next window (:func:`~ehadata.diagnosers.base.hold`, causal): channel
  ``p_<class>``; the detection score is ``1 - P(healthy)`` (``score_kind = "probability"``);
* **isolation** -- ``"healthy"`` until the alarm, then the most probable faulty class, in
  the campaign's ``fault_class`` names.

The kernels' weights sum to zero (six of -1, three of 2), so the features ignore a constant
offset of a channel within a window: once a sensor bias has settled, the windows see it only
through the closed loop's response to the biased measurement, never as an offset.

The transform is sktime's ``MiniRocketMultivariate`` (optional extra ``minirocket``:
``pip install 'ehadata[minirocket]'``); the diagnoser stays registered without it and says
how to install it when used.

References
----------
.. [1] A. Dempster, D. F. Schmidt and G. I. Webb, "MiniRocket: a very fast (almost)
   deterministic transform for time series classification", *Proc. 27th ACM SIGKDD
   Conference on Knowledge Discovery and Data Mining*, 248-257, 2021.
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from ehadata.diagnosers.base import Diagnoser, hold
from ehadata.diagnosers.runs import HEALTHY, Runs
from ehadata.errors import NotApplicableError, bad_value
from ehadata.learning.windows import take_windows, window_starts

SIGNALS = ("measured_position_m", "measured_velocity_m_s", "measured_load_pressure_pa", "valve_voltage_v")
SCALES = (1e3, 1e3, 1e-5, 1.0)     # mm, mm/s, bar, V
#: Windows transformed at a time when scoring (bounds the feature matrix in memory).
SCORE_BLOCK = 2048


def _transformer_class():
    try:
        from sktime.transformations.rocket import MiniRocketMultivariate
    except ImportError:
        raise NotApplicableError("diagnoser 'minirocket' needs sktime: pip install 'ehadata[minirocket]'") from None
    return MiniRocketMultivariate


def _positive_int(who: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise bad_value(who, f"an integer >= {minimum}", value)
    return int(value)


def _positive_float(who: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
        raise bad_value(who, "a finite float > 0", value)
    return float(value)


class MiniRocketIsolator(Diagnoser):
    """MiniRocket features of signal windows and a logistic regression over the classes.

    Parameters
    ----------
    window_s : float, default 0.2
        Window length [s]: ``decimation`` times at least 9 recording intervals.
    decimation : int, default 4
        Each window is averaged over blocks of this many samples before the transform
        (an anti-alias filter; at 1 kHz the transform sees 250 Hz).
    hop_s : float, default 0.05
        Hop between scored windows [s].
    n_features : int, default 1008
        MiniRocket features (rounded down to a multiple of 84 by the transform, at least 84).
    max_dilations_per_kernel : int, default 32
    C : float, default 1.0
        Inverse L2 regularisation of the logistic regression (on standardised features).
    calibration_fraction : float, default 0.5
        Fraction of the healthy training runs kept out of the model to calibrate the
        threshold on (per run).
    max_train_windows : int, default 8000
        Training windows (at most; seeded draw of their end samples).
    random_state : int, default 0
        Seed of the run split, the subsample, the transform and the classifier.
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.

    Attributes
    ----------
    classes_ : ndarray of str
        Classes seen in training (``"healthy"`` first).
    transform_ : sktime MiniRocketMultivariate
        The fitted transform.
    classifier_ : sklearn.pipeline.Pipeline
        ``StandardScaler`` then ``LogisticRegression``.
    channel_mean_, channel_scale_ : ndarray, shape (4,)
        Per-channel standardisation of the windows.
    fitted_runs_, calibration_runs_ : ndarray of int
        Source indices of the runs learned from and of the healthy calibration runs.
    n_train_windows_ : int

    Notes
    -----
    The class probabilities of the last selection of runs scored are kept, so that
    :meth:`predict_class` after :meth:`score` on the same :class:`Runs` object does not
    transform every window again. Fitting and scoring run the linear algebra on one thread
    (``threadpoolctl``), so the numbers do not depend on the machine's thread count.
    """

    name = "minirocket"
    summary = "MiniRocket features of signal windows + logistic regression (detection 1 - P(healthy), isolation)"
    isolating = True
    learned = True
    score_kind = "probability"

    def __init__(self, *, window_s: float = 0.2, decimation: int = 4, hop_s: float = 0.05,
                 n_features: int = 1008, max_dilations_per_kernel: int = 32, C: float = 1.0,
                 calibration_fraction: float = 0.5, max_train_windows: int = 8000, random_state: int = 0,
                 **common) -> None:
        super().__init__(**common)
        self.window_s = window_s
        self.decimation = decimation
        self.hop_s = hop_s
        self.n_features = n_features
        self.max_dilations_per_kernel = max_dilations_per_kernel
        self.C = C
        self.calibration_fraction = calibration_fraction
        self.max_train_windows = max_train_windows
        self.random_state = random_state

    @property
    def requires(self) -> tuple[str, ...]:
        return SIGNALS

    @property
    def channels(self) -> tuple[str, ...]:
        if hasattr(self, "classes_"):
            return tuple(f"p_{c}" for c in self.classes_)
        return ("p_faulty",)

    # ------------------------------------------------------------------ windows
    def _samples(self, runs: Runs, seconds: float, who: str, minimum: int) -> int:
        n = int(round(_positive_float(f"{self.name}.{who}", seconds) / runs.dt_s))
        if n < minimum:
            raise bad_value(f"{self.name}.{who}", f"at least {minimum} recording intervals "
                                                  f"({minimum * runs.dt_s:g} s)", seconds)
        return n

    def _window_samples(self, runs: Runs) -> tuple[int, int]:
        """``(W, d)``: window length in samples, a multiple of the decimation ``d``."""
        d = _positive_int(f"{self.name}.decimation", self.decimation, 1)
        W = self._samples(runs, self.window_s, "window_s", 9 * d)
        return W - W % d, d

    def _signals(self, runs: Runs) -> np.ndarray:
        """The four channels, ``(n_runs, n_time, 4)``, in mm, mm/s, bar and V."""
        y = runs.signal(SIGNALS[0]) * SCALES[0]
        e = runs.signal("reference_position_m") * SCALES[0] - y if "reference_position_m" in runs.names else y
        rest = [runs.signal(n) * s for n, s in zip(SIGNALS[1:], SCALES[1:])]
        return np.stack([e] + rest, axis=2)

    def _ends(self, runs: Runs, hop: int, W: int) -> np.ndarray:
        """Window end indices every ``hop`` samples from ``W - 1``, from the last one at or before ``arm_s``."""
        ends = window_starts(runs.time_s.shape[0], W, hop) + W - 1
        if ends.size == 0:
            raise NotApplicableError(f"diagnoser {self.name!r}: window_s = {self.window_s} s is longer than the "
                                     f"{runs.time_s[-1] - runs.time_s[0]:.6g} s record")
        k_arm = int(np.searchsorted(runs.time_s, runs.time_s[0] + self.arm_s - 1e-9 * runs.dt_s))
        first = max(0, int(np.searchsorted(ends, k_arm, side="right")) - 1)
        return ends[first:]

    @staticmethod
    def _windows(signals: np.ndarray, ends: np.ndarray, W: int, d: int) -> np.ndarray:
        """Windows ending at ``ends``, block-averaged by ``d``: ``(n_runs * len(ends), 4, W // d)``."""
        X = take_windows(signals, ends - W + 1, W)                                # (n, n_win, 4, W)
        X = X.reshape(X.shape[0] * X.shape[1], X.shape[2], W // d, d).mean(axis=3, dtype=np.float64)
        return X.astype(np.float32)

    def _standardised(self, x: np.ndarray) -> np.ndarray:
        return ((x - self.channel_mean_[None, :, None]) / self.channel_scale_[None, :, None]).astype(np.float32)

    # ------------------------------------------------------------------ fitting
    def _split_for_calibration(self, runs: Runs):
        f = self.calibration_fraction
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0.0 < f < 1.0:
            raise bad_value(f"{self.name}.calibration_fraction", "a float in (0, 1)", f)
        healthy = np.flatnonzero(runs.healthy)
        if healthy.size < 2:
            raise NotApplicableError(f"diagnoser {self.name!r} needs at least 2 healthy training runs "
                                     f"(one to learn from, one to calibrate on); got {healthy.size}")
        perm = np.random.default_rng(self.random_state).permutation(healthy)
        n_cal = min(healthy.size - 1, max(1, int(round(f * healthy.size))))
        cal = np.sort(perm[:n_cal])
        model = np.setdiff1d(np.arange(len(runs)), cal)
        self.fitted_runs_ = runs.index[model]
        self.calibration_runs_ = runs.index[cal]
        return runs.subset(model), runs.subset(cal)

    def _training_windows(self, runs: Runs, W: int, d: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``n`` windows ending at samples drawn at random (seeded) from ``arm_s`` on, and their classes.

        Random ends, not a fixed hop: windows at every phase of the reference and of the
        scoring hop are learned from.
        """
        t = runs.time_s
        k0 = max(W - 1, int(np.searchsorted(t, t[0] + self.arm_s - 1e-9 * runs.dt_s)))
        n_end = t.shape[0] - k0
        if n_end <= 0:
            raise NotApplicableError(f"diagnoser {self.name!r}: no {self.window_s} s window ends after arm_s = "
                                     f"{self.arm_s} s in a {t[-1] - t[0]:.6g} s record")
        total = len(runs) * n_end
        pick = np.sort(np.random.default_rng(self.random_state).choice(total, min(n, total), replace=False))
        run, end = pick // n_end, k0 + pick % n_end
        labels = runs.sample_class()[run, end]
        sig = self._signals(runs)
        X = sig[run[:, None], end[:, None] + np.arange(1 - W, 1)[None, :]]          # (n, W, 4)
        X = X.reshape(X.shape[0], W // d, d, X.shape[2]).mean(axis=2).transpose(0, 2, 1).astype(np.float32)
        ok = np.isfinite(X).all(axis=(1, 2))
        return X[ok], labels[ok]

    def _fit(self, runs: Runs) -> None:
        with threadpool_limits(1):
            self._fit_single_thread(runs)

    def _fit_single_thread(self, runs: Runs) -> None:
        from sklearn.linear_model import LogisticRegression
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler

        transformer = _transformer_class()
        W, d = self._window_samples(runs)
        n_features = _positive_int(f"{self.name}.n_features", self.n_features, 84)
        max_dil = _positive_int(f"{self.name}.max_dilations_per_kernel", self.max_dilations_per_kernel, 1)
        max_windows = _positive_int(f"{self.name}.max_train_windows", self.max_train_windows, 10)
        C = _positive_float(f"{self.name}.C", self.C)
        X, labels = self._training_windows(runs, W, d, max_windows)
        classes = sorted(set(labels.tolist()) - {HEALTHY})
        if not classes or HEALTHY not in set(labels.tolist()):
            raise NotApplicableError(f"diagnoser {self.name!r} needs healthy and faulty training runs")
        self.classes_ = np.array([HEALTHY] + classes)
        self.channel_mean_ = X.mean(axis=(0, 2), dtype=np.float64)
        self.channel_scale_ = np.maximum(X.std(axis=(0, 2), dtype=np.float64), 1e-12)
        Z = self._standardised(X)
        global_rng = np.random.get_state()      # the transform seeds numpy's global generator
        try:
            self.transform_ = transformer(num_kernels=n_features, max_dilations_per_kernel=max_dil, n_jobs=1,
                                          random_state=int(self.random_state)).fit(Z)
        finally:
            np.random.set_state(global_rng)
        F = np.asarray(self.transform_.transform(Z), dtype=np.float64)
        self.classifier_ = make_pipeline(
            StandardScaler(),
            LogisticRegression(C=C, class_weight="balanced", max_iter=1000, random_state=int(self.random_state)),
        ).fit(F, labels)
        fitted = list(self.classifier_.classes_)
        self._order = np.array([fitted.index(c) for c in self.classes_])
        self.n_train_windows_ = int(X.shape[0])
        self._memo = None

    # ------------------------------------------------------------------ scoring
    def _probabilities(self, windows: np.ndarray) -> np.ndarray:
        """Class probabilities ``(n, n_classes)`` of windows ``(n, 4, L)`` (NaN rows for non-finite windows)."""
        out = np.full((windows.shape[0], len(self.classes_)), np.nan)
        ok = np.flatnonzero(np.isfinite(windows).all(axis=(1, 2)))
        with threadpool_limits(1):
            for b in range(0, ok.size, SCORE_BLOCK):
                rows = ok[b:b + SCORE_BLOCK]
                F = np.asarray(self.transform_.transform(self._standardised(windows[rows])), dtype=np.float64)
                out[rows] = self.classifier_.predict_proba(F)[:, self._order]
        return out

    def _score_channels(self, runs: Runs) -> np.ndarray:
        self._check_fitted("classifier_")
        W, d = self._window_samples(runs)
        hop = self._samples(runs, self.hop_s, "hop_s", 1)
        key = (runs, self.classifier_, W, d, hop, self.arm_s)
        memo = getattr(self, "_memo", None)
        if memo is not None and all(a is b or a == b for a, b in zip(memo[0], key)):
            return memo[1]
        ends = self._ends(runs, hop, W)
        p = np.empty((len(runs), ends.size, len(self.classes_)))
        per_block = max(1, SCORE_BLOCK // ends.size)
        for r0 in range(0, len(runs), per_block):
            block = np.arange(r0, min(r0 + per_block, len(runs)))
            X = self._windows(self._signals(runs.subset(block)), ends, W, d)
            p[block] = self._probabilities(X).reshape(block.size, ends.size, -1)
        held = hold(p, ends, runs.time_s.shape[0], fill=-np.inf)
        self._memo = (key, held)
        return held

    def _combine(self, channel_scores: np.ndarray) -> np.ndarray:
        p = channel_scores[:, :, 0]
        return np.where(np.isneginf(p), -np.inf, 1.0 - p)

    def predict_class(self, runs: Runs) -> np.ndarray:
        """``"healthy"`` until the alarm, then the most probable faulty class."""
        self._check_fitted("classifier_", "threshold_")
        ch = self.score_channels(runs)
        alarm = self.decide(self._arm(self._combine(ch), runs), runs.time_s).astype(bool)
        faulty = np.nan_to_num(ch[:, :, 1:], nan=-1.0, neginf=-1.0)
        best = self.classes_[1:][np.argmax(faulty, axis=2)]
        return np.where(alarm, best, HEALTHY)

    def isolation_vocabulary(self) -> tuple[str, ...]:
        """``classes_``: ``"healthy"`` and the fault classes seen in training."""
        self._check_fitted("classes_")
        return tuple(str(c) for c in self.classes_)

    def true_class(self, runs: Runs) -> np.ndarray:
        """The campaign ``fault_class`` of every run (a class absent from training is outside the vocabulary)."""
        return np.asarray(runs.labels["fault_class"]).astype(str)

    def __getstate__(self) -> dict:
        parent = getattr(super(), "__getstate__", None)
        state = dict(parent() if parent is not None else self.__dict__)
        state.pop("_memo", None)          # holds the last Runs scored, which do not pickle
        return state


__all__ = ["MiniRocketIsolator"]
