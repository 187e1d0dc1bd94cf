"""From a campaign to runs: per-run scenarios, noise seeds and splits, all validated up front.

Run indices follow the classes in file order: class 0 owns runs ``0 .. n_0 - 1``, and so on.
Every run's randomness comes from the root seed and its index alone, through
:class:`numpy.random.SeedSequence` spawn keys (see :func:`run_seed_sequence`):

* ``(index, 0)`` draws the run's sweep values, in declaration order (campaign sweeps, then the
  class's inline fault distributions, then its ``sweep`` entries);
* ``(index, 1)`` gives the run's noise seed (63 bits, so that it fits TOML and int64 columns).

A grid sweep takes no randomness: run ``k`` of a class takes grid point ``k mod G`` (the last
grid varies fastest). Splits are a label assignment, not run randomness: within each class,
``round(fraction * n)`` runs go to each split (largest remainder), placed by a permutation
drawn from spawn key ``(class position, 2)``; so every split holds every class.
"""

from __future__ import annotations

import bisect
import copy
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ehadata.campaign.distributions import Grid
from ehadata.campaign.paths import format_path, parse_path, set_path
from ehadata.campaign.spec import SPLIT_NAMES, Campaign, FaultClass, Sweep
from ehadata.errors import ConfigError

#: Spawn-key purposes (second entry of the key).
PURPOSE_DRAWS, PURPOSE_NOISE, PURPOSE_SPLIT = 0, 1, 2

_LEADING_PATH = re.compile(r"^([A-Za-z_][A-Za-z0-9_\-]*(?:\.[A-Za-z_][A-Za-z0-9_\-]*|\[\d+\])*)")


@dataclass(frozen=True, kw_only=True)
class RunPlan:
    """Everything needed to simulate one run and label it.

    Attributes
    ----------
    index : int
        Run index in the campaign.
    fault_class : str
        Name of the run's class.
    split : str
        ``train``, ``validation`` or ``test``.
    noise_seed : int
        The noise seed given to the simulator, in [0, 2^63).
    scenario : dict
        The run's validated scenario as a dictionary (``Scenario.to_dict()``), whose ``seed``
        is ``noise_seed``.
    batch_key : tuple
        ``(controller name, duration_s, sample_time_s, plant_step_s, u_max_v)``: runs sharing
        it may be simulated in one call.
    """

    index: int
    fault_class: str
    split: str
    noise_seed: int
    scenario: dict
    batch_key: tuple


def run_seed_sequence(root_seed: int, index: int, purpose: int) -> np.random.SeedSequence:
    """The seed sequence of run ``index`` for one ``purpose`` (see the module docstring)."""
    return np.random.SeedSequence(root_seed, spawn_key=(index, purpose))


def noise_seed(root_seed: int, index: int) -> int:
    """The noise seed of run ``index``: 63 bits of its ``PURPOSE_NOISE`` sequence."""
    state = run_seed_sequence(root_seed, index, PURPOSE_NOISE).generate_state(1, np.uint64)
    return int(state[0] >> np.uint64(1))


def _grid_value(sweeps: tuple[Sweep, ...], k: int) -> dict[int, object]:
    """Grid values of run ``k`` of a class, keyed by the position of the sweep."""
    grids = [(i, s.distribution.values) for i, s in enumerate(sweeps) if isinstance(s.distribution, Grid)]
    point = k % math.prod(len(v) for _, v in grids) if grids else 0
    chosen = {}
    for i, values in reversed(grids):
        point, pick = divmod(point, len(values))
        chosen[i] = values[pick]
    return chosen


def run_dict(campaign: Campaign, cls: FaultClass, index: int, k: int, seed: int) -> dict:
    """The scenario dictionary of run ``index`` (the ``k``-th of class ``cls``), unvalidated."""
    scenario = copy.deepcopy(campaign.base)
    scenario["faults"] = list(scenario.get("faults", [])) + copy.deepcopy(list(cls.faults))
    sweeps = campaign.sweeps + cls.sweeps
    grid = _grid_value(sweeps, k)
    rng = np.random.default_rng(run_seed_sequence(campaign.root_seed, index, PURPOSE_DRAWS))
    for i, sweep in enumerate(sweeps):
        value = grid[i] if i in grid else sweep.distribution.sample(rng)
        try:
            set_path(scenario, sweep.path, copy.deepcopy(value))
        except ConfigError as exc:
            raise ConfigError(f"{sweep.source}.field: {exc}") from None
    scenario["seed"] = seed
    return scenario


def _campaign_field(message: str, campaign: Campaign, cls: FaultClass) -> str:
    """Rewrite a scenario error so that it names the campaign field responsible."""
    match = _LEADING_PATH.match(message)
    if not match:
        return message
    tokens = parse_path("error", match.group(1))
    rest = message[match.end():]
    for sweep in reversed(campaign.sweeps + cls.sweeps):
        if tokens[: len(sweep.path)] == sweep.path:
            sub = format_path(("x",) + tokens[len(sweep.path):])[1:]
            return f"{sweep.source}{sub} (the value drawn for {format_path(tokens)}){rest}"
    n_base = len(campaign.base.get("faults", []))
    if tokens[0] == "faults" and len(tokens) > 1 and isinstance(tokens[1], int) and tokens[1] >= n_base:
        return f"classes.{cls.name}." + format_path(("faults", tokens[1] - n_base) + tokens[2:]) + rest
    return "base." + match.group(1) + rest


def _split_codes(campaign: Campaign, position: int, n: int) -> np.ndarray:
    """Split of each of the ``n`` runs of the class at ``position``, as indices into SPLIT_NAMES."""
    quotas = [f * n for f in campaign.splits.fractions()]
    counts = [math.floor(q) for q in quotas]
    for i in sorted(range(3), key=lambda i: (-(quotas[i] - counts[i]), i))[: n - sum(counts)]:
        counts[i] += 1
    labels = np.repeat(np.arange(3, dtype=np.int8), counts)
    rng = np.random.default_rng(run_seed_sequence(campaign.root_seed, position, PURPOSE_SPLIT))
    return rng.permutation(labels)


def _check_time_grid(campaign: Campaign, scenario, index: int, first) -> None:
    """One controller and time grid for the campaign, and a recording interval it can deliver."""
    if first is not None and scenario.controller.name != first.controller.name:
        raise ConfigError(f"controller must be the same for every run (one set of stored signals); "
                          f"got {first.controller.name!r} (run 0) and {scenario.controller.name!r} "
                          f"(run {index})")
    if first is not None and scenario.duration_s != first.duration_s:
        raise ConfigError(f"duration_s must be the same for every run (one time grid); "
                          f"got {first.duration_s} (run 0) and {scenario.duration_s} (run {index})")
    interval = campaign.record_interval_s
    if interval is None:
        if first is not None and scenario.sample_time_s != first.sample_time_s:
            raise ConfigError(
                f"campaign.record_interval_s must be a float [s] when runs have different "
                f"controller sample times; got \"controller\" with {first.sample_time_s} (run 0) "
                f"and {scenario.sample_time_s} (run {index})")
        return
    if interval > scenario.duration_s:
        raise ConfigError(f"campaign.record_interval_s must be a float in (0, duration_s = {scenario.duration_s}] "
                          f"[s]; got {interval}")
    ratio = interval / scenario.sample_time_s
    if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
        raise ConfigError(f"campaign.record_interval_s must be a multiple of the controller sample "
                          f"time {scenario.sample_time_s} s (run {index}); got {interval}")
    if first is not None and _time_grid(scenario, interval) != _time_grid(first, interval):
        raise ConfigError(f"sample_time_s must give every run the same recording grid (the simulator "
                          f"records at k * round(record_interval_s / sample_time_s) * sample_time_s); "
                          f"run 0 has {first.sample_time_s} and run {index} has {scenario.sample_time_s}")


def _time_grid(scenario, interval: float) -> tuple[int, float]:
    """(number of samples, spacing [s]) of the recording grid, as the simulator computes it."""
    every = int(round(interval / scenario.sample_time_s))
    return -(-scenario.n_samples // every), every * scenario.sample_time_s


class Planner:
    """The runs of a campaign, planned one at a time, in run order or by index.

    Iterating gives every run in index order and also checks what must hold across runs
    (one controller, one time grid); :meth:`plan` gives one run alone. Planning a run costs
    the same either way, and memory does not grow with the number of runs but by the split
    labels (one byte a run).

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    """

    def __init__(self, campaign: Campaign) -> None:
        self.campaign = campaign
        self._starts = [0]
        for cls in campaign.classes:
            self._starts.append(self._starts[-1] + cls.runs)
        self._splits: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return self._starts[-1]

    def planned(self, index: int):
        """``(Scenario, RunPlan)`` of run ``index``: its validated scenario and its plan.

        Raises
        ------
        ConfigError
            The run's scenario is invalid (the message names the campaign field and the run).
        """
        from ehadata.scenario import scenario_from_dict

        if not 0 <= index < len(self):
            raise IndexError(f"run index {index} is not in 0..{len(self) - 1}")
        position = bisect.bisect_right(self._starts, index) - 1
        cls = self.campaign.classes[position]
        k = index - self._starts[position]
        if position not in self._splits:
            self._splits[position] = _split_codes(self.campaign, position, cls.runs)
        seed = noise_seed(self.campaign.root_seed, index)
        where = f"run {index}, class {cls.name}"
        try:
            scenario = scenario_from_dict(run_dict(self.campaign, cls, index, k, seed), source=where)
        except ConfigError as exc:
            raise ConfigError(f"{_campaign_field(str(exc), self.campaign, cls)} ({where})") from None
        plan = RunPlan(index=index, fault_class=cls.name, split=SPLIT_NAMES[self._splits[position][k]],
                       noise_seed=seed, scenario=scenario.to_dict(),
                       batch_key=(scenario.controller.name, scenario.duration_s, scenario.sample_time_s,
                                  scenario.plant_step_s, scenario.u_max_v))
        return scenario, plan

    def plan(self, index: int) -> RunPlan:
        """The plan of run ``index`` (its scenario validated; the cross-run checks are the iterator's).

        Raises
        ------
        ConfigError
            The run's scenario is invalid (the message names the campaign field and the run).
        """
        return self.planned(index)[1]

    def __iter__(self) -> Iterator[RunPlan]:
        first = None
        for index in range(len(self)):
            scenario, plan = self.planned(index)
            _check_time_grid(self.campaign, scenario, index, first)
            first = scenario if first is None else first
            yield plan


def plan_runs(campaign: Campaign) -> tuple[RunPlan, ...]:
    """Expand and validate every run of ``campaign``; no simulation happens here.

    Raises
    ------
    ConfigError
        The first run whose scenario is invalid, naming the campaign field, the allowed values,
        the value given, the run and its class.
    """
    return tuple(Planner(campaign))
