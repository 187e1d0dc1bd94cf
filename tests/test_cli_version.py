"""``ehadata --version``: the package version, printed without importing any sub-command."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

import ehadata
from ehadata.cli import main

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_version_prints_the_package_version_and_exits_0(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out == f"ehadata {ehadata.__version__}\n"


def test_one_version_everywhere():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    cff = re.search(r"^version: (\S+)$", (ROOT / "CITATION.cff").read_text(), re.M)
    assert project["version"] == ehadata.__version__
    assert cff is not None and cff.group(1) == ehadata.__version__


def test_version_imports_no_sub_command_and_no_numba():
    code = ("import sys\nfrom ehadata.cli import main\ntry:\n    main(['--version'])\n"
            "except SystemExit as stop:\n    assert stop.code == 0\n"
            "loaded = sorted(m for m in sys.modules if m == 'numba' or m.startswith(('numba.', 'ehadata.')))\n"
            "print(loaded, file=sys.stderr)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout == f"ehadata {ehadata.__version__}\n"
    assert out.stderr.strip() == "['ehadata.cli', 'ehadata.errors']"


def test_version_after_a_command_is_that_command_s_business(capsys):
    # only options before the command are the top level's; an unknown one is a usage error
    with pytest.raises(SystemExit) as stop:
        main(["info", "data.h5", "--version"])
    assert stop.value.code == 2
    assert "unrecognized arguments: --version" in capsys.readouterr().err
