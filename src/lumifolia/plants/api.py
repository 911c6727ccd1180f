"""Public entry points: load_plant, build_species, list_species."""

from __future__ import annotations

from pathlib import Path

from lumifolia.errors import InputFileError, LumifoliaError
from lumifolia.plants.builtin import build_species, list_species
from lumifolia.plants.model import PlantModel
from lumifolia.plants.modelfile import MODEL_SUFFIXES, load_model_file, orient
from lumifolia.plants.procedural.species import BUILTIN
from lumifolia.plants.species_file import find_shipped_species, load_species_file

__all__ = ["build_species", "list_species", "load_model_file", "load_plant"]


def load_plant(
    spec: str | Path, *, up_axis: str = "y", scale: float = 1.0, **options
) -> PlantModel:
    """Load a plant from a file or build a built-in species.

    ``spec``: a path to .obj (+ .mtl), .glb, .gltf or a species .toml, a built-in species
    name, or the name of a species file shipped in lumifolia/data/species (e.g.
    "quaternius_birch_1"). ``up_axis="z"`` converts Z-up sources; ``scale`` multiplies
    coordinates (unit conversion, e.g. 0.01 for centimetres).

    Options: ``seed`` and species parameters (built-in names); ``recenter`` (default True:
    move the trunk base to the origin); ``data_root`` (where species files' relative paths
    point); ``normal_maps`` (default True: generate normal maps from colour where a material
    has none); ``normal_strength``; ``max_texture_size`` (default 1024); ``allowed_roots``
    (folders besides the model's own that its textures and buffers may lie in);
    ``leaf_split`` ("auto", "none" or a dict of thresholds: leaves found by geometry).
    """
    if isinstance(spec, str) and spec in BUILTIN:
        seed = options.pop("seed", 0)
        model = build_species(spec, seed, **options)
        return orient(model, up_axis, scale, recenter_model=False)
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
        raise InputFileError(
            path, f"unsupported plant file type {path.suffix!r} (use .obj, .glb, .gltf or .toml)"
        )
    raise LumifoliaError(
        f"{spec!s}: no such file, and not a species name (built-in: {', '.join(BUILTIN)})"
    )
