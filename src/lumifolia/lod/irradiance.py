"""Per-instance SH irradiance as a quadratic form the shaders evaluate cheaply.

Irradiance from an order-3 radiance expansion, E(n) = Σ Â_l L_lm Y_lm(n), is a
quadratic polynomial on the sphere (Ramamoorthi & Hanrahan 2001). We write it as

    E(n) = q · [x², y², z², xy, xz, yz, x, y, z, 1]      (per colour channel)

and find the linear map SH → q once, by least squares on well-spread directions with
:mod:`lumifolia.sh`'s own basis, so the GLSL side needs no SH convention at all
(no risk of a sign or axis mismatch). Bands ≥ 3 carry < 1 % of irradiance and are
dropped (Â_3 = 0, |Â_4| ≈ 0.13 vs Â_0 = π).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from lumifolia import sh

N_QUAD = 10


def _monomials(d: np.ndarray) -> np.ndarray:
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    return np.stack([x * x, y * y, z * z, x * y, x * z, y * z, x, y, z, np.ones_like(x)], axis=1)


@lru_cache(maxsize=1)
def _sh_to_quad() -> np.ndarray:
    """(9, 10) matrix M with q = (Â ⊙ L) @ M for order-3 coefficients L (9, C)."""
    rng = np.random.default_rng(12345)
    d = rng.normal(size=(2000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    y = sh.eval_basis(d, 3)  # (S, 9)
    mono = _monomials(d)  # (S, 10)
    m, *_ = np.linalg.lstsq(mono, y, rcond=None)  # mono @ m ≈ y  → (10, 9)
    return m.T  # y_k(n) = mono(n) · m[:, k]


def quad_irradiance(radiance_sh: np.ndarray) -> np.ndarray:
    """Radiance SH (N, n², 3) or (n², 3), any order ≥ 1 → irradiance form (…, 10, 3) float32."""
    L = np.asarray(radiance_sh, np.float64)
    single = L.ndim == 2
    if single:
        L = L[None]
    n2 = L.shape[1]
    order = min(sh.order_of(n2), 3)
    L3 = np.zeros((L.shape[0], 9, L.shape[2]))
    L3[:, : order * order] = L[:, : order * order]
    a = sh.expand_bands(sh.clamped_cosine_bands(3))  # (9,)
    q = np.einsum("k,nkc,kj->njc", a, L3, _sh_to_quad())
    q = q.astype(np.float32)
    return q[0] if single else q


def eval_quad(q: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Evaluate a quadratic form (10, C) at unit normals (N, 3) → (N, C) (reference for tests)."""
    return _monomials(np.asarray(normals, np.float64)) @ np.asarray(q, np.float64)
