// The forward pass and the depth-only passes, fragment stage (variants as in forward.vert).
// Direct sun (Schlick two-layer or the baseline Blinn-Phong), translucency, normal maps,
// cut-outs, cascaded shadows, PRT indirect; every LOD level goes through the same shading,
// only where the surface comes from differs (mesh varyings or the impostor atlases).
#include "schlick.glsl"
#include "shadow_sample.glsl"
#include "dither.glsl"
#include "prt.glsl"
#ifndef DEPTH_ONLY
#include "aerial.glsl"
#ifdef TERRAIN
#include "ground_material.glsl"
#endif
#endif
#ifdef IMPOSTOR
#define IMPOSTOR_FRAGMENT
#include "impostor.glsl"
#endif

flat in vec4 v_extra;  // (instance index, fade, side, level code)
#ifndef IMPOSTOR
centroid in vec3 v_world;
centroid in vec3 v_normal;
centroid in vec4 v_tangent;
centroid in vec2 v_uv;
centroid in vec3 v_e0;
centroid in vec3 v_e1;
centroid in vec3 v_color;
centroid in float v_view_depth;
centroid in vec4 v_occ;
centroid in vec3 v_s0;
centroid in vec3 v_s1;
centroid in vec3 v_obj_pos;
flat in mat3 v_obj_from_world;
#endif
#ifdef TERRAIN
centroid in vec4 v_ground_weights;  // class weights (lumifolia.ground.blend), per vertex
#endif

uniform mat4 u_view_proj;
uniform mat4 u_view;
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
uniform bool u_use_glossy;       // full: the top layer reflects the SH sky (schlick.indirect)
uniform vec3 u_lobe;             // that lobe's zonal SH bands (schlick.lobe_bands)
uniform bool u_lod_colors;
uniform vec3 u_ambient_irradiance;  // baseline: sky irradiance of an open horizontal plane
uniform float u_phong_exponent;
uniform float u_imp_depth_bias;  // object-frame units (shadow casters only)

#ifndef DEPTH_ONLY
uniform Aerial u_aerial;         // atmosphere.aerial_uniforms()
uniform bool u_use_aerial;
#ifdef TERRAIN
uniform sampler2DArray u_ground_albedo;  // GroundTextures.albedo, a layer per class
uniform sampler2DArray u_ground_normal;  // GroundTextures.normal
uniform vec3 u_ground_mean[GROUND_CLASSES];
uniform float u_ground_tile[GROUND_CLASSES];
uniform bool u_use_ground;
#endif
#endif

#if !defined(IMPOSTOR) && !defined(TERRAIN) && !defined(DEPTH_ONLY)
// lod.sun: the level's sun term against level 0's over a hemi-octahedral grid of object-frame
// sun directions (lod.sun.SUN_GRID² = 25; [0, 25) self-shadowed, [25, 50) unshadowed); ones at
// level 0. Level 1's cards turn another area to the sun and shadow it otherwise.
uniform float u_lod_sun_gain[50];
uniform int u_sun_grid;

float lod_sun_gain(vec3 l_obj, bool shadowed) {
    vec3 d = vec3(l_obj.x, max(l_obj.y, 0.0), l_obj.z);
    d /= abs(d.x) + abs(d.y) + abs(d.z);
    vec2 g = (vec2(d.x + d.z, d.x - d.z) * 0.5 + 0.5) * float(u_sun_grid - 1);
    vec2 c = clamp(floor(g), vec2(0.0), vec2(float(u_sun_grid - 2)));
    vec2 w = clamp(g - c, 0.0, 1.0);
    int base = shadowed ? 0 : u_sun_grid * u_sun_grid;
    float v = 0.0;
    for (int k = 0; k < 4; ++k) {
        int di = k & 1, dj = k >> 1;
        float wk = (di == 1 ? w.x : 1.0 - w.x) * (dj == 1 ? w.y : 1.0 - w.y);
        v += wk * u_lod_sun_gain[base + (int(c.y) + dj) * u_sun_grid + int(c.x) + di];
    }
    return v;
}
#endif

layout(location = 0) out vec4 f_color;
layout(location = 1) out uint f_level;  // 255 - level code (clear 0 = background, 255)

void main() {
#if !defined(TERRAIN) && !defined(DEPTH_ONLY)
    if (dither_discard(v_extra.x, v_extra.y, v_extra.z)) discard;
#endif
    float alpha = 1.0;
#ifdef IMPOSTOR
    ImpostorHit hit;
    if (!impostor_hit(u_eye, hit)) discard;
#ifdef IMP_SAMPLE_MASK
    if (u_imp_coverage) gl_SampleMask[0] = hit.mask;
#endif
#ifdef DEPTH_ONLY
    // gl_FragDepth bypasses the polygon offset: push the caster back along the light's rays
    // by a few atlas texels instead (the baked depth is that coarse), or the crown shadows
    // itself where it faces the sun
    vec4 clip = u_view_proj * vec4(hit.world - u_view_dir * (u_imp_depth_bias * v_scale), 1.0);
#else
    vec4 clip = u_view_proj * vec4(hit.world, 1.0);
#endif
    gl_FragDepth = clamp(clip.z / clip.w * 0.5 + 0.5, 0.0, 1.0);
#ifdef DEPTH_ONLY
    return;
#else
    vec3 world = hit.world;
    vec3 albedo = hit.albedo;
    vec3 transmittance = hit.transmit;
    bool front = true;                 // the baked normal faces the capture camera
    vec3 n_geo = hit.normal;
    vec3 n = n_geo;
    vec3 t = normalize(abs(n.y) < 0.99 ? cross(vec3(0.0, 1.0, 0.0), n) : vec3(1.0, 0.0, 0.0));
    float view_depth = -(u_view * vec4(world, 1.0)).z;
    vec3 e_near = vec3(0.0), e_far = vec3(0.0);
    if (u_use_indirect) impostor_irradiance(hit, int(v_extra.x + 0.5), e_near, e_far);
    mat3 obj_from_world = transpose(v_rot);
    float occ = -1.0;  // from e_near over the open plane's irradiance (the atlas has no DC apart)
#endif
#else
    vec4 texel = u_has_color_tex ? texture(u_color_tex, v_uv) : vec4(1.0);
    alpha = texel.a;
    if (u_alpha_test) {
        if (u_alpha_to_coverage) {
            // sharpen alpha around the cutoff to about one pixel (keeps MSAA coverage crisp)
            alpha = (alpha - u_alpha_cutoff) / max(fwidth(alpha), 1e-4) + 0.5;
            if (alpha <= 0.0) discard;
        } else if (alpha < u_alpha_cutoff) {
            discard;
        }
    }
#ifdef DEPTH_ONLY
    return;
#else
    vec3 world = v_world;
    vec3 albedo = u_base_color * texel.rgb * v_color;
    vec3 transmittance = u_transmittance;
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
#ifdef TERRAIN
    if (u_use_ground) {
        // detail albedo relative to its class mean: the terrain's own albedo stays the mean
        vec3 tb_t = normalize(vec3(1.0, 0.0, 0.0) - n_geo * n_geo.x);
        vec3 tb_b = cross(tb_t, n_geo);  // +z projected; the normal map's B = +v = +z
        vec3 detail, n_detail;
        ground_surface(u_ground_albedo, u_ground_normal, u_ground_mean, u_ground_tile, world.xz,
                       v_ground_weights, n_geo, tb_t, tb_b, detail, n_detail);
        vec3 mean = vec3(0.0);
        for (int k = 0; k < GROUND_CLASSES; ++k) mean += v_ground_weights[k] * u_ground_mean[k];
        albedo *= detail / max(mean, vec3(1e-4));
        if (u_use_normal_maps && u_mode == 0) n = n_detail;
    }
#endif
    float view_depth = v_view_depth;
    vec3 e_near = front ? v_e0 : v_e1;
    vec3 e_far = front ? v_e1 : v_e0;
    mat3 obj_from_world = v_obj_from_world;
    float occ = front ? v_occ.x : v_occ.y;
    if (u_use_indirect && u_use_volume) {
        // the crown volume's ratio on each side's shadowed term (docs/prt.md: the vertex ×
        // ratio predictor, looked up half a cell out along the side's normal)
        vec3 n_obj = normalize(obj_from_world * n_geo);  // n_geo faces the viewer here
        float a_near = volume_visibility(v_obj_pos, n_obj);
        float a_far = volume_visibility(v_obj_pos, -n_obj);
        vec2 a_vert = front ? v_occ.zw : v_occ.wz;
        float r_near = a_near / max(a_vert.x, 0.02);
        float r_far = a_far / max(a_vert.y, 0.02);
        e_near += (front ? v_s0 : v_s1) * (r_near - 1.0);
        e_far += (front ? v_s1 : v_s0) * (r_far - 1.0);
        e_near = max(e_near, vec3(0.0));
        e_far = max(e_far, vec3(0.0));
        occ = clamp(occ * r_near, 0.0, 1.0);
    }
#endif
#endif
#ifndef DEPTH_ONLY
    vec3 v = normalize(u_eye - world);
    vec3 l = u_sun_dir;
    float geo_nl = dot(n_geo, l);

    // sun visibility (cascaded shadow map); the receiver is offset towards the light side
    float vis = 1.0;
    if (u_use_shadows && dot(u_sun_irradiance, vec3(1.0)) > 0.0) {
        vec3 receiver = world;
#if defined(IMPOSTOR) && !defined(DEPTH_ONLY)
        // the crown's own shadow is baked per texel (impostor_sun_visibility); the map is read
        // where the sun's ray leaves the bounding sphere, so only casters outside it count
        if (u_imp_has_sun) {
            vec3 oc = world - v_cw;
            float rr = u_imp_radius * v_scale, b = dot(oc, l);
            receiver = world + l * (sqrt(max(b * b - dot(oc, oc) + rr * rr, 0.0)) - b);
        }
#endif
        // the receiver's pixel footprint (box-filtered like the reference's pixels)
        vis = shadow_visibility_footprint(receiver, geo_nl >= 0.0 ? n_geo : -n_geo, view_depth,
                                          dFdx(receiver), dFdy(receiver));
#if defined(IMPOSTOR) && !defined(DEPTH_ONLY)
        if (u_imp_has_sun) vis *= impostor_sun_visibility(hit, transpose(v_rot) * l);
#endif
    }
#if !defined(IMPOSTOR) && !defined(TERRAIN)
    vis *= lod_sun_gain(normalize(obj_from_world * l), u_use_shadows);
#endif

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
            color += transmittance / PI * u_sun_irradiance * (-geo_nl) * vis;
        }
        if (u_use_indirect) {
            if (u_use_glossy && !u_lambert) {
                // the two layers as in the sun term: the white top layer reflects the sky
                // about the mirror direction (its lobe, occluded by the transfer's visibility)
                // and diffusely (1 − GG); the lower layer gets (1 − F) in and out
                float nv = max(dot(n, v), 1e-4);
                vec2 top = schlick_top_albedo(nv);
                vec3 l_lobe, e_open;
                env_lobe(int(v_extra.x + 0.5), normalize(obj_from_world * reflect(-v, n)),
                         normalize(obj_from_world * n), u_lobe, l_lobe, e_open);
                if (occ < 0.0) {
                    float lo = dot(e_open, vec3(0.2126, 0.7152, 0.0722));
                    occ = lo > 0.0 ? clamp(dot(e_near, vec3(0.2126, 0.7152, 0.0722)) / lo, 0.0, 1.0)
                                   : 1.0;
                }
                float low = (1.0 - schlick_fresnel(u_f0, nv)) * (1.0 - schlick_mean_fresnel(u_f0));
                color += top.x * occ * l_lobe + (vec3(top.y) + low * albedo) / PI * e_near;
            } else {
                color += albedo / PI * e_near;  // the paper's diffuse-only PRT term
            }
            if (u_use_translucency) color += transmittance / PI * e_far;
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
    if (u_use_aerial) {
        vec3 to = world - u_eye;
        float dist = length(to);
        color = aerial_apply(u_aerial, color, u_eye.y, to / max(dist, 1e-6), dist);
    }
#ifndef TERRAIN
    if (u_lod_colors) color = lod_tint(v_extra.w) * (0.3 + dot(color, vec3(0.2126, 0.7152, 0.0722)));
#endif
#ifdef IMPOSTOR
    f_color = vec4(color, 1.0);  // its coverage is the sample mask
#else
    f_color = vec4(color, u_alpha_test && u_alpha_to_coverage ? clamp(alpha, 0.0, 1.0) : 1.0);
#endif
    f_level = uint(255.0 - v_extra.w + 0.5);
#endif
}
