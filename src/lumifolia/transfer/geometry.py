"""Flatten a PlantModel into the global arrays the ray caster and the bounce solver need.

All parts are concatenated in part order (the order of ``Transfer`` rows). Which
vertices get a second hemisphere: those of leaf materials and of double-sided
materials (thin surfaces seen and lit from both sides). Bark is closed/opaque:
only side 0 is traced; side 1 stays zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.materials import Material
from lumifolia.plants.model import PlantModel


@dataclass
class FlatMesh:
    positions: np.ndarray  # (V, 3) float32
    normals: np.ndarray  # (V, 3) float32, unit
    uvs: np.ndarray  # (V, 2) float32
    faces: np.ndarray  # (F, 3) int32, global vertex indices
    face_normals: (
        np.ndarray
    )  # (F, 3) float32 unit geometric normals, oriented like the vertex normals
    vertex_material: np.ndarray  # (V,) int32 index into materials
    face_material: np.ndarray  # (F,) int32
    materials: list[Material]
    two_sided: np.ndarray  # (V,) bool: vertex gets side 1 too
    scale: float  # bounding-box diagonal (m), for ray offsets
    inset: (
        np.ndarray
    )  # (V, 3) float32: tiny step from the vertex into its own one-ring (see ray_inset)

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[0])


def is_two_sided(material: Material) -> bool:
    return material.kind == "leaf" or bool(material.double_sided)


def flatten(model: PlantModel) -> FlatMesh:
    """Concatenate the parts; validate what the ray caster relies on (finite, in-range indices)."""
    if not model.parts:
        raise LumifoliaError(f"plant {model.name!r} has no mesh parts")
    pos, nrm, uv, fcs, vm, fm, ts = [], [], [], [], [], [], []
    offset = 0
    for i, part in enumerate(model.parts):
        p = np.asarray(part.positions, np.float32).reshape(-1, 3)
        n = np.asarray(part.normals, np.float32).reshape(-1, 3)
        f = np.asarray(part.faces).reshape(-1, 3)
        nv = p.shape[0]
        where = f"plant {model.name!r}, part {i} ({part.material.name!r})"
        if n.shape[0] != nv:
            raise LumifoliaError(f"{where}: {n.shape[0]} normals for {nv} positions")
        if not (np.isfinite(p).all() and np.isfinite(n).all()):
            raise LumifoliaError(f"{where}: positions or normals hold NaN/Inf")
        if f.size and (f.min() < 0 or f.max() >= nv):
            raise LumifoliaError(f"{where}: face index out of range 0..{nv - 1}")
        if part.uvs is not None and np.asarray(part.uvs).shape[0] == nv:
            u = np.asarray(part.uvs, np.float32).reshape(-1, 2)
        else:
            u = np.zeros((nv, 2), np.float32)
        pos.append(p)
        nrm.append(n)
        uv.append(u)
        fcs.append(f.astype(np.int64) + offset)
        vm.append(np.full(nv, i, np.int32))
        fm.append(np.full(f.shape[0], i, np.int32))
        ts.append(np.full(nv, is_two_sided(part.material)))
        offset += nv
    positions = np.concatenate(pos)
    normals = np.concatenate(nrm).astype(np.float64)
    faces = np.concatenate(fcs).astype(np.int32)
    tri = positions[faces].astype(np.float64)
    ng = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    # Vertex normals of zero length (degenerate imports) fall back to the area-weighted face normal.
    length = np.linalg.norm(normals, axis=1)
    bad = length < 1e-8
    if bad.any():
        acc = np.zeros_like(normals)
        for k in range(3):
            np.add.at(acc, faces[:, k], ng)
        normals[bad] = acc[bad]
        length = np.linalg.norm(normals, axis=1)
        normals[length < 1e-20] = (0.0, 1.0, 0.0)
        length = np.linalg.norm(normals, axis=1)
    normals = normals / length[:, None]
    # Orient each geometric normal like its vertices' shading normals (front = side 0).
    agree = np.einsum("fj,fj->f", ng, normals[faces].sum(axis=1))
    ng = np.where(agree[:, None] < 0.0, -ng, ng)
    ng_len = np.linalg.norm(ng, axis=1, keepdims=True)
    ng = ng / np.maximum(ng_len, 1e-30)
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    scale = float(np.linalg.norm(hi - lo)) or 1.0
    inset = ray_inset(positions.astype(np.float64), faces, 1e-4 * scale)
    return FlatMesh(
        positions=np.ascontiguousarray(positions, np.float32),
        normals=normals.astype(np.float32),
        uvs=np.concatenate(uv),
        faces=faces,
        face_normals=ng.astype(np.float32),
        vertex_material=np.concatenate(vm),
        face_material=np.concatenate(fm),
        materials=[p.material for p in model.parts],
        two_sided=np.concatenate(ts),
        scale=scale,
        inset=inset,
    )


def ray_inset(positions: np.ndarray, faces: np.ndarray, eps: float) -> np.ndarray:
    """Per vertex, a step of min(eps, 1% of the distance) towards the centroid of its triangles.

    Rays start from just inside the vertex's own surface patch rather than at the vertex:
    otherwise, where other faces meet the vertex (a box corner, a leaf at its twig), the start
    point lies on their boundary edges and rays out through the crease touch only edges, which
    no intersector reports reliably.
    """
    v = positions.shape[0]
    centroid = positions[faces].mean(axis=1)  # (F, 3)
    acc = np.zeros((v, 3))
    cnt = np.zeros(v)
    for k in range(3):
        np.add.at(acc, faces[:, k], centroid)
        np.add.at(cnt, faces[:, k], 1.0)
    step = np.where(cnt[:, None] > 0, acc / np.maximum(cnt, 1.0)[:, None] - positions, 0.0)
    dist = np.linalg.norm(step, axis=1)
    length = np.minimum(eps, 0.01 * dist)
    return (step * (length / np.maximum(dist, 1e-30))[:, None]).astype(np.float32)


def alpha_masks(mesh: FlatMesh) -> tuple[np.ndarray, list[np.ndarray]]:
    """Per-face index into a list of boolean opacity masks (-1: opaque face), and the masks.

    A material is cut out when its alpha mode is MASK or BLEND (BLEND is treated as MASK
    at its cutoff for shadows) and its colour texture has an alpha channel.
    """
    masks: list[np.ndarray] = []
    per_material = np.full(len(mesh.materials), -1, np.int32)
    for i, m in enumerate(mesh.materials):
        tex = m.color_texture
        if (
            m.alpha_mode in ("MASK", "BLEND")
            and tex is not None
            and tex.ndim == 3
            and tex.shape[-1] == 4
        ):
            per_material[i] = len(masks)
            masks.append(np.asarray(tex[..., 3]) >= m.alpha_cutoff)
    return per_material[mesh.face_material], masks
