"""Drawings of computed results (matplotlib); computing stays elsewhere.

Every function draws on a given ``ax`` or on a new :class:`matplotlib.figure.Figure`, and
returns the figure. New figures are made without :mod:`matplotlib.pyplot`, so nothing here
selects or changes the matplotlib backend, and figures are not kept open by pyplot (a notebook
shows one with ``display(fig)``, or draws on its own ``plt.subplots()`` axes). Curves differ in
line style as well as colour (:func:`line_style`); every axis names a quantity and its unit.
:func:`png_base64` embeds a figure in HTML.
"""

from __future__ import annotations

import base64
import io

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import SymmetricalLogLocator

from ehadata.metrics.stats import wilson_interval

#: Line styles cycled together with matplotlib's ten default colours; their periods (4 and
#: 10) make the first 20 curves differ in style or colour from each other, and neighbours in both.
LINE_STYLES = ("-", "--", "-.", ":")
#: Scores below this fraction of the threshold are drawn at it on the logarithmic score axis.
SCORE_FLOOR = 1e-3


def line_style(i: int) -> dict:
    """Keyword arguments of curve ``i``: colour ``C0``-``C9`` and a line style."""
    return {"color": f"C{i % 10}", "ls": LINE_STYLES[i % len(LINE_STYLES)]}


def figure_axes(ax=None, figsize=(6.4, 4.0)):
    """``(figure, axes)``: ``ax`` and its figure, or a new pyplot-free figure with one axes."""
    if ax is None:
        fig = Figure(figsize=figsize, dpi=90, layout="constrained")
        ax = fig.add_subplot()
    return ax.figure, ax


def plot_roc(curves: dict, *, ax=None, title: str = "ROC", per: str = "run", confidence: float | None = 0.95):
    """ROC curves ``{name: RocCurve}`` with their AUCs and pointwise confidence bands.

    Parameters
    ----------
    curves : dict of str to RocCurve
    per : {"run", "sample"}
        What the rates count, named on the axes.
    confidence : float or None, default 0.95
        Shade, at every point, the Wilson interval of the true positive rate over the
        curve's ``n_positive`` items (:func:`~ehadata.metrics.wilson_interval`); None: no bands.
        The false positive rate has an interval of the same kind over ``n_negative``.
    """
    fig, ax = figure_axes(ax)
    for i, (name, c) in enumerate(curves.items()):
        style = line_style(i)
        width = max(2.4 - 0.4 * i, 0.9)  # earlier curves wider, so that a curve on top of another shows
        ax.step(c.fpr, c.tpr, where="post", lw=width, zorder=2 + i, label=f"{name} (AUC {c.auc:.3f})", **style)
        if confidence is not None and c.n_positive > 0:
            band = wilson_interval(np.rint(c.tpr * c.n_positive).astype(np.int64), c.n_positive,
                                   confidence=confidence)
            ax.fill_between(c.fpr, band.lower, band.upper, step="post", color=style["color"], alpha=0.12, lw=0)
    ax.plot([0, 1], [0, 1], color="grey", ls=(0, (1, 3)), lw=0.8, label="chance")
    ax.set_xlim(-0.01, 1.01)
    ax.set_ylim(-0.01, 1.01)
    ax.set_xlabel(f"false positive rate [fraction of healthy {per}s]")
    ax.set_ylabel(f"true positive rate [fraction of faulty {per}s]")
    if confidence is not None:
        title = f"{title}\n(bands: pointwise {confidence:.0%} Wilson intervals of the true positive rate)"
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    return fig


def runs_per_class(fault_class, *, n_healthy: int = 2, per_class: int = 1, healthy: str = "healthy") -> np.ndarray:
    """Indices of the first ``n_healthy`` healthy runs and the first ``per_class`` runs of every
    other class, in order of the class names: a pick that shows every class of the file."""
    fault_class = np.asarray(fault_class).astype(str)
    picks = [np.flatnonzero(fault_class == healthy)[:n_healthy]]
    picks += [np.flatnonzero(fault_class == c)[:per_class] for c in sorted(set(fault_class) - {healthy})]
    return np.concatenate(picks).astype(np.int64)


def plot_scores(time_s, scores, threshold, onset_s, fault_class, *, run_index=None, score_kind: str = "residual",
                ax=None, title: str = ""):
    """Score traces of some runs against the threshold, with each run's fault onset.

    Parameters
    ----------
    time_s : ndarray, shape (n_time,)
    scores : ndarray, shape (n_runs, n_time)
    threshold : float
    onset_s : ndarray, shape (n_runs,)
        NaN for a healthy run; marked by a triangle on the top edge in the run's colour.
    fault_class : sequence of str, shape (n_runs,)
    run_index : sequence of int, shape (n_runs,), optional
        The runs' numbers in the dataset, for the legend (default 0, 1, ...).
    score_kind : str
        A key of :data:`ehadata.metrics.SCORE_KINDS`. A ``"residual"`` (>= 0) is drawn as
        ``score / threshold`` on a logarithmic axis (values below :data:`SCORE_FLOOR` at the
        floor), a ``"signed-residual"`` as ``score / threshold`` on a symmetric-log axis whose
        linear part is [-1, 1]; probabilities and anomaly scores as they are. A residual with a
        threshold that is not positive is drawn as it is.
    """
    fig, ax = figure_axes(ax, figsize=(7.6, 4.0))
    scores = np.asarray(scores, dtype=np.float64)
    run_index = np.arange(scores.shape[0]) if run_index is None else np.asarray(run_index)
    relative = score_kind in ("residual", "signed-residual") and np.isfinite(threshold) and threshold > 0
    y = np.where(np.isfinite(scores), scores, np.nan)
    if relative:
        y = y / threshold
        if score_kind == "residual":
            y = np.maximum(y, SCORE_FLOOR)
    for i in range(scores.shape[0]):
        style = line_style(i)
        ax.plot(time_s, y[i], lw=0.9, label=f"run {run_index[i]}: {fault_class[i]}", **style)
        if np.isfinite(onset_s[i]):
            ax.plot(onset_s[i], 1.0, marker="v", ms=7, color=style["color"], transform=ax.get_xaxis_transform(),
                    clip_on=False, zorder=5)
    level = 1.0 if relative else threshold
    ax.axhline(level, color="k", lw=1.4, label="threshold")
    if relative and score_kind == "residual":
        ax.set_yscale("log")
        ax.set_ylim(bottom=SCORE_FLOOR / 1.5)
        ax.set_ylabel("score / threshold [1], log scale")
    elif relative:
        ax.set_yscale("symlog", linthresh=1.0, linscale=0.6)
        ax.yaxis.set_major_locator(SymmetricalLogLocator(base=10.0, linthresh=1.0, subs=(1.0,)))
        ax.set_ylabel("score / threshold [1], symmetric log scale")
    else:
        ax.set_ylabel(f"score [1] ({score_kind})")
    ax.set_xlabel("time [s]")
    ax.set_title(f"{title}: score of held-out runs (triangles: fault onsets)" if title else
                 "score of held-out runs (triangles: fault onsets)", fontsize=9, pad=12)
    ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    return fig


def plot_delays(delays: dict, *, ax=None, title: str = "detection delay of the detected held-out runs"):
    """Box plot of detection delays ``{name: array}``; a name without a detection is listed as such."""
    fig, ax = figure_axes(ax)
    names = list(delays)
    data = [np.asarray(delays[n], dtype=np.float64) for n in names]
    data = [d[np.isfinite(d)] for d in data]
    ax.boxplot([d if d.size else [np.nan] for d in data], showfliers=True)
    ax.set_xticks(range(1, len(names) + 1),
                  [n if d.size else f"{n}\n(none detected)" for n, d in zip(names, data)], rotation=30,
                  ha="right", fontsize=7)
    ax.set_xlabel("diagnoser")
    ax.set_ylabel("detection delay [s]")
    ax.set_title(title, fontsize=9)
    return fig


def png_base64(fig) -> str:
    """The figure as a base64 PNG string."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def save(fig, path) -> None:
    """Write the figure to ``path`` (the format from its suffix)."""
    fig.savefig(path)


def plot_detection_curve(curve: dict, *, ax=None, title: str = ""):
    """Detected fraction per bin of a fault's magnitude or alpha, one line per diagnoser.

    Parameters
    ----------
    curve : dict
        One entry of :func:`ehadata.analysis.benchmark_curves.detection_curves`: bins
        (``x_median``, ``n_runs``), ``quantity``, ``unit``, ``log_x`` and per diagnoser
        ``fraction``, ``ci_low``, ``ci_high``. Each point is drawn at its bin's median with
        the Wilson interval as error bar (points of different diagnosers slightly apart so
        that the bars stay visible); the number of runs of every bin is written at the top.
    """
    fig, ax = figure_axes(ax, figsize=(7.6, 4.0))
    x = np.asarray(curve["x_median"], dtype=float)
    names = [d for d, f in curve["diagnosers"].items() if np.isfinite(np.asarray(f["fraction"], float)).any()]
    lo, hi = min(curve["x_low"]), max(curve["x_high"])
    spread = 0.04 * (np.log(hi / lo) if curve["log_x"] else hi - lo)
    for i, d in enumerate(names):
        f = curve["diagnosers"][d]
        y = np.asarray(f["fraction"], dtype=float)
        err = np.abs(np.vstack([y - np.asarray(f["ci_low"], float), np.asarray(f["ci_high"], float) - y]))
        shift = spread * (i - (len(names) - 1) / 2) / max(len(names), 1)
        xi = x * np.exp(shift) if curve["log_x"] else x + shift
        ax.errorbar(xi, y, yerr=err, marker="o", ms=3.5, lw=1.2, capsize=2.5, elinewidth=0.8, label=d,
                    **line_style(i))
    for xb, n in zip(x, curve["n_runs"]):
        ax.text(xb, 1.0, f"n={n}", transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=6.5)
    if curve["log_x"]:
        ax.set_xscale("log")
    ax.set_ylim(-0.03, 1.03)
    scale = ", log scale" if curve["log_x"] else ""
    ax.set_xlabel(f"{curve['quantity']} [{curve['unit']}]{scale} (bin medians)")
    ax.set_ylabel("detected fraction of the faulty runs [1]")
    ax.set_title(f"{title}\n(bars: Wilson 95 % intervals; n: runs per bin)" if title
                 else "(bars: Wilson 95 % intervals; n: runs per bin)", fontsize=9, pad=12)
    ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    return fig
