"""The built-in scenes shipped in lumifolia/data/scenes."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from lumifolia.scene.types import Scene

DEFAULT_SCENE = "meadow.toml"


def shipped_scene_path(name: str) -> Path:
    """Path of a scene file shipped with the package ("meadow", "forest_100k", "grove")."""
    fname = name if name.endswith(".toml") else f"{name}.toml"
    return Path(str(resources.files("lumifolia") / "data" / "scenes" / fname))


def default_scene_path() -> Path:
    return shipped_scene_path(DEFAULT_SCENE)


def default_scene(**kwargs) -> Scene:
    """The default meadow: trees, shrubs and grass under the shipped real sky; camera "main"."""
    from lumifolia.scene.loader import load_scene

    return load_scene(default_scene_path(), **kwargs)


def resolve_scene(spec: str | Path | None) -> Path:
    """A scene argument: None → the default scene; a shipped scene name; or a file path."""
    if spec is None:
        return default_scene_path()
    p = Path(spec)
    if p.suffix != ".toml" or not p.exists():
        shipped = shipped_scene_path(str(spec))
        if shipped.is_file() and not p.exists():
            return shipped
    return p
