"""Summary of a dataset: runs per class and split, statuses, signals and their sizes, campaign."""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ehadata.campaign import SPLIT_NAMES
from ehadata.dataset.loader import open_dataset


@dataclass(frozen=True, kw_only=True)
class SignalInfo:
    """One stored signal: spec fields, shape, type and bytes on disk and in memory."""

    name: str
    group: str
    unit: str
    shape: tuple[int, ...]
    dtype: str
    stored_bytes: int
    raw_bytes: int


@dataclass(frozen=True, kw_only=True)
class DatasetInfo:
    """What ``ehadata info`` prints.

    Attributes
    ----------
    counts : dict of (str, str) to int
        Runs per (class, split).
    classes : tuple of str
        Class names in campaign order.
    status : dict of str to int
        Runs per status (``ok``, ``diverged``).
    """

    path: Path
    file_bytes: int
    campaign_name: str
    description: str
    root_seed: int
    controller: str
    n_runs: int
    n_samples: int
    duration_s: float
    record_interval_s: float
    signal_dtype: str
    groups: tuple[str, ...]
    classes: tuple[str, ...]
    counts: dict
    status: dict
    signals: tuple[SignalInfo, ...]
    versions: dict
    schema_version: int
    conventions: str
    date_created: str

    def format(self) -> str:
        """The report as text."""
        lines = [
            f"{self.path}: {_size(self.file_bytes)}, {self.n_runs} runs, campaign {self.campaign_name!r} "
            f"(root seed {self.root_seed})",
        ]
        if self.description:
            lines.append(f"  {self.description}")
        lines.append(f"controller {self.controller}, {self.duration_s:g} s recorded every "
                     f"{self.record_interval_s * 1e3:g} ms ({self.n_samples} samples), "
                     f"signals {self.signal_dtype}, groups {', '.join(self.groups)}")
        lines.append("")
        width = max(len("class"), *(len(c) for c in self.classes))
        lines.append(f"{'class':<{width}}  " + "  ".join(f"{s:>10}" for s in SPLIT_NAMES) + f"  {'total':>8}")
        for c in self.classes:
            row = [self.counts.get((c, s), 0) for s in SPLIT_NAMES]
            lines.append(f"{c:<{width}}  " + "  ".join(f"{v:>10}" for v in row) + f"  {sum(row):>8}")
        totals = [sum(self.counts.get((c, s), 0) for c in self.classes) for s in SPLIT_NAMES]
        lines.append(f"{'total':<{width}}  " + "  ".join(f"{v:>10}" for v in totals) + f"  {sum(totals):>8}")
        lines.append("status: " + ", ".join(f"{v} {k}" for k, v in self.status.items()))
        lines.append("")
        name_w = max(len("signal"), *(len(s.name) for s in self.signals)) if self.signals else 6
        lines.append(f"{'signal':<{name_w}}  {'group':<11} {'unit':<15} {'shape':<20} {'dtype':<8} "
                     f"{'stored':>10} {'ratio':>6}")
        for s in self.signals:
            ratio = s.raw_bytes / s.stored_bytes if s.stored_bytes else float("nan")
            lines.append(f"{s.name:<{name_w}}  {s.group:<11} {s.unit:<15} {str(s.shape):<20} {s.dtype:<8} "
                         f"{_size(s.stored_bytes):>10} {ratio:>6.2f}")
        lines.append("")
        lines.append(f"schema version {self.schema_version}, {self.conventions}, created {self.date_created}")
        lines.append("versions: " + ", ".join(f"{k} {v}" for k, v in self.versions.items()))
        return "\n".join(lines)


def _size(n: float) -> str:
    unit = "B"
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            break
        n /= 1000
    return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"


def dataset_info(path: str | Path) -> DatasetInfo:
    """Summarise the complete dataset at ``path``.

    Raises
    ------
    DatasetError
        The file is missing, of another schema or incomplete.
    """
    path = Path(path)
    with open_dataset(path) as ds:
        labels = ds.labels
        classes = tuple(dict.fromkeys(c.name for c in ds.campaign.classes))
        counts = Counter(zip(labels["fault_class"], labels["split"]))
        status = Counter(int(s) for s in labels["status"])
        signals = []
        for name, spec in ds.specs.items():
            signal = ds[name]
            signals.append(SignalInfo(name=name, group=spec.group, unit=spec.unit, shape=signal.shape,
                                      dtype=str(signal.dtype), stored_bytes=signal.stored_bytes,
                                      raw_bytes=int(np.prod(signal.shape)) * signal.dtype.itemsize))
        a = ds.attrs
        return DatasetInfo(
            path=path, file_bytes=path.stat().st_size, campaign_name=a["campaign_name"],
            description=a["description"], root_seed=int(a["root_seed"]), controller=a["controller"],
            n_runs=ds.n_runs, n_samples=len(ds.time_s), duration_s=float(a["duration_s"]),
            record_interval_s=float(a["record_interval_s"]), signal_dtype=a["signal_dtype"],
            groups=tuple(a["groups"].split(",")), classes=classes, counts=dict(counts),
            status={"ok": status.get(0, 0), "diverged": status.get(1, 0)},
            signals=tuple(signals), versions=json.loads(a["versions"]),
            schema_version=int(a["schema_version"]), conventions=a["Conventions"],
            date_created=a["date_created"],
        )
