"""Fixtures for the look tests: the shared GL context (llvmpipe through EGL, never skipped)."""

from __future__ import annotations

import pytest

from lumifolia.render.context import shared_context


@pytest.fixture(scope="session")
def gl_ctx():
    return shared_context()
