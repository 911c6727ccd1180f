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


@dataclass(frozen=True)
class SunDirections:
    """Rings at ``elevations`` (degrees, increasing) × ``n_azimuth`` azimuths, then the zenith.

    Direction index ``r * n_azimuth + a`` is ring r, azimuth a·360°/n_azimuth (measured
    from +x towards +z); the last index is the zenith.
    """

    elevations: tuple[float, ...] = DEFAULT_ELEVATIONS
    n_azimuth: int = DEFAULT_AZIMUTHS

    @property
    def count(self) -> int:
        return len(self.elevations) * self.n_azimuth + 1

    def directions(self) -> np.ndarray:
        """(S, 3) unit vectors towards the sun."""
        out = []
        for e in np.radians(self.elevations):
            for a in range(self.n_azimuth):
                phi = 2 * np.pi * a / self.n_azimuth
                out.append([np.cos(e) * np.cos(phi), np.sin(e), np.cos(e) * np.sin(phi)])
        out.append([0.0, 1.0, 0.0])
        return np.asarray(out, np.float64)

    def weights(self, direction: np.ndarray) -> np.ndarray:
        """(S,) blend weights of the stored directions for a sun towards ``direction``
        (sum 1 at or above the lowest ring, less below it, 0 below the horizon)."""
        d = np.asarray(direction, np.float64)
        d = d / np.linalg.norm(d)
        w = np.zeros(self.count)
        elev = np.degrees(np.arcsin(np.clip(d[1], -1.0, 1.0)))
        if elev <= 0.0:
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
            ring(0, np.sin(np.radians(elev)) / np.sin(np.radians(rings[0])))
        elif elev >= rings[-1]:
            t = (elev - rings[-1]) / (90.0 - rings[-1])
            ring(len(rings) - 1, 1 - t)
            w[-1] += t
        else:
            r = int(np.searchsorted(rings, elev, side="right")) - 1
            t = (elev - rings[r]) / (rings[r + 1] - rings[r])
            ring(r, 1 - t)
            ring(r + 1, t)
        return w
