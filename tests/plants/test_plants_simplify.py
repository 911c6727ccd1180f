"""simplify(): fewer triangles per level, leaf area kept."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.errors import LumifoliaError
from lumifolia.plants import build_species, leaf_area, load_plant, simplify
from lumifolia.plants.simplify import texture_space_error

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


# --- quadric decimation keeps UV seams ------------------------------------------------------


def _seamed_tube(sides=24, rings=30, radius=0.2, length=3.0):
    """A bent bark tube whose UVs wrap once around (u = 0 and u = 1 are one seam, split)."""
    from lumifolia.materials import Material
    from lumifolia.plants.mesh import make_part

    s, r = np.meshgrid(np.arange(sides + 1), np.arange(rings + 1))
    ang = 2 * np.pi * s / sides
    t = r / rings
    bend = 0.6 * t**2
    pos = np.stack([radius * np.cos(ang) + bend, t * length, radius * np.sin(ang)], -1)
    uv = np.stack([s / sides, t], -1)
    i = (r[:-1, :-1] * (sides + 1) + s[:-1, :-1]).ravel()
    j = i + sides + 1
    faces = np.concatenate([np.stack([i, j, i + 1], 1), np.stack([i + 1, j, j + 1], 1)])
    return make_part(
        Material("bark", kind="bark"), pos.reshape(-1, 3), faces, None, uv.reshape(-1, 2)
    )


def _cluster_only(p, frac, monkeypatch):
    import sys

    mod = sys.modules["lumifolia.plants.simplify"]
    monkeypatch.setattr(mod, "quadric_decimate", lambda *a: None)
    out = mod.cluster_decimate(p, frac)
    monkeypatch.undo()
    return out


@pytest.mark.parametrize("source", ["tube", "quaternius_tree_3", "quaternius_birch_1"])
def test_quadric_bark_keeps_uv_seams_and_hits_targets(source, data_root, monkeypatch):
    """fast-simplification on bark: the triangle count meets 0.5^level (within 10 % below), and
    the texture stays where it was: median texture-space error < 1 % of the part's size and
    < 3 % of samples smeared off the texture, where vertex clustering (the old way, UVs averaged
    across seams) smears 8–28 % (measured, docs/plants.md)."""
    import sys

    quadric_decimate = sys.modules["lumifolia.plants.simplify"].quadric_decimate
    if source == "tube":
        part = _seamed_tube()
    else:
        part = [
            q for q in load_plant(source, data_root=data_root).parts if q.material.kind == "bark"
        ][0]
    ext = float(np.ptp(part.positions, axis=0).max())
    for level in (1, 2, 3):
        target = int(part.n_triangles * 0.5**level)
        q = quadric_decimate(part, 0.5**level)
        assert 0.9 * target <= q.n_triangles <= target
        e = texture_space_error(part, q) / ext
        assert np.median(e) < 0.01 and np.mean(~np.isfinite(e)) < 0.03, (level, np.median(e))
        if source != "tube":
            c = texture_space_error(part, _cluster_only(part, 0.5**level, monkeypatch)) / ext
            assert np.mean(~np.isfinite(c)) > 3 * max(np.mean(~np.isfinite(e)), 0.01)
    # the seam is still a seam: vertices at the same place with u = 0 and u = 1 both remain
    if source == "tube":
        q = quadric_decimate(part, 0.25)
        on_seam = np.abs(q.positions[:, 2]) < 1e-4  # the plane where the seam lies (sin = 0)
        front = on_seam & (q.positions[:, 0] - 0.6 * (q.positions[:, 1] / 3) ** 2 > 0)
        assert {0.0, 1.0} <= set(np.round(q.uvs[front, 0], 3))
