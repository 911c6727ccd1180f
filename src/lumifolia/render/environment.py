"""Per-instance SH environments in each instance's object frame (CPU side).

The transfer vectors live in the object frame of the PlantModel, so each instance's
world-frame environment is rotated into its frame with ``lumifolia.sh.rotate``
(instances are y rotations with uniform scale; the rotation is the transform's 3×3
divided by its scale). Two environments per instance go to the GPU:

- residual: the sky without the sun (or the instance's local environment from
  ``Scene.env_sh``) — lights the *shadowed* transfer (the sun's direct path is the
  shadow-mapped direct term, so it must not be counted again);
- total: residual + the sun projected into SH (``sh.delta_coeffs``) — lights the
  *interreflected* transfer (sun → plant → plant is indirect light).
"""

from __future__ import annotations

import numpy as np

from lumifolia import sh
from lumifolia.sky.types import SkyLight


def resize_order(coeffs: np.ndarray, order: int) -> np.ndarray:
    """Truncate or zero-pad (…, n², C) coefficients to ``order`` (orthonormal SH: exact)."""
    c = np.asarray(coeffs, np.float64)
    n_have, n_want = c.shape[-2], order * order
    if n_have >= n_want:
        return c[..., :n_want, :]
    pad = np.zeros(c.shape[:-2] + (n_want - n_have, c.shape[-1]))
    return np.concatenate([c, pad], axis=-2)


def sun_coeffs(sky: SkyLight, order: int) -> np.ndarray:
    """(n², 3) SH of the sun as a directional source (zeros without a sun)."""
    if sky.sun is None:
        return np.zeros((order * order, 3))
    return sh.delta_coeffs(sky.sun.direction, np.asarray(sky.sun.irradiance, np.float64), order)


def object_rotations(world_from_object: np.ndarray) -> np.ndarray:
    """object_from_world rotations (N, 3, 3) of rotation·uniform-scale·translation transforms."""
    m = np.asarray(world_from_object, np.float64).reshape(-1, 4, 4)[:, :3, :3]
    scale = np.cbrt(np.linalg.det(m))
    rot = m / scale[:, None, None]
    # re-orthonormalise (float32 transforms drift slightly)
    u, _, vt = np.linalg.svd(rot)
    rot = u @ vt
    return np.transpose(rot, (0, 2, 1))


def instance_env_texels(
    world_from_object: np.ndarray,
    sky: SkyLight,
    order: int,
    local_env: np.ndarray | None = None,
) -> np.ndarray:
    """Records (N, 2·n², 4) of the env texture: per instance n² residual, then n² total coeffs."""
    m = np.asarray(world_from_object, np.float64).reshape(-1, 4, 4)
    n = m.shape[0]
    if local_env is not None:
        env = resize_order(np.asarray(local_env, np.float64), order)
        if env.shape[0] != n:
            from lumifolia.errors import LumifoliaError

            raise LumifoliaError(
                f"scene env_sh holds {env.shape[0]} environments for {n} instances"
            )
    else:
        env = np.broadcast_to(resize_order(sky.sh, order), (n, order * order, 3))
    sun = sun_coeffs(sky, order)
    both = np.concatenate([env, env + sun[None]], axis=1)  # (N, 2n², 3)
    rot = object_rotations(m)
    res = sh.rotate(both[:, : order * order], rot)
    tot = sh.rotate(both[:, order * order :], rot)
    texels = np.zeros((n, 2 * order * order, 4), np.float32)
    texels[:, : order * order, :3] = res
    texels[:, order * order :, :3] = tot
    return texels


def ambient_irradiance(sky: SkyLight) -> np.ndarray:
    """Baseline ambient: residual-sky irradiance of an open horizontal plane (RGB)."""
    return sh.irradiance(np.asarray(sky.sh, np.float64), np.array([[0.0, 1.0, 0.0]]))[0]
