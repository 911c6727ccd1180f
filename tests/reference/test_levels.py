"""Metrics split by level of detail: which level each pixel shows (from the LOD policy on the
reference's first hits), and the per-level numbers on images with known errors."""

from __future__ import annotations

import numpy as np
import pytest

from envlight.standins import flat_scene, leaf_ball
from lumifolia.lod.select import LodSettings
from lumifolia.reference import levels as LV
from lumifolia.reference.mitsuba_export import REGION_CODES, export_scene
from lumifolia.reference.regions import first_hits
from lumifolia.scene.types import Camera

W, H = 160, 120
LOD = LodSettings(thresholds_px=(60.0, 15.0), band=0.1)
# three leaf balls at 4 m, 20 m and 60 m from the eye, side by side in the view
XZ = np.array([[-1.5, 16.0], [2.0, 0.0], [-4.0, -40.0]])


@pytest.fixture(scope="module")
def row(mi):
    s = flat_scene(XZ, leaf_ball(radius=1.0, center_y=1.5, n_leaves=400), size=200.0, spacing=10)
    s.cameras["main"] = Camera(
        "main", eye=np.array([0, 1.6, 20.0]), target=np.array([0, 1.5, 0]), fov_y_deg=40.0
    )
    codes, pts = first_hits(mi.load_dict(export_scene(s, "main", W, H, 1)))
    return s, codes, pts


def test_instance_levels_follow_projected_size(row):
    s, _, _ = row
    cam = s.cameras["main"]
    centers, radii = LV.instance_spheres(s)
    d = np.linalg.norm(centers - cam.eye, axis=1)
    size = radii / (d * np.tan(np.radians(20.0))) * H
    assert size[0] > 60 * 1.1 and 15 * 1.1 < size[1] < 60 / 1.1 and size[2] < 15 / 1.1
    assert LV.instance_levels(s, cam, H, np.full(3, 3), LOD).tolist() == [0, 1, 2]
    # a species with two levels folds the far plant onto its last one
    assert LV.instance_levels(s, cam, H, np.full(3, 2), LOD).tolist() == [0, 1, 1]


def test_policy_level_image_labels_every_pixel(row):
    s, codes, pts = row
    img = LV.policy_level_image(s, s.cameras["main"], codes, pts, np.full(3, 3), LOD)
    plant = (codes == REGION_CODES["leaf"]) | (codes == REGION_CODES["bark"])
    assert np.array_equal(img == LV.TERRAIN, codes == REGION_CODES["ground"])
    assert np.array_equal(img == LV.SKY, codes == REGION_CODES["sky"])
    assert set(np.unique(img[plant])) == {0, 1, 2}
    # each plant's pixels carry its own level: compare against the pixel columns it covers
    for level, (x, _) in enumerate(XZ):
        mine = plant & (img == level)
        cols = np.nonzero(mine)[1]
        assert cols.size > 0
        # left/right of the view axis as placed (x < 0 → left half)
        assert (np.median(cols) < W / 2) == (x < 0), level
    # nearer is bigger: level 0 has the most pixels
    counts = [int((img == k).sum()) for k in range(3)]
    assert counts[0] > counts[1] > counts[2] > 0


def test_split_metrics_on_known_errors(row):
    s, codes, pts = row
    img = LV.policy_level_image(s, s.cameras["main"], codes, pts, np.full(3, 3), LOD)
    rng = np.random.default_rng(0)
    ref = (0.2 + rng.random((H, W, 3))).astype(np.float32)
    images = {"double": 2 * ref, "same": ref.copy()}
    flips = {"double": np.full((H, W), 0.3, np.float32), "same": np.zeros((H, W), np.float32)}
    rows = LV.split_metrics(images, flips, ref, codes, img)
    assert [r["level"] for r in rows] == [0, 1, 2, "terrain"]
    non_sky = int((codes != REGION_CODES["sky"]).sum())
    assert sum(r["pixels"] + r["pixels_dropped"] for r in rows) == non_sky
    for r in rows:
        region = "ground" if r["level"] == "terrain" else "leaf"
        assert r[f"{region}_luminance_ratio_double"] == pytest.approx(2.0, rel=1e-9)
        assert r[f"{region}_luminance_ratio_same"] == pytest.approx(1.0, rel=1e-9)
        assert r["relmse_same"] == 0.0 and r["flip_same"] == 0.0
        assert r["flip_double"] == pytest.approx(0.3)
        # relMSE of a doubled image: ref² / (ref² + eps) averaged, just below 1
        assert 0.9 < r["relmse_double"] < 1.0
        if r["level"] == "terrain":
            assert "leaf_luminance_ratio_double" not in r
