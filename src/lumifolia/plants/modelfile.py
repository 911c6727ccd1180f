"""Import one model file (OBJ+MTL or glTF/GLB) and orient it: the layer below api.py and
species_file.py, so that both use it without importing each other."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError, LumifoliaError
from lumifolia.plants.mesh import recenter, transform_model, up_axis_matrix
from lumifolia.plants.model import PlantModel

MODEL_SUFFIXES = (".obj", ".glb", ".gltf")


def load_model_file(
    path: Path,
    *,
    up_axis: str = "y",
    scale: float = 1.0,
    recenter: bool = True,
    normal_maps: bool = True,
    normal_strength: float | None = None,
    max_texture_size: int = 1024,
    material_overrides: dict | None = None,
    override_base: Path | None = None,
    allowed_roots=(),
    leaf_split: dict | str | None = None,
    **unknown,
) -> PlantModel:
    """Import one model file (no species file): OBJ+MTL or glTF/GLB.

    ``allowed_roots``: folders besides the model's own that its textures, buffers and material
    libraries may lie in (lumifolia.plants.confine). ``leaf_split``: "auto" (default), "none",
    or a dict of thresholds (lumifolia.plants.leafsplit.SplitSettings) for parts whose
    materials do not say which triangles are leaves.
    """
    if unknown:
        raise LumifoliaError(f"load_plant: unknown options {sorted(unknown)} for {path}")
    # repair warnings are held back until the model has loaded: a file that fails gives its
    # one error line, not warnings about lines it never got past (CLI: one line on stderr)
    with warnings.catch_warnings(record=True) as held:
        warnings.simplefilter("always")
        model = _load(
            path,
            max_texture_size,
            allowed_roots,
            leaf_split,
            material_overrides,
            override_base,
            normal_maps,
            normal_strength,
        )
    for w in held:
        warnings.warn(w.message, w.category, stacklevel=2)
    return orient(model, up_axis, scale, recenter_model=recenter)


def _load(
    path,
    max_texture_size,
    allowed_roots,
    leaf_split,
    material_overrides,
    override_base,
    normal_maps,
    normal_strength,
) -> PlantModel:
    from lumifolia.plants.leafsplit import SplitSettings, split_mixed_parts
    from lumifolia.plants.materials_io import add_generated_normal_maps, finish_all

    settings = SplitSettings.from_option(leaf_split, where=path)
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "file not found")
    roots = tuple(Path(r) for r in (allowed_roots or ()))
    suffix = path.suffix.lower()
    if suffix == ".obj":
        from lumifolia.plants.obj import load_obj

        model = load_obj(path, max_texture_size=max_texture_size, allowed_roots=roots)
    elif suffix in (".glb", ".gltf"):
        from lumifolia.plants.gltf import load_gltf

        model = load_gltf(path, max_texture_size=max_texture_size, allowed_roots=roots)
    else:
        raise InputFileError(path, f"unsupported model file type {suffix!r}")
    finish_all(
        model,
        material_overrides,
        base_dir=override_base or path.parent,
        max_size=max_texture_size,
        where=path,
    )
    split_mixed_parts(model, settings, where=path)
    if normal_maps:
        add_generated_normal_maps(model, normal_strength)
    return model


def orient(model: PlantModel, up_axis: str, scale: float, *, recenter_model: bool) -> PlantModel:
    """Convert a Z-up source, scale it, and (imported models) move the trunk base to 0."""
    if not np.isfinite(scale) or scale <= 0:
        raise LumifoliaError(f"scale must be a positive number, got {scale!r}")
    m = up_axis_matrix(up_axis) * float(scale)
    if not np.allclose(m, np.eye(3)):
        model = transform_model(model, m)
    if recenter_model:
        model = recenter(model)
    model.meta.update(up_axis=up_axis, scale=float(scale))
    return model
