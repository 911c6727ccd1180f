// Sky pass: the residual HDR map behind everything, plus the sun disk re-added.
#include "sky_lookup.glsl"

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
    f_color = vec4(sky_radiance(u_sky, d, u_sun_dir, u_sun_radiance, u_sun_cos_radius), 1.0);
}
