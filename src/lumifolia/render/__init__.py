"""Real-time renderer (OpenGL 3.3+ through moderngl, headless via EGL).

    create_context()                          EGL standalone context (clear error if none)
    render_scene(scene, camera, w, h, settings) -> (H, W, 3) float32 HDR radiance
    RenderSettings                            mode full/baseline/depth and per-term switches
    auto_camera(bounds | scene)               a camera that frames a plant
    default_stage(sky=None, plant=None)       a procedural tree on a ground plane under the CC0 sky
    tonemap(hdr, ...), save_image(path, hdr)  ACES fit + sRGB; PNG (tone-mapped) / EXR (linear)
    FrameRenderer                             the frame orchestrator (keeps GPU resources)

See docs/render.md for the passes, the shading maths and measured numbers.
"""

from lumifolia.lazy_exports import lazy_exports

# tonemap is also a submodule's name: imported eagerly (numpy only) so it means the function
from lumifolia.render.tonemap import exposure_scale, tonemap

# imported on first use: every CLI command imports this package, and ``lumifolia --help``
# must not load the renderer, Numba or Mitsuba
__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "auto_camera": "camera",
        "create_context": "context",
        "shared_context": "context",
        "FrameRenderer": "frame",
        "default_renderer": "frame",
        "render_scene": "frame",
        "save_image": "image_io",
        "RenderSettings": "settings",
    },
)


def default_stage(sky=None, plant=None):  # noqa: ANN001, ANN201 - thin lazy wrapper
    """See :func:`lumifolia.render.stage.default_stage` (lazy: imports plants, skies)."""
    from lumifolia.render.stage import default_stage as _ds

    return _ds(sky=sky, plant=plant)


__all__ = [
    "FrameRenderer",
    "RenderSettings",
    "auto_camera",
    "create_context",
    "default_renderer",
    "default_stage",
    "exposure_scale",
    "render_scene",
    "save_image",
    "shared_context",
    "tonemap",
]
