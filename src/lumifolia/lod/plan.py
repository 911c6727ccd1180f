"""The per-frame draw plan: which instances of which species are drawn at which level.

Numpy policy only (the renderer draws): bounding spheres of every instance are culled
against the camera frustum and, for the shadow pass, against each light frustum; every
instance gets a (level, fade) from its projected size (:mod:`lumifolia.lod.select`); the
result is one :class:`Batch` per species and level with the species-local instance indices
and the dithered cross-fade (fade, side) of each. Levels a species lacks (no impostor
baked, no simplified mesh) fold onto its coarsest level without a fade.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lumifolia.lod.cull import cull_spheres
from lumifolia.lod.select import LodChoice, LodSettings, projected_size_px, select_lod

CASTER_MIN_LEVEL = (0, 1, 2, 2)  # per cascade: the coarsest caster a small plant may get
# A plant spanning at least this many shadow texels casts at its camera level in every cascade.
# Why: in `lod check` the level-floor per cascade alone put level 1 (and level 0) under
# impostor casters in the far cascades and level 1 under level-1 casters where level 0 got
# level-0 ones: Birch_1 at noon read 1.27 at level 1; with each level casting itself 0.99
# (level-0 casters onto level-1 cards: 0.96, their leaves are elsewhere). See docs/lod_viewer.md.
CASTER_COARSE_BELOW_TEXELS = 96.0


def caster_texels(light_clip: np.ndarray, radii: np.ndarray, tile_px: int) -> np.ndarray:
    """Each bounding sphere's diameter in shadow texels of an orthographic light frustum whose
    clip x spans ``tile_px`` texels (the light's clip matrix scales world x by |row 0|)."""
    sx = float(np.linalg.norm(np.asarray(light_clip, np.float64)[0, :3]))
    return np.asarray(radii, np.float64) * sx * float(tile_px)


@dataclass
class Batch:
    """Instances of species ``species`` drawn at ``level``: species-local ``indices`` (int32),
    ``fade`` and ``side`` (float32) of the screen-door cross-fade (side 0 = the finer level
    of a pair, keeps pixels with dither ≥ fade; side 1 = the coarser, the others)."""

    species: int
    level: int
    indices: np.ndarray
    fade: np.ndarray
    side: np.ndarray

    @property
    def count(self) -> int:
        return int(self.indices.size)


@dataclass
class FramePlan:
    camera: list[Batch]
    casters: list[list[Batch]]  # per light frustum: casters at their (finer) level, no fade
    per_level: list[int]  # instances drawn per level (a cross-fading pair counts twice)
    visible: int
    total: int


@dataclass
class InstanceBounds:
    """World bounding spheres of all instances, species after species (scene order)."""

    centers: np.ndarray  # (N, 3)
    radii: np.ndarray  # (N,)
    species_of: np.ndarray  # (N,) int32
    offsets: np.ndarray  # (S + 1,) first instance of each species
    n_levels: np.ndarray  # (S,) levels each species has

    @classmethod
    def build(
        cls,
        world_from_object: list[np.ndarray],
        centers_obj: list[np.ndarray],
        radii_obj: list[float],
        n_levels: list[int],
    ) -> InstanceBounds:
        cs, rs, sp = [], [], []
        for i, (m, c, r) in enumerate(zip(world_from_object, centers_obj, radii_obj, strict=True)):
            m = np.asarray(m, np.float64).reshape(-1, 4, 4)
            cs.append(np.einsum("nij,j->ni", m[:, :3, :3], np.asarray(c, np.float64)) + m[:, :3, 3])
            rs.append(np.linalg.norm(m[:, :3, 0], axis=1) * float(r))
            sp.append(np.full(m.shape[0], i, np.int32))
        counts = [len(r) for r in rs]
        return cls(
            np.concatenate(cs) if cs else np.zeros((0, 3)),
            np.concatenate(rs) if rs else np.zeros(0),
            np.concatenate(sp) if sp else np.zeros(0, np.int32),
            np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            np.asarray(n_levels, np.int32),
        )


def choose_levels(
    bounds: InstanceBounds,
    eye: np.ndarray,
    fov_y_deg: float,
    height_px: int,
    lod: LodSettings | None,
) -> LodChoice:
    """(level, fade) per instance, folded onto the levels each species has."""
    n = bounds.centers.shape[0]
    if lod is None or n == 0:
        z = np.zeros(n, np.float32)
        return LodChoice(np.zeros(n, np.int8), z, z)
    size = projected_size_px(bounds.centers, bounds.radii, eye, fov_y_deg, height_px)
    choice = select_lod(size, lod)
    top = bounds.n_levels[bounds.species_of] - 1
    level = choice.level.astype(np.int32)
    at_top = level >= top
    dropped = level < 0
    fade = np.where(at_top & ~dropped, 0.0, choice.fade).astype(np.float32)
    level = np.where(dropped, -1, np.minimum(level, top)).astype(np.int8)
    return LodChoice(level, fade, choice.size_px)


def _batches(
    bounds: InstanceBounds,
    choice: LodChoice,
    mask: np.ndarray,
    fades: bool,
    min_level: np.ndarray | int = 0,
) -> list[Batch]:
    level = choice.level.astype(np.int32)
    top = bounds.n_levels[bounds.species_of] - 1
    level = np.where(level >= 0, np.minimum(np.maximum(level, min_level), top), level)
    ok = mask & (level >= 0)
    out: list[Batch] = []
    n_species = bounds.offsets.size - 1
    max_levels = int(bounds.n_levels.max()) if n_species else 0
    for k in range(max_levels):
        own = np.flatnonzero(ok & (level == k))
        inc = (
            np.flatnonzero(ok & (level == k - 1) & (choice.fade > 0))
            if fades and k > 0
            else np.zeros(0, np.int64)
        )
        idx = np.concatenate([own, inc])
        if idx.size == 0:
            continue
        fade = np.concatenate([choice.fade[own], choice.fade[inc]]) if fades else np.zeros(idx.size)
        side = np.concatenate([np.zeros(own.size), np.ones(inc.size)])
        sp = bounds.species_of[idx]
        order = np.argsort(sp, kind="stable")
        idx, fade, side, sp = idx[order], fade[order], side[order], sp[order]
        cuts = np.searchsorted(sp, np.arange(n_species + 1))
        for s in range(n_species):
            a, b = cuts[s], cuts[s + 1]
            if b > a:
                out.append(
                    Batch(
                        s,
                        k,
                        (idx[a:b] - bounds.offsets[s]).astype(np.int32),
                        fade[a:b].astype(np.float32),
                        side[a:b].astype(np.float32),
                    )
                )
    return out


def plan_frame(
    bounds: InstanceBounds,
    clip_from_world: np.ndarray,
    eye: np.ndarray,
    fov_y_deg: float,
    height_px: int,
    lod: LodSettings | None,
    light_clips: list[np.ndarray] | None = None,
    shadow_tile_px: int = 2048,
) -> FramePlan:
    """Cull, select levels and split into batches (camera and, per ``light_clips`` entry,
    the shadow casters inside that light frustum)."""
    choice = choose_levels(bounds, eye, fov_y_deg, height_px, lod)
    n = bounds.centers.shape[0]
    visible = (
        cull_spheres(clip_from_world, bounds.centers, bounds.radii) if n else np.zeros(0, bool)
    )
    camera = _batches(bounds, choice, visible, fades=True)
    casters = []
    for i, m in enumerate(light_clips or []):
        if n == 0:
            casters.append([])
            continue
        lit = cull_spheres(m, bounds.centers, bounds.radii)
        # A plant's caster is its camera level: a crown shadows itself right only with its own
        # geometry. Coarser casters (level ≥ CASTER_MIN_LEVEL[i]) where the plant spans fewer
        # than CASTER_COARSE_BELOW_TEXELS shadow texels or the camera does not see it (then at
        # level ≥ 1 too: a full plant behind the viewer is the dearest caster of all).
        coarse = CASTER_MIN_LEVEL[min(i, len(CASTER_MIN_LEVEL) - 1)]
        small = caster_texels(m, bounds.radii, shadow_tile_px) < CASTER_COARSE_BELOW_TEXELS
        floor = np.where(small | ~visible, np.maximum(coarse, ~visible * 1), 0)
        casters.append(_batches(bounds, choice, lit, fades=False, min_level=floor))
    levels = max(int(bounds.n_levels.max()) if bounds.n_levels.size else 1, 1)
    per_level = [0] * levels
    for b in camera:
        per_level[b.level] += b.count
    return FramePlan(camera, casters, per_level, int(visible.sum()), n)
