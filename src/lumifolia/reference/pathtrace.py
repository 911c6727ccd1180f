"""Path-traced references, rendered in passes and resumable from a cached partial EXR.

The cache key is a content hash of the scene (geometry, materials, textures,
transforms, sky, sun, camera) and of the render settings. After each pass the
running mean and the samples done go atomically, together, into one file
``<cache>/reference/<hash>/partial.npz`` (one file, so the count always matches the
image), so an interrupted render resumes where it stopped; a finished one is returned
from the cache at once. A damaged file is reported, removed and rendered again
(``lumifolia.cache.load_npz_or_heal``).
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from lumifolia.cache import (
    Hasher,
    atomic_path,
    atomic_save_npz,
    default_cache_dir,
    load_npz_or_heal,
)
from lumifolia.errors import InputFileError
from lumifolia.scene.types import Camera, Scene

# Bump when the exporter or the BSDF changes what a reference means.
REFERENCE_VERSION = 4  # 4: volpath (the sun through cut-out texels)
# Above this many plant instances Dr.Jit runs the path tracer in wavefront mode (loops and
# virtual calls evaluated, not traced into one kernel). Measured on the default meadow (2,654
# instances): traced symbolically, the shape dispatch inlines every instance's surface
# interaction into one kernel and the first 16-spp pass at 320×240 had not finished after
# 25 minutes (single-threaded tracing, 3.9 GB); in wavefront mode a pass takes about a minute.
WAVEFRONT_INSTANCES = 64


@contextlib.contextmanager
def jit_mode(scene: Scene):
    """Dr.Jit's evaluation mode for ``scene``: symbolic (one fused kernel, the default) for
    small scenes, wavefront for scenes with many instances (see WAVEFRONT_INSTANCES)."""
    import drjit as dr

    if scene.n_instances <= WAVEFRONT_INSTANCES:
        yield
        return
    with (
        dr.scoped_set_flag(dr.JitFlag.SymbolicCalls, False),
        dr.scoped_set_flag(dr.JitFlag.SymbolicLoops, False),
    ):
        yield


@dataclass
class ReferenceResult:
    image: np.ndarray  # (H, W, 3) float32 linear radiance
    spp: int
    seconds: float  # wall time spent in this call
    cached_spp: int  # samples that came from the cache
    path: Path | None  # the cached EXR
    variant: str
    key: str


def scene_hash(scene: Scene, camera: Camera, settings: dict) -> str:
    """Content hash of everything that changes the reference image."""
    h = Hasher().add_json({"version": REFERENCE_VERSION, "settings": settings})
    h.add_json(
        {
            "camera": [
                camera.eye,
                camera.target,
                camera.up,
                camera.fov_y_deg,
                camera.near,
                camera.far,
            ]
        }
    )
    sky = scene.sky
    h.add_array(np.asarray(sky.residual, np.float32))
    if sky.sun is not None:
        h.add_array(np.asarray(sky.sun.direction, np.float64)).add_array(
            np.asarray(sky.sun.irradiance, np.float64)
        )
    t = scene.terrain
    if t is not None:
        for a in (t.positions, t.normals, t.faces, t.albedo):
            h.add_array(np.asarray(a))
        if t.color_texture is not None and t.uvs is not None:
            h.add_array(np.asarray(t.color_texture)).add_array(np.asarray(t.uvs))
    for placed in scene.species:
        h.add_json(placed.name).add_array(np.asarray(placed.world_from_object, np.float32))
        for part in placed.model.parts:
            m = part.material
            h.add_json(
                [
                    m.kind,
                    m.base_color,
                    m.alpha_mode,
                    m.alpha_cutoff,
                    m.schlick.roughness,
                    m.schlick.isotropy,
                    m.schlick.f0,
                    m.translucency_color,
                    m.translucency,
                ]
            )
            for a in (part.positions, part.normals, part.uvs, part.faces):
                h.add_array(np.asarray(a))
            if m.color_texture is not None:
                h.add_array(np.asarray(m.color_texture, np.float32))
    return h.hexdigest()


def write_exr(path: str | Path, img: np.ndarray) -> None:
    """Linear float EXR, written atomically (Mitsuba's Bitmap writer)."""
    import mitsuba as mi

    with atomic_path(path, suffix=".exr") as tmp:
        mi.Bitmap(np.ascontiguousarray(img, np.float32)).write(str(tmp))


def read_exr(path: str | Path) -> np.ndarray:
    import mitsuba as mi

    try:
        return np.array(mi.Bitmap(str(path)), dtype=np.float32)[..., :3]
    except Exception as exc:  # noqa: BLE001 - Mitsuba raises RuntimeError with its own text
        raise InputFileError(path, f"cannot read EXR ({exc})") from exc


def render_reference(
    scene: Scene,
    camera: Camera | str | None = None,
    width: int = 320,
    height: int = 240,
    spp: int = 256,
    spp_per_pass: int = 16,
    max_depth: int = 16,
    cache_dir: Path | None = None,
    progress: bool = True,
    variant: str | None = None,
    max_passes: int | None = None,
) -> ReferenceResult:
    """Path-trace ``scene`` to ``spp`` samples per pixel, resuming from the cache.

    ``max_passes`` stops after that many new passes (the partial result stays cached).
    """
    import mitsuba as mi

    from lumifolia.reference.mitsuba_export import export_scene, resolve_camera
    from lumifolia.reference.variant import ensure_variant

    t0 = time.perf_counter()
    active_variant = ensure_variant(variant)
    cam = resolve_camera(scene, camera)
    spp_per_pass = max(1, min(int(spp_per_pass), int(spp)))
    settings = {
        "w": int(width),
        "h": int(height),
        "depth": int(max_depth),
        "spp_pass": spp_per_pass,
        "variant": active_variant,
    }
    key = scene_hash(scene, cam, settings)
    folder = Path(cache_dir or default_cache_dir() / "reference") / key
    partial = folder / "partial.npz"
    done, mean = 0, None
    data = load_npz_or_heal(partial, "reference cache")
    if data is not None:
        ok = {"mean", "spp", "hash"} <= data.keys() and str(data["hash"]) == key
        mean = data["mean"] if ok else None
        if mean is None or mean.shape != (height, width, 3) or not np.all(np.isfinite(mean)):
            # readable but not this render's (or not finite): damaged as well
            import logging

            logging.getLogger("lumifolia.cache").warning(
                "%s: damaged reference cache: removed, rendering again", partial
            )
            partial.unlink(missing_ok=True)
            mean = None
        else:
            done = int(data["spp"])
    cached = done
    n_total = -(-int(spp) // spp_per_pass)
    n_done = done // spp_per_pass
    if n_done < n_total:
        mi_scene = mi.load_dict(export_scene(scene, cam, width, height, spp_per_pass, max_depth))
        total = mean.astype(np.float64) * done if mean is not None else np.zeros((height, width, 3))
        bar = tqdm(
            total=n_total * spp_per_pass,
            initial=done,
            unit="spp",
            desc="reference",
            disable=not progress,
            leave=False,
        )
        new = 0
        for k in range(n_done, n_total):
            if max_passes is not None and new >= max_passes:
                break
            with jit_mode(scene):
                img = mi.render(mi_scene, spp=spp_per_pass, seed=k)
                img = np.array(img, dtype=np.float64)[..., :3]
            total += img * spp_per_pass
            done += spp_per_pass
            new += 1
            mean = (total / done).astype(np.float32)
            atomic_save_npz(
                partial,
                mean=mean,
                spp=np.array(done),
                passes=np.array(k + 1),
                settings=np.array(json.dumps(settings)),
                hash=np.array(key),
            )
            bar.update(spp_per_pass)
        bar.close()
    return ReferenceResult(
        image=mean,
        spp=done,
        seconds=time.perf_counter() - t0,
        cached_spp=cached,
        path=partial,
        variant=active_variant,
        key=key,
    )
