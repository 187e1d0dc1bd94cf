"""What is compiled, when and how (:mod:`ehadata.compilation`, :mod:`ehadata.simulation.compiled`).

The interleave listener acts on ehadata's loops only and is installed first; ``--help`` compiles
nothing; a cold cache announces its compilation once, a warm one says nothing. The
subprocesses get a fresh, empty numba cache folder (``NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
from pathlib import Path

import numba as nb
import numpy as np

import ehadata
from ehadata import compilation
from ehadata.commands.diagnoser_names import DEFAULT_REPORT_NAMES, DIAGNOSER_NAMES

PACKAGE = Path(ehadata.__file__).parent
LOOP = '''
def loop(a, b):
    for i in range(a.size):
        a[i] = a[i] * 1.5 + b[i] / a[i]
'''


def compiled_in(module: str):
    """The same loop, compiled as if defined in ``module``; returns its vector divisions."""
    namespace = {"__name__": module}
    exec(LOOP, namespace)
    f = nb.njit(error_model="numpy")(namespace["loop"])
    f(np.ones(64), np.ones(64))
    return len(re.findall(r"\bv?divpd\b|\bfdiv\b", f.inspect_asm(f.signatures[0])))


def test_ehadata_loops_are_interleaved_and_the_users_are_not():
    user_before = compiled_in("user_module")
    ours = compiled_in("ehadata._compilation_probe")
    user_after = compiled_in("user_module")
    assert ours > user_before > 0
    assert user_after == user_before
    assert compilation.LISTENER.depth == 0


def test_every_compiling_module_installs_the_listener_first():
    missing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        if re.search(r"\bnb\.njit\b|@njit\b|numba\.njit\b", text) is None:
            continue
        first_jit = re.search(r"^@nb\.njit|^\w+ = nb\.njit|^@njit", text, re.M)
        install = re.search(r"^from ehadata import compilation\b", text, re.M)
        if install is None or (first_jit is not None and first_jit.start() < install.start()):
            missing.append(path.relative_to(PACKAGE).as_posix())
    assert missing == []


NOTICE = "ehadata: compiling the chapter-4 simulator for this machine"

HELP = """
import sys
from ehadata.cli import COMMAND_MODULES, main

for argv in [["--help"]] + [[name.replace("_", "-"), "--help"] for name in COMMAND_MODULES]:
    try:
        main(argv)
    except SystemExit as exc:
        assert exc.code == 0, (argv, exc.code)
    else:
        raise AssertionError(argv)
print(" ".join(sorted(m for m in sys.modules if m.split(".")[0] in ("ehadata", "numba", "sklearn", "scipy"))),
      file=sys.stderr)
"""


def _compiling_modules() -> set[str]:
    """The ehadata modules that define numba-compiled functions."""
    names = set()
    for path in PACKAGE.rglob("*.py"):
        if re.search(r"\bnb\.njit\b|@njit\b|numba\.njit\b", path.read_text()):
            parts = ("ehadata",) + path.relative_to(PACKAGE).with_suffix("").parts
            names.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _fresh_env(cache: Path) -> dict:
    return {**os.environ, "NUMBA_CACHE_DIR": str(cache)}


def test_help_imports_no_compiled_module_and_compiles_nothing(tmp_path):
    """``ehadata --help`` and every ``ehadata COMMAND --help``, in one fresh process."""
    cache = tmp_path / "numba"
    out = subprocess.run([sys.executable, "-c", HELP], env=_fresh_env(cache), capture_output=True, text=True,
                         check=True)
    imported = set(out.stderr.split())
    assert "ehadata.commands.simulate" in imported and "ehadata.commands.report" in imported  # not vacuous
    compiling = _compiling_modules()
    assert "ehadata.simulation.batch" in compiling and "ehadata.controllers.ch4" in compiling
    assert imported & compiling == set()
    assert {m.split(".")[0] for m in imported} == {"ehadata"}    # no numba, scikit-learn or scipy
    assert not cache.exists() or not any(cache.rglob("*.nbi"))


def test_help_lists_the_registered_diagnosers():
    from ehadata.diagnosers import DEFAULT_REPORT, DIAGNOSERS

    assert DIAGNOSER_NAMES == tuple(DIAGNOSERS)
    assert DEFAULT_REPORT_NAMES == DEFAULT_REPORT


def test_the_notice_is_one_line_naming_what_compiles_and_only_on_a_compilation():
    stream = io.StringIO()
    with compilation.compile_notice("the chapter-4 simulator", 45.0, stream=stream) as notice:
        notice.announce("the ch4-pid controller", 10.0)    # nothing compiled yet: renamed
        compiled_in("ehadata._notice_probe")
        compiled_in("ehadata._notice_probe_2")
    assert stream.getvalue().splitlines() == [
        "ehadata: compiling the ch4-pid controller for this machine (once, about 10 s on 2 cores; later runs "
        "load it from the cache) ..."]
    quiet = io.StringIO()
    with compilation.compile_notice("the chapter-4 simulator", stream=quiet):
        compiled_in("user_module")                           # not an ehadata function
    assert quiet.getvalue() == ""


CAMPAIGN = """
[campaign]
name = "notice"
root_seed = 1
runs = 4
runs_per_task = 2
splits = { train = 0.5, validation = 0.0, test = 0.5 }

[base]
duration_s = 0.02
controller = "ch4-proposed"

[classes.healthy]
weight = 1
"""


def test_a_cold_cache_announces_the_compilation_once_even_with_two_workers(tmp_path):
    """``generate --workers 2`` on an empty cache: one worker compiles and says so, the other
    waits for it and loads; a later run with the same cache compiles nothing and says nothing."""
    env = _fresh_env(tmp_path / "numba")
    campaign = tmp_path / "notice.toml"
    campaign.write_text(CAMPAIGN)
    cold = subprocess.run([sys.executable, "-m", "ehadata.cli", "generate", str(campaign), "-o",
                           str(tmp_path / "notice.h5"), "--workers", "2"], env=env, capture_output=True, text=True)
    assert cold.returncode == 0, cold.stderr
    assert cold.stderr.count(NOTICE) == 1, cold.stderr
    assert "waiting for" not in cold.stderr
    scenario = tmp_path / "run.toml"
    scenario.write_text('duration_s = 0.02\ncontroller = "ch4-proposed"\n')
    warm = subprocess.run([sys.executable, "-m", "ehadata.cli", "simulate", str(scenario)], env=env,
                          capture_output=True, text=True)
    assert warm.returncode == 0, warm.stderr
    assert "compiling" not in warm.stderr, warm.stderr
