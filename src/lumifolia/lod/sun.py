"""The sun at the coarser levels, from level 0's crown (ray cast, baked over sun directions).

Level 1 and the impostor shade the sky through level 0's transfer (reprojected, per texel) and
read within 1 % of level 0 there; the sun is what is left (docs/lod_viewer.md, "term by term"):

* **Level 1** draws the sun through its own cards and its own shadow casters: fewer, bigger
  cards turn a different area to the sun and let a different part of it through (shrub under
  the noon sky: unshadowed 1.046 of level 0, visibility 0.645 for 0.616). Its sun term is
  scaled by the ratio of the two levels' **seen sun light**, S_0(l) / S_1(l): orthographic rays
  from the viewer directions of ``transfer.seen`` (alpha cut-outs tested), and at every first
  hit the sun's diffuse light on the side the ray meets, cos⁺·ρ + cos⁻·τ (reflected or
  transmitted), times the hit's visibility of the sun through that level's own geometry (a
  shadow ray). That is level-1 cards whose area toward the sun, self-shadowed, is matched to
  level 0's, per sun direction. The ratio depends on the sun's direction in the plant's frame,
  so it is tabled on a hemi-octahedral grid of SUN_GRID² directions and the shader interpolates
  it per instance; ≈ 1 at the grid's horizon ring where the sun term hardly counts.
* **The impostor** drew its sun through one blended normal per texel (unshadowed 0.996 of level
  0: right) but shadowed itself through its billboard caster, which lets far more sun into the
  crown (visibility 0.81 for level 0's 0.62). Its self-shadowing is now **baked per texel over
  sun directions**: for each atlas view and transfer texel, 2×2 rays find level 0's surface and
  a shadow ray per sun direction of the grid its visibility through level 0's crown (weighted by
  |n·l| so the mean is that of the light it gates); the shader interpolates between the grid's
  four nearest directions, and the shadow map is read at the crown's bounding-sphere exit point
  along the sun, so other plants still shadow it but its own billboard does not a second time.

Numpy + Embree only (the PRT's ray caster), nothing here draws.
"""

from __future__ import annotations

import numpy as np

from lumifolia.cache import Hasher, atomic_save_npz, default_cache_dir, load_npz_or_heal
from lumifolia.lod.impostor import frame_bases, hemi_oct_decode, hemi_oct_encode
from lumifolia.plants.model import PlantModel

VERSION = 2
SUN_GRID = 5  # sun directions per side of the hemi-octahedral grid (zenith at its centre)
VIEWS = 32  # viewer directions (transfer.seen's)
RAYS = 64  # rays per side of each view's square
LUMA = np.array([0.2126, 0.7152, 0.0722])
MIN_LIGHT = 1e-3  # a level whose seen sun light is below this share of level 0's: gain 1


def sun_directions(grid: int = SUN_GRID) -> np.ndarray:
    """(grid², 3) unit directions towards the sun, k = j·grid + i (as the impostor views)."""
    a = -1.0 + 2.0 * np.arange(grid) / (grid - 1)
    uu, vv = np.meshgrid(a, a, indexing="xy")
    return hemi_oct_decode(uu.ravel(), vv.ravel())


def interpolate(table: np.ndarray, sun_obj: np.ndarray, grid: int = SUN_GRID) -> np.ndarray:
    """Bilinear lookup of a (grid², …) table at the object-frame sun direction (numpy mirror
    of the shader's ``lod_sun_weights``)."""
    g = (hemi_oct_encode(np.asarray(sun_obj, np.float64)) * 0.5 + 0.5) * (grid - 1)
    c = np.clip(np.floor(g), 0, grid - 2).astype(int)
    w = np.clip(g - c, 0.0, 1.0)
    out = 0.0
    for dj in (0, 1):
        for di in (0, 1):
            wk = (w[0] if di else 1 - w[0]) * (w[1] if dj else 1 - w[1])
            out = out + wk * table[(c[1] + dj) * grid + c[0] + di]
    return out


def _material_light(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Per material: luminance of its albedo (base colour × the texture's mean over opaque
    texels) and of its transmittance."""
    rho, tau = [], []
    for m in mesh.materials:
        base = float(np.asarray(m.base_color)[:3] @ LUMA)
        img = getattr(m, "color_texture", None)
        if img is not None:
            a = np.asarray(img, np.float64)
            if a.dtype.kind in "ui" or a.max() > 1.5:
                a = a / 255.0
            if a.ndim == 3 and a.shape[2] == 4:
                keep = a[..., 3] >= max(float(m.alpha_cutoff), 0.01)
                rgb = a[..., :3][keep] if keep.any() else a[..., :3].reshape(-1, 3)
            else:
                rgb = a.reshape(-1, a.shape[-1])[:, :3] if a.ndim == 3 else a.reshape(-1, 1)
            tex = float(np.mean(rgb @ LUMA[: rgb.shape[1]] / LUMA[: rgb.shape[1]].sum()))
            base *= tex
        rho.append(base)
        tau.append(float(np.asarray(m.transmittance)[:3] @ LUMA))
    return np.array(rho), np.array(tau)


class _Surface:
    """First hits of a ray bundle on a model: points, normals facing the ray, material."""

    def __init__(self, caster, mesh, origins, dirs):
        h = caster.intersect(origins, dirs)
        self.hit = h.prim >= 0
        prim = h.prim[self.hit]
        d = dirs[self.hit].astype(np.float64)
        self.points = origins[self.hit] + d * h.t[self.hit, None]
        n = mesh.face_normals[prim].astype(np.float64)
        self.normals = np.where(np.sum(n * d, axis=1, keepdims=True) > 0, -n, n)
        self.material = mesh.face_material[prim]
        self.eps = 1e-4 * mesh.scale

    def visibility(self, caster, sun: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cos of the sun on the side met, visible) per hit; shadow rays start a hair off
        the surface on the sun's side."""
        cos = self.normals @ sun
        side = np.where(cos >= 0, 1.0, -1.0)[:, None]
        o = (self.points + side * self.normals * self.eps).astype(np.float32)
        d = np.broadcast_to(sun.astype(np.float32), o.shape)
        return cos, ~caster.occluded(o, np.ascontiguousarray(d))


def seen_sun_light(model: PlantModel, center, radius, dirs: np.ndarray) -> np.ndarray:
    """(2, S): the sun's diffuse light (luminance) summed over what ``VIEWS`` orthographic
    viewers see of ``model``, per unit sun direction ``dirs`` (S, 3); [0] self-shadowed (a
    shadow ray per hit through the model), [1] unshadowed."""
    from lumifolia.transfer.geometry import flatten
    from lumifolia.transfer.raycast import caster_for_mesh
    from lumifolia.transfer.seen import view_rays

    mesh = flatten(model)
    caster = caster_for_mesh(mesh)
    o, d = view_rays(np.asarray(center, np.float64), float(radius), VIEWS, RAYS)
    surf = _Surface(caster, mesh, o, d)
    rho, tau = _material_light(mesh)
    r, t = rho[surf.material], tau[surf.material]
    out = np.zeros((2, len(dirs)))
    for k, sun in enumerate(np.asarray(dirs, np.float64)):
        cos, vis = surf.visibility(caster, sun)
        light = np.where(cos > 0, cos * r, -cos * t)
        out[:, k] = float(np.sum(light * vis)), float(np.sum(light))
    return out


def _key(level0: PlantModel, level: PlantModel) -> str:
    from lumifolia.lod.impostor import impostor_hash

    h = Hasher().add_json(["lod-sun-gain", VERSION, SUN_GRID, VIEWS, RAYS])
    # content hashes of geometry and materials
    h.add_json([impostor_hash(level0, 2, 16, None), impostor_hash(level, 2, 16, None)])
    return h.hexdigest()[:24]


def sun_gain_table(level0: PlantModel, level: PlantModel, cache_dir=None) -> np.ndarray:
    """(2, SUN_GRID²) float32: S_0(l) / S_level(l) over the grid's sun directions, [0]
    self-shadowed, [1] unshadowed (cached under <cache>/lod/); 1 where the coarser level sees
    almost no sun."""
    from pathlib import Path

    from lumifolia.transfer.seen import bounding_sphere_of

    if level is level0:
        return np.ones((2, SUN_GRID * SUN_GRID), np.float32)
    root = (default_cache_dir() if cache_dir is None else Path(cache_dir)) / "lod"
    path = root / f"sun_gain_{_key(level0, level)}.npz"
    data = load_npz_or_heal(path, "sun gain table")
    if data is not None and "gain" in data:
        return np.asarray(data["gain"], np.float32)
    c, r = bounding_sphere_of(level0)
    dirs = sun_directions()
    s0 = seen_sun_light(level0, c, r, dirs)
    s1 = seen_sun_light(level, c, r, dirs)
    ok = s1 > MIN_LIGHT * max(float(s0.max()), 1e-12)
    gain = np.where(ok, s0 / np.where(ok, s1, 1.0), 1.0).astype(np.float32)
    root.mkdir(parents=True, exist_ok=True)
    atomic_save_npz(path, gain=gain, s0=s0, s1=s1)
    return gain


def texel_sun_visibility(
    model: PlantModel,
    center,
    radius: float,
    grid: int,
    res: int,
    sub: int = 2,
    return_cover: bool = False,
):
    """(SUN_GRID², grid²·res², ) float32 per impostor view and texel (res² per view, the view
    tiles laid out as the atlas: row j·res + y, column i·res + x, returned as (S, H, W)): the
    visibility of the sun from level 0's surface that texel sees, |n·l|-weighted mean over its
    sub² rays; texels that see nothing take 1 (never drawn). ``return_cover``: also the (H, W)
    fraction of each texel's rays that met the surface."""
    from lumifolia.transfer.geometry import flatten
    from lumifolia.transfer.raycast import caster_for_mesh

    mesh = flatten(model)
    caster = caster_for_mesh(mesh)
    f, rt, up = frame_bases(grid)
    n = res * sub
    g = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    gx, gy = np.meshgrid(g, g, indexing="xy")  # [y, x]; capture's v grows upwards
    c = np.asarray(center, np.float64)
    origins = []
    for k in range(grid * grid):
        o = c + 2.0 * radius * f[k] + radius * (gx[..., None] * rt[k] + gy[..., None] * up[k])
        origins.append(o)
    o = np.stack(origins).reshape(-1, 3).astype(np.float32)  # (views, n, n)
    d = np.repeat(-f, n * n, axis=0).astype(np.float32)
    surf = _Surface(caster, mesh, o, d)
    dirs = sun_directions()
    out = np.ones((len(dirs), grid, grid, res, res), np.float32)
    idx = np.flatnonzero(surf.hit)
    view = idx // (n * n)
    y = (idx % (n * n)) // n // sub
    x = (idx % n) // sub
    flat = ((view * res) + y) * res + x
    size = grid * grid * res * res
    for s, sun in enumerate(dirs):
        cos, vis = surf.visibility(caster, sun)
        w = np.abs(cos) + 1e-3  # the light it gates; a hair for texels seen edge-on
        num = np.bincount(flat, w * vis, size)
        den = np.bincount(flat, w, size)
        v = np.where(den > 0, num / np.maximum(den, 1e-12), 1.0)
        out[s] = v.reshape(grid, grid, res, res)
    # tiles into the atlas layout: view k = j·grid + i at rows j·res.., columns i·res..
    tiles = out.transpose(0, 1, 3, 2, 4).reshape(len(dirs), grid * res, grid * res)
    if not return_cover:
        return tiles
    cover = np.bincount(flat, None, size).reshape(grid, grid, res, res) / (sub * sub)
    return tiles, cover.transpose(0, 2, 1, 3).reshape(grid * res, grid * res)
