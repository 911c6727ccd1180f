"""Far shadow casters (issue 12 item 3): a plant drawn beyond the near levels, as an impostor
in a far cascade, still shadows the ground under it as densely as the full mesh does.

Both views are measured against the same ground truth: the ground point under each pixel
tested towards the sun against the full tree with Embree (alpha-tested cut-outs). Near, the
tree is drawn and cast at level 0 in the first cascades; far, it is an impostor (level 2)
and its caster the cheap far caster (render/shadow_pass.FarCasterDrawer) in the last
cascade.
"""

from __future__ import annotations

import numpy as np
from baking import baked_scene
from render_standins import constant_sky, look_camera, make_sun, single_model_scene
from test_shadow_density import TERRAIN_CODE, _ground_points

from lumifolia.lod.check import forced
from lumifolia.lod.select import LodSettings
from lumifolia.render.frame import FrameRenderer
from lumifolia.render.settings import RenderSettings

W, H = 240, 180
E_SUN = 2.0
RHO = 0.3
SUN_EL = np.radians(45.0)
SUN_DIR = np.array([np.cos(SUN_EL) * 0.8, np.sin(SUN_EL), -np.cos(SUN_EL) * 0.6])


def _shadowed(fr, baked, cam, caster, lod):
    """(our shadowed fraction, the ray-cast one, pixels, level image) over the ground pixels
    of the tree's footprint (where its leaf cards would shadow)."""
    hdr = fr.render(baked, cam, W, H, RenderSettings(msaa=1, sky=False, lod=lod))
    levels = fr.level_image()
    ground = levels == TERRAIN_CODE
    vis = hdr.mean(axis=2)[ground] / (RHO / np.pi * E_SUN * SUN_DIR[1])
    pts = _ground_points(cam, W, H)[ground] + np.array([0.0, 1e-3, 0.0])
    dirs = np.tile(SUN_DIR, (len(pts), 1))
    truth = ~np.asarray(caster["alpha"].occluded(pts, dirs))
    foot = np.asarray(caster["cards"].occluded(pts, dirs))
    return 1.0 - vis[foot].mean(), 1.0 - truth[foot].mean(), int(foot.sum()), levels


def test_far_impostor_caster_shadows_like_the_near_mesh(gl_ctx, small_tree):
    """The 6 m broadleaf, its shadow seen from 14 m (level 0, cascade 0–1) and from 110 m
    through a 12° lens (about 70 px: an impostor, cascade 3 of a 4-cascade split over the
    300 m scene, 12 cm texels), there drawn by the cheap far caster (shadow_impostor.*: the
    one atlas view nearest the sun). Measured shadowed fraction of the footprint: near 0.716
    vs the ray cast's 0.714, far 0.683 vs 0.725 (the full 4-view impostor caster: 0.702).
    Tolerances: near 0.03, far 0.06 (the silhouette comes from one 64-px atlas view, up to
    ~13° off the sun, and its depth from the baked depth)."""
    from lumifolia.transfer.geometry import flatten
    from lumifolia.transfer.raycast import RayCaster, caster_for_model

    model, transfer = small_tree
    b = model.bounds
    crown = 0.5 * (b[0] + b[1])
    centre = crown - SUN_DIR * (crown[1] / SUN_DIR[1])
    flat = flatten(model)
    caster = {"alpha": caster_for_model(model), "cards": RayCaster(flat.positions, flat.faces)}
    sky = constant_sky((0.0, 0.0, 0.0), sun=make_sun(SUN_DIR, (E_SUN,) * 3))
    side = np.cross(SUN_DIR, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    near = look_camera(centre + side * 8.0 + np.array([0, 11.0, 0]), centre, fov=50, far=500.0)
    far = look_camera(centre + side * 100.0 + np.array([0, 45.0, 0]), centre, fov=12, far=500.0)
    scene = single_model_scene(model, sky, near, ground_half=150.0, ground_albedo=(RHO,) * 3)
    baked = baked_scene(scene, {model.name: transfer}, terrain_prt=False, levels=True, ctx=gl_ctx)
    fr = FrameRenderer(gl_ctx)
    try:
        ours_n, truth_n, px_n, lv_n = _shadowed(fr, baked, near, caster, forced(0))
        assert np.linalg.norm(centre - near.eye) < fr.stats.cascades[0].split_far
        ours_f, truth_f, px_f, lv_f = _shadowed(fr, baked, far, caster, LodSettings())
        cas_f = fr.stats.cascades
    finally:
        fr.release()
    plant_n = (lv_n < 3).sum()
    plant_f = (lv_f < 3).sum()
    assert (lv_n == 0).sum() > 0.9 * plant_n  # near: the full mesh
    assert (lv_f == 2).sum() > 0.9 * plant_f  # far: the impostor
    view_depth = np.linalg.norm(centre - far.eye)
    assert view_depth > cas_f[-2].split_far  # the shadow falls in the last cascade
    assert px_n > 3000 and px_f > 150
    assert 0.3 < truth_n < 0.95 and 0.3 < truth_f < 0.95
    assert abs(ours_n - truth_n) < 0.03
    assert abs(ours_f - truth_f) < 0.06
    assert abs(ours_f - ours_n) < 0.06
