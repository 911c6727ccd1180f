"""HDR io: codecs, round trips, validation and repair of bad input."""

from __future__ import annotations

import warnings

import numpy as np
import OpenEXR
import pytest

from lumifolia.errors import InputFileError, LumifoliaError
from lumifolia.sky import SkyDataWarning, load_hdr, validate_sky, write_hdr


def _gradient(h: int = 16, w: int = 32) -> np.ndarray:
    """Distinct R, G, B (so a BGR/RGB swap shows), spanning six decades like a real sky."""
    yy, xx = np.mgrid[0:h, 0:w]
    r = 10.0 ** (-2 + 6 * xx / (w - 1))
    g = 0.5 + yy / h
    b = 0.1 + 0.01 * (xx + yy)
    return np.stack([r, g, b], axis=-1).astype(np.float32)


def test_real_sky_loads_as_float32_rgb(sky_dir):
    img = load_hdr(sky_dir / "rustig_koppie_puresky_1k.hdr")
    assert img.shape == (512, 1024, 3) and img.dtype == np.float32
    assert np.isfinite(img).all() and img.min() >= 0
    lum = img @ np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
    assert 2.5e5 < lum.max() < 3.7e5  # README: peak luminance ≈ 3.1e5, unclipped
    # the sky is blue: B > R on the median pixel of the upper half
    med = np.median(img[:200].reshape(-1, 3), axis=0)
    assert med[2] > med[0]


def test_exr_float32_round_trip_is_exact(tmp_path):
    img = _gradient()
    p = write_hdr(tmp_path / "a.exr", img)
    back = load_hdr(p)
    assert back.dtype == np.float32 and np.array_equal(back, img)
    with OpenEXR.File(str(p)) as f:
        assert f.channels()["RGB"].pixels.dtype == np.float32


def test_exr_half_round_trip(tmp_path):
    img = _gradient()
    img[..., 0] = np.minimum(img[..., 0], 6e4)
    p = write_hdr(tmp_path / "h.exr", img, half=True)
    with OpenEXR.File(str(p)) as f:
        assert f.channels()["RGB"].pixels.dtype == np.float16
    back = load_hdr(p)
    assert back.dtype == np.float32
    assert np.allclose(back, img, rtol=1e-3, atol=1e-7)


def test_half_refuses_a_real_sun(tmp_path, sky_dir):
    img = load_hdr(sky_dir / "rustig_koppie_puresky_1k.hdr")
    with pytest.raises(LumifoliaError, match="exceed float16"):
        write_hdr(tmp_path / "h.exr", img, half=True)
    assert list(tmp_path.iterdir()) == []  # nothing half-written


def test_hdr_round_trip_within_rgbe_precision(tmp_path):
    img = _gradient()
    p = write_hdr(tmp_path / "a.hdr", img)
    back = load_hdr(p)
    # RGBE: 8-bit mantissa with a shared exponent → ≤ 1/128 of the largest channel
    assert np.all(np.abs(back - img) <= img.max(axis=-1, keepdims=True) / 128.0 + 1e-12)
    assert np.argmax(back[0, -1]) == 0  # red stays red (BGR handled)
    assert [q.name for q in tmp_path.iterdir()] == ["a.hdr"]  # atomic: no temp left


def test_real_sky_survives_exr_and_hdr(tmp_path, real_skies):
    img = real_skies["quarry_01_1k.hdr"]
    assert np.array_equal(load_hdr(write_hdr(tmp_path / "q.exr", img)), img)
    # the source is RGBE already, so re-encoding RGBE loses (almost) nothing
    back = load_hdr(write_hdr(tmp_path / "q.hdr", img))
    assert np.allclose(back, img, rtol=1e-2)


def test_exr_with_separate_channels_and_alpha(tmp_path):
    img = _gradient()
    p = tmp_path / "sep.exr"
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    # the bindings read raw memory: channel slices must be made contiguous
    chans = {c: np.ascontiguousarray(img[..., i]) for i, c in enumerate("RGB")}
    chans["A"] = np.ones(img.shape[:2], np.float32)
    with OpenEXR.File(header, chans) as f:
        f.write(str(p))
    assert np.array_equal(load_hdr(p), img)


def test_exr_luminance_only_becomes_grey(tmp_path):
    y = np.ascontiguousarray(_gradient()[..., 1])
    p = tmp_path / "y.exr"
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"Y": y}) as f:
        f.write(str(p))
    back = load_hdr(p)
    assert np.array_equal(back, np.repeat(y[..., None], 3, axis=-1))


def test_exr_without_colour_channels_is_refused(tmp_path):
    p = tmp_path / "z.exr"
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"Z": np.ones((4, 8), np.float32)}) as f:
        f.write(str(p))
    with pytest.raises(InputFileError, match=r"z\.exr: OpenEXR file has no R,G,B or Y channels"):
        load_hdr(p)


# --- bad files ------------------------------------------------------------------------


def test_missing_file(tmp_path):
    with pytest.raises(InputFileError, match=r"nope\.hdr: file not found"):
        load_hdr(tmp_path / "nope.hdr")


def test_folder(tmp_path):
    with pytest.raises(InputFileError, match="is a folder"):
        load_hdr(tmp_path)


def test_empty_file(tmp_path):
    p = tmp_path / "empty.exr"
    p.write_bytes(b"")
    with pytest.raises(InputFileError, match=r"empty\.exr: file is empty"):
        load_hdr(p)


def test_truncated_hdr(tmp_path, sky_dir, capfd):
    data = (sky_dir / "quarry_01_1k.hdr").read_bytes()
    p = tmp_path / "cut.hdr"
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputFileError, match=r"cut\.hdr: truncated or corrupt Radiance RGBE"):
        load_hdr(p)
    assert capfd.readouterr().err == ""  # OpenCV's own log lines are kept off the terminal


def test_truncated_exr(tmp_path, capfd):
    p = write_hdr(
        tmp_path / "full.exr", np.random.default_rng(0).random((64, 128, 3)).astype(np.float32)
    )
    data = p.read_bytes()
    cut = tmp_path / "cut.exr"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputFileError, match=r"cut\.exr: truncated or corrupt OpenEXR"):
        load_hdr(cut)
    assert capfd.readouterr().err == ""


def test_non_image_file(tmp_path):
    p = tmp_path / "notes.hdr"
    p.write_text("these are my notes, not a sky\n" * 20)
    with pytest.raises(InputFileError, match=r"notes\.hdr: not a Radiance \.hdr or OpenEXR"):
        load_hdr(p)


def test_ldr_formats_are_refused_with_a_reason(tmp_path):
    from PIL import Image

    p = tmp_path / "sky.png"
    Image.new("RGB", (64, 32), (100, 150, 250)).save(p)
    with pytest.raises(InputFileError, match=r"sky\.png: PNG is not supported"):
        load_hdr(p)


def test_wrong_aspect_ratio(tmp_path):
    p = write_hdr(tmp_path / "square.exr", np.ones((32, 32, 3), np.float32))
    with pytest.raises(
        InputFileError, match=r"square\.exr: equirectangular skies must be 2:1.*32×32"
    ):
        load_hdr(p)
    assert load_hdr(p, validate=False).shape == (32, 32, 3)  # the codec itself is fine


def test_bad_pixels_are_repaired_with_a_count(tmp_path):
    img = np.full((16, 32, 3), 2.0, np.float32)
    img[3, 4, 0] = np.nan
    img[5, 6, :] = np.inf
    img[7, 31, 1] = -np.inf  # at the seam: its neighbours wrap around
    img[9, 9, 2] = -0.5
    img[10, 10, 2] = -1e-4
    p = write_hdr(tmp_path / "bad.exr", np.nan_to_num(img, nan=0, posinf=0, neginf=0))
    # write_hdr refuses NaN/Inf, so write the broken file with the bindings directly
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGB": img}) as f:
        f.write(str(p))
    with pytest.warns(SkyDataWarning) as rec:
        fixed = load_hdr(p)
    msg = str(rec[0].message)
    assert (
        "bad.exr" in msg
        and "1 NaN pixel" in msg
        and "2 infinite pixels" in msg
        and "2 negative pixels" in msg
    )
    assert np.isfinite(fixed).all() and fixed.min() >= 0
    assert (
        fixed[3, 4, 0] == 2.0 and np.all(fixed[5, 6] == 2.0) and fixed[7, 31, 1] == 2.0
    )  # neighbour mean
    assert fixed[9, 9, 2] == 0.0 and fixed[10, 10, 2] == 0.0  # negatives → 0
    untouched = np.ones(img.shape[:2], bool)
    untouched[[3, 5, 7, 9, 10], [4, 6, 31, 9, 10]] = False
    assert np.array_equal(fixed[untouched], img[untouched])
    with pytest.raises(InputFileError, match=r"bad\.exr: invalid pixel values: 1 NaN pixel"):
        load_hdr(p, strict=True)


def test_clean_images_pass_validation_silently():
    img = np.ones((8, 16, 3), np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = validate_sky(img)
    assert out is img or np.array_equal(out, img)
    with pytest.raises(InputFileError, match=r"expected an RGB image"):
        validate_sky(np.ones((8, 16)))


def test_write_refuses_bad_data(tmp_path):
    with pytest.raises(LumifoliaError, match="NaN/Inf"):
        write_hdr(tmp_path / "a.exr", np.full((4, 8, 3), np.nan, np.float32))
    with pytest.raises(LumifoliaError, match="negative"):
        write_hdr(tmp_path / "a.hdr", np.full((4, 8, 3), -1.0, np.float32))
    with pytest.raises(LumifoliaError, match="unsupported output format"):
        write_hdr(tmp_path / "a.png", np.ones((4, 8, 3), np.float32))
    assert list(tmp_path.iterdir()) == []


def test_unwritable_destination_is_a_user_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    for name in ("a.exr", "a.hdr"):
        with pytest.raises(LumifoliaError, match=r"file/a\.(exr|hdr): cannot write"):
            write_hdr(blocker / name, np.ones((4, 8, 3), np.float32))
