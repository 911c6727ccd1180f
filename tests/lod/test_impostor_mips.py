"""Impostor atlas mip levels: per-tile chains with coverage-preserving alpha (Castaño 2010,
the renderer's ``lumifolia.render.mipmaps.mip_chain``)."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.lod.impostor import IMPOSTOR_ALPHA_CUTOFF, bounding_sphere
from lumifolia.lod.select import LodSettings
from lumifolia.render.impostor_capture import bake_impostor
from lumifolia.render.impostor_textures import atlas_mip_levels
from lumifolia.scene.types import Camera

from .harness import Harness
from .standins import SHARED, make_tree, scene_with

FORCE_IMPOSTOR = LodSettings((2e6, 1e6), band=0.0)


def _tile_cov(level: np.ndarray, grid: int) -> np.ndarray:
    """Per view tile: fraction of texels passing the impostor shader's alpha test."""
    t = level.shape[0] // grid
    return (level[..., 3].reshape(grid, t, grid, t) >= IMPOSTOR_ALPHA_CUTOFF).mean(axis=(1, 3))


def test_atlas_levels_keep_each_tiles_alpha_tested_coverage(gl_ctx, tmp_path):
    # A sparse crown (40 leaves a few texels wide), 4×4 views of 64 texels.
    a = bake_impostor(make_tree(n_leaves=40), grid=4, px=64, ctx=gl_ctx, cache_dir=tmp_path)
    keep = atlas_mip_levels(a)
    plain = atlas_mip_levels(a, preserve_coverage=False)
    # Chain stops at 8-texel tiles: 64, 32, 16, 8; all three atlases have the same levels.
    assert [lv.shape[0] for lv in plain[0]] == [256, 128, 64, 32]
    assert all(len(x) == len(keep[0]) for x in keep) and len(keep[0]) >= 3
    c0 = _tile_cov(keep[0][0], a.grid)
    dev_keep = [np.abs(_tile_cov(lv, a.grid) / c0 - 1).max() for lv in keep[0]]
    dev_plain = [np.abs(_tile_cov(lv, a.grid) / c0 - 1).max() for lv in plain[0]]
    # Measured: coverage-preserving ≤ 0.08 per tile at every level, plain box mips up to
    # 0.30 (here they fatten: the 0.35 cutoff is below one half).
    assert max(dev_keep) <= 0.11, dev_keep  # 0.103 since the capture keeps its cut-outs
    assert max(dev_plain) > 0.15, dev_plain
    # Same per-texel factor on every atlas (all premultiplied by coverage): the normal the
    # shader recovers (rgb / alpha) is the plain mips' alpha-weighted normal.
    k = len(keep[0]) - 1
    ak, ap = keep[0][k][..., 3], plain[0][k][..., 3]
    m = ap > 0.05
    nk = keep[1][k][..., :3][m] / ak[m][:, None]
    np_ = plain[1][k][..., :3][m] / ap[m][:, None]
    np.testing.assert_allclose(nk, np_, atol=0.03)  # 8-bit quantisation of small alphas
    # Tiles never mix: texels of a tile at level k come from that tile only (box texels
    # align with tile borders), so an all-empty column of tiles stays empty.
    lone = a.__class__(**{**a.__dict__})
    lone.albedo = a.albedo.copy()
    lone.albedo[:, 64:] = 0
    lone.normal, lone.transmit = a.normal.copy(), a.transmit.copy()
    lone.normal[:, 64:] = 0
    lone.transmit[:, 64:] = 0
    for atl in atlas_mip_levels(lone):
        for lv in atl:
            t = lv.shape[1] // 4
            assert lv[:, t:].max() == 0.0


def _screen_coverage(r: Harness, centre, dist: float, w: int) -> float:
    """Covered fraction of a w² frame, same camera (same screen box) at any w, 6 azimuths."""
    tot = 0.0
    for a in np.linspace(0, 2 * np.pi, 6, endpoint=False):
        eye = centre + np.array([dist * np.sin(a), 0.3 * dist / 3.6, dist * np.cos(a)])
        cam = Camera("c", eye=eye, target=centre, fov_y_deg=32.0)
        r.render(cam, w, w, FORCE_IMPOSTOR, shadows=False)
        tot += float((r.read_hdr().sum(axis=2) > 0).mean())
    return tot / 6


@pytest.fixture(scope="module")
def beech():
    from lumifolia.plants.api import load_plant

    return load_plant(SHARED / "plants" / "euro_beech" / "scene.gltf")


def test_far_impostor_covers_the_same_fraction_as_near(gl_ctx, beech):
    # The real beech (cut-out leaves, cutoff 0.302) as an impostor, one camera framing its
    # bounding sphere, rendered at 256² (atlas level ~0) and 24² (coarsest level, 16-texel
    # tiles here). Measured small/big: coverage-preserving 1.011, plain box 1.006 (the shader's
    # alpha test reads the nearest texel of the level at or below the footprint; with a
    # bilinear tap of the level nearest to it: 1.033). Tolerance 4 %.
    c, rad = bounding_sphere(beech)
    ratios = {}
    r = Harness(
        gl_ctx,
        scene_with(np.zeros((1, 3)), model=beech, terrain=False),
        impostor_px=128,
        shadow_map_size=256,
    )
    for mode in (True, False):
        r.frame.prepare(r.baked).impostors_coverage_mips(mode)
        try:
            big = _screen_coverage(r, c, 3.6 * rad, 256)
            small = _screen_coverage(r, c, 3.6 * rad, 24)
        finally:
            pass
        assert 0.1 < big < 0.4, big
        ratios[mode] = small / big
    r.release()
    print("beech impostor coverage small/big", ratios)
    assert abs(ratios[True] - 1) < 0.04, ratios
    # (plain box mips: 0.989 now that the shader's cutoff is the atlas's own coverage
    # threshold, ~0.5 for the beech, where box filtering is nearly unbiased; at the old fixed
    # 0.35 they gave 1.040)


def test_standin_impostor_seen_small_keeps_its_coverage(gl_ctx):
    # Stand-in tree (300 cut-out quads): 192² vs 24² (measured 0.889; plain 1.106).
    r = Harness(gl_ctx, scene_with(np.zeros((1, 3)), terrain=False), shadow_map_size=256)
    try:
        c = np.array([0.0, 3.4, 0.0])
        big, small = _screen_coverage(r, c, 14.0, 192), _screen_coverage(r, c, 14.0, 24)
    finally:
        r.release()
    assert 0.05 < big < 0.3, big
    assert abs(small / big - 1) < 0.15, (big, small)
