"""Leaves found by geometry when the materials don't say (issue 15 item 2).

Scanned plants and L-system exports often put leaves and branches in one material (named
"Material" or "tree"), and their leaves often have no UVs: the name rules of
:func:`lumifolia.materials.classify_kind` then call the whole part "other" — no translucency,
no leaf shading, opaque PRT. Such a part is split by its connected components (triangles that
share vertices) and their shape, from the principal extents e1 ≥ e2 ≥ e3 of each component's
vertices (PCA):

* **leaf**: flat (thickness e3 ≤ ``flat_ratio`` × width e2) and small (length e1 ≤
  ``max_leaf_size`` × the plant's largest extent) — a leaf card, blade or needle spray;
* **bark**: everything else — long tubes have a round cross-section (e3 ≈ e2), trunks are big.

The leaf triangles become a part of their own with a new leaf material (``<name>_leaves``:
double-sided, translucent; a plain leaf colour when they had no UVs, which get a planar
projection onto each leaf's own plane), the rest stays in the original material, now "bark".
``leaf_split`` in the species file (or the load_plant option): "auto" (default), "none", or a
table with ``flat_ratio``, ``max_leaf_size``, ``min_leaf_fraction``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.materials import Material, finish_material
from lumifolia.plants.materials_io import PLAIN_COLOR
from lumifolia.plants.mesh import make_part
from lumifolia.plants.model import MeshPart, PlantModel


@dataclass(frozen=True)
class SplitSettings:
    mode: str = "auto"  # "auto" | "none"
    flat_ratio: float = 0.25  # leaf: thickness ≤ flat_ratio × width
    max_leaf_size: float = 0.2  # leaf: length ≤ max_leaf_size × the plant's largest extent
    # split only if leaves are at least this share of the part's triangles (else: not mixed)
    min_leaf_fraction: float = 0.02

    @classmethod
    def from_option(cls, opt, *, where) -> SplitSettings:
        if opt is None:
            return cls()
        if isinstance(opt, str):
            if opt not in ("auto", "none"):
                raise LumifoliaError(
                    f"{where}: leaf_split must be 'auto', 'none' or a table, got {opt!r}"
                )
            return cls(mode=opt)
        if isinstance(opt, dict):
            names = {f.name for f in fields(cls)}
            unknown = set(opt) - names
            if unknown:
                raise LumifoliaError(
                    f"{where}: leaf_split: unknown keys {sorted(unknown)} "
                    f"(allowed: {sorted(names)})"
                )
            kw = {}
            for k, v in opt.items():
                if k == "mode":
                    if v not in ("auto", "none"):
                        raise LumifoliaError(f"{where}: leaf_split.mode must be 'auto' or 'none'")
                    kw[k] = v
                    continue
                try:
                    x = float(v)
                except (TypeError, ValueError):
                    raise LumifoliaError(f"{where}: leaf_split.{k} must be a number") from None
                if not (0.0 <= x <= 1.0):
                    raise LumifoliaError(f"{where}: leaf_split.{k} must be in [0, 1], got {v}")
                kw[k] = x
            return cls(**kw)
        raise LumifoliaError(f"{where}: leaf_split must be 'auto', 'none' or a table")


def components(faces: np.ndarray, n_vertices: int) -> tuple[int, np.ndarray]:
    """Connected components of a triangle mesh by shared vertices: (count, label per face,
    numbered 0..count-1)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    f = np.asarray(faces, np.int64)
    if f.size == 0:
        return 0, np.zeros(0, np.int64)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    g = coo_matrix((np.ones(rows.size, np.int8), (rows, cols)), shape=(n_vertices, n_vertices))
    _, labels = connected_components(g, directed=False)
    # vertices no face uses are components of their own: number only the faces' components
    uniq, face_label = np.unique(labels[f[:, 0]], return_inverse=True)
    return int(uniq.size), face_label.ravel()


def component_extents(
    positions: np.ndarray, faces: np.ndarray, n: int, face_label: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per component: principal extents (n, 3) sorted e1 ≥ e2 ≥ e3 (max − min of the vertices
    along each PCA axis), the axes (n, 3, 3) as rows, and the centroid (n, 3)."""
    p = np.asarray(positions, np.float64)
    V = p.shape[0]
    vlabel = np.full(V, -1, np.int64)
    vlabel[faces.ravel()] = np.repeat(face_label, 3)
    used = vlabel >= 0
    lab, pts = vlabel[used], p[used]
    cnt = np.bincount(lab, minlength=n).astype(np.float64)
    mean = np.stack([np.bincount(lab, pts[:, k], n) for k in range(3)], 1) / cnt[:, None]
    d = pts - mean[lab]
    cov = np.zeros((n, 3, 3))
    for i in range(3):
        for j in range(i, 3):
            cov[:, i, j] = cov[:, j, i] = np.bincount(lab, d[:, i] * d[:, j], n) / cnt
    _, vec = np.linalg.eigh(cov)  # ascending eigenvalues; columns are axes
    axes = np.transpose(vec[:, :, ::-1], (0, 2, 1))  # rows: e1, e2, e3 directions
    proj = np.einsum("vk,vjk->vj", d, axes[lab])
    hi = np.full((n, 3), -np.inf)
    lo = np.full((n, 3), np.inf)
    np.maximum.at(hi, lab, proj)
    np.minimum.at(lo, lab, proj)
    return hi - lo, axes, mean


def classify_components(part: MeshPart, plant_extent: float, s: SplitSettings) -> dict:
    """Which faces of ``part`` are leaves, and the numbers behind it (for `plant info`)."""
    n, label = components(part.faces, part.n_vertices)
    ext, axes, cen = component_extents(part.positions, part.faces, n, label)
    e1, e2, e3 = ext[:, 0], ext[:, 1], ext[:, 2]
    flat = e3 <= s.flat_ratio * np.maximum(e2, 1e-12)
    small = e1 <= s.max_leaf_size * plant_extent
    leaf = flat & small
    return {
        "components": int(n),
        "label": label,
        "leaf_component": leaf,
        "axes": axes,
        "centroid": cen,
        "leaf_faces": leaf[label],
    }


def _needs_split(part: MeshPart) -> bool:
    m = part.material
    if m.provenance.get("kind") not in ("rule", None):
        return False  # the species file or the file's own extras said what it is
    return m.kind == "other" or (part.uv_missing is not None and bool(part.uv_missing.any()))


def split_mixed_parts(model: PlantModel, s: SplitSettings, *, where) -> None:
    """Split every mixed part of ``model`` (see module doc), in place; record the split in
    ``model.meta["leaf_split"]`` (one entry per part looked at)."""
    if s.mode == "none" or not model.parts:
        return
    extent = float(np.ptp(model.bounds, axis=0).max())
    new_parts: list[MeshPart] = []
    report = []
    leaf_mats: dict[int, Material] = {}
    for part in model.parts:
        if not _needs_split(part) or part.n_triangles == 0:
            new_parts.append(part)
            continue
        c = classify_components(part, extent, s)
        lf = c["leaf_faces"]
        n_leaf = int(lf.sum())
        entry = {
            "material": part.material.name,
            "components": c["components"],
            "leaf_components": int(c["leaf_component"].sum()),
            "leaf_triangles": n_leaf,
            "bark_triangles": int(part.n_triangles - n_leaf),
        }
        if n_leaf < s.min_leaf_fraction * part.n_triangles:
            entry["reason"] = (
                f"no flat small components (thickness ≤ {s.flat_ratio:g} × width, "
                f"length ≤ {s.max_leaf_size:g} × plant size): not split"
            )
            report.append(entry)
            new_parts.append(part)
            continue
        m = part.material
        if n_leaf == part.n_triangles:
            entry["reason"] = "every component is flat and small: all leaves"
            _make_leaf_material(m, reason=entry["reason"])
            new_parts.append(_leaf_uvs(part, c, np.ones(part.n_triangles, bool), m, where))
            report.append(entry)
            continue
        entry["reason"] = (
            f"{entry['leaf_components']} of {c['components']} components are flat "
            f"(thickness ≤ {s.flat_ratio:g} × width) and small (≤ "
            f"{s.max_leaf_size:g} × plant size): leaves; the rest (tubes, trunk) "
            "bark"
        )
        if id(m) not in leaf_mats:
            leaf_mats[id(m)] = _leaf_material_from(m, entry["reason"])
            _make_bark_material(m, entry["reason"])
        new_parts.append(_sub_part(part, ~lf, m, where))
        new_parts.append(_leaf_uvs(part, c, lf, leaf_mats[id(m)], where))
        report.append(entry)
    model.parts = new_parts
    if report:
        model.meta["leaf_split"] = report


def _reset_guesses(m: Material) -> None:
    for key in ("roughness", "isotropy", "f0", "translucency"):
        if m.provenance.get(key) == "guess":
            del m.provenance[key]


def _make_bark_material(m: Material, reason: str) -> None:
    _reset_guesses(m)
    m.translucency = 0.0
    m.translucency_color = np.zeros(3, np.float32)
    m.provenance["kind"] = "geometry"
    finish_material(m, kind="bark")
    m.provenance["kind_reason"] = f"leaf split by geometry: {reason}"


def _make_leaf_material(m: Material, reason: str) -> None:
    _reset_guesses(m)
    bc = np.asarray(m.base_color, np.float64)
    grey = float(np.ptp(bc)) < 0.02 * max(float(bc.max()), 1e-6)  # an exporter default (0.64)
    if m.color_texture is None and m.provenance.get("base_color") != "species" and grey:
        m.base_color = PLAIN_COLOR["leaf"].copy()
        m.provenance["base_color"] = "plain leaf colour (leaf split)"
    m.provenance["kind"] = "geometry"
    finish_material(m, kind="leaf")
    m.provenance["kind_reason"] = f"leaf split by geometry: {reason}"


def _leaf_material_from(m: Material, reason: str) -> Material:
    leaf = Material(
        name=f"{m.name}_leaves",
        color_texture=m.color_texture,
        texture_files=list(m.texture_files),
        base_color=m.base_color.copy(),
    )
    leaf.provenance = {"source": f"leaf split of {m.name!r}"}
    _make_leaf_material(leaf, reason)
    return leaf


def _sub_part(part: MeshPart, fmask: np.ndarray, m: Material, where) -> MeshPart:
    faces = part.faces[fmask]
    used = np.unique(faces)
    remap = -np.ones(part.n_vertices, np.int64)
    remap[used] = np.arange(used.size)
    miss = None if part.uv_missing is None else part.uv_missing[used]
    return replace(
        part,
        material=m,
        positions=part.positions[used],
        normals=part.normals[used],
        tangents=part.tangents[used],
        uvs=part.uvs[used],
        faces=remap[faces].astype(np.int32),
        uv_missing=miss,
    )


def _leaf_uvs(part: MeshPart, c: dict, fmask: np.ndarray, m: Material, where) -> MeshPart:
    """The leaf faces as a part; vertices without UVs get each leaf's own planar projection
    (onto its two largest principal axes, the long axis along v, scaled to [0, 1])."""
    sub = _sub_part(part, fmask, m, where)
    if part.uv_missing is None or not part.uv_missing.any():
        return sub
    faces = part.faces[fmask]
    used = np.unique(faces)
    vlabel = np.empty(part.n_vertices, np.int64)
    vlabel[part.faces.ravel()] = np.repeat(c["label"], 3)
    lab = vlabel[used]
    d = part.positions[used].astype(np.float64) - c["centroid"][lab]
    a = c["axes"][lab]
    s = np.stack([np.einsum("vk,vk->v", d, a[:, 1]), np.einsum("vk,vk->v", d, a[:, 0])], 1)
    n = int(c["label"].max()) + 1
    lo = np.full((n, 2), np.inf)
    hi = np.full((n, 2), -np.inf)
    np.minimum.at(lo, lab, s)
    np.maximum.at(hi, lab, s)
    size = np.maximum((hi - lo)[lab].max(axis=1, keepdims=True), 1e-12)
    planar = 0.5 + (s - 0.5 * (lo[lab] + hi[lab])) / size
    miss = sub.uv_missing
    uv = np.where(miss[:, None], planar, sub.uvs)
    out = make_part(
        m, sub.positions, sub.faces, sub.normals, uv, source=where, drop_degenerate=False
    )
    out.uv_missing = None  # the leaves have UVs now
    return out
