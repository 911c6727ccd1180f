"""The ``lumifolia`` command.

Each area registers its own subcommands from ``lumifolia.<area>.commands``
(a module with ``register(subparsers)``), so this file stays small. A handler
gets the parsed arguments and returns a JSON-able dict (printed as one JSON
object with ``--json``, or by the handler's ``format_text`` otherwise) or None.

User errors (LumifoliaError) print one line on stderr and exit with code 2.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Callable, Sequence
from typing import Any

from lumifolia.errors import LumifoliaError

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
    parser = argparse.ArgumentParser(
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


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "_handler", None)
    if handler is None:
        parser.print_help()
        return 0 if not argv else 2
    try:
        result = handler(args)
    except LumifoliaError as exc:
        print(f"lumifolia: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lumifolia: interrupted (finished work is kept in the cache)", file=sys.stderr)
        return 130
    if result is not None:
        if getattr(args, "json", False):
            sys.stdout.write(json.dumps(_jsonable(result)) + "\n")
        else:
            fmt = getattr(args, "_format_text", None)
            print(fmt(result) if fmt else json.dumps(_jsonable(result), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
