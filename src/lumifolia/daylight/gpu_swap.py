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

from lumifolia import sh
from lumifolia.baked import BakedScene


class EnvTexels:
    """``render.environment.instance_env_texels`` for many skies of one set of instances.

    That function rotates every instance's environment into its object frame, computing
    the SH rotation blocks each time (5.8 s for 100k instances here); the blocks depend on
    the transforms only, so they are computed once and kept (float32, 165 floats an
    instance at order 5), and each new sky is two batched products per band. Same layout:
    (N, 2·n², 4), n² residual then n² total (residual + the sun's SH), xyz = RGB.
    tests/daylight/test_gpu_swap.py checks it against instance_env_texels.
    """

    def __init__(self, world_from_object: np.ndarray, order: int):
        from lumifolia.limits import check_memory
        from lumifolia.render.environment import object_rotations

        m = np.asarray(world_from_object, np.float64).reshape(-1, 4, 4)
        self.n, self.order = m.shape[0], int(order)
        per = sum((2 * l + 1) ** 2 for l in range(order)) * 4
        check_memory(self.n * per * 2, f"rotation blocks of {self.n} instances (time of day)")
        rot = object_rotations(m)
        chunk = 8192
        self.blocks = [np.empty((self.n, 2 * l + 1, 2 * l + 1), np.float32) for l in range(order)]
        for a in range(0, self.n, chunk):
            for l, b in enumerate(sh.rotation_blocks(rot[a : a + chunk], order)):
                self.blocks[l][a : a + chunk] = b

    def texels(self, sky, local_env: np.ndarray | None = None) -> np.ndarray:
        from lumifolia.render.environment import resize_order, sun_coeffs

        n2 = self.order * self.order
        if local_env is not None:
            env = resize_order(np.asarray(local_env, np.float64), self.order).astype(np.float32)
        else:
            env = np.broadcast_to(
                resize_order(sky.sh, self.order).astype(np.float32), (self.n, n2, 3)
            )
        sun = sun_coeffs(sky, self.order).astype(np.float32)
        out = np.zeros((self.n, 2 * n2, 4), np.float32)
        for l, b in enumerate(self.blocks):
            sl = slice(l * l, (l + 1) * (l + 1))
            res = np.matmul(b, env[:, sl])  # batched (2l+1)² products (einsum: 5× slower)
            out[:, sl, :3] = res
            out[:, n2 + l * l : n2 + (l + 1) * (l + 1), :3] = res + np.matmul(b, sun[sl])
        return out


_ENV_CACHE: dict[tuple[int, int], tuple[np.ndarray, EnvTexels]] = {}


def env_texels(world_from_object: np.ndarray, order: int, sky, local_env=None) -> np.ndarray:
    """Cached :class:`EnvTexels` per transform array (kept while the array lives)."""
    key = (id(world_from_object), int(order))
    hit = _ENV_CACHE.get(key)
    if hit is None or hit[0] is not world_from_object:
        if len(_ENV_CACHE) > 16:
            _ENV_CACHE.clear()
        hit = (world_from_object, EnvTexels(world_from_object, order))
        _ENV_CACHE[key] = hit
    return hit[1].texels(sky, local_env)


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
        wfo = by_name[s.name].world_from_object
        env = baked.environment(s.name) if baked.env_sh is not None else None
        new_envs.append(FlatArray(ctx, env_texels(wfo, gpu.order, sky, env)))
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
