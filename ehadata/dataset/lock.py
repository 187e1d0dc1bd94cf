"""One writer per output: an exclusive advisory lock on ``OUT.h5.lock``.

A generation of ``OUT.h5`` holds an ``fcntl.flock`` lock on the file ``OUT.h5.lock`` beside
it from before its first look at the output until after the final rename (``--resume`` or
not). A second generation of the same output refuses at once, naming the holder's process
and host, which the lock file holds as text. The kernel releases a lock when its holder
dies, however it dies, so the lock of a killed generator is taken over by the next one; the
file it leaves behind is only a name.

The holder removes the file before it lets the lock go. A process that opened the file just
before that removal would then lock a file that no longer has a name; so a locker checks,
once it holds the lock, that the name still leads to the file it locked, and starts again if
not. ``flock`` works on local file systems and on NFS (where Linux maps it to a byte-range
lock); a file system without locks makes the generation refuse to start.
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ehadata.errors import ConfigError, ResourceError

#: How often a locker starts again when the file it locked lost its name meanwhile.
ATTEMPTS = 10


def lock_path(output: Path) -> Path:
    """The lock file of ``output``."""
    return output.with_name(output.name + ".lock")


def _holder(fd: int) -> str:
    """What the lock file says of its holder ("process 1234 on host"), or a fallback."""
    try:
        text = os.pread(fd, 200, 0).decode("utf-8", "replace").split()
    except OSError:
        text = []
    if len(text) >= 4 and text[0] == "pid" and text[2] == "host":
        return f"process {text[1]} on {text[3]}"
    return "another process"


def _open_locked(output: Path, path: Path) -> int:
    """Open and lock ``path``; the descriptor, or ResourceError when another process holds it."""
    for _ in range(ATTEMPTS):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            reason = "it is a symbolic link" if exc.errno == errno.ELOOP else exc.strerror
            raise ConfigError(f"-o {output}: cannot open the lock file {path} ({reason})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = _holder(fd) if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN) else None
            os.close(fd)
            if holder is None:
                raise ConfigError(f"-o {output}: cannot lock {path} ({exc.strerror}); the file system "
                                  f"must support file locks") from None
            raise ResourceError(f"-o {output} is being written by {holder} (lock {path}); wait for it "
                                f"to finish or stop it, then run again") from None
        try:
            same = os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # locked a file its previous holder had just removed: try the new one
    raise ResourceError(f"-o {output}: {path} keeps changing; another process is starting and "
                        f"stopping generations of this output")


@contextmanager
def output_lock(output: Path) -> Iterator[Path]:
    """Hold the lock of ``output`` for the ``with`` block; yield the lock file's path.

    Raises
    ------
    ResourceError
        Another process holds the lock (the message names it).
    ConfigError
        The lock file cannot be created or locked.
    """
    path = lock_path(output)
    fd = _open_locked(output, path)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} host {socket.gethostname()}\n".encode(), 0)
        yield path
    finally:
        try:
            path.unlink(missing_ok=True)
        finally:
            os.close(fd)
