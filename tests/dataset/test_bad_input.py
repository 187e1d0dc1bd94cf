"""Bad input to the CLI: exit status 2, one line on stderr naming the field or the file, nothing left.

Every case runs ``ehadata.cli.main`` in this process, in a directory of its own, and checks
that the directory holds afterwards exactly what it held before (no output, no shards, no
lock, no temporary file), byte for byte. None of them simulates anything.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from ehadata import budget
from ehadata.cli import build_parser, main
from ehadata.dataset.lock import lock_path, output_lock

from .conftest import TINY

SCENARIO = 'duration_s = 0.3\ncontroller = "ch4-proposed"\nsensors = "realistic"\n'
MHZ_SCENARIO = 'duration_s = 100.0\ncontroller = "ch4-proposed"\nsample_time_s = 1e-6\n'
GENERATE = ("generate", "{campaign}", "-o", "{out}", "--workers", "1")
SIMULATE = ("simulate", "{scenario}")


def edit(old: str, new: str, text: str = TINY) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def total_runs(n: int) -> str:
    """TINY with ``campaign.runs = n`` shared by class weights."""
    text = TINY.replace("root_seed = 99", f"root_seed = 99\nruns = {n}")
    for cls, runs in (("healthy", 3), ("leakage", 4), ("sensor_position", 3), ("leakage_and_velocity", 2)):
        text = edit(f"[classes.{cls}]\nruns = {runs}\n", f"[classes.{cls}]\n", text)
    return text


@dataclass(frozen=True)
class Case:
    """One bad invocation: the files it finds, its arguments, what its error line must say."""

    argv: tuple[str, ...]
    expect: tuple[str, ...]
    files: dict = field(default_factory=dict)  # name -> text (str) or bytes; see also prepared()


def campaign(text: str, *expect: str, argv=GENERATE) -> Case:
    return Case(argv=argv, expect=expect, files={"campaign.toml": text})


def scenario(text: str, *expect: str, args=()) -> Case:
    return Case(argv=SIMULATE + tuple(args), expect=expect, files={"scenario.toml": text})


CASES = {
    # campaign settings
    "unknown-campaign-key": campaign(edit("[campaign]", "[campaign]\nthreads = 2"), "campaign.threads is not a known field"),
    "root-seed-negative": campaign(edit("root_seed = 99", "root_seed = -1"), "campaign.root_seed must be an integer in [0, "),
    "root-seed-2^63": campaign(edit("root_seed = 99", "root_seed = 9223372036854775808"), "campaign.root_seed"),
    "runs-per-task-0": campaign(edit("runs_per_task = 3", "runs_per_task = 0"),
                                "campaign.runs_per_task must be an integer in [1, 4096]; got 0"),
    "runs-per-task-huge": campaign(edit("runs_per_task = 3", "runs_per_task = 99999999999"), "campaign.runs_per_task"),
    "record-interval-1e300": campaign(edit("record_interval_s = 2e-3", "record_interval_s = 1e300"),
                                      "campaign.record_interval_s must be a float in (0, 3600] [s]", "got 1e+300"),
    "record-interval-negative": campaign(edit("record_interval_s = 2e-3", "record_interval_s = -2e-3"),
                                         "campaign.record_interval_s"),
    "record-interval-word": campaign(edit("record_interval_s = 2e-3", 'record_interval_s = "fast"'),
                                     "campaign.record_interval_s", "'fast'"),
    "record-interval-not-a-multiple": campaign(edit("record_interval_s = 2e-3", "record_interval_s = 3e-4"),
                                               "campaign.record_interval_s must be a multiple of the controller"),
    "record-interval-above-duration": campaign(edit("record_interval_s = 2e-3", "record_interval_s = 1.0"),
                                               "campaign.record_interval_s must be a float in (0, duration_s = 0.3]"),
    "dtype": campaign(edit("[campaign]", '[campaign]\ndtype = "float16"'), "campaign.dtype must be one of"),
    "groups": campaign(edit("[campaign]", '[campaign]\ngroups = ["bogus"]'), "campaign.groups"),
    "splits-sum": campaign(edit("test = 0.25 }", "test = 0.5 }"), "campaign.splits must be fractions summing to 1"),
    "description-nul": campaign(edit('description = "dataset tests"', 'description = "data\\u0000set"'),
                                "campaign.description must be text without control characters", "U+0000"),
    "description-escape": campaign(edit('description = "dataset tests"', 'description = "\\u001b[31mred"'),
                                   "campaign.description must be text without control characters", "U+001B"),
    "key-nul": campaign(edit("[campaign]", '[campaign]\n"ro\\u0000t" = 1'), "the key 'campaign.ro",
                        "must be text without control characters"),
    "runs-10-million": campaign(total_runs(10_000_000), "campaign.runs = 10000000: "),
    # sweeps and classes
    "sweep-empty-values": campaign(edit('values = ["light", "heavy"]', "values = []"),
                                   "sweep[0].values must be a non-empty array"),
    "sweep-the-seed": campaign(edit('field = "disturbance"', 'field = "seed"'), "sweep[0].field must be"),
    "sweep-unknown-dist": campaign(edit('dist = "choice"', 'dist = "chooze"'), "sweep[0].dist must be one of"),
    "class-runs-0": campaign(edit("[classes.healthy]\nruns = 3", "[classes.healthy]\nruns = 0"),
                             "classes.healthy.runs must be an integer in [1, 10000000]; got 0"),
    "class-runs-over-max": campaign(edit("[classes.healthy]\nruns = 3", "[classes.healthy]\nruns = 10000001"),
                                    "classes.healthy.runs"),
    "onset-range-inverted": campaign(edit("low = 0.05, high = 0.2", "low = 0.2, high = 0.05"),
                                     "classes.leakage.faults[0].onset_s.high"),
    "onset-after-the-end": campaign(edit("onset_s = 0.1\nend_s = 0.25", "onset_s = 0.5"),
                                    "classes.leakage_and_velocity.faults[0].onset_s must be a float in "
                                    "[0, duration_s = 0.3); got 0.5"),
    "fault-kind": campaign(edit('kind = "leakage"', 'kind = "leak"'), "classes.leakage.faults[0].kind"),
    # the base scenario
    "duration-0": campaign(edit("duration_s = 0.3", "duration_s = 0"), "base.duration_s must be"),
    "duration-1e9": campaign(edit("duration_s = 0.3", "duration_s = 1e9"), "base.duration_s must be"),
    "controller": campaign(edit('controller = "ch4-proposed"', 'controller = "pid"'), "base.controller must be one of"),
    "sample-time-1ns": campaign(edit("duration_s = 0.3", "duration_s = 0.3\nsample_time_s = 1e-9"),
                                "base.sample_time_s must be"),
    "plant-mass-negative": campaign(edit('sensors = "realistic"', 'sensors = "realistic"\n[base.plant]\nmass_kg = -1.0'),
                                    "base.plant.mass_kg"),
    # the campaign file
    "invalid-toml": campaign(edit('name = "tiny"', 'name = "tiny"\n[oops'), "{campaign} is not valid TOML"),
    "latin-1-file": campaign(edit("dataset tests", "caf\u00e9").encode("latin-1"),
                             "campaign file {campaign} is not UTF-8 text: byte 0xe9"),
    "binary-file": campaign(b"\x89HDF\r\n\x1a\n" + bytes(64), "campaign file {campaign} is not UTF-8 text: byte 0x89"),
    "raw-nul-byte": campaign(edit("dataset tests", "data\x00set").encode(), "{campaign} is not valid TOML"),
    "missing-campaign": Case(argv=GENERATE, expect=("cannot read campaign file {campaign}: No such file",)),
    "campaign-is-a-directory": Case(argv=GENERATE, expect=("cannot read campaign file {campaign}:",)),
    # generate's options and its output
    "workers-0": campaign(TINY, "--workers must be an integer in [1, 1024]; got 0", argv=GENERATE[:-1] + ("0",)),
    "workers-huge": campaign(TINY, "--workers must be an integer in [1, 1024]; got 99999999999",
                             argv=GENERATE[:-1] + ("99999999999",)),
    "workers-negative": campaign(TINY, "--workers must be", argv=GENERATE[:-1] + ("-3",)),
    "workers-word": campaign(TINY, "argument --workers: invalid int value: 'many'", argv=GENERATE[:-1] + ("many",)),
    "workers-with-dask": campaign(TINY, "--workers cannot be combined with --dask",
                                  argv=GENERATE + ("--dask", "tcp://127.0.0.1:1")),
    "output-directory-missing": campaign(TINY, "-o must be in an existing directory", "{tmp}/nowhere",
                                         argv=("generate", "{campaign}", "-o", "{tmp}/nowhere/out.h5")),
    "output-is-a-directory": campaign(TINY, "-o must be a file path", argv=("generate", "{campaign}", "-o", "{tmp}")),
    "output-exists": Case(argv=GENERATE, expect=("{out} already exists; pass --resume",),
                          files={"campaign.toml": TINY, "out.h5": b"not a dataset"}),
    "resume-foreign-file": Case(argv=GENERATE + ("--resume",), expect=("--resume: {out} exists but is not",),
                                files={"campaign.toml": TINY, "out.h5": b"not a dataset"}),
    "parts-symlink": campaign(TINY, "{out}.parts is a symbolic link", argv=GENERATE + ("--resume",)),
    "parts-a-file": Case(argv=GENERATE + ("--resume",), expect=("{out}.parts exists and is not a directory",),
                         files={"campaign.toml": TINY, "out.h5.parts": b""}),
    "parts-another-campaign": Case(argv=GENERATE + ("--resume",), expect=("{out}.parts belongs to another campaign",),
                                   files={"campaign.toml": TINY,
                                          "out.h5.parts/campaign.toml": "# written by ehadata 0\nx"}),
    "output-locked": campaign(TINY, "-o {out} is being written by process ", "lock {out}.lock"),
    "lock-file-symlink": campaign(TINY, "cannot open the lock file {out}.lock (it is a symbolic link)"),
    # simulate
    "scenario-missing": Case(argv=SIMULATE, expect=("cannot read scenario file {scenario}: No such file",)),
    "scenario-latin-1": scenario("# caf\u00e9\n".encode("latin-1") + SCENARIO.encode(),
                                 "scenario file {scenario} is not UTF-8 text"),
    "scenario-nul": scenario(SCENARIO.replace('"realistic"', '"real\\u0000istic"'),
                             "sensors must be text without control characters"),
    "scenario-unknown-field": scenario(SCENARIO + "speed = 2\n", "speed is not a scenario field"),
    "scenario-duration": scenario(SCENARIO.replace("0.3", "-1"), "duration_s must be a float in (0.0, 3600.0]"),
    "record-interval-0": scenario(SCENARIO, "--record-interval must be a float in (0, duration_s = 0.3] [s]; got 0.0",
                                  args=("--record-interval", "0")),
    "record-interval-nan": scenario(SCENARIO, "--record-interval must be", "got nan", args=("--record-interval", "nan")),
    "record-interval-huge": scenario(SCENARIO, "--record-interval must be", args=("--record-interval", "1e300")),
    "csv-directory-missing": scenario(SCENARIO, "--csv must be in an existing directory",
                                      args=("--csv", "{tmp}/nowhere/run.csv")),
    "csv-is-a-directory": scenario(SCENARIO, "--csv must be a file path", args=("--csv", "{tmp}")),
    "one-megahertz-100-s": scenario(MHZ_SCENARIO, "the run records 100000000 samples and needs about ",
                                    "more than this machine's 8.0 GiB"),
    # reading a dataset
    "validate-missing": Case(argv=("validate", "{tmp}/none.h5"), expect=("{tmp}/none.h5 does not exist",)),
    "info-missing": Case(argv=("info", "{tmp}/none.h5"), expect=("{tmp}/none.h5 does not exist",)),
    "info-not-hdf5": Case(argv=("info", "{tmp}/text.h5"), expect=("{tmp}/text.h5 is not a readable HDF5 file",),
                          files={"text.h5": "hello"}),
}


@contextmanager
def prepared(name: str, tmp: Path, monkeypatch):
    out = tmp / "out.h5"
    if name == "parts-symlink":
        (tmp / "elsewhere").mkdir()
        (tmp / "out.h5.parts").symlink_to(tmp / "elsewhere")
    elif name == "lock-file-symlink":
        (tmp / "elsewhere").write_text("")
        lock_path(out).symlink_to(tmp / "elsewhere")
    elif name == "campaign-is-a-directory":
        (tmp / "campaign.toml").mkdir()
    elif name == "one-megahertz-100-s":  # a machine of the size CI machines have
        monkeypatch.setattr(budget, "machine_memory_bytes", lambda: 8 * 2**30)
    if name == "output-locked":
        with output_lock(out):
            yield
    else:
        yield


def _snapshot(tmp: Path) -> dict:
    return {p.relative_to(tmp): (p.read_bytes() if p.is_file() and not p.is_symlink() else None)
            for p in sorted(tmp.rglob("*"))}


def _run(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's usage errors
        return exc.code


@pytest.fixture(scope="module", autouse=True)
def _commands_imported():
    build_parser()  # import every command module once, outside the timed cases


def test_there_are_enough_cases():
    assert len(CASES) >= 40


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_exits_2_with_one_line_and_leaves_nothing(name, tmp_path, capsys, monkeypatch):
    case = CASES[name]
    for rel, content in case.files.items():
        path = tmp_path / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    places = {"campaign": tmp_path / "campaign.toml", "scenario": tmp_path / "scenario.toml",
              "out": tmp_path / "out.h5", "tmp": tmp_path}
    argv = [a.format(**places) for a in case.argv]
    with prepared(name, tmp_path, monkeypatch):
        before = _snapshot(tmp_path)
        t0 = time.monotonic()
        code = _run(argv)
        elapsed_s = time.monotonic() - t0
        after = _snapshot(tmp_path)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith(f"ehadata {argv[0]}: error: "), err
    for expected in case.expect:
        assert expected.format(**places) in err, err
    assert after == before  # nothing written, nothing removed
    assert elapsed_s < 10, f"refused after {elapsed_s:.1f} s"
