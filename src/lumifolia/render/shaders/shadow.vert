// Shadow (depth-only) pass: instanced positions into one cascade's light clip space.
in vec3 in_position;
in vec2 in_uv;
in vec4 i_m0;
in vec4 i_m1;
in vec4 i_m2;
in vec4 i_m3;

uniform mat4 u_light_view_proj;

out vec2 v_uv;

void main() {
    mat4 m = mat4(i_m0, i_m1, i_m2, i_m3);
    v_uv = in_uv;
    gl_Position = u_light_view_proj * (m * vec4(in_position, 1.0));
}
