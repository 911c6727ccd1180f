"""simplify(): fewer triangles per level, leaf area kept."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.errors import LumifoliaError
from lumifolia.plants import build_species, leaf_area, load_plant, simplify

from .plant_checks import assert_well_formed

AREA_TOL = 1e-3  # measured: 1.000 (exact to float precision) for every model, docs/plants.md


def _check_levels(model, levels=4):
    assert simplify(model, 0) is model
    a0 = leaf_area(model)
    tris = [model.n_triangles]
    for level in range(1, levels):
        s = simplify(model, level)
        assert_well_formed(s)
        tris.append(s.n_triangles)
        assert leaf_area(s) == pytest.approx(a0, rel=AREA_TOL)
        assert {p.material.name for p in s.parts} == {p.material.name for p in model.parts}
    assert all(b < a for a, b in zip(tris, tris[1:])), tris
    return tris


def test_broadleaf_levels(broadleaf):
    tris = _check_levels(broadleaf)
    assert tris[-1] < 0.2 * tris[0]
    # fewer, larger leaves
    lv = simplify(broadleaf, 2)
    n0 = [p for p in broadleaf.parts if p.material.kind == "leaf"][0].n_triangles
    n2 = [p for p in lv.parts if p.material.kind == "leaf"][0].n_triangles
    assert n2 < n0 / 4


@pytest.mark.parametrize("name", ["conifer", "shrub", "grass"])
def test_procedural_levels(name):
    _check_levels(build_species(name, seed=3))


def test_imported_levels(data_root):
    model = load_plant("quaternius_tree_3", data_root=data_root)
    tris = _check_levels(model)
    for level, t in enumerate(tris):
        assert t <= model.n_triangles * 0.5**level * 1.1 + 4  # leaf cards are whole
    # the bark keeps its extent (clustering, not cropping)
    s = simplify(model, 2)
    np.testing.assert_allclose(s.bounds[:, 1], model.bounds[:, 1], atol=0.4)


def test_negative_level():
    with pytest.raises(LumifoliaError):
        simplify(build_species("grass"), -1)


def test_opaque_leaf_area_of_a_half_cut_out_card():
    """A 2 m × 1 m leaf card whose texture is opaque on its left half: 1 m² survives."""
    from lumifolia.materials import Material
    from lumifolia.plants.mesh import make_part
    from lumifolia.plants.model import PlantModel

    tex = np.zeros((64, 64, 4), np.float32)
    tex[:, :32] = 1.0
    mat = Material(name="leaf", kind="leaf", color_texture=tex, alpha_mode="MASK")
    pos = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]], np.float32)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)
    part = make_part(mat, pos, np.array([[0, 1, 2], [0, 2, 3]]), None, uv)
    model = PlantModel("card", [part])
    assert leaf_area(model) == pytest.approx(2.0)
    assert leaf_area(model, opaque=True) == pytest.approx(1.0, abs=0.06)
