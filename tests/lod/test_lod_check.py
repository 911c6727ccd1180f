"""``lumifolia lod check``: every level against level 0 at the same cameras and pixel size."""

from __future__ import annotations

import json

import numpy as np

from lumifolia.lod.check import cameras, measure_levels
from lumifolia.render.frame import FrameRenderer

from .harness import Harness
from .standins import scene_with


def test_cameras_frame_the_bounding_sphere():
    cams = cameras(np.array([0.0, 3.0, 0.0]), 2.0)
    assert len(cams) == 16
    d = np.array([np.linalg.norm(c.eye - c.target) for c in cams])
    # the sphere's angular radius is 90 % of the half field of view
    np.testing.assert_allclose(2.0 / d, 0.9 * np.sin(np.radians(15.0)), rtol=1e-9)
    elev = np.degrees(
        np.arcsin([(c.eye - c.target)[1] / np.linalg.norm(c.eye - c.target) for c in cams])
    )
    assert sorted(set(np.round(elev, 6))) == [10.0, 40.0]


def test_levels_of_the_standin_tree_against_level0(gl_ctx):
    # The stand-in tree (cut-out leaves, draft PRT), 16 views at 96², every level.
    # Measured (llvmpipe): level 1 luminance 1.01 / coverage 0.93, impostor 0.98 / 0.88 (the
    # luminance of the whole frame over the covered pixels; 1.02 / 1.02 with the old measure).
    # The goal is 3 % (issue 12); these bounds hold what is reached today.
    h = Harness(gl_ctx, scene_with(np.zeros((1, 3)), terrain=False), prt=True, impostor_px=64)
    r = FrameRenderer(gl_ctx)
    try:
        levels = measure_levels(r, h.baked, 96)
    finally:
        r.release()
        h.release()
    print(json.dumps(levels, indent=1))
    assert [lv["level"] for lv in levels] == [0, 1, 2]
    assert levels[0]["luminance_ratio"] == 1.0 and levels[0]["flip"] == 0.0
    assert levels[2]["triangles"] == 2 and levels[1]["triangles"] < levels[0]["triangles"]
    for lv in levels[1:]:
        assert abs(lv["luminance_ratio"] - 1) < 0.05, lv
        assert abs(lv["coverage_ratio"] - 1) < 0.15, lv
        assert 0.0 < lv["flip"] < 0.5


def test_lod_check_of_a_real_model(gl_ctx, tmp_path):
    # Quaternius Tree_3 (real OBJ, cut-out leaf cards) through lumifolia lod check: draft
    # bake, 16 views at 48², one sample per pixel. Level 1's coverage is matched to level 0's
    # (lod.coverage: 1.15 before) and meets the 3 % goal; the luminance of level 1 and the
    # impostor does not yet (measured at 64²: docs/lod_viewer.md), so those hold today's
    # numbers with room for the view sampling at this size.
    from lumifolia.lod.check import lod_check

    r = lod_check("quaternius_tree_3", size=48, ctx=gl_ctx, cache_dir=tmp_path)
    print(json.dumps(r["levels"], indent=1))
    lv = {x["level"]: x for x in r["levels"]}
    assert lv[0]["luminance_ratio"] == 1.0 and lv[0]["coverage_ratio"] == 1.0
    assert abs(lv[1]["coverage_ratio"] - 1) < 0.03, lv[1]
    assert abs(lv[1]["luminance_ratio"] - 1) < 0.15, lv[1]
    assert abs(lv[2]["coverage_ratio"] - 1) < 0.15, lv[2]
    assert abs(lv[2]["luminance_ratio"] - 1) < 0.2, lv[2]


def _sky_only_levels(gl_ctx, tmp_path, plant: str, sky: str, size: int, sun_off=True) -> list:
    """measure_levels of ``plant`` under ``sky`` with its sun switched off (the sky term only;
    ``sun_off=False``: the whole light)."""
    from dataclasses import replace
    from pathlib import Path

    from lumifolia.bake import bake
    from lumifolia.baked import BakeSettings
    from lumifolia.lod.check import power_of_two_textures, single_plant_scene
    from lumifolia.plants import load_plant
    from lumifolia.sky import load_skylight

    sl = load_skylight(Path(sky))
    if sun_off:
        sl = replace(sl, sun=replace(sl.sun, irradiance=np.zeros(3)))
    model = power_of_two_textures(load_plant(plant))
    baked = bake(
        single_plant_scene(model, sl),
        BakeSettings.draft(local_env=False, terrain_prt=False),
        ctx=gl_ctx,
        cache_dir=tmp_path,
    )
    r = FrameRenderer(gl_ctx)
    try:
        return measure_levels(r, baked, size)
    finally:
        r.release()


def test_level1_sky_term_meets_the_3_percent_goal(gl_ctx, tmp_path, shared_data):
    # The sky term (sun off) of level 1 against level 0 through lod check's measure, a real
    # model and a shipped species under the real noon sky, 48². Level 1's transfer is level 0's
    # reprojected and matched over what a viewer sees (transfer.seen); with the old match over
    # the crown's area Tree_3's read 0.76 (measured at 64²: docs/lod_viewer.md).
    sky = shared_data / "skies" / "noon_grass_1k.hdr"
    for plant in ("quaternius_tree_3", "shrub"):
        levels = _sky_only_levels(gl_ctx, tmp_path, plant, str(sky), 48)
        print(plant, json.dumps(levels[1]))
        assert abs(levels[1]["luminance_ratio"] - 1) < 0.03, (plant, levels[1])
        assert abs(levels[1]["coverage_ratio"] - 1) < 0.03, (plant, levels[1])


def test_sun_terms_of_level1_and_the_impostor(gl_ctx, tmp_path, shared_data):
    # The sun term (the frame minus its sky term, lod check's measure) of level 1 and the
    # impostor against level 0's: the shrub under the real noon sky, 48². Level 1's sun is
    # scaled by level 0's seen sun light over its own (lod.sun, per sun direction), the
    # impostor's self-shadowing is level 0's, baked per texel. Measured at 64²
    # (docs/lod_viewer.md): level 1 1.095 -> 0.966, impostor 1.308 -> 1.001 (its billboard
    # caster let a third more sun into the crown); at 48² level 1 0.97, impostor 1.01.
    sky = str(shared_data / "skies" / "noon_grass_1k.hdr")
    total = _sky_only_levels(gl_ctx, tmp_path, "shrub", sky, 48, sun_off=False)
    sky_only = _sky_only_levels(gl_ctx, tmp_path, "shrub", sky, 48)
    sun = [t["luminance"] - s["luminance"] for t, s in zip(total, sky_only, strict=True)]
    ratios = [x / sun[0] for x in sun]
    print("sun terms", np.round(ratios, 4), "sun share", sun[0] / total[0]["luminance"])
    assert sun[0] / total[0]["luminance"] > 0.5  # the sun matters here
    assert abs(ratios[1] - 1) < 0.05, ratios
    assert abs(ratios[2] - 1) < 0.05, ratios
    for lv in total[1:]:
        assert abs(lv["luminance_ratio"] - 1) < 0.03, lv
