#version 330 core
// Instanced plant mesh (levels 0 and 1) or, with TERRAIN, the terrain (one instance).
in vec3 in_pos;
in vec3 in_normal;
#ifdef TERRAIN
in vec3 in_color;
#else
in vec4 in_tangent;
in vec2 in_uv;
#endif
in vec4 i_m0;
in vec4 i_m1;
in vec4 i_m2;
in vec4 i_m3;
in vec4 i_extra;   // (instance id, fade, side, level)

uniform mat4 u_clip_from_world;
#ifdef PRT
// Level 0: the renderer's per-vertex PRT (transfer texture of its ModelGPU, per-instance
// object-frame environments of this draw's instances, in draw order).
#include "render:prt.glsl"
centroid out vec3 v_e0;
centroid out vec3 v_e1;
#endif

centroid out vec3 v_pos;
centroid out vec3 v_normal;
centroid out vec3 v_tangent;
centroid out float v_tsign;
centroid out vec2 v_uv;
centroid out vec3 v_color;
flat out vec4 v_extra;

void main() {
    mat4 m = mat4(i_m0, i_m1, i_m2, i_m3);
    vec4 p = m * vec4(in_pos, 1.0);
    mat3 nm = mat3(m);  // rotation × uniform scale: normals transform like positions
    v_pos = p.xyz;
    v_normal = normalize(nm * in_normal);
#ifdef TERRAIN
    v_color = in_color;
    v_tangent = vec3(1.0, 0.0, 0.0);
    v_tsign = 1.0;
    v_uv = vec2(0.0);
#else
    v_tangent = normalize(nm * in_tangent.xyz);
    v_tsign = in_tangent.w;
    v_uv = in_uv;
    v_color = vec3(1.0);
#endif
    v_extra = i_extra;
#ifdef PRT
    prt_irradiance(gl_VertexID + u_vertex_offset, gl_InstanceID + u_instance_base, v_e0, v_e1);
#endif
    gl_Position = u_clip_from_world * p;
}
