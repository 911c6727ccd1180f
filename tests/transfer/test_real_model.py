"""A real plant (Quaternius Birch, with its cut-out leaf texture bound by hand) against brute force.

The brute-force estimate is an independent code path: cosine-weighted random directions per
vertex, every ray tested against every triangle with Möller–Trumbore in numpy, every hit's
texel looked up, the nearest opaque one taken. No Embree, no Fibonacci set, no SH rotation.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from lumifolia import sh
from lumifolia.transfer import run_transfer

N_BRUTE = 2048
DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "plants" / "quaternius"


@pytest.fixture(scope="module")
def birch():
    from lumifolia.plants import load_plant
    from lumifolia.plants.textures import load_texture

    assert DATA.is_dir(), f"real test data missing: {DATA}"
    with warnings.catch_warnings():  # the OBJ has degenerate triangles (reported, dropped)
        warnings.simplefilter("ignore")
        m = load_plant(DATA / "OBJ" / "Birch_1.obj")
    leaves = [p for p in m.parts if p.material.kind == "leaf"]
    assert leaves, "Birch_1 should have a leaf material"
    for p in leaves:  # the MTL names no texture: bind the RGBA cut-out like a user would
        p.material.color_texture = load_texture(DATA / "Textures" / "Birch_Leaves_Green.png")
        p.material.alpha_mode = "MASK"
        p.material.alpha_cutoff = 0.5
    return m


def _brute_force(tris, uvs_t, tex_alpha, cut, origin, normal, n_rays, rng, order):
    """π·mean(V·y) over cosine-weighted directions about ``normal``, and its standard error."""
    t1 = np.array([1.0, 0, 0]) if abs(normal[0]) < 0.9 else np.array([0, 1.0, 0])
    t1 = np.cross(normal, t1)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(normal, t1)
    r1, r2 = rng.random(n_rays), rng.random(n_rays)
    rad, phi = np.sqrt(r1), 2 * np.pi * r2
    d = (
        (rad * np.cos(phi))[:, None] * t1
        + (rad * np.sin(phi))[:, None] * t2
        + np.sqrt(1 - r1)[:, None] * normal
    )
    d = d.astype(np.float32)
    origin = origin.astype(np.float32)
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    visible = np.empty(n_rays, bool)
    h, w = tex_alpha.shape
    for s in range(0, n_rays, 256):
        dd = d[s : s + 256]
        p = np.cross(dd[:, None, :], e2[None])  # (R, F, 3)
        det = np.einsum("fj,rfj->rf", e1, p)
        inv = 1.0 / np.where(np.abs(det) < 1e-12, np.inf, det)
        tv = origin - v0  # (F, 3)
        u = np.einsum("fj,rfj->rf", tv, p) * inv
        q = np.cross(tv, e1)  # (F, 3)
        v = np.einsum("rj,fj->rf", dd, q) * inv
        t = np.einsum("fj,fj->f", e2, q)[None] * inv
        hit = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (np.abs(det) >= 1e-12)
        # Alpha: a hit on a cut-out face whose texel is transparent does not count.
        ri, fi = np.nonzero(hit & cut[None])
        uv = (
            (1 - u[ri, fi] - v[ri, fi])[:, None] * uvs_t[fi, 0]
            + u[ri, fi][:, None] * uvs_t[fi, 1]
            + v[ri, fi][:, None] * uvs_t[fi, 2]
        )
        uv = uv - np.floor(uv)
        col = np.minimum((uv[:, 0] * w).astype(int), w - 1)
        row = np.minimum((uv[:, 1] * h).astype(int), h - 1)
        hit[ri[tex_alpha[row, col] < 0.5], fi[tex_alpha[row, col] < 0.5]] = False
        visible[s : s + 256] = ~hit.any(axis=1)
    y = sh.eval_basis(d.astype(np.float64), order) * visible[:, None]
    return np.pi * y.mean(axis=0), np.pi * y.std(axis=0) / np.sqrt(n_rays)


def test_transfer_matches_brute_force_on_real_birch(birch):
    order = 3
    run = run_transfer(birch, order=order, samples=2048, bounces=1, use_cache=False, progress=False)
    t = run.transfer
    assert run.alpha_recasts > 0, "the cut-out leaves must be alpha-tested"
    pos = np.concatenate([p.positions for p in birch.parts]).astype(np.float64)
    nrm = np.concatenate([p.normals for p in birch.parts]).astype(np.float64)
    uv = np.concatenate([p.uvs for p in birch.parts]).astype(np.float64)
    off = birch.vertex_offsets()
    faces = np.concatenate([p.faces + off[i] for i, p in enumerate(birch.parts)])
    cut = np.concatenate([np.full(p.n_triangles, p.material.kind == "leaf") for p in birch.parts])
    leaf_part = next(i for i, p in enumerate(birch.parts) if p.material.kind == "leaf")
    alpha = birch.parts[leaf_part].material.color_texture[..., 3]
    tris, uvs_t = pos[faces].astype(np.float32), uv[faces]  # float32: half the brute-force time
    scale = np.linalg.norm(pos.max(0) - pos.min(0))

    rng = np.random.default_rng(42)
    picks = [int(i) for i in rng.choice(off[leaf_part], 2, replace=False)]  # bark
    picks += [int(i) for i in rng.choice(np.arange(off[leaf_part], off[-1]), 2, replace=False)]
    z_scores, checked = [], 0
    for vtx in picks:
        sides = [0, 1] if vtx >= off[leaf_part] else [0]
        for s in sides:
            n = nrm[vtx] / np.linalg.norm(nrm[vtx]) * (1 if s == 0 else -1)
            ref, se = _brute_force(
                tris, uvs_t, alpha, cut, pos[vtx] + 1e-4 * scale * n, n, N_BRUTE, rng, order
            )
            got = t.shadowed[vtx, s]
            # The brute force is the noisy side (random, 2048 rays); the stratified Fibonacci
            # estimate (~1024 directions a hemisphere) is much closer to the integral, so the band
            # is 4.5 standard errors of the brute force (max |z| seen: 2.7 over 54 coefficients).
            tol = 4.5 * se + 2e-3
            assert np.all(np.abs(got - ref) <= tol), (vtx, s, got, ref, se)
            z_scores.append((got - ref) / (se + 1e-9))
            checked += 1
    assert checked == 6
    # The two estimators agree on average, not only within the tolerance band.
    assert abs(np.mean(np.concatenate(z_scores))) < 1.0
    # Real occlusion happened (the test is not only open sky): the mean DC term is below
    # the unoccluded plane's π·Y00.
    assert np.mean(t.shadowed[picks, 0, 0]) < 0.95 * np.pi * 0.5 / np.sqrt(np.pi)


def test_stochastic_and_barycentric_bounces_agree_on_real_birch(birch):
    """Picking one corner with probability β is an unbiased estimate of the interpolation."""
    kw = dict(order=3, samples=512, bounces=2, use_cache=False, progress=False)
    a = run_transfer(birch, interpolation="stochastic", **kw).transfer
    b = run_transfer(birch, interpolation="barycentric", **kw).transfer
    assert np.array_equal(a.shadowed, b.shadowed)  # same rays
    dc_a, dc_b = a.interreflected[:, :, 0], b.interreflected[:, :, 0]  # (V, 2, 3)
    assert dc_b.mean() > 0.01 * a.shadowed[:, 0, 0].mean()  # bounce light is really there
    assert abs(dc_a.mean() / dc_b.mean() - 1.0) < 0.01
    # Per vertex the stochastic choice adds noise, but small against the signal.
    rel = np.sqrt(np.mean((dc_a - dc_b) ** 2)) / np.sqrt(np.mean(dc_b**2))
    assert rel < 0.1


def test_cropped_cutouts_give_the_same_transfer_on_real_birch(birch):
    """Cropping the leaf cards to their opaque texels changes the cost, not the answer."""
    kw = dict(order=3, samples=256, bounces=1, use_cache=False, progress=False)
    plain = run_transfer(birch, alpha_crop=False, **kw)
    crop = run_transfer(birch, **kw)
    assert crop.crop["cropped_faces"] > 0
    assert crop.alpha_recasts < 0.5 * plain.alpha_recasts
    for key in ("shadowed", "interreflected"):
        a, b = getattr(plain.transfer, key), getattr(crop.transfer, key)
        rel = np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(a**2))
        assert rel < 2e-3, (key, rel)  # a few rays grazing a crop edge differ, nothing else
