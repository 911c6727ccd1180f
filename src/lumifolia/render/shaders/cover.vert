// The ground cover's own program (render/ground_cover.py), vertex stage: the forward pass's
// leaf light (Schlick two layers, translucency, cascaded shadows, PRT, aerial perspective;
// forward.frag's formulas, the glossy sky term left out) evaluated per vertex, both sides.
// Why per vertex: blades are a few pixels wide at most, and on llvmpipe the cover's cost was
// its fragments (≈ +75 % of the meadow's frame with the forward program, MSAA 4); here the
// fragment stage only picks a side and dithers. Plus the sward's self-shadowing
// (ground_cover.glsl), which sub-texel blades cannot get from the shadow map.
#include "prt.glsl"
#include "instance.glsl"
#include "schlick.glsl"
#include "shadow_sample.glsl"
#include "aerial.glsl"
#include "ground_cover.glsl"

uniform mat4 u_view_proj;
uniform mat4 u_view;
uniform vec3 u_eye;
uniform vec3 u_sun_dir;
uniform vec3 u_sun_irradiance;
uniform vec3 u_base_color;
uniform sampler2D u_color_tex;
uniform float u_roughness;
uniform float u_isotropy;
uniform float u_f0;
uniform vec3 u_transmittance;
uniform bool u_use_shadows;
uniform bool u_use_translucency;
uniform bool u_use_indirect;
uniform Aerial u_aerial;
uniform bool u_use_aerial;
uniform bool u_cover_self_shadow;

in vec3 in_position;
in vec3 in_normal;
in vec4 in_tangent;
in vec2 in_uv;

flat out vec4 v_extra;
// centroid: with MSAA a blade (a sliver a pixel wide) covers samples of pixels whose centre
// lies outside it, and the radiance interpolated at that centre is extrapolated far beyond
// its vertices' values (measured: negative and 10^3-fold pixels in the default frame)
centroid out vec3 v_front;  // radiance towards the eye of the side the normal points to
centroid out vec3 v_back;

// The two sides' light: the sun lights one side directly (Schlick two layers, evaluated once,
// for that side) and reaches the other through the leaf (translucency); both get the sky.
void sides_light(vec3 n, vec3 t, vec3 v, vec3 albedo, vec3 e0, vec3 e1, float vis,
                 out vec3 front, out vec3 back) {
    vec3 l = u_sun_dir;
    float nl = dot(n, l);
    vec3 n_lit = nl >= 0.0 ? n : -n;
    vec2 tl = schlick_two_layer(n_lit, t, v, l, u_roughness, u_isotropy, u_f0);
    vec3 sun = u_sun_irradiance * abs(nl) * vis;
    vec3 lit = (vec3(tl.x) + tl.y * albedo) * sun;
    vec3 through = u_use_translucency ? u_transmittance / PI * sun : vec3(0.0);
    front = nl > 0.0 ? lit : through;
    back = nl < 0.0 ? lit : through;
    if (u_use_indirect) {
        front += albedo / PI * e0;
        back += albedo / PI * e1;
        if (u_use_translucency) {
            front += u_transmittance / PI * e1;
            back += u_transmittance / PI * e0;
        }
    }
}

void main() {
    mat4 m = instance_matrix();
    v_extra = i_extra;
    vec4 wp = m * vec4(in_position, 1.0);
    mat3 nm = mat3(m);
    vec3 n = normalize(nm * in_normal);
    vec3 t = nm * in_tangent.xyz;
    t = t - n * dot(n, t);
    t = length(t) > 1e-6 ? normalize(t) : vec3(1.0, 0.0, 0.0);
    vec3 albedo = u_base_color * textureLod(u_color_tex, in_uv, 0.0).rgb;
    vec3 v = normalize(u_eye - wp.xyz);
    vec3 e0 = vec3(0.0), e1 = vec3(0.0), s0, s1;
#ifdef COVER_FOLDED
    // the transfer folded with the instance's turn of the sky (render/ground_cover.py
    // cover_irradiance, bound in u_transfer's place): E = max(v·A + B, 0), v the terrain's sky
    // visibility level of the instance (its environment index: turn · VIS_LEVELS + level).
    // A compile-time variant, not a uniform branch: llvmpipe runs both sides of a branch.
    if (u_use_indirect) {
        int env = instance_index();
        int level = env % VIS_LEVELS;
        float v_sky = level == VIS_LEVELS - 1 ? 1.0 : (float(level) + 0.5) / float(VIS_LEVELS);
        int rec = (gl_VertexID + u_vertex_offset) * 16 + (env / VIS_LEVELS) * 4;
        ivec2 b = flat_coord(u_transfer, rec);
        vec3 a0 = texelFetch(u_transfer, b, 0).rgb;
        vec3 b0 = texelFetch(u_transfer, b + ivec2(1, 0), 0).rgb;
        vec3 a1 = texelFetch(u_transfer, b + ivec2(2, 0), 0).rgb;
        vec3 b1 = texelFetch(u_transfer, b + ivec2(3, 0), 0).rgb;
        e0 = max(v_sky * a0 + b0, 0.0);
        e1 = max(v_sky * a1 + b1, 0.0);
    }
#else
    if (u_use_indirect) {
        prt_irradiance_split(gl_VertexID + u_vertex_offset, instance_index(), e0, e1, s0, s1);
    }
#endif
    float view_depth = -(u_view * wp).z;
    float vis = 1.0;
    if (dot(u_sun_irradiance, vec3(1.0)) > 0.0) {
        if (u_use_shadows) {
            float nl = dot(n, u_sun_dir);
            vis = shadow_visibility(wp.xyz, nl >= 0.0 ? n : -n, view_depth);
        }
        // a dissolving cell (i_extra.z = 1, i_extra.y = the fraction kept) shows the blades
        // behind it down to their darker lower parts, which a whole sward hides: its
        // self-shadowing fades with it (exp(-G f A / mu_s): a sward f times as dense)
        float kept = i_extra.z > 0.5 ? i_extra.y : 1.0;
        if (u_cover_self_shadow) {
            vis *= pow(cover_sun_visibility(in_position.y, u_sun_dir.y), kept);
        }
    }
    sides_light(n, t, v, albedo, e0, e1, vis, v_front, v_back);
    if (u_use_aerial) {
        // the air's transmittance and in-scattering depend on the ray only: once for both
        // sides (AERIAL_STEPS is set low for this program: within the cover's few tens of
        // metres the air's density hardly changes along the ray, k·d < 0.03)
        vec3 to = wp.xyz - u_eye;
        float dist = length(to);
        vec3 dir = to / max(dist, 1e-6);
        vec3 tr = aerial_transmittance(u_aerial, u_eye.y, dir, dist);
        vec3 l_in = aerial_inscatter(u_aerial, u_eye.y, dir, dist);
        v_front = v_front * tr + l_in;
        v_back = v_back * tr + l_in;
    }
    gl_Position = u_view_proj * wp;
}
