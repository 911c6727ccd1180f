"""Child program of the corpus tests: imports the CLI once, then runs each case in a fork.

Starting ``python -m lumifolia.cli`` costs seconds (every area's commands are imported), so
one process pays that once and forks a child per case: the child is the CLI process of that
case (its own stdout/stderr files, environment, folder, memory and time limits) and runs
``lumifolia.cli.main(argv)`` the way ``python -m lumifolia.cli`` does — an uncaught exception
prints its traceback and exits 1. The parent reports each child's exit code and peak resident
memory (``wait4``'s ru_maxrss) as one JSON line per case on stdout.

Protocol: one JSON object per line on stdin: {argv, env, cwd, stdout, stderr, timeout_s,
memory_bytes}; one JSON object per line on stdout: {rc, maxrss_kb, base_rss_kb}.
"""

from __future__ import annotations

import importlib
import json
import os
import resource
import signal
import sys
import traceback

WARM = [
    "cv2",
    "OpenEXR",
    "scipy.ndimage",
    "scipy.spatial",
    "PIL.Image",
    "trimesh",
    "pygltflib",
    "rasterio",
    "tomllib",
    "lumifolia.sky",
    "lumifolia.plants",
    "lumifolia.scene",
    "lumifolia.terrain",
    "lumifolia.transfer",
]


def _status_kb(field: str) -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


def _child(case: dict) -> None:
    try:
        for fd, name in ((1, case["stdout"]), (2, case["stderr"])):
            out = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(out, fd)
            os.close(out)
        os.chdir(case["cwd"])
        os.environ.update(case.get("env", {}))
        vm = _status_kb("VmSize") * 1024
        _, hard = resource.getrlimit(resource.RLIMIT_AS)
        resource.setrlimit(resource.RLIMIT_AS, (vm + int(case["memory_bytes"]), hard))
        signal.alarm(int(case["timeout_s"]))  # SIGALRM's default action ends a hung case
        from lumifolia import cli

        try:
            rc = cli.main(case["argv"])
        except SystemExit as exc:
            if isinstance(exc.code, str):
                print(exc.code, file=sys.stderr)
                rc = 1
            else:
                rc = int(exc.code or 0)
        except BaseException:  # noqa: BLE001 - what the interpreter would print
            traceback.print_exc()
            rc = 1
        sys.stdout.flush()
        sys.stderr.flush()
    except BaseException:  # noqa: BLE001
        traceback.print_exc()
        rc = 99
    os._exit(rc if isinstance(rc, int) else 1)


def main() -> int:
    from lumifolia import cli

    cli.build_parser()  # import every area's commands before forking
    # and what the loaders import lazily, so that each case does not pay for it again
    for name in WARM:
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - warming only: the case itself will report it
            pass
    for line in sys.stdin:
        case = json.loads(line)
        sys.stdout.flush()
        sys.stderr.flush()
        base = _status_kb("VmRSS")
        pid = os.fork()
        if pid == 0:
            _child(case)
        _, status, usage = os.wait4(pid, 0)
        rc = os.waitstatus_to_exitcode(status)
        print(json.dumps({"rc": rc, "maxrss_kb": usage.ru_maxrss, "base_rss_kb": base}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
