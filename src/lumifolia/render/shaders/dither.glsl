// Screen-door cross-fade between two LOD levels of one instance (lumifolia.lod.select).
// Per-pixel threshold in [0,1): interleaved gradient noise (Jimenez 2014) — evenly spread,
// with a continuum of values, so coverage follows fade smoothly (a 4×4 Bayer matrix would
// flip 1/16 of the pixels at once). Offset per instance so overlapping plants decorrelate;
// both levels of one instance use the same threshold, so their masks are complementary.
float dither_threshold(float inst_id) {
    vec2 p = floor(gl_FragCoord.xy);
    float h = fract(52.9829189 * fract(dot(p, vec2(0.06711056, 0.00583715))));
    return fract(h + fract(max(inst_id, 0.0) * 0.6180339887));
}

// side 0: the finer level keeps pixels with threshold ≥ fade; side 1 the others.
bool dither_discard(float inst_id, float fade, float side) {
    if (fade <= 0.0) return side > 0.5;
    float h = dither_threshold(inst_id);
    return side > 0.5 ? (h >= fade) : (h < fade);
}

vec3 lod_tint(float level) {
    if (level < 0.5) return vec3(1.0, 0.25, 0.2);
    if (level < 1.5) return vec3(1.0, 0.9, 0.2);
    return vec3(0.2, 0.9, 0.3);
}
