"""The ``local`` runner: every task in this process, in order (no Ray imported)."""

from __future__ import annotations

from collections.abc import Callable

from lumifolia.bake.engine.tasks import Outcome, Task, execute, task_failed


class LocalRunner:
    name = "local"
    workers = 1
    threads = None  # tasks use this process's cores (the stages' own thread pools)

    def share(self, obj):
        return obj

    def run(
        self, tasks: list[Task], on_done: Callable[[Outcome], None] | None = None
    ) -> dict[str, Outcome]:
        out: dict[str, Outcome] = {}
        for t in tasks:
            try:
                o = execute(t.key, t.fn, *t.args)
            except KeyboardInterrupt:
                raise
            except Exception as exc:
                raise task_failed(t.key, exc) from exc
            out[t.key] = o
            if on_done is not None:
                on_done(o)
        return out

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
