"""Numbers the PRT studies and tests share: vertex areas, irradiance under a sky, crown means.

res, sun = sky_coefficients(path, order)   # residual sky and the sun as SH (object frame)
e = irradiance_luminance(transfer, res, sun)  # (V, 2) luminance of E per vertex side
leaf, bark = crown_means(model, e)             # area-weighted means
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from lumifolia.plants.model import PlantModel
from lumifolia.transfer.geometry import is_two_sided
from lumifolia.transfer.types import Transfer

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def sky_coefficients(path: str | Path, order: int) -> tuple[np.ndarray, np.ndarray]:
    """(residual sky, sun) SH coefficients (n², 3) of a sky file (lumifolia.sky.load_skylight)."""
    from lumifolia import sh
    from lumifolia.sky import load_skylight

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sky = load_skylight(path, sh_order=order)
    sun = np.zeros_like(sky.sh)
    if sky.sun is not None:
        sun = sh.delta_coeffs(sky.sun.direction, sky.sun.irradiance, order)
    return np.asarray(sky.sh, np.float64), np.asarray(sun, np.float64)


def vertex_areas(model: PlantModel) -> np.ndarray:
    """A third of the area of each triangle at a vertex (all parts, part order)."""
    out = []
    for p in model.parts:
        pos = np.asarray(p.positions, np.float64)
        f = np.asarray(p.faces)
        a = 0.5 * np.linalg.norm(
            np.cross(pos[f[:, 1]] - pos[f[:, 0]], pos[f[:, 2]] - pos[f[:, 0]]), axis=1
        )
        w = np.zeros(pos.shape[0])
        for k in range(3):
            np.add.at(w, f[:, k], a / 3.0)
        out.append(w)
    return np.concatenate(out)


def irradiance_luminance(tr: Transfer, res: np.ndarray, sun: np.ndarray) -> np.ndarray:
    """(V, 2) luminance of E = shadowed·L_res + interreflected·(L_res + L_sun) on each side."""
    n2 = tr.shadowed.shape[2]
    res, sun = np.asarray(res)[:n2], np.asarray(sun)[:n2]
    e = np.einsum("vsj,jc->vsc", tr.shadowed, res) + np.einsum(
        "vsjc,jc->vsc", tr.interreflected, res + sun
    )
    return e @ LUMINANCE


def two_sided_vertices(model: PlantModel) -> np.ndarray:
    return np.concatenate([np.full(p.n_vertices, is_two_sided(p.material)) for p in model.parts])


def crown_means(model: PlantModel, e: np.ndarray) -> tuple[float, float]:
    """Area-weighted mean of e (V, 2) over the leaves (both sides) and over the bark (side 0)."""
    area = vertex_areas(model)
    two = two_sided_vertices(model)
    leaf = float((area[two, None] * e[two]).sum() / max(2 * area[two].sum(), 1e-30))
    bark = float((area[~two] * e[~two, 0]).sum() / max(area[~two].sum(), 1e-30))
    return leaf, bark
