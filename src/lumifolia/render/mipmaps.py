"""Mip chains built on the CPU, with coverage-preserving alpha for alpha-tested cut-outs.

A plain box-filtered mip chain averages a leaf's alpha with its transparent surround, so at
small screen sizes most of a cut-out's alpha falls below the cutoff and the leaves vanish
(crowns render as bare branches, shadows turn lacy). Castaño (2010, "Computing alpha
mipmaps") rescales each level's alpha so that the fraction of texels passing the alpha test
equals that of level 0: with c0 the covered fraction of level 0 and t the (1 − c0) quantile
of the level's alpha, alpha ← clamp(alpha · cutoff / t, 0, 1). Colour is averaged weighted by
alpha, so transparent texels (whatever RGB they hold) don't tint the leaf at coarse levels.
"""

from __future__ import annotations

import moderngl
import numpy as np


def _box_axis(a: np.ndarray, axis: int) -> np.ndarray:
    """Halve one axis the way GL sizes mip levels (floor(n / 2), at least 1): output texel i
    averages input texels [⌊i·n/m⌋, ⌊(i+1)·n/m⌋), so an odd size's extra texel is shared
    out instead of making the level one texel larger than GL allocates."""
    n = a.shape[axis]
    m = max(n // 2, 1)
    if n == 2 * m:
        shape = a.shape[:axis] + (m, 2) + a.shape[axis + 1 :]
        return a.reshape(shape).mean(axis=axis + 1)
    starts = (np.arange(m) * n) // m
    counts = np.diff(np.append(starts, n)).astype(np.float64)
    sums = np.add.reduceat(a, starts, axis=axis)
    return sums / counts.reshape([-1 if k == axis else 1 for k in range(a.ndim)])


def _downsample(a: np.ndarray) -> np.ndarray:
    """2×2 box filter to GL's next mip size (odd sizes: boxes of 2 and 3 texels)."""
    if a.ndim == 2:
        a = a[..., None]
    return _box_axis(_box_axis(a, 0), 1)


def coverage(alpha: np.ndarray, cutoff: float) -> float:
    """Fraction of texels that pass the alpha test (alpha ≥ cutoff)."""
    return float((np.asarray(alpha) >= cutoff).mean())


def _preserve_coverage(alpha: np.ndarray, cutoff: float, target: float) -> tuple[np.ndarray, float]:
    """Alpha scaled so its alpha-tested coverage is as close to ``target`` as the texels allow."""
    vals, counts = np.unique(alpha.ravel(), return_counts=True)
    above = np.cumsum(counts[::-1])[::-1] / alpha.size  # fraction of texels ≥ each value
    ok = vals > 1e-6
    if target <= 0.0 or not ok.any():
        return alpha, coverage(alpha, cutoff)
    i = int(np.argmin(np.where(ok, np.abs(above - target), np.inf)))
    scaled = np.clip(alpha * (cutoff / float(vals[i])), 0.0, 1.0)
    return scaled, coverage(scaled, cutoff)


def mip_chain(
    img: np.ndarray,
    alpha_cutoff: float | None = None,
    tolerance: float = 0.25,
    min_size: int = 32,
) -> list[np.ndarray]:
    """Mip levels (level 0 first) of an (H, W, C) float image, down to 1×1.

    With ``alpha_cutoff`` (and C == 4) colour is alpha-weighted and each level's alpha is
    rescaled to keep level 0's alpha-tested coverage (Castaño 2010). The chain then stops
    before the first level too coarse to hold that coverage within ``tolerance`` (relative;
    e.g. a 2×2 level of a symmetric leaf atlas can only be all-in or all-out): sampling
    clamps to the last level, which aliases a little but keeps the leaves. Cut-out chains
    also stop at ``min_size`` texels: below that, bilinear taps on a leaf (or an atlas cell)
    a few texels wide blur across its edge and the wrap, and coverage drops again (front-tree
    scene, 512² 2×2 leaf atlas: chains down to 8² kept 0.74 of the path tracer's plant
    pixels, down to 32² 0.99–1.00).
    """
    a0 = np.asarray(img, np.float32)
    levels = [a0]
    cut = alpha_cutoff is not None and a0.shape[-1] == 4
    target = coverage(a0[..., 3], alpha_cutoff) if cut else 0.0
    cur = a0
    while cur.shape[0] > 1 or cur.shape[1] > 1:
        if cut:
            if min(cur.shape[0], cur.shape[1]) // 2 < min_size:
                break
            # premultiplied average keeps transparent texels' RGB out of the leaf colour
            pm = np.concatenate([cur[..., :3] * cur[..., 3:], cur[..., 3:]], axis=-1)
            d = _downsample(pm)
            a = d[..., 3:]
            rgb = np.where(a > 1e-6, d[..., :3] / np.maximum(a, 1e-6), _downsample(cur[..., :3]))
            alpha, got = _preserve_coverage(a[..., 0], float(alpha_cutoff), target)
            if target > 0.0 and abs(got - target) > tolerance * target:
                break
            levels.append(np.concatenate([rgb, alpha[..., None]], axis=-1).astype(np.float32))
            # the next level averages the *unscaled* alpha (else the scaling would compound)
            cur = np.concatenate([rgb, a], axis=-1).astype(np.float32)
        else:
            cur = _downsample(cur).astype(np.float32)
            levels.append(cur)
    return levels


def mipmapped_texture(
    ctx: moderngl.Context,
    img: np.ndarray,
    components: int,
    alpha_cutoff: float | None = None,
    dtype: str = "f2",
) -> moderngl.Texture:
    """A trilinear-filtered texture whose levels come from :func:`mip_chain`.

    ``alpha_cutoff`` (4 components) gives coverage-preserving alpha mipmaps for cut-outs;
    None or ≤ 0 (the LOD stage's "no test" is −1): a plain box-filtered chain, like
    ``build_mipmaps``. Missing channels are filled (grey → RGB, alpha = 1).
    """
    a = np.asarray(img, np.float32)
    if a.ndim == 2:
        a = a[..., None]
    if a.shape[-1] == 1 and components >= 3:
        a = np.repeat(a, 3, axis=-1)  # grey → RGB
    if a.shape[-1] < components:  # missing channels (alpha) are 1
        a = np.concatenate([a, np.ones(a.shape[:2] + (components - a.shape[-1],), a.dtype)], -1)
    a = np.nan_to_num(a[..., :components], nan=0.0, posinf=0.0, neginf=0.0)
    cut = (
        alpha_cutoff if components == 4 and alpha_cutoff is not None and alpha_cutoff > 0 else None
    )
    chain = mip_chain(a, cut)
    np_dtype = np.float16 if dtype == "f2" else np.float32
    h, w = a.shape[:2]
    tex = ctx.texture((w, h), components, chain[0].astype(np_dtype).tobytes(), dtype=dtype)
    # allocates the levels (mutable storage) and sets GL_TEXTURE_MAX_LEVEL; overwritten below
    tex.build_mipmaps(0, len(chain) - 1)
    for i, lvl in enumerate(chain[1:], start=1):
        tex.write(np.ascontiguousarray(lvl.astype(np_dtype)).tobytes(), level=i)
    tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    return tex
