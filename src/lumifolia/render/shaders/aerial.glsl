// Aerial perspective: single scattering along a view ray, mirrored by lumifolia/atmosphere.py
// (same formulas, same segment count; tests/look compare the two through a real GL pass).
//
//   uniform Aerial u_aerial;                      // set from atmosphere.aerial_uniforms()
//   vec3 c = aerial_apply(u_aerial, radiance, camera_y, view_dir, distance);
//
// view_dir: unit, from the camera towards the surface; camera_y: world height (m) of the eye;
// distance: metres to the surface. AERIAL_STEPS (compile-time, default 16) = ray segments.

#ifndef AERIAL_STEPS
#define AERIAL_STEPS 16
#endif

struct Aerial {
    vec3 rayleigh;         // σ_R at sea level, 1/m
    vec3 mie_scattering;   // σ_Ms at sea level
    vec3 mie_extinction;   // σ_Me at sea level
    vec2 heights;          // (H_R, H_M) scale heights, m
    float altitude;        // m above sea level of world y = 0
    float mie_g;           // Cornette-Shanks asymmetry
    vec3 sun_direction;    // unit, towards the sun
    vec3 sun_irradiance;   // E on a plane facing the sun
    vec3 ambient;          // the sky's mean radiance over the sphere (SH band 0 * Y00)
    vec3 gain;             // per-channel gain on both sources (1 = pure single scattering)
};

// ∫0^s exp(-t*vy/H) dt; the series below |x| = 1e-3 keeps float precision for level rays.
float aerial_depth_factor(float vy, float s, float height) {
    float k = vy / height;
    float x = k * s;
    if (abs(x) < 1e-3) return s * (1.0 - 0.5 * x + x * x / 6.0);
    return (1.0 - exp(-x)) / k;
}

vec2 aerial_densities(Aerial a, float y) {
    float h = y + a.altitude;
    return exp(-vec2(h) / a.heights);
}

vec3 aerial_optical_depth(Aerial a, float y0, vec3 v, float d) {
    vec2 rho = aerial_densities(a, y0);
    float fr = aerial_depth_factor(v.y, d, a.heights.x);
    float fm = aerial_depth_factor(v.y, d, a.heights.y);
    return rho.x * fr * a.rayleigh + rho.y * fm * a.mie_extinction;
}

vec3 aerial_transmittance(Aerial a, float y0, vec3 v, float d) {
    return exp(-aerial_optical_depth(a, y0, v, d));
}

float aerial_phase_rayleigh(float mu) {
    return 3.0 / (16.0 * 3.14159265358979) * (1.0 + mu * mu);
}

float aerial_phase_mie(float mu, float g) {
    float g2 = g * g;
    return 3.0 / (8.0 * 3.14159265358979) * (1.0 - g2) * (1.0 + mu * mu)
           / ((2.0 + g2) * pow(1.0 + g2 - 2.0 * g * mu, 1.5));
}

// Energy-conserving segment sum (Hillaire 2015): (source / σ_e)(T(s0) - T(s1)) per segment.
// The height profile along the ray is exp(-k s) per scale height (k = v.y / H): its values at
// the segment ends and midpoints are powers of one ratio, so a step costs one vec3 exp (the
// transmittance) instead of eight scalar ones; same quantities as atmosphere.py.
vec3 aerial_inscatter(Aerial a, float y0, vec3 v, float d) {
    float mu = dot(v, a.sun_direction);
    vec3 src_r = a.gain * (aerial_phase_rayleigh(mu) * a.sun_irradiance + a.ambient);
    vec3 src_m = a.gain * (aerial_phase_mie(mu, a.mie_g) * a.sun_irradiance + a.ambient);
    vec2 rho0 = aerial_densities(a, y0);
    vec2 k = vec2(v.y) / a.heights;
    float ds = d / float(AERIAL_STEPS);
    vec2 q = exp(-k * ds);
    vec2 rho_mid = rho0 * exp(-k * (0.5 * ds));
    vec2 q_start = vec2(1.0);
    vec3 sum = vec3(0.0);
    vec3 t_prev = vec3(1.0);
    for (int i = 0; i < AERIAL_STEPS; ++i) {
        float s1 = ds * float(i + 1);
        vec2 q_end = q_start * q;
        vec2 x = k * s1;
        vec2 f;
        f.x = abs(x.x) < 1e-3 ? s1 * (1.0 - 0.5 * x.x + x.x * x.x / 6.0) : (1.0 - q_end.x) / k.x;
        f.y = abs(x.y) < 1e-3 ? s1 * (1.0 - 0.5 * x.y + x.y * x.y / 6.0) : (1.0 - q_end.y) / k.y;
        vec3 t_next = exp(-(rho0.x * f.x * a.rayleigh + rho0.y * f.y * a.mie_extinction));
        vec2 rho = rho_mid * q_start;
        vec3 sig_e = rho.x * a.rayleigh + rho.y * a.mie_extinction;
        vec3 src = rho.x * a.rayleigh * src_r + rho.y * a.mie_scattering * src_m;
        vec3 ratio = mix(vec3(0.0), src / max(sig_e, vec3(1e-30)), greaterThan(sig_e, vec3(0.0)));
        sum += ratio * (t_prev - t_next);
        t_prev = t_next;
        q_start = q_end;
    }
    return sum;
}

vec3 aerial_apply(Aerial a, vec3 radiance, float y0, vec3 v, float d) {
    return radiance * aerial_transmittance(a, y0, v, d) + aerial_inscatter(a, y0, v, d);
}
