"""The bake's task engine: one list of tasks, two runners.

``local`` runs the tasks in this process, in order (the default; it imports no Ray);
``ray`` runs each task as a ``ray.remote`` task on a Ray cluster (``address`` to join a
running one, else a local one of ``workers`` CPUs). The tasks are the same functions with
the same inputs under both, so the results are too (docs/bake.md, "Engines").
"""

from __future__ import annotations

from lumifolia.bake.engine.local import LocalRunner
from lumifolia.bake.engine.tasks import Outcome, Task
from lumifolia.errors import LumifoliaError

ENGINES = ("local", "ray")


def make_runner(engine: str = "local", address: str | None = None, workers: int | None = None):
    """A runner for ``engine``; close it (``with`` or ``.close()``) when the bake is done."""
    if engine == "local":
        if address is not None:
            raise LumifoliaError("--address needs --engine ray (the local engine runs here)")
        return LocalRunner()
    if engine == "ray":
        from lumifolia.bake.engine.ray_engine import RayRunner

        return RayRunner(address=address, workers=workers)
    raise LumifoliaError(f"unknown bake engine {engine!r} (one of: {', '.join(ENGINES)})")


__all__ = ["ENGINES", "LocalRunner", "Outcome", "Task", "make_runner"]
