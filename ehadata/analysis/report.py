"""One self-contained HTML page comparing every applicable diagnoser on a dataset.

Contents: provenance (ehadata version, campaign name and sha256, root seed); the dataset
(runs per class and split, diverged runs); per diagnoser the threshold and the rule
applied, the calibration runs and the smallest false-alarm rate they certify, the outcome of
every held-out run (detected, false alarm, missed, clean, excluded: counts that add up to the
held-out total), the three fractions of faulty runs with Wilson 95 % intervals, the false
alarms per hour and the delays of the detected runs; per fault class a ranking of the
diagnosers by their detected fraction (equal fractions share a rank; within a rank the
paired-bootstrap probability of being best, :func:`ehadata.metrics.rank_diagnosers`, decides
the order), delays with bootstrap intervals and per-class run AUCs; the threshold-rule study;
the isolation accuracy and confusion matrix of isolating diagnosers; the fault-size
estimation error of the diagnosers that estimate a size; ROC and score plots embedded as
base64 PNG. Diagnosers that do not apply to the file are listed with the reason.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np

from ehadata.analysis.evaluation import Evaluation, evaluate, provenance, split_runs, threshold_study
from ehadata.analysis.plots import plot_delays, plot_roc, plot_scores, png_base64, runs_per_class
from ehadata.diagnosers import DEFAULT_REPORT, HEALTHY, Runs, make_diagnoser
from ehadata.errors import ConfigError, NotApplicableError
from ehadata.metrics import OUTCOMES, rank_diagnosers

CSS = ("body{font-family:sans-serif;max-width:1100px;margin:auto;font-size:14px}"
       "table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #bbb;padding:3px 7px;text-align:right}"
       "th{background:#eee}td.l,th.l{text-align:left}img{max-width:48%;margin:4px}")


def _f(x, fmt="{:.3g}") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return fmt.format(x)


def _table(header, rows) -> str:
    h = "".join(f"<th class='l'>{html.escape(str(c))}</th>" if i == 0 else f"<th>{html.escape(str(c))}</th>"
                for i, c in enumerate(header))
    body = "".join("<tr>" + "".join(f"<td class='l'>{c}</td>" if i == 0 else f"<td>{c}</td>"
                                     for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def _ci_text(value, ci) -> str:
    return f"{_f(value)} [{_f(ci[0])}, {_f(ci[1])}]"


def _provenance(runs: Runs, attrs: dict | None) -> str:
    p = provenance(runs)
    items = [("ehadata", p["ehadata_version"]), ("campaign", p["campaign_name"]),
             ("campaign sha256", p["campaign_sha256"]), ("root seed", p["root_seed"])]
    items += [(k, attrs[k]) for k in ("controller", "duration_s", "record_interval_s") if attrs and k in attrs]
    return "<p>" + html.escape("; ".join(f"{k} = {v}" for k, v in items if v is not None)) + "</p>"


def _diagnoser_tables(evals: dict) -> list[str]:
    rows, outcome_rows = [], []
    for n, ev in evals.items():
        s = ev.summary()
        fitted = getattr(ev.diagnoser, "fitted_runs_", None)
        fit = ("all train" if fitted is None else
               f"{len(fitted)} train, {np.intersect1d(fitted, ev.heldout.index).size} held-out")
        rows.append([html.escape(n), fit, _f(ev.threshold), html.escape(ev.rule), ev.n_calibration_runs,
                     _f(ev.smallest_certifiable_far), _f(ev.calibration_far),
                     _ci_text(s["detected"], s["detected_ci"]), _ci_text(s["false_alarm"], s["false_alarm_ci"]),
                     _ci_text(s["missed"], s["missed_ci"]),
                     _ci_text(s["healthy_false_alarm_rate"], s["healthy_false_alarm_rate_ci"]),
                     _f(s["false_alarms_per_hour"]), _f(s["exposure_h"]), _f(s["delay_median_s"]),
                     _f(s["delay_p90_s"]), _f(s["run_auc"]), _f(s["sample_auc"])])
        counts = s["outcome_counts"]
        outcome_rows.append([html.escape(n)] + [counts[o] for o in OUTCOMES] + [sum(counts.values())])
    return [
        _table(["diagnoser", "fitted on runs", "threshold", "rule applied", "calib. runs", "smallest certifiable FAR",
                "calib. FAR", "detected [Wilson 95%]", "false alarm", "missed", "healthy runs with a false alarm",
                "FA/hour", "exposure [h]", "median delay [s]", "p90 delay [s]", "run AUC", "sample AUC"], rows),
        "<p>detected + false alarm + missed = 1 over the evaluated faulty held-out runs; a faulty run with an "
        "alarm before its onset is a false alarm, not a detection; delays are over detected runs only. "
        "Outcome of every held-out run (one reason each):</p>",
        _table(["diagnoser", *OUTCOMES, "held-out runs"], outcome_rows),
        "<p>Every diagnoser is fitted on the train split only; the learned baselines learn their model "
        "on part of the training runs and calibrate their threshold on the other healthy training runs "
        "(split by run, never by sample), so the rates below are on runs they never saw "
        "(\"fitted on runs\": model runs and how many of them are held-out).</p>",
    ]


def _class_rankings(evals: dict, classes, rng: int) -> list[str]:
    parts, unranked = [], []
    h = next(iter(evals.values())).heldout
    for c in classes:
        m = None
        for ev in evals.values():
            rep = ev.report
            mm = rep.evaluated & rep.faulty & (h.labels["fault_class"] == c)
            m = mm if m is None else (m & mm)
        if m.sum() < 2:
            if c != HEALTHY:
                unranked.append(f"{c} ({int(m.sum())})")
            continue
        values = {n: ev.report.detected[m].astype(float) for n, ev in evals.items()}
        ranked = rank_diagnosers(values, higher_is_better=True, rng=rng, n_resamples=1000)
        per = {n: {p["fault_class"]: p for p in ev.per_class()} for n, ev in evals.items()}
        rows = []
        for rd in ranked:
            p = per[rd.name].get(c, {})
            nan2 = [math.nan, math.nan]
            rows.append([html.escape(rd.name), rd.rank, _ci_text(rd.interval.estimate, p.get("detected_ci", nan2)),
                         _f(p.get("false_alarm")), _f(p.get("missed")), _f(rd.p_best), _f(p.get("delay_median_s")),
                         _ci_text(p.get("delay_mean_s"), p.get("delay_mean_ci", nan2)), _f(p.get("run_auc"))])
        parts.append(f"<h3>{html.escape(c)} ({int(m.sum())} runs)</h3>")
        parts.append(_table(["diagnoser", "rank", "detected [Wilson 95%]", "false alarm", "missed", "P(best)",
                             "median delay [s]", "mean delay [s] [bootstrap 95%]", "run AUC vs healthy"], rows))
    if unranked:
        parts.append("<p>Not ranked (fewer than 2 held-out runs evaluated for every diagnoser): "
                     + html.escape(", ".join(unranked)) + ".</p>")
    return parts


def _threshold_table(evals: dict, say) -> str:
    rows = []
    for n, ev in evals.items():
        say(f"{n}: threshold rules")
        for t in threshold_study(ev):
            if "skipped" in t:
                rows.append([html.escape(n), html.escape(t["rule"]), "–", "–", "–", "–", "–",
                             "skipped: " + html.escape(t["skipped"])])
                continue
            rows.append([html.escape(n), html.escape(t["rule"]), _f(t["threshold"]), _f(t["detected"]),
                         _f(t["false_alarm"]), _f(t["missed"]), _f(t["healthy_false_alarm_rate"]),
                         _f(t["delay_median_s"])])
    return _table(["diagnoser", "rule", "threshold", "detected", "false alarm", "missed",
                   "healthy runs with a false alarm", "median delay [s]"], rows)


def build_report(runs: Runs, *, title: str, names=None, params: dict | None = None, attrs: dict | None = None,
                 rng: int = 0, progress=None) -> str:
    """The HTML text of the report.

    Parameters
    ----------
    runs : Runs
        All runs of the dataset.
    title : str
    names : sequence of str, optional
        Diagnosers to try (default :data:`~ehadata.diagnosers.DEFAULT_REPORT`); those that
        do not apply are listed with the reason.
    params : dict, optional
        Hyperparameters per diagnoser name.
    attrs : dict, optional
        Dataset attributes shown in the header.
    rng : int
        Seed of the bootstrap intervals.
    progress : callable, optional
        Called with a short message at every stage.

    Raises
    ------
    NotApplicableError
        No training or no held-out run (the message of :func:`~ehadata.analysis.evaluate`).
    """
    split_runs(runs)
    say = progress or (lambda msg: None)
    names = list(DEFAULT_REPORT) if names is None else list(names)
    evals: dict[str, Evaluation] = {}
    skipped = []
    for n in names:
        try:
            evals[n] = evaluate(runs, make_diagnoser(n, **(params or {}).get(n, {})), progress=say)
        except (NotApplicableError, ConfigError) as exc:
            say(f"{n}: not applicable ({str(exc).splitlines()[0]})")
            skipped.append((n, str(exc)))
    parts = [f"<html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>{CSS}</style>"
             f"</head><body><h1>{html.escape(title)}</h1>", _provenance(runs, attrs)]
    lab = runs.labels
    parts.append("<h2>Dataset</h2>")
    classes = sorted(set(lab["fault_class"].tolist()))
    rows = []
    for c in classes:
        m = lab["fault_class"] == c
        rows.append([html.escape(c)] + [int((m & (lab["split"] == s)).sum()) for s in ("train", "validation", "test")]
                    + [int((m & (lab["status"] == 1)).sum())])
    parts.append(_table(["class", "train", "validation", "test", "diverged"], rows))
    if evals:
        r = next(iter(evals.values())).report
        parts.append(f"<p>Held-out runs: {r.n_runs}; diverged: {r.n_diverged} (decided on their valid record); "
                     f"never reached the onset: {r.n_never_reached_onset}; never armed: {r.n_never_armed}; "
                     f"excluded from the rates: {r.n_excluded} (counted, not dropped).</p>")
    if skipped:
        parts.append("<h3>Not applicable</h3><ul>" + "".join(
            f"<li><b>{html.escape(n)}</b>: {html.escape(m)}</li>" for n, m in skipped) + "</ul>")

    parts.append("<h2>Diagnosers (held-out runs)</h2>")
    if evals:
        parts += _diagnoser_tables(evals)
        parts.append("<h2>Per fault class: ranking by detected fraction</h2>")
        parts += _class_rankings(evals, classes, rng)
        parts.append("<h2>Threshold rules (calibrated on healthy training runs, rates on held-out runs)</h2>")
        parts.append(_threshold_table(evals, say))

    size_rows = []
    for n, ev in evals.items():
        for q, e in ev.size_summary(rng=rng).items():
            ci = e["median_abs_final_relative_error_ci"]
            size_rows.append([html.escape(n), html.escape(q), e["n_assessed"], e["n_not_detected"], e["n_no_estimate"],
                              _ci_text(e["median_abs_final_relative_error"], ci),
                              _f(e["median_normalised_rms_error"]), _f(e["median_rms_error"])])
    if size_rows:
        parts.append("<h2>Fault-size estimation (from the detection on, against the stored truth)</h2>")
        parts.append(_table(["diagnoser", "truth signal", "runs assessed", "not detected", "no estimate",
                             "median |final rel. error| [bootstrap 95%]", "median RMS / final size",
                             "median RMS error [truth unit]"], size_rows))

    for n, ev in evals.items():
        if ev.confusion is not None:
            iso = ev.isolation_summary()
            cm = ev.confusion
            parts.append(f"<h2>Isolation: {html.escape(n)} (accuracy {_ci_text(iso['isolation_accuracy'], iso['isolation_accuracy_ci'])}"
                         f" over the faulty runs, missed runs counted wrong; {_f(iso['isolation_accuracy_given_detected'])}"
                         f" over the detected ones; isolation rate {_f(ev.isolation.isolation_rate)})</h2>")
            parts.append(f"<p>Vocabulary of {html.escape(n)}: {html.escape(', '.join(iso['isolation_vocabulary']))}; "
                         "rows: true class of the evaluated held-out runs in that vocabulary, columns: the class at "
                         "the end of the valid record.</p>")
            parts.append(_table(["true \\ isolated"] + list(cm.labels),
                                [[html.escape(lbl)] + [int(v) for v in row] for lbl, row in zip(cm.labels, cm.matrix)]))

    say("plots")
    parts.append("<h2>Plots</h2>")
    curves = {n: ev.roc for n, ev in evals.items() if ev.roc is not None}
    if curves:
        parts.append(f"<img alt='ROC' src='data:image/png;base64,{png_base64(plot_roc(curves, title='per-run ROC'))}'>")
    delays = {n: ev.report.detection_delay_s[ev.report.detected] for n, ev in evals.items()}
    parts.append(f"<img alt='delays' src='data:image/png;base64,{png_base64(plot_delays(delays))}'>")
    for n, ev in evals.items():
        h = ev.heldout
        pick = runs_per_class(h.labels["fault_class"])
        fig = plot_scores(h.time_s, ev.scores[pick], ev.threshold, h.onset_s[pick], h.labels["fault_class"][pick],
                          run_index=h.index[pick], score_kind=ev.diagnoser.score_kind, title=n)
        parts.append(f"<img alt='{html.escape(n)} scores' src='data:image/png;base64,{png_base64(fig)}'>")
    parts.append("<p>Metric definitions: analysis/README.md.</p></body></html>")
    return "".join(parts)


def write_report(path_in, path_out, *, names=None, params: dict | None = None, progress=None) -> Path:
    """Open the dataset ``path_in`` and write the report to ``path_out``."""
    from ehadata.analysis.evaluation import open_runs

    ds, runs = open_runs(path_in)
    try:
        text = build_report(runs, title=f"ehadata report: {Path(path_in).name}", names=names, params=params,
                            attrs=ds.attrs, progress=progress)
    finally:
        ds.close()
    out = Path(path_out)
    out.write_text(text, encoding="utf-8")
    return out
