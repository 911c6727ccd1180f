// Main (forward) pass, vertex stage: instanced plants and the terrain.
#include "prt.glsl"

in vec3 in_position;
in vec3 in_normal;
in vec4 in_tangent;
in vec2 in_uv;
#ifdef TERRAIN
in vec3 in_color;
#endif
// per instance: world_from_object, column by column (y rotation, uniform scale, translation)
in vec4 i_m0;
in vec4 i_m1;
in vec4 i_m2;
in vec4 i_m3;

uniform mat4 u_view_proj;
uniform mat4 u_view;
uniform bool u_use_indirect;

centroid out vec3 v_world;
centroid out vec3 v_normal;
centroid out vec4 v_tangent;
centroid out vec2 v_uv;
centroid out vec3 v_e0;
centroid out vec3 v_e1;
centroid out vec3 v_color;
centroid out float v_view_depth;

void main() {
    mat4 m = mat4(i_m0, i_m1, i_m2, i_m3);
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
#else
    v_color = vec3(1.0);
#endif
    if (u_use_indirect) {
        prt_irradiance(gl_VertexID + u_vertex_offset, gl_InstanceID + u_instance_base, v_e0, v_e1);
    } else {
        v_e0 = vec3(0.0);
        v_e1 = vec3(0.0);
    }
    v_view_depth = -(u_view * wp).z;
    gl_Position = u_view_proj * wp;
}
