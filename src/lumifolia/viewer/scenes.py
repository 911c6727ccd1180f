"""Scene loading for the viewer and the bench: file/name → Scene with local environments."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from lumifolia.errors import LumifoliaError
from lumifolia.scene.types import Scene

log = logging.getLogger(__name__)


def load_view_scene(spec: str | Path | None, envlight: bool = True, order: int = 5) -> Scene:
    """Load a scene file or shipped name (None = default) and fill ``env_sh`` (cached stage)."""
    from lumifolia.scene import load_scene
    from lumifolia.scene.default import resolve_scene

    path = resolve_scene(spec)
    if not Path(path).is_file():
        raise LumifoliaError(
            f"{path}: scene file not found (give a .toml file or a shipped scene name)"
        )
    scene = load_scene(path)
    if envlight and scene.env_sh is None:
        try:
            from lumifolia.envlight import prepare_scene_lighting
        except ImportError:
            print(
                "lumifolia: local environments unavailable; plants see the open sky",
                file=sys.stderr,
            )
            return scene
        prepare_scene_lighting(scene, order=order)
    return scene
