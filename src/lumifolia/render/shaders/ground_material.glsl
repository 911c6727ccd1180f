// Ground material: per-class detail albedo + normal maps, stochastically tiled (no repeat at
// any distance), blended by per-point class weights. Mirrored by lumifolia/ground/tiling.py
// (same grid, hash and blend; tests/look compare the two through a real GL pass).
//
// Textures (lumifolia.ground.ground_textures): two sampler2DArray with GROUND_CLASSES layers
// (0 grass, 1 soil, 2 rock, 3 forest floor), REPEAT, LINEAR_MIPMAP_LINEAR:
//   u_ground_albedo  RGB linear albedo (float16/32),  u_ground_normal  RGB = (T, B, N) in [-1, 1]
//   u_ground_mean[4] each layer's mean albedo (GroundTextures.mean)
//   u_ground_tile[4] metres one tile covers per class (GroundClass.tile_size_m)
// Per point: world xz (metres) as uv source, vec4 class weights (lumifolia.ground.blend),
// the geometric normal and a tangent frame (T = +x, B = +z projected on the surface).
//
//   vec3 albedo = ground_albedo(u_ground_albedo, u_ground_mean, u_ground_tile, p.xz, w);
//   vec3 n = ground_normal(u_ground_normal, u_ground_tile, p.xz, w, N, T, B);

#define GROUND_CLASSES 4

uint ground_hash(uint x) {  // Wellons's lowbias32
    x ^= x >> 16;
    x *= 0x7feb352du;
    x ^= x >> 15;
    x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

vec2 ground_vertex_offset(ivec2 v, uint seed) {
    uint h = ground_hash((uint(v.x) * 0x8da6b343u) ^ (uint(v.y) * 0xd8163841u) ^ seed);
    return vec2(float(h & 0xffffu), float(h >> 16)) / 65536.0;
}

// Heitz & Neyret 2018 triangle grid: barycentric weights and the three vertex ids.
void ground_triangle_grid(vec2 uv, float cells, out vec3 w, out ivec2 v1, out ivec2 v2,
                          out ivec2 v3) {
    vec2 p = uv * (3.4641016151 * cells);
    vec2 sk = vec2(p.x - 0.57735027 * p.y, 1.15470054 * p.y);
    ivec2 base = ivec2(floor(sk));
    vec2 f = sk - vec2(base);
    float z = 1.0 - f.x - f.y;
    if (z > 0.0) {
        w = vec3(z, f.y, f.x);
        v1 = base; v2 = base + ivec2(0, 1); v3 = base + ivec2(1, 0);
    } else {
        w = vec3(-z, 1.0 - f.y, 1.0 - f.x);
        v1 = base + ivec2(1, 1); v2 = base + ivec2(1, 0); v3 = base + ivec2(0, 1);
    }
}

// Variance-preserving blend of three randomly offset lookups of one layer (mean kept).
vec3 ground_tile_sample(sampler2DArray tex, float layer, vec2 uv, vec3 mean, float cells,
                        uint seed) {
    vec3 w; ivec2 v1, v2, v3;
    ground_triangle_grid(uv, cells, w, v1, v2, v3);
    vec2 dx = dFdx(uv), dy = dFdy(uv);  // un-offset derivatives: no mip seams at cell edges
    vec3 t1 = textureGrad(tex, vec3(uv + ground_vertex_offset(v1, seed), layer), dx, dy).rgb;
    vec3 t2 = textureGrad(tex, vec3(uv + ground_vertex_offset(v2, seed), layer), dx, dy).rgb;
    vec3 t3 = textureGrad(tex, vec3(uv + ground_vertex_offset(v3, seed), layer), dx, dy).rgb;
    vec3 dev = w.x * (t1 - mean) + w.y * (t2 - mean) + w.z * (t3 - mean);
    return mean + dev * inversesqrt(dot(w, w));
}

vec3 ground_albedo(sampler2DArray tex, vec3 means[GROUND_CLASSES],
                   float tiles[GROUND_CLASSES], vec2 xz, vec4 weights) {
    vec3 sum = vec3(0.0);
    for (int k = 0; k < GROUND_CLASSES; ++k) {
        if (weights[k] <= 0.0) continue;
        sum += weights[k] * max(ground_tile_sample(tex, float(k), xz / tiles[k], means[k], 1.0,
                                                   uint(k)), vec3(0.0));
    }
    return sum;
}

// Tangent-space slopes (xy) blended like the albedo (mean 0), z rebuilt; then to world.
vec3 ground_normal(sampler2DArray tex, float tiles[GROUND_CLASSES], vec2 xz, vec4 weights,
                   vec3 N, vec3 T, vec3 B) {
    vec2 xy = vec2(0.0);
    for (int k = 0; k < GROUND_CLASSES; ++k) {
        if (weights[k] <= 0.0) continue;
        xy += weights[k] * ground_tile_sample(tex, float(k), xz / tiles[k], vec3(0.0), 1.0,
                                              uint(k)).xy;
    }
    float z = sqrt(max(1.0 - dot(xy, xy), 0.0));
    return normalize(xy.x * T + xy.y * B + z * N);
}

// Both at once (what the forward pass wants): one grid and one set of offsets per class feed
// the albedo and the normal lookups. Same results as ground_albedo + ground_normal.
void ground_surface(sampler2DArray alb_tex, sampler2DArray nrm_tex, vec3 means[GROUND_CLASSES],
                    float tiles[GROUND_CLASSES], vec2 xz, vec4 weights, vec3 N, vec3 T, vec3 B,
                    out vec3 albedo, out vec3 normal) {
    albedo = vec3(0.0);
    vec2 xy = vec2(0.0);
    for (int k = 0; k < GROUND_CLASSES; ++k) {
        if (weights[k] <= 0.0) continue;
        vec2 uv = xz / tiles[k];
        vec3 w; ivec2 v1, v2, v3;
        ground_triangle_grid(uv, 1.0, w, v1, v2, v3);
        vec2 dx = dFdx(uv), dy = dFdy(uv);
        vec3 o1 = vec3(uv + ground_vertex_offset(v1, uint(k)), float(k));
        vec3 o2 = vec3(uv + ground_vertex_offset(v2, uint(k)), float(k));
        vec3 o3 = vec3(uv + ground_vertex_offset(v3, uint(k)), float(k));
        float norm = inversesqrt(dot(w, w));
        vec3 dev = w.x * (textureGrad(alb_tex, o1, dx, dy).rgb - means[k])
                 + w.y * (textureGrad(alb_tex, o2, dx, dy).rgb - means[k])
                 + w.z * (textureGrad(alb_tex, o3, dx, dy).rgb - means[k]);
        albedo += weights[k] * max(means[k] + dev * norm, vec3(0.0));
        vec2 s = w.x * textureGrad(nrm_tex, o1, dx, dy).xy + w.y * textureGrad(nrm_tex, o2, dx, dy).xy
               + w.z * textureGrad(nrm_tex, o3, dx, dy).xy;
        xy += weights[k] * s * norm;
    }
    float z = sqrt(max(1.0 - dot(xy, xy), 0.0));
    normal = normalize(xy.x * T + xy.y * B + z * N);
}

// --- the sward BRDF (lumifolia.ground.sward, docs/look.md §11) -----------------------------
// The grass class lit as the ground cover is: its sun and sky terms scaled by the cover's
// measured mean reflectance over a Lambertian plane's, so where the cover dissolves the
// plane beyond it has the cover's mean radiance at every sun and view angle (no band).
#include "ground_sward_table.glsl"
uniform float u_sward;  // 1 = on (GroundPass sets it with the ground cover), 0 = Lambertian

// The albedo that makes the Lambertian terms (ρ/π·E_sun·μ_s·V + ρ/π·E_sky) equal the sward's
// (ρ/π·(g_sun·E_sun·μ_s·V + g_sky·E_sky)) for the grass share of the weights: the two gains
// weighted by the terms' shares (luminance), so sunlit and shadowed ground each get theirs.
// n: geometric normal, l: towards the sun, v: towards the eye; e_sun = E_sun·μ_s·V, e_sky:
// the plane's sky irradiance (luminance), on: u_sward (0 in the baseline mode).
vec3 sward_albedo(vec3 albedo, vec4 weights, vec3 n, vec3 l, vec3 v, float e_sun, float e_sky,
                  float on) {
    float share = weights[0] * on;
    if (share <= 0.0) return albedo;
    float mu_s = dot(n, l), mu_v = clamp(dot(n, v), 0.0, 1.0);
    float e_v = degrees(asin(mu_v));
    float g_sky = sward_sky_gain(e_v);
    float g = g_sky;
    float total = e_sun + e_sky;
    if (mu_s > 0.0 && e_sun > 0.0 && total > 0.0) {
        vec3 lt = l - n * mu_s, vt = v - n * mu_v;
        float den = length(lt) * length(vt);
        float cos_phi = den > 1e-6 ? clamp(dot(lt, vt) / den, -1.0, 1.0) : 1.0;
        float g_sun = sward_sun_gain(degrees(asin(min(mu_s, 1.0))), e_v, degrees(acos(cos_phi)));
        g = (g_sun * e_sun + g_sky * e_sky) / total;
    }
    return albedo * (1.0 + share * (g - 1.0));
}

#if defined(TERRAIN) && !defined(DEPTH_ONLY)
// ground_surface with the sward on the albedo (what the forward pass's TERRAIN call gets).
void ground_surface_lit(sampler2DArray alb_tex, sampler2DArray nrm_tex,
                        vec3 means[GROUND_CLASSES], float tiles[GROUND_CLASSES], vec2 xz,
                        vec4 weights, vec3 N, vec3 T, vec3 B, out vec3 albedo, out vec3 normal,
                        vec3 l, vec3 v, float e_sun, float e_sky, float on) {
    ground_surface(alb_tex, nrm_tex, means, tiles, xz, weights, N, T, B, albedo, normal);
    albedo = sward_albedo(albedo, weights, N, l, v, e_sun, e_sky, on);
}
// forward.frag calls ground_surface(...) inside main(); expanded there, this macro reads the
// frame's light at the call site (world, u_eye, u_sun_dir, u_sun_irradiance, the shadow map,
// the vertex PRT irradiance v_e0/v_e1), which an included function cannot: forward.frag
// declares them after its includes. The sun's shadow is looked up only where the grass
// class is present and the sun lights the ground. (A public hook there would replace this:
// docs/look.md §11.)
#define SWARD_LUM vec3(0.2126, 0.7152, 0.0722)
#define ground_surface(A_, B_, C_, D_, E_, F_, G_, H_, I_, ALB_, NRM_)                        \
    ground_surface_lit(A_, B_, C_, D_, E_, F_, G_, H_, I_, ALB_, NRM_, u_sun_dir,             \
        normalize(u_eye - world),                                                              \
        dot(u_sun_irradiance, SWARD_LUM) * max(dot(G_, u_sun_dir), 0.0)                        \
            * ((u_use_shadows && u_sward > 0.0 && F_.x > 0.0 && dot(G_, u_sun_dir) > 0.0       \
                && dot(u_sun_irradiance, vec3(1.0)) > 0.0)                                     \
               ? shadow_visibility(world, G_, v_view_depth) : 1.0),                            \
        u_use_indirect ? dot(front ? v_e0 : v_e1, SWARD_LUM) : 0.0,                            \
        u_mode == 0 ? u_sward : 0.0)
#endif
