"""Mip chains follow GL's level sizes (floor(n/2)), so any texture size uploads."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.render.context import shared_context
from lumifolia.render.mipmaps import mip_chain, mipmapped_texture


@pytest.mark.parametrize("size", [(768, 768), (5, 3), (300, 17)])
def test_levels_have_gl_sizes_and_keep_the_mean(size):
    h, w = size
    img = np.random.default_rng(0).random((h, w, 3)).astype(np.float32)
    chain = mip_chain(img)
    for k, lvl in enumerate(chain):
        assert lvl.shape[:2] == (max(h >> k, 1), max(w >> k, 1))
    assert chain[-1].shape[:2] == (1, 1)
    # variable boxes: a constant image stays constant, the mean moves only by the box weights
    flat = mip_chain(np.full((h, w, 3), 0.25, np.float32))
    assert all(np.allclose(lvl, 0.25) for lvl in flat)
    assert np.allclose(chain[-1].reshape(3), img.mean(axis=(0, 1)), atol=0.05)


def test_non_power_of_two_texture_uploads():
    ctx = shared_context()
    img = np.random.default_rng(1).random((768, 768, 3)).astype(np.float32)
    tex = mipmapped_texture(ctx, img, 3)
    assert tex.size == (768, 768)
    assert ctx.error == "GL_NO_ERROR"
    tex.release()
