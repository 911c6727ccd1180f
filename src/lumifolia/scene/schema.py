"""Validation of scene files: types, unknown keys, and line numbers for every error.

tomllib gives no positions, so :class:`LineFinder` finds a key's line by scanning the
text for table headers (``[a.b]``, ``[[a.b]]``) and ``key =`` lines, inline tables included.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from lumifolia.errors import InputFileError

_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-\"'. ]+?)\s*=")


def _split_key(k: str) -> list[str]:
    return [p.strip().strip("\"'") for p in k.split(".")]


class LineFinder:
    """Maps a field path (tuple of keys and array indices) to a 1-based line of the TOML text."""

    def __init__(self, text: str):
        self.lines = text.splitlines()
        # entries: (path tuple, line number)
        self.entries: list[tuple[tuple, int]] = []
        table: tuple = ()
        counts: dict[tuple, int] = {}
        for i, line in enumerate(self.lines, start=1):
            m = _HEADER.match(line)
            if m:
                keys = tuple(_split_key(m.group(2)))
                if m.group(1) == "[[":
                    n = counts.get(keys, -1) + 1
                    counts[keys] = n
                    table = keys + (n,)
                else:
                    table = keys
                self.entries.append((table, i))
                continue
            k = _KEY.match(line)
            if k:
                path = table + tuple(_split_key(k.group(1)))
                self.entries.append((path, i))
                # keys of inline tables on the same line: name = { a = 1, b = 2 }
                rest = line[k.end() :]
                for sub in re.finditer(r"([A-Za-z0-9_\-]+)\s*=", rest):
                    self.entries.append((path + (sub.group(1),), i))

    def line_of(self, path: tuple) -> int | None:
        """Line of the longest known prefix of ``path`` (None if nothing matches)."""
        best, best_len = None, -1
        for p, line in self.entries:
            n = len(p)
            if n <= len(path) and tuple(path[:n]) == p and n > best_len:
                best, best_len = line, n
        return best


def fmt_path(path: tuple) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (("." if out else "") + str(p))
    return out


class Validator:
    """Type-checked access to a parsed scene file with errors naming field and line."""

    def __init__(self, path: Path, text: str):
        self.path = path
        self.finder = LineFinder(text)

    def error(self, fpath: tuple, problem: str) -> InputFileError:
        line = self.finder.line_of(fpath)
        where = f"line {line}: " if line else ""
        return InputFileError(self.path, f"{where}{fmt_path(fpath)}: {problem}")

    def check_keys(
        self, table: dict, fpath: tuple, allowed: set[str], required: set[str] = frozenset()
    ) -> None:
        for k in table:
            if k not in allowed:
                raise self.error(
                    fpath + (k,), f"unknown key (allowed: {', '.join(sorted(allowed))})"
                )
        for k in required:
            if k not in table:
                raise self.error(fpath, f"missing required key {k!r}")

    def get(
        self,
        table: dict,
        fpath: tuple,
        key: str,
        kind: Any,
        default: Any = ...,
        *,
        low: float | None = None,
        high: float | None = None,
        length: int | None = None,
    ) -> Any:
        """table[key] checked against ``kind`` (float accepts int; 'vec' = list of numbers)."""
        p = fpath + (key,)
        if key not in table:
            if default is ...:
                raise self.error(fpath, f"missing required key {key!r}")
            return default
        v = table[key]
        if kind is float:
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise self.error(p, f"expected a number, got {type(v).__name__} {v!r}")
            v = float(v)
            if v != v or v in (float("inf"), float("-inf")):
                raise self.error(p, "must be finite")
        elif kind is int:
            if isinstance(v, bool) or not isinstance(v, int):
                raise self.error(p, f"expected an integer, got {type(v).__name__} {v!r}")
        elif kind == "vec":
            if not isinstance(v, list) or not all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in v
            ):
                raise self.error(p, f"expected a list of numbers, got {v!r}")
            if length is not None and len(v) != length:
                raise self.error(p, f"expected {length} numbers, got {len(v)}")
            if not all(math.isfinite(x) for x in v):
                raise self.error(p, f"must be finite, got {v!r}")
            return [float(x) for x in v]
        elif kind is str:
            if not isinstance(v, str):
                raise self.error(p, f"expected a string, got {type(v).__name__} {v!r}")
        elif kind is dict:
            if not isinstance(v, dict):
                raise self.error(p, f"expected a table, got {type(v).__name__}")
        elif kind is list:
            if not isinstance(v, list):
                raise self.error(p, f"expected a list, got {type(v).__name__}")
        elif kind is bool:
            if not isinstance(v, bool):
                raise self.error(p, f"expected true/false, got {v!r}")
        if low is not None and v < low:
            raise self.error(p, f"must be ≥ {low}, got {v}")
        if high is not None and v > high:
            raise self.error(p, f"must be ≤ {high}, got {v}")
        return v

    def file(
        self, table: dict, fpath: tuple, key: str, base: Path, default: Any = ...
    ) -> Path | None:
        """A path relative to the scene file; it must exist."""
        v = self.get(table, fpath, key, str, default)
        if v is None or v is default:
            return v
        p = Path(v)
        if not p.is_absolute():
            p = (base / p).resolve()
        if not p.exists():
            raise self.error(fpath + (key,), f"file not found: {p}")
        return p
