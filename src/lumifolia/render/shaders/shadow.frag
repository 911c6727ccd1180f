// Depth-only passes (sun shadow cascades, depth-only benchmark): cut-out leaves cast
// cut-out shadows (alpha test), no colour is written.
in vec2 v_uv;

uniform sampler2D u_color_tex;
uniform bool u_alpha_test;
uniform float u_alpha_cutoff;

void main() {
    if (u_alpha_test && texture(u_color_tex, v_uv).a < u_alpha_cutoff) discard;
}
