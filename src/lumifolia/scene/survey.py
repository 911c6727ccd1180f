"""``[[instances.survey]]``: surveyed plant positions from a GIS file onto a georeferenced terrain.

Each point is transformed from the file's CRS (or the one the scene names) to the
terrain's with pyproj, mapped to world x, z through ``Terrain.geo``, its species found
through ``species_map``, and scaled to its surveyed size:

* **height** given: uniform scale s = height / model height (model height = top of its
  bounding box above the trunk base, times nothing else: the species' ``scale`` is not
  applied on top, the surveyed size is the size);
* no height but a **crown diameter**: s = crown / model crown diameter (the mean of the
  model's x and z extents of its leaf parts, all parts if it has none);
* both: the height sets s; the crown is a check — a tree whose crown differs from the
  scaled model's by more than ``crown_tolerance`` (a factor, default 1.5) is counted and
  reported (``scene.meta["survey"]``, a warning); scales stay uniform (the renderer's
  per-instance lighting rotates SH by the transform's rotation, which needs no shear);
* neither: the species' ``scale``.

Points off the terrain are dropped and counted (``outside = "drop"``, the default) or
refused (``outside = "error"``).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError
from lumifolia.plants.model import PlantModel
from lumifolia.scene.schema import Validator
from lumifolia.scene.types import Terrain

SURVEY_KEYS = {
    "file",
    "layer",
    "crs",
    "x_column",
    "y_column",
    "species_column",
    "species_map",
    "unmapped",
    "height_column",
    "crown_column",
    "crown_tolerance",
    "rotation_column",
    "outside",
    "seed",
}


class SceneWarning(UserWarning):
    """Something in a scene was dropped or looks wrong but the scene still loads."""


def model_size(model: PlantModel) -> tuple[float, float]:
    """(height above the trunk base, crown diameter) of a model in its own frame, metres."""
    b = model.bounds
    height = float(b[1, 1] - min(b[0, 1], 0.0))
    leaves = [p for p in model.parts if getattr(p.material, "kind", "") == "leaf" and p.n_vertices]
    pts = np.concatenate([p.positions for p in (leaves or model.parts)], axis=0)
    ext = pts.max(axis=0) - pts.min(axis=0)
    return height, float((ext[0] + ext[2]) / 2)


def survey_block(
    v: Validator,
    g: dict,
    gp: tuple,
    base: Path,
    terrain: Terrain | None,
    species: dict[str, tuple[PlantModel, dict]],
) -> tuple[dict, dict]:
    """One [[instances.survey]] table → (instance block for the loader, stats)."""
    from pyproj import CRS, Transformer
    from pyproj.exceptions import CRSError

    from lumifolia.scene import tables

    v.check_keys(g, gp, SURVEY_KEYS, {"file"})
    path = v.file(g, gp, "file", base)
    if terrain is None or terrain.geo is None:
        raise v.error(
            gp, "surveyed positions need a georeferenced [terrain] file (a DEM with a CRS)"
        )
    is_csv = path.suffix.lower() == ".csv"
    for k in ("x_column", "y_column"):
        if k in g and not is_csv:
            raise v.error(gp + (k,), "only for CSV files (GIS files carry their geometry)")
    if "layer" in g and is_csv:
        raise v.error(gp + ("layer",), "CSV files have no layers")
    outside = v.get(g, gp, "outside", str, "drop")
    unmapped = v.get(g, gp, "unmapped", str, "error")
    for key, val in (("outside", outside), ("unmapped", unmapped)):
        if val not in ("drop", "error"):
            raise v.error(gp + (key,), f"expected 'drop' or 'error', got {val!r}")
    tol = v.get(g, gp, "crown_tolerance", float, 1.5, low=1.0)
    seed = v.get(g, gp, "seed", int, 0)
    smap = v.get(g, gp, "species_map", dict, None)
    if smap is not None:
        for key, target in smap.items():
            if not isinstance(target, str) or target not in species:
                raise v.error(
                    gp + ("species_map", key),
                    f"maps to {target!r}, not a declared species ({', '.join(species)})",
                )
    crs_text = v.get(g, gp, "crs", str, None)
    pts = tables.read_points(
        path,
        layer=v.get(g, gp, "layer", str, None),
        x_column=v.get(g, gp, "x_column", str, "x"),
        y_column=v.get(g, gp, "y_column", str, "y"),
    )
    src_crs = crs_text or pts.crs
    if src_crs is None:
        where = "CSV files carry none" if is_csv else "the file has none"
        raise v.error(gp, f'{path.name}: no CRS ({where}): give crs = "EPSG:…"')
    try:
        tr = Transformer.from_crs(CRS.from_user_input(src_crs), terrain.geo.crs, always_xy=True)
    except CRSError as exc:
        raise v.error(gp + ("crs",), f"unknown CRS {src_crs!r} ({exc})") from exc
    n = len(pts.x)
    e, nn = tr.transform(pts.x, pts.y)
    x, z = terrain.geo.to_world(np.asarray(e), np.asarray(nn))
    keep = np.isfinite(x) & np.isfinite(z)
    keep &= np.isfinite(terrain.height_at(np.where(keep, x, 0), np.where(keep, z, 0)))
    n_out = int((~keep).sum())
    if n_out and outside == "error":
        i = int(np.argmax(~keep))
        raise InputFileError(
            path,
            f"{pts.labels[i]}: point ({pts.x[i]:.2f}, {pts.y[i]:.2f}) in {src_crs} lies off the "
            f'terrain ({n_out} of {n} do; outside = "drop" drops them)',
        )
    # species
    scol = v.get(g, gp, "species_column", str, "species")
    if scol not in pts.columns:
        raise InputFileError(
            path, f"no species column {scol!r} (columns: {', '.join(map(str, pts.columns))})"
        )
    raw = np.array(["" if s is None else str(s).strip() for s in pts.columns[scol]], dtype=object)
    names = np.empty(n, dtype=object)
    n_unmapped = 0
    # map each distinct value once (a survey has few species and many rows)
    values, inverse = np.unique(raw.astype(str), return_inverse=True)
    for k, s in enumerate(values):
        s = str(s)
        target = smap.get(s) if smap is not None else (s if s in species else None)
        rows = inverse == k
        if target is None:
            if unmapped == "error":
                i = int(np.argmax(rows))
                hint = "species_map" if smap is not None else "the declared species"
                raise InputFileError(
                    path,
                    f"{pts.labels[i]}: species {s!r} is not in {hint} "
                    f'({", ".join(sorted(smap or species))}); unmapped = "drop" drops such rows',
                )
            n_unmapped += int(rows.sum())
            keep &= ~rows
        names[rows] = target
    # sizes
    hcol = v.get(g, gp, "height_column", str, None)
    ccol = v.get(g, gp, "crown_column", str, None)
    height = tables.numeric_column(path, pts, hcol, True) if hcol else np.full(n, np.nan)
    crown = tables.numeric_column(path, pts, ccol, True) if ccol else np.full(n, np.nan)
    rcol = v.get(g, gp, "rotation_column", str, None)
    rng = np.random.default_rng(seed)
    rotation = rng.uniform(0, 360, n)
    if rcol:
        r = tables.numeric_column(path, pts, rcol)
        rotation = np.where(np.isfinite(r), r, rotation)
    scale = np.ones(n)
    mismatch = 0
    unsized = 0
    for name in species:
        sel = keep & (names == name)
        if not sel.any():
            continue
        model, extra = species[name]
        mh, mc = model_size(model)
        if mh <= 0 or mc <= 0:
            raise v.error(gp, f"species {name!r}: the model has no height or crown to scale")
        h, c = height[sel], crown[sel]
        s = np.where(np.isfinite(h), h / mh, np.where(np.isfinite(c), c / mc, extra["scale"]))
        both = np.isfinite(h) & np.isfinite(c)
        ratio = c[both] / (s[both] * mc)
        mismatch += int(((ratio > tol) | (ratio < 1 / tol)).sum())
        unsized += int((~np.isfinite(h) & ~np.isfinite(c)).sum())
        scale[sel] = s
    stats = {
        "file": str(path),
        "format": pts.info.get("format"),
        "crs": str(src_crs),
        "terrain_crs": terrain.geo.crs,
        "points": n,
        "placed": int(keep.sum()),
        "outside_dropped": n_out,
        "unmapped_dropped": n_unmapped,
        "crown_mismatch": mismatch,
        "unsized": unsized,
    }
    where = f"{path.name} ({v.path.name}, {gp[0]}.{gp[1]}[{gp[2]}])"
    if n_out:
        warnings.warn(
            f"{where}: {n_out} of {n} points lie off the terrain and were dropped",
            SceneWarning,
            stacklevel=2,
        )
    if mismatch:
        warnings.warn(
            f"{where}: {mismatch} trees' surveyed crown differs from the height-scaled model's "
            f"by more than ×{tol:g}",
            SceneWarning,
            stacklevel=2,
        )
    block = {
        "species": list(names[keep]),
        "x": x[keep],
        "z": z[keep],
        "rotation": rotation[keep],
        "scale": scale[keep],
        "line": np.flatnonzero(keep) + 1,
        "absolute_scale": True,
    }
    return block, stats
