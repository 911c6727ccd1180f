"""Public entry points: load_plant, build_species, list_species."""

from __future__ import annotations

import copy
import json
from collections import OrderedDict
from functools import lru_cache
from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError, LumifoliaError
from lumifolia.plants.mesh import recenter, transform_model, up_axis_matrix
from lumifolia.plants.model import PlantModel
from lumifolia.plants.procedural.species import BUILTIN, build_builtin

MODEL_SUFFIXES = (".obj", ".glb", ".gltf")


_BUILD_CACHE: OrderedDict[str, PlantModel] = OrderedDict()
_BUILD_CACHE_SIZE = 8


def build_species(name: str, seed: int = 0, **params) -> PlantModel:
    """A built-in procedural species ("broadleaf", "conifer", "shrub", "grass").

    Parameters (all species): ``height`` (m), ``leaf_density`` (× default leaf count),
    ``lod`` (simplification level); more per species, see docs/plants.md.
    Deterministic: the last few builds are cached and handed out as deep copies, so
    callers may modify what they get.
    """
    key = json.dumps([name, int(seed), params], sort_keys=True, default=str)
    hit = _BUILD_CACHE.get(key)
    if hit is None:
        hit = build_builtin(name, seed, **params)
        _BUILD_CACHE[key] = hit
        while len(_BUILD_CACHE) > _BUILD_CACHE_SIZE:
            _BUILD_CACHE.popitem(last=False)
    else:
        _BUILD_CACHE.move_to_end(key)
    return copy.deepcopy(hit)


@lru_cache(maxsize=1)
def _species_table() -> tuple[tuple[str, str, int], ...]:
    return tuple((n, info.kind, build_species(n).n_triangles) for n, info in BUILTIN.items())


def list_species() -> list[dict]:
    """Built-in species with their kind and triangle count at default parameters."""
    return [{"name": n, "kind": k, "triangles": t} for n, k, t in _species_table()]


def load_plant(spec: str | Path, *, up_axis: str = "y", scale: float = 1.0,
               **options) -> PlantModel:
    """Load a plant from a file or build a built-in species.

    ``spec``: a path to .obj (+ .mtl), .glb, .gltf or a species .toml, a built-in species
    name, or the name of a species file shipped in lumifolia/data/species (e.g.
    "quaternius_birch_1"). ``up_axis="z"`` converts Z-up sources; ``scale`` multiplies
    coordinates (unit conversion, e.g. 0.01 for centimetres).

    Options: ``seed`` and species parameters (built-in names); ``recenter`` (default True:
    move the trunk base to the origin); ``data_root`` (where species files' relative paths
    point); ``normal_maps`` (default True: generate normal maps from colour where a material
    has none); ``normal_strength``; ``max_texture_size`` (default 1024).
    """
    from lumifolia.plants.species_file import find_shipped_species, load_species_file

    if isinstance(spec, str) and spec in BUILTIN:
        seed = options.pop("seed", 0)
        model = build_species(spec, seed, **options)
        return _orient(model, up_axis, scale, recenter_model=False)
    path = Path(spec)
    if path.suffix.lower() == ".toml":
        return load_species_file(path, up_axis=up_axis, scale=scale, **options)
    if path.suffix.lower() in MODEL_SUFFIXES:
        return load_model_file(path, up_axis=up_axis, scale=scale, **options)
    if isinstance(spec, str):
        shipped = find_shipped_species(spec)
        if shipped is not None:
            return load_species_file(shipped, up_axis=up_axis, scale=scale, **options)
    if path.exists():
        raise InputFileError(path, f"unsupported plant file type {path.suffix!r} "
                                   f"(use .obj, .glb, .gltf or .toml)")
    raise LumifoliaError(f"{spec!s}: no such file, and not a species name "
                         f"(built-in: {', '.join(BUILTIN)})")


def load_model_file(path: Path, *, up_axis: str = "y", scale: float = 1.0,
                    recenter: bool = True, normal_maps: bool = True,
                    normal_strength: float | None = None, max_texture_size: int = 1024,
                    material_overrides: dict | None = None, override_base: Path | None = None,
                    **unknown) -> PlantModel:
    """Import one model file (no species file): OBJ+MTL or glTF/GLB."""
    if unknown:
        raise LumifoliaError(f"load_plant: unknown options {sorted(unknown)} for {path}")
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "file not found")
    suffix = path.suffix.lower()
    if suffix == ".obj":
        from lumifolia.plants.obj import load_obj

        model = load_obj(path, max_texture_size=max_texture_size)
    elif suffix in (".glb", ".gltf"):
        from lumifolia.plants.gltf import load_gltf

        model = load_gltf(path, max_texture_size=max_texture_size)
    else:
        raise InputFileError(path, f"unsupported model file type {suffix!r}")
    from lumifolia.plants.materials_io import add_generated_normal_maps, finish_all

    finish_all(model, material_overrides, base_dir=override_base or path.parent,
               max_size=max_texture_size, where=path)
    if normal_maps:
        add_generated_normal_maps(model, normal_strength)
    return _orient(model, up_axis, scale, recenter_model=recenter)


def _orient(model: PlantModel, up_axis: str, scale: float, *, recenter_model: bool) -> PlantModel:
    if not np.isfinite(scale) or scale <= 0:
        raise LumifoliaError(f"scale must be a positive number, got {scale!r}")
    m = up_axis_matrix(up_axis) * float(scale)
    if not np.allclose(m, np.eye(3)):
        model = transform_model(model, m)
    if recenter_model:
        model = recenter(model)
    model.meta.update(up_axis=up_axis, scale=float(scale))
    return model
