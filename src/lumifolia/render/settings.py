"""RenderSettings: every switch and knob of a frame in one plain dataclass.

Only frame knobs live here; what the offline bake computes (SH order, PRT samples and
bounces, terrain transfer, impostor resolution) is :class:`lumifolia.baked.BakeSettings`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

from lumifolia.lod.select import LodSettings

Mode = Literal["full", "baseline", "depth"]


@dataclass(frozen=True)
class RenderSettings:
    """What to draw and how.

    mode: "full" (Schlick two-layer sun, translucency, normal maps, PRT indirect),
        "baseline" (the seed paper's default OpenGL light model: ambient + Lambert +
        Blinn-Phong, with the same shadow map), or "depth" (depth only, for benchmarks).
    shadows / prt / translucency / normal_maps: turn single terms off in full mode
        (prt=False falls back to unshadowed SH irradiance, i.e. the clamped cosine).
    sky: draw the HDR sky behind the scene.
    msaa: samples of the HDR target (1 = none); with > 1 cut-out leaves use alpha-to-coverage.
    ev: manual exposure value (linear scale 2^-ev before the tone curve); None = automatic
        from the frame's log-average luminance (key ``key_value``).
    shadow_map_size: resolution of each cascade's tile in the shadow atlas.
    cascades: number of shadow cascades (1–4).
    shadow_distance: farthest view depth that gets shadows (None = fitted to the scene).
    lod: level-of-detail selection by projected size (lumifolia.lod.select); None = every
        plant at level 0 (the full model).
    lod_colors: tint each level (viewer debugging; red 0, yellow 1, green impostor).
    aerial: aerial perspective (single-scattering air between the eye and every surface,
        lumifolia.atmosphere, from the scene's sun and sky) on every draw's colour, in full
        and baseline mode alike (it is atmosphere, not surface light); the sky pass is left
        alone (the sky already holds its atmosphere).
    ground_detail: the terrain's ground material (lumifolia.ground: per-class detail albedo
        relative to the class mean, so the terrain's own albedo stays the mean, and in full
        mode with normal_maps the detail normal map).
        Both off by default for now: on, they move the point probes of the vacuum /
        uniform-grey analytic tests (tests/render/test_shadows.py: ground detail ≈ 10 % at a
        3×3-pixel probe, the mean kept; test_instancing_cli.py: 10–20 m of air ≈ 0.65 %).
    """

    mode: Mode = "full"
    shadows: bool = True
    prt: bool = True
    translucency: bool = True
    normal_maps: bool = True
    sky: bool = True
    msaa: int = 4
    ev: float | None = None
    key_value: float = 0.18
    shadow_map_size: int = 2048
    cascades: int = 4
    shadow_distance: float | None = None
    split_lambda: float = 0.75
    normal_offset_texels: float = 1.5
    polygon_offset: tuple[float, float] = (1.5, 2.0)
    phong_exponent: float = 32.0
    lod: LodSettings | None = field(default_factory=LodSettings)
    lod_colors: bool = False
    aerial: bool = False
    ground_detail: bool = False
    skirt: bool = False  # ground to the horizon: far skirt + horizon plane (ground_cover_pass)
    ground_cover: bool = False  # grass and herbs instanced near the eye (render/ground_cover.py)
    glossy_indirect: bool = False  # full: the top layer reflects the SH sky (13.3; compare: on)
    crown_volume: bool = True  # full: per-species occlusion volume on the PRT (issue 13.1)

    @classmethod
    def draft(cls, **changes) -> RenderSettings:
        """Smaller shadow maps and less MSAA for a quick first render."""
        base = {"shadow_map_size": 1024, "msaa": 2}
        base.update(changes)
        return cls(**base)

    def with_(self, **changes) -> RenderSettings:
        return replace(self, **changes)

    def validated(self) -> RenderSettings:
        from lumifolia.errors import LumifoliaError

        if self.mode not in ("full", "baseline", "depth"):
            raise LumifoliaError(f"render mode must be full, baseline or depth, not {self.mode!r}")
        if not 1 <= self.cascades <= 4:
            raise LumifoliaError(f"cascades must be 1..4, not {self.cascades}")
        if self.msaa < 1 or self.msaa & (self.msaa - 1):
            raise LumifoliaError(f"msaa must be 1, 2, 4, 8 or 16 samples, not {self.msaa}")
        if self.shadow_map_size < 16:
            raise LumifoliaError(f"shadow_map_size too small: {self.shadow_map_size}")
        return self
