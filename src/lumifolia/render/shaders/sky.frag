// Sky pass: the residual HDR map behind everything, plus the sun disk re-added.
//
// The equirect lookup is lumifolia.sky.mapping's, exactly:
//   u = 0.5 + atan2(x, -z) / (2 pi),  v = acos(y) / pi   (row 0 of the map = zenith = t 0)
#include "common.glsl"

in vec2 v_ndc;

uniform mat4 u_inv_view_proj;
uniform vec3 u_eye;
uniform sampler2D u_sky;
uniform vec3 u_sun_dir;
uniform vec3 u_sun_radiance;    // mean radiance over the disk (irradiance / solid angle)
uniform float u_sun_cos_radius;  // cos(angular radius)

out vec4 f_color;

void main() {
    vec4 far_point = u_inv_view_proj * vec4(v_ndc, 1.0, 1.0);
    vec3 d = normalize(far_point.xyz / far_point.w - u_eye);
    float u = 0.5 + atan(d.x, -d.z) / (2.0 * PI);
    float v = acos(clamp(d.y, -1.0, 1.0)) / PI;
    // level 0: the azimuth seam would otherwise pick a tiny mip level
    vec3 c = textureLod(u_sky, vec2(u, v), 0.0).rgb;
    if (dot(d, u_sun_dir) >= u_sun_cos_radius) c += u_sun_radiance;
    f_color = vec4(c, 1.0);
}
