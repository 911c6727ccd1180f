"""`lumifolia plant info|export|list`."""

from __future__ import annotations

import argparse
import sys
import warnings

import numpy as np

from lumifolia.cli import add_json_flag, set_handler
from lumifolia.plants.model import PlantModel


def model_info(model: PlantModel) -> dict:
    """The facts `plant info` prints (JSON-able)."""
    from lumifolia.plants.coverage import material_alpha, opaque_fraction
    from lumifolia.plants.geometry import triangle_areas
    from lumifolia.plants.simplify import leaf_area

    mats: dict[str, dict] = {}
    zero_area = 0
    by_mat: dict[str, list] = {}
    for p in model.parts:
        by_mat.setdefault(p.material.name, []).append(p)
    for p in model.parts:
        m = p.material
        zero_area += int((triangle_areas(p.positions, p.faces) < 1e-14).sum())
        d = mats.get(m.name)
        if d is None:
            d = mats[m.name] = {
                "name": m.name,
                "kind": m.kind,
                "triangles": 0,
                "vertices": 0,
                "textures": list(m.texture_files),
                "alpha_mode": m.alpha_mode,
                "alpha_cutoff": float(m.alpha_cutoff),
                "double_sided": bool(m.double_sided),
                "roughness": float(m.schlick.roughness),
                "isotropy": float(m.schlick.isotropy),
                "f0": float(m.schlick.f0),
                "translucency": float(m.translucency),
                "translucency_color": [float(c) for c in m.translucency_color],
                "mean_albedo": [float(c) for c in m.mean_albedo],
                "normal_map": m.normal_texture is not None,
                "kind_reason": str(m.provenance.get("kind_reason", "built-in species")),
                "opaque_fraction": opaque_fraction(
                    [q.uvs for q in by_mat[m.name]],
                    [q.faces for q in by_mat[m.name]],
                    material_alpha(m),
                    m.alpha_cutoff,
                ),
                "provenance": {k: str(v) for k, v in m.provenance.items()},
            }
        d["triangles"] += p.n_triangles
        d["vertices"] += p.n_vertices
    b = model.bounds
    return {
        "name": model.name,
        "source": str(model.source) if model.source else None,
        "triangles": model.n_triangles,
        "vertices": model.n_vertices,
        "materials": list(mats.values()),
        "bounds": [[float(x) for x in b[0]], [float(x) for x in b[1]]],
        "height_m": float(b[1][1] - b[0][1]),
        "leaf_area_m2": leaf_area(model),
        "leaf_area_opaque_m2": leaf_area(model, opaque=True),
        "zero_area_triangles": zero_area,
        "leaf_split": model.meta.get("leaf_split", []),
    }


def _text_info(d: dict) -> str:
    lines = [
        f"{d['name']}: {d['triangles']} triangles, {d['vertices']} vertices, "
        f"height {d['height_m']:.2f} m, leaf area {d['leaf_area_m2']:.2f} m²",
        f"  bounds min {np.round(d['bounds'][0], 3).tolist()} max "
        f"{np.round(d['bounds'][1], 3).tolist()}",
    ]
    for m in d["materials"]:
        lines.append(
            f"  {m['name']}: {m['kind']}, {m['triangles']} triangles, alpha "
            f"{m['alpha_mode']}"
            + (f" {m['alpha_cutoff']:.3g}" if m["alpha_mode"] == "MASK" else "")
            + (", double-sided" if m["double_sided"] else "")
            + f", r={m['roughness']:.3g} p={m['isotropy']:.3g} f0={m['f0']:.3g}"
            + (f", translucency {m['translucency']:.2f}" if m["translucency"] else "")
        )
        lines.append(
            f"    kind: {m['kind_reason']}; opaque {100 * m['opaque_fraction']:.1f} % "
            "of its UV area"
        )
        for t in m["textures"]:
            lines.append(f"    texture {t}")
    for s in d.get("leaf_split", []):
        lines.append(
            f"  leaf split of {s['material']}: {s['components']} components, "
            f"{s['leaf_triangles']} leaf / {s['bark_triangles']} bark triangles "
            f"({s['reason']})"
        )
    return "\n".join(lines)


def _warnings_to_stderr() -> None:
    """One line per repair warning on stderr, no source lines (the CLI shows no tracebacks)."""

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"lumifolia: warning: {message}", file=sys.stderr)

    warnings.showwarning = show


def _load(args) -> PlantModel:
    from lumifolia.plants import load_plant

    _warnings_to_stderr()
    opts = {}
    if args.seed is not None:
        opts["seed"] = args.seed
    if getattr(args, "data_root", None):
        opts["data_root"] = args.data_root
    model = load_plant(args.plant, up_axis=args.up_axis, scale=args.scale, **opts)
    if getattr(args, "lod", 0):
        from lumifolia.plants import simplify

        model = simplify(model, args.lod)
    return model


def _info(args) -> dict:
    return model_info(_load(args))


def _export(args) -> dict:
    from lumifolia.plants.export import export_gltf

    model = _load(args)
    out = export_gltf(model, args.out)
    return {
        "out": str(out),
        "triangles": model.n_triangles,
        "vertices": model.n_vertices,
        "materials": [p.material.name for p in model.parts],
    }


def _list(args) -> dict | list:
    from lumifolia.plants import list_species
    from lumifolia.plants.species_file import shipped_species

    rows = list_species()
    if args.json:
        # the JSON answer is the list itself (cli prints dicts; print here and return None)
        import json

        sys.stdout.write(json.dumps(rows) + "\n")
        return None
    text = [f"{r['name']:<12} {r['kind']:<8} {r['triangles']:>8} triangles" for r in rows]
    text.append("species files: " + ", ".join(shipped_species()))
    print("\n".join(text))
    return None


# Each level halves the bark and thins the leaf cards; past 8 nothing is left to remove.
MAX_LOD = 8


def _common(p: argparse.ArgumentParser) -> None:
    from lumifolia.cli import float_in_range, int_in_range

    p.add_argument("plant", help="model file (.obj, .glb, .gltf, species .toml) or species name")
    p.add_argument("--seed", type=int, default=None, help="seed for procedural species")
    p.add_argument("--up-axis", choices=["y", "z"], default="y", help="source up axis")
    p.add_argument(
        "--scale",
        type=float_in_range(1e-9, 1e9),
        default=1.0,
        help="multiply coordinates (units → m; finite, > 0)",
    )
    p.add_argument("--data-root", default=None, help="data root for species files' paths")
    p.add_argument(
        "--lod",
        type=int_in_range(0, MAX_LOD),
        default=0,
        help=f"simplification level (0 = full … {MAX_LOD})",
    )


def register(subparsers) -> None:
    plant = subparsers.add_parser("plant", help="plant models: info, export, list species")
    sub = plant.add_subparsers(dest="plant_command", metavar="SUBCOMMAND")
    p = sub.add_parser("info", help="triangles, materials, bounds of a plant")
    _common(p)
    add_json_flag(p)
    set_handler(p, _info, _text_info)
    p = sub.add_parser("export", help="write a plant as glTF 2.0 (.glb)")
    _common(p)
    p.add_argument("--out", required=True, help="output .glb")
    add_json_flag(p)
    set_handler(p, _export)
    p = sub.add_parser("list", help="built-in species")
    add_json_flag(p)
    set_handler(p, _list)
