"""Spherical harmonics: analytic checks of lumifolia.sh (orthonormality ... clamped cosine)."""

from __future__ import annotations

from math import pi, sqrt

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.special import eval_legendre

from lumifolia import sh
from lumifolia.sky import mapping


def gauss_sphere(
    n_theta: int, n_phi: int, upper_only: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre in cos θ × uniform φ about +y: exact for polynomials of degree < 2 n_theta
    in cos θ and trigonometric degree < n_phi in φ. ``upper_only`` covers cos θ ∈ [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n_theta)
    if upper_only:
        x, w = 0.5 * (x + 1.0), 0.5 * w
    phi = 2.0 * pi * (np.arange(n_phi) + 0.5) / n_phi
    ct, ph = np.meshgrid(x, phi, indexing="ij")
    st = np.sqrt(1.0 - ct * ct)
    dirs = np.stack([st * np.sin(ph), ct, -st * np.cos(ph)], axis=-1).reshape(-1, 3)
    wts = (w[:, None] * np.full(n_phi, 2.0 * pi / n_phi)[None, :]).reshape(-1)
    return dirs, wts


def random_rotations(n: int, seed: int) -> np.ndarray:
    return Rotation.random(n, random_state=seed).as_matrix()


@pytest.mark.parametrize("order", [1, 2, 5, 8, 10])
def test_orthonormality_by_quadrature(order):
    dirs, wts = gauss_sphere(order + 2, 2 * order + 2)
    y = sh.eval_basis(dirs, order)
    gram = y.T @ (y * wts[:, None])
    assert np.abs(gram - np.eye(order * order)).max() < 1e-6


def test_low_bands_match_closed_forms():
    """Y00 = 1/(2√π); band 1 ∝ (x, y, z) in the y-up, azimuth-from-north convention of mapping."""
    rng = np.random.default_rng(3)
    d = rng.normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    y = sh.eval_basis(d, 2)
    c1 = sqrt(3.0 / (4.0 * pi))
    assert np.allclose(y[:, 0], 0.5 / sqrt(pi), atol=1e-12)
    assert np.allclose(y[:, sh.sh_index(1, 0)], c1 * d[:, 1], atol=1e-12)
    # m=+1 ∝ cos φ with φ = atan2(x, -z): cos φ sin θ = -z; m=-1 ∝ sin φ sin θ = x
    assert np.allclose(y[:, sh.sh_index(1, 1)], -c1 * d[:, 2], atol=1e-12)
    assert np.allclose(y[:, sh.sh_index(1, -1)], c1 * d[:, 0], atol=1e-12)


@pytest.mark.parametrize("order", [1, 3, 8])
def test_addition_theorem(order):
    """Σ_m Y_lm(a) Y_lm(b) = (2l+1)/(4π) P_l(a·b) — checks every band's normalisation and phase."""
    rng = np.random.default_rng(order)
    a = rng.normal(size=(20, 3))
    b = rng.normal(size=(20, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    ya, yb = sh.eval_basis(a, order), sh.eval_basis(b, order)
    cos = np.sum(a * b, axis=1)
    for l in range(order):
        sl = slice(l * l, (l + 1) * (l + 1))
        lhs = np.sum(ya[:, sl] * yb[:, sl], axis=1)
        rhs = (2 * l + 1) / (4 * pi) * eval_legendre(l, cos)
        assert np.abs(lhs - rhs).max() < 1e-10


@pytest.mark.parametrize("order", [1, 4, 8])
def test_band_limited_round_trip_is_exact(order):
    rng = np.random.default_rng(10 + order)
    c = rng.normal(size=(order * order, 3))
    img = sh.reconstruct_equirect(c, 64, 32, dtype=np.float64)
    back = sh.project_equirect(img, order)
    assert np.abs(back - c).max() < 1e-10
    # single channel and the default float32 output (limited by float32 rounding only)
    img1 = sh.reconstruct_equirect(c[:, 0], 64, 32)
    assert img1.dtype == np.float32 and img1.shape == (32, 64)
    assert np.abs(sh.project_equirect(img1, order) - c[:, 0]).max() < 1e-5


def test_plain_quadrature_is_close_on_fine_maps():
    """Without the Gram correction the exact-solid-angle quadrature is already accurate."""
    c = np.random.default_rng(1).normal(size=(25,))
    img = sh.reconstruct_equirect(c, 512, 256, dtype=np.float64)
    assert np.abs(sh.project_equirect(img, 5, exact=False) - c).max() < 1e-3


def test_equirect_projection_matches_sample_projection():
    """project_equirect and project_samples agree when given the same pixels and solid angles."""
    rng = np.random.default_rng(5)
    img = rng.random((16, 32, 3))
    dirs = mapping.pixel_directions(32, 16).reshape(-1, 3)
    om = np.broadcast_to(mapping.pixel_solid_angles(32, 16), (16, 32)).reshape(-1)
    a = sh.project_equirect(img, 4, exact=False)
    b = sh.project_samples(dirs, img.reshape(-1, 3), om, 4)
    assert np.abs(a - b).max() < 1e-12


def test_white_furnace():
    """Constant radiance 1 → L00 = 2√π, all others 0; irradiance π on every plane."""
    img = np.ones((64, 128, 3), dtype=np.float32)
    c = sh.project_equirect(img, 6)
    assert np.allclose(c[0], 2.0 * sqrt(pi), atol=1e-10)
    assert np.abs(c[1:]).max() < 1e-10


@pytest.mark.parametrize("radiance", [1.0, 0.37, 2500.0])
def test_constant_radiance_gives_pi_l_irradiance(radiance):
    c = sh.project_equirect(np.full((32, 64, 3), radiance), 5)
    rng = np.random.default_rng(7)
    normals = rng.normal(size=(200, 3))
    e = sh.irradiance(c, normals)
    assert np.allclose(e, pi * radiance, rtol=1e-9)
    e_w = sh.irradiance(c, normals, window_kind="hanning")  # windows leave band 0 alone
    assert np.allclose(e_w, pi * radiance, rtol=1e-9)


@pytest.mark.parametrize("order", range(1, 9))
def test_rotation_equals_projection_of_rotated_function(order):
    rng = np.random.default_rng(100 + order)
    c = rng.normal(size=(order * order, 2))
    dirs, wts = gauss_sphere(order + 2, 2 * order + 2)
    for r in random_rotations(3, seed=order):
        turned = sh.rotate(c, r)
        # g(ω) = f(Rᵀ ω); with row vectors Rᵀω is ω @ R
        g = sh.evaluate(c, dirs @ r)
        projected = sh.project_samples(dirs, g, wts, order)
        assert np.abs(turned - projected).max() < 1e-5


def test_rotation_moves_a_lobe_where_the_rotation_says():
    """A clamped-cosine lobe about +y, rotated by R, is the lobe about R·y."""
    order = 6
    up = np.array([0.0, 1.0, 0.0])
    lobe = sh.clamped_cosine_coeffs(up[None], order)[0]
    for r in random_rotations(4, seed=42):
        assert (
            np.abs(sh.rotate(lobe, r) - sh.clamped_cosine_coeffs((r @ up)[None], order)[0]).max()
            < 1e-9
        )


def test_rotation_composition_and_norm():
    order = 8
    rng = np.random.default_rng(9)
    c = rng.normal(size=(order * order, 3))
    a, b = random_rotations(2, seed=11)
    two_steps = sh.rotate(sh.rotate(c, a), b)
    assert np.abs(two_steps - sh.rotate(c, b @ a)).max() < 1e-9
    turned = sh.rotate(c, a)
    for l in range(order):
        sl = slice(l * l, (l + 1) * (l + 1))
        assert np.allclose(
            np.linalg.norm(turned[sl], axis=0), np.linalg.norm(c[sl], axis=0), rtol=1e-9
        )
    # identity and inverse
    assert np.abs(sh.rotate(c, np.eye(3)) - c).max() < 1e-10
    assert np.abs(sh.rotate(sh.rotate(c, a), a.T) - c).max() < 1e-9
    m = sh.rotation_matrix(a, order)
    assert np.abs(m @ m.T - np.eye(order * order)).max() < 1e-9


@pytest.mark.parametrize("order", [2, 5, 9])
def test_recurrence_matches_fitted_rotation(order):
    """Ivanic-Ruedenberg blocks (fast path) equal the blocks fitted on a direction set."""
    rots = random_rotations(40, seed=order + 7)
    fast = sh.rotation_blocks(rots, order)
    fitted = sh.rotation_blocks_fit(rots, order)
    assert max(np.abs(a - b).max() for a, b in zip(fast, fitted)) < 1e-10
    # batch shape is kept: (2, 20, 3, 3) → (2, 20, 2l+1, 2l+1)
    shaped = sh.rotation_blocks(rots.reshape(2, 20, 3, 3), order)
    assert shaped[-1].shape == (2, 20, 2 * order - 1, 2 * order - 1)
    assert np.array_equal(shaped[-1].reshape(40, 2 * order - 1, -1), fast[-1])


def test_batched_rotation_matches_one_by_one():
    order, n = 5, 300
    rng = np.random.default_rng(12)
    c = rng.normal(size=(n, order * order, 3))
    rots = random_rotations(n, seed=13)
    batched = sh.rotate(c, rots, chunk=64)  # several chunks, last one partial
    for i in range(0, n, 37):
        assert np.abs(batched[i] - sh.rotation_matrix(rots[i], order) @ c[i]).max() < 1e-9
    # without a channel axis too
    flat = sh.rotate(c[:, :, 1], rots, chunk=64)
    assert np.abs(flat - batched[:, :, 1]).max() < 1e-12


def test_clamped_cosine_bands_closed_form():
    a = sh.clamped_cosine_bands(9)
    assert np.allclose(a[:3], [pi, 2 * pi / 3, pi / 4])
    assert np.allclose(a[[3, 5, 7]], 0.0)
    assert np.isclose(a[4], -pi / 24)  # Ramamoorthi & Hanrahan 2001
    assert np.isclose(a[6], pi / 64)


@pytest.mark.parametrize("order", [3, 6, 9])
def test_clamped_cosine_coeffs_match_numerical_projection(order):
    """Â_l Y_lm(n) against max(n·ω, 0) projected with a quadrature aligned to n (exact: the
    integrand is a polynomial on the hemisphere that n sees)."""
    rng = np.random.default_rng(order)
    local_dirs, wts = gauss_sphere(order + 2, 2 * order + 2, upper_only=True)
    for r in random_rotations(3, seed=order + 50):
        n = r @ np.array([0.0, 1.0, 0.0])
        dirs = local_dirs @ r.T  # R ω_local: the hemisphere about n
        values = dirs @ n  # max(n·ω, 0) > 0 on this hemisphere, 0 elsewhere
        numeric = sh.project_samples(dirs, values, wts, order)
        analytic = sh.clamped_cosine_coeffs(n[None], order)[0]
        assert np.abs(numeric - analytic).max() < 1e-9
    del rng


def test_delta_and_cosine_give_legendre_series_of_the_clamped_cosine():
    """clamped_cosine_coeffs(n) · delta_coeffs(s, E) = E Σ_l Â_l (2l+1)/(4π) P_l(n·s),
    which tends to E max(n·s, 0)."""
    order = 9
    rng = np.random.default_rng(4)
    s = rng.normal(size=3)
    s /= np.linalg.norm(s)
    e = np.array([2.0, 1.0, 0.5])
    normals = rng.normal(size=(40, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    lhs = sh.clamped_cosine_coeffs(normals, order) @ sh.delta_coeffs(s, e, order)
    cos = normals @ s
    a = sh.clamped_cosine_bands(order)
    series = sum(a[l] * (2 * l + 1) / (4 * pi) * eval_legendre(l, cos) for l in range(order))
    assert np.abs(lhs - series[:, None] * e).max() < 1e-10
    # and the truncated series is a good approximation of max(cos, 0) at order 9
    assert np.abs(series - np.maximum(cos, 0)).max() < 0.03
    # irradiance() of a delta's coefficients is the same number
    assert np.abs(sh.irradiance(sh.delta_coeffs(s, e, order), normals) - lhs).max() < 1e-10


def test_windows():
    assert np.allclose(sh.window(5, "none"), 1.0)
    han = sh.window(6, "hanning")
    assert han[0] == 1.0 and np.all(np.diff(han) < 0) and np.all(han > 0)
    assert sh.window(6, "hanning", width=3)[3:].max() == 0.0
    lan = sh.window(6, "lanczos")
    assert lan[0] == 1.0 and np.all(np.diff(lan) < 0)
    with pytest.raises(ValueError, match="unknown SH window"):
        sh.window(4, "gauss")
    assert np.array_equal(sh.expand_bands(np.array([1.0, 2.0, 3.0])), [1, 2, 2, 2, 3, 3, 3, 3, 3])


def test_window_reduces_ringing_of_a_step():
    """A hemisphere (step at the equator) at order 8 rings below 0; Hanning damps the overshoot."""
    h, w = 64, 128
    img = np.zeros((h, w))
    img[: h // 2] = 1.0
    order = 8
    c = sh.project_equirect(img, order)
    plain = sh.reconstruct_equirect(c, w, h, dtype=np.float64)
    han = sh.reconstruct_equirect(
        c * sh.expand_bands(sh.window(order, "hanning")), w, h, dtype=np.float64
    )
    assert plain.min() < -0.05  # Gibbs undershoot exists
    assert han.min() > plain.min() / 3  # and is cut by more than 3× (measured 3.9×)
    assert np.isclose(han.mean(), plain.mean(), rtol=1e-3)  # band 0 (the mean) untouched
    cw = sh.convolve_clamped_cosine(c, window_kind="hanning")
    assert np.allclose(cw[0], c[0] * pi)


def test_order_helpers():
    assert sh.n_coeffs(5) == 25 and sh.order_of(25) == 5 and sh.sh_index(2, -1) == 5
    with pytest.raises(ValueError):
        sh.order_of(24)
