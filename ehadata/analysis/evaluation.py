"""Evaluate a diagnoser on a dataset: fit on training runs, rates on held-out runs.

Protocol (one function, :func:`evaluate`, used by the CLI, the report and the notebooks):

1. the diagnoser is fitted on the runs of the training split (``train``); its threshold is
   chosen on healthy training runs (calibration), by the rule it was given (``threshold``:
   fixed; ``far``: the smallest threshold with a calibration false-alarm rate <= ``far``,
   refused below ``1/(n+1)``; default: the diagnoser's rule, for the quantile rule the
   target 0.01 or, when the ``n`` calibration runs cannot certify it, ``1/(n+1)``); the rule
   actually applied is written out (``Evaluation.rule``);
2. every rate is measured on the *held-out* runs (splits ``validation`` and ``test`` by
   default), which no part of the fit has seen: learned diagnosers are checked to have
   been fitted on none of them;
3. every held-out run gets exactly one outcome (:mod:`ehadata.metrics.detection`:
   ``detected``, ``false_alarm``, ``missed``, ``clean``, or the exclusions
   ``never_reached_onset`` and ``never_armed``), decided on its valid (pre-divergence)
   record; the counts add up to the held-out total;
4. isolating diagnosers are scored in their own class vocabulary
   (:meth:`~ehadata.diagnosers.Diagnoser.true_class`): a run is isolated right when the class
   at the end of its valid record is its true class; missed runs count as wrong;
5. diagnosers that estimate the fault size (``size_quantities``) are compared with the
   stored truth signals from their detection on
   (:func:`~ehadata.metrics.size_estimation_report`), one report per quantity.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import ehadata
from ehadata.diagnosers import DIAGNOSERS, HEALTHY, Diagnoser, Runs, make_diagnoser
from ehadata.errors import ConfigError, NotApplicableError
from ehadata.metrics import (DetectionReport, FalseAlarmQuantile, Fixed, KSigma, RocCurve, SizeEstimationReport,
                             ThesisMargin, bootstrap_ci, check_certifiable, check_rule_applies, confusion_report,
                             default_target_far, detection_report, isolation_report, run_roc, sample_roc,
                             size_estimation_report, wilson_interval)
from ehadata.metrics.detection import DETECTED, FALSE_ALARM, MISSED

PER_RUN_COLUMNS = ("run", "split", "fault_class", "fault_kinds", "magnitude", "alpha_per_s", "status",
                   "diverged_at_s", "onset_s", "outcome", "detected", "false_alarm", "first_alarm_s",
                   "detection_delay_s", "exposure_s", "persistent_detection_s", "fraction_delay_s",
                   "true_class", "isolated_class", "size_quantity", "size_rms_error",
                   "size_final_relative_error")
#: Samples of the per-sample ROC (a constant stride thins larger sets).
MAX_SAMPLE_POINTS = 2_000_000


def open_runs(path) -> tuple[object, Runs]:
    """Open a dataset file and wrap all its runs."""
    from ehadata import open_dataset

    ds = open_dataset(path)
    return ds, Runs.from_dataset(ds)


def split_runs(runs: Runs, train_split: str = "train",
               eval_splits=("validation", "test")) -> tuple[Runs, Runs]:
    """The training and the held-out runs; refuses a file without either (one message for every command)."""
    train = runs.select(split=train_split)
    heldout = runs.select(split=list(eval_splits))
    if len(train) == 0:
        raise NotApplicableError(f"no run of split {train_split!r} to fit and calibrate on")
    if len(heldout) == 0:
        raise NotApplicableError(f"no held-out run (splits {', '.join(eval_splits)}) to evaluate on")
    return train, heldout


def check_far(far: float, n_calibration: int, per: str) -> None:
    """Refuse a target false-alarm rate outside (0, 1), or one the calibration runs cannot certify.

    With ``n`` calibration runs the per-run quantile rule gives an expected false-alarm
    rate ``(floor(far n) + 1) / (n + 1)`` on new runs, which is above ``far`` whenever
    ``far < 1 / (n + 1)``: that target is impossible to promise
    (:func:`ehadata.metrics.check_certifiable`, the diagnoser's own message).
    """
    if isinstance(far, bool) or not isinstance(far, (int, float)) or not 0.0 < far < 1.0:
        raise ConfigError(f"--far must be a float in (0, 1); got {far!r}")
    if per == "run":
        check_certifiable(float(far), n_calibration, per)


def provenance(runs: Runs) -> dict:
    """ehadata version, campaign name and sha256, root seed and file of the runs' source."""
    a = runs.attrs
    return {"ehadata_version": ehadata.__version__, "campaign_name": a.get("campaign_name"),
            "campaign_sha256": a.get("campaign_sha256"), "root_seed": a.get("root_seed"),
            "file": a.get("path")}


def _ci(k: int, n: int) -> list[float]:
    ci = wilson_interval(int(k), int(n))
    return [float(ci.lower), float(ci.upper)]


def _jsonable(v):
    """A hyperparameter as JSON (numbers, str, bool, None, lists), else its repr."""
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, (tuple, list)) and all(x is None or isinstance(x, (bool, int, float, str)) for x in v):
        return list(v)
    return repr(v)


@dataclass(frozen=True, kw_only=True)
class Evaluation:
    """The result of :func:`evaluate`.

    Attributes
    ----------
    name : str
        Diagnoser registry name.
    diagnoser : Diagnoser
        The fitted diagnoser.
    threshold : float
        The alarm threshold.
    rule : str
        The threshold rule applied, in words (``Diagnoser.threshold_rule_``).
    target_far : float
        The false-alarm target the quantile rule applied (NaN for other rules).
    n_calibration_runs : int
        Healthy runs it was calibrated on.
    smallest_certifiable_far : float
        ``1/(n+1)`` for those runs (per ``far_per``).
    calibration_far : float
        Its false-alarm rate there.
    heldout : Runs
        The held-out runs.
    scores : ndarray, shape (n_heldout, n_time)
        Held-out detection scores.
    calibration_scores : ndarray, shape (n_calibration, n_time)
        Scores of the calibration runs (for threshold studies).
    report : DetectionReport
        Detection outcomes and rates on the held-out runs.
    roc, sample_roc : RocCurve or None
        Per-run and per-sample ROC on the held-out runs (None with a single class).
    isolated_class : ndarray of str, shape (n_heldout,)
        Class at the end of each run's valid record (``"faulty"``/``"healthy"`` for
        detection-only diagnosers: ``"faulty"`` when the run has a first alarm).
    true_class : ndarray of str, shape (n_heldout,) or None
        Each run's class in the diagnoser's vocabulary (isolating diagnosers).
    confusion, isolation : optional
        For isolating diagnosers: run-level confusion over the evaluated held-out runs (rows
        true class) and isolation times.
    size_estimation : dict of str to SizeEstimationReport
        Per truth signal estimated by the diagnoser and stored in the file (empty if none).
    """

    name: str
    diagnoser: Diagnoser
    threshold: float
    rule: str
    target_far: float
    n_calibration_runs: int
    smallest_certifiable_far: float
    calibration_far: float
    heldout: Runs
    scores: np.ndarray
    calibration_scores: np.ndarray
    report: DetectionReport
    roc: RocCurve | None
    sample_roc: RocCurve | None = None
    isolated_class: np.ndarray
    true_class: np.ndarray | None = None
    confusion: object = None
    isolation: object = None
    size_estimation: dict = field(default_factory=dict)

    def per_run_rows(self) -> list[dict]:
        """One dict per held-out run, with :data:`PER_RUN_COLUMNS`."""
        h, r, lab = self.heldout, self.report, self.heldout.labels
        rows = []
        for i in range(len(h)):
            size_q, size_rms, size_fre = "", math.nan, math.nan
            for q, se in self.size_estimation.items():
                if se.assessed[i]:
                    size_q, size_rms, size_fre = q, float(se.rms_error[i]), float(se.final_relative_error[i])
                    break
            rows.append({
                "run": int(h.index[i]), "split": lab["split"][i], "fault_class": lab["fault_class"][i],
                "fault_kinds": lab["fault_kinds"][i], "magnitude": float(lab["magnitude"][i]),
                "alpha_per_s": float(lab["alpha_per_s"][i]), "status": int(lab["status"][i]),
                "diverged_at_s": float(lab["diverged_at_s"][i]), "onset_s": float(h.onset_s[i]),
                "outcome": str(r.outcome[i]), "detected": bool(r.detected[i]), "false_alarm": bool(r.false_alarm[i]),
                "first_alarm_s": float(r.first_alarm_s[i]), "detection_delay_s": float(r.detection_delay_s[i]),
                "exposure_s": float(r.exposure_s[i]), "persistent_detection_s": float(r.persistent_detection_s[i]),
                "fraction_delay_s": float(r.fraction_delay_s[i]),
                "true_class": "" if self.true_class is None else str(self.true_class[i]),
                "isolated_class": str(self.isolated_class[i]),
                "size_quantity": size_q, "size_rms_error": size_rms, "size_final_relative_error": size_fre,
            })
        return rows

    def write_per_run_csv(self, path) -> None:
        """Write :meth:`per_run_rows` as CSV (NaN written as empty fields)."""
        with open(path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=PER_RUN_COLUMNS)
            w.writeheader()
            for row in self.per_run_rows():
                w.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()})

    def per_class(self, *, confidence: float = 0.95, rng: int = 0) -> list[dict]:
        """Per fault class: the three outcome fractions (Wilson intervals), delays (bootstrap), run AUC."""
        r, h = self.report, self.heldout
        ev = r.evaluated
        out = []
        for c in sorted(set(h.labels["fault_class"][ev & r.faulty].tolist())):
            m = ev & r.faulty & (h.labels["fault_class"] == c)
            n = int(m.sum())
            k = {o: int(np.sum(r.outcome[m] == o)) for o in (DETECTED, FALSE_ALARM, MISSED)}
            d = r.detection_delay_s[m & r.detected]
            dci = bootstrap_ci(d, rng=rng, confidence=confidence) if d.size >= 2 else None
            auc = math.nan
            neg = ev & ~r.faulty
            if neg.any():
                sub = np.flatnonzero(m | neg)
                try:
                    auc = run_roc(self.scores[sub], h.time_s, h.onset_s[sub], dwell_s=self.diagnoser.dwell_s,
                                  arm_s=self.diagnoser.arm_s, status=h.labels["status"][sub],
                                  diverged_at_s=h.labels["diverged_at_s"][sub]).auc
                except NotApplicableError:
                    pass
            row = {"fault_class": c, "n_runs": n}
            for o in (DETECTED, FALSE_ALARM, MISSED):
                row[o] = k[o] / n
                row[f"{o}_ci"] = _ci(k[o], n)
                row[f"n_{o}"] = k[o]
            row.update({"delay_mean_s": float(np.mean(d)) if d.size else math.nan,
                        "delay_mean_ci": [dci.lower, dci.upper] if dci else [math.nan, math.nan],
                        "delay_median_s": float(np.median(d)) if d.size else math.nan, "run_auc": auc})
            out.append(row)
        return out

    def size_summary(self, *, confidence: float = 0.95, rng: int = 0) -> dict:
        """Per estimated quantity: assessed runs, median errors, bootstrap interval of the median |final error|."""
        out = {}
        for q, se in self.size_estimation.items():
            afe = np.abs(se.final_relative_error[se.assessed])
            afe = afe[np.isfinite(afe)]
            ci = (bootstrap_ci(afe, rng=rng, statistic=np.median, confidence=confidence)
                  if afe.size >= 2 else None)
            out[q] = {"n_assessed": se.n_assessed,
                      "n_not_detected": int(np.sum(se.reason == "not_detected")),
                      "n_no_estimate": int(np.sum(se.reason == "no_estimate")),
                      "median_rms_error": se.median_rms_error,
                      "median_normalised_rms_error": se.median_normalised_rms_error,
                      "median_abs_final_relative_error": se.median_abs_final_relative_error,
                      "median_abs_final_relative_error_ci": [ci.lower, ci.upper] if ci else [math.nan, math.nan],
                      "mean_abs_final_relative_error": se.mean_abs_final_relative_error,
                      "final_window_s": se.final_window_s}
        return out

    def isolation_summary(self) -> dict:
        """Isolation accuracy over evaluated faulty runs (missed = wrong) and given detection, confusion."""
        r = self.report
        right = (self.isolated_class == self.true_class) & (r.outcome != MISSED)
        faulty = r.evaluated & r.faulty
        n_f, n_d = int(faulty.sum()), int(r.detected.sum())
        return {"isolation_vocabulary": list(self.diagnoser.isolation_vocabulary()),
                "isolation_accuracy": float(right[faulty].mean()) if n_f else math.nan,
                "isolation_accuracy_ci": _ci(right[faulty].sum(), n_f) if n_f else [math.nan, math.nan],
                "isolation_accuracy_given_detected": float(right[r.detected].mean()) if n_d else math.nan,
                "n_isolated_right": int(right[faulty].sum()),
                "confusion": self.confusion.to_dict(),
                "isolation_rate": self.isolation.isolation_rate,
                "mean_isolation_delay_s": self.isolation.mean_isolation_delay_s}

    def summary(self) -> dict:
        """Summary numbers, plain Python (JSON-ready); the keys are listed in ``analysis/README.md``."""
        r, d = self.report, self.diagnoser
        n_f, n_h = r.n_faulty, r.n_healthy
        nan2 = [math.nan, math.nan]
        out = {
            "diagnoser": self.name, "params": {k: _jsonable(v) for k, v in d.get_params(deep=False).items()},
            "score_kind": d.score_kind, "provenance": provenance(self.heldout),
            "threshold": self.threshold, "threshold_rule": self.rule, "target_far": self.target_far,
            "n_calibration_runs": self.n_calibration_runs, "smallest_certifiable_far": self.smallest_certifiable_far,
            "calibration_false_alarm_rate": self.calibration_far,
            "n_heldout_runs": len(self.heldout), "outcome_counts": r.outcome_counts(),
            "n_healthy": n_h, "n_faulty": n_f, "n_diverged": r.n_diverged,
            "n_never_reached_onset": r.n_never_reached_onset, "n_never_armed": r.n_never_armed,
            "n_excluded": r.n_excluded,
            "detected": r.detected_fraction, "false_alarm": r.false_alarm_fraction, "missed": r.missed_fraction,
            "detected_ci": _ci(r.n_detected, n_f) if n_f else nan2,
            "false_alarm_ci": _ci(r.n_false_alarm, n_f) if n_f else nan2,
            "missed_ci": _ci(r.n_missed, n_f) if n_f else nan2,
            "n_detected": r.n_detected, "n_false_alarm": r.n_false_alarm, "n_missed": r.n_missed,
            "delay_median_s": r.delay_median_s, "delay_p90_s": r.delay_p90_s, "delay_mean_s": r.delay_mean_s,
            "healthy_false_alarm_rate": r.healthy_false_alarm_rate,
            "healthy_false_alarm_rate_ci": _ci(r.n_healthy_false_alarm, n_h) if n_h else nan2,
            "false_alarms_per_hour": r.false_alarms_per_hour, "exposure_h": r.exposure_h,
            "false_positive_rate": r.false_positive_rate, "detection_accuracy": r.detection_accuracy,
            "persist_s": r.persist_s, "mean_persistent_detection_delay_s": r.mean_persistent_detection_delay_s,
            "size_fraction": r.size_fraction, "mean_fraction_delay_s": r.mean_fraction_delay_s,
            "n_fraction_delay_runs": int(np.isfinite(r.fraction_delay_s).sum()),
            "sample_detection_rate": r.sample_detection_rate, "sample_false_alarm_rate": r.sample_false_alarm_rate,
            "run_auc": None if self.roc is None else self.roc.auc,
            "sample_auc": None if self.sample_roc is None else self.sample_roc.auc,
            "per_class": self.per_class(),
            "size_estimation": self.size_summary(),
        }
        if self.confusion is not None:
            out.update(self.isolation_summary())
        return out

    def write_json(self, path) -> None:
        """Write :meth:`summary` as JSON (NaN as null)."""
        def clean(x):
            if isinstance(x, float) and not math.isfinite(x):
                return None
            if isinstance(x, dict):
                return {k: clean(v) for k, v in x.items()}
            if isinstance(x, (list, tuple)):
                return [clean(v) for v in x]
            if isinstance(x, (np.floating, np.integer)):
                return clean(x.item())
            return x
        Path(path).write_text(json.dumps(clean(self.summary()), indent=2))


def _true_size(runs: Runs) -> np.ndarray | None:
    """Per-sample relative fault size for the fraction delay, ``(n_runs, n_time)``, or None.

    Each stored truth component ``|s_c(t)|`` is divided by its own maximum over the run and the
    largest of them is taken, so for a run with one fault this is ``|s(t)| / max |s|`` and the
    fraction is of that fault's final size; with several faults the first to reach the fraction
    counts. None when the file does not store all truth signals.
    """
    names = ("truth_leakage_coefficient", "truth_loss_of_effectiveness", "truth_valve_bias_v",
             "truth_position_sensor_fault_m", "truth_velocity_sensor_fault_m_s", "truth_pressure_sensor_fault_pa")
    if not all(n in runs.names for n in names):
        return None
    from ehadata.diagnosers.base import SCORE_BLOCK_RUNS

    total = np.zeros((len(runs), runs.time_s.shape[0]))
    for a in range(0, len(runs), SCORE_BLOCK_RUNS):    # read in blocks of runs, as the scores
        rows = np.arange(a, min(a + SCORE_BLOCK_RUNS, len(runs)))
        block = runs.subset(rows)
        for n in names:
            x = np.abs(np.nan_to_num(block.signal(n)))
            scale = np.nanmax(x, axis=1, keepdims=True)
            total[rows] = np.maximum(total[rows], np.divide(x, scale, out=np.zeros_like(x), where=scale > 0))
    return total


def _configure(diagnoser: Diagnoser, train: Runs, *, threshold, far, far_per) -> None:
    """Apply ``--threshold`` / ``--far`` / ``--far-per`` (checked before any work)."""
    if threshold is not None and far is not None:
        raise ConfigError("give --threshold or --far, not both")
    if threshold is not None:
        if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not math.isfinite(threshold):
            raise ConfigError(f"--threshold must be a finite float; got {threshold!r}")
        diagnoser.set_params(threshold=float(threshold))
    if far_per is not None:
        diagnoser.set_params(far_per=far_per)
    if far is not None:
        check_far(far, train.select(healthy=True, ok=True).n_runs, diagnoser.far_per)
        diagnoser.set_params(target_far=float(far), threshold=None)


def evaluate(runs: Runs, diagnoser: Diagnoser | str, *, threshold: float | None = None,
             far: float | None = None, far_per: str | None = None, train_split: str = "train",
             eval_splits=("validation", "test"), persist_s: float | None = None,
             size_fraction: float = 0.5, progress=None) -> Evaluation:
    """Fit ``diagnoser`` on the training split and measure it on the held-out splits.

    Parameters
    ----------
    runs : Runs
        All runs of a dataset (:func:`open_runs`).
    diagnoser : Diagnoser or str
        An instance, or a registry name (:data:`ehadata.diagnosers.DIAGNOSERS`).
    threshold : float, optional
        Fixed threshold (exclusive with ``far``).
    far : float, optional
        Target false-alarm rate for the quantile rule on calibration runs.
    far_per : {"run", "sample"}, optional
        Overrides the diagnoser's ``far_per``.
    train_split : str, default "train"
    eval_splits : sequence of str, default ("validation", "test")
    persist_s : float or None, default None
        Persistence of the DAMADICS persistent detection (see
        :func:`~ehadata.metrics.detection_report`).
    size_fraction : float, default 0.5
        Fraction of the final fault size for the incipient-fault delay.
    progress : callable, optional
        Called with a short message at every stage (fit, score, metrics).

    Returns
    -------
    Evaluation
    """
    if isinstance(diagnoser, str):
        diagnoser = make_diagnoser(diagnoser)
    say = progress or (lambda msg: None)
    diagnoser.check_applicable(runs)
    train, heldout = split_runs(runs, train_split, eval_splits)
    _configure(diagnoser, train, threshold=threshold, far=far, far_per=far_per)
    say(f"{diagnoser.name}: fitting on {len(train)} training runs")
    diagnoser.fit(train)
    fitted = getattr(diagnoser, "fitted_runs_", None)
    if fitted is not None and np.intersect1d(fitted, heldout.index).size:
        raise NotApplicableError(f"{diagnoser.name}: fitted on held-out runs (internal error)")
    say(f"{diagnoser.name}: scoring {len(heldout)} held-out runs")
    scores = diagnoser.score(heldout)
    calib_idx = getattr(diagnoser, "calibration_runs_", None)
    calib = (train.subset(np.isin(train.index, calib_idx)) if calib_idx is not None
             else train.select(healthy=True, ok=True))
    if not diagnoser.n_calibration_runs_:
        calib_scores = np.zeros((0, len(runs.time_s)))
    elif np.array_equal(getattr(diagnoser, "calibration_index_", None), calib.index):
        calib_scores = diagnoser.calibration_scores_      # scored by fit already
    else:
        calib_scores = diagnoser.score(calib)
    say(f"{diagnoser.name}: outcomes, ROC and isolation")
    status, div = heldout.labels["status"], heldout.labels["diverged_at_s"]
    arm = float(diagnoser.arm_s)
    alarm = diagnoser.decide(scores, heldout.time_s)
    report = detection_report(alarm, heldout.time_s, heldout.onset_s, status=status, diverged_at_s=div,
                              arm_s=arm, persist_s=persist_s, true_size=_true_size(heldout),
                              size_fraction=size_fraction)
    rocs = []
    for fn, extra in ((run_roc, {}), (sample_roc, {"max_points": MAX_SAMPLE_POINTS})):
        try:
            rocs.append(fn(scores, heldout.time_s, heldout.onset_s, dwell_s=diagnoser.dwell_s, arm_s=arm,
                           status=status, diverged_at_s=div, **extra))
        except NotApplicableError:
            rocs.append(None)
    confusion = isolation = truth = None
    if diagnoser.isolating:
        last = np.maximum(np.where(heldout.ok, len(heldout.time_s),
                                   np.searchsorted(heldout.time_s, np.nan_to_num(div, nan=np.inf))) - 1, 0)
        truth = diagnoser.true_class(heldout)
        codes, isolated = _class_codes(diagnoser, heldout, last, truth)
        ev = report.evaluated
        vocab = list(diagnoser.isolation_vocabulary())
        labels = vocab + sorted((set(truth[ev].tolist()) | set(isolated[ev].tolist())) - set(vocab))
        confusion = confusion_report(truth[ev], isolated[ev], labels=labels)
        isolation = isolation_report(codes["samples"], heldout.time_s, heldout.onset_s, codes["truth"],
                                     status=status, diverged_at_s=div, persist_s=persist_s, arm_s=arm)
    else:
        isolated = np.where(np.isin(report.outcome, (DETECTED, FALSE_ALARM)), "faulty", HEALTHY)
    size = size_estimation(diagnoser, heldout, report)
    return Evaluation(name=diagnoser.name, diagnoser=diagnoser, threshold=float(diagnoser.threshold_),
                      rule=diagnoser.threshold_rule_, target_far=float(diagnoser.target_far_),
                      n_calibration_runs=int(diagnoser.n_calibration_runs_),
                      smallest_certifiable_far=float(diagnoser.smallest_certifiable_far_),
                      calibration_far=float(diagnoser.calibration_far_), heldout=heldout, scores=scores,
                      calibration_scores=calib_scores, report=report, roc=rocs[0], sample_roc=rocs[1],
                      isolated_class=isolated, true_class=truth, confusion=confusion, isolation=isolation,
                      size_estimation=size)


def _class_codes(diagnoser: Diagnoser, runs: Runs, last: np.ndarray, truth: np.ndarray) -> tuple[dict, np.ndarray]:
    """Isolated classes as one-character codes, predicted in blocks of runs; the class at ``last``.

    :meth:`~ehadata.diagnosers.Diagnoser.predict_class` gives an array of class names per
    sample (tens of bytes a sample); each block of :data:`~ehadata.diagnosers.base.SCORE_BLOCK_RUNS`
    runs is mapped at once to one character per sample (every class name, predicted or true, to
    its own character), which is all :func:`~ehadata.metrics.isolation_report` compares.

    Returns
    -------
    codes : dict
        ``"samples"``: ndarray of str (one character), shape (n_runs, n_time); ``"truth"``:
        the true classes in the same code, shape (n_runs,).
    isolated : ndarray of str, shape (n_runs,)
        The isolated class at sample ``last[i]`` of run ``i``.
    """
    from ehadata.diagnosers.base import SCORE_BLOCK_RUNS

    code: dict[str, str] = {}

    def chars(names: np.ndarray) -> np.ndarray:
        u, inv = np.unique(names, return_inverse=True)
        table = np.array([code.setdefault(str(c), chr(0x100 + len(code))) for c in u.tolist()], dtype="<U1")
        return table[inv.reshape(names.shape)]

    truth_codes = chars(np.asarray(truth, dtype=str))
    samples = np.empty((len(runs), len(runs.time_s)), dtype="<U1")
    isolated = np.empty(len(runs), dtype=object)
    for a in range(0, len(runs), SCORE_BLOCK_RUNS):
        rows = np.arange(a, min(a + SCORE_BLOCK_RUNS, len(runs)))
        cls = diagnoser.predict_class(runs.subset(rows))
        isolated[rows] = cls[np.arange(rows.size), last[rows]]
        samples[rows] = chars(cls)
    return {"samples": samples, "truth": truth_codes}, isolated.astype(str)


def size_estimation(diagnoser: Diagnoser, heldout: Runs, report: DetectionReport, *,
                    final_window_s: float = 0.5) -> dict[str, SizeEstimationReport]:
    """Size-estimation reports of a fitted diagnoser, per truth signal the file stores.

    Empty when the diagnoser estimates no size, or its estimate needs a signal the file
    lacks (e.g. ``fdtde-stored`` without the measured load pressure).
    """
    wanted = [q for q in diagnoser.size_quantities if q in heldout.names]
    if not wanted:
        return {}
    try:
        est = diagnoser.estimate_size(heldout)
    except NotApplicableError:
        return {}
    return {q: size_estimation_report(est[q], heldout.signal(q), heldout.time_s, report.detected_at_s, quantity=q,
                                      status=heldout.labels["status"], diverged_at_s=heldout.labels["diverged_at_s"],
                                      excluded_reason=report.excluded_reason, final_window_s=final_window_s)
            for q in wanted}


def threshold_study(ev: Evaluation, *, far: float | None = None) -> list[dict]:
    """Held-out outcomes of four threshold rules applied to the same calibration scores.

    Rules: fixed (the in-loop threshold ``fdtde_threshold_m_s3`` for the FDTDE, else the
    evaluated threshold), the thesis margin ``1.5 max |score|``, the false-alarm quantile per
    run for ``far`` (default: the default target of the calibration set, 0.01 or ``1/(n+1)``),
    and ``mean + 3 std``. A rule that does not apply (a residual rule on a bounded score, a
    target the calibration runs cannot certify, no calibration runs) is listed with
    ``"skipped"``: the reason, and no rates.
    """
    d = ev.diagnoser
    h = ev.heldout
    t = h.time_s
    k0 = int(np.searchsorted(t, t[0] + d.arm_s - 1e-9 * h.dt_s))
    cal = ev.calibration_scores[:, k0:]
    fixed = ev.threshold
    if d.name.startswith("fdtde"):
        try:
            fixed = float(h.scenario(0).controller.fdtde_threshold_m_s3)
        except AttributeError:
            pass
    target = default_target_far(cal.shape[0]) if far is None else float(far)
    rules = [("fixed", Fixed(value=fixed)), ("thesis margin 1.5 x max", ThesisMargin(margin=1.5, skip_s=0.0)),
             (f"quantile FAR {target:.3g}/run", FalseAlarmQuantile(target_far=target, per="run",
                                                                  dwell_s=float(d.dwell_s))),
             ("k-sigma k=3", KSigma(k=3.0))]
    out = []
    for label, rule in rules:
        try:
            if not isinstance(rule, Fixed):
                check_rule_applies(rule, d.score_kind, repr(d.name))
                if cal.shape[0] == 0:
                    raise NotApplicableError("no calibration runs (fixed threshold)")
                if isinstance(rule, FalseAlarmQuantile):
                    check_certifiable(target, cal.shape[0], "run")
                finite = np.isfinite(cal)
                cal_f = np.where(finite, cal, np.min(cal[finite]) if finite.any() else 0.0)
                theta = float(rule.select(cal_f, t[k0:]))
            else:
                theta = float(rule.value)
        except NotApplicableError as exc:
            out.append({"rule": label, "skipped": str(exc)})
            continue
        alarm = d.decide(ev.scores, t, threshold=theta)
        rep = detection_report(alarm, t, h.onset_s, status=h.labels["status"], diverged_at_s=h.labels["diverged_at_s"],
                               arm_s=float(d.arm_s))
        out.append({"rule": label, "threshold": theta, "detected": rep.detected_fraction,
                    "false_alarm": rep.false_alarm_fraction, "missed": rep.missed_fraction,
                    "healthy_false_alarm_rate": rep.healthy_false_alarm_rate,
                    "false_alarms_per_hour": rep.false_alarms_per_hour, "delay_median_s": rep.delay_median_s,
                    "delay_mean_s": rep.delay_mean_s, "n_healthy": rep.n_healthy, "n_faulty": rep.n_faulty})
    return out


__all__ = ["DIAGNOSERS", "Evaluation", "MAX_SAMPLE_POINTS", "PER_RUN_COLUMNS", "check_far", "evaluate", "open_runs",
           "provenance", "size_estimation", "split_runs", "threshold_study"]
