"""Level-of-detail selection by projected screen size, with smooth transition bands.

An instance with bounding sphere (centre c, radius r) seen from an eye at distance
d through a vertical field of view fov on a viewport H pixels high covers about

    s = r / (d · tan(fov/2)) · H        pixels (its projected diameter)

``quality`` scales s (2 = levels switch at twice the distance). Level k is used
while s ≥ t_k (thresholds descending); below the last threshold the coarsest level.

No popping: around every threshold t_k there is a band of relative half-width b in
log s, [t_k/(1+b), t_k·(1+b)]. Inside it the instance is drawn at *both* levels k and
k+1 with complementary screen-door dither masks: level k+1 covers a fraction ``fade``
of the pixels and level k the rest, and fade goes 0 → 1 (smoothstep in log s) as the
plant recedes. The "effective level" level + fade is continuous and monotone in
distance, so the image changes gradually over the frames that cross the band.

Everything is vectorised numpy: per-frame cost is a handful of array passes over the
instances, no Python loop per instance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lumifolia.errors import LumifoliaError


@dataclass(frozen=True)
class LodSettings:
    """Screen-size thresholds (pixels, descending) between consecutive levels.

    Default levels: 0 full model (≥ 350 px), 1 simplified mesh with per-instance SH
    irradiance (≥ 90 px), 2 impostor. ``min_px``: plants smaller than this fade out
    (their own band) and are dropped; 0 keeps everything. ``band``: relative half-width
    of each transition band in log size.
    """

    thresholds_px: tuple[float, ...] = (350.0, 90.0)
    band: float = 0.25
    quality: float = 1.0
    min_px: float = 0.0

    def __post_init__(self) -> None:
        t = np.asarray(self.thresholds_px, np.float64)
        if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or np.any(t <= 0):
            raise LumifoliaError(
                f"LOD thresholds must be positive finite pixels, got {self.thresholds_px}"
            )
        if not (self.band >= 0 and np.isfinite(self.band)):
            raise LumifoliaError(f"LOD band must be ≥ 0, got {self.band}")
        if not (self.quality > 0 and np.isfinite(self.quality)):
            raise LumifoliaError(f"LOD quality must be > 0, got {self.quality}")
        edges = list(t) + ([self.min_px] if self.min_px > 0 else [])
        ratio = (1.0 + self.band) ** 2
        for a, b in zip(edges[:-1], edges[1:]):
            if not a > b * ratio:
                raise LumifoliaError(
                    f"LOD thresholds {edges} too close for band {self.band}: "
                    f"consecutive ones need a ratio > {ratio:.3f} so bands do not overlap"
                )

    @property
    def n_levels(self) -> int:
        return len(self.thresholds_px) + 1


@dataclass
class LodChoice:
    """Per instance: ``level`` (int8, the finer of the two levels drawn, or -1 if dropped)
    and ``fade`` (float32 in [0, 1], coverage of level+1)."""

    level: np.ndarray
    fade: np.ndarray
    size_px: np.ndarray = field(repr=False)

    @property
    def effective(self) -> np.ndarray:
        """level + fade: continuous, monotone in distance."""
        return self.level.astype(np.float32) + self.fade


def projected_size_px(
    centers: np.ndarray, radii: np.ndarray, eye: np.ndarray, fov_y_deg: float, height_px: int
) -> np.ndarray:
    """Projected diameter in pixels of bounding spheres (N,3)/(N,) seen from ``eye``.

    Distance is clamped to the radius so that a sphere containing the eye gets a finite
    (large) size.
    """
    c = np.asarray(centers, np.float64)
    r = np.asarray(radii, np.float64)
    d = np.linalg.norm(c - np.asarray(eye, np.float64)[None, :], axis=1)
    d = np.maximum(d, np.maximum(r, 1e-6))
    t = np.tan(np.radians(fov_y_deg) / 2.0)
    return (r / (d * t) * float(height_px)).astype(np.float32)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def select_lod(size_px: np.ndarray, settings: LodSettings = LodSettings()) -> LodChoice:
    """Level and cross-fade for every instance from its projected size (vectorised)."""
    s = np.maximum(np.asarray(size_px, np.float64) * settings.quality, 1e-12)
    logs = np.log(s)
    edges = list(settings.thresholds_px) + ([settings.min_px] if settings.min_px > 0 else [])
    lb = np.log1p(settings.band)
    level = np.zeros(s.shape, np.int32)
    fade = np.zeros(s.shape, np.float64)
    for lt in np.log(np.asarray(edges, np.float64)):  # a few edges, not instances
        level += logs < lt - lb  # fully past this edge: one level coarser
        if lb > 0:
            in_band = (logs >= lt - lb) & (logs < lt + lb)
            fade = np.where(in_band, _smoothstep((lt + lb - logs) / (2 * lb)), fade)
    if settings.min_px > 0:
        # The last "level" (one past the coarsest) is "not drawn".
        gone = level >= settings.n_levels
        level = np.where(gone, -1, level)
        fade = np.where(gone, 0.0, fade)
    return LodChoice(
        level.astype(np.int8), fade.astype(np.float32), np.asarray(size_px, np.float32)
    )


@dataclass
class DrawList:
    """Instances to draw at one level: scene-order ``indices`` (int32), ``fade`` and
    ``side`` (float32; side 0 = outgoing finer level, draws pixels with dither ≥ fade;
    side 1 = incoming coarser level, draws pixels with dither < fade)."""

    level: int
    indices: np.ndarray
    fade: np.ndarray
    side: np.ndarray

    @property
    def count(self) -> int:
        return int(self.indices.size)


def draw_lists(
    choice: LodChoice, n_levels: int, visible: np.ndarray | None = None
) -> list[DrawList]:
    """Split instances into per-level draw lists (dithered pairs appear in two lists).

    A pair (level k, fade f): drawn at k with side 0 and, if f > 0, at k+1 with side 1.
    With ``min_px`` fading the "k+1" of the coarsest level is nothing (the plant fades out).
    """
    level = choice.level.astype(np.int32)
    fade = choice.fade
    ok = level >= 0
    if visible is not None:
        ok &= np.asarray(visible, bool)
    out = []
    for k in range(n_levels):
        own = np.flatnonzero(ok & (level == k))
        inc = np.flatnonzero(ok & (level == k - 1) & (fade > 0)) if k > 0 else np.zeros(0, np.int64)
        idx = np.concatenate([own, inc]).astype(np.int32)
        f = np.concatenate([fade[own], fade[inc]]).astype(np.float32)
        side = np.concatenate([np.zeros(own.size), np.ones(inc.size)]).astype(np.float32)
        out.append(DrawList(k, idx, f, side))
    return out
