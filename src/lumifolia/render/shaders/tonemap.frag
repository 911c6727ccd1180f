// Tone-map pass: exposure, the display transform (display_curve: DISPLAY_TRANSFORM define,
// default PBR Neutral), sRGB encoding.
#include "tonemap_curve.glsl"

in vec2 v_ndc;

uniform sampler2D u_hdr;
uniform float u_exposure;   // linear multiplier applied before the curve

out vec4 f_color;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec3 hdr = max(texelFetch(u_hdr, p, 0).rgb, vec3(0.0));
    f_color = vec4(srgb_encode(display_curve(hdr * u_exposure)), 1.0);
}
