"""Fixtures for the sky tests: the real skies, loaded once, and the synthetic-sky factory."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from .sky_helpers import REAL_SKIES, make_synthetic


@pytest.fixture(scope="session")
def sky_dir(shared_data) -> Path:
    d = shared_data / "skies"
    assert all((d / n).is_file() for n in REAL_SKIES), f"real skies missing in {d}"
    return d


@pytest.fixture(scope="session")
def real_skies(sky_dir) -> dict[str, np.ndarray]:
    """The four real skies, loaded once per session (read-only arrays)."""
    from lumifolia.sky import load_hdr

    out = {}
    for name in REAL_SKIES:
        img = load_hdr(sky_dir / name)
        img.setflags(write=False)
        out[name] = img
    return out


@pytest.fixture(scope="session")
def synthetic():
    return make_synthetic
