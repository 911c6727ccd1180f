"""The bake: scene → BakedScene (PRT per species and level, terrain transfer, local
environments and clustering, impostor atlases), cached and resumable. See docs/bake.md.

    bake(scene, settings=BakeSettings(), *, progress=False, cache_dir=None) -> BakedScene
"""

from __future__ import annotations

from lumifolia.bake.run import bake

__all__ = ["bake"]
