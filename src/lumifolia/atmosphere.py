"""Aerial perspective: single scattering along a view ray (numpy mirror of shaders/aerial.glsl).

A surface at distance d seen along unit direction v from a camera at height y0 reaches the
eye as ``L·T(d, v) + L_in(d, v)``:

- T = exp(−τ), τ = ∫ σ_e(y(s)) ds with y(s) = y0 + s·v_y: extinction of Rayleigh (molecules)
  and Mie (aerosols) with exponential height profiles, ρ(y) = exp(−(y + altitude)/H). The
  optical depth has a closed form on a flat earth (fine below ~100 km of distance):
  τ = σ_e(y0)·H·(1 − exp(−d·v_y/H))/v_y  (→ σ_e(y0)·d for v_y → 0).
- L_in = ∫ T(s) [σ_R(s)(P_R(θ)E + L̄) + σ_Ms(s)(P_M(θ)E + L̄)] ds: single scattering of the
  sun (irradiance E on a plane facing it, :class:`lumifolia.sky.Sun`, taken as constant along
  the ray: it is measured at the ground, and the terrain's shadow on the air is ignored) and
  of the sky, isotropically, with L̄ the sky's mean radiance over the sphere (its SH band 0,
  L̄ = c₀₀·Y₀₀). θ: angle between v and the sun. P_R = 3(1+cos²θ)/(16π) (Rayleigh),
  P_M = Cornette–Shanks with g = 0.8.
- The integral is a sum over ``steps`` segments, each with its coefficients at the midpoint
  and the exact transmittance at its ends: Δ L_in = (source/σ_e)(T(s₀) − T(s₁)) (Hillaire
  2015, "Physically based and unified volumetric rendering in Frostbite": energy-conserving
  integration). So L_in → source/σ_e as T → 0 and a horizontal ray of any length is exact.

Coefficients (Rec.709 channels at 610, 550, 465 nm, the wavelengths the physical sky's sun
colour uses, lumifolia/sky/physical.py):
- Rayleigh: σ_R(550 nm) = 13.558e-6 /m at sea level (Bruneton 2017, "precomputed atmospheric
  scattering", new implementation constants), ∝ λ⁻⁴; H_R = 8 km; no absorption.
- Mie from the **turbidity** T, the same relation the physical sky uses (Preetham 1999):
  Ångström β = 0.04608·T − 0.04586, α = 1.3: vertical aerosol optical depth
  τ_a(λ) = β·(λ/1 µm)^−α, spread over a scale height H_M = 1.2 km: σ_Me(0) = τ_a/H_M;
  single-scattering albedo 0.9 (σ_Ms = 0.9·σ_Me, as Bruneton's). **Matched to the physical
  sky's turbidity** (a scene under a physical sky uses its T; under an HDR sky, T = 3, the
  physical sky's default). Not fitted to an HDR sky's horizon: in single scattering the
  far-field radiance L_in(∞) = source/σ_e hardly depends on the density (it sets only the
  distance scale), so a horizon colour cannot tell the density (docs/look.md).

Hand-written: no maintained Python package does aerial perspective for a rasteriser; the
formulas are a few lines each and mirrored in GLSL (tests/look compare the two).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lumifolia.errors import LumifoliaError

WAVELENGTHS_NM = np.array([610.0, 550.0, 465.0])
RAYLEIGH_550 = 13.558e-6  # 1/m at sea level
RAYLEIGH_SCALE_HEIGHT = 8000.0
MIE_SCALE_HEIGHT = 1200.0
MIE_ALBEDO = 0.9
MIE_G = 0.8
ANGSTROM_ALPHA = 1.3
Y00 = 0.5 / np.sqrt(np.pi)
KOSCHMIEDER = -np.log(0.02)  # 3.912: visibility V = 3.912/σ_e (2 % contrast threshold)


@dataclass(frozen=True)
class Atmosphere:
    """Sea-level coefficients (1/m, RGB) and scale heights (m); ``altitude`` (m) of world y = 0."""

    rayleigh: np.ndarray
    mie_scattering: np.ndarray
    mie_extinction: np.ndarray
    rayleigh_height: float = RAYLEIGH_SCALE_HEIGHT
    mie_height: float = MIE_SCALE_HEIGHT
    mie_g: float = MIE_G
    altitude: float = 0.0
    turbidity: float | None = None

    def extinction_at(self, y: np.ndarray | float) -> np.ndarray:
        """σ_e (..., 3) at world height y."""
        r, m = self._densities(y)
        return r[..., None] * self.rayleigh + m[..., None] * self.mie_extinction

    def visibility(self, y: float = 0.0) -> np.ndarray:
        """Koschmieder meteorological range 3.912/σ_e (m, RGB) at height y."""
        with np.errstate(divide="ignore"):
            return KOSCHMIEDER / self.extinction_at(y)

    def _densities(self, y) -> tuple[np.ndarray, np.ndarray]:
        h = np.asarray(y, np.float64) + self.altitude
        return np.exp(-h / self.rayleigh_height), np.exp(-h / self.mie_height)


def rayleigh_coefficients() -> np.ndarray:
    return RAYLEIGH_550 * (550.0 / WAVELENGTHS_NM) ** 4


def atmosphere_from_turbidity(turbidity: float, altitude: float = 0.0) -> Atmosphere:
    """Rayleigh + the aerosols of Preetham's turbidity T (T = 1: molecules only)."""
    t = float(turbidity)
    if not np.isfinite(t) or not 1.0 <= t <= 64.0:
        raise LumifoliaError(f"turbidity {turbidity!r}: must be within [1, 64]")
    beta = max(0.04608 * t - 0.04586, 0.0)
    tau = beta * (WAVELENGTHS_NM / 1000.0) ** (-ANGSTROM_ALPHA)
    ext = tau / MIE_SCALE_HEIGHT
    return Atmosphere(
        rayleigh=rayleigh_coefficients(),
        mie_scattering=MIE_ALBEDO * ext,
        mie_extinction=ext,
        altitude=float(altitude),
        turbidity=t,
    )


def clear_atmosphere() -> Atmosphere:
    """No air at all: T = 1, L_in = 0 (aerial perspective off)."""
    z = np.zeros(3)
    return Atmosphere(rayleigh=z, mie_scattering=z, mie_extinction=z)


@dataclass(frozen=True)
class AerialLight:
    """What lights the air: sun direction (unit, towards the sun), its irradiance E (RGB) on a
    plane facing it, the sky's mean radiance L̄ (RGB) over the sphere, and a per-channel
    ``gain`` on both sources (1 = pure single scattering; :meth:`matched_to_horizon`)."""

    sun_direction: np.ndarray
    sun_irradiance: np.ndarray
    ambient: np.ndarray
    gain: np.ndarray = field(default_factory=lambda: np.ones(3))

    @staticmethod
    def from_skylight(sky) -> AerialLight:
        """From a :class:`lumifolia.sky.SkyLight`: its sun and its SH band 0."""
        amb = np.maximum(np.asarray(sky.sh[0], np.float64) * Y00, 0.0)
        if sky.sun is None:
            return AerialLight(np.array([0.0, 1.0, 0.0]), np.zeros(3), amb)
        return AerialLight(
            np.asarray(sky.sun.direction, np.float64),
            np.asarray(sky.sun.irradiance, np.float64),
            amb,
        )

    def matched_to_horizon(self, atm: Atmosphere, sky) -> AerialLight:
        """The same light with ``gain`` = sky horizon / L_in(∞), both averaged over azimuth.

        Single scattering misses the higher orders a real (or Hosek–Wilkie) horizon holds
        (measured: L_in(∞) ≈ 0.55–0.7 of Hosek–Wilkie's horizon, 0.9–1.3 of Preetham's;
        docs/look.md). This gain makes distant terrain fade to exactly the horizon colour of
        the sky that lights the scene; the density (the distance scale) stays the turbidity's.
        """
        from lumifolia.equirect import pixel_directions

        img = np.asarray(sky.residual)
        h, w = img.shape[:2]
        band = horizon_radiance(img).mean(axis=0)
        plain = AerialLight(self.sun_direction, self.sun_irradiance, self.ambient)
        ff = far_field(atm, plain, pixel_directions(w, h)[h // 2]).mean(axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            gain = np.where(ff > 0.0, band / ff, 1.0)
        return AerialLight(self.sun_direction, self.sun_irradiance, self.ambient, gain)


def _unit(dirs) -> np.ndarray:
    d = np.asarray(dirs, np.float64)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _depth_factor(vy: np.ndarray, s: np.ndarray, height: float) -> np.ndarray:
    """∫0^s exp(−t·v_y/H) dt, stable for v_y → 0 (expm1)."""
    k = vy / height
    small = np.abs(k * s) < 1e-6
    safe = np.where(small, 1.0, k)
    return np.where(small, s * (1.0 - 0.5 * k * s), -np.expm1(-safe * s) / safe)


def optical_depth(atm: Atmosphere, y0, dirs, d) -> np.ndarray:
    """τ (..., 3) from height y0 along unit ``dirs`` (..., 3) over distance d (m)."""
    v = _unit(dirs)
    d = np.asarray(d, np.float64)
    r0, m0 = atm._densities(y0)
    r0, m0 = np.asarray(r0), np.asarray(m0)
    fr = _depth_factor(v[..., 1], d, atm.rayleigh_height)
    fm = _depth_factor(v[..., 1], d, atm.mie_height)
    return (r0 * fr)[..., None] * atm.rayleigh + (m0 * fm)[..., None] * atm.mie_extinction


def transmittance(atm: Atmosphere, y0, dirs, d) -> np.ndarray:
    """T(d, v) = exp(−τ), (..., 3)."""
    return np.exp(-optical_depth(atm, y0, dirs, d))


def phase_rayleigh(mu: np.ndarray) -> np.ndarray:
    return 3.0 / (16.0 * np.pi) * (1.0 + mu * mu)


def phase_mie(mu: np.ndarray, g: float = MIE_G) -> np.ndarray:
    """Cornette–Shanks (1992): Henyey–Greenstein-like forward peak with a Rayleigh-like tail."""
    g2 = g * g
    return (
        3.0
        / (8.0 * np.pi)
        * (1.0 - g2)
        * (1.0 + mu * mu)
        / ((2.0 + g2) * np.power(1.0 + g2 - 2.0 * g * mu, 1.5))
    )


def in_scattering(atm: Atmosphere, light: AerialLight, y0, dirs, d, steps: int = 16) -> np.ndarray:
    """L_in (..., 3): radiance scattered into the ray over [0, d] (see the module doc)."""
    v = _unit(dirs)
    d = np.asarray(d, np.float64)
    mu = v @ _unit(light.sun_direction)
    sun = np.asarray(light.sun_irradiance, np.float64)
    amb = np.asarray(light.ambient, np.float64)
    gain = np.asarray(light.gain, np.float64)
    src_r = gain * (phase_rayleigh(mu)[..., None] * sun + amb)  # per unit Rayleigh scattering
    src_m = gain * (phase_mie(mu, atm.mie_g)[..., None] * sun + amb)
    out = np.zeros(np.broadcast_shapes(v.shape, np.shape(d) + (3,)))
    t_prev = np.ones_like(out)
    for i in range(int(steps)):
        s1 = d * ((i + 1) / steps)
        sm = d * ((i + 0.5) / steps)
        t_next = transmittance(atm, y0, v, s1)
        r, m = atm._densities(np.asarray(y0) + sm * v[..., 1])
        r, m = np.asarray(r)[..., None], np.asarray(m)[..., None]
        sig_e = r * atm.rayleigh + m * atm.mie_extinction
        src = r * atm.rayleigh * src_r + m * atm.mie_scattering * src_m
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(sig_e > 0.0, src / sig_e, 0.0)
        out += ratio * (t_prev - t_next)
        t_prev = t_next
    return out


def far_field(atm: Atmosphere, light: AerialLight, dirs) -> np.ndarray:
    """L_in(∞) of a horizontal ray at world y = 0: source/σ_e at the ground (T → 0)."""
    return in_scattering(atm, light, 0.0, np.asarray(dirs) * [1.0, 0.0, 1.0], 1e9, steps=1)


def apply(radiance, atm: Atmosphere, light: AerialLight, y0, dirs, d, steps: int = 16):
    """Surface radiance (..., 3) seen through the air: L·T + L_in."""
    return np.asarray(radiance) * transmittance(atm, y0, dirs, d) + in_scattering(
        atm, light, y0, dirs, d, steps
    )


def horizon_radiance(sky_image: np.ndarray, elevation_deg: tuple[float, float] = (0.5, 3.0)):
    """Azimuth-resolved mean radiance (W, 3) of an equirect sky in an elevation band."""
    h = sky_image.shape[0]
    el = 90.0 - (np.arange(h) + 0.5) / h * 180.0
    rows = (el >= elevation_deg[0]) & (el <= elevation_deg[1])
    if not rows.any():
        raise LumifoliaError("sky map too coarse for a horizon band")
    return np.asarray(sky_image, np.float64)[rows].mean(axis=0)


def aerial_uniforms(atm: Atmosphere, light: AerialLight, name: str = "u_aerial") -> dict:
    """Values for ``uniform Aerial <name>;`` of shaders/aerial.glsl, keyed by uniform name."""

    def v3(x) -> tuple[float, float, float]:
        a = np.asarray(x, np.float64).reshape(3)
        return (float(a[0]), float(a[1]), float(a[2]))

    return {
        f"{name}.rayleigh": v3(atm.rayleigh),
        f"{name}.mie_scattering": v3(atm.mie_scattering),
        f"{name}.mie_extinction": v3(atm.mie_extinction),
        f"{name}.heights": (float(atm.rayleigh_height), float(atm.mie_height)),
        f"{name}.altitude": float(atm.altitude),
        f"{name}.mie_g": float(atm.mie_g),
        f"{name}.sun_direction": v3(_unit(light.sun_direction)),
        f"{name}.sun_irradiance": v3(light.sun_irradiance),
        f"{name}.ambient": v3(light.ambient),
        f"{name}.gain": v3(light.gain),
    }
