"""Campaign files: a base scenario, sweeps, fault classes, splits and a root seed.

A campaign is a TOML file with four top-level entries::

    [campaign]                  # settings of the whole campaign
    name = "leakage"
    root_seed = 4001
    runs = 600                  # total, shared between the classes by weight
    record_interval_s = 1e-3    # or "controller" (the controller's own sample time)
    dtype = "float32"           # or "float64"
    groups = ["reference", "state", "truth", "diagnoser"]   # stored on top of measurement, command
    splits = { train = 0.7, validation = 0.15, test = 0.15 }   # a split left out gets 0
    runs_per_task = 16          # runs simulated in one call and stored in one shard

    [base]                      # a scenario, in the format of ehadata.scenario
    duration_s = 30.0
    controller = "ch4-proposed"

    [[sweep]]                   # varies a scenario field for every run
    field = "disturbance"
    dist = "choice"
    values = ["light", "heavy"]

    [classes.healthy]           # a fault class without faults
    weight = 1

    [classes.leakage]
    weight = 3
    [[classes.leakage.faults]]  # appended to the base faults; any value may be a distribution
    kind = "leakage"
    ct0 = { dist = "log-uniform", low = 1e-10, high = 5e-8 }
    onset_s = { dist = "uniform", low = 6.0, high = 24.0 }

See :mod:`ehadata.campaign.distributions` for the distributions and
:mod:`ehadata.campaign.plan` for how a campaign becomes runs.
"""

from __future__ import annotations

import copy
import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ehadata.campaign.distributions import Distribution, Grid, is_distribution, parse_distribution
from ehadata.campaign.paths import format_path, parse_path
from ehadata.errors import ConfigError, bad_value
from ehadata.result import SIGNAL_GROUPS
from ehadata.tomlfiles import check_strings, parse, read_text

#: Groups every dataset stores, whatever the campaign says.
ALWAYS_STORED = ("measurement", "command")
#: Groups stored when the campaign does not list any.
DEFAULT_GROUPS = ("reference", "state", "truth", "diagnoser")
#: Names of the splits, in the order the labels use.
SPLIT_NAMES = ("train", "validation", "test")
DTYPES = ("float32", "float64")
#: Scenario fields a sweep may not vary (they fix the time grid or the seeding).
UNSWEEPABLE = ("seed", "duration_s")

_NAME = re.compile(r"[A-Za-z0-9_.\-]+")
_TOP_KEYS = ("campaign", "base", "sweep", "classes")
_CAMPAIGN_KEYS = ("name", "description", "root_seed", "runs", "runs_per_task", "splits",
                  "record_interval_s", "dtype", "groups")
_CLASS_KEYS = ("runs", "weight", "faults", "sweep")
MAX_RUNS = 10_000_000
#: Longest run a scenario may describe [s] (the bound of its duration_s).
MAX_DURATION_S = 3600.0
MAX_RUNS_PER_TASK = 4096


@dataclass(frozen=True, kw_only=True)
class Sweep:
    """One varied scenario field.

    Attributes
    ----------
    path : tuple of (str or int)
        Where the value goes in the scenario dictionary (see :mod:`ehadata.campaign.paths`).
    distribution : Distribution
        How the value is chosen for each run.
    source : str
        Where the campaign declares it (``sweep[0]``, ``classes.leakage.faults[0].ct0``).
    """

    path: tuple[str | int, ...]
    distribution: Distribution
    source: str

    @property
    def field(self) -> str:
        """The dotted scenario path."""
        return format_path(self.path)


@dataclass(frozen=True, kw_only=True)
class FaultClass:
    """A labelled class of runs: its faults, their distributions and its number of runs.

    Attributes
    ----------
    name : str
        The class label stored with every run (``healthy``, ``leakage``, ...).
    faults : tuple of dict
        Fault tables appended to the base faults; varied values are left to ``sweeps``.
    sweeps : tuple of Sweep
        The class's own sweeps (its inline fault distributions, then its ``sweep`` entries).
    runs : int
        Number of runs of the class.
    """

    name: str
    faults: tuple[dict, ...]
    sweeps: tuple[Sweep, ...]
    runs: int


@dataclass(frozen=True, kw_only=True)
class Splits:
    """Fractions of each class's runs that go to the train, validation and test splits."""

    train: float = 0.7
    validation: float = 0.15
    test: float = 0.15

    def __post_init__(self) -> None:
        for name in SPLIT_NAMES:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not 0.0 <= value <= 1.0:
                raise bad_value(f"campaign.splits.{name}", "a float in [0, 1]", value)
        total = self.train + self.validation + self.test
        if abs(total - 1.0) > 1e-9:
            raise bad_value("campaign.splits", "fractions summing to 1",
                            {n: getattr(self, n) for n in SPLIT_NAMES})

    def fractions(self) -> tuple[float, float, float]:
        """``(train, validation, test)``."""
        return (self.train, self.validation, self.test)


@dataclass(frozen=True, kw_only=True)
class Campaign:
    """A validated campaign (everything but the per-run scenario checks, see :func:`~ehadata.campaign.plan_runs`).

    Attributes
    ----------
    name, description : str
        Identification, stored in the dataset attributes.
    root_seed : int
        Root of every run's randomness, in [0, 2^63).
    base : dict
        The base scenario dictionary.
    sweeps : tuple of Sweep
        Sweeps applied to every run, before the class sweeps.
    classes : tuple of FaultClass
        The fault classes, in file order (which is the run order).
    splits : Splits
        Split fractions.
    record_interval_s : float or None
        Recording interval [s]; None records at the controller sample time.
    dtype : str
        ``"float32"`` or ``"float64"``: storage type of the signals.
    groups : tuple of str
        Signal groups stored, in :data:`ehadata.result.SIGNAL_GROUPS` order.
    runs_per_task : int
        Runs simulated together and written to one shard.
    text : str
        The campaign source text (stored verbatim in the dataset).
    """

    name: str
    description: str
    root_seed: int
    base: dict
    sweeps: tuple[Sweep, ...]
    classes: tuple[FaultClass, ...]
    splits: Splits
    record_interval_s: float | None
    dtype: str
    groups: tuple[str, ...]
    runs_per_task: int
    text: str

    @property
    def n_runs(self) -> int:
        """Total number of runs."""
        return sum(c.runs for c in self.classes)

    @property
    def fingerprint(self) -> str:
        """SHA-256 of the campaign text: shards of another campaign never mix with this one's."""
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()


def _table(field: str, value: Any) -> dict:
    if not isinstance(value, dict):
        raise bad_value(field, "a table", value)
    return value


def _check_keys(field: str, table: dict, allowed: tuple[str, ...]) -> None:
    for key in table:
        if key not in allowed:
            where = f"{field}.{key}" if field else key
            raise ConfigError(f"{where} is not a known field; allowed: {', '.join(allowed)}")


def _int(field: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise bad_value(field, f"an integer in [{low}, {high}]", value)
    return value


def _sweep(field: str, table: Any) -> Sweep:
    table = dict(_table(field, table))
    if "field" not in table:
        raise ConfigError(f"{field}.field is required: the dotted scenario path to vary")
    path = parse_path(f"{field}.field", table.pop("field"))
    if path[0] in UNSWEEPABLE:
        raise bad_value(f"{field}.field", "a scenario field other than "
                        + ", ".join(UNSWEEPABLE) + " (one time grid; seeds come from campaign.root_seed)",
                        format_path(path))
    if "dist" not in table:
        raise ConfigError(f"{field}.dist is required: one of uniform, log-uniform, normal, "
                          f"choice, fixed, grid")
    return Sweep(path=path, distribution=parse_distribution(field, table), source=field)


def _inline_sweeps(field: str, template: Any, path: tuple) -> tuple[Any, list[Sweep]]:
    """Replace distribution tables nested in ``template`` by sweeps; return (template, sweeps)."""
    if is_distribution(template):
        return None, [Sweep(path=path, distribution=parse_distribution(field, template),
                            source=field)]
    if not isinstance(template, dict):
        return template, []
    out, sweeps = {}, []
    for key, value in template.items():
        kept, found = _inline_sweeps(f"{field}.{key}", value, path + (key,))
        sweeps.extend(found)
        if kept is not None:
            out[key] = kept
    return out, sweeps


def _grid_points(sweeps: tuple[Sweep, ...]) -> int:
    return math.prod(len(s.distribution.values) for s in sweeps if isinstance(s.distribution, Grid))


def _apportion(total: int, weights: list[float]) -> list[int]:
    """Largest-remainder shares of ``total`` proportional to ``weights`` (ties: first first)."""
    quotas = [total * w / math.fsum(weights) for w in weights]
    counts = [math.floor(q) for q in quotas]
    order = sorted(range(len(weights)), key=lambda i: (-(quotas[i] - counts[i]), i))
    for i in order[: total - sum(counts)]:
        counts[i] += 1
    return counts


def _classes(table: Any, base_faults: int, sweeps: tuple[Sweep, ...],
             total_runs: int | None) -> tuple[FaultClass, ...]:
    table = _table("classes", table)
    if not table:
        raise bad_value("classes", "at least one fault class ([classes.<name>])", {})
    with_runs = [n for n, c in table.items() if isinstance(c, dict) and "runs" in c]
    if total_runs is None and len(with_runs) != len(table):
        missing = next(n for n in table if n not in with_runs)
        raise ConfigError(f"classes.{missing}.runs is required: an integer >= 1 "
                          f"(or give campaign.runs and class weights)")
    if total_runs is not None and with_runs:
        raise ConfigError(f"classes.{with_runs[0]}.runs cannot be combined with campaign.runs; "
                          f"give either campaign.runs with class weights or runs per class")
    parsed = []
    for name, body in table.items():
        where = f"classes.{name}"
        if not _NAME.fullmatch(name):
            raise bad_value(where, "a class name of letters, digits, '_', '-' or '.'", name)
        body = _table(where, body)
        _check_keys(where, body, _CLASS_KEYS)
        faults = body.get("faults", [])
        if not isinstance(faults, list):
            raise bad_value(f"{where}.faults", "an array of fault tables", faults)
        templates, class_sweeps = [], []
        for j, fault in enumerate(faults):
            template, found = _inline_sweeps(f"{where}.faults[{j}]", _table(f"{where}.faults[{j}]", fault),
                                             ("faults", base_faults + j))
            templates.append(template)
            class_sweeps.extend(found)
        extra = body.get("sweep", [])
        if not isinstance(extra, list):
            raise bad_value(f"{where}.sweep", "an array of sweep tables", extra)
        class_sweeps.extend(_sweep(f"{where}.sweep[{k}]", s) for k, s in enumerate(extra))
        weight = body.get("weight", 1.0)
        if isinstance(weight, bool) or not isinstance(weight, (int, float)) \
                or not (math.isfinite(weight) and weight > 0):
            raise bad_value(f"{where}.weight", "a float > 0", weight)
        runs = _int(f"{where}.runs", body["runs"], 1, MAX_RUNS) if "runs" in body else None
        parsed.append((name, tuple(templates), tuple(class_sweeps), float(weight), runs))
    if total_runs is not None:
        counts = _apportion(total_runs, [p[3] for p in parsed])
        if min(counts) < 1:
            raise bad_value("campaign.runs", f"an integer giving every class a run "
                            f"(>= {len(parsed)} with these weights)", total_runs)
    else:
        counts = [p[4] for p in parsed]
    classes = []
    for (name, templates, class_sweeps, _, _), runs in zip(parsed, counts):
        points = _grid_points(sweeps + class_sweeps)
        if runs < points:
            field = f"classes.{name}.runs" if total_runs is None else "campaign.runs"
            raise bad_value(field, f"enough runs for the {points} grid points of class {name}",
                            runs if total_runs is None else total_runs)
        classes.append(FaultClass(name=name, faults=templates, sweeps=class_sweeps, runs=runs))
    if sum(c.runs for c in classes) > MAX_RUNS:
        raise bad_value("campaign.runs", f"a total of at most {MAX_RUNS} runs",
                        sum(c.runs for c in classes))
    return tuple(classes)


def campaign_from_dict(data: dict, *, text: str = "") -> Campaign:
    """Build a :class:`Campaign` from a parsed TOML document.

    Parameters
    ----------
    data : dict
        The document.
    text : str
        Its source text, kept in :attr:`Campaign.text`.

    Raises
    ------
    ConfigError
        The first invalid field, named by its dotted path.
    """
    data = copy.deepcopy(_table("campaign file", data))
    check_strings(data)
    _check_keys("", data, _TOP_KEYS)
    for key in ("campaign", "base", "classes"):
        if key not in data:
            raise ConfigError(f"[{key}] is required in a campaign file")
    settings = _table("campaign", data["campaign"])
    _check_keys("campaign", settings, _CAMPAIGN_KEYS)
    name = settings.get("name")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise bad_value("campaign.name", "a name of letters, digits, '_', '-' or '.'", name)
    description = settings.get("description", "")
    if not isinstance(description, str):
        raise bad_value("campaign.description", "a string", description)
    if "root_seed" not in settings:
        raise ConfigError("campaign.root_seed is required: an integer in [0, 2^63)")
    root_seed = _int("campaign.root_seed", settings["root_seed"], 0, 2**63 - 1)
    total = _int("campaign.runs", settings["runs"], 1, MAX_RUNS) if "runs" in settings else None
    per_task = _int("campaign.runs_per_task", settings.get("runs_per_task", 16), 1, MAX_RUNS_PER_TASK)
    splits_table = _table("campaign.splits", settings.get("splits", {}))
    _check_keys("campaign.splits", splits_table, SPLIT_NAMES)
    splits = Splits(**{n: splits_table.get(n, 0.0) for n in SPLIT_NAMES}) if splits_table else Splits()
    interval = settings.get("record_interval_s", 1e-3)
    if interval == "controller":
        interval = None
    elif isinstance(interval, bool) or not isinstance(interval, (int, float)) \
            or not (math.isfinite(interval) and 0 < interval <= MAX_DURATION_S):
        raise bad_value("campaign.record_interval_s", f"a float in (0, {MAX_DURATION_S:g}] [s] or \"controller\"",
                        interval)
    else:
        interval = float(interval)
    dtype = settings.get("dtype", "float32")
    if dtype not in DTYPES:
        raise bad_value("campaign.dtype", f"one of {', '.join(DTYPES)}", dtype)
    groups = settings.get("groups", list(DEFAULT_GROUPS))
    if not isinstance(groups, list):
        raise bad_value("campaign.groups", f"an array of group names from {', '.join(SIGNAL_GROUPS)}",
                        groups)
    for g in groups:
        if g not in SIGNAL_GROUPS:
            raise bad_value("campaign.groups", f"names from {', '.join(SIGNAL_GROUPS)}", g)
    groups = tuple(g for g in SIGNAL_GROUPS if g in ALWAYS_STORED or g in groups)
    base = _table("base", data["base"])
    base_faults = base.get("faults", [])
    if not isinstance(base_faults, list):
        raise bad_value("base.faults", "an array of fault tables", base_faults)
    sweep_list = data.get("sweep", [])
    if not isinstance(sweep_list, list):
        raise bad_value("sweep", "an array of tables ([[sweep]])", sweep_list)
    sweeps = tuple(_sweep(f"sweep[{k}]", s) for k, s in enumerate(sweep_list))
    classes = _classes(data["classes"], len(base_faults), sweeps, total)
    return Campaign(name=name, description=description, root_seed=root_seed, base=base,
                    sweeps=sweeps, classes=classes, splits=splits, record_interval_s=interval,
                    dtype=dtype, groups=groups, runs_per_task=per_task, text=text)


def campaign_from_text(text: str, *, source: str = "<text>") -> Campaign:
    """Parse and check campaign TOML text.

    Raises
    ------
    ConfigError
        Invalid TOML (with ``source`` and the parser's line and column) or an invalid field.
    """
    return campaign_from_dict(parse(text, source), text=text)


def load_campaign(path: str | Path) -> Campaign:
    """Read and check a campaign file.

    Raises
    ------
    ConfigError
        The file cannot be read or is not UTF-8 TOML (the message names it), or a field is
        invalid (the message names the field).
    """
    path = Path(path)
    return campaign_from_text(read_text(path, "campaign file"), source=str(path))
