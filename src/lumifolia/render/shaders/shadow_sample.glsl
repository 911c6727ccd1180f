// Cascaded sun shadow lookup with PCF.
//
// All cascades share one depth atlas (2x2 tiles); u_cascade_matrix[i] maps world space to
// the tile's [0,1]^3 (x, y already offset/scaled into the atlas). The cascade is chosen by
// view depth; the receiver is pushed along its normal by a few shadow texels of that
// cascade (normal offset) before the lookup, which with the slope-scaled polygon offset of
// the shadow pass removes acne without peter-panning.
uniform sampler2DShadow u_shadow_atlas;
uniform mat4 u_cascade_matrix[4];
uniform vec4 u_cascade_splits;      // far view depth of each cascade
uniform vec4 u_cascade_texel;       // world size of one shadow texel per cascade
uniform int u_cascade_count;
uniform float u_normal_offset;      // in texels
uniform vec2 u_atlas_texel;         // 1 / atlas size
uniform vec4 u_tile_rect[4];        // xy = tile origin, zw = tile size in atlas uv

float shadow_visibility(vec3 world_pos, vec3 n_towards_light, float view_depth) {
    int c = u_cascade_count - 1;
    for (int i = 0; i < 4; ++i) {
        if (i < u_cascade_count && view_depth < u_cascade_splits[i]) { c = i; break; }
    }
    if (view_depth > u_cascade_splits[u_cascade_count - 1]) return 1.0;
    vec3 p = world_pos + n_towards_light * (u_normal_offset * u_cascade_texel[c]);
    vec4 s = u_cascade_matrix[c] * vec4(p, 1.0);
    vec3 q = s.xyz / s.w;
    vec4 rect = u_tile_rect[c];
    vec2 lo = rect.xy + u_atlas_texel * 1.5;
    vec2 hi = rect.xy + rect.zw - u_atlas_texel * 1.5;
    if (q.z >= 1.0) return 1.0;
    // 4x4 taps on a 2-texel grid of hardware-bilinear compares: a smooth 5x5-texel PCF kernel.
    float sum = 0.0;
    for (int y = 0; y < 4; ++y) {
        for (int x = 0; x < 4; ++x) {
            vec2 o = (vec2(x, y) - 1.5) * u_atlas_texel;
            vec2 uv = clamp(q.xy + o, lo, hi);
            sum += texture(u_shadow_atlas, vec3(uv, q.z));
        }
    }
    return sum / 16.0;
}

// The footprint taps follow the receiver plane, so the receiver needs a third of the fixed
// kernel's normal offset (0.5 texel at the default 1.5): the offset moves the lookup sideways
// too (1.4 texels at an 18-degree sun), i.e. shifts every leaf shadow on the ground; 0 and
// 0.5 texel measured alike (no acne on the open ground, the same sun on the leaves).
#define FOOTPRINT_NORMAL_OFFSET (1.0 / 3.0)
// The sun as the delta light it is, filtered over the pixel: the visibility a box-filtered pixel
// sees is the mean over the pixel's footprint on the receiver, so the taps lie on that
// footprint (the receiver's screen derivatives dpdx, dpdy mapped through the linear light
// matrix; 4x4 taps at the centres of a 4x4 grid over the pixel, each a hardware-bilinear
// compare) and each compares at the receiver plane's own depth there (receiver-plane depth
// bias: a flat receiver does not shadow itself at any footprint size). The 4x4-texel kernel
// of shadow_visibility blurred every leaf shadow by 5 texels whatever the pixel size (at
// 3 mm texels and an 18-degree sun, 5 cm along the ground under a 3 cm leaf): the ground in
// the back-lit shrub's leaf shadows got 3.6x the sun the ray cast gives (docs/render.md).
// Fragment stages only (the caller takes the derivatives: dFdx/dFdy of the receiver point).
float shadow_visibility_footprint(vec3 world_pos, vec3 n_towards_light, float view_depth,
                                  vec3 dpdx, vec3 dpdy) {
    int c = u_cascade_count - 1;
    for (int i = 0; i < 4; ++i) {
        if (i < u_cascade_count && view_depth < u_cascade_splits[i]) { c = i; break; }
    }
    if (view_depth > u_cascade_splits[u_cascade_count - 1]) return 1.0;
    float offset = FOOTPRINT_NORMAL_OFFSET * u_normal_offset * u_cascade_texel[c];
    vec3 p = world_pos + n_towards_light * offset;
    mat4 m = u_cascade_matrix[c];
    vec3 q = (m * vec4(p, 1.0)).xyz;  // orthographic: w = 1, and linear in the world point
    vec3 qx = mat3(m) * dpdx;
    vec3 qy = mat3(m) * dpdy;
    vec4 rect = u_tile_rect[c];
    vec2 lo = rect.xy + u_atlas_texel * 1.5;
    vec2 hi = rect.xy + rect.zw - u_atlas_texel * 1.5;
    if (q.z >= 1.0) return 1.0;
    // each tap is itself a one-texel tent (the bilinear compare): shrink the grid by a texel
    // along each axis so that the whole kernel spans the pixel, not the pixel plus a texel
    vec2 len = vec2(length(qx.xy), length(qy.xy)) / u_atlas_texel.x;  // footprint in texels
    vec2 shrink = max(len - 1.0, 0.0) / max(len, 1e-6);
    qx *= shrink.x;
    qy *= shrink.y;
    float sum = 0.0;
    for (int y = 0; y < 4; ++y) {
        for (int x = 0; x < 4; ++x) {
            vec2 a = (vec2(x, y) - 1.5) * 0.25;  // tap centres over the pixel's [-1/2, 1/2]^2
            vec3 t = q + a.x * qx + a.y * qy;
            sum += texture(u_shadow_atlas, vec3(clamp(t.xy, lo, hi), t.z));
        }
    }
    return sum / 16.0;
}
