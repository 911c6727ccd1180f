"""Material parameters: Schlick's two-layer reflectance plus leaf translucency.

The seed paper (Clasen & Hege, after Schlick 1994) shades with two layers: an
upper glossy, white, Fresnel-weighted layer (roughness r, isotropy p, Fresnel
reflectance at normal incidence f0) over a lower diffuse layer that carries the
colour map. Leaves add diffuse transmission (translucency colour × strength)
and are two-sided.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

MaterialKind = Literal["bark", "leaf", "other"]
AlphaMode = Literal["OPAQUE", "MASK", "BLEND"]


@dataclass
class SchlickParams:
    """Upper glossy layer of Schlick's model (1994).

    roughness: r in [0, 1] (0 = mirror, 1 = diffuse-like lobe).
    isotropy: p in [0, 1] (1 = isotropic; small = strongly anisotropic).
    f0: Fresnel reflectance at normal incidence of the white top layer (≈0.03–0.05 for
        plant cuticles and bark).
    """

    roughness: float = 0.5
    isotropy: float = 1.0
    f0: float = 0.04


@dataclass
class Material:
    """Everything the shading stages need to know about one material."""

    name: str
    kind: MaterialKind = "other"
    base_color: np.ndarray = field(default_factory=lambda: np.array([0.5, 0.5, 0.5], np.float32))
    # Textures as float32 arrays, linear RGB (colour: H×W×4 with alpha; normal: H×W×3 in [-1,1]).
    color_texture: np.ndarray | None = None
    normal_texture: np.ndarray | None = None
    texture_files: list[str] = field(default_factory=list)
    alpha_mode: AlphaMode = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    schlick: SchlickParams = field(default_factory=SchlickParams)
    translucency_color: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0], np.float32))
    translucency: float = 0.0

    @property
    def mean_albedo(self) -> np.ndarray:
        """Average diffuse albedo (RGB): base colour times the mean opaque texel of the colour map."""
        base = np.asarray(self.base_color, np.float32)
        if self.color_texture is None:
            return base
        tex = self.color_texture
        if tex.shape[-1] == 4:
            mask = tex[..., 3] >= self.alpha_cutoff
            if mask.any():
                return base * tex[..., :3][mask].mean(axis=0)
        return base * tex[..., :3].reshape(-1, 3).mean(axis=0)

    @property
    def transmittance(self) -> np.ndarray:
        """Diffuse transmission albedo (RGB) = translucency colour × strength."""
        return np.asarray(self.translucency_color, np.float32) * float(self.translucency)
