"""``ehadata windows FILE -o OUT.nc --length-s L --stride-s S``: labelled windows for learning."""

from __future__ import annotations

import argparse
import shlex
import sys

from ehadata.commands import help_layout
EPILOG = """\
windows: run r gives the windows of L/dt samples starting at start, start + S, ... that fit in
its record; the labels are taken at each window's last sample.
labels (--label):
  first-alarm  the run's class from its earliest fault onset on, healthy before it: a window
               whose last sample is at or after the onset is faulty (the ground truth of
               'ehadata evaluate'); this is the default
  active       the run's class where the truth flag fault_active is on at the last sample
               (an incipient fault counts once above 1 % of its size; needs the truth group)
  class        the run's class for every window of the run
every window also carries: run_class, time_since_onset_s (NaN before the onset / healthy),
fault_active, active_fraction, the true fault sizes truth_* at its end, run (the group),
split (the run's: no run is in two splits), window_start_s, window_end_s.
divergence: windows that reach a run's divergence (diverged_at_s) or hold a non-finite
sample are dropped; their number is the file attribute n_dropped_windows.
the file is netCDF-4 (xarray.open_dataset(OUT, engine="netcdf4")); it is written to OUT.tmp
and renamed when complete.
"""


def _names(text: str | None) -> list[str] | None:
    return None if text is None else [s.strip() for s in text.split(",") if s.strip()]


def add_parser(subparsers) -> None:
    """Register ``windows``."""
    from ehadata.learning import LABEL_RULES

    p = subparsers.add_parser(
        "windows", help="export labelled fixed-length windows (X, labels, run groups, splits) as netCDF-4",
        description="Cut every run of a dataset into windows of --length-s seconds every --stride-s "
                    "seconds, label them, and write X (window, channel, sample) float32 with per-window "
                    "labels to a netCDF-4 file, run block by run block. Progress goes to stderr.",
        **help_layout("ehadata windows datasets/quickstart.h5 -o datasets/quickstart_windows.nc "
                      "--length-s 0.5 --stride-s 0.25 --start-s 1", notes=EPILOG))
    p.add_argument("file", metavar="FILE", help="dataset file (.h5)")
    p.add_argument("-o", "--output", metavar="OUT.nc", required=True, help="netCDF-4 file to write")
    p.add_argument("--length-s", type=float, required=True, metavar="L",
                   help="window length [s], a multiple of the recording interval")
    p.add_argument("--stride-s", type=float, required=True, metavar="S",
                   help="step between window starts [s], a multiple of the recording interval")
    p.add_argument("--start-s", type=float, default=0.0, metavar="T",
                   help="start of each run's first window [s] (default 0; e.g. 1 skips the start-up transient)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--signals", metavar="A,B,...", help="stored signals to use as channels")
    g.add_argument("--groups", metavar="G,...",
                   help="signal groups whose signals are the channels (default measurement,command,reference)")
    p.add_argument("--label", choices=LABEL_RULES, default="first-alarm", help="labelling rule (see below)")
    p.add_argument("--splits", metavar="S,...", help="only runs of these splits (default all)")
    p.add_argument("--overwrite", action="store_true", help="replace OUT.nc if it exists")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Export; print a one-line summary on stderr; return 0."""
    from ehadata.learning import export_windows

    parts = [args.file, "-o", args.output, "--length-s", repr(args.length_s), "--stride-s", repr(args.stride_s),
             "--start-s", repr(args.start_s), "--label", args.label]
    for flag, value in (("--signals", args.signals), ("--groups", args.groups), ("--splits", args.splits)):
        if value is not None:
            parts += [flag, value]
    history = "ehadata windows " + " ".join(shlex.quote(str(p)) for p in parts)
    s = export_windows(args.file, args.output, length_s=args.length_s, stride_s=args.stride_s,
                       start_s=args.start_s, label=args.label, signals=_names(args.signals),
                       groups=_names(args.groups), splits=_names(args.splits), overwrite=args.overwrite,
                       history=history)
    print(f"wrote {s.output}: {s.n_windows} windows of {s.shape[1]} channels x {s.shape[2]} samples from "
          f"{s.n_runs} runs ({s.n_dropped} dropped at divergences) in {s.elapsed_s:.1f} s", file=sys.stderr)
    return 0
