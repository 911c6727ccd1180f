"""Reading and writing equirectangular HDR skies (Radiance .hdr and OpenEXR .exr).

Codecs are the maintained libraries: OpenCV for Radiance RGBE (OpenCV 5 wheels
have no EXR) and the OpenEXR Python bindings for .exr (which have no RGBE).
Images come back as float32 linear RGB, shape (H, W, 3), never clipped.

Validation policy (docs/sky.md):
- missing, empty, truncated, non-image files and unsupported formats raise
  :class:`~lumifolia.errors.InputFileError` naming the file and the problem;
- an equirectangular sky must be 2:1 (``W == 2 H``), else InputFileError;
- invalid pixels are *repaired* with a :class:`SkyDataWarning` that counts them
  (``strict=True`` refuses instead): negative values are set to 0 (what RGBE
  cannot store anyway; small negatives come from resampling), NaN and ±Inf are
  replaced by the mean of the valid pixels in their 3×3 neighbourhood (0 if
  there are none), so an isolated broken pixel does not punch a hole in the sky.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from lumifolia.cache import atomic_path
from lumifolia.errors import InputFileError, LumifoliaError

RGBE_MAGIC = (b"#?RADIANCE", b"#?RGBE")
EXR_MAGIC = b"\x76\x2f\x31\x01"
HALF_MAX = 65504.0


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


def _sniff(path: Path) -> str:
    """'hdr' or 'exr' from the file's magic bytes; raise for missing/empty/other files."""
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


def _read_rgbe(path: Path) -> np.ndarray:
    import cv2

    with _capture_native_stderr() as log:
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        # OpenCV only logs why (e.g. "RGBE read error"); the header was valid, so the pixel data is.
        what = "pixel data ends early or is corrupt" if log else "OpenCV could not decode it"
        raise InputFileError(path, f"truncated or corrupt Radiance RGBE data ({what})")
    img = np.asarray(img, dtype=np.float32)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=-1)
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

    The horizontal neighbourhood wraps around (equirect seam); vertically it stops at the poles.
    """
    good = ~bad
    vals = np.where(good, img, 0.0).astype(np.float64)
    pad_v = np.pad(vals, ((1, 1), (0, 0), (0, 0)))
    pad_g = np.pad(good.astype(np.float64), ((1, 1), (0, 0), (0, 0)))
    total = np.zeros_like(vals)
    count = np.zeros_like(vals)
    h = img.shape[0]
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            total += np.roll(pad_v[1 + dy : 1 + dy + h], dx, axis=1)
            count += np.roll(pad_g[1 + dy : 1 + dy + h], dx, axis=1)
    mean = np.divide(total, count, out=np.zeros_like(total), where=count > 0)
    out = img.copy()
    out[bad] = mean[bad].astype(img.dtype)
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

    Returns float32 linear RGB (H, W, 3). With ``validate`` (default) the 2:1 shape is
    required and invalid pixels are repaired with a :class:`SkyDataWarning`
    (``strict=True``: refused with InputFileError).
    """
    path = Path(path)
    kind = _sniff(path)
    img = _read_exr(path) if kind == "exr" else _read_rgbe(path)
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
    except OSError as exc:
        raise LumifoliaError(f"{path}: cannot write ({exc.strerror or exc})") from None
    except RuntimeError as exc:  # the OpenEXR bindings report I/O failures this way
        raise LumifoliaError(f"{path}: cannot write OpenEXR ({exc})") from None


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
