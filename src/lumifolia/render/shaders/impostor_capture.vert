// Impostor capture: the plant in its object frame, seen orthographically along one view.
// With TRANSFER, each vertex also carries its PRT transfer at reduced order (10 vec4: side 0
// then side 1, each = 9 shadowed, 9 interreflected, 1 padding, 1 coverage = 1.0).
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
#ifdef TRANSFER
in vec4 in_t0;
in vec4 in_t1;
in vec4 in_t2;
in vec4 in_t3;
in vec4 in_t4;
in vec4 in_t5;
in vec4 in_t6;
in vec4 in_t7;
in vec4 in_t8;
in vec4 in_t9;
out vec4 v_t[10];
#endif
uniform mat4 u_clip_from_object;
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
void main() {
    v_pos = in_pos;
    v_normal = in_normal;
    v_uv = in_uv;
#ifdef TRANSFER
    v_t[0] = in_t0; v_t[1] = in_t1; v_t[2] = in_t2; v_t[3] = in_t3; v_t[4] = in_t4;
    v_t[5] = in_t5; v_t[6] = in_t6; v_t[7] = in_t7; v_t[8] = in_t8; v_t[9] = in_t9;
#endif
    gl_Position = u_clip_from_object * vec4(in_pos, 1.0);
}
