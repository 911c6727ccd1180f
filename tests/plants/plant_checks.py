"""Shared checks for plant tests."""

from __future__ import annotations

import numpy as np

from lumifolia.plants.model import PlantModel


def assert_well_formed(model: PlantModel, *, tol: float = 1e-4) -> None:
    """Every part: dtypes, unit normals, unit tangents ⟂ normals, w = ±1, finite UVs."""
    assert model.parts
    for p in model.parts:
        assert p.positions.dtype == np.float32 and p.positions.shape[1] == 3
        assert p.faces.dtype == np.int32 and p.faces.shape[1] == 3
        assert p.normals.dtype == np.float32 and p.tangents.shape == (p.n_vertices, 4)
        assert p.uvs.shape == (p.n_vertices, 2) and np.isfinite(p.uvs).all()
        assert p.faces.min() >= 0 and p.faces.max() < p.n_vertices
        assert np.abs(np.linalg.norm(p.normals, axis=1) - 1).max() < tol
        assert np.abs(np.linalg.norm(p.tangents[:, :3], axis=1) - 1).max() < tol
        assert np.abs(np.einsum("ij,ij->i", p.normals, p.tangents[:, :3])).max() < 1e-3
        assert set(np.unique(p.tangents[:, 3])) <= {-1.0, 1.0}
