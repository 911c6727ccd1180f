"""Stroller camera and key handling, without a window."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.render.settings import RenderSettings
from lumifolia.scene.types import Camera, Terrain
from lumifolia.viewer.camera import StrollerCamera
from lumifolia.viewer.state import KEYMAP, ViewerState, help_lines


def _slope_terrain():
    # Height = 0.1·x on a 101×101 grid of 1 m spacing, origin (-50, -50): a plane.
    a = np.arange(101, dtype=np.float32)
    heights = np.tile(0.1 * (a - 50.0), (101, 1)).astype(np.float32)
    z = np.zeros((1, 3), np.float32)
    return Terrain(z, z, np.zeros((0, 3), np.int32), z, heights, np.array([-50.0, -50.0]), 1.0)


def test_walk_follows_terrain_at_eye_height():
    t = _slope_terrain()
    cam = StrollerCamera(
        position=np.array([0.0, 0.0, 0.0]), yaw=np.pi / 2, eye_height=1.6, speed=2.0
    )
    cam.snap(t)
    assert cam.position[1] == pytest.approx(1.6)
    for _ in range(50):  # 5 s east at 2 m/s → x = 10, ground 1.0 m
        cam.move(0.1, {"forward"}, t)
    assert cam.position[0] == pytest.approx(10.0, abs=1e-9)
    assert cam.position[1] == pytest.approx(1.0 + 1.6, abs=1e-6)
    # Looking down does not slow walking: motion stays horizontal.
    cam.pitch = -1.0
    cam.move(1.0, {"forward"}, t)
    assert cam.position[0] == pytest.approx(12.0, abs=1e-9)
    # Walking off the grid is stopped at its edge.
    cam.move(100.0, {"forward"}, t)
    assert cam.position[0] == pytest.approx(50.0) and cam.position[1] == pytest.approx(5.0 + 1.6)


def test_fly_moves_along_view_and_stays_above_ground():
    t = _slope_terrain()
    cam = StrollerCamera(position=np.array([0.0, 20.0, 0.0]), fly=True, speed=1.0, fly_factor=10.0)
    cam.pitch = np.radians(30.0)
    cam.move(1.0, {"forward"}, t)
    np.testing.assert_allclose(
        cam.position, [0.0, 20.0 + 5.0, -10.0 * np.cos(np.radians(30))], atol=1e-9
    )
    cam.pitch = np.radians(-89.0)
    cam.move(10.0, {"forward"}, t)
    assert cam.position[1] >= float(
        t.height_at(np.array([cam.position[0]]), np.array([cam.position[2]]))[0]
    )


def test_view_matrix_and_camera_round_trip():
    c = Camera(
        "c", eye=np.array([1.0, 2.0, 3.0]), target=np.array([4.0, 2.0, -1.0]), fov_y_deg=45.0
    )
    s = StrollerCamera.from_camera(c)
    back = s.to_camera()
    d0 = (c.target - c.eye) / np.linalg.norm(c.target - c.eye)
    np.testing.assert_allclose(back.target - back.eye, d0, atol=1e-9)
    v = s.view_matrix()
    # The target is straight ahead: on the view -z axis.
    p = v @ np.append(c.target, 1.0)
    np.testing.assert_allclose(p[:2], 0.0, atol=1e-9)
    assert p[2] < 0


def test_mouse_look_clamps_pitch():
    cam = StrollerCamera()
    cam.look(0.0, -1e6)
    assert cam.pitch == pytest.approx(np.radians(89.0))
    cam.look(np.pi / 2 / cam.mouse_sensitivity, 0)
    np.testing.assert_allclose(cam.forward()[[0, 2]] / np.cos(cam.pitch), [1.0, 0.0], atol=1e-9)


def test_keys_toggle_state_and_flags():
    st, cam = ViewerState(), StrollerCamera()
    base = RenderSettings()
    s = st.render_settings(base)
    assert s.mode == "full" and s.prt and s.shadows
    st.press("b")
    assert st.render_settings(base).mode == "baseline" and st.render_settings(base).shadows
    st.press("B")
    st.press("1")
    assert not st.render_settings(base).shadows
    st.press("L")
    assert st.lod_colors and st.render_settings(base).lod_colors
    st.press("RIGHT_BRACKET")
    assert st.render_settings(base).lod.quality == pytest.approx(1.5 * base.lod.quality)
    st.press("LEFT_BRACKET")
    st.press("F", cam)
    assert cam.fly
    sp = cam.speed
    st.press("EQUAL", cam)
    assert cam.speed == pytest.approx(2 * sp)
    st.press("W")
    assert st.moves == {"forward"}
    st.release("W")
    assert st.moves == set()
    st.press("P")
    assert st.screenshot_requested
    assert st.press("NOT_A_KEY") is None
    lines = help_lines()
    assert len(lines) == len(KEYMAP) + 1 and any("screenshot" in ln for ln in lines)
