"""Writing frames: PNG (tone-mapped 8-bit sRGB, Pillow) and EXR (linear HDR), atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.cache import atomic_path
from lumifolia.errors import LumifoliaError
from lumifolia.render.tonemap import to_uint8, tonemap


def write_exr(path: str | Path, hdr: np.ndarray) -> None:
    """Linear float32 RGB EXR (lumifolia.sky's writer: atomic, refuses NaN/Inf)."""
    from lumifolia.sky import write_hdr

    write_hdr(path, np.ascontiguousarray(np.asarray(hdr, np.float32)[..., :3]))


def save_image(
    path: str | Path,
    hdr: np.ndarray,
    exposure: float | None = None,
    ev: float | None = None,
    key: float = 0.18,
    display: str | None = None,
) -> Path:
    """Write ``hdr`` (H, W, 3) linear radiance: .png → tone-mapped sRGB (auto exposure unless
    ``exposure``/``ev``; ``display`` picks the display transform, default the renderer's),
    .exr → the linear values themselves. Returns the path."""
    path = Path(path)
    img = np.asarray(hdr, np.float32)
    if img.ndim != 3 or img.shape[2] < 3:
        raise LumifoliaError(f"{path}: image must be (H, W, 3), got shape {img.shape}")
    suffix = path.suffix.lower()
    if suffix == ".png":
        from PIL import Image

        ldr = to_uint8(tonemap(img[..., :3], exposure=exposure, ev=ev, key=key, display=display))
        with atomic_path(path, suffix=".png") as tmp:
            Image.fromarray(ldr, "RGB").save(tmp, format="PNG")
    elif suffix == ".exr":
        write_exr(path, img)
    else:
        raise LumifoliaError(f"{path}: output must end in .png or .exr")
    return path


def read_exr(path: str | Path) -> np.ndarray:
    """(H, W, 3) float32 from an RGB EXR (used by tests and tools)."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        ch = f.channels()
        if "RGB" in ch:
            return np.asarray(ch["RGB"].pixels, np.float32)
        return np.stack([np.asarray(ch[c].pixels, np.float32) for c in "RGB"], axis=-1)
