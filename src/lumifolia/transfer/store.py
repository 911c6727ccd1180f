"""Transfer files: save/load, content hash of the inputs, cache and partial-chunk paths."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np

from lumifolia.cache import Hasher, atomic_save_npz, default_cache_dir, load_npz
from lumifolia.errors import InputFileError
from lumifolia.plants.model import PlantModel
from lumifolia.transfer.types import Transfer

# Bump when the meaning of stored numbers changes, so old caches are recomputed.
TRANSFER_FORMAT = 1


def input_hash(model: PlantModel, settings: dict) -> str:
    """sha256 of every input that changes the result: mesh, materials (+ textures), settings."""
    h = Hasher().add_json({"format": TRANSFER_FORMAT, "settings": settings})
    for part in model.parts:
        for a in (part.positions, part.normals, part.faces):
            h.add_array(np.asarray(a))
        h.add_array(np.asarray(part.uvs) if part.uvs is not None else np.zeros(0))
        m = part.material
        h.add_json(
            {
                "name": m.name,
                "kind": m.kind,
                "alpha_mode": m.alpha_mode,
                "alpha_cutoff": float(m.alpha_cutoff),
                "double_sided": bool(m.double_sided),
                "translucency": float(m.translucency),
            }
        )
        h.add_array(np.asarray(m.base_color, np.float32))
        h.add_array(np.asarray(m.translucency_color, np.float32))
        h.add_array(np.asarray(m.color_texture) if m.color_texture is not None else np.zeros(0))
    return h.hexdigest()


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name or "plant")[:40]


def resolve_cache_dir(cache_dir: str | Path | None) -> Path:
    return Path(cache_dir) if cache_dir is not None else default_cache_dir() / "transfer"


def cache_file(cache_dir: Path, model: PlantModel, digest: str) -> Path:
    return cache_dir / f"{_slug(model.name)}-{digest[:20]}.npz"


def partial_dir(cache_dir: Path, digest: str) -> Path:
    return cache_dir / "partial" / digest[:20]


def remove_partial(cache_dir: Path, digest: str) -> None:
    shutil.rmtree(partial_dir(cache_dir, digest), ignore_errors=True)


def save_transfer(path: str | Path, transfer: Transfer) -> None:
    """Write a Transfer as .npz atomically (float32 arrays, settings as JSON)."""
    atomic_save_npz(
        path,
        format=np.array(TRANSFER_FORMAT),
        order=np.array(transfer.order),
        shadowed=np.asarray(transfer.shadowed, np.float32),
        interreflected=np.asarray(transfer.interreflected, np.float32),
        part_offsets=np.asarray(transfer.part_offsets, np.int64),
        settings=np.array(json.dumps(transfer.settings, sort_keys=True)),
        input_hash=np.array(transfer.input_hash),
    )


def load_transfer(path: str | Path) -> Transfer:
    """Read a file written by :func:`save_transfer`; bad or truncated files raise InputFileError."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "transfer file not found")
    try:
        d = load_npz(path)
    except Exception as exc:  # zipfile.BadZipFile, ValueError, OSError, EOFError ...
        raise InputFileError(
            path, f"not a readable transfer .npz ({exc.__class__.__name__}: {exc})"
        ) from None
    need = (
        "format",
        "order",
        "shadowed",
        "interreflected",
        "part_offsets",
        "settings",
        "input_hash",
    )
    missing = [k for k in need if k not in d]
    if missing:
        raise InputFileError(path, f"transfer file lacks {', '.join(missing)}")
    if int(d["format"]) != TRANSFER_FORMAT:
        raise InputFileError(
            path, f"transfer format {int(d['format'])}, expected {TRANSFER_FORMAT}"
        )
    order = int(d["order"])
    sh_, ir = d["shadowed"], d["interreflected"]
    v = sh_.shape[0]
    if sh_.shape != (v, 2, order * order) or ir.shape != (v, 2, order * order, 3):
        raise InputFileError(
            path, f"transfer arrays have shapes {sh_.shape}, {ir.shape} for order {order}"
        )
    if not (np.isfinite(sh_).all() and np.isfinite(ir).all()):
        raise InputFileError(path, "transfer holds NaN/Inf")
    try:
        settings = json.loads(str(d["settings"]))
    except json.JSONDecodeError as exc:
        raise InputFileError(path, f"bad settings JSON ({exc})") from None
    return Transfer(
        order=order,
        shadowed=sh_.astype(np.float32),
        interreflected=ir.astype(np.float32),
        part_offsets=d["part_offsets"].astype(np.int64),
        settings=settings,
        input_hash=str(d["input_hash"]),
    )
