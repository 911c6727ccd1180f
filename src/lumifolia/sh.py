"""Real spherical harmonics: the one place for SH maths in lumifolia.

Convention (DESIGN.md): real SH, orthonormal on the unit sphere, coefficient
index ``l*(l+1)+m``; "order n" means bands 0..n-1, i.e. n² coefficients.

The SH pole is the world up axis (+y) and the azimuth is the equirectangular
one (:mod:`lumifolia.equirect`): cos θ = y, φ = atan2(x, -z). With that
choice a latitude-longitude map separates into rows (Legendre part) and
columns (Fourier part), so projecting a 1024×512 sky costs a few matrix products.

    Y_l0  = K_l0 P_l^0(cos θ)
    Y_lm  = √2 K_lm P_l^m(cos θ) cos(m φ)        m > 0
    Y_l-m = √2 K_lm P_l^m(cos θ) sin(m φ)        m > 0
    K_lm  = sqrt((2l+1)/(4π) (l-m)!/(l+m)!)      (no Condon-Shortley phase)

Coefficient arrays put the SH index on axis -2 and colour channels on axis -1
when there are channels: shape (..., n², C); a plain (n²,) vector is fine too
for the functions that say so.
"""

from __future__ import annotations

from functools import lru_cache
from math import factorial, pi, sqrt

import numpy as np

from lumifolia import equirect as mapping


def n_coeffs(order: int) -> int:
    """Number of coefficients of an order-n expansion (n²)."""
    return order * order


def sh_index(l: int, m: int) -> int:
    """Flat index of band l, degree m (-l ≤ m ≤ l)."""
    return l * (l + 1) + m


def order_of(n: int) -> int:
    """Order of a coefficient vector of length n (n must be a square)."""
    order = int(round(sqrt(n)))
    if order * order != n:
        raise ValueError(f"{n} is not a square number of SH coefficients")
    return order


def _k(l: int, m: int) -> float:
    return sqrt((2 * l + 1) / (4 * pi) * factorial(l - m) / factorial(l + m))


def _legendre(order: int, x: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    """Associated Legendre P_l^m(x) for 0 ≤ m ≤ l < order (without Condon-Shortley phase)."""
    s = np.sqrt(np.maximum(0.0, 1.0 - x * x))
    p: dict[tuple[int, int], np.ndarray] = {}
    pmm = np.ones_like(x)
    for m in range(order):
        if m > 0:
            pmm = pmm * (2 * m - 1) * s
        p[(m, m)] = pmm
        if m + 1 < order:
            p[(m + 1, m)] = x * (2 * m + 1) * pmm
        for l in range(m + 2, order):
            p[(l, m)] = (x * (2 * l - 1) * p[(l - 1, m)] - (l + m - 1) * p[(l - 2, m)]) / (l - m)
    return p


def _angles(dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.asarray(dirs, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    cos_theta = np.clip(d[..., 1], -1.0, 1.0)
    phi = np.arctan2(d[..., 0], -d[..., 2])
    return cos_theta, phi


def eval_basis(dirs: np.ndarray, order: int) -> np.ndarray:
    """All n² basis functions at directions (..., 3) → array (..., n²), float64."""
    cos_theta, phi = _angles(dirs)
    p = _legendre(order, cos_theta)
    out = np.empty(cos_theta.shape + (order * order,), dtype=np.float64)
    for l in range(order):
        out[..., sh_index(l, 0)] = _k(l, 0) * p[(l, 0)]
        for m in range(1, l + 1):
            c = sqrt(2.0) * _k(l, m) * p[(l, m)]
            out[..., sh_index(l, m)] = c * np.cos(m * phi)
            out[..., sh_index(l, -m)] = c * np.sin(m * phi)
    return out


def evaluate(coeffs: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Value of the expansion at directions.

    coeffs (n², C) or (n²,), dirs (N, 3) → (N, C) or (N,).
    """
    coeffs = np.asarray(coeffs)
    order = order_of(coeffs.shape[0])
    return eval_basis(dirs, order) @ coeffs


def project_samples(
    dirs: np.ndarray, values: np.ndarray, weights: np.ndarray, order: int
) -> np.ndarray:
    """Σ_k w_k f_k Y(d_k): projection of a weighted sample set.

    ``values`` (N,) or (N, C); ``weights`` (N,) are quadrature weights (e.g. 4π/N for
    uniform samples, or 1/pdf / N). Returns (n²,) or (n², C).
    """
    y = eval_basis(dirs, order)
    w = np.asarray(weights, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        return y.T @ (w * v)
    return y.T @ (w[:, None] * v)


# --- equirectangular maps -------------------------------------------------------------


def _row_legendre_factors(height: int, order: int) -> np.ndarray:
    """K_lm P_l^m(cos θ_row) (with the √2 for m > 0), shape (H, n²), to pair with trig columns."""
    v = (np.arange(height) + 0.5) / height
    cos_theta = np.cos(np.pi * v)
    p = _legendre(order, cos_theta)
    out = np.empty((height, order * order))
    for l in range(order):
        out[:, sh_index(l, 0)] = _k(l, 0) * p[(l, 0)]
        for m in range(1, l + 1):
            c = sqrt(2.0) * _k(l, m) * p[(l, m)]
            out[:, sh_index(l, m)] = c
            out[:, sh_index(l, -m)] = c
    return out


def _column_trig(width: int, order: int) -> np.ndarray:
    """cos(mφ) / sin(mφ) per column for every coefficient index, shape (W, n²)."""
    u = (np.arange(width) + 0.5) / width
    phi = 2.0 * np.pi * (u - 0.5)
    out = np.empty((width, order * order))
    for l in range(order):
        out[:, sh_index(l, 0)] = 1.0
        for m in range(1, l + 1):
            out[:, sh_index(l, m)] = np.cos(m * phi)
            out[:, sh_index(l, -m)] = np.sin(m * phi)
    return out


@lru_cache(maxsize=32)
def _equirect_gram_inverse(height: int, width: int, order: int) -> np.ndarray:
    """Inverse Gram matrix of the pixel quadrature: projection is exact on band-limited maps."""
    rows = _row_legendre_factors(height, order)  # (H, n²)
    trig = _column_trig(width, order)  # (W, n²)
    omega = mapping.pixel_solid_angles(width, height)[:, 0]  # (H,)
    # G_ab = Σ_i Ω_i rows_ia rows_ib Σ_j trig_ja trig_jb
    col = trig.T @ trig  # (n², n²)
    row = (rows * omega[:, None]).T @ rows
    gram = row * col
    return np.linalg.inv(gram)


def project_equirect(image: np.ndarray, order: int, exact: bool = True) -> np.ndarray:
    """Project an equirectangular map (H, W) or (H, W, C) onto SH → (n²,) or (n², C).

    Pixels are weighted by their exact solid angle. With ``exact`` (the default) the
    quadrature is corrected by its Gram matrix, so a band-limited map round-trips to
    its coefficients exactly; for real skies the correction is tiny.
    """
    img = np.asarray(image)
    squeeze = img.ndim == 2
    if squeeze:
        img = img[..., None]
    height, width, channels = img.shape
    rows = _row_legendre_factors(height, order)
    trig = _column_trig(width, order)
    omega = mapping.pixel_solid_angles(width, height)[:, 0]
    weights = rows * omega[:, None]
    coeffs = np.zeros((order * order, channels))
    # c[a, ch] = Σ_i w[i, a] Σ_j img[i, j, ch] trig[j, a]: the row sum is one BLAS product per
    # block of rows (w_blockᵀ @ block), so only a float64 copy of a block is ever made and
    # memory does not grow with the map (an 8k sky: 12 bytes a pixel held by the caller only).
    block = max(1, (1 << 22) // max(width * channels, 1))
    for r0 in range(0, height, block):
        part = np.asarray(img[r0 : r0 + block], dtype=np.float64)
        y = weights[r0 : r0 + block].T @ part.reshape(part.shape[0], width * channels)
        coeffs += np.einsum("ajc,ja->ac", y.reshape(-1, width, channels), trig)
    if exact:
        coeffs = _equirect_gram_inverse(height, width, order) @ coeffs
    return coeffs[:, 0] if squeeze else coeffs


def reconstruct_equirect(
    coeffs: np.ndarray, width: int, height: int, dtype: type = np.float32
) -> np.ndarray:
    """Evaluate an expansion on every pixel centre → (H, W) or (H, W, C), float32 by default.

    ``dtype=np.float64`` keeps full precision (exact round trips in tests).
    """
    c = np.asarray(coeffs, dtype=np.float64)
    squeeze = c.ndim == 1
    if squeeze:
        c = c[:, None]
    order = order_of(c.shape[0])
    rows = _row_legendre_factors(height, order)  # (H, n²)
    trig = _column_trig(width, order)  # (W, n²)
    out = np.stack([(rows * c[:, k]) @ trig.T for k in range(c.shape[1])], axis=-1)
    out = out.astype(dtype, copy=False)
    return out[..., 0] if squeeze else out


# --- rotation ---------------------------------------------------------------------------


@lru_cache(maxsize=16)
def _rotation_fit(order: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """Fixed well-spread directions and, per band, the pseudo-inverse of the basis there."""
    k = max(2 * order * order, 8)
    i = np.arange(k) + 0.5
    z = 1.0 - 2.0 * i / k
    r = np.sqrt(1.0 - z * z)
    ang = np.pi * (3.0 - np.sqrt(5.0)) * i
    dirs = np.stack([r * np.cos(ang), z, r * np.sin(ang)], axis=-1)
    y = eval_basis(dirs, order)
    pinvs = [np.linalg.pinv(y[:, l * l : (l + 1) * (l + 1)]) for l in range(order)]
    return dirs, pinvs


def rotation_blocks_fit(rotations: np.ndarray, order: int) -> list[np.ndarray]:
    """Per-band rotation matrices by fitting each band on a fixed direction set.

    Slower than :func:`rotation_blocks` (it evaluates the basis at 2n² turned directions
    per rotation) but independent of any recurrence: kept as the cross-check in the tests.
    """
    rot = np.asarray(rotations, dtype=np.float64)
    batch = rot.shape[:-2]
    rot = rot.reshape(-1, 3, 3)
    dirs, pinvs = _rotation_fit(order)
    # f evaluated at Rᵀ d for each fixed d: rows of d @ R
    turned = np.einsum("kj,nji->nki", dirs, rot)  # (N, K, 3) == (Rᵀ d_k)
    y = eval_basis(turned, order)  # (N, K, n²)
    blocks = []
    for l in range(order):
        sl = slice(l * l, (l + 1) * (l + 1))
        blocks.append(
            np.einsum("ak,nkb->nab", pinvs[l], y[:, :, sl]).reshape(batch + (2 * l + 1,) * 2)
        )
    return blocks


# Our band 1 is ∝ (x, y, -z) for m = -1, 0, 1. In the frame (x', y', z') = (-z, x, y) that is
# (y', z', x'), the ordering for which Ivanic & Ruedenberg's recurrence is written, with the
# same θ and φ as ours (so every band matches, not only band 1). The frame change is a
# reflection, but P R Pᵀ is a proper rotation, which is all the recurrence needs.
_IR_FRAME = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
_IR_ORDER = [1, 2, 0]  # m = -1, 0, 1 → y', z', x'


@lru_cache(maxsize=16)
def _ivanic_terms(l: int) -> list[tuple[int, int, float, float, float]]:
    """(m, n, u, v, w) weights of the recurrence for band l (Ivanic & Ruedenberg 1996/1998)."""
    out = []
    for m in range(-l, l + 1):
        am = abs(m)
        d = 1.0 if m == 0 else 0.0
        for n in range(-l, l + 1):
            denom = (l + n) * (l - n) if abs(n) < l else (2 * l) * (2 * l - 1)
            u = sqrt((l + m) * (l - m) / denom)
            v = 0.5 * sqrt((1 + d) * (l + am - 1) * (l + am) / denom) * (1 - 2 * d)
            w = -0.5 * sqrt(max(0, (l - am - 1) * (l - am)) / denom) * (1 - d)
            out.append((m, n, u, v, w))
    return out


def rotation_blocks(rotations: np.ndarray, order: int) -> list[np.ndarray]:
    """Per-band SH rotation matrices for 3×3 rotations (..., 3, 3).

    Returns a list over bands l of arrays (..., 2l+1, 2l+1) such that the
    coefficients of g(ω) = f(Rᵀ ω) (f turned by R) are D_l @ f_l. Band 1 is R itself
    (re-ordered); higher bands follow from the Ivanic-Ruedenberg recurrence, vectorised
    over the batch — exact to round-off for any rotation, and ~20× faster than fitting
    (:func:`rotation_blocks_fit`).
    """
    rot = np.asarray(rotations, dtype=np.float64)
    batch = rot.shape[:-2]
    rot = rot.reshape(-1, 3, 3)
    count = rot.shape[0]
    turned = _IR_FRAME @ rot @ _IR_FRAME.T
    r1 = np.ascontiguousarray(turned[:, _IR_ORDER][:, :, _IR_ORDER])
    blocks = [np.ones((count, 1, 1))]
    if order > 1:
        blocks.append(r1)
    prev = r1
    for l in range(2, order):
        cur = np.empty((count, 2 * l + 1, 2 * l + 1))

        def p(i: int, a: int, b: int, l: int = l, prev: np.ndarray = prev) -> np.ndarray:
            row = prev[:, a + l - 1]
            ri = r1[:, i + 1]
            if b == l:
                return ri[:, 2] * row[:, 2 * l - 2] - ri[:, 0] * row[:, 0]
            if b == -l:
                return ri[:, 2] * row[:, 0] + ri[:, 0] * row[:, 2 * l - 2]
            return ri[:, 1] * row[:, b + l - 1]

        for m, n, u, v, w in _ivanic_terms(l):
            acc = u * p(0, m, n) if u else np.zeros(count)
            if v:
                if m == 0:
                    acc = acc + v * (p(1, 1, n) + p(-1, -1, n))
                elif m == 1:
                    acc = acc + v * sqrt(2.0) * p(1, 0, n)
                elif m == -1:
                    acc = acc + v * sqrt(2.0) * p(-1, 0, n)
                elif m > 0:
                    acc = acc + v * (p(1, m - 1, n) - p(-1, -m + 1, n))
                else:
                    acc = acc + v * (p(1, m + 1, n) + p(-1, -m - 1, n))
            if w:
                if m > 0:
                    acc = acc + w * (p(1, m + 1, n) + p(-1, -m - 1, n))
                else:
                    acc = acc + w * (p(1, m - 1, n) - p(-1, -m + 1, n))
            cur[:, m + l, n + l] = acc
        blocks.append(cur)
        prev = cur
    return [b.reshape(batch + b.shape[1:]) for b in blocks]


def rotation_matrix(rotation: np.ndarray, order: int) -> np.ndarray:
    """Full block-diagonal (n², n²) SH rotation matrix for one 3×3 rotation."""
    blocks = rotation_blocks(np.asarray(rotation)[None], order)
    out = np.zeros((order * order, order * order))
    for l, b in enumerate(blocks):
        sl = slice(l * l, (l + 1) * (l + 1))
        out[sl, sl] = b[0]
    return out


def rotate(coeffs: np.ndarray, rotations: np.ndarray, chunk: int = 8192) -> np.ndarray:
    """Rotate coefficient vectors: coeffs (N, n², C) or (N, n²) with rotations (N, 3, 3).

    A single rotation (3, 3) with coeffs (n², ...) works too. The result holds the
    coefficients of f(Rᵀ ω). Work is chunked so 100k instances fit in memory.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    rot = np.asarray(rotations, dtype=np.float64)
    if rot.ndim == 2:
        return rotate(c[None], rot[None], chunk)[0]
    squeeze = c.ndim == 2
    if squeeze:
        c = c[..., None]
    order = order_of(c.shape[1])
    out = np.empty_like(c)
    for start in range(0, c.shape[0], chunk):
        stop = min(start + chunk, c.shape[0])
        blocks = rotation_blocks(rot[start:stop], order)
        for l, b in enumerate(blocks):
            sl = slice(l * l, (l + 1) * (l + 1))
            out[start:stop, sl] = np.einsum("nab,nbc->nac", b, c[start:stop, sl])
    return out[..., 0] if squeeze else out


# --- convolution with the clamped cosine ---------------------------------------------


def clamped_cosine_bands(order: int) -> np.ndarray:
    """Â_l: irradiance E_lm = Â_l L_lm (Ramamoorthi & Hanrahan 2001).

    Â_0 = π, Â_1 = 2π/3, Â_2 = π/4, odd l > 1 vanish.
    """
    a = np.zeros(order)
    for l in range(order):
        if l == 0:
            a[l] = pi
        elif l == 1:
            a[l] = 2.0 * pi / 3.0
        elif l % 2 == 1:
            a[l] = 0.0
        else:
            a[l] = (
                2.0
                * pi
                * (-1.0) ** (l // 2 - 1)
                / ((l + 2) * (l - 1))
                * factorial(l)
                / (2.0**l * factorial(l // 2) ** 2)
            )
    return a


def window(order: int, kind: str = "hanning", width: float | None = None) -> np.ndarray:
    """Per-band window against ringing: 'none', 'hanning' or 'lanczos' (Sloan, "Stupid SH Tricks").

    ``width`` is the band where the window reaches zero (default: ``order``).
    """
    l = np.arange(order, dtype=np.float64)
    w = float(order if width is None else width)
    if kind == "none":
        return np.ones(order)
    if kind == "hanning":
        return np.where(l < w, 0.5 * (1.0 + np.cos(np.pi * l / w)), 0.0)
    if kind == "lanczos":
        return np.sinc(l / w)
    raise ValueError(f"unknown SH window {kind!r} (none, hanning, lanczos)")


def expand_bands(per_band: np.ndarray) -> np.ndarray:
    """Repeat a per-band array (order,) to per-coefficient (n²,)."""
    return np.repeat(per_band, 2 * np.arange(len(per_band)) + 1)


def convolve_clamped_cosine(coeffs: np.ndarray, window_kind: str = "none") -> np.ndarray:
    """Radiance coefficients (n², ...) → irradiance coefficients, optionally windowed."""
    c = np.asarray(coeffs, dtype=np.float64)
    order = order_of(c.shape[0])
    f = expand_bands(clamped_cosine_bands(order) * window(order, window_kind))
    return c * f.reshape((-1,) + (1,) * (c.ndim - 1))


def irradiance(coeffs: np.ndarray, normals: np.ndarray, window_kind: str = "none") -> np.ndarray:
    """Irradiance on planes with the given normals (N, 3) from radiance coefficients (n², C)."""
    return evaluate(convolve_clamped_cosine(coeffs, window_kind), normals)


def clamped_cosine_coeffs(normals: np.ndarray, order: int) -> np.ndarray:
    """SH coefficients of max(n·ω, 0) about each normal (N, 3) → (N, n²): Â_l Y_lm(n).

    This is the transfer vector of an unoccluded plane: its dot product with radiance
    coefficients is the irradiance.
    """
    return eval_basis(normals, order) * expand_bands(clamped_cosine_bands(order))


def delta_coeffs(direction: np.ndarray, intensity: np.ndarray, order: int) -> np.ndarray:
    """Coefficients (n², C) of a directional source of irradiance ``intensity`` (C,).

    It shines from ``direction`` (ω_s). The projection of a delta is Y(ω_s) times its integral
    (the irradiance on a plane facing it).
    """
    y = eval_basis(np.asarray(direction, dtype=np.float64)[None], order)[0]
    return y[:, None] * np.asarray(intensity, dtype=np.float64)[None, :]
