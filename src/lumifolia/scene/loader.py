"""Scene files (TOML) → Scene. The format is described in docs/scenes.md.

Every path in a scene file is relative to the file. Every error names the file, the line
and the field (or the table row) and what is wrong; the CLI turns it into exit code 2.
"""

from __future__ import annotations

import csv
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lumifolia.errors import InputFileError, LumifoliaError
from lumifolia.plants.model import PlantModel
from lumifolia.scene.placement import instance_transforms, poisson_disk
from lumifolia.scene.schema import Validator
from lumifolia.scene.types import Camera, PlacedSpecies, Scene, Terrain
from lumifolia.sky.types import SkyLight, Sun

TOP_KEYS = {"scene", "sky", "terrain", "species", "instances", "cameras"}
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


def _sky(v: Validator, t: dict, base: Path, sky_loader: SkyLoader | None) -> SkyLight:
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
            {"latitude", "longitude", "time", "turbidity", "altitude", "ground_albedo"},
            {"latitude", "longitude", "time"},
        )
        spec["physical"] = {
            "latitude": v.get(ph, pp, "latitude", float, low=-90, high=90),
            "longitude": v.get(ph, pp, "longitude", float, low=-180, high=180),
            "time": str(v.get(ph, pp, "time", str)),
        }
        for k in ("turbidity", "altitude", "ground_albedo"):
            if k in ph:
                spec["physical"][k] = v.get(ph, pp, k, float)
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


# --- terrain ---------------------------------------------------------------------------


def _terrain(v: Validator, t: dict, base: Path) -> Terrain:
    from lumifolia import terrain as ter

    p = ("terrain",)
    v.check_keys(
        t,
        p,
        {
            "file",
            "procedural",
            "flat",
            "window",
            "spacing",
            "height_scale",
            "vertical_exaggeration",
            "color_map",
            "origin",
        },
    )
    kinds = [k for k in ("file", "procedural", "flat") if k in t]
    if len(kinds) != 1:
        raise v.error(p, "give exactly one of file, procedural, flat")
    if "file" in t:
        f = v.file(t, p, "file", base)
        window = v.get(t, p, "window", "vec", None, length=4)
        cmap = v.file(t, p, "color_map", base, None)
        origin = v.get(t, p, "origin", "vec", None, length=2)
        return ter.load_terrain(
            f,
            window=None if window is None else tuple(int(w) for w in window),
            spacing=v.get(t, p, "spacing", float, None, low=1e-6),
            height_scale=v.get(t, p, "height_scale", float, 1.0),
            vertical_exaggeration=v.get(t, p, "vertical_exaggeration", float, 1.0, low=0.0),
            color_map=cmap,
            origin=None if origin is None else tuple(origin),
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


def _read_table(v: Validator, path: Path, fpath: tuple) -> dict[str, np.ndarray | list]:
    """CSV (or Parquet, with pyarrow): columns species, x, z and optional rotation (°), scale."""
    if path.suffix.lower() == ".parquet":
        try:
            import pyarrow.parquet as pq
        except ImportError as exc:
            raise v.error(fpath, "Parquet tables need pyarrow (not installed); use CSV") from exc
        try:
            tab = pq.read_table(path).to_pydict()
        except Exception as exc:
            raise InputFileError(path, f"not a readable Parquet table ({exc})") from exc
        rows = [dict(zip(tab, vals)) for vals in zip(*tab.values())]
        first_line = 1
    else:
        try:
            with open(path, newline="") as f:
                reader = csv.DictReader(f)
                rows = list(reader)
                fields = reader.fieldnames or []
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
            raise InputFileError(path, f"not a readable CSV table ({exc})") from exc
        first_line = 2
        tab = {k: None for k in fields}
    cols = set(tab)
    missing = {"species", "x", "z"} - cols
    if missing:
        raise InputFileError(
            path,
            f"missing column(s) {', '.join(sorted(missing))} "
            "(need species, x, z[, rotation, scale])",
        )
    unknown = cols - {"species", "x", "z", "rotation", "scale"}
    if unknown:
        raise InputFileError(path, f"unknown column(s) {', '.join(sorted(unknown))}")
    n = len(rows)
    out = {
        "species": [],
        "x": np.empty(n),
        "z": np.empty(n),
        "rotation": np.zeros(n),
        "scale": np.ones(n),
        "line": np.arange(n) + first_line,
    }
    for i, row in enumerate(rows):
        out["species"].append(str(row["species"]).strip())
        for col in ("x", "z", "rotation", "scale"):
            val = row.get(col)
            if val is None or val == "":
                if col in ("x", "z"):
                    raise InputFileError(path, f"line {i + first_line}: column {col} is empty")
                continue
            try:
                fv = float(val)
            except ValueError as exc:
                raise InputFileError(
                    path, f"line {i + first_line}: column {col}: not a number ({val!r})"
                ) from exc
            if not np.isfinite(fv) or (col == "scale" and fv <= 0):
                raise InputFileError(
                    path, f"line {i + first_line}: column {col}: invalid value {val!r}"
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
    v: Validator, g: dict, gp: tuple, terrain: Terrain, species: dict, placed: list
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
        want = v.get(g, gp, "count", int, None, low=0)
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
    v: Validator, t: dict, base: Path, terrain: Terrain | None, species: dict
) -> dict[str, list]:
    p = ("instances",)
    v.check_keys(t, p, {"table", "generate"})
    per: dict[str, list] = {name: [] for name in species}
    placed: list[np.ndarray] = []

    def add(block: dict, where: tuple, table_path: Path | None = None) -> None:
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
            base_scale = species[name][1]["scale"]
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
        add(_generate(v, g, gp, terrain, species, placed), gp)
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
    sky = _sky(v, v.get(doc, (), "sky", dict), base, sky_loader)
    terrain = _terrain(v, v.get(doc, (), "terrain", dict), base) if "terrain" in doc else None
    species = _species(v, v.get(doc, (), "species", dict), base, model_loader)
    per = _instances(v, v.get(doc, (), "instances", dict, {}), base, terrain, species)
    cams = _cameras(v, v.get(doc, (), "cameras", dict, {}), terrain)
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
        },
    )


def _file_hash(text: str) -> str:
    import hashlib

    return hashlib.sha256(text.encode()).hexdigest()
