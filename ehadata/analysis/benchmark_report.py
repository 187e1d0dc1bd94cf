"""The benchmark's three files: ``benchmark.json``, ``benchmark.md`` and ``benchmark.html``.

All three are built from the evaluation cells alone (:mod:`ehadata.analysis.benchmark`), so
they do not depend on the number of workers or on a resume.

Each campaign has one table, one row per diagnoser (:data:`COLUMNS`): the detected, false
alarm and missed fractions of the faulty held-out runs, the fraction of healthy held-out runs
with a false alarm, the false alarms per hour of fault-free operation, the median and 90th
percentile delay of the detected runs, for isolating diagnosers the isolation accuracy
(missed runs count as wrong), and the per-run AUC, each fraction with its Wilson 95 %
interval. The rank orders the diagnosers of a campaign by their detected fraction, each
at its own calibrated threshold; equal fractions share a rank, written ``2=``. A diagnoser
that does not apply to a campaign, or fails on it, has its row with the reason.

The HTML report adds per campaign the ROC, the delay distributions, the detected fraction
against each fault class's magnitude and alpha (:mod:`ehadata.analysis.benchmark_curves`) and
the confusion matrices.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

import ehadata
from ehadata.analysis.benchmark import OK, clean_json, write_atomic

#: Columns of a campaign's table: (abbreviation, meaning) - the Markdown header is the
#: abbreviation and a legend line under the table gives the meanings.
COLUMNS = (("diagnoser", "registry name"), ("rank", "by detected fraction, ties written 2="),
           ("det.", "detected fraction of the faulty runs [95 % CI]"),
           ("FA", "fraction of the faulty runs with a false alarm before the onset [95 % CI]"),
           ("miss.", "missed fraction of the faulty runs [95 % CI]"),
           ("healthy FA", "fraction of the healthy runs with a false alarm [95 % CI]"),
           ("FA/h", "false alarms per hour of fault-free operation"),
           ("delay p50 [s]", "median delay of the detected runs"),
           ("delay p90 [s]", "90th percentile of the delays of the detected runs"),
           ("iso.", "isolation accuracy of the faulty runs, missed runs wrong [95 % CI]"),
           ("AUC", "area under the per-run ROC"), ("note", "divergences, exclusions, or why a row is empty"))
TABLE_HEADER = tuple(c[0] for c in COLUMNS)


def benchmark_document(suite, datasets, diagnosers, cells: dict, *, runs_per_class: int | None) -> dict:
    """The content of ``benchmark.json``: provenance, then per campaign every diagnoser's cell.

    Per campaign, the faulty held-out runs (class, kinds, magnitude, alpha, onset) are written
    once (``heldout_faulty_runs``) and every diagnoser keeps its outcome and delay of each of
    them (``runs``); ``detection_curves`` are the binned detected fractions drawn in the
    report (:func:`~ehadata.analysis.benchmark_curves.detection_curves`).
    """
    from ehadata.analysis.benchmark_curves import detection_curves

    campaigns = {}
    for c, path in datasets:
        ds, heldout = {}, None
        for d in diagnosers:
            cell = cells[(c.name, d)]
            if cell["status"] == OK:
                s = dict(cell["summary"])
                s.pop("provenance")  # the campaign's, written once below
                plots = dict(cell["plots"])
                runs = dict(plots.pop("runs"))
                mine = {k: runs.pop(k) for k in ("outcome", "delay_s")}
                if heldout is None:
                    heldout = runs
                elif runs["run"] != heldout["run"]:
                    raise RuntimeError(f"campaign {c.name}: diagnoser {d} was scored on other held-out runs")
                ds[d] = {"status": OK, **s, "plots": plots, "runs": mine}
            else:
                ds[d] = {"status": cell["status"], "reason": cell["reason"]}
        curves, skipped = ([], []) if heldout is None else detection_curves(
            heldout, {d: v["runs"]["outcome"] for d, v in ds.items() if v["status"] == OK})
        campaigns[c.name] = {
            "controller": c.base.get("controller"), "n_runs": c.n_runs, "dataset": f"datasets/{Path(path).name}",
            "campaign_sha256": c.fingerprint, "root_seed": c.root_seed, "description": c.description,
            "classes": {k.name: k.runs for k in c.classes},
            "splits": dict(zip(("train", "validation", "test"), c.splits.fractions())),
            "heldout_faulty_runs": heldout, "detection_curves": curves, "detection_curves_not_drawn": skipped,
            "diagnosers": ds}
    return {"ehadata_version": ehadata.__version__,
            "suite": {"name": suite.name, "file": suite.path.name, "sha256": suite.fingerprint,
                      "runs_per_class": runs_per_class},
            "protocol": "each diagnoser is fitted and its threshold calibrated on the train split (healthy runs "
                        "for the threshold), and every rate is measured on the validation and test runs",
            "campaigns": campaigns}


def _f(x, fmt="{:.3g}") -> str:
    return "–" if x is None else fmt.format(x)


def _ci(value, ci) -> str:
    if value is None:
        return "–"
    lo, hi = (ci or [None, None])
    return f"{value:.2f} [{_f(lo, '{:.2f}')}, {_f(hi, '{:.2f}')}]"


def _ranks(cells: dict) -> dict[str, str]:
    """Rank by detected fraction; equal fractions share a rank (``2=``)."""
    values = {n: c["detected"] for n, c in cells.items() if c["status"] == OK and c["detected"] is not None}
    out = {}
    for n, v in values.items():
        rank = 1 + sum(w > v for w in values.values())
        tied = sum(w == v for w in values.values()) > 1
        out[n] = f"{rank}{'=' if tied else ''}"
    return out


def table_rows(camp: dict) -> list[list[str]]:
    """One row of :data:`TABLE_HEADER` per diagnoser of a campaign, in registry order."""
    rows = []
    ranks = _ranks(camp["diagnosers"])
    for d, c in camp["diagnosers"].items():
        if c["status"] != OK:
            rows.append([d] + [""] * (len(COLUMNS) - 2) + [f"{c['status'].replace('_', ' ')}: {c['reason']}"])
            continue
        iso = _ci(c.get("isolation_accuracy"), c.get("isolation_accuracy_ci")) if "isolation_accuracy" in c \
            else "does not isolate"
        note = []
        if c["n_diverged"]:
            note.append(f"{c['n_diverged']} of {c['n_heldout_runs']} held-out runs diverged")
        if c["n_excluded"]:
            note.append(f"{c['n_excluded']} excluded")
        if c["n_faulty"] and not c["n_detected"]:
            note.append("no detected run: no delay")
        rows.append([d, ranks.get(d, ""), _ci(c["detected"], c["detected_ci"]),
                     _ci(c["false_alarm"], c["false_alarm_ci"]), _ci(c["missed"], c["missed_ci"]),
                     _ci(c["healthy_false_alarm_rate"], c["healthy_false_alarm_rate_ci"]),
                     _f(c["false_alarms_per_hour"]), _f(c["delay_median_s"]), _f(c["delay_p90_s"]), iso,
                     _f(c["run_auc"], "{:.3f}") if c["run_auc"] is not None else "– (one class only)",
                     "; ".join(note)])
    return rows


#: The legend line under every table.
LEGEND = "; ".join(f"{a}: {m}" for a, m in COLUMNS[1:-1]) + "."
#: How the numbers are defined, under the tables.
DEFINITIONS = ("Detected: the first alarm of a faulty held-out run is at or after its onset (an alarm "
               "before the onset is a false alarm, never a detection); det. + FA + miss. = 1. Rank: by "
               "detected fraction within a campaign, each diagnoser at its own calibrated threshold; equal "
               "fractions share a rank (`2=`). FA/h: first false alarms per hour of armed fault-free time "
               "(healthy runs, and faulty runs before their onset). Intervals: Wilson 95 %. Isolation: class "
               "at the end of each faulty run's valid record, missed runs counted wrong. –: undefined.")


def markdown(doc: dict) -> str:
    """``benchmark.md``: provenance, one table per campaign with its legend, how to read them."""
    s = doc["suite"]
    size = (f"{s['runs_per_class']} runs per class" if s["runs_per_class"] else "the suite's full size")
    lines = [f"# Diagnoser benchmark: suite {s['name']} ({size})", "",
             f"ehadata {doc['ehadata_version']}; suite {s['file']} sha256 {s['sha256'][:16]}; {doc['protocol']}.", ""]
    for cname, c in doc["campaigns"].items():
        lines += [f"## {cname}", "", f"{c['controller']}: {c['n_runs']} runs, root seed {c['root_seed']}, "
                  f"campaign sha256 {c['campaign_sha256'][:16]}.", "",
                  "| " + " | ".join(TABLE_HEADER) + " |", "|" + "---|" * len(TABLE_HEADER)]
        lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in r) + " |" for r in table_rows(c)]
        lines += ["", LEGEND, ""]
    lines += [DEFINITIONS, ""]
    return "\n".join(lines)


def write_markdown(doc: dict, path) -> None:
    """Write :func:`markdown`."""
    write_atomic(Path(path), markdown(doc))


CSS = ("body{font-family:sans-serif;max-width:1200px;margin:auto;font-size:14px}"
       "table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #bbb;padding:3px 7px;text-align:right}"
       "th{background:#eee}td.l,th.l{text-align:left}img{max-width:48%;margin:4px}")


def _html_table(header, rows, left: int = 1) -> str:
    def cell(tag, i, v):
        return f"<{tag}{' class=l' if i < left or i == len(header) - 1 else ''}>{html.escape(str(v))}</{tag}>"
    h = "".join(cell("th", i, v) for i, v in enumerate(header))
    body = "".join("<tr>" + "".join(cell("td", i, v) for i, v in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def _roc_figure(cname: str, diagnosers: dict) -> str | None:
    from ehadata.analysis.plots import figure_axes, line_style, png_base64

    curves = {d: c["plots"]["roc"] for d, c in diagnosers.items() if c["status"] == OK and c["plots"]["roc"]}
    if not curves:
        return None
    fig, ax = figure_axes()
    for i, (d, r) in enumerate(curves.items()):
        ax.step(r["fpr"], r["tpr"], where="post", label=f"{d} (AUC {_f(r['auc'])})", **line_style(i))
    ax.plot([0, 1], [0, 1], ":", color="grey")
    ax.set_xlabel("false positive rate [fraction of healthy runs]")
    ax.set_ylabel("true positive rate [fraction of faulty runs]")
    ax.set_title(f"{cname}: per-run ROC")
    ax.legend(fontsize=6, loc="lower right")
    return png_base64(fig)


def _delay_figure(cname: str, diagnosers: dict) -> str | None:
    from ehadata.analysis.plots import plot_delays, png_base64

    delays = {d: np.array([x for v in c["plots"]["delays_s"].values() for x in v], dtype=float)
              for d, c in diagnosers.items() if c["status"] == OK}
    delays = {d: v for d, v in delays.items() if v.size}
    if not delays:
        return None
    return png_base64(plot_delays(delays, title=f"{cname}: delay of the detected runs"))


def _confusions(diagnosers: dict) -> list[str]:
    parts = []
    for d, c in diagnosers.items():
        if c["status"] != OK or "confusion" not in c:
            continue
        cm = c["confusion"]
        labels = cm["labels"]
        rows = [[t, *row] for t, row in zip(labels, cm["matrix"])]
        accuracy = _ci(c["isolation_accuracy"], c["isolation_accuracy_ci"])
        parts.append(f"<p>{html.escape(d)}: isolation accuracy {accuracy} "
                     f"(rows: true class, columns: isolated class, held-out runs)</p>")
        parts.append(_html_table(["true \\ isolated", *labels], rows))
    return parts


def _curve_figures(cname: str, c: dict) -> list[str]:
    from ehadata.analysis.plots import plot_detection_curve, png_base64

    parts = []
    for curve in c["detection_curves"]:
        what = "magnitude" if curve["variable"] == "magnitude" else "alpha"
        title = f"{cname} / {curve['fault_class']}: detected fraction against {what}"
        parts.append(f"<img alt='{html.escape(title)}' src='data:image/png;base64,"
                     f"{png_base64(plot_detection_curve(curve, title=title))}'>")
    if not c["detection_curves"] and not c["detection_curves_not_drawn"]:
        parts.append("<p>No detection-probability figure: no diagnoser was evaluated on faulty held-out runs "
                     "here.</p>")
    for line in c["detection_curves_not_drawn"]:
        parts.append(f"<p>Not drawn: {html.escape(line)}.</p>")
    return parts


def page(doc: dict) -> str:
    """``benchmark.html``: per campaign its table, the ROC, the delays, the detection fraction
    against magnitude and alpha per fault class, and the confusion matrices."""
    s = doc["suite"]
    title = markdown(doc).split("\n")[0][2:]
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
             f"<style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>",
             f"<p>ehadata {html.escape(doc['ehadata_version'])}; suite {html.escape(s['file'])} sha256 "
             f"{s['sha256']}; {html.escape(doc['protocol'])}.</p>", f"<p>{html.escape(DEFINITIONS)}</p>"]
    for cname, c in doc["campaigns"].items():
        parts.append(f"<h2>{html.escape(cname)}</h2><p>{html.escape(c['description'])}; controller "
                     f"{html.escape(str(c['controller']))}; {c['n_runs']} runs "
                     f"({html.escape(', '.join(f'{k} {v}' for k, v in c['classes'].items()))}); root seed "
                     f"{c['root_seed']}; campaign sha256 {c['campaign_sha256']}</p>")
        parts += [_html_table(TABLE_HEADER, table_rows(c)), f"<p>{html.escape(LEGEND)}</p>"]
        for fig in (_roc_figure(cname, c["diagnosers"]), _delay_figure(cname, c["diagnosers"])):
            if fig:
                parts.append(f"<img alt='' src='data:image/png;base64,{fig}'>")
        parts.append("<h3>Detection probability against the fault's size and evolution rate</h3>")
        parts += _curve_figures(cname, c)
        parts += _confusions(c["diagnosers"])
    parts.append("</body></html>")
    return "\n".join(parts)


def write_html(doc: dict, path) -> None:
    """Write :func:`page`."""
    write_atomic(Path(path), page(json.loads(json.dumps(clean_json(doc)))))


__all__ = ["COLUMNS", "DEFINITIONS", "LEGEND", "TABLE_HEADER", "benchmark_document", "markdown", "page", "table_rows",
           "write_html", "write_markdown"]
