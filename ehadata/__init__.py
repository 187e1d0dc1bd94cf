"""ehadata: closed-loop EHA simulation, labelled fault-diagnosis datasets, offline evaluation.

``ehadata.open_dataset(path)`` opens a generated dataset (see :mod:`ehadata.dataset.loader`);
it is imported on first use, so that ``import ehadata`` stays light.

Compiled code is cached by numba in a folder keyed by a hash of the sources that compiled
code depends on (``$XDG_CACHE_HOME/ehadata/numba/<version>-<hash>``, or ``NUMBA_CACHE_DIR``
when set; :func:`compiled_sources`): numba keys its cache on the file of each compiled
function only, so an edit of a function that another module inlines (the plant inside the
simulation loop) would otherwise run stale machine code silently, and an installed package's
own folder may not be writable. An edit of a module that no compiled code reads (the CLI, the
dataset writer, the metrics) keeps the folder, so it compiles nothing.
"""

import hashlib
import os
import re
import sys
import tempfile
from pathlib import Path

__version__ = "0.6.0"

__all__ = ["__version__", "open_dataset", "numba_cache_dir", "compiled_sources"]


#: What a module that defines compiled code contains (numba's decorators and intrinsics).
_COMPILES = ("njit", "@intrinsic", "@overload")
#: A module-level import of an ehadata module: ``from ehadata.x import a, b`` (the names may be
#: submodules, possibly in parentheses over several lines) or ``import ehadata.x``.
_IMPORTS = re.compile(r"^from\s+(ehadata(?:\.\w+)*)\s+import\s+(\([^)]*\)|[^\n]*)|^import\s+(ehadata(?:\.\w+)*)",
                      re.M)


def _module_file(root: Path, module: str) -> Path | None:
    """The source file of ``module`` (``ehadata.a.b``) under the package folder ``root``."""
    parts = module.split(".")[1:]
    for path in (root.joinpath(*parts).with_suffix(".py") if parts else None, root.joinpath(*parts, "__init__.py")):
        if path is not None and path.is_file():
            return path
    return None


def compiled_sources(package_root: Path | None = None) -> list[Path]:
    """The package's source files that its compiled code depends on, sorted.

    These are the modules that define compiled functions, and every ehadata module they import
    at module level, transitively: the functions that are inlined into compiled code and the
    constants that are compiled into it (such as the column indices of :mod:`ehadata.faults`)
    live there. Modules that no compiled code imports (the CLI, the dataset writer, the
    metrics) are not among them.
    """
    root = Path(package_root or Path(__file__).parent)
    texts = {path: path.read_text(encoding="utf-8") for path in root.rglob("*.py")}
    pending = [path for path, text in texts.items() if any(word in text for word in _COMPILES)]
    found = set()
    while pending:
        path = pending.pop()
        if path in found:
            continue
        found.add(path)
        for match in _IMPORTS.finditer(texts[path]):
            module, names, plain = match.groups()
            candidates = [plain] if plain else [module] + [
                f"{module}.{name.split()[0]}" for name in names.strip("()").split("#")[0].replace("\n", ",").split(",")
                if name.strip()]
            for candidate in candidates:
                target = _module_file(root, candidate)
                if target is not None and target in texts and target not in found:
                    pending.append(target)
    return sorted(found)


def numba_cache_dir(package_root: Path | None = None) -> Path:
    """The numba cache folder for this exact set of compiled sources (:func:`compiled_sources`)."""
    root = Path(package_root or Path(__file__).parent)
    digest = hashlib.sha256()
    for path in compiled_sources(root):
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
