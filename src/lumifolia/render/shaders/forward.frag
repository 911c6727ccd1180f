// Main (forward) pass, fragment stage: direct sun (Schlick two-layer or the baseline
// Blinn-Phong), translucency, normal maps, cut-outs, cascaded shadows, PRT indirect.
#include "schlick.glsl"
#include "shadow_sample.glsl"

centroid in vec3 v_world;
centroid in vec3 v_normal;
centroid in vec4 v_tangent;
centroid in vec2 v_uv;
centroid in vec3 v_e0;
centroid in vec3 v_e1;
centroid in vec3 v_color;
centroid in float v_view_depth;

uniform vec3 u_eye;
uniform vec3 u_sun_dir;          // unit, towards the sun
uniform vec3 u_sun_irradiance;   // on a plane facing the sun; zero without a sun

uniform vec3 u_base_color;
uniform sampler2D u_color_tex;
uniform bool u_has_color_tex;
uniform sampler2D u_normal_tex;
uniform bool u_has_normal_tex;
uniform bool u_alpha_test;
uniform float u_alpha_cutoff;
uniform bool u_alpha_to_coverage;
uniform float u_roughness;
uniform float u_isotropy;
uniform float u_f0;
uniform vec3 u_transmittance;    // translucency colour x strength
uniform bool u_lambert;          // plain Lambertian (terrain) instead of the two layers

uniform int u_mode;              // 0 = full, 1 = baseline (ambient + Lambert + Blinn-Phong)
uniform bool u_use_shadows;
uniform bool u_use_translucency;
uniform bool u_use_normal_maps;
uniform bool u_use_indirect;
uniform vec3 u_ambient_irradiance;  // baseline: sky irradiance of an open horizontal plane
uniform float u_phong_exponent;

out vec4 f_color;

void main() {
    vec4 texel = u_has_color_tex ? texture(u_color_tex, v_uv) : vec4(1.0);
    float alpha = texel.a;
    if (u_alpha_test) {
        if (u_alpha_to_coverage) {
            // sharpen alpha around the cutoff to about one pixel (keeps MSAA coverage crisp)
            alpha = (alpha - u_alpha_cutoff) / max(fwidth(alpha), 1e-4) + 0.5;
            if (alpha <= 0.0) discard;
        } else if (alpha < u_alpha_cutoff) {
            discard;
        }
    }
    vec3 albedo = u_base_color * texel.rgb * v_color;

    // two-sided: shade the side that faces the viewer
    bool front = gl_FrontFacing;
    vec3 n_geo = normalize(v_normal);
    vec3 t = v_tangent.xyz - n_geo * dot(n_geo, v_tangent.xyz);
    t = length(t) > 1e-6 ? normalize(t) : vec3(1.0, 0.0, 0.0);
    vec3 n = n_geo;
    if (u_use_normal_maps && u_has_normal_tex && u_mode == 0) {
        vec3 b = v_tangent.w * cross(n_geo, t);
        vec3 tn = texture(u_normal_tex, v_uv).xyz;
        n = normalize(t * tn.x + b * tn.y + n_geo * tn.z);
    }
    if (!front) {
        n_geo = -n_geo;
        n = -n;
    }
    vec3 v = normalize(u_eye - v_world);
    vec3 l = u_sun_dir;
    float geo_nl = dot(n_geo, l);

    // sun visibility (cascaded shadow map); the receiver is offset towards the light side
    float vis = 1.0;
    if (u_use_shadows && dot(u_sun_irradiance, vec3(1.0)) > 0.0) {
        vis = shadow_visibility(v_world, geo_nl >= 0.0 ? n_geo : -n_geo, v_view_depth);
    }

    vec3 color = vec3(0.0);
    if (u_mode == 0) {
        if (geo_nl > 0.0) {
            float nl = max(dot(n, l), 0.0);
            if (nl > 0.0) {
                vec2 tl = u_lambert ? vec2(0.0, 1.0 / PI)
                                    : schlick_two_layer(n, t, v, l, u_roughness, u_isotropy, u_f0);
                color += (vec3(tl.x) + tl.y * albedo) * u_sun_irradiance * nl * vis;
            }
        } else if (u_use_translucency) {
            // diffuse transmission of the sun through a leaf lit from behind
            color += u_transmittance / PI * u_sun_irradiance * (-geo_nl) * vis;
        }
        if (u_use_indirect) {
            vec3 e_near = front ? v_e0 : v_e1;
            vec3 e_far = front ? v_e1 : v_e0;
            color += albedo / PI * e_near;
            if (u_use_translucency) color += u_transmittance / PI * e_far;
        }
    } else {
        // the "default OpenGL light model": ambient + Lambert + Blinn-Phong, same shadows
        color += albedo / PI * u_ambient_irradiance;
        float nl = max(dot(n, l), 0.0);
        if (nl > 0.0) {
            vec3 h = normalize(l + v);
            float spec = u_f0 * (u_phong_exponent + 8.0) / (8.0 * PI)
                * pow(max(dot(n, h), 0.0), u_phong_exponent);
            color += (albedo / PI + vec3(spec)) * u_sun_irradiance * nl * vis;
        }
    }
    f_color = vec4(color, u_alpha_test && u_alpha_to_coverage ? clamp(alpha, 0.0, 1.0) : 1.0);
}
