"""`plant info`: opaque_fraction (UV triangles rasterised over the alpha map), kind_reason."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lumifolia.cli import main
from lumifolia.plants.coverage import opaque_fraction

N = 64
ALPHA = np.zeros((N, N), np.float32)
ALPHA[:, : N // 2] = 1.0  # opaque where u < 0.5


def _frac(uv_tris):
    uv = np.asarray(uv_tris, np.float64).reshape(-1, 2)
    faces = np.arange(len(uv)).reshape(-1, 3)
    return opaque_fraction([uv], [faces], ALPHA, 0.5)


def test_opaque_fraction_analytic_cases():
    # the triangle (0,0) (1,0) (0,1): the part with u ≥ 0.5 is a corner of area 1/8 of 1/2
    assert _frac([[0, 0], [1, 0], [0, 1]]) == pytest.approx(0.75, abs=1.5 / N)

    # two quads of equal UV area, one opaque one clear → 1/2; the clear one half as big → 2/3
    def quad(u0, v0, u1, v1):
        return [[u0, v0], [u1, v0], [u1, v1], [u0, v0], [u1, v1], [u0, v1]]

    assert _frac(quad(0, 0, 0.5, 1) + quad(0.5, 0, 1, 1)) == pytest.approx(0.5, abs=1e-12)
    assert _frac(quad(0, 0, 0.5, 1) + quad(0.5, 0, 1, 0.5)) == pytest.approx(2 / 3, abs=1e-12)
    # overlapping UVs count once per triangle; REPEAT: shifted by whole tiles, the same
    assert _frac(quad(0, 0, 1, 1) * 3) == pytest.approx(0.5, abs=1e-12)
    assert _frac(np.array(quad(0, 0, 1, 1)) + [3, -2]) == pytest.approx(0.5, abs=1e-12)
    # triangles smaller than a texel: their centroid's texel, weighted by area
    tiny = np.array([[0, 0], [0.2, 0], [0, 0.2]]) / N
    tris = np.concatenate([tiny + [0.1, 0.5], tiny + [0.7, 0.5], tiny * 2 + [0.7, 0.2]])
    assert _frac(tris) == pytest.approx(1 / 6, abs=1e-9)
    # no alpha map (opaque material): everything passes
    assert opaque_fraction([np.zeros((3, 2))], [np.array([[0, 1, 2]])], None, 0.5) == 1.0


def test_plant_info_reports_fraction_and_reason(tmp_path, capsys, data_root):
    assert (
        main(["plant", "info", "quaternius_tree_3", "--json", "--data-root", str(data_root)]) == 0
    )
    d = json.loads(capsys.readouterr().out)
    by = {m["name"]: m for m in d["materials"]}
    leaf = by["Tree_Leaves"]
    assert leaf["kind_reason"] == "the species file sets kind = 'leaf'"
    assert by["Bark"]["opaque_fraction"] == 1.0
    # the leaf cards' UV area is 59 % opaque (measured); the same order as the sampled
    # opaque share of the leaf area, which weights triangles by world area instead
    assert 0.5 < leaf["opaque_fraction"] < 0.7
    assert leaf["opaque_fraction"] == pytest.approx(
        d["leaf_area_opaque_m2"] / d["leaf_area_m2"], abs=0.1
    )
    assert main(["plant", "info", "grass", "--json"]) == 0
    g = json.loads(capsys.readouterr().out)["materials"][0]
    assert g["kind_reason"] == "built-in procedural species"
