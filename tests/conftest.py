"""Fixtures every area's tests share."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = (ROOT / ".." / "shared" / "data").resolve()


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """../shared/data beside the checkout (real skies, plants, terrain). Always present in CI."""
    assert SHARED_DATA.is_dir(), f"real test data missing: {SHARED_DATA}"
    return SHARED_DATA


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    """Keep every test's precomputed results out of the user's cache."""
    monkeypatch.setenv("LUMIFOLIA_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.fixture(autouse=True)
def _no_gl_error_leaks():
    """A GL error a test leaves set fails that test (not a later one in another folder).

    Each test starts parked (render/context.py: a persistent framebuffer bound, so a
    framebuffer an earlier test released while bound cannot turn this test's next GL call
    into INVALID_OPERATION) with the error flag cleared. glGetError returns and clears one
    flag; the shared context is only looked at when a test already made it.
    """
    from lumifolia.render import context

    if context._shared is not None:
        context.park(context._shared)
        _ = context._shared.error  # clear what an earlier test's teardown may have left
    yield
    if context._shared is not None:
        err = context._shared.error
        assert err == "GL_NO_ERROR", f"this test left OpenGL error {err} set"
