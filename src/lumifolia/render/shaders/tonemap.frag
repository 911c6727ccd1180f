// Tone-map pass: exposure, ACES filmic fit, sRGB encoding.
#include "tonemap_curve.glsl"

in vec2 v_ndc;

uniform sampler2D u_hdr;
uniform float u_exposure;   // linear multiplier applied before the curve

out vec4 f_color;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec3 hdr = max(texelFetch(u_hdr, p, 0).rgb, vec3(0.0));
    f_color = vec4(srgb_encode(aces_narkowicz(hdr * u_exposure)), 1.0);
}
