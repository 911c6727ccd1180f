// Per-instance attributes of every plant draw, written per frame by the renderer from the
// LOD plan: world_from_object column by column, then (instance index within its species,
// cross-fade, side, LOD level). The terrain is one identity instance with level code 254.
in vec4 i_m0;
in vec4 i_m1;
in vec4 i_m2;
in vec4 i_m3;
in vec4 i_extra;

mat4 instance_matrix() { return mat4(i_m0, i_m1, i_m2, i_m3); }
int instance_index() { return int(i_extra.x + 0.5); }
