"""The project's own exception types.

``ConfigError`` subclasses ``ValueError`` so callers that catch ``ValueError`` keep working; it is
raised for every invalid parameter, scenario field or log file, always naming the field and what is
allowed.
"""


class ConfigError(ValueError):
    """An invalid parameter, scenario field or input file, named in the message."""
