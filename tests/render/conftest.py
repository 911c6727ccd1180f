"""Render test fixtures: one shared GL context; any GL error left after a test fails it."""

from __future__ import annotations

import pytest

from lumifolia.render.context import shared_context


@pytest.fixture(scope="session")
def gl_ctx():
    return shared_context()


@pytest.fixture(scope="session")
def renderer(gl_ctx):
    from baking import SceneRenderer

    r = SceneRenderer(gl_ctx)
    yield r
    r.release()


@pytest.fixture(autouse=True)
def _no_gl_errors(request):
    """glGetError after each test: a test that leaves the GL error flag set fails."""
    yield
    ctx = shared_context()
    err = ctx.error
    assert err == "GL_NO_ERROR", f"OpenGL error {err} left by {request.node.name}"


@pytest.fixture(scope="session")
def small_tree():
    """A small procedural broadleaf (lod 3, ~7k triangles) with a cheap but real PRT transfer."""
    from lumifolia.plants import build_species
    from lumifolia.transfer import compute_transfer

    model = build_species("broadleaf", seed=0, height=6.0, lod=3)
    transfer = compute_transfer(model, order=4, samples=96, bounces=1, progress=False)
    return model, transfer
