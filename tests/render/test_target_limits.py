"""A frame larger than the driver's limits is refused before any GL allocation."""

from __future__ import annotations

import pytest

from lumifolia.errors import LumifoliaError
from lumifolia.render.context import shared_context
from lumifolia.render.targets import HdrTarget


def test_oversized_frame_is_refused_with_the_driver_limit():
    ctx = shared_context()
    cap = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
    with pytest.raises(LumifoliaError, match="GL_MAX_TEXTURE_SIZE") as err:
        HdrTarget(ctx, cap + 1, 4)
    assert f"{cap + 1}×4" in str(err.value)
    assert ctx.error == "GL_NO_ERROR"  # refused before GL saw it


def test_largest_side_the_driver_allows_is_accepted():
    ctx = shared_context()
    cap = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
    target = HdrTarget(ctx, cap, 2)
    assert target.size == (cap, 2)
