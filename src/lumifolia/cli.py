"""The ``lumifolia`` command.

Each area registers its own subcommands from ``lumifolia.<area>.commands``
(a module with ``register(subparsers)``), so this file stays small. A handler
gets the parsed arguments and returns a JSON-able dict (printed as one JSON
object with ``--json``, or by the handler's ``format_text`` otherwise) or None.

User errors (LumifoliaError) print one line on stderr and exit with code 2, and so does every
failure of the environment (any OSError: read-only, full or missing folders, a path that is a
file; ``--cache-dir``, ``--out-dir`` and ``--out``'s folder are proven writable before the
command starts) and a bad option value (argparse errors are one line here too). With
``--json`` nothing but the one JSON object reaches stdout: file descriptor 1 points at stderr
while the command runs (C libraries print to it) and the JSON is written to the real stdout
afterwards.

Option types for other areas (refuse NaN/Inf, out-of-range and over-limit values, with the
option's name, before any work): :func:`finite_float`, :func:`float_in_range`,
:func:`int_in_range`, :func:`count`.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import json
import math
import os
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from lumifolia import limits
from lumifolia.errors import LumifoliaError, describe_os_error

# Areas whose ``commands`` module adds subcommands, in help order.
COMMAND_MODULES = [
    "lumifolia.sky.commands",
    "lumifolia.plants.commands",
    "lumifolia.transfer.commands",
    "lumifolia.render.commands",
    "lumifolia.bake.commands",
    "lumifolia.lod.commands",
    "lumifolia.scene.commands",
    "lumifolia.viewer.commands",
    "lumifolia.daylight.commands",
    "lumifolia.reference.commands",
]


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def set_handler(
    parser: argparse.ArgumentParser,
    handler: Callable[[argparse.Namespace], dict | None],
    format_text: Callable[[dict], str] | None = None,
) -> None:
    """Attach a handler; ``format_text`` renders its dict for humans (default: indented JSON)."""
    parser.set_defaults(_handler=handler, _format_text=format_text)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``lumifolia <command>: error: argument --x: why``.

    Subparsers inherit the class, so every area's options get this without doing anything.
    """

    def error(self, message: str) -> None:  # type: ignore[override]
        line = " ".join(f"{self.prog}: error: {message}".split())
        self.exit(2, line + " (see --help)\n")


def _number(text: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def finite_float(text: str) -> float:
    """argparse type: a finite float (NaN and ±Inf refused)."""
    return _number(text)


def _in_range(convert: Callable[[str], float], lo, hi, kind: str) -> Callable[[str], float]:
    """argparse type: ``convert(text)`` with lo ≤ value ≤ hi (either bound may be None)."""

    def parse(text: str):
        value = convert(text)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{text} is outside {_range_text(lo, hi)}")
        return value

    parse.__name__ = kind  # argparse names the type in its "invalid <kind> value" message
    return parse


def float_in_range(lo: float | None = None, hi: float | None = None) -> Callable[[str], float]:
    """argparse type: a finite float with lo ≤ value ≤ hi (either bound may be None)."""
    return _in_range(_number, lo, hi, "number")


def _range_text(lo: float | None, hi: float | None) -> str:
    if lo is not None and hi is not None:
        return f"{lo:g}–{hi:g}"
    return f"≥ {lo:g}" if lo is not None else f"≤ {hi:g}"


def _integer(text: str) -> int:
    value = _number(text)  # accepts "1e6" but refuses "nan", "inf", "2.5"
    if value != int(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number")
    return int(value)


def int_in_range(lo: int | None = None, hi: int | None = None) -> Callable[[str], int]:
    """argparse type: a whole number with lo ≤ value ≤ hi (either bound may be None)."""
    return _in_range(_integer, lo, hi, "integer")


def count(limit_name: str, lo: int = 1) -> Callable[[str], int]:
    """argparse type: a whole number ≥ ``lo`` and within the limit ``limit_name`` (limits.py).

    Over the limit is refused (never capped); the message names the environment variable
    that raises it.
    """
    if limit_name not in limits.limits():
        raise KeyError(f"no limit named {limit_name!r}")

    def parse(text: str) -> int:
        value = _integer(text)
        if value < lo:
            raise argparse.ArgumentTypeError(f"{text} is below the minimum of {lo}")
        try:
            limits.check_limit(limit_name, value)
        except LumifoliaError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return value

    parse.__name__ = "count"
    return parse


def _jsonable(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and (obj != obj or obj in (float("inf"), float("-inf"))):
        return None
    if hasattr(obj, "__fspath__"):
        return str(obj)
    return obj


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="lumifolia",
        description=(
            "Real-time vegetation rendering under real HDR skies with physically grounded light."
        ),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            # that area (or its package) has no commands yet
            if exc.name and (name == exc.name or name.startswith(exc.name + ".")):
                continue
            raise
        module.register(sub)
    return parser


def _usable_dir(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return path.is_dir() and os.access(path, os.W_OK)


def _cache_fallbacks() -> None:
    """Point library caches that live under HOME at a temporary folder when HOME is unusable.

    Nothing the CLI imports may need to write under HOME (issue 16: an unwritable HOME broke
    even ``plant list``). Two libraries do at import:
    - Numba (the transfer kernels use ``cache=True``) looks for a writable ``__pycache__``
      next to the source, then ``~/.cache``, and raises at import when neither works;
    - Dr.Jit (imported with Mitsuba by the reference area) prints a line on stderr and
      disables its kernel cache when ``~/.drjit`` is unusable.
    Both read their variable (NUMBA_CACHE_DIR, DRJIT_CACHE_DIR) when first imported.
    """
    fallback = Path(tempfile.gettempdir()) / f"lumifolia-{os.getuid()}"
    if not os.environ.get("NUMBA_CACHE_DIR"):
        source = Path(__file__).resolve().parent / "transfer"
        pycache = source / "__pycache__"
        in_tree = os.access(pycache if pycache.exists() else source, os.W_OK)
        user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        if not in_tree and not _usable_dir(user):
            os.environ["NUMBA_CACHE_DIR"] = str(fallback / "numba")
    if not os.environ.get("DRJIT_CACHE_DIR") and not _usable_dir(Path.home() / ".drjit"):
        os.environ["DRJIT_CACHE_DIR"] = str(fallback / "drjit")


def _flush_c_stdio() -> None:
    """Flush C stdio buffers (libraries' printf output) before fd 1 changes back."""
    import ctypes

    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


class _Captured(io.TextIOWrapper):
    """sys.stdout while a --json command runs: text is kept; file-descriptor users get stderr.

    (A StringIO has no ``buffer`` and its ``fileno()`` raises io.UnsupportedOperation, an
    OSError that the CLI would report as a user error.)
    """

    def __init__(self) -> None:
        super().__init__(io.BytesIO(), encoding="utf-8", errors="replace", write_through=True)

    def fileno(self) -> int:
        return 2

    def isatty(self) -> bool:
        return False

    def getvalue(self) -> str:
        self.flush()
        return self.buffer.getvalue().decode("utf-8", "replace")


@contextlib.contextmanager
def _stdout_to_stderr() -> Iterator[_Captured]:
    """While the block runs, C-level stdout (fd 1) goes to stderr and Python's is captured.

    The captured Python text is handed back: a handler that printed its own JSON answer and
    returned None gets it passed to stdout; anything else goes to stderr.
    """
    saved_py = sys.stdout
    with contextlib.suppress(Exception):
        saved_py.flush()
    try:
        saved_fd = os.dup(1)
        os.dup2(2, 1)
    except OSError:  # no fd 1 (embedded): Python-level redirect only
        saved_fd = None
    captured = _Captured()
    sys.stdout = captured
    try:
        yield captured
    finally:
        sys.stdout = saved_py
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        with contextlib.suppress(Exception):
            saved_py.flush()  # what stale references wrote goes to stderr, not the JSON
        _flush_c_stdio()
        if saved_fd is not None:
            os.dup2(saved_fd, 1)
            os.close(saved_fd)


def _one_line_warning(message, category, filename, lineno, line=None) -> str:  # noqa: ANN001
    return " ".join(f"lumifolia: warning: {message}".split()) + "\n"


# Options naming where a command writes: checked before the handler runs (so a read-only,
# full or file-blocked folder is refused before minutes of work, not after).
_WRITE_TARGETS = (
    ("cache_dir", "folder", "cache folder"),
    ("out_dir", "folder", "output folder"),
    ("out", "file", "output folder"),
)


def _preflight(args: argparse.Namespace) -> None:
    from lumifolia.cache import ensure_writable_dir

    for attr, kind, what in _WRITE_TARGETS:
        value = getattr(args, attr, None)
        if not isinstance(value, str | os.PathLike) or str(value) in ("", "-"):
            continue
        path = Path(value)
        ensure_writable_dir(path if kind == "folder" else path.parent, what)


def _error(text: str) -> int:
    print(" ".join(f"lumifolia: error: {text}".split()), file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    saved = warnings.formatwarning
    warnings.formatwarning = _one_line_warning  # a warning is one line, like an error
    try:
        return _main(argv)
    finally:
        warnings.formatwarning = saved  # callers in-process (tests) keep their own format


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    _cache_fallbacks()
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "_handler", None)
    if handler is None:
        parser.print_help()
        return 0 if not argv else 2
    as_json = bool(getattr(args, "json", False))
    captured = None
    try:
        with _stdout_to_stderr() if as_json else contextlib.nullcontext() as captured:
            _preflight(args)
            result = handler(args)
    except LumifoliaError as exc:
        _pass_on(captured, sys.stderr)
        return _error(str(exc))
    except OSError as exc:  # the environment: read-only, full, missing or wrong-kind paths
        _pass_on(captured, sys.stderr)
        return _error(describe_os_error(exc))
    except MemoryError:
        _pass_on(captured, sys.stderr)
        return _error(
            "out of memory (make the input smaller, or lower the LUMIFOLIA_MAX_* limits "
            "so that it is refused up front; docs/limits.md)"
        )
    except KeyboardInterrupt:
        _pass_on(captured, sys.stderr)
        print("lumifolia: interrupted (finished work is kept in the cache)", file=sys.stderr)
        return 130
    if as_json:
        # a handler that wrote its own JSON and returned None: that text is the answer
        _pass_on(captured, sys.stdout if result is None else sys.stderr)
    if result is not None:
        if as_json:
            sys.stdout.write(json.dumps(_jsonable(result)) + "\n")
            sys.stdout.flush()
        else:
            fmt = getattr(args, "_format_text", None)
            print(fmt(result) if fmt else json.dumps(_jsonable(result), indent=2))
    return 0


def _pass_on(captured: _Captured | None, stream: Any) -> None:
    if captured is not None and captured.getvalue():
        stream.write(captured.getvalue())
        stream.flush()


if __name__ == "__main__":
    sys.exit(main())
