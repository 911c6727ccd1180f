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
    return bake(scene, BakeSettings.draft(lod=False, relight=True))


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
            # float32 rotation products (gpu_swap.EnvTexels) vs float64: round-off only (a
            # shadow-map edge pixel may flip: 99.9 % of pixels within 5e-4, all within 1 %)
            rel = np.abs(swapped - want) / np.maximum(np.abs(want), 1e-3 * want.max())
            assert np.percentile(rel, 99.9) < 5e-4 and rel.max() < 1e-2
            assert np.abs(swapped - morning).mean() > 0.05 * morning.mean()  # the light moved
        # an unrelated bake is not adopted: the renderer will upload it from scratch
        other = bake(baked.scene, BakeSettings.draft(lod=False, local_env=False))
        assert not adopt(r, other)
    finally:
        r.release()
        fresh.release()


def test_cached_rotation_texels_equal_the_renderers(baked):
    """EnvTexels (rotation blocks kept) = render.environment.instance_env_texels, for turned
    and scaled instances, with and without local environments and with a sunless sky."""
    from lumifolia.daylight.gpu_swap import EnvTexels
    from lumifolia.render.environment import instance_env_texels

    rng = np.random.default_rng(4)
    n = 300
    ang, sc = rng.uniform(0, 2 * np.pi, n), rng.uniform(0.5, 2.0, n)
    m = np.tile(np.eye(4, dtype=np.float32), (n, 1, 1))
    m[:, 0, 0], m[:, 0, 2] = np.cos(ang) * sc, np.sin(ang) * sc
    m[:, 2, 0], m[:, 2, 2], m[:, 1, 1] = -np.sin(ang) * sc, np.cos(ang) * sc, sc
    m[:, :3, 3] = rng.normal(size=(n, 3))
    env = rng.normal(size=(n, 16, 3)).astype(np.float32)
    place = scene_place(baked.scene)
    day = sky_at(place, parse_time("2026-06-21T15:00", place), width=64).sky
    night = sky_at(place, parse_time("2026-06-21T23:30", place), width=64).sky
    assert night.sun is None and day.sun is not None
    cached = EnvTexels(m, 4)
    for sky, local in ((day, env), (day, None), (night, env)):
        want = instance_env_texels(m, sky, 4, local)
        got = cached.texels(sky, local)
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5 * np.abs(want).max())
