"""The renderer's LOD levels against physical expectations and each other."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.lod.impostor import frame_bases, hemi_oct_decode, hemi_oct_encode
from lumifolia.lod.select import LodSettings
from lumifolia.render.impostor_capture import bake_impostor
from lumifolia.scene.types import Camera

from .harness import Harness, forced
from .standins import make_tree, scene_with, sky

W = H = 128


def _cam(d, h=4.0, fov=50.0):
    return Camera("c", eye=np.array([0.0, h, d]), target=np.array([0.0, 4.0, 0.0]), fov_y_deg=fov)


def test_hemi_octahedral_mapping_round_trips():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(500, 3))
    d[:, 1] = np.abs(d[:, 1])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    uv = hemi_oct_encode(d)
    assert np.all(np.abs(uv) <= 1 + 1e-12)
    np.testing.assert_allclose(hemi_oct_decode(uv[:, 0], uv[:, 1]), d, atol=1e-12)
    f, r, u = frame_bases(8)
    np.testing.assert_allclose(np.einsum("ij,ij->i", f, r), 0, atol=1e-12)
    np.testing.assert_allclose(np.cross(r, u), f, atol=1e-12)  # right-handed (r, u, f)
    assert f[:, 1].min() >= -1e-12 and np.isclose(f[:, 1].max(), 1.0, atol=0.1)


def test_impostor_bake_covers_the_silhouette_and_is_cached(gl_ctx, tmp_path):
    tree = make_tree()
    a = bake_impostor(tree, grid=4, px=64, ctx=gl_ctx, cache_dir=tmp_path)
    assert a.albedo.shape == (256, 256, 4)
    cov = a.coverage()
    # A crown of radius ~1.6 m inside a bounding square of side 2·r ≈ 7.6 m: some, not all.
    assert 0.03 < cov < 0.6
    # Normals are unit vectors (where covered) facing the frame's camera.
    f, _, _ = frame_bases(4)
    n = a.normal[..., :3].astype(np.float64) / 255 * 2 - 1
    mask = a.albedo[..., 3] == 255
    lens = np.linalg.norm(n[mask], axis=1)
    assert np.median(np.abs(lens - 1)) < 0.03
    # frame (i, j) = (0, 0) is the bottom-left 64×64 block; its normals face f[0].
    blk = (slice(0, 64), slice(0, 64))
    nb, mb = n[blk][mask[blk]], mask[blk]
    assert mb.sum() > 50 and np.mean(nb @ f[0] > -0.05) > 0.97
    b = bake_impostor(tree, grid=4, px=64, ctx=gl_ctx, cache_dir=tmp_path)  # from the cache
    assert np.array_equal(a.albedo, b.albedo) and len(list(tmp_path.rglob("*.npz"))) == 1


@pytest.fixture(scope="module")
def one_tree(gl_ctx):
    clear = sky("rustig_koppie_puresky_1k.hdr")  # a strong sun: direct terms matter
    r = Harness(gl_ctx, scene_with(np.zeros((1, 3)), skylight=clear, terrain=False))
    yield r
    r.release()


def _plant_mean(r, cam, lod, **changes):
    r.render(cam, W, H, lod, **changes)
    img = r.read_hdr()
    mask = img.sum(axis=2) > 0
    return img[mask].mean(axis=0), mask.mean()


def test_levels_agree_in_brightness_and_coverage(one_tree):
    # The same plant at the same distance at each level: luminance within 20 %, covered
    # area within 30 % (every level is shaded by the same forward pass).
    cam = _cam(14.0)
    res = [_plant_mean(one_tree, cam, forced(k)) for k in (0, 1, 2)]
    (c0, a0), (c1, a1), (c2, a2) = res
    lum = np.array([0.2126, 0.7152, 0.0722])
    for c, a in ((c1, a1), (c2, a2)):
        assert abs(c @ lum / (c0 @ lum) - 1) < 0.2, (c0, c)
        assert abs((c[1] / c[0]) / (c0[1] / c0[0]) - 1) < 0.25, (c0, c)
        assert abs(a / a0 - 1) < 0.3, (a0, a)
    print("level means", c0, c1, c2, "coverage", a0, a1, a2)


def test_lod_colours_counts_and_level_image(one_tree):
    st = one_tree.render(_cam(14.0), W, H, LodSettings((400.0, 40.0)), lod_colors=True)
    assert st.per_level == [0, 1, 0] and st.visible == 1
    img = one_tree.read_hdr()
    covered = img.sum(axis=2) > 0
    plant = img[covered]
    # Level 1 tint is yellow: red ≈ green ≫ blue.
    assert plant[:, 2].mean() < 0.4 * plant[:, 0].mean()
    # The level image says level 1 exactly where the plant is, background elsewhere.
    lv = one_tree.level_image()
    assert lv.shape == (H, W) and set(np.unique(lv)) == {1, 255}
    assert np.array_equal(lv == 1, covered)
    st = one_tree.render(_cam(14.0), W, H, forced(2))
    assert set(np.unique(one_tree.level_image())) == {2, 255}
    # Behind the camera: culled, nothing drawn.
    st = one_tree.render(
        Camera("c", eye=np.array([0.0, 4, 14]), target=np.array([0.0, 4, 30])), W, H
    )
    assert st.visible == 0 and sum(st.per_level) == 0


@pytest.mark.parametrize("level", [1, 2])
def test_translucency_and_shadows_change_the_plant(one_tree, level):
    sun = np.asarray(one_tree.scene.sky.sun.direction, np.float64)
    h = np.array([sun[0], 0.0, sun[2]]) / np.hypot(sun[0], sun[2])
    lod = forced(level)
    # Seen against the sun (backlit): translucency adds the light the leaves transmit.
    back = Camera("c", eye=np.array([0.0, 4.0, 0.0]) - 16 * h, target=np.array([0.0, 4.0, 0.0]))
    full, _ = _plant_mean(one_tree, back, lod)
    no_tr, _ = _plant_mean(one_tree, back, lod, translucency=False)
    assert full.sum() > no_tr.sum() * 1.05
    # Seen from the sun's side: the crown's shadow on itself darkens it.
    front = Camera("c", eye=np.array([0.0, 4.0, 0.0]) + 16 * h, target=np.array([0.0, 4.0, 0.0]))
    lit, _ = _plant_mean(one_tree, front, lod)
    no_sh, _ = _plant_mean(one_tree, front, lod, shadows=False)
    assert no_sh.sum() > lit.sum() * 1.05


@pytest.mark.parametrize("level", [0, 1, 2])
def test_every_level_uses_prt_self_occlusion(gl_ctx, level):
    # With the baked PRT (draft samples) vs unshadowed SH irradiance: leaves inside a crown
    # see less sky, so the plant is darker, but not black, at every level (level 1 has
    # its own transfer, the impostor the transfer per texel).
    sc = scene_with(np.zeros((1, 3)), terrain=False)  # partly cloudy: indirect dominates
    r = Harness(gl_ctx, sc, prt=True, impostor_px=64)
    try:
        cam = _cam(14.0)
        with_prt, _ = _plant_mean(r, cam, forced(level))
        without, _ = _plant_mean(r, cam, forced(level), prt=False)
        lum = np.array([0.2126, 0.7152, 0.0722])
        ratio = (with_prt @ lum) / (without @ lum)
        print("level", level, "PRT / unshadowed", ratio)
        assert 0.4 < ratio < 0.95, ratio
    finally:
        r.release()
