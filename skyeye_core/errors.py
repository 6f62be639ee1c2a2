"""User-facing errors: one line that names the file/topic/field and what was expected."""

__all__ = ["SkyEyeError", "InputError"]


class SkyEyeError(Exception):
    """Base of every error the CLI prints as one line (exit code 1)."""


class InputError(SkyEyeError, ValueError):
    """Bad input data: a file, topic, field or argument is not what was expected."""
