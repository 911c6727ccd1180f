"""Our material model as a Mitsuba 3 BSDF written in Python (``lumifolia_schlick``).

Mitsuba has no plugin for a two-sided reflector with diffuse transmission (leaves),
and its ``roughplastic``/``plastic`` put the diffuse layer under a dielectric
interface whose internal reflections change the effective albedo by several
percent. So the reference uses this BSDF, which is the renderer's model term by
term (render/shaders/schlick.glsl, Schlick 1994):

    lit side:    f = F(h·ωo) · [ G(ωi) G(ωo) Z(n·h) / (4π cos θi cos θo) + (1 − G(ωi) G(ωo)) / π ]
                   + (1 − F(cos θi)) (1 − F(cos θo)) · ρ/π
    other side:  f = τ/π                           (diffuse transmission)

ρ: diffuse albedo (colour map × base colour), τ: Material.transmittance, F: Schlick's
Fresnel with f0, G(v) = v / (r − r v + v), Z(t) = r / (1 + r t² − t²)² (Schlick's
roughness r; Z = π · D_GGX with α² = r). The isotropy p is taken as 1 (A = 1).
Both faces reflect alike (leaves are thin sheets; the renderer shades the face
towards the viewer). f is reciprocal, as a path tracer needs.

Sampling picks one of three lobes — GGX visible normals (α = √r) for the glossy
term, cosine for the diffuse terms, flipped cosine for transmission — with
probabilities ∝ (F, (1−F)·lum ρ + 0.1, lum τ), and returns f·|cos θo| / Σ p·pdf
(one-sample MIS), which is unbiased for any choice of those probabilities.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

PLUGIN_NAME = "lumifolia_schlick"

_registered: set[str] = set()


def _fresnel(f0, cos):
    c = dr.clip(1.0 - cos, 0.0, 1.0)
    c2 = c * c
    return f0 + (1.0 - f0) * c2 * c2 * c


def make_bsdf_class() -> type:
    """The BSDF class for the current Mitsuba variant (Mitsuba types are per variant)."""

    class SchlickLeafBSDF(mi.BSDF):
        def __init__(self, props: mi.Properties) -> None:
            mi.BSDF.__init__(self, props)
            self.reflectance = props.get_texture("reflectance")
            self.transmittance = props.get_texture("transmittance")
            self.f0 = float(props.get("f0", 0.04))
            self.r = max(float(props.get("roughness", 0.5)), 1e-3)  # as the shader clamps it
            self.alpha = self.r**0.5
            self.has_transmission = bool(props.get("has_transmission", True))
            self.has_specular = self.f0 > 0.0
            two = mi.BSDFFlags.FrontSide | mi.BSDFFlags.BackSide
            comps = [mi.BSDFFlags.DiffuseReflection | two]
            if self.has_specular:
                comps.append(mi.BSDFFlags.GlossyReflection | two)
            if self.has_transmission:
                comps.append(mi.BSDFFlags.DiffuseTransmission | two)
            self.m_components = comps
            flags = comps[0]
            for c in comps[1:]:
                flags = flags | c
            self.m_flags = flags

        # --- helpers -----------------------------------------------------------------
        def _distr(self):
            return mi.MicrofacetDistribution(mi.MicrofacetType.GGX, self.alpha, True)

        def _lobe_probs(self, rho, tau, f_i):
            ws = f_i if self.has_specular else mi.Float(0.0)
            wd = (1.0 - f_i) * mi.luminance(rho) + 0.1
            wt = mi.luminance(tau) if self.has_transmission else mi.Float(0.0)
            inv = dr.rcp(ws + wd + wt)
            return ws * inv, wd * inv, wt * inv

        def _eval_pdf_local(self, si, wi, wo, active):
            """f·|cos θo| and the sampling pdf, for wi in the upper hemisphere (wo anywhere)."""
            rho = self.reflectance.eval(si, active)
            tau = self.transmittance.eval(si, active) if self.has_transmission else mi.Color3f(0.0)
            cos_i = dr.maximum(mi.Frame3f.cos_theta(wi), 1e-6)
            cos_o = mi.Frame3f.cos_theta(wo)
            upper = cos_o > 0
            co = dr.maximum(cos_o, 1e-6)
            f_i = _fresnel(self.f0, cos_i)
            ps, pd, pt = self._lobe_probs(rho, tau, f_i)
            lower = (1.0 - f_i) * (1.0 - _fresnel(self.f0, co)) * rho * dr.inv_pi * co
            value = dr.select(upper, lower, tau * dr.inv_pi * (-cos_o))
            pdf = dr.select(upper, pd * co * dr.inv_pi, pt * (-cos_o) * dr.inv_pi)
            if self.has_specular:
                r = self.r
                h = dr.normalize(wi + wo)
                t = dr.clip(mi.Frame3f.cos_theta(h), 0.0, 1.0)
                gi = cos_i / (r - r * cos_i + cos_i)
                go = co / (r - r * co + co)
                gg = gi * go
                dz = 1.0 + r * t * t - t * t
                z = r / (dz * dz)
                f_h = _fresnel(self.f0, dr.clip(dr.dot(h, wo), 0.0, 1.0))
                top = f_h * (gg * z / (4.0 * dr.pi * cos_i) + (1.0 - gg) * co * dr.inv_pi)
                distr = self._distr()
                spec_pdf = distr.pdf(wi, h) / (4.0 * dr.maximum(dr.abs(dr.dot(wo, h)), 1e-8))
                value = value + dr.select(upper, mi.Color3f(top), 0.0)
                pdf = pdf + dr.select(upper, ps * spec_pdf, 0.0)
            return value, pdf

        @staticmethod
        def _side(si):
            return dr.select(mi.Frame3f.cos_theta(si.wi) < 0, -1.0, 1.0)

        @staticmethod
        def _flip(v, s):
            return mi.Vector3f(v.x, v.y, v.z * s)

        # --- Mitsuba interface -------------------------------------------------------
        def sample(self, ctx, si, sample1, sample2, active):
            s = self._side(si)
            wi = self._flip(si.wi, s)
            active = active & (mi.Frame3f.cos_theta(wi) > 0)
            rho = self.reflectance.eval(si, active)
            tau = self.transmittance.eval(si, active) if self.has_transmission else mi.Color3f(0.0)
            f_i = _fresnel(self.f0, mi.Frame3f.cos_theta(wi))
            ps, pd, pt = self._lobe_probs(rho, tau, f_i)
            cosine = mi.warp.square_to_cosine_hemisphere(sample2)
            pick_spec = sample1 < ps
            pick_trans = (~pick_spec) & (sample1 >= ps + pd)
            wo = mi.Vector3f(cosine.x, cosine.y, dr.select(pick_trans, -cosine.z, cosine.z))
            if self.has_specular:
                m, _ = self._distr().sample(wi, sample2)
                wo_spec = mi.reflect(wi, m)
                wo = dr.select(pick_spec, wo_spec, wo)
            value, pdf = self._eval_pdf_local(si, wi, wo, active)
            valid = (
                active
                & (pdf > 0)
                & (dr.select(pick_trans, -1.0, 1.0) * mi.Frame3f.cos_theta(wo) > 0)
            )
            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo = self._flip(wo, s)
            bs.pdf = dr.select(valid, pdf, 0.0)
            bs.eta = 1.0
            bs.sampled_component = dr.select(
                pick_spec, mi.UInt32(1), dr.select(pick_trans, mi.UInt32(2), mi.UInt32(0))
            )
            bs.sampled_type = dr.select(
                pick_spec,
                mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                dr.select(
                    pick_trans,
                    mi.UInt32(+mi.BSDFFlags.DiffuseTransmission),
                    mi.UInt32(+mi.BSDFFlags.DiffuseReflection),
                ),
            )
            weight = dr.select(valid, value / dr.maximum(pdf, 1e-20), 0.0)
            return bs, weight

        def eval(self, ctx, si, wo, active):
            s = self._side(si)
            value, _ = self._eval_pdf_local(si, self._flip(si.wi, s), self._flip(wo, s), active)
            return dr.select(active, value, 0.0)

        def pdf(self, ctx, si, wo, active):
            s = self._side(si)
            _, pdf = self._eval_pdf_local(si, self._flip(si.wi, s), self._flip(wo, s), active)
            return dr.select(active, pdf, 0.0)

        def eval_pdf(self, ctx, si, wo, active):
            s = self._side(si)
            value, pdf = self._eval_pdf_local(si, self._flip(si.wi, s), self._flip(wo, s), active)
            return dr.select(active, value, 0.0), dr.select(active, pdf, 0.0)

        def eval_diffuse_reflectance(self, si, active):
            return self.reflectance.eval(si, active)

        def traverse(self, callback):
            pass

        def to_string(self):
            return (
                f"SchlickLeafBSDF[f0={self.f0}, r={self.r}, transmission={self.has_transmission}]"
            )

    return SchlickLeafBSDF


def register() -> None:
    """Register ``lumifolia_schlick`` for the current variant (once per variant)."""
    variant = mi.variant()
    if variant in _registered:
        return
    cls = make_bsdf_class()
    mi.register_bsdf(PLUGIN_NAME, lambda props: cls(props))
    _registered.add(variant)
