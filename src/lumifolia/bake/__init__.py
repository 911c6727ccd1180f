"""The bake: scene → BakedScene (PRT per species and level, terrain transfer, local
environments and clustering, impostor atlases), cached and resumable. See docs/bake.md.

    bake(scene, settings=BakeSettings(), *, progress=False, cache_dir=None) -> BakedScene
"""

from __future__ import annotations

from lumifolia.lazy_exports import lazy_exports

# imported on first use: every CLI command imports this package, and ``lumifolia --help``
# must not load the renderer, Numba or Mitsuba
__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "bake": "run",
    },
)

__all__ = ["bake"]
