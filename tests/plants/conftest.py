"""Fixtures for the plant tests: the real data folder and one full broadleaf tree."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from lumifolia.plants import build_species

DATA = (Path(__file__).resolve().parents[2] / ".." / "shared" / "data").resolve()


@pytest.fixture(scope="session")
def data_root() -> Path:
    assert (DATA / "plants").is_dir(), f"real test data missing: {DATA}"
    return DATA


@pytest.fixture(scope="session")
def broadleaf():
    """The full default broadleaf (≈1–2 s to build): built once for all plant tests."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a procedural tree must need no repairs
        return build_species("broadleaf", seed=0)
