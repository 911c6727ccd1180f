#version 330 core
#include "common.glsl"

centroid in vec3 v_pos;
centroid in vec3 v_normal;
centroid in vec3 v_tangent;
centroid in float v_tsign;
centroid in vec2 v_uv;
centroid in vec3 v_color;
flat in vec4 v_extra;
#ifdef PRT
centroid in vec3 v_e0;
centroid in vec3 v_e1;
#endif

uniform vec3 u_base_color;
uniform vec3 u_transmit;
uniform int u_has_color_tex;
uniform sampler2D u_color_tex;
uniform int u_has_normal_tex;
uniform sampler2D u_normal_tex;
uniform int u_normal_maps;
uniform float u_alpha_cutoff;   // < 0: opaque
uniform int u_two_sided;
uniform float u_roughness;
uniform float u_f0;

out vec4 frag;

void main() {
    if (dither_discard(v_extra.x, v_extra.y, v_extra.z)) discard;
    vec3 tex = vec3(1.0);
    if (u_has_color_tex == 1) {
        vec4 t = texture(u_color_tex, v_uv);
        if (u_alpha_cutoff >= 0.0 && t.a < u_alpha_cutoff) discard;
        tex = t.rgb;
    }
    vec3 albedo = u_base_color * v_color * tex;
    vec3 n = normalize(v_normal);
    if (u_two_sided == 1 && !gl_FrontFacing) n = -n;
    if (u_normal_maps == 1 && u_has_normal_tex == 1) {
        vec3 t = normalize(v_tangent - n * dot(n, v_tangent));
        vec3 b = v_tsign * cross(n, t);
        vec3 tn = texture(u_normal_tex, v_uv).xyz;  // already in [-1, 1]
        n = normalize(mat3(t, b, n) * tn);
    }
#ifdef PRT
    vec3 col;
    if (u_use_sh == 1) {
        bool front = u_two_sided == 0 || gl_FrontFacing;
        col = shade_e(v_pos, n, albedo, u_transmit * tex, front ? v_e0 : v_e1, front ? v_e1 : v_e0,
                      u_roughness, u_f0);
    } else {
        col = shade(v_pos, n, albedo, u_transmit * tex, v_extra.x, u_roughness, u_f0);
    }
#else
    vec3 col = shade(v_pos, n, albedo, u_transmit * tex, v_extra.x, u_roughness, u_f0);
#endif
    if (u_lod_colors == 1 && v_extra.w >= 0.0) col = lod_tint(v_extra.w) * (0.3 + dot(col, vec3(0.2126, 0.7152, 0.0722)));
    frag = vec4(col, 1.0);
}
