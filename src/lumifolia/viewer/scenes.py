"""Scene loading for the viewer and the bench: file/name → Scene → BakedScene (the bake's
cache makes the second start fast)."""

from __future__ import annotations

from pathlib import Path

from lumifolia.baked import BakedScene, BakeSettings
from lumifolia.errors import LumifoliaError
from lumifolia.scene.types import Scene


def load_view_scene(spec: str | Path | None) -> Scene:
    """Load a scene file or shipped name (None = the default meadow)."""
    from lumifolia.scene import load_scene
    from lumifolia.scene.default import resolve_scene

    path = resolve_scene(spec)
    if not Path(path).is_file():
        raise LumifoliaError(
            f"{path}: scene file not found (give a .toml file or a shipped scene name)"
        )
    return load_scene(path)


def view_bake_settings(envlight: bool = True, prt: bool = True) -> BakeSettings:
    """Draft PRT (the interactive cases; the frame's shader cost is the same as final); the
    relighting operator with local environments, so the time-of-day keys relight in well
    under a second."""
    changes: dict = {"local_env": envlight, "relight": envlight}
    if not prt:
        changes.update(prt_samples=0, terrain_prt=False)
    return BakeSettings.draft(**changes)


def bake_view_scene(scene: Scene, envlight: bool = True, prt: bool = True) -> BakedScene:
    from lumifolia.bake import bake

    return bake(scene, view_bake_settings(envlight, prt), progress=True)
