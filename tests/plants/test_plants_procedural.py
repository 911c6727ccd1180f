"""Procedural species: budgets, determinism, shape facts, textures."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lumifolia.errors import LumifoliaError
from lumifolia.plants import build_species, leaf_area, list_species, load_plant

from .plant_checks import assert_well_formed


def _part(model, kind):
    return [p for p in model.parts if p.material.kind == kind][0]


def test_broadleaf_budget_and_form(broadleaf):
    assert 100_000 <= broadleaf.n_triangles <= 300_000
    assert_well_formed(broadleaf)
    b = broadleaf.bounds
    height = b[1, 1] - b[0, 1]
    assert 11.0 < height < 16.0  # default height 12 m (+ leaves and upward bending)
    assert abs(b[0, 1]) < 0.05  # trunk base at the origin
    bark, leaves = _part(broadleaf, "bark"), _part(broadleaf, "leaf")
    foot = bark.positions[bark.positions[:, 1] < 0.1]
    assert np.abs(foot[:, [0, 2]].mean(axis=0)).max() < 0.05
    # a crown, not a column: width is a large fraction of the height, and no leaves low down
    width = (b[1] - b[0])[[0, 2]].min()
    assert width > 0.4 * height
    assert leaves.positions[:, 1].min() > 0.2 * height
    # leaves are on twigs: every leaf quad's base (first two corners) is close to bark
    quads = leaves.positions.reshape(-1, 4, 3)
    base = quads[:, :2].mean(axis=1)
    tri = bark.positions[bark.faces].astype(np.float64)
    bary = np.array([(i, j, 4 - i - j) for i in range(5) for j in range(5 - i)]) / 4.0
    surface = np.einsum("bk,fkc->fbc", bary, tri).reshape(-1, 3)  # points on the bark
    d, _ = cKDTree(surface).query(base)
    assert np.quantile(d, 0.99) < 0.1
    # leaf material: cut-out, two-sided, translucent; bark opaque one-sided
    lm, bm = leaves.material, bark.material
    assert lm.alpha_mode == "MASK" and lm.double_sided and lm.translucency > 0
    assert bm.alpha_mode == "OPAQUE" and not bm.double_sided and bm.translucency == 0
    assert broadleaf.meta["leaf_area_m2"] == pytest.approx(leaf_area(broadleaf), rel=1e-5)


def test_bark_faces_point_outwards(broadleaf):
    """Counter-clockwise winding seen from outside (single-sided bark is culled correctly)."""
    bark = _part(broadleaf, "bark")
    p = bark.positions.astype(np.float64)
    f = bark.faces
    fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    vn = bark.normals[f].mean(axis=1)
    ok = np.linalg.norm(fn, axis=1) > 1e-12
    assert (np.einsum("ij,ij->i", fn[ok], vn[ok]) > 0).mean() > 0.99


@pytest.mark.parametrize(
    "name,lo,hi", [("conifer", 10_000, 100_000), ("shrub", 4_000, 60_000), ("grass", 1_500, 2_500)]
)
def test_other_species(name, lo, hi):
    m = build_species(name, seed=1)
    assert lo <= m.n_triangles <= hi
    assert_well_formed(m)
    assert abs(m.bounds[0, 1]) < 0.05
    assert any(p.material.kind == "leaf" for p in m.parts)


def test_same_seed_same_plant_different_seed_different():
    a = build_species("shrub", seed=5)
    b = build_species("shrub", seed=5)
    c = build_species("shrub", seed=6)
    for pa, pb in zip(a.parts, b.parts):
        for key in ("positions", "normals", "tangents", "uvs", "faces"):
            np.testing.assert_array_equal(getattr(pa, key), getattr(pb, key))
    assert a.n_triangles != c.n_triangles or not np.array_equal(
        a.parts[0].positions, c.parts[0].positions
    )


def test_parameters_height_and_leaf_density():
    small = build_species("shrub", seed=2, height=0.8)
    big = build_species("shrub", seed=2, height=1.6)
    h = lambda m: m.bounds[1, 1] - m.bounds[0, 1]  # noqa: E731
    assert h(big) / h(small) == pytest.approx(2.0, rel=0.15)
    sparse = build_species("shrub", seed=2, leaf_density=0.5)
    dense = build_species("shrub", seed=2, leaf_density=2.0)
    n = lambda m: _part(m, "leaf").n_triangles  # noqa: E731
    assert n(dense) / n(sparse) == pytest.approx(4.0, rel=0.2)


def test_procedural_textures():
    m = build_species("grass")
    for p in build_species("shrub").parts + m.parts:
        mat = p.material
        assert mat.color_texture.dtype == np.float32
        assert max(mat.color_texture.shape[:2]) <= 512
        assert mat.normal_texture.shape[:2] == mat.color_texture.shape[:2]
        np.testing.assert_allclose(np.linalg.norm(mat.normal_texture, axis=-1), 1, atol=1e-5)
        assert 0 <= mat.color_texture.min() and mat.color_texture.max() <= 1
    leaf = _part(build_species("shrub"), "leaf").material
    alpha = leaf.color_texture[..., 3]
    cut = (alpha < 0.5).mean()
    assert 0.3 < cut < 0.8  # a leaf outline, not a square
    albedo = leaf.mean_albedo
    assert albedo[1] > albedo[0] > albedo[2] * 0.5 and albedo[1] < 0.3  # green, plausible
    bark = _part(build_species("shrub"), "bark").material
    assert np.std(bark.color_texture.mean(axis=2)) > 0.01  # structured, not flat
    assert (np.abs(bark.normal_texture[..., :2]) > 0.05).mean() > 0.2  # relief


def test_list_and_names():
    rows = list_species()
    assert [r["name"] for r in rows] == ["broadleaf", "conifer", "shrub", "grass"]
    for r in rows:
        assert set(r) == {"name", "kind", "triangles"} and r["triangles"] > 0
    assert (
        load_plant("grass").n_triangles == [r for r in rows if r["name"] == "grass"][0]["triangles"]
    )
    with pytest.raises(LumifoliaError, match="unknown species"):
        build_species("baobab")
    with pytest.raises(LumifoliaError, match="bad parameters"):
        build_species("grass", wings=3)
