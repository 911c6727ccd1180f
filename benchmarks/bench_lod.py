"""LOD and viewer benchmark: the `lumifolia bench` cases plus LOD selection/culling costs.

    python benchmarks/bench_lod.py [--frames N] [--width W --height H] [--no-prt] [--out FILE]

Prints a table and writes JSON (default benchmarks/results/bench_lod.json). Measured,
never asserted; the numbers in docs/benchmarks.md ("LOD and viewer") come from here.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from lumifolia.cache import atomic_write_bytes
from lumifolia.lod.cull import cull_spheres
from lumifolia.lod.select import LodSettings, draw_lists, projected_size_px, select_lod
from lumifolia.lod.transforms import look_at, perspective
from lumifolia.viewer.bench import run_bench
from lumifolia.viewer.commands import _bench_text


def cpu_costs(n: int = 100_000, reps: int = 20) -> dict:
    """Per-frame CPU cost of culling + LOD selection + draw lists for n instances."""
    rng = np.random.default_rng(0)
    c = np.stack([rng.uniform(-300, 300, n), rng.uniform(0, 10, n), rng.uniform(-300, 300, n)], 1)
    r = rng.uniform(0.5, 8, n)
    clip = perspective(55, 1280 / 976, 0.1, 5000) @ look_at(
        np.array([0, 2, 0]), np.array([0, 2, -1])
    )
    t = time.perf_counter()
    for _ in range(reps):
        vis = cull_spheres(clip, c, r)
    cull_ms = (time.perf_counter() - t) / reps * 1000
    t = time.perf_counter()
    for _ in range(reps):
        ch = select_lod(projected_size_px(c, r, np.array([0, 2, 0]), 55, 976), LodSettings())
        draw_lists(ch, 3, vis)
    sel_ms = (time.perf_counter() - t) / reps * 1000
    return {"instances": n, "cull_ms": cull_ms, "select_and_lists_ms": sel_ms}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=976)
    ap.add_argument("--cases", default="1,100,100k")
    ap.add_argument("--no-prt", action="store_true")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "bench_lod.json"))
    a = ap.parse_args()
    cpu = cpu_costs()
    print(
        f"cull {cpu['cull_ms']:.1f} ms, select+lists {cpu['select_and_lists_ms']:.1f} ms "
        f"for {cpu['instances']} instances"
    )
    r = run_bench(a.width, a.height, a.frames, cases=a.cases.split(","), prt=not a.no_prt)
    r["cpu"] = cpu
    r["date"] = time.strftime("%Y-%m-%d")
    print(_bench_text(r))
    atomic_write_bytes(a.out, json.dumps(r, indent=2, default=float).encode())


if __name__ == "__main__":
    main()
