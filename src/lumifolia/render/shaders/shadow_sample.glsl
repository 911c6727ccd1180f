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
