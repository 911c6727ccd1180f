"""Scene files (TOML) → Scene. The format is described in docs/scenes.md.

Every path in a scene file is relative to the file. Every error names the file, the line
and the field (or the table row) and what is wrong; the CLI turns it into exit code 2.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lumifolia.errors import InputFileError, LumifoliaError
from lumifolia.plants.model import PlantModel
from lumifolia.scene.placement import instance_transforms, poisson_disk
from lumifolia.scene.schema import Validator, fmt_path
from lumifolia.scene.types import Camera, PlacedSpecies, Scene, Terrain
from lumifolia.sky.physical import MODELS as SKY_MODELS
from lumifolia.sky.types import SkyLight, Sun

TOP_KEYS = {"scene", "sky", "terrain", "species", "instances", "cameras", "ground_cover"}
ModelLoader = Callable[[dict], PlantModel]
SkyLoader = Callable[[dict], SkyLight]


# --- skies -----------------------------------------------------------------------------


def uniform_sky(
    radiance: Any, order: int = 5, sun: Sun | None = None, height: int = 32
) -> SkyLight:
    """A constant-radiance sky (furnace / analytic cases), optionally with a sun."""
    from lumifolia import sh

    rgb = np.broadcast_to(np.asarray(radiance, np.float32), (3,))
    img = np.ones((height, 2 * height, 3), np.float32) * rgb
    return SkyLight(
        sun=sun,
        residual=img,
        sh=sh.project_equirect(img, order).astype(np.float32),
        sh_order=order,
        meta={"kind": "uniform"},
    )


def _sky(
    v: Validator,
    t: dict,
    base: Path,
    sky_loader: SkyLoader | None,
    terrain: Terrain | None = None,
) -> SkyLight:
    p = ("sky",)
    v.check_keys(t, p, {"file", "default", "physical", "uniform", "sun", "sh_order"})
    order = v.get(t, p, "sh_order", int, 5, low=1, high=10)
    kinds = [k for k in ("file", "default", "physical", "uniform") if k in t]
    if len(kinds) != 1:
        raise v.error(p, "give exactly one of file, default, physical, uniform")
    spec: dict[str, Any] = {"kind": kinds[0], "sh_order": order}
    if "file" in t:
        spec["path"] = v.file(t, p, "file", base)
    elif "physical" in t:
        ph = v.get(t, p, "physical", dict)
        pp = p + ("physical",)
        v.check_keys(
            ph,
            pp,
            {"latitude", "longitude", "time", "turbidity", "altitude", "ground_albedo", "model"},
            {"time"},
        )
        # latitude/longitude (and altitude) default to a georeferenced terrain's centre
        where = terrain_location(terrain) if terrain is not None else None
        if where is None and not {"latitude", "longitude"} <= set(ph):
            raise v.error(
                pp,
                "needs latitude and longitude (or a georeferenced [terrain] file to give them)",
            )
        where = where or {}
        spec["physical"] = {
            "latitude": v.get(ph, pp, "latitude", float, where.get("latitude"), low=-90, high=90),
            "longitude": v.get(
                ph, pp, "longitude", float, where.get("longitude"), low=-180, high=180
            ),
            "time": str(v.get(ph, pp, "time", str)),
        }
        if "altitude" not in ph and "altitude" in where:
            spec["physical"]["altitude"] = where["altitude"]
        spec["location_from_terrain"] = bool(where) and not {"latitude", "longitude"} <= set(ph)
        for k in ("turbidity", "altitude", "ground_albedo"):
            if k in ph:
                spec["physical"][k] = v.get(ph, pp, k, float)
        if "model" in ph:
            model = str(v.get(ph, pp, "model", str))
            if model not in SKY_MODELS:
                raise v.error(pp + ("model",), f"must be one of {', '.join(SKY_MODELS)}")
            spec["physical"]["model"] = model
    elif "uniform" in t:
        spec["radiance"] = v.get(t, p, "uniform", "vec", length=3)
        if "sun" in t:
            s = v.get(t, p, "sun", dict)
            sp = p + ("sun",)
            v.check_keys(
                s, sp, {"direction", "irradiance", "angular_radius"}, {"direction", "irradiance"}
            )
            d = np.asarray(v.get(s, sp, "direction", "vec", length=3))
            if np.linalg.norm(d) < 1e-9:
                raise v.error(sp + ("direction",), "must not be zero")
            r = v.get(s, sp, "angular_radius", float, 0.00465, low=1e-5, high=0.5)
            spec["sun"] = Sun(
                direction=d / np.linalg.norm(d),
                irradiance=np.asarray(v.get(s, sp, "irradiance", "vec", length=3), np.float32),
                angular_radius=r,
                solid_angle=2 * np.pi * (1 - np.cos(r)),
            )
    else:
        v.get(t, p, "default", bool)
    loader = sky_loader or load_sky_spec
    try:
        return loader(spec)
    except LumifoliaError:
        raise
    except (ImportError, AttributeError) as exc:
        raise v.error(p, f"sky stage unavailable ({exc})") from exc


def load_sky_spec(spec: dict) -> SkyLight:
    """Build the sky a validated [sky] table describes (file, default, physical, uniform)."""
    order = spec["sh_order"]
    if spec["kind"] == "uniform":
        return uniform_sky(spec["radiance"], order, spec.get("sun"))
    from lumifolia import sky as skymod

    if spec["kind"] == "file":
        return skymod.load_skylight(spec["path"], sh_order=order)
    if spec["kind"] == "default":
        return skymod.load_skylight(skymod.default_sky_path(), sh_order=order)
    ph = dict(spec["physical"])
    return skymod.physical_skylight(sh_order=order, when=ph.pop("time"), **ph)


def terrain_location(terrain: Terrain) -> dict | None:
    """Latitude, longitude (EPSG:4326) and altitude (m) of a georeferenced terrain's centre."""
    geo = terrain.geo
    if geo is None:
        return None
    from pyproj import Transformer

    from lumifolia.terrain import terrain_extent

    x0, x1, z0, z1 = terrain_extent(terrain)
    cx, cz = (x0 + x1) / 2, (z0 + z1) / 2
    e, n = geo.to_map(cx, cz)
    lon, lat = Transformer.from_crs(geo.crs, "EPSG:4326", always_xy=True).transform(e, n)
    y = float(terrain.height_at(np.array([cx]), np.array([cz]))[0])
    ve = float(terrain.meta.get("vertical_exaggeration", 1.0)) or 1.0
    return {
        "latitude": float(lat),
        "longitude": float(lon),
        "altitude": max((y - geo.height_offset) / ve, 0.0),
    }


# --- terrain ---------------------------------------------------------------------------


def _terrain(v: Validator, t: dict, base: Path) -> Terrain:
    """[terrain] → Terrain; a size over a limit is reported with the scene file's line."""
    from lumifolia.limits import LimitError

    try:
        return _terrain_inner(v, t, base)
    except LimitError as exc:
        kind = next((k for k in ("flat", "procedural", "file") if k in t), "")
        raise v.error(("terrain", kind) if kind else ("terrain",), str(exc)) from exc


def _terrain_inner(v: Validator, t: dict, base: Path) -> Terrain:
    from lumifolia import terrain as ter

    p = ("terrain",)
    file_keys = {
        "window",
        "bounds",
        "bounds_crs",
        "resolution",
        "fill_nodata",
        "spacing",
        "height_scale",
        "vertical_exaggeration",
        "color_map",
        "land_cover",
        "texture_resolution",
        "origin",
    }
    v.check_keys(t, p, {"file", "procedural", "flat"} | file_keys)
    kinds = [k for k in ("file", "procedural", "flat") if k in t]
    if len(kinds) != 1:
        raise v.error(p, "give exactly one of file, procedural, flat")
    if "file" not in t:
        for k in file_keys & set(t):
            raise v.error(p + (k,), f"only for a terrain file (not {kinds[0]})")
    if "file" in t:
        f = v.file(t, p, "file", base)
        window = v.get(t, p, "window", "vec", None, length=4)
        bounds = v.get(t, p, "bounds", "vec", None, length=4)
        if window is not None and bounds is not None:
            raise v.error(p + ("bounds",), "give window or bounds, not both")
        if bounds is not None and (bounds[0] >= bounds[2] or bounds[1] >= bounds[3]):
            raise v.error(p + ("bounds",), "expected [west, south, east, north] with west < east")
        bounds_crs = _crs(v, t, p, "bounds_crs")
        if bounds_crs is not None and bounds is None:
            raise v.error(p + ("bounds_crs",), "needs bounds")
        cmap = v.file(t, p, "color_map", base, None)
        land, legend, names = None, None, None
        if "land_cover" in t:
            lt = v.get(t, p, "land_cover", dict)
            lp = p + ("land_cover",)
            v.check_keys(lt, lp, {"file", "legend"}, {"file", "legend"})
            land = v.file(lt, lp, "file", base)
            legend = _legend(v, v.get(lt, lp, "legend", dict), lp + ("legend",))
            # the class names pick the ground material's classes (lumifolia.ground.landcover)
            names = {
                int(k): (e if isinstance(e, str) else str(e.get("name", "")))
                for k, e in lt["legend"].items()
            }
            if cmap is not None:
                raise v.error(lp, "give color_map or land_cover, not both")
        origin = v.get(t, p, "origin", "vec", None, length=2)
        return ter.load_terrain(
            f,
            window=None if window is None else tuple(int(w) for w in window),
            spacing=v.get(t, p, "spacing", float, None, low=1e-6),
            height_scale=v.get(t, p, "height_scale", float, 1.0),
            vertical_exaggeration=v.get(t, p, "vertical_exaggeration", float, 1.0, low=0.0),
            color_map=cmap,
            origin=None if origin is None else tuple(origin),
            bounds=None if bounds is None else tuple(bounds),
            bounds_crs=bounds_crs,
            resolution=v.get(t, p, "resolution", float, None, low=1e-3),
            fill_nodata=v.get(t, p, "fill_nodata", bool, False),
            land_cover=land,
            legend=legend,
            land_cover_classes=names,
            texture_resolution=v.get(t, p, "texture_resolution", float, None, low=1e-3),
        )
    if "procedural" in t:
        pt = v.get(t, p, "procedural", dict)
        pp = p + ("procedural",)
        v.check_keys(pt, pp, {"size", "spacing", "amplitude", "feature_size", "octaves", "seed"})
        return ter.procedural_terrain(
            size=v.get(pt, pp, "size", float, 400.0, low=1.0),
            spacing=v.get(pt, pp, "spacing", float, 2.0, low=0.05),
            amplitude=v.get(pt, pp, "amplitude", float, 6.0, low=0.0),
            feature_size=v.get(pt, pp, "feature_size", float, 120.0, low=1.0),
            octaves=v.get(pt, pp, "octaves", int, 4, low=1, high=10),
            seed=v.get(pt, pp, "seed", int, 0),
        )
    ft = v.get(t, p, "flat", dict)
    fp = p + ("flat",)
    v.check_keys(ft, fp, {"size", "spacing", "albedo"})
    alb = ft.get("albedo", 0.2)
    alb = (
        v.get(ft, fp, "albedo", "vec", length=3)
        if isinstance(alb, list)
        else v.get(ft, fp, "albedo", float, 0.2)
    )
    return ter.flat_terrain(
        v.get(ft, fp, "size", float, 100.0, low=1.0),
        v.get(ft, fp, "spacing", float, 10.0, low=0.05),
        np.asarray(alb, np.float32),
    )


def _crs(v: Validator, t: dict, p: tuple, key: str) -> str | None:
    """A CRS field (anything pyproj takes: "EPSG:32632", a WKT or PROJ string) → its string."""
    text = v.get(t, p, key, str, None)
    if text is None:
        return None
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        CRS.from_user_input(text)
    except CRSError as exc:
        raise v.error(p + (key,), f"unknown CRS {text!r} ({exc})") from exc
    return text


def _legend(v: Validator, t: dict, p: tuple) -> dict[int, np.ndarray]:
    """Land-cover legend: class value = "name" (known albedo) or { name, albedo = [r, g, b] }."""
    from lumifolia.scene.raster import LAND_COVER_ALBEDO

    if not t:
        raise v.error(p, "needs at least one class")
    out = {}
    for key, e in t.items():
        try:
            value = int(key)
        except ValueError:
            raise v.error(p + (key,), "class values must be integers") from None
        if isinstance(e, str):
            if e not in LAND_COVER_ALBEDO:
                raise v.error(
                    p + (key,),
                    f"unknown class name {e!r}: give {{ name, albedo = [r, g, b] }} or one of "
                    + ", ".join(sorted(LAND_COVER_ALBEDO)),
                )
            out[value] = np.asarray(LAND_COVER_ALBEDO[e], np.float32)
        elif isinstance(e, dict):
            v.check_keys(e, p + (key,), {"name", "albedo"}, {"albedo"})
            rgb = v.get(e, p + (key,), "albedo", "vec", length=3)
            if min(rgb) < 0 or max(rgb) > 1:
                raise v.error(p + (key, "albedo"), "albedo must lie in [0, 1]")
            out[value] = np.asarray(rgb, np.float32)
        else:
            raise v.error(p + (key,), "expected a class name or { name, albedo }")
    return out


def _finite_params(v: Validator, t: Any, p: tuple) -> None:
    """NaN/Inf anywhere in a params table (nested tables and lists too) is refused."""
    import math

    items = t.items() if isinstance(t, dict) else enumerate(t) if isinstance(t, list) else ()
    for k, val in items:
        if isinstance(val, float) and not math.isfinite(val):
            raise v.error(p + (k,) if isinstance(k, str) else p, f"must be finite, got {val}")
        if isinstance(val, dict | list):
            _finite_params(v, val, p + (k,) if isinstance(k, str) else p)


# --- species ---------------------------------------------------------------------------


def load_model_spec(spec: dict) -> PlantModel:
    """Build the PlantModel a validated [species.NAME] table describes (plants stage)."""
    from lumifolia import plants

    if "file" in spec:
        return plants.load_plant(spec["file"], **spec.get("params", {}))
    return plants.build_species(
        spec["procedural"], seed=spec.get("seed", 0), **spec.get("params", {})
    )


def _species(
    v: Validator, t: dict, base: Path, model_loader: ModelLoader | None
) -> dict[str, tuple[PlantModel, dict]]:
    out: dict[str, tuple[PlantModel, dict]] = {}
    if not t:
        raise v.error(("species",), "at least one species is needed")
    for name, st in t.items():
        p = ("species", name)
        if not isinstance(st, dict):
            raise v.error(p, "expected a table")
        v.check_keys(st, p, {"procedural", "file", "seed", "params", "scale", "opacity"})
        kinds = [k for k in ("procedural", "file") if k in st]
        if len(kinds) != 1:
            raise v.error(p, "give exactly one of procedural (a species name) or file")
        spec: dict[str, Any] = {
            "name": name,
            "seed": v.get(st, p, "seed", int, 0),
            "params": v.get(st, p, "params", dict, {}),
        }
        _finite_params(v, spec["params"], p + ("params",))
        if "file" in st:
            spec["file"] = v.file(st, p, "file", base)
        else:
            spec["procedural"] = v.get(st, p, "procedural", str)
        extra = {
            "scale": v.get(st, p, "scale", float, 1.0, low=1e-6),
            "opacity": v.get(st, p, "opacity", float, None, low=0.0, high=1.0),
            "spec": spec,
        }
        try:
            model = (model_loader or load_model_spec)(spec)
        except LumifoliaError as exc:
            raise v.error(p, str(exc)) from exc
        except (ImportError, AttributeError) as exc:
            raise v.error(p, f"plants stage unavailable ({exc})") from exc
        except (KeyError, ValueError, TypeError) as exc:
            raise v.error(p, f"cannot build this species ({exc})") from exc
        out[name] = (model, extra)
    return out


# --- instances -------------------------------------------------------------------------


TABLE_COLUMNS = ("species", "x", "z", "rotation", "scale")


def _read_table(v: Validator, path: Path, fpath: tuple) -> dict[str, np.ndarray | list]:
    """CSV or Parquet in scene coordinates: columns species, x, z and optional rotation (°), scale.

    Unknown columns and rows with extra fields are refused (nothing is dropped silently);
    sizes are checked before reading (``lumifolia.scene.tables``).
    """
    from lumifolia.scene import tables

    if path.suffix.lower() == ".parquet":
        cols, schema = tables.read_parquet(path, set(TABLE_COLUMNS))
        names = schema["names"]
        n = len(next(iter(cols.values()))) if cols else 0
        lines = np.arange(n) + 1
        what = "row"
    else:
        names, rows = tables.read_csv(path)
        cols = {h: [r[1][i] for r in rows] for i, h in enumerate(names)}
        n = len(rows)
        lines = np.array([r[0] for r in rows], np.int64)
        what = "line"
    missing = {"species", "x", "z"} - set(names)
    if missing:
        raise InputFileError(
            path,
            f"missing column(s) {', '.join(sorted(missing))} "
            "(need species, x, z[, rotation, scale])",
        )
    unknown = set(names) - set(TABLE_COLUMNS)
    if unknown:
        raise InputFileError(
            path,
            f"line 1: unknown column(s) {', '.join(sorted(unknown))} "
            "(allowed: species, x, z, rotation, scale; surveyed tables go in [[instances.survey]])",
        )
    out = {
        "species": [str(s).strip() for s in cols["species"]],
        "x": np.empty(n),
        "z": np.empty(n),
        "rotation": np.zeros(n),
        "scale": np.ones(n),
        "line": lines,
        "what": what,
    }
    for col in ("x", "z", "rotation", "scale"):
        vals = cols.get(col)
        if vals is None:
            continue
        for i, val in enumerate(vals):
            if val is None or val == "":
                if col in ("x", "z"):
                    raise InputFileError(path, f"{what} {lines[i]}: column {col} is empty")
                continue
            try:
                fv = float(val)
            except (TypeError, ValueError) as exc:
                raise InputFileError(
                    path, f"{what} {lines[i]}: column {col}: not a number ({val!r})"
                ) from exc
            if not np.isfinite(fv) or (col == "scale" and fv <= 0):
                raise InputFileError(
                    path, f"{what} {lines[i]}: column {col}: invalid value {val!r}"
                )
            out[col][i] = fv
    return out


def _region_mask(v: Validator, g: dict, gp: tuple, xz: np.ndarray) -> np.ndarray:
    mask = np.ones(len(xz), bool)
    if "center" in g or "radius" in g:
        c = np.asarray(v.get(g, gp, "center", "vec", [0.0, 0.0], length=2))
        r = v.get(g, gp, "radius", float, low=0.0)
        r0 = v.get(g, gp, "inner_radius", float, 0.0, low=0.0)
        d = np.hypot(xz[:, 0] - c[0], xz[:, 1] - c[1])
        mask &= (d <= r) & (d >= r0)
    elif "inner_radius" in g:
        raise v.error(gp + ("inner_radius",), "needs radius")
    return mask


def _generate(
    v: Validator, g: dict, gp: tuple, terrain: Terrain, species: dict, placed: list, before: int = 0
) -> dict:
    from scipy.spatial import cKDTree

    from lumifolia.terrain import slope_degrees, terrain_extent

    v.check_keys(
        g,
        gp,
        {
            "species",
            "density",
            "count",
            "spacing",
            "scale",
            "max_slope",
            "seed",
            "rect",
            "center",
            "radius",
            "inner_radius",
            "clearance",
        },
        {"species", "spacing"},
    )
    name = v.get(g, gp, "species", str)
    if name not in species:
        raise v.error(
            gp + ("species",), f"unknown species {name!r} (declared: {', '.join(species)})"
        )
    spacing = v.get(g, gp, "spacing", float, low=0.01)
    ex = terrain_extent(terrain)
    rect = v.get(g, gp, "rect", "vec", None, length=4)
    if rect is None:
        rect = list(ex)
    if rect[0] >= rect[1] or rect[2] >= rect[3]:
        raise v.error(gp + ("rect",), "expected [x_min, x_max, z_min, z_max] with min < max")
    if (
        rect[0] < ex[0] - 1e-6
        or rect[1] > ex[1] + 1e-6
        or rect[2] < ex[2] - 1e-6
        or rect[3] > ex[3] + 1e-6
    ):
        raise v.error(gp + ("rect",), f"region {rect} reaches off the terrain {list(ex)}")
    seed = v.get(g, gp, "seed", int, 0)
    max_slope = v.get(g, gp, "max_slope", float, 90.0, low=0.0, high=90.0)
    clearance = v.get(g, gp, "clearance", float, 0.0, low=0.0)
    if "density" in g and "count" in g:
        raise v.error(gp, "give density or count, not both")
    rect_area = (rect[1] - rect[0]) * (rect[3] - rect[2])
    area = rect_area
    if "radius" in g:
        r = v.get(g, gp, "radius", float, low=0.0)
        r0 = v.get(g, gp, "inner_radius", float, 0.0, low=0.0)
        area = min(area, np.pi * (r * r - r0 * r0))
    if "density" in g:
        want = int(round(v.get(g, gp, "density", float, low=0.0) * area))
    else:
        cnt = g.get("count")
        if isinstance(cnt, float) and cnt.is_integer():  # 1e6 written as a float
            g = {**g, "count": int(cnt)}
        want = v.get(g, gp, "count", int, None, low=0)
    from lumifolia.limits import check_limit

    key = "density" if "density" in g else "count"
    if want is not None:
        check_limit(
            "instances",
            before + want,
            f"{v.path}: line {v.finder.line_of(gp + (key,))}: {fmt_path(gp + (key,))}",
        )
    # The densest packing of discs of diameter `spacing` (hexagonal) bounds what can fit:
    # refuse before placing rather than place fewer than asked.
    fit = 2.0 / np.sqrt(3.0) * area / (spacing * spacing) + 4 * np.sqrt(area) / spacing + 4
    if want is not None and want > fit:
        raise v.error(
            gp + (key,),
            f"{want:,} instances cannot fit {area:,.0f} m² at spacing {spacing:g} m "
            f"(at most ≈{int(fit):,}): lower {key} or spacing",
        )
    if want is None:
        check_limit("instances", before + fit * 0.7, f"{v.path}: {fmt_path(gp)} (fills the region)")
    prev = np.concatenate(placed) if (clearance > 0 and placed) else None

    def place(target: int | None) -> np.ndarray:
        rng = np.random.default_rng(seed)
        try:
            pts = poisson_disk(tuple(rect), spacing, rng, target=target)
        except ValueError as exc:
            raise v.error(gp + ("spacing",), str(exc)) from exc
        pts = pts[_region_mask(v, g, gp, pts)]
        if max_slope < 90.0 and len(pts):
            pts = pts[slope_degrees(terrain, pts[:, 0], pts[:, 1]) <= max_slope]
        if prev is not None and len(pts):
            d, _ = cKDTree(prev).query(pts, k=1, distance_upper_bound=clearance)
            pts = pts[~np.isfinite(d)]
        return pts

    # stop dart throwing early when a few times the wanted count is surely there
    pts = place(None if want is None else int(3 * want * rect_area / max(area, 1e-9)) + 16)
    if want is not None and len(pts) < want:
        pts = place(None)
    rng = np.random.default_rng(seed + 1_000_003)
    if key == "count" and want is not None and len(pts) < want:
        raise v.error(
            gp + ("count",),
            f"only {len(pts):,} of {want:,} instances fit (spacing {spacing:g} m, region, slope "
            "and clearance): lower count or spacing",
        )
    if want is not None and want < len(pts):
        pts = pts[rng.permutation(len(pts))[:want]]
    sc = g.get("scale", [1.0, 1.0])
    if isinstance(sc, int | float) and not isinstance(sc, bool):
        sc = [float(sc), float(sc)]
    sc = v.get({"scale": sc}, gp, "scale", "vec", length=2)
    if sc[0] <= 0 or sc[1] < sc[0]:
        raise v.error(gp + ("scale",), "expected [min, max] with 0 < min ≤ max")
    n = len(pts)
    return {
        "species": [name] * n,
        "x": pts[:, 0],
        "z": pts[:, 1],
        "rotation": rng.uniform(0, 360, n),
        "scale": rng.uniform(sc[0], sc[1], n),
    }


def _instances(
    v: Validator, t: dict, base: Path, terrain: Terrain | None, species: dict, stats: list
) -> dict[str, list]:
    from lumifolia.limits import check_limit
    from lumifolia.scene.survey import survey_block

    p = ("instances",)
    v.check_keys(t, p, {"table", "generate", "survey"})
    per: dict[str, list] = {name: [] for name in species}
    placed: list[np.ndarray] = []
    total = [0]

    def add(block: dict, where: tuple, table_path: Path | None = None) -> None:
        total[0] += len(block["x"])
        check_limit("instances", total[0], f"{v.path}: {fmt_path(where)}")
        x, z = np.asarray(block["x"], float), np.asarray(block["z"], float)
        if terrain is not None:
            y = terrain.height_at(x, z)
        else:
            y = np.zeros_like(x)
        off = ~np.isfinite(y)
        if off.any():
            i = int(np.argmax(off))
            if table_path is not None:
                raise InputFileError(
                    table_path,
                    f"line {int(block['line'][i])}: instance at x={x[i]:g}, "
                    f"z={z[i]:g} is off the terrain (from {where[0]}.{where[1]})",
                )
            raise v.error(where, f"instance at x={x[i]:g}, z={z[i]:g} is off the terrain")
        names = np.asarray(block["species"], dtype=object)
        for name in dict.fromkeys(block["species"]):
            if name not in species:
                i = int(np.argmax(names == name))
                line = int(block["line"][i]) if "line" in block else None
                if table_path is not None:
                    raise InputFileError(
                        table_path,
                        f"line {line}: unknown species {name!r} (declared: {', '.join(species)})",
                    )
                raise v.error(where, f"unknown species {name!r}")
            sel = names == name
            base_scale = 1.0 if block.get("absolute_scale") else species[name][1]["scale"]
            m = instance_transforms(
                x[sel],
                y[sel],
                z[sel],
                np.radians(np.asarray(block["rotation"])[sel]),
                np.asarray(block["scale"])[sel] * base_scale,
            )
            per[name].append(m)
        placed.append(np.stack([x, z], 1))

    if "table" in t:
        tp = v.file(t, p, "table", base)
        add(_read_table(v, tp, p + ("table",)), p + ("table",), tp)
    gens = v.get(t, p, "generate", list, [])
    for i, g in enumerate(gens):
        gp = p + ("generate", i)
        if not isinstance(g, dict):
            raise v.error(gp, "expected a table")
        if terrain is None:
            raise v.error(gp, "generated instances need a [terrain]")
        add(_generate(v, g, gp, terrain, species, placed, total[0]), gp)
    surveys = v.get(t, p, "survey", list, [])
    for i, g in enumerate(surveys):
        gp = p + ("survey", i)
        if not isinstance(g, dict):
            raise v.error(gp, "expected a table")
        block, st = survey_block(v, g, gp, base, terrain, species)
        add(block, gp)
        stats.append(st)
    return per


# --- cameras ---------------------------------------------------------------------------


def _cameras(v: Validator, t: dict, terrain: Terrain | None) -> dict[str, Camera]:
    out = {}
    for name, ct in t.items():
        p = ("cameras", name)
        if not isinstance(ct, dict):
            raise v.error(p, "expected a table")
        v.check_keys(
            ct, p, {"eye", "target", "fov", "eye_height", "near", "far"}, {"eye", "target"}
        )
        eye = np.asarray(v.get(ct, p, "eye", "vec"), np.float64)
        eh = v.get(ct, p, "eye_height", float, None, low=0.0)
        if len(eye) == 2:  # [x, z]: stand on the terrain at eye_height
            if eh is None:
                raise v.error(p + ("eye",), "a 2-number eye [x, z] needs eye_height")
            ground = float(terrain.height_at(eye[0], eye[1])) if terrain is not None else 0.0
            if not np.isfinite(ground):
                raise v.error(p + ("eye",), "eye is off the terrain")
            eye = np.array([eye[0], ground + eh, eye[1]])
        elif len(eye) != 3:
            raise v.error(p + ("eye",), "expected [x, y, z] or [x, z]")
        target = np.asarray(v.get(ct, p, "target", "vec", length=3), np.float64)
        if np.linalg.norm(target - eye) < 1e-9:
            raise v.error(p + ("target",), "target equals eye")
        out[name] = Camera(
            name=name,
            eye=eye,
            target=target,
            fov_y_deg=v.get(ct, p, "fov", float, 50.0, low=1, high=179),
            near=v.get(ct, p, "near", float, 0.1, low=1e-4),
            far=v.get(ct, p, "far", float, 5000.0),
            eye_height=eh,
        )
    return out


def _ground_cover(v: Validator, t: dict) -> dict:
    """``[ground_cover]``: the dense grass and herbs near the camera (lumifolia.ground.cover):
    radius, fade_start (m), density = { grass, soil, rock, forest_floor } (0..1, the
    fraction of square metres of that class that get a patch), blades and herbs per m²,
    variants, seed. What is not given keeps CoverSettings' default."""
    from lumifolia.ground.cover import CoverSettings
    from lumifolia.limits import check_limit

    p = ("ground_cover",)
    v.check_keys(t, p, {"radius", "fade_start", "density", "blades", "herbs", "variants", "seed"})
    out: dict = {}
    if "radius" in t:
        out["radius"] = v.get(t, p, "radius", float, low=1.0, high=200.0)
    radius = out.get("radius", CoverSettings.radius)
    if "fade_start" in t:
        out["fade_start"] = v.get(t, p, "fade_start", float, low=0.0, high=radius)
    elif radius < CoverSettings.fade_start:
        out["fade_start"] = 0.6 * radius
    for key, high in (("blades", 4000), ("herbs", 200), ("variants", 16)):
        if key in t:
            out[key] = v.get(t, p, key, int, low=0 if key == "herbs" else 1, high=high)
    if "seed" in t:
        out["seed"] = v.get(t, p, "seed", int)
    if "density" in t:
        from lumifolia.ground.classes import CLASS_INDEX

        dt = v.get(t, p, "density", dict)
        dp = p + ("density",)
        v.check_keys(dt, dp, set(CLASS_INDEX))
        density = dict(CoverSettings().density)
        for name in dt:
            density[name] = v.get(dt, dp, name, float, low=0.0, high=1.0)
        out["density"] = density
    # patches a frame can hold (every square metre of the disk): checked before allocating
    check_limit("instances", np.pi * radius**2, f"{v.path} [ground_cover] radius {radius:g} m")
    return out


# --- entry point -----------------------------------------------------------------------


def load_scene(
    path: str | Path,
    *,
    model_loader: ModelLoader | None = None,
    sky_loader: SkyLoader | None = None,
) -> Scene:
    """Read and validate a scene file → Scene (instances on the terrain, cameras, sky, species).

    ``model_loader``/``sky_loader`` replace the plants/sky stages (tests, tools); they get the
    validated spec dicts that :func:`load_model_spec`/:func:`load_sky_spec` take.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "scene file not found")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"cannot read ({exc})") from exc
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(path, f"not valid TOML: {exc}") from exc
    v = Validator(path, text)
    base = path.parent.resolve()
    v.check_keys(doc, (), TOP_KEYS, {"sky", "species"})
    meta = v.get(doc, (), "scene", dict, {})
    v.check_keys(meta, ("scene",), {"name", "description"})
    name = v.get(meta, ("scene",), "name", str, path.stem)
    terrain = _terrain(v, v.get(doc, (), "terrain", dict), base) if "terrain" in doc else None
    sky = _sky(v, v.get(doc, (), "sky", dict), base, sky_loader, terrain)
    species = _species(v, v.get(doc, (), "species", dict), base, model_loader)
    survey_stats: list[dict] = []
    per = _instances(v, v.get(doc, (), "instances", dict, {}), base, terrain, species, survey_stats)
    cams = _cameras(v, v.get(doc, (), "cameras", dict, {}), terrain)
    cover = (
        _ground_cover(v, v.get(doc, (), "ground_cover", dict)) if "ground_cover" in doc else None
    )
    placed = []
    opacities = {}
    for sname, (model, extra) in species.items():
        mats = per[sname]
        wfo = np.concatenate(mats) if mats else np.zeros((0, 4, 4), np.float32)
        placed.append(PlacedSpecies(name=sname, model=model, world_from_object=wfo))
        if extra["opacity"] is not None:
            opacities[sname] = extra["opacity"]
    return Scene(
        name=name,
        sky=sky,
        terrain=terrain,
        species=placed,
        cameras=cams,
        source=path.resolve(),
        meta={
            "description": meta.get("description", ""),
            "proxy_opacity": opacities,
            "species_specs": {k: e["spec"] for k, (_, e) in species.items()},
            "file_hash": _file_hash(text),
            "survey": survey_stats,
            **({"ground_cover": cover} if cover is not None else {}),
        },
    )


def _file_hash(text: str) -> str:
    import hashlib

    return hashlib.sha256(text.encode()).hexdigest()
