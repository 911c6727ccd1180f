"""Reference renders: exported scene loads, region mask, resumable passes from the cache."""

from __future__ import annotations

import numpy as np

from lumifolia.reference import scenes
from lumifolia.reference.mitsuba_export import REGION_CODES, export_scene
from lumifolia.reference.pathtrace import render_reference
from lumifolia.reference.regions import region_mask


def test_exported_scene_loads_with_instances_and_regions(mi):
    scene = scenes.build("tiny")
    xf = np.repeat(np.eye(4, dtype=np.float32)[None], 3, 0)
    xf[:, 0, 3] = [-0.6, 0.0, 0.6]
    scene.species[0].world_from_object = xf
    d = export_scene(scene, None, 48, 36, spp=4)
    assert sum(1 for k in d if "_inst" in k) == 3 and d["sun"]["type"] == "directional"
    np.testing.assert_allclose(d["sun"]["direction"], -scene.sky.sun.direction, atol=1e-12)
    mscene = mi.load_dict(d)
    assert len(mscene.shapes()) == 1 + 3  # terrain + three instances
    mask = region_mask(mscene)
    counts = {k: int((mask == v).sum()) for k, v in REGION_CODES.items()}
    assert counts["sky"] > 0 and counts["ground"] > 0 and counts["leaf"] > 20 and counts["bark"] > 5
    assert counts["other"] == 0
    # the three plants are side by side: leaf pixels in the left, middle and right thirds
    cols = np.nonzero(mask == REGION_CODES["leaf"])[1]
    assert cols.min() < 16 and cols.max() >= 32 and ((cols >= 16) & (cols < 32)).any()


def test_interrupted_reference_resumes_from_the_cache(mi, tmp_path):
    scene = scenes.build("tiny")
    kw = dict(width=24, height=18, spp=32, spp_per_pass=8, progress=False)
    first = render_reference(scene, cache_dir=tmp_path / "a", max_passes=2, **kw)
    assert first.spp == 16 and first.cached_spp == 0 and first.path.exists()
    resumed = render_reference(scene, cache_dir=tmp_path / "a", **kw)
    assert resumed.cached_spp == 16 and resumed.spp == 32
    again = render_reference(scene, cache_dir=tmp_path / "a", **kw)
    assert again.cached_spp == 32
    straight = render_reference(scene, cache_dir=tmp_path / "b", **kw)
    # the same seeds per pass: resuming gives the uninterrupted image (up to the EXR's float32 mean)
    np.testing.assert_allclose(resumed.image, straight.image, rtol=1e-5, atol=1e-6)
    assert np.all(np.isfinite(straight.image)) and straight.image.mean() > 0.05


def test_changed_scene_gets_a_new_cache_entry(mi, tmp_path):
    from dataclasses import replace

    scene = scenes.build("tiny")
    kw = dict(width=24, height=18, spp=8, spp_per_pass=8, progress=False, cache_dir=tmp_path)
    a = render_reference(scene, **kw)
    scene.sky.sun = replace(scene.sky.sun, irradiance=scene.sky.sun.irradiance * 0.25)
    b = render_reference(scene, **kw)
    assert a.key != b.key and b.cached_spp == 0
    # a weaker sun: the ground (lower half) is darker, the sky (upper rows) unchanged
    assert b.image[12:].mean() < 0.85 * a.image[12:].mean()
    np.testing.assert_allclose(b.image[:3], a.image[:3], rtol=1e-5)


def test_bad_scene_data_is_refused_with_a_clear_error(mi):
    import pytest

    from lumifolia.errors import LumifoliaError

    scene = scenes.build("tiny")
    scene.sky.residual[3, 4, 1] = np.nan
    with pytest.raises(LumifoliaError, match="sky residual"):
        export_scene(scene, None, 16, 12, spp=1)
    scene = scenes.build("tiny")
    scene.species[0].model.parts[1].faces[0, 0] = 10_000
    with pytest.raises(LumifoliaError, match="face indices"):
        export_scene(scene, None, 16, 12, spp=1)
    with pytest.raises(LumifoliaError, match="no camera 'nope'"):
        export_scene(scene, "nope", 16, 12, spp=1)


def test_damaged_reference_cache_heals(mi, tmp_path, caplog):
    import logging

    scene = scenes.build("tiny")
    kw = dict(width=24, height=18, spp=8, spp_per_pass=8, progress=False, cache_dir=tmp_path)
    good = render_reference(scene, **kw)
    assert good.path.name == "partial.npz"
    for damage in (
        lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]),  # truncated
        lambda p: p.write_bytes(b"\x00not a zip" * 40),
        lambda p: np.savez(
            p, mean=np.ones((3, 3, 3), np.float32), spp=np.array(8), hash=np.load(p)["hash"]
        ),  # readable, wrong size
    ):
        damage(good.path)
        with caplog.at_level(logging.WARNING, logger="lumifolia.cache"):
            caplog.clear()
            again = render_reference(scene, **kw)
        assert again.cached_spp == 0 and again.spp == 8
        assert any("removed" in r.getMessage() for r in caplog.records)
        np.testing.assert_allclose(again.image, good.image, rtol=1e-6, atol=1e-7)
        assert render_reference(scene, **kw).cached_spp == 8


def test_wavefront_mode_for_many_instances_gives_the_same_image(mi, tmp_path):
    """Scenes above WAVEFRONT_INSTANCES render with Dr.Jit's loops and calls evaluated (the
    traced kernel grows with every instance); the image must be the one symbolic mode gives."""
    from lumifolia.reference.pathtrace import WAVEFRONT_INSTANCES

    scene = scenes.build("tiny")
    n = WAVEFRONT_INSTANCES + 1
    xf = np.repeat(np.eye(4, dtype=np.float32)[None], n, 0)
    xf[:, 0, 3] = np.linspace(-3.0, 3.0, n)
    xf[:, 2, 3] = -2.0 * (np.arange(n) % 4)
    xf[:, :3, :3] *= 0.3
    scene.species[0].world_from_object = xf
    kw = dict(width=32, height=24, spp=8, spp_per_pass=8, progress=False, cache_dir=tmp_path)
    wave = render_reference(scene, **kw)
    d = export_scene(scene, None, 32, 24, 8)
    symbolic = np.array(mi.render(mi.load_dict(d), spp=8, seed=0))[..., :3]
    assert np.isfinite(wave.image).all() and wave.image.mean() > 0.05
    np.testing.assert_allclose(wave.image, symbolic, rtol=1e-4, atol=1e-4)
