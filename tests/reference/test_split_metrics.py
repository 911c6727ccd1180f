"""The leaf contrast and ground shadow split of compare (docs/reference.md, issue 13)."""

from __future__ import annotations

import numpy as np

from lumifolia.reference.metrics import split_luminance_ratios


def test_split_ratios_follow_the_reference_luminance():
    """Leaf pixels 0.1…1.0 in the reference; ours doubles the darker half and halves the
    brightest tenth: ratios 2 and 0.5 exactly. Ground: shadowed pixels ×1.5, open ones ×1."""
    ref = np.zeros((10, 20, 3), np.float32)
    mask = np.zeros((10, 20), np.uint8)
    lum = np.linspace(0.1, 1.0, 100, dtype=np.float32).reshape(10, 10)
    ref[:, :10] = lum[..., None]
    mask[:, :10] = 1
    ground = np.where(np.arange(100).reshape(10, 10) < 30, 0.1, 1.0).astype(np.float32)
    ref[:, 10:] = ground[..., None]
    mask[:, 10:] = 3
    ours = ref.copy()
    q50, q90 = np.quantile(lum, [0.5, 0.9])
    ours[:, :10][lum <= q50] *= 2.0
    ours[:, :10][lum >= q90] *= 0.5
    ours[:, 10:][ground < 0.5] *= 1.5
    r = split_luminance_ratios(ours, ref, mask)
    assert abs(r["leaf_dark_half"] - 2.0) < 1e-5
    assert abs(r["leaf_bright_tenth"] - 0.5) < 1e-5
    assert abs(r["ground_shadow"] - 1.5) < 1e-5
    assert abs(r["ground_open"] - 1.0) < 1e-5
    same = split_luminance_ratios(ref, ref, mask)
    assert all(abs(v - 1.0) < 1e-6 for v in same.values())
    # no leaf / ground pixels: NaN, not an error
    assert np.isnan(split_luminance_ratios(ref, ref, np.zeros_like(mask))["leaf_dark_half"])
