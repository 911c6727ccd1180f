"""Building, checking and repairing MeshParts; whole-model transforms.

Every part that leaves this module has float32 positions, unit float32 normals,
(V, 4) float32 tangents, float32 UVs and int32 faces, with no NaN/Inf and no
degenerate triangles (those are dropped with a warning naming the count).
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError, LumifoliaError
from lumifolia.materials import Material
from lumifolia.plants.geometry import (
    compute_tangents,
    planar_uvs,
    triangle_areas,
    unit_normals,
)
from lumifolia.plants.model import MeshPart, PlantModel

#: Triangles with an area below this (m²) are "zero-area"; they are kept (see make_part).
DEGENERATE_AREA = 1e-14


class PlantWarning(UserWarning):
    """A documented repair was made while loading a plant (see docs/plants.md)."""


def warn(msg: str) -> None:
    warnings.warn(msg, PlantWarning, stacklevel=3)


def make_part(
    material: Material,
    positions: np.ndarray,
    faces: np.ndarray,
    normals: np.ndarray | None = None,
    uvs: np.ndarray | None = None,
    *,
    source: str | Path | None = None,
    tangents: np.ndarray | None = None,
    drop_degenerate: bool = True,
    position_ids: np.ndarray | None = None,
    uv_missing: np.ndarray | None = None,
) -> MeshPart:
    """Validate and complete one material's mesh.

    NaN/Inf positions raise InputFileError (naming ``source``); missing UVs are replaced by a
    planar projection (warning); missing or zero normals are computed from the faces.
    Degenerate triangles — a corner repeated (same vertex, or same source position index in
    ``position_ids``) — are dropped with a warning giving the count. Triangles with distinct
    corners but zero area (duplicated vertices at one place: Quaternius Birch_1 has 6) are
    kept: they draw nothing and catch no rays, and the source's triangle count is kept.
    """
    where = source if source is not None else material.name
    pos = np.asarray(positions, np.float64)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise LumifoliaError(f"{where}: positions must be (V, 3), got {pos.shape}")
    bad = ~np.isfinite(pos).all(axis=1)
    if bad.any():
        raise InputFileError(
            where, f"material {material.name!r}: {int(bad.sum())} vertices have NaN/Inf coordinates"
        )
    if f.size and (f.min() < 0 or f.max() >= pos.shape[0]):
        raise InputFileError(
            where, f"material {material.name!r}: face index out of range (0..{pos.shape[0] - 1})"
        )
    if drop_degenerate and f.size:
        g = f if position_ids is None else np.asarray(position_ids)[f]
        drop = (g[:, 0] == g[:, 1]) | (g[:, 1] == g[:, 2]) | (g[:, 0] == g[:, 2])
        if drop.any():
            warn(
                f"{where}: material {material.name!r}: dropped {int(drop.sum())} degenerate "
                "triangles"
            )
            f = f[~drop]
    miss = None if uv_missing is None else np.asarray(uv_missing, bool).reshape(-1)
    if uvs is None:
        warn(f"{where}: material {material.name!r} has no UVs; using a planar projection")
        uv = planar_uvs(pos)
        miss = np.ones(pos.shape[0], bool)
    else:
        uv = np.asarray(uvs, np.float64)
        if uv.shape != (pos.shape[0], 2):
            raise LumifoliaError(f"{where}: uvs must be ({pos.shape[0]}, 2), got {uv.shape}")
        if not np.isfinite(uv).all():
            raise InputFileError(where, f"material {material.name!r}: NaN/Inf texture coordinates")
    n = unit_normals(normals if normals is not None else np.zeros_like(pos), pos, f)
    if tangents is None:
        t = compute_tangents(pos, n, uv, f)
    else:
        t = np.asarray(tangents, np.float32)
    return MeshPart(
        material=material,
        positions=pos.astype(np.float32),
        normals=n.astype(np.float32),
        tangents=t.astype(np.float32),
        uvs=uv.astype(np.float32),
        faces=f.astype(np.int32),
        uv_missing=miss if miss is not None and miss.any() else None,
    )


def check_some_area(path: str | Path, parts: list[MeshPart], n_faces: int) -> None:
    """Zero-area triangles with distinct corners are kept (they keep a source's count), but a
    model made only of them draws nothing: an error, not an invisible plant."""
    if all(float(triangle_areas(p.positions, p.faces).max()) < DEGENERATE_AREA for p in parts):
        raise InputFileError(
            path, f"all {n_faces} triangles are degenerate (zero area): nothing to draw"
        )


def transform_model(model: PlantModel, matrix3: np.ndarray, offset=(0.0, 0.0, 0.0)) -> PlantModel:
    """Apply p' = M p + offset (M a rotation × uniform scale) to every part, in a copy."""
    m = np.asarray(matrix3, np.float64)
    off = np.asarray(offset, np.float64)
    det = np.linalg.det(m)
    parts = []
    for p in model.parts:
        pos = p.positions.astype(np.float64) @ m.T + off
        nrm = p.normals.astype(np.float64) @ np.linalg.inv(m)  # inverse transpose, as rows
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-20)
        tan = p.tangents.copy()
        t3 = p.tangents[:, :3].astype(np.float64) @ m.T
        t3 /= np.maximum(np.linalg.norm(t3, axis=1, keepdims=True), 1e-20)
        tan[:, :3] = t3
        faces = p.faces if det > 0 else p.faces[:, ::-1].copy()
        parts.append(
            replace(
                p,
                positions=pos.astype(np.float32),
                normals=nrm.astype(np.float32),
                tangents=tan.astype(np.float32),
                faces=faces,
            )
        )
    return PlantModel(name=model.name, parts=parts, source=model.source, meta=dict(model.meta))


Z_UP_TO_Y_UP = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # (x, y, z) → (x, z, -y)


def up_axis_matrix(up_axis: str) -> np.ndarray:
    """Rotation taking a source frame with the given up axis to lumifolia's y-up frame."""
    up = up_axis.lower()
    if up == "y":
        return np.eye(3)
    if up == "z":
        return Z_UP_TO_Y_UP.copy()
    raise LumifoliaError(f"up_axis must be 'y' or 'z', got {up_axis!r}")


def trunk_base(model: PlantModel, band: float = 0.02) -> np.ndarray:
    """Where the trunk meets the ground: x, z = centroid of the bark vertices in the lowest
    ``band`` of the height (all vertices if there is no bark), y = their lowest point."""
    bark = [p.positions for p in model.parts if p.material.kind == "bark" and p.n_vertices]
    pts = np.concatenate(bark or [p.positions for p in model.parts]).astype(np.float64)
    lo, hi = pts[:, 1].min(), pts[:, 1].max()
    low = pts[pts[:, 1] <= lo + band * max(hi - lo, 1e-9)]
    return np.array([low[:, 0].mean(), lo, low[:, 2].mean()])


def recenter(model: PlantModel) -> PlantModel:
    """Translate so that :func:`trunk_base` is at the origin (scenes place plants by it)."""
    base = trunk_base(model)
    out = transform_model(model, np.eye(3), -base)
    out.meta["recentered_by"] = (-base).tolist()
    return out
