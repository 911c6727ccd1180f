"""Our equirect convention vs Mitsuba's envmap: one bright pixel lights from its direction."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.reference import envmap as E
from lumifolia.reference import mitsuba_export as X
from lumifolia.reference import primitives as P
from lumifolia.scene.types import Camera
from lumifolia.sky import mapping

H, W = 16, 32


def _eval_env(mi, img: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    import drjit as dr

    emitter = mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(E.to_mitsuba_envmap(img))})
    si = dr.zeros(mi.SurfaceInteraction3f, dirs.shape[0])
    si.wi = mi.Vector3f(*(-dirs.T.astype(np.float32)))
    return np.array(emitter.eval(si)).T


@pytest.mark.parametrize("row,col", [(5, 21), (2, 3), (9, 16), (12, 30)])
def test_one_bright_pixel_keeps_direction_and_energy(mi, row, col):
    img = np.zeros((H, W, 3), np.float32)
    img[row, col] = 100.0
    fh, fw = 8 * H, 8 * W
    d = mapping.pixel_directions(fw, fh).reshape(-1, 3)
    om = np.broadcast_to(mapping.pixel_solid_angles(fw, fh), (fh, fw)).reshape(-1)
    L = _eval_env(mi, img, d)[:, 0]
    energy = float((L * om).sum())
    expected = 100.0 * float(mapping.pixel_solid_angles(W, H)[row, 0])
    assert energy == pytest.approx(expected, rel=0.03)
    mean = (L[:, None] * om[:, None] * d).sum(0)
    mean /= np.linalg.norm(mean)
    want = mapping.pixel_directions(W, H)[row, col]
    # bilinear resampling spreads the pixel symmetrically: the centroid stays within the pixel
    assert np.degrees(np.arccos(np.clip(mean @ want, -1, 1))) < 2.0


def test_passing_our_map_unchanged_would_rotate_the_sky(mi):
    """Pins the half-turn found in Mitsuba 3.9 (why envmap.py resamples)."""
    import drjit as dr

    img = np.zeros((H, W, 3), np.float32)
    img[5, 21] = 100.0
    raw = mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(img)})
    d = mapping.pixel_directions(W, H)[5, 21]
    si = dr.zeros(mi.SurfaceInteraction3f, 2)
    si.wi = mi.Vector3f(*(-np.stack([d, d * [-1, 1, -1]]).T.astype(np.float32)))
    L = np.array(raw.eval(si)).T[:, 0]
    assert L[0] < 1.0 and L[1] > 10.0


def test_bright_pixel_lights_planes_from_its_direction(mi):
    """One bright pixel east-ish lights a plane facing east and leaves one facing west dark;
    a horizontal plane gets ρ/π · L Ω · cos(zenith)."""
    row, col = 4, 24  # u = 0.78 → azimuth ≈ 101° (east), elevation ≈ 34°
    img = np.zeros((H, W, 3), np.float32)
    img[row, col] = 200.0
    d = mapping.pixel_directions(W, H)[row, col]
    e_pix = 200.0 * float(mapping.pixel_solid_angles(W, H)[row, 0])
    rho = 0.5
    results = {}
    for name, normal, eye in [
        ("up", [0, 1, 0], [0.0, 3.0, 0.5]),
        ("east", [1, 0, 0], [3.0, 0.5, 0.0]),
        ("west", [-1, 0, 0], [-3.0, 0.5, 0.0]),
    ]:
        terrain = P.flat_terrain(4.0, (rho, rho, rho))
        n = np.asarray(normal, np.float64)
        if name != "up":  # rotate the flat terrain about z so its normal becomes ±x
            s = -1.0 if name == "east" else 1.0
            rot = np.array([[0, -s, 0], [s, 0, 0], [0, 0, 1]], np.float64)
            terrain.positions = (terrain.positions @ rot.T).astype(np.float32)
            terrain.normals = np.tile(n.astype(np.float32), (len(terrain.positions), 1))
        cam = Camera("c", eye=np.array(eye), target=np.zeros(3), fov_y_deg=10)
        scene = P.single_object_scene([], P.skylight(img), cam, terrain=terrain)
        mscene = mi.load_dict(X.export_scene(scene, cam, 16, 16, spp=64))
        results[name] = (
            np.array(mi.render(mscene, spp=256))[..., 0].mean(),
            max(float(n @ d), 0.0),
        )
    for name, (value, cos) in results.items():
        expected = rho / np.pi * e_pix * cos
        assert value == pytest.approx(expected, rel=0.04, abs=1e-4), name
    assert results["west"][0] < 1e-4 < results["east"][0]
