"""Ground truth: the same scene path-traced with Mitsuba 3, image metrics, comparison scenes.

Entry points (docs/reference.md):

- ``export_scene(scene, camera, width, height, spp)`` → Mitsuba scene dict (``mi.load_dict``);
- ``render_reference(scene, camera, width, height, spp)`` → ReferenceResult (cached, resumable);
- ``compare(scene, camera, width, height, spp, out_dir)`` → metrics dict + files;
- ``lumifolia.reference.metrics``: FLIP (HDR/LDR), relMSE, SSIM, region luminance;
- ``lumifolia.reference.scenes.build(name)``: backlit-shrub, front-tree, stand, tiny.

Mitsuba is imported lazily, so importing this package is cheap.
"""

from __future__ import annotations

from lumifolia.reference.compare import compare
from lumifolia.reference.mitsuba_export import REGION_CODES, export_scene, load_mitsuba_scene
from lumifolia.reference.pathtrace import ReferenceResult, render_reference
from lumifolia.reference.variant import ensure_variant

__all__ = [
    "REGION_CODES",
    "ReferenceResult",
    "compare",
    "ensure_variant",
    "export_scene",
    "load_mitsuba_scene",
    "render_reference",
]
