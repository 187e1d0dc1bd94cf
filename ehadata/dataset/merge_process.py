"""The merge in a process of its own, and the one-line errors of failed writes.

HDF5 cannot recover from a failed write (a full disk, a file size limit): the file's objects
then crash the process when they are freed (h5py 3.16 with HDF5 2.0 ends with a
segmentation fault). :func:`run_merge` therefore merges in a forked child, which reports its
progress and its one-line error through a pipe and exits at once; when HDF5 kills it first,
the cause is read from the machine. The coordinator, with its lock and
the published shards, is unharmed, and ``--resume`` finishes once the cause is gone. Where
``fork`` is missing (Windows), the merge runs in the coordinator.

:func:`write_failure` words every failed write of a generation the same way: the path, what
it needs, the free space, and how to go on.
"""

from __future__ import annotations

import errno
import gc
import os
import re
import shutil
import signal
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from ehadata.budget import size_text
from ehadata.dataset.merge import merge_shards
from ehadata.errors import DatasetError, EhadataError, ResourceError
from ehadata.execution import die_with_parent

try:
    import resource
except ImportError:  # pragma: no cover - not on Windows
    resource = None

#: How to go on after a failed write.
THEN = "then run the same command with --resume (the published shards are kept)"


def write_failure(exc: OSError, path: Path, needed_bytes: int | None) -> ResourceError | DatasetError:
    """The one-line error of a failed write of ``path`` (``needed_bytes``: what it needed)."""
    where = path.parent
    try:
        free = size_text(shutil.disk_usage(where).free)
    except OSError:
        free = "unknown"
    need = f"about {size_text(needed_bytes)}" if needed_bytes is not None else "more space"
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return ResourceError(f"no space left writing {path}: it needs {need}, {free} are free in {where}; "
                             f"free space, {THEN}")
    if exc.errno == errno.EFBIG:
        return ResourceError(f"cannot write {path}: it exceeds the file size limit of this process "
                             f"(ulimit -f) or of the file system; it needs {need}; {THEN}")
    return DatasetError(f"cannot write {path}: {exc.strerror or exc}; {THEN}")


def _merge_failure(exc: BaseException, temp: Path, needed: int) -> BaseException:
    """What a failed merge raises: the error of a failed write, or ``exc`` itself."""
    if isinstance(exc, (EhadataError, KeyboardInterrupt)) or not isinstance(exc, Exception):
        return exc
    seen = exc
    while seen is not None:  # the first HDF5 error may hide behind the one its close raised
        if isinstance(seen, OSError) and seen.errno is not None:
            return write_failure(seen, temp, needed)
        # h5py reports HDF5's failed writes as RuntimeError or OSError, with the errno in the text
        code = re.search(r"errno = (\d+)", str(seen))
        if code:
            return write_failure(OSError(int(code.group(1)), os.strerror(int(code.group(1)))), temp, needed)
        seen = seen.__cause__ or seen.__context__
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return _diagnosed(temp, needed) or DatasetError(f"cannot write {temp}: {text}; the shards are kept: run the "
                                                    f"same command with --resume")


def _diagnosed(temp: Path, needed: int) -> ResourceError | DatasetError | None:
    """The failed write that explains a merge's death, read from the machine; None if none does.

    A file size limit below what the file needs, or a disk without room for the rest of it.
    """
    written = temp.stat().st_size if temp.exists() else 0
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0] if resource is not None else -1
    if limit not in (-1, getattr(resource, "RLIM_INFINITY", -1)) and needed > limit:
        return write_failure(OSError(errno.EFBIG, os.strerror(errno.EFBIG)), temp, needed)
    if shutil.disk_usage(temp.parent).free < needed - written:
        return write_failure(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)), temp, needed)
    return None


def _merge_here(shards: list[Path], temp: Path, *, n_runs: int, attributes: dict, on_shard: Callable,
                needed: int) -> None:
    """Merge in this process, translating a failed write."""
    try:
        merge_shards(shards, temp, n_runs=n_runs, attributes=attributes, on_shard=on_shard)
    except BaseException as exc:  # noqa: BLE001 - translated or re-raised below
        failure = _merge_failure(exc, temp, needed).with_traceback(None)
    else:
        return
    gc.collect()
    raise failure


def _merge_in_child(shards: list[Path], temp: Path, *, n_runs: int, attributes: dict, on_shard: Callable,
                    needed: int) -> None:
    """Merge in a forked child process, which reports its progress and its failure through a pipe.

    HDF5 cannot recover from a failed write (a full disk): freeing the file's objects then
    crashes the process. The child that met it exits at once with its one-line error; the
    coordinator, and what it holds (the lock, the shards), is unharmed. The child ignores the
    stop signals (the coordinator kills it) and dies with the coordinator.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    read_fd, write_fd = os.pipe()
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:  # the child: never returns
        status = 1
        try:
            os.close(read_fd)
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                signal.signal(sig, signal.SIG_IGN)
            die_with_parent(parent)
            # after a failed write, h5py's objects fail again as they are freed and print
            # through both hooks; the one-line error sent below is the report, not those
            sys.unraisablehook = lambda unraisable: None
            sys.excepthook = lambda *exc_info: None
            with os.fdopen(write_fd, "w") as pipe:
                def report(runs: int) -> None:
                    pipe.write(f"{runs}\n")
                    pipe.flush()

                try:
                    merge_shards(shards, temp, n_runs=n_runs, attributes=attributes, on_shard=report)
                    status = 0
                except BaseException as exc:  # noqa: BLE001 - reported to the coordinator
                    failure = _merge_failure(exc, temp, needed)
                    text = " ".join(str(failure).split()) or type(failure).__name__
                    pipe.write(f"{type(failure).__name__} {text}\n")
        finally:
            os._exit(status)
    os.close(write_fd)
    reported = None
    try:
        with os.fdopen(read_fd) as pipe:
            for line in pipe:
                head, _, text = line.rstrip("\n").partition(" ")
                if head.isdigit():
                    on_shard(int(head))
                else:
                    reported = (head, text)
    except BaseException:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        raise
    _, status = os.waitpid(pid, 0)
    if status == 0:
        return
    if reported is not None:
        kind, text = reported
        raise (ResourceError if kind == ResourceError.__name__ else DatasetError)(text)
    raise _crash_cause(status, temp, needed)


def _crash_cause(status: int, temp: Path, needed: int) -> ResourceError | DatasetError:
    """Why a merge process died without a word (HDF5 may crash on a write it could not make)."""
    how = (f"was killed by {signal.Signals(os.WTERMSIG(status)).name}" if os.WIFSIGNALED(status)
           else f"exited with status {os.WEXITSTATUS(status)}")
    return _diagnosed(temp, needed) or DatasetError(f"the merge into {temp} {how}; the shards are kept: run "
                                                    f"the same command with --resume")


def run_merge(shards: Sequence[Path], temp: Path, *, n_runs: int, attributes: Mapping[str, object],
              on_shard: Callable[[int], None], needed: int) -> None:
    """:func:`~ehadata.dataset.merge.merge_shards` into ``temp``, isolated where it can be.

    ``needed`` is the space the file is expected to take (named in the error of a failed write).

    Raises
    ------
    ResourceError
        The disk filled up, or the file met a file size limit.
    DatasetError
        Another failed write, or the shards do not make a dataset.
    """
    merge = _merge_in_child if hasattr(os, "fork") else _merge_here
    merge(list(shards), temp, n_runs=n_runs, attributes=dict(attributes), on_shard=on_shard, needed=needed)
