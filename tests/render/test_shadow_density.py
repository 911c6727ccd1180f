"""Leaf shadows as dense as the leaves (issue 13 item 2): the shadow a real cut-out tree casts
on the ground equals the alpha-tested ray-cast shadow, pixel by pixel and in its mean.

Ground truth: for every ground pixel the world point under its centre is tested towards the
sun against the tree with Embree (lumifolia.transfer.raycast: alpha-tested cut-outs, the
same texels the PRT stage sees). The same test on the leaf *cards* (alpha ignored) shows
what a renderer gets whose shadow rays don't evaluate the cut-out: Mitsuba 3's ``path``
integrator does exactly that (its shadow rays stop at a fully transparent ``mask`` BSDF;
``volpath`` passes them; test below), which made the reference's leaf shadows denser than
the leaves (docs/reference.md, shadow section).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from baking import baked_scene
from render_standins import constant_sky, look_camera, make_sun, single_model_scene

from lumifolia.render.camera import camera_matrices
from lumifolia.render.frame import FrameRenderer
from lumifolia.render.settings import RenderSettings

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
W, H = 200, 150
E_SUN = 2.0
RHO = 0.3
SUN_EL = np.radians(50.0)
SUN_DIR = np.array([np.cos(SUN_EL) * 0.6, np.sin(SUN_EL), np.cos(SUN_EL) * 0.8])
TERRAIN_CODE = 254


@pytest.fixture(scope="module")
def beech():
    from lumifolia.plants.api import load_plant

    with pytest.warns(Warning):  # its bark texture is missing on purpose (data README)
        return load_plant(SHARED / "plants" / "euro_beech" / "scene.gltf")


def _ground_points(camera, w, h):
    """World points (H, W, 3) where each pixel centre's ray meets the plane y = 0."""
    view, proj = camera_matrices(camera, w / h)
    inv = np.linalg.inv(proj @ view)
    col, row = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    ndc = np.stack([col / w * 2 - 1, 1 - row / h * 2, np.ones_like(col), np.ones_like(col)], -1)
    far = ndc @ inv.T
    far = far[..., :3] / far[..., 3:]
    eye = np.asarray(camera.eye, np.float64)
    d = far - eye
    t = -eye[1] / d[..., 1]
    return eye + t[..., None] * d


def _shadow_maps(renderer, beech, settings):
    """(our visibility, alpha-tested truth, card truth) over the visible ground pixels."""
    from lumifolia.transfer.geometry import flatten
    from lumifolia.transfer.raycast import RayCaster, caster_for_model

    # the tree's shadow centre: crown centre pushed along the sun onto the ground
    b = beech.bounds
    crown = 0.5 * (b[0] + b[1])
    centre = crown - SUN_DIR * (crown[1] / SUN_DIR[1])
    cam = look_camera(centre + np.array([0.0, 55.0, 0.01]), centre, fov=40, far=400.0)
    sky = constant_sky((0.0, 0.0, 0.0), sun=make_sun(SUN_DIR, (E_SUN,) * 3))
    scene = single_model_scene(beech, sky, cam, ground_half=45.0, ground_albedo=(RHO,) * 3)
    baked = baked_scene(scene, {beech.name: None}, terrain_prt=False)
    hdr = renderer.render(baked, cam, W, H, settings)
    ground = renderer.level_image() == TERRAIN_CODE
    # no sky light: ground radiance = ρ/π E cosθ · visibility
    vis = hdr.mean(axis=2) / (RHO / np.pi * E_SUN * SUN_DIR[1])
    pts = _ground_points(cam, W, H)[ground]
    origins = pts + np.array([0.0, 1e-3, 0.0])
    dirs = np.tile(SUN_DIR, (len(origins), 1))
    alpha = caster_for_model(beech).occluded(origins, dirs)
    flat = flatten(beech)
    cards = RayCaster(flat.positions, flat.faces).occluded(origins, dirs)
    return vis[ground], ~np.asarray(alpha), ~np.asarray(cards)


def test_cut_out_tree_shadow_equals_the_alpha_tested_ray_cast(gl_ctx, beech):
    """The real beech (21k triangles, leaf cut-outs at cutoff 0.302) under a 50° sun, its
    shadow seen from 55 m above at 200×150. Measured (4 cascades of 2048², PCF 5×5 texels):
    shadowed fraction of the cards' footprint 0.798 vs Embree's 0.802 (1024² tiles 0.791,
    MSAA 4 0.789 vs 0.793), per-pixel agreement 0.986; the cards shadow all of it (1.0).
    Tolerances: mean 0.03, per pixel 0.95 (PCF blurs leaf edges)."""
    r = FrameRenderer(gl_ctx)
    try:
        ours, truth, cards = _shadow_maps(r, beech, RenderSettings(msaa=1, sky=False, lod=None))
    finally:
        r.release()
    assert np.isfinite(ours).all() and ours.min() > -0.01 and ours.max() < 1.02
    # the footprint: ground pixels the cards shadow (a superset of the leaves' shadow)
    foot = ~cards
    assert foot.sum() > 1500
    shadowed_ours = 1.0 - ours[foot].mean()
    shadowed_truth = 1.0 - truth[foot].mean()
    # the leaves' gaps let a fifth of the sun through: a card shadow (1.0) would fail below
    assert 0.5 < shadowed_truth < 0.9
    assert abs(shadowed_ours - shadowed_truth) < 0.03, (shadowed_ours, shadowed_truth)
    agree = np.mean((ours > 0.5) == truth)
    assert agree > 0.95, agree
    # open ground around the shadow is fully lit
    assert np.mean(ours[cards]) > 0.98


def test_mitsuba_path_integrator_shadow_rays_stop_at_transparent_masks():
    """Why the reference's leaf shadows were too dense: a fully transparent ``mask`` quad 1 m
    over a Lambertian ground under a sun from the zenith. The camera sees through it (the
    ground at ρ/π E everywhere is expected), but ``path``'s shadow rays stop at it; ``volpath``
    (null-BSDF-aware shadow rays) gives ρ/π E under the quad as well."""
    import mitsuba as mi

    from lumifolia.reference.variant import ensure_variant

    ensure_variant()

    def render(integrator: str) -> np.ndarray:
        leaf_bsdf = {"type": "mask", "opacity": {"type": "rgb", "value": [0.0] * 3}}
        leaf_bsdf["bsdf"] = {"type": "diffuse"}
        s = mi.load_dict(
            {
                "type": "scene",
                "integrator": {"type": integrator, "max_depth": 4},
                "sensor": {
                    "type": "perspective",
                    "fov": 40,
                    "to_world": mi.ScalarTransform4f().look_at(
                        origin=[0, 5, 0.01], target=[0, 0, 0], up=[0, 0, 1]
                    ),
                    "film": {"type": "hdrfilm", "width": 32, "height": 32},
                    "sampler": {"type": "independent", "sample_count": 4},
                },
                "sun": {"type": "directional", "direction": [0, -1, 0], "irradiance": 1.0},
                "ground": {
                    "type": "rectangle",
                    "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale(3),
                    "bsdf": {"type": "diffuse", "reflectance": RHO},
                },
                "leaf": {
                    "type": "rectangle",
                    "to_world": mi.ScalarTransform4f()
                    .translate([0, 1, 0])
                    .rotate([1, 0, 0], -90)
                    .scale(0.5),
                    "bsdf": leaf_bsdf,
                },
            }
        )
        return np.asarray(mi.render(s))[..., 0]

    lit = RHO / np.pi
    path, volpath = render("path"), render("volpath")
    assert abs(path[2, 2] - lit) < 0.01 * lit and abs(volpath[2, 2] - lit) < 0.01 * lit
    assert path[16, 16] < 0.01 * lit  # the shadow of a quad that is not there
    assert abs(volpath[16, 16] - lit) < 0.01 * lit
