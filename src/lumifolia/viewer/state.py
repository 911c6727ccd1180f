"""What the viewer shows, and which key does what. Pure logic (no window), so it is tested
on its own; the window only translates its key codes into these names."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from lumifolia.render.settings import RenderSettings

# key name → (action, help text). Movement keys are "held" actions handled every frame.
KEYMAP: dict[str, tuple[str, str]] = {
    "W": ("forward", "walk / fly forward"),
    "S": ("back", "backward"),
    "A": ("left", "strafe left"),
    "D": ("right", "strafe right"),
    "E": ("up", "up (fly mode)"),
    "Q": ("down", "down (fly mode)"),
    "LEFT": ("turn_left", "turn left (or drag the mouse)"),
    "RIGHT": ("turn_right", "turn right"),
    "UP": ("turn_up", "look up"),
    "DOWN": ("turn_down", "look down"),
    "F": ("toggle_fly", "walk on the terrain / fly"),
    "EQUAL": ("faster", "speed ×2"),
    "MINUS": ("slower", "speed ÷2"),
    "B": ("toggle_baseline", "full / baseline lighting"),
    "1": ("toggle_shadows", "shadows on/off"),
    "2": ("toggle_prt", "PRT (indirect light) on/off"),
    "3": ("toggle_translucency", "translucency on/off"),
    "4": ("toggle_normal_maps", "normal maps on/off"),
    "L": ("toggle_lod_colors", "colour plants by LOD level"),
    "RIGHT_BRACKET": ("quality_up", "LOD quality ×1.5"),
    "LEFT_BRACKET": ("quality_down", "LOD quality ÷1.5"),
    "COMMA": ("hour_back", "time of day −1 h (sun, sky, shadows, indirect light)"),
    "PERIOD": ("hour_forward", "time of day +1 h"),
    "N": ("day_back", "date −1 day (same clock time)"),
    "M": ("day_forward", "date +1 day"),
    "P": ("screenshot", "screenshot (PNG + EXR)"),
    "H": ("toggle_help", "this help"),
    "O": ("toggle_overlay", "frame time / plant counts overlay"),
    "ESCAPE": ("quit", "quit"),
}
TIME_STEPS = {  # action → (hours, days)
    "hour_back": (-1.0, 0),
    "hour_forward": (1.0, 0),
    "day_back": (0.0, -1),
    "day_forward": (0.0, 1),
}
HELD_ACTIONS = {
    "forward",
    "back",
    "left",
    "right",
    "up",
    "down",
    "turn_left",
    "turn_right",
    "turn_up",
    "turn_down",
}


@dataclass
class ViewerState:
    """Toggles the keys flip; ``render_settings`` turns them into the frame's settings."""

    baseline: bool = False
    shadows: bool = True
    prt: bool = True
    translucency: bool = True
    normal_maps: bool = True
    lod_colors: bool = False
    show_help: bool = False
    show_overlay: bool = True
    lod_quality: float = 1.0
    # time-of-day keys: hours and days moved since the start (the app relights when they
    # change; daylight/slider.py), and a note when the scene has no place to have a time
    time_hours: float = 0.0
    time_days: int = 0
    held: set[str] = field(default_factory=set)
    screenshot_requested: bool = False
    quit_requested: bool = False
    log: list[str] = field(default_factory=list)

    def press(self, key: str, camera=None) -> str | None:
        """Apply a key press (key name as in KEYMAP); returns the action or None."""
        entry = KEYMAP.get(key.upper())
        if entry is None:
            return None
        action = entry[0]
        if action in HELD_ACTIONS:
            self.held.add(action)
        elif action.startswith("toggle_") and action != "toggle_fly":
            attr = {"toggle_help": "show_help", "toggle_overlay": "show_overlay"}.get(
                action, action[len("toggle_") :]
            )
            setattr(self, attr, not getattr(self, attr))
        elif action == "toggle_fly" and camera is not None:
            camera.fly = not camera.fly
        elif action == "faster" and camera is not None:
            camera.change_speed(2.0)
        elif action == "slower" and camera is not None:
            camera.change_speed(0.5)
        elif action == "quality_up":
            self.lod_quality = min(self.lod_quality * 1.5, 16.0)
        elif action == "quality_down":
            self.lod_quality = max(self.lod_quality / 1.5, 1 / 16)
        elif action in TIME_STEPS:
            dh, dd = TIME_STEPS[action]
            self.time_hours += dh
            self.time_days += dd
        elif action == "screenshot":
            self.screenshot_requested = True
        elif action == "quit":
            self.quit_requested = True
        self.log.append(action)
        return action

    def release(self, key: str) -> None:
        entry = KEYMAP.get(key.upper())
        if entry is not None:
            self.held.discard(entry[0])

    def render_settings(self, base: RenderSettings) -> RenderSettings:
        """The frame's settings with this state's toggles: baseline = the paper's default
        OpenGL model (ambient + Lambert + Blinn-Phong, same shadows); LOD quality scaled."""
        lod = base.lod
        if lod is not None:
            lod = replace(lod, quality=lod.quality * self.lod_quality)
        return replace(
            base,
            mode="baseline" if self.baseline else "full",
            shadows=self.shadows,
            prt=self.prt,
            translucency=self.translucency,
            normal_maps=self.normal_maps,
            lod_colors=self.lod_colors,
            lod=lod,
        )

    def turn(self, camera, dt: float, rate: float = 1.5) -> None:
        """Arrow keys turn the camera at ``rate`` rad/s (mouse look without a mouse)."""
        k = rate * dt / camera.mouse_sensitivity
        dx = k * (("turn_right" in self.held) - ("turn_left" in self.held))
        dy = k * (("turn_down" in self.held) - ("turn_up" in self.held))
        if dx or dy:
            camera.look(dx, dy)

    @property
    def moves(self) -> set[str]:
        return self.held & {"forward", "back", "left", "right", "up", "down"}


def help_lines() -> list[str]:
    """The help overlay: one line per key."""
    pretty = {
        "EQUAL": "+",
        "MINUS": "-",
        "LEFT_BRACKET": "[",
        "RIGHT_BRACKET": "]",
        "ESCAPE": "Esc",
        "COMMA": ",",
        "PERIOD": ".",
    }
    return ["mouse drag: look around"] + [
        f"{pretty.get(k, k):>6}  {text}" for k, (_, text) in KEYMAP.items()
    ]
