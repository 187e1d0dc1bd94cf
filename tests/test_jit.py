"""The interleave listener of :mod:`ehadata._jit`: ehadata's loops only, installed first."""

from __future__ import annotations

import re
from pathlib import Path

import numba as nb
import numpy as np

import ehadata
from ehadata import _jit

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
    ours = compiled_in("ehadata._jit_probe")
    user_after = compiled_in("user_module")
    assert ours > user_before > 0
    assert user_after == user_before
    assert _jit.LISTENER.depth == 0


def test_every_compiling_module_installs_the_listener_first():
    missing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        if re.search(r"\bnb\.njit\b|@njit\b|numba\.njit\b", text) is None:
            continue
        first_jit = re.search(r"^@nb\.njit|^\w+ = nb\.njit|^@njit", text, re.M)
        install = re.search(r"^from ehadata import _jit\b", text, re.M)
        if install is None or (first_jit is not None and first_jit.start() < install.start()):
            missing.append(path.relative_to(PACKAGE).as_posix())
    assert missing == []
