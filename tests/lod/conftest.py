"""GL context for the LOD tests (EGL, llvmpipe here); a GL error after a test fails it."""

from __future__ import annotations

import pytest

from lumifolia.render.context import shared_context


@pytest.fixture(scope="session")
def gl_ctx():
    """The process's shared context: a second standalone context would become current on
    creation and leave every later test's shared-context GL calls in the wrong context
    (GL_INVALID_OPERATION / INVALID_VALUE after the forward and shadow passes)."""
    return shared_context()


@pytest.fixture(autouse=True)
def _no_gl_error(request):
    yield
    if "gl_ctx" in request.fixturenames:
        ctx = request.getfixturevalue("gl_ctx")
        err = ctx.error
        assert err == "GL_NO_ERROR", f"GL error after test: {err}"
