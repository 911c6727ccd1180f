#version 330 core
// Impostor bake: the plant in its object frame, seen orthographically along one view direction.
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
uniform mat4 u_clip_from_object;
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
void main() {
    v_pos = in_pos;
    v_normal = in_normal;
    v_uv = in_uv;
    gl_Position = u_clip_from_object * vec4(in_pos, 1.0);
}
