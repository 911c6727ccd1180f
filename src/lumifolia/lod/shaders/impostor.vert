#version 330 core
// Camera-facing billboard of an octahedral impostor. Picks the 4 baked views nearest
// to the view direction in the instance's object frame (hemi-octahedral grid).
in vec2 in_corner;   // (±1, ±1)
in vec4 i_m0;
in vec4 i_m1;
in vec4 i_m2;
in vec4 i_m3;
in vec4 i_extra;

uniform mat4 u_clip_from_world;
uniform vec3 u_eye;
uniform int u_ortho;            // 1: every ray has direction -u_view_dir (shadow pass)
uniform vec3 u_view_dir;
uniform vec3 u_center;          // object frame bounding-sphere centre
uniform float u_radius;         // object frame radius
uniform int u_grid;             // N (frames per side)

out vec3 v_world;
flat out vec3 v_cw;
flat out mat3 v_rot;
flat out float v_scale;
flat out ivec2 v_cell;
flat out vec2 v_w;
flat out vec4 v_extra;

vec2 hemi_oct_encode(vec3 d) {
    d.y = max(d.y, 0.0);
    d /= (abs(d.x) + abs(d.y) + abs(d.z));
    return vec2(d.x + d.z, d.x - d.z);
}

void main() {
    mat4 m = mat4(i_m0, i_m1, i_m2, i_m3);
    float s = length(m[0].xyz);
    mat3 rot = mat3(m) / s;
    vec3 c = (m * vec4(u_center, 1.0)).xyz;
    vec3 v = u_ortho == 1 ? u_view_dir : normalize(u_eye - c);
    vec3 upref = abs(v.y) > 0.999 ? vec3(0.0, 0.0, -1.0) : vec3(0.0, 1.0, 0.0);
    vec3 r = normalize(cross(upref, v));
    vec3 u = cross(v, r);
    float rw = u_radius * s;
    vec3 p = c + (in_corner.x * r + in_corner.y * u) * rw;
    vec2 g = (hemi_oct_encode(transpose(rot) * v) * 0.5 + 0.5) * float(u_grid - 1);
    vec2 cell = clamp(floor(g), vec2(0.0), vec2(float(u_grid - 2)));
    v_cell = ivec2(cell);
    v_w = clamp(g - cell, 0.0, 1.0);
    v_world = p;
    v_cw = c;
    v_rot = rot;
    v_scale = s;
    v_extra = i_extra;
    gl_Position = u_clip_from_world * vec4(p, 1.0);
}
