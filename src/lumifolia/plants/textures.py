"""Texture files (sRGB → linear float32) and procedural bark, leaf, needle and grass textures.

All procedural textures are seeded and deterministic, at most 512 × 512, in
linear Rec.709 RGB(A) float32, stored top row first (row 0 = v = 0, glTF UVs).
Noise is white noise filtered in the Fourier domain, so it tiles exactly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    c = np.asarray(c, np.float32)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(c: np.ndarray) -> np.ndarray:
    c = np.clip(np.asarray(c, np.float32), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055).astype(np.float32)


def decode_texture(
    source: str | Path | bytes, name: str | Path, *, srgb: bool = True, max_size: int = 1024
) -> np.ndarray:
    """Decode a PNG/JPG (a file path, or the image's bytes, e.g. embedded in a glTF) as float32
    (H, W, 3|4); colour channels sRGB → linear, alpha kept linear. ``name`` names the image in
    errors.

    Images larger than ``max_size`` on a side are shrunk (Lanczos, on the 8-bit data) to keep
    GPU memory and PRT look-ups modest.
    """
    import io

    from PIL import Image

    from lumifolia.limits import check_limit

    # PIL's own bomb check would refuse in open() with its message and cap; ours (below, from
    # the same header) names the limit and how to raise it, so PIL's is off while opening
    old_cap = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = None
    try:
        im = Image.open(io.BytesIO(source) if isinstance(source, bytes) else source)
    except Exception as exc:  # PIL raises many types (OSError, SyntaxError, ...) for bad data
        raise InputFileError(name, f"cannot read image ({exc})") from None
    finally:
        Image.MAX_IMAGE_PIXELS = old_cap
    with im:
        # the header's size, before a single pixel is decoded (issue 16: bounded memory)
        check_limit(
            "texture_pixels", im.size[0] * im.size[1], f"{name} ({im.size[0]}×{im.size[1]})"
        )
        try:
            im.load()
            has_alpha = im.mode in ("RGBA", "LA", "PA") or "transparency" in im.info
            im = im.convert("RGBA" if has_alpha else "RGB")
            if max(im.size) > max_size:
                s = max_size / max(im.size)
                im = im.resize(
                    (max(1, round(im.size[0] * s)), max(1, round(im.size[1] * s))), Image.LANCZOS
                )
            a = np.asarray(im, np.float32) / 255.0
        except Exception as exc:  # PIL raises many types for corrupt data
            raise InputFileError(name, f"cannot read image ({exc})") from None
    out = a.copy()
    if srgb:
        out[..., :3] = srgb_to_linear(a[..., :3])
    return out


def load_texture(path: str | Path, *, srgb: bool = True, max_size: int = 1024) -> np.ndarray:
    """Read a PNG/JPG file as float32 (H, W, 3|4): see :func:`decode_texture`."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "texture file not found")
    return decode_texture(path, path, srgb=srgb, max_size=max_size)


def save_texture_png(path: str | Path, tex: np.ndarray) -> None:
    """Write a linear float texture as an sRGB PNG (alpha kept linear), atomically."""
    from PIL import Image

    from lumifolia.cache import atomic_path

    with atomic_path(path) as tmp:
        Image.fromarray(to_srgb8(tex)).save(tmp, format="PNG")


def to_srgb8(tex: np.ndarray) -> np.ndarray:
    """Linear float (H, W, 3|4) → uint8 sRGB (alpha linear)."""
    t = np.asarray(tex, np.float32)
    out = np.empty(t.shape, np.uint8)
    out[..., :3] = np.round(linear_to_srgb(t[..., :3]) * 255.0)
    if t.shape[-1] == 4:
        out[..., 3] = np.round(np.clip(t[..., 3], 0, 1) * 255.0)
    return out


# --- noise -------------------------------------------------------------------------------


def fourier_noise(
    shape: tuple[int, int],
    rng: np.random.Generator,
    *,
    beta: float = 2.0,
    stretch: tuple[float, float] = (1.0, 1.0),
    fmin: float = 1.0,
) -> np.ndarray:
    """Tileable fractal noise, zero mean, unit std. ``stretch`` = (row, col) frequency scales:
    a large row stretch gives streaks running down the image (furrows along v)."""
    h, w = shape
    white = rng.standard_normal(shape)
    fy = np.fft.fftfreq(h)[:, None] * h * stretch[0]
    fx = np.fft.rfftfreq(w)[None, :] * w * stretch[1]
    f = np.sqrt(fx**2 + fy**2)
    amp = np.where(f >= fmin, 1.0 / np.maximum(f, 1e-9) ** (beta / 2.0), 0.0)
    n = np.fft.irfft2(np.fft.rfft2(white) * amp, s=shape)
    n -= n.mean()
    sd = n.std()
    return n / sd if sd > 0 else n


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


# --- bark --------------------------------------------------------------------------------


def bark_texture(
    seed: int = 0,
    size: tuple[int, int] = (512, 256),
    color: tuple[float, float, float] = (0.16, 0.12, 0.085),
    furrow_color: tuple[float, float, float] = (0.045, 0.035, 0.028),
) -> np.ndarray:
    """(H, W, 3) linear bark: vertical plates separated by dark furrows, lichen-grey flecks.

    v (rows) runs along the stem, u (columns) around it; the texture tiles in both.
    """
    rng = np.random.default_rng(seed)
    h, w = size
    streak = fourier_noise(size, rng, beta=2.2, stretch=(4.0, 0.7), fmin=2.0)
    ridge = 1.0 - np.abs(np.tanh(streak))  # high in the plates' middle, low in furrows
    plates = _smoothstep(0.25, 0.75, ridge)
    detail = fourier_noise(size, rng, beta=1.2, fmin=4.0)
    flecks = _smoothstep(1.6, 2.4, fourier_noise(size, rng, beta=2.0, fmin=6.0))
    c = np.asarray(color, np.float32)
    fc = np.asarray(furrow_color, np.float32)
    col = fc + (c - fc) * plates[..., None]
    col = col * (1.0 + 0.18 * detail[..., None])
    lichen = np.array([0.30, 0.31, 0.26], np.float32)
    col = col * (1 - 0.5 * flecks[..., None]) + lichen * 0.5 * flecks[..., None]
    return np.clip(col, 0.0, 1.0).astype(np.float32)


# --- leaves ------------------------------------------------------------------------------

LEAF_GREENS = [
    (0.055, 0.13, 0.030),
    (0.070, 0.15, 0.028),
    (0.048, 0.11, 0.034),
    (0.085, 0.14, 0.030),
]


def _leaf_cell(
    n: int, rng: np.random.Generator, green: tuple[float, float, float], aspect: float = 0.42
) -> np.ndarray:
    """One leaf in an n×n cell: tip at the top (v small), petiole at the bottom centre.

    Outline: half-width w(t) = aspect · sin(π t^0.75)^0.8 (t = 0 base, 1 tip; ovate with a
    pointed tip) in alpha with a one-texel soft edge; midrib and pinnate veins lighter,
    low-frequency colour variation, yellowish margin.
    """
    y, x = np.mgrid[0:n, 0:n].astype(np.float64) + 0.5
    s = (x / n - 0.5) * 2.0  # -1..1 across
    t = 1.0 - y / n  # 0 at the bottom (base), 1 at the top (tip)
    blade_t = np.clip((t - 0.1) / 0.88, 0.0, 1.0)  # petiole takes the bottom 10 %
    half = aspect * np.sin(np.pi * blade_t**0.75) ** 0.8
    inside_blade = (t > 0.1) & (t < 0.98)
    dist = np.where(inside_blade, half - np.abs(s), -1.0)  # > 0 inside the outline
    petiole = (t <= 0.12) & (t > 0.0) & (np.abs(s) < 0.025)
    px = 2.0 / n
    alpha = np.clip(dist / px + 0.5, 0.0, 1.0)
    alpha = np.maximum(alpha, petiole.astype(np.float64))
    g = np.asarray(green, np.float64)
    var = fourier_noise((n, n), rng, beta=2.5, fmin=1.0)
    col = g[None, None, :] * (1.0 + 0.12 * var[..., None])
    # Pinnate veins: lines of constant (t - 0.55 |s|) leaving the midrib towards the tip.
    q = (t - 0.55 * np.abs(s)) * 9.0
    vein = _smoothstep(0.42, 0.49, np.abs(np.mod(q, 1.0) - 0.5)) * (np.abs(s) < half * 0.9)
    mid = _smoothstep(0.03, 0.012, np.abs(s)) * (t > 0.05)
    vein_col = g * np.array([1.6, 1.45, 1.5])
    vmix = np.clip(np.maximum(vein * 0.55, mid), 0.0, 1.0)[..., None]
    col = col * (1 - vmix) + vein_col[None, None, :] * vmix
    margin = _smoothstep(3.0 * px, 0.0, dist) * (dist > 0)
    mg = 0.3 * margin[..., None]
    col = col * (1 - mg) + np.array([0.12, 0.12, 0.03]) * mg
    stalk = np.array([0.09, 0.10, 0.035])
    col = np.where(petiole[..., None] & (dist[..., None] <= 0), stalk, col)
    return np.concatenate([np.clip(col, 0, 1), alpha[..., None]], axis=2).astype(np.float32)


def leaf_atlas(seed: int = 0, size: int = 512, greens=None, aspect: float = 0.42) -> np.ndarray:
    """(size, size, 4) atlas of 2 × 2 leaves with different greens (colour variation between
    leaves: each leaf quad picks a cell). Cell k covers u ∈ [k%2, k%2+1]/2, v ∈ [k//2, k//2+1]/2."""
    rng = np.random.default_rng(seed)
    greens = greens or LEAF_GREENS
    c = size // 2
    out = np.zeros((size, size, 4), np.float32)
    for k in range(4):
        r0, c0 = (k // 2) * c, (k % 2) * c
        out[r0 : r0 + c, c0 : c0 + c] = _leaf_cell(c, rng, greens[k % len(greens)], aspect)
    return out


def atlas_cell_uv(cell: np.ndarray) -> np.ndarray:
    """Top-left UV (u0, v0) of each atlas cell index (2 × 2 atlas)."""
    cell = np.asarray(cell)
    return np.stack([(cell % 2) * 0.5, (cell // 2) * 0.5], axis=-1).astype(np.float32)


def needle_texture(
    seed: int = 0, size: int = 256, green: tuple[float, float, float] = (0.030, 0.070, 0.030)
) -> np.ndarray:
    """(size, size, 4) spray of needles on a twig running up the middle (tip at the top)."""
    rng = np.random.default_rng(seed)
    n = size
    y, x = np.mgrid[0:n, 0:n].astype(np.float64) + 0.5
    s = (x / n - 0.5) * 2.0
    t = 1.0 - y / n
    alpha = np.zeros((n, n))
    col = np.zeros((n, n, 3))
    g = np.asarray(green)
    twig = (np.abs(s) < 0.03) & (t < 0.97)
    for _ in range(70):
        t0 = rng.uniform(0.02, 0.92)
        side = rng.choice([-1.0, 1.0])
        ang = np.radians(rng.uniform(35, 60))
        length = rng.uniform(0.45, 0.7) * (1.0 - 0.5 * t0)
        dx, dy = np.sin(ang) * side, np.cos(ang)
        # distance from the segment from (0, t0) to (dx*L, t0 + dy*L) in (s, t) space
        px, py = s, t - t0
        proj = np.clip((px * dx + py * dy) / length, 0.0, 1.0)
        d = np.hypot(px - proj * dx * length, py - proj * dy * length)
        width = 0.018 * (1.0 - 0.7 * proj)
        a = np.clip((width - d) / (2.0 / n) + 0.5, 0, 1)
        shade = rng.uniform(0.8, 1.25)
        newc = g * shade * (0.8 + 0.4 * proj)[..., None]
        col = np.where((a > alpha)[..., None], newc, col)
        alpha = np.maximum(alpha, a)
    col = np.where(twig[..., None], np.array([0.07, 0.05, 0.03]), col)
    alpha = np.maximum(alpha, twig.astype(np.float64))
    return np.concatenate([np.clip(col, 0, 1), alpha[..., None]], axis=2).astype(np.float32)


def grass_texture(
    seed: int = 0,
    size: tuple[int, int] = (256, 64),
    base: tuple[float, float, float] = (0.045, 0.09, 0.02),
    tip: tuple[float, float, float] = (0.13, 0.16, 0.04),
) -> np.ndarray:
    """(H, W, 4) grass blade colour: tip at the top, base at the bottom, longitudinal veins.

    The blade outline is in the geometry (tapered strips); alpha only rounds the tip."""
    rng = np.random.default_rng(seed)
    h, w = size
    y, x = np.mgrid[0:h, 0:w].astype(np.float64) + 0.5
    t = 1.0 - y / h
    s = (x / w - 0.5) * 2.0
    b, tp = np.asarray(base), np.asarray(tip)
    col = b + (tp - b) * (t**1.5)[..., None]
    veins = 0.5 + 0.5 * np.cos(s * np.pi * 7.0)
    noise = fourier_noise(size, rng, beta=1.5, stretch=(0.2, 1.0), fmin=1.0)
    col = col * (0.9 + 0.15 * veins[..., None] + 0.06 * noise[..., None])
    alpha = np.clip((1.0 - np.abs(s) - np.clip((t - 0.9) / 0.1, 0, 1)) * 8.0, 0, 1)
    return np.concatenate([np.clip(col, 0, 1), alpha[..., None]], axis=2).astype(np.float32)
