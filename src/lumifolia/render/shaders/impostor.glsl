// Octahedral impostor (lumifolia.lod.impostor): a camera- (or sun-) facing billboard of the
// instance's bounding sphere; the fragment blends the 4 captured views nearest to the view
// direction in the instance's object frame (hemi-octahedral grid), reconstructs the baked
// surface point (depth atlas) and returns albedo, normal, transmittance and, with the
// per-texel PRT transfer, the irradiance on both sides from the instance's environment.
uniform int u_ortho;            // 1: every ray has direction -u_view_dir (shadow pass)
uniform vec3 u_view_dir;
uniform vec3 u_imp_center;      // object frame bounding-sphere centre
uniform float u_imp_radius;     // object frame radius
uniform int u_grid;             // N (views per side)

vec2 hemi_oct_encode(vec3 d) {
    d.y = max(d.y, 0.0);
    d /= (abs(d.x) + abs(d.y) + abs(d.z));
    return vec2(d.x + d.z, d.x - d.z);
}

#ifdef IMPOSTOR_VERTEX
in vec2 in_corner;   // (±1, ±1)
out vec3 v_world;
flat out vec3 v_cw;
flat out mat3 v_rot;
flat out float v_scale;
flat out ivec2 v_cell;
flat out vec2 v_w;

vec4 impostor_vertex(mat4 m, vec3 eye) {
    float s = length(m[0].xyz);
    mat3 rot = mat3(m) / s;
    vec3 c = (m * vec4(u_imp_center, 1.0)).xyz;
    vec3 v = u_ortho == 1 ? u_view_dir : normalize(eye - c);
    vec3 upref = abs(v.y) > 0.999 ? vec3(0.0, 0.0, -1.0) : vec3(0.0, 1.0, 0.0);
    vec3 r = normalize(cross(upref, v));
    vec3 u = cross(v, r);
    vec3 p = c + (in_corner.x * r + in_corner.y * u) * (u_imp_radius * s);
    vec2 g = (hemi_oct_encode(transpose(rot) * v) * 0.5 + 0.5) * float(u_grid - 1);
    vec2 cell = clamp(floor(g), vec2(0.0), vec2(float(u_grid - 2)));
    v_cell = ivec2(cell);
    v_w = clamp(g - cell, 0.0, 1.0);
    v_world = p;
    v_cw = c;
    v_rot = rot;
    v_scale = s;
    return vec4(p, 1.0);
}
#endif

#ifdef IMPOSTOR_FRAGMENT
in vec3 v_world;
flat in vec3 v_cw;
flat in mat3 v_rot;
flat in float v_scale;
flat in ivec2 v_cell;
flat in vec2 v_w;

uniform vec3 u_frame_dir[64];
uniform vec3 u_frame_right[64];
uniform vec3 u_frame_up[64];
uniform sampler2D u_imp_albedo;
uniform sampler2D u_imp_normal;
uniform sampler2D u_imp_transmit;
uniform sampler2DArray u_imp_transfer;  // [side][kind][k] flattened, 4 per layer
uniform float u_imp_cutoff;
uniform bool u_imp_coverage;    // MSAA colour pass: alpha to coverage from the atlas coverage
uniform sampler2DArray u_imp_sun;  // lod.sun: level 0's sun visibility per texel, a layer per
uniform bool u_imp_has_sun;        // sun direction of a hemi-octahedral grid (object frame)
uniform int u_sun_grid;

struct ImpostorHit {
    vec3 world;      // the baked surface point
    vec3 normal;     // world, facing the viewer
    vec3 albedo;
    vec3 transmit;
    vec2 uv[4];      // atlas uv of the 4 views and their weights (coverage-weighted)
    float w[4];
    float alpha;     // the pixel's covered fraction (sample mask); 1 without
    int mask;        // IMP_SAMPLE_MASK: the samples it covers
};

// The covered fraction as a sample mask: round(alpha · N) samples, dithered per pixel
// (interleaved gradient noise, as dither.glsl) so the count is unbiased, rotated per pixel so
// overlapping crowns do not all take the same samples. Why not GL's alpha to coverage: its
// mapping is the driver's, and llvmpipe's rounds up (the comb card's half-covered pixels
// read 0.59 ρL through it, 0.575 at level 0).
#ifdef IMP_SAMPLE_MASK
int impostor_sample_mask(float alpha) {
    int n = gl_NumSamples;
    vec2 p = gl_FragCoord.xy;
    float noise = fract(52.9829189 * fract(dot(p, vec2(0.06711056, 0.00583715))));
    int k = clamp(int(floor(alpha * float(n) + noise)), 0, n);
    int rot = int(fract(noise * 7.31 + 0.5 * p.y) * float(n)) % n;
    int m = (1 << k) - 1;
    return ((m << rot) | (m >> (n - rot))) & ((1 << n) - 1);
}
#endif

// The coarsest mip level whose texels are no larger than this fragment's footprint on the
// billboard (log2 rounded down; rounding to the nearest level let the far beech
// cover 4.6 % more than the near one, rounding down 1.1 %), clamped to the levels the atlas has (lumifolia.render.impostor_textures.atlas_mip_levels: halve while the
// tile stays even and ≥ 8 texels). Derivatives of a varying, taken in uniform control flow.
// ``lod``: the same footprint unrounded, for the blend's trilinear taps (textureLod): they
// come after the alpha test's early return, where implicit derivatives are undefined
// (llvmpipe took them from the quad's returned lanes: the shrub impostors 16 % dark).
int impostor_alpha_level(vec3 q, out float lod) {
    int tile = textureSize(u_imp_albedo, 0).x / u_grid;
    float per_px = max(length(dFdx(q)), length(dFdy(q))) * float(tile) / (2.0 * u_imp_radius);
    int top = 0;
    while ((tile >> top) % 2 == 0 && (tile >> (top + 1)) >= 8) ++top;
    lod = log2(max(per_px, 1e-6));
    return clamp(int(floor(lod)), 0, top);
}

// false: no surface (discard)
bool impostor_hit(vec3 eye, out ImpostorHit hit) {
    vec3 q = transpose(v_rot) * (v_world - v_cw) / v_scale;         // object frame, from centre
    float lod;
    int alpha_level = impostor_alpha_level(q, lod);
    ivec2 alpha_size = textureSize(u_imp_albedo, alpha_level);
    vec3 ray = u_ortho == 1 ? -u_view_dir : normalize(v_world - eye);
    vec3 d = transpose(v_rot) * ray;
    // First the geometry of the 4 views (no texture reads), then the alpha test on the view
    // nearest the ray, and only a fragment that passes reads the 12 blend taps: most of a
    // sparse crown's billboard is empty, and llvmpipe is bound by the fragments' texture reads.
    vec2 uvs[4];
    vec3 qps[4];
    float ws[4];
    int near = -1;
    for (int k = 0; k < 4; ++k) {
        ws[k] = 0.0;
        uvs[k] = vec2(0.0);
        qps[k] = q;
        ivec2 ij = v_cell + ivec2(k & 1, k >> 1);
        float w = ((k & 1) == 1 ? v_w.x : 1.0 - v_w.x) * ((k >> 1) == 1 ? v_w.y : 1.0 - v_w.y);
        if (w <= 1e-4) continue;
        int idx = ij.y * u_grid + ij.x;
        vec3 f = u_frame_dir[idx];
        // along the ray onto the view's plane through the centre (virtual frame plane)
        float dn = dot(d, f);
        vec3 qp = abs(dn) > 1e-3 ? q - d * (dot(q, f) / dn) : q;
        vec2 st = vec2(dot(qp, u_frame_right[idx]), dot(qp, u_frame_up[idx]))
            / (2.0 * u_imp_radius) + 0.5;
        if (any(lessThan(st, vec2(0.0))) || any(greaterThan(st, vec2(1.0)))) continue;
        ws[k] = w;
        uvs[k] = (vec2(ij) + st) / float(u_grid);
        qps[k] = qp;
        if (near < 0 || w > ws[near]) near = k;
    }
    if (near < 0) return false;
    // The alpha test reads the view nearest the ray alone: the 4 views' leaves do not line
    // up (each view projects its own depth), so a blended alpha thins a crown out (stand-in
    // tree, 16 views: impostor/level-0 pixels 0.83 blended, 0.88 nearest view); colour,
    // normal and transfer still blend. It takes the nearest texel of the level that matches
    // the footprint: a bilinear tap of a sparse crown (isolated texels just above the cutoff)
    // falls under it more often than the texel itself does, so the tested area shrank (shrub
    // impostor 0.89 of level 0's pixels); texel by texel it keeps the coverage the mip chain
    // preserves.
    ivec2 texel = clamp(ivec2(uvs[near] * vec2(alpha_size)), ivec2(0), alpha_size - 1);
    if (u_imp_coverage) {
        // Alpha to coverage with the texel's covered fraction (the box chain's, not the alpha
        // test's rescaled one: that adds area, the comb card read 0.60 ρL for 0.50). Why: a far
        // crown's texels are partly covered (sub-pixel leaves), and level 0 and the path
        // tracer mix the background into those pixels, while a hard test made each impostor
        // pixel all leaf or all background: over the pixels both call plant, the meadow's
        // impostors read 0.42 of level 0 at MSAA 4 (1.00 at MSAA 1). At one sample per pixel
        // the same mask is a dithered alpha test whose covered area is the capture's.
        hit.alpha = texelFetch(u_imp_transmit, texel, alpha_level).a;
#ifdef IMP_SAMPLE_MASK
        hit.mask = impostor_sample_mask(hit.alpha);
        if (hit.mask == 0) return false;
#endif
    } else {
        if (texelFetch(u_imp_albedo, texel, alpha_level).a < u_imp_cutoff) return false;
        hit.alpha = 1.0;
    }
    vec4 alb = vec4(0.0), tr = vec4(0.0);
    vec3 nrm = vec3(0.0);
    float best_w = -1.0, best_depth = 0.0;
    vec3 best_q = q, best_f = vec3(0.0, 1.0, 0.0);
    for (int k = 0; k < 4; ++k) {
        hit.uv[k] = uvs[k];
        hit.w[k] = 0.0;
        float w = ws[k];
        if (w <= 0.0) continue;
        vec4 a = textureLod(u_imp_albedo, uvs[k], lod);
        vec4 n = textureLod(u_imp_normal, uvs[k], lod);
        alb += w * a;
        nrm += w * a.a * (n.rgb / max(a.a, 1e-3) * 2.0 - 1.0);
        tr += w * textureLod(u_imp_transmit, uvs[k], lod);
        hit.w[k] = w * a.a;
        if (w * a.a > best_w) {
            best_w = w * a.a;
            best_depth = n.a / max(a.a, 1e-3) * 2.0 - 1.0;
            best_q = qps[k];
            ivec2 ij = v_cell + ivec2(k & 1, k >> 1);
            best_f = u_frame_dir[ij.y * u_grid + ij.x];
        }
    }
    if (alb.a <= 0.0) return false;
    float sw = hit.w[0] + hit.w[1] + hit.w[2] + hit.w[3];
    for (int k = 0; k < 4; ++k) hit.w[k] /= max(sw, 1e-6);
    vec3 obj = best_q + best_f * best_depth * u_imp_radius;
    hit.world = v_cw + v_rot * (obj * v_scale);
    hit.normal = normalize(v_rot * (nrm / max(alb.a, 1e-4)));
    hit.albedo = alb.rgb / alb.a;
    hit.transmit = tr.rgb / max(alb.a, 1e-4);  // premultiplied as the albedo (tr.a: box)
    return true;
}

// Irradiance on the side seen (e0) and the other (e1): E = shadowed·L_res + inter·L_tot,
// IMP_TN ≤ IMP_STRIDE = 9 coefficients (order 3) of the instance's object-frame environment (prt.glsl
// layout). The transfer is read from the view with the largest weight only (9 fetches, not
// 36: a quarter of the meadow's impostor shading cost; transfer varies slowly across views).
void impostor_irradiance(ImpostorHit hit, int instance, out vec3 e0, out vec3 e1) {
    int kb = 0;
    for (int k = 1; k < 4; ++k) if (hit.w[k] > hit.w[kb]) kb = k;
    vec4 t[IMP_LAYERS];
    for (int layer = 0; layer < IMP_LAYERS; ++layer)
        t[layer] = textureLod(u_imp_transfer, vec3(hit.uv[kb], float(layer)), 0.0);  // no mips
    e0 = vec3(0.0);
    e1 = vec3(0.0);
    ivec2 eb = flat_coord(u_env, instance * 2 * ENV_N);
    for (int k = 0; k < IMP_TN; ++k) {
        vec3 l_res = texelFetch(u_env, eb + ivec2(k, 0), 0).rgb;
        vec3 l_tot = texelFetch(u_env, eb + ivec2(ENV_N + k, 0), 0).rgb;
        int q0 = k, q1 = IMP_STRIDE + k, q2 = 2 * IMP_STRIDE + k, q3 = 3 * IMP_STRIDE + k;
        e0 += t[q0 / 4][q0 % 4] * l_res + t[q1 / 4][q1 % 4] * l_tot;
        e1 += t[q2 / 4][q2 % 4] * l_res + t[q3 / 4][q3 % 4] * l_tot;
    }
    e0 = max(e0, vec3(0.0));
    e1 = max(e1, vec3(0.0));
}
// Level 0's visibility of the sun from the surface this texel sees (lod.sun.texel_sun_visibility:
// ray cast through the full crown, |n·l|-weighted over the texel), read from the strongest view
// and interpolated bilinearly between the 4 grid directions nearest the object-frame sun
// (numpy mirror: lod.sun.interpolate). The billboard caster let about a third more sun into
// the crown than level 0's own leaves (shrub, noon: visibility 0.81 for 0.62).
float impostor_sun_visibility(ImpostorHit hit, vec3 l_obj) {
    int kb = 0;
    for (int k = 1; k < 4; ++k) if (hit.w[k] > hit.w[kb]) kb = k;
    vec2 g = (hemi_oct_encode(l_obj) * 0.5 + 0.5) * float(u_sun_grid - 1);
    vec2 c = clamp(floor(g), vec2(0.0), vec2(float(u_sun_grid - 2)));
    vec2 w = clamp(g - c, 0.0, 1.0);
    float v = 0.0;
    for (int k = 0; k < 4; ++k) {
        int di = k & 1, dj = k >> 1;
        float wk = (di == 1 ? w.x : 1.0 - w.x) * (dj == 1 ? w.y : 1.0 - w.y);
        int layer = (int(c.y) + dj) * u_sun_grid + int(c.x) + di;
        v += wk * textureLod(u_imp_sun, vec3(hit.uv[kb], float(layer)), 0.0).r;
    }
    return clamp(v, 0.0, 1.0);
}
#endif
