"""One generation per output: the lock refuses a second writer at once and outlives no holder."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ehadata.cli import build_parser, main
from ehadata.dataset import validate_dataset
from ehadata.dataset.generate import parts_path
from ehadata.dataset.lock import lock_path, output_lock
from ehadata.errors import ResourceError

REPO = Path(__file__).parents[2]


def test_a_held_lock_refuses_a_second_holder_naming_the_first(tmp_path):
    out = tmp_path / "out.h5"
    with output_lock(out) as path:
        assert path == lock_path(out) and path.read_text().startswith(f"pid {os.getpid()} host ")
        with pytest.raises(ResourceError, match=rf"being written by process {os.getpid()} on .*lock {path}"):
            with output_lock(out):
                pass
    assert not path.exists()  # released and removed
    with output_lock(out):  # free again
        pass


def test_a_lock_file_left_by_a_dead_process_is_taken_over(tmp_path):
    out = tmp_path / "out.h5"
    lock_path(out).write_text("pid 999999 host elsewhere\n")  # no process holds it
    with output_lock(out) as path:
        assert path.read_text().startswith(f"pid {os.getpid()} ")


def test_a_symlinked_lock_file_is_refused(tmp_path):
    out = tmp_path / "out.h5"
    target = tmp_path / "elsewhere"
    target.write_text("keep")
    lock_path(out).symlink_to(target)
    with pytest.raises(ValueError, match="symbolic link"):
        with output_lock(out):
            pass
    assert target.read_text() == "keep"


def _pid_in_lock(path: Path) -> int | None:
    try:
        words = path.read_text().split()
    except FileNotFoundError:
        return None
    return int(words[1]) if len(words) >= 2 and words[0] == "pid" else None


def test_two_concurrent_resumes_one_succeeds_the_other_refuses_at_once(campaign_file, reference, tmp_path,
                                                                        capsys):
    build_parser()  # import every command module now: the refusal is timed below
    out = tmp_path / "out.h5"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    first = subprocess.Popen([sys.executable, "-m", "ehadata.cli", "generate", str(campaign_file), "-o", str(out),
                              "--resume", "--workers", "1"], env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        while _pid_in_lock(lock_path(out)) != first.pid:  # the first holds the lock
            assert first.poll() is None and time.monotonic() < deadline, first.stderr.read()
            time.sleep(0.01)
        os.kill(first.pid, signal.SIGSTOP)  # hold it there, lock taken, while the second starts
        try:
            t0 = time.monotonic()
            code = main(["generate", str(campaign_file), "-o", str(out), "--resume", "--workers", "1"])
            elapsed_s = time.monotonic() - t0
        finally:
            os.kill(first.pid, signal.SIGCONT)
        _, err = capsys.readouterr()
        assert code == 2 and elapsed_s < 10
        assert err.count("\n") == 1 and f"being written by process {first.pid}" in err, err
        assert first.wait(timeout=300) == 0
    finally:
        first.kill()
        first.wait()
    assert validate_dataset(out) == []
    assert out.read_bytes() == reference.read_bytes()
    assert not lock_path(out).exists() and not parts_path(out).exists()
