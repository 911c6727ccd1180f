#version 330 core
// Display: exposure, ACES filmic fit (Narkowicz 2015), sRGB encoding. Overlay composited on top.
in vec2 v_ndc;
uniform sampler2D u_hdr;
uniform sampler2D u_overlay;
uniform int u_has_overlay;
uniform float u_exposure;
out vec4 frag;
vec3 aces(vec3 x) { return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0); }
vec3 srgb(vec3 c) { return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c)); }
void main() {
    vec2 uv = v_ndc * 0.5 + 0.5;
    vec3 c = srgb(aces(texture(u_hdr, uv).rgb * u_exposure));
    if (u_has_overlay == 1) {
        vec4 o = texture(u_overlay, vec2(uv.x, 1.0 - uv.y));
        c = mix(c, o.rgb, o.a);
    }
    frag = vec4(c, 1.0);
}
