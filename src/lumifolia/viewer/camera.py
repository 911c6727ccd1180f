"""The viewer's camera: a stroller that walks on the terrain at eye height, or flies.

Orientation is yaw (azimuth from north = -z towards east = +x, like the sky
mapping's compass) and pitch (elevation above the horizon). Walking keeps the eye
``eye_height`` metres above ``Terrain.height_at`` and confines the stroller to the
terrain grid; flying moves freely along the view direction. No window needed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lumifolia.lod.transforms import look_at, perspective
from lumifolia.scene.types import Camera, Terrain

MOVES = {"forward", "back", "left", "right", "up", "down"}


@dataclass
class StrollerCamera:
    position: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.7, 0.0]))
    yaw: float = 0.0  # radians, 0 = north (-z), π/2 = east (+x)
    pitch: float = 0.0  # radians, + looks up
    fov_y_deg: float = 60.0
    near: float = 0.1
    far: float = 5000.0
    eye_height: float = 1.7
    speed: float = 2.0  # m/s (walking pace); fly mode multiplies by fly_factor
    fly: bool = False
    fly_factor: float = 10.0
    mouse_sensitivity: float = 0.0025  # radians per pixel

    @classmethod
    def from_camera(cls, cam: Camera, terrain: Terrain | None = None) -> StrollerCamera:
        """Start where a scene camera is, looking where it looks."""
        d = np.asarray(cam.target, np.float64) - np.asarray(cam.eye, np.float64)
        d /= max(np.linalg.norm(d), 1e-12)
        s = cls(
            position=np.asarray(cam.eye, np.float64).copy(),
            yaw=float(np.arctan2(d[0], -d[2])),
            pitch=float(np.arcsin(np.clip(d[1], -1, 1))),
            fov_y_deg=float(cam.fov_y_deg),
            near=float(cam.near),
            far=float(cam.far),
        )
        if cam.eye_height is not None:
            s.eye_height = float(cam.eye_height)
        s.fly = (
            cam.eye_height is None and terrain is not None and not _near_ground(s.position, terrain)
        )
        s.snap(terrain)
        return s

    def forward(self) -> np.ndarray:
        cp = np.cos(self.pitch)
        return np.array([np.sin(self.yaw) * cp, np.sin(self.pitch), -np.cos(self.yaw) * cp])

    def right(self) -> np.ndarray:
        return np.array([np.cos(self.yaw), 0.0, np.sin(self.yaw)])

    def look(self, dx_px: float, dy_px: float) -> None:
        """Mouse motion (pixels; +dx right, +dy down) → yaw/pitch, pitch kept off the poles."""
        self.yaw = float((self.yaw + dx_px * self.mouse_sensitivity) % (2 * np.pi))
        lim = np.radians(89.0)
        self.pitch = float(np.clip(self.pitch - dy_px * self.mouse_sensitivity, -lim, lim))

    def move(self, dt: float, held: set[str], terrain: Terrain | None = None) -> None:
        """Advance by dt seconds with the held movement keys ({'forward', 'left', ...})."""
        v = np.zeros(3)
        if self.fly:
            f = self.forward()
            up = np.array([0.0, 1.0, 0.0])
        else:  # walking: along the ground, whatever the pitch
            f = np.array([np.sin(self.yaw), 0.0, -np.cos(self.yaw)])
            up = np.zeros(3)
        r = self.right()
        v += f * (("forward" in held) - ("back" in held))
        v += r * (("right" in held) - ("left" in held))
        v += up * (("up" in held) - ("down" in held))
        n = np.linalg.norm(v)
        if n > 0:
            speed = self.speed * (self.fly_factor if self.fly else 1.0)
            self.position = self.position + v / n * speed * dt
        self.snap(terrain)

    def snap(self, terrain: Terrain | None) -> None:
        """Walking: stand on the terrain (inside its grid); flying: stay above it."""
        if terrain is None:
            return
        x0, z0 = terrain.origin
        rows, cols = terrain.heights.shape
        x1, z1 = x0 + (cols - 1) * terrain.spacing, z0 + (rows - 1) * terrain.spacing
        p = self.position.copy()
        p[0], p[2] = np.clip(p[0], x0, x1), np.clip(p[2], z0, z1)
        ground = float(terrain.height_at(np.array([p[0]]), np.array([p[2]]))[0])
        if self.fly:
            p[1] = max(p[1], ground + 0.5)
        else:
            p[1] = ground + self.eye_height
        self.position = p

    def change_speed(self, factor: float) -> None:
        self.speed = float(np.clip(self.speed * factor, 0.05, 500.0))

    def view_matrix(self) -> np.ndarray:
        return look_at(self.position, self.position + self.forward())

    def projection(self, aspect: float) -> np.ndarray:
        return perspective(self.fov_y_deg, aspect, self.near, self.far)

    def to_camera(self, name: str = "viewer") -> Camera:
        return Camera(
            name=name,
            eye=self.position.copy(),
            target=self.position + self.forward(),
            fov_y_deg=self.fov_y_deg,
            near=self.near,
            far=self.far,
            eye_height=None if self.fly else self.eye_height,
        )


def _near_ground(p: np.ndarray, terrain: Terrain) -> bool:
    g = terrain.height_at(np.array([p[0]]), np.array([p[2]]))[0]
    return bool(np.isfinite(g) and p[1] - g < 3.0)
