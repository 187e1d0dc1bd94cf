"""The diagnoser contract shared by model-based and learned fault diagnosers.

In the spirit of scikit-learn's outlier detectors (``EllipticEnvelope``,
``IsolationForest``):

* hyperparameters are keyword arguments of ``__init__``, stored unchanged;
  :meth:`Diagnoser.get_params` / :meth:`Diagnoser.set_params` read and set them with
  scikit-learn's semantics (``deep``, ``name__sub`` for nested parameters), so that
  :func:`sklearn.base.clone` and scikit-learn's model-selection tools work on every
  diagnoser; :func:`ehadata.diagnosers.params.parse_param` types a ``NAME=VALUE`` text
  (the CLI's ``--param``);
* :meth:`Diagnoser.fit` learns from *training-split* runs (each diagnoser takes what it
  needs: the healthy runs for noise levels and models of normal behaviour, all runs for a
  classifier) and then sets the alarm threshold ``threshold_`` on healthy calibration
  runs; learned state ends in ``_``;
* :meth:`Diagnoser.score` is a per-sample score ``s[i, k]`` (run ``i``, sample ``k``),
  higher = more faulty (like ``score_samples`` of an outlier detector, with the sign
  turned so that high is abnormal), NaN after a run diverged and ``-inf`` before the
  arming time ``arm_s`` (the start-up transient, docs/model.md [DEF-18]); ``score_kind``
  declares its range (:data:`ehadata.metrics.SCORE_KINDS`);
  :meth:`Diagnoser.score_channels` gives one score per fault channel;
* :meth:`Diagnoser.decide` turns scores into alarms with the threshold, a dwell and
  hysteresis (:func:`ehadata.metrics.decision.alarm_sequence`), latched if ``latch``
  (the thesis's alarms latch, (4.16));
* isolating diagnosers also give :meth:`Diagnoser.predict_class`, the fault class at every
  sample, declare their class vocabulary (:meth:`Diagnoser.isolation_vocabulary`) and give
  each run's true class in it (:meth:`Diagnoser.true_class`);
* diagnosers that estimate the fault size list the ground-truth signals they estimate in
  ``size_quantities`` and give :meth:`Diagnoser.estimate_size`, one estimate per sample in
  the unit of that truth signal (compared with it by
  :func:`ehadata.metrics.size_estimation_report`).

``requires`` lists the stored signals a diagnoser needs; on data without them every
method raises :class:`~ehadata.errors.NotApplicableError` naming what is missing.

Threshold rules (see :mod:`ehadata.metrics.thresholds`): ``threshold=None`` picks the
smallest threshold whose false-alarm rate on the healthy calibration runs is at most
``target_far`` (:class:`~ehadata.metrics.FalseAlarmQuantile`, per run or per sample as
``far_per`` says, with the dwell applied). A ``target_far`` below ``1/(n+1)`` with ``n``
calibration runs (samples) cannot be certified and is refused; ``target_far=None`` (the
default) uses 0.01 when ``n >= 99`` and the smallest certifiable target ``1/(n+1)``
otherwise (the largest calibration peak). A float is a fixed threshold; any object with
``select(calibration_scores, time_s)`` (``ThesisMargin``, ``KSigma``...) is applied to
the calibration scores from ``arm_s`` on, unless it assumes an unbounded residual and the
score is bounded. ``threshold_rule_`` says in words what was applied.
"""

from __future__ import annotations

import inspect
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator

from ehadata.diagnosers.runs import HEALTHY, Runs
from ehadata.errors import ConfigError, NotApplicableError, bad_value
from ehadata.metrics import (DEFAULT_TARGET_FAR, FalseAlarmQuantile, Fixed, alarm_sequence, check_certifiable,
                             check_rule_applies, check_score_kind, default_target_far, smallest_certifiable_far)

FAR_PER = ("run", "sample")
#: Runs scored together by :meth:`Diagnoser.score` (and predicted together by the evaluation).
SCORE_BLOCK_RUNS = 32


class NotFittedError(NotApplicableError):
    """A method that needs learned state was called before :meth:`Diagnoser.fit`."""


class Diagnoser(BaseEstimator):
    """Base class of every diagnoser.

    A scikit-learn estimator (tags, ``clone``, the HTML display of notebooks); the
    hyperparameters are those of ``__init__`` of the class and of its bases
    (:meth:`param_signature`), so that subclasses pass the common ones on with ``**common``.

    Parameters
    ----------
    threshold : None, float or threshold rule, default None
        How ``fit`` sets ``threshold_`` (see the module docstring).
    target_far : float or None, default None
        Target false-alarm rate of the quantile rule, in (0, 1), refused below ``1/(n+1)``;
        None: 0.01, or ``1/(n+1)`` when the ``n`` calibration runs cannot certify 0.01.
    far_per : {"run", "sample"}, default "run"
        Whether ``target_far`` is a fraction of healthy runs with an alarm, or of healthy
        samples with the alarm on.
    dwell_s : float, default 0.02
        The score must exceed the threshold this long before the alarm comes on [s]
        (tau_mu of docs/model.md [DEF-17]).
    hysteresis : float, default 0.0
        Relative hysteresis of the switch-off level, in [0, 1).
    arm_s : float, default 1.0
        No alarm before this time [s], counted from the first sample (start-up transient,
        docs/model.md [DEF-18]).
    latch : bool, default True
        Once on, the alarm stays on (as the thesis's FDTDE flag).

    Attributes
    ----------
    threshold_ : float
        The alarm threshold set by :meth:`fit`.
    threshold_rule_ : str
        The rule applied, in words (with the target and the number of calibration runs).
    target_far_ : float
        The false-alarm target applied by the quantile rule (NaN for other rules).
    n_calibration_runs_ : int
        Healthy runs the threshold was calibrated on.
    smallest_certifiable_far_ : float
        ``1/(n+1)`` of those runs (per ``far_per``; NaN with a fixed threshold).
    calibration_far_ : float
        The false-alarm rate (per ``far_per``) of ``threshold_`` on those runs.
    calibration_index_ : ndarray of int, shape (n_calibration_runs_,)
        Their run numbers in the source (unset with a fixed threshold).
    calibration_scores_ : ndarray, shape (n_calibration_runs_, n_time)
        Their detection scores (:meth:`score`).
    """

    #: Registry name.
    name: ClassVar[str] = ""
    #: Does :meth:`predict_class` exist?
    isolating: ClassVar[bool] = False
    #: Does :meth:`fit` learn a model beyond the threshold?
    learned: ClassVar[bool] = False
    #: One line for reports.
    summary: ClassVar[str] = ""
    #: Ground-truth signals (``truth_*``) that :meth:`estimate_size` estimates.
    size_quantities: ClassVar[tuple[str, ...]] = ()
    #: What the detection score is: a key of :data:`ehadata.metrics.SCORE_KINDS`.
    score_kind: ClassVar[str] = "residual"

    def __init__(self, *, threshold=None, target_far: float | None = None, far_per: str = "run",
                 dwell_s: float = 0.02, hysteresis: float = 0.0, arm_s: float = 1.0,
                 latch: bool = True) -> None:
        self.threshold = threshold
        self.target_far = target_far
        self.far_per = far_per
        self.dwell_s = dwell_s
        self.hysteresis = hysteresis
        self.arm_s = arm_s
        self.latch = latch

    # ------------------------------------------------------------------ parameters
    @classmethod
    def _param_names(cls) -> list[str]:
        """Keyword-only ``__init__`` parameters of the class and of every base class."""
        return list(cls.param_signature())

    @classmethod
    def param_signature(cls) -> dict[str, inspect.Parameter]:
        """Every hyperparameter's :class:`inspect.Parameter` (default, annotation), by name."""
        out: dict[str, inspect.Parameter] = {}
        for klass in cls.__mro__:
            if klass is object:
                continue
            for p in inspect.signature(klass.__init__).parameters.values():
                if p.kind == p.KEYWORD_ONLY and p.name not in out:
                    out[p.name] = p
        return out

    def get_params(self, deep: bool = True) -> dict:
        """Hyperparameters as given to ``__init__`` (scikit-learn's ``get_params``).

        With ``deep``, a parameter that itself has ``get_params`` also contributes its own
        parameters as ``name__sub``.
        """
        out = {}
        for n in self._param_names():
            v = getattr(self, n)
            if deep and hasattr(v, "get_params") and not isinstance(v, type):
                out.update((f"{n}__{k}", sub) for k, sub in v.get_params().items())
            out[n] = v
        return out

    def set_params(self, **params) -> "Diagnoser":
        """Set hyperparameters (``name`` or nested ``name__sub``), refusing unknown names; returns ``self``."""
        known = self._param_names()
        nested: dict[str, dict] = {}
        for k, v in params.items():
            top, _, sub = k.partition("__")
            if top not in known:
                raise ConfigError(f"{top} is not a parameter of diagnoser {self.name!r}; "
                                  f"allowed: {', '.join(known)}")
            if sub:
                nested.setdefault(top, {})[sub] = v
            else:
                setattr(self, k, v)
        for top, sub in nested.items():
            inner = getattr(self, top)
            if not hasattr(inner, "set_params"):
                raise ConfigError(f"{self.name}.{top} has no parameters to set; got {', '.join(sub)}")
            inner.set_params(**sub)
        return self

    def __repr__(self) -> str:
        own = ", ".join(f"{k}={v!r}" for k, v in self.get_params(deep=False).items())
        return f"{type(self).__name__}({own})"

    def _check_common(self) -> None:
        check_score_kind(self.name, self.score_kind)
        t = self.target_far
        if t is not None and (isinstance(t, bool) or not isinstance(t, (int, float)) or not 0.0 < float(t) < 1.0):
            raise bad_value(f"{self.name}.target_far", "a float in (0, 1) or None", t)
        if self.far_per not in FAR_PER:
            raise bad_value(f"{self.name}.far_per", "one of 'run', 'sample'", self.far_per)
        for field in ("dwell_s", "arm_s"):
            v = getattr(self, field)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise bad_value(f"{self.name}.{field}", "a finite float >= 0 [s]", v)
        h = self.hysteresis
        if isinstance(h, bool) or not isinstance(h, (int, float)) or not 0.0 <= h < 1.0:
            raise bad_value(f"{self.name}.hysteresis", "a float in [0, 1)", h)

    # ------------------------------------------------------------------ applicability
    @property
    def requires(self) -> tuple[str, ...]:
        """Stored signals this diagnoser needs."""
        return ()

    @property
    def channels(self) -> tuple[str, ...]:
        """Names of the channels of :meth:`score_channels`."""
        return ("score",)

    def check_applicable(self, runs: Runs) -> None:
        """Raise :class:`NotApplicableError` if ``runs`` lack a required signal."""
        runs.require(self.requires, self.name)

    def _check_fitted(self, *attrs: str) -> None:
        for a in attrs or ("threshold_",):
            if not hasattr(self, a):
                raise NotFittedError(f"diagnoser {self.name!r} is not fitted; call fit(runs) "
                                     "on training runs first")

    # ------------------------------------------------------------------ fitting
    def fit(self, runs: Runs) -> "Diagnoser":
        """Learn from training runs, then set ``threshold_`` on healthy calibration runs.

        Parameters
        ----------
        runs : Runs
            Training-split runs. Diverged runs are left out; detection-only diagnosers use
            only the healthy ones.

        Returns
        -------
        self
        """
        self._check_common()
        self.check_applicable(runs)
        usable = runs.subset(runs.ok)
        model_runs, calib_runs = self._split_for_calibration(usable)
        self._fit(model_runs)
        self._calibrate(calib_runs)
        return self

    def _split_for_calibration(self, runs: Runs) -> tuple[Runs, Runs]:
        """Runs to learn the model from, and healthy runs to calibrate the threshold on.

        Model-based diagnosers use every healthy run for both (their "model" is the
        physics; ``fit`` only learns noise levels). Learned ones override this to keep
        the two sets of runs disjoint.
        """
        return runs, runs.subset(runs.healthy)

    def _fit(self, runs: Runs) -> None:
        """Learn the model (subclasses)."""

    def _calibrate(self, healthy: Runs) -> None:
        rule = self.threshold
        if rule is not None and not hasattr(rule, "select"):
            rule = Fixed(value=float(rule))
        if isinstance(rule, Fixed):
            self.threshold_ = float(rule.value)
            self.threshold_rule_ = rule.describe()
            self.target_far_ = float("nan")
            self.n_calibration_runs_ = 0
            self.smallest_certifiable_far_ = float("nan")
            self.calibration_far_ = float("nan")
            return
        if rule is not None:
            check_rule_applies(rule, self.score_kind, repr(self.name))
        if len(healthy) == 0:
            raise NotApplicableError(
                f"diagnoser {self.name!r}: no healthy run that did not diverge to calibrate the "
                "threshold on; give a fixed threshold or include healthy training runs")
        t = healthy.time_s
        k0 = int(np.searchsorted(t, t[0] + self.arm_s - 1e-9 * healthy.dt_s))
        if k0 >= t.shape[0] - 1:
            raise NotApplicableError(f"diagnoser {self.name!r}: arm_s = {self.arm_s} s leaves "
                                     f"no calibration sample in a {t[-1] - t[0]:.6g} s record")
        s = self.score(healthy)
        self._check_finite_calibration(s, healthy, k0)
        n_units = len(healthy) if self.far_per == "run" else len(healthy) * (t.shape[0] - k0)
        self.smallest_certifiable_far_ = smallest_certifiable_far(n_units)
        if rule is None:
            target = self._quantile_target(n_units)
            rule = FalseAlarmQuantile(target_far=target, per=self.far_per, dwell_s=float(self.dwell_s))
            self.target_far_ = target
            self.threshold_rule_ = self._quantile_rule_text(target, n_units)
        else:
            self.target_far_ = float("nan")
            self.threshold_rule_ = f"{_describe(rule)} ({len(healthy)} calibration runs)"
        self.threshold_ = float(rule.select(s[:, k0:], t[k0:]))
        self.n_calibration_runs_ = len(healthy)
        # kept so that an evaluation does not score the same runs again (EKF/UKF: seconds per run)
        self.calibration_index_ = np.asarray(healthy.index).copy()
        self.calibration_scores_ = s
        alarm = self.decide(s, healthy.time_s)
        on = alarm[:, k0:].astype(bool)
        self.calibration_far_ = float(on.any(axis=1).mean() if self.far_per == "run" else on.mean())

    def _quantile_target(self, n_units: int) -> float:
        """The target of the quantile rule: ``target_far`` (refused if uncertifiable) or the default."""
        if self.target_far is None:
            return default_target_far(n_units)
        target = float(self.target_far)
        check_certifiable(target, n_units, self.far_per)
        return target

    def _quantile_rule_text(self, target: float, n_units: int) -> str:
        units = f"{n_units} calibration {'runs' if self.far_per == 'run' else 'samples'}"
        head = (f"false-alarm quantile per {self.far_per} at the target {target:.3g}" if self.target_far is not None
                else (f"default: false-alarm quantile per {self.far_per} at the target {target:.3g}"
                      if target == DEFAULT_TARGET_FAR else
                      f"default: false-alarm quantile per {self.far_per} at the smallest certifiable target "
                      f"1/(n+1) = {target:.3g} (the default {DEFAULT_TARGET_FAR:g} needs at least "
                      f"{int(round(1 / DEFAULT_TARGET_FAR)) - 1})"))
        largest = " = the largest calibration peak" if int(np.floor(target * n_units)) == 0 else ""
        return f"{head}, {units}, dwell {self.dwell_s:g} s{largest}"

    def _check_finite_calibration(self, s: np.ndarray, healthy: Runs, k0: int) -> None:
        """Refuse NaN scores on healthy runs that did not diverge: the diagnoser failed there."""
        bad = np.isnan(s[:, k0:])
        if bad.any():
            rows = np.flatnonzero(bad.any(axis=1))
            i = int(rows[0])
            t_bad = float(healthy.time_s[k0 + int(np.argmax(bad[i]))])
            raise NotApplicableError(
                f"diagnoser {self.name!r}: its score is NaN on {rows.size} of {len(healthy)} healthy calibration "
                f"runs that did not diverge (run {int(healthy.index[i])} from t = {t_bad:.6g} s): the diagnoser "
                "itself failed there")

    # ------------------------------------------------------------------ scoring
    def _score_channels(self, runs: Runs) -> np.ndarray:
        """Raw per-channel scores ``(n_runs, n_time, n_channels)`` (subclasses)."""
        raise NotImplementedError

    def _combine(self, channel_scores: np.ndarray) -> np.ndarray:
        """Detection score from the channel scores; default: the largest channel."""
        return np.max(channel_scores, axis=2)

    def _arm(self, s: np.ndarray, runs: Runs) -> np.ndarray:
        s = np.array(s, dtype=np.float64, copy=True)
        pre = runs.time_s < runs.time_s[0] + self.arm_s - 1e-9 * runs.dt_s
        s[:, pre, ...] = np.where(np.isnan(s[:, pre, ...]), np.nan, -np.inf)
        return s

    def score_channels(self, runs: Runs) -> np.ndarray:
        """Per-channel scores, shape ``(n_runs, n_time, n_channels)``, higher = more faulty.

        Channels are named by :attr:`channels`. NaN after divergence, ``-inf`` before
        ``arm_s``.
        """
        self.check_applicable(runs)
        return self._arm(self._score_channels(runs), runs)

    def score(self, runs: Runs) -> np.ndarray:
        """Detection score, shape ``(n_runs, n_time)``, higher = more faulty.

        Runs are scored in blocks of :data:`SCORE_BLOCK_RUNS` (every diagnoser scores each
        run on its own), so that the signals read and the intermediate arrays are those of
        one block, whatever the number of runs.
        """
        self.check_applicable(runs)
        n = len(runs)
        if n <= SCORE_BLOCK_RUNS:
            return self._arm(self._combine(self._score_channels(runs)), runs)
        out = np.empty((n, runs.time_s.shape[0]))
        for a in range(0, n, SCORE_BLOCK_RUNS):
            block = runs.subset(np.arange(a, min(a + SCORE_BLOCK_RUNS, n)))
            out[a:a + len(block)] = self._arm(self._combine(self._score_channels(block)), block)
        return out

    # ------------------------------------------------------------------ decisions
    def decide(self, scores, time_s: np.ndarray | None = None, *,
               threshold: float | None = None) -> np.ndarray:
        """Alarms ``(n_runs, n_time)`` of int8 from scores (or from runs, scored first).

        Parameters
        ----------
        scores : ndarray of shape (n_runs, n_time), or Runs
        time_s : ndarray of shape (n_time,), optional
            Required with an array of scores.
        threshold : float, optional
            Default ``threshold_``.
        """
        if isinstance(scores, Runs):
            time_s = scores.time_s
            scores = self.score(scores)
        if time_s is None:
            raise ConfigError("decide(scores, time_s): time_s is required with an array of scores")
        if threshold is None:
            self._check_fitted("threshold_")
            threshold = self.threshold_
        alarm = alarm_sequence(scores, float(threshold), dwell_s=float(self.dwell_s),
                               time_s=time_s, hysteresis=float(self.hysteresis))
        if self.latch:
            alarm = np.maximum.accumulate(alarm, axis=1)
        return alarm

    def predict_class(self, runs: Runs) -> np.ndarray:
        """Isolated class per sample, ``(n_runs, n_time)`` of str (``"healthy"`` until an alarm).

        Every value is a class of :meth:`isolation_vocabulary`.
        """
        raise NotApplicableError(f"diagnoser {self.name!r} detects but does not isolate faults")

    def isolation_vocabulary(self) -> tuple[str, ...]:
        """The classes :meth:`predict_class` can give, ``"healthy"`` first."""
        raise NotApplicableError(f"diagnoser {self.name!r} detects but does not isolate faults")

    def true_class(self, runs: Runs) -> np.ndarray:
        """Each run's true class in this diagnoser's vocabulary, ``(n_runs,)`` of str.

        A run whose fault the diagnoser cannot name gets a class outside
        :meth:`isolation_vocabulary` (so that it counts as wrongly isolated).
        """
        raise NotApplicableError(f"diagnoser {self.name!r} detects but does not isolate faults")

    def estimate_size(self, runs: Runs) -> dict[str, np.ndarray]:
        """Fault-size estimates, one ``(n_runs, n_time)`` array per name of ``size_quantities``.

        Each is in the unit of the truth signal it is named after, NaN where the diagnoser
        gives no estimate.
        """
        raise NotApplicableError(f"diagnoser {self.name!r} does not estimate a fault size")


def _describe(rule) -> str:
    """A threshold rule in words (its ``describe()``, else its ``repr``)."""
    return rule.describe() if hasattr(rule, "describe") else repr(rule)


def hold(values: np.ndarray, at_idx: np.ndarray, n_time: int, *, fill: float = -np.inf) -> np.ndarray:
    """Sample-and-hold values computed at sample indices ``at_idx`` onto the full grid.

    ``out[..., k] = values[..., j]`` for ``at_idx[j] <= k < at_idx[j + 1]``, ``fill``
    before ``at_idx[0]``. Causal: a value is used only from the sample it was computed at.

    Parameters
    ----------
    values : ndarray, shape (n_runs, n_points[, n_channels])
    at_idx : ndarray of int, shape (n_points,), increasing
    n_time : int
    """
    pos = np.searchsorted(at_idx, np.arange(n_time), side="right") - 1
    out = values[:, np.maximum(pos, 0), ...].astype(np.float64)
    out[:, pos < 0, ...] = fill
    return out


__all__ = ["Diagnoser", "NotFittedError", "HEALTHY", "hold"]
