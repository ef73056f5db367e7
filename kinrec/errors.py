"""Errors a user can act on.

Every error raised for bad input names the file and the problem in one line; the CLI prints it
as ``kinrec: error: <file>: <problem>`` and exits with code 2 (a traceback only with ``--debug``).
"""

from __future__ import annotations

from os import PathLike


class KinrecError(Exception):
    """Base class of errors that are the user's input, not a bug in kinrec."""

    exit_code = 2

    def __init__(self, message: str, path: str | PathLike[str] | None = None) -> None:
        self.message = message
        self.path = None if path is None else str(path)
        super().__init__(f"{self.path}: {message}" if self.path else message)


class InputError(KinrecError):
    """A sensor file, camera file or ground-truth file that cannot be used."""


class DatabaseError(KinrecError):
    """A model database that is missing, corrupt, foreign or of a newer schema."""
