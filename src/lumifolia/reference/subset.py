"""A big scene cut down to what a path-traced reference can afford on a small machine.

Mitsuba 3 (llvm variants) compiles the shape dispatch once per plant instance: the default
meadow's 2,654 instances cost tens of minutes of kernel compilation before the first sample
on 2 cores (docs/reference.md, "Big scenes"). ``visible_nearest`` keeps the instances whose
bounding sphere the camera sees, nearest first, up to a count: both renderers get the same
cut-down scene, so the comparison stays fair, and every level of detail still appears.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lumifolia.reference.levels import instance_spheres
from lumifolia.scene.types import Camera, PlacedSpecies, Scene


def visible_mask(
    centers: np.ndarray, radii: np.ndarray, camera: Camera, aspect: float
) -> np.ndarray:
    """(N,) bool: the sphere lies at least partly inside the camera's view cone (the cone
    around the view axis through the image corners, widened by each sphere's angular
    radius), in front of the eye."""
    eye = np.asarray(camera.eye, np.float64)
    fwd = np.asarray(camera.target, np.float64) - eye
    fwd /= np.linalg.norm(fwd)
    v = centers - eye
    d = np.linalg.norm(v, axis=1)
    t = np.tan(np.radians(camera.fov_y_deg) / 2)
    half_diag = np.arctan(t * np.hypot(1.0, aspect))
    ang = np.arccos(np.clip((v @ fwd) / np.maximum(d, 1e-9), -1, 1))
    grow = np.arcsin(np.clip(radii / np.maximum(d, 1e-9), 0, 1))
    return (d <= radii) | (ang <= half_diag + grow)


def visible_nearest(
    scene: Scene, camera: Camera, width: int, height: int, max_instances: int
) -> Scene:
    """A new Scene with at most ``max_instances`` plants: those in view, nearest first (the
    input is not changed; the name says what was kept)."""
    centers, radii = instance_spheres(scene)
    if len(centers) <= max_instances:
        return scene
    seen = visible_mask(centers, radii, camera, width / height)
    dist = np.linalg.norm(centers - np.asarray(camera.eye, np.float64), axis=1)
    order = np.flatnonzero(seen)[np.argsort(dist[seen], kind="stable")][:max_instances]
    keep = np.zeros(len(centers), bool)
    keep[order] = True
    species, start = [], 0
    for sp in scene.species:
        k = keep[start : start + sp.count]
        start += sp.count
        if k.any():
            species.append(PlacedSpecies(sp.name, sp.model, np.array(sp.world_from_object[k])))
    meta = dict(scene.meta or {})
    meta["subset"] = {
        "of": scene.n_instances,
        "kept": int(keep.sum()),
        "visible": int(seen.sum()),
        "rule": "visible from the camera, nearest first",
    }
    return replace(
        scene,
        name=f"{scene.name} ({int(keep.sum())} nearest visible of {scene.n_instances})",
        species=species,
        env_sh=None,
        meta=meta,
    )
