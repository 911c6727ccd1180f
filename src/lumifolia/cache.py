"""Atomic writes and content hashes for cached and output files.

Every file lumifolia writes goes to a temporary name in the same folder and is
renamed into place, so an interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from lumifolia.errors import EnvironmentFault, describe_os_error


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it to ``path`` if the block succeeds.

    ``suffix`` defaults to the final suffix of ``path`` so that writers which pick a
    format from the extension (imageio, OpenCV, numpy) still see the right one.
    The file's data is fsynced before the rename and the folder after it, so a power cut
    leaves either the old file or the complete new one, never an empty or partial one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_dir():
        raise EnvironmentFault(path, "is a folder, not a file")
    suffix = path.suffix if suffix is None else suffix
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{path.stem}.", suffix=".tmp" + suffix, dir=path.parent
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        # mkstemp makes the file private (0600); give it the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        _fsync_file(tmp)
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    finally:
        if tmp.exists():
            tmp.unlink()


def _fsync_file(path: Path) -> None:
    """Flush a written file's data to the disk (writers like OpenCV close without fsync)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(folder: Path) -> None:
    """Make a rename durable. Some file systems cannot fsync a folder (EINVAL): that is fine."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF):
            raise
    finally:
        os.close(fd)


def ensure_writable_dir(path: str | Path, what: str = "output folder", need_bytes: int = 0) -> Path:
    """Create ``path`` if needed and prove it can be written; call it before long work starts.

    Raises EnvironmentFault (a LumifoliaError, one line naming ``what``, the path and the cause)
    when the path is a file, the folder is read-only or not permitted, or the disk is full:
    a probe file is written, fsynced and removed, and ``need_bytes`` (an estimate of what the
    work will write) is compared with the free space.
    """
    path = Path(path)
    for parent in (path, *path.parents):
        if parent.exists():
            if not parent.is_dir():
                raise EnvironmentFault(
                    path, f"{what} cannot be created: {parent} is a file, not a folder"
                )
            break
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".lumifolia-probe.", suffix=".tmp", dir=path)
        try:
            os.write(fd, b"\0" * 4096)
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        cause = (
            describe_os_error(exc).split(": ", 1)[-1] if exc.filename else describe_os_error(exc)
        )
        raise EnvironmentFault(path, f"{what} is not writable: {cause}") from None
    if need_bytes > 0:
        free = shutil.disk_usage(path).free
        if free < need_bytes:
            raise EnvironmentFault(
                path,
                f"{what} has {free / 2**20:,.0f} MiB free, the work needs about "
                f"{need_bytes / 2**20:,.0f} MiB (the disk is nearly full)",
            )
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_save_npz(path: str | Path, **arrays: Any) -> None:
    """Save arrays to ``path`` (.npz, uncompressed) atomically. Never pickles."""
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)


def load_npz(path: str | Path) -> dict[str, np.ndarray]:
    """Load an .npz written by :func:`atomic_save_npz` (object arrays refused)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


class Hasher:
    """Content hash of arrays, strings and JSON-able settings (sha256, hex)."""

    def __init__(self) -> None:
        self._h = hashlib.sha256()

    def add_array(self, a: np.ndarray) -> Hasher:
        a = np.ascontiguousarray(a)
        self._h.update(str(a.dtype).encode())
        self._h.update(str(a.shape).encode())
        self._h.update(a.tobytes())
        return self

    def add_json(self, obj: Any) -> Hasher:
        self._h.update(json.dumps(obj, sort_keys=True, default=str).encode())
        return self

    def add_bytes(self, b: bytes) -> Hasher:
        self._h.update(b)
        return self

    def hexdigest(self) -> str:
        return self._h.hexdigest()


def default_cache_dir() -> Path:
    """Where precomputed results live unless LUMIFOLIA_CACHE says otherwise."""
    env = os.environ.get("LUMIFOLIA_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lumifolia"


def load_npz_or_heal(path: str | Path, what: str = "cache entry") -> dict[str, np.ndarray] | None:
    """Load a cached .npz; an unreadable one is reported, removed and None returned.

    Every stage's cache goes through this so a damaged file (truncated, not a zip, wrong
    contents) costs one recompute instead of breaking every later run.
    """
    import logging
    import struct
    import zipfile
    import zlib

    path = Path(path)
    if not path.exists():
        return None
    try:
        return load_npz(path)
    except PermissionError as exc:
        # not damage: the user's environment refuses reading; removing would not help
        raise EnvironmentFault(path, f"cannot read {what}: {describe_os_error(exc)}") from None
    except (
        OSError,
        EOFError,
        ValueError,
        KeyError,
        IndexError,
        TypeError,
        AttributeError,
        RuntimeError,
        UnicodeDecodeError,
        MemoryError,  # a damaged header can claim a huge array
        zipfile.BadZipFile,
        zipfile.LargeZipFile,
        zlib.error,
        struct.error,
    ) as exc:
        logging.getLogger("lumifolia.cache").warning(
            "%s: unreadable %s (%s: %s): removed, recomputing", path, what, type(exc).__name__, exc
        )
        try:
            path.unlink()
        except OSError:
            pass
        return None
