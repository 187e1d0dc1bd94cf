"""Package-level behaviour: the numba cache folder follows the compiled sources."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import ehadata
from ehadata import compiled_sources, numba_cache_dir


def _edit(path: Path, line: str) -> None:
    path.write_text(path.read_text() + line)


def test_cache_folder_follows_the_compiled_sources_only(tmp_path):
    """An edit of compiled code, of a module it inlines or of a constant it compiles in moves
    the cache folder; an edit of the CLI or the dataset writer does not."""
    package = tmp_path / "ehadata"
    shutil.copytree(Path(ehadata.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__"))
    first = numba_cache_dir(package)
    sources = {path.relative_to(package).as_posix() for path in compiled_sources(package)}
    assert {"plant.py", "vecmath.py", "faults.py", "simulation/batch.py", "controllers/ch4.py"} <= sources
    assert not sources & {"cli.py", "commands/report.py", "dataset/generate.py"}
    for unrelated in ("commands/report.py", "cli.py", "dataset/generate.py"):
        _edit(package / unrelated, "# a comment\n")
        assert numba_cache_dir(package) == first, unrelated
    keys = {first}
    for compiled in ("plant.py", "faults.py", "simulation/lanes.py", "controllers/ch6.py"):
        _edit(package / compiled, "# a comment\n")
        keys.add(numba_cache_dir(package))
        assert len(keys) == 1 + ["plant.py", "faults.py", "simulation/lanes.py", "controllers/ch6.py"].index(
            compiled) + 1, compiled


def test_a_module_imported_by_compiled_code_is_a_compiled_source(tmp_path):
    """Followed through ``from ehadata import a`` and parenthesised name lists, transitively."""
    (tmp_path / "__init__.py").write_text("")
    (tmp_path / "kernel.py").write_text("import numba as nb\nfrom ehadata import (\n    consts,  # x\n)\n"
                                        "@nb.njit\ndef f():\n    return consts.K\n")
    (tmp_path / "consts.py").write_text("from ehadata.deeper import K\n")
    (tmp_path / "deeper.py").write_text("K = 1\n")
    (tmp_path / "cli.py").write_text("import ehadata.kernel\n")
    assert [p.name for p in compiled_sources(tmp_path)] == ["__init__.py", "consts.py", "deeper.py", "kernel.py"]
    first = numba_cache_dir(tmp_path)
    (tmp_path / "cli.py").write_text("import ehadata.kernel  # edited\n")
    assert numba_cache_dir(tmp_path) == first
    (tmp_path / "deeper.py").write_text("K = 2\n")
    assert numba_cache_dir(tmp_path) != first


def test_numba_uses_the_package_cache_unless_the_user_sets_one(tmp_path):
    code = "import numba, ehadata; print(numba.config.CACHE_DIR)"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == str(numba_cache_dir())
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == str(tmp_path)
