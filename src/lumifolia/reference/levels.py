"""Which level of detail each pixel of a big scene shows, and the metrics split by it.

The renderer's own level buffer (``renderer.level_image()``: 0/1/2 = level, 254 terrain,
255 sky) is the authority once it exists. Until then :func:`policy_level_image` derives the
same image from the LOD *policy* (``lumifolia.lod.select``, numpy): every plant pixel of the
reference's first opaque hit is given to the instance whose bounding sphere holds the hit
point (the smallest distance / radius among the nearest centres), and that instance's level
is what ``select_lod`` picks from its projected size at this camera — the finer level of a
cross-fading pair below half the fade, the coarser one above.
"""

from __future__ import annotations

import numpy as np

from lumifolia.lod.impostor import bounding_sphere
from lumifolia.lod.select import LodSettings, projected_size_px, select_lod
from lumifolia.reference import metrics as M
from lumifolia.reference.mitsuba_export import REGION_CODES
from lumifolia.scene.types import Camera, Scene

TERRAIN = 254
SKY = 255
NEAREST = 8  # candidate instances per hit point (crowns overlap a few at a time)


def instance_spheres(scene: Scene, models: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World bounding spheres (centres (N, 3), radii (N,)) of every instance, scene order.

    ``models``: species name → the level-0 model (default: the scene's own).
    """
    cs, rs = [], []
    for sp in scene.species:
        model = (models or {}).get(sp.name, sp.model)
        c, r = bounding_sphere(model)
        m = np.asarray(sp.world_from_object, np.float64).reshape(-1, 4, 4)
        cs.append(np.einsum("nij,j->ni", m[:, :3, :3], c) + m[:, :3, 3])
        rs.append(np.linalg.norm(m[:, :3, 0], axis=1) * r)
    if not cs:
        return np.zeros((0, 3)), np.zeros(0)
    return np.concatenate(cs), np.concatenate(rs)


def instance_levels(
    scene: Scene,
    camera: Camera,
    height_px: int,
    n_levels: np.ndarray,
    lod: LodSettings | None = None,
) -> np.ndarray:
    """(N,) int: the level each instance shows most of its pixels at (-1 = dropped).

    n_levels: (N,) levels the instance's species has (levels beyond fold onto its last).
    """
    centers, radii = instance_spheres(scene)
    size = projected_size_px(centers, radii, np.asarray(camera.eye), camera.fov_y_deg, height_px)
    choice = select_lod(size, lod or LodSettings())
    level = choice.level.astype(np.int32) + (choice.fade >= 0.5)
    return np.where(choice.level < 0, -1, np.minimum(level, np.asarray(n_levels) - 1))


def policy_level_image(
    scene: Scene,
    camera: Camera,
    codes: np.ndarray,
    positions: np.ndarray,
    n_levels: np.ndarray,
    lod: LodSettings | None = None,
) -> np.ndarray:
    """(H, W) uint8: 0/1/2 = the level of the plant seen, TERRAIN, SKY (see module doc)."""
    from scipy.spatial import cKDTree

    h, _ = codes.shape
    out = np.full(codes.shape, SKY, np.uint8)
    out[codes == REGION_CODES["ground"]] = TERRAIN
    plant = (codes == REGION_CODES["leaf"]) | (codes == REGION_CODES["bark"])
    centers, radii = instance_spheres(scene)
    if not plant.any() or len(centers) == 0:
        return out
    levels = instance_levels(scene, camera, h, n_levels, lod)
    k = min(NEAREST, len(centers))
    _, idx = cKDTree(centers).query(positions[plant].astype(np.float64), k=k)
    idx = np.asarray(idx).reshape(-1, k)
    d = np.linalg.norm(positions[plant][:, None, :] - centers[idx], axis=-1) / radii[idx]
    owner = idx[np.arange(len(idx)), np.argmin(d, axis=1)]
    lv = levels[owner]
    out[plant] = np.where(lv < 0, SKY, lv).astype(np.uint8)
    return out


def split_metrics(
    images: dict[str, np.ndarray],
    flip_maps: dict[str, np.ndarray],
    ref: np.ndarray,
    mask: np.ndarray,
    level_img: np.ndarray,
) -> list[dict]:
    """Per level present (and the terrain): pixels, LDR-FLIP, relMSE and the leaf/bark (ground
    for the terrain) luminance ratios (ours / reference) of every mode over that level's pixels.

    A level's pixels are those the level image gives it *and* the reference's region mask
    agrees with (plant levels on leaf/bark pixels, the terrain on ground): at silhouettes the
    two rasterisations differ by a pixel, and a plant level must not be charged for the
    ground behind it. ``pixels_dropped`` counts those left out.
    """
    plant = (mask == REGION_CODES["leaf"]) | (mask == REGION_CODES["bark"])
    ground = mask == REGION_CODES["ground"]
    rows = []
    for code in sorted(int(c) for c in np.unique(level_img) if c != SKY):
        claimed = level_img == code
        is_terrain = code == TERRAIN
        sel = claimed & (ground if is_terrain else plant)
        names = ("ground",) if is_terrain else ("leaf", "bark")
        row: dict = {
            "level": "terrain" if is_terrain else code,
            "pixels": int(sel.sum()),
            "pixels_dropped": int((claimed & ~sel).sum()),
        }
        if not sel.any():
            rows.append(row)
            continue
        for mode, img in images.items():
            row[f"flip_{mode}"] = float(flip_maps[mode][sel].mean())
            row[f"relmse_{mode}"] = M.relmse(img, ref, mask=sel)
            sub = np.where(sel, mask, 255)
            for name in names:
                if (sub == REGION_CODES[name]).any():
                    row[f"{name}_luminance_ratio_{mode}"] = M.luminance_ratios(
                        img, ref, sub, {name: REGION_CODES[name]}
                    )[name]
        rows.append(row)
    return rows
