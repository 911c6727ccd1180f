"""Normal maps from colour (paper §3.1) and MikkTSpace-style tangents."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.plants import compute_tangents, normal_map_from_color


def test_flat_colour_gives_flat_normal_map():
    img = np.full((16, 24, 4), [0.3, 0.5, 0.1, 1.0], np.float32)
    n = normal_map_from_color(img, strength=5.0)
    assert n.shape == (16, 24, 3) and n.dtype == np.float32
    assert (n == np.array([0.0, 0.0, 1.0], np.float32)).all()  # exactly


def test_ramp_tilts_against_the_gradient():
    """h = a·x (intensity rising with u): n ∝ (-s·a, 0, 1) in the interior, exactly."""
    w, a, s = 32, 0.01, 3.0
    x = np.arange(w, dtype=np.float32) * a
    img = np.repeat(np.repeat(x[None, :, None], 8, 0), 3, 2)  # mean over RGB = x
    n = normal_map_from_color(img, strength=s)
    inner = n[:, 1:-1]
    expect = np.array([-s * a, 0.0, 1.0]) / np.sqrt((s * a) ** 2 + 1)
    np.testing.assert_allclose(inner, np.broadcast_to(expect, inner.shape), atol=1e-6)
    # along v (rows, down the image): tilt goes to -y
    n2 = normal_map_from_color(np.transpose(img, (1, 0, 2)), strength=s)
    assert (n2[1:-1, :, 1] < -0.02).all() and np.abs(n2[1:-1, :, 0]).max() < 1e-7
    # stronger strength → more tilt; unit length everywhere
    n3 = normal_map_from_color(img, strength=2 * s)
    assert (n3[:, 1:-1, 0] < inner[..., 0]).all()
    np.testing.assert_allclose(np.linalg.norm(n3, axis=-1), 1.0, atol=1e-6)


def test_cutout_texels_do_not_make_cliffs():
    img = np.zeros((16, 16, 4), np.float32)
    img[..., :3] = 0.4
    img[4:12, 4:12, 3] = 1.0  # opaque square, bright = 0.4; outside alpha 0, black
    img[~(img[..., 3] > 0)] = [0, 0, 0, 0]
    n = normal_map_from_color(img, strength=4.0, alpha_cutoff=0.5)
    assert (n == np.array([0, 0, 1], np.float32)).all()
    assert not (normal_map_from_color(img, strength=4.0) == [0, 0, 1]).all()


def _quad(uvs):
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 0, -1], [0, 0, -1]], np.float32)  # in y = 0 plane
    nrm = np.tile([0.0, 1.0, 0.0], (4, 1)).astype(np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    return pos, nrm, np.asarray(uvs, np.float32), faces


def test_tangents_follow_u_and_handedness():
    # u along +x, v along -z (v increases from vertex 0 to 3)
    pos, nrm, uv, f = _quad([[0, 0], [1, 0], [1, 1], [0, 1]])
    t = compute_tangents(pos, nrm, uv, f)
    np.testing.assert_allclose(t[:, :3], np.tile([1, 0, 0], (4, 1)), atol=1e-6)
    # B = w·cross(N, T) must be ∂p/∂v = -z: cross(+y, +x) = -z → w = +1
    np.testing.assert_array_equal(t[:, 3], 1.0)
    # mirrored v → w = -1
    pos, nrm, uv, f = _quad([[0, 1], [1, 1], [1, 0], [0, 0]])
    t = compute_tangents(pos, nrm, uv, f)
    np.testing.assert_allclose(t[:, :3], np.tile([1, 0, 0], (4, 1)), atol=1e-6)
    np.testing.assert_array_equal(t[:, 3], -1.0)


def test_tangents_orthogonalised_against_bent_normals():
    rng = np.random.default_rng(3)
    pos, nrm, uv, f = _quad([[0, 0], [1, 0], [1, 1], [0, 1]])
    nrm = nrm + rng.normal(0, 0.3, nrm.shape).astype(np.float32)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    t = compute_tangents(pos, nrm, uv, f)
    assert np.abs(np.einsum("ij,ij->i", t[:, :3], nrm)).max() < 1e-6
    np.testing.assert_allclose(np.linalg.norm(t[:, :3], axis=1), 1.0, atol=1e-6)
    # Gram–Schmidt of ∂p/∂u = +x against each normal
    ex = np.array([1.0, 0.0, 0.0])
    expect = ex - (nrm @ ex)[:, None] * nrm
    expect /= np.linalg.norm(expect, axis=1, keepdims=True)
    np.testing.assert_allclose(t[:, :3], expect, atol=1e-5)


def test_degenerate_uvs_still_give_a_frame():
    pos, nrm, uv, f = _quad(np.zeros((4, 2)))
    t = compute_tangents(pos, nrm, uv, f)
    assert np.isfinite(t).all()
    assert np.abs(t[:, :3] @ np.array([0, 1.0, 0])).max() < 1e-6


@pytest.mark.parametrize("bad", [np.zeros((4, 4, 2)), np.zeros(5)])
def test_bad_image_shape_is_a_clear_error(bad):
    from lumifolia.errors import LumifoliaError

    with pytest.raises(LumifoliaError, match="shape"):
        normal_map_from_color(bad)
