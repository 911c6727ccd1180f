"""Local environments: what each plant receives from outside itself, clustered and interpolated.

    prepare_scene_lighting(scene, order=5, threshold=0.04) -> LightingResult  (.env_sh, .stats)
    scene_lighting(scene, order=5, ...) -> (env_sh, stats, cached)  (the bake's part, cached)
    scene_lighting_part(scene, ..., relight=True) -> LightingPart  (+ .relight: RelightData,
        the sky → environment operator per cluster; docs/relight.md)
    local_environments(scene, order=5) -> {species: (N, n², 3)}  (exact, world frame, cached)
    terrain_transfer(scene, order=5) -> (V, n²)                  (ground sky transfer, cached)
    cluster_environments / interpolate_environments              (Pauly et al. 2002)

See docs/scenes.md for the maths and the measured numbers.
"""

from __future__ import annotations

from lumifolia.envlight.cluster import Clustering, cluster_environments
from lumifolia.envlight.interpolate import interpolate_environments, interpolation_weights
from lumifolia.envlight.prepare import (
    DEFAULT_THRESHOLD,
    LightingResult,
    compute_local_environments,
    compute_terrain_transfer,
    local_environments,
    prepare_scene_lighting,
    scene_lighting,
    scene_lighting_part,
    scene_proxies,
    terrain_transfer,
)
from lumifolia.envlight.relight import RelightData

__all__ = [
    "DEFAULT_THRESHOLD",
    "Clustering",
    "LightingResult",
    "RelightData",
    "cluster_environments",
    "compute_local_environments",
    "compute_terrain_transfer",
    "interpolate_environments",
    "interpolation_weights",
    "local_environments",
    "prepare_scene_lighting",
    "scene_lighting",
    "scene_lighting_part",
    "scene_proxies",
    "terrain_transfer",
]
