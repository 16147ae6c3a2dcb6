"""The exception tree every user-facing failure goes through.

The CLI turns any ``MmplanError`` into one line on stderr and a non-zero exit
code; anything else is a bug and keeps its traceback.
"""


class MmplanError(Exception):
    """Base of every error mmplan raises on purpose."""

    exit_code = 2


class ConfigError(MmplanError):
    """An experiment file or override is malformed: names the field and value."""


class WorldError(MmplanError):
    """A start, goal or query state is not usable in the world (outside, in a box, off a surface)."""


class ModelError(MmplanError):
    """The dynamics hit a state the model cannot represent (e.g. Euler-angle singularity)."""
