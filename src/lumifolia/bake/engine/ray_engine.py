"""The ``ray`` runner: every task a ``ray.remote`` task (Ray, an existing engine: no scheduler
of our own). ``address`` joins a running cluster (``ray start --head`` elsewhere); without it
a local cluster of ``workers`` CPUs is started and shut down again after the bake.

Each task takes one CPU. Large inputs every task shares (the scene without its instances,
the crown proxies, the merged clustering) go into Ray's object store once (``share``); a
task's own inputs (its tile's transforms) and its result travel with it. Results are also in
the shared cache (the task functions write them), so on a cluster the cache folder must be
shared (NFS or similar) — or each node resumes only from what it wrote itself.
"""

from __future__ import annotations

import os
from collections.abc import Callable

from lumifolia.bake.engine.tasks import Outcome, Task, execute, task_failed
from lumifolia.errors import LumifoliaError

# a local cluster's object store: the bake moves tiles of a few MB, not GBs (Ray's default is
# 30 % of memory, too greedy on a shared machine)
OBJECT_STORE_BYTES = 512 * 2**20
# A worker process is replaced after this many tasks (Ray's max_calls): on meadow_1m a
# worker's anonymous memory grew by ~40 MB a 10k-receiver tile task (allocator and library
# caches: gc.collect() does not return it), so a long bake's workers would grow without
# bound. A new worker costs a few seconds of imports against ~8 CPU s a tile task.
MAX_CALLS = 10
WINDOW_PER_CPU = 4  # tasks submitted ahead per cluster CPU
CANCEL_SETTLE_S = 30.0  # seconds an interrupted bake waits for its cancelled tasks to end


def _import_ray():
    from lumifolia.optional import require

    return require("ray", "ray", "the ray bake engine (or use --engine local)")


def _reachable(address: str, timeout: float = 5.0) -> None:
    """Refuse an unreachable ``host:port`` at once: Ray itself retries for minutes."""
    import socket

    host, sep, port = address.rpartition(":")
    if not sep or "://" in address or not port.isdigit():
        return  # "auto", ray:// client addresses: Ray resolves them
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as exc:
        raise LumifoliaError(
            f"cannot reach the Ray cluster at {address}: {exc.strerror or exc} "
            "(is `ray start --head` running there?)"
        ) from None


class RayRunner:
    name = "ray"
    threads = 1  # one CPU per task: Ray schedules the cores, not the stages' thread pools

    def __init__(self, address: str | None = None, workers: int | None = None):
        ray = self._ray = _import_ray()
        self._owns = False
        if not ray.is_initialized():
            kwargs = {"include_dashboard": False, "logging_level": "WARNING"}
            if address is not None:
                if workers is not None:
                    raise LumifoliaError("--workers is for a local Ray cluster, not --address")
                _reachable(address)
                try:
                    ray.init(address=address, **kwargs)
                except (ConnectionError, RuntimeError, ValueError) as exc:
                    raise LumifoliaError(
                        f"cannot join the Ray cluster at {address}: {exc}"
                    ) from None
            else:
                n = workers or os.cpu_count() or 1
                ray.init(num_cpus=n, object_store_memory=OBJECT_STORE_BYTES, **kwargs)
            self._owns = True
        self.workers = int(ray.cluster_resources().get("CPU", 1))
        self._remote = ray.remote(num_cpus=1, max_retries=0, max_calls=MAX_CALLS)(execute)

    def share(self, obj):
        return self._ray.put(obj)

    def run(
        self, tasks: list[Task], on_done: Callable[[Outcome], None] | None = None
    ) -> dict[str, Outcome]:
        ray = self._ray
        # Submitted in a window, not all at once: Ray copies a task's arguments into the
        # object store when it is submitted, so submitting every tile at once held all tiles'
        # member transforms twice in the driver (~144 B an instance per tiled part,
        # docs/scaling.md). A window of a few tasks per CPU keeps every worker busy.
        window = max(WINDOW_PER_CPU * self.workers, 2)
        pending: dict = {}
        nxt = 0

        def submit() -> None:
            nonlocal nxt
            while nxt < len(tasks) and len(pending) < window:
                t = tasks[nxt]
                pending[self._remote.remote(t.key, t.fn, *t.args)] = t.key
                nxt += 1

        out: dict[str, Outcome] = {}
        try:
            submit()
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    key = pending.pop(ref)
                    try:
                        o = ray.get(ref)
                    except ray.exceptions.RayTaskError as exc:
                        raise task_failed(key, exc.cause or exc) from None
                    except ray.exceptions.RayError as exc:  # a worker died, a node was lost
                        raise task_failed(key, exc) from None
                    out[key] = o
                    if on_done is not None:
                        on_done(o)
                submit()
        except BaseException:
            # interrupted or a task failed: stop the rest (what finished is in the cache)
            for ref in pending:
                ray.cancel(ref)
            # wait until the cancelled tasks have settled: Ray delivers a cancel to a running
            # task as a KeyboardInterrupt in its worker, and one that arrives after the task
            # finished hits the next task that worker runs (a bake started right after this
            # one failed that way once in 7 runs of tests/bake/test_engine.py)
            if pending:
                ray.wait(list(pending), num_returns=len(pending), timeout=CANCEL_SETTLE_S)
            raise
        return {t.key: out[t.key] for t in tasks}

    def close(self) -> None:
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns = False

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
