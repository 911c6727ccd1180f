"""The level chain of one species: full mesh, simplified mesh, impostor."""

from __future__ import annotations

import warnings

from lumifolia.plants.model import PlantModel


def mesh_levels(model: PlantModel) -> list[PlantModel]:
    """[level 0, level 1] meshes: the model and ``lumifolia.plants.simplify(model, 1)`` with its
    leaf cards scaled to level 0's coverage (``lod.coverage.match_coverage``; cached).

    Falls back to the full mesh for level 1 when simplify fails on this model.
    """
    from lumifolia.lod.coverage import match_coverage
    from lumifolia.plants import simplify

    try:
        simple = simplify(model, 1)
    except Exception as exc:  # noqa: BLE001 - another stage's bug must not stop the viewer
        warnings.warn(
            f"plants.simplify failed on {model.name!r} ({exc}); level 1 uses the full mesh",
            stacklevel=2,
        )
        return [model, model]
    if not simple.parts or simple.n_triangles == 0:
        return [model, model]
    simple, _ = match_coverage(model, simple)
    return [model, simple]
