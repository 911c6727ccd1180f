"""Dense ground cover near the viewer (issue 14 item 3)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lumifolia.baked import BakedScene, BakeSettings
from lumifolia.ground.classes import CLASS_INDEX
from lumifolia.ground.cover import (
    CoverSettings,
    patch_model,
    place_cover,
)
from lumifolia.render.frame import FrameRenderer
from lumifolia.render.ground_cover import COVER_LEVEL, terrain_visibility
from lumifolia.render.settings import RenderSettings
from lumifolia.render.stage import ground_plane
from lumifolia.scene.types import Camera, Scene
from lumifolia.sky import skylight_from_image
from lumifolia.sky.types import Sun

W, H = 160, 120
LUM = np.array([0.2126, 0.7152, 0.0722])


def _flat(x, z):
    return np.zeros_like(np.asarray(x, np.float64))


def _no_slope(x, z):
    return _flat(x, z), _flat(x, z)


def _weights(name):
    def f(x, z):
        w = np.zeros((np.asarray(x).size, 4))
        w[:, CLASS_INDEX[name]] = 1.0
        return w

    return f


# --- patches and placement ----------------------------------------------------------------


def test_patch_holds_its_blades_within_its_cell():
    m = patch_model(0, blades=160, herbs=4)
    p = m.parts[0]
    assert p.material.kind == "leaf" and p.material.translucency > 0
    blades = 160
    assert p.n_triangles >= blades * 3  # 3 triangles a blade, plus the herbs
    base = p.positions[p.positions[:, 1] < 1e-6]
    # blade bases lie inside the 1 m cell (the tips lean out a little: tiles overlap)
    assert np.abs(base[:, [0, 2]]).max() <= 0.5 + 0.06
    assert 0.25 < p.positions[:, 1].max() < 0.45
    # the normals are unit and the palette colours plausible leaf albedos (< 0.25 in green)
    np.testing.assert_allclose(np.linalg.norm(p.normals, axis=1), 1.0, atol=1e-5)


def test_no_patch_beyond_the_radius_and_the_fade_ends_there():
    cs = CoverSettings(radius=12.0, fade_start=7.0)
    eye = np.array([3.3, 1.6, -2.7])
    p = place_cover(eye, cs, _flat, _no_slope, _weights("grass"))
    c = p.matrices[:, :3, 3]
    d = np.linalg.norm(c - eye, axis=1)
    assert d.max() < cs.radius
    # grass everywhere, density 1: every cell within the radius holds a patch
    disk = np.pi * (cs.radius**2 - eye[1] ** 2)  # the sphere of the radius cut by the ground
    assert p.matrices.shape[0] == pytest.approx(disk, rel=0.08)
    np.testing.assert_array_equal(p.fade[d <= cs.fade_start], 1.0)
    assert p.fade[d > cs.radius - 0.5].max() < 0.03  # smoothstep: 0.028 at 90 % of the band
    order = np.argsort(d)
    assert (np.diff(p.fade[order]) <= 1e-6).all()  # fades monotonically with distance


def test_a_camera_high_above_gets_no_cover():
    p = place_cover(
        np.array([0.0, 60.0, 0.0]), CoverSettings(), _flat, _no_slope, _weights("grass")
    )
    assert p.matrices.shape[0] == 0


def test_density_per_ground_class():
    cs = CoverSettings(radius=40.0, density={"grass": 1.0, "soil": 0.15, "rock": 0.0})
    eye = np.zeros(3)
    n_grass = place_cover(eye, cs, _flat, _no_slope, _weights("grass")).matrices.shape[0]
    n_soil = place_cover(eye, cs, _flat, _no_slope, _weights("soil")).matrices.shape[0]
    n_rock = place_cover(eye, cs, _flat, _no_slope, _weights("rock")).matrices.shape[0]
    assert n_soil / n_grass == pytest.approx(0.15, abs=0.02)
    assert n_rock == 0
    # blades per square metre where the cover is whole
    blades = cs.blades * n_grass / (np.pi * cs.radius**2)
    assert blades == pytest.approx(cs.blades, rel=0.08)


def test_cells_keep_their_patch_as_the_eye_moves():
    cs = CoverSettings()
    a = place_cover(np.array([0.0, 1.6, 0.0]), cs, _flat, _no_slope, _weights("soil"))
    b = place_cover(np.array([0.4, 1.6, -0.3]), cs, _flat, _no_slope, _weights("soil"))

    def key(p):
        c = p.matrices[:, :3, 3]
        return {
            (round(float(x), 3), round(float(z), 3)): (int(v), int(t))
            for (x, _, z), v, t in zip(c, p.variant, p.turn)
        }

    ka, kb = key(a), key(b)
    common = set(ka) & set(kb)
    assert len(common) > 0.8 * len(ka)
    assert all(ka[k] == kb[k] for k in common)  # same variant, same turn: nothing crawls


def test_patches_follow_the_slope():
    cs = CoverSettings(radius=5.0)

    def tilted(x, z):
        return 0.3 * np.asarray(x, np.float64)

    def grad(x, z):
        return np.full(np.asarray(x).shape, 0.3), np.zeros(np.asarray(x).shape)

    p = place_cover(np.zeros(3), cs, tilted, grad, _weights("grass"))
    m = p.matrices.astype(np.float64)
    # a patch corner (0.5, 0, 0.5) lands on the plane y = 0.3 x
    corner = m @ np.array([0.5, 0.0, 0.5, 1.0])
    np.testing.assert_allclose(corner[:, 1], 0.3 * corner[:, 0], atol=1e-5)


# --- rendered -----------------------------------------------------------------------------


def _sky(value=0.3, elevation=35.0):
    sky = skylight_from_image(np.full((64, 128, 3), value, np.float32), sh_order=3)
    e, r = np.radians(elevation), np.radians(0.27)
    sun = Sun(
        direction=np.array([0.6 * np.cos(e), np.sin(e), -0.8 * np.cos(e)]),
        irradiance=np.full(3, 3.0),
        angular_radius=r,
        solid_angle=2 * np.pi * (1 - np.cos(r)),
    )
    return replace(sky, sun=sun)


@pytest.fixture(scope="module")
def frame(gl_ctx):
    r = FrameRenderer(gl_ctx)
    yield r
    r.release()


@pytest.fixture(scope="module")
def meadow():
    cs = CoverSettings(radius=10.0, fade_start=6.0, variants=2)
    scene = Scene("cover", _sky(), ground_plane(60.0, cells=24), [], {}, meta={"ground_cover": cs})
    return BakedScene(scene, BakeSettings(sh_order=3, terrain_prt=False, lod=False), {}), cs


def _ground_distance(cam: Camera) -> np.ndarray:
    """(H, W) horizontal distance at which each pixel's ray meets the ground y = 0."""
    from lumifolia.render.camera import camera_matrices

    view, proj = camera_matrices(cam, W / H)
    inv = np.linalg.inv(proj @ view)
    ys, xs = np.mgrid[0:H, 0:W]
    ndc = np.stack(
        [(xs + 0.5) / W * 2 - 1, 1 - (ys + 0.5) / H * 2, np.ones_like(xs), np.ones_like(xs)], -1
    )
    far = ndc @ inv.T
    d = far[..., :3] / far[..., 3:] - cam.eye
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    t = np.where(d[..., 1] < 0, cam.eye[1] / np.maximum(-d[..., 1], 1e-9), np.inf)
    return t * np.hypot(d[..., 0], d[..., 2])


def test_cover_is_drawn_near_and_nowhere_beyond_its_radius(frame, meadow):
    baked, cs = meadow
    eye = np.array([0.0, 1.6, 0.0])
    cam = Camera("c", eye=eye, target=np.array([0.0, 0.2, -10.0]), fov_y_deg=50, far=300)
    rs = RenderSettings(msaa=1, shadow_map_size=512, lod=None, ground_detail=True)
    off = frame.render(baked, cam, W, H, rs)
    on = frame.render(baked, cam, W, H, rs.with_(ground_cover=True))
    lv = frame.level_image()
    dist = _ground_distance(cam)
    cover = lv == COVER_LEVEL
    # blades up to 0.38 m tall seen from 1.6 m: a blade at d hides ground out to 1.31 d
    assert dist[cover].max() < 1.31 * (cs.radius + 0.71)
    near = (dist > 2.5) & (dist < cs.fade_start * 0.8)
    print("near coverage", cover[near].mean())
    assert cover[near].mean() > 0.3  # the near ground is mostly blades
    far = dist > 1.31 * (cs.radius + 0.71)
    assert far.sum() > 200
    # beyond: the plain ground material (lit as a sward while the cover is on: the same
    # frame as a cover of density 0, which places nothing)
    empty = replace(cs, density={k: 0.0 for k in cs.density})
    bare = replace(baked, scene=replace(baked.scene, meta={"ground_cover": empty}))
    none = frame.render(bare, cam, W, H, rs.with_(ground_cover=True))
    np.testing.assert_array_equal(on[far], none[far])
    # no edge: the mean brightness with and without cover agrees near and where it ends
    for band in (near, (dist > cs.fade_start) & (dist < cs.radius)):
        ratio = (on[band] @ LUM).mean() / (off[band] @ LUM).mean()
        assert 0.8 < ratio < 1.15, ratio


def test_cover_receives_the_sun_through_the_leaf_model(frame, meadow):
    """Lit from behind the blades transmit: looking towards the sun, the cover is brighter
    with translucency on than off (the same leaf model as the plants)."""
    baked, cs = meadow
    sun = baked.scene.sky.sun.direction
    eye = np.array([0.0, 1.6, 0.0])
    look = np.array([sun[0], 0.0, sun[2]])
    look /= np.linalg.norm(look)
    cam = Camera("c", eye=eye, target=eye + 6 * look - np.array([0, 1.4, 0]), fov_y_deg=40)
    rs = RenderSettings(msaa=1, shadow_map_size=512, lod=None, ground_cover=True, sky=False)
    lit = frame.render(baked, cam, W, H, rs)
    cover = frame.level_image() == COVER_LEVEL
    dark = frame.render(baked, cam, W, H, rs.with_(translucency=False))
    assert cover.mean() > 0.2
    assert (lit[cover] @ LUM).mean() > 1.1 * (dark[cover] @ LUM).mean()


def test_terrain_visibility_of_open_ground_is_one_and_follows_the_baked_transfer():
    from lumifolia import sh

    t = ground_plane(10.0, cells=4)
    scene = Scene("v", _sky(), t, [], {})
    open_b = BakedScene(scene, BakeSettings(sh_order=3, terrain_prt=False, lod=False), {})
    np.testing.assert_array_equal(terrain_visibility(open_b), 1.0)
    tt = sh.clamped_cosine_coeffs(t.normals.astype(np.float64), 3).astype(np.float32)
    tt[: tt.shape[0] // 2] *= 0.5  # half the sky hidden for the first half of the vertices
    half = replace(open_b, terrain_transfer=tt)
    v = terrain_visibility(half)
    np.testing.assert_allclose(v[: tt.shape[0] // 2], 0.5, atol=1e-5)
    np.testing.assert_allclose(v[tt.shape[0] // 2 :], 1.0, atol=1e-5)


def test_terrain_visibility_when_sky_and_transfer_orders_differ():
    """A relit bake: the terrain transfer at order 3, the new sky's SH at order 2."""
    from lumifolia import sh

    t = ground_plane(10.0, cells=4)
    sky = _sky()
    low = replace(sky, sh=np.asarray(sky.sh)[:4], sh_order=2)
    tt = sh.clamped_cosine_coeffs(t.normals.astype(np.float64), 3).astype(np.float32)
    b = BakedScene(Scene("v", low, t, [], {}), BakeSettings(sh_order=3, lod=False), {}, None, tt)
    np.testing.assert_allclose(terrain_visibility(b), 1.0, atol=1e-5)


# --- level of detail: rings of fewer, wider blades outwards ----------------------------------


def test_rings_hold_their_densities_and_millions_fit_the_disk():
    cs = CoverSettings()  # the defaults: 30 m, 960 / 720 / 240 blades per m²
    eye = np.array([0.0, 1.6, 0.0])
    p = place_cover(eye, cs, _flat, _no_slope, _weights("grass"))
    keep = np.array([k for k, _, _ in cs.ring_patches()])
    assert list(keep) == [960, 720, 240]
    assert [s for _, _, s in cs.ring_patches()] == [2, 1, 1]  # one triangle a blade beyond 7.5 m
    d = np.linalg.norm(p.matrices[:, :3, 3] - eye, axis=1)
    edges = np.array([r[0] for r in cs.rings]) * cs.radius
    # each cell's ring follows its distance (edges jittered by at most 0.75 m per cell)
    lo = np.concatenate([[0.0], edges[:-1]])[p.ring]
    assert (d > lo - 0.76).all() and (d < edges[p.ring] + 0.76).all()
    blades = keep[p.ring].sum()
    annuli = np.pi * np.diff(np.concatenate([[0.0], edges]) ** 2)
    assert blades == pytest.approx((annuli * keep).sum(), rel=0.08)
    print("blades within", cs.radius, "m:", blades)
    assert blades > 1_000_000  # issue 14: "millions of blades within a few tens of metres"


def test_ring_patches_are_nested_and_keep_the_blades_cover():
    """Ring k's patch is the first blades of the densest one (a cell changing ring keeps its
    other blades), widened so that Σ width × height per m² stays the base patch's where the
    density is lower (the sward BRDF was measured on the base patch)."""
    cs = CoverSettings()
    full = patch_model(0, cs.blades_max(), 0, cs.seed)

    def area(part):  # one-sided blade area: Σ over the triangles
        p = part.positions[part.faces].astype(np.float64)
        return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()

    base = area(patch_model(0, cs.blades_max(), 0, cs.seed, cs.blades, 1.0, 2).parts[0])
    for (keep, width, segments), (_, m, *_) in zip(cs.ring_patches(), cs.rings):
        ring = patch_model(0, cs.blades_max(), 0, cs.seed, keep, width, segments).parts[0]
        per = 2 * segments + 1
        tips = ring.positions.reshape(keep, per, 3)[:, -1]
        full_tips = full.parts[0].positions.reshape(cs.blades_max(), 5, 3)[:keep, -1]
        np.testing.assert_allclose(tips, full_tips, atol=1e-6)  # the same blades
        a = area(ring)
        print(f"ring x{m}: {keep} blades, {segments} segments, {a:.4f} m² (base {base:.4f})")
        if m <= 1.0:
            assert a == pytest.approx(base, rel=0.15)  # fewer blades, as much cover
        else:
            assert a > 1.2 * base  # nearer: more blades, more cover


# --- the cover's own program (cover.vert / cover.frag: the light per vertex) -----------------


@pytest.mark.parametrize("elevation", [8.0, 40.0])
def test_per_vertex_program_lights_the_cover_as_the_forward_program(frame, meadow, elevation):
    """Same leaf light (Schlick, translucency, shadows, PRT): the cover's mean radiance through
    its own per-vertex program within 5 % of the forward pass's per-fragment one; its
    self-shadowing darkens a low sun's cover more than a high one's."""
    baked, cs = meadow
    e = np.radians(elevation)
    sun = replace(
        baked.scene.sky.sun, direction=np.array([0.6 * np.cos(e), np.sin(e), -0.8 * np.cos(e)])
    )
    b = replace(baked, scene=replace(baked.scene, sky=replace(baked.scene.sky, sun=sun)))
    cam = Camera(
        "c", eye=np.array([0.0, 1.6, 0.0]), target=np.array([0.0, 0.2, -10.0]), fov_y_deg=50
    )
    rs = RenderSettings(msaa=1, shadow_map_size=512, lod=None, ground_cover=True, sky=False)
    means = {}
    for name, per_vertex, shadow in (
        ("fwd", False, False),
        ("pv", True, False),
        ("ss", True, True),
    ):
        frame.ground.cover_per_vertex = per_vertex
        frame.render(b, cam, W, H, rs)
        c = frame.ground.cover
        c.self_shadow = shadow
        img = frame.render(b, cam, W, H, rs)
        assert c.per_vertex == per_vertex
        cover = frame.level_image() == COVER_LEVEL
        assert cover.mean() > 0.2
        means[name] = (img[cover] @ LUM).mean()
    frame.ground.cover_per_vertex, c.self_shadow = True, True
    print(elevation, means)
    assert means["pv"] == pytest.approx(means["fwd"], rel=0.05)
    drop = means["ss"] / means["pv"]
    assert 0.5 < drop < 0.98
    if elevation < 10.0:
        assert drop < 0.85  # a low sun reaches few blades' lower halves


def test_per_vertex_air_at_two_segments_equals_sixteen(frame, meadow, monkeypatch):
    """The cover's program evaluates the aerial perspective once per vertex at 2 segments
    (COVER_AERIAL_STEPS) instead of aerial.glsl's 16: within the cover's radius the air's
    density hardly changes along a ray, so both agree. Air 2000 × the default's (visibility
    ≈ 11 m) so that it changes the cover by far more than the tolerance."""
    from lumifolia.atmosphere import atmosphere_from_turbidity
    from lumifolia.render import forward_pass

    thin = atmosphere_from_turbidity(3.0)
    thick = replace(
        thin,
        rayleigh=2000 * thin.rayleigh,
        mie_scattering=2000 * thin.mie_scattering,
        mie_extinction=2000 * thin.mie_extinction,
    )
    monkeypatch.setattr(forward_pass, "scene_atmosphere", lambda scene: thick)
    baked, cs = meadow
    # a fresh scene object: the forward pass keys its cached air on the scene
    b = replace(baked, scene=replace(baked.scene))
    cam = Camera(
        "c", eye=np.array([0.0, 1.6, 0.0]), target=np.array([0.0, 0.2, -10.0]), fov_y_deg=50
    )
    rs = RenderSettings(msaa=1, shadow_map_size=512, lod=None, ground_cover=True, sky=False)
    out = {}
    for steps in (16, 2, None):
        frame.render(b, cam, W, H, rs.with_(aerial=steps is not None))
        frame.ground.cover.aerial_steps = steps or 2
        img = frame.render(b, cam, W, H, rs.with_(aerial=steps is not None))
        cover = frame.level_image() == COVER_LEVEL
        assert cover.mean() > 0.2
        out[steps] = img
    frame.ground.cover.aerial_steps = 2
    both = cover & (out[16] @ LUM > 0)
    a, b16, none = (out[k][both] @ LUM for k in (2, 16, None))
    print("air / none", a.mean() / none.mean(), "2 / 16 segments", a.mean() / b16.mean())
    assert abs(a.mean() / none.mean() - 1.0) > 0.1  # the air shows
    np.testing.assert_allclose(a, b16, rtol=2e-3, atol=1e-6)


def test_density_follows_the_scenes_land_cover_raster():
    """Issue 14 item 3 "density from the scene (per land-cover class)": on the example
    landscape (Heidelberg DEM, its land-cover raster → Terrain.ground_weights) the cells that
    hold a patch are, per class, the scene's density of that class."""
    from pathlib import Path

    from lumifolia.render.ground_cover import CoverGround
    from lumifolia.terrain import load_terrain

    root = Path(__file__).resolve().parents[2]
    names = {1: "grass", 2: "soil", 3: "rock", 4: "forest_floor"}
    legend = {k: np.full(3, 0.1 * k, np.float32) for k in names}
    t = load_terrain(
        root / "src/lumifolia/data/scenes/terrain/heidelberg_2km.tif",
        land_cover=root / "examples/landscape/landcover.tif",
        legend=legend,
        land_cover_classes=names,
    )
    ground = CoverGround(t)
    density = {"grass": 0.9, "soil": 0.15, "rock": 0.0, "forest_floor": 0.35}
    cs = CoverSettings(radius=200.0, fade_start=150.0, density=density)
    got = {k: [0, 0] for k in density}  # class → (cells, cells with a patch)
    for fx, fz in ((0.3, 0.3), (0.7, 0.3), (0.3, 0.7), (0.7, 0.7), (0.5, 0.5)):
        x = t.origin[0] + fx * t.spacing * (t.heights.shape[1] - 1)
        z = t.origin[1] + fz * t.spacing * (t.heights.shape[0] - 1)
        eye = np.array([x, float(t.height_at(np.array([x]), np.array([z]))[0]) + 1.6, z])
        p = ground.place(eye, cs)
        placed = {(round(float(a), 3), round(float(b), 3)) for a, b in p.matrices[:, [0, 2], 3]}
        # every cell of the disk, as place_cover sees it
        ix, iz = np.meshgrid(
            np.arange(np.floor(x - 200), np.ceil(x + 200)),
            np.arange(np.floor(z - 200), np.ceil(z + 200)),
        )
        cx, cz = ix.ravel() + 0.5, iz.ravel() + 0.5
        h = t.height_at(cx, cz)
        on = np.isfinite(h) & (np.hypot(np.hypot(cx - x, cz - z), eye[1] - np.nan_to_num(h)) < 200)
        cx, cz = cx[on], cz[on]
        w = ground.weights_at(cx, cz)
        has = np.array([(round(a, 3), round(b, 3)) in placed for a, b in zip(cx, cz)])
        for name, k in CLASS_INDEX.items():
            pure = w[:, k] > 0.97
            got[name][0] += int(pure.sum())
            got[name][1] += int(has[pure].sum())
    print({k: (n, round(m / max(n, 1), 3)) for k, (n, m) in got.items()})
    for name, (n, m) in got.items():
        if n < 2000:
            continue  # too few pure cells of this class here to measure
        assert m / n == pytest.approx(density[name], abs=0.03), name
    assert sum(n >= 2000 for n, _ in got.values()) >= 2  # grass and forest at least


def test_folded_irradiance_equals_the_per_vertex_prt(frame, meadow):
    """The cover's own program reads each vertex's irradiance folded with the instance's turn of
    the sky (cover_irradiance: 4 texels) instead of the PRT's 36: the same light."""
    baked, cs = meadow
    cam = Camera(
        "c", eye=np.array([0.0, 1.6, 0.0]), target=np.array([0.0, 0.2, -10.0]), fov_y_deg=50
    )
    rs = RenderSettings(msaa=1, shadow_map_size=512, lod=None, ground_cover=True, sky=False)
    frame.render(baked, cam, W, H, rs)
    c = frame.ground.cover
    out = {}
    for folded in (True, False):
        c.precomputed = folded
        out[folded] = frame.render(baked, cam, W, H, rs)
    c.precomputed = True
    cover = frame.level_image() == COVER_LEVEL
    assert cover.mean() > 0.2
    a, b = (out[k][cover] @ LUM for k in (True, False))
    print("folded / prt", a.mean() / b.mean())
    np.testing.assert_allclose(a, b, rtol=1e-3, atol=1e-5)


def test_cover_radiance_stays_within_its_vertices_light_at_msaa(frame, meadow):
    """At MSAA 4 a blade (a sliver a pixel wide) covers samples of pixels whose centre lies
    outside it; its per-vertex light must be read inside the blade (centroid), not
    extrapolated to the pixel centre: before, the default meadow's frame held negative and
    10³-fold pixels. Every cover pixel stays within [0, the brightest lit leaf's radiance]:
    sun 3 × (the top layer + albedo) plus the sky, well below 3."""
    baked, cs = meadow
    cam = Camera(
        "c", eye=np.array([0.0, 1.6, 0.0]), target=np.array([0.0, 0.2, -10.0]), fov_y_deg=50
    )
    rs = RenderSettings(msaa=4, shadow_map_size=512, lod=None, ground_cover=True, sky=False)
    img = frame.render(baked, cam, W, H, rs)
    cover = frame.level_image() == COVER_LEVEL
    assert cover.mean() > 0.2
    px = img[cover][:, :3]
    assert np.isfinite(px).all()
    print("cover radiance min / max", px.min(), px.max())
    assert px.min() >= -1e-4 and px.max() < 3.0
