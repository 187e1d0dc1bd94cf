"""ehadata: closed-loop EHA simulation, labelled fault-diagnosis datasets, offline evaluation.

``ehadata.open_dataset(path)`` opens a generated dataset (see :mod:`ehadata.dataset.loader`);
it is imported on first use, so that ``import ehadata`` stays light.

Compiled code is cached by numba in a folder keyed by a hash of the package's sources
(``$XDG_CACHE_HOME/ehadata/numba/<version>-<hash>``, or ``NUMBA_CACHE_DIR`` when set):
numba keys its cache on the file of each compiled function only, so an edit of a function
that another module inlines (the plant inside the simulation loop) would otherwise run stale
machine code silently, and an installed package's own folder may not be writable.
"""

import hashlib
import os
import sys
import tempfile
from pathlib import Path

__version__ = "0.4.0"

__all__ = ["__version__", "open_dataset", "numba_cache_dir"]


def numba_cache_dir(package_root: Path | None = None) -> Path:
    """The numba cache folder for this exact set of package sources."""
    root = Path(package_root or Path(__file__).parent)
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    try:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    except RuntimeError:  # no home directory
        base = Path(tempfile.gettempdir())
    if not os.access(base if base.exists() else base.parent, os.W_OK):
        base = Path(tempfile.gettempdir())
    return base / "ehadata" / "numba" / f"{__version__}-{digest.hexdigest()[:16]}"


def _configure_numba_cache() -> None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    target = str(numba_cache_dir())
    os.environ["NUMBA_CACHE_DIR"] = target
    if "numba" in sys.modules:  # imported before us: numba read its config already
        sys.modules["numba"].config.CACHE_DIR = target


_configure_numba_cache()


def __getattr__(name: str):
    if name == "open_dataset":
        from ehadata.dataset.loader import open_dataset

        return open_dataset
    raise AttributeError(f"module 'ehadata' has no attribute {name!r}")
