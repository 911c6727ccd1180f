"""Shadow study: hours of direct sun per ground point over a day's window (Embree).

Method:
- A grid of ground points over the terrain (cell centres; default 256 cells along the
  longer side). Each point is put *on the traced
  terrain mesh* (a ray cast down onto it, not the bilinear height grid, which can lie a few
  centimetres under the triangles on curved ground and would shadow itself), then lifted
  ``lift`` metres (2 cm: "ground").
- The window is cut into steps; each step is represented by the sun at its midpoint
  (pvlib's SPA, apparent elevation) and weighs its length, so an always-lit point gets
  exactly the time the sun is up (midpoint rule: off by at most one step at sunrise/sunset).
  A step counts only when the sun's centre is above the horizon.
- A shadow ray per point and step towards the sun through ``envlight.geometry.
  OcclusionScene`` (terrain + plants): ``occluders="full"`` traces every plant triangle with
  alpha-tested leaves (cut-out texels let the sun through), ``"proxy"`` the semi-transparent
  crown proxies of the local-environment stage (a crossing lets 1 − α through, so the hours
  are expected values), ``"auto"`` = full up to 3M scene triangles, else
  proxies (the local-environment stage's own switch,
  ``envlight.prepare.FULL_GEOMETRY_LIMIT``). The sun is a point (no penumbra).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from datetime import date, datetime, timedelta

import numpy as np

from lumifolia import limits
from lumifolia.daylight.clock import local_day_times
from lumifolia.daylight.place import Place
from lumifolia.errors import LumifoliaError

limits.define("shadow_cells", 4_000_000, "ground points of a shadow study")
limits.define("shadow_steps", 10_000, "time steps of a shadow study")
DEFAULT_CELLS = 256
LIFT_M = 0.02
OCCLUDERS = ("auto", "full", "proxy", "terrain")


@dataclass
class ShadowStudy:
    hours: np.ndarray  # (rows, cols) float32 hours of direct sun; row 0 = north (min z)
    x: np.ndarray  # (cols,) world x of cell centres (east)
    z: np.ndarray  # (rows,) world z of cell centres (south)
    cell: float  # metres
    times: list[datetime]  # step midpoints (the place's civil time)
    weights_h: np.ndarray  # (steps,) hours each step stands for
    elevation_deg: np.ndarray  # (steps,) the sun's apparent elevation at each midpoint
    occluders: str  # what blocked the sun: "full" | "proxy" | "terrain"
    window: tuple[float, float]  # local hours
    day: date
    lit: np.ndarray | None = None  # (steps, rows, cols) float16 sun fraction (keep_steps)
    seconds: dict = field(default_factory=dict)

    @property
    def sun_up_hours(self) -> float:
        """Hours of the window with the sun above the horizon (the open-ground maximum)."""
        return float(self.weights_h[self.elevation_deg > 0].sum())


def study_steps(day: date, hours: tuple[float, float], step: timedelta, place: Place):
    """Midpoints and weights (hours) of the steps covering the window; last step clipped."""
    edges = local_day_times(day, hours, step, place)
    end = local_day_times(day, (hours[1], hours[1]), step, place)[0]
    if edges[-1] < end:
        edges.append(end)
    from datetime import UTC

    mids, w = [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        ua, ub = a.astimezone(UTC), b.astimezone(UTC)
        mids.append((ua + (ub - ua) / 2).astimezone(place.zone))
        w.append((ub - ua).total_seconds() / 3600.0)
    return mids, np.asarray(w, np.float64)


def sun_positions(times: list[datetime], place: Place) -> tuple[np.ndarray, np.ndarray]:
    """(azimuth°, apparent elevation°) arrays for aware datetimes (pvlib SPA, vectorised)."""
    import pandas as pd
    import pvlib

    idx = pd.DatetimeIndex([pd.Timestamp(t).tz_convert("UTC") for t in times])
    sp = pvlib.solarposition.get_solarposition(
        idx, place.latitude, place.longitude, altitude=place.altitude
    )
    return sp["azimuth"].to_numpy(np.float64), sp["apparent_elevation"].to_numpy(np.float64)


def _grid(terrain, cell: float | None, max_cells: int):
    from lumifolia.terrain import terrain_extent

    x0, x1, z0, z1 = terrain_extent(terrain)
    if cell is None:
        # not clamped to the DEM's spacing: plants' shadows are finer than a 25 m DEM
        cell = max(x1 - x0, z1 - z0) / max_cells
    if not np.isfinite(cell) or cell <= 0:
        raise LumifoliaError(f"--cell {cell}: must be a positive number of metres")
    cols = max(int(np.floor((x1 - x0) / cell)), 1)
    rows = max(int(np.floor((z1 - z0) / cell)), 1)
    limits.check_limit("shadow_cells", rows * cols, "lumifolia shadows", "--cell")
    xs = x0 + (np.arange(cols) + 0.5) * (x1 - x0) / cols
    zs = z0 + (np.arange(rows) + 0.5) * (z1 - z0) / rows
    return xs, zs, float((x1 - x0) / cols)


def ground_points(terrain, xs: np.ndarray, zs: np.ndarray, lift: float = LIFT_M) -> np.ndarray:
    """(rows·cols, 3) points on the terrain's triangles (cast down), lifted ``lift`` m."""
    from embreex import rtcore_scene as rs
    from embreex.mesh_construction import TriangleMesh

    gx, gz = np.meshgrid(xs, zs)
    top = float(terrain.positions[:, 1].max()) + 10.0
    o = np.stack([gx.ravel(), np.full(gx.size, top), gz.ravel()], 1).astype(np.float32)
    d = np.tile(np.array([0.0, -1.0, 0.0], np.float32), (len(o), 1))
    scene = rs.EmbreeScene()
    TriangleMesh(scene, terrain.positions.astype(np.float32), terrain.faces.astype(np.int32))
    res = scene.run(o, d, output=1)
    t = np.asarray(res["tfar"], np.float64)
    hit = np.asarray(res["primID"]) >= 0
    y = np.where(hit, top - t, terrain.height_at(gx.ravel(), gz.ravel()))
    return np.stack([gx.ravel(), y + lift, gz.ravel()], 1)


class TerrainOcclusion:
    """Shadow rays against the terrain alone, with OcclusionScene.march's call shape.

    (OcclusionScene with no plant instances indexes its empty per-instance arrays on the
    first terrain hit, envlight/geometry.py; a plain Embree occlusion query is all this needs.)
    """

    def __init__(self, terrain):
        from embreex import rtcore_scene as rs
        from embreex.mesh_construction import TriangleMesh

        self.scene = rs.EmbreeScene()
        pos = terrain.positions.astype(np.float32)
        TriangleMesh(self.scene, pos, terrain.faces.astype(np.int32))
        self.eps = float(max(np.abs(pos).max(), 1.0) * 2e-6 + 1e-4)

    def march(self, o, d, skip, escape, shade=None) -> np.ndarray:
        o = np.asarray(o, np.float32) + np.asarray(d, np.float32) * self.eps
        d = np.ascontiguousarray(d, np.float32)
        blocked = np.asarray(self.scene.run(o, d, query="OCCLUDED")) >= 0
        esc = np.asarray(escape, np.float32)
        return np.where(blocked[:, None], 0.0, esc).astype(np.float32)


def scene_triangles(scene) -> int:
    return int(sum(ps.count * ps.model.n_triangles for ps in scene.species))


def occlusion_for(scene, occluders: str):
    """(OcclusionScene, what it holds) for the study's shadow rays."""
    from dataclasses import replace

    from lumifolia.envlight.geometry import OcclusionScene
    from lumifolia.envlight.prepare import FULL_GEOMETRY_LIMIT, scene_proxies

    if occluders not in OCCLUDERS:
        raise LumifoliaError(f"--occluders {occluders!r}: one of {', '.join(OCCLUDERS)}")
    planted = [ps for ps in scene.species if ps.count > 0]
    if occluders == "terrain" or not planted:
        return TerrainOcclusion(scene.terrain), "terrain"
    if occluders == "auto":
        occluders = "full" if scene_triangles(scene) <= FULL_GEOMETRY_LIMIT else "proxy"
    used = replace(scene, species=planted)
    proxies = scene_proxies(used)
    return OcclusionScene(used, proxies, occluders), occluders


def shadow_study(
    scene,
    place: Place,
    day: date,
    hours: tuple[float, float],
    step: timedelta,
    *,
    cell: float | None = None,
    max_cells: int = DEFAULT_CELLS,
    occluders: str = "auto",
    keep_steps: bool = False,
    progress: bool = True,
) -> ShadowStudy:
    """Hours of direct sun per ground point of ``scene``'s terrain (module docstring)."""
    import time

    from tqdm import tqdm

    from lumifolia.sky import mapping

    if scene.terrain is None:
        raise LumifoliaError(f"scene {scene.name!r} has no terrain: a shadow study needs ground")
    times, weights = study_steps(day, hours, step, place)
    limits.check_limit("shadow_steps", len(times), "lumifolia shadows", "--step")
    xs, zs, cell = _grid(scene.terrain, cell, max_cells)
    n = len(xs) * len(zs)
    # per step the rays' origins, directions and results (float32) and the march's copies
    limits.check_memory(n * (len(times) * 2 * keep_steps + 4 * 60), "lumifolia shadows", "--cell")
    t0 = time.perf_counter()
    az, el = sun_positions(times, place)
    pts = ground_points(scene.terrain, xs, zs).astype(np.float32)
    occ, used = occlusion_for(scene, occluders)
    t_build = time.perf_counter() - t0
    total = np.zeros(n, np.float64)
    lit = np.zeros((len(times), n), np.float16) if keep_steps else None
    skip = np.full(n, -1, np.int64)
    escape = np.ones((n, 1), np.float32)
    up = np.flatnonzero(el > 0.0)
    bar = tqdm(up, desc="shadow study", unit="step", file=sys.stderr, disable=not progress)
    for k in bar:
        s = mapping.direction_from_azimuth_elevation(np.radians(az[k]), np.radians(el[k]))
        d = np.broadcast_to(np.asarray(s, np.float32), (n, 3))
        frac = occ.march(pts, d, skip, escape, None)[:, 0]
        total += weights[k] * frac
        if lit is not None:
            lit[k] = frac
        bar.set_postfix_str(f"{times[k]:%H:%M} sun {el[k]:.1f}°")
    shape = (len(zs), len(xs))
    return ShadowStudy(
        hours=total.reshape(shape).astype(np.float32),
        x=xs,
        z=zs,
        cell=cell,
        times=times,
        weights_h=weights,
        elevation_deg=el,
        occluders=used,
        window=hours,
        day=day,
        lit=None if lit is None else lit.reshape((len(times), *shape)),
        seconds={"setup": t_build, "trace": time.perf_counter() - t0 - t_build},
    )
