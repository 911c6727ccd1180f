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


# --- issue 16: sizes from the header, checked before decoding; broken maps refused -----------


def _radiance_header(width: int, height: int, extra: bytes = b"") -> bytes:
    return b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n" + extra + f"\n-Y {height} +X {width}\n".encode()


def test_image_size_comes_from_the_header_alone(tmp_path, sky_dir):
    from lumifolia.sky.hdr_io import image_size

    assert image_size(sky_dir / "quarry_01_1k.hdr") == (1024, 512)
    p = write_hdr(tmp_path / "a.exr", _gradient(16, 32))
    assert image_size(p) == (32, 16)
    # a header claiming 32000×16000 with no pixels after it: the size is still read
    (tmp_path / "huge.hdr").write_bytes(_radiance_header(32000, 16000))
    assert image_size(tmp_path / "huge.hdr") == (32000, 16000)


def test_huge_sky_is_refused_before_decoding(tmp_path, monkeypatch):
    import cv2

    p = tmp_path / "huge.hdr"
    p.write_bytes(_radiance_header(32000, 16000) + b"\x02\x02\x7d\x00" * 1000)

    def no_decode(*a, **k):
        raise AssertionError("decoded although the header is over the limit")

    monkeypatch.setattr(cv2, "imread", no_decode)
    with pytest.raises(LumifoliaError) as e:
        load_hdr(p)
    msg = str(e.value)
    assert str(p) in msg and "32000×16000" in msg and "512,000,000 pixels" in msg
    assert "LUMIFOLIA_MAX_SKY_PIXELS" in msg
    # the limit is the environment's: 64×32 = 2048 pixels over a limit of 2000
    monkeypatch.setenv("LUMIFOLIA_MAX_SKY_PIXELS", "2000")
    write_hdr(tmp_path / "small.exr", _gradient(32, 64))
    with pytest.raises(
        LumifoliaError, match="2,048 pixels of a sky map is over the limit of 2,000"
    ):
        load_hdr(tmp_path / "small.exr")


def test_opencv_decoder_limit_is_a_clear_error(tmp_path, monkeypatch):
    p = write_hdr(tmp_path / "a.hdr", _gradient(32, 64))
    monkeypatch.setenv("OPENCV_IO_MAX_IMAGE_PIXELS", "1000")
    with pytest.raises(InputFileError, match=r"over OpenCV's decoder limit .*OPENCV_IO_MAX_IMAGE"):
        load_hdr(p)


@pytest.mark.parametrize(
    "body, words",
    [
        (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n" + b"# c\n" * 20000, "does not end within 64 KiB"),
        (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n", "truncated Radiance header"),
        (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 512", "no resolution line"),
        (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y x +X 10\n", "bad Radiance resolution line"),
        (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 5 -Y 10\n", "bad Radiance resolution line"),
        (b"#?RADIANCE\nFORMAT=16-bit_gray\n\n-Y 16 +X 32\n", "unsupported Radiance pixel format"),
        (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 0 +X 0\n", "has no pixels"),
        (_radiance_header(64, 32), "truncated or corrupt Radiance RGBE data"),
    ],
)
def test_bad_radiance_headers_are_input_errors(tmp_path, body, words):
    p = tmp_path / "bad.hdr"
    p.write_bytes(body)
    with pytest.raises(InputFileError, match=words) as e:
        load_hdr(p)
    assert str(p) in str(e.value) and "\n" not in str(e.value)


def test_truncated_exr_header_is_an_input_error(tmp_path):
    p = write_hdr(tmp_path / "a.exr", _gradient(16, 32))
    (tmp_path / "cut.exr").write_bytes(p.read_bytes()[:40])
    with pytest.raises(InputFileError, match="cut.exr: truncated or corrupt OpenEXR"):
        load_hdr(tmp_path / "cut.exr")


def test_mostly_broken_maps_are_refused_and_a_few_bad_pixels_repaired(tmp_path):
    img = np.full((32, 64, 3), 2.0, dtype=np.float32)
    img[5, 7] = np.nan
    img[6, 63, 1] = np.inf
    with pytest.warns(SkyDataWarning, match="repaired 1 NaN pixel, 1 infinite pixel"):
        fixed = validate_sky(img, "few.hdr")
    assert np.array_equal(fixed, np.full_like(img, 2.0))  # the 3×3 mean of a constant map
    for frac in (0.02, 1.0):
        bad = np.full((32, 64, 3), 2.0, dtype=np.float32)
        bad.reshape(-1, 3)[: int(frac * 32 * 64)] = np.nan
        with pytest.raises(InputFileError, match=r"NaN or infinite: too many to repair") as e:
            validate_sky(bad, "broken.exr")
        assert f"{int(frac * 32 * 64):,} of 2,048 pixels" in str(e.value)
    # through the file loader too: an all-NaN .exr is refused, not turned into a black sky
    p = tmp_path / "nan.exr"
    import OpenEXR as exr

    header = {"compression": exr.ZIP_COMPRESSION, "type": exr.scanlineimage}
    with exr.File(header, {"RGB": np.full((16, 32, 3), np.nan, np.float32)}) as f:
        f.write(str(p))
    with pytest.raises(InputFileError, match="nan.exr: 512 of 512 pixels"):
        load_hdr(p)


def test_repair_fills_from_valid_neighbours_across_the_seam():
    img = np.zeros((8, 16, 3), dtype=np.float32)
    img[:, 0] = 1.0
    img[:, 15] = 3.0
    img[4, 0, 0] = np.nan  # neighbours: column 15 (3, 3, 3), column 0 (1, 1), column 1 (0, 0, 0)
    with pytest.warns(SkyDataWarning):
        out = validate_sky(img)
    assert out[4, 0, 0] == pytest.approx((3 * 3 + 2 * 1 + 3 * 0) / 8)
    assert np.isnan(img[4, 0, 0])  # the caller's array is not changed


def test_decoding_peak_memory_per_pixel(tmp_path):
    """A 4096×2048 RLE sky: peak resident memory while loading, per pixel (docs/limits.md)."""
    import subprocess
    import sys

    import cv2

    h, w = 2048, 4096
    sky = np.ones((h, w, 3), np.float32) * np.linspace(0.2, 1.0, h, dtype=np.float32)[:, None, None]
    assert cv2.imwrite(str(tmp_path / "big.hdr"), sky)
    assert (tmp_path / "big.hdr").stat().st_size < 2_000_000  # run-length encoded: small file
    code = (
        "import sys, numpy as np\n"
        "from lumifolia.sky import load_hdr, load_skylight\n"
        "import cv2, scipy.ndimage\n"
        "def st(k):\n"
        "    return [int(x.split()[1]) * 1024 for x in open('/proc/self/status')\n"
        "            if x.startswith(k + ':')][0]\n"
        "def start():  # peak (VmHWM) reset to the current size: imports do not count\n"
        "    open('/proc/self/clear_refs', 'w').write('5')\n"
        "    return st('VmRSS')\n"
        "base = start(); img = load_hdr(sys.argv[1]); load = st('VmHWM') - base\n"
        "del img; base = start(); load_skylight(sys.argv[1]); full = st('VmHWM') - base\n"
        f"print(load / {h * w}, full / {h * w})\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "big.hdr")],
        capture_output=True,
        text=True,
        check=True,
    )
    load_per_px, full_per_px = map(float, out.stdout.split())
    # OpenCV decodes into its own float image and copies it out (24 B/px); we add nothing
    assert load_per_px < 28, load_per_px
    # the whole load + sun search + SH projection (was ≈ 100 B/px)
    assert full_per_px < 50, full_per_px


def test_decoding_is_refused_when_the_memory_estimate_does_not_fit(tmp_path, monkeypatch):
    from lumifolia.limits import LimitError
    from lumifolia.sky.hdr_io import DECODE_BYTES_PER_PIXEL

    p = write_hdr(tmp_path / "a.hdr", _gradient(512, 1024))
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", "10")  # 512×1024×24 B = 12 MiB
    with pytest.raises(LimitError) as e:
        load_hdr(p)
    need = 512 * 1024 * DECODE_BYTES_PER_PIXEL / 2**20
    assert str(p) in str(e.value) and f"needs about {need:,.0f} MiB" in str(e.value)
    assert "LUMIFOLIA_MAX_MEMORY_MB" in str(e.value)
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", "13")
    assert load_hdr(p).shape == (512, 1024, 3)
