"""Peak memory and time of loading big skies (issue 16): measured, never asserted.

    python benchmarks/bench_sky_memory.py [--width 8000] [--json]

Writes a run-length-encoded Radiance sky of the given width (2:1, a smooth gradient and a
small sun: a file of a few MB that decodes to width²/2 pixels) into a temporary folder and
reports, each in a fresh process, the peak resident memory over the interpreter with the
libraries imported (VmHWM, reset through /proc/self/clear_refs) per pixel and the seconds
for: ``load_hdr`` (decode), ``sh.project_equirect`` (order 5) and ``load_skylight`` (load +
sun + SH). Also the time to refuse a 32000×16000 header. docs/limits.md has the numbers.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = """
import resource, sys, time
import cv2, OpenEXR, scipy.ndimage, numpy as np
from lumifolia import sh
from lumifolia.sky import load_hdr, load_skylight
def status(field):
    for line in open("/proc/self/status"):
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
def start():  # reset the peak (VmHWM) to the current resident size: imports do not count
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")
    return status("VmRSS"), time.perf_counter()
path, what, pixels = sys.argv[1], sys.argv[2], int(sys.argv[3])
base, t = start()
if what == "load_hdr":
    load_hdr(path)
elif what == "project_equirect":
    img = load_hdr(path); base, t = start(); sh.project_equirect(img, 5)
else:
    load_skylight(path)
print(time.perf_counter() - t, (status("VmHWM") - base) / pixels)
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=8000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    import cv2
    import numpy as np

    w, h = args.width, args.width // 2
    out: dict = {"width": w, "height": h}
    with tempfile.TemporaryDirectory() as d:
        sky = Path(d) / "big.hdr"
        img = (
            np.ones((h, w, 3), np.float32)
            * np.linspace(0.2, 1.0, h, dtype=np.float32)[:, None, None]
        )
        img[h // 40 : h // 40 + 10, w // 2 : w // 2 + 10] = 5e4
        cv2.imwrite(str(sky), img)
        del img
        out["file_mb"] = sky.stat().st_size / 1e6
        for what in ("load_hdr", "project_equirect", "load_skylight"):
            r = subprocess.run(
                [sys.executable, "-c", CHILD, str(sky), what, str(w * h)],
                capture_output=True,
                text=True,
                check=True,
            )
            seconds, per_px = map(float, r.stdout.split())
            out[what] = {"seconds": seconds, "peak_bytes_per_pixel": per_px}
        huge = Path(d) / "huge.hdr"
        huge.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 16000 +X 32000\n" + b"\0" * 64)
        code = "import sys, time; from lumifolia.sky import load_hdr\nt=time.perf_counter()\n"
        code += "try:\n    load_hdr(sys.argv[1])\n"
        code += "except Exception:\n    print(time.perf_counter() - t)"
        r = subprocess.run([sys.executable, "-c", code, str(huge)], capture_output=True, text=True)
        out["refuse_32000x16000_seconds"] = float(r.stdout)
    out["loadavg"] = Path("/proc/loadavg").read_text().split()[:3]
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
