// Display transforms and sRGB encoding, mirrored by lumifolia/render/tonemap.py (same
// constants; tests/look check the two agree within 1/255). Shared by the renderer's tone-map
// pass and the LOD renderer's display pass.
//
// display_curve(x): exposed scene-linear Rec.709 -> display-linear Rec.709 in [0, 1], by the
// compile-time choice DISPLAY_TRANSFORM (DISPLAY_ACES / DISPLAY_AGX / DISPLAY_NEUTRAL; the
// default is PBR Neutral, chosen by looking: docs/look.md). Call it, not a named curve, to follow
// the project's default.

#define DISPLAY_ACES 0
#define DISPLAY_AGX 1
#define DISPLAY_NEUTRAL 2
#ifndef DISPLAY_TRANSFORM
#define DISPLAY_TRANSFORM DISPLAY_NEUTRAL
#endif

// Narkowicz 2015 per-channel ACES fit (the old default; shifts saturated blues to cyan).
vec3 aces_narkowicz(vec3 x) {
    const float a = 2.51, b = 0.03, c = 2.43, d = 0.59, e = 0.14;
    return clamp((x * (a * x + b)) / (x * (c * x + d) + e), 0.0, 1.0);
}

// AgX (Troy Sobotka), as in google/filament filament/src/ToneMapper.cpp AgxToneMapper (no
// look): matrices from EaryChow/AgX_LUT_Gen AgXBaseRec2020.py, sigmoid polynomial from
// Wrensch's "Minimal AgX implementation". AGX_IN = inset * (Rec.709 -> Rec.2020), rows
// rescaled to sum to 1 (tonemap.py); matrices column-major as GLSL wants.
const mat3 AGX_IN = mat3(
    0.5448147465, 0.1404169485, 0.0888104196,
    0.3737873984, 0.7541375546, 0.1788717564,
    0.0813978551, 0.1054454970, 0.7323178240);
const mat3 AGX_OUTSET = mat3(
    1.1271005818, -0.1413297635, -0.1413297635,
    -0.1106066431, 1.1578237022, -0.1106066431,
    -0.0164939387, -0.0164939387, 1.2519364066);
const mat3 REC2020_TO_REC709 = mat3(
    1.6604910021, -0.1245504745, -0.0181507634,
    -0.5876411388, 1.1328998971, -0.1005788980,
    -0.0728498633, -0.0083494226, 1.1187296614);
const float AGX_MIN_EV = -12.47393;  // log2(2^-10 * 0.18)
const float AGX_MAX_EV = 4.026069;   // log2(2^6.5 * 0.18)

vec3 agx_sigmoid(vec3 x) {
    vec3 x2 = x * x;
    vec3 x4 = x2 * x2;
    vec3 x6 = x4 * x2;
    return -17.86 * x6 * x + 78.01 * x6 - 126.7 * x4 * x + 92.06 * x4
           - 28.72 * x2 * x + 4.361 * x2 - 0.1718 * x + 0.002857;
}

vec3 agx_sobotka(vec3 x) {
    vec3 v = AGX_IN * max(x, vec3(0.0));
    v = log2(max(v, vec3(1e-10)));
    v = clamp((v - AGX_MIN_EV) / (AGX_MAX_EV - AGX_MIN_EV), 0.0, 1.0);
    v = AGX_OUTSET * agx_sigmoid(v);
    v = pow(max(v, vec3(0.0)), vec3(2.2));
    return clamp(REC2020_TO_REC709 * v, 0.0, 1.0);
}

// Khronos PBR Neutral (KhronosGroup/ToneMapping PBR_Neutral/README.md, the specification).
vec3 pbr_neutral(vec3 c) {
    const float F90 = 0.04;
    const float KS = 0.8 - F90;
    const float KD = 0.15;
    c = max(c, vec3(0.0));
    float m = min(c.r, min(c.g, c.b));
    float f = m <= 2.0 * F90 ? m - m * m / (4.0 * F90) : F90;
    c -= f;
    float p = max(c.r, max(c.g, c.b));
    if (p <= KS) return clamp(c, 0.0, 1.0);
    const float d = 1.0 - KS;
    float pn = 1.0 - d * d / (p + d - KS);
    float g = 1.0 / (KD * (p - pn) + 1.0);
    return clamp(c * (pn / p) * g + vec3(pn * (1.0 - g)), 0.0, 1.0);
}

// Half a stop up for the default (tonemap.py NEUTRAL_EXPOSURE): mid-grey 0.18 -> 0.215.
const float NEUTRAL_EXPOSURE = 1.4142135624;

vec3 display_curve(vec3 x) {
#if DISPLAY_TRANSFORM == DISPLAY_ACES
    return aces_narkowicz(x);
#elif DISPLAY_TRANSFORM == DISPLAY_AGX
    return agx_sobotka(x);
#else
    return pbr_neutral(x * NEUTRAL_EXPOSURE);
#endif
}

vec3 srgb_encode(vec3 c) {
    vec3 lo = c * 12.92;
    vec3 hi = 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055;
    return mix(lo, hi, step(vec3(0.0031308), c));
}
