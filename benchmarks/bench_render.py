"""Renderer benchmark: ms per frame at 1280×976, one tree and 100 trees, full/baseline/depth.

    python benchmarks/bench_render.py [--frames 5] [--width 1280 --height 976] [--species broadleaf]

Frames are timed with ctx.finish() (GPU work done), median of --frames after one warm-up
frame; scene upload and PRT (draft settings, cached) are excluded. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from lumifolia.plants import build_species
from lumifolia.render import RenderSettings, auto_camera, default_stage
from lumifolia.render.frame import FrameRenderer
from lumifolia.render.transfers import transfers_for
from lumifolia.scene.types import PlacedSpecies


def forest(stage, model, n: int, spacing: float, seed: int = 0):
    """n instances on a jittered grid with random y rotation and scale 0.8–1.2."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    mats = []
    for i in range(n):
        r, c = divmod(i, side)
        x = (c - (side - 1) / 2) * spacing + rng.uniform(-0.3, 0.3) * spacing
        z = (r - (side - 1) / 2) * spacing + rng.uniform(-0.3, 0.3) * spacing
        a, s = rng.uniform(0, 2 * np.pi), rng.uniform(0.8, 1.2)
        m = np.eye(4)
        m[:3, :3] = s * np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        m[:3, 3] = (x, 0, z)
        mats.append(m)
    stage.species = [
        PlacedSpecies(name=model.name, model=model, world_from_object=np.array(mats, np.float32))
    ]
    stage.cameras = {"auto": auto_camera(stage, elevation_deg=25.0, margin=0.9)}
    return stage


def time_frames(renderer, scene, camera, w, h, settings, transfers, frames):
    renderer.draw(scene, camera, w, h, settings, transfers)
    renderer.ctx.finish()
    ts = []
    for _ in range(frames):
        t = time.perf_counter()
        renderer.draw(scene, camera, w, h, settings, transfers)
        renderer.ctx.finish()
        ts.append(1000.0 * (time.perf_counter() - t))
    return statistics.median(ts)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=976)
    ap.add_argument("--species", default="broadleaf")
    ap.add_argument("--trees", type=int, default=100)
    ap.add_argument("--frames-many", type=int, default=2, help="timed frames, many trees")
    args = ap.parse_args()

    model = build_species(args.species)
    renderer = FrameRenderer()
    info = renderer.ctx.info
    print(
        f"GL: {info['GL_RENDERER']} / {info['GL_VERSION']}; "
        f"{args.species}: {model.n_triangles} triangles, "
        f"{model.n_vertices} vertices"
    )
    draft = RenderSettings.draft()
    one = default_stage(plant=model)
    t0 = time.perf_counter()
    transfers = transfers_for(one, RenderSettings.draft())
    print(
        f"PRT (draft: {draft.prt_samples} samples, {draft.prt_bounces} bounce): "
        f"{time.perf_counter() - t0:.1f} s"
    )
    b = model.bounds
    many = forest(
        default_stage(plant=model), model, args.trees, spacing=1.1 * float(np.max(b[1] - b[0]))
    )
    rows = []
    for label, scene in (("1 tree", one), (f"{args.trees} trees", many)):
        cam = scene.cameras["auto"]
        res = {}
        for mode in ("full", "baseline", "depth"):
            s = RenderSettings(mode=mode, msaa=4)
            res[mode] = time_frames(
                renderer, scene, cam, args.width, args.height, s, transfers, args.frames
            )
        tris = renderer.stats.triangles
        rows.append((label, tris, res))
        print(
            f"{label}: {tris} triangles: " + ", ".join(f"{k} {v:.0f} ms" for k, v in res.items()),
            flush=True,
        )
    print()
    print(
        f"| scene ({args.width}×{args.height}, MSAA 4) | triangles | full ms | baseline ms "
        "| depth-only ms | full / baseline |"
    )
    print("|---|---|---|---|---|---|")
    for label, tris, r in rows:
        print(
            f"| {label} | {tris:,} | {r['full']:.0f} | {r['baseline']:.0f} | {r['depth']:.0f} "
            f"| {r['full'] / r['baseline']:.2f} |"
        )


if __name__ == "__main__":
    main()
