"""GL context for the LOD tests (EGL, llvmpipe here); a GL error after a test fails it."""

from __future__ import annotations

import moderngl
import pytest


@pytest.fixture(scope="session")
def gl_ctx():
    ctx = moderngl.create_context(standalone=True, backend="egl", require=330)
    yield ctx
    ctx.release()


@pytest.fixture(autouse=True)
def _no_gl_error(request):
    yield
    if "gl_ctx" in request.fixturenames:
        ctx = request.getfixturevalue("gl_ctx")
        err = ctx.error
        assert err == "GL_NO_ERROR", f"GL error after test: {err}"
