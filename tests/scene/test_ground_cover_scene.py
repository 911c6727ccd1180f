"""``[ground_cover]`` in scene files: density per ground class, radius, checked fields."""

from __future__ import annotations

import numpy as np
import pytest

from envlight.standins import model_loader
from lumifolia.errors import InputFileError
from lumifolia.ground.classes import CLASS_INDEX
from lumifolia.ground.cover import CoverSettings, place_cover
from lumifolia.render.ground_cover import cover_settings
from lumifolia.scene.loader import load_scene

BASE = """[scene]
name = "cover"

[sky]
uniform = [1.0, 1.0, 1.0]

[terrain]
flat = { size = 100.0, spacing = 10.0, albedo = 0.2 }

[species.oak]
procedural = "broadleaf"

[[instances.generate]]
species = "oak"
count = 1
spacing = 8.0
seed = 1
"""


def _load(tmp_path, extra: str):
    f = tmp_path / "scene.toml"
    f.write_text(BASE + extra)
    return load_scene(f, model_loader=model_loader)


def test_scene_density_per_class_reaches_the_placement(tmp_path):
    s = _load(
        tmp_path,
        "\n[ground_cover]\nradius = 12.0\nfade_start = 8.0\nblades = 200\n"
        "density = { grass = 0.5, soil = 0.0 }\n",
    )
    cs = cover_settings(s)
    assert cs.radius == 12.0 and cs.fade_start == 8.0 and cs.blades == 200
    assert cs.density["grass"] == 0.5 and cs.density["soil"] == 0.0
    assert cs.density["forest_floor"] == CoverSettings().density["forest_floor"]  # kept

    def grass(x, z):
        w = np.zeros((np.asarray(x).size, 4))
        w[:, CLASS_INDEX["grass"]] = 1.0
        return w

    def flat(x, z):
        return np.zeros(np.asarray(x).shape)

    p = place_cover(np.zeros(3), cs, flat, lambda x, z: (flat(x, z), flat(x, z)), grass)
    assert p.matrices.shape[0] / (np.pi * 12.0**2) == pytest.approx(0.5, abs=0.06)


def test_no_table_keeps_the_defaults(tmp_path):
    assert cover_settings(_load(tmp_path, "")) == CoverSettings()


@pytest.mark.parametrize(
    "extra, problem",
    [
        ("radius = 0.5", "radius"),
        ("density = { lawn = 1.0 }", "lawn"),
        ("density = { grass = 1.5 }", "grass"),
        ("blades = 0", "blades"),
        ("colour = 3", "colour"),
    ],
)
def test_bad_fields_name_the_field(tmp_path, extra, problem):
    with pytest.raises(InputFileError, match=problem):
        _load(tmp_path, f"\n[ground_cover]\n{extra}\n")


def test_a_radius_over_the_instances_limit_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("LUMIFOLIA_MAX_INSTANCES", "100")
    from lumifolia.errors import LumifoliaError

    with pytest.raises(LumifoliaError, match="ground_cover"):
        _load(tmp_path, "\n[ground_cover]\nradius = 20.0\n")
