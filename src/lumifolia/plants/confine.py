"""Confinement of the files a model refers to (issue 16 item 2).

A model file (OBJ, MTL, glTF) may name other files: material libraries, textures, buffers.
Those must lie inside the model's own folder, or inside a folder the user names
(``allowed_roots``: the ``load_plant`` option or the species-file key). Absolute paths and
``..`` that leave those folders, and URLs, are refused with an error naming the model file and
the reference, so a downloaded model cannot make us read (or ``plant export`` embed) a file
elsewhere on the disk. Scene and species files are the user's own and may point anywhere on
purpose; they are not confined.
"""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

from lumifolia.errors import InputFileError

# "scheme://..." or "scheme:" other than a Windows drive letter ("C:\")
_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]+:")


def resolve_reference(
    model_file: str | Path,
    ref: str,
    allowed_roots=(),
    *,
    what: str = "file",
    url_encoded: bool = False,
) -> Path:
    """The path that ``ref`` (named in ``model_file``) points at, once it is known to lie inside
    the model's folder or an allowed root. ``url_encoded``: glTF URIs are percent-encoded."""
    model_file = Path(model_file)
    raw = ref.strip()
    if _URL.match(raw) and not re.match(r"^[A-Za-z]:[\\/]", raw):
        raise InputFileError(
            model_file, f"{what} {ref!r} is a URL; only files beside the model are read"
        )
    name = unquote(raw) if url_encoded else raw
    name = name.replace("\\", "/")  # Windows exporters write backslashes
    if "\x00" in name:
        raise InputFileError(model_file, f"{what} {ref!r}: bad file name")
    base = model_file.parent
    cand = Path(name)
    target = cand if cand.is_absolute() else base / cand
    roots = [base] + [Path(r) for r in allowed_roots or ()]
    real = target.resolve(strict=False)
    for r in roots:
        if real.is_relative_to(r.resolve(strict=False)):
            return target
    allowed = ", ".join(str(r) for r in roots)
    raise InputFileError(
        model_file,
        f"{what} {ref!r} lies outside the model's folder (allowed: "
        f"{allowed}); move it beside the model or name its folder in "
        "allowed_roots (species-file key or load_plant option)",
    )
