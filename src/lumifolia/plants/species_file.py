"""Species files (TOML): bind textures to a model's materials by hand, override material
parameters, or give parameters to a built-in procedural species.

```toml
name = "quaternius_birch_1"
kind = "tree"                      # informational: tree | shrub | grass | ...
model = "plants/quaternius/OBJ/Birch_1.obj"   # or: species = "broadleaf"
paths = "data"                     # "data": relative paths start at the data root;
                                   # "file" (default): at this file's folder
up_axis = "y"                      # "z" for Z-up sources
scale = 1.0
seed = 0                           # procedural species only
[params]                           # procedural species only (height, leaf_density, ...)
[materials.Birch_Leaves]           # per material of the model, all keys optional
kind = "leaf"
color_texture = "plants/quaternius/Textures/Birch_Leaves_Green.png"
alpha_mode = "MASK"
alpha_cutoff = 0.5
roughness = 0.15                   # Schlick r; isotropy, f0 likewise
translucency = 0.6                 # translucency_color = [r, g, b]
```

Two more top-level keys for model files: ``allowed_roots = ["../textures"]`` (folders,
relative to ``paths``' root, that the model's textures and buffers may lie in besides its own
folder; see lumifolia.plants.confine) and ``leaf_split = "auto" | "none"`` or a table of
thresholds (``[leaf_split]``, keys of lumifolia.plants.leafsplit.SplitSettings) for parts whose
materials do not say which triangles are leaves.

The data root is the ``data_root`` option, else $LUMIFOLIA_DATA, else the ``shared/data``
folder beside a development checkout (``<checkout>/../shared/data``).
"""

from __future__ import annotations

import math
import os
import tomllib
from importlib import resources
from pathlib import Path

from lumifolia.errors import InputFileError, LumifoliaError
from lumifolia.limits import LimitError
from lumifolia.plants.builtin import build_species
from lumifolia.plants.model import PlantModel
from lumifolia.plants.modelfile import load_model_file, orient

TOP_KEYS = {
    "name",
    "kind",
    "model",
    "species",
    "paths",
    "up_axis",
    "scale",
    "seed",
    "params",
    "materials",
    "description",
    "license",
    "recenter",
    "allowed_roots",
    "leaf_split",
}


def shipped_species_dir() -> Path:
    return Path(str(resources.files("lumifolia") / "data" / "species"))


def find_shipped_species(name: str) -> Path | None:
    p = shipped_species_dir() / f"{name}.toml"
    return p if p.is_file() else None


def shipped_species() -> list[str]:
    d = shipped_species_dir()
    return sorted(p.stem for p in d.glob("*.toml")) if d.is_dir() else []


def default_data_root() -> Path | None:
    env = os.environ.get("LUMIFOLIA_DATA")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for up in here.parents:
        cand = up.parent / "shared" / "data"
        if (up / "pyproject.toml").is_file() and cand.is_dir():
            return cand
    return None


def load_species_file(
    path: str | Path,
    *,
    up_axis: str | None = None,
    scale: float | None = None,
    data_root: str | Path | None = None,
    **options,
) -> PlantModel:
    """Load a species .toml (see the module docstring for the format)."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "species file not found")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"not valid TOML ({exc})") from None
    unknown = set(doc) - TOP_KEYS
    if unknown:
        raise InputFileError(path, f"unknown keys {sorted(unknown)} (allowed: {sorted(TOP_KEYS)})")
    if ("model" in doc) == ("species" in doc):
        raise InputFileError(path, "give exactly one of 'model' (a file) or 'species' (built-in)")
    paths = doc.get("paths", "file")
    if paths == "data":
        root = Path(data_root) if data_root is not None else default_data_root()
        if root is None:
            raise LumifoliaError(
                f"{path}: paths are relative to the data root, but none is set "
                "(pass data_root= or set LUMIFOLIA_DATA)"
            )
    elif paths == "file":
        root = path.parent
    else:
        raise InputFileError(path, "paths must be 'data' or 'file'")
    # explicit arguments win over the file; the file wins over defaults
    ua = up_axis if up_axis not in (None, "y") else doc.get("up_axis", "y")
    sc = scale if scale not in (None, 1.0) else doc.get("scale", 1.0)
    if isinstance(sc, bool) or not isinstance(sc, (int, float)) or not math.isfinite(sc) or sc <= 0:
        raise InputFileError(path, f"scale must be a positive finite number, got {sc!r}")
    if ua not in ("y", "z"):
        raise InputFileError(path, f"up_axis must be 'y' or 'z', got {ua!r}")
    materials = doc.get("materials", {})
    if not isinstance(materials, dict) or not all(isinstance(v, dict) for v in materials.values()):
        raise InputFileError(path, "[materials.NAME] tables expected")
    if "species" in doc:
        for key in ("allowed_roots", "leaf_split"):
            if key in doc:
                raise InputFileError(path, f"{key} is for model files, not built-in species")
        params = dict(doc.get("params", {}))
        params.update({k: v for k, v in options.items() if k not in ("recenter",)})
        seed = params.pop("seed", doc.get("seed", 0))
        try:
            model = build_species(doc["species"], seed, **params)
        except LimitError as exc:  # name the file that asked for it
            raise LimitError(f"{path}: {exc}") from None
        except InputFileError:
            raise
        except LumifoliaError as exc:
            raise InputFileError(path, str(exc)) from None
        if materials:
            from lumifolia.plants.materials_io import apply_overrides

            for p in model.parts:
                if p.material.name in materials:
                    apply_overrides(
                        p.material,
                        materials[p.material.name],
                        base_dir=root,
                        max_size=1024,
                        where=path,
                    )
        model = orient(model, ua, sc, recenter_model=False)
    else:
        model_path = Path(doc["model"]).expanduser()
        if not model_path.is_absolute():
            model_path = root / model_path
        opts = dict(options)
        opts.setdefault("recenter", bool(doc.get("recenter", True)))
        if "allowed_roots" in doc:
            roots = doc["allowed_roots"]
            if not isinstance(roots, list) or not all(isinstance(r, str) for r in roots):
                raise InputFileError(path, "allowed_roots must be a list of folder names")
            opts["allowed_roots"] = [_under(root, r) for r in roots] + list(
                opts.get("allowed_roots", ())
            )
        if "leaf_split" in doc:
            opts.setdefault("leaf_split", doc["leaf_split"])
        model = load_model_file(
            model_path,
            up_axis=ua,
            scale=sc,
            material_overrides=materials,
            override_base=root,
            **opts,
        )
    model.name = str(doc.get("name", path.stem))
    model.meta.update(species_file=str(path), kind=doc.get("kind", model.meta.get("kind")))
    return model


def _under(root: Path, p: str) -> Path:
    q = Path(p).expanduser()
    return q if q.is_absolute() else root / q
