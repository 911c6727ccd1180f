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
    translucency_color: np.ndarray = field(
        default_factory=lambda: np.array([0.0, 0.0, 0.0], np.float32)
    )
    translucency: float = 0.0
    # Specular tint of the glossy layer (KHR_materials_specular specularColorFactor); the paper's
    # upper layer is white, so this is informational unless a renderer wants it.
    specular_color: np.ndarray = field(
        default_factory=lambda: np.array([1.0, 1.0, 1.0], np.float32)
    )
    # Where each parameter came from ("file", "guess", "species"), for `plant info` and docs.
    provenance: dict = field(default_factory=dict)

    @property
    def mean_albedo(self) -> np.ndarray:
        """Average diffuse albedo (RGB): base colour × the mean opaque texel of the colour map."""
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


# --- conversion rules and documented guesses (docs/plants.md, "Materials") ---------------------

#: BLEND materials are drawn as cut-outs at this alpha threshold (no sorting of leaves).
BLEND_CUTOFF = 0.5

LEAF_WORDS = ("leaf", "leaves", "needle", "foliage", "frond", "grass", "blade", "petal", "herb")
BARK_WORDS = ("bark", "trunk", "wood", "branch", "stem", "twig", "stalk", "log")

#: Guessed Schlick parameters per kind. r is Schlick's roughness (his Z(t) equals GGX with
#: alpha² = r), f0 from refractive indices n ≈ 1.42–1.5 (cellulose, cuticular wax).
SCHLICK_GUESS = {
    "bark": SchlickParams(roughness=0.6, isotropy=1.0, f0=0.03),
    "leaf": SchlickParams(roughness=0.15, isotropy=1.0, f0=0.035),
    "other": SchlickParams(roughness=0.5, isotropy=1.0, f0=0.04),
}

#: Diffuse transmission strength of leaves relative to their reflectance (thin broad leaves
#: transmit about as much as they reflect in the visible; needles are thick).
LEAF_TRANSLUCENCY_STRENGTH = 0.8
#: Transmitted light is yellower than reflected light (more red/green passes the mesophyll).
LEAF_TRANSLUCENCY_TINT = np.array([1.05, 1.10, 0.70], np.float32)
#: Reflectance + transmittance of any channel is kept at or below this (energy conservation).
MAX_REFLECT_PLUS_TRANSMIT = 0.95


def classify_kind(
    name: str,
    alpha_mode: str = "OPAQUE",
    color_texture: np.ndarray | None = None,
    alpha_cutoff: float = 0.5,
) -> MaterialKind:
    """bark | leaf | other, by the rules of :func:`classify_kind_reason`."""
    return classify_kind_reason(name, alpha_mode, color_texture, alpha_cutoff)[0]


def classify_kind_reason(
    name: str,
    alpha_mode: str = "OPAQUE",
    color_texture: np.ndarray | None = None,
    alpha_cutoff: float = 0.5,
) -> tuple[MaterialKind, str]:
    """(bark | leaf | other, why), by these rules in order:

    1. the name contains a leaf word (leaf, needle, foliage, grass, ...) → leaf;
    2. the name contains a bark word (bark, trunk, wood, branch, stem, twig, ...) → bark;
    3. alpha_mode MASK/BLEND, or a colour texture whose alpha cuts out ≥ 5 % of texels → leaf;
    4. otherwise → other.
    """
    low = name.lower()
    for w in LEAF_WORDS:
        if w in low:
            return "leaf", f"name {name!r} contains the leaf word {w!r}"
    for w in BARK_WORDS:
        if w in low:
            return "bark", f"name {name!r} contains the bark word {w!r}"
    if alpha_mode in ("MASK", "BLEND"):
        return "leaf", f"alpha mode {alpha_mode} (a cut-out)"
    if color_texture is not None and color_texture.ndim == 3 and color_texture.shape[2] == 4:
        cut = float((color_texture[..., 3] < alpha_cutoff).mean())
        if cut >= 0.05:
            return "leaf", f"its colour texture's alpha cuts out {100 * cut:.1f} % of texels"
    return "other", "no leaf or bark word in the name, no cut-out"


def roughness_from_gltf(perceptual_roughness: float) -> float:
    """glTF roughnessFactor ρ → Schlick r: glTF's GGX alpha = ρ², Schlick's r = alpha²."""
    return float(np.clip(perceptual_roughness, 0.0, 1.0)) ** 4


def roughness_from_phong(ns: float) -> float:
    """MTL Ns (Phong exponent) → Schlick r ≈ Beckmann alpha² = 2 / (Ns + 2)."""
    return float(np.clip(2.0 / (max(float(ns), 0.0) + 2.0), 0.0, 1.0))


def f0_from_ior(ior: float) -> float:
    return float(((ior - 1.0) / (ior + 1.0)) ** 2)


def guess_translucency(
    albedo: np.ndarray, strength: float = LEAF_TRANSLUCENCY_STRENGTH
) -> tuple[np.ndarray, float]:
    """Leaf translucency (colour, strength) from its mean albedo.

    colour = albedo × LEAF_TRANSLUCENCY_TINT (≤ 1); the strength is lowered if needed so that
    reflectance + transmittance ≤ MAX_REFLECT_PLUS_TRANSMIT in every channel.
    """
    a = np.clip(np.asarray(albedo, np.float32), 0.0, 1.0)
    color = np.clip(a * LEAF_TRANSLUCENCY_TINT, 0.0, 1.0).astype(np.float32)
    room = np.where(color > 1e-6, (MAX_REFLECT_PLUS_TRANSMIT - a) / np.maximum(color, 1e-6), np.inf)
    s = float(np.clip(min(strength, float(room.min())), 0.0, 1.0))
    return color, s


def finish_material(
    m: Material, *, kind: MaterialKind | None = None, translucency_strength: float | None = None
) -> Material:
    """Apply the kind rules to a freshly imported/built material, in place (and return it).

    Fills only what the source did not set (see ``m.provenance``): kind, Schlick guesses,
    leaf translucency; BLEND becomes MASK at BLEND_CUTOFF; leaves are always double-sided.
    """
    prov = m.provenance
    if kind is not None:
        m.kind = kind
        prov["kind"] = prov.get("kind", "species")
        prov.setdefault("kind_reason", f"set to {kind} by the species file")
    elif "kind" not in prov:
        m.kind, prov["kind_reason"] = classify_kind_reason(
            m.name, m.alpha_mode, m.color_texture, m.alpha_cutoff
        )
        prov["kind"] = "rule"
    guess = SCHLICK_GUESS[m.kind]
    for key in ("roughness", "isotropy", "f0"):
        if key not in prov:
            setattr(m.schlick, key, getattr(guess, key))
            prov[key] = "guess"
    if m.alpha_mode == "BLEND":
        m.alpha_mode = "MASK"
        m.alpha_cutoff = BLEND_CUTOFF
        prov["alpha_mode"] = "BLEND→MASK"
    if m.kind == "leaf":
        m.double_sided = True
        if (
            m.alpha_mode == "OPAQUE"
            and m.color_texture is not None
            and m.color_texture.shape[-1] == 4
            and float(m.color_texture[..., 3].min()) < 0.5
        ):
            m.alpha_mode = "MASK"
            prov.setdefault("alpha_mode", "guess (texture has alpha)")
        if "translucency" not in prov:
            s = (
                LEAF_TRANSLUCENCY_STRENGTH
                if translucency_strength is None
                else translucency_strength
            )
            m.translucency_color, m.translucency = guess_translucency(m.mean_albedo, s)
            prov["translucency"] = "guess"
    return m
