// Far shadow casters (the far cascades): an impostor as a sun-facing billboard through its
// bounding sphere's centre, cut out with the coverage of the one captured view nearest the
// sun in the instance's object frame, at that view's baked depth. Why not the full impostor
// (forward.* IMPOSTOR + DEPTH_ONLY): that blends 4 views with 13 texture reads per fragment,
// and the two far cascades of the 100k meadow draw ~110k of them; at those cascades' texel
// sizes (≥ 10 cm) one view's silhouette and depth hold the shadow (2 reads;
// tests/render/test_shadow_far.py). A flat depth through the centre instead was tried: it
// shadowed the sunlit half of every far crown that lies behind that plane (the far tree row
// of the 100k meadow visibly darker).
#include "instance.glsl"

in vec2 in_corner;   // (±1, ±1)

uniform mat4 u_view_proj;       // the cascade's light view-projection
uniform vec3 u_view_dir;        // towards the sun
uniform vec3 u_imp_center;      // object frame bounding-sphere centre
uniform float u_imp_radius;     // object frame radius
uniform int u_grid;             // views per side of the hemi-octahedral grid
uniform vec3 u_frame_dir[64];
uniform vec3 u_frame_right[64];
uniform vec3 u_frame_up[64];
uniform sampler2D u_imp_albedo; // alpha = the view's coverage (coverage-preserving mips)
uniform float u_texel_world;    // world size of one texel of this cascade

out vec2 v_st;                  // position in the chosen view's tile, [0, 1] inside
out vec3 v_qp;                  // object frame point on the view's plane through the centre
flat out vec2 v_cell;
flat out int v_level;
flat out vec3 v_f;              // the view's direction (object frame)
flat out vec3 v_cw;             // world centre
flat out mat3 v_rot;
flat out float v_scale;

vec2 hemi_oct(vec3 d) {
    d.y = max(d.y, 0.0);
    d /= (abs(d.x) + abs(d.y) + abs(d.z));
    return vec2(d.x + d.z, d.x - d.z);
}

void main() {
    mat4 m = instance_matrix();
    float s = length(m[0].xyz);
    mat3 rot = mat3(m) / s;
    vec3 c = (m * vec4(u_imp_center, 1.0)).xyz;
    vec3 v = u_view_dir;
    vec3 upref = abs(v.y) > 0.999 ? vec3(0.0, 0.0, -1.0) : vec3(0.0, 1.0, 0.0);
    vec3 r = normalize(cross(upref, v));
    vec3 u = cross(v, r);
    vec3 p = c + (in_corner.x * r + in_corner.y * u) * (u_imp_radius * s);
    // the nearest view (rounded grid position), not the 4 around it
    vec3 d_obj = transpose(rot) * v;
    vec2 g = (hemi_oct(d_obj) * 0.5 + 0.5) * float(u_grid - 1);
    ivec2 ij = clamp(ivec2(floor(g + 0.5)), ivec2(0), ivec2(u_grid - 1));
    int idx = ij.y * u_grid + ij.x;
    vec3 f = u_frame_dir[idx];
    // the corner along the sun's rays onto that view's plane through the centre: a parallel
    // projection, so st is affine over the billboard and interpolates exactly
    vec3 q = transpose(rot) * (p - c) / s;
    float dn = dot(d_obj, f);
    vec3 qp = abs(dn) > 1e-3 ? q - d_obj * (dot(q, f) / dn) : q;
    v_st = vec2(dot(qp, u_frame_right[idx]), dot(qp, u_frame_up[idx])) / (2.0 * u_imp_radius) + 0.5;
    v_qp = qp;
    v_f = f;
    v_cw = c;
    v_rot = rot;
    v_scale = s;
    v_cell = vec2(ij);
    // the atlas level whose texels match the cascade's texels (nearest texel of it in the
    // fragment: the coverage the mip chain preserved, impostor.glsl's rule)
    int tile = textureSize(u_imp_albedo, 0).x / u_grid;
    int top = 0;
    while ((tile >> top) % 2 == 0 && (tile >> (top + 1)) >= 8) ++top;
    float per_texel = u_texel_world / s * float(tile) / (2.0 * u_imp_radius);
    v_level = clamp(int(floor(log2(max(per_texel, 1e-6)))), 0, top);
    gl_Position = u_view_proj * vec4(p, 1.0);
}
