"""Confidence intervals over runs and the ranking of diagnosers with them.

* :func:`wilson_interval`: Wilson score interval of a binomial proportion [1]_ (detection
  and false-alarm probabilities from ``k`` of ``n`` runs);
* :func:`bootstrap_ci`: percentile bootstrap interval of any per-run statistic [2]_,
  resampling runs with replacement from a seeded :class:`numpy.random.Generator`;
* :func:`rank_diagnosers`: paired bootstrap over the same runs for several diagnosers,
  with the probability of each being the best.

References
----------
.. [1] E. B. Wilson, "Probable inference, the law of succession, and statistical
   inference", *J. American Statistical Association* 22(158), 209-212, 1927.
.. [2] B. Efron and R. J. Tibshirani, *An Introduction to the Bootstrap*, Chapman & Hall,
   1993 (ch. 13, the percentile interval).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
from scipy.stats import norm

from ehadata.errors import NotApplicableError, bad_value
from ehadata.metrics._common import check_real


@dataclass(frozen=True, kw_only=True)
class ConfidenceInterval:
    """A point estimate with a two-sided confidence interval.

    Attributes
    ----------
    estimate, lower, upper : float or ndarray
        Point estimate and interval bounds (arrays for vectorised Wilson intervals).
    confidence : float
        Nominal coverage in (0, 1).
    method : str
        ``"wilson"`` or ``"bootstrap-percentile"``.
    """

    estimate: float | np.ndarray
    lower: float | np.ndarray
    upper: float | np.ndarray
    confidence: float
    method: str


def _confidence(confidence: float) -> float:
    return check_real("confidence", confidence, "a float in (0, 1)", low=0.0, high=1.0,
                      low_open=True, high_open=True)


def wilson_interval(successes: int | np.ndarray, trials: int | np.ndarray, *,
                    confidence: float = 0.95) -> ConfidenceInterval:
    """Wilson score interval of the proportion ``successes / trials``.

    With ``p = k / n`` and ``z = Phi^-1((1 + confidence) / 2)``::

        centre = (p + z^2 / (2n)) / (1 + z^2 / n)
        half   = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / (4 n^2))

    the interval is ``[centre - half, centre + half]``, always inside [0, 1] and not
    degenerate at ``k = 0`` or ``k = n`` [1]_.

    Parameters
    ----------
    successes, trials : int or ndarray of int
        ``0 <= successes <= trials``; broadcast together.
    confidence : float, default 0.95

    Returns
    -------
    ConfidenceInterval
        ``estimate = k / n``; all three NaN where ``trials == 0``.
    """
    c = _confidence(confidence)
    k = np.asarray(successes)
    n = np.asarray(trials)
    if not (np.issubdtype(k.dtype, np.integer) and np.issubdtype(n.dtype, np.integer)):
        raise bad_value("successes/trials", "integer counts", f"dtypes {k.dtype}, {n.dtype}")
    if np.any(k < 0) or np.any(k > n):
        raise bad_value("successes", "counts in [0, trials]", k.tolist())
    z = float(norm.ppf(0.5 + c / 2.0))
    kf, nf = np.broadcast_arrays(k.astype(np.float64), n.astype(np.float64))
    with np.errstate(invalid="ignore", divide="ignore"):
        p = kf / nf
        denom = 1.0 + z * z / nf
        centre = (p + z * z / (2.0 * nf)) / denom
        half = z / denom * np.sqrt(p * (1.0 - p) / nf + z * z / (4.0 * nf * nf))
    # Exact ends at k = 0 and k = n, and lower <= p <= upper, against rounding.
    empty = nf == 0
    lower = np.where(empty, np.nan, np.where(kf == 0, 0.0, np.minimum(centre - half, p)))
    upper = np.where(empty, np.nan, np.where(kf == nf, 1.0, np.maximum(centre + half, p)))
    estimate = np.where(empty, np.nan, p)
    if estimate.ndim == 0:
        return ConfidenceInterval(estimate=float(estimate), lower=float(lower),
                                  upper=float(upper), confidence=c, method="wilson")
    return ConfidenceInterval(estimate=estimate, lower=lower, upper=upper, confidence=c,
                              method="wilson")


def _values_1d(name: str, values: object) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1 or v.shape[0] < 2:
        raise bad_value(name, "a 1-D array of at least 2 per-run values", f"shape {v.shape}")
    return v


def _bootstrap_indices(n: int, n_resamples: int, rng: np.random.Generator | int) -> np.ndarray:
    if isinstance(n_resamples, bool) or not isinstance(n_resamples, (int, np.integer)) \
            or n_resamples < 1:
        raise bad_value("n_resamples", "an int >= 1", n_resamples)
    gen = np.random.default_rng(rng)
    return gen.integers(0, n, size=(int(n_resamples), n))


def _replicates(name: str, statistic: Callable[..., np.ndarray], sample: np.ndarray) -> np.ndarray:
    reps = np.asarray(statistic(sample, axis=-1), dtype=np.float64)
    bad = int(np.isnan(reps).sum())
    if bad:
        raise NotApplicableError(
            f"bootstrap of {name}: the statistic is NaN for {bad} of {reps.size} resamples; "
            "use a statistic defined on every resample (e.g. nanmean over enough runs)")
    return reps


def bootstrap_ci(values: np.ndarray, *, rng: np.random.Generator | int,
                 statistic: Callable[..., np.ndarray] = np.mean, n_resamples: int = 2000,
                 confidence: float = 0.95) -> ConfidenceInterval:
    """Percentile bootstrap confidence interval of a statistic of per-run values.

    Draws ``n_resamples`` resamples of the ``n`` runs with replacement, evaluates
    ``statistic`` on each and returns the ``(1 - confidence) / 2`` and
    ``(1 + confidence) / 2`` quantiles of the replicates [2]_.

    Parameters
    ----------
    values : ndarray, shape (n_runs,)
        One value per run (e.g. ``detected`` as 0/1, a delay, a false-alarm count).
    rng : numpy.random.Generator or int
        The generator, or a seed for :func:`numpy.random.default_rng`; required so that
        every interval is reproducible.
    statistic : callable, default numpy.mean
        Called as ``statistic(array, axis=-1)``; ``numpy.median``, ``numpy.nanmean`` work.
    n_resamples : int, default 2000
    confidence : float, default 0.95

    Returns
    -------
    ConfidenceInterval
        ``estimate = statistic(values)``.

    Raises
    ------
    NotApplicableError
        If the statistic is NaN on the data or on some resample.
    """
    c = _confidence(confidence)
    v = _values_1d("values", values)
    estimate = float(_replicates("values", statistic, v))
    reps = _replicates("values", statistic, v[_bootstrap_indices(v.shape[0], n_resamples, rng)])
    lower, upper = np.quantile(reps, [0.5 - c / 2.0, 0.5 + c / 2.0])
    return ConfidenceInterval(estimate=estimate, lower=float(lower), upper=float(upper),
                              confidence=c, method="bootstrap-percentile")


@dataclass(frozen=True, kw_only=True)
class RankedDiagnoser:
    """One line of a diagnoser ranking.

    Attributes
    ----------
    name : str
    rank : int
        1 + the number of diagnosers with a strictly better point estimate: equal estimates
        (within a relative 1e-12) share a rank (competition ranking 1, 1, 3).
    interval : ConfidenceInterval
        Estimate and percentile bootstrap interval of the statistic.
    p_best : float
        Fraction of the paired resamples in which this diagnoser is the best (ties share).
    """

    name: str
    rank: int
    interval: ConfidenceInterval
    p_best: float


def rank_diagnosers(values: Mapping[str, np.ndarray], *, higher_is_better: bool,
                    rng: np.random.Generator | int,
                    statistic: Callable[..., np.ndarray] = np.mean,
                    n_resamples: int = 2000,
                    confidence: float = 0.95) -> tuple[RankedDiagnoser, ...]:
    """Rank diagnosers by a per-run statistic with paired bootstrap intervals.

    All diagnosers are evaluated on the same runs, so the resampled run indices are shared
    (paired bootstrap): the differences between diagnosers are not blurred by the
    run-to-run spread they have in common.

    Parameters
    ----------
    values : mapping of str to ndarray of shape (n_runs,)
        Per-run values of every diagnoser, on the same runs in the same order.
    higher_is_better : bool
        True for detection rates or AUCs, False for delays or false-alarm counts.
    rng, statistic, n_resamples, confidence
        As in :func:`bootstrap_ci`.

    Returns
    -------
    tuple of RankedDiagnoser
        Sorted by rank, and within a rank by the paired-bootstrap ``p_best`` (higher first;
        then the mapping order).
    """
    if len(values) < 1:
        raise bad_value("values", "a mapping of at least one diagnoser", dict(values))
    c = _confidence(confidence)
    names = list(values)
    arrays = [_values_1d(f"values[{n!r}]", values[n]) for n in names]
    n_runs = arrays[0].shape[0]
    for name, a in zip(names, arrays):
        if a.shape[0] != n_runs:
            raise bad_value(f"values[{name!r}]", f"an array shaped ({n_runs},)",
                            f"shape {a.shape}")
    idx = _bootstrap_indices(n_runs, n_resamples, rng)
    estimates = np.array([float(_replicates(n, statistic, a)) for n, a in zip(names, arrays)])
    reps = np.stack([_replicates(n, statistic, a[idx]) for n, a in zip(names, arrays)])
    sign = 1.0 if higher_is_better else -1.0
    best = sign * reps == np.max(sign * reps, axis=0)
    p_best = (best / best.sum(axis=0)).mean(axis=1)
    lower, upper = np.quantile(reps, [0.5 - c / 2.0, 0.5 + c / 2.0], axis=1)
    signed = sign * estimates
    tied = np.isclose(signed[:, None], signed[None, :], rtol=1e-12, atol=0.0)
    ranks = 1 + np.sum((signed[None, :] > signed[:, None]) & ~tied, axis=1)
    order = sorted(range(len(names)), key=lambda j: (ranks[j], -p_best[j], j))
    return tuple(
        RankedDiagnoser(
            name=names[j], rank=int(ranks[j]), p_best=float(p_best[j]),
            interval=ConfidenceInterval(estimate=float(estimates[j]), lower=float(lower[j]),
                                        upper=float(upper[j]), confidence=c,
                                        method="bootstrap-percentile"))
        for j in order)
