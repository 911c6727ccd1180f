// Precomputed radiance transfer, evaluated per vertex.
//
// u_transfer: per vertex 2*SH_N texels; texel (side*SH_N + k) = (interreflected rgb, shadowed)
//   of SH coefficient k on side `side` (0 = the side the normal points to).
// u_env: per instance 2*ENV_N texels (ENV_N ≥ SH_N: the bake's order; a level may use a
//   truncated transfer); texel k = residual-sky radiance coefficient k (rgb),
//   texel ENV_N + k = residual + sun coefficient k, both already rotated into the object frame.
// Irradiance on a side: E = shadowed . L_res + interreflected . (L_res + L_sun).
#include "common.glsl"

uniform sampler2D u_transfer;
uniform sampler2D u_env;
uniform int u_vertex_offset;  // first vertex of this part in the model's concatenation


// e0/e1: irradiance on side 0/1; s0/s1: its shadowed (residual sky) part alone, the part the
// crown volume's ratio applies to.
void prt_irradiance_split(int vertex, int instance, out vec3 e0, out vec3 e1, out vec3 s0,
                          out vec3 s1) {
    s0 = vec3(0.0);
    s1 = vec3(0.0);
    vec3 i0 = vec3(0.0), i1 = vec3(0.0);
    ivec2 tb = flat_coord(u_transfer, vertex * 2 * SH_N);    // records of 2*SH_N texels,
    ivec2 eb = flat_coord(u_env, instance * 2 * ENV_N);      // never split across rows
    for (int k = 0; k < SH_N; ++k) {
        vec3 l_res = texelFetch(u_env, eb + ivec2(k, 0), 0).rgb;
        vec3 l_tot = texelFetch(u_env, eb + ivec2(ENV_N + k, 0), 0).rgb;
        vec4 t0 = texelFetch(u_transfer, tb + ivec2(k, 0), 0);
        vec4 t1 = texelFetch(u_transfer, tb + ivec2(SH_N + k, 0), 0);
        s0 += t0.a * l_res;
        s1 += t1.a * l_res;
        i0 += t0.rgb * l_tot;
        i1 += t1.rgb * l_tot;
    }
    // A truncated SH product rings below zero opposite a bright, sharp source (a sun in the
    // interreflected term); irradiance cannot be negative.
    e0 = max(s0 + i0, vec3(0.0));
    e1 = max(s1 + i1, vec3(0.0));
    s0 = max(s0, vec3(0.0));
    s1 = max(s1, vec3(0.0));
}

void prt_irradiance(int vertex, int instance, out vec3 e0, out vec3 e1) {
    vec3 s0, s1;
    prt_irradiance_split(vertex, instance, e0, e1, s0, s1);
}

// lumifolia.sh's order-3 real basis written out (pole +y, φ = atan2(x, −z); schlick.sh3_basis)
void sh3_basis(vec3 d, out float y[9]) {
    y[0] = 0.282095;
    y[1] = 0.488603 * d.x;
    y[2] = 0.488603 * d.y;
    y[3] = -0.488603 * d.z;
    y[4] = -1.092548 * d.x * d.z;
    y[5] = 1.092548 * d.x * d.y;
    y[6] = 0.315392 * (3.0 * d.y * d.y - 1.0);
    y[7] = -1.092548 * d.y * d.z;
    y[8] = 0.546274 * (d.z * d.z - d.x * d.x);
}

// The instance's residual sky (u_env, object frame) at order ≤ 3 about two directions: the
// radiance convolved with a zonal lobe (bands `lobe`, Λ_0 = 1) about r_obj, and the open
// plane's irradiance about n_obj (clamped cosine bands π, 2π/3, π/4).
const int GLOSSY_N = ENV_N < 9 ? ENV_N : 9;
void env_lobe(int instance, vec3 r_obj, vec3 n_obj, vec3 lobe, out vec3 l_lobe, out vec3 e_open) {
    float yr[9], yn[9];
    sh3_basis(r_obj, yr);
    sh3_basis(n_obj, yn);
    const float band[9] = float[9](0.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0, 2.0);
    const vec3 cosine = vec3(PI, 2.0 * PI / 3.0, PI / 4.0);
    ivec2 eb = flat_coord(u_env, instance * 2 * ENV_N);
    l_lobe = vec3(0.0);
    e_open = vec3(0.0);
    for (int k = 0; k < GLOSSY_N; ++k) {
        vec3 c = texelFetch(u_env, eb + ivec2(k, 0), 0).rgb;
        int b = int(band[k]);
        l_lobe += lobe[b] * yr[k] * c;
        e_open += cosine[b] * yn[k] * c;
    }
    l_lobe = max(l_lobe, vec3(0.0));
    e_open = max(e_open, vec3(0.0));
}

// Cosine-weighted visibility of each side of a vertex: the shadowed transfer's DC term over
// an open plane's (π Y_00 = √π / 2), sky-independent; 1 with the clamped-cosine fallback.
vec2 prt_occlusion(int vertex) {
    ivec2 tb = flat_coord(u_transfer, vertex * 2 * SH_N);
    float t0 = texelFetch(u_transfer, tb, 0).a;
    float t1 = texelFetch(u_transfer, tb + ivec2(SH_N, 0), 0).a;
    return clamp(vec2(t0, t1) / 0.886227, 0.0, 1.0);
}

// --- crown-interior occlusion (issue 13 item 1; lumifolia.transfer.volume, docs/prt.md) ---------
// Per species an order-3 SH visibility grid over the crown (object frame), three RGBA16F 3-D
// textures (coefficients 4t..4t+3), sampled trilinearly. A(p, n) = max(V(p + ½ cell n)·C(n)/π, 0)
// is the cosine-weighted sky visibility; the renderer scales the per-vertex *shadowed* term by
// A(fragment) / A(vertices, interpolated) — the vertex transfer keeps the leaf's orientation
// detail, the ratio adds the occlusion inside the crown that the vertices cannot resolve.
uniform bool u_use_volume;
uniform sampler3D u_vol0;
uniform sampler3D u_vol1;
uniform sampler3D u_vol2;
uniform vec3 u_vol_min;
uniform vec3 u_vol_max;
uniform float u_vol_cell;  // the smallest cell edge (object frame)

float volume_visibility(vec3 p_obj, vec3 n_obj) {
    vec3 uvw = (p_obj + 0.5 * u_vol_cell * n_obj - u_vol_min) / (u_vol_max - u_vol_min);
    vec4 a = textureLod(u_vol0, uvw, 0.0);
    vec4 b = textureLod(u_vol1, uvw, 0.0);
    float c8 = textureLod(u_vol2, uvw, 0.0).x;
    float y[9];
    sh3_basis(n_obj, y);
    const vec3 cosine = vec3(PI, 2.0 * PI / 3.0, PI / 4.0);
    float s = cosine.x * a.x * y[0]
        + cosine.y * (a.y * y[1] + a.z * y[2] + a.w * y[3])
        + cosine.z * (b.x * y[4] + b.y * y[5] + b.z * y[6] + b.w * y[7] + c8 * y[8]);
    return max(s / PI, 0.0);
}
