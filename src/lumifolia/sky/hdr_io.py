"""Reading and writing equirectangular HDR skies (Radiance .hdr and OpenEXR .exr).

Codecs are the maintained libraries: OpenCV for Radiance RGBE (OpenCV 5 wheels
have no EXR) and the OpenEXR Python bindings for .exr (which have no RGBE).
Images come back as float32 linear RGB, shape (H, W, 3), never clipped.

Validation policy (docs/sky.md):
- missing, empty, truncated, non-image files and unsupported formats raise
  :class:`~lumifolia.errors.InputFileError` naming the file and the problem;
- an equirectangular sky must be 2:1 (``W == 2 H``), else InputFileError;
- the image size is read from the file's header (Radiance: our own parser of the text
  header; OpenEXR: the bindings with ``header_only``) and checked against the ``sky_pixels``
  limit, OpenCV's decoder limits and the memory available *before* any pixel is decoded,
  so a 2 MB run-length-encoded file cannot claim gigabytes;
- invalid pixels are *repaired* with a :class:`SkyDataWarning` that counts them
  (``strict=True`` refuses instead): negative values are set to 0 (what RGBE
  cannot store anyway; small negatives come from resampling), NaN and ±Inf are
  replaced by the mean of the valid pixels in their 3×3 neighbourhood (0 if
  there are none), so an isolated broken pixel does not punch a hole in the sky.
  A map with more than :data:`MAX_NONFINITE_FRACTION` of its pixels NaN/Inf is refused:
  that is a broken file, not a few bad pixels (an all-NaN sky must not light a scene black).

Memory: we hold the float32 image once (12 bytes a pixel; the BGR→RGB swap is done in
place); OpenCV's RGBE decoder briefly holds a second copy (24 bytes a pixel at the peak,
measured in docs/limits.md).
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from lumifolia.cache import atomic_path
from lumifolia.errors import InputFileError, LumifoliaError, describe_os_error
from lumifolia.limits import check_limit, check_memory

RGBE_MAGIC = (b"#?RADIANCE", b"#?RGBE")
EXR_MAGIC = b"\x76\x2f\x31\x01"
HALF_MAX = 65504.0

# A Radiance header is a few lines of text; one that does not end within this many bytes
# is refused instead of read on (a file of megabytes of "header" is not an image).
MAX_HEADER_BYTES = 64 * 1024
# More NaN/Inf pixels than this (a fraction of all pixels) is a broken file: refused.
MAX_NONFINITE_FRACTION = 0.01
# Bytes a pixel while decoding (measured, docs/limits.md): OpenCV decodes RGBE into its own
# float32 image and copies it into the one it returns (2 × 12); OpenEXR half + float32 is 18.
DECODE_BYTES_PER_PIXEL = 24
# OpenCV's own decoder limits (imgcodecs, CV_IO_MAX_IMAGE_*; raisable by these variables).
_CV_LIMITS = {
    "OPENCV_IO_MAX_IMAGE_WIDTH": 1 << 20,
    "OPENCV_IO_MAX_IMAGE_HEIGHT": 1 << 20,
    "OPENCV_IO_MAX_IMAGE_PIXELS": 1 << 30,
}
_RES_AXES = ("-Y", "+Y", "-X", "+X")


class SkyDataWarning(UserWarning):
    """A sky file held invalid pixels that were repaired on load."""


@contextlib.contextmanager
def _capture_native_stderr() -> Iterator[list[str]]:
    """Redirect fd 2 while a C library decodes, so its chatter never reaches the user.

    The captured text is handed back (one string per line) to enrich an error message.
    """
    lines: list[str] = []
    try:
        saved = os.dup(2)
    except OSError:  # no usable fd 2 (embedded interpreters): just run
        yield lines
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        try:
            os.dup2(tmp.fileno(), 2)
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", "replace")
            lines.extend(line.strip() for line in text.splitlines() if line.strip())


_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]+:/")


def _sniff(path: Path) -> str:
    """'hdr' or 'exr' from the file's magic bytes; raise for missing/empty/other files."""
    if _URL.match(str(path)) and not path.exists():  # Path("http://h/x") reads "http:/h/x"
        raise InputFileError(path, "is a URL: skies are read from local files only")
    if not path.exists():
        raise InputFileError(path, "file not found")
    if path.is_dir():
        raise InputFileError(path, "is a folder, not an image file")
    size = path.stat().st_size
    if size == 0:
        raise InputFileError(path, "file is empty (0 bytes)")
    with open(path, "rb") as f:
        head = f.read(16)
    if head.startswith(EXR_MAGIC):
        return "exr"
    if any(head.startswith(m) for m in RGBE_MAGIC):
        return "hdr"
    suffix = path.suffix.lower()
    known = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".tif": "TIFF", ".tiff": "TIFF"}
    if suffix in known:
        raise InputFileError(
            path,
            f"{known[suffix]} is not supported for skies (low dynamic range); "
            "use Radiance .hdr or OpenEXR .exr",
        )
    raise InputFileError(
        path, "not a Radiance .hdr or OpenEXR .exr image (unrecognised file header)"
    )


def _radiance_size(path: Path) -> tuple[int, int]:
    """(rows, columns) from a Radiance header, read without decoding any pixel.

    Radiance's header is text lines ending in an empty line, then the resolution line
    ``-Y <rows> +X <cols>`` (other axis orders are allowed by the format: the first axis is
    the slow one). Parsed here because OpenCV gives no header-only read.
    """
    with open(path, "rb") as f:
        head = f.read(MAX_HEADER_BYTES + 256)
    end = head.find(b"\n\n")
    if end < 0 or end > MAX_HEADER_BYTES:
        problem = (
            f"Radiance header does not end within {MAX_HEADER_BYTES // 1024} KiB (no empty line)"
            if len(head) > MAX_HEADER_BYTES
            else "truncated Radiance header (no empty line ends it)"
        )
        raise InputFileError(path, problem)
    for line in head[:end].split(b"\n"):
        if line.startswith(b"FORMAT="):
            fmt = line[7:].strip().decode("ascii", "replace")
            if fmt not in ("32-bit_rle_rgbe", "32-bit_rle_xyze"):
                raise InputFileError(path, f"unsupported Radiance pixel format {fmt!r}")
    stop = head.find(b"\n", end + 2)
    if stop < 0:
        raise InputFileError(path, "truncated Radiance header (no resolution line)")
    res = head[end + 2 : stop].decode("ascii", "replace").split()
    if (
        len(res) != 4
        or res[0] not in _RES_AXES
        or res[2] not in _RES_AXES
        or res[0][1] == res[2][1]
        or not (res[1].isdigit() and res[3].isdigit())
    ):
        shown = " ".join(res)[:60]
        raise InputFileError(path, f"bad Radiance resolution line {shown!r} (want '-Y H +X W')")
    return int(res[1]), int(res[3])


def _exr_size(path: Path) -> tuple[int, int]:
    """(rows, columns) of an OpenEXR file's data window, from its header only."""
    import OpenEXR

    try:
        with _capture_native_stderr() as log, OpenEXR.File(str(path), header_only=True) as f:
            headers = [dict(part.header) for part in f.parts]  # copies: emptied on close
    except Exception as exc:  # the bindings raise RuntimeError/ValueError for damaged files
        detail = next(iter(log), "") or str(exc)
        raise InputFileError(path, f"truncated or corrupt OpenEXR header ({detail})") from None
    if not headers:
        raise InputFileError(path, "OpenEXR file has no parts")
    lo, hi = (np.asarray(v, dtype=np.int64) for v in headers[0]["dataWindow"])
    cols, rows = (hi - lo + 1).tolist()
    # every part is decoded: count them all against the limits
    total = 0
    for h in headers:
        a, b = (np.asarray(v, dtype=np.int64) for v in h["dataWindow"])
        total += int(np.prod(np.maximum(b - a + 1, 0)))
    if total > rows * cols:
        rows = int(np.ceil(total / max(cols, 1)))
    return int(rows), int(cols)


def _check_size(path: Path, rows: int, cols: int, kind: str) -> None:
    """Refuse, before decoding, an image that is empty, over a limit, or cannot fit."""
    if rows < 1 or cols < 1:
        raise InputFileError(path, f"image has no pixels ({cols}×{rows})")
    pixels = rows * cols
    check_limit("sky_pixels", pixels, context=f"{path} ({cols}×{rows})")
    if kind == "hdr":
        for var, default in _CV_LIMITS.items():
            try:
                cap = int(os.environ.get(var, default))
            except ValueError:
                cap = default
            what = var.rsplit("_", 1)[1]
            value = {"WIDTH": cols, "HEIGHT": rows}.get(what, pixels)
            if value > cap:
                raise InputFileError(
                    path,
                    f"{cols}×{rows} is over OpenCV's decoder limit ({what.lower()} "
                    f"{value:,} > {cap:,}; raise {var} to decode it)",
                )
    check_memory(pixels * DECODE_BYTES_PER_PIXEL, f"{path}: decoding a {cols}×{rows} sky")


def image_size(path: str | Path) -> tuple[int, int]:
    """(width, height) of a sky file from its header alone (no pixels decoded)."""
    path = Path(path)
    kind = _sniff(path)
    rows, cols = _exr_size(path) if kind == "exr" else _radiance_size(path)
    return cols, rows


def _read_rgbe(path: Path) -> np.ndarray:
    import cv2

    with _capture_native_stderr() as log:
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        # OpenCV only logs why (e.g. "RGBE read error"); the header was valid, so the pixel data is.
        what = "pixel data ends early or is corrupt" if log else "OpenCV could not decode it"
        raise InputFileError(path, f"truncated or corrupt Radiance RGBE data ({what})")
    if img.dtype != np.float32:
        img = img.astype(np.float32)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=-1)
    elif img.shape[2] == 3 and img.flags.c_contiguous:
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB, dst=img)  # in place: no second image
    return np.ascontiguousarray(img[..., 2::-1])  # BGR → RGB


def _read_exr(path: Path) -> np.ndarray:
    import OpenEXR

    try:
        with _capture_native_stderr() as log, OpenEXR.File(str(path)) as f:
            channels = f.channels()
            data = {name: np.asarray(ch.pixels) for name, ch in channels.items()}
    except Exception as exc:  # the bindings raise RuntimeError/ValueError for damaged files
        detail = next(iter(log), "") or str(exc)
        raise InputFileError(path, f"truncated or corrupt OpenEXR data ({detail})") from None
    if not data:
        raise InputFileError(path, "truncated or corrupt OpenEXR data (no readable part)")
    if "RGB" in data or "RGBA" in data:
        img = data.get("RGB", data.get("RGBA"))[..., :3]
    elif all(c in data for c in "RGB"):
        img = np.stack([data["R"], data["G"], data["B"]], axis=-1)
    elif "Y" in data:
        img = np.repeat(np.asarray(data["Y"])[..., None], 3, axis=-1)
    else:
        raise InputFileError(path, f"OpenEXR file has no R,G,B or Y channels (has {sorted(data)})")
    if img.dtype.kind not in "f":
        raise InputFileError(path, f"OpenEXR channels are {img.dtype}, expected half or float")
    return np.ascontiguousarray(img, dtype=np.float32)


def _neighbour_fill(img: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """Replace ``bad`` entries (H, W, C) by the mean of the valid ones among their 3×3 neighbours.

    Fills ``img`` in place (and returns it): the neighbours' values are gathered first.

    The horizontal neighbourhood wraps around (equirect seam); vertically it stops at the poles.
    Works on the bad entries only (at most MAX_NONFINITE_FRACTION of the map), so repairing
    costs memory in proportion to the damage, not to the map.
    """
    h, w = img.shape[:2]
    rows, cols, chans = np.nonzero(bad)
    total = np.zeros(len(rows), dtype=np.float64)
    count = np.zeros(len(rows), dtype=np.int64)
    for dy in (-1, 0, 1):
        rr = rows + dy
        inside = (rr >= 0) & (rr < h)
        rr = np.clip(rr, 0, h - 1)
        for dx in (-1, 0, 1):
            cc = (cols + dx) % w
            ok = inside & ~bad[rr, cc, chans]
            total += np.where(ok, img[rr, cc, chans], 0.0)
            count += ok
    out = img  # the caller's own copy: filled in place
    out[rows, cols, chans] = np.divide(
        total, count, out=np.zeros_like(total), where=count > 0
    ).astype(img.dtype)
    return out


def validate_sky(img: np.ndarray, path: str | Path = "<image>", strict: bool = False) -> np.ndarray:
    """Check shape and pixel values of an equirect sky; repair (with a warning) or refuse.

    Returns a float32 (H, W, 3) array (a repaired copy when something was wrong).
    """
    img = np.asarray(img)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputFileError(path, f"expected an RGB image (H, W, 3), got shape {img.shape}")
    h, w = img.shape[:2]
    if h < 2 or w != 2 * h:
        raise InputFileError(
            path, f"equirectangular skies must be 2:1 (width = 2 × height), got {w}×{h}"
        )
    img = np.asarray(img, dtype=np.float32)
    if float(img.min(initial=0.0)) >= 0.0 and np.isfinite(img.max(initial=0.0)):
        return img  # fast path: min ≥ 0 rules out -Inf, a finite max rules out +Inf; NaN fails both
    nan = np.isnan(img)
    inf = np.isinf(img)
    neg = img < 0  # -inf counts as infinite, not negative
    neg &= ~inf
    n_nan, n_inf, n_neg = (int(m.any(axis=-1).sum()) for m in (nan, inf, neg))
    if n_nan + n_inf + n_neg == 0:
        return img
    n_bad = int((nan | inf).any(axis=-1).sum())
    if n_bad > MAX_NONFINITE_FRACTION * h * w:
        raise InputFileError(
            path,
            f"{n_bad:,} of {h * w:,} pixels ({n_bad / (h * w):.1%}) are NaN or infinite: "
            f"too many to repair (at most {MAX_NONFINITE_FRACTION:.0%}); the file is broken",
        )
    parts = [
        f"{n} {what} pixel{'s' if n != 1 else ''}"
        for n, what in ((n_nan, "NaN"), (n_inf, "infinite"), (n_neg, "negative"))
        if n
    ]
    summary = ", ".join(parts)
    if strict:
        raise InputFileError(path, f"invalid pixel values: {summary}")
    warnings.warn(
        f"{path}: repaired {summary} (negative → 0, NaN/Inf → mean of valid 3×3 neighbours)",
        SkyDataWarning,
        stacklevel=3,
    )
    out = img.copy()
    out[neg] = 0.0
    nonfinite = nan | inf
    if nonfinite.any():
        out = _neighbour_fill(out, nonfinite)
    return out


def load_hdr(path: str | Path, strict: bool = False, validate: bool = True) -> np.ndarray:
    """Load an equirectangular sky (.hdr or .exr, chosen by the file's magic bytes).

    Returns float32 linear RGB (H, W, 3). The size is read from the header and checked
    (``sky_pixels`` limit, decoder limits, memory) before decoding. With ``validate``
    (default) the 2:1 shape is required and invalid pixels are repaired with a
    :class:`SkyDataWarning` (``strict=True``: refused with InputFileError).
    """
    path = Path(path)
    kind = _sniff(path)
    rows, cols = _exr_size(path) if kind == "exr" else _radiance_size(path)
    if validate and cols != 2 * rows:
        raise InputFileError(
            path, f"equirectangular skies must be 2:1 (width = 2 × height), got {cols}×{rows}"
        )
    _check_size(path, rows, cols, kind)
    img = _read_exr(path) if kind == "exr" else _read_rgbe(path)
    if img.shape[:2] != (rows, cols) and img.shape[:2] != (cols, rows):
        raise InputFileError(
            path, f"decoded {img.shape[1]}×{img.shape[0]} pixels, header says {cols}×{rows}"
        )
    if validate:
        img = validate_sky(img, path, strict=strict)
    return img


def write_hdr(path: str | Path, img: np.ndarray, half: bool = False) -> Path:
    """Write linear RGB (H, W, 3) to .hdr (OpenCV RGBE) or .exr (OpenEXR, float32 or ``half``).

    The file appears atomically. RGBE cannot hold negative values (they are refused, as
    are NaN/Inf); float16 cannot hold values above 65504 (refused: a real sun exceeds it —
    write float32). An unwritable destination is a LumifoliaError naming it.
    """
    path = Path(path)
    try:
        return _write_hdr(path, img, half)
    except OSError as exc:  # the cause and errno code, not the temporary file's name
        cause = describe_os_error(OSError(exc.errno, exc.strerror or str(exc)))
        raise LumifoliaError(f"{path}: cannot write ({cause})") from None
    except RuntimeError as exc:  # the OpenEXR bindings report I/O failures this way
        text = str(exc)
        for code in (errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EDQUOT):
            if os.strerror(code) in text:  # the OS's words inside the library's message
                cause = describe_os_error(OSError(code, os.strerror(code)))
                raise LumifoliaError(f"{path}: cannot write OpenEXR ({cause})") from None
        raise LumifoliaError(f"{path}: cannot write OpenEXR ({text})") from None


def _write_hdr(path: Path, img: np.ndarray, half: bool) -> Path:
    img = np.asarray(img, dtype=np.float32)
    if img.ndim != 3 or img.shape[2] != 3:
        raise LumifoliaError(f"{path}: can only write RGB images (H, W, 3), got shape {img.shape}")
    if not np.isfinite(img).all():
        raise LumifoliaError(f"{path}: refusing to write NaN/Inf pixels")
    suffix = path.suffix.lower()
    if suffix == ".exr":
        import OpenEXR

        data = img
        if half:
            peak = float(img.max(initial=0.0))
            if peak > HALF_MAX or float(img.min(initial=0.0)) < -HALF_MAX:
                raise LumifoliaError(
                    f"{path}: values up to {peak:.4g} exceed float16's range (65504); write float32"
                )
            data = img.astype(np.float16)
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        with (
            atomic_path(path) as tmp,
            OpenEXR.File(header, {"RGB": np.ascontiguousarray(data)}) as f,
        ):
            f.write(str(tmp))
        return path
    if suffix == ".hdr":
        import cv2

        if float(img.min(initial=0.0)) < 0.0:
            raise LumifoliaError(f"{path}: Radiance RGBE cannot store negative values")
        with atomic_path(path) as tmp:
            ok = cv2.imwrite(str(tmp), np.ascontiguousarray(img[..., ::-1]))
            if not ok:
                raise LumifoliaError(f"{path}: OpenCV could not write the Radiance file")
        return path
    raise LumifoliaError(f"{path}: unsupported output format {suffix!r} (use .hdr or .exr)")
