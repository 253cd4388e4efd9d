"""The project's own error type for problems with what a user gave poem."""

from __future__ import annotations


class UserError(ValueError):
    """A problem with the user's input (a config, a genotype or run directory, a checkpoint, a
    command-line value), with a message that names it. The CLI prints the message alone; any
    other exception is a bug and shows its traceback. A ``ValueError``, so that callers that
    catch those keep working."""
