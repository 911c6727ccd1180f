// Shared lighting of the LOD renderer: sun (Lambert + Schlick gloss + translucency) with a
// shadow map, per-instance SH irradiance as a quadratic form, screen-door cross-fade.

uniform vec3 u_sun_dir;         // unit, towards the sun
uniform vec3 u_sun_irr;         // RGB irradiance on a plane facing the sun
uniform vec3 u_eye;
uniform int u_shadows;          // 0/1
uniform int u_use_sh;           // 0: flat sky ambient only (baseline)
uniform int u_translucency;
uniform int u_schlick;
uniform int u_lod_colors;
uniform mat4 u_light_from_world;  // shadow map clip space
uniform sampler2DShadow u_shadow_map;
uniform float u_shadow_bias;      // depth units ([0, 1]) of a few centimetres
uniform sampler2D u_irr_tex;      // RGB32F, 10 texels per instance (quadratic form)
uniform int u_irr_width;
uniform vec3 u_flat_ambient;      // irradiance of the open sky on an up-facing plane / π·…
uniform vec4 u_sky_q[10];         // quadratic form of the open sky (terrain, missing env)

#define LOD_PI 3.14159265358979  // a macro: the renderer's common.glsl (PRT) has a const PI

vec3 quad_eval(vec3 q[10], vec3 n) {
    return q[0] * n.x * n.x + q[1] * n.y * n.y + q[2] * n.z * n.z + q[3] * n.x * n.y
         + q[4] * n.x * n.z + q[5] * n.y * n.z + q[6] * n.x + q[7] * n.y + q[8] * n.z + q[9];
}

vec3 sky_irradiance(float inst_id, vec3 n) {
    vec3 q[10];
    if (inst_id < 0.0) {
        for (int k = 0; k < 10; ++k) q[k] = u_sky_q[k].rgb;
    } else {
        int base = int(inst_id + 0.5) * 10;
        for (int k = 0; k < 10; ++k) {
            int t = base + k;
            q[k] = texelFetch(u_irr_tex, ivec2(t % u_irr_width, t / u_irr_width), 0).rgb;
        }
    }
    return max(quad_eval(q, n), vec3(0.0));
}

float shadow_factor(vec3 world_pos, vec3 n) {
    if (u_shadows == 0) return 1.0;
    vec4 p = u_light_from_world * vec4(world_pos + n * 0.05, 1.0);
    vec3 c = p.xyz / p.w * 0.5 + 0.5;
    if (any(lessThan(c, vec3(0.0))) || any(greaterThan(c, vec3(1.0)))) return 1.0;  // outside: lit
    vec2 texel = 1.0 / vec2(textureSize(u_shadow_map, 0));
    float s = 0.0;
    for (int i = -1; i <= 1; ++i)
        for (int j = -1; j <= 1; ++j)
            s += texture(u_shadow_map, vec3(c.xy + vec2(i, j) * texel, c.z - u_shadow_bias));
    return s / 9.0;
}

// Schlick (1994) glossy top layer: Fresnel f0 + Z(t) = r / (1 + r t² - t²)² and
// isotropic A = 1, with his geometric factor G(v) = v / (r - r v + v).
vec3 schlick_specular(vec3 n, vec3 v, vec3 l, float r, float f0) {
    vec3 h = normalize(v + l);
    float nl = max(dot(n, l), 0.0), nv = max(dot(n, v), 1e-3), t = max(dot(n, h), 0.0);
    float z = r / pow(1.0 + r * t * t - t * t, 2.0);
    float g = (nl / (r - r * nl + nl)) * (nv / (r - r * nv + nv));
    float f = f0 + (1.0 - f0) * pow(1.0 - max(dot(h, v), 0.0), 5.0);
    return vec3(f * z * g / (4.0 * LOD_PI * nv * max(nl, 1e-3)) * nl);
}

// Outgoing radiance of a diffuse (+ translucent, + glossy) surface point, given the
// indirect irradiance on its front (the side facing the viewer) and back.
vec3 shade_e(vec3 p, vec3 n, vec3 albedo, vec3 transmit, vec3 e_front, vec3 e_back, float rough, float f0) {
    vec3 v = normalize(u_eye - p);
    float sh = shadow_factor(p, n);
    float nl = dot(n, u_sun_dir);
    e_front += u_sun_irr * max(nl, 0.0) * sh;
    e_back += u_sun_irr * max(-nl, 0.0) * sh;
    vec3 col = albedo / LOD_PI * e_front;
    if (u_translucency == 1) col += transmit / LOD_PI * e_back;
    if (u_schlick == 1 && f0 > 0.0 && nl > 0.0)
        col += u_sun_irr * sh * schlick_specular(n, v, u_sun_dir, rough, f0);
    return col;
}

// Indirect light from the instance's SH environment (unshadowed irradiance), or the flat
// sky ambient of the baseline.
vec3 shade(vec3 p, vec3 n, vec3 albedo, vec3 transmit, float inst_id, float rough, float f0) {
    if (u_use_sh == 1)
        return shade_e(p, n, albedo, transmit, sky_irradiance(inst_id, n), sky_irradiance(inst_id, -n), rough, f0);
    return shade_e(p, n, albedo, transmit, u_flat_ambient, u_flat_ambient, rough, f0);
}

// Per-pixel threshold in [0,1): interleaved gradient noise (Jimenez 2014) — evenly spread,
// with a continuum of values, so coverage follows fade smoothly (a 4×4 Bayer matrix would
// flip 1/16 of the pixels at once). Offset per instance so overlapping plants decorrelate;
// both levels of one instance use the same threshold, so their masks are complementary.
float dither_threshold(float inst_id) {
    vec2 p = floor(gl_FragCoord.xy);
    float h = fract(52.9829189 * fract(dot(p, vec2(0.06711056, 0.00583715))));
    return fract(h + fract(max(inst_id, 0.0) * 0.6180339887));
}

// side 0: outgoing finer level keeps pixels with threshold ≥ fade; side 1 the others.
bool dither_discard(float inst_id, float fade, float side) {
    if (fade <= 0.0) return side > 0.5;
    float h = dither_threshold(inst_id);
    return side > 0.5 ? (h >= fade) : (h < fade);
}

vec3 lod_tint(float level) {
    if (level < 0.5) return vec3(1.0, 0.25, 0.2);
    if (level < 1.5) return vec3(1.0, 0.9, 0.2);
    if (level < 2.5) return vec3(0.2, 0.9, 0.3);
    return vec3(0.2, 0.5, 1.0);
}
