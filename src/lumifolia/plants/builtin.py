"""Built-in procedural species, built once and handed out as copies.

Its own module (not api.py) so that species_file.py and simplify.py can build species without
importing the public entry points that import them (no import loop, issue 12 item 8).
"""

from __future__ import annotations

import copy
import json
from collections import OrderedDict
from functools import lru_cache

from lumifolia.plants.model import PlantModel
from lumifolia.plants.procedural.species import BUILTIN, build_builtin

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
