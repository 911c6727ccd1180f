"""The sun directions the relighting operator stores, and the weights that blend them.

The sun's bounce in a local environment depends on the sun's direction (which ground is in
shadow, which side of a crown is lit), not linearly. The operator (envlight/operator.py)
stores it for a fixed set of directions over the upper hemisphere: rings of constant
elevation with ``n_azimuth`` directions each, plus the zenith. A sun in between takes the
bilinear blend in (elevation, azimuth) of its four neighbours (the top ring blends with
the zenith); a sun below the lowest ring takes the lowest ring's blend scaled by
sin(elevation)/sin(lowest ring) — the bounce off level ground goes as the sun's cosine on it.
docs/relight.md measures what the blend costs against a sun grid for the exact direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# degrees; denser near the horizon, where the cosine and the shadows (terrain's above all)
# change fastest: 7 rings × 8 azimuths + the zenith = 57 directions (docs/relight.md measured
# 5 × 6, 5 × 12 and 7 × 12 on the default meadow)
DEFAULT_ELEVATIONS = (3.0, 8.0, 15.0, 24.0, 35.0, 50.0, 70.0)
DEFAULT_AZIMUTHS = 8
PATH_TOLERANCE = 1.0  # degrees off a stored path that still blend along it


@dataclass(frozen=True)
class SunDirections:
    """Rings at ``elevations`` (degrees, increasing) × ``n_azimuth`` azimuths, then the zenith.

    Direction index ``r * n_azimuth + a`` is ring r, azimuth a·360°/n_azimuth (measured
    from +x towards +z); the last index is the zenith.
    """

    elevations: tuple[float, ...] = DEFAULT_ELEVATIONS
    n_azimuth: int = DEFAULT_AZIMUTHS
    # extra directions where the sun will be, stored after the zenith: each path a sequence
    # of unit vectors (a day's sun every few minutes, or one captured sky's sun); a sun
    # within ``path_tolerance`` degrees of a path blends the two path directions next to it
    # instead of the rings' four (docs/relight.md: the rings' azimuth spacing is most of
    # the blend's error)
    paths: tuple[tuple[tuple[float, float, float], ...], ...] = ()
    path_tolerance: float = PATH_TOLERANCE

    @property
    def n_grid(self) -> int:
        """Rings × azimuths + the zenith (the extra paths' directions follow)."""
        return len(self.elevations) * self.n_azimuth + 1

    @property
    def count(self) -> int:
        return self.n_grid + sum(len(p) for p in self.paths)

    @classmethod
    def with_paths(cls, paths, base: SunDirections | None = None) -> SunDirections:
        """``base`` (default rings) plus ``paths``: sequences of directions (unit-normalised
        here; those below the horizon are dropped, a path may be a single direction)."""
        base = base or cls()
        out = []
        for path in paths:
            d = np.asarray(path, np.float64).reshape(-1, 3)
            d = d / np.linalg.norm(d, axis=1, keepdims=True)
            d = d[d[:, 1] > 0]
            if len(d):
                out.append(tuple(tuple(float(x) for x in v) for v in d))
        return cls(base.elevations, base.n_azimuth, tuple(out), base.path_tolerance)

    @classmethod
    def for_settings(cls, paths) -> SunDirections | None:
        """The bake's stored directions for ``BakeSettings.relight_suns`` (None: the rings)."""
        return cls.with_paths(paths) if paths else None

    @classmethod
    def along_day(
        cls,
        date: str,
        latitude: float,
        longitude: float,
        step_minutes: float = 20.0,
        utc_offset: str = "+00:00",
        base: SunDirections | None = None,
    ) -> SunDirections:
        """``base`` plus the sun's path over one day at a place (every ``step_minutes``,
        the daylight part): what a time slider or a day animation of that date needs."""
        from lumifolia.sky import mapping
        from lumifolia.sky.physical import solar_position

        dirs = []
        for m in np.arange(0.0, 24 * 60 + 1e-9, step_minutes):
            hh, mm = divmod(int(round(m)), 60)
            when = f"{date}T{min(hh, 23):02d}:{mm if hh < 24 else 59:02d}{utc_offset}"
            az, el = solar_position(when, latitude, longitude)
            if el > 0:
                dirs.append(
                    mapping.direction_from_azimuth_elevation(np.radians(az), np.radians(el))
                )
        return cls.with_paths([dirs] if dirs else [], base)

    def directions(self) -> np.ndarray:
        """(S, 3) unit vectors towards the sun."""
        out = []
        for e in np.radians(self.elevations):
            for a in range(self.n_azimuth):
                phi = 2 * np.pi * a / self.n_azimuth
                out.append([np.cos(e) * np.cos(phi), np.sin(e), np.cos(e) * np.sin(phi)])
        out.append([0.0, 1.0, 0.0])
        for path in self.paths:
            out.extend(path)
        return np.asarray(out, np.float64)

    def _path_weights(self, d: np.ndarray) -> tuple[np.ndarray, float] | None:
        """(indices, weights) of the nearest stored path's blend at ``d`` (unit), or None
        when no path passes within ``path_tolerance``: on a segment a, b the sun takes
        (1 − t) a + t b with t its projection on the segment (a single direction: itself)."""
        best, start = None, self.n_grid
        tol = np.cos(np.radians(self.path_tolerance))
        for path in self.paths:
            p = np.asarray(path, np.float64)
            if len(p) == 1:
                cands = [(start, start, 0.0)]
            else:
                a, b = p[:-1], p[1:]
                ab = b - a
                t = np.clip(((d - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-30), 0, 1)
                cands = [(start + i, start + i + 1, float(t[i])) for i in range(len(a))]
            for i, j, t in cands:
                m = (1 - t) * self.directions_cache()[i] + t * self.directions_cache()[j]
                c = float(m @ d / max(np.linalg.norm(m), 1e-30))
                if c >= tol and (best is None or c > best[0]):
                    best = (c, i, j, t)
            start += len(p)
        if best is None:
            return None
        _, i, j, t = best
        return np.array([i, j]), np.array([1 - t, t])

    def directions_cache(self) -> np.ndarray:
        d = self.__dict__.get("_dirs")
        if d is None:
            d = self.directions()
            object.__setattr__(self, "_dirs", d)
        return d

    def weights(self, direction: np.ndarray, scale_low: bool = True) -> np.ndarray:
        """(S,) blend weights of the stored directions for a sun towards ``direction``
        (sum 1 at or above the lowest ring, less below it, 0 below the horizon).
        ``scale_low=False``: below the lowest ring that ring's blend unscaled (for bounces
        stored with the cosine factored out, which carry the new sun's cosine themselves)."""
        d = np.asarray(direction, np.float64)
        d = d / np.linalg.norm(d)
        w = np.zeros(self.count)
        elev = np.degrees(np.arcsin(np.clip(d[1], -1.0, 1.0)))
        if elev <= 0.0:
            return w
        if self.paths:
            pw = self._path_weights(d)
            if pw is not None:
                np.add.at(w, pw[0], pw[1])
                return w
        phi = np.arctan2(d[2], d[0]) % (2 * np.pi)
        fa = phi / (2 * np.pi) * self.n_azimuth
        a0 = int(np.floor(fa)) % self.n_azimuth
        a1 = (a0 + 1) % self.n_azimuth
        ta = fa - np.floor(fa)
        rings = np.asarray(self.elevations)
        n = self.n_azimuth

        def ring(r: int, weight: float) -> None:
            w[r * n + a0] += weight * (1 - ta)
            w[r * n + a1] += weight * ta

        if elev < rings[0]:
            ring(0, np.sin(np.radians(elev)) / np.sin(np.radians(rings[0])) if scale_low else 1.0)
        elif elev >= rings[-1]:
            t = (elev - rings[-1]) / (90.0 - rings[-1])
            ring(len(rings) - 1, 1 - t)
            w[self.n_grid - 1] += t  # the zenith (the paths follow it)
        else:
            r = int(np.searchsorted(rings, elev, side="right")) - 1
            t = (elev - rings[r]) / (rings[r + 1] - rings[r])
            ring(r, 1 - t)
            ring(r + 1, t)
        return w
