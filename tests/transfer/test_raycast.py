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
    rc = RayCaster(pos, faces, uvs=uvs, face_mask=[0, 0, 0, 0, -1, -1], masks=[mask], batch=1024)
    o = np.array([[0.25, 0.5, -1.0], [0.75, 0.5, -1.0]], np.float32)
    d = np.array([[0, 0, 1.0], [0, 0, 1.0]], np.float32)
    h = rc.intersect(o, d)
    assert h.prim.tolist() == [5, 0]  # left ray passes two cut-outs, lands on the opaque quad
    assert h.t[0] == pytest.approx(3.0, abs=1e-4) and h.t[1] == pytest.approx(1.0, abs=1e-5)
    assert rc.alpha_recasts == 2
    assert rc.occluded(o, d, tmax=2.5).tolist() == [False, True]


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


def test_subdivided_cutouts_drop_transparent_area_with_the_same_hits():
    # Same stack as above: with 4×4 sub-triangles the cut-out left halves leave the scene, so the
    # left ray reaches the opaque quad with no re-cast, and hits map back to the input faces.
    pos = np.concatenate([QUAD + [0, 0, k] for k in range(3)])
    faces = np.concatenate([QUAD_F + 4 * k for k in range(3)])
    uvs = np.tile(QUAD_UV, (3, 1))
    mask = np.ones((16, 16), bool)
    mask[:, :8] = False
    kw = dict(uvs=uvs, face_mask=[0, 0, 0, 0, -1, -1], masks=[mask], batch=1024)
    plain = RayCaster(pos, faces, **kw)
    sub = RayCaster(pos, faces, alpha_subdivide=4, **kw)
    assert sub.subdivision["dropped"] > 0
    rng = np.random.default_rng(1)
    o = np.concatenate([rng.uniform(0.05, 0.95, (500, 2)), np.full((500, 1), -1.0)], 1)
    d = np.tile([0, 0, 1.0], (500, 1))
    a, b = plain.intersect(o, d), sub.intersect(o, d)
    assert (a.prim == b.prim).all()
    np.testing.assert_allclose(b.t, a.t, atol=1e-4)
    np.testing.assert_allclose(np.c_[b.u, b.v], np.c_[a.u, a.v], atol=1e-5)
    assert 0 <= sub.alpha_recasts < plain.alpha_recasts
    assert (sub.intersect_raw(o, d) >= 0).all()  # the reference runs on the input triangles
