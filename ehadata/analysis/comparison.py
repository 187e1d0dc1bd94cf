"""ROC curves of several diagnosers on the same held-out runs (per run and per sample).

Each diagnoser is fitted on the training split (as in :func:`~ehadata.analysis.evaluate`);
its held-out scores give the per-run ROC (a run's score is its peak dwell-applied score,
from the onset on for faulty runs) and the per-sample ROC (TEP-style: the dwell-applied
score of every armed valid sample, positive from the onset, so that every point is an
operating point of the alarm logic). Both sort the scores once
(:func:`ehadata.metrics.roc_curve`).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass

from ehadata.analysis.evaluation import Evaluation, evaluate
from ehadata.diagnosers import Diagnoser, Runs, make_diagnoser
from ehadata.errors import ConfigError
from ehadata.metrics import RocCurve


@dataclass(frozen=True, kw_only=True)
class RocComparison:
    """Per-run and per-sample ROC of every diagnoser.

    Attributes
    ----------
    run : dict of str to RocCurve
    sample : dict of str to RocCurve
    evaluations : dict of str to Evaluation
    """

    run: dict
    sample: dict
    evaluations: dict

    def write_csv(self, path) -> None:
        """Columns ``diagnoser, kind, fpr, tpr, threshold, auc``."""
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["diagnoser", "kind", "fpr", "tpr", "threshold", "auc"])
            for kind, curves in (("run", self.run), ("sample", self.sample)):
                for name, c in curves.items():
                    for f, t, th in zip(c.fpr, c.tpr, c.thresholds):
                        w.writerow([name, kind, f"{f:.6g}", f"{t:.6g}", f"{th:.6g}", f"{c.auc:.6g}"])


def compare_roc(runs: Runs, names, *, params: dict | None = None, progress=None, **kwargs) -> RocComparison:
    """Fit every diagnoser of ``names`` and take its held-out ROC curves from :func:`evaluate`.

    ``names`` are registry names or :class:`~ehadata.diagnosers.Diagnoser` instances;
    ``params`` maps a registry name to its hyperparameters; ``kwargs`` go to
    :func:`~ehadata.analysis.evaluate`. The per-sample ROC is thinned by a constant stride to
    at most :data:`~ehadata.analysis.evaluation.MAX_SAMPLE_POINTS` samples.
    """
    names = list(names)
    if not names:
        raise ConfigError("--diagnosers must name at least one diagnoser")
    evals: dict[str, Evaluation] = {}
    run_c: dict[str, RocCurve] = {}
    samp_c: dict[str, RocCurve] = {}
    for n in names:
        d = n if isinstance(n, Diagnoser) else make_diagnoser(n, **(params or {}).get(n, {}))
        ev = evaluate(runs, d, progress=progress, **kwargs)
        evals[ev.name] = ev
        if ev.roc is not None:
            run_c[ev.name] = ev.roc
        if ev.sample_roc is not None:
            samp_c[ev.name] = ev.sample_roc
    return RocComparison(run=run_c, sample=samp_c, evaluations=evals)
