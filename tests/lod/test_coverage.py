"""Level 1's leaf cards scaled to level 0's coverage (lod.coverage), on a real model."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.lod.coverage import covered_fraction, match_coverage
from lumifolia.lod.impostor import bounding_sphere
from lumifolia.plants import load_plant, simplify


@pytest.fixture(scope="module")
def tree3():
    return load_plant("quaternius_tree_3")


def test_covered_fraction_of_an_opaque_disc_is_its_area_share():
    # A disc of radius 1 facing +y (two triangles fans, opaque) seen straight from above
    # through the square of its bounding sphere: π r² / (2r)² = π/4 of the rays hit it.
    from lumifolia.materials import Material
    from lumifolia.plants.mesh import make_part
    from lumifolia.plants.model import PlantModel

    n = 256
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pos = np.concatenate([[[0, 0, 0]], np.stack([np.cos(a), np.zeros(n), np.sin(a)], 1)])
    faces = np.stack([np.zeros(n), 1 + (np.arange(n) + 1) % n, 1 + np.arange(n)], 1)
    part = make_part(Material("m", "bark"), pos.astype(np.float32), faces.astype(np.int32))
    disc = PlantModel("disc", [part])
    from lumifolia.lod import coverage as cov

    d = cov.view_directions(cov.VIEWS)
    assert (d[:, 1] >= cov.MIN_ELEVATION - 1e-9).all() and len(d) == cov.VIEWS
    frac = covered_fraction(disc, np.zeros(3), 1.0, views=1, rays=200)
    # one view: the disc seen at that view's tilt θ covers π/4·|cos θ| of the square
    w = cov.view_directions(1)[0]
    assert frac == pytest.approx(np.pi / 4 * abs(w[1]), rel=0.01)


def test_level1_covers_what_level0_covers(tree3, tmp_path):
    # Quaternius Tree_3: plants.simplify keeps the leaf area with half the cards, which then
    # overlap less: 1.15 of level 0's covered fraction (1.17 of its pixels in lod check on
    # the Birch). Scaled, within 1 % of level 0, with a scale below 1.
    level1 = simplify(tree3, 1)
    c, r = bounding_sphere(tree3)
    before = covered_fraction(level1, c, r) / covered_fraction(tree3, c, r)
    assert before > 1.08, before
    matched, rep = match_coverage(tree3, level1, cache_dir=tmp_path)
    after = covered_fraction(matched, c, r) / covered_fraction(tree3, c, r)
    assert abs(after - 1) < 0.01, (before, after, rep)
    assert 0.7 < rep["scale"] < 0.97
    # the leaf area shrinks by the scale squared, the rest is untouched
    leaf = [i for i, p in enumerate(level1.parts) if p.material.kind == "leaf"]
    for i, (p, q) in enumerate(zip(level1.parts, matched.parts, strict=True)):
        if i in leaf:
            from lumifolia.plants.geometry import triangle_areas

            ratio = (
                triangle_areas(q.positions, q.faces).sum()
                / triangle_areas(p.positions, p.faces).sum()
            )
            assert ratio == pytest.approx(rep["scale"] ** 2, rel=1e-4)
        else:
            assert q is p
    # cached: the second call reads the scale back
    again, rep2 = match_coverage(tree3, level1, cache_dir=tmp_path)
    assert rep2["cached"] and rep2["scale"] == pytest.approx(rep["scale"])
    np.testing.assert_allclose(again.parts[leaf[0]].positions, matched.parts[leaf[0]].positions)
