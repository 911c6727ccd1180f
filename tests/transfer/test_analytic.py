"""Analytic PRT cases: open plane, closed box, closed sphere, leaf transmission, alpha."""

from __future__ import annotations

import numpy as np
import pytest
from meshes import bark, box, leaf, model, quad

from lumifolia import sh
from lumifolia.transfer import run_transfer
from lumifolia.transfer.bounce import apply_bounces
from lumifolia.transfer.compute import bounce_operator


def _run(m, **kw):
    kw.setdefault("progress", False)
    kw.setdefault("use_cache", False)
    return run_transfer(m, **kw).transfer


def view_factor_square(half: float, h: float) -> float:
    """Differential area facing a parallel square (side 2·half) centred at distance h below it."""
    a = half / h
    s = np.sqrt(1.0 + a * a)
    corner = (2.0 * a / s * np.arctan(a / s)) / (2.0 * np.pi)
    return 4.0 * corner


@pytest.mark.parametrize("order", [3, 5, 6])
def test_unoccluded_plane_is_clamped_cosine(order):
    # A lone leaf: side 0 sees the hemisphere around +y, side 1 the one around -y.
    m = model([quad((0.0, 0.0, 0.0), 1.0, "+y", leaf()), quad((5.0, 0.0, 0.0), 0.5, "+x", bark())])
    t = _run(m, order=order, samples=16384, bounces=2)
    up = sh.clamped_cosine_coeffs(np.array([[0.0, 1.0, 0.0]]), order)[0]
    down = sh.clamped_cosine_coeffs(np.array([[0.0, -1.0, 0.0]]), order)[0]
    east = sh.clamped_cosine_coeffs(np.array([[1.0, 0.0, 0.0]]), order)[0]
    np.testing.assert_allclose(t.shadowed[:4, 0], np.broadcast_to(up, (4, order**2)), atol=1e-3)
    np.testing.assert_allclose(t.shadowed[:4, 1], np.broadcast_to(down, (4, order**2)), atol=1e-3)
    np.testing.assert_allclose(t.shadowed[4:, 0], np.broadcast_to(east, (4, order**2)), atol=1e-3)
    # Bark stores zeros for its back side; nothing to bounce off in an open scene... except the
    # two parts see each other? They are 5 m apart and edge-on/at right angles: tiny but not zero.
    assert np.all(t.shadowed[4:, 1] == 0.0)
    assert t.shadowed.dtype == np.float32 and t.interreflected.shape == (8, 2, order**2, 3)
    # The DC term of a plane under a white furnace: E = π, so T_00 = π / Y_00 ... ∫cos·Y00 = π·Y00.
    assert t.shadowed[0, 0, 0] == pytest.approx(np.pi * 0.5 / np.sqrt(np.pi), abs=1e-3)


@pytest.mark.parametrize("robust", [False, True])
def test_closed_box_has_zero_sky_transfer(robust):
    mat = bark(0.8)
    probe = quad((0.1, -0.2, 0.05), 0.2, "+z", leaf())
    m = model(box(1.0, mat, grid=4) + [probe])
    t = _run(m, order=4, samples=512, bounces=1, robust=robust)
    assert np.all(t.shadowed == 0.0), "no ray may leave a closed box (corners and edges included)"
    assert np.all(t.interreflected == 0.0), "no sky light inside → nothing to bounce"


def _inward_sphere(material, subdivisions=3):
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    from meshes import part

    faces = s.faces[:, ::-1]  # wind inward
    return part(s.vertices, faces, -s.vertex_normals, material)


@pytest.mark.parametrize("interpolation", ["stochastic", "barycentric"])
def test_closed_sphere_bounces_follow_geometric_series(interpolation):
    """Inside a closed surface every ray hits it. If the light leaving the surface is uniform
    (transfer c everywhere), each vertex gathers ∫_H a/π · c · cosθ dω = a·c: bounce k of a
    uniform start is a^k·c, and N bounces sum to c·(a + a² + … + a^N)."""
    a = 0.7
    mat = bark(a)
    m = model([_inward_sphere(mat)])
    w, mesh = bounce_operator(m, samples=1024, seed=3, interpolation=interpolation)
    nv = mesh.n_vertices
    c = np.linspace(1.0, 2.0, 9).astype(np.float32)  # any vector: linear in c
    first = np.zeros((nv, 2, 9), np.float32)
    first[:, 0] = c
    albedo = np.tile(mat.mean_albedo, (nv, 1))
    out = apply_bounces(w, first, albedo, np.zeros((nv, 3)), bounces=4, threads=2)
    for k, tb in enumerate(out, start=1):
        expect = (a**k) * c
        np.testing.assert_allclose(tb[:, 0, :, 1], np.broadcast_to(expect, (nv, 9)), rtol=2e-3)
        assert np.all(tb[:, 1] == 0.0)  # bark back sides stay dark
    total = sum(out)[:, 0, :, 0]
    np.testing.assert_allclose(total.mean(axis=0), c * sum(a**k for k in range(1, 5)), rtol=2e-3)


@pytest.mark.parametrize("rho,tau", [(0.0, 0.5), (0.3, 0.0), (0.2, 0.4)])
def test_leaf_lit_from_behind_sends_its_transmission(rho, tau):
    """A tiny receiver 1 m above a square leaf (half-size 1) faces it. Its first bounce is
    F · (ρ T_top + τ T_bottom) of the leaf: reflection of light from above plus diffuse
    transmission of light from below (F the view factor). With ρ = 0 only transmission remains."""
    lf = leaf(albedo=rho, transmittance=tau)
    recv = quad((0.0, 1.0, 0.0), 0.005, "-y", bark(0.5))
    m = model([quad((0.0, 0.0, 0.0), 1.0, "+y", lf), recv])
    t = _run(m, order=4, samples=16384, bounces=1)
    f = view_factor_square(1.0, 1.0)
    top, bottom = t.shadowed[:4, 0].mean(axis=0), t.shadowed[:4, 1].mean(axis=0)
    expect = f * (
        lf.mean_albedo[None, :] * top[:, None] + lf.transmittance[None, :] * bottom[:, None]
    )
    got = t.interreflected[4:, 0]  # the receiver's side facing the leaf
    for v in range(4):
        np.testing.assert_allclose(got[v], expect, atol=4e-3 * max(rho + tau, 1e-3))
    if rho == 0.0:
        # Light from above reaches the receiver only through the leaf's reflection: none.
        top_only = np.zeros_like(expect)
        top_only += f * lf.transmittance[None, :] * bottom[:, None]
        np.testing.assert_allclose(got.mean(axis=0), top_only, atol=3e-3)


def _alpha_texture(alpha: np.ndarray) -> np.ndarray:
    tex = np.ones(alpha.shape + (4,), np.float32) * 0.5
    tex[..., 3] = alpha
    return tex


def _occluded_receiver(texture):
    recv = quad((0.0, 0.0, 0.0), 0.5, "+y", bark(0.5), grid=2)  # vertex 4 is the centre
    parts = [recv]
    if texture is not None:
        parts.append(quad((0.0, 0.5, 0.0), 0.5, "+y", leaf(texture=texture)))
    return model(parts)


def test_alpha_cutouts_pass_light():
    open_ = _run(_occluded_receiver(None), order=4, samples=4096, bounces=0)
    clear = _run(
        _occluded_receiver(_alpha_texture(np.zeros((8, 8), np.float32))),
        order=4,
        samples=4096,
        bounces=0,
    )
    solid = _run(
        _occluded_receiver(_alpha_texture(np.ones((8, 8), np.float32))),
        order=4,
        samples=4096,
        bounces=0,
    )
    half = np.ones((16, 16), np.float32)
    half[:, :8] = 0.0  # u < 0.5 cut out
    halfcut = _run(_occluded_receiver(_alpha_texture(half)), order=4, samples=4096, bounces=0)
    # A fully transparent occluder changes nothing (same rays, they pass on and escape).
    np.testing.assert_allclose(clear.shadowed[:9], open_.shadowed[:9], atol=1e-6)
    y00 = 0.5 / np.sqrt(np.pi)
    f_full = view_factor_square(0.5, 0.5)
    dc = lambda t: t.shadowed[4, 0, 0]  # noqa: E731 — centre vertex, DC coefficient
    assert dc(open_) == pytest.approx(np.pi * y00, abs=2e-3)
    assert dc(solid) == pytest.approx(np.pi * y00 * (1.0 - f_full), abs=3e-3)
    # Half cut out: the centre sees half the occluder (by symmetry, either half).
    assert dc(halfcut) == pytest.approx(np.pi * y00 * (1.0 - f_full / 2.0), abs=3e-3)
