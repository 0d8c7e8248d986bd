"""The exceptions of :mod:`sheetlab` (one small hierarchy).

Library modules (``sheetlab.compare``, ``sheetlab.trajectory_file``, ...) raise
``ValueError`` or a :class:`SheetlabError` subclass, in their own words; the
command line (:mod:`sheetlab.cli`) alone turns exceptions into exit codes and
flag-level advice:

=================================================  ==================================
exception                                          command line
=================================================  ==================================
:class:`UsageError` (raised by commands only)      one line on stderr, exit 2
:class:`InputError`, ``ValueError``, ``OSError``   one line on stderr, exit 2
:class:`OutputExistsError`                         same, plus "pass --overwrite"
:class:`sim.errors.SimulationBlowup`               one line, exit 3, step advice
=================================================  ==================================
"""

from __future__ import annotations

__all__ = ["SheetlabError", "InputError", "OutputExistsError", "UsageError"]


class SheetlabError(Exception):
    """Base of sheetlab's own exceptions."""


class InputError(SheetlabError, ValueError):
    """An input file or value that cannot be used (missing, unreadable, wrong layout)."""


class OutputExistsError(SheetlabError, FileExistsError):
    """An output that already exists and may not be replaced."""


class UsageError(SheetlabError):
    """Bad command-line input; raised by :mod:`sheetlab.commands` only, never by a library."""
