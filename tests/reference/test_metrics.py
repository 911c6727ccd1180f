"""Metric sanity: zero for identical images, known values for known errors, region means."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.errors import LumifoliaError
from lumifolia.reference import metrics as M


@pytest.fixture(scope="module")
def image():
    rng = np.random.default_rng(3)
    y, x = np.mgrid[0:48, 0:64] / 48.0
    base = np.stack([0.2 + x, 0.5 + 0.3 * np.sin(6 * y), 0.1 + y * x], -1)
    return (base * rng.uniform(0.8, 1.2, base.shape) * 2.0).astype(np.float32)


def test_flip_of_an_image_with_itself_is_zero(image):
    m_hdr, err_hdr = M.flip_hdr(image, image)
    m_ldr, err_ldr = M.flip_ldr(image, image)
    assert m_hdr == 0.0 and m_ldr == 0.0
    assert err_hdr.shape == image.shape[:2] and float(err_ldr.max()) == 0.0


def test_flip_grows_with_the_error(image):
    small = M.flip_ldr(image * 1.05, image)[0]
    large = M.flip_ldr(image * 1.5, image)[0]
    assert 0.0 < small < large <= 1.0
    assert 0.0 < M.flip_hdr(image * 1.05, image)[0] < M.flip_hdr(image * 1.5, image)[0]


def test_relmse_of_a_uniform_scale_is_known(image):
    k = 1.1
    expected = np.mean(
        (k - 1) ** 2 * image.astype(np.float64) ** 2 / (image.astype(np.float64) ** 2 + 1e-2)
    )
    assert M.relmse(image * k, image) == pytest.approx(expected, rel=1e-4)
    assert M.relmse(image, image) == 0.0


def test_ssim_is_one_for_identical_and_drops_with_noise(image):
    rng = np.random.default_rng(0)
    assert M.ssim(image, image) == pytest.approx(1.0, abs=1e-9)
    noisy = image * rng.uniform(0.5, 1.5, image.shape).astype(np.float32)
    assert M.ssim(noisy, image) < 0.9


def test_region_luminance_ratio(image):
    mask = np.zeros(image.shape[:2], np.uint8)
    mask[:, 32:] = 1
    test = image.copy()
    test[:, 32:] *= 0.5
    r = M.luminance_ratios(test, image, mask, {"leaf": 1, "sky": 0, "bark": 2})
    assert r["leaf"] == pytest.approx(0.5, rel=1e-6)
    assert r["sky"] == pytest.approx(1.0, rel=1e-6)
    assert np.isnan(r["bark"])  # no bark pixels


def test_bad_images_are_refused(image):
    with pytest.raises(LumifoliaError, match="shape"):
        M.relmse(image[:10], image)
    bad = image.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(LumifoliaError, match="NaN"):
        M.flip_hdr(bad, image)
