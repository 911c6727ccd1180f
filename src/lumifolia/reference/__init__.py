"""Ground truth: the same scene path-traced with Mitsuba 3, image metrics, comparison scenes.

Entry points (docs/reference.md):

- ``export_scene(scene, camera, width, height, spp)`` → Mitsuba scene dict (``mi.load_dict``);
- ``render_reference(scene, camera, width, height, spp)`` → ReferenceResult (cached, resumable);
- ``lumifolia.reference.compare.compare(scene, camera, width, height, spp, out_dir)`` →
  metrics dict + files (a submodule's name, so not re-exported here);
- ``lumifolia.reference.metrics``: FLIP (HDR/LDR), relMSE, SSIM, region luminance;
- ``lumifolia.reference.scenes.build(name)``: backlit-shrub, front-tree, stand, tiny.

Mitsuba is imported lazily, so importing this package is cheap.
"""

from __future__ import annotations

from lumifolia.lazy_exports import lazy_exports

# imported on first use: every CLI command imports this package, and ``lumifolia --help``
# must not load the renderer, Numba or Mitsuba
__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "REGION_CODES": "mitsuba_export",
        "export_scene": "mitsuba_export",
        "load_mitsuba_scene": "mitsuba_export",
        "ReferenceResult": "pathtrace",
        "render_reference": "pathtrace",
        "ensure_variant": "variant",
    },
)


__all__ = [
    "REGION_CODES",
    "ReferenceResult",
    "ensure_variant",
    "export_scene",
    "load_mitsuba_scene",
    "render_reference",
]
