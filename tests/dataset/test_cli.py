"""``ehadata generate / validate / info``: exit status, one-line errors, no partial files."""

from __future__ import annotations

import importlib
import io
import shutil

import h5py
import pytest

from ehadata import budget, execution
from ehadata.cli import main
from ehadata.dataset import validate_dataset
from ehadata.dataset.progress import Progress
from ehadata.execution import SerialExecutor

from .conftest import N_RUNS, TINY


def run_cli(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("edit, field", [
    (("[campaign]", "[campaign]\nthreads = 2"), "campaign.threads is not a known field"),
    (("root_seed = 99", "root_seed = -1"), "campaign.root_seed must be an integer in [0, "),
    (('values = ["light", "heavy"]', "values = []"), "sweep[0].values must be a non-empty array"),
    (("low = 0.05, high = 0.2", "low = 0.2, high = 0.05"), "classes.leakage.faults[0].onset_s.high"),
    (("onset_s = 0.1\nend_s = 0.25", "onset_s = 0.5"),
     "classes.leakage_and_velocity.faults[0].onset_s must be a float in [0, duration_s = 0.3); got 0.5"),
    (("name = \"tiny\"", "name = \"tiny\"\n[oops"), "is not valid TOML"),
])
def test_generate_bad_campaign_exits_2_with_one_line(edit, field, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.replace(*edit, 1))
    out = tmp_path / "out.h5"
    code, stdout, err = run_cli(["generate", bad, "-o", out, "--workers", "1"], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and field in err, err
    assert err.startswith("ehadata generate: error: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]  # nothing written


def test_generate_refuses_existing_output_and_unwritable_paths(campaign_file, reference, tmp_path, capsys):
    existing = tmp_path / "have.h5"
    shutil.copy(reference, existing)
    before = existing.read_bytes()
    code, _, err = run_cli(["generate", campaign_file, "-o", existing], capsys)
    assert code == 2 and "already exists; pass --resume" in err and len(err.splitlines()) == 1
    assert existing.read_bytes() == before
    # --resume on a complete file of this campaign: nothing to do, file unchanged
    code, _, err = run_cli(["generate", campaign_file, "-o", existing, "--resume", "--workers", "1"], capsys)
    assert code == 0 and "0 simulated" in err and existing.read_bytes() == before
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    for target, message in ((blocker / "out.h5", "must be in an existing directory"),
                            (tmp_path, "must be a file path")):
        code, _, err = run_cli(["generate", campaign_file, "-o", target], capsys)
        assert code == 2 and message in err and len(err.splitlines()) == 1
    code, _, err = run_cli(["generate", tmp_path / "missing.toml", "-o", tmp_path / "x.h5"], capsys)
    assert code == 2 and "missing.toml" in err and len(err.splitlines()) == 1
    code, _, err = run_cli(["generate", campaign_file, "-o", tmp_path / "x.h5", "--workers", "0"], capsys)
    assert code == 2 and "--workers must be an integer in [1, 1024]; got 0" in err
    assert not (tmp_path / "x.h5").exists() and not (tmp_path / "x.h5.parts").exists()


def test_resume_refuses_another_campaigns_parts(campaign_file, tmp_path, capsys):
    out = tmp_path / "out.h5"
    parts = tmp_path / "out.h5.parts"
    parts.mkdir()
    (parts / "campaign.toml").write_text(TINY.replace("root_seed = 99", "root_seed = 98"))
    code, _, err = run_cli(["generate", campaign_file, "-o", out, "--resume", "--workers", "1"], capsys)
    assert code == 2 and "belongs to another campaign" in err and not out.exists()


def test_generate_cli_writes_a_valid_file_with_progress(campaign_file, reference, tmp_path, capsys):
    out = tmp_path / "cli.h5"
    code, _, err = run_cli(["generate", campaign_file, "-o", out, "--workers", "1"], capsys)
    assert code == 0 and out.read_bytes() == reference.read_bytes()
    lines = err.splitlines()
    assert lines[-1].startswith(f"wrote {out}: {N_RUNS} runs")
    assert any(f"{N_RUNS}/{N_RUNS} runs" in ln and "runs/s" in ln and "ETA" in ln for ln in lines)
    assert "\r" not in err  # captured stderr is not a terminal: plain lines
    code, stdout, _ = run_cli(["validate", out], capsys)
    assert code == 0 and stdout.strip() == f"{out}: OK"
    code, stdout, _ = run_cli(["info", out], capsys)
    assert code == 0 and "sensor_position" in stdout and f"{N_RUNS} runs" in stdout


def _flip_byte_in_chunk(path, name, run):
    with h5py.File(path, "r") as f:
        info = f[name].id.get_chunk_info(run)
        offset = info.byte_offset + info.size // 2
    with open(path, "r+b") as fh:
        fh.seek(offset)
        byte = fh.read(1)
        fh.seek(offset)
        fh.write(bytes([byte[0] ^ 0xFF]))


def test_validate_finds_corruption_and_incomplete_files(reference, tmp_path, capsys):
    corrupt = tmp_path / "corrupt.h5"
    shutil.copy(reference, corrupt)
    _flip_byte_in_chunk(corrupt, "load_pressure_pa", 4)
    problems = validate_dataset(corrupt)
    assert any(p.startswith("load_pressure_pa: rows 4..4 cannot be read") for p in problems), problems
    # the generator's check of its merged file: stored bytes against their checksums, not decoded
    assert validate_dataset(reference, decode=False) == []
    assert validate_dataset(corrupt, decode=False) == [
        "load_pressure_pa: the chunk of run 4 does not match its Fletcher-32 checksum"]
    code, _, err = run_cli(["validate", corrupt], capsys)
    assert code == 1 and "load_pressure_pa" in err

    unfinished = tmp_path / "unfinished.h5"
    shutil.copy(reference, unfinished)
    with h5py.File(unfinished, "r+") as f:
        del f.attrs["complete"]
    assert validate_dataset(unfinished)[0].startswith("incomplete")
    code, _, err = run_cli(["validate", unfinished], capsys)
    assert code == 1 and "incomplete" in err
    code, _, err = run_cli(["info", unfinished], capsys)
    assert code == 2 and "incomplete" in err and len(err.splitlines()) == 1

    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(reference.read_bytes()[: reference.stat().st_size // 2])
    assert validate_dataset(truncated)
    code, _, _ = run_cli(["validate", truncated], capsys)
    assert code == 1

    code, _, err = run_cli(["validate", tmp_path / "never.h5"], capsys)
    assert code == 2 and "does not exist" in err


def test_progress_lines():
    clock = iter([0.0, 2.0, 4.0, 10.0]).__next__
    stream = io.StringIO()
    progress = Progress(100, label="simulate", stream=stream, interval_s=5.0, clock=clock)
    progress.update(20)   # t = 2: first line
    progress.update(20)   # t = 4: too soon for another plain line
    progress.update(60)   # t = 10: done
    progress.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("simulate [") and "20/100 runs  10.0 runs/s  ETA 00:08" in lines[0]
    assert "100/100 runs  10.0 runs/s  ETA 00:00" in lines[1]


def test_progress_redraws_in_place_on_a_terminal():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    stream = Terminal()
    progress = Progress(10, label="merge", stream=stream, clock=iter([0.0, 1.0, 2.0]).__next__)
    progress.update(5)
    progress.update(5)
    progress.close()
    text = stream.getvalue()
    assert text.count("\r") == 2 and text.endswith("10/10 runs  5.0 runs/s  ETA 00:00  elapsed 00:02\n")


GEN = importlib.import_module("ehadata.dataset.generate")


@pytest.mark.parametrize("argv, cpus, memory_gib, workers, warned", [
    (["--workers", "8"], 2, 64, 4, True),    # clamped to the 4 tasks, warned above the 2 CPUs
    (["--workers", "2"], 2, 64, 2, False),
    ([], 16, 64, 4, False),                  # default: the CPUs, at most one a task
    ([], 16, 1, 2, False),                   # default: no more than the memory holds
])
def test_workers_are_clamped_and_warned(argv, cpus, memory_gib, workers, warned, campaign_file, reference,
                                        tmp_path, capsys, monkeypatch):
    made = []

    def spy(**kwargs):  # the executor the generation asked for, run here in order
        made.append(kwargs["workers"])
        return SerialExecutor()

    monkeypatch.setattr(GEN, "make_executor", spy)
    monkeypatch.setattr(GEN, "available_cpus", lambda: cpus)
    monkeypatch.setattr(execution, "available_cpus", lambda: cpus)
    monkeypatch.setattr(budget, "machine_memory_bytes", lambda: memory_gib * 2**30)
    out = tmp_path / "out.h5"
    code, _, err = run_cli(["generate", campaign_file, "-o", out] + argv, capsys)
    assert code == 0 and made == [workers] and out.read_bytes() == reference.read_bytes()
    warning = f"ehadata generate: warning: --workers 8 is more than the {cpus} CPUs available"
    assert (warning in err) == warned, err
