"""One renderer vs the old LOD renderer, side by side in one run (measured, never asserted).

    python benchmarks/bench_render.py --old-src /tmp/lumifolia_old/src \
        [--scenes meadow,meadow_100k] [--width 640 --height 488] [--frames 4] \
        [--before-src /tmp/<worktree of an earlier commit>/src]

For each scene: the new FrameRenderer (mode full and mode baseline) and the LodRenderer of
the code before the merge (``git worktree add /tmp/lumifolia_old 8d2e761``), each in its own
subprocess (the old code on PYTHONPATH). Every worker loads the scene, prepares it (new:
bake without local environments and terrain transfer (same shader cost), cached; old:
LodRenderer build without PRT, its default), renders one warm-up frame then ``--frames``
frames along a slow turn from the scene's main camera, each timed to ctx.finish().
Median ms; ratios new/old and full/baseline.
MSAA off (the old renderer has none). Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np


def _cameras(cam0, frames: int):
    from lumifolia.scene.types import Camera

    eye = np.asarray(cam0.eye, np.float64)
    fwd = np.asarray(cam0.target, np.float64) - eye
    out = []
    for k in range(frames + 1):
        a = np.radians(2.0 * k)  # 2° a frame: nothing is trivially reused
        c, s = np.cos(a), np.sin(a)
        f = np.array([c * fwd[0] + s * fwd[2], fwd[1], -s * fwd[0] + c * fwd[2]])
        out.append(Camera("bench", eye=eye, target=eye + f, fov_y_deg=cam0.fov_y_deg))
    return out


CPU_MS: list[float] = []  # process CPU time per timed frame (all llvmpipe threads)


def _time(draw, ctx, cams) -> list[float]:
    """Wall ms per frame; the process CPU ms go to CPU_MS: on the shared VM the load moves
    between runs, and CPU time (the work done) compares across them where wall time can't."""
    draw(cams[0])
    ctx.finish()
    ms = []
    for cam in cams[1:]:
        t, c = time.perf_counter(), time.process_time()
        draw(cam)
        ctx.finish()
        ms.append((time.perf_counter() - t) * 1000.0)
        CPU_MS.append((time.process_time() - c) * 1000.0)
    return ms


def worker(
    kind: str, scene_name: str, width: int, height: int, frames: int, mode: str, msaa: int = 1
) -> dict:
    from lumifolia.viewer.scenes import load_view_scene

    t = time.perf_counter()
    if kind == "old":
        from lumifolia.lod.renderer import LodRenderer

        from lumifolia.render import create_context

        scene = load_view_scene(scene_name, envlight=False)
        ctx = create_context()
        lr = LodRenderer(ctx, scene, prt=False)
        prep = time.perf_counter() - t
        cam0 = next(iter(scene.cameras.values()))
        stats = []
        ms = _time(lambda c: stats.append(lr.render(c, width, height)), ctx, _cameras(cam0, frames))
        levels = stats[-1].per_level
    else:
        from lumifolia.bake import bake
        from lumifolia.baked import BakeSettings
        from lumifolia.render import FrameRenderer, RenderSettings, create_context

        scene = load_view_scene(scene_name)
        ctx = create_context()
        baked = bake(scene, BakeSettings(local_env=False, terrain_prt=False), ctx=ctx)
        fr = FrameRenderer(ctx)
        # 2 × 1024² cascade atlas: the old LodRenderer's one 2048² map has as many texels
        settings = RenderSettings(mode=mode, msaa=msaa, shadow_map_size=1024)
        fr.prepare(baked)
        prep = time.perf_counter() - t
        cam0 = next(iter(scene.cameras.values()))
        ms = _time(
            lambda c: fr.draw(baked, c, width, height, settings), ctx, _cameras(cam0, frames)
        )
        levels = fr.stats.per_level
    return {
        "median_ms": float(np.median(ms)),
        "frames_ms": ms,
        "median_cpu_ms": float(np.median(CPU_MS)),
        "prepare_s": prep,
        "per_level": levels,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--old-src", default="/tmp/lumifolia_old/src")
    ap.add_argument(
        "--before-src",
        help="also the new renderer of another checkout (full mode), e.g. a worktree of the "
        "commit before a change: row before_full, ratio after_over_before",
    )
    ap.add_argument("--scenes", default="meadow,meadow_100k")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=488)
    ap.add_argument("--frames", type=int, default=4)
    ap.add_argument("--msaa", type=int, default=1, help="new renderer's MSAA (the old has none)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--scene", help=argparse.SUPPRESS)
    ap.add_argument("--mode", default="full", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        print(json.dumps(worker(a.worker, a.scene, a.width, a.height, a.frames, a.mode, a.msaa)))
        return
    result: dict = {"width": a.width, "height": a.height, "frames": a.frames, "msaa": a.msaa}
    result["scenes"] = {}
    result["loadavg_start"] = open("/proc/loadavg").read().split()[:3]
    for scene in a.scenes.split(","):
        row = {}
        runs = [
            ("new_full", "new", "full"),
            ("new_baseline", "new", "baseline"),
            ("old_lod", "old", "full"),
        ]
        if a.before_src:
            runs.append(("before_full", "new", "full"))
        for label, kind, mode in runs:
            env = dict(os.environ)
            if kind == "old":
                env["PYTHONPATH"] = a.old_src
            elif label == "before_full":
                env["PYTHONPATH"] = a.before_src
            cmd = [sys.executable, __file__, "--worker", kind, "--scene", scene, "--mode", mode]
            cmd += ["--width", str(a.width), "--height", str(a.height), "--frames", str(a.frames)]
            cmd += ["--msaa", str(a.msaa)]
            print(f"bench_render: {scene} {label}", file=sys.stderr)
            p = subprocess.run(cmd, env=env, capture_output=True, text=True)
            if p.returncode != 0:
                row[label] = {"error": p.stderr[-800:]}
                continue
            row[label] = json.loads(p.stdout.strip().splitlines()[-1])
        ok = all("median_ms" in row.get(k, {}) for k in ("new_full", "new_baseline", "old_lod"))
        if ok:
            row["new_over_old"] = row["new_full"]["median_ms"] / row["old_lod"]["median_ms"]
            row["new_over_old_cpu"] = (
                row["new_full"]["median_cpu_ms"] / row["old_lod"]["median_cpu_ms"]
            )
            row["full_over_baseline_cpu"] = (
                row["new_full"]["median_cpu_ms"] / row["new_baseline"]["median_cpu_ms"]
            )
            row["full_over_baseline"] = (
                row["new_full"]["median_ms"] / row["new_baseline"]["median_ms"]
            )
        if "median_ms" in row.get("before_full", {}) and "median_ms" in row.get("new_full", {}):
            row["after_over_before_cpu"] = (
                row["new_full"]["median_cpu_ms"] / row["before_full"]["median_cpu_ms"]
            )
        result["scenes"][scene] = row
    result["loadavg_end"] = open("/proc/loadavg").read().split()[:3]
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
