// The sky seen in direction d: the residual equirect map plus the sun disk re-added.
// The lookup is lumifolia.sky.mapping's, exactly:
//   u = 0.5 + atan2(x, -z) / (2 pi),  v = acos(y) / pi   (row 0 of the map = zenith = t 0)
// Shared by the renderer's sky pass and the LOD renderer's.
#include "common.glsl"

vec3 sky_radiance(sampler2D sky, vec3 d, vec3 sun_dir, vec3 sun_radiance, float sun_cos_radius) {
    float u = 0.5 + atan(d.x, -d.z) / (2.0 * PI);
    float v = acos(clamp(d.y, -1.0, 1.0)) / PI;
    // level 0: the azimuth seam would otherwise pick a tiny mip level
    vec3 c = textureLod(sky, vec2(u, v), 0.0).rgb;
    if (dot(d, sun_dir) >= sun_cos_radius) c += sun_radiance;
    return c;
}
