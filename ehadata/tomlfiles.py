"""The TOML input files of ehadata (scenarios, campaigns): UTF-8 text without control characters.

:func:`read_text` reads a file as UTF-8 (a leading byte-order mark is dropped), naming the
file and the offending byte when it is not UTF-8 text (a binary or latin-1 file).
:func:`check_strings` refuses control characters (NUL, ESC, DEL, ...) in the keys and string
values of a parsed document: they would travel into the dataset's attributes and labels, where
a NUL cannot be stored. Tab, newline and carriage return are allowed in values, not in keys.
"""

from __future__ import annotations

import sys
import unicodedata
from pathlib import Path
from typing import Any

from ehadata.errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Control characters allowed in string values.
ALLOWED_CONTROLS = "\t\n\r"


def read_text(path: Path, what: str) -> str:
    """The text of ``path``, a ``what`` ("campaign file"), decoded as UTF-8.

    Raises
    ------
    ConfigError
        The file cannot be read, or is not UTF-8 text; the message names it.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {path}: {exc.strerror}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(f"{what} {path} is not UTF-8 text: byte 0x{data[exc.start]:02x} at offset {exc.start} "
                          f"(line {line}) cannot be decoded; save it as UTF-8") from None


def parse(text: str, source: str) -> dict:
    """Parse TOML ``text``, naming ``source`` and the parser's line and column on error."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source} is not valid TOML: {exc}") from None


def _control(text: str, allowed: str) -> str | None:
    for ch in text:
        if unicodedata.category(ch) == "Cc" and ch not in allowed:
            return ch
    return None


def check_strings(value: Any, field: str = "") -> None:
    """Refuse control characters in the keys and strings of a parsed TOML ``value``.

    ``field`` is the dotted path of ``value`` (empty for the document), named in the error.

    Raises
    ------
    ConfigError
        A key or string holds a control character other than those of :data:`ALLOWED_CONTROLS`
        (no control character at all in keys).
    """
    if isinstance(value, str):
        ch = _control(value, ALLOWED_CONTROLS)
        if ch is not None:
            raise ConfigError(f"{field or 'value'} must be text without control characters; got {value!r} "
                              f"(holds U+{ord(ch):04X})")
    elif isinstance(value, dict):
        for key, item in value.items():
            where = f"{field}.{key}" if field else str(key)
            ch = _control(str(key), "")
            if ch is not None:
                raise ConfigError(f"the key {where!r} must be text without control characters "
                                  f"(holds U+{ord(ch):04X})")
            check_strings(item, where)
    elif isinstance(value, list):
        for i, item in enumerate(value):
            check_strings(item, f"{field}[{i}]")
