"""OBJ reader details: fans, relative indices, v//vn corners, UV flip, vertex identity."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.plants import load_plant


def test_fan_relative_indices_and_normals(tmp_path):
    # a regular hexagon (one polygon → 4 triangles) with one normal, via negative indices
    ang = np.arange(6) * np.pi / 3
    lines = [f"v {np.cos(a):.6f} 0 {np.sin(a):.6f}" for a in ang]
    lines += [f"vt {0.5 + 0.5 * np.cos(a):.6f} {0.5 + 0.5 * np.sin(a):.6f}" for a in ang]
    lines += ["vn 0 -1 0", "usemtl Leaf_mat"]
    lines += ["f " + " ".join(f"{-6 + i}/{-6 + i}/-1" for i in range(6))]
    p = tmp_path / "hex.obj"
    p.write_text("\r\n".join(lines) + "\r\n")  # CRLF too
    m = load_plant(p, recenter=False)
    part = m.parts[0]
    assert m.n_triangles == 4 and part.n_vertices == 6
    assert part.material.kind == "leaf"
    np.testing.assert_allclose(part.normals, np.tile([0, -1, 0], (6, 1)), atol=1e-6)
    # OBJ v is up the image; ours is down: v → 1 - v
    np.testing.assert_allclose(part.uvs[:, 1], 1 - (0.5 + 0.5 * np.sin(ang)), atol=1e-6)
    area = (
        0.5
        * np.linalg.norm(
            np.cross(
                part.positions[part.faces[:, 1]] - part.positions[part.faces[:, 0]],
                part.positions[part.faces[:, 2]] - part.positions[part.faces[:, 0]],
            ),
            axis=1,
        ).sum()
    )
    assert area == pytest.approx(3 * np.sqrt(3) / 2, rel=1e-5)


def test_corners_with_different_uvs_are_different_vertices(tmp_path):
    p = tmp_path / "seam.obj"
    p.write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n"
        "f 1/1 2/2 3/3\nf 1/5 3/3 4/4\n"
    )
    m = load_plant(p, recenter=False)
    assert m.n_triangles == 2 and m.parts[0].n_vertices == 5  # vertex 1 twice (two UVs)
