"""Transfer: the per-vertex result of the PRT precompute."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Transfer:
    """Per-vertex irradiance transfer of a PlantModel (all parts concatenated, in part order).

    Two hemispheres per vertex: index 0 is the side the vertex normal points to, 1 the
    opposite side (leaves and double-sided materials use it; vertices of other materials,
    i.e. bark, store zeros there). ``T · L`` with L the SH radiance coefficients of the
    environment in the *object* frame gives irradiance (before albedo) on that side:

    shadowed (V, 2, n²) float32: light straight from the environment, occluded by the plant
        itself (alpha cut-outs honoured): ∫ V(ω) max(±n·ω, 0) y(ω) dω. Lit by the residual sky.
    interreflected (V, 2, n², 3) float32: light that reached the side after ≥1 bounce inside
        the plant (RGB because other surfaces' albedo colours it). Lit by residual sky + sun in SH.

    Outgoing radiance a viewer on side s sees (diffuse part):
        albedo/π · E_s + transmittance/π · E_(1-s),
        E = shadowed·L_res + interreflected·(L_res + L_sun)
    """

    order: int
    shadowed: np.ndarray
    interreflected: np.ndarray
    part_offsets: np.ndarray
    settings: dict = field(default_factory=dict)
    input_hash: str = ""
