// Shared constants and helpers.
const float PI = 3.14159265358979;

// A 2D float texture used as a flat array (a "texel buffer" that works on GL 3.3 and is
// not limited by vertex attribute slots): element `index` lives at (index % w, index / w).
vec4 fetch_linear(sampler2D tex, int index) {
    int w = textureSize(tex, 0).x;
    return texelFetch(tex, ivec2(index % w, index / w), 0);
}

// Texel coordinate of element `index`. Arrays of fixed-size records are stored with a width
// that is a multiple of the record size, so a record never wraps: fetch its elements at
// flat_coord(first) + ivec2(k, 0) without a division per element.
ivec2 flat_coord(sampler2D tex, int index) {
    int w = textureSize(tex, 0).x;
    return ivec2(index % w, index / w);
}
