// The forward pass and the depth-only passes (shadow cascades, depth mode), vertex stage.
// One source for every kind of draw, by define: instanced plant meshes (any LOD level),
// TERRAIN (one identity instance, per-vertex albedo), IMPOSTOR (billboards of the
// octahedral impostor); DEPTH_ONLY skips the light.
#include "prt.glsl"
#include "instance.glsl"
#ifdef IMPOSTOR
#define IMPOSTOR_VERTEX
#include "impostor.glsl"
#endif

uniform mat4 u_view_proj;
uniform mat4 u_view;
uniform vec3 u_eye;
uniform bool u_use_indirect;

flat out vec4 v_extra;

#ifndef IMPOSTOR
in vec3 in_position;
in vec3 in_normal;
in vec4 in_tangent;
in vec2 in_uv;
#ifdef TERRAIN
in vec3 in_color;
in vec4 in_weights;
centroid out vec4 v_ground_weights;
#endif
centroid out vec3 v_world;
centroid out vec3 v_normal;
centroid out vec4 v_tangent;
centroid out vec2 v_uv;
centroid out vec3 v_e0;
centroid out vec3 v_e1;
centroid out vec3 v_color;
centroid out float v_view_depth;
centroid out vec4 v_occ;  // visibility of side 0 / 1: (prt_occlusion, volume at the vertices)
centroid out vec3 v_s0;   // the shadowed (residual sky) part of v_e0 / v_e1
centroid out vec3 v_s1;
centroid out vec3 v_obj_pos;
flat out mat3 v_obj_from_world;  // the instance's rotation, inverted (the env's frame)
#endif

void main() {
    mat4 m = instance_matrix();
    v_extra = i_extra;
#ifdef IMPOSTOR
    vec4 wp = impostor_vertex(m, u_eye);
#else
    vec4 wp = m * vec4(in_position, 1.0);
    // rotation times uniform scale: normals transform like directions, then renormalise
    mat3 nm = mat3(m);
    v_world = wp.xyz;
    v_normal = normalize(nm * in_normal);
    vec3 t = nm * in_tangent.xyz;
    v_tangent = vec4(length(t) > 0.0 ? normalize(t) : vec3(1.0, 0.0, 0.0), in_tangent.w);
    v_uv = in_uv;
#ifdef TERRAIN
    v_color = in_color;
    v_ground_weights = in_weights;
#else
    v_color = vec3(1.0);
#endif
    v_e0 = vec3(0.0);
    v_e1 = vec3(0.0);
    v_occ = vec4(1.0);
    v_s0 = vec3(0.0);
    v_s1 = vec3(0.0);
    v_obj_pos = in_position;
    v_obj_from_world = transpose(nm) / max(length(nm[0]), 1e-12);  // R s → R^T (directions)
#ifndef DEPTH_ONLY
    if (u_use_indirect) {
        prt_irradiance_split(gl_VertexID + u_vertex_offset, instance_index(), v_e0, v_e1, v_s0,
                             v_s1);
        v_occ.xy = prt_occlusion(gl_VertexID + u_vertex_offset);
        if (u_use_volume) {
            vec3 n_obj = normalize(in_normal);
            v_occ.zw = vec2(volume_visibility(in_position, n_obj),
                            volume_visibility(in_position, -n_obj));
        }
    }
#endif
    v_view_depth = -(u_view * wp).z;
#endif
    gl_Position = u_view_proj * wp;
}
