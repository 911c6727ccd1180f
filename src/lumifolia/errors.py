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


class EnvironmentFault(LumifoliaError):
    """The environment refused an operation: a folder is read-only, full, or not a folder.

    Raised by :func:`lumifolia.cache.ensure_writable_dir` and by the CLI for any OSError, so
    the user sees one line with the path and the cause instead of a traceback.
    """

    def __init__(self, path: str | Path | None, cause: str):
        self.path = Path(path) if path is not None else None
        self.cause = cause
        super().__init__(f"{self.path}: {cause}" if self.path is not None else cause)


def describe_os_error(exc: OSError) -> str:
    """One line for an OSError: ``<path>: <cause> (<ERRNO>)``, the path when the OS gave one."""
    import errno as _errno

    cause = exc.strerror or str(exc) or type(exc).__name__
    code = _errno.errorcode.get(exc.errno, "") if exc.errno else ""
    hints = {
        "ENOSPC": "the disk is full",
        "EROFS": "the file system is read-only",
        "EACCES": "no permission",
        "EPERM": "not permitted",
        "EISDIR": "is a folder, not a file",
        "ENOTDIR": "a part of the path is a file, not a folder",
        "EDQUOT": "the disk quota is exhausted",
    }
    if code in hints and hints[code].lower() not in cause.lower():
        cause = f"{cause}: {hints[code]}"
    if code:
        cause = f"{cause} ({code})"
    where = exc.filename if exc.filename is not None else None
    if where is not None and exc.filename2 is not None:
        where = f"{exc.filename} → {exc.filename2}"
    line = f"{where}: {cause}" if where is not None else cause
    return " ".join(line.split())  # one line, whatever the OS message held
