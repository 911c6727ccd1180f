"""Reference path tracer: seconds per sample per pixel (Mitsuba 3, llvm_ad_rgb).

    python benchmarks/bench_reference.py [SCENE ...] [--width 320 --height 240 --spp 32]
    python benchmarks/bench_reference.py --compare [SCENE] [--spp 64]
    python benchmarks/bench_reference.py --frame-cost [SCENE ...] [--width 320 --height 240]
    python benchmarks/bench_reference.py --sun-split SCENE --out-dir DIR

SCENE: a comparison scene name (backlit-shrub, front-tree, stand, tiny), a scene file, or
"default" (the default meadow). Prints one JSON line per scene; the numbers go into
docs/benchmarks.md ("Reference") by hand. Measured, not asserted.

--compare: ``lumifolia compare`` end to end from a cold cache (a fresh temporary folder):
wall seconds of the bake (per part), the reference, our two renders and the total, with the
load average before and after (the machine is shared: wall time depends on the load).

--frame-cost (issue 13 goal: full ≤ 1.5 × baseline): the scene baked (draft, cached) with
its crown volumes, then frames of baseline, the paper's full model (glossy_indirect and
crown_volume off), + glossy, + glossy + volume, interleaved round by round so the load hits
all alike; median ms per frame (render + read back) and the ratios to baseline.

--sun-split: where the leaves' excess comes from. Our full frame (glossy + volume, level 0)
with and without the sun's direct light (the same bake, the sun's irradiance zeroed for the
frame only), each over the reference's leaf luminance, all leaves and the darker half; DIR is
a ``lumifolia compare SCENE --set lod=null`` output folder (its reference.exr, regions.png).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np


def bench(name: str, width: int, height: int, spp: int, spp_per_pass: int) -> dict:
    import mitsuba as mi

    from lumifolia.reference.commands import load_compare_scene
    from lumifolia.reference.mitsuba_export import export_scene
    from lumifolia.reference.regions import region_mask
    from lumifolia.reference.variant import ensure_variant

    variant = ensure_variant()
    t = time.perf_counter()
    scene = load_compare_scene(None if name == "default" else name)
    t_scene = time.perf_counter() - t
    t = time.perf_counter()
    mscene = mi.load_dict(export_scene(scene, None, width, height, spp_per_pass))
    t_export = time.perf_counter() - t
    t = time.perf_counter()
    np.array(mi.render(mscene, spp=spp_per_pass, seed=0))
    t_first = time.perf_counter() - t  # includes the JIT compile
    passes = max(1, spp // spp_per_pass)
    t = time.perf_counter()
    for k in range(passes):
        np.array(mi.render(mscene, spp=spp_per_pass, seed=k + 1))
    t_steady = time.perf_counter() - t
    t = time.perf_counter()
    region_mask(mscene)
    t_mask = time.perf_counter() - t
    tris = sum(p.model.n_triangles * p.count for p in scene.species)
    return {
        "scene": scene.name,
        "variant": variant,
        "width": width,
        "height": height,
        "instances": scene.n_instances,
        "triangles_instanced": int(tris),
        "seconds_scene": round(t_scene, 2),
        "seconds_export_load": round(t_export, 2),
        "seconds_first_pass_with_jit": round(t_first, 2),
        "seconds_per_spp": round(t_steady / (passes * spp_per_pass), 4),
        "mrays_per_s_camera": round(width * height * passes * spp_per_pass / t_steady / 1e6, 3),
        "seconds_region_mask": round(t_mask, 2),
        "machine": platform.processor() or platform.machine(),
    }


def bench_compare(name: str, width: int, height: int, spp: int, quality: str) -> dict:
    """``lumifolia compare`` from a cold cache, timed by phase."""
    import os
    import tempfile
    from pathlib import Path

    from lumifolia.baked import BakeSettings
    from lumifolia.reference.commands import load_compare_scene
    from lumifolia.reference.compare import compare

    load_before = os.getloadavg()
    t0 = time.perf_counter()
    c0 = time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["LUMIFOLIA_CACHE"] = str(Path(tmp) / "cache")
        scene = load_compare_scene(None if name == "default" else name)
        t_scene = time.perf_counter() - t0
        r = compare(
            scene,
            None,
            width,
            height,
            spp,
            Path(tmp) / "out",
            progress=False,
            bake_settings=BakeSettings.draft() if quality == "draft" else BakeSettings(),
        )
    return {
        "scene": r["scene"],
        "width": width,
        "height": height,
        "spp": spp,
        "quality": quality,
        "seconds_load_scene": round(t_scene, 1),
        "seconds": {k: round(v, 1) for k, v in r["seconds"].items()},
        "seconds_wall_total": round(time.perf_counter() - t0, 1),
        "cpu_seconds_process": round(time.process_time() - c0, 1),
        "loadavg_before": load_before,
        "loadavg_after": os.getloadavg(),
        "level_source": r["level_source"],
        "levels": r["levels"],
    }


FRAME_VARIANTS = {
    "baseline": {"mode": "baseline"},
    "full_paper": {"mode": "full", "glossy_indirect": False, "crown_volume": False},
    "full_glossy": {"mode": "full", "glossy_indirect": True, "crown_volume": False},
    "full_glossy_volume": {"mode": "full", "glossy_indirect": True, "crown_volume": True},
}


def bench_frame_cost(
    name: str, width: int, height: int, rounds: int = 7, max_instances: int = 0
) -> dict:
    from lumifolia.bake import bake
    from lumifolia.bake.volume_part import add_volumes
    from lumifolia.baked import BakeSettings
    from lumifolia.reference.commands import load_compare_scene
    from lumifolia.reference.mitsuba_export import resolve_camera
    from lumifolia.render import RenderSettings
    from lumifolia.render.frame import FrameRenderer

    scene = load_compare_scene(None if name == "default" else name)
    cam = resolve_camera(scene, None)
    if max_instances:  # compare's cut (reference/subset.py): its bake is then in the cache
        from lumifolia.reference.subset import visible_nearest

        scene = visible_nearest(scene, cam, width, height, max_instances)
    baked = add_volumes(bake(scene, BakeSettings.draft(), progress=False), progress=False)
    r = FrameRenderer()
    load0 = open("/proc/loadavg").read().split()[:3]
    times: dict[str, list[float]] = {k: [] for k in FRAME_VARIANTS}
    try:
        for v in FRAME_VARIANTS.values():  # warm-up: shader compiles, uploads
            r.render(baked, cam, width, height, RenderSettings(**v))
        for _ in range(rounds):
            for k, v in FRAME_VARIANTS.items():
                t = time.perf_counter()
                r.render(baked, cam, width, height, RenderSettings(**v))
                times[k].append((time.perf_counter() - t) * 1000.0)
    finally:
        r.release()
    med = {k: float(np.median(x)) for k, x in times.items()}
    return {
        "scene": name,
        "width": width,
        "height": height,
        "rounds": rounds,
        "instances": int(sum(sp.count for sp in scene.species)),
        "ms_median": med,
        "ratio_to_baseline": {k: med[k] / med["baseline"] for k in med},
        "load_before": load0,
        "load_after": open("/proc/loadavg").read().split()[:3],
        "machine": platform.node(),
    }


def bench_sun_split(name: str, out_dir: str, width: int, height: int) -> dict:
    import dataclasses
    from pathlib import Path

    from PIL import Image

    from lumifolia.bake import bake
    from lumifolia.bake.volume_part import add_volumes
    from lumifolia.baked import BakeSettings
    from lumifolia.reference.commands import load_compare_scene
    from lumifolia.reference.mitsuba_export import resolve_camera
    from lumifolia.reference.pathtrace import read_exr
    from lumifolia.render import RenderSettings
    from lumifolia.render.frame import FrameRenderer

    scene = load_compare_scene(name)
    cam = resolve_camera(scene, None)
    baked = add_volumes(bake(scene, BakeSettings.draft(), progress=False), progress=False)
    sun = dataclasses.replace(scene.sky.sun, irradiance=np.zeros(3))
    dark = dataclasses.replace(
        baked, scene=dataclasses.replace(scene, sky=dataclasses.replace(scene.sky, sun=sun))
    )
    rs = RenderSettings(mode="full", glossy_indirect=True, lod=None)
    r = FrameRenderer()
    try:
        full = r.render(baked, cam, width, height, rs)
        nosun = r.render(dark, cam, width, height, rs)
    finally:
        r.release()
    ref = read_exr(Path(out_dir) / "reference.exr")[..., :3]
    reg = np.asarray(Image.open(Path(out_dir) / "regions.png"))[..., :3].astype(int)
    leaf = np.all(np.abs(reg - [51, 179, 51]) <= 2, axis=-1)  # compare's leaf colour
    w = np.array([0.2126, 0.7152, 0.0722])
    lr, lf, ln = (x[leaf] @ w for x in (ref, full, nosun))
    d = lr <= np.quantile(lr, 0.5)
    return {
        "scene": name,
        "leaf_pixels": int(leaf.sum()),
        "full_over_ref": float(lf.sum() / lr.sum()),
        "no_sun_over_ref": float(ln.sum() / lr.sum()),
        "sun_share_of_ours": float(1 - ln.sum() / lf.sum()),
        "dark_half_full_over_ref": float(lf[d].sum() / lr[d].sum()),
        "dark_half_no_sun_over_ref": float(ln[d].sum() / lr[d].sum()),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes", nargs="*", default=["default"])
    ap.add_argument("--compare", action="store_true", help="time lumifolia compare end to end")
    ap.add_argument("--frame-cost", action="store_true", help="ms per frame, full vs baseline")
    ap.add_argument("--rounds", type=int, default=7, help="--frame-cost: frames per variant")
    ap.add_argument("--max-instances", type=int, default=0, help="--frame-cost: compare's cut")
    ap.add_argument("--sun-split", action="store_true", help="leaf light with/without the sun")
    ap.add_argument("--out-dir", default="compare_out", help="--sun-split: compare's folder")
    ap.add_argument("--quality", choices=["draft", "final"], default="draft")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--spp-per-pass", type=int, default=16)
    a = ap.parse_args()
    if a.sun_split:
        for name in a.scenes:
            print(json.dumps(bench_sun_split(name, a.out_dir, a.width, a.height)), flush=True)
        return
    if a.frame_cost:
        for name in a.scenes:
            res = bench_frame_cost(name, a.width, a.height, a.rounds, a.max_instances)
            print(json.dumps(res), flush=True)
        return
    if a.compare:
        for name in a.scenes:
            print(json.dumps(bench_compare(name, a.width, a.height, a.spp, a.quality)), flush=True)
        return
    for name in a.scenes:
        print(json.dumps(bench(name, a.width, a.height, a.spp, a.spp_per_pass)), flush=True)


if __name__ == "__main__":
    main()
