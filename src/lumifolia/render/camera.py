"""Camera matrices (right-handed, y up, OpenGL clip space) and an automatic framing camera."""

from __future__ import annotations

import numpy as np

from lumifolia.scene.types import Camera, Scene


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 1.0, 0.0)) -> np.ndarray:
    """view_from_world (4×4): camera at ``eye`` looking at ``target``, -z forward."""
    eye = np.asarray(eye, np.float64)
    f = np.asarray(target, np.float64) - eye
    f /= np.linalg.norm(f)
    up = np.asarray(up, np.float64)
    if abs(np.dot(f, up / np.linalg.norm(up))) > 0.999:  # looking straight up/down
        up = np.array([0.0, 0.0, -1.0])
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """clip_from_view (OpenGL convention, depth in [-1, 1])."""
    f = 1.0 / np.tan(np.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(
    left: float, right: float, bottom: float, top: float, near: float, far: float
) -> np.ndarray:
    """clip_from_view of an orthographic box (OpenGL convention)."""
    m = np.eye(4)
    m[0, 0] = 2.0 / (right - left)
    m[1, 1] = 2.0 / (top - bottom)
    m[2, 2] = -2.0 / (far - near)
    m[0, 3] = -(right + left) / (right - left)
    m[1, 3] = -(top + bottom) / (top - bottom)
    m[2, 3] = -(far + near) / (far - near)
    return m


def camera_matrices(camera: Camera, aspect: float) -> tuple[np.ndarray, np.ndarray]:
    """(view_from_world, clip_from_view) of a scene Camera."""
    view = look_at(camera.eye, camera.target, camera.up)
    proj = perspective(camera.fov_y_deg, aspect, camera.near, camera.far)
    return view, proj


def scene_bounds(scene: Scene) -> np.ndarray:
    """World AABB (2, 3) of terrain and all plant instances (instances: model box corners)."""
    boxes = []
    if scene.terrain is not None and len(scene.terrain.positions):
        p = np.asarray(scene.terrain.positions, np.float64)
        boxes.append(np.stack([p.min(0), p.max(0)]))
    for sp in scene.species:
        if sp.count == 0:
            continue
        b = sp.model.bounds
        corners = np.array(
            [[b[i, 0], b[j, 1], b[k, 2], 1.0] for i in (0, 1) for j in (0, 1) for k in (0, 1)]
        )
        w = np.einsum("nij,kj->nki", np.asarray(sp.world_from_object, np.float64), corners)[..., :3]
        w = w.reshape(-1, 3)
        boxes.append(np.stack([w.min(0), w.max(0)]))
    if not boxes:
        return np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    allb = np.concatenate(boxes)
    return np.stack([allb.min(0), allb.max(0)])


def auto_camera(
    target: np.ndarray | Scene,
    fov_y_deg: float = 40.0,
    azimuth_deg: float = 200.0,
    elevation_deg: float = 8.0,
    margin: float = 1.15,
    name: str = "auto",
) -> Camera:
    """A camera that frames a box (2, 3) — a plant's bounds or, given a Scene, its plants.

    It looks at the box centre from compass ``azimuth_deg`` (from north towards east: the
    camera stands on that side of the plant) and ``elevation_deg`` above, at the distance
    where the box's bounding sphere fills the vertical field of view (times ``margin``).
    default_stage puts it 40° off the sun's azimuth, so the lit side and the shadow show.
    """
    if isinstance(target, Scene):
        if target.species:
            boxes = []
            for sp in target.species:
                b = sp.model.bounds
                for m in np.asarray(sp.world_from_object, np.float64):
                    c = np.array(
                        [
                            [b[i, 0], b[j, 1], b[k, 2], 1.0]
                            for i in (0, 1)
                            for j in (0, 1)
                            for k in (0, 1)
                        ]
                    )
                    boxes.append((c @ m.T)[:, :3])
            pts = np.concatenate(boxes)
            box = np.stack([pts.min(0), pts.max(0)])
        else:
            box = scene_bounds(target)
    else:
        box = np.asarray(target, np.float64).reshape(2, 3)
    centre = box.mean(axis=0)
    radius = 0.5 * float(np.linalg.norm(box[1] - box[0]))
    radius = max(radius, 1e-3)
    dist = margin * radius / np.sin(np.radians(fov_y_deg) / 2.0)
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    # compass: -z north, +x east
    direction = np.array([np.cos(el) * np.sin(az), np.sin(el), -np.cos(el) * np.cos(az)])
    eye = centre + dist * direction
    return Camera(
        name=name,
        eye=eye,
        target=centre,
        fov_y_deg=fov_y_deg,
        near=max(dist - 4.0 * radius, dist * 0.01, 0.05),
        far=dist + 50.0 * radius,
    )
