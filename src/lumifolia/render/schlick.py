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
