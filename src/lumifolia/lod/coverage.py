"""Level 1 with level 0's silhouette: leaf cards scaled so the plant covers as much as level 0.

``plants.simplify`` keeps the geometric leaf area of a coarser level (half the cards, each
grown by √2), but not what a viewer sees: fewer cards overlap less, so the crown covers more
of the screen (Quaternius Birch_1's level 1: 1.17 of level 0's pixels in ``lod check``) or, with
longer leaves whose cut-outs fall differently, less. What the eye sees of a distant crown is
its coverage first, so level 1's leaf cards are scaled about their own centroids until the
plant's covered fraction, ray cast from VIEWS directions around it (alpha cut-outs tested, the
PRT's own ray caster), equals level 0's.

Coverage grows monotonically with the card scale; a few secant steps on log(scale) reach it
to a fraction of a percent (the measure's own noise at VIEWS × RAYS² rays is ~0.3 %). 2–5 s a
species on 2 cores, so the scale found is cached (``<cache>/lod/``, keyed by both meshes and
the settings here; written atomically, a damaged entry is searched again).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from lumifolia.cache import Hasher, atomic_save_npz, default_cache_dir, load_npz_or_heal
from lumifolia.plants.model import PlantModel

# the views and rays are transfer.seen's: coverage is matched over what a viewer sees
from lumifolia.transfer.seen import MIN_ELEVATION, RAYS, VIEWS, view_directions, view_rays  # noqa: F401

VERSION = 1

TOLERANCE = 0.005  # relative coverage difference at which the search stops
MAX_STEPS = 6
SCALE_RANGE = (0.6, 1.6)  # card scales tried at most (linear)
MIN_CARDS = 8  # leaf parts with fewer cards (one welded mesh) are left as they are


def covered_fraction(model: PlantModel, center, radius, views=VIEWS, rays=RAYS) -> float:
    """Fraction of orthographic rays through the square of the sphere (center, radius), from
    ``views`` directions, that meet an opaque texel of ``model``."""
    from lumifolia.transfer.raycast import caster_for_model

    o, d = view_rays(np.asarray(center, np.float64), float(radius), views, rays)
    hits = caster_for_model(model).intersect(o, d)
    return float(np.count_nonzero(hits.prim >= 0)) / o.shape[0]


def _leaf_parts(model: PlantModel) -> list[int]:
    from lumifolia.plants.simplify import _components

    out = []
    for i, p in enumerate(model.parts):
        if p.material.kind == "leaf" and p.n_triangles:
            n, _ = _components(p.faces, p.n_vertices)
            if n >= MIN_CARDS:
                out.append(i)
    return out


def scaled_cards(model: PlantModel, scale: float, parts: list[int]) -> PlantModel:
    """``model`` with the leaf cards of ``parts`` scaled by ``scale`` about their centroids."""
    from lumifolia.plants.simplify import scale_cards

    new = list(model.parts)
    for i in parts:
        new[i] = scale_cards(model.parts[i], float(scale) ** 2)
    return replace(model, parts=new, meta={**model.meta, "lod_card_scale": float(scale)})


def _key(level0: PlantModel, level: PlantModel) -> str:
    h = Hasher().add_json(
        {"v": VERSION, "views": VIEWS, "rays": RAYS, "tol": TOLERANCE, "range": SCALE_RANGE}
    )
    for m in (level0, level):
        for p in m.parts:
            h.add_array(p.positions).add_array(p.faces).add_array(p.uvs)
            h.add_json([p.material.kind, p.material.alpha_mode, p.material.alpha_cutoff])
            if p.material.color_texture is not None:
                h.add_array(p.material.color_texture)
    return h.hexdigest()


def match_coverage(
    level0: PlantModel, level: PlantModel, cache_dir=None
) -> tuple[PlantModel, dict]:
    """``level`` with its leaf cards scaled so its covered fraction equals ``level0``'s (module
    doc); (model, report). Unchanged when it has no leaf cards to scale or already matches.
    The scale is cached under ``cache_dir`` (default ``lumifolia.cache.default_cache_dir()``)."""
    parts = _leaf_parts(level)
    if not parts:
        return level, {"scale": 1.0, "cached": False}
    root = default_cache_dir() if cache_dir is None else Path(cache_dir)
    path = root / "lod" / f"coverage_{_key(level0, level)[:24]}.npz"
    got = load_npz_or_heal(path, "level-1 coverage scale")
    if got is not None and "scale" in got:
        scale = float(got["scale"])
        model = level if scale == 1.0 else scaled_cards(level, scale, parts)
        return model, {"scale": scale, "cached": True}
    model, report = _search(level0, level, parts)
    atomic_save_npz(path, scale=np.array(report["scale"]))
    return model, {**report, "cached": False}


def _search(level0: PlantModel, level: PlantModel, parts: list[int]) -> tuple[PlantModel, dict]:
    from lumifolia.lod.impostor import bounding_sphere

    center, radius = bounding_sphere(level0)
    target = covered_fraction(level0, center, radius)
    first = covered_fraction(level, center, radius)
    report = {"target": target, "before": first, "scale": 1.0, "after": first, "steps": 0}
    if target <= 0.0 or abs(first / target - 1.0) <= TOLERANCE:
        return level, report
    lo, hi = np.log(SCALE_RANGE[0]), np.log(SCALE_RANGE[1])
    # secant on log(scale) against log(coverage), from scale 1 and a first guess that assumes
    # coverage ∝ card area (scale²) — the sparse-crown limit
    x0, f0 = 0.0, np.log(first / target)
    x1 = float(np.clip(-0.5 * f0, lo, hi))
    best = (abs(f0), 1.0, level, first)
    for step in range(MAX_STEPS):
        cand = scaled_cards(level, float(np.exp(x1)), parts)
        c = covered_fraction(cand, center, radius)
        f1 = np.log(max(c, 1e-9) / target)
        report["steps"] = step + 1
        if abs(f1) < best[0]:
            best = (abs(f1), float(np.exp(x1)), cand, c)
        if abs(f1) <= TOLERANCE or f1 == f0:
            break
        x0, x1, f0 = x1, float(np.clip(x1 - f1 * (x1 - x0) / (f1 - f0), lo, hi)), f1
    _, scale, model, after = best
    report.update(scale=scale, after=after)
    return model, report
