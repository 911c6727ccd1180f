// An RGBA overlay image (viewer text, top row first) blended over the display.
in vec2 v_ndc;
uniform sampler2D u_overlay;
out vec4 f_color;
void main() {
    vec2 uv = v_ndc * 0.5 + 0.5;
    f_color = texture(u_overlay, vec2(uv.x, 1.0 - uv.y));
}
