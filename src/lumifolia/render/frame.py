"""The frame orchestrator: LOD plan → shadow pass → forward pass → sky pass into HDR.

``FrameRenderer`` is the only code that draws a frame, for every scene size: it reads a
:class:`lumifolia.baked.BakedScene` (never changes it nor runs a bake stage), asks the LOD
policy (:mod:`lumifolia.lod.plan`) which instances to draw at which level, and sequences
the passes; each pass owns its resources. ``render_scene`` is the one-call entry point
(HDR radiance back as numpy); ``level_image`` says which level drew each pixel.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import moderngl
import numpy as np

from lumifolia.baked import BakedScene
from lumifolia.errors import LumifoliaError
from lumifolia.lod.plan import Batch, plan_frame
from lumifolia.render.camera import camera_matrices, scene_bounds
from lumifolia.render.cascades import Cascade, fit_cascades, slice_casters
from lumifolia.render.context import check_gl_error, shared_context
from lumifolia.render.environment import ambient_irradiance
from lumifolia.render.forward_pass import ForwardPass, FrameLights, Programs
from lumifolia.render.ground_cover_pass import GroundPass
from lumifolia.render.scene_gpu import SceneGPU
from lumifolia.render.settings import RenderSettings
from lumifolia.render.shadow_pass import DepthDrawer, ShadowPass
from lumifolia.render.sky_pass import SkyPass
from lumifolia.render.targets import HdrTarget
from lumifolia.render.tonemap_pass import TonemapPass
from lumifolia.scene.types import Camera

log = logging.getLogger(__name__)

RENDERER_NAME = "forward"


@dataclass
class FrameStats:
    triangles: int
    instances: int
    cascades: list[Cascade]
    per_level: list[int] = field(default_factory=list)
    visible: int = 0
    shadow_casters: int = 0
    cpu_ms: float = 0.0


class FrameRenderer:
    """Sequences the passes for one frame; keeps GPU resources of the current bake."""

    name = RENDERER_NAME

    def __init__(self, ctx: moderngl.Context | None = None):
        self.ctx = ctx if ctx is not None else shared_context()
        self.programs = Programs(self.ctx)
        self.depth = DepthDrawer(self.ctx, self.programs)
        self.forward = ForwardPass(self.ctx, self.programs)
        self.ground = GroundPass(self.ctx, self.programs, self.forward)  # skirt, horizon
        self.sky = SkyPass(self.ctx)
        self.tonemap = TonemapPass(self.ctx)
        self.white = self.ctx.texture((1, 1), 4, np.ones(4, np.float32).tobytes(), dtype="f4")
        self._shadow: ShadowPass | None = None
        self._target: HdrTarget | None = None
        self._gpu: SceneGPU | None = None
        self._presenter = None
        self.stats: FrameStats | None = None

    # --- resources --------------------------------------------------------------------

    def prepare(self, baked: BakedScene) -> SceneGPU:
        """Upload ``baked`` once (re-used while the same BakedScene object comes back)."""
        if not isinstance(baked, BakedScene):
            raise LumifoliaError(
                "the renderer draws a BakedScene: bake the scene first "
                "(lumifolia.bake.bake(scene, BakeSettings()))"
            )
        if self._gpu is not None and self._gpu.baked is baked:
            return self._gpu
        if self._gpu is not None:
            self._gpu.release()
            self._gpu = None
        self._gpu = SceneGPU(self.ctx, baked)
        check_gl_error(self.ctx, "uploading the scene")
        return self._gpu

    @property
    def target(self) -> HdrTarget | None:
        """The HDR target of the last frame."""
        return self._target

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
        baked: BakedScene,
        camera: Camera,
        width: int,
        height: int,
        settings: RenderSettings | None = None,
    ) -> HdrTarget:
        """Render one frame into the HDR target (left on the GPU; ``.read()`` fetches it)."""
        t0 = time.perf_counter()
        settings = (settings or RenderSettings()).validated()
        gpu = self.prepare(baked)
        self.ground.prepare(gpu)  # land-cover class weights onto the terrain, the skirt
        scene = baked.scene
        aspect = width / height
        view, proj = camera_matrices(camera, aspect)
        view_proj = proj @ view
        eye = np.asarray(camera.eye, np.float64)
        target = self._target_for(width, height, settings.msaa)

        sun = scene.sky.sun
        lit = (
            settings.mode != "depth"
            and sun is not None
            and float(np.sum(sun.irradiance)) > 0.0
            and sun.direction[1] > -np.sin(sun.angular_radius)
        )
        cascades: list[Cascade] = []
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
                far = float(np.max(np.linalg.norm(corners - eye, axis=1)))
            far = min(far, camera.far)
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
        plan = plan_frame(
            gpu.bounds,
            view_proj,
            eye,
            camera.fov_y_deg,
            height,
            settings.lod,
            [c.light_view_proj for c in cascades],
        )
        if cascades:
            floor_y = float(scene_bounds(scene)[0, 1])
            plan.casters = [
                _slice_cull(
                    cl, gpu.bounds, view, camera.fov_y_deg, aspect, c, sun.direction, floor_y
                )
                for cl, c in zip(plan.casters, cascades, strict=True)
            ]
        casters = sum(b.count for cl in plan.casters for b in cl)
        if settings.mode == "depth":
            target.begin()
            self.ctx.enable(moderngl.DEPTH_TEST)
            tris = self.depth.draw(gpu, plan.camera, view_proj, self.white, eye, None, "camera")
            self._stats(tris, plan, [], 0, t0)
            return target

        atlas = None
        if cascades:
            shadow = self._shadow_for(settings.shadow_map_size)
            shadow.render(
                gpu, plan.casters, cascades, self.white, settings.polygon_offset, sun.direction
            )
            atlas = shadow.atlas
            check_gl_error(self.ctx, "the shadow pass")

        lights = FrameLights(
            view=view,
            view_proj=view_proj,
            eye=eye,
            sun_dir=np.asarray(sun.direction, np.float64) if lit else np.array([0.0, 1.0, 0.0]),
            sun_irradiance=np.asarray(sun.irradiance, np.float64) if lit else np.zeros(3),
            ambient_irradiance=ambient_irradiance(scene.sky),
        )
        target.begin()
        self.ground.before_forward(gpu, settings)  # the sward BRDF's switch on the terrain
        tris = self.forward.render(gpu, plan.camera, lights, cascades, atlas, settings, self.white)
        check_gl_error(self.ctx, "the forward pass")
        tris += self.ground.render(gpu, lights, cascades, atlas, settings, self.white)
        check_gl_error(self.ctx, "the ground pass")
        if settings.sky:
            target.colour_only(True)
            horizon = self.ground.horizon_uniforms(gpu, lights, settings)
            self.sky.render(gpu.sky, view_proj, camera.eye, sun if lit else None, horizon)
            target.colour_only(False)
            check_gl_error(self.ctx, "the sky pass")
        self._stats(tris, plan, cascades, casters, t0)
        return target

    def _stats(self, tris, plan, cascades, casters, t0) -> None:
        self.stats = FrameStats(
            int(tris),
            plan.total,
            cascades,
            plan.per_level,
            plan.visible,
            int(casters),
            (time.perf_counter() - t0) * 1000.0,
        )

    def render(
        self,
        baked: BakedScene,
        camera: Camera,
        width: int,
        height: int,
        settings: RenderSettings | None = None,
    ) -> np.ndarray:
        """One frame as (H, W, 3) float32 linear HDR radiance."""
        target = self.draw(baked, camera, width, height, settings)
        out = target.read()
        check_gl_error(self.ctx, "reading the frame back")
        return out

    def show(
        self,
        fbo: moderngl.Framebuffer,
        exposure: float,
        overlay: moderngl.Texture | None = None,
    ) -> None:
        """Tone-map the last frame onto ``fbo`` (a window) with an optional RGBA overlay."""
        if self._target is None:
            raise LumifoliaError("show: no frame rendered yet")
        if self._presenter is None:
            from lumifolia.render.present import Presenter

            self._presenter = Presenter(self.ctx, self.tonemap)
        self._presenter.show(self._target.resolve(), fbo, exposure, overlay)

    def level_image(self) -> np.ndarray:
        """(H, W) uint8 of the last frame, top row first: the LOD level that drew each pixel
        (0, 1, 2 = impostor), 254 = terrain, 255 = sky / background."""
        if self._target is None:
            raise LumifoliaError("level_image: no frame rendered yet")
        return self._target.read_levels()

    def release(self) -> None:
        for o in (self._gpu, self._target, self._shadow):
            if o is not None:
                o.release()
        self._gpu = self._target = self._shadow = None
        self.ground.release()
        self.forward.release()


def _slice_cull(batches, bounds, view, fov_y_deg, aspect, cascade, sun_dir, floor_y):
    """The cascade's caster batches less the instances whose shadow cannot reach its slice
    (cascades.slice_casters)."""
    out = []
    for b in batches:
        g = bounds.offsets[b.species] + b.indices
        keep = slice_casters(
            view, fov_y_deg, aspect, cascade, sun_dir, bounds.centers[g], bounds.radii[g], floor_y
        )
        if keep.all():
            out.append(b)
        elif keep.any():
            out.append(Batch(b.species, b.level, b.indices[keep], b.fade[keep], b.side[keep]))
    return out


_default: FrameRenderer | None = None


def default_renderer() -> FrameRenderer:
    """A process-wide FrameRenderer on the shared context."""
    global _default
    if _default is None:
        _default = FrameRenderer(shared_context())
    return _default


def render_scene(
    baked: BakedScene,
    camera: Camera | str | None = None,
    width: int = 1280,
    height: int = 976,
    settings: RenderSettings | str | None = None,
) -> np.ndarray:
    """Render a baked scene from ``camera`` (a Camera, a name in scene.cameras, or None = the
    first / an automatic one) → (H, W, 3) float32 HDR radiance.

    ``settings``: a RenderSettings, or just a mode name ("full", "baseline") for defaults.
    """
    if isinstance(settings, str):
        settings = RenderSettings(mode=settings)  # type: ignore[arg-type]
    from lumifolia.render.camera import auto_camera

    scene = baked.scene
    if camera is None:
        camera = next(iter(scene.cameras.values())) if scene.cameras else auto_camera(scene)
    elif isinstance(camera, str):
        if camera not in scene.cameras:
            names = ", ".join(scene.cameras) or "none"
            raise LumifoliaError(
                f"scene {scene.name!r} has no camera {camera!r} (cameras: {names})"
            )
        camera = scene.cameras[camera]
    return default_renderer().render(baked, camera, width, height, settings)
