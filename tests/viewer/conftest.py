"""An X display for the window tests: the existing DISPLAY, or an Xvfb we start (CI has xvfb)."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def x_display():
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    exe = shutil.which("Xvfb")
    assert exe, "Xvfb is required for the viewer tests (scripts/install.sh installs xvfb)"
    num = next(n for n in range(99, 200) if not Path(f"/tmp/.X{n}-lock").exists())
    proc = subprocess.Popen(
        [exe, f":{num}", "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    sock = Path(f"/tmp/.X11-unix/X{num}")
    for _ in range(100):
        if sock.exists():
            break
        assert proc.poll() is None, "Xvfb exited at start"
        time.sleep(0.05)
    os.environ["DISPLAY"] = f":{num}"
    try:
        yield f":{num}"
    finally:
        del os.environ["DISPLAY"]
        proc.terminate()
        proc.wait(timeout=10)
