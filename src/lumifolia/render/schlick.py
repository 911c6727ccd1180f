"""Schlick's two-layer reflectance in numpy: mirror of shaders/schlick.glsl (tests, tools).

    top(l, v) = F(h·v) [ G(v) G(l) Z(n·h) A(w) / (4π (n·v)(n·l)) + (1 − G(v) G(l)) / π ]
    low(l, v) = (1 − F(n·v)) (1 − F(n·l)) / π                      (times the albedo)
    F(u) = f0 + (1 − f0)(1 − u)^5      G(v) = v / (r − r v + v)
    Z(t) = r / (1 + r t² − t²)²        A(w) = sqrt(p / (p² − p² w² + w²))

Z is Schlick's zenith slope distribution (π times a GGX/Trowbridge–Reitz density with
α² = r, so ∫ Z cos θ_h dω_h = π); the (1 − GG)/π term is Schlick's stand-in for light the
microfacet shadowing removed, returned diffusely. The white top layer lets (1 − F) into
the coloured lower layer on the way in and out, which keeps the sum ≤ 1 (tested).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


def fresnel(f0: float, u: np.ndarray) -> np.ndarray:
    m = np.clip(1.0 - np.asarray(u, np.float64), 0.0, 1.0)
    return f0 + (1.0 - f0) * m**5


def g(r: float, v: np.ndarray) -> np.ndarray:
    return v / (r - r * v + v)


def z(r: float, t: np.ndarray) -> np.ndarray:
    d = 1.0 + r * t * t - t * t
    return r / (d * d)


def a(p: float, w: np.ndarray) -> np.ndarray:
    return np.sqrt(p / (p * p - p * p * w * w + w * w))


def two_layer(
    n: np.ndarray, t: np.ndarray, v: np.ndarray, l: np.ndarray, r: float, p: float, f0: float
) -> tuple[np.ndarray, np.ndarray]:
    """(top, low) BRDF factors for directions (..., 3); the BRDF is top + low · albedo."""
    n, t, v, l = (np.asarray(x, np.float64) for x in (n, t, v, l))
    nv = np.maximum(np.sum(n * v, -1), 1e-4)
    nl = np.maximum(np.sum(n * l, -1), 1e-4)
    h = v + l
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    nh = np.clip(np.sum(n * h, -1), 0.0, 1.0)
    hv = np.clip(np.sum(h * v, -1), 0.0, 1.0)
    aw = np.ones_like(nh)
    if p < 0.999:
        hp = h - n * nh[..., None]
        ln = np.linalg.norm(hp, axis=-1)
        w = np.where(ln > 1e-5, np.sum(hp * t, -1) / np.maximum(ln, 1e-12), 1.0)
        aw = a(p, w)
    rr = max(r, 1e-3)
    gg = g(rr, nv) * g(rr, nl)
    top = fresnel(f0, hv) * (gg * z(rr, nh) * aw / (4.0 * np.pi * nv * nl) + (1.0 - gg) / np.pi)
    low = (1.0 - fresnel(f0, nv)) * (1.0 - fresnel(f0, nl)) / np.pi
    return top, low


def directional_albedo(
    view_theta: float,
    r: float,
    p: float = 1.0,
    f0: float = 0.04,
    albedo: float = 1.0,
    samples: int = 256,
) -> float:
    """∫ f(l, v) cos θ_l dω_l over the hemisphere (midpoint rule in cos θ, φ): total reflectance."""
    mu = (np.arange(samples) + 0.5) / samples
    phi = 2 * np.pi * (np.arange(2 * samples) + 0.5) / (2 * samples)
    mm, pp = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1 - mm * mm)
    l = np.stack([s * np.cos(pp), s * np.sin(pp), mm], -1)
    v = np.array([np.sin(view_theta), 0.0, np.cos(view_theta)])
    n = np.array([0.0, 0.0, 1.0])
    t = np.array([1.0, 0.0, 0.0])
    top, low = two_layer(n, t, v, l, r, p, f0)
    f = top + low * albedo
    dw = (1.0 / samples) * (2 * np.pi / (2 * samples))  # d(cos θ) dφ
    return float(np.sum(f * mm) * dw)


# --- the top layer under an SH sky (the indirect term; mirrored in shaders/schlick.glsl) -------
#
# The renderer's indirect term splits the two layers like the sun term:
#   L = A_spec(n·v) · L_lobe(R) · occ + A_diff(n·v) · E/π              (white top layer)
#     + (1 − F(n·v)) (1 − F̄) · ρ · E/π                                  (coloured lower layer)
# A_spec: directional albedo of the microfacet term F G G Z / (4π cos cos); A_diff: of Schlick's
# (1 − GG)/π term (diffuse-like, so it takes the diffuse irradiance E); L_lobe(R): the sky's SH
# radiance convolved with the lobe about the mirror direction R (Funk–Hecke, the lobe's zonal
# bands ``lobe_bands``); occ: the transfer's cosine-weighted visibility (the shadowed transfer's
# DC term over the open plane's); F̄ = f0 + (1 − f0)/21, the cosine-weighted mean of F(n·l), the
# light the top layer lets into the lower one on the way in. Under a constant sky this is the
# model's directional albedo exactly (tested against quadrature and the path tracer).

LUT_SIZE = 32  # A_spec/A_diff samples in sqrt(n·v) (dense at grazing, where they change fastest)
_XI = 256  # quadrature of the GGX half-vector distribution (midpoint in its CDF)


def mean_fresnel(f0: float) -> float:
    """F̄ = 2∫ F(μ) μ dμ = f0 + (1 − f0)/21: the cosine-weighted mean of Schlick's Fresnel."""
    return f0 + (1.0 - f0) / 21.0


def _half_vectors(r: float, n_xi: int = _XI, n_phi: int = 2 * _XI):
    """Half vectors about +z, equally weighted under Z(n·h) cos θ_h / π (GGX, α² = r): the
    quadrature of ∫ f(h) Z cos θ_h dω_h / π = mean f (midpoint rule in the CDF ξ and φ)."""
    xi = (np.arange(n_xi) + 0.5) / n_xi
    phi = 2 * np.pi * (np.arange(n_phi) + 0.5) / n_phi
    t2 = max(r, 1e-3) * xi / (1.0 - xi)  # tan² θ_h (inverse CDF of Z cos θ_h)
    ct = 1.0 / np.sqrt(1.0 + t2)
    st = np.sqrt(1.0 - ct * ct)
    c, p = np.meshgrid(ct, phi, indexing="ij")
    s = np.sqrt(1.0 - c * c)
    return np.stack([s * np.cos(p), s * np.sin(p), c], -1).reshape(-1, 3), st


def top_albedo(nv, r: float, f0: float) -> np.ndarray:
    """(…, 2) (A_spec, A_diff) at n·v (…,): the top layer's directional albedo, microfacet and
    (1 − GG)/π parts (isotropic: p = 1). A_spec by importance quadrature in the half vector
    (E[F G(v) G(l) (h·v) / ((n·v)(n·h))], l = reflect(v, h); exact form of ∫ … n·l dω_l),
    A_diff by the midpoint rule over the hemisphere (a smooth integrand)."""
    rr = max(r, 1e-3)
    nv = np.clip(np.asarray(nv, np.float64), 1e-4, 1.0)
    shape = nv.shape
    nv = nv.reshape(-1, 1)
    vx = np.sqrt(1 - nv * nv)  # v = (vx, 0, nv)
    h, _ = _half_vectors(rr, _XI, _XI)
    hv = h[None, :, 0] * vx + h[None, :, 2] * nv  # (V, H)
    nl = 2.0 * hv * h[None, :, 2] - nv
    w = fresnel(f0, hv) * g(rr, nv) * g(rr, np.maximum(nl, 1e-4)) * hv / (nv * h[None, :, 2])
    spec = np.where((nl > 0) & (hv > 0), w, 0.0).mean(axis=1)
    n = 64
    mu = (np.arange(n) + 0.5) / n
    ph = 2 * np.pi * (np.arange(2 * n) + 0.5) / (2 * n)
    mm, pp = np.meshgrid(mu, ph, indexing="ij")
    s = np.sqrt(1 - mm * mm)
    lx, ly, lz = (s * np.cos(pp)).ravel(), (s * np.sin(pp)).ravel(), mm.ravel()
    hx, hy, hz = lx[None] + vx, np.broadcast_to(ly[None], (nv.shape[0], lz.size)), lz[None] + nv
    hn = np.sqrt(hx * hx + hy * hy + hz * hz)
    hdv = np.clip((hx * vx + hz * nv) / hn, 0.0, 1.0)
    gg = g(rr, nv) * g(rr, lz[None])
    fd = fresnel(f0, hdv) * (1.0 - gg) / np.pi
    diff = (fd * lz[None]).sum(axis=1) * (2 * np.pi / lz.size)
    return np.stack([spec, diff], -1).reshape(shape + (2,))


@lru_cache(maxsize=256)
def top_lut(r: float, f0: float, size: int = LUT_SIZE) -> np.ndarray:
    """(size, 2) float32 (A_spec, A_diff) at n·v = (i / (size − 1))²: the shader's u_top_lut,
    looked up linearly at sqrt(n·v)·(size − 1)."""
    x = np.arange(size) / (size - 1)
    return top_albedo(np.maximum(x * x, 1e-4), r, f0).astype(np.float32)


def top_lut_lookup(lut: np.ndarray, nv: np.ndarray) -> np.ndarray:
    """The shader's linear lookup of ``top_lut`` at n·v (…,) → (…, 2)."""
    size = lut.shape[0]
    x = np.sqrt(np.clip(np.asarray(nv, np.float64), 0.0, 1.0)) * (size - 1)
    i = np.minimum(np.floor(x).astype(int), size - 2)
    f = (x - i)[..., None]
    return lut[i] * (1.0 - f) + lut[i + 1] * f


@lru_cache(maxsize=256)
def lobe_bands(r: float, f0: float, order: int = 3) -> np.ndarray:
    """Λ_l (order,): zonal bands of the microfacet lobe about the mirror direction, normalised
    (Λ_0 = 1), from the lobe at normal view (v = n = R, where it is symmetric about R):
    Λ_l = E[P_l(l·R)] under the lobe's weights (Funk–Hecke: the convolved radiance about R is
    Σ_lm Λ_l L_lm Y_lm(R)). Elsewhere the true lobe stretches off R; this keeps its width."""
    from numpy.polynomial import legendre

    rr = max(r, 1e-3)
    h, _ = _half_vectors(rr)
    c = h[:, 2]
    cos_lr = 2.0 * c * c - 1.0  # l = reflect(n, h): l·n
    ok = cos_lr > 0
    # f(l) n·l dω_l = F G G Z (h·v) / (π n·v) dω_h, and h·v = n·h at v = n: the weight of a
    # sample of Z cos θ_h / π is F G(1) G(n·l)
    w = np.where(ok, fresnel(f0, c) * g(rr, 1.0) * g(rr, np.maximum(cos_lr, 1e-4)), 0.0)
    out = np.array(
        [np.sum(w * legendre.legval(cos_lr, [0] * k + [1])) / np.sum(w) for k in range(order)]
    )
    return out


def sh3_basis(d: np.ndarray) -> np.ndarray:
    """lumifolia.sh's order-3 basis written out (pole +y, φ = atan2(x, −z)) as the shader has it."""
    d = np.asarray(d, np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack(
        [
            np.full_like(x, 0.282095),
            0.488603 * x,
            0.488603 * y,
            -0.488603 * z,
            -1.092548 * x * z,
            1.092548 * x * y,
            0.315392 * (3 * y * y - 1),
            -1.092548 * y * z,
            0.546274 * (z * z - x * x),
        ],
        -1,
    )


def indirect(
    n: np.ndarray,
    v: np.ndarray,
    albedo: np.ndarray,
    env: np.ndarray,
    e_near: np.ndarray,
    occ: float,
    r: float,
    f0: float,
) -> np.ndarray:
    """The full model's indirect light off a leaf/bark side (mirror of the shader): ``env`` the
    (≥ 9, 3) residual-sky SH (its first 9 used), ``e_near`` the PRT irradiance on the side,
    ``occ`` its cosine-weighted visibility. Translucency (τ/π · E of the other side) is not here."""
    n = np.asarray(n, np.float64) / np.linalg.norm(n)
    v = np.asarray(v, np.float64) / np.linalg.norm(v)
    nv = max(float(n @ v), 1e-4)
    refl = 2.0 * nv * n - v
    lam = np.repeat(lobe_bands(r, f0, 3), [1, 3, 5])
    l_lobe = np.maximum((sh3_basis(refl) * lam) @ np.asarray(env, np.float64)[:9], 0.0)
    spec, diff = top_lut_lookup(top_lut(r, f0), np.array(nv))
    e = np.asarray(e_near, np.float64)
    low = (1.0 - fresnel(f0, nv)) * (1.0 - mean_fresnel(f0))
    return spec * l_lobe * occ + diff * e / np.pi + low * np.asarray(albedo) * e / np.pi
