"""Failures of the environment through the real CLI (issue 16): a read-only file system
(EROFS) and a full one (ENOSPC) under the cache and output folders.

Made real with a private mount namespace (``unshare -m``: a read-only bind mount, a tiny
tmpfs filled up), so the OS itself refuses the writes. Where namespaces are not allowed
(no root), the read-only cases fall back to a folder without write permission and the
full-disk cases cannot be made; they are skipped with that reason.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _namespaces_work(tmp: Path) -> bool:
    if shutil.which("unshare") is None:
        return False
    d = tmp / "probe"
    d.mkdir()
    r = subprocess.run(
        ["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o size=64k tmpfs {shlex.quote(str(d))}"],
        capture_output=True,
    )
    return r.returncode == 0


def _run(tmp: Path, fault: str, folder: Path, argv: list[str]) -> dict:
    """Run `lumifolia argv` with ``folder`` read-only ("ro") or full ("full")."""
    folder.mkdir(parents=True, exist_ok=True)
    q = shlex.quote(str(folder))
    out, err, ls = tmp / "out.txt", tmp / "err.txt", tmp / "ls.txt"
    cli = " ".join(shlex.quote(a) for a in [sys.executable, "-m", "lumifolia.cli", *argv])
    run = f"{cli} >{shlex.quote(str(out))} 2>{shlex.quote(str(err))}; echo $? >{tmp}/rc.txt"
    listing = f"ls -A {q} | grep -v '^fill$' >{shlex.quote(str(ls))}; true"
    env = dict(os.environ, HOME=str(tmp / "home"), LUMIFOLIA_CACHE=str(tmp / "cache"))
    if _namespaces_work(tmp) if not hasattr(_run, "ns") else _run.ns:
        _run.ns = True
        setup = {
            "ro": f"mount --bind {q} {q} && mount -o remount,ro,bind {q} {q}",
            "full": f"mount -t tmpfs -o size=256k tmpfs {q} && "
            f"{{ head -c 1M /dev/zero >{q}/fill || true; }}",
        }[fault]
        script = f"set -e; {setup}; set +e; {run}; {listing}"
        subprocess.run(["unshare", "-m", "sh", "-c", script], env=env, timeout=300, check=True)
    else:
        _run.ns = False
        if fault == "full":
            # CI runs as root, where unshare works: there this case must run, never skip
            assert not os.environ.get("CI"), "CI has no mount namespace (unshare -m) for this"
            pytest.skip("a full file system needs a mount namespace (unshare -m, root)")
        folder.chmod(0o555)
        try:
            subprocess.run(["sh", "-c", f"{run}; {listing}"], env=env, timeout=300, check=True)
        finally:
            folder.chmod(0o755)
    return {
        "rc": int((tmp / "rc.txt").read_text()),
        "stdout": out.read_text(),
        "stderr": err.read_text(),
        "left": ls.read_text().split(),
    }


CASES = [
    (
        "ro",
        "cache",
        ["prt", "grass", "--samples", "64", "--order", "3", "--no-progress", "--cache-dir"],
        "EROFS",
    ),
    (
        "full",
        "cache",
        ["prt", "grass", "--samples", "64", "--order", "3", "--no-progress", "--cache-dir"],
        "ENOSPC",
    ),
    ("ro", "out", ["sky", "make", "--sun-elevation", "30", "--width", "64", "--out"], "EROFS"),
    ("full", "out", ["sky", "make", "--sun-elevation", "30", "--width", "256", "--out"], "ENOSPC"),
]


@pytest.mark.parametrize("fault, kind, argv, code", CASES, ids=[f"{c[1]} {c[0]}" for c in CASES])
def test_unwritable_folders_are_one_line_user_errors(tmp_path, fault, kind, argv, code):
    folder = tmp_path / kind
    target = folder if kind == "cache" else folder / "sky.exr"
    r = _run(tmp_path, fault, folder, [*argv, str(target)])
    lines = [line for line in r["stderr"].splitlines() if line.strip()]
    assert "Traceback" not in r["stderr"], r["stderr"]
    assert r["rc"] == 2, r
    assert len(lines) == 1 and str(folder) in lines[0], r["stderr"]
    if getattr(_run, "ns", False):
        assert code in lines[0], lines[0]
    assert r["left"] == [], f"left behind in {folder}: {r['left']}"
