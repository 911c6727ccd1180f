"""``lumifolia bench``: frame times of three cases in one run (measured, never asserted).

Every case draws through the one renderer (lumifolia.render.FrameRenderer, mode full: PRT,
Schlick, translucency, normal maps, cascaded shadows) after a draft bake (cached):
- "1 plant" and "100 plants": every plant at level 0 (LOD off, full quality);
- "100 plants, LOD" (case 100lod) and "100k scene": with the LOD policy.

Each case renders 2 warm-up frames, then ``frames`` timed frames along a short camera
path (so nothing is trivially reused); a frame's time is wall clock from the start of
the draw to ``ctx.finish()`` (the GPU is done). Median and 95th percentile are reported.
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np

from lumifolia.scene.types import Camera, PlacedSpecies, Scene


def _stats(ms: list[float]) -> tuple[float, float]:
    a = np.asarray(ms, np.float64)
    return float(np.median(a)), float(np.percentile(a, 95))


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _grid_transforms(n: int, spacing: float) -> np.ndarray:
    k = int(np.ceil(np.sqrt(n)))
    i = np.arange(n)
    m = np.tile(np.eye(4, dtype=np.float32), (n, 1, 1))
    a = (i * 2.399963) % (2 * np.pi)  # golden-angle yaw so copies differ
    m[:, 0, 0], m[:, 0, 2], m[:, 2, 0], m[:, 2, 2] = np.cos(a), np.sin(a), -np.sin(a), np.cos(a)
    m[:, 0, 3] = (i % k - (k - 1) / 2) * spacing
    m[:, 2, 3] = (i // k - (k - 1) / 2) * spacing
    return m


def _small_scene(model, sky, n: int) -> tuple[Scene, float]:
    lo, hi = model.bounds
    r = float(np.linalg.norm(hi - lo)) / 2
    spacing = 1.6 * r
    sc = Scene(
        f"bench_{n}", sky, None, [PlacedSpecies("plant", model, _grid_transforms(n, spacing))], {}
    )
    return sc, r


def _path_small(n: int, r: float, height: float, frames: int) -> list[Camera]:
    extent = r * (1.0 if n == 1 else 1.6 * np.sqrt(n) / 2 + 1.0)
    cams = []
    for k in range(frames):
        a = np.radians(35.0 + 10.0 * k / max(frames - 1, 1))  # a slow 10° orbit
        eye = np.array([np.sin(a), 0.0, np.cos(a)]) * extent * 2.2 + np.array(
            [0, height * 0.8 + extent * 0.5, 0]
        )
        cams.append(
            Camera("bench", eye=eye, target=np.array([0.0, height * 0.45, 0.0]), fov_y_deg=50.0)
        )
    return cams


def _time(render_one, cams: list[Camera], ctx) -> list[float]:
    for c in cams[:2]:
        render_one(c)
    ctx.finish()
    out = []
    for c in cams[2:]:
        t = time.perf_counter()
        render_one(c)
        ctx.finish()
        out.append((time.perf_counter() - t) * 1000.0)
    return out


def _case(name, plants, ms, mode, stats, **extra) -> dict:
    med, p95 = _stats(ms)
    print(f"bench: {name}: median {med:.1f} ms, p95 {p95:.1f} ms", file=sys.stderr)
    return {
        "name": name,
        "plants": plants,
        "median_ms": med,
        "p95_ms": p95,
        "mode": mode,
        "rss_mb": _rss_mb(),
        "per_level": stats.per_level,
        "visible": stats.visible,
        "shadow_casters": stats.shadow_casters,
        "triangles": stats.triangles,
        **extra,
    }


def run_bench(
    width: int = 640,
    height: int = 488,
    frames: int = 8,
    plant: str = "broadleaf",
    scene: str = "meadow_100k",
    cases: list[str] | None = None,
    envlight: bool = True,
    prt: bool = True,
) -> dict:
    from lumifolia.bake import bake
    from lumifolia.lod.select import LodSettings
    from lumifolia.render import FrameRenderer, RenderSettings
    from lumifolia.render.context import shared_context
    from lumifolia.viewer.scenes import view_bake_settings

    cases = cases or ["1", "100", "100k"]
    # the process's shared context, not a new one: a second standalone EGL context stays
    # current after the bench, and every later GL call of the shared one (a test after an
    # in-process `lumifolia bench`) went to the wrong context (GL_INVALID_VALUE/OPERATION)
    ctx = shared_context()
    fr = FrameRenderer(ctx)
    result: dict = {
        "width": width,
        "height": height,
        "frames": frames,
        "gl_renderer": ctx.info.get("GL_RENDERER", "?"),
        "renderer": fr.name,
        "cases": [],
        "memory": {},
    }
    base = RenderSettings(mode="full", shadow_map_size=2048, msaa=4, prt=prt)
    small = [c for c in cases if c in ("1", "100", "100lod")]
    if small:
        from lumifolia.plants import load_plant
        from lumifolia.sky import default_sky_path, load_skylight

        model = load_plant(plant)
        sky = load_skylight(default_sky_path())
        for c in small:
            n = int(c.removesuffix("lod"))
            lod = c.endswith("lod")
            sc, r = _small_scene(model, sky, n)
            cams = _path_small(n, r, float(model.bounds[1][1]), frames + 2)
            name = f"{n} plant{'s' if n > 1 else ''}, " + ("LOD" if lod else "full quality")
            print(f"bench: {name} (baking if not cached)", file=sys.stderr)
            baked = bake(sc, view_bake_settings(envlight=False, prt=prt), progress=True, ctx=ctx)
            settings = base.with_(lod=LodSettings() if lod else None)

            def draw(cam, baked=baked, settings=settings):
                fr.draw(baked, cam, width, height, settings)

            ms = _time(draw, cams, ctx)
            mode = ("lod" if lod else "level 0") + ("" if prt else " (no PRT)")
            result["cases"].append(_case(name, n, ms, mode, fr.stats))
    if "100k" in cases:
        from lumifolia.viewer.camera import StrollerCamera
        from lumifolia.viewer.scenes import load_view_scene

        t = time.perf_counter()
        print(f"bench: loading {scene}", file=sys.stderr)
        big = load_view_scene(scene)
        load_s = time.perf_counter() - t
        t = time.perf_counter()
        baked = bake(big, view_bake_settings(envlight=envlight, prt=prt), progress=True, ctx=ctx)
        build_s = time.perf_counter() - t
        cam0 = (
            next(iter(big.cameras.values()))
            if big.cameras
            else Camera("c", eye=np.zeros(3), target=np.array([0.0, 0.0, -1.0]), eye_height=1.7)
        )
        walker = StrollerCamera.from_camera(cam0, big.terrain)
        walker.fly = False
        cams = []
        for _ in range(frames + 2):
            cams.append(walker.to_camera())
            walker.move(1.0, {"forward"}, big.terrain)  # 1 m per frame (walking pace)
            walker.look(4.0, 0.0)
        cpu = []

        def one(cam):
            fr.draw(baked, cam, width, height, base)
            cpu.append(fr.stats.cpu_ms)

        ms = _time(one, cams, ctx)
        result["cases"].append(
            _case(
                f"{big.n_instances // 1000}k scene, LOD",
                big.n_instances,
                ms,
                "lod",
                fr.stats,
                cpu_submit_ms=float(np.median(cpu[2:])),
                load_s=load_s,
                bake_s=build_s,
            )
        )
    fr.release()
    result["memory"] = {"peak_rss_mb": _rss_mb()}
    return result
