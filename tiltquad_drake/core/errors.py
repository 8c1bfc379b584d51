"""The project's own exception types.

``ConfigError`` subclasses ``ValueError`` so callers that catch ``ValueError`` keep working; it is
raised for every invalid parameter, scenario field or log file, always naming the field and what is
allowed.
"""


class ConfigError(ValueError):
    """An invalid parameter, scenario field or input file, named in the message."""


class OutputError(OSError):
    """An output that could not be written (a full disk, a folder that cannot be replaced);
    the message says what was kept and where."""
