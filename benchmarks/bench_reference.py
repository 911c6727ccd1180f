"""Reference path tracer: seconds per sample per pixel (Mitsuba 3, llvm_ad_rgb).

    python benchmarks/bench_reference.py [SCENE ...] [--width 320 --height 240 --spp 32]
    python benchmarks/bench_reference.py --compare [SCENE] [--spp 64]
    python benchmarks/bench_reference.py --frame-cost [SCENE ...] [--width 320 --height 240]
    python benchmarks/bench_reference.py --sun-split SCENE --out-dir DIR
    python benchmarks/bench_reference.py --shadow-split SCENE --out-dir DIR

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

--shadow-split (issue 13 item 2: the sun in and under the crowns; one plant, level 0; DIR as
for --sun-split): an Embree prediction of the ground (its direct sun through the alpha-tested
plant + its sky through the same plant, 192 cosine rays a pixel, no interreflection) checked
against the reference in the ground-in-leaf-shadow pixels (compare's mask: ground under 0.6×
the reference's median) and on open ground, then ours split by it there: our sky part (the
frame with the sun removed) over the prediction's sky, our sun part over the prediction's
sun. And the sun inside the crown: our sun visibility ((shadowed − sunless) / (unshadowed −
sunless), PRT and volume off so that the sun's bounce stays out) against Embree's 4×4 camera
rays per pixel through the model, each leaf hit tested towards the sun, over the pixels wholly
covered by leaves (all, the reference's darker half, its brightest tenth).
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


def bench_shadow_split(name: str, out_dir: str, width: int, height: int) -> dict:
    import dataclasses
    from pathlib import Path

    import mitsuba as mi

    from lumifolia.bake import bake
    from lumifolia.baked import BakeSettings
    from lumifolia.reference import metrics as M
    from lumifolia.reference.commands import load_compare_scene
    from lumifolia.reference.mitsuba_export import export_scene, resolve_camera
    from lumifolia.reference.pathtrace import jit_mode, read_exr
    from lumifolia.reference.regions import first_hits
    from lumifolia.render import RenderSettings
    from lumifolia.render.camera import camera_matrices
    from lumifolia.render.frame import FrameRenderer
    from lumifolia.sky import mapping
    from lumifolia.transfer.geometry import flatten
    from lumifolia.transfer.raycast import caster_for_mesh

    scene = load_compare_scene(name)
    if len(scene.species) != 1 or scene.species[0].count != 1:
        raise SystemExit("--shadow-split: one plant at the origin only (backlit-shrub, front-tree)")
    if not np.allclose(scene.species[0].world_from_object[0], np.eye(4)):
        raise SystemExit("--shadow-split: the plant must stand untransformed at the origin")
    cam = resolve_camera(scene, None)
    baked = bake(scene, BakeSettings.draft(), progress=False)
    ref = read_exr(Path(out_dir) / "reference.exr")[..., :3]
    with jit_mode(scene):
        mask, hits = first_hits(mi.load_dict(export_scene(scene, cam, width, height, 1, 16)))
    flat = flatten(scene.species[0].model)
    caster = caster_for_mesh(flat)
    sun = scene.sky.sun
    sd = np.asarray(sun.direction, np.float64)
    rho = np.asarray(scene.terrain.albedo, np.float64).reshape(-1, 3).mean(0)
    ground = mask == 3
    lr = M.luminance(ref)
    shadow = ground & (lr < 0.6 * float(np.median(lr[ground])))
    # the prediction: direct sun and sky through the alpha-tested plant, per ground pixel
    pts = hits[ground].astype(np.float64) + [0.0, 1e-3, 0.0]
    vsun = ~caster.occluded(pts, np.tile(sd, (len(pts), 1)))
    rng = np.random.default_rng(1)
    n = 192
    u1, u2 = rng.random(n), rng.random(n)
    dirs = np.stack(
        [
            np.sqrt(u1) * np.cos(2 * np.pi * u2),
            np.sqrt(1 - u1),
            np.sqrt(u1) * np.sin(2 * np.pi * u2),
        ],
        1,
    )
    res = scene.sky.residual
    row, col = mapping.direction_to_pixel(dirs, res.shape[1], res.shape[0])
    sky_l = res[np.clip(row, 0, res.shape[0] - 1), np.clip(col, 0, res.shape[1] - 1)]
    occ = caster.occluded(np.repeat(pts, n, 0), np.tile(dirs, (len(pts), 1))).reshape(-1, n)
    e_sky = np.pi * ((~occ)[..., None] * sky_l[None]).mean(1)
    pred_sun, pred_sky = np.zeros(lr.shape), np.zeros(lr.shape)
    pred_sun[ground] = M.luminance(rho / np.pi * np.asarray(sun.irradiance) * sd[1] * vsun[:, None])
    pred_sky[ground] = M.luminance(rho / np.pi * e_sky)
    pred = pred_sun + pred_sky

    sunless = dataclasses.replace(
        baked, scene=dataclasses.replace(scene, sky=dataclasses.replace(scene.sky, sun=None))
    )
    rs = RenderSettings(
        mode="full",
        aerial=False,
        ground_detail=False,
        glossy_indirect=True,
        lod=None,
        crown_volume=False,
    )
    bare = rs.with_(prt=False)
    r = FrameRenderer()
    try:
        img = {
            k: M.luminance(np.asarray(r.render(b, cam, width, height, s))[..., :3])
            for k, b, s in (
                ("full", baked, rs),
                ("full_sunless", sunless, rs),
                ("bare", baked, bare),
                ("bare_unshadowed", baked, bare.with_(shadows=False)),
                ("bare_sunless", sunless, bare),
            )
        }
    finally:
        r.release()

    def over(a, b, sel):
        return float(a[sel].sum() / b[sel].sum()) if sel.any() else float("nan")

    out = {
        "scene": name,
        "shadow_pixels": int(shadow.sum()),
        "prediction_over_ref_shadow": over(pred, lr, shadow),
        "prediction_over_ref_open": over(pred, lr, ground & ~shadow),
        "ref_sun_share_shadow": over(pred_sun, pred, shadow),
        "prediction_sun_visibility_shadow": float(vsun[shadow[ground]].mean()),
        "ours_over_ref_shadow": over(img["full"], lr, shadow),
        "ours_sky_over_prediction_shadow": over(img["full_sunless"], pred_sky, shadow),
        "ours_sun_over_prediction_shadow": over(
            img["full"] - img["full_sunless"], pred_sun, shadow
        ),
    }
    # the sun inside the crown: box-filtered ray-cast visibility per leaf pixel
    view, proj = camera_matrices(cam, width / height)
    inv = np.linalg.inv(proj @ view)
    k = 4
    s = (np.arange(k) + 0.5) / k
    sy, sx = np.meshgrid(s, s, indexing="ij")
    rr, cc = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    x, y = cc[..., None] + sx.ravel(), rr[..., None] + sy.ravel()
    one = np.ones_like(x)
    far = np.stack([x / width * 2 - 1, 1 - y / height * 2, one, one], -1) @ inv.T
    eye = np.asarray(cam.eye, np.float64)
    d = (far[..., :3] / far[..., 3:] - eye).reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1)[:, None]
    o = np.tile(eye, (len(d), 1))
    h = caster.intersect(o, d)
    kinds = np.array([m.kind for m in flat.materials])
    leaf = np.zeros(len(d), bool)
    leaf[h.hit] = kinds[flat.face_material[h.prim[h.hit]]] == "leaf"
    p = o + d * np.where(h.hit, h.t, 0.0)[:, None]
    vis = np.zeros(len(d))
    vis[leaf] = ~caster.occluded(p[leaf] + sd * 2e-3, np.tile(sd, (int(leaf.sum()), 1)))
    leaf, vis = leaf.reshape(height, width, k * k), vis.reshape(height, width, k * k)
    truth = (vis * leaf).sum(-1) / np.maximum(leaf.sum(-1), 1)
    du = img["bare_unshadowed"] - img["bare_sunless"]
    ds = img["bare"] - img["bare_sunless"]
    whole = (leaf.sum(-1) == k * k) & (du > 1e-4)
    if whole.any():
        q50, q90 = np.quantile(lr[whole], [0.5, 0.9])
        for part, sel in (
            ("", whole),
            ("_dark_half", whole & (lr <= q50)),
            ("_bright_tenth", whole & (lr >= q90)),
        ):
            out[f"crown_sun_visibility{part}_ours"] = over(ds, du, sel)
            out[f"crown_sun_visibility{part}_raycast"] = over(du * truth, du, sel)
    out["crown_pixels"] = int(whole.sum())
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes", nargs="*", default=["default"])
    ap.add_argument("--compare", action="store_true", help="time lumifolia compare end to end")
    ap.add_argument("--frame-cost", action="store_true", help="ms per frame, full vs baseline")
    ap.add_argument("--rounds", type=int, default=7, help="--frame-cost: frames per variant")
    ap.add_argument("--max-instances", type=int, default=0, help="--frame-cost: compare's cut")
    ap.add_argument("--sun-split", action="store_true", help="leaf light with/without the sun")
    ap.add_argument("--shadow-split", action="store_true", help="ground shadow: sun and sky")
    ap.add_argument("--out-dir", default="compare_out", help="--sun-split: compare's folder")
    ap.add_argument("--quality", choices=["draft", "final"], default="draft")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--spp-per-pass", type=int, default=16)
    a = ap.parse_args()
    if a.shadow_split:
        for name in a.scenes:
            print(json.dumps(bench_shadow_split(name, a.out_dir, a.width, a.height)), flush=True)
        return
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
