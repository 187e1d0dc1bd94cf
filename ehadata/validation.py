"""Checks of configuration values, each failing with the package's one-line error.

Every check names the field (a dotted path such as ``"gains.soed_substeps"``), says what is
allowed and shows the value given, through :func:`ehadata.errors.bad_value`::

    gains.soed_substeps must be an integer in [1, 1000]; got 0
    plant.mass_kg must be a finite float > 0; got nan
    reference.kind must be one of sine, step, multistep; got 'ramp'

Numbers are Python ``int`` and ``float`` (NumPy's float64 is a ``float``), so that what is
accepted can be written back to TOML and JSON; a ``bool`` is never accepted as a number
(``True`` is an ``int`` in Python). The checks
return the value converted (``float``, ``int``, ``str``, ``bool``); callers that store what
they were given keep storing it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ehadata.errors import bad_value

__all__ = ["real", "positive", "non_negative", "integer", "choice", "boolean", "real_range_text"]


def _is_real(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float))


def real_range_text(low=None, high=None, *, low_open=False, high_open=False, finite=True) -> str:
    """How :func:`real` words its allowed range, e.g. ``"a float in (0, 1]"``."""
    if low is not None and high is not None:
        return f"a float in {'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
    if low is not None:
        text = f"a finite float {'>' if low_open else '>='} {low}" if finite else \
            f"a float {'>' if low_open else '>='} {low} (inf allowed)"
    elif high is not None:
        text = f"a finite float {'<' if high_open else '<='} {high}" if finite else \
            f"a float {'<' if high_open else '<='} {high} (-inf allowed)"
    else:
        text = "a finite number" if finite else "a number (not NaN)"
    return text


def real(where: str, value, *, low=None, high=None, low_open: bool = False, high_open: bool = False,
         finite: bool = True, allowed: str | None = None) -> float:
    """A real number (int or float, not bool, never NaN), finite unless ``finite=False``, within
    the bounds given (``low_open``/``high_open``: strict); returned as a float.

    ``allowed`` replaces the generated wording of the range (e.g. ``"a float in [0,
    duration_s = 30)"``).
    """
    text = allowed or real_range_text(low, high, low_open=low_open, high_open=high_open, finite=finite)
    if not _is_real(value):
        raise bad_value(where, text, value)
    x = float(value)
    if math.isnan(x) or (finite and math.isinf(x)):
        raise bad_value(where, text, value)
    if low is not None and not (x > low if low_open else x >= low):
        raise bad_value(where, text, value)
    if high is not None and not (x < high if high_open else x <= high):
        raise bad_value(where, text, value)
    return x


def positive(where: str, value, *, finite: bool = True) -> float:
    """A float > 0 (finite unless ``finite=False``)."""
    return real(where, value, low=0, low_open=True, finite=finite)


def non_negative(where: str, value, *, finite: bool = True) -> float:
    """A float >= 0 (finite unless ``finite=False``)."""
    return real(where, value, low=0, finite=finite)


def integer(where: str, value, *, low: int | None = None, high: int | None = None) -> int:
    """A Python integer (not bool, not a float) in ``[low, high]``; returned as an int."""
    if low is not None and high is not None:
        text = f"an integer in [{low}, {high}]"
    elif low is not None:
        text = f"an integer >= {low}"
    elif high is not None:
        text = f"an integer <= {high}"
    else:
        text = "an integer"
    if isinstance(value, bool) or not isinstance(value, int):
        raise bad_value(where, text, value)
    if (low is not None and value < low) or (high is not None and value > high):
        raise bad_value(where, text, value)
    return int(value)


def choice(where: str, value, allowed: Sequence[str]) -> str:
    """One of the strings ``allowed`` (worded ``'a' or 'b'`` for two, ``one of a, b, c`` else)."""
    if isinstance(value, str) and value in allowed:
        return value
    if len(allowed) == 2:
        text = f"{allowed[0]!r} or {allowed[1]!r}"
    else:
        text = f"one of {', '.join(allowed)}"
    raise bad_value(where, text, value)


def boolean(where: str, value) -> bool:
    """``True`` or ``False`` (TOML ``true`` / ``false``), not a number."""
    if not isinstance(value, bool):
        raise bad_value(where, "true or false", value)
    return bool(value)
