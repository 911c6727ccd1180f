#version 330 core
// Background: the residual sky map (lumifolia.sky.mapping's equirect convention) + the sun disk.
in vec2 v_ndc;
uniform mat4 u_world_from_clip;
uniform sampler2D u_sky;
uniform vec3 u_sun_dir;
uniform vec3 u_sun_radiance;
uniform float u_sun_cos;
out vec4 frag;
#define LOD_PI 3.14159265358979
void main() {
    vec4 a = u_world_from_clip * vec4(v_ndc, -1.0, 1.0);
    vec4 b = u_world_from_clip * vec4(v_ndc, 1.0, 1.0);
    vec3 d = normalize(b.xyz / b.w - a.xyz / a.w);
    float u = 0.5 + atan(d.x, -d.z) / (2.0 * LOD_PI);
    float v = acos(clamp(d.y, -1.0, 1.0)) / LOD_PI;
    vec3 c = textureLod(u_sky, vec2(u, v), 0.0).rgb;
    if (dot(d, u_sun_dir) >= u_sun_cos) c += u_sun_radiance;
    frag = vec4(c, 1.0);
}
