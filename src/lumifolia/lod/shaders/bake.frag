#version 330 core
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
uniform vec3 u_base_color;
uniform vec3 u_transmit;
uniform int u_has_color_tex;
uniform sampler2D u_color_tex;
uniform float u_alpha_cutoff;
uniform vec3 u_view_dir;   // object frame, from the plant towards the bake camera
uniform vec3 u_center;
uniform float u_radius;
layout(location = 0) out vec4 o_albedo;   // rgb albedo (premultiplied by coverage), a coverage
layout(location = 1) out vec4 o_normal;   // object-frame normal facing the camera ·0.5+0.5, a depth
layout(location = 2) out vec4 o_transmit; // rgb transmittance (premultiplied), a 1
void main() {
    vec3 tex = vec3(1.0);
    if (u_has_color_tex == 1) {
        vec4 t = texture(u_color_tex, v_uv);
        if (u_alpha_cutoff >= 0.0 && t.a < u_alpha_cutoff) discard;
        tex = t.rgb;
    }
    vec3 n = normalize(v_normal);
    if (dot(n, u_view_dir) < 0.0) n = -n;  // two-sided: the side the camera sees
    float depth = dot(v_pos - u_center, u_view_dir) / u_radius;  // [-1, 1], + towards the camera
    o_albedo = vec4(u_base_color * tex, 1.0);
    o_normal = vec4(n * 0.5 + 0.5, depth * 0.5 + 0.5);
    o_transmit = vec4(u_transmit * tex, 1.0);
}
