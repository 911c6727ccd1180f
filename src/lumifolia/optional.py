"""The one import-or-raise helper for truly optional dependencies.

Only third-party packages that an *extra* installs (Ray for distributed bakes) go through
here; the project's own modules and its required dependencies are imported plainly, so a
broken install fails loudly instead of silently switching features off.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

from lumifolia.errors import LumifoliaError


class MissingDependency(LumifoliaError):
    """An optional package needed for the requested feature is not installed."""


def require(module: str, extra: str, purpose: str) -> ModuleType:
    """Import ``module`` or raise MissingDependency saying what it is for and how to install it.

    ``extra``: the pyproject extra that installs it (``pip install 'lumifolia[<extra>]'``).
    Only a missing ``module`` itself (or its parent package) is turned into the message; an
    ImportError raised *inside* an installed package is a real bug and propagates.
    """
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        top = module.split(".")[0]
        if exc.name not in (module, top) and not module.startswith(f"{exc.name}."):
            raise
        raise MissingDependency(
            f"{purpose} needs the optional package {top!r}, which is not installed "
            f"(install it with: pip install 'lumifolia[{extra}]')"
        ) from None


def available(module: str) -> bool:
    """Whether ``module`` can be imported (for help texts; use :func:`require` to use it)."""
    return importlib.util.find_spec(module.split(".")[0]) is not None
