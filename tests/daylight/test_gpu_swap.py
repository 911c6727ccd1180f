"""The sky swap on the GPU (daylight/gpu_swap.py) draws exactly what a fresh upload draws."""

from __future__ import annotations

import numpy as np
import pytest

from daylight.scenes import write_scene
from lumifolia.bake import bake
from lumifolia.baked import BakeSettings
from lumifolia.daylight.clock import parse_time, sky_at
from lumifolia.daylight.gpu_swap import adopt
from lumifolia.daylight.place import scene_place
from lumifolia.daylight.relit import relit
from lumifolia.render.context import shared_context
from lumifolia.render.frame import FrameRenderer
from lumifolia.render.settings import RenderSettings
from lumifolia.scene import load_scene


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    path = write_scene(tmp_path_factory.mktemp("swap"), "2026-06-21T09:00+02:00")
    scene = load_scene(path)
    return bake(scene, BakeSettings.draft(lod=False))


def test_swapped_frame_equals_a_fresh_upload(baked):
    settings = RenderSettings(msaa=1, aerial=True, ground_detail=True)
    cam = next(iter(baked.scene.cameras.values()))
    place = scene_place(baked.scene)
    r = FrameRenderer(shared_context())
    fresh = FrameRenderer(shared_context())
    try:
        morning = r.render(baked, cam, 96, 64, settings)
        for hour in ("13:00", "19:30"):
            at = sky_at(place, parse_time(f"2026-06-21T{hour}", place), like=baked.scene.sky)
            lit = relit(baked, at.sky)
            gpu = r._gpu
            assert adopt(r, lit) and r._gpu is gpu  # nothing re-uploaded
            swapped = r.render(lit, cam, 96, 64, settings)
            assert r._gpu is gpu
            want = fresh.render(lit, cam, 96, 64, settings)
            np.testing.assert_allclose(swapped, want, rtol=1e-6, atol=1e-6 * want.max())
            assert np.abs(swapped - morning).mean() > 0.05 * morning.mean()  # the light moved
        # an unrelated bake is not adopted: the renderer will upload it from scratch
        other = bake(baked.scene, BakeSettings.draft(lod=False, local_env=False))
        assert not adopt(r, other)
    finally:
        r.release()
        fresh.release()
