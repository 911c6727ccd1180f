"""Real data shared by the transfer tests (../shared/data: Quaternius trees, Poly Haven skies)."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


@pytest.fixture(scope="session")
def real_birch():
    """Quaternius Birch_1 as the shipped species file binds it (cut-out leaf texture)."""
    from lumifolia.plants import load_plant

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_plant("quaternius_birch_1")


@pytest.fixture(scope="session")
def kloofendal():
    from lumifolia.transfer.measure import sky_coefficients

    path = SHARED / "skies" / "kloofendal_48d_partly_cloudy_puresky_1k.hdr"
    assert path.is_file(), f"real test data missing: {path}"
    return sky_coefficients(path, 3)
