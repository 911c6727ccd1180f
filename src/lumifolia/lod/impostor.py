"""Octahedral impostors: the atlas data type and the hemi-octahedral maths (numpy only).

Views lie on the vertices of a hemi-octahedral grid (Brucks 2018, after the N-view
impostors of Deussen et al. 2002): direction d (d.y ≥ 0) ↔ u = (x + z)/|d|₁,
v = (x − z)/|d|₁ in [−1, 1]², so view (i, j) looks from hemi_oct_decode(−1 + 2i/(N−1), …).
Each frame is an orthographic render of the bounding sphere's square into three
atlases: albedo (rgb, premultiplied by coverage; a = coverage), object-frame normal
facing that view (rgb) with depth along the view (a, [−1, 1] of the radius), and
transmittance; optionally the plant's PRT transfer per texel at reduced SH order
(``transfer``, see :class:`ImpostorAtlas`), so a far crown is lit like the near one.

The capture (GL) is :func:`lumifolia.render.impostor_capture.bake_impostor`; the drawing
is the renderer's forward pass (IMPOSTOR variant). This module only describes the data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lumifolia.cache import Hasher
from lumifolia.plants.model import PlantModel

# 5: coverage ties spread (impostor_capture.spread_coverage_ties); 6: luminance-weighted bounce
BAKE_VERSION = 6
IMPOSTOR_ALPHA_CUTOFF = 0.35  # the impostor shader's alpha test on the blended albedo alpha
MIN_TILE_TEXELS = 8  # coarsest mip level: each view tile keeps at least this many texels
TRANSFER_ORDER = 3  # SH order of the per-texel transfer (9 coefficients)


def hemi_oct_decode(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Grid coordinates in [−1, 1]² → unit directions (…, 3) with y ≥ 0."""
    x = (np.asarray(u) + np.asarray(v)) / 2.0
    z = (np.asarray(u) - np.asarray(v)) / 2.0
    y = 1.0 - np.abs(x) - np.abs(z)
    d = np.stack([x, y, z], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def hemi_oct_encode(d: np.ndarray) -> np.ndarray:
    """Directions (…, 3) → grid coordinates (…, 2) (below-horizon folded onto the horizon)."""
    d = np.asarray(d, np.float64).copy()
    d[..., 1] = np.maximum(d[..., 1], 0.0)
    d /= np.abs(d).sum(axis=-1, keepdims=True)
    return np.stack([d[..., 0] + d[..., 2], d[..., 0] - d[..., 2]], axis=-1)


def frame_bases(grid: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per view k = j·N + i: direction, right and up (N², 3) each (as in impostor.vert)."""
    a = -1.0 + 2.0 * np.arange(grid) / (grid - 1)
    uu, vv = np.meshgrid(a, a, indexing="xy")  # [j, i]
    f = hemi_oct_decode(uu.ravel(), vv.ravel())
    upref = np.where(np.abs(f[:, 1:2]) > 0.999, [[0.0, 0.0, -1.0]], [[0.0, 1.0, 0.0]])
    r = np.cross(upref, f)
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    u = np.cross(f, r)
    return f, r, u


def bounding_sphere(model: PlantModel) -> tuple[np.ndarray, float]:
    """Centre of the bounding box and the radius enclosing every vertex (object frame)."""
    pts = np.concatenate([p.positions for p in model.parts]).astype(np.float64)
    c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    return c, float(np.linalg.norm(pts - c, axis=1).max()) * 1.01 + 1e-6


@dataclass
class ImpostorAtlas:
    """A plant seen from grid² directions.

    albedo / normal / transmit: (H, W, 4) uint8 atlases, row 0 = bottom (GL order), H = W =
    grid · frame_px. transfer: None, or (h, w, 2, 2, n²) float16 per texel: [side, kind, k]
    with side 0 = the side the bake camera saw, 1 = the other side (translucency), kind 0 =
    shadowed sky transfer, 1 = interreflected transfer (grey: luminance-weighted),
    n² = TRANSFER_ORDER²
    coefficients in the object frame; straight (not premultiplied), empty texels filled from
    their nearest covered neighbour, h = w = grid · transfer_px. sun_vis: see the field.
    """

    grid: int
    frame_px: int
    center: np.ndarray  # (3,) object frame
    radius: float
    albedo: np.ndarray
    normal: np.ndarray
    transmit: np.ndarray
    input_hash: str = ""
    transfer: np.ndarray | None = None
    # (SUN_GRID², h, w) float16: level 0's visibility of the sun per transfer texel for each
    # sun direction of lod.sun's grid (object frame), or None (the billboard caster shadows it)
    sun_vis: np.ndarray | None = None

    @property
    def frames(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return frame_bases(self.grid)

    @property
    def transfer_order(self) -> int:
        return 0 if self.transfer is None else int(round(np.sqrt(self.transfer.shape[-1])))

    def coverage(self) -> float:
        return float((self.albedo[..., 3] > 127).mean())


def impostor_hash(model: PlantModel, grid: int, frame_px: int, transfer=None) -> str:
    """Content hash of everything the capture reads (model, materials, settings, transfer)."""
    h = Hasher().add_json({"v": BAKE_VERSION, "grid": grid, "px": frame_px})
    for p in model.parts:
        m = p.material
        h.add_array(p.positions).add_array(p.normals).add_array(p.uvs).add_array(p.faces)
        h.add_json(
            [
                m.name,
                m.kind,
                list(map(float, m.base_color)),
                m.alpha_mode,
                m.alpha_cutoff,
                list(map(float, m.transmittance)),
            ]
        )
        if m.color_texture is not None:
            h.add_array(m.color_texture)
    if transfer is not None:
        h.add_array(transfer.shadowed)
        if transfer.interreflected is not None:
            h.add_array(transfer.interreflected)
    return h.hexdigest()


def material_cutoff(material) -> float:
    """Alpha threshold the shaders use (−1 = no test)."""
    if material.color_texture is None or material.color_texture.shape[-1] < 4:
        return -1.0
    if material.alpha_mode == "OPAQUE" and material.kind != "leaf":
        return -1.0
    return float(material.alpha_cutoff)


def power_of_two(img: np.ndarray) -> np.ndarray:
    """The texture resampled (bilinear, Pillow) to the next power of two on each side, if it is
    not one: ``render.mipmaps.mip_chain`` rounds odd sizes up where GL rounds down, so a 768²
    texture's last levels do not fit GL's (the Quaternius bark: "data size mismatch", in the
    capture and in the renderer's own textures). Textures are sampled through UVs in [0, 1],
    so the resampling changes no mapping. An adapter until mip_chain follows GL's sizes."""
    h, w = img.shape[:2]
    ph, pw = 1 << max(0, (h - 1).bit_length()), 1 << max(0, (w - 1).bit_length())
    if (ph, pw) == (h, w):
        return img
    from PIL import Image

    a = np.asarray(img, np.float32)
    chans = [
        np.asarray(Image.fromarray(a[..., c]).resize((pw, ph), Image.Resampling.BILINEAR))
        for c in range(a.shape[-1])
    ]
    return np.stack(chans, axis=-1).astype(np.float32)
