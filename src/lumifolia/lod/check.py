"""``lumifolia lod check``: one plant drawn at every LOD level, measured against level 0.

The plant stands alone (no terrain, sky not drawn) under the given sky and is seen from 8
azimuths × 2 elevations by a camera framing its bounding sphere; every level is drawn at
the same cameras and pixel size by the one renderer (each level forced by the LOD
settings). Per level: triangles drawn, the mean luminance of the plant's pixels and the
number of its pixels (the renderer's level image), both relative to level 0, and the mean
LDR-FLIP (flip_evaluator) of the frames against level 0's, all views pooled.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.lod.select import LodSettings

AZIMUTHS = 8
ELEVATIONS_DEG = (10.0, 40.0)
FOV_DEG = 30.0
LUMA = np.array([0.2126, 0.7152, 0.0722])


def forced(level: int) -> LodSettings:
    """LOD settings that put every plant at ``level`` (thresholds far above/below any size)."""
    return LodSettings([(1e-3, 1e-4), (1e6, 1e-3), (2e6, 1e6)][level], band=0.0)


def cameras(center: np.ndarray, radius: float):
    """The 16 views: a sphere of ``radius`` fills 90 % of the frame's height."""
    from lumifolia.scene.types import Camera

    d = radius / np.sin(np.radians(FOV_DEG) / 2) / 0.9
    out = []
    for el in np.radians(ELEVATIONS_DEG):
        for az in np.linspace(0, 2 * np.pi, AZIMUTHS, endpoint=False):
            off = d * np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
            out.append(
                Camera(
                    "check",
                    eye=center + off,
                    target=center,
                    fov_y_deg=FOV_DEG,
                    near=max(d - 1.5 * radius, 1e-2),
                    far=d + 1.5 * radius,
                )
            )
    return out


def power_of_two_textures(model):
    """The model with every texture at power-of-two sides (``lod.impostor.power_of_two``): the
    renderer cannot upload a 768² texture's mip chain yet (the Quaternius models)."""
    from dataclasses import replace

    from lumifolia.lod.impostor import power_of_two

    parts = []
    for p in model.parts:
        m = p.material
        changes = {}
        for name in ("color_texture", "normal_texture"):
            img = getattr(m, name, None)
            if img is not None:
                pot = power_of_two(np.asarray(img))
                if pot is not img:
                    changes[name] = pot.astype(np.asarray(img).dtype)
        parts.append(replace(p, material=replace(m, **changes)) if changes else p)
    return replace(model, parts=parts)


def single_plant_scene(model, sky):
    from lumifolia.scene.types import PlacedSpecies, Scene

    species = PlacedSpecies(model.name, model, np.eye(4, dtype=np.float32)[None])
    return Scene(f"lod_check_{model.name}", sky, None, [species], {})


def measure_levels(renderer, baked, size: int, settings=None, progress: bool = False) -> list:
    """Per level: triangles, luminance and coverage relative to level 0, FLIP vs level 0."""
    from dataclasses import replace

    import flip_evaluator as flip

    from lumifolia.render.settings import RenderSettings
    from lumifolia.render.tonemap import exposure_scale, tonemap

    # One sample per pixel: colour and level code are then the same point sample, so the
    # frame's light over the plant's pixels is the plant's mean luminance and the pixel count its
    # area, without bias. With MSAA the level code is resolved from one sample while
    # alpha-to-coverage dithers a cut-out's partly covered pixels onto a few samples, sample 0
    # first: the shrub's level 0 at MSAA 4 counted 21 % more plant pixels than at MSAA 1 for
    # the same light (308 vs 302), which read as level 1 and the impostor being 6-18 % too
    # bright and 7-20 % too small.
    base = settings or RenderSettings(msaa=1, sky=False)
    if base.sky:
        raise LumifoliaError("lod check: draw without the sky (its light would count as plant)")
    gpu = renderer.prepare(baked)
    sp = gpu.species[0]
    c = sp.center
    cams = cameras(np.asarray(c, np.float64), float(sp.radius))
    frames: list[list[tuple[np.ndarray, np.ndarray]]] = []
    tris = []
    for level in range(sp.n_levels):
        views = []
        for cam in cams:
            hdr = renderer.render(baked, cam, size, size, replace(base, lod=forced(level)))
            views.append((hdr, renderer.level_image() < 3))
        tris.append(int(renderer.stats.triangles))
        frames.append(views)
        if progress:
            print(f"lod check: level {level} drawn", file=sys.stderr)
    # The plant's mean luminance is the whole frame's light (the background is black: no sky,
    # no terrain) over the covered area, the count of pixels whose level code says plant (with
    # MSAA settings the colour of partly covered pixels is still all counted).
    ref_lum = sum(float((h @ LUMA).sum()) for h, _ in frames[0])
    ref_cov = sum(int(m.sum()) for _, m in frames[0])
    if ref_cov == 0:
        raise LumifoliaError("lod check: the plant covers no pixel at level 0")
    exposure = exposure_scale(np.concatenate([h for h, _ in frames[0]]))
    out = []
    for level, views in enumerate(frames):
        lum = sum(float((h @ LUMA).sum()) for h, _ in views)
        cov = sum(int(m.sum()) for _, m in views)
        flips = []
        for (h, _), (h0, _) in zip(views, frames[0], strict=True):
            a = np.ascontiguousarray(tonemap(h0, exposure=exposure), np.float32)
            b = np.ascontiguousarray(tonemap(h, exposure=exposure), np.float32)
            flips.append(float(flip.evaluate(a, b, "LDR", applyMagma=False)[1]))
        out.append(
            {
                "level": level,
                "triangles": tris[level],
                "luminance_ratio": (lum / max(cov, 1)) / (ref_lum / ref_cov),
                "coverage_ratio": cov / ref_cov,
                "flip": float(np.mean(flips)),
                # absolute values (term-by-term measures subtract frames of two runs)
                "luminance": lum / max(cov, 1),
                "pixels": cov,
            }
        )
    return out


def lod_check(
    plant: str | Path,
    sky: str | Path | None = None,
    *,
    size: int = 160,
    quality: str = "draft",
    progress: bool = False,
    ctx=None,
    cache_dir=None,
) -> dict:
    from lumifolia.bake import bake
    from lumifolia.baked import BakeSettings
    from lumifolia.limits import check_limit
    from lumifolia.plants import load_plant
    from lumifolia.render.frame import FrameRenderer
    from lumifolia.sky import default_sky_path, load_skylight

    if size < 16:
        raise LumifoliaError(f"lod check: --size must be at least 16 pixels, not {size}")
    check_limit("render_pixels", size * size, "lod check", "--size")
    sky_path = Path(sky) if sky is not None else default_sky_path()
    if not sky_path.is_file():
        raise LumifoliaError(f"{sky_path}: sky file not found")
    model = power_of_two_textures(load_plant(plant))
    skylight = load_skylight(sky_path)
    changes = {"local_env": False, "terrain_prt": False}
    settings = BakeSettings.draft(**changes) if quality == "draft" else BakeSettings(**changes)
    baked = bake(
        single_plant_scene(model, skylight),
        settings,
        progress=progress,
        ctx=ctx,
        cache_dir=cache_dir,
    )
    renderer = FrameRenderer(ctx)
    try:
        levels = measure_levels(renderer, baked, size, progress=progress)
    finally:
        renderer.release()
    return {"plant": str(plant), "sky": str(sky_path), "size": size, "levels": levels}
