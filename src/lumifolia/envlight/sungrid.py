"""Sun transmittance on a terrain-following grid, shared by every bounce of every instance.

Instead of one shadow ray per bounce hit (binary, noisy, and most of the ray budget), the
transmittance towards the sun is computed once on a grid: columns every ``cell`` metres
over the plants' area, layers every ``dh`` metres above the ground up to the tallest
plant. Each node marches a ray to the sun through terrain (opaque) and crown proxies
(expected transmission ∏(1 − α)). A hit point then takes the trilinear value at its
(x, z, height above ground). The grid blurs shadows below its cell size (1–4 m): that is
fine for light that is bounced and then integrated over a plant's hemisphere. The plant
that receives the bounce also shadows the ground here (its real shadow), which a strict
"plant removed" definition would leave out; the difference is documented in docs/scenes.md.
"""

from __future__ import annotations

import numpy as np

from lumifolia.envlight.geometry import OcclusionScene
from lumifolia.scene.types import Scene

MAX_COLUMNS = 250_000


class SunGrid:
    def __init__(
        self,
        occ: OcclusionScene,
        scene: Scene,
        sun_dir: np.ndarray,
        cell: float | None = None,
        chunk: int = 65536,
        max_columns: int = MAX_COLUMNS,
        max_layers: int = 16,
    ):
        self.terrain = scene.terrain
        c, a, b = occ.center, occ.a, occ.b
        if len(c):
            lo = (c - a[:, None]).min(0)[[0, 2]] - 10.0
            hi = (c + a[:, None]).max(0)[[0, 2]] + 10.0
            top = float((c[:, 1] + b - self._ground(c[:, 0], c[:, 2])).max()) + 1.0
        else:
            lo, hi, top = np.array([-1.0, -1.0]), np.array([1.0, 1.0]), 1.0
        if self.terrain is not None:
            x0, z0 = self.terrain.origin
            rows, cols = self.terrain.heights.shape
            x1, z1 = x0 + (cols - 1) * self.terrain.spacing, z0 + (rows - 1) * self.terrain.spacing
            lo = np.maximum(lo, [x0, z0])
            hi = np.minimum(hi, [x1, z1])
        span = np.maximum(hi - lo, 1e-3)
        if cell is None:
            cell = max(1.0, float(np.sqrt(span[0] * span[1] / max_columns)))
        self.cell = cell
        self.lo = lo
        self.nx = int(np.ceil(span[0] / cell)) + 1
        self.nz = int(np.ceil(span[1] / cell)) + 1
        self.nl = int(min(max(np.ceil(top / 1.0), 2), max_layers))
        self.dh = max(top / (self.nl - 1), 0.25) if self.nl > 1 else 1.0  # 1: ground only
        self.h0 = 0.1
        gx = lo[0] + np.arange(self.nx) * cell
        gz = lo[1] + np.arange(self.nz) * cell
        xx, zz = np.meshgrid(gx, gz)  # (nz, nx)
        ground = self._ground(xx.ravel(), zz.ravel())
        hs = self.h0 + np.arange(self.nl) * self.dh
        pts = np.stack(
            [
                np.repeat(xx.ravel()[None], self.nl, 0),
                ground[None] + hs[:, None],
                np.repeat(zz.ravel()[None], self.nl, 0),
            ],
            -1,
        ).reshape(-1, 3)
        s = np.asarray(sun_dir, np.float32)
        vals = np.empty(len(pts), np.float32)
        for st in range(0, len(pts), chunk):
            e = min(st + chunk, len(pts))
            m = e - st
            vals[st:e] = occ.march(
                pts[st:e],
                np.broadcast_to(s, (m, 3)),
                np.full(m, -1, np.int64),
                np.ones((m, 1), np.float32),
                None,
            )[:, 0]
        self.values = vals.reshape(self.nl, self.nz, self.nx)
        self.n_rays = len(pts)

    def _ground(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        if self.terrain is None:
            return np.zeros_like(np.asarray(x, np.float64))
        g = self.terrain.height_at(x, z)
        return np.where(np.isfinite(g), g, 0.0)

    def lookup(self, p: np.ndarray) -> np.ndarray:
        """Trilinear transmittance at world points (P, 3) → (P,) in [0, 1]."""
        return self.lookup_many(self.values[None], p)[0]

    def lookup_many(self, values: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Trilinear lookup of S grids of this grid's geometry, ``values`` (S, nl, nz, nx),
        at world points (P, 3) → (S, P): the corner weights are found once for all S (the
        relighting operator's sun directions share one geometry, envlight/operator.py)."""
        p = np.asarray(p, np.float64)
        fx = np.clip((p[:, 0] - self.lo[0]) / self.cell, 0, self.nx - 1)
        fz = np.clip((p[:, 2] - self.lo[1]) / self.cell, 0, self.nz - 1)
        fh = np.clip((p[:, 1] - self._ground(p[:, 0], p[:, 2]) - self.h0) / self.dh, 0, self.nl - 1)
        out = np.zeros((len(values), len(p)))
        i0 = [
            np.minimum(np.floor(f).astype(int), n - 2) if n > 1 else np.zeros(len(p), int)
            for f, n in ((fh, self.nl), (fz, self.nz), (fx, self.nx))
        ]
        t = [f - i for f, i in zip((fh, fz, fx), i0)]
        for dl in (0, 1):
            for dz in (0, 1):
                for dx in (0, 1):
                    w = (
                        (t[0] if dl else 1 - t[0])
                        * (t[1] if dz else 1 - t[1])
                        * (t[2] if dx else 1 - t[2])
                    )
                    li = np.minimum(i0[0] + dl, self.nl - 1)
                    zi = np.minimum(i0[1] + dz, self.nz - 1)
                    xi = np.minimum(i0[2] + dx, self.nx - 1)
                    out += w[None] * values[:, li, zi, xi]
        return out
