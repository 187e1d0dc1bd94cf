"""Stopping ``generate --workers 2``: no worker outlives it, one line, and ``--resume`` finishes.

The generator runs in its own session (as a shell runs a command), with a simulator that
waits a second per task, and is stopped once its first shard is published: its workers are
then started and busy. Its children are read from ``/proc``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ehadata.cli import main
from ehadata.dataset.generate import parts_path

from .conftest import TINY, make_campaign, quiet_generate

REPO = Path(__file__).parents[2]
RUN_SLOW = "import sys; from tests.dataset.slow_simulator import main; sys.exit(main(sys.argv[1:]))"
PROGRESS = ("plan [", "simulate [", "merge [")
#: numba's one-line compile notices (ehadata.compilation): printed when this or another process
#: on the machine compiles, which the interrupted run does not control
COMPILE_NOTICES = ("ehadata: compiling ", "ehadata: waiting for ")

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc")


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has ended (its new parent may never reap it)


@pytest.fixture(scope="module")
def one_run_tasks(tmp_path_factory):
    """The tiny campaign in 12 tasks of one run (file, reference dataset)."""
    text = TINY.replace("runs_per_task = 3", "runs_per_task = 1")
    directory = tmp_path_factory.mktemp("one_run_tasks")
    path = directory / "tiny1.toml"
    path.write_text(text, encoding="utf-8")
    reference = directory / "reference.h5"
    quiet_generate(make_campaign(text), reference, workers=1)
    return path, reference


def _start(campaign_file: Path, out: Path) -> tuple[subprocess.Popen, list[int]]:
    """The generator with 2 workers, once its first shard is published; and its children."""
    proc = subprocess.Popen([sys.executable, "-c", RUN_SLOW, "generate", str(campaign_file), "-o", str(out),
                             "--workers", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(REPO)}, start_new_session=True)
    deadline = time.monotonic() + 600
    while not list(parts_path(out).glob("shard-*.h5")):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the generator ended before its first shard: {proc.communicate()[1]}")
        time.sleep(0.01)
    children = _children(proc.pid)
    assert len(children) >= 2, children  # the workers (and the resource tracker)
    return proc, children


def _all_end_within(pids: list[int], timeout_s: float) -> list[int]:
    deadline = time.monotonic() + timeout_s
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return [p for p in pids if _alive(p)]


def _resume_gives_the_reference(campaign_file, reference, out, capsys):
    assert main(["generate", str(campaign_file), "-o", str(out), "--workers", "1", "--resume"]) == 0
    capsys.readouterr()
    assert out.read_bytes() == reference.read_bytes()


def test_sigkill_of_the_parent_leaves_no_worker(one_run_tasks, tmp_path, capsys):
    campaign_file, reference = one_run_tasks
    out = tmp_path / "out.h5"
    proc, children = _start(campaign_file, out)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert _all_end_within(children, 10.0) == []
    proc.communicate(timeout=10)  # stderr reaches its end: no worker holds it open
    _resume_gives_the_reference(campaign_file, reference, out, capsys)


@pytest.mark.parametrize("signum, to_group, status", [
    (signal.SIGTERM, False, 143),  # kill PID, a batch system's stop
    (signal.SIGINT, True, 130),    # Ctrl-C in a terminal: the whole process group
])
def test_sigterm_and_ctrl_c_stop_with_one_line_and_resume(signum, to_group, status, one_run_tasks, tmp_path,
                                                          capsys):
    campaign_file, reference = one_run_tasks
    out = tmp_path / "out.h5"
    proc, children = _start(campaign_file, out)
    (os.killpg if to_group else os.kill)(proc.pid, signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    lines = [ln for ln in err.splitlines() if not ln.startswith(PROGRESS + COMPILE_NOTICES)]
    name = signal.Signals(signum).name
    assert lines == [f"ehadata generate: interrupted by {name}; the published shards are kept: run the same "
                     f"command with --resume to finish"], err
    assert _all_end_within(children, 10.0) == []
    _resume_gives_the_reference(campaign_file, reference, out, capsys)
