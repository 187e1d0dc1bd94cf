"""A full disk (or a file size limit) anywhere ends in one line and exit 2, never a crash, and
``--resume`` finishes the same file, byte for byte, once there is room."""

from __future__ import annotations

import errno
import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ehadata import budget
from ehadata.cli import main
from ehadata.dataset import validate_dataset
from ehadata.dataset.generate import parts_path
from ehadata.dataset.lock import lock_path
from ehadata.dataset.merge import temp_path

#: Where the generator's merge calls the merge (in the process it forks).
MERGE = importlib.import_module("ehadata.dataset.merge_process")
REAL_MERGE = MERGE.merge_shards
REPO = Path(__file__).parents[2]
#: A generator process whose free-space checks see a huge disk: what is written then meets
#: the real limits (another process filled the disk after the checks).
BLIND_TO_FREE_SPACE = ("import sys; import ehadata.budget as b; b.free_disk_bytes = lambda d: 1 << 50; "
                       "from ehadata.cli import main; sys.exit(main(sys.argv[1:]))")


def run_cli(argv, capsys):
    code = main([str(a) for a in argv])
    _, err = capsys.readouterr()
    return code, err


def _merge_failing_at_the_first_shard(*args, on_shard=None, **kwargs):
    def fail(runs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    return REAL_MERGE(*args, on_shard=fail, **kwargs)


def _leaves_shards_only(out):
    assert not out.exists() and not temp_path(out).exists() and not lock_path(out).exists()
    assert sorted(p.name for p in parts_path(out).glob("shard-*.h5"))
    assert validate_dataset(out)[0].startswith("incomplete")


def _generate_with_failed_merge(campaign_file, out, capsys, monkeypatch):
    monkeypatch.setattr(MERGE, "merge_shards", _merge_failing_at_the_first_shard)
    code, err = run_cli(["generate", campaign_file, "-o", out, "--workers", "1"], capsys)
    monkeypatch.undo()
    return code, err


def test_enospc_in_the_merge_one_line_then_resume_is_identical(campaign_file, reference, tmp_path, capsys,
                                                              monkeypatch):
    out = tmp_path / "out.h5"
    code, err = _generate_with_failed_merge(campaign_file, out, capsys, monkeypatch)
    errors = [ln for ln in err.splitlines() if "error" in ln]
    assert code == 2 and len(errors) == 1 and "Traceback" not in err, err
    assert f"no space left writing {temp_path(out)}: it needs about " in errors[0]
    assert f"are free in {tmp_path}" in errors[0] and "--resume" in errors[0]
    _leaves_shards_only(out)
    code, err = run_cli(["generate", campaign_file, "-o", out, "--workers", "1", "--resume"], capsys)
    assert code == 0 and "0 simulated" in err
    assert out.read_bytes() == reference.read_bytes()


def test_a_real_write_failure_inside_hdf5_is_one_line_not_a_crash(campaign_file, reference, tmp_path, capsys,
                                                                   monkeypatch):
    """The merged file meets a file size limit (``ulimit -f``) halfway, inside HDF5's own writes."""
    out = tmp_path / "out.h5"
    _generate_with_failed_merge(campaign_file, out, capsys, monkeypatch)  # the shards, published
    limit = reference.stat().st_size // 2
    preexec = f"import resource; resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit})); "
    proc = subprocess.run([sys.executable, "-c", preexec + BLIND_TO_FREE_SPACE, "generate", str(campaign_file),
                           "-o", str(out), "--workers", "1", "--resume"], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=600)
    errors = [ln for ln in proc.stderr.splitlines() if "error" in ln]
    assert proc.returncode == 2, proc.stderr  # not -11 (the segfault of an unclosed HDF5 file)
    assert len(errors) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert f"cannot write {temp_path(out)}: it exceeds the file size limit" in errors[0]
    _leaves_shards_only(out)
    code, _ = run_cli(["generate", campaign_file, "-o", out, "--workers", "1", "--resume"], capsys)
    assert code == 0 and out.read_bytes() == reference.read_bytes()


def test_free_space_is_checked_up_front_and_before_the_merge(campaign_file, reference, tmp_path, capsys,
                                                             monkeypatch):
    out = tmp_path / "out.h5"
    monkeypatch.setattr(budget, "free_disk_bytes", lambda directory: 100_000)
    code, err = run_cli(["generate", campaign_file, "-o", out, "--workers", "1"], capsys)
    assert code == 2 and err.count("\n") == 1 and f"-o {out}: the generation needs about " in err, err
    assert "97.7 KiB are free" in err and sorted(p.name for p in tmp_path.iterdir()) == []
    # forced past the estimate, the merge still checks the space its shards say it needs
    code, err = run_cli(["generate", campaign_file, "-o", out, "--workers", "1", "--force"], capsys)
    lines = err.splitlines()
    assert code == 2 and lines[0].startswith("warning: ") and "--force given" in lines[0]
    assert lines[-1].startswith(f"ehadata generate: error: no space for the merge: {temp_path(out)} needs")
    _leaves_shards_only(out)
    monkeypatch.undo()
    code, _ = run_cli(["generate", campaign_file, "-o", out, "--workers", "1", "--resume"], capsys)
    assert code == 0 and out.read_bytes() == reference.read_bytes()


@pytest.fixture
def small_tmpfs(tmp_path):
    """A tmpfs mounted in ``tmp_path``; yields a function that resizes it (bytes)."""
    mount = tmp_path / "mnt"
    mount.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN): {proc.stderr.strip()}")

    def resize(n_bytes: int) -> Path:
        size_k = -(-n_bytes // 4096) * 4
        subprocess.run(["mount", "-o", f"remount,size={size_k}k", str(mount)], check=True)
        return mount

    try:
        yield resize
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def _blind_generate(campaign_file, out):
    return subprocess.run([sys.executable, "-c", BLIND_TO_FREE_SPACE, "generate", str(campaign_file), "-o", str(out),
                           "--workers", "1", "--resume"], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=600)


def test_a_full_tmpfs_while_publishing_then_merging_then_room(campaign_file, reference, small_tmpfs, tmp_path,
                                                              capsys, monkeypatch):
    # the sizes of the shards and of the file, from a generation elsewhere
    scratch = tmp_path / "scratch.h5"
    _generate_with_failed_merge(campaign_file, scratch, capsys, monkeypatch)
    shards = sorted(p.stat().st_size for p in parts_path(scratch).glob("shard-*.h5"))
    pages = [-(-s // 4096) * 4096 for s in shards]
    manifest = 8192
    # room for two shards: the third fails to publish
    out = small_tmpfs(manifest + 2 * max(pages) + max(pages) // 2) / "out.h5"
    proc = _blind_generate(campaign_file, out)
    errors = [ln for ln in proc.stderr.splitlines() if "error" in ln]
    assert proc.returncode == 2 and len(errors) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert f"no space left writing {parts_path(out)}/shard-" in errors[0]
    published = sorted(parts_path(out).glob("shard-*.h5"))
    assert len(published) == 2 and not list(parts_path(out).glob(".tmp-*"))
    # room for every shard, not for the merged file: HDF5's own writes fail
    small_tmpfs(manifest + sum(pages) + reference.stat().st_size // 2)
    proc = _blind_generate(campaign_file, out)
    errors = [ln for ln in proc.stderr.splitlines() if "error" in ln]
    assert proc.returncode == 2 and len(errors) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert f"no space left writing {temp_path(out)}" in errors[0]
    _leaves_shards_only(out)
    # room: the same checks as any generation, and the same file
    small_tmpfs(8 * 2**20)
    code, _ = run_cli(["generate", campaign_file, "-o", out, "--workers", "1", "--resume"], capsys)
    assert code == 0 and out.read_bytes() == reference.read_bytes()
