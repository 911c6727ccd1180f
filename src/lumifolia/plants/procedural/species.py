"""Built-in procedural species: broadleaf, conifer, shrub, grass.

Each builder takes a seed and keyword parameters (at least ``height`` and
``leaf_density``; ``lod`` is the simplification level used by
:func:`lumifolia.plants.simplify`: each level quarters the leaf count and doubles
the leaf length — same total leaf area — and cuts branch segments and sides).
Geometry is deterministic for a seed; textures depend only on the species (one
set shared by all instances, so scenes upload them once).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.limits import check_limit
from lumifolia.materials import Material, SchlickParams, finish_material
from lumifolia.plants.mesh import make_part
from lumifolia.plants.model import PlantModel
from lumifolia.plants.normalmap import normal_map_from_color
from lumifolia.plants.procedural.leaves import leaf_quads
from lumifolia.plants.procedural.stems import LevelSpec, StemBatch, grow, grow_children, tube_mesh
from lumifolia.plants.textures import bark_texture, grass_texture, leaf_atlas, needle_texture

#: Leaf triangles of each tree species at leaf_density 1 (rounded up from list_species), for the
#: limit check before building.
LEAF_TRIANGLES_AT_DENSITY_1 = {"broadleaf": 75_000, "conifer": 9_000, "shrub": 5_000}

BARK_NORMAL_STRENGTH = 6.0
LEAF_NORMAL_STRENGTH = 6.0


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@lru_cache(maxsize=8)
def _bark_textures(kind: str):
    if kind == "birchlike":
        col = bark_texture(seed=11, color=(0.30, 0.28, 0.25), furrow_color=(0.05, 0.045, 0.04))
    elif kind == "conifer":
        col = bark_texture(seed=12, color=(0.13, 0.075, 0.05), furrow_color=(0.035, 0.022, 0.016))
    else:
        col = bark_texture(seed=10)
    return _ro(col), _ro(normal_map_from_color(col, BARK_NORMAL_STRENGTH))


@lru_cache(maxsize=8)
def _leaf_textures(kind: str):
    if kind == "needle":
        col = needle_texture(seed=21)
    elif kind == "grass":
        col = grass_texture(seed=22)
    elif kind == "shrub":
        col = leaf_atlas(
            seed=23,
            size=256,
            aspect=0.36,
            greens=[
                (0.04, 0.10, 0.025),
                (0.05, 0.12, 0.03),
                (0.035, 0.09, 0.03),
                (0.06, 0.11, 0.025),
            ],
        )
    else:
        col = leaf_atlas(seed=20)
    return _ro(col), _ro(normal_map_from_color(col, LEAF_NORMAL_STRENGTH, alpha_cutoff=0.5))


def bark_material(name: str = "bark", texture: str = "default") -> Material:
    col, nrm = _bark_textures(texture)
    m = Material(
        name=name,
        kind="bark",
        base_color=np.ones(3, np.float32),
        color_texture=col,
        normal_texture=nrm,
        texture_files=[f"procedural:bark/{texture}"],
    )
    m.provenance["kind"] = "species"
    m.provenance["kind_reason"] = "built-in procedural species"
    return finish_material(m)


def leaf_material(
    name: str = "leaves",
    texture: str = "broadleaf",
    *,
    translucency: float | None = None,
    schlick: SchlickParams | None = None,
) -> Material:
    col, nrm = _leaf_textures(texture)
    m = Material(
        name=name,
        kind="leaf",
        base_color=np.ones(3, np.float32),
        color_texture=col,
        normal_texture=nrm,
        texture_files=[f"procedural:leaf/{texture}"],
        alpha_mode="MASK",
        alpha_cutoff=0.5,
        double_sided=True,
    )
    m.provenance["kind"] = "species"
    m.provenance["kind_reason"] = "built-in procedural species"
    if schlick is not None:
        m.schlick = schlick
        m.provenance.update(roughness="species", isotropy="species", f0="species")
    return finish_material(m, translucency_strength=translucency)


def _stems_part(batches: list[tuple[StemBatch, int]], material: Material, name: str):
    pos, nrm, uv, faces, off = [], [], [], [], 0
    for b, sides in batches:
        if b is None or b.count == 0:
            continue
        p, n, u, f = tube_mesh(b, sides)
        pos.append(p)
        nrm.append(n)
        uv.append(u)
        faces.append(f + off)
        off += p.shape[0]
    return make_part(
        material,
        np.concatenate(pos),
        np.concatenate(faces),
        np.concatenate(nrm),
        np.concatenate(uv),
        source=name,
        drop_degenerate=False,
    )


def _leaf_part(quads, material: Material, name: str):
    pos, nrm, uv, faces, _ = quads
    return make_part(material, pos, faces, nrm, uv, source=name, drop_degenerate=False)


def _merge_quads(*qs):
    pos, nrm, uv, faces, area, off = [], [], [], [], [], 0
    for q in qs:
        pos.append(q[0])
        nrm.append(q[1])
        uv.append(q[2])
        faces.append(q[3] + off)
        area.append(q[4])
        off += q[0].shape[0]
    return (
        np.concatenate(pos),
        np.concatenate(nrm),
        np.concatenate(uv),
        np.concatenate(faces),
        np.concatenate(area),
    )


def _lod_int(v: int, lod: int, floor: int) -> int:
    return max(floor, int(round(v / (1.5**lod))))


def _model(name: str, parts, seed: int, params: dict, leaf_area: float, kind: str) -> PlantModel:
    return PlantModel(
        name=name,
        parts=parts,
        source=None,
        meta={
            "species": name,
            "kind": kind,
            "seed": seed,
            "params": params,
            "leaf_area_m2": float(leaf_area),
            "procedural": True,
        },
    )


# --- broadleaf ---------------------------------------------------------------------------------


def build_broadleaf(
    seed: int = 0,
    *,
    height: float = 12.0,
    leaf_density: float = 1.0,
    leaf_size: float = 0.2,
    branches: int = 34,
    crown_start: float = 0.3,
    lod: int = 0,
) -> PlantModel:
    """A deciduous tree (beech/oak-like): trunk, 3 branch levels, leaves on the twigs.

    Level-1 lengths follow a dome (longest branches in the lower-middle crown); branches
    bend upwards, twigs droop slightly. About 180k triangles at the defaults.
    """
    params = dict(
        height=height,
        leaf_density=leaf_density,
        leaf_size=leaf_size,
        branches=branches,
        crown_start=crown_start,
        lod=lod,
    )
    rng = np.random.default_rng(seed)
    h = float(height)
    trunk = grow(
        np.zeros((1, 3)),
        np.array([[rng.normal(0, 0.04), 1.0, rng.normal(0, 0.04)]]),
        np.array([h * 0.92]),
        np.array([h * 0.021]),
        _lod_int(14, lod, 4),
        0.0,
        0.12,
        0.85,
        rng,
        0,
        flare=0.6,
    )
    l1 = LevelSpec(
        count=branches,
        start=crown_start,
        end=0.97,
        length=0.5,
        down=70,
        down_end=35,
        down_v=10,
        tropism=0.9,
        wobble=0.35,
        segments=_lod_int(9, lod, 3),
        sides=_lod_int(9, lod, 4),
        radius_ratio=0.9,
        taper=0.85,
        min_radius=0.02,
    )
    l2 = LevelSpec(
        count=17,
        start=0.18,
        end=0.98,
        length=0.45,
        down=50,
        down_v=12,
        rotate=140,
        tropism=0.3,
        wobble=0.35,
        segments=_lod_int(5, lod, 2),
        sides=_lod_int(5, lod, 3),
        radius_ratio=0.75,
        taper=0.85,
        min_radius=0.008,
    )
    l3 = LevelSpec(
        count=15,
        start=0.15,
        end=1.0,
        length=0.4,
        down=45,
        down_v=15,
        rotate=150,
        tropism=-0.1,
        wobble=0.3,
        segments=2 if lod == 0 else 1,
        sides=3,
        radius_ratio=0.7,
        taper=0.8,
        min_radius=0.0035,
    )

    def len1(pidx, t, r):
        u = (t - l1.start) / (l1.end - l1.start)
        shape = 0.3 + 0.7 * np.sin(np.pi * (0.2 + 0.8 * u))
        return h * l1.length * shape * (1 + l1.length_v * r.uniform(-1, 1, t.size))

    b1 = grow_children(trunk, l1, rng, len1)

    def len2(pidx, t, r):
        jitter = 1 + 0.2 * r.uniform(-1, 1, t.size)
        return b1.lengths[pidx] * l2.length * (1.0 - 0.55 * t) * jitter

    b2 = grow_children(b1, l2, rng, len2)

    def len3(pidx, t, r):
        return np.minimum(b2.lengths[pidx] * l3.length * (1.0 - 0.4 * t), 0.9) * (
            1 + 0.25 * r.uniform(-1, 1, t.size)
        )

    levels = [(trunk, 16 if lod == 0 else _lod_int(16, lod, 6)), (b1, l1.sides), (b2, l2.sides)]
    twigs = grow_children(b2, l3, rng, len3) if lod < 2 else None  # twigs go at level 2
    if twigs is not None:
        levels.append((twigs, l3.sides))
    leaf_bearers = twigs if twigs is not None else b2
    per = 22.0 * leaf_density / (4.0**lod) * (1.0 if twigs is not None else 6.0)
    size = leaf_size * (2.0**lod)
    center = (0.0, 0.0, 0.0)
    quads = leaf_quads(
        leaf_bearers,
        rng,
        per_twig=per,
        size=size,
        center=center,
        start=0.15 if twigs is not None else 0.4,
    )
    if twigs is not None:  # a few leaves straight on the level-2 tips
        quads = _merge_quads(
            quads,
            leaf_quads(
                b2, rng, per_twig=3.0 * leaf_density / 4.0**lod, size=size, start=0.8, center=center
            ),
        )
    parts = [
        _stems_part(levels, bark_material("bark"), "broadleaf"),
        _leaf_part(quads, leaf_material("leaves"), "broadleaf"),
    ]
    return _model("broadleaf", parts, seed, params, quads[4].sum(), "tree")


# --- conifer -----------------------------------------------------------------------------------


def build_conifer(
    seed: int = 0,
    *,
    height: float = 10.0,
    leaf_density: float = 1.0,
    spray_size: float = 0.55,
    whorls: int = 22,
    lod: int = 0,
) -> PlantModel:
    """A spruce/fir-like conifer: straight trunk, whorls of near-horizontal branches that get
    shorter towards the top (cone), side branchlets, needle sprays as cut-out quads."""
    params = dict(
        height=height, leaf_density=leaf_density, spray_size=spray_size, whorls=whorls, lod=lod
    )
    rng = np.random.default_rng(seed)
    h = float(height)
    trunk = grow(
        np.zeros((1, 3)),
        np.array([[0.0, 1.0, 0.0]]),
        np.array([h]),
        np.array([h * 0.016]),
        _lod_int(16, lod, 4),
        0.0,
        0.02,
        0.97,
        rng,
        0,
        flare=0.4,
    )
    per_whorl = 5
    l1 = LevelSpec(
        count=whorls * per_whorl,
        start=0.12,
        end=0.98,
        length=0.0,
        down=95,
        down_end=60,
        down_v=8,
        rotate=360.0 / per_whorl + 360.0 / per_whorl / 2.0,
        rotate_v=10,
        tropism=0.15,
        wobble=0.12,
        segments=_lod_int(6, lod, 2),
        sides=_lod_int(5, lod, 3),
        radius_ratio=1.2,
        taper=0.9,
        min_radius=0.008,
    )

    def len1(pidx, t, r):
        u = (t - l1.start) / (l1.end - l1.start)
        return h * (0.36 * (1.0 - u) ** 1.05 + 0.04) * (1 + 0.15 * r.uniform(-1, 1, t.size))

    b1 = grow_children(trunk, l1, rng, len1)
    l2 = LevelSpec(
        count=18,
        start=0.1,
        end=0.95,
        length=0.3,
        down=60,
        down_v=10,
        rotate=180,
        tropism=-0.05,
        wobble=0.2,
        segments=2,
        sides=3,
        radius_ratio=0.6,
        taper=0.8,
        min_radius=0.003,
    )

    def len2(pidx, t, r):
        return b1.lengths[pidx] * 0.3 * (1.0 - 0.5 * t) * (1 + 0.2 * r.uniform(-1, 1, t.size))

    b2 = grow_children(b1, l2, rng, len2) if lod < 2 else None
    levels = [(trunk, _lod_int(12, lod, 5)), (b1, l1.sides)]
    size = spray_size * 2.0**lod
    per = 7.0 * leaf_density / 4.0**lod
    if b2 is not None:
        levels.append((b2, l2.sides))
        q = _merge_quads(
            leaf_quads(
                b2,
                rng,
                per_twig=per,
                size=size,
                start=0.1,
                petiole_angle=15,
                up_bias=1.0,
                outward_bias=0.2,
                tilt_noise=0.3,
                cell_uv=False,
            ),
            leaf_quads(
                b1,
                rng,
                per_twig=per * 3,
                size=size,
                start=0.3,
                petiole_angle=10,
                up_bias=1.0,
                outward_bias=0.2,
                tilt_noise=0.3,
                cell_uv=False,
            ),
        )
    else:
        q = leaf_quads(
            b1,
            rng,
            per_twig=per * 40,
            size=size,
            start=0.15,
            petiole_angle=25,
            up_bias=1.0,
            outward_bias=0.2,
            tilt_noise=0.3,
            cell_uv=False,
        )
    parts = [
        _stems_part(levels, bark_material("bark", "conifer"), "conifer"),
        _leaf_part(q, leaf_material("needles", "needle", translucency=0.35), "conifer"),
    ]
    return _model("conifer", parts, seed, params, q[4].sum(), "tree")


# --- shrub -------------------------------------------------------------------------------------


def build_shrub(
    seed: int = 0,
    *,
    height: float = 1.6,
    leaf_density: float = 1.0,
    leaf_size: float = 0.085,
    stems: int = 7,
    lod: int = 0,
) -> PlantModel:
    """A multi-stemmed shrub (hazel/privet-like): stems fanning out from the ground,
    two branch levels, small leaves."""
    params = dict(
        height=height, leaf_density=leaf_density, leaf_size=leaf_size, stems=stems, lod=lod
    )
    rng = np.random.default_rng(seed)
    h = float(height)
    k = int(stems)
    ang = rng.uniform(0, 2 * np.pi, k)
    tilt = rng.uniform(0.15, 0.5, k)
    d = np.stack([np.sin(tilt) * np.cos(ang), np.cos(tilt), np.sin(tilt) * np.sin(ang)], axis=1)
    base = np.stack([np.cos(ang), np.zeros(k), np.sin(ang)], axis=1) * 0.04
    main = grow(
        base,
        d,
        h * rng.uniform(0.8, 1.05, k),
        np.full(k, h * 0.012),
        _lod_int(8, lod, 3),
        0.2,
        0.3,
        0.85,
        rng,
        0,
    )
    l1 = LevelSpec(
        count=9,
        start=0.2,
        end=0.95,
        length=0.45,
        down=45,
        down_v=12,
        tropism=0.4,
        wobble=0.35,
        segments=_lod_int(4, lod, 2),
        sides=_lod_int(4, lod, 3),
        radius_ratio=0.8,
        min_radius=0.004,
    )

    def len1(pidx, t, r):
        return main.lengths[pidx] * 0.45 * (1.0 - 0.5 * t) * (1 + 0.2 * r.uniform(-1, 1, t.size))

    b1 = grow_children(main, l1, rng, len1)
    l2 = LevelSpec(
        count=6,
        start=0.2,
        end=1.0,
        length=0.4,
        down=40,
        down_v=12,
        tropism=0.1,
        wobble=0.3,
        segments=2,
        sides=3,
        radius_ratio=0.7,
        min_radius=0.002,
    )

    def len2(pidx, t, r):
        return b1.lengths[pidx] * 0.4 * (1 + 0.2 * r.uniform(-1, 1, t.size))

    b2 = grow_children(b1, l2, rng, len2) if lod < 2 else None
    levels = [(main, _lod_int(6, lod, 3)), (b1, l1.sides)]
    size = leaf_size * 2.0**lod
    per = 14.0 * leaf_density / 4.0**lod
    if b2 is not None:
        levels.append((b2, l2.sides))
        q = leaf_quads(b2, rng, per_twig=per, size=size, start=0.1, petiole_angle=55)
    else:
        q = leaf_quads(b1, rng, per_twig=per * 6, size=size, start=0.2, petiole_angle=55)
    parts = [
        _stems_part(levels, bark_material("bark"), "shrub"),
        _leaf_part(q, leaf_material("leaves", "shrub"), "shrub"),
    ]
    return _model("shrub", parts, seed, params, q[4].sum(), "shrub")


# --- grass -------------------------------------------------------------------------------------


def build_grass(
    seed: int = 0,
    *,
    height: float = 0.45,
    leaf_density: float = 1.0,
    blades: int = 120,
    blade_width: float = 0.012,
    segments: int = 8,
    lod: int = 0,
) -> PlantModel:
    """A grass tuft: tapered, curved blades fanning out from a small clump (≈2k triangles).

    Each blade is a strip of ``segments`` quads whose width tapers to 10 % at the tip and
    which bends outwards under its weight (parabolic droop). The whole tuft is one leaf
    material (double-sided, translucent)."""
    params = dict(
        height=height,
        leaf_density=leaf_density,
        blades=blades,
        blade_width=blade_width,
        segments=segments,
        lod=lod,
    )
    # refused, not capped (issue 16): checked before any array is made
    check_limit(
        "blades", float(blades) * float(leaf_density), "grass: params.blades × leaf_density"
    )
    check_limit(
        "triangles",
        float(blades) * float(leaf_density) * 2 * max(int(segments), 1),
        "grass: params.blades × segments",
    )
    rng = np.random.default_rng(seed)
    nb = max(4, int(round(blades * leaf_density / (2.0**lod))))
    width_scale = blades * leaf_density / nb  # wider blades keep the area with fewer blades
    seg = max(2, int(round(segments / (1.5**lod))))
    ang = rng.uniform(0, 2 * np.pi, nb)
    r0 = np.sqrt(rng.uniform(0, 1, nb)) * 0.035
    lean = rng.uniform(0.05, 0.55, nb)
    L = height * rng.uniform(0.55, 1.1, nb)
    droop = rng.uniform(0.1, 0.5, nb)
    outward = np.stack([np.cos(ang), np.zeros(nb), np.sin(ang)], axis=1)
    side = np.stack([-np.sin(ang), np.zeros(nb), np.cos(ang)], axis=1)
    twist = rng.uniform(-0.4, 0.4, nb)
    s = np.linspace(0.0, 1.0, seg + 1)[None, :, None]
    up = np.array([0.0, 1.0, 0.0])
    # centre line: rises, leans outwards, droops quadratically
    horiz = (np.sin(lean)[:, None, None] * s + droop[:, None, None] * s**2) * L[:, None, None]
    vert = (np.cos(lean)[:, None, None] * s - 0.5 * droop[:, None, None] * s**2) * L[:, None, None]
    base = np.concatenate([(outward * r0[:, None])[:, None, :]], axis=1)
    centre = base + outward[:, None, :] * horiz + up[None, None, :] * vert
    w = blade_width * width_scale * (1.0 - 0.9 * s[..., 0])
    sidev = (
        side[:, None, :] * np.cos(twist)[:, None, None]
        + outward[:, None, :] * np.sin(twist)[:, None, None] * 0.3
    )
    sidev = sidev / np.linalg.norm(sidev, axis=2, keepdims=True)
    left = centre - sidev * w[..., None] / 2
    right = centre + sidev * w[..., None] / 2
    pos = np.stack([left, right], axis=2)  # (nb, seg+1, 2, 3)
    tang_c = np.gradient(centre, axis=1)
    nrm = np.cross(sidev, tang_c)
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=2, keepdims=True), 1e-12)
    nrm = np.repeat(nrm[:, :, None, :], 2, axis=2)
    uv = np.empty((nb, seg + 1, 2, 2), np.float32)
    uv[..., 0] = np.array([0.0, 1.0])[None, None, :]
    uv[..., 1] = (1.0 - s[..., 0])[:, :, None]
    j = np.arange(seg)
    a = j * 2
    quad = np.stack([a, a + 1, a + 3, a + 2], axis=1)  # left_j, right_j, right_j+1, left_j+1
    tris = np.concatenate([quad[:, [0, 1, 2]], quad[:, [0, 2, 3]]], axis=0)
    per = (seg + 1) * 2
    faces = (tris[None] + (np.arange(nb) * per)[:, None, None]).reshape(-1, 3)
    area = float(
        np.sum(0.5 * (w[:, :-1] + w[:, 1:]) * np.linalg.norm(np.diff(centre, axis=1), axis=2))
    )
    mat = leaf_material("blades", "grass", translucency=0.6)
    part = make_part(
        mat,
        pos.reshape(-1, 3),
        faces,
        nrm.reshape(-1, 3),
        uv.reshape(-1, 2),
        source="grass",
        drop_degenerate=False,
    )
    return _model("grass", [part], seed, params, area, "grass")


@dataclass(frozen=True)
class SpeciesInfo:
    name: str
    kind: str
    build: Callable[..., PlantModel]
    description: str


BUILTIN: dict[str, SpeciesInfo] = {
    "broadleaf": SpeciesInfo(
        "broadleaf", "tree", build_broadleaf, "deciduous broadleaf tree, Weber & Penn-style, 12 m"
    ),
    "conifer": SpeciesInfo("conifer", "tree", build_conifer, "spruce-like conifer, 10 m"),
    "shrub": SpeciesInfo("shrub", "shrub", build_shrub, "multi-stemmed shrub, 1.6 m"),
    "grass": SpeciesInfo("grass", "grass", build_grass, "grass tuft, 0.45 m"),
}


def build_builtin(name: str, seed: int = 0, **params) -> PlantModel:
    info = BUILTIN.get(name)
    if info is None:
        raise LumifoliaError(f"unknown species {name!r}; built-in species: {', '.join(BUILTIN)}")
    for k, v in params.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool) and not np.isfinite(v):
            raise LumifoliaError(f"species {name!r}: parameter {k} = {v} is not a finite number")
        if (
            k in ("height", "leaf_density", "leaf_size", "blades", "segments")
            and isinstance(v, (int, float))
            and v <= 0
        ):
            raise LumifoliaError(f"species {name!r}: parameter {k} must be > 0, got {v}")
    density = params.get("leaf_density", 1.0)
    if name != "grass" and isinstance(density, (int, float)):
        # leaf count scales with leaf_density: estimate the triangles before building
        check_limit(
            "triangles",
            LEAF_TRIANGLES_AT_DENSITY_1[name] * float(density),
            f"species {name!r}: params.leaf_density = {density}",
        )
    try:
        return info.build(int(seed), **params)
    except TypeError as exc:
        raise LumifoliaError(f"species {name!r}: bad parameters ({exc})") from None
