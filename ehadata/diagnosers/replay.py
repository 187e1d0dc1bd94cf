"""Shared bookkeeping of the offline replays: replay steps and the non-finite check.

A replay recomputes an in-loop observer from the stored measurements and commands
(:mod:`ehadata.diagnosers.observers`, :mod:`ehadata.diagnosers.fdtde`). The observers are
discrete-time at the controller's sample time; at a coarser recording interval ``T`` a
replay runs ``m = ceil(T / h)`` steps per recorded interval (:func:`replay_steps`), ``h``
the replay's ``max_step_s`` or, by default, a step at which its integration is stable for
its gains (:func:`stable_step_s`). Whatever the step, a replay whose output goes non-finite while its
inputs are finite has failed, and :func:`check_replay_finite` says so with the run, the
time and the step, rather than leaving NaN for a later stage to misreport as a divergence.
"""

from __future__ import annotations

import math

import numpy as np

from ehadata.diagnosers.runs import Runs
from ehadata.errors import NotApplicableError, bad_value


def stable_step_s(rates_per_s, factor: float) -> float:
    """``factor / max |lambda|``: the default replay step for the observer poles ``rates_per_s`` [s].

    ``factor`` is 2 for an RK4 step (its real-axis stability limit is ``2.79 / |lambda|``) and
    1 for an explicit Euler step (stable below ``2 / |lambda|``, without oscillation below
    ``1 / |lambda|``). Infinite without poles.
    """
    fastest = float(np.max(np.abs(np.asarray(rates_per_s, dtype=np.complex128)), initial=0.0))
    return math.inf if fastest == 0.0 else factor / fastest


def replay_steps(runs: Runs, max_step_s: float | None, who: str, default_step_s) -> np.ndarray:
    """Replay steps per recorded interval of every run, ``m_i = max(1, ceil(T / h_i))``.

    ``h_i`` is ``max_step_s`` when given, else ``default_step_s[i]`` (e.g. from
    :func:`stable_step_s`); ``m_i = 1`` whenever ``T <= h_i``, so that a file recorded at the
    controller rate is replayed with the loop's own steps.
    """
    if max_step_s is not None and (isinstance(max_step_s, bool) or not isinstance(max_step_s, (int, float))
                                   or not math.isfinite(max_step_s) or max_step_s <= 0):
        raise bad_value(f"{who}.max_step_s", "a finite float > 0 [s] or None", max_step_s)
    T = runs.dt_s
    steps = [float(max_step_s)] * len(runs) if max_step_s is not None else [float(h) for h in default_step_s]
    return np.array([max(1, math.ceil(T / h - 1e-9)) for h in steps], dtype=np.int64)


def alive(inputs: np.ndarray) -> np.ndarray:
    """Samples before the first non-finite input of each run, ``(n_runs, n_time)`` (the replays stop there)."""
    ok = np.isfinite(inputs)
    if ok.ndim == 3:
        ok = ok.all(axis=2)
    return np.logical_and.accumulate(ok, axis=1)


def check_replay_finite(who: str, out: np.ndarray, valid: np.ndarray, runs: Runs, steps: np.ndarray) -> None:
    """Refuse a replay output that went non-finite while its inputs were finite (the replay failed).

    ``out`` is ``(n_runs, n_time[, ...])``, ``valid`` the samples with finite inputs
    (:func:`alive`) and ``steps`` the replay steps per recorded interval of every run.

    Raises
    ------
    NotApplicableError
        Naming the first such run, the time and the replay step.
    """
    bad = ~np.isfinite(out).reshape(out.shape[0], out.shape[1], -1).all(axis=2) & valid
    if bad.any():
        i = int(np.flatnonzero(bad.any(axis=1))[0])
        k = int(np.argmax(bad[i]))
        T = runs.dt_s
        raise NotApplicableError(
            f"{who}: the replay went non-finite at t = {runs.time_s[k]:.6g} s in run {int(runs.index[i])} while "
            f"its inputs are finite (recording interval {T:.6g} s, {int(steps[i])} replay steps of "
            f"{T / int(steps[i]):.6g} s); give a smaller max_step_s")


__all__ = ["alive", "check_replay_finite", "replay_steps", "stable_step_s"]
