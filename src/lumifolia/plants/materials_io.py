"""Material helpers shared by the importers: texture binding, generated normal maps,
overrides from species files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.materials import BLEND_CUTOFF, Material, finish_material
from lumifolia.plants.mesh import warn
from lumifolia.plants.model import PlantModel
from lumifolia.plants.normalmap import normal_map_from_color
from lumifolia.plants.textures import load_texture

#: Strength of generated normal maps (paper §3.1) per material kind.
NORMAL_STRENGTH = {"bark": 6.0, "leaf": 6.0, "other": 2.0}

#: Plain colours (linear) used when a colour texture is missing.
PLAIN_COLOR = {
    "bark": np.array([0.12, 0.09, 0.065], np.float32),
    "leaf": np.array([0.06, 0.13, 0.03], np.float32),
    "other": np.array([0.5, 0.5, 0.5], np.float32),
}


def bind_color_texture(
    m: Material, path: Path, *, max_size: int, required: bool, where: str | Path
) -> bool:
    """Load a colour texture into ``m``. Missing and ``required`` → error; missing and not
    required → warning, plain colour for the material's kind (decided later), go on."""
    if not path.is_file():
        if required:
            from lumifolia.errors import InputFileError

            raise InputFileError(path, f"texture for material {m.name!r} not found")
        warn(f"{where}: texture {path} for material {m.name!r} is missing; using a plain colour")
        m.provenance["color_texture"] = f"missing: {path}"
        return False
    m.color_texture = load_texture(path, srgb=True, max_size=max_size)
    m.texture_files.append(str(path))
    return True


def plain_color_if_missing(m: Material) -> None:
    """After the kind is known: a material whose texture was missing gets a plain colour
    (PLAIN_COLOR of its kind; the file's base colour factor is usually white and would
    otherwise leave the plant looking like plaster)."""
    if m.color_texture is None and str(m.provenance.get("color_texture", "")).startswith("missing"):
        if m.provenance.get("base_color") != "species":
            m.base_color = PLAIN_COLOR[m.kind].copy()
            m.provenance["base_color"] = "plain colour (texture missing)"


def add_generated_normal_maps(model: PlantModel, strength: float | None = None) -> None:
    """Paper §3.1: every textured material without a normal map gets one from its colour."""
    seen: dict[int, np.ndarray] = {}
    for p in model.parts:
        m = p.material
        if m.normal_texture is not None or m.color_texture is None:
            continue
        key = id(m.color_texture)
        if key not in seen:
            s = NORMAL_STRENGTH[m.kind] if strength is None else float(strength)
            cut = m.alpha_cutoff if m.alpha_mode == "MASK" else None
            seen[key] = normal_map_from_color(m.color_texture, s, alpha_cutoff=cut)
        m.normal_texture = seen[key]
        m.provenance["normal_texture"] = "generated from colour (§3.1)"


OVERRIDE_KEYS = {
    "kind",
    "roughness",
    "isotropy",
    "f0",
    "translucency",
    "translucency_color",
    "alpha_mode",
    "alpha_cutoff",
    "double_sided",
    "base_color",
    "color_texture",
    "normal_texture",
}


def apply_overrides(
    m: Material, ov: dict, *, base_dir: Path, max_size: int, where: str | Path
) -> None:
    """Species-file settings for one material (they win over the file's and the guesses)."""
    unknown = set(ov) - OVERRIDE_KEYS
    if unknown:
        raise LumifoliaError(
            f"{where}: material {m.name!r}: unknown keys {sorted(unknown)} "
            f"(allowed: {sorted(OVERRIDE_KEYS)})"
        )
    prov = m.provenance
    if "color_texture" in ov:
        m.texture_files = [f for f in m.texture_files if f != prov.get("color_file")]
        bind_color_texture(
            m,
            _resolve(ov["color_texture"], base_dir),
            max_size=max_size,
            required=True,
            where=where,
        )
        prov["color_texture"] = "species"
    if "normal_texture" in ov:
        from lumifolia.plants.normalmap import decode_normal_map

        p = _resolve(ov["normal_texture"], base_dir)
        m.normal_texture = decode_normal_map(load_texture(p, srgb=False, max_size=max_size))
        m.texture_files.append(str(p))
        prov["normal_texture"] = "species"
    if "kind" in ov:
        if ov["kind"] not in ("bark", "leaf", "other"):
            raise LumifoliaError(f"{where}: material {m.name!r}: kind must be bark|leaf|other")
        m.kind = ov["kind"]
        prov["kind"] = "species"
        prov["kind_reason"] = f"the species file sets kind = {ov['kind']!r}"
    for key in ("roughness", "isotropy", "f0"):
        if key in ov:
            v = _num(ov[key], key, m, where, 0.0, 1.0)
            setattr(m.schlick, key, v)
            prov[key] = "species"
    if "translucency" in ov:
        m.translucency = _num(ov["translucency"], "translucency", m, where, 0.0, 1.0)
        prov["translucency"] = "species"
    if "translucency_color" in ov:
        m.translucency_color = _rgb(ov["translucency_color"], "translucency_color", m, where)
        prov["translucency"] = "species"
    if "base_color" in ov:
        m.base_color = _rgb(ov["base_color"], "base_color", m, where)
        prov["base_color"] = "species"
    if "alpha_mode" in ov:
        mode = str(ov["alpha_mode"]).upper()
        if mode not in ("OPAQUE", "MASK", "BLEND"):
            raise LumifoliaError(
                f"{where}: material {m.name!r}: alpha_mode must be OPAQUE|MASK|BLEND"
            )
        m.alpha_mode = mode
        if mode == "BLEND":
            m.alpha_mode, m.alpha_cutoff = "MASK", BLEND_CUTOFF
        prov["alpha_mode"] = "species"
    if "alpha_cutoff" in ov:
        m.alpha_cutoff = _num(ov["alpha_cutoff"], "alpha_cutoff", m, where, 0.0, 1.0)
    if "double_sided" in ov:
        m.double_sided = bool(ov["double_sided"])
        prov["double_sided"] = "species"


def finish_all(
    model: PlantModel, overrides: dict | None, *, base_dir: Path, max_size: int, where: str | Path
) -> None:
    """Overrides (species file), then kind rules and guesses, then plain colours."""
    overrides = overrides or {}
    names = {p.material.name for p in model.parts}
    missing = set(overrides) - names
    if missing:
        raise LumifoliaError(
            f"{where}: species file names materials {sorted(missing)} that the "
            f"model does not have (it has {sorted(names)})"
        )
    done: set[int] = set()
    for p in model.parts:
        m = p.material
        if id(m) in done:
            continue
        done.add(id(m))
        if m.name in overrides:
            apply_overrides(m, overrides[m.name], base_dir=base_dir, max_size=max_size, where=where)
        kind = m.kind if m.provenance.get("kind") == "species" else None
        finish_material(m, kind=kind)
        plain_color_if_missing(m)
        if m.kind == "leaf" and m.provenance.get("translucency") == "guess":
            # re-guess after a plain colour replaced a missing texture
            from lumifolia.materials import guess_translucency

            m.translucency_color, m.translucency = guess_translucency(m.mean_albedo)


def _resolve(p: str, base_dir: Path) -> Path:
    q = Path(p).expanduser()
    return q if q.is_absolute() else base_dir / q


def _num(v, key, m, where, lo, hi) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise LumifoliaError(f"{where}: material {m.name!r}: {key} must be a number") from None
    if not (lo <= x <= hi):
        raise LumifoliaError(f"{where}: material {m.name!r}: {key} must be in [{lo}, {hi}]")
    return x


def _rgb(v, key, m, where) -> np.ndarray:
    a = np.asarray(v, np.float64)
    if a.shape != (3,) or not np.isfinite(a).all() or (a < 0).any():
        raise LumifoliaError(f"{where}: material {m.name!r}: {key} must be 3 numbers ≥ 0")
    return a.astype(np.float32)
