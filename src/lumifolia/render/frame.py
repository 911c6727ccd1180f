"""The frame orchestrator: shadow pass → forward pass → sky pass into the HDR target.

``FrameRenderer`` holds the passes and the GPU copy of the last scene, and only
sequences them; each pass owns its program and resources. ``render_scene`` is the
one-call entry point (HDR radiance back as numpy).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import moderngl
import numpy as np

from lumifolia.render.camera import camera_matrices, scene_bounds
from lumifolia.render.cascades import Cascade, fit_cascades
from lumifolia.render.context import check_gl_error, shared_context
from lumifolia.render.environment import ambient_irradiance
from lumifolia.render.forward_pass import ForwardPass, FrameLights
from lumifolia.render.scene_gpu import SceneGPU
from lumifolia.render.settings import RenderSettings
from lumifolia.render.shadow_pass import DepthDrawer, ShadowPass
from lumifolia.render.sky_pass import SkyPass
from lumifolia.render.targets import HdrTarget
from lumifolia.render.tonemap_pass import TonemapPass
from lumifolia.render.transfers import terrain_transfer_for, transfers_for
from lumifolia.scene.types import Camera, Scene
from lumifolia.transfer.types import Transfer

log = logging.getLogger(__name__)


@dataclass
class FrameStats:
    triangles: int
    instances: int
    cascades: list[Cascade]


class FrameRenderer:
    """Sequences the passes for one frame; keeps GPU resources of the current scene."""

    def __init__(self, ctx: moderngl.Context | None = None):
        self.ctx = ctx if ctx is not None else shared_context()
        self.depth = DepthDrawer(self.ctx)
        self.forward = ForwardPass(self.ctx)
        self.sky = SkyPass(self.ctx)
        self.tonemap = TonemapPass(self.ctx)
        self.white = self.ctx.texture((1, 1), 4, np.ones(4, np.float32).tobytes(), dtype="f4")
        self._shadow: ShadowPass | None = None
        self._target: HdrTarget | None = None
        self._gpu: SceneGPU | None = None
        self._gpu_key: tuple | None = None
        self.stats: FrameStats | None = None

    # --- resources --------------------------------------------------------------------

    def prepare(
        self,
        scene: Scene,
        settings: RenderSettings,
        transfers: dict[str, Transfer | None] | None = None,
    ) -> SceneGPU:
        """Upload ``scene`` once (re-used while the same scene object and transfers come back)."""
        if transfers is None:
            transfers = transfers_for(scene, settings)
        key = (
            id(scene),
            tuple(sorted((k, id(v)) for k, v in transfers.items())),
            settings.terrain_prt,
        )
        if self._gpu is not None and self._gpu.scene is scene and self._gpu_key == key:
            return self._gpu
        if self._gpu is not None:
            self._gpu.release()
        t_transfer = terrain_transfer_for(scene, settings) if scene.terrain is not None else None
        self._gpu = SceneGPU(self.ctx, scene, transfers, t_transfer, settings.sh_order)
        self._gpu_key = key
        check_gl_error(self.ctx, "uploading the scene")
        return self._gpu

    def _target_for(self, width: int, height: int, samples: int) -> HdrTarget:
        t = self._target
        if (
            t is None
            or t.size != (width, height)
            or t.samples != min(samples, max(self.ctx.max_samples, 1))
        ):
            if t is not None:
                t.release()
            self._target = HdrTarget(self.ctx, width, height, samples)
        return self._target

    def _shadow_for(self, tile: int) -> ShadowPass:
        if self._shadow is None or self._shadow.tile_size != tile:
            if self._shadow is not None:
                self._shadow.release()
            self._shadow = ShadowPass(self.ctx, tile, self.depth)
        return self._shadow

    # --- the frame --------------------------------------------------------------------

    def draw(
        self,
        scene: Scene,
        camera: Camera,
        width: int,
        height: int,
        settings: RenderSettings | None = None,
        transfers: dict[str, Transfer | None] | None = None,
    ) -> HdrTarget:
        """Render one frame into the HDR target (left on the GPU; ``.read()`` fetches it)."""
        settings = (settings or RenderSettings()).validated()
        gpu = self.prepare(scene, settings, transfers)
        aspect = width / height
        view, proj = camera_matrices(camera, aspect)
        view_proj = proj @ view
        target = self._target_for(width, height, settings.msaa)
        if settings.mode == "depth":
            target.begin()
            self.ctx.enable(moderngl.DEPTH_TEST)
            self.depth.draw(gpu, view_proj, self.white)
            self.stats = FrameStats(gpu.n_triangles, gpu.n_instances, [])
            return target

        sun = scene.sky.sun
        lit = (
            sun is not None
            and float(np.sum(sun.irradiance)) > 0.0
            and sun.direction[1] > -np.sin(sun.angular_radius)
        )
        cascades: list[Cascade] = []
        atlas = None
        if lit and settings.shadows:
            box = scene_bounds(scene)
            far = settings.shadow_distance
            if far is None:
                corners = np.array(
                    [
                        [box[i, 0], box[j, 1], box[k, 2]]
                        for i in (0, 1)
                        for j in (0, 1)
                        for k in (0, 1)
                    ]
                )
                far = float(np.max(np.linalg.norm(corners - np.asarray(camera.eye), axis=1)))
            far = min(far, camera.far)
            shadow = self._shadow_for(settings.shadow_map_size)
            cascades = fit_cascades(
                view,
                camera.fov_y_deg,
                aspect,
                camera.near,
                far,
                sun.direction,
                box,
                settings.cascades,
                settings.shadow_map_size,
                settings.split_lambda,
            )
            shadow.render(gpu, cascades, self.white, settings.polygon_offset)
            atlas = shadow.atlas
            check_gl_error(self.ctx, "the shadow pass")

        lights = FrameLights(
            view=view,
            view_proj=view_proj,
            eye=np.asarray(camera.eye, np.float64),
            sun_dir=np.asarray(sun.direction, np.float64) if lit else np.array([0.0, 1.0, 0.0]),
            sun_irradiance=np.asarray(sun.irradiance, np.float64) if lit else np.zeros(3),
            ambient_irradiance=ambient_irradiance(scene.sky),
        )
        target.begin()
        self.forward.render(gpu, lights, cascades, atlas, settings, self.white)
        check_gl_error(self.ctx, "the forward pass")
        if settings.sky:
            self.sky.render(gpu.sky, view_proj, camera.eye, sun if lit else None)
            check_gl_error(self.ctx, "the sky pass")
        self.stats = FrameStats(gpu.n_triangles, gpu.n_instances, cascades)
        return target

    def render(
        self,
        scene: Scene,
        camera: Camera,
        width: int,
        height: int,
        settings: RenderSettings | None = None,
        transfers: dict[str, Transfer | None] | None = None,
    ) -> np.ndarray:
        """One frame as (H, W, 3) float32 linear HDR radiance."""
        target = self.draw(scene, camera, width, height, settings, transfers)
        out = target.read()
        check_gl_error(self.ctx, "reading the frame back")
        return out

    def release(self) -> None:
        for o in (self._gpu, self._target, self._shadow):
            if o is not None:
                o.release()
        self._gpu = self._target = self._shadow = None


_default: FrameRenderer | None = None


def default_renderer() -> FrameRenderer:
    """A process-wide FrameRenderer on the shared context."""
    global _default
    if _default is None:
        _default = FrameRenderer(shared_context())
    return _default


def render_scene(
    scene: Scene,
    camera: Camera | str | None = None,
    width: int = 1280,
    height: int = 976,
    settings: RenderSettings | str | None = None,
    transfers: dict[str, Transfer | None] | None = None,
) -> np.ndarray:
    """Render ``scene`` from ``camera`` (a Camera, a name in scene.cameras, or None = the first
    / an automatic one) → (H, W, 3) float32 HDR radiance.

    ``settings``: a RenderSettings, or just a mode name ("full", "baseline") for defaults.
    ``transfers``: PRT per species name; None = computed (cached) by lumifolia.transfer.
    """
    if isinstance(settings, str):
        settings = RenderSettings(mode=settings)  # type: ignore[arg-type]
    from lumifolia.errors import LumifoliaError
    from lumifolia.render.camera import auto_camera

    if camera is None:
        camera = next(iter(scene.cameras.values())) if scene.cameras else auto_camera(scene)
    elif isinstance(camera, str):
        if camera not in scene.cameras:
            names = ", ".join(scene.cameras) or "none"
            raise LumifoliaError(
                f"scene {scene.name!r} has no camera {camera!r} (cameras: {names})"
            )
        camera = scene.cameras[camera]
    return default_renderer().render(scene, camera, width, height, settings, transfers)
