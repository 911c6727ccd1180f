"""The interactive viewer window (moderngl-window, glfw backend by default).

The window only translates its key codes into ViewerState key names, passes mouse
drags to the StrollerCamera and shows what the renderer (lumifolia.render.FrameRenderer,
the same as for stills) draws, tone-mapped on the GPU with the text overlay on top.
``step()`` is one frame, so tests and benchmarks can drive the
window without its event loop.
"""

from __future__ import annotations

import time
from collections import deque
from pathlib import Path

import numpy as np

from lumifolia.baked import BakedScene, BakeSettings
from lumifolia.errors import LumifoliaError
from lumifolia.lod.select import LodSettings
from lumifolia.render.frame import FrameRenderer, FrameStats
from lumifolia.render.settings import RenderSettings
from lumifolia.render.tonemap import exposure_scale
from lumifolia.scene.types import Camera, Scene
from lumifolia.viewer.camera import StrollerCamera
from lumifolia.viewer.overlay import Overlay
from lumifolia.viewer.state import KEYMAP, ViewerState, help_lines

_KEY_ALIASES = {f"NUMBER_{i}": str(i) for i in range(10)}


def default_view(scene: Scene) -> Camera:
    """The scene's first camera, or one standing south of the plants looking north."""
    if scene.cameras:
        return next(iter(scene.cameras.values()))
    return Camera(
        "auto", eye=np.array([0.0, 1.7, 15.0]), target=np.array([0.0, 2.0, 0.0]), eye_height=1.7
    )


class ViewerApp:
    def __init__(
        self,
        scene: Scene | BakedScene,
        width: int = 1280,
        height: int = 976,
        backend: str = "glfw",
        lod: LodSettings | None = None,
        out_dir: str | Path = ".",
        visible: bool = True,
        shadow_distance: float = 120.0,
        msaa: int = 1,
        bake_settings: BakeSettings | None = None,
        cache_dir: str | Path | None = None,
        place=None,
        start_time=None,
    ):
        """``scene``: a BakedScene, or a Scene baked here (``bake_settings``, default
        :func:`lumifolia.viewer.scenes.view_bake_settings`) on the window's own context (Mesa
        aborts a process that mixes a GLX window context with an EGL one).

        Time of day (keys , . N M): ``place`` (a daylight.place.Place; default the scene's own,
        found on the first time key) and ``start_time`` (an aware datetime; default the
        scene's physical-sky time, else the current hour) — daylight/slider.py."""
        baked = scene if isinstance(scene, BakedScene) else None
        scene = baked.scene if baked is not None else scene
        import moderngl_window

        try:
            cls = moderngl_window.get_local_window_cls(backend)
            self.window = cls(
                title=f"lumifolia — {scene.name}",
                size=(width, height),
                gl_version=(3, 3),
                vsync=False,
                resizable=True,
                visible=visible,
            )
        except Exception as exc:  # noqa: BLE001 - no display / no GL: a user-facing error
            raise LumifoliaError(
                f"cannot open a {backend} window ({exc}); is DISPLAY set (e.g. Xvfb)?"
            ) from exc
        self.window.exit_key = None  # Escape goes through the key map (quit)
        self.ctx = self.window.ctx
        self.scene = scene
        if baked is None:
            from lumifolia.bake import bake
            from lumifolia.viewer.scenes import view_bake_settings

            settings = bake_settings or view_bake_settings()
            baked = bake(scene, settings, progress=True, cache_dir=cache_dir, ctx=self.ctx)
        self.baked = baked
        self.settings = RenderSettings(
            lod=lod or LodSettings(),
            shadow_distance=shadow_distance,
            msaa=msaa,
            sky=True,
            glossy_indirect=True,  # the full model's sky term, as stills draw it
        )
        self.out_dir = Path(out_dir)
        self.renderer = FrameRenderer(self.ctx)
        self.camera = StrollerCamera.from_camera(default_view(scene), scene.terrain)
        self.state = ViewerState()
        keys = self.window.keys
        self.key_names: dict[int, str] = {}
        for name in dir(keys):
            if name.isupper() and not name.startswith("ACTION"):
                code = getattr(keys, name)
                if isinstance(code, int):
                    self.key_names[code] = _KEY_ALIASES.get(name, name)
        self.window.key_event_func = self.on_key
        self.window.mouse_drag_event_func = self.on_drag
        self.overlay = Overlay(self.ctx, self.window.buffer_size)
        self.frame_ms: deque[float] = deque(maxlen=60)
        self.exposure: float | None = None
        self.frames = 0
        self.last_stats: FrameStats | None = None
        self.screenshots: list[Path] = []
        self._place, self._start_time = place, start_time
        self.clock = None  # daylight.slider.TimeOfDay, made on the first time key
        self.relighter = None
        self.time_note: str | None = None
        self._time_key = (0.0, 0)
        self._last = time.perf_counter()
        self._overlay_t = 0.0

    # ---------------------------------------------------------------- input
    def on_key(self, key, action, modifiers) -> None:
        name = self.key_names.get(key, str(key))
        keys = self.window.keys
        if action == keys.ACTION_PRESS:
            self.state.press(name, self.camera)
        elif action == keys.ACTION_RELEASE:
            self.state.release(name)

    def on_drag(self, x: int, y: int, dx: int, dy: int) -> None:
        self.camera.look(dx, dy)

    def send_key(self, name: str, action: str = "press") -> None:
        """Synthesise a key event through the window's own glfw callback (tests, scripts)."""
        code = getattr(self.window.keys, {v: k for k, v in _KEY_ALIASES.items()}.get(name, name))
        act = (
            self.window.keys.ACTION_PRESS if action == "press" else self.window.keys.ACTION_RELEASE
        )
        cb = getattr(self.window, "glfw_key_event_callback", None)
        if cb is not None:
            cb(getattr(self.window, "_window", None), code, 0, act, 0)
        else:
            self.on_key(code, act, None)

    # ---------------------------------------------------------------- frames
    def step(self, dt: float | None = None) -> FrameStats:
        now = time.perf_counter()
        dt = now - self._last if dt is None else dt
        self._last = now
        dt = min(dt, 0.25)
        self._follow_time()
        self.state.turn(self.camera, dt)
        self.camera.move(dt, self.state.moves, self.scene.terrain)
        w, h = self.window.buffer_size
        self.overlay.resize((w, h))
        t0 = time.perf_counter()
        settings = self.state.render_settings(self.settings)
        self.renderer.draw(self.baked, self.camera.to_camera(), w, h, settings)
        stats = self.renderer.stats
        if self.exposure is None or self.frames % 30 == 0:
            hdr = self.read_hdr()[::8, ::8]
            self.exposure = exposure_scale(hdr)  # the same automatic exposure as stills
        self._overlay(stats)
        self.renderer.show(
            self.window.fbo,
            self.exposure,
            self.overlay.tex if (self.state.show_overlay or self.state.show_help) else None,
        )
        if self.state.screenshot_requested:
            self.state.screenshot_requested = False
            self.screenshot()
        self.ctx.finish()
        self.frame_ms.append((time.perf_counter() - t0) * 1000.0)
        self.window.swap_buffers()
        self.frames += 1
        self.last_stats = stats
        if self.state.quit_requested:
            self.window.close()
        return stats

    def _follow_time(self) -> None:
        """Relight when the time keys moved the clock (the sky, sun, shadows and local
        environments all follow: a new sky, bake.relight.relight, the GPU sky swap)."""
        key = (self.state.time_hours, self.state.time_days)
        if key == self._time_key or self.time_note is not None:
            return
        from lumifolia.daylight.slider import Relighter, TimeOfDay, start_time

        if self.clock is None:
            from lumifolia.daylight.place import scene_place

            try:
                place = self._place or scene_place(self.scene)
            except LumifoliaError as exc:
                self.time_note = f"no time of day: {exc}"
                return
            start = self._start_time or start_time(self.scene, place)
            self.clock = TimeOfDay(place, start, like=self.scene.sky)
            self.relighter = Relighter(self.baked, self.renderer)
        self.clock.when = self.clock.start
        self.clock.shift(hours=key[0], days=key[1])
        self.baked = self.relighter.at(self.clock)
        self._time_key = key
        self.exposure = None  # the automatic exposure adapts at once to the new light

    def _overlay(self, stats: FrameStats) -> None:
        lines: list[str] = []
        if self.state.show_overlay:
            ms = float(np.median(self.frame_ms)) if self.frame_ms else 0.0
            st = self.state
            levels = "  ".join(
                f"{name} {n}"
                for name, n in zip(("full", "simplified", "impostor"), stats.per_level)
            )
            lines += [
                f"{ms:6.1f} ms/frame  ({1000.0 / ms if ms > 0 else 0:5.1f} fps)   H: help",
                f"plants: {levels}  (visible {stats.visible} of {stats.instances}, shadow "
                f"casters {stats.shadow_casters})",
                f"{'baseline' if st.baseline else 'full'} lighting  "
                f"shadows {int(st.shadows)} PRT {int(st.prt)} "
                f"transl. {int(st.translucency)} nmaps {int(st.normal_maps)}  "
                f"{'fly' if self.camera.fly else 'walk'} {self.camera.speed:.1f} m/s  "
                f"LOD quality {self.state.lod_quality:.2f}",
            ]
            if self.clock is not None:
                ms = self.relighter.ms[-1] if self.relighter.ms else 0.0
                lines.append(f"{self.clock.line()}   relight {ms:.0f} ms")
            elif self.time_note is not None:
                lines.append(self.time_note[:110])
            else:
                lines.append("time: the scene's sky  (, . hour  N M day: physical sky)")
        if self.state.show_help:
            lines += [""] + help_lines()
        self.overlay.update(lines)

    def screenshot(self, stem: str | None = None) -> tuple[Path, Path]:
        """PNG of what the window shows and EXR of the linear HDR frame, written atomically."""
        from PIL import Image

        from lumifolia.cache import atomic_path
        from lumifolia.render.image_io import write_exr

        stem = stem or time.strftime("lumifolia-%Y%m%d-%H%M%S") + f"-{self.frames:05d}"
        png, exr = self.out_dir / f"{stem}.png", self.out_dir / f"{stem}.exr"
        rgb = self.read_ldr()
        with atomic_path(png) as tmp:
            Image.fromarray(np.ascontiguousarray(rgb), "RGB").save(tmp, format="PNG")
        write_exr(exr, self.read_hdr())
        self.screenshots += [png, exr]
        return png, exr

    def read_ldr(self) -> np.ndarray:
        """What the window shows, (H, W, 3) uint8 top row first: the last frame tone-mapped
        (with the overlay) into an off-screen target (reading the window's own buffer
        back is not allowed on every GLX visual)."""
        w, h = self.window.buffer_size
        tex = self.ctx.texture((w, h), 4)
        fbo = self.ctx.framebuffer([tex])
        try:
            show = self.state.show_overlay or self.state.show_help
            self.renderer.show(fbo, self.exposure or 1.0, self.overlay.tex if show else None)
            img = np.frombuffer(fbo.read(components=4), np.uint8).reshape(h, w, 4)[::-1, :, :3]
        finally:
            self.window.fbo.use()
            fbo.release()
            tex.release()
        return np.ascontiguousarray(img)

    def read_hdr(self) -> np.ndarray:
        """The last frame's linear HDR radiance, (H, W, 3) float32 top row first."""
        return self.renderer.target.read()

    def run(self, max_frames: int | None = None) -> int:
        while not self.window.is_closing and (max_frames is None or self.frames < max_frames):
            self.step()
        return self.frames

    def close(self) -> None:
        self.overlay.release()
        self.renderer.release()
        self.window.destroy()


def keymap_names() -> list[str]:
    return list(KEYMAP)
