"""What the look costs (issue 14 "Measure"): ground cover and aerial perspective on the
default meadow's frame, side by side in one run (measured, never asserted).

    nice -n 5 .venv/bin/python benchmarks/bench_look.py [--scene meadow] [--width 640
        --height 400] [--frames 5] [--msaa 4] [--rings JSON ...] [--no-extra] [--json]

One process, one FrameRenderer, one baked scene (the CLI's draft bake: cached after the
first run), the scene's first camera. Cases (each: the CLI's still settings, ground detail
and skirt on): ``base`` (no aerial, no ground cover), ``aerial``, ``cover``, ``both`` (the
scene's cover, else the defaults), ``both_rings_065M`` (the previous default rings: 0.65 M
blades in the 30 m disk), ``both_rings_<k>`` (each ``--rings``); unless ``--no-extra``:
``both_aerial16`` (the cover's air at aerial.glsl's 16 segments), ``both_forward_program``
(the cover through the forward pass's mesh program instead of its own per-vertex one),
``both_one_ring_16m`` (an earlier session's cover, mesh program). One warm-up frame per case,
then the cases interleaved frame by frame (so the machine's load drifts into every case
alike), each frame timed to the read-back (ctx.finish included). Median ms per case, ratios
to ``base``, per case the triangles, the cover's patches, blades drawn and blades in the disk
(before the frustum), the load average before and after. One JSON object on stdout; progress
on stderr.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="meadow")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=400)
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--msaa", type=int, default=4)
    ap.add_argument("--quality", choices=["draft", "final"], default="draft")
    ap.add_argument(
        "--rings",
        action="append",
        default=[],
        metavar="JSON",
        help="another cover beside the default, e.g. '[[0.25, 8, 2], [0.55, 4, 1], [1, 2, 1]]' "
        "(CoverSettings.rings: edge / radius, blades × base, [segments]); repeatable",
    )
    ap.add_argument(
        "--no-extra",
        action="store_true",
        help="without the older cases (the cover through forward.frag, the 16 m cover, the "
        "cover's air at 16 segments)",
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    from lumifolia.bake import bake
    from lumifolia.baked import BakeSettings
    from lumifolia.render.frame import FrameRenderer
    from lumifolia.render.settings import RenderSettings
    from lumifolia.scene import load_scene, shipped_scene_path

    load0 = os.getloadavg()
    scene = load_scene(shipped_scene_path(args.scene))
    bs = BakeSettings.draft() if args.quality == "draft" else BakeSettings()
    t0 = time.perf_counter()
    baked = bake(scene, bs, progress=True)
    bake_s = time.perf_counter() - t0
    fr = FrameRenderer()
    cam = next(iter(scene.cameras.values()))
    base = (RenderSettings.draft if args.quality == "draft" else RenderSettings)(
        msaa=args.msaa, ground_detail=True, skirt=True
    )
    cases = {
        "base": base,
        "aerial": base.with_(aerial=True),
        "cover": base.with_(ground_cover=True),
        "both": base.with_(aerial=True, ground_cover=True),
    }
    # the cover side by side: the scene's (or the defaults) through its own per-vertex program,
    # the same through the forward pass's mesh program, and the previous session's cover (one
    # ring: 16 m, 240 blades/m², dissolve from 9 m, mesh program)
    from lumifolia.ground.cover import CoverSettings
    from lumifolia.render.ground_cover import COVER_AERIAL_STEPS, cover_settings

    from dataclasses import replace

    default = cover_settings(scene)
    covers = {"both": default}
    # the previous session's default rings (0.65 M blades in 30 m), through the own program
    covers["both_rings_065M"] = replace(default, rings=((0.25, 4.0), (0.55, 1.5), (1.0, 0.5)))
    cases["both_rings_065M"] = cases["both"]
    if not args.no_extra:
        cases["both_aerial16"] = cases["both"]  # aerial.glsl's 16 segments per cover vertex
        # older covers: one ring of 16 m, and the default, through forward.frag's mesh program
        covers["both_one_ring_16m"] = CoverSettings(
            radius=16.0, fade_start=9.0, rings=((1.0, 1.0),)
        )
        cases["both_one_ring_16m"] = cases["both"]
        cases["both_forward_program"] = cases["both"]  # the cover through forward.frag's program
    for k, text in enumerate(args.rings):
        rings = tuple(tuple(float(x) for x in r) for r in json.loads(text))
        covers[f"both_rings_{k}"] = replace(default, rings=rings)
        cases[f"both_rings_{k}"] = cases["both"]
    times: dict[str, list[float]] = {k: [] for k in cases}

    def render(name, rs):
        fr.ground.cover_override = covers.get(name, default)
        fr.ground.cover_per_vertex = name not in ("both_forward_program", "both_one_ring_16m")
        for c in fr.ground._covers.values():  # the default cover is "both"'s and this one's
            c.aerial_steps = 16 if name == "both_aerial16" else COVER_AERIAL_STEPS
        fr.render(baked, cam, args.width, args.height, rs)

    def blades_in_disk(c) -> int:
        """Blades of every patch within the radius, before the frustum: the eye's disk."""
        last = c.last
        keep = np.array([k for k, _, _ in c.settings.ring_patches()])
        n = int(keep[c.place(np.asarray(cam.eye, np.float64), None).ring].sum())
        c.last = last
        return n

    info: dict[str, dict] = {}
    for name, rs in cases.items():  # warm-up: programs, uploads, the patches' PRT
        render(name, rs)
        c = fr.ground.cover if rs.ground_cover else None
        info[name] = {
            "triangles": fr.stats.triangles,
            "cover_patches": None if c is None else int(c.last.matrices.shape[0]),
            "cover_blades_drawn": None if c is None else int(c.last_blades),
            "cover_blades_in_disk": None if c is None else blades_in_disk(c),
            "cover_rings": None if c is None else [list(r) for r in c.settings.rings],
        }
        print(f"warm {name}", file=sys.stderr)
    for k in range(args.frames):
        for name, rs in cases.items():
            t = time.perf_counter()
            render(name, rs)
            times[name].append(time.perf_counter() - t)
        print(f"frame {k + 1}/{args.frames}", file=sys.stderr)
    med = {k: float(np.median(v)) * 1000.0 for k, v in times.items()}
    out = {
        "scene": args.scene,
        "width": args.width,
        "height": args.height,
        "msaa": args.msaa,
        "frames": args.frames,
        "bake_seconds": bake_s,
        "median_ms": med,
        "ratio_to_base": {k: med[k] / med["base"] for k in med},
        "cases": info,
        "loadavg_before": load0,
        "loadavg_after": os.getloadavg(),
    }
    fr.release()
    print(json.dumps(out, indent=None if args.json else 2))
    return out


if __name__ == "__main__":
    main()
