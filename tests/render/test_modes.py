"""Full vs baseline where the paper says they differ; the default stage vs its reference."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

from lumifolia.render import RenderSettings, auto_camera, default_stage, save_image
from lumifolia.render.tonemap import to_uint8, tonemap
from lumifolia.sky import load_skylight, mapping

REFERENCE = Path(__file__).parent / "reference" / "default_stage_160x120.png"
ARTIFACTS = Path(__file__).resolve().parents[1] / "_artifacts"
LUMA = np.array([0.2126, 0.7152, 0.0722])


@pytest.fixture(scope="module")
def clear_sky_stage(shared_data, small_tree):
    """The small tree alone (no ground, no sky drawn) under a clear real sky with a strong sun."""
    model, _ = small_tree
    sky = load_skylight(shared_data / "skies" / "rustig_koppie_puresky_1k.hdr")
    stage = default_stage(sky=sky, plant=model)
    return dataclasses.replace(stage, terrain=None)


def _lum(hdr):
    return hdr @ LUMA


def test_full_crown_interior_darker_than_baseline_ambient(renderer, clear_sky_stage, small_tree):
    """Sky light only (sun removed): PRT's self-shadowing darkens the crown's inner leaves that the
    baseline's constant ambient lights fully (the paper's Fig. 6 point)."""
    model, transfer = small_tree
    scene = dataclasses.replace(
        clear_sky_stage, sky=dataclasses.replace(clear_sky_stage.sky, sun=None)
    )
    cam = scene.cameras["auto"]
    t = {model.name: transfer}
    s = RenderSettings(msaa=1, sky=False)
    full = _lum(renderer.render(scene, cam, 160, 120, s, t))
    unshadowed = _lum(renderer.render(scene, cam, 160, 120, s.with_(prt=False), t))
    base = _lum(renderer.render(scene, cam, 160, 120, s.with_(mode="baseline"), t))
    mask = base > 0
    assert mask.sum() > 500

    def dark_quarter(
        x,
    ):  # darkest quarter of the crown relative to its median: occluded inner leaves
        return np.percentile(x[mask], 25) / np.median(x[mask])

    print(
        "dark quarter full/base",
        dark_quarter(full),
        dark_quarter(base),
        "mean full/unshadowed",
        full[mask].mean() / unshadowed[mask].mean(),
    )
    assert dark_quarter(full) < 0.9 * dark_quarter(base)
    assert full[mask].mean() < 0.6 * unshadowed[mask].mean()
    # per pixel, full / unshadowed is the sky visibility the PRT found (textures cancel): the crown
    # holds both open outer leaves and deeply occluded inner ones
    vis = full[mask] / unshadowed[mask]
    print("visibility p10 p90", np.percentile(vis, 10), np.percentile(vis, 90))
    assert np.percentile(vis, 10) < 0.35 and np.percentile(vis, 90) > 0.6


def test_full_back_lit_leaves_glow_through_translucency(renderer, clear_sky_stage, small_tree):
    """Looking towards the sun through the crown: translucency lights the leaves' shaded sides."""
    model, transfer = small_tree
    sun = clear_sky_stage.sky.sun
    az = float(np.degrees(mapping.azimuth_elevation(sun.direction)[0]))
    cam = auto_camera(model.bounds, azimuth_deg=az + 180.0, elevation_deg=0.0)
    t = {model.name: transfer}
    s = RenderSettings(msaa=1, sky=False)
    full = _lum(renderer.render(clear_sky_stage, cam, 160, 120, s, t))
    opaque = _lum(renderer.render(clear_sky_stage, cam, 160, 120, s.with_(translucency=False), t))
    base = _lum(renderer.render(clear_sky_stage, cam, 160, 120, s.with_(mode="baseline"), t))
    mask = base > 0
    print(
        "translucent/opaque",
        full[mask].mean() / opaque[mask].mean(),
        "p90 full/base",
        np.percentile(full[mask], 90) / np.percentile(base[mask], 90),
    )
    assert full[mask].mean() > 1.3 * opaque[mask].mean()
    assert np.percentile(full[mask], 90) > 1.2 * np.percentile(base[mask], 90)


def _reference_render(renderer, small_tree):
    model, transfer = small_tree
    stage = default_stage(plant=model)
    hdr = renderer.render(
        stage,
        stage.cameras["auto"],
        160,
        120,
        RenderSettings(msaa=2, shadow_map_size=1024),
        {model.name: transfer},
        terrain_prt=False,
    )
    return hdr


def test_default_stage_matches_reference(renderer, small_tree, tmp_path):
    """The default stage (shipped sky, the small test tree, ground, auto camera) at 160×120.

    The ground's sky-visibility transfer (lumifolia.envlight) is off here so the reference only
    changes with the renderer, the sky and the plant, not with the scene stage.

    Tolerance: mean |Δ| ≤ 2/255 over the 8-bit sRGB image and ≤ 1 % of pixels off by more than
    16/255 (llvmpipe is deterministic; the slack absorbs other Mesa/LLVM versions).
    LUMIFOLIA_REGENERATE=1 rewrites the reference; a failure writes the render and a diff image
    into tests/_artifacts/.
    """
    hdr = _reference_render(renderer, small_tree)
    assert np.isfinite(hdr).all()
    img = to_uint8(tonemap(hdr))
    if os.environ.get("LUMIFOLIA_REGENERATE") == "1" or not REFERENCE.exists():
        if os.environ.get("LUMIFOLIA_REGENERATE") != "1":
            pytest.fail(
                f"no reference image {REFERENCE}: run with LUMIFOLIA_REGENERATE=1 to create it"
            )
        save_image(REFERENCE, hdr)
        return
    from PIL import Image

    ref = np.asarray(Image.open(REFERENCE).convert("RGB")).astype(int)
    diff = np.abs(img.astype(int) - ref)
    mean = diff.mean()
    frac = (diff.max(axis=-1) > 16).mean()
    if mean > 2.0 or frac > 0.01:
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        save_image(ARTIFACTS / "default_stage_render.png", hdr)
        Image.fromarray(np.clip(diff * 8, 0, 255).astype(np.uint8)).save(
            ARTIFACTS / "default_stage_diff.png"
        )
        pytest.fail(
            f"default stage differs from {REFERENCE.name}: mean |Δ| {mean:.2f}/255, "
            f"{100 * frac:.2f} % pixels > 16/255 (render and diff in {ARTIFACTS})"
        )
