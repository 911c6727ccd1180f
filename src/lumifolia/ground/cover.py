"""Dense ground cover near the viewer (issue 14 item 3), the numpy half: patch meshes and
the per-frame placement.

A *patch* is one square metre of grass blades and a few small herbs (a PlantModel with one
two-sided leaf part). A few seeded variants tile the ground on a 1 m grid around the eye:
each grid cell gets a variant and a quarter turn from an integer hash of the cell (the same
cell always looks the same, so nothing crawls as the camera moves), is kept with the
probability of its ground classes' densities (:class:`CoverSettings`, per class from the
scene), sheared onto the terrain's slope, and dissolved by the renderer's screen-door dither
between ``fade_start`` and ``radius`` (fraction kept = 1 − smoothstep), so the cover ends
without an edge and what is left is the ground material's grass.

The transfer of a patch (its PRT) is computed on 3 × 3 copies of it over a ground plane
and kept for the centre copy: the blades near a patch's border are shaded by the
neighbours' blades and the soil below, as in the middle of a meadow.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.ground.classes import CLASS_INDEX, GROUND_CLASSES
from lumifolia.materials import Material, SchlickParams
from lumifolia.plants.model import MeshPart, PlantModel

PATCH_M = 1.0  # side of one patch (the grid cell)
DEFAULT_DENSITY = {"grass": 1.0, "soil": 0.15, "rock": 0.0, "forest_floor": 0.35}
# Per-blade level of detail (outer edge / radius, blades × the base density, segments a blade):
# 4× the blades (half as wide, two segments) within a quarter of the radius, 3× (√3-thinner,
# one triangle each) to 55 %, then the base patch's density and blade area (the sward table's,
# docs/look.md §11), one triangle each, to the radius — with the defaults (30 m, 240 blades/m²)
# 960 / 720 / 240 blades per m², ≈ 1.13 M blades in the disk. Why not more: on llvmpipe the
# cover's cost is per blade drawn (half geometry, half the per-vertex light), and 1.13 M is what
# fits issue 14's 30 % of the meadow's frame (bench_look.py; 2.4 M cost ≈ 1.6×).
DEFAULT_RINGS = ((0.25, 4.0, 2), (0.55, 3.0, 1), (1.0, 1.0, 1))

# Blade colours (linear albedo): a green sward with dry and yellow-green blades mixed in;
# leaf reflectance of grasses ≈ 0.05–0.10 red, 0.12–0.20 green, 0.03–0.06 blue in the
# visible (Asner 1998, Remote Sens. Environ. 64, Fig. 2). Herb leaves darker, a few flowers.
# The whole palette × 1.1: measured on the default stage (480 × 320, sun and sky of the
# shipped HDR), the cover's mean luminance was 0.90–0.93 of the bare grass material's in the
# band where it dissolves, 0.93–0.95 with it (blades stand, the ground lies: less sun), and
# the dissolve spreads the rest over 7 m: a gradient, no step.
BLADE_COLOURS = 1.1 * np.array(
    [
        [0.070, 0.170, 0.040],
        [0.085, 0.195, 0.045],
        [0.060, 0.150, 0.035],
        [0.110, 0.200, 0.055],  # yellow-green
        [0.170, 0.180, 0.080],  # dry
    ],
    np.float32,
)
HERB_COLOURS = np.array([[0.055, 0.140, 0.040], [0.060, 0.155, 0.045]], np.float32)
# flower heads: buttercup yellow, daisy white, clover pink, a pale violet (linear albedo)
FLOWER_COLOURS = np.array(
    [[0.55, 0.42, 0.06], [0.62, 0.62, 0.58], [0.42, 0.20, 0.30], [0.30, 0.25, 0.45]], np.float32
)
# chance that a herb flowers, by patch variant: flowers come in clumps of cells, not one
# every square metre
FLOWER_CHANCE = (0.75, 0.2, 0.0)
FLOWER_SIDES = 6
TRANSLUCENCY = 0.45
TRANSLUCENCY_COLOUR = (0.18, 0.42, 0.07)


@dataclass(frozen=True)
class CoverSettings:
    """What the scene asks for (``[ground_cover]`` of a scene file, else these defaults).

    radius: metres from the eye that get cover; fade_start: where the
    dissolve begins; density: per ground class the fraction of cells that hold a patch;
    blades: grass blades per patch (per m²); herbs: herbs per patch; variants: distinct
    patches; seed: of the patches and the cell hash; rings: per-blade level of detail by
    distance, ((outer edge / radius, blades × m[, segments a blade]), …) from the eye outwards
    (the last edge 1; without segments: 1 where m ≤ 0.5, else 2).
    """

    radius: float = 30.0
    fade_start: float = 20.0
    density: dict = field(default_factory=lambda: dict(DEFAULT_DENSITY))
    blades: int = 240
    herbs: int = 4
    variants: int = 3
    seed: int = 0
    rings: tuple = DEFAULT_RINGS

    def ring_patches(self) -> list[tuple[int, float, int]]:
        """Per ring (blades kept, width scale, segments): ring k holds the first ``blades ·
        m_k`` blades of its variant's densest patch (nested: a cell changing ring loses or
        gains blades, the others stay), widths scaled so that the blades' cover stays that of
        ``blades`` blades (the sward BRDF's measurement) — except nearer than the base ring,
        where the extra blades add cover (√ scaling); one segment (one triangle) a blade where
        the ring has at most half the base density."""
        out = []
        for ring in self.rings:
            m = ring[1]
            keep = max(1, int(round(self.blades * m)))
            width = 1.0 / m if m < 1.0 else 1.0 / np.sqrt(m)
            segments = int(ring[2]) if len(ring) > 2 else (1 if m <= 0.5 else 2)
            out.append((keep, float(width), segments))
        return out

    def blades_max(self) -> int:
        return max(keep for keep, _, _ in self.ring_patches())

    def density_vector(self) -> np.ndarray:
        d = np.zeros(len(GROUND_CLASSES))
        for name, value in self.density.items():
            if name not in CLASS_INDEX:
                raise LumifoliaError(
                    f"ground_cover density: unknown ground class {name!r} "
                    f"(one of {', '.join(CLASS_INDEX)})"
                )
            d[CLASS_INDEX[name]] = float(value)
        return d


def palette_texture() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A 16 × 1 RGBA colour strip (blades, herbs, flowers) and each group's texel u's."""
    cols = np.concatenate([BLADE_COLOURS, HERB_COLOURS, FLOWER_COLOURS])
    tex = np.ones((1, 16, 4), np.float32)
    tex[0, : len(cols), :3] = cols
    u = (np.arange(16) + 0.5) / 16.0
    nb, nh = len(BLADE_COLOURS), len(HERB_COLOURS)
    return tex, {"blade": u[:nb], "herb": u[nb : nb + nh], "flower": u[nb + nh : len(cols)]}


def cover_material() -> Material:
    tex, _ = palette_texture()
    return Material(
        name="ground_cover",
        kind="leaf",
        base_color=np.ones(3, np.float32),
        color_texture=tex,
        double_sided=True,
        translucency=TRANSLUCENCY,
        translucency_color=np.asarray(TRANSLUCENCY_COLOUR, np.float32),
        schlick=SchlickParams(roughness=0.45, f0=0.03),
    )


def _strips(base, up, side, widths, heights, lean, segments):
    """Tapered blades: (N,) bases (N,3), width direction (N,3), per-blade width/height and
    lean vector (N,3) (tip offset per metre of height, bent quadratically) → positions
    (N, 2·segments+1, 3) and triangle indices (N·(2·segments−1), 3)."""
    n = base.shape[0]
    t = np.linspace(0.0, 1.0, segments + 1)  # 0 base … 1 tip
    rows = []
    for k, tk in enumerate(t):
        centre = base + up * (heights * tk)[:, None] + lean * (heights * tk * tk)[:, None]
        if k < segments:
            half = (widths * (1.0 - tk) * 0.5)[:, None] * side
            rows += [centre - half, centre + half]
        else:
            rows.append(centre)
    pos = np.stack(rows, 1)  # (N, 2·segments+1, 3)
    per = pos.shape[1]
    tri = []
    for k in range(segments - 1):
        a, b, c, d = 2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3
        tri += [(a, b, d), (a, d, c)]
    tri.append((2 * segments - 2, 2 * segments - 1, 2 * segments))
    tri = np.asarray(tri)
    faces = (np.arange(n)[:, None, None] * per + tri[None]).reshape(-1, 3)
    return pos, faces


def patch_model(
    variant: int = 0,
    blades: int = 240,
    herbs: int = 4,
    seed: int = 0,
    keep: int | None = None,
    width_scale: float = 1.0,
    segments: int = 2,
) -> PlantModel:
    """One square-metre patch centred on the origin (x, z in [−0.5, 0.5]), y up.

    keep: only the first ``keep`` of the ``blades`` drawn blades (a level of detail: the same
    blades as the full patch, fewer), width_scale: their widths ×, segments: per blade."""
    rng = np.random.default_rng([seed, variant, 14])
    _, palette_u = palette_texture()
    up = np.array([0.0, 1.0, 0.0])
    # grass: blades 12–38 cm, 8–14 mm wide at the base, leaning up to ~30°
    base = np.column_stack(
        [rng.uniform(-0.5, 0.5, blades), np.zeros(blades), rng.uniform(-0.5, 0.5, blades)]
    )
    az = rng.uniform(0, 2 * np.pi, blades)
    side = np.column_stack([np.cos(az), np.zeros(blades), np.sin(az)])
    facing = np.column_stack([-np.sin(az), np.zeros(blades), np.cos(az)])
    heights = rng.uniform(0.12, 0.38, blades)
    widths = rng.uniform(0.008, 0.014, blades)
    lean = facing * rng.uniform(0.0, 0.55, blades)[:, None]
    colour = rng.choice(palette_u["blade"], blades)
    k = blades if keep is None else int(min(max(keep, 1), blades))
    base, side, facing, heights, lean, colour = (
        a[:k] for a in (base, side, facing, heights, lean, colour)
    )
    widths = widths[:k] * float(width_scale)
    bp, bf = _strips(base, up, side, widths, heights, lean, segments=int(segments))
    bn = np.broadcast_to((facing + 0.5 * up)[:, None, :], bp.shape)
    bu = np.broadcast_to(colour[:, None], bp.shape[:2])
    parts_p, parts_n, parts_u, parts_f = (
        [bp.reshape(-1, 3)],
        [bn.reshape(-1, 3)],
        [bu.ravel()],
        [bf],
    )
    offset = bp.shape[0] * bp.shape[1]
    # herbs: a rosette of 5 broad leaves (10–16 cm), now and then a flower on a stalk
    for _h in range(herbs):
        c = np.array([rng.uniform(-0.45, 0.45), 0.0, rng.uniform(-0.45, 0.45)])
        k = 5
        a = rng.uniform(0, 2 * np.pi) + np.arange(k) * 2 * np.pi / k
        out = np.column_stack([np.cos(a), np.zeros(k), np.sin(a)])
        side_h = np.column_stack([-np.sin(a), np.zeros(k), np.cos(a)])
        length = rng.uniform(0.10, 0.16, k)
        grow = out * 0.9 + up * 0.35  # mostly outwards: a rosette, not a tuft
        hp, hf = _strips(
            c + out * 0.01,
            grow,
            side_h,
            rng.uniform(0.035, 0.05, k),
            length,
            -up * 0.3,  # the tips droop
            segments=2,
        )
        face_n = np.cross(side_h, grow)
        face_n /= np.linalg.norm(face_n, axis=1, keepdims=True)
        hn = np.broadcast_to(face_n[:, None, :], hp.shape)
        u = rng.choice(palette_u["herb"])
        parts_p.append(hp.reshape(-1, 3))
        parts_n.append(hn.reshape(-1, 3))
        parts_u.append(np.full(hp.shape[0] * hp.shape[1], u))
        parts_f.append(hf + offset)
        offset += hp.shape[0] * hp.shape[1]
        if rng.uniform() < FLOWER_CHANCE[variant % len(FLOWER_CHANCE)]:
            # a flower head on a stalk: a small disc (a fan of FLOWER_SIDES triangles) of
            # varied size, tilted off the horizontal. Why not one quad: equal horizontal
            # squares read as confetti in the first frame, not as flowers.
            top = c + up * rng.uniform(0.15, 0.32)
            r = rng.uniform(0.008, 0.017)
            tilt = rng.normal(0.0, 0.35, 2)
            n_f = np.array([tilt[0], 1.0, tilt[1]])
            n_f /= np.linalg.norm(n_f)
            e1 = np.cross(n_f, [0.0, 0.0, 1.0])
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(e1, n_f)
            t = rng.uniform(0, 2 * np.pi) + np.arange(FLOWER_SIDES) * 2 * np.pi / FLOWER_SIDES
            rim = top + r * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)
            parts_p.append(np.vstack([top, rim]))
            parts_n.append(np.tile(n_f, (FLOWER_SIDES + 1, 1)))
            parts_u.append(np.full(FLOWER_SIDES + 1, rng.choice(palette_u["flower"])))
            i = np.arange(FLOWER_SIDES)
            fan = np.column_stack([np.zeros(FLOWER_SIDES, int), 1 + (i + 1) % FLOWER_SIDES, 1 + i])
            parts_f.append(fan + offset)
            offset += FLOWER_SIDES + 1
    pos = np.concatenate(parts_p).astype(np.float32)
    nrm = np.concatenate(parts_n)
    nrm = (nrm / np.linalg.norm(nrm, axis=1, keepdims=True)).astype(np.float32)
    uu = np.concatenate(parts_u)
    uvs = np.column_stack([uu, np.full_like(uu, 0.5)]).astype(np.float32)
    faces = np.concatenate(parts_f).astype(np.int32)
    tangents = np.tile(np.array([1, 0, 0, 1], np.float32), (pos.shape[0], 1))
    part = MeshPart(cover_material(), pos, nrm, tangents, uvs, faces)
    return PlantModel(
        name=f"ground_cover_{variant}",
        parts=[part],
        meta={"ground_cover": True, "variant": variant, "blades": k, "herbs": herbs},
    )


def tiled_for_transfer(model: PlantModel, ground_albedo=(0.12, 0.24, 0.06)) -> PlantModel:
    """3 × 3 copies of a patch (copy 4 = the centre, unmoved) over a 3 m ground square: the
    transfer of the centre copy's vertices is the patch's inside a meadow."""
    p = model.parts[0]
    copies = []
    for i, (dx, dz) in enumerate((dx, dz) for dz in (-1, 0, 1) for dx in (-1, 0, 1)):
        shift = np.array([dx, 0.0, dz], np.float32) * PATCH_M
        copies.append((p.positions + shift, p.faces + i * p.n_vertices))
    pos = np.concatenate([c[0] for c in copies])
    faces = np.concatenate([c[1] for c in copies])
    n = pos.shape[0]
    blades = MeshPart(
        p.material,
        pos.astype(np.float32),
        np.tile(p.normals, (9, 1)),
        np.tile(p.tangents, (9, 1)),
        np.tile(p.uvs, (9, 1)),
        faces.astype(np.int32),
    )
    s = 1.5 * PATCH_M
    gp = np.array([[-s, -0.002, -s], [s, -0.002, -s], [s, -0.002, s], [-s, -0.002, s]], np.float32)
    soil = MeshPart(
        Material(name="soil", kind="other", base_color=np.asarray(ground_albedo, np.float32)),
        gp,
        np.tile(np.array([0, 1, 0], np.float32), (4, 1)),
        np.tile(np.array([1, 0, 0, 1], np.float32), (4, 1)),
        np.zeros((4, 2), np.float32),
        np.array([[0, 2, 1], [0, 3, 2]], np.int32),
    )
    assert n == 9 * p.n_vertices
    return PlantModel(name=model.name + "_tiled", parts=[blades, soil], meta=dict(model.meta))


# --- per frame --------------------------------------------------------------------------


def _cell_hash(ix: np.ndarray, iz: np.ndarray, seed: int) -> np.ndarray:
    """Wellons's lowbias32 of the cell (uint32): the same cell always gets the same draws."""
    x = ix.astype(np.int64) * 0x8DA6B343 ^ iz.astype(np.int64) * 0xD8163841 ^ (seed * 0x9E3779B9)
    x = (x & 0xFFFFFFFF).astype(np.uint64)
    x ^= x >> np.uint64(16)
    x = (x * np.uint64(0x7FEB352D)) & np.uint64(0xFFFFFFFF)
    x ^= x >> np.uint64(15)
    x = (x * np.uint64(0x846CA68B)) & np.uint64(0xFFFFFFFF)
    x ^= x >> np.uint64(16)
    return x


@dataclass
class CoverPlacement:
    """One frame's patches: per instance the world_from_object, variant, quarter turn and
    fade (fraction kept by the dither; 1 = whole)."""

    matrices: np.ndarray  # (N, 4, 4) float32
    variant: np.ndarray  # (N,) int
    turn: np.ndarray  # (N,) int 0..3
    fade: np.ndarray  # (N,) float32
    cells_considered: int = 0
    ring: np.ndarray | None = None  # (N,) int: CoverSettings.rings index (level of detail)

    def __post_init__(self):
        if self.ring is None:
            self.ring = np.zeros(self.variant.shape, np.int64)


def place_cover(
    eye: np.ndarray,
    settings: CoverSettings,
    height_at,
    gradient_at,
    weights_at,
    visible=None,
) -> CoverPlacement:
    """The patches around ``eye`` for one frame.

    height_at(x, z) → heights (NaN off the terrain), gradient_at(x, z) → (dh/dx, dh/dz),
    weights_at(x, z) → (N, 4) ground-class weights; visible(centres (N,3), radius) → bool
    mask (frustum) or None.
    """
    r = float(settings.radius)
    ex, ez = float(eye[0]), float(eye[2])
    ix0, ix1 = int(np.floor((ex - r) / PATCH_M)), int(np.ceil((ex + r) / PATCH_M))
    iz0, iz1 = int(np.floor((ez - r) / PATCH_M)), int(np.ceil((ez + r) / PATCH_M))
    ix, iz = np.meshgrid(np.arange(ix0, ix1 + 1), np.arange(iz0, iz1 + 1))
    ix, iz = ix.ravel(), iz.ravel()
    cx = (ix + 0.5) * PATCH_M
    cz = (iz + 0.5) * PATCH_M
    dist = np.hypot(cx - ex, cz - ez)
    keep = dist < r  # the dissolve has reached 0 at r: nothing to draw beyond
    ix, iz, cx, cz, dist = ix[keep], iz[keep], cx[keep], cz[keep], dist[keep]
    considered = int(ix.size)
    h = np.asarray(height_at(cx, cz), np.float64)
    # off the terrain, and beyond the radius in 3-D (a camera high above gets no cover)
    dist = np.hypot(dist, float(eye[1]) - np.nan_to_num(h))
    on = np.isfinite(h) & (dist < r)
    ix, iz, cx, cz, dist, h = ix[on], iz[on], cx[on], cz[on], dist[on], h[on]
    if visible is not None and ix.size:
        centres = np.column_stack([cx, h + 0.2, cz])
        vis = np.asarray(visible(centres, 0.75 * PATCH_M), bool)
        ix, iz, cx, cz, dist, h = ix[vis], iz[vis], cx[vis], cz[vis], dist[vis], h[vis]
    hs = _cell_hash(ix, iz, settings.seed)
    u_keep = (hs & np.uint64(0xFFFF)).astype(np.float64) / 65536.0
    density = np.asarray(weights_at(cx, cz), np.float64) @ settings.density_vector()
    sel = u_keep < density
    ix, iz, cx, cz, dist, h, hs = ix[sel], iz[sel], cx[sel], cz[sel], dist[sel], h[sel], hs[sel]
    variant = ((hs >> np.uint64(16)) % np.uint64(max(settings.variants, 1))).astype(np.int64)
    turn = ((hs >> np.uint64(24)) & np.uint64(3)).astype(np.int64)
    t = np.clip((dist - settings.fade_start) / max(r - settings.fade_start, 1e-6), 0.0, 1.0)
    fade = (1.0 - t * t * (3.0 - 2.0 * t)).astype(np.float32)
    # the level of detail: ring by distance, its edges jittered per cell by up to ±0.75 m
    # (a hashed draw, fixed per cell) so no circle shows where the density steps
    edges = np.array([ring[0] for ring in settings.rings], np.float64) * r
    jitter = (((hs >> np.uint64(26)) & np.uint64(0x3F)).astype(np.float64) / 63.0 - 0.5) * 1.5
    ring = np.minimum(np.searchsorted(edges, dist + jitter, side="right"), len(edges) - 1).astype(
        np.int64
    )
    n = ix.size
    gx, gz = (np.asarray(g, np.float64) for g in gradient_at(cx, cz))
    m = np.zeros((n, 4, 4), np.float64)
    c, s = np.cos(turn * np.pi / 2), np.sin(turn * np.pi / 2)
    # world = T(centre) · shear (y += gx·x + gz·z: the patch lies on the slope) · R_y(turn)
    rot = np.zeros((n, 3, 3))
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 1, 1], rot[:, 2, 0], rot[:, 2, 2] = c, s, 1, -s, c
    shear = np.tile(np.eye(3), (n, 1, 1))
    shear[:, 1, 0], shear[:, 1, 2] = gx, gz
    m[:, :3, :3] = shear @ rot
    m[:, 0, 3], m[:, 1, 3], m[:, 2, 3], m[:, 3, 3] = cx, h, cz, 1.0
    return CoverPlacement(m.astype(np.float32), variant, turn, fade, considered, ring)
