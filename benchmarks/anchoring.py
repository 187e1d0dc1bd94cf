"""The speed anchor, measured in the same run as a benchmark, to turn its timings into ratios.

The machines the benchmarks run on drift by 20-40 % within an hour, so a time per run alone
cannot say whether a change helped or whether a target is met. The anchor
(``anchor.py`` of the shared ``bench-anchor`` folder) is a fixed, minimal, batched numba
simulation of the same plant with a simple controller: RK4 at 1e-4 s, 1 kHz control,
12 signals recorded at 1 kHz; its ``measure()`` returns the CPU milliseconds of one 30 s run
on one core. A benchmark samples it before each of its own timed repeats and once after the
last (anchor, code, anchor, code, ..., anchor), so both see the same phases of the machine,
and reports every figure as milliseconds per run *and* as a multiple of the anchor (the ratio
of the two medians).

Where the folder is: ``$EHADATA_BENCH_ANCHOR`` if set, else ``../shared/bench-anchor``
relative to the repository root. Without it the benchmarks print absolute figures only.
"""

from __future__ import annotations

import importlib.util
import os
import statistics
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

ANCHOR_ENV = "EHADATA_BENCH_ANCHOR"
REPOSITORY = Path(__file__).resolve().parents[1]

#: Runs and simulated seconds of one anchor sample (about 0.6 s of CPU on the benchmark machine)
ANCHOR_RUNS = 256
ANCHOR_DURATION_S = 10.0


def anchor_directory() -> Path:
    """Where the anchor is looked for."""
    given = os.environ.get(ANCHOR_ENV)
    return Path(given) if given else REPOSITORY.parent / "shared" / "bench-anchor"


def load_anchor():
    """The anchor module, or None when its folder does not exist (a note goes to stderr)."""
    path = anchor_directory() / "anchor.py"
    if not path.is_file():
        print(f"note: no speed anchor at {path} (set {ANCHOR_ENV}); absolute figures only", file=sys.stderr)
        return None
    spec = importlib.util.spec_from_file_location("bench_anchor", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@dataclass
class Anchor:
    """Samples of the anchor taken during one benchmark run (none when ``module`` is None)."""

    module: object | None
    samples_ms: list[float] = field(default_factory=list)
    #: whether the last thing timed was the anchor (so the next figure can start from that sample)
    just_sampled: bool = False

    @classmethod
    def load(cls) -> Anchor:
        return cls(load_anchor())

    @property
    def available(self) -> bool:
        return self.module is not None

    def sample(self) -> float | None:
        """One anchor measurement [ms CPU per 30 s run], appended to :attr:`samples_ms`."""
        if self.module is None:
            return None
        ms = float(self.module.measure(n_runs=ANCHOR_RUNS, duration_s=ANCHOR_DURATION_S,
                                       repeats=1)["ms_cpu_per_run"])
        self.samples_ms.append(ms)
        self.just_sampled = True
        return ms

    @property
    def median_ms(self) -> float | None:
        return statistics.median(self.samples_ms) if self.samples_ms else None


@dataclass
class Figure:
    """One measured figure: its samples [ms per run] and the anchor samples around them."""

    name: str
    samples_ms: list[float]
    anchor_ms: list[float]

    @property
    def median_ms(self) -> float:
        return statistics.median(self.samples_ms)

    @property
    def ratio(self) -> float | None:
        """Median of the figure over the median of its anchor samples (None without the anchor)."""
        return self.median_ms / statistics.median(self.anchor_ms) if self.anchor_ms else None

    def line(self, unit: str = "ms/run") -> str:
        spread = f"{min(self.samples_ms):.1f}-{max(self.samples_ms):.1f}"
        text = f"{self.name:<44s} {self.median_ms:8.1f} {unit} (range {spread}, n={len(self.samples_ms)})"
        if self.ratio is not None:
            text += f"  {self.ratio:5.2f}x anchor"
        return text


def interleaved(name: str, anchor: Anchor, measure: Callable[[int], float], repeats: int) -> Figure:
    """Time ``measure(repeat)`` (returning ms per run) ``repeats`` times between anchor samples.

    The anchor is sampled before each repeat and once after the last; the figure keeps the
    anchor samples taken around its own repeats (a sample taken just before, at the end of the
    previous figure, is shared rather than repeated).
    """
    first = len(anchor.samples_ms) - 1 if anchor.just_sampled else len(anchor.samples_ms)
    values = []
    for r in range(repeats):
        if r > 0 or not anchor.just_sampled:
            anchor.sample()
        anchor.just_sampled = False
        values.append(measure(r))
    anchor.sample()
    return Figure(name=name, samples_ms=values, anchor_ms=anchor.samples_ms[first:])


def print_summary(figures: list[Figure], anchor: Anchor, *, unit: str = "ms/run") -> None:
    """The figures, each as ms per run and as a multiple of the anchor, and the anchor itself."""
    print()
    if anchor.available:
        s = anchor.samples_ms
        print(f"{'anchor (bench-anchor/anchor.py)':<44s} {anchor.median_ms:8.2f} ms CPU per 30 s run "
              f"(range {min(s):.2f}-{max(s):.2f}, n={len(s)})")
    for figure in figures:
        print(figure.line(unit))
