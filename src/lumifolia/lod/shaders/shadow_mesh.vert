#version 330 core
in vec3 in_pos;
in vec2 in_uv;
in vec4 i_m0;
in vec4 i_m1;
in vec4 i_m2;
in vec4 i_m3;
uniform mat4 u_clip_from_world;
out vec2 v_uv;
void main() {
    v_uv = in_uv;
    gl_Position = u_clip_from_world * mat4(i_m0, i_m1, i_m2, i_m3) * vec4(in_pos, 1.0);
}
