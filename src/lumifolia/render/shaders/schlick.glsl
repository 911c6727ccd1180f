// Schlick's two-layer reflectance (C. Schlick, "An Inexpensive BRDF Model for
// Physically-based Rendering", 1994). Mirrored in numpy by lumifolia/render/schlick.py;
// keep the two identical.
//
// Top layer: white, glossy, Fresnel-weighted microfacet lobe
//   top = F(h.v) * [ G(v) G(l) Z(t) A(w) / (4 pi v l) + (1 - G(v) G(l)) / pi ]
// Lower layer: coloured Lambertian, entering and leaving through the top layer
//   low = (1 - F(n.v)) (1 - F(n.l)) * albedo / pi
// F: Schlick's Fresnel approximation; G: Schlick's geometric term; Z: zenith slope
// distribution (roughness r); A: azimuthal factor (isotropy p) about the tangent.
#include "common.glsl"

float schlick_fresnel(float f0, float u) {
    float m = clamp(1.0 - u, 0.0, 1.0);
    float m2 = m * m;
    return f0 + (1.0 - f0) * m2 * m2 * m;
}

float schlick_g(float r, float v) { return v / (r - r * v + v); }

float schlick_z(float r, float t) {
    float d = 1.0 + r * t * t - t * t;
    return r / (d * d);
}

float schlick_a(float p, float w) { return sqrt(p / (p * p - p * p * w * w + w * w)); }

// Returns (top-layer reflectance, lower-layer weight) so the caller multiplies by albedo.
vec2 schlick_two_layer(vec3 n, vec3 t, vec3 v, vec3 l, float r, float p, float f0) {
    float nv = max(dot(n, v), 1e-4);
    float nl = max(dot(n, l), 1e-4);
    vec3 h = normalize(v + l);
    float nh = clamp(dot(n, h), 0.0, 1.0);
    float hv = clamp(dot(h, v), 0.0, 1.0);
    float a = 1.0;
    if (p < 0.999) {
        vec3 hp = h - n * nh;
        float len = length(hp);
        float w = len > 1e-5 ? dot(hp / len, t) : 1.0;
        a = schlick_a(p, w);
    }
    float rr = max(r, 1e-3);
    float gg = schlick_g(rr, nv) * schlick_g(rr, nl);
    float top = schlick_fresnel(f0, hv)
        * (gg * schlick_z(rr, nh) * a / (4.0 * PI * nv * nl) + (1.0 - gg) / PI);
    float low = (1.0 - schlick_fresnel(f0, nv)) * (1.0 - schlick_fresnel(f0, nl)) / PI;
    return vec2(top, low);
}

// --- the top layer under the SH sky (indirect term; mirrored by render/schlick.py `indirect`) --
// u_top_lut: (A_spec, A_diff) directional albedos of the top layer's microfacet and (1 − GG)/π
// parts at n·v = (i / (TOP_LUT_SIZE − 1))², per material (schlick.top_lut, by quadrature:
// no closed form); looked up linearly at sqrt(n·v).
#define TOP_LUT_SIZE 32
uniform vec2 u_top_lut[TOP_LUT_SIZE];

vec2 schlick_top_albedo(float nv) {
    float x = sqrt(clamp(nv, 0.0, 1.0)) * float(TOP_LUT_SIZE - 1);
    int i = min(int(x), TOP_LUT_SIZE - 2);
    return mix(u_top_lut[i], u_top_lut[i + 1], x - float(i));
}

// F̄ = f0 + (1 − f0)/21: the cosine-weighted mean of F(n·l), what the top layer keeps from
// light entering the lower layer from a diffuse sky
float schlick_mean_fresnel(float f0) { return f0 + (1.0 - f0) / 21.0; }
