"""Small scene files for the daylight tests: a few plants on flat ground under a physical sky
at Heidelberg (the shared DEM's place), so a bake takes seconds."""

from __future__ import annotations

from pathlib import Path

HEIDELBERG = (49.41, 8.69)


def write_scene(folder: Path, time: str, name: str = "daylight_test", species="shrub") -> Path:
    """A scene file whose [sky] physical names ``time``; returns its path."""
    lat, lon = HEIDELBERG
    text = f"""
[scene]
name = "{name}"

[sky]
physical = {{ latitude = {lat}, longitude = {lon}, time = "{time}" }}
sh_order = 4

[terrain]
flat = {{ size = 24.0, spacing = 3.0, albedo = 0.2 }}

[species.plant]
procedural = "{species}"

[[instances.generate]]
species = "plant"
count = 4
spacing = 2.0
seed = 1
rect = [-3.0, 3.0, -3.0, 3.0]

[cameras.main]
eye = [0.0, 6.0]
eye_height = 1.7
target = [0.0, 0.3, 0.0]
"""
    path = Path(folder) / f"{name}.toml"
    path.write_text(text)
    return path
