"""Region masks (sky / leaf / bark / ground / other) from the Mitsuba side.

One ray through each pixel centre; at every hit the alpha mask is evaluated
(``eval_null_transmission`` of the hit's BSDF — the binarised opacity of the
exporter) and transparent hits are passed through, exactly as the path tracer
does. The first opaque hit's region code comes from the mesh attribute
``vertex_kind`` that :mod:`lumifolia.reference.mitsuba_export` writes on every
mesh. The mask therefore matches the reference geometry pixel for pixel; our
renderer rasterises the same camera, so the mask applies to its images too
(up to anti-aliasing at silhouettes).
"""

from __future__ import annotations

import numpy as np

from lumifolia.reference.mitsuba_export import REGION_CODES


def region_mask(mi_scene, max_layers: int = 64) -> np.ndarray:
    """(H, W) uint8 region codes (:data:`REGION_CODES`) for the scene's first sensor."""
    return first_hits(mi_scene, max_layers)[0]


def first_hits(mi_scene, max_layers: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Region codes (H, W) uint8 and world positions (H, W, 3) float32 of the first opaque
    hit through each pixel centre (positions NaN where the ray reaches the sky)."""
    import drjit as dr
    import mitsuba as mi

    sensor = mi_scene.sensors()[0]
    w, h = (int(v) for v in sensor.film().crop_size())
    idx = dr.arange(mi.UInt32, w * h)
    px = mi.Float(idx % w) + 0.5
    py = mi.Float(idx // w) + 0.5
    film_pos = mi.Point2f(px / w, py / h)
    ray, _ = sensor.sample_ray(0.0, 0.0, film_pos, mi.Point2f(0.5, 0.5))
    code = dr.zeros(mi.Float, w * h)
    pos = dr.full(mi.Point3f, dr.nan, w * h)
    active = dr.full(mi.Bool, True, w * h)
    for _ in range(max_layers):
        si = mi_scene.ray_intersect(ray, active)
        hit = active & si.is_valid()
        bsdf = si.bsdf(ray)
        null = bsdf.eval_null_transmission(si, hit)
        transparent = hit & (null.x > 0.5)
        opaque = hit & ~transparent
        kind = si.shape.eval_attribute_1("vertex_kind", si, opaque)
        code = dr.select(opaque, kind, code)
        pos = dr.select(opaque, si.p, pos)
        active = transparent
        ray = si.spawn_ray(ray.d)
        # evaluate each layer: keeps the traced graph one layer deep, so the kernel is reused
        dr.eval(code, pos, active, ray)
        if not dr.any(active):
            break
    out = np.rint(np.asarray(code)).astype(np.uint8).reshape(h, w)
    xyz = np.stack([np.asarray(pos.x), np.asarray(pos.y), np.asarray(pos.z)], -1)
    return out, xyz.astype(np.float32).reshape(h, w, 3)


def region_names() -> dict[int, str]:
    return {v: k for k, v in REGION_CODES.items()}
