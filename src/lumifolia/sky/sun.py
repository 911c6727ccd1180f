"""Find the sun in an HDR sky, cut it out, and turn it into a directional light.

Method (docs/sky.md has the reasoning and the measured numbers):

1. **Find.** Pixels above 5 % of the brightest luminance form connected regions;
   the one holding the most energy (Σ L Ω) is the sun candidate, so a hot pixel or a
   bright cloud edge cannot win over the real disk.
2. **Decide.** The candidate is a sun only if its peak is at least ``min_contrast``
   (100) times the median sky 4°–8° around it *and* its excess energy is at least
   ``min_fraction`` (1 %) of ∫L dω over the whole map. Overcast skies, clipped LDR
   suns (contrast ≤ 255 by construction, in practice < 10), night skies with stars
   (no energy) and uniform maps fail and are returned unchanged (sunless).
3. **Cut.** The cut radius is where the radial profile (75th percentile per
   pixel-wide ring) falls below ``20 ×`` the background, plus two pixels of margin
   for resampling blur, at most ``max_cut_deg``.
4. **Fill.** Inside the cut, the sky is replaced by a robust quadratic fit of
   log-radiance over a ring just outside it (tangent-plane coordinates around the
   sun, so it works at the zenith and across the seam), clamped to the ring's range,
   and never above the original pixel (the residual never gains light).
5. **Measure.** The excess ``X = original − residual`` (≥ 0) is the sun. Its first
   moment V = Σ X ω Ω gives the direction s = V/|V| (luminance) and the irradiance on a
   plane facing it E = s·V per channel. With that choice every plane that sees the
   whole cut region (or none of it) gets exactly E max(n·s, 0) back, so residual + sun
   hold the original's irradiance on any plane; only planes whose horizon crosses the
   disk differ, by at most a few tenths of the sun's angular spread.
6. **Size.** The angular radius is that of a uniform disk with the same irradiance and
   the peak excess radiance: Ω = E_Y / X_peak. For the 1k Poly Haven skies this gives
   0.24°–0.28° (the real sun: 0.266°); for synthetic disks larger than a pixel it is
   the disk's radius. ``solid_angle`` is 2π(1 − cos r), so ``Sun.radiance`` is the
   radiance the renderer draws the disk with.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lumifolia.equirect import pixel_solid_angles, uv_to_direction
from lumifolia.sky.measure import LUMINANCE_REC709, luminance
from lumifolia.sky.types import Sun

# Rows per block where a whole-map product would otherwise need a float64 copy of the map.
_ROW_BLOCK_PIXELS = 1 << 20


def _directions_of(flat_index: np.ndarray, width: int, height: int) -> np.ndarray:
    """Unit directions of the pixel centres with these flat (row-major) indices, (N, 3).

    The same numbers as ``equirect.pixel_directions`` at those pixels, without building the
    (H, W, 3) float64 grid (24 bytes a pixel) for a search that looks at a small cap only.
    """
    row, col = np.divmod(np.asarray(flat_index, dtype=np.int64), width)
    return uv_to_direction((col + 0.5) / width, (row + 0.5) / height)


@dataclass
class SunSearch:
    """Everything extract_sun found out, for diagnostics and the CLI (``details``)."""

    found: bool
    reason: str
    peak: float = 0.0
    background: float = 0.0
    contrast: float = 0.0
    energy_fraction: float = 0.0
    cut_radius: float = 0.0
    ring_radius: float = 0.0
    fill_pixels: int = 0
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "found": self.found,
            "reason": self.reason,
            "peak_luminance": self.peak,
            "background_luminance": self.background,
            "contrast": self.contrast,
            "energy_fraction": self.energy_fraction,
            "cut_radius_deg": float(np.degrees(self.cut_radius)),
            "ring_radius_deg": float(np.degrees(self.ring_radius)),
            "fill_pixels": self.fill_pixels,
        }


def _wrap_label(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected components that also join across the left/right seam."""
    from scipy import ndimage  # imported here: scipy.ndimage costs CLI start-up time

    labels, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return labels, n
    parent = np.arange(n + 1)

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    left, right = labels[:, 0], labels[:, -1]
    h = labels.shape[0]
    for r in range(h):
        for dr in (-1, 0, 1):
            rr = r + dr
            if 0 <= rr < h and left[r] and right[rr]:
                a, b = find(int(left[r])), find(int(right[rr]))
                if a != b:
                    parent[max(a, b)] = min(a, b)
    roots = np.array([find(i) for i in range(n + 1)], dtype=labels.dtype)
    return roots[labels], n


def _tangent_frame(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(c[1]) > 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(helper, c)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(c, e1)
    return e1, e2


def _fit_fill(
    ring_ab: np.ndarray, ring_vals: np.ndarray, ring_w: np.ndarray, disk_ab: np.ndarray
) -> np.ndarray:
    """Robust quadratic fit of log radiance on the ring, evaluated in the disk, per channel."""

    def design(ab: np.ndarray, quadratic: bool) -> np.ndarray:
        a, b = ab[:, 0], ab[:, 1]
        cols = [np.ones_like(a), a, b]
        if quadratic:
            cols += [a * a, a * b, b * b]
        return np.stack(cols, axis=1)

    # Scale coordinates to ~1 so the normal equations are well conditioned.
    scale = max(float(np.abs(ring_ab).max()), 1e-12)
    ring_ab = ring_ab / scale
    disk_ab = disk_ab / scale
    quadratic = len(ring_vals) >= 24
    a_ring = design(ring_ab, quadratic)
    a_disk = design(disk_ab, quadratic)
    out = np.empty((len(disk_ab), ring_vals.shape[1]))
    for c in range(ring_vals.shape[1]):
        v = ring_vals[:, c]
        floor = max(float(np.median(v)) * 1e-3, 1e-30)
        y = np.log(v + floor)
        keep = np.ones(len(y), dtype=bool)
        coef = None
        for _ in range(3):  # drop cloud edges / outliers, refit
            sw = np.sqrt(ring_w[keep])
            coef, *_ = np.linalg.lstsq(a_ring[keep] * sw[:, None], y[keep] * sw, rcond=None)
            res = y - a_ring @ coef
            mad = float(np.median(np.abs(res[keep] - np.median(res[keep])))) + 1e-12
            new_keep = np.abs(res) <= 3.0 * 1.4826 * mad + 1e-9
            if new_keep.sum() < a_ring.shape[1] * 2 or np.array_equal(new_keep, keep):
                break
            keep = new_keep
        fill = np.exp(a_disk @ coef) - floor
        lo, hi = float(v[keep].min()), float(v[keep].max())
        out[:, c] = np.clip(fill, max(lo, 0.0), hi)
    return out


def extract_sun(
    img: np.ndarray,
    *,
    min_contrast: float = 100.0,
    min_fraction: float = 0.01,
    max_cut_deg: float = 6.0,
    details: dict | None = None,
) -> tuple[Sun | None, np.ndarray]:
    """Split an equirect sky (H, W, 3) into a Sun and the residual map (float32 copy).

    Sunless skies return ``(None, img copy)`` with all their light. Pass a dict as
    ``details`` to receive what the search found (contrast, cut radius, reason).
    """
    img = np.asarray(img, dtype=np.float32)
    h, w = img.shape[:2]
    omega = pixel_solid_angles(w, h)  # (H, 1)
    omega_row = omega[:, 0]
    lum = luminance(img)  # (H, W) float64: the one full-size temporary besides the labels
    search = SunSearch(found=False, reason="")

    def done(
        sun: Sun | None, reason: str, residual: np.ndarray | None = None
    ) -> tuple[Sun | None, np.ndarray]:
        search.found = sun is not None
        search.reason = reason
        if details is not None:
            details.update(search.as_dict())
        return sun, img.copy() if residual is None else residual

    peak_all = float(lum.max(initial=0.0))
    if not np.isfinite(peak_all):
        return done(None, "map holds NaN/Inf pixels (run validate_sky first)")
    if peak_all <= 0.0:
        return done(None, "black map")
    total = float(lum.sum(axis=1) @ omega_row)

    labels, n = _wrap_label(lum >= 0.05 * peak_all)
    # energy Σ L Ω per region, a block of rows at a time (no (H, W) float64 temporary)
    energy = np.zeros(n + 1)
    block = max(1, _ROW_BLOCK_PIXELS // w)
    for r0 in range(0, h, block):
        energy += np.bincount(
            labels[r0 : r0 + block].ravel(),
            weights=(lum[r0 : r0 + block] * omega[r0 : r0 + block]).ravel(),
            minlength=n + 1,
        )
    energy[0] = 0.0
    best = int(np.argmax(energy))
    idx = np.flatnonzero(labels.ravel() == best)
    del labels
    lum_flat = lum.ravel()
    peak_pix = idx[np.argmax(lum_flat[idx])]
    d0 = _directions_of(np.array([peak_pix]), w, h)[0]
    peak = float(lum_flat[peak_pix])
    search.peak = peak

    # The cap around the peak lies within its band of rows (angular distance ≥ |Δθ|), so
    # only those rows' directions are built.
    cap_angle = np.radians(max_cut_deg * 2.0 + 10.0)
    theta0 = float(np.arccos(np.clip(d0[1], -1.0, 1.0)))
    pix = np.pi / h  # angular height of a pixel row
    r_lo = max(int(np.floor((theta0 - cap_angle) / pix)) - 1, 0)
    r_hi = min(int(np.ceil((theta0 + cap_angle) / pix)) + 1, h - 1)
    band = np.arange(r_lo * w, (r_hi + 1) * w, dtype=np.int64)
    cos_band = _directions_of(band, w, h) @ d0
    sel = cos_band >= np.cos(cap_angle)
    cap = band[sel]
    cos_d = cos_band[sel]
    del band, cos_band, sel
    cap_dirs = _directions_of(cap, w, h)
    ang = np.arccos(np.clip(cos_d, -1.0, 1.0))
    cap_lum = lum_flat[cap]
    del lum, lum_flat

    bg_sel = (ang >= np.radians(4.0)) & (ang <= np.radians(8.0))
    background = float(np.median(cap_lum[bg_sel])) if bg_sel.any() else 0.0
    search.background = background
    search.contrast = peak / background if background > 0 else float("inf")
    if search.contrast < min_contrast:
        return done(
            None,
            f"no compact bright source (peak/background {search.contrast:.3g} < {min_contrast:g})",
        )

    threshold = 20.0 * background
    n_bins = int(np.ceil(np.radians(max_cut_deg) / pix))
    bins = np.minimum((ang / pix).astype(np.int64), n_bins + 1)
    r_edge_bins = n_bins
    for b in range(n_bins):
        vals = cap_lum[bins == b]
        if len(vals) and np.percentile(vals, 75) < threshold:
            r_edge_bins = b
            break
    cut = min((r_edge_bins + 2) * pix, np.radians(max_cut_deg))
    cut = max(cut, 2.0 * pix)
    ring_outer = cut + max(3.0 * pix, 0.5 * cut)
    search.cut_radius = cut
    search.ring_radius = ring_outer

    in_core = (ang < cut) & (cap_lum > 0.05 * peak)
    core = cap[in_core]
    cw = (cap_lum[in_core] * omega_row[core // w])[:, None]
    c = (cap_dirs[in_core] * cw).sum(axis=0)
    c /= np.linalg.norm(c)
    cos_c = cap_dirs @ c
    ang_c = np.arccos(np.clip(cos_c, -1.0, 1.0))
    in_disk = ang_c < cut
    in_ring = (ang_c >= cut) & (ang_c < ring_outer)
    disk_pix = cap[in_disk]
    ring_pix = cap[in_ring]
    if len(ring_pix) < 6:
        return done(None, "map too small to separate a sun")

    e1, e2 = _tangent_frame(c)
    ring_dirs, disk_dirs = cap_dirs[in_ring], cap_dirs[in_disk]
    flat_img = img.reshape(-1, 3)  # float32 view; only the cut and the ring become float64
    ring_ab = np.stack([ring_dirs @ e1, ring_dirs @ e2], axis=1)
    disk_ab = np.stack([disk_dirs @ e1, disk_dirs @ e2], axis=1)
    ring_w = omega_row[ring_pix // w]
    fill = _fit_fill(ring_ab, flat_img[ring_pix].astype(np.float64), ring_w, disk_ab)
    original = flat_img[disk_pix].astype(np.float64)
    new = np.minimum(fill, original)
    excess = original - new  # ≥ 0
    search.fill_pixels = int(len(disk_pix))

    # 5. measure
    wts = omega_row[disk_pix // w]
    moment = np.einsum("kc,k,kd->cd", excess, wts, disk_dirs)  # (channel, xyz)
    v_lum = LUMINANCE_REC709 @ moment
    norm = float(np.linalg.norm(v_lum))
    if norm <= 0.0:
        return done(None, "no excess over the surrounding sky")
    s = v_lum / norm
    e_rgb = moment @ s
    e_lum = float(LUMINANCE_REC709 @ e_rgb)
    search.energy_fraction = e_lum / total if total > 0 else 0.0
    if search.energy_fraction < min_fraction:
        return done(
            None,
            f"bright spot holds only {search.energy_fraction:.2%} of the light "
            f"(< {min_fraction:.0%})",
        )

    # 6. size: uniform disk with this irradiance and the peak excess radiance
    x_peak = float((excess @ LUMINANCE_REC709).max())
    solid = min(e_lum / x_peak, 2.0 * np.pi * (1.0 - np.cos(cut)))
    radius = float(np.arccos(1.0 - solid / (2.0 * np.pi)))

    residual = img.copy()
    residual.reshape(-1, 3)[disk_pix] = new.astype(np.float32)
    sun = Sun(
        direction=s,
        irradiance=e_rgb,
        angular_radius=radius,
        solid_angle=float(2.0 * np.pi * (1.0 - np.cos(radius))),
        cut_radius=float(cut),
    )
    return done(sun, "sun found", residual)
