"""Diagnoser hyperparameters from text: ``NAME=VALUE`` typed by the parameter's default.

The command line (``ehadata evaluate/roc/report --param NAME=VALUE``) gives every value as
text. :func:`parse_param` turns it into the Python value the diagnoser's ``__init__``
expects, typed by the parameter's annotation, else its default:

==========================  ==============================================  ==============
default / annotation        text                                            value
==========================  ==============================================  ==============
``bool``                    ``true``/``false`` (also ``yes``/``no``, 1/0)   ``True``
``int``                     ``12``                                          ``12``
``float``                   ``0.05``, ``1e-3``, ``inf``                     ``0.05``
``str``                     anything                                        the text
``None`` allowed            ``none``                                        ``None``
a tuple                     comma-separated, each element typed like the    ``(1.0, 2.0)``
                            default's elements
untyped (default ``None``)  the first that fits: none, bool, int, float,
                            comma-separated tuple of those, str
==========================  ==============================================  ==============

Parameters of another type (a :class:`~ehadata.params.PlantParameters`, a threshold-rule
object) cannot be given as text; an unknown name is refused with the list of the
diagnoser's parameters.
"""

from __future__ import annotations

import inspect
import math

from ehadata.errors import ConfigError

_TRUE = ("true", "yes", "on", "1")
_FALSE = ("false", "no", "off", "0")
_SIMPLE = {"bool": bool, "int": int, "float": float, "str": str, "None": type(None), "tuple": tuple}


def _allowed(p: inspect.Parameter) -> tuple[set, tuple | None]:
    """Allowed types of a parameter, and the default when it is a tuple (element types)."""
    default = None if p.default is inspect.Parameter.empty else p.default
    ann = p.annotation
    types: set = set()
    if ann is not inspect.Parameter.empty:
        for part in str(ann).replace(" ", "").split("|"):
            head = part.split("[", 1)[0]
            types.add(_SIMPLE.get(head, object))
    if default is None:
        types.add(type(None))
    else:
        types.add(type(default))
    return types, default if isinstance(default, tuple) else None


def _scalar(text: str, types: set):
    """``text`` as the first of ``types`` it fits (None, bool, int, float, str), or raise ValueError."""
    low = text.strip().lower()
    if type(None) in types and low == "none":
        return None
    if bool in types and low in _TRUE + _FALSE:
        return low in _TRUE
    if int in types:
        try:
            return int(text)
        except ValueError:
            pass
    if float in types:
        try:
            return float(text)
        except ValueError:
            pass
    if str in types:
        return text
    raise ValueError(text)


def _untyped(text: str):
    """A value of a parameter without a type: none, bool, int, float, a tuple of those, or str."""
    loose = {type(None), bool, int, float}
    if "," in text:
        try:
            return tuple(_scalar(t.strip(), loose) for t in text.split(","))
        except ValueError:
            return tuple(t.strip() for t in text.split(","))
    try:
        return _scalar(text, loose)
    except ValueError:
        return text


def _describe(types: set) -> str:
    names = {bool: "a bool (true/false)", int: "an int", float: "a float", str: "a string",
             type(None): "none", tuple: "a comma-separated tuple"}
    return " or ".join(names[t] for t in (bool, int, float, str, tuple, type(None)) if t in types)


def parse_param(cls, name: str, text: str):
    """The value of hyperparameter ``name`` of diagnoser class ``cls`` given as ``text``.

    Raises
    ------
    ConfigError
        ``name`` is not a parameter of ``cls`` (the message lists them), or ``text`` does
        not fit the parameter's type.
    """
    sig = cls.param_signature()
    if name not in sig:
        raise ConfigError(f"--param {name}: not a parameter of diagnoser {cls.name!r}; "
                          f"allowed: {', '.join(sig)}")
    types, tuple_default = _allowed(sig[name])
    if types <= {type(None)}:
        return None if text.strip().lower() == "none" else _untyped(text)
    if object in types or not types - {type(None), object}:
        if type(None) in types and text.strip().lower() == "none":
            return None
        raise ConfigError(f"--param {name}: {cls.name}.{name} cannot be given as text; only 'none'")
    try:
        if tuple in types or tuple_default is not None or ("," in text and str not in types):
            element = {type(tuple_default[0])} if tuple_default else {int, float, str}
            if type(None) in types and text.strip().lower() == "none":
                return None
            return tuple(_scalar(t.strip(), element) for t in text.split(","))
        value = _scalar(text, types)
    except ValueError:
        raise ConfigError(f"--param {name}: {cls.name}.{name} must be {_describe(types)}; "
                          f"got {text!r}") from None
    if isinstance(value, float) and math.isnan(value):
        raise ConfigError(f"--param {name}: {cls.name}.{name} must not be NaN; got {text!r}")
    return value


def parse_assignments(cls, items) -> dict:
    """``{name: value}`` from ``NAME=VALUE`` strings, each typed by :func:`parse_param`."""
    out = {}
    for item in items or ():
        name, sep, text = str(item).partition("=")
        if not sep or not name.strip():
            raise ConfigError(f"--param must be NAME=VALUE; got {item!r}")
        out[name.strip()] = parse_param(cls, name.strip(), text)
    return out


__all__ = ["parse_assignments", "parse_param"]
