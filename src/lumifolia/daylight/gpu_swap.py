"""Keep a FrameRenderer's uploaded scene across a relight: swap only what depends on the sky.

Why this exists: ``FrameRenderer.prepare`` re-uploads everything (meshes, transfers,
impostor mip chains and their transfer fit) whenever a *different* BakedScene object comes
in — ~7 s for the small test scene on llvmpipe — and ``relight`` returns a new BakedScene per
hour. A relit bake shares every mesh, transfer, impostor and terrain with the bake it came
from (bake/relight.py: only ``scene.sky`` and ``env_sh`` change), so only three GPU objects
have to follow the sky: each species' per-instance environment texels, the terrain's
environment texels and the sky texture. This adapter replaces those and points the upload
at the new bake.

It reaches into render/scene_gpu.py's structure (``SceneGPU.species[i].env``,
``.terrain_env``, ``.sky``), which belongs to the render area: the wanted change there is a
``SceneGPU.relit(baked)`` of its own (docs/daylight.md). Until then this checks that the
structure is what it expects and otherwise returns False, and the renderer uploads from
scratch (slow, but right). tests/daylight/test_gpu_swap.py proves the swapped frame equals a
fresh upload's.
"""

from __future__ import annotations

import numpy as np

from lumifolia.baked import BakedScene


def shares_geometry(a: BakedScene, b: BakedScene) -> bool:
    """True when ``b`` is ``a`` relit: same species, bakes, terrain and settings objects."""
    return (
        a.species is b.species
        and a.settings == b.settings
        and a.terrain_transfer is b.terrain_transfer
        and a.scene.species is b.scene.species
        and a.scene.terrain is b.scene.terrain
    )


def adopt(renderer, baked: BakedScene) -> bool:
    """Make ``renderer``'s uploaded scene draw ``baked`` (a relit copy of it) without a full
    upload. Returns False (nothing changed) when that is not possible."""
    from lumifolia.render.environment import instance_env_texels
    from lumifolia.render.resources import FlatArray, SkyTexture

    gpu = getattr(renderer, "_gpu", None)
    if gpu is None or not hasattr(gpu, "baked"):
        return False
    if gpu.baked is baked:
        return True
    if not shares_geometry(gpu.baked, baked):
        return False
    species = getattr(gpu, "species", None)
    if species is None or not all(hasattr(s, "env") and hasattr(s, "name") for s in species):
        return False
    if not (hasattr(gpu, "sky") and hasattr(gpu, "terrain_env") and hasattr(gpu, "order")):
        return False
    ctx = gpu.ctx
    sky = baked.scene.sky
    by_name = {ps.name: ps for ps in baked.scene.species}
    new_envs = []
    for s in species:
        m = np.asarray(by_name[s.name].world_from_object, np.float32).reshape(-1, 4, 4)
        env = baked.environment(s.name) if baked.env_sh is not None else None
        new_envs.append(FlatArray(ctx, instance_env_texels(m, sky, gpu.order, env)))
    for s, env in zip(species, new_envs, strict=True):
        s.env.release()
        s.env = env
    if gpu.terrain_env is not None:
        tt = baked.terrain_transfer
        t_order = int(round(np.sqrt(tt.shape[1]))) if tt is not None else gpu.order
        ident = np.eye(4, dtype=np.float32)[None]
        new = FlatArray(ctx, instance_env_texels(ident, sky, t_order))
        gpu.terrain_env.release()
        gpu.terrain_env = new
    new_sky = SkyTexture(ctx, sky.residual)
    gpu.sky.release()
    gpu.sky = new_sky
    gpu.baked = baked
    return True
