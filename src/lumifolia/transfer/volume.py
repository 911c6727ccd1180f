"""Crown-interior occlusion: a per-species 3-D grid of SH visibility over the crown.

Per-vertex transfer on big leaf cards cannot resolve the occlusion *inside* a crown (a card's
four corners see the sky the card's middle does not). This grid does, at the resolution of the
grid rather than of the mesh: cell centre p_ijk of an N³ grid over the crown's box holds

    V_lm(p) = (4π/S) Σ_k V(p, ω_k) y_lm(ω_k)      (order 3: 9 coefficients)

with V = 1 where the ray from p escapes the plant (alpha cut-outs honoured: the transfer's
own RayCaster), directions a Fibonacci set turned by a random rotation per cell (as the vertex
transfer does, so neighbouring cells do not alias alike). From it a fragment at p with normal n
gets its cosine-weighted visibility

    A(p, n) = V(p) · C(n) / π         C(n): SH of max(n·ω, 0) (lumifolia.sh.clamped_cosine_coeffs)

which the renderer uses as a ratio on the per-vertex transfer (docs/prt.md, "volume study"):
``E(p) = E_vertex(p) · A(p, n) / A_vertex(p, n)`` where A_vertex is the same quantity sampled at
the triangle's vertices and interpolated like E_vertex.

GL layout (``texture_slices``): ceil(n²/4) RGBA float16 3-D textures, texture t holding
coefficients 4t..4t+3 (the last padded with zeros), each array (N_z, N_y, N_x, 4) — depth,
height, width, as ``glTexImage3D`` takes it (x fastest). Texture coordinate =
(p_object − box_min) / (box_max − box_min); cell centres are the texel centres, so GL's
trilinear filter with CLAMP_TO_EDGE is the interpolation measured here
(``sample`` does the same with scipy.ndimage.map_coordinates, order 1, mode "nearest").

Cached like the transfer: ``cache_dir/volume/<name>-<hash>.npz`` (atomic; a damaged file is
warned about, removed and recomputed).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lumifolia import limits, sh
from lumifolia.cache import atomic_save_npz, load_npz_or_heal
from lumifolia.errors import LumifoliaError
from lumifolia.plants.model import PlantModel
from lumifolia.transfer import store
from lumifolia.transfer.directions import fibonacci_sphere, random_rotations
from lumifolia.transfer.geometry import flatten
from lumifolia.transfer.guard import whole_number
from lumifolia.transfer.raycast import caster_for_mesh

VOLUME_FORMAT = 1
limits.define("prt_volume_cells", 128**3, "cells of a PRT occlusion volume")


@dataclass
class TransferVolume:
    """SH visibility on an N³ grid over ``box`` (object frame): coeffs (Nz, Ny, Nx, n²) float32."""

    order: int
    coeffs: np.ndarray
    box: np.ndarray  # (2, 3): min, max corner
    settings: dict = field(default_factory=dict)
    input_hash: str = ""
    seconds: float = 0.0
    cached: bool = False

    @property
    def resolution(self) -> tuple[int, int, int]:
        return tuple(int(x) for x in self.coeffs.shape[:3])

    def cell_centres(self) -> np.ndarray:
        return cell_centres(self.box, self.resolution)

    def sample(self, points: np.ndarray) -> np.ndarray:
        """Trilinear SH visibility at object-frame points (P, 3) → (P, n²), as GL samples it."""
        from scipy.ndimage import map_coordinates

        p = np.asarray(points, np.float64).reshape(-1, 3)
        nz, ny, nx = self.resolution
        lo, hi = self.box
        # texel-centre convention: coordinate i at (i + 0.5) / N of the box
        g = (p - lo) / np.maximum(hi - lo, 1e-30) * np.array([nx, ny, nz]) - 0.5
        coords = np.stack([g[:, 2], g[:, 1], g[:, 0]])  # (z, y, x) index order
        out = np.empty((p.shape[0], self.coeffs.shape[3]), np.float64)
        for j in range(self.coeffs.shape[3]):
            out[:, j] = map_coordinates(
                self.coeffs[..., j].astype(np.float64), coords, order=1, mode="nearest"
            )
        return out

    def cosine_visibility(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """A(p, n) = V(p)·C(n)/π: the cosine-weighted fraction of the hemisphere about n that
        sees the sky (1 in the open, 0 fully occluded; SH ringing may overshoot a little)."""
        v = self.sample(points)
        c = sh.clamped_cosine_coeffs(np.asarray(normals, np.float64).reshape(-1, 3), self.order)
        return np.einsum("pj,pj->p", v, c) / np.pi

    def cell_size(self) -> float:
        """The smallest edge of a cell (m): the renderer's lookup offset is half of it."""
        return float(np.min((self.box[1] - self.box[0]) / np.array(self.resolution[::-1])))

    def offset_visibility(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """A(p + ½ cell · n, n), clamped at 0: the lookup the renderer makes (docs/prt.md: half a
        cell out along the side's normal, so the cells behind the leaf do not darken it)."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        n = np.asarray(normals, np.float64).reshape(-1, 3)
        return np.clip(self.cosine_visibility(p + 0.5 * self.cell_size() * n, n), 0.0, None)

    def vertex_visibility(self, model: PlantModel) -> np.ndarray:
        """(V, 2) float32: offset_visibility at each vertex for side 0 (+n) and side 1 (-n), the
        denominator of the renderer's ratio, baked per vertex (all parts, part order)."""
        pos = np.concatenate([np.asarray(q.positions, np.float64) for q in model.parts])
        nrm = np.concatenate([np.asarray(q.normals, np.float64) for q in model.parts])
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        return np.stack(
            [self.offset_visibility(pos, nrm), self.offset_visibility(pos, -nrm)], axis=1
        ).astype(np.float32)

    def texture_slices(self) -> list[np.ndarray]:
        """The GL layout (module doc): RGBA float16 arrays (Nz, Ny, Nx, 4), 4 coefficients each."""
        n2 = self.coeffs.shape[3]
        out = []
        for t in range(0, n2, 4):
            a = np.zeros(self.coeffs.shape[:3] + (4,), np.float16)
            k = min(4, n2 - t)
            a[..., :k] = self.coeffs[..., t : t + k].astype(np.float16)
            out.append(np.ascontiguousarray(a))
        return out


def cell_centres(box: np.ndarray, resolution) -> np.ndarray:
    """(Nz, Ny, Nx, 3) object-frame centres of the grid's cells."""
    nz, ny, nx = resolution
    lo, hi = np.asarray(box, np.float64)
    axes = [lo[i] + (np.arange(n) + 0.5) / n * (hi[i] - lo[i]) for i, n in enumerate((nx, ny, nz))]
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    return np.stack([x, y, z], axis=-1)


def crown_box(model: PlantModel, pad_cells: float = 0.5, resolution: int = 32) -> np.ndarray:
    """Bounding box of the leaf parts (all parts if there are none), grown by half a cell."""
    parts = [p for p in model.parts if p.material.kind == "leaf"] or list(model.parts)
    pos = np.concatenate([np.asarray(p.positions, np.float64).reshape(-1, 3) for p in parts])
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    size = np.maximum(hi - lo, 1e-3 * max(float(np.max(hi - lo)), 1e-3))
    pad = size / resolution * pad_cells
    return np.stack([lo - pad, hi + pad])


def _trace_cells(caster, centres, base, ybase, rotations, chunk_cells: int) -> np.ndarray:
    s = base.shape[0]
    out = np.empty((centres.shape[0], ybase.shape[1]), np.float64)
    for a in range(0, centres.shape[0], chunk_cells):
        b = min(a + chunk_cells, centres.shape[0])
        rot = rotations[a:b].astype(np.float32)
        d = np.matmul(rot, base.T.astype(np.float32)).transpose(0, 2, 1).reshape(-1, 3)  # R_c ω_k
        o = np.broadcast_to(centres[a:b, None, :].astype(np.float32), (b - a, s, 3)).reshape(-1, 3)
        escaped = (caster.intersect(o, d).prim < 0).reshape(b - a, s)
        # Base-frame projection, then each cell's rotation (y(R ω) = D(R) y(ω), as compute.py).
        tb = escaped.astype(np.float64) @ ybase * (4.0 * np.pi / s)
        out[a:b] = sh.rotate(tb, rotations[a:b])
    return out


def compute_volume(
    model: PlantModel,
    resolution: int = 32,
    order: int = 3,
    samples: int = 256,
    seed: int = 0,
    cache_dir: str | Path | None = None,
    progress: bool = True,
    *,
    use_cache: bool = True,
    threads: int = 2,
    box: np.ndarray | None = None,
) -> TransferVolume:
    """The crown's SH visibility volume (module doc), cached by content hash.

    box: (2, 3) min/max corners of the grid (default: the leaves' box grown by half a cell).
    """
    resolution = whole_number("volume resolution", resolution, 2, 1024)
    order = whole_number("volume SH order", order, 1, 8)
    samples = whole_number("volume samples", samples, 16, 2**31)
    seed = whole_number("seed", seed, 0, 2**63 - 1)
    limits.check_limit("prt_volume_cells", resolution**3, f"volume of {model.name!r}")
    limits.check_limit("prt_samples", samples, f"volume of {model.name!r}")
    limits.check_limit("prt_rays", resolution**3 * samples, f"volume of {model.name!r}")
    t0 = time.perf_counter()
    box = crown_box(model, resolution=resolution) if box is None else np.asarray(box, np.float64)
    if box.shape != (2, 3) or not np.isfinite(box).all() or np.any(box[1] <= box[0]):
        raise LumifoliaError(f"volume of {model.name!r}: box must be finite (min, max) corners")
    settings = {
        "box": box.round(9).tolist(),
        "volume_format": VOLUME_FORMAT,
        "resolution": resolution,
        "order": order,
        "samples": samples,
        "seed": seed,
    }
    digest = store.input_hash(model, settings)
    path = store.cache_file(store.resolve_cache_dir(cache_dir) / "volume", model, digest)
    if use_cache:
        d = load_npz_or_heal(path, "transfer volume")
        if d is not None and str(d.get("input_hash", "")) == digest:
            return TransferVolume(
                int(d["order"]), d["coeffs"], d["box"], settings, digest,
                time.perf_counter() - t0, True,
            )  # fmt: skip
    mesh = flatten(model)
    caster = caster_for_mesh(mesh, threads=threads)
    centres = cell_centres(box, (resolution,) * 3).reshape(-1, 3)
    base = fibonacci_sphere(samples)
    ybase = sh.eval_basis(base, order)
    rot = random_rotations(centres.shape[0], seed + 0x564F4C)  # 'VOL': not the vertices' set
    chunk = max(1, (1 << 21) // samples)
    from tqdm import tqdm

    parts = []
    with tqdm(
        total=centres.shape[0], unit="cell", desc=f"volume {model.name}", file=sys.stderr,
        disable=not progress,
    ) as bar:  # fmt: skip
        for a in range(0, centres.shape[0], chunk * 4):
            b = min(a + chunk * 4, centres.shape[0])
            parts.append(_trace_cells(caster, centres[a:b], base, ybase, rot[a:b], chunk))
            bar.update(b - a)
    coeffs = np.concatenate(parts).reshape((resolution,) * 3 + (order * order,)).astype(np.float32)
    if not np.isfinite(coeffs).all():
        raise LumifoliaError(f"volume of {model.name!r}: non-finite visibility (bad geometry?)")
    vol = TransferVolume(order, coeffs, box, settings, digest, time.perf_counter() - t0, False)
    if use_cache:
        atomic_save_npz(
            path,
            format=np.array(VOLUME_FORMAT),
            order=np.array(order),
            coeffs=coeffs,
            box=box,
            input_hash=np.array(digest),
        )
    return vol
