"""PlantModel: triangle meshes grouped by material, in the object frame (y up, metres)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lumifolia.materials import Material


@dataclass
class MeshPart:
    """One material's triangles.

    positions (V,3) float32, normals (V,3) float32 unit, tangents (V,4) float32 (xyz unit,
    w = ±1 handedness, bitangent = w · cross(n, t)), uvs (V,2) float32, faces (F,3) int32.
    """

    material: Material
    positions: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray
    #: (V,) bool: vertices whose UVs the file did not give (a planar projection stands in);
    #: None when every vertex had UVs. Used by the leaf split (plants/leafsplit.py).
    uv_missing: np.ndarray | None = None

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_triangles(self) -> int:
        return int(self.faces.shape[0])


@dataclass
class PlantModel:
    """A plant: its parts, a name, and where it came from."""

    name: str
    parts: list[MeshPart]
    source: Path | None = None
    meta: dict = field(default_factory=dict)

    @property
    def n_vertices(self) -> int:
        return sum(p.n_vertices for p in self.parts)

    @property
    def n_triangles(self) -> int:
        return sum(p.n_triangles for p in self.parts)

    @property
    def bounds(self) -> np.ndarray:
        """[[min xyz], [max xyz]] over all parts, float64 (2, 3)."""
        pts = np.concatenate([p.positions for p in self.parts], axis=0)
        return np.stack([pts.min(axis=0), pts.max(axis=0)]).astype(np.float64)

    def vertex_offsets(self) -> np.ndarray:
        """Start index of each part's vertices in the concatenation of all parts, plus the total."""
        return np.concatenate([[0], np.cumsum([p.n_vertices for p in self.parts])]).astype(np.int64)
