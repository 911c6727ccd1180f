"""Our real-time images against the path-traced reference: files, figure, numbers.

``compare(scene, ...)`` bakes what is missing (``lumifolia.bake``, cached), renders the
reference (cached, resumable), our full and baseline images through the one renderer
(``lumifolia.render.render_scene`` on the BakedScene), the region mask, FLIP error maps,
the level-of-detail image and a side-by-side figure (baseline | full | reference | FLIP
baseline | FLIP full), and returns the metrics as a dict (see docs/reference.md for keys),
with every metric also split by the level each pixel was drawn at (``levels``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from lumifolia.baked import BakedScene, BakeSettings
from lumifolia.cache import atomic_path, atomic_write_bytes
from lumifolia.errors import LumifoliaError
from lumifolia.reference import metrics as M
from lumifolia.reference.levels import SKY, TERRAIN, policy_level_image, split_metrics
from lumifolia.reference.mitsuba_export import REGION_CODES, resolve_camera
from lumifolia.scene.types import Camera, Scene

# renderer(baked, camera, w, h, mode) -> HDR (H, W, 3), or (HDR, level image (H, W) | None)
Renderer = Callable[[BakedScene, Camera, int, int, str], "np.ndarray | tuple"]
MODES = ("full", "baseline")


def default_renderer(
    baked: BakedScene, camera: Camera, width: int, height: int, mode: str, **settings
) -> tuple[np.ndarray, np.ndarray]:
    """The one renderer (``lumifolia.render``) in ``mode`` full or baseline: the HDR frame
    and the level each pixel was drawn at (``FrameRenderer.level_image``).

    ``settings`` are further RenderSettings fields (ablations: ``prt=False``, ``shadows=False``).
    """
    from lumifolia.render import RenderSettings
    from lumifolia.render.frame import default_renderer as frame_renderer

    try:
        # the reference has no aerial perspective and no ground detail maps: ours neither,
        # unless asked for (--set aerial=true / ground_detail=true)
        # the glossy top layer in the indirect term (issue 13.3) on: the reference has it
        rs = RenderSettings(
            mode=mode,
            **{"aerial": False, "ground_detail": False, "glossy_indirect": True, **settings},
        )
    except TypeError as exc:
        raise LumifoliaError(f"unknown render setting: {exc}") from exc
    r = frame_renderer()
    hdr = np.asarray(r.render(baked, camera, width, height, rs), np.float32)
    return hdr, np.asarray(r.level_image(), np.uint8)


def _png(path: Path, rgb01: np.ndarray) -> None:
    from PIL import Image

    arr = (np.clip(rgb01, 0, 1) * 255 + 0.5).astype(np.uint8)
    with atomic_path(path, suffix=".png") as tmp:
        Image.fromarray(arr).save(tmp, format="PNG")


def _magma(err: np.ndarray) -> np.ndarray:
    from matplotlib import colormaps

    return colormaps["magma"](np.clip(err, 0, 1))[..., :3]


def side_by_side(path: Path, panels: list[tuple[str, np.ndarray]], scale: int = 1) -> None:
    """Panels (label, [0,1] RGB) next to each other with their labels above, as one PNG."""
    from PIL import Image, ImageDraw

    h, w = panels[0][1].shape[:2]
    pad = 14
    fig = Image.new("RGB", (w * scale * len(panels), h * scale + pad), (255, 255, 255))
    draw = ImageDraw.Draw(fig)
    for i, (label, img) in enumerate(panels):
        tile = Image.fromarray((np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8))
        if scale != 1:
            tile = tile.resize((w * scale, h * scale), Image.NEAREST)
        fig.paste(tile, (i * w * scale, pad))
        draw.text((i * w * scale + 2, 1), label, fill=(0, 0, 0))
    with atomic_path(path, suffix=".png") as tmp:
        fig.save(tmp, format="PNG")


def pixel_directions(camera: Camera, width: int, height: int) -> np.ndarray:
    """World direction through each pixel centre of a pinhole camera, (H, W, 3)."""
    eye = np.asarray(camera.eye, np.float64)
    fwd = np.asarray(camera.target, np.float64) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.asarray(camera.up, np.float64))
    if np.linalg.norm(right) < 1e-9:
        right = np.cross(fwd, [0.0, 0.0, -1.0] if abs(fwd[2]) < 0.9 else [1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    t = np.tan(np.radians(camera.fov_y_deg) / 2)
    x = (2 * (np.arange(width) + 0.5) / width - 1) * t * width / height
    y = (1 - 2 * (np.arange(height) + 0.5) / height) * t
    d = fwd + x[None, :, None] * right + y[:, None, None] * up
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def sun_disk_pixels(scene: Scene, camera: Camera, mask: np.ndarray) -> np.ndarray:
    """Sky pixels around the sun's disk (bool (H, W)).

    The reference's sun is a delta light (invisible to the camera) while our renderer draws
    its disk; those few pixels would dominate relMSE, so the comparison leaves them out.
    """
    sun = scene.sky.sun
    h, w = mask.shape
    if sun is None:
        return np.zeros((h, w), bool)
    d = pixel_directions(camera, w, h)
    s = np.asarray(sun.direction, np.float64)
    s /= np.linalg.norm(s)
    pixel_angle = np.radians(camera.fov_y_deg) / h
    radius = max(4.0 * float(sun.angular_radius), 3.0 * pixel_angle)
    return (d @ s > np.cos(radius)) & (mask == 0)


def image_metrics(test: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> dict:
    """All numbers for one image against the reference."""
    flip_l, map_l = M.flip_ldr(test, ref)
    flip_h, _ = M.flip_hdr(test, ref)
    ratios = M.luminance_ratios(
        test, ref, mask, {k: v for k, v in REGION_CODES.items() if k != "sky"}
    )
    return {
        "flip": flip_l,
        "flip_hdr": flip_h,
        "relmse": M.relmse(test, ref),
        "ssim": M.ssim(test, ref),
        "ratios": ratios,
        "flip_map": map_l,
    }


def compare(
    scene: Scene,
    camera: Camera | str | None = None,
    width: int = 320,
    height: int = 240,
    spp: int = 256,
    out_dir: str | Path = "compare_out",
    renderer: Renderer | None = None,
    spp_per_pass: int = 16,
    max_depth: int = 16,
    progress: bool = True,
    variant: str | None = None,
    render_settings: dict | None = None,
    *,
    baked: BakedScene | None = None,
    bake_settings: BakeSettings | None = None,
    cache_dir: str | Path | None = None,
) -> dict:
    """Render everything, write the files into ``out_dir`` and return the metrics dict.

    ``render_settings`` (e.g. ``{"prt": False}``) go to the default renderer in both modes.
    ``baked``: the scene's bake if there is one; otherwise it is baked (cached under
    ``cache_dir``) with ``bake_settings`` (default ``BakeSettings()``).
    """
    import mitsuba as mi

    from lumifolia.bake import bake
    from lumifolia.reference.mitsuba_export import export_scene
    from lumifolia.reference.pathtrace import jit_mode, render_reference, write_exr
    from lumifolia.reference.regions import first_hits

    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cam = resolve_camera(scene, camera)
    if baked is None:
        baked = bake(scene, bake_settings or BakeSettings(), progress=progress, cache_dir=cache_dir)
    elif baked.scene is not scene:
        raise LumifoliaError("compare: the BakedScene given is not of this scene")
    if renderer is None and (render_settings or {}).get("crown_volume", True):
        from lumifolia.bake.volume_part import add_volumes

        baked = add_volumes(baked, cache_dir=cache_dir, progress=progress)
    t_baked = time.perf_counter()
    if renderer is None:
        extra = dict(render_settings or {})

        def renderer(s, c, w, h, mode):
            return default_renderer(s, c, w, h, mode, **extra)

    ref = render_reference(
        scene,
        cam,
        width,
        height,
        spp,
        spp_per_pass=spp_per_pass,
        max_depth=max_depth,
        progress=progress,
        variant=variant,
    )
    with jit_mode(scene):
        mask, hit_points = first_hits(
            mi.load_dict(export_scene(scene, cam, width, height, 1, max_depth, variant=variant))
        )
    images, seconds = {}, {"bake": t_baked - t_start, "reference": ref.seconds}
    level_images: dict[str, np.ndarray | None] = {}
    for mode in MODES:
        t = time.perf_counter()
        got = renderer(baked, cam, width, height, mode)
        img, level_images[mode] = got if isinstance(got, tuple) else (got, None)
        img = np.asarray(img, np.float32)[..., :3]
        seconds[mode] = time.perf_counter() - t
        if img.shape != (height, width, 3):
            raise LumifoliaError(
                f"renderer returned shape {img.shape} for mode {mode}, "
                f"expected {(height, width, 3)}"
            )
        images[mode] = img

    files = {
        "reference": out / "reference.exr",
        "full": out / "full.exr",
        "baseline": out / "baseline.exr",
        "flip_full": out / "flip_full.png",
        "flip_baseline": out / "flip_baseline.png",
        "regions": out / "regions.png",
        "levels": out / "levels.png",
        "figure": out / "side_by_side.png",
        "json": out / "metrics.json",
    }
    write_exr(files["reference"], ref.image)
    result: dict = {
        "scene": scene.name,
        "camera": cam.name,
        "width": width,
        "height": height,
        "spp": ref.spp,
        "variant": ref.variant,
        "reference_key": ref.key,
        "render_settings": dict(render_settings or {}),
    }
    sun_px = sun_disk_pixels(scene, cam, mask)
    originals = dict(images)
    for mode in MODES:
        images[mode] = np.where(sun_px[..., None], ref.image, images[mode]).astype(np.float32)
    result["sun_pixels_excluded"] = int(sun_px.sum())
    exposure = M.reference_exposure(ref.image)
    panels, flip_maps = [], {}
    for mode in ("baseline", "full"):
        write_exr(files[mode], originals[mode])
        m = image_metrics(images[mode], ref.image, mask)
        _png(files[f"flip_{mode}"], _magma(m["flip_map"]))
        result[f"flip_{mode}"] = m["flip"]
        result[f"flip_hdr_{mode}"] = m["flip_hdr"]
        result[f"relmse_{mode}"] = m["relmse"]
        result[f"ssim_{mode}"] = m["ssim"]
        for region, ratio in m["ratios"].items():
            result[f"{region}_luminance_ratio_{mode}"] = ratio
        for part, ratio in M.split_luminance_ratios(images[mode], ref.image, mask).items():
            result[f"{part}_luminance_ratio_{mode}"] = ratio
        panels.append((mode, M.tonemap_ldr(images[mode], exposure), m["flip_map"]))
        flip_maps[mode] = m["flip_map"]
    level_img, result["level_source"] = _level_image(
        baked, cam, mask, hit_points, level_images.get("full"), render_settings
    )
    result["levels"] = split_metrics(images, flip_maps, ref.image, mask, level_img)
    _png(files["levels"], _level_palette(level_img))
    for region, code in REGION_CODES.items():
        result[f"{region}_pixels"] = int((mask == code).sum())
        result[f"{region}_luminance_reference"] = M.region_luminance(ref.image, mask, code)
    palette = np.array(
        [[0.55, 0.75, 1.0], [0.2, 0.7, 0.2], [0.45, 0.3, 0.15], [0.6, 0.55, 0.45], [0.8, 0.2, 0.8]]
    )
    _png(files["regions"], palette[np.minimum(mask, len(palette) - 1)])
    side_by_side(
        files["figure"],
        [
            ("baseline", panels[0][1]),
            ("full", panels[1][1]),
            ("reference", M.tonemap_ldr(ref.image, exposure)),
            ("FLIP baseline", _magma(panels[0][2])),
            ("FLIP full", _magma(panels[1][2])),
        ],
        scale=2 if width < 200 else 1,
    )
    seconds["total"] = time.perf_counter() - t_start
    result["seconds"] = seconds
    result["files"] = {k: str(v) for k, v in files.items()}
    atomic_write_bytes(files["json"], json.dumps(_clean(result), indent=2).encode())
    return result


def _level_image(
    baked: BakedScene,
    cam: Camera,
    mask: np.ndarray,
    hit_points: np.ndarray,
    drawn: np.ndarray | None,
    render_settings: dict | None,
) -> tuple[np.ndarray, str]:
    """The level each pixel shows: the renderer's own level buffer when it gave one, else the
    LOD policy applied to the reference's first hits (lumifolia.reference.levels)."""
    if drawn is not None and drawn.shape == mask.shape:
        return drawn, "renderer"
    from lumifolia.lod.select import LodSettings

    lod = LodSettings()
    if render_settings and "lod" in render_settings:
        lod = render_settings["lod"]
    scene = baked.scene
    n_levels = np.concatenate(
        [
            np.full(
                sp.count,
                len(baked.species[sp.name].levels) + (baked.species[sp.name].impostor is not None),
            )
            for sp in scene.species
        ]
        or [np.zeros(0, int)]
    )
    if lod is None:  # every plant at level 0
        n_levels = np.ones_like(n_levels)
    return policy_level_image(scene, cam, mask, hit_points, n_levels, lod or LodSettings()), (
        "lod-policy"
    )


def _level_palette(level_img: np.ndarray) -> np.ndarray:
    """Level image as colours: red 0, yellow 1, green 2 (impostor), brown terrain, blue sky."""
    lut = np.zeros((256, 3))
    lut[:] = (0.6, 0.2, 0.8)
    lut[0], lut[1], lut[2] = (0.9, 0.15, 0.1), (0.95, 0.85, 0.1), (0.2, 0.75, 0.25)
    lut[TERRAIN], lut[SKY] = (0.45, 0.35, 0.25), (0.55, 0.75, 1.0)
    return lut[level_img]


def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj
