#version 330 core
// Background: the renderer's sky lookup (residual map + sun disk).
#include "render:sky_lookup.glsl"
in vec2 v_ndc;
uniform mat4 u_world_from_clip;
uniform sampler2D u_sky;
uniform vec3 u_sun_dir;
uniform vec3 u_sun_radiance;
uniform float u_sun_cos;
out vec4 frag;
void main() {
    vec4 a = u_world_from_clip * vec4(v_ndc, -1.0, 1.0);
    vec4 b = u_world_from_clip * vec4(v_ndc, 1.0, 1.0);
    vec3 d = normalize(b.xyz / b.w - a.xyz / a.w);
    frag = vec4(sky_radiance(u_sky, d, u_sun_dir, u_sun_radiance, u_sun_cos), 1.0);
}
