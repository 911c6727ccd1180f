// Far shadow casters: the view chosen per instance (shadow_impostor.vert), nearest texel of
// the atlas level matching the cascade's texels: its coverage (alpha test) and baked depth,
// pushed back along the sun's rays by the same bias as the full impostor caster (the baked
// depth is coarse, and gl_FragDepth skips the polygon offset).
in vec2 v_st;
in vec3 v_qp;
flat in vec2 v_cell;
flat in int v_level;
flat in vec3 v_f;
flat in vec3 v_cw;
flat in mat3 v_rot;
flat in float v_scale;

uniform mat4 u_view_proj;
uniform vec3 u_view_dir;        // towards the sun
uniform sampler2D u_imp_albedo; // alpha = coverage
uniform sampler2D u_imp_normal; // alpha = depth · coverage (impostor.glsl's encoding)
uniform float u_imp_cutoff;
uniform float u_imp_radius;
uniform float u_imp_depth_bias; // object frame units
uniform int u_grid;

void main() {
    if (any(lessThan(v_st, vec2(0.0))) || any(greaterThan(v_st, vec2(1.0)))) discard;
    vec2 uv = (v_cell + v_st) / float(u_grid);
    ivec2 size = textureSize(u_imp_albedo, v_level);
    ivec2 texel = clamp(ivec2(uv * vec2(size)), ivec2(0), size - 1);
    float a = texelFetch(u_imp_albedo, texel, v_level).a;
    if (a < u_imp_cutoff) discard;
    float depth = texelFetch(u_imp_normal, texel, v_level).a / max(a, 1e-3) * 2.0 - 1.0;
    vec3 obj = v_qp + v_f * depth * u_imp_radius;
    vec3 world = v_cw + v_rot * (obj * v_scale) - u_view_dir * (u_imp_depth_bias * v_scale);
    vec4 clip = u_view_proj * vec4(world, 1.0);
    gl_FragDepth = clamp(clip.z / clip.w * 0.5 + 0.5, 0.0, 1.0);
}
