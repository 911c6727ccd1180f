"""The crown occlusion volume (transfer.volume): analytic visibility, GL layout, cache."""

from __future__ import annotations

import numpy as np
import pytest
from meshes import bark, leaf, model, quad

from lumifolia.errors import LumifoliaError
from lumifolia.transfer.volume import TransferVolume, compute_volume


def _square_view_factor(half: float, h: float) -> float:
    """View factor from a point to a parallel square of side 2·half centred h above it: four
    corner rectangles, F = (1/2π)[A/√(1+A²) atan(B/√(1+A²)) + B/√(1+B²) atan(A/√(1+B²))]."""
    a = b = half / h
    f = (a / np.sqrt(1 + a * a) * np.arctan(b / np.sqrt(1 + a * a))) * 2
    return 4 * f / (2 * np.pi)


def test_volume_under_an_opaque_square_matches_the_view_factor():
    roof = model([quad((0, 2.0, 0), 1.0, "-y", bark(), grid=1)])
    box = np.array([[-0.2, 0.0, -0.2], [0.2, 1.6, 0.2]])  # a column below the roof's centre
    vol = compute_volume(roof, 4, order=3, samples=4096, use_cache=False, progress=False, box=box)
    c = vol.cell_centres().reshape(-1, 3)
    up = np.tile([0.0, 1.0, 0.0], (c.shape[0], 1))
    got = vol.cosine_visibility(c, up)
    want = np.array([1.0 - _square_view_factor(1.0, 2.0 - y) for y in c[:, 1]])
    # Off-centre cells (±0.15 m) see a slightly smaller roof; order-3 truncation adds ~1 %.
    np.testing.assert_allclose(got, want, atol=0.035)
    assert got.min() < 0.55 and got.max() > 0.7  # the field does vary with height
    # The renderer's lookup, half a cell up, sees more of the roof: lower visibility.
    assert np.all(vol.offset_visibility(c, up) <= got + 1e-6)
    # Looking down, nothing is in the way: the lower hemisphere is open.
    down = vol.cosine_visibility(c, -up)
    np.testing.assert_allclose(down, 1.0, atol=0.03)
    # DC term: the fraction of the whole sphere that is open, 1 - Ω/4π (Ω of the square).
    omega = 4 * np.arcsin(1.0 / (1.0 + (2.0 - c[:, 1]) ** 2))
    dc = vol.sample(c)[:, 0] / (2 * np.sqrt(np.pi))
    np.testing.assert_allclose(dc, 1 - omega / (4 * np.pi), atol=0.01)


def test_inside_a_closed_box_nothing_is_open_and_trilinear_matches_cells():
    from meshes import box as closed_box

    m = model(closed_box(1.0, bark(), grid=2))
    vol = compute_volume(
        m, 4, samples=256, use_cache=False, progress=False, box=np.array([[-0.8] * 3, [0.8] * 3])
    )
    assert np.abs(vol.coeffs).max() < 1e-6
    open_m = model([quad((0, 50, 0), 0.01, "-y", leaf())])  # a tiny leaf far away
    b = np.array([[-1.0] * 3, [1.0] * 3])
    v = compute_volume(open_m, 3, samples=256, use_cache=False, progress=False, box=b)
    c = v.cell_centres().reshape(-1, 3)
    np.testing.assert_allclose(v.sample(c), v.coeffs.reshape(-1, 9), atol=1e-6)
    np.testing.assert_allclose(v.cosine_visibility(c, np.tile([1.0, 0, 0], (27, 1))), 1, atol=2e-3)
    vv = v.vertex_visibility(open_m)
    assert vv.shape == (4, 2) and vv.dtype == np.float32
    np.testing.assert_allclose(vv, 1.0, atol=5e-3)  # the leaf's corners, in the open, both sides


def test_gl_layout_and_cache(tmp_path, recwarn):
    m = model([quad((0, 1, 0), 0.5, "+y", leaf(), grid=2)])
    kw = dict(resolution=4, samples=64, cache_dir=tmp_path, progress=False)
    v = compute_volume(m, **kw)
    slices = v.texture_slices()
    assert [s.shape for s in slices] == [(4, 4, 4, 4)] * 3 and slices[0].dtype == np.float16
    flat = np.concatenate(slices, axis=-1)[..., :9].astype(np.float32)
    np.testing.assert_allclose(flat, v.coeffs, atol=2e-3)
    assert np.all(slices[2][..., 1:] == 0)  # padding
    again = compute_volume(m, **kw)
    assert again.cached and np.array_equal(again.coeffs, v.coeffs)
    (f,) = list((tmp_path / "volume").glob("*.npz"))
    f.write_bytes(b"not a zip")
    healed = compute_volume(m, **kw)
    assert not healed.cached and np.array_equal(healed.coeffs, v.coeffs)
    assert compute_volume(m, **kw).cached


def test_bad_settings():
    m = model([quad((0, 1, 0), 0.5, "+y", leaf())])
    for kw in ({"resolution": 1}, {"order": 0}, {"samples": float("nan")}, {"seed": -1}):
        with pytest.raises(LumifoliaError):
            compute_volume(m, use_cache=False, progress=False, **kw)
    with pytest.raises(LumifoliaError, match="LUMIFOLIA_MAX_PRT_VOLUME_CELLS"):
        compute_volume(m, resolution=1000, use_cache=False, progress=False)
    assert isinstance(compute_volume(m, 2, samples=16, use_cache=False, progress=False),
                      TransferVolume)  # fmt: skip
