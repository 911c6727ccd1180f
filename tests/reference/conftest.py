"""Fixtures of the reference tests."""

from __future__ import annotations

import pytest

from lumifolia.reference.variant import ensure_variant


@pytest.fixture(scope="session")
def mi():
    """Mitsuba with the reference variant active (llvm_ad_rgb here and in CI)."""
    import mitsuba

    ensure_variant()
    return mitsuba
