// Sky pass: the residual HDR map behind everything, plus the sun disk re-added; below the
// horizon, where no geometry was drawn, the horizon plane (lumifolia.ground.skirt): open
// ground at the skirt's outer height and mean albedo, lit by the sun and the residual sky
// (u_horizon_radiance, computed on the CPU), seen through the same air as the terrain.
#include "sky_lookup.glsl"
#include "aerial.glsl"

in vec2 v_ndc;

uniform mat4 u_inv_view_proj;
uniform vec3 u_eye;
uniform sampler2D u_sky;
uniform vec3 u_sun_dir;
uniform vec3 u_sun_radiance;    // mean radiance over the disk (irradiance / solid angle)
uniform float u_sun_cos_radius;  // cos(angular radius)

uniform bool u_horizon;            // draw the horizon plane below the horizon
uniform float u_horizon_y;         // its world height (below the eye)
uniform vec3 u_horizon_radiance;   // albedo / pi * (sun + sky irradiance of an open plane)
uniform bool u_use_aerial;
uniform Aerial u_aerial;

out vec4 f_color;

void main() {
    vec4 far_point = u_inv_view_proj * vec4(v_ndc, 1.0, 1.0);
    vec3 d = normalize(far_point.xyz / far_point.w - u_eye);
    float drop = u_eye.y - u_horizon_y;
    if (u_horizon && d.y < 0.0 && drop > 0.0) {
        float dist = drop / -d.y;  // flat plane: where the view ray meets it
        vec3 c = u_horizon_radiance;
        // very long grazing rays: the air's optical depth saturates long before (< 1e-6 left
        // at 400 km for turbidity 1), so clamp for float range
        if (u_use_aerial) c = aerial_apply(u_aerial, c, u_eye.y, d, min(dist, 4.0e5));
        f_color = vec4(c, 1.0);
        return;
    }
    f_color = vec4(sky_radiance(u_sky, d, u_sun_dir, u_sun_radiance, u_sun_cos_radius), 1.0);
}
