"""The reusable ray-casting layer: hits, barycentrics, occlusion with tmax, cut-outs, threads."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.errors import LumifoliaError
from lumifolia.transfer.raycast import RayCaster

TRI = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
QUAD = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
QUAD_F = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
QUAD_UV = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)


def test_closest_hit_barycentrics_and_occlusion_range():
    # Two stacked triangles at z = 0 and z = 1; rays up from z = -1.
    pos = np.concatenate([TRI, TRI + [0, 0, 1]])
    rc = RayCaster(pos, [[0, 1, 2], [3, 4, 5]], batch=1024)
    o = np.array([[0.2, 0.3, -1.0], [0.9, 0.9, -1.0]], np.float32)
    d = np.array([[0, 0, 1.0], [0, 0, 1.0]], np.float32)
    h = rc.intersect(o, d)
    assert h.prim.tolist() == [0, -1]
    assert h.u[0] == pytest.approx(0.2, abs=1e-6) and h.v[0] == pytest.approx(0.3, abs=1e-6)
    assert h.t[0] == pytest.approx(1.0, abs=1e-6) and np.isinf(h.t[1])
    assert rc.occluded(o, d).tolist() == [True, False]
    assert rc.occluded(o, d, tmax=0.5).tolist() == [False, False]  # stops short of z = 0


def test_cutout_texels_pass_rays_through_layers():
    # Three quads stacked at z = 0, 1, 2; the first two have the left half (u < 0.5) cut out.
    pos = np.concatenate([QUAD + [0, 0, k] for k in range(3)])
    faces = np.concatenate([QUAD_F + 4 * k for k in range(3)])
    uvs = np.tile(QUAD_UV, (3, 1))
    mask = np.ones((4, 4), bool)
    mask[:, :2] = False
    kw = dict(uvs=uvs, face_mask=[0, 0, 0, 0, -1, -1], masks=[mask], batch=1024)
    rc = RayCaster(pos, faces, alpha_crop=False, **kw)  # the re-cast path, nothing cropped
    o = np.array([[0.25, 0.5, -1.0], [0.75, 0.5, -1.0]], np.float32)
    d = np.array([[0, 0, 1.0], [0, 0, 1.0]], np.float32)
    h = rc.intersect(o, d)
    assert h.prim.tolist() == [5, 0]  # left ray passes two cut-outs, lands on the opaque quad
    assert h.t[0] == pytest.approx(3.0, abs=1e-4) and h.t[1] == pytest.approx(1.0, abs=1e-5)
    assert rc.alpha_recasts == 2
    assert rc.occluded(o, d, tmax=2.5).tolist() == [False, True]
    # Cropped, the cut-out halves are not in the scene at all: same answer, no re-cast.
    crop = RayCaster(pos, faces, **kw)
    hc = crop.intersect(o, d)
    assert hc.prim.tolist() == [5, 0] and crop.alpha_recasts == 0
    np.testing.assert_allclose(hc.t, h.t, atol=1e-5)


def test_threads_and_batches_give_identical_hits():
    rng = np.random.default_rng(0)
    pos = rng.normal(size=(3000, 3)).astype(np.float32)
    faces = rng.integers(0, 3000, (1000, 3)).astype(np.int32)
    rc = RayCaster(pos, faces, batch=2048, threads=2)
    o = rng.normal(size=(20000, 3)).astype(np.float32) * 2
    d = rng.normal(size=(20000, 3)).astype(np.float32)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    a = rc.intersect(o, d)
    b = rc.intersect(o, d, threads=1)
    assert np.array_equal(a.prim, b.prim) and np.array_equal(a.t, b.t)
    assert 0 < a.hit.mean() < 1
    assert np.array_equal(rc.occluded(o, d), a.hit)
    assert np.array_equal(rc.intersect_raw(o, d), a.prim)


def test_bad_input():
    with pytest.raises(LumifoliaError, match="no triangles"):
        RayCaster(TRI, np.zeros((0, 3), np.int32))
    with pytest.raises(LumifoliaError, match="NaN"):
        RayCaster(TRI * np.nan, [[0, 1, 2]])
    rc = RayCaster(TRI, [[0, 1, 2]])
    with pytest.raises(LumifoliaError, match="origins"):
        rc.intersect(np.zeros((2, 3)), np.zeros((3, 3)))


def _leaf_cards(n=300, seed=2):
    """n random leaf cards (quads) over the procedural broadleaf atlas: 4 cells of one leaf each."""
    from lumifolia.plants.textures import atlas_cell_uv, leaf_atlas

    rng = np.random.default_rng(seed)
    mask = leaf_atlas(seed=20, size=256)[..., 3] >= 0.5
    centre = rng.uniform(-1, 1, (n, 1, 3))
    a, b = rng.normal(size=(2, n, 1, 3)) * 0.4
    pos = (centre + QUAD[None, :, :1] * a + QUAD[None, :, 1:2] * b).reshape(-1, 3)
    faces = (QUAD_F[None] + 4 * np.arange(n)[:, None, None]).reshape(-1, 3)
    cell = rng.integers(0, 4, n)
    uvs = (atlas_cell_uv(cell)[:, None, :] + 0.5 * QUAD_UV[None]).reshape(-1, 2)
    return pos.astype(np.float32), faces, uvs.astype(np.float32), mask


def test_cropped_cutouts_give_the_same_hits_with_few_recasts():
    pos, faces, uvs, mask = _leaf_cards()
    kw = dict(uvs=uvs, face_mask=np.zeros(len(faces), np.int32), masks=[mask], batch=4096)
    plain = RayCaster(pos, faces, alpha_crop=False, **kw)
    crop = RayCaster(pos, faces, **kw)
    assert crop.crop_stats["distinct_uv_triangles"] == 8
    assert crop.crop_stats["cropped_faces"] == len(faces)
    rng = np.random.default_rng(3)
    o = rng.uniform(-1.5, 1.5, (40000, 3)).astype(np.float32)
    d = rng.normal(size=(40000, 3)).astype(np.float32)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    a, b = plain.intersect(o, d), crop.intersect(o, d)
    assert 0.1 < a.hit.mean() < 0.9
    same = a.prim == b.prim
    assert same.mean() > 0.9999  # a ray grazing a crop edge in Embree's fast mode may differ
    np.testing.assert_allclose(b.t[same & a.hit], a.t[same & a.hit], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(b.u[same & a.hit], a.u[same & a.hit], atol=1e-4)
    np.testing.assert_allclose(b.v[same & a.hit], a.v[same & a.hit], atol=1e-4)
    # The atlas is 74 % transparent: uncropped, most hits are re-cast; cropped, few.
    assert plain.alpha_recasts > 0.5 * a.hit.sum()
    assert crop.alpha_recasts < 0.1 * plain.alpha_recasts
    # The reference rates: plain Embree on the traced (cropped) scene and on the input quads.
    # Cropped, plain Embree stops at only a few transparent texels; on the quads, at many.
    raw_crop = (crop.intersect_raw(o, d) >= 0).mean()
    raw_input = crop.intersect_raw(o, d, input_mesh=True)
    assert b.hit.mean() <= raw_crop < 1.1 * b.hit.mean() < (raw_input >= 0).mean()
    assert (raw_input == plain.intersect_raw(o, d)).all()


def test_crop_covers_every_opaque_texel_and_little_else():
    from lumifolia.transfer.alpha_crop import crop_cutout_faces

    pos, faces, uvs, mask = _leaf_cards(n=4, seed=5)
    c = crop_cutout_faces(pos, faces, uvs, np.zeros(len(faces), np.int32), [mask])
    h, w = mask.shape
    for f in range(len(faces)):
        sub = np.nonzero(c.parent == f)[0]
        tri_uv = uvs[faces[f]].astype(np.float64)
        # Barycentric corners of the crop's triangles on face f, in texel space.
        bm = c.bary_map[sub].astype(np.float64)
        corners = np.stack([bm[:, 0:2], bm[:, 0:2] + bm[:, 2:4], bm[:, 0:2] + bm[:, 4:6]], 1)
        e1, e2 = tri_uv[1] - tri_uv[0], tri_uv[2] - tri_uv[0]
        tx = (tri_uv[0] + corners[..., :1] * e1 + corners[..., 1:] * e2) * [w, h]
        # Every opaque texel centre inside face f lies in one of its crop triangles.
        rr, cc = np.nonzero(mask)
        p = np.stack([cc + 0.5, rr + 0.5], 1)
        t = tri_uv * [w, h]

        def inside(p, t, eps=0.0):
            s = [
                (
                    (t[..., (i + 1) % 3, 0] - t[..., i, 0]) * (p[:, None, 1] - t[..., i, 1])
                    - (t[..., (i + 1) % 3, 1] - t[..., i, 1]) * (p[:, None, 0] - t[..., i, 0])
                )
                for i in range(3)
            ]
            s = np.stack(s, -1)
            return (s >= -eps).all(-1) | (s <= eps).all(-1)

        in_face = inside(p, t[None])[:, 0]
        covered = inside(p[in_face], tx, eps=1e-6).any(axis=1)
        assert in_face.sum() > 100 and covered.all()
        # ... and the crop is far smaller than the face (the leaf fills 26 % of its cell).
        e1, e2 = tx[:, 1] - tx[:, 0], tx[:, 2] - tx[:, 0]
        area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
        e1, e2 = t[1] - t[0], t[2] - t[0]
        face_area = 0.5 * abs(e1[0] * e2[1] - e1[1] * e2[0])
        assert area < 0.45 * face_area
        assert area > in_face.sum() * 0.99  # at least the opaque texels' own area


def test_crop_drops_transparent_faces_and_keeps_seam_faces_whole():
    from lumifolia.transfer.alpha_crop import crop_cutout_faces

    mask = np.zeros((8, 8), bool)
    mask[:, 5:] = True  # u ≥ 0.625 opaque
    pos = np.concatenate([QUAD, QUAD + [0, 0, 1]])
    faces = np.concatenate([QUAD_F, QUAD_F + 4])
    # Quad 0 spans u ∈ [0, 0.5], all transparent; quad 1 spans u ∈ [0.7, 1.7].
    uvs = np.concatenate([QUAD_UV * [0.5, 1.0], QUAD_UV + [0.7, 0.0]])
    c = crop_cutout_faces(pos, faces, uvs, np.zeros(4, np.int32), [mask])
    assert c.stats["dropped_faces"] == 2  # both triangles of quad 0 are over u < 0.5 only
    assert c.stats["whole_faces"] == 2  # quad 1 wraps around: left whole, alpha-tested
    assert set(c.parent.tolist()) == {2, 3}
