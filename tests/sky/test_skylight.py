"""SkyLight: load + validate + extract + SH, the shipped default sky."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia import sh
from lumifolia.errors import InputFileError
from lumifolia.sky import (
    SkyLight,
    default_sky_path,
    irradiance_on_planes,
    load_skylight,
    mapping,
    skylight_from_image,
)

from .sky_helpers import REAL_SKIES


def test_default_sky_is_the_shipped_cc0_sky(sky_dir):
    p = default_sky_path()
    assert p.is_file() and p.name == "kloofendal_48d_partly_cloudy_puresky_1k.hdr"
    assert p.read_bytes() == (sky_dir / p.name).read_bytes()
    credits = (p.parent / "CREDITS.txt").read_text()
    assert "Poly Haven" in credits and "CC0" in credits


def test_load_default_skylight():
    s = load_skylight(default_sky_path())
    assert isinstance(s, SkyLight) and s.source == default_sky_path()
    assert s.sh_order == 5 and s.sh.shape == (25, 3)
    assert s.residual.shape == (512, 1024, 3) and s.residual.dtype == np.float32
    _, el = mapping.azimuth_elevation(s.sun.direction)
    assert abs(np.degrees(el) - 48.0) < 2.0
    assert s.meta["sun_search"]["found"] is True
    # the SH are the residual's (the sun is not in them)
    assert np.allclose(s.sh, sh.project_equirect(s.residual, 5), rtol=0, atol=1e-12)


@pytest.mark.parametrize("order", [1, 3, 8])
def test_sh_order_is_configurable(order, real_skies):
    s = skylight_from_image(real_skies["rustig_koppie_puresky_1k.hdr"], sh_order=order)
    assert s.sh.shape == (order * order, 3)
    # band 0 is ∫ residual dω / (2√π) whatever the order
    total = irradiance_on_planes(s.residual, np.array([0, 1, 0.0])) + irradiance_on_planes(
        s.residual, np.array([0, -1, 0.0])
    )
    omega = mapping.pixel_solid_angles(1024, 512)
    integral = (s.residual.astype(np.float64) * omega[..., None]).reshape(-1, 3).sum(axis=0)
    assert np.allclose(
        s.sh[0], integral / (2 * np.sqrt(np.pi)), rtol=1e-4
    )  # Gram correction: ~1e-6
    assert np.all(total < integral * 1.0001)  # cosine-weighted ≤ plain integral


@pytest.mark.parametrize("name", list(REAL_SKIES))
def test_sh_irradiance_of_the_residual_is_close_to_exact(name, real_skies):
    """Order-5 SH irradiance vs the per-pixel integral on 60 random planes: the clamped cosine
    is smooth, so a few % at worst (measured ≤ 5.6 % on quarry's sharp horizon, mean ≤ 0.9 %)."""
    s = skylight_from_image(real_skies[name])
    n = np.random.default_rng(2).normal(size=(60, 3))
    exact = irradiance_on_planes(s.residual, n)
    approx = sh.irradiance(s.sh, n)
    rel = np.abs(approx / exact - 1)
    assert rel.max() < 0.08 and rel.mean() < 0.015


def test_sunless_image_keeps_its_light():
    img = np.full((32, 64, 3), 3.0, np.float32)
    s = skylight_from_image(img, sh_order=2, source="flat.exr")
    assert s.sun is None and np.array_equal(s.residual, img)
    assert np.allclose(s.sh[0], 3.0 * 2 * np.sqrt(np.pi)) and np.abs(s.sh[1:]).max() < 1e-9
    assert "no compact bright source" in s.meta["sun_search"]["reason"]


def test_bad_inputs(tmp_path):
    with pytest.raises(InputFileError, match="file not found"):
        load_skylight(tmp_path / "missing.hdr")
    with pytest.raises(InputFileError, match=r"square: equirectangular skies must be 2:1"):
        skylight_from_image(np.ones((8, 8, 3), np.float32), source="square")
    with pytest.raises(ValueError, match="sh_order"):
        skylight_from_image(np.ones((8, 16, 3), np.float32), sh_order=0)


def test_skylight_refuses_a_sky_whose_memory_estimate_does_not_fit(monkeypatch):
    from lumifolia.limits import LimitError
    from lumifolia.sky import SKYLIGHT_BYTES_PER_PIXEL, skylight_from_image

    img = np.full((512, 1024, 3), 0.5, np.float32)
    need = 512 * 1024 * SKYLIGHT_BYTES_PER_PIXEL / 2**20  # 16 MiB
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", "12")
    with pytest.raises(
        LimitError, match=rf"mem.hdr: sun and SH of a 1024×512 sky: needs about {need:,.0f} MiB"
    ):
        skylight_from_image(img, source="mem.hdr")
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", "20")
    sky = skylight_from_image(img, source="mem.hdr")
    assert sky.sun is None and sky.sh[0] == pytest.approx(0.5 * np.sqrt(4 * np.pi), rel=1e-6)
