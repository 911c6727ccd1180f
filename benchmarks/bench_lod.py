"""LOD and viewer benchmark: the `lumifolia bench` cases plus LOD selection/culling costs.

    python benchmarks/bench_lod.py [--frames N] [--width W --height H] [--no-prt] [--out FILE]
    python benchmarks/bench_lod.py --check [--plants a,b] [--skies DIR_OR_FILES] [--size 64]

``--check``: the ``lumifolia lod check`` table (every level against level 0) for the plants
(default: the shipped species and the real models in ../shared/data) under the skies (default
the four shipped ones in ../shared/data/skies), one row per plant × sky × level; JSON to
benchmarks/results/lod_check.json. Run it nice'd: ~1–3 min per plant and sky on 2 cores.

Prints a table and writes JSON (default benchmarks/results/bench_lod.json). Measured,
never asserted; the numbers in docs/benchmarks.md ("LOD and viewer") come from here.
"""

from __future__ import annotations

import argparse
import json
import os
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


CHECK_PLANTS = ",".join(
    ["shrub", "conifer", "broadleaf", "grass"]
    + ["quaternius_birch_1", "quaternius_tree_3", "quaternius_pine_1", "euro_beech"]
)
SKIES = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "skies"


def check_table(plants: list[str], skies: list[Path], size: int, out: str) -> dict:
    """lod check per plant × sky (draft bake, cached); the table goes to stdout as it runs."""
    import sys

    from lumifolia.lod.check import lod_check

    rows = []
    print("| plant | sky | level | triangles | luminance | coverage | FLIP |")
    print("|---|---|---|---|---|---|---|")
    for plant in plants:
        for sky in skies:
            t = time.perf_counter()
            r = lod_check(plant, sky, size=size, quality="draft")
            print(f"{plant} / {sky.name}: {time.perf_counter() - t:.0f} s", file=sys.stderr)
            for lv in r["levels"][1:]:
                row = {"plant": plant, "sky": sky.name, **lv}
                rows.append(row)
                print(
                    f"| {plant} | {sky.name.split('_')[0]} | {lv['level']} | {lv['triangles']:,} "
                    f"| {lv['luminance_ratio']:.3f} | {lv['coverage_ratio']:.3f} "
                    f"| {lv['flip']:.3f} |",
                    flush=True,
                )
            res = {
                "size": size,
                "rows": rows,
                "load": os.getloadavg(),
                "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            }
            atomic_write_bytes(out, json.dumps(res, indent=1).encode())
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--check", action="store_true", help="the lod check table instead")
    ap.add_argument("--plants", default=CHECK_PLANTS)
    ap.add_argument("--skies", default=str(SKIES), help="a folder of .hdr skies or files, a,b")
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=976)
    ap.add_argument("--cases", default="1,100,100k")
    ap.add_argument("--no-prt", action="store_true")
    ap.add_argument(
        "--out",
        help="JSON result file (default benchmarks/results/bench_lod.json, "
        "with --check lod_check.json)",
    )
    a = ap.parse_args()
    if a.check:
        sk = Path(a.skies)
        skies = sorted(sk.glob("*.hdr")) if sk.is_dir() else [Path(x) for x in a.skies.split(",")]
        out = a.out or str(Path(__file__).parent / "results" / "lod_check.json")
        check_table(a.plants.split(","), skies, a.size, out)
        return
    cpu = cpu_costs()
    print(
        f"cull {cpu['cull_ms']:.1f} ms, select+lists {cpu['select_and_lists_ms']:.1f} ms "
        f"for {cpu['instances']} instances"
    )
    r = run_bench(a.width, a.height, a.frames, cases=a.cases.split(","), prt=not a.no_prt)
    r["cpu"] = cpu
    r["date"] = time.strftime("%Y-%m-%d")
    print(_bench_text(r))
    out = a.out or str(Path(__file__).parent / "results" / "bench_lod.json")
    atomic_write_bytes(out, json.dumps(r, indent=2, default=float).encode())


if __name__ == "__main__":
    main()
