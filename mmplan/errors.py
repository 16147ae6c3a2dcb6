"""The exception tree every user-facing failure goes through.

The CLI turns any ``MmplanError`` into one line on stderr and a non-zero exit
code; anything else is a bug: one line saying so (the traceback under
``--debug``).  Bad input is always a ``ConfigError`` or a ``WorldError``.
"""


class MmplanError(Exception):
    """Base of every error mmplan raises on purpose."""

    exit_code = 2


class ConfigError(MmplanError, ValueError):
    """An experiment file, override, option or argument is malformed: names the field and value.

    Also a ValueError, so code that guards a call with ``except ValueError`` keeps working."""


class WorldError(MmplanError, ValueError):
    """A start, goal or query state is not usable in the world (outside, in a box, off a surface)."""


class ModelError(MmplanError):
    """The dynamics hit a state the model cannot represent (e.g. Euler-angle singularity)."""
