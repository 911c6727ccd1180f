// Precomputed radiance transfer, evaluated per vertex.
//
// u_transfer: per vertex 2*SH_N texels; texel (side*SH_N + k) = (interreflected rgb, shadowed)
//   of SH coefficient k on side `side` (0 = the side the normal points to).
// u_env: per instance 2*ENV_N texels (ENV_N ≥ SH_N: the bake's order; a level may use a
//   truncated transfer); texel k = residual-sky radiance coefficient k (rgb),
//   texel ENV_N + k = residual + sun coefficient k, both already rotated into the object frame.
// Irradiance on a side: E = shadowed . L_res + interreflected . (L_res + L_sun).
#include "common.glsl"

uniform sampler2D u_transfer;
uniform sampler2D u_env;
uniform int u_vertex_offset;  // first vertex of this part in the model's concatenation


void prt_irradiance(int vertex, int instance, out vec3 e0, out vec3 e1) {
    e0 = vec3(0.0);
    e1 = vec3(0.0);
    ivec2 tb = flat_coord(u_transfer, vertex * 2 * SH_N);    // records of 2*SH_N texels,
    ivec2 eb = flat_coord(u_env, instance * 2 * ENV_N);      // never split across rows
    for (int k = 0; k < SH_N; ++k) {
        vec3 l_res = texelFetch(u_env, eb + ivec2(k, 0), 0).rgb;
        vec3 l_tot = texelFetch(u_env, eb + ivec2(ENV_N + k, 0), 0).rgb;
        vec4 t0 = texelFetch(u_transfer, tb + ivec2(k, 0), 0);
        vec4 t1 = texelFetch(u_transfer, tb + ivec2(SH_N + k, 0), 0);
        e0 += t0.a * l_res + t0.rgb * l_tot;
        e1 += t1.a * l_res + t1.rgb * l_tot;
    }
    // A truncated SH product rings below zero opposite a bright, sharp source (a sun in the
    // interreflected term); irradiance cannot be negative.
    e0 = max(e0, vec3(0.0));
    e1 = max(e1, vec3(0.0));
}
