"""Image metrics: NVIDIA FLIP (HDR and LDR), relMSE, SSIM, luminance per region.

- FLIP (Andersson et al. 2020/2021, package ``flip-evaluator``): perceptual error in [0, 1];
  HDR-FLIP on linear radiance (it sweeps exposures itself), LDR-FLIP on both images
  tone-mapped by the same operator (:func:`tonemap_ldr`, exposure fixed by the reference).
- relMSE = mean over pixels and channels of (x − r)² / (r² + ε), ε = 1e-2 (as in Rousselle et
  al.), robust against black pixels.
- SSIM (scikit-image) on the tone-mapped luminance.
- Luminance (Rec.709 weights) averaged over a region mask from :mod:`lumifolia.reference.regions`.
"""

from __future__ import annotations

import numpy as np

from lumifolia.errors import LumifoliaError

LUMA = np.array([0.2126, 0.7152, 0.0722])


def _check_pair(test: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    test = np.asarray(test, np.float32)[..., :3]
    ref = np.asarray(ref, np.float32)[..., :3]
    if test.shape != ref.shape:
        raise LumifoliaError(f"images differ in shape: {test.shape} vs reference {ref.shape}")
    if not (np.all(np.isfinite(test)) and np.all(np.isfinite(ref))):
        raise LumifoliaError("images to compare hold NaN or Inf values")
    return np.maximum(test, 0.0), np.maximum(ref, 0.0)


def luminance(img: np.ndarray) -> np.ndarray:
    return np.asarray(img, np.float64)[..., :3] @ LUMA


def reference_exposure(ref: np.ndarray, key: float = 0.18) -> float:
    """Exposure that maps the reference's log-average luminance to ``key`` (Reinhard)."""
    lum = luminance(ref)
    log_avg = float(np.exp(np.mean(np.log(lum + 1e-4))))
    return key / max(log_avg, 1e-8)


def tonemap_ldr(img: np.ndarray, exposure: float, display: str | None = None) -> np.ndarray:
    """Exposure and the renderer's display transform (the one tone-mapping path) → [0, 1].

    Both images of a comparison go through this with the same exposure, so the metrics stay
    comparable whichever transform is the default (lumifolia.render.tonemap.DEFAULT_DISPLAY).
    """
    from lumifolia.render.tonemap import tonemap

    return tonemap(np.asarray(img)[..., :3], exposure=exposure, display=display)


def flip_hdr(test: np.ndarray, ref: np.ndarray) -> tuple[float, np.ndarray]:
    """Mean HDR-FLIP and the (H, W) error map."""
    import flip_evaluator as flip

    test, ref = _check_pair(test, ref)
    err, mean, _ = flip.evaluate(ref, test, "HDR", inputsRGB=False, applyMagma=False)
    return float(mean), np.asarray(err, np.float32).reshape(ref.shape[:2])


def flip_ldr(
    test: np.ndarray, ref: np.ndarray, exposure: float | None = None
) -> tuple[float, np.ndarray]:
    """Mean LDR-FLIP of both images tone-mapped alike, and the (H, W) error map."""
    import flip_evaluator as flip

    test, ref = _check_pair(test, ref)
    exp = reference_exposure(ref) if exposure is None else exposure
    err, mean, _ = flip.evaluate(
        tonemap_ldr(ref, exp), tonemap_ldr(test, exp), "LDR", applyMagma=False
    )
    return float(mean), np.asarray(err, np.float32).reshape(ref.shape[:2])


def relmse(
    test: np.ndarray, ref: np.ndarray, eps: float = 1e-2, mask: np.ndarray | None = None
) -> float:
    test, ref = _check_pair(test, ref)
    e = (test.astype(np.float64) - ref) ** 2 / (ref.astype(np.float64) ** 2 + eps)
    if mask is not None:
        e = e[np.asarray(mask, bool)]
    return float(np.mean(e)) if e.size else float("nan")


def ssim(test: np.ndarray, ref: np.ndarray, exposure: float | None = None) -> float:
    """SSIM of the tone-mapped luminance (window 7, or smaller for tiny images)."""
    from skimage.metrics import structural_similarity

    test, ref = _check_pair(test, ref)
    exp = reference_exposure(ref) if exposure is None else exposure
    a = luminance(tonemap_ldr(test, exp))
    b = luminance(tonemap_ldr(ref, exp))
    win = min(7, *(s if s % 2 else s - 1 for s in a.shape))
    return float(structural_similarity(a, b, data_range=1.0, win_size=max(win, 3)))


def region_luminance(img: np.ndarray, mask: np.ndarray, code: int) -> float:
    """Mean luminance of the pixels whose region code is ``code`` (NaN if there are none)."""
    sel = np.asarray(mask) == code
    if not sel.any():
        return float("nan")
    return float(luminance(img)[sel].mean())


def luminance_ratios(
    test: np.ndarray, ref: np.ndarray, mask: np.ndarray, codes: dict[str, int]
) -> dict[str, float]:
    """Per region: mean luminance of ``test`` / mean luminance of ``ref`` (NaN where empty)."""
    out = {}
    for name, code in codes.items():
        r = region_luminance(ref, mask, code)
        t = region_luminance(test, mask, code)
        out[name] = t / r if r == r and r > 0 else float("nan")
    return out


def split_luminance_ratios(
    test: np.ndarray, ref: np.ndarray, mask: np.ndarray, leaf_code: int = 1, ground_code: int = 3
) -> dict[str, float]:
    """The contrast split of docs/reference.md (issue 13): ours / reference mean luminance over
    the leaf pixels in the darker half and in the brightest tenth by *reference* luminance
    (``leaf_dark_half``, ``leaf_bright_tenth``), and over the ground pixels below / above 0.6×
    the reference's median ground luminance (``ground_shadow``, ``ground_open``)."""
    lt, lr = luminance(test), luminance(ref)
    out: dict[str, float] = {}

    def ratio(sel: np.ndarray) -> float:
        r = float(lr[sel].sum())
        return float(lt[sel].sum()) / r if sel.any() and r > 0 else float("nan")

    leaf = np.asarray(mask) == leaf_code
    if leaf.any():
        q50, q90 = np.quantile(lr[leaf], [0.5, 0.9])
        out["leaf_dark_half"] = ratio(leaf & (lr <= q50))
        out["leaf_bright_tenth"] = ratio(leaf & (lr >= q90))
    else:
        out["leaf_dark_half"] = out["leaf_bright_tenth"] = float("nan")
    ground = np.asarray(mask) == ground_code
    if ground.any():
        cut = 0.6 * float(np.median(lr[ground]))
        out["ground_shadow"] = ratio(ground & (lr < cut))
        out["ground_open"] = ratio(ground & (lr >= cut))
    else:
        out["ground_shadow"] = out["ground_open"] = float("nan")
    return out
