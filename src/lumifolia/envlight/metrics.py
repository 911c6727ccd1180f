"""Error measures between SH environments: relative irradiance on a few normals, SH relative L2.

Irradiance is what a diffuse plant mostly responds to, so the primary measure is the
relative error of the irradiance (luminance) on six axis normals (±x, ±y, ±z). The
denominator is floored at 5 % of the brightest of the six, so a nearly black direction
(the underside in a dark stand) does not turn a tiny absolute error into a huge relative one.
"""

from __future__ import annotations

import numpy as np

from lumifolia import sh

LUMA = np.array([0.2126, 0.7152, 0.0722])
AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float64)
FLOOR = 0.05


def irradiance_matrix(order: int, normals: np.ndarray = AXES) -> np.ndarray:
    """(M, n²) matrix: irradiance on each normal = M @ L (clamped cosine transfer)."""
    return sh.clamped_cosine_coeffs(normals, order)


def irradiance_features(env: np.ndarray, normals: np.ndarray = AXES) -> np.ndarray:
    """Luminance irradiance on the normals for environments (N, n², 3) → (N, M) float64."""
    order = sh.order_of(env.shape[1])
    m = irradiance_matrix(order, normals)
    return np.einsum("ma,nac,c->nm", m, env.astype(np.float64), LUMA, optimize=True)


def irradiance_rel_error(approx_feat: np.ndarray, exact_feat: np.ndarray) -> np.ndarray:
    """Per instance mean over normals of |E' − E| / max(E, 5 % of max E), (N,)."""
    if len(exact_feat) == 0:
        return np.zeros(0)
    denom = np.maximum(exact_feat, FLOOR * np.maximum(exact_feat.max(axis=1, keepdims=True), 1e-12))
    return (np.abs(approx_feat - exact_feat) / denom).mean(axis=1)


def grouped_rel_error(approx_feat: np.ndarray, exact_feat: np.ndarray, groups: int = 1):
    """:func:`irradiance_rel_error` per group of columns (features of ``groups`` lightings side
    by side, each with its own floor), the largest over the groups, (N,). One group: the
    same as :func:`irradiance_rel_error`."""
    if groups == 1 or len(exact_feat) == 0:
        return irradiance_rel_error(approx_feat, exact_feat)
    n = len(exact_feat)
    e = exact_feat.reshape(n, groups, -1)
    a = approx_feat.reshape(n, groups, -1)
    denom = np.maximum(e, FLOOR * np.maximum(e.max(axis=2, keepdims=True), 1e-12))
    return (np.abs(a - e) / denom).mean(axis=2).max(axis=1)


def sh_rel_error(approx: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """Per instance ‖L' − L‖ / ‖L‖ over all coefficients and channels, (N,)."""
    a = approx.reshape(len(approx), int(np.prod(approx.shape[1:]))).astype(np.float64)
    e = exact.reshape(len(exact), int(np.prod(exact.shape[1:]))).astype(np.float64)
    return np.linalg.norm(a - e, axis=1) / np.maximum(np.linalg.norm(e, axis=1), 1e-12)
