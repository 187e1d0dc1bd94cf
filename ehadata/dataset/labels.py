"""Label columns of runs, from their plans (class, split, seed) and their simulation results.

See :data:`ehadata.dataset.schema.LABELS` for the columns. The run's onset ``onset_s`` is the
*earliest* onset of its faults, and ``magnitude``, ``end_s`` and ``alpha_per_s`` describe the
fault with that onset (the *earliest fault*: the first listed among those with the earliest
onset), whatever the order of the scenario's fault list; the per-fault columns keep every
fault. :func:`fault_labels` computes these per-run fault labels from a list of faults; the
generator (:func:`run_labels`) and :meth:`ehadata.diagnosers.Runs.from_result` both call it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence

import numpy as np

from ehadata.campaign import RunPlan
from ehadata.dataset.schema import LABELS
from ehadata.result import SimulationResult


def _component(faults) -> str:
    parts = {f.component for f in faults}
    return "+".join(c for c in ("actuator", "sensor") if c in parts) or "none"


def _alpha(fault) -> float:
    return float(getattr(fault, "alpha_per_s", math.nan))


def _end(fault) -> float:
    return math.nan if fault.end_s is None else float(fault.end_s)


def earliest_fault(faults):
    """The fault with the earliest onset (the first listed among ties), or None without faults."""
    return min(faults, key=lambda f: f.onset_s, default=None)


def fault_labels(faults) -> dict:
    """Per-run fault labels of a run with the faults ``faults`` (a scenario's fault list).

    Returns
    -------
    dict
        ``fault_kinds`` (str, kinds joined by ``+`` in list order, ``""`` when healthy),
        ``n_faults`` (int), ``component`` (str), and of the earliest fault
        (:func:`earliest_fault`): ``onset_s``, ``magnitude``, ``end_s`` (NaN when it persists)
        and ``alpha_per_s`` (its leakage rate alpha, NaN when it is not a leakage); the
        floats are NaN for a healthy run.
    """
    first = earliest_fault(faults)
    return {
        "fault_kinds": "+".join(f.kind for f in faults),
        "n_faults": len(faults),
        "component": _component(faults),
        "onset_s": math.nan if first is None else float(first.onset_s),
        "magnitude": math.nan if first is None else float(first.magnitude),
        "end_s": math.nan if first is None else _end(first),
        "alpha_per_s": math.nan if first is None else _alpha(first),
    }


def run_labels(plans: Sequence[RunPlan], result: SimulationResult) -> dict[str, np.ndarray]:
    """The label columns of a batch of runs.

    Parameters
    ----------
    plans : sequence of RunPlan
        The runs, in the order of ``result``.
    result : SimulationResult
        Their simulation (its ``scenarios`` are the plans' scenarios).

    Returns
    -------
    dict of str to ndarray
        One entry per :data:`~ehadata.dataset.schema.LABELS` column: shape ``(n,)``, or
        ``(n, F)`` for per-fault columns with ``F = max(1, most faults of a run)``; strings
        as object arrays of ``str``.
    """
    n = len(plans)
    scenarios = result.scenarios
    n_slots = max(1, max(len(s.faults) for s in scenarios))
    out: dict[str, np.ndarray] = {}
    for column in LABELS:
        shape = (n, n_slots) if column.per_fault else (n,)
        if column.kind == "str":
            out[column.name] = np.full(shape, "", dtype=object)
        else:
            out[column.name] = np.full(shape, column.fill, dtype=column.kind)
    for i, (plan, sc) in enumerate(zip(plans, scenarios)):
        faults = sc.faults
        out["fault_class"][i] = plan.fault_class
        out["split"][i] = plan.split
        for key, value in fault_labels(faults).items():
            out[key][i] = value
        out["seed"][i] = plan.noise_seed
        out["status"][i] = result.status[i]
        out["diverged_at_s"][i] = result.diverged_at_s[i]
        out["divergence_reason"][i] = result.divergence_reason[i]
        out["controller"][i] = sc.controller.name
        out["scenario"][i] = json.dumps(plan.scenario, separators=(",", ":"))
        for j, fault in enumerate(faults):
            out["fault_kind"][i, j] = fault.kind
            out["fault_component"][i, j] = fault.component
            out["fault_magnitude"][i, j] = fault.magnitude
            out["fault_alpha_per_s"][i, j] = _alpha(fault)
            out["fault_onset_s"][i, j] = fault.onset_s
            out["fault_end_s"][i, j] = _end(fault)
    return out
