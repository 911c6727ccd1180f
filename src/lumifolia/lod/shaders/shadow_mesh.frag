#version 330 core
in vec2 v_uv;
uniform int u_has_color_tex;
uniform sampler2D u_color_tex;
uniform float u_alpha_cutoff;
void main() {
    if (u_has_color_tex == 1 && u_alpha_cutoff >= 0.0 && texture(u_color_tex, v_uv).a < u_alpha_cutoff) discard;
}
