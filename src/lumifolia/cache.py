"""Atomic writes and content hashes for cached and output files.

Every file lumifolia writes goes to a temporary name in the same folder and is
renamed into place, so an interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it to ``path`` if the block succeeds.

    ``suffix`` defaults to the final suffix of ``path`` so that writers which pick a
    format from the extension (imageio, OpenCV, numpy) still see the right one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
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
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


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
    import zipfile

    path = Path(path)
    if not path.exists():
        return None
    try:
        return load_npz(path)
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        logging.getLogger("lumifolia.cache").warning(
            "%s: unreadable %s (%s): removed, recomputing", path, what, exc
        )
        try:
            path.unlink()
        except OSError:
            pass
        return None
