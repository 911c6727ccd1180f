// Impostor capture, fragment stage. Without TRANSFER: albedo, normal + depth, transmittance.
// With TRANSFER: four of the ten transfer vec4 (u_group selects which), with the sides
// swapped where the camera sees a leaf's back, so side 0 is always the side seen.
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
#ifdef TRANSFER
in vec4 v_t[10];
uniform int u_group;
#endif
uniform vec3 u_base_color;
uniform vec3 u_transmit;
uniform int u_has_color_tex;
uniform sampler2D u_color_tex;
uniform float u_alpha_cutoff;
uniform vec3 u_view_dir;   // object frame, from the plant towards the capture camera
uniform vec3 u_center;
uniform float u_radius;
#ifdef TRANSFER
layout(location = 0) out vec4 o_0;
layout(location = 1) out vec4 o_1;
layout(location = 2) out vec4 o_2;
layout(location = 3) out vec4 o_3;
#else
layout(location = 0) out vec4 o_albedo;   // rgb albedo (premultiplied by coverage), a coverage
layout(location = 1) out vec4 o_normal;   // object-frame normal facing the camera ·0.5+0.5, a depth
layout(location = 2) out vec4 o_transmit; // rgb transmittance (premultiplied), a 1
#endif
void main() {
    vec3 tex = vec3(1.0);
    if (u_has_color_tex == 1) {
        vec4 t = texture(u_color_tex, v_uv);
        if (u_alpha_cutoff >= 0.0 && t.a < u_alpha_cutoff) discard;
        tex = t.rgb;
    }
    vec3 n = normalize(v_normal);
    bool back = dot(n, u_view_dir) < 0.0;
#ifdef TRANSFER
    vec4 o[4];
    for (int k = 0; k < 4; ++k) {
        int j = min(4 * u_group + k, 9);
        int src = back ? (j + 5) % 10 : j;  // side 0 = the side the camera sees
        o[k] = v_t[src];
    }
    o_0 = o[0]; o_1 = o[1]; o_2 = o[2]; o_3 = o[3];
#else
    if (back) n = -n;  // two-sided: the side the camera sees
    float depth = dot(v_pos - u_center, u_view_dir) / u_radius;  // [-1, 1], + towards the camera
    o_albedo = vec4(u_base_color * tex, 1.0);
    o_normal = vec4(n * 0.5 + 0.5, depth * 0.5 + 0.5);
    o_transmit = vec4(u_transmit, 1.0);  // as the mesh shades it (no texture tint)
#endif
}
