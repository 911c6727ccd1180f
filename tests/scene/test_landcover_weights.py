"""Land-cover raster → ground-material class weights per terrain vertex (issue 14 item 2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lumifolia.ground.blend import weights_from_slope
from lumifolia.ground.classes import CLASS_INDEX
from lumifolia.ground.landcover import class_fractions
from lumifolia.terrain import load_terrain, slope_degrees

ROOT = Path(__file__).resolve().parents[2]
DEM = ROOT / "src/lumifolia/data/scenes/terrain/heidelberg_2km.tif"
LAND = ROOT / "examples/landscape/landcover.tif"
NAMES = {1: "grass", 2: "soil", 3: "rock", 4: "forest_floor"}
LEGEND = {k: np.full(3, 0.1 * k, np.float32) for k in NAMES}


@pytest.fixture(scope="module")
def landscape_terrain():
    return load_terrain(DEM, land_cover=LAND, legend=LEGEND, land_cover_classes=NAMES)


def test_vertex_weights_follow_the_raster_class_areas(landscape_terrain):
    t = landscape_terrain
    w = t.ground_weights
    assert w.shape == (t.positions.shape[0], 4)
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-5)
    assert (w >= 0).all()
    stats = t.meta["drape"]
    counts = stats["classes"]
    total = sum(counts.values())
    # the example raster covers the DEM: every weight came from land cover, none from slope
    assert stats["ground_classes"]["from_slope"] == 0.0
    for value, name in NAMES.items():
        area = counts.get(value, 0) / total
        assert w[:, CLASS_INDEX[name]].mean() == pytest.approx(area, abs=0.02), name
    # pure class interiors: most vertices sit inside one class (weight 1), borders blend
    assert (w.max(1) > 0.999).mean() > 0.4
    assert (w.max(1) < 0.9).mean() > 0.05


def test_vertex_weights_match_the_drape_at_each_vertex(landscape_terrain):
    """The weights' dominant class is the class whose legend albedo the vertex got."""
    t = landscape_terrain
    w = t.ground_weights
    pure = w.max(1) > 0.999
    dominant = np.argmax(w, 1)
    for value, name in NAMES.items():
        sel = pure & (dominant == CLASS_INDEX[name])
        assert sel.sum() > 10, name
        np.testing.assert_allclose(
            t.albedo[sel], np.broadcast_to(LEGEND[value], (sel.sum(), 3)), atol=1e-6
        )


def test_unknown_class_names_and_uncovered_ground_keep_the_slope_weights():
    codes = np.array([[1, 1, 7, 7], [1, 1, 7, 7], [1, 1, 7, 7], [1, 1, 7, 7]])
    covered = np.ones_like(codes, bool)
    covered[0, 0] = False
    f = class_fractions(codes, covered, {1: "meadow", 7: "glacier lake"}, 1)
    assert f[1, 1, CLASS_INDEX["grass"]] == 1.0
    assert f[0, 0, 4] == 1.0  # uncovered → "no class"
    assert (f[:, 2:, 4] == 1.0).all()  # a name with no ground class
    # on a real terrain: no name known → exactly the slope's weights
    t = load_terrain(DEM, land_cover=LAND, legend=LEGEND, land_cover_classes={})
    p = t.positions.astype(np.float64)
    expected = weights_from_slope(slope_degrees(t, p[:, 0], p[:, 2]))
    np.testing.assert_allclose(t.ground_weights, expected, atol=1e-6)
    assert t.meta["drape"]["ground_classes"]["from_slope"] == 1.0


def test_example_landscape_scene_gives_land_cover_weights():
    import warnings

    from envlight.standins import model_loader
    from lumifolia.scene.loader import load_scene, uniform_sky

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the crown check's warning (stand-in models)
        scene = load_scene(
            ROOT / "examples/landscape.toml",
            model_loader=model_loader,
            sky_loader=lambda spec: uniform_sky(1.0),
        )
    w = scene.terrain.ground_weights
    assert w is not None
    # the example's legend: grass, soil, rock, forest floor all present
    assert (w.mean(0) > 0.03).all()


def test_renderer_uploads_the_land_cover_weights(landscape_terrain):
    from lumifolia.baked import BakedScene, BakeSettings
    from lumifolia.render.frame import FrameRenderer
    from lumifolia.scene.types import Scene
    from lumifolia.sky import default_sky_path, load_skylight

    scene = Scene("lc", load_skylight(default_sky_path(), sh_order=3), landscape_terrain, [], {})
    baked = BakedScene(scene, BakeSettings(sh_order=3, terrain_prt=False, lod=False), {})
    from lumifolia.render.context import shared_context

    r = FrameRenderer(shared_context())
    try:
        gpu = r.prepare(baked)
        r.ground.prepare(gpu)
        data = np.frombuffer(gpu.terrain.vbo.read(), np.float32).reshape(-1, 19)
        np.testing.assert_allclose(data[:, 15:], landscape_terrain.ground_weights, atol=1e-7)
    finally:
        r.release()
