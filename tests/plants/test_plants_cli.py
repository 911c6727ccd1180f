"""`lumifolia plant info|export|list`."""

from __future__ import annotations

import json

import pygltflib
import pytest

from lumifolia.cli import main


def _json(capsys, *args):
    assert main(list(map(str, args))) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1  # one JSON object / list, nothing else on stdout
    return json.loads(out)


def test_plant_list_json(capsys):
    rows = _json(capsys, "plant", "list", "--json")
    assert isinstance(rows, list)
    assert {r["name"] for r in rows} == {"broadleaf", "conifer", "shrub", "grass"}
    assert all(set(r) == {"name", "kind", "triangles"} for r in rows)


def test_plant_info_json(capsys, data_root):
    d = _json(capsys, "plant", "info", "quaternius_pine_1", "--data-root", data_root, "--json")
    assert d["triangles"] == 664 and d["vertices"] > 0
    mats = {m["name"]: m for m in d["materials"]}
    assert mats["Pine_Leaves"]["kind"] == "leaf" and mats["Pine_Leaves"]["triangles"] == 516
    assert mats["Pine_Leaves"]["alpha_mode"] == "MASK" and mats["Pine_Leaves"]["double_sided"]
    assert mats["Bark"]["textures"][0].endswith("Tree_Bark.jpg")
    lo, hi = d["bounds"]
    assert lo[1] == pytest.approx(0.0, abs=1e-6) and hi[1] == pytest.approx(7.58, abs=0.01)


def test_plant_info_text_and_lod(capsys):
    assert main(["plant", "info", "grass", "--lod", "1"]) == 0
    out = capsys.readouterr().out
    assert "grass:" in out and "blades: leaf" in out


def test_plant_export(tmp_path, capsys):
    out = tmp_path / "shrub.glb"
    d = _json(capsys, "plant", "export", "shrub", "--seed", "4", "--out", out, "--json")
    assert out.is_file() and d["triangles"] > 0
    g = pygltflib.GLTF2().load(str(out))
    leaf = [m for m in g.materials if m.name == "leaves"][0]
    assert leaf.alphaMode == "MASK" and leaf.doubleSided
    info = _json(capsys, "plant", "info", out, "--json")
    assert info["triangles"] == d["triangles"]


def test_export_bad_target(tmp_path, capsys):
    assert main(["plant", "export", "grass", "--out", str(tmp_path / "x.fbx")]) == 2
    assert "Traceback" not in capsys.readouterr().err
