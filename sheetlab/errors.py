"""Exceptions that the command line turns into one-line messages."""

from __future__ import annotations

__all__ = ["UsageError"]


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit code 2."""
