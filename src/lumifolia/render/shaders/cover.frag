// The ground cover's own program, fragment stage: the side facing the eye, the dissolve's
// screen-door dither, the level code (render/ground_cover.py; the light is per vertex).
#include "dither.glsl"

flat in vec4 v_extra;  // (instance index, fade, side, level code)
centroid in vec3 v_front;  // centroid: see cover.vert
centroid in vec3 v_back;

layout(location = 0) out vec4 f_color;
layout(location = 1) out uint f_level;

void main() {
    if (dither_discard(v_extra.x, v_extra.y, v_extra.z)) discard;
    f_color = vec4(gl_FrontFacing ? v_front : v_back, 1.0);
    f_level = uint(255.0 - v_extra.w + 0.5);
}
