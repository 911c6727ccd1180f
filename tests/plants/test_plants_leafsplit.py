"""Leaves found by geometry (issue 15 item 2): one material holding tube branches and flat
leaf quads without UVs, as scanned and L-system exports write them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lumifolia.cli import main
from lumifolia.errors import LumifoliaError
from lumifolia.plants import PlantWarning, load_plant

from .plant_checks import assert_well_formed

N_LEAVES, LEAF_W, LEAF_L = 40, 0.06, 0.1


def _tube(lines, v0, vt0, base, axis, length, radius, sides=12, rings=6):
    """A capless tube with UVs (u around, v along), appended as OBJ lines."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    a = np.cross(axis, [0, 0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(axis, a)
    for r in range(rings + 1):
        for s in range(sides + 1):
            ang = 2 * np.pi * s / sides
            p = (
                np.asarray(base)
                + axis * length * r / rings
                + radius * (np.cos(ang) * a + np.sin(ang) * b)
            )
            lines.append(f"v {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}")
            lines.append(f"vt {s / sides:.6f} {r / rings:.6f}")
    faces = []
    for r in range(rings):
        for s in range(sides):
            i = v0 + r * (sides + 1) + s + 1
            j = i + sides + 1
            t, u = vt0 + (i - v0), vt0 + (j - v0)
            faces.append(f"f {i}/{t} {i + 1}/{t + 1} {j + 1}/{u + 1} {j}/{u}")
    n = (rings + 1) * (sides + 1)
    return faces, v0 + n, vt0 + n


def mixed_obj(path, kd="0.640000 0.640000 0.640000"):
    rng = np.random.default_rng(4)
    lines = ["mtllib mixed.mtl", "o Tree"]
    faces_all = []
    v0 = vt0 = 0
    for base, axis, length, radius in [
        ((0, 0, 0), (0, 1, 0), 4.0, 0.15),
        ((0, 2.5, 0), (1, 1, 0), 1.5, 0.04),
        ((0, 3.0, 0), (-1, 1, 0.3), 1.5, 0.04),
    ]:
        f, v0, vt0 = _tube(lines, v0, vt0, base, axis, length, radius)
        faces_all += f
    for _ in range(N_LEAVES):  # flat quads, no UVs, scattered in the crown
        c = rng.uniform([-1.2, 3.0, -1.0], [1.2, 4.5, 1.0])
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        u = np.cross(n, [0, 1, 0])
        u /= np.linalg.norm(u)
        w = np.cross(n, u)
        for du, dw in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = c + u * du * LEAF_W / 2 + w * dw * LEAF_L / 2
            lines.append(f"v {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}")
        faces_all.append(f"f {v0 + 1} {v0 + 2} {v0 + 3} {v0 + 4}")
        v0 += 4
    (path.parent / "mixed.mtl").write_text(f"newmtl Material.001\nKd {kd}\nd 1.0\n")
    path.write_text("\n".join(lines + ["usemtl Material.001", "s off"] + faces_all) + "\n")
    return path


N_BARK = 3 * 6 * 12 * 2


def test_mixed_part_is_split_into_leaves_and_bark(tmp_path, capsys):
    p = mixed_obj(tmp_path / "mixed.obj")
    with pytest.warns(PlantWarning, match="lack texture coordinates"):
        m = load_plant(p, recenter=False)
    assert_well_formed(m)
    kinds = {q.material.kind: q for q in m.parts}
    bark, leaf = kinds["bark"], kinds["leaf"]
    assert bark.n_triangles == N_BARK and leaf.n_triangles == 2 * N_LEAVES
    lm, bm = leaf.material, bark.material
    assert lm.name == "Material.001_leaves" and bm.name == "Material.001"
    # the leaf material: two-sided, translucent, a plain leaf green; bark: opaque, no transmission
    assert lm.double_sided and lm.translucency > 0.3 and lm.base_color[1] > 1.5 * lm.base_color[0]
    assert (lm.mean_albedo + lm.transmittance <= 0.95 + 1e-6).all()  # energy conserved
    assert bm.translucency == 0 and bm.alpha_mode == "OPAQUE"
    assert bm.schlick.roughness == 0.6 and lm.schlick.roughness == 0.15  # kind guesses
    # planar UVs on each leaf's own plane: every leaf spans [0, 1] along its long side
    uv = leaf.uvs[leaf.faces].reshape(N_LEAVES, 6, 2)
    np.testing.assert_allclose(np.ptp(uv[:, :, 1], axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(np.ptp(uv[:, :, 0], axis=1), LEAF_W / LEAF_L, atol=1e-3)
    # the bark keeps its file UVs
    assert bark.uvs.min() >= 0 and bark.uvs.max() <= 1 and np.ptp(bark.uvs[:, 0]) == 1
    assert main(["plant", "info", str(p), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    split = d["leaf_split"][0]
    assert split["components"] == 3 + N_LEAVES and split["leaf_components"] == N_LEAVES
    assert split["leaf_triangles"] == 2 * N_LEAVES and split["bark_triangles"] == N_BARK
    reasons = {x["name"]: x["kind_reason"] for x in d["materials"]}
    assert reasons["Material.001_leaves"].startswith("leaf split by geometry")


def test_leaf_split_none_and_thresholds_in_the_species_file(tmp_path):
    mixed_obj(tmp_path / "mixed.obj")
    t = tmp_path / "s.toml"
    t.write_text('model = "mixed.obj"\nleaf_split = "none"\n')
    with pytest.warns(PlantWarning):
        m = load_plant(t)
    assert [q.material.kind for q in m.parts] == ["other"]
    # a leaf size threshold below the leaves' 0.1 m: nothing is small enough to be a leaf
    t.write_text('model = "mixed.obj"\n[leaf_split]\nmax_leaf_size = 0.01\n')
    with pytest.warns(PlantWarning):
        m = load_plant(t)
    assert [q.material.kind for q in m.parts] == ["other"]
    assert "not split" in m.meta["leaf_split"][0]["reason"]
    # a species-file kind wins: no split
    t.write_text('model = "mixed.obj"\n[materials."Material.001"]\nkind = "bark"\n')
    with pytest.warns(PlantWarning):
        m = load_plant(t)
    assert [q.material.kind for q in m.parts] == ["bark"]
    for bad in (
        'leaf_split = "maybe"\n',
        "[leaf_split]\nflat_ratio = 3\n",
        "[leaf_split]\nsize = 1\n",
    ):
        t.write_text('model = "mixed.obj"\n' + bad)
        with pytest.raises(LumifoliaError, match="leaf_split"):
            load_plant(t)


def test_real_models_are_not_split(data_root):
    """Materials named by the file (Quaternius Birch_1 without its species file) or bound by a
    species file keep their parts: the split is for parts the materials don't explain."""
    m = load_plant(data_root / "plants/quaternius/OBJ/Birch_1.obj")
    assert sorted(q.material.kind for q in m.parts) == ["bark", "leaf"]
    assert "leaf_split" not in m.meta
