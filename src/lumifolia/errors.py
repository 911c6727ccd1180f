"""User-facing errors.

Anything the user can cause (bad file, wrong field, missing GL) raises a
LumifoliaError whose message names the file or field and the problem. The CLI
prints the message and exits with code 2, without a traceback.
"""

from __future__ import annotations

from pathlib import Path


class LumifoliaError(Exception):
    """An error caused by user input or the environment, with a message meant for the user."""


class InputFileError(LumifoliaError):
    """A user-supplied file is missing, truncated, or holds invalid data."""

    def __init__(self, path: str | Path, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")
