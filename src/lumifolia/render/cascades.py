"""Cascaded shadow maps fitted to the view (numpy side).

The view frustum up to the shadow distance is split into slices (the "practical"
split scheme: a blend of logarithmic and uniform splits, Zhang et al. 2006). Each
slice gets an orthographic light camera around its bounding sphere, whose radius
depends only on the slice shape, so the shadow texel size never changes while the
camera turns; the sphere centre is snapped to whole shadow texels in light space,
so shadows don't shimmer while it moves ("stable CSM", Valient 2008). Depth range
covers the whole scene box along the light, so casters outside the view still cast.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lumifolia.render.camera import look_at, orthographic


@dataclass
class Cascade:
    light_view_proj: np.ndarray  # (4, 4) world → light clip
    split_far: float  # far view depth of this slice
    texel_world: float  # world size of one shadow texel
    tile: tuple[float, float, float, float]  # atlas uv origin and size
    atlas_matrix: np.ndarray  # (4, 4) world → (atlas u, atlas v, depth in [0, 1])
    split_near: float = 0.0  # near view depth of this slice


def split_depths(near: float, far: float, count: int, lam: float) -> np.ndarray:
    """Slice boundaries [near, s1, …, far] (count + 1 values)."""
    i = np.arange(count + 1) / count
    log = near * (far / near) ** i
    uni = near + (far - near) * i
    return lam * log + (1.0 - lam) * uni


def _slice_corners(
    inv_view: np.ndarray, tan_half_y: float, aspect: float, d0: float, d1: float
) -> np.ndarray:
    pts = []
    for d in (d0, d1):
        h = d * tan_half_y
        w = h * aspect
        for sx in (-1, 1):
            for sy in (-1, 1):
                pts.append([sx * w, sy * h, -d, 1.0])
    return (np.array(pts) @ inv_view.T)[:, :3]


def light_view(sun_dir: np.ndarray) -> np.ndarray:
    """view_from_world of a light looking along -sun_dir, origin at the world origin."""
    d = np.asarray(sun_dir, np.float64)
    d = d / np.linalg.norm(d)
    up = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.99 else np.array([0.0, 0.0, -1.0])
    return look_at(np.zeros(3), -d, up)


def fit_cascades(
    view: np.ndarray,
    fov_y_deg: float,
    aspect: float,
    near: float,
    shadow_far: float,
    sun_dir: np.ndarray,
    scene_box: np.ndarray,
    count: int,
    tile_size: int,
    lam: float = 0.75,
) -> list[Cascade]:
    """Light cameras of ``count`` cascades for a 2×2 atlas of ``tile_size`` tiles."""
    inv_view = np.linalg.inv(view)
    tan_half = np.tan(np.radians(fov_y_deg) / 2.0)
    splits = split_depths(near, max(shadow_far, near * 1.01), count, lam)
    lv = light_view(sun_dir)
    box = np.asarray(scene_box, np.float64)
    corners = np.array(
        [[box[i, 0], box[j, 1], box[k, 2], 1.0] for i in (0, 1) for j in (0, 1) for k in (0, 1)]
    )
    zs = (corners @ lv.T)[:, 2]
    pad = 0.01 * max(float(zs.max() - zs.min()), 1.0) + 0.5
    z_near, z_far = -zs.max() - pad, -zs.min() + pad
    out = []
    for c in range(count):
        pts = _slice_corners(inv_view, tan_half, aspect, splits[c], splits[c + 1])
        centre = pts.mean(axis=0)
        radius = float(np.max(np.linalg.norm(pts - centre, axis=1)))
        radius = np.ceil(radius * 16.0) / 16.0  # quantised: constant while the slice shape is
        texel = 2.0 * radius / tile_size
        lc = (lv @ np.append(centre, 1.0))[:2]
        lc = np.floor(lc / texel) * texel  # snap to whole texels
        proj = orthographic(
            lc[0] - radius, lc[0] + radius, lc[1] - radius, lc[1] + radius, z_near, z_far
        )
        tile = (0.5 * (c % 2), 0.5 * (c // 2), 0.5, 0.5)
        # clip [-1,1]^3 → tile uv and depth [0,1]
        bias = np.array(
            [
                [0.5 * tile[2], 0, 0, 0.5 * tile[2] + tile[0]],
                [0, 0.5 * tile[3], 0, 0.5 * tile[3] + tile[1]],
                [0, 0, 0.5, 0.5],
                [0, 0, 0, 1.0],
            ]
        )
        out.append(
            Cascade(
                light_view_proj=proj @ lv,
                split_far=float(splits[c + 1]),
                texel_world=texel,
                tile=tile,
                atlas_matrix=bias @ proj @ lv,
                split_near=float(splits[c]),
            )
        )
    return out


def slice_casters(
    view: np.ndarray,
    fov_y_deg: float,
    aspect: float,
    cascade: Cascade,
    sun_dir: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    floor_y: float,
    pad_texels: float = 4.0,
) -> np.ndarray:
    """Which caster spheres can shadow a point of this cascade's slice of the view frustum.

    A caster's shadow volume is its sphere swept away from the sun down to ``floor_y`` (the
    scene's bottom): a capsule. It is kept unless both capsule ends lie beyond one of the
    slice's six planes by more than the radius (conservative: a separating plane of the
    sphere-swept segment). The light frustum alone keeps every caster in the orthographic
    box around the slice's bounding sphere — far wider than the slice for a perspective
    camera — so this drops the casters whose shadow falls only on what the cascade never
    shades. ``pad_texels``: the receiver normal offset and PCF taps reach a few texels out.
    Returns (N,) bool."""
    if centers.shape[0] == 0:
        return np.zeros(0, bool)
    d = np.asarray(sun_dir, np.float64)
    d = d / np.linalg.norm(d)
    r = np.asarray(radii, np.float64) + pad_texels * cascade.texel_world
    c = np.asarray(centers, np.float64)
    length = np.maximum(c[:, 1] - floor_y, 0.0) / max(d[1], 0.05) + r
    ends = [c, c - d[None, :] * length[:, None]]
    rot, t = view[:3, :3], view[:3, 3]
    ends = [e @ rot.T + t for e in ends]  # view space (look_at is rigid: distances kept)
    ty = np.tan(np.radians(fov_y_deg) / 2.0)
    tx = ty * aspect
    # inside ⇔ every signed distance ≥ 0; view depth = −z
    planes = [
        (np.array([0.0, 0.0, -1.0]), -cascade.split_near),  # depth ≥ near
        (np.array([0.0, 0.0, 1.0]), cascade.split_far),  # depth ≤ far
        (np.array([-1.0, 0.0, -tx]) / np.hypot(1.0, tx), 0.0),  # x ≤ depth·tx
        (np.array([1.0, 0.0, -tx]) / np.hypot(1.0, tx), 0.0),  # −x ≤ depth·tx
        (np.array([0.0, -1.0, -ty]) / np.hypot(1.0, ty), 0.0),
        (np.array([0.0, 1.0, -ty]) / np.hypot(1.0, ty), 0.0),
    ]
    keep = np.ones(c.shape[0], bool)
    for n, off in planes:
        out0 = ends[0] @ n + off < -r
        out1 = ends[1] @ n + off < -r
        keep &= ~(out0 & out1)
    return keep
