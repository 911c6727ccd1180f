#version 330 core
#include "common.glsl"

in vec3 v_world;
flat in vec3 v_cw;
flat in mat3 v_rot;
flat in float v_scale;
flat in ivec2 v_cell;
flat in vec2 v_w;
flat in vec4 v_extra;

uniform mat4 u_clip_from_world;
uniform int u_ortho;
uniform vec3 u_view_dir;
uniform vec3 u_center;
uniform float u_radius;
uniform int u_grid;
uniform vec3 u_frame_dir[64];
uniform vec3 u_frame_right[64];
uniform vec3 u_frame_up[64];
uniform sampler2D u_albedo;
uniform sampler2D u_normal;
uniform sampler2D u_transmit;
uniform float u_alpha_cutoff;

out vec4 frag;

void main() {
#ifndef SHADOW
    if (dither_discard(v_extra.x, v_extra.y, v_extra.z)) discard;
#endif
    vec3 q = transpose(v_rot) * (v_world - v_cw) / v_scale;         // object frame, from centre
    vec3 ray = u_ortho == 1 ? -u_view_dir : normalize(v_world - u_eye);
    vec3 d = transpose(v_rot) * ray;
    vec4 alb = vec4(0.0), nrm = vec4(0.0), tr = vec4(0.0);
    float best_w = -1.0, best_depth = 0.0;
    vec3 best_q = q, best_f = vec3(0.0, 1.0, 0.0);
    for (int k = 0; k < 4; ++k) {
        ivec2 ij = v_cell + ivec2(k & 1, k >> 1);
        float w = ((k & 1) == 1 ? v_w.x : 1.0 - v_w.x) * ((k >> 1) == 1 ? v_w.y : 1.0 - v_w.y);
        if (w <= 1e-4) continue;
        int idx = ij.y * u_grid + ij.x;
        vec3 f = u_frame_dir[idx];
        // Project along the ray onto the frame's plane through the centre (virtual frame plane).
        float dn = dot(d, f);
        vec3 qp = abs(dn) > 1e-3 ? q - d * (dot(q, f) / dn) : q;
        vec2 st = vec2(dot(qp, u_frame_right[idx]), dot(qp, u_frame_up[idx])) / (2.0 * u_radius) + 0.5;
        if (any(lessThan(st, vec2(0.0))) || any(greaterThan(st, vec2(1.0)))) continue;
        vec2 uv = (vec2(ij) + st) / float(u_grid);
        vec4 a = texture(u_albedo, uv);
        vec4 n = texture(u_normal, uv);
        alb += w * a;
        nrm.xyz += w * a.a * (n.rgb / max(a.a, 1e-3) * 2.0 - 1.0);
        tr += w * texture(u_transmit, uv);
        if (w * a.a > best_w) { best_w = w * a.a; best_depth = n.a / max(a.a, 1e-3) * 2.0 - 1.0; best_q = qp; best_f = f; }
    }
    if (alb.a < u_alpha_cutoff) discard;
    vec3 obj = best_q + best_f * best_depth * u_radius;              // the baked surface point
    vec3 world = v_cw + v_rot * (obj * v_scale);
    vec4 clip = u_clip_from_world * vec4(world, 1.0);
    gl_FragDepth = clamp(clip.z / clip.w * 0.5 + 0.5, 0.0, 1.0);
#ifdef SHADOW
    frag = vec4(1.0);
#else
    vec3 n = normalize(v_rot * (nrm.xyz / max(alb.a, 1e-4)));
    vec3 albedo = alb.rgb / alb.a;
    vec3 transmit = tr.rgb / max(tr.a, 1e-4);
    vec3 col = shade(world, n, albedo, transmit, v_extra.x, 1.0, 0.0);
    if (u_lod_colors == 1) col = lod_tint(v_extra.w) * (0.3 + dot(col, vec3(0.2126, 0.7152, 0.0722)));
    frag = vec4(col, 1.0);
#endif
}
