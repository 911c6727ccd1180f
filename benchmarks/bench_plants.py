"""Benchmark: procedural species, importers, simplification, normal maps, tangents, export.

    python benchmarks/bench_plants.py [--repeats 3] [--only bark|info|all]

Prints Markdown tables (median of the repeats, wall-clock seconds) for the "Plants"
section of docs/benchmarks.md. Measures, asserts nothing.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from lumifolia.plants import (
    build_species,
    compute_tangents,
    leaf_area,
    load_plant,
    normal_map_from_color,
    simplify,
)
from lumifolia.plants.export import export_gltf
from lumifolia.plants.procedural.species import build_builtin  # uncached, unlike build_species
from lumifolia.plants.simplify import texture_space_error

DATA = (Path(__file__).resolve().parents[1] / ".." / "shared" / "data").resolve()
SPECIES = ["broadleaf", "conifer", "shrub", "grass"]
FILES = ["quaternius_birch_1", "quaternius_tree_3", "quaternius_pine_1", "euro_beech"]


def timed(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def bark_table(r: int) -> None:
    """Quadric (fast-simplification, seams kept) against vertex clustering, side by side."""
    import sys

    mod = sys.modules["lumifolia.plants.simplify"]
    print(
        "| bark part | level | target | quadric: triangles / s / median tex err / off-texture "
        "| clustering: triangles / s / median tex err / off-texture |"
    )
    print("|---|---|---|---|---|")
    for name in ["quaternius_tree_3", "quaternius_birch_1", "euro_beech"]:
        m = load_plant(name, data_root=DATA)
        p = [q for q in m.parts if q.material.kind == "bark"][0]
        ext = float(np.ptp(p.positions, axis=0).max())
        for level in (1, 2, 3):
            cells = []
            for way in ("quadric", "cluster"):
                orig = mod.quadric_decimate
                if way == "cluster":
                    mod.quadric_decimate = lambda *a: None
                try:
                    t, s = timed(lambda p=p, lv=level: mod.cluster_decimate(p, 0.5**lv), r)
                finally:
                    mod.quadric_decimate = orig
                e = texture_space_error(p, s, max_samples=3000) / ext
                fin = e[np.isfinite(e)]
                cells.append(
                    f"{s.n_triangles} / {t:.3f} / {np.median(fin) * 100:.2f} % / "
                    f"{np.mean(~np.isfinite(e)) * 100:.1f} %"
                )
            print(
                f"| {name} {p.material.name} ({p.n_triangles}) | {level} | "
                f"{int(p.n_triangles * 0.5**level)} | {cells[0]} | {cells[1]} |"
            )


def info_table(r: int) -> None:
    """`plant info`'s new work: opaque_fraction (rasterised) and the glTF reader."""
    from lumifolia.plants.commands import model_info

    print("| model | load s | plant info s (opaque_fraction rasterised) | leaf opaque_fraction |")
    print("|---|---|---|---|")
    model_info(load_plant("grass"))  # JIT the rasteriser once
    for name in FILES:
        t, m = timed(lambda n=name: load_plant(n, data_root=DATA), r)
        ti, d = timed(lambda m=m: model_info(m), r)
        leaf = [x for x in d["materials"] if x["kind"] == "leaf"][0]
        print(f"| {name} | {t:.2f} | {ti:.3f} | {leaf['opaque_fraction']:.4f} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", choices=["bark", "info", "all"], default="all")
    args = ap.parse_args()
    r = args.repeats
    warnings.simplefilter("ignore")
    if args.only in ("bark", "all"):
        bark_table(r)
    if args.only in ("info", "all"):
        info_table(r)
    if args.only != "all":
        return
    build_species("grass")  # warm imports and texture caches
    load_plant(DATA / "plants/quaternius/OBJ/Pine_1.obj")

    print(
        "| species | triangles (bark + leaves) | leaf area m² (quads / opaque) | build s | "
        "export .glb s |"
    )
    print("|---|---|---|---|---|")
    models = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in SPECIES:
            t, m = timed(lambda n=name: build_builtin(n, seed=1), r)
            models[name] = m
            te, _ = timed(lambda m=m: export_gltf(m, Path(tmp) / "x.glb"), 1)
            split = " + ".join(str(p.n_triangles) for p in m.parts)
            print(
                f"| {name} | {m.n_triangles} ({split}) | {leaf_area(m):.1f} / "
                f"{leaf_area(m, opaque=True):.1f} | {t:.2f} | {te:.2f} |"
            )

    print("\n| file | triangles | load s |")
    print("|---|---|---|")
    for name in FILES:
        t, m = timed(lambda n=name: load_plant(n, data_root=DATA), r)
        models[name] = m
        print(f"| {name} | {m.n_triangles} | {t:.2f} |")

    print(
        "\n| model | level: triangles (leaf area kept: geometric / opaque) | "
        "simplify s (level 1..3) |"
    )
    print("|---|---|---|")
    for name in ["broadleaf", "conifer", "shrub", "grass", "quaternius_tree_3", "euro_beech"]:
        m = models[name]
        a0, o0 = leaf_area(m), leaf_area(m, opaque=True)
        cells, times = [f"0: {m.n_triangles}"], []
        for level in (1, 2, 3):
            t, s = timed(lambda lv=level, m=m: simplify(m, lv), 1)
            times.append(f"{t:.2f}")
            cells.append(
                f"{level}: {s.n_triangles} ({leaf_area(s) / a0:.4f} / "
                f"{leaf_area(s, opaque=True) / o0:.3f})"
            )
        print(f"| {name} | {', '.join(cells)} | {' / '.join(times)} |")

    rng = np.random.default_rng(0)
    img = rng.uniform(0, 1, (512, 512, 4)).astype(np.float32)
    t, _ = timed(lambda: normal_map_from_color(img, 4.0), r)
    print(f"\nnormal_map_from_color 512²: {t * 1e3:.1f} ms")
    p = [q for q in models["broadleaf"].parts if q.material.kind == "leaf"][0]
    t, _ = timed(lambda: compute_tangents(p.positions, p.normals, p.uvs, p.faces), r)
    print(
        f"compute_tangents: {p.n_triangles} triangles in {t:.3f} s "
        f"({p.n_triangles / t / 1e6:.2f} M triangles/s)"
    )


if __name__ == "__main__":
    main()
