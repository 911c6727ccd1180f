"""Instancing (one draw call per part, per-instance transform and SH) and the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import moderngl
import numpy as np
from render_standins import (
    look_camera,
    project,
    quad_part,
    single_model_scene,
    sky_from_function,
    unoccluded_transfer,
)

from lumifolia import sh
from lumifolia.cli import main
from lumifolia.materials import Material
from lumifolia.plants.model import PlantModel
from lumifolia.render.settings import RenderSettings


def _yrot(angle, scale, t):
    m = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    m[:3, :3] = scale * np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    m[:3, 3] = t
    return m


def test_instances_in_one_draw_call_with_their_own_transform_and_environment(renderer, monkeypatch):
    """Three turned, scaled copies of a quad; each shows the SH irradiance of its own world normal
    from its own environment (env_sh), and the whole species is one draw call per part."""
    mat = Material(name="m", kind="other", base_color=np.array([0.5, 0.5, 0.5], np.float32))
    model = PlantModel(name="q", parts=[quad_part(mat, normal=(0, 0, 1), size=1.0)])
    angles = [0.0, 0.5, -0.6]
    transforms = np.stack(
        [
            _yrot(a, s, (x, 0, 0))
            for a, s, x in zip(angles, [1.0, 0.8, 1.2], [-1.6, 0.0, 1.6], strict=True)
        ]
    )
    sky = sky_from_function(lambda d: 1.0 + 0.7 * d[..., 0:1] * np.ones(3))
    order = 5
    envs = np.stack([sky.sh * f for f in (1.0, 2.0, 0.5)])  # per-instance local environments
    cam = look_camera((0.0, 0.0, 6.0), (0.0, 0.0, 0.0), fov=45)
    scene = single_model_scene(model, sky, cam, transforms=transforms.astype(np.float32))
    scene.env_sh = {"q": envs}
    calls = []
    orig = moderngl.VertexArray.render

    def counting(self, *a, **kw):
        calls.append(kw.get("instances", 1))
        return orig(self, *a, **kw)

    monkeypatch.setattr(moderngl.VertexArray, "render", counting)
    hdr = renderer.render(
        scene,
        cam,
        160,
        80,
        RenderSettings(msaa=1, sky=False, shadows=False),
        {"q": unoccluded_transfer(model, order)},
    )
    monkeypatch.setattr(moderngl.VertexArray, "render", orig)
    assert calls == [3]  # one part, three instances, one call
    px = project(cam, 160, 80, transforms[:, :3, 3])
    for i, (r, c) in enumerate(px):
        n = transforms[i, :3, :3] @ np.array([0.0, 0.0, 1.0])
        n /= np.linalg.norm(n)
        expected = 0.5 / np.pi * sh.irradiance(envs[i], n[None])[0]
        np.testing.assert_allclose(hdr[r, c], expected, rtol=5e-3)


def test_cli_render_png_json(tmp_path, capsys):
    out = tmp_path / "frame.png"
    code = main(
        [
            "render",
            "--plant",
            "shrub",
            "--width",
            "160",
            "--height",
            "120",
            "--no-prt",
            "--msaa",
            "1",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result) >= {"out", "width", "height", "mode", "seconds", "triangles", "instances"}
    assert result["width"] == 160 and result["instances"] == 1 and result["triangles"] > 1000
    from PIL import Image

    img = np.asarray(Image.open(out))
    assert img.shape == (120, 160, 3) and img.std() > 5  # not a blank frame


def test_cli_render_exr_baseline(tmp_path, capsys):
    from lumifolia.render.image_io import read_exr

    out = tmp_path / "frame.exr"
    assert (
        main(
            [
                "render",
                "--plant",
                "shrub",
                "--mode",
                "baseline",
                "--width",
                "80",
                "--height",
                "60",
                "--msaa",
                "1",
                "--out",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    hdr = read_exr(out)
    assert (
        hdr.shape == (60, 80, 3) and np.isfinite(hdr).all() and hdr.max() > 1.0
    )  # linear HDR (sun disk/sky)


def test_cli_errors_exit_2_without_traceback(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "lumifolia.cli", "render", "--out", str(tmp_path / "x.jpg")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr and ".png or .exr" in r.stderr
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "lumifolia.cli",
            "render",
            "--sky",
            str(tmp_path / "nope.hdr"),
            "--out",
            str(tmp_path / "x.png"),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr and "nope.hdr" in r.stderr


def test_render_memory_estimate_refused_up_front(tmp_path, monkeypatch, capsys):
    """A still whose estimated memory is over the limit is refused before any bake or GL
    work: exit 2, one line naming the size and the limit's variable, no file written."""
    from lumifolia.render.commands import frame_bytes

    assert frame_bytes(1000, 1000, 4) == 1000 * 1000 * (4 * 21 + 104)
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", "64")
    out = tmp_path / "big.png"
    rc = main(["render", "--width", "4096", "--height", "4096", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert "4096×4096" in err[0] and "LUMIFOLIA_MAX_MEMORY_MB" in err[0]
    assert not out.exists()
