"""Detection probability against the fault magnitude and the evolution rate alpha.

Every benchmark cell keeps, per faulty held-out run, what these curves need
(:func:`heldout_fault_runs`): the run's class and fault kinds, the steady magnitude of its
earliest fault in the kind's own unit (:data:`MAGNITUDE_UNITS`: ``C_t0`` of a leakage (3.9) in
m^3/(s Pa^0.5), ``1 - nu_final`` of a loss of effectiveness, ``zeta_u`` of a valve bias in V,
the steady sensor bias (6.2) in m, m/s or Pa), the leakage's alpha in 1/s (NaN for the other
kinds; ``inf``, written as null, for a step), the onset, and the diagnoser's outcome and delay.
The magnitudes are the dataset's label columns, not estimates from the truth signals.

:func:`detection_curves` bins, per fault class of single faults, the runs by ``|magnitude|``
and, where the class sweeps it, by alpha (:func:`equal_count_bins`: about equal numbers of
runs per bin, at least :data:`MIN_RUNS_PER_BIN` each, ties kept in one bin), and gives per bin
and diagnoser the detected fraction of its evaluated runs (detected / (detected + false alarm
+ missed), as the table's detected fraction) with its Wilson 95 % interval. Runs with several
faults have no single magnitude and are not binned.
"""

from __future__ import annotations

import math

import numpy as np

from ehadata.faults import TRUTH_CHANNELS, TRUTH_UNITS
from ehadata.metrics import wilson_interval
from ehadata.metrics.detection import DETECTED, FALSE_ALARM, MISSED

#: Unit of the ``magnitude`` label per fault kind.
MAGNITUDE_UNITS = {k: u.replace("*", " ") for k, u in zip(TRUTH_CHANNELS, TRUTH_UNITS)}
#: The quantity the magnitude is, per fault kind, for the axis label.
MAGNITUDE_QUANTITY = {"leakage": "C_t0 (3.9)", "loe": "1 - nu_final (3.10)", "valve_bias": "|zeta_u|",
                      "sensor_position": "|f_s| steady (6.2)", "sensor_velocity": "|f_s| steady (6.2)",
                      "sensor_pressure": "|f_s| steady (6.2)"}
#: Smallest number of runs in a bin (a class with fewer runs has one bin).
MIN_RUNS_PER_BIN = 5
#: Largest number of bins of a curve.
MAX_BINS = 6
#: A positive axis spanning more than this ratio is drawn on a logarithmic scale.
LOG_SPAN = 20.0
#: Outcomes that count in the detected fraction (the rest are exclusions).
EVALUATED = (DETECTED, FALSE_ALARM, MISSED)


def heldout_fault_runs(ev) -> dict:
    """Per faulty held-out run of an :class:`~ehadata.analysis.evaluation.Evaluation`: parallel lists.

    Returns
    -------
    dict
        ``run`` (dataset run index), ``fault_class``, ``fault_kinds``, ``magnitude``,
        ``alpha_per_s``, ``onset_s``, ``outcome``, ``delay_s`` (NaN unless detected), one entry
        per faulty held-out run in held-out order, and ``units``: the magnitude unit of every
        fault kind present.
    """
    h, r = ev.heldout, ev.report
    lab = h.labels
    rows = np.flatnonzero(r.faulty)
    kinds = sorted({k for v in lab["fault_kinds"][rows].tolist() for k in str(v).split("+") if k})
    return {"run": [int(h.index[i]) for i in rows],
            "fault_class": [str(lab["fault_class"][i]) for i in rows],
            "fault_kinds": [str(lab["fault_kinds"][i]) for i in rows],
            "magnitude": [float(lab["magnitude"][i]) for i in rows],
            "alpha_per_s": [float(lab["alpha_per_s"][i]) for i in rows],
            "onset_s": [float(h.onset_s[i]) for i in rows],
            "outcome": [str(r.outcome[i]) for i in rows],
            "delay_s": [float(r.detection_delay_s[i]) for i in rows],
            "units": {k: MAGNITUDE_UNITS.get(k, "") for k in kinds}}


def equal_count_bins(x, *, min_runs: int = MIN_RUNS_PER_BIN, max_bins: int = MAX_BINS) -> np.ndarray:
    """Bin index of every value of ``x``: bins in increasing order with about equal counts.

    The number of bins is ``min(max_bins, n // min_runs)`` (at least 1) for the ``n`` finite
    values; equal values always share a bin, and a last bin with fewer than ``min_runs``
    values joins the one before.

    Parameters
    ----------
    x : array_like, shape (n_runs,)

    Returns
    -------
    ndarray of int, shape (n_runs,)
        0, 1, ... in increasing ``x``; -1 for a non-finite value.
    """
    x = np.asarray(x, dtype=float)
    out = np.full(x.shape, -1, dtype=np.int64)
    finite = np.isfinite(x)
    n = int(finite.sum())
    if n == 0:
        return out
    n_bins = max(1, min(max_bins, n // min_runs))
    target = n / n_bins
    values, counts = np.unique(x[finite], return_counts=True)
    bin_of_value = np.zeros(values.size, dtype=np.int64)
    b, filled, total = 0, 0, 0
    for j, c in enumerate(counts):
        if filled and total >= target * (b + 1) - 1e-9 and b + 1 < n_bins:
            b, filled = b + 1, 0
        bin_of_value[j] = b
        filled += c
        total += c
    if b > 0 and filled < min_runs:
        bin_of_value[bin_of_value == b] = b - 1
    out[finite] = bin_of_value[np.searchsorted(values, x[finite])]
    return out


def binned_fractions(bins: np.ndarray, outcome, *, confidence: float = 0.95) -> dict:
    """Per bin: evaluated runs, detected runs, the detected fraction and its Wilson interval.

    Parameters
    ----------
    bins : ndarray of int, shape (n_runs,)
        From :func:`equal_count_bins` (-1: not binned).
    outcome : sequence of str, shape (n_runs,)
        Detection outcomes; runs with an outcome outside :data:`EVALUATED` are not counted.

    Returns
    -------
    dict
        ``n``, ``n_detected`` (int lists), ``fraction``, ``ci_low``, ``ci_high`` (float lists,
        NaN for a bin without evaluated runs), one entry per bin ``0 .. bins.max()``.
    """
    outcome = np.asarray(outcome, dtype=str)
    counted = np.isin(outcome, EVALUATED)
    n_bins = int(bins.max()) + 1 if bins.size else 0
    n = np.array([int(np.sum(counted & (bins == b))) for b in range(n_bins)], dtype=np.int64)
    k = np.array([int(np.sum((outcome == DETECTED) & (bins == b))) for b in range(n_bins)], dtype=np.int64)
    ci = wilson_interval(k, n, confidence=confidence)
    return {"n": n.tolist(), "n_detected": k.tolist(), "fraction": np.atleast_1d(ci.estimate).tolist(),
            "ci_low": np.atleast_1d(ci.lower).tolist(), "ci_high": np.atleast_1d(ci.upper).tolist()}


def _single_kind(kinds: list[str]) -> str | None:
    unique = set(kinds)
    if len(unique) != 1:
        return None
    (k,) = unique
    return k if k and "+" not in k else None


def detection_curves(runs: dict, outcomes: dict[str, list[str]]) -> tuple[list[dict], list[str]]:
    """Detection fraction against magnitude and alpha, per fault class, for every diagnoser.

    Parameters
    ----------
    runs : dict
        The campaign's faulty held-out runs: parallel lists ``fault_class``, ``fault_kinds``,
        ``magnitude``, ``alpha_per_s`` (None for NaN), as :func:`heldout_fault_runs`.
    outcomes : dict of str to list of str
        Per diagnoser, the outcome of each of those runs.

    Returns
    -------
    curves : list of dict
        One per fault class and variable (``"magnitude"``, then ``"alpha_per_s"`` where the
        class has at least two distinct finite alphas): ``fault_class``, ``variable``,
        ``quantity``, ``unit``, ``log_x``, ``x_low`` / ``x_median`` / ``x_high`` of each bin,
        ``n_runs`` per bin, and ``diagnosers``: per diagnoser :func:`binned_fractions`.
    skipped : list of str
        One line per fault class that has no curve, with the reason.
    """
    cls = np.asarray(runs["fault_class"], dtype=str)
    curves, skipped = [], []
    for c in sorted(set(cls.tolist())):
        rows = np.flatnonzero(cls == c)
        kind = _single_kind([runs["fault_kinds"][i] for i in rows])
        if kind is None:
            skipped.append(f"{c}: runs with several faults (or several kinds) have no single magnitude")
            continue
        mag = np.abs(finite_or_nan(runs["magnitude"])[rows])
        alpha = finite_or_nan(runs["alpha_per_s"])[rows]
        variables = [("magnitude", mag, MAGNITUDE_QUANTITY.get(kind, "magnitude"), MAGNITUDE_UNITS.get(kind, ""))]
        finite_alpha = alpha[np.isfinite(alpha)]
        if np.unique(finite_alpha).size >= 2:
            variables.append(("alpha_per_s", alpha, "evolution rate alpha (3.9)", "1/s"))
        for variable, x, quantity, unit in variables:
            bins = equal_count_bins(x)
            if bins.max() < 0:
                skipped.append(f"{c}: no finite {variable}")
                continue
            if variable == "magnitude" and np.unique(x[np.isfinite(x)]).size < 2:
                skipped.append(f"{c}: a single magnitude ({x[np.isfinite(x)][0]:.3g} {unit}), not swept")
                continue
            groups = [x[bins == b] for b in range(int(bins.max()) + 1)]
            pos = x[np.isfinite(x)]
            curves.append({
                "fault_class": c, "variable": variable, "quantity": quantity, "unit": unit,
                "log_x": bool(pos.min() > 0 and pos.max() / pos.min() > LOG_SPAN),
                "x_low": [float(g.min()) for g in groups], "x_median": [float(np.median(g)) for g in groups],
                "x_high": [float(g.max()) for g in groups], "n_runs": [int(g.size) for g in groups],
                "diagnosers": {d: binned_fractions(bins, np.asarray(o, dtype=str)[rows])
                               for d, o in outcomes.items()}})
    return curves, skipped


def finite_or_nan(values) -> np.ndarray:
    """A JSON list (None for NaN) as a float array."""
    return np.array([math.nan if v is None else v for v in values], dtype=float)


__all__ = ["EVALUATED", "LOG_SPAN", "MAGNITUDE_QUANTITY", "MAGNITUDE_UNITS", "MAX_BINS", "MIN_RUNS_PER_BIN",
           "binned_fractions", "detection_curves", "equal_count_bins", "finite_or_nan", "heldout_fault_runs"]
