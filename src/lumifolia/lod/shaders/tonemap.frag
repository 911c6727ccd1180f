#version 330 core
// Display: exposure and the renderer's tone curve; overlay composited on top.
#include "render:tonemap_curve.glsl"
in vec2 v_ndc;
uniform sampler2D u_hdr;
uniform sampler2D u_overlay;
uniform int u_has_overlay;
uniform float u_exposure;
out vec4 frag;
void main() {
    vec2 uv = v_ndc * 0.5 + 0.5;
    vec3 c = srgb_encode(aces_narkowicz(max(texture(u_hdr, uv).rgb, vec3(0.0)) * u_exposure));
    if (u_has_overlay == 1) {
        vec4 o = texture(u_overlay, vec2(uv.x, 1.0 - uv.y));
        c = mix(c, o.rgb, o.a);
    }
    frag = vec4(c, 1.0);
}
