"""Exception hierarchy of ehadata.

Every error raised on purpose by the package derives from :class:`EhadataError`.
Bad user input (a scenario or campaign field out of range, an unknown name) raises
:class:`ConfigError`, a :class:`ValueError`, whose message names the field, the allowed
values or range, and the value given, on one line. A job refused or stopped for lack of
disk space, memory or time raises :class:`ResourceError`.
"""


class EhadataError(Exception):
    """Base class of every error raised on purpose by ehadata."""


class ConfigError(EhadataError, ValueError):
    """A configuration field (scenario, campaign, CLI flag) is invalid."""


class DatasetError(EhadataError):
    """A dataset file is missing, incomplete, corrupted or of the wrong schema."""


class ResourceError(EhadataError):
    """A job needs what the machine cannot give it now: disk space, memory, time, or an
    output that another process is writing. Nothing is left half-written; the message says
    what is needed and what is available."""


class NotApplicableError(EhadataError, ValueError):
    """A diagnoser or analysis cannot be applied to the given data."""


def bad_value(field: str, allowed: str, got: object) -> ConfigError:
    """Build the standard one-line error for an invalid field.

    Parameters
    ----------
    field : str
        Dotted name of the field, e.g. ``"faults[0].onset_s"``.
    allowed : str
        The allowed values or range, e.g. ``"a float in [0, duration_s)"``.
    got : object
        The value that was given.
    """
    return ConfigError(f"{field} must be {allowed}; got {got!r}")
